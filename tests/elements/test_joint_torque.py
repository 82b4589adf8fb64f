"""The joint-torque element: Anderson et al. (2007)'s strength surface, the model's signs, a torque-driven jump
and bad input."""

import math
import subprocess
import sys

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from iid_pin.base.errors import UserError
from iid_pin.base.toml_reader import Table
from iid_pin.elements import ELEMENTS
from iid_pin.elements.base import PointInputs
from iid_pin.elements.joint_torque import ANDERSON_2007, Surface, strength
from iid_pin.elements.model_context import ModelContext
from iid_pin.model.symbolic import SymbolicDynamics

from tests.paths import ROOT

WEIGHT_HEIGHT = 62.0 * 9.81 * 1.706


def _chain_urdf() -> str:
    link = '<link name="{0}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ' \
           'ixz="0" iyz="0"/></inertial></link>'
    joint = '<joint name="{0}" type="revolute"><parent link="{1}"/><child link="{2}"/><origin xyz="0 0 0.3"/>' \
            '<axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="0" velocity="10"/></joint>'
    parts = ['<link name="world"/>', link.format("a"), link.format("b"), link.format("c"), link.format("d"),
             joint.format("hip_flexion", "world", "a"), joint.format("knee_angle", "a", "b"),
             joint.format("ankle_angle", "b", "c"), joint.format("elbow", "c", "d")]
    return f'<?xml version="1.0"?><robot name="chain">{"".join(parts)}</robot>'


def _element(table, tmp_path):
    model = pin.buildModelFromXML(_chain_urdf())
    context = ModelContext(SymbolicDynamics(model), list(model.names)[1:], (), 62.0 * 9.81, 9.81,
                           np.zeros(model.nv), tmp_path / "problem.toml")
    t = Table(dict(table), tmp_path / "problem.toml", "forces.x")
    settings = ELEMENTS["joint_torque"].read(t)
    t.finish()
    return ELEMENTS["joint_torque"].build("x", settings, context, "forces.x")


def _evaluate(element, q, v, u):
    nv = len(q)
    qs, vs = ca.SX.sym("q", nv), ca.SX.sym("v", nv)
    us = ca.SX.sym("u", 2 * len(element.joints))
    c = element.point(PointInputs(qs, vs, ca.SX.sym("a", nv), ca.SX.sym("t"), {}, None), {"u": us})
    f = ca.Function("f", [qs, vs, us], [c.generalized_force, c.outputs[1].expr, c.rows[0].expr])
    return [np.array(x).ravel() for x in f(q, v, u)]


def _anderson(c, theta, omega):
    """Anderson et al. 2007's Eqs. 2-3, written out from the paper's form (N m per N m of weight × height)."""
    c1, c2, c3, c4, c5, c6 = c
    angle = c1 * math.cos(c2 * (theta - c3))
    if omega >= 0:
        return angle * (2 * c4 * c5 + omega * (c5 - 3 * c4)) / (2 * c4 * c5 + omega * (2 * c5 - 4 * c4))
    return angle * (1 - c6 * omega) * (2 * c4 * c5 - omega * (c5 - 3 * c4)) / (2 * c4 * c5 - omega * (2 * c5 - 4 * c4))


@pytest.mark.parametrize("key, theta, omega", [
    (("knee", "extension", "male", "18-25"), 1.133, 0.0),        # the peak: c1 m g h
    (("knee", "extension", "male", "18-25"), 1.571, 2.0),
    (("knee", "extension", "male", "18-25"), 0.8, -1.0),
    (("hip", "extension", "male", "18-25"), 1.2, 3.0),
    (("ankle", "extension", "female", "55-65"), 0.2, 1.5),
    (("ankle", "flexion", "male", "18-25"), -0.3, -0.5),
])
def test_surface_matches_the_published_equation(key, theta, omega):
    c = ANDERSON_2007[key]
    s = Surface(c[0] * WEIGHT_HEIGHT, *c[1:], sign=1.0, direction=1.0)
    got = float(strength(s, theta, omega, smoothing=1e-6))
    assert got == pytest.approx(_anderson(c, theta, omega) * WEIGHT_HEIGHT, rel=1e-5)


def test_table_values_and_defining_points():
    """Spot values of Table 3 (young men), and c4, c5 as the speeds of 75 % and 50 % of the isometric torque."""
    assert ANDERSON_2007[("knee", "extension", "male", "18-25")] == (0.163, 1.258, 1.133, 1.517, 3.952, 0.095)
    assert ANDERSON_2007[("hip", "flexion", "male", "18-25")][:3] == (0.113, 0.738, -0.214)
    assert len(ANDERSON_2007) == 36
    c = ANDERSON_2007[("knee", "extension", "male", "18-25")]
    s = Surface(1.0, 0.0, 0.0, *c[3:], sign=1.0, direction=1.0)
    assert float(strength(s, 0.0, c[3], 1e-6)) == pytest.approx(0.75, rel=1e-5)
    assert float(strength(s, 0.0, c[4], 1e-6)) == pytest.approx(0.50, rel=1e-5)


def test_signs_follow_the_opensim_coordinates(tmp_path):
    """Knee flexion < 0: its extension torque is the positive generalized force, concentric while q̇ > 0; hip and
    ankle: flexion / dorsiflexion positive. Lumped legs: scale doubles the torque."""
    e = _element({"height": 1.706, "scale": 2.0, "joints": ["hip_flexion", "knee_angle", "ankle_angle"]}, tmp_path)
    q = np.array([1.0, -1.571, 0.3, 0.0])
    force, limits, _ = _evaluate(e, q, np.zeros(4), np.array([0, 1, 1, 0, 0, 1.0]))
    peak = {k: ANDERSON_2007[(k[0], k[1], "male", "18-25")][0] * WEIGHT_HEIGHT * 2
            for k in [("hip", "extension"), ("knee", "extension"), ("ankle", "extension")]}
    assert force[0] == pytest.approx(-peak[("hip", "extension")])      # u⁻ of the hip: extension, q decreases
    assert force[1] == pytest.approx(peak[("knee", "extension")])      # u⁺ of the knee: extension, q increases
    assert force[2] == pytest.approx(-peak[("ankle", "extension")])    # u⁻ of the ankle: plantarflexion
    assert force[3] == 0.0
    knee_ext = ANDERSON_2007[("knee", "extension", "male", "18-25")]
    assert limits[2] == pytest.approx(_anderson(knee_ext, 1.571, 0.0) * WEIGHT_HEIGHT * 2, rel=1e-4)
    # extending the knee (q̇ > 0) is concentric for the extensors, eccentric for the flexors
    _, moving, _ = _evaluate(e, q, np.array([0, 2.0, 0, 0]), np.zeros(6))
    assert moving[2] < limits[2] and moving[3] > limits[3]


def test_own_numbers_and_bad_input(tmp_path):
    e = _element({"joints": {"elbow": {"positive": [100.0, 0.0, 0.0, 1.3, 3.4, 0.2],
                                       "negative": [70.0, 0.0, 0.0, 1.3, 3.5, 0.2]}}}, tmp_path)
    force, limits, _ = _evaluate(e, np.zeros(4), np.zeros(4), np.array([1.0, 0.5]))
    assert force[3] == pytest.approx(65.0) and limits == pytest.approx([100.0, 70.0], rel=1e-4)
    cases = [({"joints": ["elbow"], "height": 1.7}, "forces.x.joints.elbow"),
             ({"joints": ["knee_angle"]}, "forces.x.height"),
             ({"joints": ["kne_angle"], "height": 1.7}, "forces.x.joints"),
             ({"joints": ["knee_angle"], "height": -1.0}, "forces.x.height"),
             ({"joints": ["knee_angle"], "height": 1.7, "sex": "m"}, "forces.x.sex"),
             ({"joints": {"elbow": {"positive": [1.0, 0.0, 0.0, 1.0, 3.0, 0.1]}}}, "forces.x.joints.elbow.negative"),
             ({"joints": {"elbow": {"positive": [1, 2, 3], "negative": [1, 2, 3]}}}, "forces.x.joints.elbow.positive"),
             ({"joints": {"elbow": {"positive": [1.0, 0.0, 0.0, 3.0, 1.0, 0.1],
                                    "negative": [1.0, 0.0, 0.0, 1.0, 3.0, 0.1]}}}, "forces.x.joints.elbow.positive"),
             ({}, "forces.x.joints")]
    for table, key in cases:
        with pytest.raises(UserError) as info:
            _element(table, tmp_path)
        assert info.value.key == key, (table, info.value)


def test_cli_exits_2_naming_the_key(tmp_path):
    text = (ROOT / "problems" / "svj_torque.toml").read_text().replace("height = 1.706\n", "")
    path = tmp_path / "svj_torque.toml"
    path.write_text(text.replace('"../urdf/svj.urdf"', f'"{ROOT / "urdf" / "svj.urdf"}"'))
    run = subprocess.run([sys.executable, "-m", "iid_pin.cli", "solve", str(path), "-o", str(tmp_path / "r.h5")],
                         capture_output=True, text=True)
    assert run.returncode == 2 and "forces.torques.height" in run.stderr
    assert not (tmp_path / "r.h5").exists()


@pytest.mark.slow
def test_svj_torque_jumps():
    import dataclasses

    from iid_pin.problem.spec import load_problem
    from iid_pin.solve.driver import solve_problem

    spec = load_problem(ROOT / "problems" / "svj_torque.toml", intervals=12)
    spec = dataclasses.replace(spec, solver=dataclasses.replace(spec.solver, compile=False))
    result, _ = solve_problem(spec)
    assert result.converged
    assert 0.08 < result.summary.values["jump_height"] < 0.4
    torque, limit = result.outputs.values["torques_torque"], result.outputs.values["torques_limit"]
    assert np.all(np.maximum(torque, 0) <= limit[:, 0::2] + 1e-3)
    assert np.all(np.maximum(-torque, 0) <= limit[:, 1::2] + 1e-3)


def test_rate_dynamics_makes_the_torques_states(tmp_path):
    e = _element({"height": 1.706, "joints": ["knee_angle"], "dynamics": "rate", "rise_time": 0.1,
                  "rate_weight": 2.0}, tmp_path)
    assert not e.instant_forces and [b.name for b in e.variables()] == ["u", "rate"]
    assert e.variables()[1].upper == pytest.approx([10.0, 10.0])
    nv = 4
    us, rs = ca.SX.sym("u", 2), ca.SX.sym("r", 2)
    c = e.point(PointInputs(ca.SX.sym("q", nv), ca.SX.sym("v", nv), ca.SX.sym("a", nv), ca.SX.sym("t"), {}, None),
                {"u": us, "rate": rs})
    assert set(c.derivatives) == {"u"}
    cost = ca.Function("c", [us, rs], [c.cost])
    assert float(cost([0.5, 0.0], [1.0, -2.0])) == pytest.approx(0.25 + 2.0 * (0.01 + 0.04))
    instant = _element({"height": 1.706, "joints": ["knee_angle"]}, tmp_path)
    assert instant.instant_forces and len(instant.variables()) == 1
    with pytest.raises(UserError) as info:
        _element({"height": 1.706, "joints": ["knee_angle"], "rise_time": 0.1}, tmp_path)
    assert info.value.key == "forces.x.rise_time"
