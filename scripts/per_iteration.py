#!/usr/bin/env python3
"""Per-iteration cost of the fine solve alone (the coarse warm start excluded), at several meshes:
`python scripts/per_iteration.py problems/svj.toml -N 50 100 200 400 [--set KEY=VALUE]`. Prints wall and
process CPU per IPOPT iteration and the least-squares exponent of ms/iteration over N (docs/formulation.md,
Solver)."""

import argparse
import sys
from functools import partial

from iid_pin.base.errors import script_exit_code
from iid_pin.studies.bench import per_iteration


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("problem")
    parser.add_argument("-N", "--intervals", type=int, nargs="+", default=[50, 100, 200, 400])
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="problem-file override")
    args = parser.parse_args(argv)
    return script_exit_code("per_iteration",
                            lambda: per_iteration(args.problem, args.intervals, args.set, out=partial(print, flush=True)))


if __name__ == "__main__":
    sys.exit(main())
