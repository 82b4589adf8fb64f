"""The seed's jump as a Complex-method problem (problems/svj_complex.toml): the joints' B-spline control
points as design parameters. The file without its outer table must be svj.toml's B-spline NLP, the inner
problem at that NLP's control points must give its height, and bad design splines are user errors. Small:
20 intervals (the files: 50)."""

from pathlib import Path

import numpy as np
import pytest

from iid_pin.base.errors import UserError
from iid_pin.problem.build import build_problem
from iid_pin.solve.driver import solve_problem
from iid_pin.problem.spec import load_problem
from iid_pin.problem.spline_design import control_names
from iid_pin.studies.compare_complex import single_nlp
from iid_pin.studies.jump_comparison import fitted_design, inner_at

from tests.paths import ROOT

JUMP = ROOT / "problems" / "svj_complex.toml"
SMALL = ["transcription.intervals=20", "solver.max_iter=300"]      # inner solves: 100 (at 50 intervals)


def test_control_points_are_the_design_with_the_start_at_rest_and_held():
    spec = load_problem(JUMP)
    by_name = {p.name: p for p in spec.parameters}
    knee = next(c for c in spec.coordinates if c.name == "knee_angle")
    assert control_names(knee)[:4] == ["knee_angle_c1"] * 3 + ["knee_angle_c4"]
    # [initial] holds the knee and the heel at the start: their first control point is fixed there
    assert not by_name["knee_angle_c1"].free and by_name["knee_angle_c1"].value == pytest.approx(np.radians(-90))
    assert by_name["ankle_angle_c1"].free and by_name["ankle_angle_c1"].lower == pytest.approx(np.radians(-40))
    assert len(spec.outer.parameters) == 9 + 10 + 9 + 10 + 10
    assert "knee_angle_c2" not in by_name and "knee_angle_c1" not in spec.outer.parameters


@pytest.mark.slow
def test_the_file_as_one_nlp_is_svj_bspline_and_the_inner_problem_gives_its_height():
    """svj_complex.toml with its control points free is svj.toml under the B-spline transcription with 12
    control points (same optimum); fixing them at that optimum, the inner problem (forces, floor reaction,
    push-off time) must find the same push-off time and height."""
    nlp_spec = load_problem(ROOT / "problems" / "svj.toml", overrides=[
        *SMALL, "transcription.method=bspline", "transcription.control_points=12",
        "forces.muscles.activation=bound", "objective.duration.weight=0.005"])   # the seed's (bound-form) jump
    nlp, _ = solve_problem(nlp_spec)
    assert nlp.converged
    same, _ = single_nlp(JUMP, overrides=SMALL)
    height = nlp.solve.objective_terms["jump_height"]
    assert same.status == "Solve_Succeeded" and same.value == pytest.approx(height, rel=1e-6)
    check = inner_at(load_problem(JUMP, overrides=SMALL), fitted_design(nlp, load_problem(JUMP, overrides=SMALL)))
    assert check.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert check.value == pytest.approx(height, rel=1e-6)
    assert check.summary["push_off_time"] == pytest.approx(nlp.summary.values["push_off_time"], rel=1e-5)


@pytest.mark.slow
def test_the_first_vertex_is_a_feasible_design():
    """Box's method needs one feasible vertex: the file's guesses must solve the inner problem (50 intervals)."""
    spec = load_problem(JUMP)
    by_name = {p.name: p for p in spec.parameters}
    design = {n: by_name[n].value for n in spec.outer.parameters}
    start = inner_at(spec, design)
    assert start.status == "Solve_Succeeded", start.status
    assert 0.0 < -start.value < 1.0 and start.summary["push_off_time"] == pytest.approx(0.15, abs=1e-6)


@pytest.mark.parametrize("override, key, words", [
    ("coordinates.knee_angle.bounds=[0.5, 0.1]", "coordinates.knee_angle.bounds", "must be < upper"),
    ("coordinates.knee_angle.guess=[0.0, 1.0]", "coordinates.knee_angle.guess", "list of 12 finite numbers"),
    ("coordinates.ankle_angle.guess=[0.1, 0.2, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]",
     "coordinates.ankle_angle.guess", "ties the first 3 control points"),
    ("coordinates.knee_angle.guess=[-1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0]",
     "coordinates.knee_angle.guess", "must be the held initial posture"),
    ("coordinates.knee_angle.design=false", "coordinates.knee_angle.start_at_rest", "add design = true"),
    ("coordinates.knee_angle.order=2", "coordinates.knee_angle.start_at_rest", "use order >= 3"),
])
def test_bad_design_splines_are_user_errors(override, key, words):
    with pytest.raises(UserError, match=rf"\[{key}\].*{words}"):
        load_problem(JUMP, overrides=[override])


def test_design_spline_without_bounds_is_a_user_error(tmp_path):
    text = JUMP.read_text().replace("bounds = [-2.09439510239, 0.174532925199]\n", "", 1)
    path = tmp_path / "svj_complex.toml"
    path.write_text(text.replace('"../urdf/svj.urdf"', repr(str(ROOT / "urdf" / "svj.urdf")).replace("'", '"')))
    with pytest.raises(UserError, match=r"\[coordinates.knee_angle.bounds\] design control points need bounds"):
        load_problem(path)


def test_bounds_beyond_the_joint_or_the_heel_are_user_errors():
    for override, words in (("coordinates.knee_angle.bounds=[-2.5, 0.1]", "URDF limits"),
                            ("coordinates.root_pitch.bounds=[-0.1, 0.5]", "a force element")):
        with pytest.raises(UserError, match=words):
            build_problem(load_problem(JUMP, overrides=[*SMALL, override]))
