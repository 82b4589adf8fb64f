"""Force elements (loop closure, point contact, external load) on small problems with known answers,
checked against numeric Pinocchio."""

import math

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from iid_pin.elements import ELEMENTS
from iid_pin.elements.loop_closure import log3
from iid_pin.elements.model_context import ModelContext
from iid_pin.base.errors import UserError
from iid_pin.model.symbolic import SymbolicDynamics
from iid_pin.problem.point import assemble
from iid_pin.base.toml_reader import Table

G = 9.81
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _link(name, mass=0.0, com="0 0 0"):
    if mass == 0.0:
        return f'<link name="{name}"/>'
    return (f'<link name="{name}"><inertial><origin xyz="{com}"/><mass value="{mass}"/>'
            f'<inertia ixx="{0.02 * mass}" iyy="{0.03 * mass}" izz="{0.025 * mass}" ixy="0.001" ixz="0" iyz="0"/>'
            f'</inertial></link>')


def _joint(name, parent, child, kind="revolute", axis="0 1 0", xyz="0 0 0", rpy="0 0 0"):
    limit = '<limit lower="-10" upper="10" effort="0" velocity="10"/>' if kind != "fixed" else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}</joint>')


def _urdf(parts) -> str:
    return f'<?xml version="1.0"?><robot name="test">{"".join(parts)}</robot>'


def _model(parts) -> pin.Model:
    return pin.buildModelFromXML(_urdf(parts))


def arm_and_crank() -> pin.Model:
    """A planar two-link arm (shoulder, elbow about y) whose hand can hold a crank handle at radius 0.1 m."""
    return pin.buildModelFromXML(arm_and_crank_urdf())


def arm_and_crank_urdf() -> str:
    return _urdf([
        _link("world"), _link("upper_arm", 2.0, "0.15 0 0"), _link("forearm", 1.5, "0.14 0 0.01"), _link("hand"),
        _link("crank_arm", 1.0, "0.04 0 0"), _link("handle"),
        _joint("shoulder", "world", "upper_arm"), _joint("elbow", "upper_arm", "forearm", xyz="0.3 0 0"),
        _joint("hand_fix", "forearm", "hand", "fixed", xyz="0.28 0 0"),
        _joint("crank", "world", "crank_arm", xyz="0.4 0.05 -0.15"),
        _joint("handle_fix", "crank_arm", "handle", "fixed", xyz="0.1 0 0"),
    ])


def weld_chain() -> pin.Model:
    """A 6-dof tool chain (x, y, z slides, then z-y-x rotations) welded to the tip of a 3-dof arm."""
    return _model([
        _link("world"), _link("sx", 0.5), _link("sy", 0.5), _link("sz", 0.5), _link("r1", 0.3, "0 0 0.02"),
        _link("r2", 0.3, "0.01 0 0"), _link("tool", 1.0, "0.05 0.02 0"), _link("tool_tip"),
        _link("b1", 1.0, "0 0 0.1"), _link("b2", 1.2, "0.12 0 0"), _link("b3", 0.8, "0.1 0.01 0"), _link("target"),
        _joint("px", "world", "sx", "prismatic", "1 0 0"), _joint("py", "sx", "sy", "prismatic", "0 1 0"),
        _joint("pz", "sy", "sz", "prismatic", "0 0 1"), _joint("rz", "sz", "r1", axis="0 0 1"),
        _joint("ry", "r1", "r2", axis="0 1 0"), _joint("rx", "r2", "tool", axis="1 0 0"),
        _joint("tip_fix", "tool", "tool_tip", "fixed", xyz="0.1 0 0.05", rpy="0.3 -0.2 0.5"),
        _joint("b_yaw", "world", "b1", axis="0 0 1", xyz="0.2 -0.1 0"),
        _joint("b_pitch", "b1", "b2", axis="0 1 0", xyz="0 0 0.3"),
        _joint("b_roll", "b2", "b3", axis="1 0 0", xyz="0.25 0 0"),
        _joint("target_fix", "b3", "target", "fixed", xyz="0.2 0 0", rpy="0.1 0.4 -0.3"),
    ])


def _context(model, tmp_path, body_weight=100.0):
    return ModelContext(SymbolicDynamics(model), list(model.names)[1:], (), body_weight, G,
                        np.zeros(model.nv), tmp_path / "problem.toml")


def _element(kind, name, table, model, tmp_path, body_weight=100.0):
    t = Table(table, tmp_path / "problem.toml", f"forces.{name}")
    settings = ELEMENTS[kind].read(t)
    t.finish()
    return ELEMENTS[kind].build(name, settings, _context(model, tmp_path, body_weight), f"forces.{name}")


class Point:
    """The assembled point physics of some elements, as numeric functions of (q, v, a, u, t, p)."""

    def __init__(self, elements, model, body_weight, parameters=()):
        sym = SymbolicDynamics(model)
        self.pm = assemble(elements, sym, sym, body_weight, list(parameters))
        self.body_weight = body_weight
        names = list(self.pm.outputs)
        rows = [r.expr for _, r in self.pm.rows]
        self.row_names = [r.name for _, r in self.pm.rows]
        self.f = ca.Function("p", [self.pm.z], [self.pm.residual] + rows + [self.pm.outputs[n].expr for n in names])
        self.names = names

    def __call__(self, q, v, a, u=(), t=0.0, p=()):
        out = self.f(np.concatenate([q, v, a, np.asarray(u, float), [t], np.asarray(p, float)]))
        out = [np.array(x).ravel() for x in out]
        k = len(self.row_names)
        return (out[0] * self.body_weight, dict(zip(self.row_names, out[1:1 + k])),
                dict(zip(self.names, out[1 + k:])))


# -- loop closure: Pinocchio's view of the same constraint -------------------------------------------

def pin_residual(model, data, q, a_frame, b_frame, rows):
    pin.framesForwardKinematics(model, data, q)
    A, B = data.oMf[model.getFrameId(a_frame)], data.oMf[model.getFrameId(b_frame)]
    full = np.r_[B.translation - A.translation, pin.log3(B.rotation @ A.rotation.T)]
    return full[rows]


def pin_jacobian(model, data, q, a_frame, b_frame, rows):
    J = [pin.computeFrameJacobian(model, data, q, model.getFrameId(f), LWA) for f in (a_frame, b_frame)]
    return (J[1] - J[0])[rows]


def pin_drift(model, data, q, v, a_frame, b_frame, rows):
    """Classical acceleration of b minus that of a at zero joint acceleration."""
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    acc = [pin.getFrameClassicalAcceleration(model, data, model.getFrameId(f), LWA).vector for f in (a_frame, b_frame)]
    return (acc[1] - acc[0])[rows]


def consistent_state(model, a_frame, b_frame, rows, q, dependent, rng):
    """q with the loop closed (Newton on the dependent coordinates), v in the null space of the
    constraint Jacobian, a with J a = −γ (plus a null-space part)."""
    data = model.createData()
    q = q.copy()
    for _ in range(100):
        phi = pin_residual(model, data, q, a_frame, b_frame, rows)
        if np.linalg.norm(phi) < 1e-14:
            break
        J = pin_jacobian(model, data, q, a_frame, b_frame, rows)
        q[dependent] -= np.linalg.lstsq(J[:, dependent], phi, rcond=None)[0]
    assert np.linalg.norm(pin_residual(model, data, q, a_frame, b_frame, rows)) < 1e-12
    J = pin_jacobian(model, data, q, a_frame, b_frame, rows)
    null = np.linalg.svd(J)[2][len(rows):].T
    v = 3 * null @ rng.normal(size=null.shape[1])
    gamma = pin_drift(model, data, q, v, a_frame, b_frame, rows)
    a = -np.linalg.pinv(J) @ gamma + null @ rng.normal(size=null.shape[1])
    return q, v, a


def test_log3_matches_pinocchio_and_is_smooth_at_identity():
    rng = np.random.default_rng(1)
    R = ca.SX.sym("R", 3, 3)
    f = ca.Function("log3", [R], [log3(R), ca.jacobian(log3(R), R)])
    for scale in (0.0, 1e-7, 1e-3, 0.5, 2.5):
        axis = rng.normal(size=3)
        rotation = pin.exp3(scale * axis / np.linalg.norm(axis))
        value, jac = f(rotation)
        assert np.allclose(np.array(value).ravel(), pin.log3(rotation), atol=1e-12)
        assert np.all(np.isfinite(np.array(jac)))


def test_loop_closure_planar_crank_against_pinocchio(tmp_path):
    model = arm_and_crank()
    rows = [0, 2]
    loop = _element("loop_closure", "grip", {"frame_a": "handle", "frame_b": "hand", "components": ["z", "x"]},
                    model, tmp_path)
    assert loop.components == ["x", "z"]
    data = model.createData()
    rng = np.random.default_rng(0)
    joints = list(model.names)[1:]
    dependent = [joints.index("shoulder"), joints.index("elbow")]
    errors = {}
    for crank_angle in (0.3, 1.7, -2.2):
        q0 = np.zeros(model.nq)
        q0[joints.index("crank")] = crank_angle
        q0[dependent] = [0.6, -1.2]
        q, v, a = consistent_state(model, "handle", "hand", rows, q0, dependent, rng)
        # (i) Jacobian, (ii) drift term against Pinocchio
        J = np.array(loop.jacobian(q))
        errors["J"] = max(errors.get("J", 0), np.abs(J - pin_jacobian(model, data, q, "handle", "hand", rows)).max())
        gamma = np.array(loop.drift(q, v)).ravel()
        errors["gamma"] = max(errors.get("gamma", 0),
                              np.abs(gamma - pin_drift(model, data, q, v, "handle", "hand", rows)).max())
        # (iii) rows vanish at the consistent state and not after a perturbation
        point = Point([loop], model, 100.0)
        _, r, out = point(q, v, a, [0.0, 0.0])
        for name in ("acceleration", "position", "velocity"):
            assert np.abs(r[name]).max() < 1e-10, name
        assert np.abs(out["grip_drift"]).max() < 1e-12
        _, r, _ = point(q, v, a + 0.1 * rng.normal(size=3), [0.0, 0.0])
        assert np.abs(r["acceleration"]).max() > 1e-3
        q_off = q + 0.05 * rng.normal(size=3)
        _, r, out = point(q_off, v, a, [0.0, 0.0])
        drift = pin_residual(model, data, q_off, "handle", "hand", rows)
        assert np.abs(drift).max() > 1e-3
        assert np.allclose(r["position"], drift, atol=1e-12) and np.allclose(out["grip_drift"], drift, atol=1e-12)
    assert errors["J"] < 1e-12 and errors["gamma"] < 1e-10, errors


def _pin_loop(model, a_frame, b_frame, kind):
    fa, fb = model.frames[model.getFrameId(a_frame)], model.frames[model.getFrameId(b_frame)]
    contact = pin.RigidConstraintModel(kind, model, fb.parentJoint, fb.placement, fa.parentJoint, fa.placement, LWA)
    return contact


def _constraint_dynamics(model, contact, q, v, tau):
    data = model.createData()
    models = pin.StdVec_RigidConstraintModel()
    models.append(contact)
    datas = pin.StdVec_RigidConstraintData()
    datas.append(contact.createData())
    pin.initConstraintDynamics(model, data, models, datas)
    settings = pin.ProximalSettings(1e-14, 1e-8, 200)
    a = pin.constraintDynamics(model, data, q, v, tau, models, datas, settings)
    return np.array(a), np.array(datas[0].contact_force.vector).copy()


def test_loop_closure_crank_statics_and_dynamics_match_constraint_dynamics(tmp_path):
    """The arm holds the crank (elbow and crank passive): rnea = τ + J_cᵀλ gives the shoulder torque and λ;
    Pinocchio's constraint dynamics with that τ keeps the system at rest (statics) or gives an
    acceleration that satisfies our acceleration rows with the same hand force (dynamics)."""
    model = arm_and_crank()
    bw = 100.0
    loop = _element("loop_closure", "grip", {"frame_a": "handle", "frame_b": "hand", "components": ["x", "z"]},
                    model, tmp_path, bw)
    point = Point([loop], model, bw)
    joints = list(model.names)[1:]
    shoulder = joints.index("shoulder")
    rng = np.random.default_rng(3)
    q0 = np.zeros(3)
    q0[joints.index("crank")], q0[[shoulder, joints.index("elbow")]] = 0.9, [0.6, -1.2]
    q, v, a = consistent_state(model, "handle", "hand", [0, 2], q0, [shoulder, joints.index("elbow")], rng)
    contact = _pin_loop(model, "handle", "hand", pin.ContactType.CONTACT_3D)
    worst = {}
    for case, (vel, acc) in {"statics": (0 * v, 0 * a), "dynamics": (v, a)}.items():
        # unknowns: shoulder torque, λx, λz (scaled); equations: the three rnea rows
        base, _, _ = point(q, vel, acc, [0.0, 0.0])
        columns = np.column_stack([point(q, vel, acc, e)[0] - base for e in np.eye(2)])
        A = np.column_stack([np.eye(3)[:, shoulder], -columns])
        tau_s, *lam = np.linalg.solve(A, base)
        residual, _, out = point(q, vel, acc, lam)
        tau = np.zeros(3)
        tau[shoulder] = tau_s
        assert np.allclose(residual, tau, atol=1e-9)
        a_pin, f_pin = _constraint_dynamics(model, contact, q, vel, tau)
        worst[case + " a"] = np.abs(a_pin - acc).max()
        # the force on the hand (world axes): Pinocchio's contact force on joint 1 (the hand side)
        worst[case + " force"] = np.abs(out["grip_force_on_b"][[0, 2]] - f_pin[[0, 2]]).max()
        assert np.allclose(out["grip_wrench"], np.array(lam) * bw)
    assert worst["statics a"] < 1e-6 and worst["dynamics a"] < 1e-6, worst
    assert worst["statics force"] < 1e-5 and worst["dynamics force"] < 1e-5, worst


def test_loop_closure_weld_six_components(tmp_path):
    model = weld_chain()
    rows = list(range(6))
    loop = _element("loop_closure", "weld", {"frame_a": "target", "frame_b": "tool_tip"}, model, tmp_path)
    data = model.createData()
    rng = np.random.default_rng(5)
    q0 = np.r_[0.3, -0.1, 0.5, 0.2, -0.3, 0.4, 0.5, -0.4, 0.7]
    q, v, a = consistent_state(model, "target", "tool_tip", rows, q0, list(range(6)), rng)
    J = np.array(loop.jacobian(q))
    assert np.abs(J - pin_jacobian(model, data, q, "target", "tool_tip", rows)).max() < 1e-12
    gamma = np.array(loop.drift(q, v)).ravel()
    assert np.abs(gamma - pin_drift(model, data, q, v, "target", "tool_tip", rows)).max() < 1e-10
    # away from closure: J_c is still ∂φ/∂q of the Pinocchio residual (central differences)
    q_off = q + 0.2 * rng.normal(size=model.nq)
    fd = np.column_stack([(pin_residual(model, data, q_off + h, "target", "tool_tip", rows)
                           - pin_residual(model, data, q_off - h, "target", "tool_tip", rows)) / 2e-6
                          for h in 1e-6 * np.eye(model.nq)])
    assert np.abs(np.array(loop.jacobian(q_off)) - fd).max() < 1e-7
    assert np.allclose(np.array(loop.position(q_off)).ravel(),
                       pin_residual(model, data, q_off, "target", "tool_tip", rows), atol=1e-12)
    # constraint dynamics with random torques: its acceleration satisfies our rows, and its constraint
    # force is J_cᵀλ for the λ whose wrench on the tool tip is Pinocchio's contact wrench
    tau = rng.normal(size=model.nv)
    a_pin, f_pin = _constraint_dynamics(model, _pin_loop(model, "target", "tool_tip", pin.ContactType.CONTACT_6D),
                                        q, v, tau)
    point = Point([loop], model, 100.0)
    base, r, _ = point(q, v, a_pin, np.zeros(6))
    assert np.abs(r["acceleration"]).max() < 1e-8
    columns = np.column_stack([point(q, v, a_pin, e)[0] - base for e in np.eye(6)])
    lam = np.linalg.lstsq(columns, tau - base, rcond=None)[0]
    residual, _, out = point(q, v, a_pin, lam)
    assert np.abs(residual - tau).max() < 1e-8
    wrench = np.r_[out["weld_force_on_b"], out["weld_moment_on_b"]]
    assert np.abs(wrench - f_pin).max() < 1e-6 * max(1.0, np.abs(f_pin).max())


def test_loop_closure_frame_a_components_and_errors(tmp_path):
    model = weld_chain()
    loop = _element("loop_closure", "weld", {"frame_a": "target", "frame_b": "tool_tip", "frame": "a",
                                             "components": ["x", "ry"]}, model, tmp_path)
    data = model.createData()
    q = np.random.default_rng(2).normal(size=model.nq)
    pin.framesForwardKinematics(model, data, q)
    A, B = (data.oMf[model.getFrameId(f)] for f in ("target", "tool_tip"))
    expected = [(A.rotation.T @ (B.translation - A.translation))[0], pin.log3(A.rotation.T @ B.rotation)[1]]
    assert np.allclose(np.array(loop.position(q)).ravel(), expected, atol=1e-12)
    for table, key in [({"frame_a": "target", "frame_b": "tool_tipp"}, "forces.weld.frame_b"),
                       ({"frame_a": "target", "frame_b": "tool_tip", "components": ["x", "w"]}, "forces.weld.components"),
                       ({"frame_a": "target", "frame_b": "tool_tip", "frame": "b"}, "forces.weld.frame")]:
        with pytest.raises(UserError) as err:
            _element("loop_closure", "weld", table, model, tmp_path)
        assert f"[{key}]" in str(err.value) and "problem.toml" in str(err.value)
    free = pin.buildModelFromXML(
        f'<?xml version="1.0"?><robot name="f">{_link("base", 1.0)}{_link("tip")}'
        f'{_joint("tip_fix", "base", "tip", "fixed", xyz="0.1 0 0")}</robot>', pin.JointModelFreeFlyer())
    with pytest.raises(UserError, match="nq = nv"):
        _element("loop_closure", "weld", {"frame_a": "base", "frame_b": "tip"}, free, tmp_path)


# -- point contact --------------------------------------------------------------------------------

def sliding_block(planar: bool) -> pin.Model:
    """A 4 kg block on x, (y,) z slides with a pitch joint; its contact point lies below the centre of mass."""
    parts = [_link("world"), _link("sx"), _link("sz"), _link("block", 4.0, "0 0 0.1"), _link("sole"),
             _joint("x", "world", "sx", "prismatic", "1 0 0")]
    parts += [] if planar else [_link("sy"), _joint("y", "sx", "sy", "prismatic", "0 1 0")]
    parts += [_joint("z", "sx" if planar else "sy", "sz", "prismatic", "0 0 1"),
              _joint("pitch", "sz", "block"), _joint("sole_fix", "block", "sole", "fixed")]
    return _model(parts)


@pytest.mark.parametrize("planar", [True, False])
def test_point_contact_block_resting_on_a_slope(tmp_path, planar):
    """At rest on a slope of angle α the contact force is m g upwards: normal m g cos α, tangential
    m g sin α, which the friction rows accept iff tan α <= μ."""
    model = sliding_block(planar)
    weight = 4.0 * G
    alpha = 0.3
    normal = np.array([-math.sin(alpha), 0.0, math.cos(alpha)])
    if not planar:   # also tilt about x: n is not in the x-z plane
        normal = pin.rpy.rpyToMatrix(0.2, 0.0, 0.0) @ normal
    q = np.zeros(model.nq)
    for mu, accepted in ((math.tan(alpha) * 1.05, True), (math.tan(alpha) * 0.95, False)):
        contact = _element("point_contact", "sole", {"frame": "sole", "normal": list(normal), "friction": mu,
                                                     "planar": planar, "height_row": True}, model, tmp_path, weight)
        point = Point([contact], model, weight)
        n_u = 2 if planar else 3
        base, _, _ = point(q, q * 0, q * 0, np.zeros(n_u))
        columns = np.column_stack([point(q, q * 0, q * 0, e)[0] - base for e in np.eye(n_u)])
        u = np.linalg.lstsq(columns, -base, rcond=None)[0]
        residual, r, out = point(q, q * 0, q * 0, u)
        assert np.abs(residual).max() < 1e-9
        assert np.allclose(out["sole_force"], [0, 0, weight], atol=1e-9)
        assert u[-1] == pytest.approx(normal[2], abs=1e-12)              # F_n / BW = n · e_z
        assert np.linalg.norm(u[:-1]) == pytest.approx(math.sqrt(1 - normal[2] ** 2), abs=1e-12)
        assert (r["friction"].max() <= 0) == accepted
        assert abs(r["on plane"][0]) < 1e-12
        assert np.allclose(out["sole_position"], 0)
    # the generalized force is J_linᵀ f with Pinocchio's frame Jacobian, at any posture
    q = np.random.default_rng(4).normal(size=model.nq)
    u = np.r_[np.full(n_u - 1, 0.1), 0.7]
    residual, r, out = point(q, q * 0, q * 0, u)
    data = model.createData()
    J = pin.computeFrameJacobian(model, data, q, model.getFrameId("sole"), LWA)[:3]
    expected = pin.rnea(model, data, q, q * 0, q * 0) - J.T @ out["sole_force"]
    assert np.abs(residual - expected).max() < 1e-10
    pin.framesForwardKinematics(model, data, q)
    height = normal @ data.oMf[model.getFrameId("sole")].translation
    assert r["on plane"][0] == pytest.approx(height, abs=1e-12)


def test_point_contact_quadratic_cone_and_bad_normal(tmp_path):
    model = sliding_block(False)
    contact = _element("point_contact", "c", {"frame": "sole", "friction": 0.5, "cone": "quadratic"}, model, tmp_path)
    point = Point([contact], model, 100.0)
    z = np.zeros(model.nq)
    # |F_t| = 0.4 N_n < 0.5 N_n along a diagonal, where a pyramid on the axes would also accept 0.5·√2
    _, r, out = point(z, z, z, [0.4 / math.sqrt(2), 0.4 / math.sqrt(2), 1.0])
    assert r["friction"][0] < 0 and np.allclose(out["c_force"], [40 / math.sqrt(2), 40 / math.sqrt(2), 100])
    _, r, _ = point(z, z, z, [0.45, 0.45, 1.0])
    assert r["friction"][0] > 0
    assert contact.guess_from({"c_force": np.array([[10.0], [0.0], [50.0]])})["force"].ravel() == pytest.approx(
        [0.1, 0.0, 0.5])
    with pytest.raises(UserError, match=r"\[forces.c.normal\]"):
        _element("point_contact", "c", {"frame": "sole", "normal": [0, 0, 0]}, model, tmp_path)
    with pytest.raises(UserError, match=r"\[forces.c.normal\]"):
        _element("point_contact", "c", {"frame": "sole", "normal": [0, 1, 1], "planar": True}, model, tmp_path)


# -- external load --------------------------------------------------------------------------------

def test_external_load_crank_torque_and_damping(tmp_path):
    model = arm_and_crank()
    joints = list(model.names)[1:]
    crank = joints.index("crank")
    resistance = _element("external_load", "resistance", {
        "joint": "crank", "torque": "-(M_offset + (M_offset - M_top)*sin(4*pi*f*t + alpha))"}, model, tmp_path)
    damping = _element("external_load", "damping", {"joint": "crank", "torque": "-0.37*v + 0*q_shoulder"},
                       model, tmp_path)
    params = ["M_offset", "M_top", "f", "alpha"]
    point = Point([resistance, damping], model, 100.0, params)
    rng = np.random.default_rng(6)
    p = np.array([12.0, 4.0, 1.5, 0.3])
    for t in (0.0, 0.1, 0.37):
        q, v, a = rng.normal(size=(3, 3))
        residual, _, out = point(q, v, a, t=t, p=p)
        torque = -(12.0 + 8.0 * math.sin(4 * math.pi * 1.5 * t + 0.3))
        assert out["resistance_torque"][0] == pytest.approx(torque, abs=1e-12)
        assert out["damping_torque"][0] == pytest.approx(-0.37 * v[crank], abs=1e-12)
        expected = pin.rnea(model, model.createData(), q, v, a)
        expected[crank] -= torque - 0.37 * v[crank]
        assert np.abs(residual - expected).max() < 1e-10
        assert np.allclose(out["tau_contact"], np.eye(3)[crank] * (torque - 0.37 * v[crank]))


def test_external_load_names_fail_with_file_and_key(tmp_path):
    model = arm_and_crank()
    load = _element("external_load", "resistance", {"joint": "crank", "torque": "-M_offst*v"}, model, tmp_path)
    with pytest.raises(UserError) as err:
        Point([load], model, 100.0, ["M_offset"])
    message = str(err.value)
    assert "problem.toml" in message and "[forces.resistance.torque]" in message and "M_offst" in message
    assert "did you mean 'M_offset'" in message
    with pytest.raises(UserError, match=r"\[forces.resistance.torque\] unknown function '__import__'"):
        _element("external_load", "resistance", {"joint": "crank", "torque": "__import__('os')"}, model, tmp_path)
    with pytest.raises(UserError, match=r"\[forces.resistance.joint\]"):
        _element("external_load", "resistance", {"joint": "cranc", "torque": "1"}, model, tmp_path)
    constant = _element("external_load", "c", {"joint": "elbow", "torque": "2*pi"}, model, tmp_path)
    z = np.zeros(3)
    _, _, out = Point([constant], model, 100.0)(z, z, z)
    assert out["c_torque"][0] == pytest.approx(2 * math.pi)


# -- a small NLP through the problem file ---------------------------------------------------------

HOLD_CRANK = """
[study]
name = "hold_crank"
[model]
urdf = "arm.urdf"
environment = ["crank_arm", "handle"]
[forces.grip]
element = "loop_closure"
frame_a = "handle"
frame_b = "hand"
components = ["x", "z"]
[forces.damper]
element = "external_load"
joint = "crank"
torque = "-0.37*v"
[forces.arm]
element = "reserve"
joints = ["shoulder", "elbow"]
max = 100.0
[transcription]
method = "hermite_simpson"
intervals = 8
[duration]
guess = 0.4
min = 0.4
max = 0.4
[initial]
posture_deg = { shoulder = 30.0, elbow = -70.0, crank = 50.0 }
free = ["shoulder", "elbow"]
[[objective]]
term = "acceleration_smoothing"
weight = 1e-3
[solver]
compile = false
"""


@pytest.mark.slow
def test_arm_holding_a_damped_crank_solves_and_agrees_with_constraint_dynamics(tmp_path):
    """Reserve torques at shoulder and elbow hold a damped crank handle; at every node Pinocchio's
    constraint dynamics, fed the solved torques, gives the solved accelerations and hand force."""
    from iid_pin.solve.driver import solve_problem
    from iid_pin.problem.spec import load_problem

    (tmp_path / "arm.urdf").write_text(arm_and_crank_urdf())
    (tmp_path / "hold.toml").write_text(HOLD_CRANK)
    result, _ = solve_problem(load_problem(tmp_path / "hold.toml"), warm_start=False)
    assert result.converged, result.status
    model = arm_and_crank()
    assert list(result.motion.joint_names) == list(model.names)[1:]
    crank = list(result.motion.joint_names).index("crank")
    contact = _pin_loop(model, "handle", "hand", pin.ContactType.CONTACT_3D)
    # index reduction: the loop holds at acceleration level (at the nodes), so positions drift with the
    # discretization (about 0.5 mm over 8 Hermite–Simpson intervals here); the drift is exported
    assert np.abs(result.outputs.values["grip_drift"]).max() < 1e-3
    worst_a = worst_f = 0.0
    for k in range(0, len(result.motion.time), 2):    # the mesh nodes: Hermite–Simpson midpoints follow them
        q, v = result.motion.q[k], result.motion.v[k]
        tau = result.forces.tau_reserve[k].copy()
        tau[crank] += -0.37 * v[crank]
        assert result.outputs.values["damper_torque"][k] == pytest.approx(-0.37 * v[crank], abs=1e-9)
        a_pin, f_pin = _constraint_dynamics(model, contact, q, v, tau)
        worst_a = max(worst_a, np.abs(a_pin - result.motion.a[k]).max())
        worst_f = max(worst_f, np.abs(f_pin[[0, 2]] - result.outputs.values["grip_force_on_b"][k][[0, 2]]).max())
    assert worst_a < 1e-4 and worst_f < 1e-4, (worst_a, worst_f)


@pytest.mark.slow
def test_closed_chain_rest_to_rest_on_its_independent_coordinate(tmp_path):
    """static_start and final_rest on the crank alone (the loop holds the arm): the NLP is well posed, and
    the whole chain starts and ends at rest."""
    from iid_pin.solve.driver import solve_problem
    from iid_pin.problem.spec import load_problem

    (tmp_path / "arm.urdf").write_text(arm_and_crank_urdf())
    text = HOLD_CRANK.replace('free = ["shoulder", "elbow"]', 'free = ["shoulder", "elbow"]').replace(
        "[solver]", '[[constraint]]\nterm = "static_start"\njoints = ["crank"]\n'
                    '[[constraint]]\nterm = "final_rest"\njoints = ["crank"]\n[solver]')
    (tmp_path / "rest.toml").write_text(text)
    result, _ = solve_problem(load_problem(tmp_path / "rest.toml"), warm_start=False)
    assert result.converged, result.status
    np.testing.assert_allclose(result.motion.v[0], 0.0, atol=1e-8)
    # the arm follows the crank up to the index-reduction drift (here 6e-3 rad/s at T)
    np.testing.assert_allclose(result.motion.v[-1], 0.0, atol=1e-2)
    assert result.motion.v[-1, result.motion.joint("crank")] == pytest.approx(0.0, abs=1e-9)


SLIDER = """<?xml version="1.0"?>
<robot name="slider">
  <link name="world"/><link name="cart"/>
  <link name="block"><inertial><origin xyz="0 0 0"/><mass value="2.0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="slide_x" type="prismatic"><parent link="world"/><child link="cart"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="100" velocity="10"/></joint>
  <joint name="slide_z" type="prismatic"><parent link="cart"/><child link="block"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="100" velocity="10"/></joint>
</robot>
"""


@pytest.mark.slow
def test_block_pushed_along_the_floor_by_a_point_contact_solve(tmp_path):
    """A block on the floor pushed by a reserve along x, friction at its limit: the floor carries m g and
    the written result has the contact's force and its point of application as centre of pressure."""
    from iid_pin.io.hdf5 import read_result, write_result
    from iid_pin.solve.driver import solve_problem
    from iid_pin.problem.spec import load_problem

    (tmp_path / "slider.urdf").write_text(SLIDER)
    (tmp_path / "slide.toml").write_text("""
[model]
urdf = "slider.urdf"
fixed_joints = { slide_z = 0.0 }
[forces.floor]
element = "point_contact"
frame = "block"
planar = true
friction = 0.5
[forces.push]
element = "reserve"
joints = ["slide_x"]
max = 20.0
[transcription]
method = "trapezoidal"
intervals = 10
[duration]
guess = 1.0
min = 1.0
max = 1.0
[initial]
posture_deg = { slide_x = 0.0 }
[[constraint]]
term = "static_start"
[[objective]]
term = "acceleration_smoothing"
[solver]
compile = false
""")
    result, _ = solve_problem(load_problem(tmp_path / "slide.toml"), warm_start=False)
    assert result.converged, result.status
    np.testing.assert_allclose(result.forces.contacts.force[:, 0, 2], 2.0 * 9.81, rtol=1e-8)
    assert np.all(np.abs(result.forces.contacts.force[:, 0, 0]) <= 0.5 * 2.0 * 9.81 + 1e-6)
    np.testing.assert_allclose(result.forces.contacts.cop[:, 0, 0], result.motion.q[:, 0], atol=1e-12)
    write_result(tmp_path / "slide.h5", result)
    assert read_result(tmp_path / "slide.h5").forces.contacts.names == ["floor"]
