"""Dependent coordinates (loops held at the position level at every point) and combinations solved for one of
their joints, on the arm holding a crank handle, checked against numeric Pinocchio."""

import math

import numpy as np
import pinocchio as pin
import pytest

from iid_pin.cli import main
from iid_pin.solve.driver import solve_problem
from iid_pin.problem.spec import load_problem
from tests.elements.test_elements import _constraint_dynamics, _pin_loop, arm_and_crank, arm_and_crank_urdf

OMEGA = 3.0     # rad/s of the prescribed crank

ARM_ON_CRANK = f"""
[model]
urdf = "arm.urdf"
environment = ["crank_arm", "handle"]
[forces.grip]
element = "loop_closure"
frame_a = "handle"
frame_b = "hand"
components = ["x", "z"]
level = "position"
[forces.damper]
element = "external_load"
joint = "crank"
torque = "-0.37*v"
[forces.arm]
element = "reserve"
joints = ["shoulder", "elbow"]
max = 100.0
[coordinates.crank]
parameterization = "prescribed"
expression = "0.9 + {OMEGA}*t"
[coordinates.shoulder]
parameterization = "dependent"
[coordinates.elbow]
parameterization = "dependent"
[transcription]
method = "hermite_simpson"
intervals = 8
[duration]
guess = 0.5
min = 0.5
max = 0.5
[initial]
posture_deg = {{ shoulder = 30.0, elbow = -70.0 }}
[solver]
compile = false
print_every = 1000
"""


def _write(tmp_path, text: str):
    (tmp_path / "arm.urdf").write_text(arm_and_crank_urdf())
    path = tmp_path / "arm.toml"
    path.write_text(text)
    return path


@pytest.mark.slow
def test_dependent_arm_closes_the_loop_at_every_point_and_matches_constraint_dynamics(tmp_path):
    """The crank turns at a given speed, the arm follows it (dependent shoulder and elbow): the hand stays on
    the handle to solver precision at every point, midpoints included (no drift), and at every point
    Pinocchio's constraint dynamics fed the solved torques gives the solved accelerations and hand force."""
    result, _ = solve_problem(load_problem(_write(tmp_path, ARM_ON_CRANK)), warm_start=False)
    assert result.converged, result.status
    model = arm_and_crank()
    data = model.createData()
    crank = result.motion.joint("crank")
    np.testing.assert_allclose(result.motion.q[:, crank], 0.9 + OMEGA * result.motion.time, atol=1e-12)
    hand, handle = model.getFrameId("hand"), model.getFrameId("handle")
    contact = _pin_loop(model, "handle", "hand", pin.ContactType.CONTACT_3D)
    worst_gap = worst_a = worst_f = 0.0
    for k in range(len(result.motion.time)):
        q, v = result.motion.q[k], result.motion.v[k]
        pin.framesForwardKinematics(model, data, q)
        gap = data.oMf[hand].translation - data.oMf[handle].translation
        worst_gap = max(worst_gap, abs(gap[0]), abs(gap[2]))
        tau = result.forces.tau_reserve[k].copy()
        tau[crank] += -0.37 * v[crank]
        a_pin, f_pin = _constraint_dynamics(model, contact, q, v, tau)
        worst_a = max(worst_a, np.abs(a_pin - result.motion.a[k]).max())
        worst_f = max(worst_f, np.abs(f_pin[[0, 2]] - result.outputs.values["grip_force_on_b"][k][[0, 2]]).max())
    assert worst_gap < 1e-9, worst_gap
    assert np.abs(result.outputs.values["grip_drift"]).max() < 1e-9
    assert worst_a < 1e-5 and worst_f < 1e-5, (worst_a, worst_f)
    # the dependent velocities are the time derivatives of the dependent positions (Simpson's rule over
    # each interval integrates v to the change in q to O(h^5))
    for j in (result.motion.joint("shoulder"), result.motion.joint("elbow")):
        h = np.diff(result.motion.time[::2])
        simpson = h / 6 * (result.motion.v[0:-1:2, j] + 4 * result.motion.v[1::2, j] + result.motion.v[2::2, j])
        np.testing.assert_allclose(np.diff(result.motion.q[::2, j]), simpson, atol=2e-5)


@pytest.mark.parametrize("change,words", [
    (('[coordinates.elbow]\nparameterization = "dependent"\n', ""), "1 dependent coordinates"),
    (('level = "position"', 'level = "acceleration"'), "2 dependent coordinates (shoulder, elbow) for 0"),
    (('parameterization = "dependent"', 'parameterization = "collocated"'), "0 dependent coordinates (none) for 2"),
])
def test_dependent_coordinates_must_match_the_held_components(tmp_path, capsys, change, words):
    """One dependent coordinate for two held components, or dependent coordinates without a position-level
    loop: exit 2 naming [coordinates], nothing written."""
    text = ARM_ON_CRANK.replace(*change)
    out = tmp_path / "out.h5"
    code = main(["solve", str(_write(tmp_path, text)), "-o", str(out), "-q"])
    err = capsys.readouterr().err
    assert code == 2 and "[coordinates]" in err and words in err and "Traceback" not in err, err
    assert not out.exists()


@pytest.mark.slow
def test_a_combination_solved_for_one_joint_holds_at_every_point(tmp_path):
    """The hand's angle to the world (shoulder + elbow) follows a Fourier series exactly, midpoints included,
    through the elbow (solve_for), while the shoulder is collocated."""
    text = f"""
[model]
urdf = "arm.urdf"
fixed_joints = {{ crank = 0.0 }}
[forces.arm]
element = "reserve"
joints = ["shoulder", "elbow", "crank"]
max = 100.0
[coordinates.hand_angle]
combination = {{ shoulder = 1.0, elbow = 1.0 }}
solve_for = "elbow"
parameterization = "fourier"
frequency = 2.0
harmonics = 2
A = [-0.5, 0.2]
B = [0.0, 0.1]
[coordinates.shoulder]
periodic = true
[transcription]
method = "hermite_simpson"
intervals = 10
[duration]
guess = 0.5
min = 0.5
max = 0.5
[initial]
posture_deg = {{ shoulder = 20.0 }}
free = ["shoulder"]
[solver]
compile = false
print_every = 1000
"""
    result, _ = solve_problem(load_problem(_write(tmp_path, text)), warm_start=False)
    assert result.converged, result.status
    p = result.parameters.values
    t = result.motion.time
    series = p["hand_angle_A1"] + p["hand_angle_A2"] * np.cos(2 * math.pi * 2.0 * t) \
        + p["hand_angle_B2"] * np.sin(2 * math.pi * 2.0 * t)
    shoulder, elbow = result.motion.joint("shoulder"), result.motion.joint("elbow")
    np.testing.assert_allclose(result.motion.q[:, shoulder] + result.motion.q[:, elbow], series, atol=1e-12)
    omega = 2 * math.pi * 2.0
    rate = -p["hand_angle_A2"] * omega * np.sin(omega * t) + p["hand_angle_B2"] * omega * np.cos(omega * t)
    np.testing.assert_allclose(result.motion.v[:, shoulder] + result.motion.v[:, elbow], rate, atol=1e-10)
