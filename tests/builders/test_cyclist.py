"""The pedaling model (urdf/cyclist.urdf): build, size, bike, saddle geometry and muscles, checked with
numeric Pinocchio and against the jumpers' 2D_gait muscles."""

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from iid_pin.base.errors import UserError
from iid_pin.builders.cyclist import BikeFit, build_cyclist_urdf
from iid_pin.model.urdf_compare import urdf_differences
from iid_pin.model.loading import link_pose_numeric, load_human
from iid_pin.model.muscles import path_length

from tests.paths import ROOT

URDF = ROOT / "urdf"
GAIT = URDF / "sources" / "2D_gait.osim"
REFERENCE = (1.7059, 62.0)          # the jumpers' 2D_gait reference size (svj.urdf <iid_reference>)
LEG = ("hip_flexion", "knee_angle", "ankle_angle")


@pytest.fixture(scope="module")
def cyclist():
    return load_human(URDF / "cyclist.urdf")


def _posture(model, values: dict) -> np.ndarray:
    q = pin.neutral(model)
    for name, value in values.items():
        q[model.joints[model.getJointId(name)].idx_q] = value
    return q


def close_leg(model, crank: float, pedal_angle: float, side: str = "r", start=(1.2, -1.2, -0.2)) -> np.ndarray:
    """The posture with the crank at ``crank`` and the pedal at ``pedal_angle`` (to the horizontal) whose
    ``side`` leg holds the cleat on the spindle with the foot along the pedal: Newton on numeric Pinocchio."""
    data = model.createData()
    joints = [model.getJointId(f"{j}_{side}") for j in LEG]
    cleat, pedal = model.getFrameId(f"cleat_{side}"), model.getFrameId(f"pedal_body_{side}")
    q = _posture(model, {"crank": crank, f"pedal_{side}": pedal_angle - crank,
                         **{f"{j}_{side}": x for j, x in zip(LEG, start)}})
    for _ in range(50):
        pin.framesForwardKinematics(model, data, q)
        gap = data.oMf[cleat].translation - data.oMf[pedal].translation
        turn = pin.log3(data.oMf[pedal].rotation.T @ data.oMf[cleat].rotation)
        residual = np.array([gap[0], gap[2], turn[1]])
        if np.abs(residual).max() < 1e-13:
            return q
        pin.computeJointJacobians(model, data, q)
        jac = pin.getFrameJacobian(model, data, cleat, pin.LOCAL_WORLD_ALIGNED)
        step = np.linalg.solve(jac[[0, 2, 4]][:, [model.joints[j].idx_v for j in joints]], residual)
        for j, dx in zip(joints, step):
            q[model.joints[j].idx_q] -= dx
    raise AssertionError("the leg does not reach the pedal")


def test_cyclist_regenerates_identically():
    assert urdf_differences(build_cyclist_urdf(GAIT), (URDF / "cyclist.urdf").read_text(), abs_=1e-9) == [], \
        "cyclist.urdf differs from a fresh build: rerun scripts/build_models.py"


def test_rider_size_bike_and_joints(cyclist):
    model = cyclist.pin_model
    # the file's 10 significant digits; the rider's 69.8 kg and the two pedals (environment bodies, not in the
    # problems' body weight)
    assert cyclist.total_mass == pytest.approx(69.8 + 2 * 0.124, rel=1e-9)
    assert not cyclist.reference          # built at the rider's size: not scaled at load time
    names = cyclist.joint_names()
    assert sorted(names) == sorted(["crank", "pedal_r", "pedal_l"] + [f"{j}_{s}" for s in "rl" for j in LEG])
    assert model.inertias[model.getJointId("crank")].mass == 0.0      # massless crank, pedals of 0.124 kg
    for joint in ("pedal_r", "pedal_l"):
        assert model.inertias[model.getJointId(joint)].mass == pytest.approx(0.124, rel=1e-9)
    data = model.createData()
    for crank in (0.0, 1.0, 2.5):
        pin.forwardKinematics(model, data, _posture(model, {"crank": crank}))
        right = data.oMi[model.getJointId("pedal_r")].translation
        left = data.oMi[model.getJointId("pedal_l")].translation
        np.testing.assert_allclose(right[[0, 2]], 0.170 * np.array([math.sin(crank), math.cos(crank)]), atol=1e-12)
        np.testing.assert_allclose(left[[0, 2]], -right[[0, 2]], atol=1e-12)   # arms half a turn apart
    # muscles: 9 per leg, one leg's 2D_gait force scaled by mass^(2/3)
    assert len(cyclist.muscles) == 18
    force = {m.name: m.max_isometric_force for m in cyclist.muscles}
    assert force["vasti_r"] == pytest.approx(5000.0 * (69.8 / 62.0) ** (2 / 3), rel=1e-9)
    assert force["soleus_l"] == pytest.approx(5137.0 * (69.8 / 62.0) ** (2 / 3), rel=1e-9)


def test_default_saddle_flexes_the_knee_30_degrees_at_bottom_dead_centre(cyclist):
    """With the pedal 20° toe down at BDC (the builder's assumption) the knee is flexed 30°; the hip sits on
    the 73° seat-tube line."""
    model = cyclist.pin_model
    q = close_leg(model, math.pi, math.radians(20.0))
    assert q[model.joints[model.getJointId("knee_angle_r")].idx_q] == pytest.approx(-math.radians(30.0), abs=1e-9)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    hip = data.oMi[model.getJointId("hip_flexion_r")].translation
    assert math.degrees(math.atan2(hip[2], -hip[0])) == pytest.approx(73.0, abs=1e-9)
    # the left leg mirrors the right half a turn later
    q_left = close_leg(model, 0.0, math.radians(20.0), "l")
    assert q_left[model.joints[model.getJointId("knee_angle_l")].idx_q] == pytest.approx(-math.radians(30.0), abs=1e-9)


def test_muscle_paths_are_the_jumpers_per_leg(cyclist):
    """At the same hip, knee and ankle angles each leg's muscles have the lengths of svj.urdf's (built from the
    same 2D_gait muscles with the same path approximations), scaled by the height ratio."""
    svj = load_human(URDF / "svj.urdf")
    scale = 1.766 / svj.reference["height"]
    posture = {"hip_flexion": 1.1, "knee_angle": -1.3, "ankle_angle": -0.2}
    q_svj = _posture(svj.pin_model, posture)
    lengths_svj = {m.name: float(path_length(m, link_pose_numeric(svj.pin_model, svj.pin_model.createData(), q_svj)))
                   for m in svj.muscles}
    model = cyclist.pin_model
    q = _posture(model, {f"{j}_{s}": v for s in "rl" for j, v in posture.items()})
    pose = link_pose_numeric(model, model.createData(), q)
    for m in cyclist.muscles:
        assert float(path_length(m, pose)) == pytest.approx(scale * lengths_svj[m.name[:-2]], rel=1e-9), m.name


def test_bike_fit_values_are_checked():
    with pytest.raises(UserError) as exc:
        build_cyclist_urdf(GAIT, BikeFit(crank_length=0.5))
    assert exc.value.key == "crank_length"
    with pytest.raises(UserError) as exc:
        build_cyclist_urdf(GAIT, BikeFit(hip_distance=1.15))
    assert exc.value.key == "hip_distance" and "cannot reach the pedal" in str(exc.value)
    # a lower saddle flexes the knee more at bottom dead centre
    text = build_cyclist_urdf(GAIT, BikeFit(knee_flexion_bdc_deg=35.0))
    assert "knee 35 deg flexed at BDC" in text
