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

from iid_pin.base.errors import script_exit_code
from iid_pin.studies.moco.moments import SQUAT_URDF, moment_table


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("solution", help="a Moco solution .sto of the squat-to-stand (either variant)")
    parser.add_argument("--every", type=int, default=10, help="print every n-th state (default 10)")
    parser.add_argument("--urdf", default=str(SQUAT_URDF), help="our model (default urdf/squat_to_stand.urdf; "
                        "urdf/squat_to_stand_knee.urdf: the knee translating as OpenSim's)")
    args = parser.parse_args(argv)
    return script_exit_code("moco_moments", lambda: moment_table(args.solution, args.every, args.urdf))


if __name__ == "__main__":
    sys.exit(main())
