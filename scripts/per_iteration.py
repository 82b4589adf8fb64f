#!/usr/bin/env python3
"""Per-iteration cost of the fine solve alone (the coarse warm start excluded), at several meshes:
`python scripts/per_iteration.py problems/svj.toml -N 50 100 200 400 [--set KEY=VALUE]`. Prints wall and
process CPU per IPOPT iteration and the least-squares exponent of ms/iteration over N (docs/formulation.md,
Solver)."""

import argparse
import sys

import numpy as np

from iid_pin.studies.bench import fine_solve_row
from iid_pin.base.errors import UserError


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("problem")
    parser.add_argument("-N", "--intervals", type=int, nargs="+", default=[50, 100, 200, 400])
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="problem-file override")
    args = parser.parse_args()
    rows = []
    print(f"{'N':>5} {'vars':>6} {'iter':>5} {'ms/iter':>8} {'cpu ms':>7} {'objective':>11} {'load':>5} status")
    for n in args.intervals:
        try:
            row = fine_solve_row(args.problem, n, args.set)
        except UserError as exc:
            print(f"per_iteration: error: {exc}", file=sys.stderr)
            sys.exit(2)
        rows.append(row)
        print(f"{n:>5} {row['variables']:>6} {row['iterations']:>5} {row['wall_ms']:>8.1f} {row['cpu_ms']:>7.1f} "
              f"{row['objective']:>11.6f} {row['load']:>5.1f} {row['status']}", flush=True)
    if len(rows) > 1:
        slope = np.polyfit(np.log([r["N"] for r in rows]), np.log([r["wall_ms"] for r in rows]), 1)[0]
        print(f"exponent of ms/iteration over N: {slope:.2f}")
