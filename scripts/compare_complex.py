#!/usr/bin/env python3
"""The seed's pedaling optimization both ways, condition LP: `python scripts/compare_complex.py [--budget 300]
[-N 10] [--set KEY=VALUE]` runs Box's Complex method around the muscle sharing (problems/pedaling_complex*.toml)
and the single IPOPT NLP with the design free, for p = q = 2 and max-max, and prints the table
(docs/formulation.md, "The seed's pedaling optimization both ways"). `--max-max-study` runs the max-max
Complex instead under other settings, restarts from the best vertex, another seed, more vertices
(MAX_MAX_STUDY), against the NLP, and the NLP from 20 random designs (its local optima); `--rf-study` the
remedies for the Complex's stall on the kinks instead (RF_STUDY: Complex-RF, restarts around the best vertex).
`--basin-study`: where the max-max Complex ends (BASIN_STUDY: Box from seeds 0, 3, 4, 5, multi-start, and
Complexes started halfway and 0.9 of the way from the file's start to the NLP's optimum), the NLP's local
optimum next to seed 0's end,
and line scans of the outer criterion from each Complex's design to both optima (one basin or two), and
along each design parameter through both optima.
`--jump [--jump-budget 5000] [--time-limit 1800]`: the seed's jump optimization both ways instead
(problems/svj_complex.toml against svj.toml, bspline, 12 control points)."""

import argparse
import sys

import numpy as np

from iid_pin.problem.spec import load_problem
from iid_pin.solvers.compare import (compare, inner_gap, line_scan, multistart, multistart_table, restarts_from,
                                     scan_row, single_nlp, table, variant_table, variants)
from iid_pin.solvers.inner import build_inner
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
#: where the max-max Complex ends (`--basin-study`): Box's method from four seeds, the multi-start over four
#: seeds, and, to tell the choice of basin from the stall, a Complex whose first vertex is halfway between the
#: file's start and the NLP's optimum (HALFWAY, written by the study from the NLP's optimum)
BASIN_STUDY = {
    "Box, seed 0 (budget 1500)": ["solver.outer.budget=1500"],
    **{f"Box, seed {s}": [f"solver.outer.seed={s}", "solver.outer.budget=1000"] for s in (3, 4, 5)},
    "multi-start, 4 starts (seeds 0-3) of 1000": ["solver.outer.starts=4", "solver.outer.budget=4000"],
}
HALFWAY = "first vertex halfway from the file's start to the NLP's optimum"
#: ... and one 0.9 of the way there (inside the optimum's basin: the Complex then agrees within 1 %)
NEAR = "first vertex 0.9 of the way from the file's start to the NLP's optimum"
#: the design parameters as problem-file keys (the first vertex of the halfway Complex)
DESIGN_KEYS = {"M_DPtop": "parameters.M_DPtop.value", "alpha_M": "parameters.alpha_M.value"}


def _first_vertex(design: dict) -> list:
    """Overrides that make ``design`` the Complex's first vertex (the parameters' values, the pedal series)."""
    a = [design[f"pedal_angle_r_A{i}"] for i in (1, 2, 3)]
    b = [0.0, design["pedal_angle_r_B2"], design["pedal_angle_r_B3"]]
    return [f"{DESIGN_KEYS[n]}={design[n]!r}" for n in DESIGN_KEYS] + \
        [f"coordinates.pedal_angle_r.A={a!r}", f"coordinates.pedal_angle_r.B={b!r}"]


def basin_study(intervals, settings, out=sys.stdout) -> None:
    """The Complex runs of BASIN_STUDY (and HALFWAY) against the NLP, and the line scans."""
    path = PROBLEMS[1]
    reference, bounds = single_nlp(path, intervals, settings)
    spec = load_problem(path, intervals=intervals, overrides=settings)
    names = spec.outer.parameters
    start = {p.name: p.value for p in spec.parameters if p.name in names}
    between = {t: {n: (1 - t) * start[n] + t * reference.design[n] for n in names} for t in (0.5, 0.9)}
    study = variants(path, {**BASIN_STUDY, HALFWAY: [*_first_vertex(between[0.5]), "solver.outer.budget=1000"],
                            NEAR: [*_first_vertex(between[0.9]), "solver.outer.budget=1000"]},
                     intervals, settings, out=out)
    print(variant_table("max-max", reference, bounds, study), flush=True)
    nlp_spec = load_problem(path, intervals=intervals, overrides=[*settings, "solver.max_iter=1000"])
    local = restarts_from(nlp_spec, [study[0].outer.design])[0]      # its local optimum next to seed 0's end
    print(f"\nthe NLP from Box seed 0's design: {local.value:.6f} ({local.status}), design "
          + ", ".join(f"{n} = {local.design[n]:.4f}" for n in names), flush=True)
    inner = build_inner(spec)
    optimum, other = (np.array([d[n] for n in names]) for d in (reference.design, local.design))
    print("\n| segment (21 points) | decreasing all the way | largest | criterion along it |\n|---|---|---|---|")
    for v in study:
        x = np.array([v.outer.design[n] for n in names])
        print(scan_row(f"{v.label} -> NLP optimum", line_scan(inner, names, x, optimum)), flush=True)
        print(scan_row(f"{v.label} -> NLP local optimum", line_scan(inner, names, x, other)), flush=True)
    print(scan_row("NLP local optimum -> NLP optimum", line_scan(inner, names, other, optimum)), flush=True)
    span = np.array([hi - lo for lo, hi in bounds.values()])
    print("\n| through | design parameter | criterion at −0.04 … +0.04 of its range (9 points) |\n|---|---|---|")
    for label, centre in (("NLP optimum", optimum), ("NLP local optimum", other)):
        for i, n in enumerate(names):
            step = np.zeros(len(names))
            step[i] = 0.04 * span[i]
            values = line_scan(inner, names, centre - step, centre + step, 9)
            print(f"| {label} | {n} | " + " ".join("fail" if v is None else f"{v:.4f}" for v in values) + " |",
                  flush=True)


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
    parser.add_argument("--basin-study", action="store_true", help="BASIN_STUDY and the line scans")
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
    if args.basin_study:
        basin_study(args.intervals, [*STUDY_SETTINGS, *args.set])
        sys.exit(0)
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
