"""The sphere_contact element (iid_pin.elements.sphere_contact) equal to OpenSim's SmoothSphereHalfSpaceForce.

(a) the force law against a hand computation; (b) where ``opensim`` imports, our force and torque against
OpenSim's getRecordValues on a grid of penetrations, normal and slip velocities (tests/data/contact_ball.osim,
and 2D_gait's four foot spheres), through the importer; (c) a finite, continuous gradient through zero
penetration; (d) a ball dropped on the floor comes to rest where the contact carries its weight.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from iid_pin.base.errors import UserError
from iid_pin.base.toml_reader import Table
from iid_pin.elements import ELEMENTS
from iid_pin.elements.base import PointInputs
from iid_pin.elements.model_context import ModelContext
from iid_pin.model.contacts import PARAMETERS, SphereContact, contact_force, contact_lines, load_contacts
from iid_pin.model.loading import load_human
from iid_pin.model.symbolic import SymbolicDynamics
from iid_pin.opensim.importer import import_osim, urdf_text
from iid_pin.opensim.joints import C
from tests.paths import ROOT, SHARED_DATA

BALL = ROOT / "tests" / "data" / "contact_ball.osim"
GAIT = SHARED_DATA / "models" / "opensim" / "2D_gait.osim"
HAS_OPENSIM = importlib.util.find_spec("opensim") is not None


def _imported(osim: Path, folder: Path) -> Path:
    imported = import_osim(osim, only=())
    urdf = folder / f"{osim.stem}.urdf"
    urdf.write_text(urdf_text(imported, urdf))
    return urdf


def _element(urdf: Path, table: dict | None = None):
    """(human, element, Function (q, v) -> (force 3xn, point 3xn, penetration n, tau nv))."""
    human = load_human(urdf)
    sym = SymbolicDynamics(human.pin_model)
    names = human.joint_names()
    context = ModelContext(sym, names, (), 1.0, 9.81, np.zeros(sym.nq), Path("problem.toml"), (), human.contacts)
    t = Table({"element": "sphere_contact", **(table or {})}, "problem.toml", "forces.ground")
    t.string("element")
    settings = ELEMENTS["sphere_contact"].read(t)
    t.finish()
    element = ELEMENTS["sphere_contact"].build("ground", settings, context, "forces.ground")
    q, v = ca.SX.sym("q", sym.nq), ca.SX.sym("v", sym.nv)
    out = element.point(PointInputs(q, v, ca.SX.zeros(sym.nv), ca.SX(0), {}, lambda link: sym.frame_pose(q, link)), {})
    values = {o.name: o.expr for o in out.outputs}
    n = len(element.contacts)
    f = ca.Function("contact", [q, v], [ca.reshape(values["ground_force"], 3, n), ca.reshape(values["ground_point"], 3, n),
                                        values["ground_penetration"], out.generalized_force])
    return human, element, f


# -- (a) the force law by hand -----------------------------------------------------------------------------

def test_force_against_hand_computation():
    p = {**PARAMETERS, "stiffness": 1e6, "dissipation": 1.5, "static_friction": 0.9, "dynamic_friction": 0.6,
         "viscous_friction": 0.3, "transition_velocity": 0.1}
    contact = SphereContact("s", "body", (0.0, 0.0, 0.0), 0.05, p)
    depth, vn, vt = 0.002, 0.1, 0.05          # penetration, its rate, slip along +x
    centre = ca.DM([0.0, 0.0, 0.05 - depth])
    force, point, penetration = contact_force(contact, centre, lambda _: ca.DM([vt, 0.0, -vn]))
    k = 0.5 * 1e6 ** (2 / 3)                                 # 5000
    hertz = 4 / 3 * k * math.sqrt(0.05 * k) * (depth**2 + 1e-5) ** 0.75 * 0.5 * (1 + math.tanh(300 * depth))
    normal = hertz * (1 + 1.5 * 1.5 * vn) * 0.5 * (1 + math.tanh(50 * (vn + 2 / 4.5)))
    slip = math.sqrt(vt**2 + 1e-5)
    r = slip / 0.1
    friction = normal * (r * (0.6 + 2 * 0.3 / (1 + r**2)) + 0.3 * slip)
    assert float(penetration) == pytest.approx(depth, abs=1e-15)
    np.testing.assert_allclose(np.array(point).ravel(), [0, 0, -depth / 2], atol=1e-15)
    np.testing.assert_allclose(np.array(force).ravel(), [-friction * vt / slip, 0.0, normal], rtol=1e-13)
    # by hand: 4/3 · 5000 · √250 · (1.4e-5)^0.75 = 24.1 N, × 0.768 (tanh 0.6), × 1.225 (damping) = 22.7 N
    assert normal == pytest.approx(22.71, rel=1e-3)


def test_no_dissipation_is_plain_hertz():
    contact = SphereContact("s", "body", (0.0, 0.0, 0.0), 0.05, {**PARAMETERS, "stiffness": 1e6})
    fz = [float(contact_force(contact, ca.DM([0, 0, 0.049]), lambda _: ca.DM([0, 0, w]))[0][2]) for w in (-1, 0, 1)]
    assert fz[0] == fz[1] == fz[2] > 0


def test_contacts_round_trip_through_the_urdf(tmp_path):
    import xml.etree.ElementTree as ET

    c = SphereContact("heel", "foot", (0.1, -0.02, 0.03), 0.035, {**PARAMETERS, "stiffness": 3067776.0},
                      (0.0, 0.0, 1.0), 0.01, "m.osim /heel")
    root = ET.fromstring("<robot>" + "\n".join(contact_lines([c])) + "</robot>")
    assert load_contacts(root, "m.urdf", {"foot"}) == (c,)
    with pytest.raises(UserError, match="contact heel.link"):
        load_contacts(root, "m.urdf", {"shank"})


# -- (b) against OpenSim -----------------------------------------------------------------------------------

def _ours_in_opensim_axes(f, human, coordinates, values, speeds, element):
    """[state][sphere] -> (force, torque about the link origin) in OpenSim's axes, from our element."""
    index = [human.joint_names().index(c) for c in coordinates]
    out = []
    for q_s, v_s in zip(values, speeds):
        q, v = np.zeros(human.pin_model.nq), np.zeros(human.pin_model.nv)
        q[index], v[index] = q_s, v_s
        force, point, _, _ = (np.array(x) for x in f(q, v))
        rows = []
        for k, c in enumerate(element.contacts):
            import pinocchio as pin

            data = human.pin_model.createData()
            pin.framesForwardKinematics(human.pin_model, data, q)
            origin = data.oMf[human.pin_model.getFrameId(c.link)].translation
            torque = np.cross(point[:, k] - origin, force[:, k])
            rows.append((C.T @ force[:, k], C.T @ torque))
        out.append(rows)
    return out


def _errors(ours, theirs) -> tuple[float, float]:
    """Max relative error of the force and of the torque over states and spheres."""
    ef = et = 0.0
    for o_state, t_state in zip(ours, theirs):
        for (force, torque), record in zip(o_state, t_state):
            ef = max(ef, np.linalg.norm(force - record[0:3]) / max(np.linalg.norm(record[0:3]), 1e-300))
            et = max(et, np.linalg.norm(torque - record[3:6]) / max(np.linalg.norm(record[3:6]), 1e-300))
    return ef, et


def ball_grid():
    """(values, speeds) of tilt, tx, ty: the big sphere's penetration, the body's normal and slip speeds, spin."""
    values, speeds = [], []
    location, radius, floor = np.array([0.02, -0.03, 0.01]), 0.05, 0.01
    for tilt in (0.0, 0.4):
        lift = (np.array([[math.cos(tilt), -math.sin(tilt)], [math.sin(tilt), math.cos(tilt)]]) @ location[:2])[1]
        for depth in (-0.004, -1e-4, 0.0, 1e-4, 2e-3, 1e-2):
            for vn in (-0.6, -0.1, 0.0, 0.3):
                for slip in (0.0, 0.02, 0.5):
                    for spin in ((0.0, 2.0) if depth >= 0 else (0.0,)):
                        values.append([tilt, 0.1, floor + radius - depth - lift])
                        speeds.append([spin, slip, -vn])
    return values, speeds


@pytest.mark.slow
@pytest.mark.skipif(not HAS_OPENSIM, reason="opensim is not installed")
def test_ball_against_opensim(tmp_path):
    from iid_pin.opensim.contact_oracle import opensim_contact_records

    human, element, f = _element(_imported(BALL, tmp_path))
    assert [c.name for c in element.contacts] == ["contact", "toe"]
    values, speeds = ball_grid()
    theirs, version = opensim_contact_records(BALL, ["tilt", "tx", "ty"], values, speeds,
                                              ["/forceset/contact", "/forceset/toe"])
    ours = _ours_in_opensim_axes(f, human, ["tilt", "tx", "ty"], values, speeds, element)
    ef, et = _errors(ours, [[np.array(r) for r in s] for s in theirs])
    print(f"OpenSim {version}: {len(values)} states x 2 spheres: force rel. error {ef:.2e}, torque {et:.2e}")
    assert ef < 1e-6 and et < 1e-6


@pytest.mark.slow
@pytest.mark.skipif(not HAS_OPENSIM or not GAIT.is_file(), reason="opensim or 2D_gait.osim missing")
def test_gait_feet_against_opensim(tmp_path):
    from iid_pin.opensim.contact_oracle import opensim_contact_records

    human, element, f = _element(_imported(GAIT, tmp_path))
    names = ["pelvis_tilt", "pelvis_tx", "pelvis_ty", "hip_flexion_r", "knee_angle_r", "ankle_angle_r",
             "hip_flexion_l", "knee_angle_l", "ankle_angle_l"]
    rng = np.random.default_rng(3)
    values, speeds = [], []
    for ty in (0.90, 0.93, 0.95, 1.0):
        for _ in range(4):
            values.append([rng.uniform(-0.1, 0.1), 0.0, ty, *rng.uniform(-0.3, 0.3, 6)])
            speeds.append(list(rng.uniform(-1.0, 1.0, 9)))
    paths = [f"/{c.name}" for c in element.contacts]
    theirs, version = opensim_contact_records(GAIT, names, values, speeds, paths)
    ours = _ours_in_opensim_axes(f, human, names, values, speeds, element)
    ef, et = _errors(ours, [[np.array(r) for r in s] for s in theirs])
    print(f"OpenSim {version}: 2D_gait, {len(values)} states x 4 spheres: force rel. error {ef:.2e}, torque {et:.2e}")
    assert ef < 1e-6 and et < 1e-6


# -- (c) smooth through contact ----------------------------------------------------------------------------

def test_gradient_finite_and_continuous_through_zero_penetration():
    contact = SphereContact("s", "body", (0.0, 0.0, 0.0), 0.05, {**PARAMETERS, "stiffness": 1e6, "dissipation": 1.0,
                                                                 "static_friction": 0.8, "dynamic_friction": 0.8})
    z, w = ca.SX.sym("z"), ca.SX.sym("w", 3)
    force = contact_force(contact, ca.vertcat(0, 0, z), lambda _: w)[0]
    grad = ca.Function("g", [z, w], [ca.jacobian(force, ca.vertcat(z, w))])
    speeds = ca.DM([0.05, 0.0, -0.1])
    at = [np.array(grad(0.05 + s, speeds)) for s in (-1e-7, 0.0, 1e-7)]
    assert all(np.all(np.isfinite(g)) for g in at)
    scale = np.abs(at[1]).max()
    assert np.abs(at[0] - at[2]).max() < 1e-3 * scale          # no jump in the slope at first touch
    far = np.array(grad(0.2, speeds))                            # well above the floor: almost nothing
    assert np.abs(far).max() < 1e-6 * scale


# -- (d) a ball comes to rest carrying its weight ----------------------------------------------------------

@pytest.mark.slow
def test_dropped_ball_rests_where_the_contact_carries_its_weight(tmp_path):
    import pinocchio as pin
    from scipy.integrate import solve_ivp

    ball = {"name": "ball", "link": "ball", "xyz": [0, 0, 0], "radius": 0.05, "plane_height": 0.01,
            "stiffness": 1e6, "dissipation": 1.5, "static_friction": 0.9, "dynamic_friction": 0.6}
    human, element, f = _element(_imported(BALL, tmp_path), {"spheres": [], "add": [ball]})
    model, data = human.pin_model, human.pin_model.createData()
    weight = sum(i.mass for i in model.inertias) * np.linalg.norm(model.gravity.linear)
    ty = human.joint_names().index("ty")

    def rhs(_, x):
        q, v = x[:3], x[3:]
        tau = np.array(f(q, v)[3]).ravel()
        return np.r_[v, pin.aba(model, data, q, v, tau)]

    x0 = np.r_[np.zeros(3), np.zeros(3)]
    x0[ty], x0[3 + human.joint_names().index("tx")] = 0.01 + 0.05 + 0.02, 0.3    # 2 cm above the floor, sliding
    sol = solve_ivp(rhs, (0.0, 1.5), x0, method="LSODA", rtol=1e-8, atol=1e-10)
    q, v = sol.y[:3, -1], sol.y[3:, -1]
    force, _, depth, tau = (np.array(x) for x in f(q, v))
    assert abs(v[ty]) < 1e-5                                # at rest vertically
    tx, tilt = human.joint_names().index("tx"), human.joint_names().index("tilt")
    assert abs(v[tx]) == pytest.approx(0.05 * abs(v[tilt]), rel=3e-2)   # friction made it (nearly) roll
    assert float(force[2, 0]) == pytest.approx(weight, rel=1e-3)
    residual = pin.rnea(model, data, q, np.zeros(3), np.zeros(3)) - tau.ravel()
    assert abs(residual[ty]) < 1e-3 * weight
    assert 0 < depth.ravel()[0] < 0.005


def test_unknown_sphere_is_a_user_error(tmp_path):
    urdf = _imported(BALL, tmp_path)
    with pytest.raises(UserError, match=r"forces.ground.spheres\[0\]"):
        _element(urdf, {"spheres": ["heel"]})
    with pytest.raises(UserError, match=r"forces.ground.add\[0\].link"):
        _element(urdf, {"add": [{"name": "b", "link": "nope", "xyz": [0, 0, 0], "radius": 0.1}]})
