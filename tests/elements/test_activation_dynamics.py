"""Excitation-driven activation dynamics (muscles element, ``activation = "dynamics"``): the derivative
equals OpenSim's DeGrooteFregly2016Muscle, and a solved jump obeys it between every pair of points."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from iid_pin.cli import main
from iid_pin.model.activation import activation_derivative, excitation_from_rate, increases_with_excitation
from iid_pin.solve.driver import solve_problem
from iid_pin.problem.spec import load_problem

from tests.paths import ROOT

PAIRS = ((0.01, 1.0), (0.5, 0.9), (0.9, 0.01), (0.3, 0.3), (0.2, 0.05), (0.7, 0.75), (0.05, 0.0))

# OpenSim's bundled CasADi clashes with ours in one process: the oracle runs in a subprocess.
ORACLE = """
import json, sys
import opensim as osim
smoothing, pairs = float(sys.argv[1]), json.loads(sys.argv[2])
model = osim.Model()
body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1))
model.addBody(body)
model.addJoint(osim.SliderJoint("j", model.getGround(), body))
m = osim.DeGrooteFregly2016Muscle()
m.setName("m"); m.set_max_isometric_force(100); m.set_optimal_fiber_length(0.1); m.set_tendon_slack_length(0.1)
m.set_activation_dynamics_smoothing(smoothing)
m.addNewPathPoint("o", model.getGround(), osim.Vec3(0)); m.addNewPathPoint("i", body, osim.Vec3(0.2, 0, 0))
model.addForce(m)
state = model.initSystem()
out = []
for a, e in pairs:
    m.setActivation(state, a)
    model.realizeVelocity(state)
    model.setControls(state, osim.Vector(1, e))
    model.realizeAcceleration(state)
    out.append(m.getStateVariableDerivativeValue(state, "activation"))
print(json.dumps(out))
"""


@pytest.mark.skipif(importlib.util.find_spec("opensim") is None, reason="opensim is not installed")
@pytest.mark.parametrize("smoothing", [10.0, 0.1])
def test_activation_derivative_matches_opensim(smoothing):
    proc = subprocess.run([sys.executable, "-c", ORACLE, str(smoothing), json.dumps(PAIRS)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    theirs = json.loads(proc.stdout.strip().splitlines()[-1])
    ours = [float(activation_derivative(a, e, smoothing=smoothing)) for a, e in PAIRS]
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-12)


def test_time_constants_at_the_extremes():
    """Full excitation from rest rises at 1/(τ_a/2); switching off from full activation falls at 2/τ_d."""
    assert float(activation_derivative(0.0, 1.0)) == pytest.approx(1.0 / (0.015 * 0.5), rel=1e-6)
    assert float(activation_derivative(1.0, 0.0)) == pytest.approx(-2.0 / 0.060, rel=1e-6)
    assert float(activation_derivative(0.4, 0.4)) == 0.0


@pytest.mark.parametrize("smoothing", [0.1, 1.0, 10.0])
def test_excitation_is_read_back_from_the_rate(smoothing):
    """The inverse of da/dt(a, e) in e, as the eliminated form reads excitations back."""
    grid = np.linspace(0.0, 1.0, 41)
    a, e = (x.ravel() for x in np.meshgrid(grid, grid))
    rate = np.array(activation_derivative(a, e, 0.015, 0.06, smoothing)).ravel()
    back = np.array(excitation_from_rate(a, rate, 0.015, 0.06, smoothing)).ravel()
    np.testing.assert_allclose(back, e, atol=1e-10)
    # a rate no excitation reaches is clipped to the nearest end
    assert float(excitation_from_rate(0.5, 1e4)) == 1.0 and float(excitation_from_rate(0.5, -1e4)) == 0.0


def test_rate_increases_with_excitation_only_for_a_smooth_switch():
    """Where da/dt grows with e, 0 <= e <= 1 is da/dt between its values at e = 0 and 1 (the eliminated form)."""
    assert increases_with_excitation(0.015, 0.060, 10.0) and increases_with_excitation(0.015, 0.060, 0.1)
    assert not increases_with_excitation(0.015, 0.060, 30.0)
    grid = np.linspace(0.0, 1.0, 201)
    a, e = (x.ravel() for x in np.meshgrid(grid, grid))
    rate = np.array(activation_derivative(a, e, 0.015, 0.060, 30.0)).ravel()
    assert np.any(rate < np.array(activation_derivative(a, 0.0 * a, 0.015, 0.060, 30.0)).ravel() - 1e-3)


def _problem(tmp_path, muscles: str) -> Path:
    text = (ROOT / "problems" / "svj.toml").read_text().replace("../urdf/", f"{ROOT / 'urdf'}/")
    text = text.replace('\nactivation = "dynamics"\n', "\n")     # each test says which activation it wants
    text = text.replace('\nexcitation = "eliminated"\n', "\n")
    path = tmp_path / "svj_dynamics.toml"
    path.write_text(text.replace('element = "muscles"\n', 'element = "muscles"\n' + muscles))
    return path


@pytest.fixture(scope="module")
def jumps_both_forms(tmp_path_factory):
    """SVJ (trapezoidal, 12 intervals) with excitations eliminated, then as controls started from the first's
    solution: the jump has several local optima, and which one a cold solve finds moves with the last digits of
    the model, so "the same optimum" is asked of the second form at the first one's solution."""
    specs = {form: load_problem(_problem(tmp_path_factory.mktemp(form),
                                         f'activation = "dynamics"\nexcitation = "{form}"\n'),
                                intervals=12, method="trapezoidal") for form in ("variable", "eliminated")}
    eliminated = solve_problem(specs["eliminated"])
    return {"eliminated": eliminated, "variable": solve_problem(specs["variable"], guess=eliminated[1].guess())}


@pytest.mark.slow
def test_eliminated_excitations_reach_the_same_optimum(jumps_both_forms):
    (variable, prepared_v), (eliminated, prepared_e) = jumps_both_forms["variable"], jumps_both_forms["eliminated"]
    assert variable.converged and eliminated.converged
    assert prepared_e.built.nlp["x"].numel() == prepared_v.built.nlp["x"].numel() - 12 * variable.n_nodes   # no excitations
    assert eliminated.solve.objective == pytest.approx(variable.solve.objective, rel=1e-6)
    # the same objective to 1e-6; the muscle sharing is flat near the optimum (6e-3 measured at one node and muscle)
    np.testing.assert_allclose(eliminated.outputs.values["muscles_activation"],
                               variable.outputs.values["muscles_activation"], atol=1e-2)
    # (the take-off node's excitation barely matters to the jump: the last trapezoidal interval releases it)
    np.testing.assert_allclose(eliminated.outputs.values["muscles_excitation"][:-1],
                               variable.outputs.values["muscles_excitation"][:-1], atol=5e-3)
    np.testing.assert_allclose(eliminated.motion.q, variable.motion.q, atol=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("form", ["variable", "eliminated"])
def test_solved_jump_obeys_the_activation_dynamics(jumps_both_forms, form):
    result, _ = jumps_both_forms[form]
    assert result.converged, result.status
    a, e = result.outputs.values["muscles_activation"], result.outputs.values["muscles_excitation"]
    assert a.shape == e.shape == (result.n_nodes, result.forces.muscles.count)
    assert np.all((e > -1e-8) & (e < 1 + 1e-8)) and np.all((a > -1e-8) & (a < 1 + 1e-8))
    np.testing.assert_allclose(result.forces.muscles.force, a * result.forces.muscles.strength, rtol=1e-8, atol=1e-6)
    rate = np.array(activation_derivative(a, e))
    dt = np.diff(result.motion.time)[:, None]
    np.testing.assert_allclose(np.diff(a, axis=0), dt / 2 * (rate[1:] + rate[:-1]), atol=1e-7)
    # no muscle switches on faster than its activation time constant allows
    assert np.all(np.diff(a, axis=0) / dt <= 1.0 / (0.015 * 0.5) + 1e-6)
    # the trapezoidal rule keeps the take-off release: the last interval uses a(T - h) (collocation.py)
    h = result.motion.time[-1] - result.motion.time[-2]
    np.testing.assert_allclose(result.motion.v[-1] - result.motion.v[-2], h * result.motion.a[-2], atol=1e-7)


@pytest.mark.slow
def test_hermite_simpson_takeoff_with_continuous_forces_is_not_an_instant(tmp_path):
    """With activation dynamics the forces are continuous: the last Hermite–Simpson interval integrates
    a(T) itself (Simpson's rule over node, midpoint, node) and the floor lets go at T with the real dynamics."""
    result, _ = solve_problem(load_problem(_problem(tmp_path, 'activation = "dynamics"\n'), intervals=10,
                                           method="hermite_simpson"))
    assert result.converged, result.status
    t, v, a = result.motion.time, result.motion.v, result.motion.a          # nodes and midpoints: ..., k, k + 1/2, k + 1
    h = t[-1] - t[-3]
    np.testing.assert_allclose(v[-1] - v[-3], h / 6 * (a[-3] + 4 * a[-2] + a[-1]), atol=1e-7)
    assert abs(result.forces.contacts.force[-1, 0, 2]) < 1e-6 * result.summary.values["body_weight"]


@pytest.mark.parametrize("muscles,extra,key,words", [
    ('activation = "dynamics"\nactivation_time = -0.01\n', "", "forces.muscles.activation_time", ">= 0.0001"),
    ('activation_time = 0.02\n', "", "forces.muscles.activation_time", 'activation = "dynamics"'),
    ('activation = "dynamic"\n', "", "forces.muscles.activation", "did you mean 'dynamics'"),
    ('', '[[objective]]\nterm = "muscle_effort"\nname = "e2"\nnormalize = "excitation"\n', "objective", "excitation"),
    ('activation = "dynamics"\n', '[[constraint]]\nterm = "activation_dynamics"\n', "constraint", "already"),
    ('activation = "dynamics"\nexcitation = "eliminated"\n',
     '[[objective]]\nterm = "muscle_effort"\nname = "e2"\nnormalize = "excitation"\n', "objective",
     'excitation = "variable"'),
    ('activation = "dynamics"\nexcitation = "eliminate"\n', "", "forces.muscles.excitation", "did you mean 'eliminated'"),
    ('activation = "dynamics"\nexcitation = "eliminated"\nsmoothing = 50\n', "", "forces.muscles.excitation",
     "does not increase with the excitation"),
])
def test_bad_activation_settings_exit_2(tmp_path, capsys, muscles, extra, key, words):
    path = _problem(tmp_path, muscles)
    path.write_text(path.read_text().replace("[solver]", extra + "\n[solver]"))
    out = tmp_path / "out.h5"
    assert main(["solve", str(path), "-o", str(out), "-q", "--intervals", "4"]) == 2
    err = capsys.readouterr().err
    assert key in err and words in err and "Traceback" not in err
    assert not out.exists()


EQUILIBRIUM_ORACLE = """
import json, sys
import opensim as osim
p, cases = json.loads(sys.argv[1]), json.loads(sys.argv[2])
model = osim.Model()
body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1))
model.addBody(body)
model.addJoint(osim.SliderJoint("j", model.getGround(), body))
m = osim.DeGrooteFregly2016Muscle()
m.setName("m"); m.set_max_isometric_force(p["F"]); m.set_optimal_fiber_length(p["lopt"])
m.set_tendon_slack_length(p["lts"]); m.set_pennation_angle_at_optimal(p["alpha"])
m.set_max_contraction_velocity(p["vmax"]); m.set_tendon_strain_at_one_norm_force(p["strain"])
m.set_ignore_tendon_compliance(False)
m.addNewPathPoint("o", model.getGround(), osim.Vec3(0)); m.addNewPathPoint("i", body, osim.Vec3(0.2, 0, 0))
model.addForce(m)
model.initSystem()
print(json.dumps({"residual": [m.calcEquilibriumResidual(*c) for c in cases],
                  "tendon": [m.calcTendonForceMultiplier(x) for x in p["tendon_lengths"]]}))
"""


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("opensim") is None, reason="opensim is not installed")
@pytest.mark.parametrize("strain", [0.049, 0.1])
def test_compliant_equilibrium_matches_opensim(strain):
    """Fibre–tendon equilibrium residual (implicit form, F̃_T state, its rate control) and the tendon curve
    against OpenSim's DeGrooteFregly2016Muscle, for the jumper's muscles at random states."""
    from iid_pin.model.loading import load_human
    from iid_pin.model.muscles import equilibrium_residual, tendon_force_length

    rng = np.random.default_rng(3)
    lengths = [0.98, 1.0, 1.01, 1.0 + strain, 1.07]
    for m in load_human(ROOT / "urdf" / "svj.urdf").muscles[:6]:
        cases = [[m.tendon_slack_length * 1.02 + m.optimal_fiber_length * rng.uniform(0.6, 1.3),
                  rng.uniform(-0.5, 0.5), rng.uniform(0.05, 1.0), rng.uniform(0.05, 1.2), rng.uniform(-5, 5)]
                 for _ in range(5)]
        p = {"F": m.max_isometric_force, "lopt": m.optimal_fiber_length, "lts": m.tendon_slack_length,
             "alpha": m.pennation_angle, "vmax": m.max_contraction_velocity, "strain": strain,
             "tendon_lengths": lengths}
        proc = subprocess.run([sys.executable, "-c", EQUILIBRIUM_ORACLE, json.dumps(p), json.dumps(cases)],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr[-2000:]
        theirs = json.loads(proc.stdout.strip().splitlines()[-1])
        ours = [float(equilibrium_residual(m, *c[:2], c[2], c[3], c[4], strain)) for c in cases]
        np.testing.assert_allclose(ours, theirs["residual"], atol=1e-9)
        np.testing.assert_allclose([float(tendon_force_length(x, strain)) for x in lengths], theirs["tendon"],
                                   atol=1e-12)


@pytest.mark.slow
def test_compliant_tendons_in_a_solved_jump(tmp_path):
    """With compliant soleus, gastrocnemius and vasti the fibre plus tendon span the path, the tendon carries
    the muscle force, and the fibres shorten slower than the musculotendon units at push-off."""
    from iid_pin.model.muscles import DG_TENDON, tendon_stiffness

    muscles = 'activation = "dynamics"\ncompliant_tendon = ["soleus", "gastroc", "vasti"]\n'
    result, prepared = solve_problem(load_problem(_problem(tmp_path, muscles), intervals=12, method="trapezoidal"))
    built = prepared.built
    assert result.converged, result.status
    names = result.outputs.labels["muscles_tendon_force"]       # in the model's order
    assert sorted(names) == ["gastroc", "soleus", "vasti"]
    tendon = result.outputs.values["muscles_tendon_force"]
    cols = [result.forces.muscles.index(n) for n in names]
    np.testing.assert_allclose(tendon, result.forces.muscles.force[:, cols], rtol=1e-9)
    c1, c2, c3 = DG_TENDON
    model = {m.name: m for m in built.human.muscles}
    for k, name in enumerate(names):
        m = model[name]
        ft = tendon[:, k] / m.max_isometric_force
        l_tendon = m.tendon_slack_length * (np.log((ft + c3) / c1) / tendon_stiffness() + c2)
        fiber = result.outputs.values["muscles_fiber_length"][:, cols[k]]   # every muscle's fibre, in the model's order
        width = m.optimal_fiber_length * np.sin(m.pennation_angle)
        np.testing.assert_allclose(l_tendon + np.sqrt(fiber**2 - width**2), result.forces.muscles.length[:, cols[k]],
                                   atol=1e-9)
    # held statically at the start (static_start keeps the states steady): the fibre is at rest too
    assert abs(result.outputs.values["muscles_fiber_velocity"][0]).max() < 1e-8
    # the elastic tendon takes up part of the shortening: mean fibre speed below the unit's during push-off
    vasti = result.forces.muscles.index("vasti")
    unit = result.outputs.values["muscles_lengthening_velocity"][:, vasti]
    fiber_speed = result.outputs.values["muscles_fiber_velocity"][:, vasti]
    assert np.mean(np.abs(fiber_speed)) < np.mean(np.abs(unit))


@pytest.mark.parametrize("muscles,key,words", [
    ('activation = "dynamics"\ncompliant_tendon = ["soleus", "gastrocnemius"]\n', "forces.muscles.compliant_tendon",
     "did you mean 'gastroc'"),
    ('compliant_tendon = true\n', "forces.muscles.compliant_tendon", 'need activation = "dynamics"'),
    ('activation = "dynamics"\ncompliant_tendon = true\ntendon_strain = 0.0\n', "forces.muscles.tendon_strain",
     ">= 0.001"),
])
def test_bad_tendon_settings_exit_2(tmp_path, capsys, muscles, key, words):
    out = tmp_path / "out.h5"
    assert main(["solve", str(_problem(tmp_path, muscles)), "-o", str(out), "-q", "--intervals", "4"]) == 2
    err = capsys.readouterr().err
    assert key in err and words in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.parametrize("activation, scheme, explicit", [("dynamics", "free", None), ("bound", "linear", None),
                                                           ("dynamics", "linear", "linear")])
def test_auto_midpoint_accelerations_follow_the_force_model(activation, scheme, explicit):
    """midpoint_acceleration = "auto" (the default): with activation dynamics every muscle force follows from
    the state, so a midpoint's acceleration is its own variable (2N+1 of them); bound-form forces may jump at
    each point, so the accelerations are tied to the nodes (N+1). An explicit setting wins."""
    from iid_pin.problem.build import build_problem

    overrides = [f"forces.muscles.activation={activation!r}".replace("'", '"')]
    if explicit:
        overrides.append(f'transcription.midpoint_acceleration="{explicit}"')
    built = build_problem(load_problem(ROOT / "problems" / "svj.toml", intervals=4, overrides=overrides))
    a = next(p for p in built.nlp["x"].primitives() if p.name() == "a")
    assert a.shape[1] == {"free": 2 * 4 + 1, "linear": 4 + 1}[scheme]


@pytest.mark.slow
def test_the_midpoint_scheme_as_solved_is_in_the_result_file(tmp_path, capsys):
    """What "auto" chose is written to /solver/midpoint_acceleration and printed."""
    from iid_pin.io.hdf5 import read_result

    out = tmp_path / "svj.h5"
    assert main(["solve", str(ROOT / "problems" / "svj.toml"), "-o", str(out), "--intervals", "6",
                 "--set", 'forces.muscles.activation="bound"']) == 0
    assert read_result(out).solve.midpoint_acceleration == "linear"
    assert "hermite_simpson, 6 intervals (linear midpoint accelerations)" in capsys.readouterr().out
