"""Pedaling (problems/pedaling.toml, condition LP, p = q = 2) on a coarse mesh: the solved revolution re-checked
with numeric Pinocchio — loops closed at every point, the crank moment of the pedal forces equal to the seed's
law, the condition's power, the Fourier pedal angle, inverse dynamics — and the summary and the HDF5 outputs."""

import io
import math
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from iid_pin.cli import main
from iid_pin.io.hdf5 import read_result

from tests.paths import ROOT

PROBLEM = ROOT / "problems" / "pedaling.toml"
INTERVALS = 10
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
SIDES = ("r", "l")


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    out = tmp_path_factory.mktemp("pedaling") / "lp.h5"
    printed = io.StringIO()
    with redirect_stdout(printed):
        code = main(["solve", str(PROBLEM), "--intervals", str(INTERVALS), "--no-compile", "-o", str(out)])
    model = pin.buildModelFromUrdf(str(ROOT / "urdf" / "cyclist.urdf"))
    return code, printed.getvalue(), read_result(out), model


def _law(result) -> np.ndarray:
    """The seed's crank moment M(t) = M_offset + (M_offset − M_DPtop) sin(4πf t + α_M), M_offset = P/(2πf)."""
    p = result.parameters.values
    f = p["cadence"] / 60.0
    offset = p["power"] / (2 * math.pi * f)
    return offset + (offset - p["M_DPtop"]) * np.sin(4 * math.pi * f * result.motion.time + p["alpha_M"])


def _series(result, t) -> np.ndarray:
    p = result.parameters.values
    w = 2 * math.pi * p["cadence"] / 60.0
    return sum(p[f"pedal_angle_r_A{i + 1}"] * np.cos(i * w * t) + p[f"pedal_angle_r_B{i + 1}"] * np.sin(i * w * t)
               for i in range(3))


def _simpson_mean(time, values) -> float:
    h = np.diff(time[::2])
    return float(np.sum(h / 6 * (values[0:-1:2] + 4 * values[1::2] + values[2::2])) / (time[-1] - time[0]))


@pytest.mark.slow
def test_solves_and_prints_the_pedaling_summary(solved):
    code, printed, result, _ = solved
    assert code == 0 and result.converged, result.status
    for label in ("cadence", "mean crank power", "peak crank moment", "at crank angle", "pedal-angle range",
                  "criterion", "iterations", "wall time", "knee flexion at BDC"):
        assert label in printed, label
    s = result.summary.values
    assert s["cadence"] == pytest.approx(94.7, rel=1e-9)
    assert s["criterion"] == pytest.approx(result.solve.objective)
    assert 25.0 <= s["knee_flexion_bdc"] <= 35.0
    assert 45.0 < s["peak_after_tdc"] < 135.0          # the peak lies in a downstroke
    assert s["right_leg_work_share"] == pytest.approx(0.5, abs=1e-3)


@pytest.mark.slow
def test_feet_stay_on_the_pedals_at_every_point(solved):
    """Position residual of both loops ≤ 1e-6 m (and rad) at every point, midpoints included."""
    _, _, result, model = solved
    data = model.createData()
    worst = 0.0
    for q in result.motion.q:
        pin.framesForwardKinematics(model, data, q)
        for s in SIDES:
            cleat, pedal = data.oMf[model.getFrameId(f"cleat_{s}")], data.oMf[model.getFrameId(f"pedal_body_{s}")]
            gap = cleat.translation - pedal.translation
            turn = pin.log3(pedal.rotation.T @ cleat.rotation)[1]
            worst = max(worst, abs(gap[0]), abs(gap[2]), abs(turn))
    assert worst <= 1e-6, worst


@pytest.mark.slow
def test_crank_moment_of_the_pedal_forces_follows_the_law_and_gives_the_power(solved):
    """r × F of both pedal forces about the bottom bracket (positions from Pinocchio, the foot's force on each
    pedal = − the pedal's force on the foot) equals the law at every point; its mean power is the condition's."""
    _, _, result, model = solved
    data = model.createData()
    moment = np.zeros(len(result.motion.time))
    for k, q in enumerate(result.motion.q):
        pin.forwardKinematics(model, data, q)
        for s in SIDES:
            arm = data.oMi[model.getJointId(f"pedal_{s}")].translation - data.oMi[model.getJointId("crank")].translation
            force = -result.outputs.values[f"pedal_{s}_force_on_b"][k]
            moment[k] += arm[2] * force[0] - arm[0] * force[2]     # y component of arm × force
    np.testing.assert_allclose(moment, _law(result), atol=1e-6 * 240)
    # the loops' generalized force on the crank also carries the foot's moment on each pedal about its spindle,
    # which only turns the pedal's inertia (< 0.01 N m)
    on_pedals = sum(result.outputs.values[f"pedal_{s}_moment_on_b"][:, 1] for s in SIDES)
    assert np.max(np.abs(on_pedals)) < 0.01
    np.testing.assert_allclose(result.outputs.values["crank_moment"], moment - on_pedals, atol=1e-9)
    velocity = result.motion.v[:, result.motion.joint("crank")]
    np.testing.assert_allclose(velocity, 2 * math.pi * 94.7 / 60, rtol=1e-12)
    power = _simpson_mean(result.motion.time, moment * velocity)
    assert power == pytest.approx(239.5, rel=5e-3)
    assert result.summary.values["mean_crank_power"] == pytest.approx(239.5, rel=5e-3)
    # tangential pedal forces times the crank length make the same moment
    tangential = result.outputs.values["pedal_force_tangential"].sum(axis=1)
    np.testing.assert_allclose(0.170 * tangential, moment, atol=1e-6 * 240)


@pytest.mark.slow
def test_pedal_angle_is_the_fourier_series_left_half_a_revolution_later(solved):
    _, _, result, _ = solved
    t = result.motion.time
    T = t[-1]
    crank = result.motion.q[:, result.motion.joint("crank")]
    right = crank + result.motion.q[:, result.motion.joint("pedal_r")]
    left = crank + result.motion.q[:, result.motion.joint("pedal_l")]
    np.testing.assert_allclose(right, _series(result, t), atol=1e-10)
    np.testing.assert_allclose(left, _series(result, t + T / 2), atol=1e-10)
    np.testing.assert_allclose(result.outputs.values["pedal_angle"], np.degrees(np.stack([right, left], axis=1)), atol=1e-9)
    assert result.parameters.values["pedal_angle_r_B1"] == 0.0


@pytest.mark.slow
def test_joint_torques_recheck_against_pinocchio_rnea(solved):
    """pin.rnea(q, v, a) = Σ_i r_i f_i + loop wrenches through Pinocchio's frame Jacobians + the drivetrain's −M
    on the crank, at every third point: muscles, loops and the law together are the whole dynamics."""
    _, _, result, model = solved
    data = model.createData()
    law = _law(result)
    crank = model.joints[model.getJointId("crank")].idx_v
    for k in range(0, len(result.motion.time), 3):
        q, v, a = result.motion.q[k], result.motion.v[k], result.motion.a[k]
        tau = result.forces.muscles.moment_arm[k].T @ result.forces.muscles.force[k]
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        for s in SIDES:
            wrench = np.concatenate([result.outputs.values[f"pedal_{s}_force_on_b"][k],
                                     result.outputs.values[f"pedal_{s}_moment_on_b"][k]])
            j_foot = pin.getFrameJacobian(model, data, model.getFrameId(f"cleat_{s}"), LWA)
            j_pedal = pin.getFrameJacobian(model, data, model.getFrameId(f"pedal_body_{s}"), LWA)
            tau = tau + (j_foot - j_pedal).T @ wrench
        tau[crank] -= law[k]
        rnea = pin.rnea(model, data, q, v, a)
        np.testing.assert_allclose(rnea, tau, atol=1e-6 * 685.0)
        np.testing.assert_allclose(result.forces.tau_muscle[k] + result.forces.tau_contact[k], rnea, atol=1e-8 * 685.0)
        # the pedals are free on their spindles: the foot's moment about y only turns the pedal's inertia
        for s in SIDES:
            joint = model.getJointId(f"pedal_{s}")
            turn = a[crank] + a[model.joints[joint].idx_v]
            inertia = model.inertias[joint].inertia[1, 1]
            assert inertia > 0.0
            assert result.outputs.values[f"pedal_{s}_moment_on_b"][k][1] == pytest.approx(-inertia * turn, abs=1e-6)


@pytest.mark.slow
def test_legs_share_the_work_half_a_revolution_apart(solved):
    """The problem is the same with the legs swapped half a revolution later, and so is its optimum: the left
    leg's muscle forces are the right leg's shifted by T/2."""
    _, _, result, _ = solved
    names = result.forces.muscles.names
    right = [i for i, n in enumerate(names) if n.endswith("_r")]
    left = [names.index(names[i][:-2] + "_l") for i in right]
    half = INTERVALS                     # Hermite–Simpson: 2N + 1 points, half a revolution = N points
    f = result.forces.muscles.force
    np.testing.assert_allclose(f[half:, left], f[:half + 1, right], atol=1e-3 * f.max())


@pytest.mark.slow
def test_hdf5_holds_the_pedaling_outputs_with_units(solved):
    _, _, result, _ = solved
    n = len(result.motion.time)
    expected = {"crank_angle": ("deg", (n,)), "pedal_angle": ("deg", (n, 2)), "crank_moment": ("N m", (n,)),
                "crank_power": ("W", (n,)), "pedal_force_normal": ("N", (n, 2)), "pedal_force_tangential": ("N", (n, 2)),
                "joint_angles": ("deg", (n, 6)), "muscles_activation": ("1", (n, 18))}
    for name, (unit, shape) in expected.items():
        assert result.outputs.units[name] == unit and result.outputs.values[name].shape == shape, name
    assert result.outputs.labels["pedal_force_normal"] == ["right", "left"]
    assert result.forces.muscles.force.shape == (n, 18) and len(result.forces.muscles.names) == 18
    activation = result.outputs.values["muscles_activation"]
    np.testing.assert_allclose(activation, result.forces.muscles.force / result.forces.muscles.strength, atol=1e-9)
    assert activation.max() <= 1.0 + 1e-6


@pytest.mark.slow
def test_max_max_criterion_in_the_same_nlp(tmp_path):
    """The seed's max-max criterion (an epigraph variable s with f_i/N_i <= s): at the optimum s is the largest
    f/N over the revolution and the muscles, and the crank moment still follows the law."""
    text = PROBLEM.read_text().replace('term = "muscle_activity"\np = 2\nq = 2', 'term = "max_max"')
    text = text.replace('urdf = "../urdf/cyclist.urdf"', f'urdf = "{ROOT / "urdf" / "cyclist.urdf"}"')
    assert 'term = "max_max"' in text
    path = tmp_path / "max_max.toml"
    path.write_text(text)
    out = tmp_path / "max_max.h5"
    assert main(["solve", str(path), "--intervals", "6", "--no-compile", "-q", "-o", str(out)]) == 0
    result = read_result(out)
    peak = result.outputs.values["muscles_activation"].max()
    assert result.solve.objective == pytest.approx(peak, abs=1e-6)
    on_pedals = sum(result.outputs.values[f"pedal_{s}_moment_on_b"][:, 1] for s in SIDES)   # turns the pedals' inertia
    np.testing.assert_allclose(result.outputs.values["crank_moment"], _law(result) - on_pedals, atol=1e-6 * 240)


@pytest.mark.slow
def test_bike_fit_from_the_problem_file_moves_the_bottom_bracket(tmp_path, solved):
    """[model] joint_origins: a bottom bracket 1.5 cm lower (the saddle 1.5 cm higher above it) straightens the knee
    at bottom dead centre, and the feet stay on the pedals of the moved crank."""
    out = tmp_path / "high_saddle.h5"
    code = main(["solve", str(PROBLEM), "--intervals", str(INTERVALS), "--no-compile", "-q", "-o", str(out),
                 "--set", "model.joint_origins.crank=[0.0, 0.0, -0.015]"])
    assert code == 0
    high, base = read_result(out), solved[2]
    assert high.summary.values["knee_flexion_bdc"] < base.summary.values["knee_flexion_bdc"] - 3.0
    model = pin.buildModelFromUrdf(str(ROOT / "urdf" / "cyclist.urdf"))
    crank = model.getJointId("crank")
    model.jointPlacements[crank] = pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.015]))
    data = model.createData()
    for q in high.motion.q:
        pin.framesForwardKinematics(model, data, q)
        for s in SIDES:
            gap = data.oMf[model.getFrameId(f"cleat_{s}")].translation - data.oMf[model.getFrameId(f"pedal_body_{s}")].translation
            assert abs(gap[0]) <= 1e-6 and abs(gap[2]) <= 1e-6


@pytest.mark.parametrize("setting,words", [
    ("model.joint_origins.knee_angle_r=[0.0, 0.0, 0.0]", "is a joint of the person"),
    ("model.joint_origins.cranck=[0.0, 0.0, 0.0]", "did you mean 'crank'"),
    ("model.joint_origins.crank=[0.0, 0.0]", "three numbers"),
])
def test_bad_joint_origins_exit_2(tmp_path, capsys, setting, words):
    out = tmp_path / "bad.h5"
    assert main(["solve", str(PROBLEM), "--intervals", "4", "--no-compile", "-q", "-o", str(out), "--set", setting]) == 2
    err = capsys.readouterr().err
    assert "model.joint_origins" in err and words in err and "Traceback" not in err
    assert not out.exists()
