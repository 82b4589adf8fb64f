"""iid_pin.model.symbolic against numeric Pinocchio (the oracle) and against plain physics."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from iid_pin.base.errors import UserError
from iid_pin.model.symbolic import SymbolicDynamics

from tests.paths import ROOT

TOL = 1e-9
N_STATES = 10
GRAVITY = 9.81

# A small planar robot like our jumper's root: prismatic x, prismatic z, revolute about -y, then a
# chain with a -y knee, an unaligned prismatic, a continuous joint, a fixed body and an op frame.
HAND_BUILT_URDF = """<?xml version="1.0"?>
<robot name="hand_built">
  <link name="ground"/>
  <link name="root_x_link"/>
  <link name="root_z_link"/>
  <link name="foot">
    <inertial><origin xyz="0.05 0 0.02"/><mass value="2.0"/>
      <inertia ixx="0.01" iyy="0.02" izz="0.015" ixy="0.001" ixz="0.002" iyz="-0.001"/></inertial>
  </link>
  <link name="shank">
    <inertial><origin xyz="0 0.01 0.2" rpy="0.1 0.2 0.3"/><mass value="7.0"/>
      <inertia ixx="0.1" iyy="0.12" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="slider">
    <inertial><origin xyz="0.02 0 0.1"/><mass value="3.0"/>
      <inertia ixx="0.03" iyy="0.03" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="wheel">
    <inertial><origin xyz="0 0 0.05"/><mass value="1.5"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="payload">
    <inertial><origin xyz="0.1 0 0"/><mass value="4.0"/>
      <inertia ixx="0.02" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="toe"/>
  <joint name="root_x" type="prismatic"><parent link="ground"/><child link="root_x_link"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="0" velocity="10"/></joint>
  <joint name="root_z" type="prismatic"><parent link="root_x_link"/><child link="root_z_link"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="0" velocity="10"/></joint>
  <joint name="root_pitch" type="revolute"><parent link="root_z_link"/><child link="foot"/>
    <axis xyz="0 -1 0"/><limit lower="-1.5" upper="1.5" effort="0" velocity="10"/></joint>
  <joint name="ankle" type="revolute"><parent link="foot"/><child link="shank"/>
    <origin xyz="0.04 0 0.08" rpy="0 0.1 0"/><axis xyz="0 -1 0"/>
    <limit lower="-1" upper="1" effort="0" velocity="10"/></joint>
  <joint name="slide" type="prismatic"><parent link="shank"/><child link="slider"/>
    <origin xyz="0 0 0.45"/><axis xyz="0 0.6 0.8"/><limit lower="-0.1" upper="0.1" effort="0" velocity="10"/></joint>
  <joint name="spin" type="continuous"><parent link="slider"/><child link="wheel"/>
    <origin xyz="0 0 0.2" rpy="0.3 0 0"/><axis xyz="0 -1 0"/></joint>
  <joint name="weld" type="fixed"><parent link="wheel"/><child link="payload"/>
    <origin xyz="0 0.1 0.1" rpy="0.2 -0.4 0.5"/></joint>
  <joint name="toe_joint" type="fixed"><parent link="foot"/><child link="toe"/>
    <origin xyz="0.15 0 -0.03"/></joint>
</robot>
"""


def _robots_dir() -> Path | None:
    """example-robot-data's robots/ directory, found through the distribution's file list."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in dist.files or []:
        parts = Path(str(f)).parts
        if "robots" in parts and str(f).endswith(".urdf"):
            path = Path(dist.locate_file(f))
            return path.parents[len(parts) - parts.index("robots") - 2]
    return None


def _robot_urdf(relative: str) -> Path:
    robots = _robots_dir()
    if robots is None or not (robots / relative).exists():
        pytest.skip(f"example-robot-data's {relative} is not installed")
    return robots / relative


def _all_joint_types_model() -> pin.Model:
    """A chain with every joint type the native backend supports, random placements and inertias."""
    axis = np.array([0.0, 0.6, 0.8])
    joint_types = [
        pin.JointModelFreeFlyer(),
        pin.JointModelRX(),
        pin.JointModelRY(),
        pin.JointModelRZ(),
        pin.JointModelRevoluteUnaligned(axis),
        pin.JointModelPX(),
        pin.JointModelPY(),
        pin.JointModelPZ(),
        pin.JointModelPrismaticUnaligned(axis),
        pin.JointModelRUBX(),
        pin.JointModelRUBY(),
        pin.JointModelRUBZ(),
        pin.JointModelHY(0.1),
        pin.JointModelHelicalUnaligned(axis, -0.2),
        pin.JointModelTranslation(),
        pin.JointModelSpherical(),
        pin.JointModelPlanar(),
    ]
    rng = np.random.default_rng(7)

    def placement():
        return pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(scale=0.3, size=3))

    def inertia():
        c = rng.normal(scale=0.1, size=3)
        a = rng.normal(size=(3, 3))
        return pin.Inertia(float(rng.uniform(0.5, 3.0)), c, 0.1 * (a @ a.T) + 0.01 * np.eye(3))

    model = pin.Model()
    model.name = "all_joint_types"
    parent = 0
    for k, joint in enumerate(joint_types):
        # branch once so that the tree is not a single chain
        where = 2 if k == 9 else parent
        parent = model.addJoint(where, joint, placement(), f"j{k}_{joint.shortname()}")
        model.appendBodyToJoint(parent, inertia(), pin.SE3.Identity())
        model.addFrame(pin.Frame(f"op{k}", parent, placement(), pin.FrameType.OP_FRAME))
    model.armature = rng.uniform(0.0, 0.2, model.nv)
    model.gravity = pin.Motion(np.array([0.3, -0.2, -GRAVITY]), np.zeros(3))
    return model


def _load_case(case: str, tmp_dir: Path) -> pin.Model:
    if case == "human":
        return pin.buildModelFromUrdf(str(_robot_urdf("human_description/robots/human.urdf")))
    if case == "solo12_free_flyer":
        urdf = _robot_urdf("solo_description/robots/solo12.urdf")
        return pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    if case == "kinova_continuous":
        return pin.buildModelFromUrdf(str(_robot_urdf("kinova_description/robots/kinova.urdf")))
    if case in ("svj", "svja"):
        urdf = ROOT / "urdf" / f"{case}.urdf"
        if not urdf.exists():
            pytest.skip(f"{urdf} does not exist yet (written by another helper)")
        return pin.buildModelFromUrdf(str(urdf))
    if case == "hand_built":
        path = tmp_dir / "hand_built.urdf"
        path.write_text(HAND_BUILT_URDF)
        return pin.buildModelFromUrdf(str(path))
    if case == "all_joint_types":
        return _all_joint_types_model()
    raise AssertionError(case)


CASES = ["human", "solo12_free_flyer", "kinova_continuous", "svj", "svja", "hand_built", "all_joint_types"]


def _random_states(model: pin.Model, rng: np.random.Generator):
    """N_STATES (q, v, a) with q from pin.randomConfiguration inside finite (clipped) limits."""
    lower = np.clip(model.lowerPositionLimit, -2.0, 2.0)
    upper = np.clip(model.upperPositionLimit, -2.0, 2.0)
    for _ in range(N_STATES):
        q = pin.randomConfiguration(model, lower, upper)
        yield q, rng.normal(size=model.nv), rng.normal(size=model.nv)


def _max_err(x, y) -> float:
    x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    assert x.shape == y.shape
    return float(np.max(np.abs(x - y))) if x.size else 0.0


# the full human model takes the longest to build and compare: slow (the other cases stay in the inner loop)
@pytest.fixture(scope="module", params=[pytest.param(c, marks=pytest.mark.slow) if c == "human" else c for c in CASES])
def comparison(request, tmp_path_factory):
    """Max abs differences symbolic vs numeric Pinocchio over random states, per quantity."""
    model = _load_case(request.param, tmp_path_factory.mktemp(request.param))
    data = model.createData()
    sd = SymbolicDynamics(model)
    fns = sd.functions()
    frame_names = [f.name for f in model.frames]
    errors = dict.fromkeys(
        ["rnea", "com", "com_velocity", "angular_momentum", "integrate", "frame_rotation", "frame_position",
         "frame_jacobian", "frame_velocity"],
        0.0,
    )

    def record(key, symbolic, numeric):
        errors[key] = max(errors[key], _max_err(symbolic, numeric))

    states = list(_random_states(model, np.random.default_rng(0)))
    for q, v, a in states:
        record("rnea", fns["rnea"](q, v, a), pin.rnea(model, data, q, v, a))
        pin.centerOfMass(model, data, q, v)
        record("com", fns["com"](q), data.com[0])
        record("com_velocity", fns["com_velocity"](q, v), data.vcom[0])
        record("angular_momentum", fns["angular_momentum"](q, v),
               pin.computeCentroidalMomentum(model, data, q, v).angular)
        record("integrate", fns["integrate"](q, 0.5 * v), pin.integrate(model, q, 0.5 * v))
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        pin.computeJointJacobians(model, data, q)
        for name in frame_names:
            fid = model.getFrameId(name)
            R, p = sd.frame_pose(q, name)
            record("frame_rotation", R, data.oMf[fid].rotation)
            record("frame_position", p, data.oMf[fid].translation)
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            record("frame_jacobian", sd.frame_jacobian(q, name), J)
            vel = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            record("frame_velocity", sd.frame_velocity(q, v, name), vel.vector)
    return dict(case=request.param, model=model, sd=sd, errors=errors, states=states)


@pytest.mark.parametrize(
    "quantity",
    ["rnea", "com", "com_velocity", "angular_momentum", "integrate", "frame_rotation", "frame_position",
     "frame_jacobian", "frame_velocity"],
)
def test_matches_pinocchio(comparison, quantity):
    err = comparison["errors"][quantity]
    assert err <= TOL, f"{comparison['case']}: {quantity} differs from pinocchio by {err:.3g}"


def test_mapped_functions_equal_per_sample(comparison):
    """Function.map(5) over nodes gives each node's own value."""
    model, sd = comparison["model"], comparison["sd"]
    states = comparison["states"][:5]
    Q, V, A = (np.column_stack([s[k] for s in states]) for k in range(3))
    fns = sd.functions()
    tau_map = np.asarray(fns["rnea"].map(5)(Q, V, A))
    com_map = np.asarray(fns["com"].map(5)(Q))
    vcom_map = np.asarray(fns["com_velocity"].map(5)(Q, V))
    assert tau_map.shape == (model.nv, 5) and com_map.shape == (3, 5)
    for k, (q, v, a) in enumerate(states):
        assert _max_err(tau_map[:, k], sd.rnea(q, v, a)) <= 1e-12
        assert _max_err(com_map[:, k], sd.com(q)) <= 1e-12
        assert _max_err(vcom_map[:, k], sd.com_velocity(q, v)) <= 1e-12


def test_total_mass_and_neutral(comparison):
    model, sd = comparison["model"], comparison["sd"]
    assert sd.total_mass == pytest.approx(pin.computeTotalMass(model), rel=1e-12)
    np.testing.assert_array_equal(sd.neutral(), pin.neutral(model))
    assert (sd.nq, sd.nv) == (model.nq, model.nv)


def test_mx_arguments_give_the_same_values(comparison):
    """Methods accept MX (as an NLP builds them) and agree with the numeric evaluation."""
    model, sd = comparison["model"], comparison["sd"]
    q_num, v_num, a_num = comparison["states"][0]
    q, v, a = ca.MX.sym("q", model.nq), ca.MX.sym("v", model.nv), ca.MX.sym("a", model.nv)
    frame = model.frames[model.nframes - 1].name
    R, p = sd.frame_pose(q, frame)
    f = ca.Function("mx_check", [q, v, a], [sd.rnea(q, v, a), R, p, sd.frame_jacobian(q, frame)])
    tau, R_num, p_num, J_num = f(q_num, v_num, a_num)
    assert _max_err(tau, sd.rnea(q_num, v_num, a_num)) <= 1e-12
    assert _max_err(p_num, sd.frame_position(q_num, frame)) <= 1e-12
    assert _max_err(J_num, sd.frame_jacobian(q_num, frame)) <= 1e-12


# --- physics checks that do not lean on Pinocchio ------------------------------------------------


@pytest.fixture(scope="module")
def hand_built(tmp_path_factory) -> SymbolicDynamics:
    path = tmp_path_factory.mktemp("hand_built") / "hand_built.urdf"
    path.write_text(HAND_BUILT_URDF)
    return SymbolicDynamics(pin.buildModelFromUrdf(str(path)))


def test_planar_root_carries_weight_and_inertia(hand_built):
    """Static root_z force is M g, root_x force under unit root_x acceleration is M, at any posture."""
    sd = hand_built
    model = sd.model
    mass = 2.0 + 7.0 + 3.0 + 1.5 + 4.0
    assert sd.total_mass == pytest.approx(mass)
    ix = model.joints[model.getJointId("root_x")].idx_v
    iz = model.joints[model.getJointId("root_z")].idx_v
    zero = np.zeros(model.nv)
    unit_x = np.eye(model.nv)[ix]
    for _ in range(3):
        q = pin.randomConfiguration(model)
        static = np.asarray(sd.rnea(q, zero, zero)).ravel()
        assert static[iz] == pytest.approx(mass * GRAVITY, rel=1e-12)
        assert static[ix] == pytest.approx(0.0, abs=1e-12)
        pushed = np.asarray(sd.rnea(q, zero, unit_x)).ravel()
        assert pushed[ix] - static[ix] == pytest.approx(mass, rel=1e-12)


def test_axis_minus_y_pitch_raises_the_toe(hand_built):
    """A positive root_pitch about (0,-1,0) rotates +x towards +z: the toe (ahead of the foot) rises."""
    sd = hand_built
    q = sd.neutral()
    z0 = float(sd.frame_position(q, "toe")[2])
    q[sd.model.joints[sd.model.getJointId("root_pitch")].idx_q] = 0.2
    assert float(sd.frame_position(q, "toe")[2]) > z0 + 0.02
    R, _ = sd.frame_pose(q, "foot")
    np.testing.assert_allclose(np.asarray(R) @ [1, 0, 0], [np.cos(0.2), 0, np.sin(0.2)], atol=1e-15)


@pytest.mark.parametrize("scale", [1e-8, 3e-3, 2e-2, 1.0, 4.0])
def test_integrate_small_and_large_steps(scale):
    """pin.integrate on both sides of the small-angle series switch and beyond half a turn."""
    model = _all_joint_types_model()
    sd = SymbolicDynamics(model)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        v = scale * rng.normal(size=model.nv)
        assert _max_err(sd.integrate(q, v), pin.integrate(model, q, v)) <= 1e-12


def test_exp_map_coefficients_near_the_series_switch():
    """sin t/t, (1-cos t)/t^2, (t-sin t)/t^3 and cos(t/2) to 1e-12 (relative) around the Taylor switch."""
    from iid_pin.model import symbolic

    def series(t2, first, step):
        """sum_k first_k t2^k with first_0 = first and ratio step(k)."""
        total, term = 0.0, first
        for k in range(12):
            total += term
            term *= t2 * step(k)
        return total

    expected = {
        symbolic._sin_over_theta: lambda t2: series(t2, 1.0, lambda k: -1 / ((2 * k + 2) * (2 * k + 3))),
        symbolic._one_minus_cos_over_theta_sq: lambda t2: series(
            t2, 0.5, lambda k: -1 / ((2 * k + 3) * (2 * k + 4))
        ),
        symbolic._theta_minus_sin_over_theta_cube: lambda t2: series(
            t2, 1 / 6, lambda k: -1 / ((2 * k + 4) * (2 * k + 5))
        ),
    }
    for t2 in [0.0, 1e-6, 0.99e-4, 1.01e-4, 1e-3, 1e-2]:
        for fn, exact in expected.items():
            assert float(fn(ca.DM(t2))) == pytest.approx(exact(t2), rel=1e-12), (fn, t2)
        w = ca.DM([np.sqrt(t2), 0, 0])
        assert float(symbolic._exp_quaternion(w)[3]) == pytest.approx(np.cos(np.sqrt(t2) / 2), rel=1e-12)


def test_integrate_has_finite_derivatives_at_zero_velocity():
    """The exp-map series keep d(integrate)/dv finite at v = 0 (NLPs start there)."""
    model = _all_joint_types_model()
    sd = SymbolicDynamics(model)
    q, v = ca.SX.sym("q", model.nq), ca.SX.sym("v", model.nv)
    out = sd.integrate(q, v)
    f = ca.Function("dintegrate", [q, v], [ca.jacobian(out, v), ca.hessian(ca.sumsqr(out), v)[0]])
    q0 = pin.neutral(model)
    jac, hess = (np.asarray(x) for x in f(q0, np.zeros(model.nv)))
    assert np.isfinite(jac).all() and np.isfinite(hess).all()
    eps = 1e-6
    fd = np.column_stack(
        [(pin.integrate(model, q0, eps * e) - pin.integrate(model, q0, -eps * e)) / (2 * eps)
         for e in np.eye(model.nv)]
    )
    np.testing.assert_allclose(jac, fd, atol=1e-8)


# --- errors ----------------------------------------------------------------------------------------


def test_unknown_frame_is_a_user_error_naming_it(hand_built):
    sd = hand_built
    with pytest.raises(UserError, match="no_such_frame"):
        sd.frame_position(sd.neutral(), "no_such_frame")


def test_unsupported_joint_type_is_named():
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelUniversal(np.array([1.0, 0, 0]), np.array([0, 1.0, 0])),
                           pin.SE3.Identity(), "u")
    model.appendBodyToJoint(joint, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    with pytest.raises(NotImplementedError, match="JointModelUniversal"):
        SymbolicDynamics(model, backend="native")


def test_pinocchio_casadi_backend_agrees_with_native():
    """Where pinocchio.casadi exists (conda builds) both backends give the same numbers."""
    pytest.importorskip("pinocchio.casadi")
    model = _all_joint_types_model()
    native, cpin = SymbolicDynamics(model, backend="native"), SymbolicDynamics(model, backend="auto")
    assert cpin.backend == "pinocchio.casadi"
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    v, a = np.ones(model.nv), -np.ones(model.nv)
    assert _max_err(native.rnea(q, v, a), cpin.rnea(q, v, a)) <= TOL
    assert _max_err(native.com_velocity(q, v), cpin.com_velocity(q, v)) <= TOL
    frame = model.frames[-1].name
    assert _max_err(native.frame_jacobian(q, frame), cpin.frame_jacobian(q, frame)) <= TOL
    assert _max_err(native.integrate(q, v), cpin.integrate(q, v)) <= TOL
