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
from iid_pin.model.activation import activation_derivative
from iid_pin.problem.solve import solve_problem
from iid_pin.problem.spec import load_problem

ROOT = Path(__file__).resolve().parents[1]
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


def _problem(tmp_path, muscles: str) -> Path:
    text = (ROOT / "problems" / "svj.toml").read_text().replace("../urdf/", f"{ROOT / 'urdf'}/")
    path = tmp_path / "svj_dynamics.toml"
    path.write_text(text.replace('element = "muscles"\n', 'element = "muscles"\n' + muscles))
    return path


def test_solved_jump_obeys_the_activation_dynamics(tmp_path):
    result, _ = solve_problem(load_problem(_problem(tmp_path, 'activation = "dynamics"\n'), intervals=12,
                                           method="trapezoidal"))
    assert result.converged, result.status
    a, e = result.outputs["muscles_activation"], result.outputs["muscles_excitation"]
    assert a.shape == e.shape == (result.n_nodes, result.n_muscles)
    assert np.all((e > -1e-8) & (e < 1 + 1e-8)) and np.all((a > -1e-8) & (a < 1 + 1e-8))
    np.testing.assert_allclose(result.muscle_force, a * result.muscle_strength, rtol=1e-8, atol=1e-6)
    rate = np.array(activation_derivative(a, e))
    dt = np.diff(result.time)[:, None]
    np.testing.assert_allclose(np.diff(a, axis=0), dt / 2 * (rate[1:] + rate[:-1]), atol=1e-7)
    # no muscle switches on faster than its activation time constant allows
    assert np.all(np.diff(a, axis=0) / dt <= 1.0 / (0.015 * 0.5) + 1e-6)


@pytest.mark.parametrize("muscles,extra,key,words", [
    ('activation = "dynamics"\nactivation_time = -0.01\n', "", "forces.muscles.activation_time", ">= 0.0001"),
    ('activation_time = 0.02\n', "", "forces.muscles.activation_time", 'activation = "dynamics"'),
    ('activation = "dynamic"\n', "", "forces.muscles.activation", "did you mean 'dynamics'"),
    ('', '[[objective]]\nterm = "muscle_effort"\nname = "e2"\nnormalize = "excitation"\n', "objective", "excitation"),
    ('activation = "dynamics"\n', '[[constraint]]\nterm = "activation_dynamics"\n', "constraint", "already"),
])
def test_bad_activation_settings_exit_2(tmp_path, capsys, muscles, extra, key, words):
    path = _problem(tmp_path, muscles)
    path.write_text(path.read_text().replace("[solver]", extra + "\n[solver]"))
    out = tmp_path / "out.h5"
    assert main(["solve", str(path), "-o", str(out), "-q", "--intervals", "4"]) == 2
    err = capsys.readouterr().err
    assert key in err and words in err and "Traceback" not in err
    assert not out.exists()
