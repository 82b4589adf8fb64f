#!/usr/bin/env python3
"""Muscle joint moments along a Moco squat-to-stand solution, ours against OpenSim's, to see where the two
models differ: `python scripts/moco_moments.py MOCO_SOLUTION.sto [--every 10] [--urdf URDF]`.

At each state of the solution (coordinates, speeds, activations) prints Σ F_i r_i per coordinate from our
model (urdf/squat_to_stand.urdf with problems/squat_to_stand.toml's muscles), from OpenSim on the original
.osim, and from OpenSim on the .osim with our muscle paths (iid_pin/studies/moco/our_paths.py): what remains in the
last column is the joints' approximation (the knee's pin centre), the rest the paths'. Needs opensim.
"""

import argparse
import sys
import tempfile
from pathlib import Path
from types import SimpleNamespace

from iid_pin.elements.muscles import Muscles
from iid_pin.base.errors import UserError
from iid_pin.studies.moco.moments import opensim_moments, opensim_muscles, our_moments, states_from_solution
from iid_pin.studies.moco.our_paths import hosted, write_osim_with_our_paths
from iid_pin.model.muscles import load_muscles
from iid_pin.problem.spec import load_problem

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "urdf" / "squat_to_stand.urdf"
OSIM = ROOT / "urdf" / "sources" / "squatToStand_3dof9musc.osim"
COORDINATES = {"knee_angle_r": "/jointset/knee_r/knee_angle_r", "ankle_angle_r": "/jointset/ankle_r/ankle_angle_r",
               "hip_flexion_r": "/jointset/hip_r/hip_flexion_r"}
COUPLED = {"knee_angle_r_beta": ("knee_angle_r", -1.0)}

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("solution", help="a Moco solution .sto of the squat-to-stand (either variant)")
    parser.add_argument("--every", type=int, default=10, help="print every n-th state (default 10)")
    parser.add_argument("--urdf", default=str(URDF), help="our model (default urdf/squat_to_stand.urdf; "
                        "urdf/squat_to_stand_knee.urdf: the knee translating as OpenSim's)")
    args = parser.parse_args()
    urdf = Path(args.urdf)
    try:
        problem = ROOT / "problems" / "squat_to_stand.toml"
        element = Muscles.build("muscles", load_problem(problem).elements[0].settings,
                                SimpleNamespace(muscles=load_muscles(urdf), problem_file=str(problem)), "forces.muscles")
        names = [m.name for m in element.muscles]
        times, states = states_from_solution(args.solution, COORDINATES, names, COUPLED)
        _, ours = our_moments(element, urdf, states, list(COORDINATES))
        original = opensim_moments(opensim_muscles(OSIM, states), names)
        with tempfile.TemporaryDirectory() as tmp:
            paths = write_osim_with_our_paths(OSIM, urdf, Path(tmp) / "our_paths.osim", hosted(urdf, "patella_r"))
            with_ours = opensim_moments(opensim_muscles(paths, states), names)
    except UserError as exc:
        print(f"moco_moments: error: {exc}", file=sys.stderr)
        sys.exit(2)
    print("| t s | " + " | ".join(f"{c}: ours / OpenSim / OpenSim, our paths (N m)" for c in COORDINATES) + " |")
    print("|---:|" + "---:|" * len(COORDINATES))
    for k in range(0, len(times), max(1, args.every)):
        print(f"| {times[k]:.2f} | " + " | ".join(f"{ours[k, j]:.1f} / {original[k, j]:.1f} / {with_ours[k, j]:.1f}"
                                                 for j in range(len(COORDINATES))) + " |")
