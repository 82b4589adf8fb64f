"""The Complex method as the outer loop of a problem: a planar two-link arm whose shoulder swings up while
four monoarticular muscles hold it, with two design parameters (assisting torques at the shoulder and the
elbow). Each evaluation re-solves the inner muscle sharing with the assists fixed; the outer optimum must
equal the single IPOPT NLP with the assists free (smooth criterion) or with the max-max epigraph (the
non-smooth criterion the inner NLP does not contain)."""

import os
import signal

import numpy as np
import pytest

from iid_pin.cli import main
from iid_pin.io.hdf5 import read_result
from iid_pin.solve.driver import solve_problem
from iid_pin.problem.spec import load_problem
from iid_pin.nlp import complex as complex_method
from iid_pin.solve.outer import OuterEvaluator, solve_outer

ARM = """<?xml version="1.0"?>
<robot name="planar_arm">
  <link name="base"/>
  <link name="upper"><inertial><origin xyz="0.15 0 0"/><mass value="2.0"/>
    <inertia ixx="0.01" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="fore"><inertial><origin xyz="0.12 0 0"/><mass value="1.5"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="100" velocity="100"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="0.3 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="100" velocity="100"/></joint>
  <muscles>
    <muscle name="shoulder_up" max_isometric_force="400" optimal_fiber_length="0.1" tendon_slack_length="0.1"
            pennation_angle="0" max_contraction_velocity="10">
      <point link="base" xyz="0 0 0.08"/><point link="upper" xyz="0.10 0 0"/></muscle>
    <muscle name="shoulder_down" max_isometric_force="300" optimal_fiber_length="0.1" tendon_slack_length="0.1"
            pennation_angle="0" max_contraction_velocity="10">
      <point link="base" xyz="0 0 -0.08"/><point link="upper" xyz="0.10 0 0"/></muscle>
    <muscle name="elbow_up" max_isometric_force="300" optimal_fiber_length="0.1" tendon_slack_length="0.1"
            pennation_angle="0" max_contraction_velocity="10">
      <point link="upper" xyz="0.20 0 0.04"/><point link="fore" xyz="0.06 0 0"/></muscle>
    <muscle name="elbow_down" max_isometric_force="200" optimal_fiber_length="0.1" tendon_slack_length="0.1"
            pennation_angle="0" max_contraction_velocity="10">
      <point link="upper" xyz="0.20 0 -0.04"/><point link="fore" xyz="0.06 0 0"/></muscle>
  </muscles>
</robot>
"""

# the assists' bounds reach designs the muscles cannot hold (an infeasible inner problem)
PROBLEM = """
[model]
urdf = "arm.urdf"
fixed_joints = {{ elbow = 0.0 }}
[coordinates.shoulder]
parameterization = "prescribed"
expression = "0.2 + 1.6*t"
[forces.muscles]
element = "muscles"
strength = "constant"
[forces.shoulder_assist]
element = "external_load"
joint = "shoulder"
torque = "assist_shoulder"
[forces.elbow_assist]
element = "external_load"
joint = "elbow"
torque = "assist_elbow"
[parameters.assist_shoulder]
free = true
lower = -20.0
upper = 20.0
value = 0.0
unit = "N m"
[parameters.assist_elbow]
free = true
lower = -5.0
upper = 5.0
value = 0.0
unit = "N m"
[transcription]
method = "trapezoidal"
intervals = 4
[duration]
guess = 0.5
min = 0.5
max = 0.5
[initial]
posture_deg = {{}}
[[objective]]
term = "{inner}"
[solver]
compile = false
{outer}
"""


def _outer(criterion: str, workers: int, extra: str = "") -> str:
    return (f'[solver.outer]\nmethod = "complex"\ncriterion = "{criterion}"\nbudget = 400\nworkers = {workers}\n'
            f'value_tol = 1e-10\npoint_tol = 1e-5\n{extra}')


def _write(tmp_path, inner: str, outer: str = "", name: str = "arm.toml"):
    (tmp_path / "arm.urdf").write_text(ARM)
    path = tmp_path / name
    path.write_text(PROBLEM.format(inner=inner, outer=outer))
    return path


def _single_nlp(tmp_path, inner: str):
    """The same problem with the assists as free variables of one IPOPT NLP."""
    result, _ = solve_problem(load_problem(_write(tmp_path, inner, name="single.toml")), warm_start=False)
    assert result.converged, result.status
    return result


@pytest.mark.slow
def test_outer_max_max_on_dask_equals_the_epigraph_nlp(tmp_path, capsys):
    """Outer max_t max_i f_i/N_i over the effort-sharing solutions (starting vertices on two Dask workers)
    equals the single NLP with the max-max epigraph: the elbow assist sets the optimum (the shoulder
    assist only has to keep its muscles below it, so it is not unique). Designs the muscles cannot hold
    fail inside and are moved towards the centroid; the file holds the whole outer history."""
    single = _single_nlp(tmp_path, "max_max")
    path = _write(tmp_path, "muscle_effort", _outer("max_max", workers=2))
    out = tmp_path / "outer.h5"
    assert main(["solve", str(path), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "on 2 Dask worker processes" in printed and printed.count("  outer ") >= 20
    back = read_result(out)
    h = back.outer
    assert back.solve.solver == "complex" and back.converged and back.status == "Converged"
    assert h.value == pytest.approx(single.solve.objective, rel=1e-5)
    assert back.parameters.values["assist_elbow"] == pytest.approx(single.parameters.values["assist_elbow"], abs=1e-3)
    assert h.value == pytest.approx(np.max(back.forces.muscles.force / back.forces.muscles.strength), rel=1e-12)
    # failed inner solves are implicit-constraint violations: NaN, with the inner status kept
    failed = np.isnan(h.point_values)
    assert failed.any() and all(s != "Solve_Succeeded" for s, bad in zip(h.point_status, failed) if bad)
    k = 4
    assert h.vertices.shape == (back.solve.iterations + 1, k, 2) and h.values.shape == (back.solve.iterations + 1, k)
    assert not np.isnan(h.values).any() and h.evaluations[-1] == len(h.points) <= 400
    np.testing.assert_array_equal(h.vertices[-1].min(axis=0) >= h.lower, True)
    assert back.parameters.free == {"assist_shoulder": True, "assist_elbow": True}

    # the same seed in this process gives the same run: warm starts do not depend on where a batch ran
    here = solve_outer(load_problem(_write(tmp_path, "muscle_effort", _outer("max_max", workers=0),
                                           name="here.toml")))
    np.testing.assert_allclose(here.outer.points, h.points, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_outer_smooth_criterion_equals_the_free_parameter_nlp(tmp_path):
    """With the inner objective as criterion (the seed's p = q = 2 activity), the outer Complex and the NLP
    that optimizes the assists itself find the same design and value."""
    single = _single_nlp(tmp_path, "muscle_activity")
    result = solve_outer(load_problem(_write(tmp_path, "muscle_activity", _outer("objective", workers=0))))
    assert result.converged
    assert result.outer.value == pytest.approx(single.solve.objective, rel=1e-6)
    for name in ("assist_shoulder", "assist_elbow"):
        assert result.parameters.values[name] == pytest.approx(single.parameters.values[name], abs=2e-3)
    assert result.solve.objective == result.outer.value


def test_warm_start_comes_from_the_nearest_design():
    class Outer:
        parameters, criterion, term = ["a", "b"], "objective", None

    evaluator = OuterEvaluator(None, Outer(), np.array([0.0, 0.0]), np.array([100.0, 1.0]))
    assert evaluator.warm_start(np.array([1.0, 0.5])) is None
    evaluator.archive.extend([(np.array([0.0, 0.9]), "near in a"), (np.array([30.0, 0.5]), "near in b")])
    # distances are scaled by the bound ranges: 0.4 in b is farther than 30 in a
    assert evaluator.warm_start(np.array([0.0, 0.5])) == "near in b"


@pytest.mark.slow
def test_interrupted_outer_loop_writes_the_best_vertex(tmp_path, monkeypatch):
    calls = []
    spreads = complex_method.spreads

    def interrupt_at_iteration_3(*args):
        calls.append(1)
        if len(calls) == 4:
            os.kill(os.getpid(), signal.SIGINT)
        return spreads(*args)

    monkeypatch.setattr(complex_method, "spreads", interrupt_at_iteration_3)
    path = _write(tmp_path, "muscle_effort", _outer("max_max", workers=0))
    out = tmp_path / "stopped.h5"
    assert main(["solve", str(path), "-o", str(out), "-q"]) == 1
    back = read_result(out)
    assert back.solve.solver == "complex" and not back.converged and back.status == "Interrupted_By_User"
    assert back.solve.iterations == 3 and back.outer.vertices.shape[0] == 4
    assert back.outer.value == np.nanmin(back.outer.point_values) == back.outer.values[-1].min()


@pytest.mark.parametrize("outer,key,words", [
    (_outer("max_max", 0).replace('"complex"', '"complx"'), "solver.outer.method", "did you mean 'complex'"),
    (_outer("max_max", 0, "patiance = 3\n"), "solver.outer.patiance", "did you mean 'patience'"),
    (_outer("max_max", 0, "k = 2\n"), "solver.outer.k", "at least n + 1 = 3"),
    (_outer("max_max", 0).replace("budget = 400", "budget = 0"), "solver.outer.budget", "must be > 0"),
    (_outer("max_max", 0, 'parameters = ["assist_shoulder", "assist_shouldr"]\n'), "solver.outer.parameters",
     "did you mean 'assist_shoulder'"),
    (_outer("max_max", 0, 'parameters = ["fixed_gain"]\n') + '[parameters.fixed_gain]\nvalue = 1.0\n',
     "solver.outer.parameters", "'fixed_gain' is not a design parameter"),
    (_outer("term", 0, 'term = "muscle_efort"\n'), "solver.outer.term", "did you mean 'muscle_effort'"),
    (_outer("max_max", 0) + "[parameters.no_upper]\nfree = true\nlower = 0.0\n", "parameters.no_upper.upper",
     "needs lower and upper bounds"),
    (_outer("peak", 0), "solver.outer.criterion", "known: max_max, objective, term"),
    (_outer("max_max", 0, "restarts = -1\n"), "solver.outer.restarts", "must be >= 0"),
    (_outer("max_max", 0, "time_limit = 0.0\n"), "solver.outer.time_limit", "must be > 0 s"),
    (_outer("max_max", 0, "randomization = -0.3\n"), "solver.outer.randomization", "must be >= 0.0"),
    (_outer("max_max", 0, 'randomization = "0.3"\n'), "solver.outer.randomization", "must be a number"),
    (_outer("max_max", 0, "forgeting = 0.3\n"), "solver.outer.forgeting", "did you mean 'forgetting'"),
    (_outer("max_max", 0, "forgetting = 11.0\n"), "solver.outer.forgetting", "must be <= 10.0"),
    (_outer("max_max", 0, "restart_scatter = 0.0\n"), "solver.outer.restart_scatter", "must be in (0, 1]"),
    (_outer("max_max", 0, "restart_scatter = 1.5\n"), "solver.outer.restart_scatter", "must be <= 1.0"),
    (_outer("max_max", 0, "starts = 0\n"), "solver.outer.starts", "must be >= 1"),
    (_outer("max_max", 0, "starts = 1.5\n"), "solver.outer.starts", "integer"),
    (_outer("max_max", 0, "starts = 101\n"), "solver.outer.starts", "need a budget of at least 404, got 400"),
    (_outer("max_max", 0, "start = 2\n"), "solver.outer.start", "did you mean 'starts'"),
    (_outer("max_max", 0, 'initial = "feasible"\n'), "solver.outer.initial", "known: box, feasible_random"),
    (_outer("max_max", 0, "initial = 1\n"), "solver.outer.initial", "must be a string"),
    (_outer("max_max", 0, "initial_draws = 50\n"), "solver.outer.initial_draws", 'is for initial = "feasible_random"'),
    (_outer("max_max", 0, 'initial = "feasible_random"\ninitial_draws = 0\n'), "solver.outer.initial_draws",
     "must be >= 1"),
    (_outer("max_max", 0, 'initial = "feasible_random"\ninitial_draws = 2.5\n'), "solver.outer.initial_draws",
     "integer"),
    (_outer("max_max", 0, "initial_scatter = 0.0\n"), "solver.outer.initial_scatter", "must be in (0, 1]"),
    (_outer("max_max", 0, "initial_scatter = 1.5\n"), "solver.outer.initial_scatter", "must be <= 1.0"),
    (_outer("max_max", 0, "initial_scater = 0.5\n"), "solver.outer.initial_scater", "did you mean 'initial_scatter'"),
])
def test_bad_outer_input_exits_2_naming_file_and_key(tmp_path, capsys, outer, key, words):
    path = _write(tmp_path, "muscle_effort", outer)
    out = tmp_path / "out.h5"
    assert main(["solve", str(path), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and f"[{key}]" in err and words in err and "Traceback" not in err
    assert not out.exists()


def _options_handed_to_minimize(spec, monkeypatch):
    """The ComplexOptions solve_outer passes to the Complex method (the run itself stubbed out)."""
    seen = {}

    def stub(fun, lower, upper, x0, options, **_):
        seen["options"] = options
        raise KeyboardInterrupt

    monkeypatch.setattr("iid_pin.solve.outer.minimize", stub)
    with pytest.raises(KeyboardInterrupt):
        solve_outer(spec)
    return seen["options"]


def test_complex_rf_keys_reach_the_method(tmp_path, monkeypatch):
    """[solver.outer] randomization, forgetting and restart_scatter are the Complex method's options (read
    back from the options solve_outer hands to minimize; the run itself is stubbed)."""
    path = _write(tmp_path, "muscle_effort", _outer("max_max", 0, "randomization = 0.3\nforgetting = 0.2\n"
                                                                  "restart_scatter = 0.25\nrestarts = 2\nstarts = 3\n"))
    spec = load_problem(path)
    assert (spec.outer.randomization, spec.outer.forgetting, spec.outer.restart_scatter) == (0.3, 0.2, 0.25)
    o = _options_handed_to_minimize(spec, monkeypatch)
    assert (o.randomization, o.forgetting, o.restart_scatter, o.restarts, o.starts) == (0.3, 0.2, 0.25, 2, 3)
    default = load_problem(_write(tmp_path, "muscle_effort", _outer("max_max", 0), name="plain.toml")).outer
    assert (default.randomization, default.forgetting, default.restart_scatter, default.starts) == (0.0, 0.0, 1.0, 1)


def test_initial_keys_reach_the_method(tmp_path, monkeypatch):
    """[solver.outer] initial, initial_draws and initial_scatter are the Complex method's options (read back
    from the options solve_outer hands to minimize; the run itself is stubbed); the defaults are Box's start."""
    path = _write(tmp_path, "muscle_effort", _outer("max_max", 0, 'initial = "feasible_random"\n'
                                                                  "initial_draws = 40\ninitial_scatter = 0.5\n"))
    spec = load_problem(path)
    o = _options_handed_to_minimize(spec, monkeypatch)
    assert (o.initial, o.initial_draws, o.initial_scatter) == ("feasible_random", 40, 0.5)
    default = load_problem(_write(tmp_path, "muscle_effort", _outer("max_max", 0), name="plain.toml")).outer
    assert (default.initial, default.initial_draws, default.initial_scatter) == ("box", None, 1.0)


@pytest.mark.slow
def test_feasible_random_start_through_the_outer_loop(tmp_path):
    """initial = "feasible_random" on the arm: the first evaluations are the file's values, then the seed's
    uniform draws in the bounds, as drawn, until the k = 4 starting vertices are feasible designs (failed
    draws counted as failed evaluations); the result file stores the draws' limit and the scatter."""
    path = _write(tmp_path, "muscle_effort", _outer("max_max", 0, 'initial = "feasible_random"\ninitial_draws = 30\n'))
    out = tmp_path / "feasible.h5"
    assert main(["solve", str(path), "-o", str(out), "-q"]) == 0
    h = read_result(out).outer
    start = int(h.evaluations[0])
    values = {p.name: p.value for p in load_problem(path).parameters}
    x0 = [values[n] for n in h.parameter_names]
    draws = h.lower + np.random.default_rng(0).random((start - 1, h.lower.size)) * (h.upper - h.lower)
    np.testing.assert_array_equal(h.points[:start], np.vstack([x0, draws]))
    feasible = ~np.isnan(h.point_values[:start])
    assert feasible.sum() == 4 and feasible[-1] and not feasible.all()
    np.testing.assert_array_equal(h.vertices[0], h.points[:start][feasible])
    assert (h.options["initial_draws"], h.options["initial_scatter"]) == (30.0, 1.0)
