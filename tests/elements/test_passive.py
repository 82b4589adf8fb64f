"""Passive tissue: the passive joint moment element (double-exponential limit moments and damping) and the
muscles' passive fibre force in the bound and dynamics forms."""

import math

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from iid_pin.base.errors import UserError
from iid_pin.base.toml_reader import Table
from iid_pin.elements import ELEMENTS
from iid_pin.elements.base import PointInputs
from iid_pin.elements.model_context import ModelContext
from iid_pin.elements.passive_joint import PUBLISHED
from iid_pin.model.loading import load_human
from iid_pin.model.muscles import fiber_state, path_length
from iid_pin.model.symbolic import SymbolicDynamics
from iid_pin.problem.point import assemble

from tests.paths import ROOT
SVJ = ROOT / "urdf" / "svj.urdf"


def _chain_urdf() -> str:
    """Three revolute joints named as the published sets (knee, right ankle) and one without a set."""
    link = '<link name="{0}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ' \
           'ixz="0" iyz="0"/></inertial></link>'
    joint = '<joint name="{0}" type="revolute"><parent link="{1}"/><child link="{2}"/><origin xyz="0 0 0.3"/>' \
            '<axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="0" velocity="10"/></joint>'
    parts = ['<link name="world"/>', link.format("a"), link.format("b"), link.format("c"),
             joint.format("knee_angle", "world", "a"), joint.format("ankle_angle_r", "a", "b"),
             joint.format("elbow", "b", "c")]
    return f'<?xml version="1.0"?><robot name="chain">{"".join(parts)}</robot>'


def _element(table, model, tmp_path, muscles=()):
    context = ModelContext(SymbolicDynamics(model), list(model.names)[1:], tuple(muscles), 700.0, 9.81,
                           np.zeros(model.nv), tmp_path / "problem.toml")
    kind = table.pop("element")
    t = Table(table, tmp_path / "problem.toml", "forces.x")
    settings = ELEMENTS[kind].read(t)
    t.finish()
    return ELEMENTS[kind].build("x", settings, context, "forces.x")


def _passive_function(element, nv):
    q, v = ca.SX.sym("q", nv), ca.SX.sym("v", nv)
    c = element.point(PointInputs(q, v, ca.SX.sym("a", nv), ca.SX.sym("t"), {}, None), {})
    return ca.Function("f", [q, v], [c.generalized_force, c.outputs[0].expr])


def _hand(q, v, k, theta, d=0.1, s=1.0):
    k1, k2, k3, k4 = k
    return s * (k1 * math.exp(k2 * (q - theta[1])) + k3 * math.exp(k4 * (q - theta[0])) - d * v)


def test_passive_joint_matches_hand_computation(tmp_path):
    model = pin.buildModelFromXML(_chain_urdf())
    element = _element({"element": "passive_joint"}, model, tmp_path)
    assert element.joints == ["knee_angle", "ankle_angle_r"]          # the elbow has no published set
    f = _passive_function(element, model.nv)
    for q, v in (([-1.0, 0.2, 0.5], [0.3, -1.0, 2.0]), ([0.2, -0.9, 0.0], [0.0, 0.0, 0.0]),
                 ([-2.6, 0.6, 1.0], [-2.0, 1.0, 0.0])):
        tau, moment = (np.array(x).ravel() for x in f(q, v))
        knee = _hand(q[0], v[0], *PUBLISHED["knee_angle"])
        ankle = _hand(q[1], v[1], *PUBLISHED["ankle_angle"])
        np.testing.assert_allclose(moment, [knee, ankle], rtol=1e-12)
        np.testing.assert_allclose(tau, [knee, ankle, 0.0], rtol=1e-12, atol=1e-14)
    # the form and a number by hand: knee at 0.2 rad (hyperextended), at rest
    assert float(f([0.2, 0, 0], [0, 0, 0])[1][0]) == pytest.approx(
        -6.09 * math.exp(33.94 * 0.07) + 11.03 * math.exp(-11.33 * 2.6), rel=1e-12)


def test_passive_joint_pushes_back_into_the_range(tmp_path):
    model = pin.buildModelFromXML(_chain_urdf())
    f = _passive_function(_element({"element": "passive_joint", "damping": 0.0}, model, tmp_path), model.nv)
    for name, (_, (low, high)) in (("knee_angle", PUBLISHED["knee_angle"]), ("ankle_angle", PUBLISHED["ankle_angle"])):
        i = 0 if name == "knee_angle" else 1
        past_upper, past_lower = np.zeros(3), np.zeros(3)
        past_upper[i], past_lower[i] = high + 0.1, low - 0.1
        assert float(f(past_upper, np.zeros(3))[1][i]) < -0.5        # bent past the upper end: pushed down
        assert float(f(past_lower, np.zeros(3))[1][i]) > 0.5          # past the lower end: pushed up
        middle = np.zeros(3)
        middle[i] = 0.5 * (low + high)
        assert abs(float(f(middle, np.zeros(3))[1][i])) < 0.1         # mid-range: next to nothing
    # damping opposes the motion
    damped = _passive_function(_element({"element": "passive_joint"}, model, tmp_path), model.nv)
    assert float(damped(np.zeros(3), [1.0, 0, 0])[1][0]) < float(f(np.zeros(3), [1.0, 0, 0])[1][0])


def test_passive_joint_overrides_and_errors(tmp_path):
    model = pin.buildModelFromXML(_chain_urdf())
    element = _element({"element": "passive_joint", "scale": 3.0, "damping": 0.5, "joints": {
        "knee_angle": {"scale": 2.0}, "elbow": {"k": [-1.0, 10.0, 1.0, -10.0], "theta": [0.0, 2.0], "damping": 0.0}}},
        model, tmp_path)
    f = _passive_function(element, model.nv)
    q, v = [0.1, 0.0, 2.1], [1.0, 0.0, 1.0]
    moment = np.array(f(q, v)[1]).ravel()
    np.testing.assert_allclose(moment, [_hand(0.1, 1.0, *PUBLISHED["knee_angle"], d=0.5, s=2.0),
                                        _hand(2.1, 1.0, (-1.0, 10.0, 1.0, -10.0), (0.0, 2.0), d=0.0, s=3.0)])
    with pytest.raises(UserError, match="no published"):
        _element({"element": "passive_joint", "joints": ["elbow"]}, model, tmp_path)
    with pytest.raises(UserError, match="unknown joint"):
        _element({"element": "passive_joint", "joints": ["knee"]}, model, tmp_path)
    with pytest.raises(UserError, match="4 numbers"):
        _element({"element": "passive_joint", "joints": {"knee_angle": {"k": [1.0, 2.0]}}}, model, tmp_path)
    with pytest.raises(UserError, match="unknown key"):
        _element({"element": "passive_joint", "joints": {"knee_angle": {"stiffness": 1.0}}}, model, tmp_path)
    with pytest.raises(UserError, match="lower < upper"):
        _element({"element": "passive_joint", "joints": {"elbow": {"k": [-1, 1, 1, -1], "theta": [1.0, 0.0]}}},
                 model, tmp_path)


def test_problem_builds_with_passive_joints():
    from iid_pin.problem.build import build_problem
    from iid_pin.problem.spec import load_problem

    spec = load_problem(ROOT / "problems" / "svj.toml", intervals=6, overrides=[
        "forces.passive.element=passive_joint",
        "forces.passive.joints={ ankle_angle = { scale = 2.0 }, knee_angle = { scale = 2.0 }, "
        "hip_flexion = { scale = 2.0 }, lumbar_extension = {} }"])
    built = build_problem(spec)
    assert built.readback.output_meta["passive_moment"].unit == "N m"
    out = built.readback.extract.call({"x": built.x0})
    moment = np.array(out["passive_moment"])
    q = np.array(out["q"])
    knee = built.joint_names.index("knee_angle")
    k, theta = PUBLISHED["knee_angle"]
    np.testing.assert_allclose(moment[1], [_hand(qk, vk, k, theta, s=2.0) for qk, vk in
                                           zip(q[knee], np.array(out["v"])[knee])], rtol=1e-9)


# -- passive fibre force -------------------------------------------------------------------------------

def _f_pe(l_norm, strain=0.6):
    """OpenSim's DeGrooteFregly2016 passive curve by hand: 0 at 0.2 l_opt, 1 at (1 + strain) l_opt."""
    low = math.exp(4.0 * (0.2 - 1.0) / strain)
    return (math.exp(4.0 * (l_norm - 1.0) / strain) - low) / (math.exp(4.0) - low)


def _length_at(m, l_norm):
    """Musculotendon length of a rigid-tendon muscle whose fibre is l_norm optimal lengths long."""
    h = m.optimal_fiber_length * math.sin(m.pennation_angle)
    return m.tendon_slack_length + math.sqrt((l_norm * m.optimal_fiber_length) ** 2 - h**2)


@pytest.fixture(scope="module")
def svj_human():
    return load_human(SVJ)


def _muscles(human, tmp_path, **keys):
    return _element({"element": "muscles", **keys}, human.pin_model, tmp_path, human.muscles)


@pytest.mark.parametrize("activation", ["bound", "dynamics"])
def test_stretched_muscle_pulls_at_zero_activation(svj_human, tmp_path, activation):
    element = _muscles(svj_human, tmp_path, passive_fiber_force=True, activation=activation)
    plain = _muscles(svj_human, tmp_path, activation=activation)
    for i, m in enumerate(element.muscles):
        l_mt = _length_at(m, 1.4)
        cos_a = float(fiber_state(m, l_mt, 0.0)[2])
        assert float(element.rigid_force(i, l_mt, 0.0, 0.0)) == pytest.approx(
            m.max_isometric_force * _f_pe(1.4, m.passive_fiber_strain) * cos_a, rel=1e-8)
        assert float(plain.rigid_force(i, l_mt, 0.0, 0.0)) == 0.0            # off by default
        # at optimal length the passive force is ~0 (under 2 % of F_max), at 0.2 l_opt exactly 0
        assert 0.0 < float(element.rigid_force(i, _length_at(m, 1.0), 0.0, 0.0)) < 0.02 * m.max_isometric_force
        assert _f_pe(0.2) == pytest.approx(0.0, abs=1e-15)


def test_bound_form_limits_the_active_part(svj_human, tmp_path):
    """0 <= f - P <= N: with f = P the strength row has room N, the passive row is tight, activation is 0."""
    human = svj_human
    element = _muscles(human, tmp_path, passive_fiber_force=True, activation="bound")
    sym = SymbolicDynamics(human.pin_model)
    pm = assemble([element], sym, sym, 700.0, [])
    rows = {r.name: r.expr for _, r in pm.rows}
    f = ca.Function("f", [pm.z], [rows["muscle strength"], rows["muscle passive force"],
                                  pm.outputs["x_activation"].expr, pm.outputs["x_strength"].expr])
    block = element.variables()[0]
    assert block.lower.min() == 0.0 and block.upper.max() > 2.0
    nv = human.pin_model.nv
    q = np.zeros(nv)
    names = list(human.pin_model.names)[1:]
    q[names.index("knee_angle")], q[names.index("hip_flexion")] = -1.8, 1.6      # deep squat: vasti, glutes stretched
    passive = np.zeros(len(element.muscles))
    def poses(link):
        return sym.frame_pose(ca.DM(q), link)

    for i, m in enumerate(element.muscles):
        passive[i] = float(element.rigid_force(i, float(path_length(m, poses)), 0.0, 0.0))
    assert passive.max() > 100.0
    f_norm = passive / element.max_force
    z = np.concatenate([q, np.zeros(2 * nv), f_norm, [0.0]])
    strength_row, passive_row, activation, strength = (np.array(x).ravel() for x in f(z))
    np.testing.assert_allclose(passive_row, 0.0, atol=1e-12)
    np.testing.assert_allclose(activation, 0.0, atol=1e-9)
    assert np.all(strength_row < 0.0)        # the active part may still grow to N
    # full activation: f = N + P makes the strength row tight
    full = strength / element.max_force
    z = np.concatenate([q, np.zeros(2 * nv), full, [0.0]])
    strength_row, _, activation, _ = (np.array(x).ravel() for x in f(z))
    np.testing.assert_allclose(strength_row, 0.0, atol=1e-12)
    np.testing.assert_allclose(activation, 1.0, rtol=1e-9)
