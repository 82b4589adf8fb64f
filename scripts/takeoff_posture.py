#!/usr/bin/env python3
"""The take-off posture of a jump result, explained: `python scripts/takeoff_posture.py RESULT.h5 [--last 8]`
prints the joint angles at take-off, each muscle's operating point there, the COM's vertical velocity per
joint and its acceleration split into joint accelerations and the velocity-product term over the last
points, and the highest COM over the toe at several knee angles (iid_pin/tasks/jump/takeoff.py;
docs/mesh_convergence.md, Take-off posture)."""

import argparse
import sys

from iid_pin.base.errors import script_exit_code
from iid_pin.studies.takeoff_posture import KNEES_DEG, posture_report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("result")
    parser.add_argument("--last", type=int, default=8, help="points before take-off to split")
    parser.add_argument("--knees", type=float, nargs="*", default=list(KNEES_DEG), help="deg")
    args = parser.parse_args(argv)
    return script_exit_code("takeoff_posture", lambda: posture_report(args.result, args.last, args.knees))


if __name__ == "__main__":
    sys.exit(main())
