#!/usr/bin/env python3
"""The squat-to-stand on the moving knee with the muscle paths fitted with the squat's postures weighted:
`python scripts/squat_fit_weights.py [--near corner|path] [--peak 10] [--width 0.3] [-o DIR]`.

Imports squatToStand_3dof9musc.osim as urdf/squat_to_stand_knee.urdf is made (--fit-wraps, --coupled-translations
joints) but with each fit posture weighted 1 + peak exp(-d²/(2 width²)), d (rad) its distance in the crossed
coordinates to the deep squat (hip, knee, ankle) = (-2, -2, -0.5) (``corner``) or to the straight line from
there to standing (``path``), solves problems/squat_to_stand_knee.toml on it at N = 50 and prints the
objective against Moco's 0.126110 and each fit's (unweighted) RMS errors. Needs opensim (the wrap fits).
"""

import argparse
import sys

from iid_pin.base.errors import script_exit_code
from iid_pin.studies.squat_fit_weights import weighted_fit


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--near", choices=["corner", "path"], default="path")
    parser.add_argument("--peak", type=float, default=10.0)
    parser.add_argument("--width", type=float, default=0.3, help="rad")
    parser.add_argument("-o", "--out", default="results/squat_fit_weights")
    args = parser.parse_args(argv)
    return script_exit_code("squat_fit_weights", lambda: weighted_fit(args.near, args.peak, args.width, args.out))


if __name__ == "__main__":
    sys.exit(main())
