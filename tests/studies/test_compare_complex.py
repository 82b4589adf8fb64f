"""The Complex method against the single NLP on the pedaling problem (problems/pedaling_complex*.toml), small:
6 intervals, the crank-moment law's M_DPtop and alpha_M as the two design parameters (the pedal-angle
coefficients stay free in the inner NLP), a budget of 30 in a box around the optima. The outer minimum over the design of the inner
minimum must be the single NLP's minimum over everything, for p = q = 2 (outer criterion = inner objective)
and max-max (outer max_max over the inner min-max sharing, against the epigraph NLP)."""

from pathlib import Path

import pytest

from iid_pin.base.errors import UserError
from iid_pin.problem.spec import load_problem
from iid_pin.studies import complex_studies
from iid_pin.studies.compare_complex import Side, Variant, compare, multistart_table, variant_table

from tests.paths import ROOT

# a box around both optima (the file's: M_DPtop in ±20 N m, alpha_M in ±pi); the inner NLP optimizes the
# pedal angle too, so it gets the iterations the single NLP needs
SMALL = ['solver.outer.parameters=["M_DPtop", "alpha_M"]', "solver.outer.budget=30", "solver.outer.k=4",
         "solver.outer.value_tol=1e-4", "solver.outer.point_tol=1e-3", "solver.outer.patience=3",
         "parameters.M_DPtop.lower=-5.0", "parameters.M_DPtop.upper=15.0", "parameters.alpha_M.lower=-3.1",
         "parameters.alpha_M.upper=-1.9", "solver.max_iter=200"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pedaling_complex.toml", "pedaling_complex_max_max.toml"])
def test_complex_agrees_with_the_single_nlp(name):
    c = compare(ROOT / "problems" / name, intervals=6, overrides=SMALL)
    assert c.single.status == "Solve_Succeeded"
    assert c.outer.evaluations <= 30
    # the NLP started at the Complex's design never ends above it, and the Complex is within 1 % of the
    # better of the two NLP solves (the max-max NLP from the file's start can stop in a worse local optimum)
    assert c.restart.value <= c.outer.value * (1 + 1e-6), (c.outer.value, c.restart.value)
    assert abs(c.best_gap) < 1e-2, (c.outer.value, c.single.value, c.restart.value, c.outer.status)


@pytest.mark.parametrize("name", ["pedaling_complex.toml", "pedaling_complex_max_max.toml"])
@pytest.mark.parametrize("override, key", [
    ("solver.outer.method=nelder", "solver.outer.method"), ("solver.outer.reflect=1.3", "solver.outer.reflect"),
    ("solver.outer.k=7", "solver.outer.k"), ("solver.outer.budget=0", "solver.outer.budget"),
    ('solver.outer.parameters=["cadence"]', "solver.outer.parameters"),
    ('solver.outer.parameters=["pedal_angle_r_B1"]', "solver.outer.parameters")])
def test_bad_outer_settings_of_the_pedaling_files_are_user_errors(name, override, key):
    """Unknown method or option, k < n + 1 (7 design parameters), a budget <= 0, a design parameter that is
    fixed (cadence; B1, which multiplies sin 0): the outer loop's checks name the key."""
    with pytest.raises(UserError, match=rf"\[{key}\]") as error:
        load_problem(ROOT / "problems" / name, overrides=[override])
    if "B1" in override:       # not "declare it free": B1 is fixed by the series' form
        assert "multiplies sin" in str(error.value) and "free = true" not in str(error.value)


def test_variant_and_multistart_tables_report_gaps_and_basins():
    """The study tables: the relative gap to the NLP and the farthest design parameter (as a fraction of its
    range); the NLP's starts grouped by the optimum they reach, failures counted apart."""
    reference = Side(0.2, {"a": 1.0, "b": 2.0}, 1, 10, 1.0, "Solve_Succeeded")
    run = Variant("seed 1", Side(0.21, {"a": 1.5, "b": 2.1}, 100, 50, 10.0, "Converged"))
    row = variant_table("max-max", reference, {"a": (0.0, 2.0), "b": (0.0, 4.0)}, [run]).splitlines()[-1]
    assert row.split(" | ")[2] == "+5.00e-02" and row.endswith("| 0.250 (a) |")
    starts = [Side(v, {}, 1, 5, 0.5, "s") for v in (0.2288, 0.22880000001, 0.25, float("nan"))]
    lines = multistart_table("max-max", starts).splitlines()
    assert lines[2].startswith("| 0.22880 | 2 |") and lines[3].startswith("| 0.25000 | 1 |")
    assert lines[-1] == "| failed | 1 | – |"


def test_global_study_settings_are_valid_problem_overrides():
    """Every --global-study row loads on the max-max file as a feasible_random start in a box around x0."""
    script = complex_studies
    for label, extra in script.GLOBAL_STUDY.items():
        o = load_problem(ROOT / script.PROBLEMS[1], overrides=[*script.STUDY_SETTINGS, *extra]).outer
        assert o.initial == "feasible_random" and o.initial_scatter < 1 and o.time_limit > 0, label
        assert str(o.initial_scatter) in label and (o.starts > 1) == ("multi-start" in label), label


def test_continuation_starts_the_max_max_complex_from_the_p2_design(monkeypatch):
    """--global-study's continuation: stage 2 (max-max) has stage 1's (p = q = 2) best design as its first
    vertex, and the total counts both stages' evaluations and wall times."""
    script = complex_studies
    design = {"M_DPtop": 4.5, "alpha_M": -2.4, "pedal_angle_r_A1": 0.49, "pedal_angle_r_A2": 0.1,
              "pedal_angle_r_A3": 0.01, "pedal_angle_r_B2": -0.55, "pedal_angle_r_B3": -0.11}
    seen = []

    def fake(path, settings, intervals, overrides, out=None):
        (label, extra), = settings.items()
        seen.append((str(path), extra))
        if len(seen) == 2:
            spec = load_problem(ROOT / path, overrides=extra)
            start = {p.name: p.value for p in spec.parameters}
            assert all(start[n] == pytest.approx(v) for n, v in design.items())
        return [Variant(label, Side(0.18 if len(seen) == 1 else 0.23, design, 100 * len(seen), 1, 10.0 * len(seen),
                                    "Converged"))]

    monkeypatch.setattr(script, "variants", fake)
    first, second, total = script.continuation(None, [])
    assert [p for p, _ in seen] == list(script.PROBLEMS)
    assert (total.outer.evaluations, total.outer.wall_time, total.outer.value) == (300, 30.0, 0.23)
