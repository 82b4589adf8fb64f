"""The take-off posture of a jump result, explained (scripts/takeoff_posture.py): the joint angles at take-off,
each muscle's operating point there, the COM's vertical velocity per joint and its acceleration split into
joint accelerations and the velocity-product term over the last points, and the highest COM over the toe at
several knee angles (iid_pin/validation/takeoff.py; docs/mesh_convergence.md, Take-off posture)."""

from __future__ import annotations

import math

import numpy as np

from iid_pin.io.hdf5 import read_result
from iid_pin.model.loading import load_human
from iid_pin.tasks.jump.takeoff import balanced_height, com_split, muscle_state

KNEES_DEG = (0.0, -10.0, -25.0, -35.0)


def posture_report(result_path, last: int = 8, knees=KNEES_DEG, out=print) -> None:
    """The report (see the module docstring) of the jump result at ``result_path``, through ``out``: the last
    ``last`` points before take-off split, the balanced heights at the knee angles ``knees`` (deg)."""
    result = read_result(result_path)
    human = load_human(result.provenance.model_path)
    names = list(result.motion.joint_names)
    out(f"take-off (deg): {({n: round(math.degrees(x), 1) for n, x in zip(names, result.motion.q[-1])})}")
    out("\n| muscle | l/l_opt | f_L | v/(v_max l_opt) | f_V | activation |\n|---|---:|---:|---:|---:|---:|")
    for row in muscle_state(result, human):
        act = "" if row["activation"] is None else f"{row['activation']:.2f}"
        out(f"| {row['muscle']} | {row['l_norm']:.2f} | {row['f_L']:.2f} | {row['v_norm']:+.2f} | "
            f"{row['f_V']:.2f} | {act} |")
    model = human.pin_model
    split = com_split(model, result.motion.q[-1], result.motion.v[-1], result.motion.a[-1])
    out("\nat take-off, per joint: dz_COM/dq (m/rad), share of v_z (m/s)")
    for n, lev, share in zip(names, split["leverage"], split["velocity_share"]):
        if abs(share) > 1e-9:
            out(f"  {n:17s} {lev:+.4f}  {share:+.2f}")
    out("\n| t s | F_z/BW | v_z m/s | J_z a m/s² | J̇_z v m/s² |\n|---:|---:|---:|---:|---:|")
    weight = -float(np.sum([i.mass for i in model.inertias])) * float(result.provenance.gravity[2])
    for k in range(len(result.motion.time) - last, len(result.motion.time)):
        s = com_split(model, result.motion.q[k], result.motion.v[k], result.motion.a[k])
        fz = float("nan") if result.forces.contacts.force is None else float(np.sum(result.forces.contacts.force[k, :, 2])) / weight
        out(f"| {result.motion.time[k]:.4f} | {fz:.2f} | {s['vz']:.2f} | {s['by_acceleration']:+.1f} | "
            f"{s['by_velocity']:+.1f} |")
    ankle = result.motion.q[-1][names.index("ankle_angle")]
    out("\nhighest COM over the toe (m): knee deg -> free ankle | ankle at its take-off angle")
    for knee in knees:
        free, _ = balanced_height(human, math.radians(knee))
        held, _ = balanced_height(human, math.radians(knee), ankle)
        out(f"  {knee:6.1f} -> {free:.4f} | {held:.4f}")

