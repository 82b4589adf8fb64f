"""The take-off analysis (iid_pin/tasks/jump/takeoff.py) on urdf/svj.urdf: the COM split against finite
differences, the muscle operating point at optimal length, the balanced COM height of the knee study."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from iid_pin.model.loading import load_human
from iid_pin.tasks.jump.takeoff import balanced_height, com_split, muscle_state

from tests.paths import ROOT

# the bundled SVJ's take-off (docs/mesh_convergence.md): root_x, root_z, root_pitch, ankle, knee, hip, lumbar
Q = np.array([0.0, 0.0, 0.754, -0.524, -0.433, 0.356, -0.044])
V = np.array([0.0, 0.0, 12.1, -23.3, 22.6, -16.8, -1.2])


@pytest.fixture(scope="module")
def svj():
    return load_human(ROOT / "urdf" / "svj.urdf")


def test_com_split_adds_up_and_its_velocity_term_is_the_jacobian_rate(svj):
    model = svj.pin_model
    a = np.array([0.0, 0.0, 700.0, -1200.0, 800.0, -400.0, -150.0])
    s = com_split(model, Q, V, a)
    assert s["velocity_share"].sum() == pytest.approx(s["vz"], abs=1e-12)
    data = model.createData()
    h = 1e-6
    jac = [pin.jacobianCenterOfMass(model, data, Q + s * h * V)[2].copy() for s in (1.0, -1.0)]
    rate = (jac[0] - jac[1]) / (2 * h)
    assert s["by_velocity"] == pytest.approx(float(rate @ V), rel=1e-6)
    assert s["by_acceleration"] == pytest.approx(float(s["leverage"] @ a), rel=1e-12)


def test_muscle_at_optimal_length_and_rest_has_unit_multipliers(svj):
    rows = len(svj.muscles)
    length = np.array([[m.tendon_slack_length + m.optimal_fiber_length * math.cos(m.pennation_angle)
                        for m in svj.muscles]])
    result = SimpleNamespace(forces=SimpleNamespace(muscles=SimpleNamespace(length=length)),
                             outputs=SimpleNamespace(values={"muscles_lengthening_velocity": np.zeros((1, rows)),
                                                             "muscles_activation": np.full((1, rows), 0.5)}))
    for row in muscle_state(result, svj):
        assert row["l_norm"] == pytest.approx(1.0, abs=1e-9)
        assert row["f_V"] == pytest.approx(1.0, abs=1e-6) and row["activation"] == 0.5
        assert row["f_L"] == pytest.approx(1.0, abs=1e-3)


def test_balanced_com_height_is_flat_in_the_knee_near_extension(svj):
    """The COM held over the toe: its highest position moves by < 1 cm between the knee straight and 25 deg
    flexed (1.045 and 1.039 m; the maximum, 1.047 m, near 8 deg), and drops 2 cm by 35 deg."""
    model, data = svj.pin_model, svj.pin_model.createData()
    heights = {}
    for knee in (0.0, -10.0, -25.0, -35.0):
        height, angles = balanced_height(svj, math.radians(knee))
        q = pin.neutral(model)
        names = svj.joint_names()
        q[names.index("knee_angle")] = math.radians(knee)
        for n, deg in angles.items():
            i = names.index(n)
            q[i] = math.radians(deg)
            assert model.lowerPositionLimit[i] - 1e-9 <= q[i] <= model.upperPositionLimit[i] + 1e-9
        com = pin.centerOfMass(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        assert com[0] == pytest.approx(data.oMf[model.getFrameId("toe")].translation[0], abs=1e-6)
        assert com[2] == pytest.approx(height, abs=1e-9)
        heights[knee] = height
    assert heights[0.0] == pytest.approx(1.0454, abs=5e-4) and heights[-25.0] == pytest.approx(1.0389, abs=5e-4)
    assert heights[-10.0] > heights[0.0] > heights[-25.0] > heights[-35.0] + 0.01
