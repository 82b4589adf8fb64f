"""The seed's Complex-against-NLP studies run by scripts/compare_complex.py: the pedaling optimization both
ways, the max-max settings (MAX_MAX_STUDY), the remedies for the Complex's stall (RF_STUDY), where the max-max
Complex ends (BASIN_STUDY), a global stage (GLOBAL_STUDY) and the jump both ways (docs/formulation.md,
"The seed's pedaling optimization both ways"); the machinery in iid_pin.studies.compare_complex."""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np

from iid_pin.problem.spec import load_problem
from iid_pin.studies.compare_complex import (Variant, compare, inner_gap, line_scan, multistart, multistart_table,
                                     restarts_from, scan_row, single_nlp, table, variant_table, variants)
from iid_pin.solve.inner import build_inner
from iid_pin.studies.jump_comparison import compare_jump, jump_table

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


#: a global stage for the max-max Complex from the file's own start, without the NLP's answer
#: (`--global-study`): (a) starting vertices drawn until feasible, in the whole bounds or a box around the
#: file's start (x0); (c) multi-start over such starts; (b, `continuation`) the p = q = 2 Complex first,
#: then the max-max Complex from its best design
FEASIBLE = ['solver.outer.initial="feasible_random"', "solver.outer.budget=1000"]
GLOBAL_STUDY = {
    **{f"feasible random in 0.5 of the ranges around x0 (≤ 300 draws), seed {s}": [
        *FEASIBLE, "solver.outer.initial_scatter=0.5", "solver.outer.initial_draws=300", f"solver.outer.seed={s}"]
       for s in range(12)},
    **{f"feasible random in 0.25 of the ranges around x0, seed {s}": [
        *FEASIBLE, "solver.outer.initial_scatter=0.25", f"solver.outer.seed={s}"] for s in range(3)},
    **{f"feasible random in 0.5 of the ranges around x0, k = 28 (≤ 600 draws, budget 1500), seed {s}": [
        *FEASIBLE, "solver.outer.initial_scatter=0.5", "solver.outer.initial_draws=600", "solver.outer.k=28",
        "solver.outer.budget=1500", f"solver.outer.seed={s}"] for s in range(5)},
    "multi-start, 4 feasible random starts in 0.5 around x0 (seeds 0-3) of 1000": [
        *FEASIBLE, "solver.outer.initial_scatter=0.5", "solver.outer.initial_draws=300", "solver.outer.starts=4",
        "solver.outer.budget=4000"],
}
#: the continuation's stages: the p = q = 2 Complex (PROBLEMS[0]) to convergence, then max-max from its design
CONTINUATION = {"p = q = 2": ["solver.outer.budget=1500"], "max-max": ["solver.outer.budget=1000"]}


def feasible_fraction(path, count: int, scatter: float, seed: int, settings) -> tuple[int, float]:
    """How many of ``count`` designs drawn uniformly in ``scatter`` of each bound range around the file's start
    solve (cold), and the wall time of all the solves."""
    import time

    from iid_pin.nlp.complex import _draw, _scatter_box
    from iid_pin.solve.inner import evaluate

    spec = load_problem(path, overrides=settings)
    o = spec.outer
    by_name = {p.name: p for p in spec.parameters}
    lower, upper, x0 = (np.array([getattr(by_name[n], a) for n in o.parameters]) for a in ("lower", "upper", "value"))
    box = _scatter_box(lower, upper, x0, scatter)
    inner, started = build_inner(spec), time.perf_counter()
    solved = sum(evaluate(inner, o.parameters, x, None, o.criterion, o.term).value is not None
                 for x in _draw(np.random.default_rng(seed), box, count))
    return solved, time.perf_counter() - started


def continuation(intervals, settings, out=sys.stdout) -> list:
    """(b): the p = q = 2 Complex from the file's start, then the max-max Complex from its best design (both
    Box's start, budgets CONTINUATION): the two stages as Variants (the second's label says the total)."""
    first = variants(PROBLEMS[0], {"continuation, stage 1: p = q = 2 Complex": CONTINUATION["p = q = 2"]},
                     intervals, settings, out=out)[0]
    second = variants(PROBLEMS[1], {"continuation, stage 2: max-max Complex from stage 1's design": [
        *_first_vertex(first.outer.design), *CONTINUATION["max-max"]]}, intervals, settings, out=out)[0]
    total = replace(second.outer, evaluations=first.outer.evaluations + second.outer.evaluations,
                    wall_time=first.outer.wall_time + second.outer.wall_time)
    return [first, second, Variant("continuation, both stages", total)]


def global_study(intervals, settings, out=sys.stdout) -> None:
    """The feasible fraction of random designs, then GLOBAL_STUDY and the continuation, against the NLP."""
    path = PROBLEMS[1]
    for scatter in (1.0, 0.5, 0.25):
        solved, seconds = feasible_fraction(path, FRACTION_DRAWS, scatter, 0, settings)
        print(f"uniform designs in {scatter} of the ranges around x0: {solved} of {FRACTION_DRAWS} solve "
              f"({seconds:.0f} s)", file=out, flush=True)
    reference, bounds = single_nlp(path, intervals, settings)
    rows = []
    for label, extra in GLOBAL_STUDY.items():
        rows += variants(path, {label: extra}, intervals, settings, out=out)
        print(variant_table("max-max", reference, bounds, rows[-1:]), file=out, flush=True)
    rows += continuation(intervals, settings, out)
    print(variant_table("max-max", reference, bounds, rows), file=out, flush=True)
    basin_scans(path, intervals, settings, reference.design, rows, out)


#: the NLP's local optimum 0.231710 next to Box seed 0's end (`--basin-study`), to the printed digits
LOCAL_OPTIMUM = {"M_DPtop": 11.97, "alpha_M": -2.310, "pedal_angle_r_A1": 0.335, "pedal_angle_r_A2": 0.222,
                 "pedal_angle_r_A3": 0.081, "pedal_angle_r_B2": -0.421, "pedal_angle_r_B3": -0.164}


def basin_scans(path, intervals, settings, optimum: dict, rows: list, out=sys.stdout) -> None:
    """Line scans of the outer criterion from each row's design to the NLP's optimum and to LOCAL_OPTIMUM."""
    spec = load_problem(path, intervals=intervals, overrides=settings)
    names, inner = spec.outer.parameters, build_inner(spec)
    ends = {"NLP optimum": np.array([optimum[n] for n in names]),
            "NLP local optimum": np.array([LOCAL_OPTIMUM[n] for n in names])}
    print("\n| segment (21 points) | decreasing all the way | largest | criterion along it |\n|---|---|---|---|", file=out)
    for r in rows:
        x = np.array([r.outer.design[n] for n in names])
        for end, y in ends.items():
            print(scan_row(f"{r.label} -> {end}", line_scan(inner, names, x, y)), file=out, flush=True)


#: designs drawn to measure the feasible fraction
FRACTION_DRAWS = 100
#: random designs the max-max NLP starts from, to map its local optima
MULTISTARTS = 20
STUDY_SETTINGS = ["solver.compile=true", "solver.outer.time_limit=900"]

STUDIES = ("max-max", "rf", "basin", "global", "jump")


def run(problems=(), intervals=None, budget=None, overrides=(), study=None, jump_budget=None, time_limit=None) -> None:
    """scripts/compare_complex.py: the comparison of ``problems`` (default PROBLEMS) or one of STUDIES, printed."""
    if study == "jump":
        extra = ([f"solver.outer.budget={jump_budget}"] if jump_budget else []) + \
            ([f"solver.outer.time_limit={time_limit}"] if time_limit else [])
        print(jump_table(compare_jump(JUMP, JUMP_NLP, JUMP_NLP_SETTINGS, [*overrides, *extra], out=sys.stdout)))
        return
    with_budget = [*overrides] + ([f"solver.outer.budget={budget}"] if budget else [])
    if study == "basin":
        basin_study(intervals, [*STUDY_SETTINGS, *overrides])
        return
    if study == "global":
        global_study(intervals, [*STUDY_SETTINGS, *overrides])
        return
    if study in ("max-max", "rf"):       # the NLP's optimum, then the Complex under each setting
        settings = [*STUDY_SETTINGS, *overrides]
        reference, bounds = single_nlp(PROBLEMS[1], intervals, settings)
        runs = variants(PROBLEMS[1], RF_STUDY if study == "rf" else MAX_MAX_STUDY, intervals, settings,
                        out=sys.stdout)
        print(variant_table("max-max", reference, bounds, runs), flush=True)
        if study == "max-max":
            print(multistart_table("max-max", multistart(PROBLEMS[1], MULTISTARTS, 0, intervals, settings)))
        return
    rows = [compare(p, intervals, with_budget, out=sys.stdout) for p in problems or PROBLEMS]
    print(table(rows))
    for c in rows:
        if c.criterion == "max_max":
            gap = inner_gap(PROBLEMS[0], c.single.design, intervals, overrides)
            print(f"\nmax-max of the p = q = 2 sharing at the max-max optimal design: {gap:.6f} "
                  f"(min-max sharing: {c.single.value:.6f})")
