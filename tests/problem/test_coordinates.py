"""Coordinates that move by a Fourier series, by a prescribed expression, or periodically under
collocation, checked on a pendulum whose answer is known in closed form."""

import math
from pathlib import Path

import numpy as np
import pytest

from iid_pin.cli import main
from iid_pin.problem.build import build_problem
from iid_pin.solve.driver import PreparedProblem, solve_problem
from iid_pin.problem.spec import load_problem

MASS, LENGTH, G = 1.0, 0.5, 9.81
I_CM = 1e-3
I_AXIS = MASS * LENGTH**2 + I_CM
F_NATURAL = math.sqrt(MASS * G * LENGTH / I_AXIS) / (2 * math.pi)

URDF = f"""<?xml version="1.0"?>
<robot name="pendulum">
  <link name="base"/>
  <link name="bob">
    <inertial><origin xyz="0 0 -{LENGTH}"/><mass value="{MASS}"/>
      <inertia ixx="{I_CM}" iyy="{I_CM}" izz="{I_CM}" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="swing" type="revolute"><parent link="base"/><child link="bob"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="100" velocity="100"/></joint>
</robot>
"""


def _problem(tmp_path, coordinates: str, period: float, method: str = "hermite_simpson", extra: str = "") -> Path:
    (tmp_path / "pendulum.urdf").write_text(URDF)
    text = f"""
[model]
urdf = "pendulum.urdf"

[transcription]
method = "{method}"
intervals = 40

[duration]
guess = {period}
min = {period}
max = {period}

[initial]
posture_deg = {{ swing = {math.degrees(0.05)} }}

[forces.drive]
element = "reserve"
joints = ["swing"]
max = 10.0

{coordinates}
{extra}
[solver]
print_every = 1000
"""
    path = tmp_path / "pendulum.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("frequency", [0.4, 1.3])   # below and above resonance (F_NATURAL ≈ 0.70 Hz)
def test_fourier_pendulum_effort_matches_closed_form(tmp_path, frequency):
    """q = A1 + A2 cos ωt + B2 sin ωt with A2 fixed at 0.05 rad: the torque effort is least at A1 = B2 = 0,
    where τ = A2 (m g l − I ω²) cos ωt (small angles), so mean (τ/max)² = A2² (m g l − I ω²)² / 2 / max²."""
    coordinates = f'[coordinates.swing]\nparameterization = "fourier"\nfrequency = {frequency}\nharmonics = 2\n' \
                  f'A = [0.01, 0.05]\nB = [0.0, 0.02]\n'
    spec = load_problem(_problem(tmp_path, coordinates, 1.0 / frequency))
    names = [p.name for p in spec.parameters]
    assert names == ["swing_A1", "swing_A2", "swing_B1", "swing_B2"]
    assert [p.free for p in spec.parameters] == [True, True, False, True]    # B1 multiplies sin(0): inert
    prepared = PreparedProblem(build_problem(spec))
    result = prepared.solve(parameters={"swing_A2": 0.05})
    assert result.converged, result.status
    p = result.parameters.values
    assert abs(p["swing_A1"]) < 1e-6 and abs(p["swing_B2"]) < 1e-6 and p["swing_A2"] == 0.05
    omega = 2 * math.pi * frequency
    expected = 0.05**2 * (MASS * G * LENGTH - I_AXIS * omega**2) ** 2 / 2 / 10.0**2
    assert result.solve.objective == pytest.approx(expected, rel=2e-3)
    # periodic by construction: one period ends where it starts
    np.testing.assert_allclose(result.motion.q[-1], result.motion.q[0], atol=1e-12)
    np.testing.assert_allclose(result.motion.v[-1], result.motion.v[0], atol=1e-10)


@pytest.mark.slow
def test_periodic_collocated_pendulum_swings_freely_at_resonance(tmp_path):
    """Collocated, periodic, released from 0.05 rad at rest over its own period: no torque is needed."""
    period = 1.0 / F_NATURAL
    coordinates = '[coordinates.swing]\nperiodic = true\n'
    extra = '[[constraint]]\nterm = "final_rest"\n'
    result, _ = solve_problem(load_problem(_problem(tmp_path, coordinates, period, extra=extra)), warm_start=False)
    assert result.converged, result.status
    assert result.motion.q[0, 0] == pytest.approx(0.05, abs=1e-9)
    np.testing.assert_allclose([result.motion.q[-1, 0] - result.motion.q[0, 0], result.motion.v[-1, 0] - result.motion.v[0, 0]], 0.0, atol=1e-9)
    assert np.max(np.abs(result.forces.tau_reserve)) < 0.02 * MASS * G * LENGTH * 0.05
    half = np.argmin(np.abs(result.motion.time - period / 2))
    assert result.motion.q[half, 0] == pytest.approx(-0.05, abs=2e-3)


@pytest.mark.slow
def test_periodic_offset_and_prescribed_motion(tmp_path):
    """A prescribed swing needs exactly its inverse-dynamics torque; a periodic offset is met."""
    coordinates = '[coordinates.swing]\nparameterization = "prescribed"\nexpression = "amp*sin(2*pi*t)"\n'
    extra = '[parameters.amp]\nvalue = 0.1\nunit = "rad"\n'
    result, _ = solve_problem(load_problem(_problem(tmp_path, coordinates, 1.0, extra=extra)), warm_start=False)
    assert result.converged
    t = result.motion.time
    np.testing.assert_allclose(result.motion.q[:, 0], 0.1 * np.sin(2 * np.pi * t), atol=1e-12)
    tau = I_AXIS * result.motion.a[:, 0] + MASS * G * LENGTH * np.sin(result.motion.q[:, 0])
    np.testing.assert_allclose(result.forces.tau_reserve[:, 0], tau, atol=1e-8)
    offset = _problem(tmp_path, '[coordinates.swing]\nperiodic = true\noffset = 0.02\n', 1.0)
    shifted, _ = solve_problem(load_problem(offset), warm_start=False)
    assert shifted.converged and shifted.motion.q[-1, 0] - shifted.motion.q[0, 0] == pytest.approx(0.02, abs=1e-9)


@pytest.mark.slow
def test_driven_combination_follows_its_motion(tmp_path):
    """A table that is not a joint drives a combination of joints (here 2 x swing): exactly at the mesh
    nodes; Hermite–Simpson midpoints follow their nodes (to the interpolation error)."""
    coordinates = ('[coordinates.double_swing]\ncombination = { swing = 2.0 }\nparameterization = "prescribed"\n'
                   'expression = "0.1*cos(2*pi*t)"\n')
    result, _ = solve_problem(load_problem(_problem(tmp_path, coordinates, 1.0)), warm_start=False)
    assert result.converged
    target = 0.1 * np.cos(2 * np.pi * result.motion.time)
    np.testing.assert_allclose(2 * result.motion.q[::2, 0], target[::2], atol=1e-8)
    np.testing.assert_allclose(2 * result.motion.q[1::2, 0], target[1::2], atol=2e-4)


@pytest.mark.parametrize("coordinates,key,words", [
    ('[coordinates.swing]\nparameterization = "prescribed"\nexpression = "t"\nperiodic = true\n',
     "coordinates.swing.periodic", "cannot also be periodic"),
    ('[coordinates.swing]\nparameterization = "fourier"\n', "coordinates.swing.frequency", "needs a frequency"),
    ('[coordinates.swng]\nparameterization = "fixed"\nvalue = 0.0\n', "coordinates.swng", "not a joint"),
    ('[coordinates.swing]\nparameterization = "prescribed"\nexpression = "amp*t"\n', "coordinates.swing.expression",
     "amp"),
    ('[coordinates.swing]\nparameterization = "spline"\n', "coordinates.swing.parameterization", "unknown value"),
    ('[coordinates.double]\ncombination = { swing = 2.0 }\nsolve_for = "swang"\nparameterization = "prescribed"\n'
     'expression = "t"\n', "coordinates.double.solve_for", "not a joint of the combination"),
    ('[coordinates.swing]\nparameterization = "prescribed"\nexpression = "t"\nsolve_for = "swing"\n',
     "coordinates.swing.solve_for", "for combinations"),
    ('[coordinates.swing]\nparameterization = "fourier"\nfrequency = 1.0\ncoefficients_of = "other"\n',
     "coordinates.swing.coefficients_of", "not a Fourier coordinate"),
    ('[coordinates.swing]\nparameterization = "fourier"\nfrequency = 1.0\ncoefficients_of = "o"\nharmonics = 2\n',
     "coordinates.swing.harmonics", "belong to 'o'"),
    ('[coordinates.swing]\nparameterization = "prescribed"\nexpression = "t"\nshift = 0.5\n',
     "coordinates.swing.shift", "for Fourier coordinates"),
    ('[coordinates.swing]\nparameterization = "dependent"\n', "coordinates", "1 dependent coordinates (swing) for 0"),
])
def test_bad_coordinates_exit_2_naming_the_key(tmp_path, capsys, coordinates, key, words):
    out = tmp_path / "out.h5"
    code = main(["solve", str(_problem(tmp_path, coordinates, 1.0)), "-o", str(out), "-q"])
    err = capsys.readouterr().err
    assert code == 2 and key in err and words in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.parametrize("coordinates", ['[coordinates.swing]\nparameterization = "bspline"\ncontrol_points = 14\n',
                                         '[coordinates.swing]\n'])
def test_half_swing_at_rest_needs_no_torque_whatever_the_parameterization(tmp_path, coordinates):
    """Released at rest from 0.05 rad and stopped at rest half a natural period later, a pendulum needs no
    torque and arrives at −0.05 rad: a B-spline coordinate inside a Hermite–Simpson problem and the
    collocated one agree."""
    period = 0.5 / F_NATURAL
    path = _problem(tmp_path, coordinates, period, extra='[[constraint]]\nterm = "final_rest"\n')
    result, _ = solve_problem(load_problem(path), warm_start=False)
    assert result.converged, result.status
    assert result.motion.q[0, 0] == pytest.approx(0.05, abs=1e-9)
    assert result.motion.q[-1, 0] == pytest.approx(-0.05, abs=1e-3)
    assert np.max(np.abs(result.forces.tau_reserve)) < 0.05 * MASS * G * LENGTH * 0.05
