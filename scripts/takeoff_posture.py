#!/usr/bin/env python3
"""The take-off posture of a jump result, explained: `python scripts/takeoff_posture.py RESULT.h5 [--last 8]`
prints the joint angles at take-off, each muscle's operating point there, the COM's vertical velocity per
joint and its acceleration split into joint accelerations and the velocity-product term over the last
points, and the highest COM over the toe at several knee angles (iid_pin/tasks/jump/takeoff.py;
docs/mesh_convergence.md, Take-off posture)."""

import argparse
import math

import numpy as np

from iid_pin.io.hdf5 import read_result
from iid_pin.model.loading import load_human
from iid_pin.tasks.jump.takeoff import balanced_height, com_split, muscle_state


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("result")
    parser.add_argument("--last", type=int, default=8, help="points before take-off to split")
    parser.add_argument("--knees", type=float, nargs="*", default=[0.0, -10.0, -25.0, -35.0], help="deg")
    args = parser.parse_args()
    result = read_result(args.result)
    human = load_human(result.provenance.model_path)
    names = list(result.motion.joint_names)
    print("take-off (deg):", {n: round(math.degrees(x), 1) for n, x in zip(names, result.motion.q[-1])})
    print("\n| muscle | l/l_opt | f_L | v/(v_max l_opt) | f_V | activation |\n|---|---:|---:|---:|---:|---:|")
    for row in muscle_state(result, human):
        act = "" if row["activation"] is None else f"{row['activation']:.2f}"
        print(f"| {row['muscle']} | {row['l_norm']:.2f} | {row['f_L']:.2f} | {row['v_norm']:+.2f} | "
              f"{row['f_V']:.2f} | {act} |")
    model = human.pin_model
    split = com_split(model, result.motion.q[-1], result.motion.v[-1], result.motion.a[-1])
    print("\nat take-off, per joint: dz_COM/dq (m/rad), share of v_z (m/s)")
    for n, lev, share in zip(names, split["leverage"], split["velocity_share"]):
        if abs(share) > 1e-9:
            print(f"  {n:17s} {lev:+.4f}  {share:+.2f}")
    print("\n| t s | F_z/BW | v_z m/s | J_z a m/s² | J̇_z v m/s² |\n|---:|---:|---:|---:|---:|")
    weight = -float(np.sum([i.mass for i in model.inertias])) * float(result.provenance.gravity[2])
    for k in range(len(result.motion.time) - args.last, len(result.motion.time)):
        s = com_split(model, result.motion.q[k], result.motion.v[k], result.motion.a[k])
        fz = float(np.sum(result.forces.contacts.force[k, :, 2])) / weight
        print(f"| {result.motion.time[k]:.4f} | {fz:.2f} | {s['vz']:.2f} | {s['by_acceleration']:+.1f} | "
              f"{s['by_velocity']:+.1f} |")
    ankle = result.motion.q[-1][names.index("ankle_angle")]
    print("\nhighest COM over the toe (m): knee deg -> free ankle | ankle at its take-off angle")
    for knee in args.knees:
        free, _ = balanced_height(human, math.radians(knee))
        held, _ = balanced_height(human, math.radians(knee), ankle)
        print(f"  {knee:6.1f} -> {free:.4f} | {held:.4f}")


if __name__ == "__main__":
    main()
