#!/usr/bin/env python3
"""The seed's pedaling optimization both ways, condition LP: `python scripts/compare_complex.py [--budget 300]
[-N 10] [--set KEY=VALUE]` runs Box's Complex method around the muscle sharing (problems/pedaling_complex*.toml)
and the single IPOPT NLP with the design free, for p = q = 2 and max-max, and prints the table
(docs/formulation.md, "The seed's pedaling optimization both ways"). `--max-max-study` runs the max-max
Complex instead under other settings, restarts from the best vertex, another seed, more vertices
(MAX_MAX_STUDY), against the NLP, and the NLP from 20 random designs (its local optima); `--rf-study` the
remedies for the Complex's stall on the kinks instead (RF_STUDY: Complex-RF, restarts around the best vertex).
`--jump [--jump-budget 5000] [--time-limit 1800]`: the seed's jump optimization both ways instead
(problems/svj_complex.toml against svj.toml, bspline, 12 control points)."""

import argparse
import sys

from iid_pin.solvers.compare import (compare, inner_gap, multistart, multistart_table, single_nlp, table,
                                     variant_table, variants)
from iid_pin.tasks.jump_comparison import compare_jump, jump_table

PROBLEMS = ("problems/pedaling_complex.toml", "problems/pedaling_complex_max_max.toml")
JUMP, JUMP_NLP = "problems/svj_complex.toml", "problems/svj.toml"
# the seed's jump: svj.toml as it was bundled for the seed's comparison (bound-form muscle forces, duration
# weight 0.005: what svj_complex.toml's inner muscle sharing holds) under its B-spline with 12 control points
JUMP_NLP_SETTINGS = ("transcription.method=bspline", "transcription.control_points=12",
                     "forces.muscles.activation=bound", "objective.duration.weight=0.005")
#: the max-max settings tried against its local optima (label -> overrides; budgets in evaluations), all with
#: the point functions compiled to C (the files: CasADi's virtual machine; same numbers, inner solves ~6x faster)
MAX_MAX_STUDY = {
    "seed 0 (the file's settings)": ["solver.outer.budget=1500"],
    "seed 0, restarts (up to 6), point_tol 1e-3, value_tol 1e-5": [
        "solver.outer.restarts=6", "solver.outer.point_tol=1e-3", "solver.outer.value_tol=1e-5",
        "solver.outer.budget=4000"],
    "seed 1": ["solver.outer.seed=1", "solver.outer.budget=1500"],
    "seed 2": ["solver.outer.seed=2", "solver.outer.budget=1500"],
    "seed 0, k = 28": ["solver.outer.k=28", "solver.outer.budget=3000"],
}
#: the remedies for the stall on the kinks, three seeds each (`--rf-study`): Complex-RF (Krus and Andersson 2003,
#: their R = 0.3, γ = 0.3) and restarts whose fresh complex fills a quarter of each bound range around the best
RF = ["solver.outer.randomization=0.3", "solver.outer.forgetting=0.3", "solver.outer.budget=1500"]
LOCAL_RESTARTS = ["solver.outer.restarts=10", "solver.outer.restart_scatter=0.25", "solver.outer.budget=3000"]
RF_STUDY = {
    **{f"Complex-RF R = 0.3, γ = 0.3, seed {s}": [*RF, f"solver.outer.seed={s}"] for s in range(3)},
    **{f"restarts (up to 10) in 0.25 of the ranges, seed {s}": [*LOCAL_RESTARTS, f"solver.outer.seed={s}"]
       for s in range(3)},
}
#: random designs the max-max NLP starts from, to map its local optima
MULTISTARTS = 20
STUDY_SETTINGS = ["solver.compile=true", "solver.outer.time_limit=900"]

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("problems", nargs="*")
    parser.add_argument("-N", "--intervals", type=int, default=None)
    parser.add_argument("--budget", type=int, default=None, help="the Complex method's evaluations (files: 300)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="problem-file override")
    parser.add_argument("--max-max-study", action="store_true", help="the max-max settings of MAX_MAX_STUDY")
    parser.add_argument("--rf-study", action="store_true", help="the max-max settings of RF_STUDY")
    parser.add_argument("--jump", action="store_true", help="the jump both ways (svj_complex.toml, svj.toml)")
    parser.add_argument("--jump-budget", type=int, default=None, help="the jump Complex's evaluations (file: 5000)")
    parser.add_argument("--time-limit", type=float, default=None, help="the jump Complex's wall time, s (file: 1800)")
    args = parser.parse_args()
    if args.jump:
        extra = ([f"solver.outer.budget={args.jump_budget}"] if args.jump_budget else []) + \
            ([f"solver.outer.time_limit={args.time_limit}"] if args.time_limit else [])
        print(jump_table(compare_jump(JUMP, JUMP_NLP, JUMP_NLP_SETTINGS, [*args.set, *extra], out=sys.stdout)))
        sys.exit(0)
    overrides = args.set + ([f"solver.outer.budget={args.budget}"] if args.budget else [])
    if args.max_max_study or args.rf_study:       # the NLP's optimum, then the Complex under each setting
        settings = [*STUDY_SETTINGS, *args.set]
        reference, bounds = single_nlp(PROBLEMS[1], args.intervals, settings)
        study = variants(PROBLEMS[1], RF_STUDY if args.rf_study else MAX_MAX_STUDY, args.intervals, settings,
                         out=sys.stdout)
        print(variant_table("max-max", reference, bounds, study), flush=True)
        if args.max_max_study:
            print(multistart_table("max-max", multistart(PROBLEMS[1], MULTISTARTS, 0, args.intervals, settings)))
        sys.exit(0)
    rows = [compare(p, args.intervals, overrides, out=sys.stdout) for p in args.problems or PROBLEMS]
    print(table(rows))
    for c in rows:
        if c.criterion == "max_max":
            gap = inner_gap(PROBLEMS[0], c.single.design, args.intervals, args.set)
            print(f"\nmax-max of the p = q = 2 sharing at the max-max optimal design: {gap:.6f} "
                  f"(min-max sharing: {c.single.value:.6f})")
