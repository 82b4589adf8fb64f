"""The cyclist's shoe, cleat and pedal (iid_pin/builders/cyclist.py BikeFit): where the spindle sits under the
foot, the pedal body's mass and inertia in the model, and the saddle re-fitted around the taller foot."""

import math

import numpy as np
import pinocchio as pin
import pytest

from iid_pin.base.errors import UserError
from iid_pin.builders.cyclist import BikeFit, build_cyclist_urdf
from iid_pin.model.loading import load_human

from tests.builders.test_cyclist import GAIT, close_leg

BARE = BikeFit(sole_thickness=0.0, cleat_stack=0.0, cleat_setback=0.0, pedal_mass=0.0, pedal_inertia=(0.0, 0.0, 0.0))
SHOD = BikeFit(sole_thickness=0.010, cleat_stack=0.0158, cleat_setback=0.005, pedal_mass=0.124,
               pedal_inertia=(8.8e-5, 5.5e-5, 1.34e-4))


def _model(fit: BikeFit, tmp_path) -> pin.Model:
    tmp_path.mkdir(exist_ok=True)
    path = tmp_path / "cyclist.urdf"
    path.write_text(build_cyclist_urdf(GAIT, fit))
    return load_human(path).pin_model


def _cleat_in_ankle(model: pin.Model, side: str = "r") -> np.ndarray:
    """The cleat frame (on the spindle axis) in the ankle joint's frame, at the neutral posture."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    ankle = data.oMi[model.getJointId(f"ankle_angle_{side}")]
    return ankle.actInv(data.oMf[model.getFrameId(f"cleat_{side}")]).translation


def test_spindle_below_the_ball_of_the_foot_by_sole_and_stack(tmp_path):
    """The spindle axis is the bare sole point below the metatarsal heads moved down by sole + cleat stack and
    back by the setback, both legs; the spindle-to-ankle distance grows accordingly."""
    bare, shod = _model(BARE, tmp_path / "bare"), _model(SHOD, tmp_path / "shod")
    for side in "rl":
        before, after = _cleat_in_ankle(bare, side), _cleat_in_ankle(shod, side)
        np.testing.assert_allclose(after - before, [-0.005, 0.0, -0.0258], atol=1e-9)
    before, after = _cleat_in_ankle(bare), _cleat_in_ankle(shod)
    # the bare sole below the 2D_gait mtp centre: 12.3 cm ahead of and 7.1 cm below the ankle at this size
    assert before[[0, 2]] == pytest.approx([0.1230, -0.0714], abs=1e-4)
    assert float(np.hypot(after[0], after[2])) == pytest.approx(math.hypot(0.1180, -0.0972), abs=1e-4)


def test_pedal_body_mass_and_inertia_in_the_model(tmp_path):
    """Each pedal body carries its mass and inertia with the centre of mass on the spindle axis; the crank stays
    massless; the rider's mass is unchanged."""
    model = _model(SHOD, tmp_path)
    for side in "rl":
        inertia = model.inertias[model.getJointId(f"pedal_{side}")]
        assert inertia.mass == pytest.approx(0.124, rel=1e-9)
        np.testing.assert_allclose(inertia.lever, 0.0, atol=1e-12)
        np.testing.assert_allclose(np.diag(inertia.inertia), [8.8e-5, 5.5e-5, 1.34e-4], rtol=1e-9)
    assert model.inertias[model.getJointId("crank")].mass == 0.0
    rider = sum(model.inertias[j].mass for j in range(1, model.njoints)) + model.inertias[0].mass
    assert rider == pytest.approx(69.8 + 2 * 0.124, rel=1e-9)


def test_saddle_refitted_around_the_shod_foot(tmp_path):
    """The saddle height still flexes the knee 30° at bottom dead centre with the spindle lower under the foot."""
    model = _model(SHOD, tmp_path)
    q = close_leg(model, math.pi, math.radians(20.0))
    assert q[model.joints[model.getJointId("knee_angle_r")].idx_q] == pytest.approx(-math.radians(30.0), abs=1e-9)


def test_shoe_and_pedal_values_are_checked():
    for key, fit in (("cleat_stack", BikeFit(cleat_stack=0.2)), ("pedal_mass", BikeFit(pedal_mass=-0.1)),
                     ("pedal_inertia", BikeFit(pedal_inertia=(0.0, -1.0, 0.0)))):
        with pytest.raises(UserError) as exc:
            build_cyclist_urdf(GAIT, fit)
        assert exc.value.key == key
