#!/usr/bin/env python3
"""The seed's pedaling optimization both ways, condition LP: `python scripts/compare_complex.py [--budget 300]
[-N 10] [--set KEY=VALUE]` runs Box's Complex method around the muscle sharing (problems/pedaling_complex*.toml)
and the single IPOPT NLP with the design free, for p = q = 2 and max-max, and prints the table
(docs/formulation.md, "The seed's pedaling optimization both ways"). `--max-max-study` runs the max-max
Complex instead under other settings, restarts from the best vertex, another seed, more vertices
(MAX_MAX_STUDY), against the NLP."""

import argparse
import sys

from iid_pin.solvers.compare import compare, inner_gap, single_nlp, table, variant_table, variants

PROBLEMS = ("problems/pedaling_complex.toml", "problems/pedaling_complex_max_max.toml")
#: the max-max settings tried against its local optima (label -> overrides; budgets in evaluations)
MAX_MAX_STUDY = {
    "seed 0, restarts (up to 6), point_tol 1e-3, value_tol 1e-5": [
        "solver.outer.restarts=6", "solver.outer.point_tol=1e-3", "solver.outer.value_tol=1e-5",
        "solver.outer.budget=2500", "solver.outer.time_limit=1200"],
    "seed 1": ["solver.outer.seed=1", "solver.outer.budget=1500", "solver.outer.time_limit=600"],
    "seed 0, k = 28": ["solver.outer.k=28", "solver.outer.budget=1500", "solver.outer.time_limit=600"],
}

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("problems", nargs="*")
    parser.add_argument("-N", "--intervals", type=int, default=None)
    parser.add_argument("--budget", type=int, default=None, help="the Complex method's evaluations (files: 300)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="problem-file override")
    parser.add_argument("--max-max-study", action="store_true", help="the max-max settings of MAX_MAX_STUDY")
    args = parser.parse_args()
    overrides = args.set + ([f"solver.outer.budget={args.budget}"] if args.budget else [])
    if args.max_max_study:       # the NLP's optimum, then the Complex under each setting
        reference, bounds = single_nlp(PROBLEMS[1], args.intervals, args.set)
        study = variants(PROBLEMS[1], MAX_MAX_STUDY, args.intervals, args.set, out=sys.stdout)
        print(variant_table("max-max", reference, bounds, study), flush=True)
        sys.exit(0)
    rows = [compare(p, args.intervals, overrides, out=sys.stdout) for p in args.problems or PROBLEMS]
    print(table(rows))
    for c in rows:
        if c.criterion == "max_max":
            gap = inner_gap(PROBLEMS[0], c.single.design, args.intervals, args.set)
            print(f"\nmax-max of the p = q = 2 sharing at the max-max optimal design: {gap:.6f} "
                  f"(min-max sharing: {c.single.value:.6f})")
