"""CasADi symbolic kinematics and dynamics of a parsed ``pin.Model``.

``SymbolicDynamics`` gives the symbolic counterparts of Pinocchio's numeric algorithms (RNEA with
gravity and armature, frame placements, velocities and Jacobians, centre of mass, ``integrate``).
The PyPI ``pin`` wheels have no ``pinocchio.casadi``, so the default backend is our own recursive
Newton-Euler in CasADi SX driven by the model's joints, placements and inertias.  Where
``pinocchio.casadi`` imports (conda-forge builds) it is used instead, behind the same API.

Conventions are Pinocchio's: spatial motions are ``[linear; angular]`` in the joint's local frame,
quaternions are stored ``(x, y, z, w)``, frame Jacobians and velocities are LOCAL_WORLD_ALIGNED.
Every public method accepts CasADi SX, MX or DM or numpy input: each is a named CasADi Function,
built once from SX symbols on first use and then called on the arguments.
"""

from __future__ import annotations

import importlib
import re
from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np
import pinocchio as pin

from iid_pin.base.errors import UserError

_SMALL_ANGLE_SQ = 1e-4  # below this squared angle the exp-map coefficients use their Taylor series

# ----------------------------------------------------------------------------------------------
# 3-vector and rotation helpers (casadi column vectors)
# ----------------------------------------------------------------------------------------------


def _skew(w):
    """Cross-product matrix [w]x of a 3-vector."""
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]),
        ca.horzcat(w[2], 0, -w[0]),
        ca.horzcat(-w[1], w[0], 0),
    )


def _rotation_about(axis: np.ndarray, c, s):
    """Rotation by the angle with cosine c and sine s about the unit ``axis`` (Rodrigues)."""
    k = ca.DM(_skew(ca.DM(axis)))
    return ca.DM.eye(3) + s * k + (1 - c) * (k @ k)


def _quaternion_matrix(quat):
    """Rotation matrix of a quaternion stored (x, y, z, w), as Eigen's (no normalisation)."""
    x, y, z, w = quat[0], quat[1], quat[2], quat[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def _quaternion_product(q1, q2):
    """Hamilton product of quaternions stored (x, y, z, w)."""
    v1, w1 = q1[0:3], q1[3]
    v2, w2 = q2[0:3], q2[3]
    return ca.vertcat(w1 * v2 + w2 * v1 + ca.cross(v1, v2), w1 * w2 - ca.dot(v1, v2))


def _first_order_normalize(x):
    """One Newton step towards unit norm, as Pinocchio applies after Lie-group integration."""
    return x * (3 - ca.dot(x, x)) / 2


def _series_or_exact(theta_sq, series: Callable, exact: Callable):
    """``exact(theta)`` away from zero, ``series(theta_sq)`` near it; derivatives stay finite."""
    safe_theta = ca.sqrt(ca.fmax(theta_sq, _SMALL_ANGLE_SQ))
    return ca.if_else(theta_sq < _SMALL_ANGLE_SQ, series(theta_sq), exact(safe_theta))


def _sin_over_theta(theta_sq):
    """sin(t)/t as a function of t^2."""
    return _series_or_exact(theta_sq, lambda t2: 1 - t2 / 6 + t2 * t2 / 120, lambda t: ca.sin(t) / t)


def _one_minus_cos_over_theta_sq(theta_sq):
    """(1 - cos t)/t^2 as a function of t^2."""
    return _series_or_exact(
        theta_sq, lambda t2: 0.5 - t2 / 24 + t2 * t2 / 720, lambda t: 2 * ca.sin(t / 2) ** 2 / t**2
    )


def _theta_minus_sin_over_theta_cube(theta_sq):
    """(t - sin t)/t^3 as a function of t^2."""
    return _series_or_exact(
        theta_sq, lambda t2: 1.0 / 6 - t2 / 120 + t2 * t2 / 5040, lambda t: (t - ca.sin(t)) / t**3
    )


def _exp_quaternion(w):
    """Unit quaternion (x, y, z, w) of the rotation vector w (finite derivatives at w = 0)."""
    theta_sq = ca.dot(w, w)
    half_sinc = 0.5 * _sin_over_theta(theta_sq / 4)  # sin(t/2)/t
    cos_half = _series_or_exact(
        theta_sq, lambda t2: 1 - t2 / 8 + t2 * t2 / 384, lambda t: ca.cos(t / 2)
    )
    return ca.vertcat(half_sinc * w, cos_half)


def _se3_left_jacobian(w):
    """V(w) = I + (1-cos t)/t^2 [w]x + (t - sin t)/t^3 [w]x^2: translation part of exp6."""
    theta_sq = ca.dot(w, w)
    k = _skew(w)
    return ca.DM.eye(3) + _one_minus_cos_over_theta_sq(theta_sq) * k + (
        _theta_minus_sin_over_theta_cube(theta_sq) * (k @ k)
    )


def _complex_product(a, b):
    """(cos, sin) pair of the sum of two angles given as (cos, sin) pairs."""
    return ca.vertcat(a[0] * b[0] - a[1] * b[1], a[1] * b[0] + a[0] * b[1])


# ----------------------------------------------------------------------------------------------
# Spatial algebra, Pinocchio conventions: motion (v, w), force (f, n), placement (R, p) = aMb
# ----------------------------------------------------------------------------------------------


def _act_inv_motion(R, p, v, w):
    """aMb.actInv(motion in a) -> motion in b."""
    return R.T @ (v - ca.cross(p, w)), R.T @ w


def _act_force(R, p, f, n):
    """aMb.act(force in b) -> force in a."""
    f_a = R @ f
    return f_a, R @ n + ca.cross(p, f_a)


def _cross_motion(v1, w1, v2, w2):
    """Spatial motion cross product m1 x m2."""
    return ca.cross(w1, v2) + ca.cross(v1, w2), ca.cross(w1, w2)


def _cross_force(v, w, f, n):
    """Spatial motion-force cross product m x* f."""
    return ca.cross(w, f), ca.cross(w, n) + ca.cross(v, f)


@dataclass(frozen=True)
class _BodyInertia:
    """Spatial inertia: mass, centre of mass c and rotational inertia about c, in the joint frame."""

    mass: float
    lever: ca.DM
    rotational: ca.DM

    def times(self, v, w):
        """Momentum (f, n) = I * motion."""
        f = self.mass * (v - ca.cross(self.lever, w))
        return f, self.rotational @ w + ca.cross(self.lever, f)


# ----------------------------------------------------------------------------------------------
# Joint types: transform q_j -> (R, p), constant motion subspace S (6 x nv), integrate(q_j, v_j)
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Joint:
    """One joint: its slices of q and v and its kinematics in the joint frame."""

    kind: str
    idx_q: int
    nq: int
    idx_v: int
    nv: int
    transform: Callable  # q_j -> (R 3x3, p 3x1)
    subspace: np.ndarray  # 6 x nv, [linear; angular], configuration independent
    integrate: Callable  # (q_j, v_j) -> q_j after moving along v_j for unit time


def _vector_add(q, v):
    return q + v


def _subspace(linear: np.ndarray, angular: np.ndarray) -> np.ndarray:
    return np.vstack([np.reshape(linear, (3, -1)), np.reshape(angular, (3, -1))])


def _revolute(axis: np.ndarray) -> dict:
    """Revolute joint about ``axis`` (RX/RY/RZ/RevoluteUnaligned), q = angle."""
    return dict(
        transform=lambda q: (_rotation_about(axis, ca.cos(q[0]), ca.sin(q[0])), ca.DM.zeros(3)),
        subspace=_subspace(np.zeros(3), axis),
        integrate=_vector_add,
    )


def _revolute_unbounded(axis: np.ndarray) -> dict:
    """Continuous joint about ``axis`` (RUBX/Y/Z/RevoluteUnboundedUnaligned), q = (cos, sin)."""

    def integrate(q, v):
        return _first_order_normalize(_complex_product(q, ca.vertcat(ca.cos(v[0]), ca.sin(v[0]))))

    return dict(
        transform=lambda q: (_rotation_about(axis, q[0], q[1]), ca.DM.zeros(3)),
        subspace=_subspace(np.zeros(3), axis),
        integrate=integrate,
    )


def _prismatic(axis: np.ndarray) -> dict:
    """Prismatic joint along ``axis`` (PX/PY/PZ/PrismaticUnaligned), q = displacement."""
    return dict(
        transform=lambda q: (ca.DM.eye(3), q[0] * ca.DM(axis)),
        subspace=_subspace(axis, np.zeros(3)),
        integrate=_vector_add,
    )


def _helical(axis: np.ndarray, pitch: float) -> dict:
    """Helical joint (HX/HY/HZ/HelicalUnaligned): rotation q about axis and translation pitch*q."""
    return dict(
        transform=lambda q: (
            _rotation_about(axis, ca.cos(q[0]), ca.sin(q[0])),
            pitch * q[0] * ca.DM(axis),
        ),
        subspace=_subspace(pitch * axis, axis),
        integrate=_vector_add,
    )


def _translation() -> dict:
    """3-dof translation joint, q = (x, y, z) in the parent frame."""
    return dict(
        transform=lambda q: (ca.DM.eye(3), q[0:3]),
        subspace=_subspace(np.eye(3), np.zeros((3, 3))),
        integrate=_vector_add,
    )


def _spherical() -> dict:
    """Ball joint, q = quaternion (x, y, z, w), v = angular velocity in the child frame."""

    def integrate(q, v):
        return _first_order_normalize(_quaternion_product(q, _exp_quaternion(v)))

    return dict(
        transform=lambda q: (_quaternion_matrix(q), ca.DM.zeros(3)),
        subspace=_subspace(np.zeros((3, 3)), np.eye(3)),
        integrate=integrate,
    )


def _free_flyer() -> dict:
    """Free joint, q = (position, quaternion x y z w), v = (linear, angular) in the child frame."""

    def integrate(q, v):
        rot = _quaternion_matrix(q[3:7])
        position = q[0:3] + rot @ (_se3_left_jacobian(v[3:6]) @ v[0:3])
        quat = _quaternion_product(q[3:7], _exp_quaternion(v[3:6]))
        # Pinocchio keeps the result on the same hemisphere as q
        quat = ca.if_else(ca.dot(quat, q[3:7]) < 0, -quat, quat)
        return ca.vertcat(position, _first_order_normalize(quat))

    return dict(
        transform=lambda q: (_quaternion_matrix(q[3:7]), q[0:3]),
        subspace=np.eye(6),
        integrate=integrate,
    )


def _planar() -> dict:
    """Planar joint in the x-y plane, q = (x, y, cos, sin), v = (vx, vy, wz) in the child frame."""
    select = np.zeros((6, 3))
    select[0, 0] = select[1, 1] = select[5, 2] = 1.0

    def transform(q):
        c, s = q[2], q[3]
        rot = ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
        return rot, ca.vertcat(q[0], q[1], 0)

    def integrate(q, v):
        w = v[2]
        a = _sin_over_theta(w * w)
        b = _one_minus_cos_over_theta_sq(w * w) * w
        step = ca.vertcat(a * v[0] - b * v[1], b * v[0] + a * v[1])
        c, s = q[2], q[3]
        position = q[0:2] + ca.vertcat(c * step[0] - s * step[1], s * step[0] + c * step[1])
        rot = _first_order_normalize(_complex_product(q[2:4], ca.vertcat(ca.cos(w), ca.sin(w))))
        return ca.vertcat(position, rot)

    return dict(transform=transform, subspace=select, integrate=integrate)


_CANONICAL_AXES = {"X": np.array([1.0, 0, 0]), "Y": np.array([0, 1.0, 0]), "Z": np.array([0, 0, 1.0])}


def _unbounded_axis(jmodel) -> np.ndarray:
    """Axis of a RevoluteUnboundedUnaligned joint, read from its motion subspace: pin 4.1's Python
    binding of that joint exposes no ``axis``."""
    jdata = jmodel.createData()
    jmodel.calc(jdata, np.array([1.0, 0.0]))
    return np.asarray(jdata.S).reshape(6)[3:6]


def _joint_kinematics(jmodel) -> dict:
    """Dispatch on a Pinocchio joint model's type; NotImplementedError for unsupported types."""
    kind = jmodel.shortname()
    suffix = kind[-1]
    if kind in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return _revolute(_CANONICAL_AXES[suffix])
    if kind == "JointModelRevoluteUnaligned":
        return _revolute(np.asarray(jmodel.extract().axis, dtype=float))
    if kind in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"):
        return _revolute_unbounded(_CANONICAL_AXES[suffix])
    if kind == "JointModelRevoluteUnboundedUnaligned":
        return _revolute_unbounded(_unbounded_axis(jmodel))
    if kind in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        return _prismatic(_CANONICAL_AXES[suffix])
    if kind == "JointModelPrismaticUnaligned":
        return _prismatic(np.asarray(jmodel.extract().axis, dtype=float))
    if kind in ("JointModelHX", "JointModelHY", "JointModelHZ"):
        return _helical(_CANONICAL_AXES[suffix], float(jmodel.extract().pitch))
    if kind == "JointModelHelicalUnaligned":
        helical = jmodel.extract()
        return _helical(np.asarray(helical.axis, dtype=float), float(helical.pitch))
    if kind == "JointModelTranslation":
        return _translation()
    if kind == "JointModelSpherical":
        return _spherical()
    if kind == "JointModelFreeFlyer":
        return _free_flyer()
    if kind == "JointModelPlanar":
        return _planar()
    raise NotImplementedError(
        f"iid_pin.model.symbolic: joint type {kind} is not supported by the built-in CasADi "
        "backend (supported: revolute, continuous, prismatic, helical, translation, spherical, "
        "planar, free-flyer)"
    )


def _build_joints(model: pin.Model) -> list[_Joint | None]:
    """Joint list aligned with ``model.joints`` (index 0, the universe, is None)."""
    joints: list[_Joint | None] = [None]
    for jid in range(1, model.njoints):
        jmodel = model.joints[jid]
        spec = _joint_kinematics(jmodel)
        joints.append(
            _Joint(
                kind=jmodel.shortname(),
                idx_q=jmodel.idx_q,
                nq=jmodel.nq,
                idx_v=jmodel.idx_v,
                nv=jmodel.nv,
                **spec,
            )
        )
    return joints


def _placement(se3: pin.SE3) -> tuple[ca.DM, ca.DM]:
    return ca.DM(np.asarray(se3.rotation)), ca.DM(np.asarray(se3.translation))


# ----------------------------------------------------------------------------------------------
# Backends: expressions on SX symbols
# ----------------------------------------------------------------------------------------------


class _NativeBackend:
    """Our own CasADi implementation of Pinocchio's algorithms (RNEA, kinematics, CoM, Jacobians)."""

    name = "native"

    def __init__(self, model: pin.Model):
        self.model = model
        self.joints = _build_joints(model)
        self.parents = [int(p) for p in model.parents]
        self.joint_placements = [_placement(m) for m in model.jointPlacements]
        self.inertias = [
            _BodyInertia(float(i.mass), ca.DM(np.asarray(i.lever)), ca.DM(np.asarray(i.inertia)))
            for i in model.inertias
        ]
        self.frame_parents = [int(f.parentJoint) for f in model.frames]
        self.frame_placements = [_placement(f.placement) for f in model.frames]
        self.armature = np.asarray(model.armature, dtype=float).reshape(-1)
        self.gravity = (
            ca.DM(np.asarray(model.gravity.linear)),
            ca.DM(np.asarray(model.gravity.angular)),
        )

    # -- per-joint pieces --------------------------------------------------------------------
    def _q(self, q, jid):
        j = self.joints[jid]
        return q[j.idx_q : j.idx_q + j.nq]

    def _v(self, v, jid):
        j = self.joints[jid]
        return v[j.idx_v : j.idx_v + j.nv]

    def _joint_motion(self, jid, vj):
        """S * vj split into (linear, angular)."""
        s = ca.DM(self.joints[jid].subspace)
        m = s @ vj
        return m[0:3], m[3:6]

    def _support(self, jid=None) -> list[int]:
        """Joints from the root to ``jid`` in increasing index order (all joints if None)."""
        if jid is None:
            return list(range(1, len(self.joints)))
        chain = []
        while jid > 0:
            chain.append(jid)
            jid = self.parents[jid]
        return chain[::-1]

    def _parent_placements(self, q, joints):
        """liMi = jointPlacement * joint transform, for the given joints."""
        out = {}
        for jid in joints:
            Rj, pj = self.joints[jid].transform(self._q(q, jid))
            Rp, pp = self.joint_placements[jid]
            out[jid] = (Rp @ Rj, pp + Rp @ pj)
        return out

    def _world_placements(self, limi, joints):
        """oMi from liMi (joint 0: identity); ``joints`` closed under parents, in index order."""
        out = {0: (ca.DM.eye(3), ca.DM.zeros(3))}
        for jid in joints:
            Ro, po = out[self.parents[jid]]
            R, p = limi[jid]
            out[jid] = (Ro @ R, po + Ro @ p)
        return out

    def _velocities(self, limi, v, joints):
        """Spatial velocity of each joint frame, in that frame (joint 0: zero)."""
        out = {0: (ca.DM.zeros(3), ca.DM.zeros(3))}
        for jid in joints:
            vp, wp = _act_inv_motion(*limi[jid], *out[self.parents[jid]])
            vj, wj = self._joint_motion(jid, self._v(v, jid))
            out[jid] = (vp + vj, wp + wj)
        return out

    def _kinematics(self, q, v=None, upto=None):
        """(oMi, local velocities or None) for the support of joint ``upto`` (all joints if None)."""
        joints = self._support(upto)
        limi = self._parent_placements(q, joints)
        oMi = self._world_placements(limi, joints)
        return oMi, None if v is None else self._velocities(limi, v, joints)

    # -- algorithms ----------------------------------------------------------------------------
    def rnea(self, q, v, a):
        joints = self._support()
        limi = self._parent_placements(q, joints)
        vel = self._velocities(limi, v, joints)
        n = len(self.joints)
        acc = [(-self.gravity[0], -self.gravity[1])] + [None] * (n - 1)
        forces = [None] * n
        for jid in range(1, n):
            R, p = limi[jid]
            ap, alp = _act_inv_motion(R, p, *acc[self.parents[jid]])
            vj, wj = self._joint_motion(jid, self._v(v, jid))
            aj, alj = self._joint_motion(jid, self._v(a, jid))
            cv, cw = _cross_motion(*vel[jid], vj, wj)
            acc[jid] = (ap + aj + cv, alp + alj + cw)
            f, nn = self.inertias[jid].times(*acc[jid])
            h = self.inertias[jid].times(*vel[jid])
            bf, bn = _cross_force(*vel[jid], *h)
            forces[jid] = (f + bf, nn + bn)
        tau = [None] * n
        for jid in range(n - 1, 0, -1):
            f, nn = forces[jid]
            tau[jid] = ca.DM(self.joints[jid].subspace).T @ ca.vertcat(f, nn)
            parent = self.parents[jid]
            if parent > 0:
                pf, pn = _act_force(*limi[jid], f, nn)
                forces[parent] = (forces[parent][0] + pf, forces[parent][1] + pn)
        ordered = [None] * self.model.nv
        for jid in range(1, n):
            j = self.joints[jid]
            for k in range(j.nv):
                ordered[j.idx_v + k] = tau[jid][k]
        return ca.vertcat(*ordered) + ca.DM(self.armature) * a

    def frame_pose(self, q, fid):
        jid = self.frame_parents[fid]
        oMi, _ = self._kinematics(q, upto=jid)
        Ro, po = oMi[jid]
        Rf, pf = self.frame_placements[fid]
        return Ro @ Rf, po + Ro @ pf

    def frame_velocity(self, q, v, fid):
        jid = self.frame_parents[fid]
        oMi, vel = self._kinematics(q, v, upto=jid)
        vi, wi = vel[jid]
        Ro, _ = oMi[jid]
        _, pf = self.frame_placements[fid]
        return ca.vertcat(Ro @ (vi + ca.cross(wi, pf)), Ro @ wi)

    def frame_jacobian(self, q, fid):
        """Columns of the joints supporting the frame: their world motion axes seen at the frame."""
        jid = self.frame_parents[fid]
        oMi, _ = self._kinematics(q, upto=jid)
        _, pf = self.frame_placements[fid]
        p_frame = oMi[jid][1] + oMi[jid][0] @ pf
        columns = [ca.DM.zeros(6, 1) for _ in range(self.model.nv)]
        for sid in self._support(jid):
            j = self.joints[sid]
            R, p = oMi[sid]
            for k in range(j.nv):
                lin = R @ ca.DM(j.subspace[0:3, k])
                ang = R @ ca.DM(j.subspace[3:6, k])
                columns[j.idx_v + k] = ca.vertcat(lin + ca.cross(ang, p_frame - p), ang)
        return ca.horzcat(*columns) if columns else ca.DM.zeros(6, 0)

    def _mass_average(self, weighted_terms):
        """sum(terms) / total mass of the moving bodies (pinocchio excludes the universe's)."""
        total = sum(self.inertias[jid].mass for jid in range(1, len(self.joints)))
        return sum(weighted_terms, ca.DM.zeros(3)) / total

    def com(self, q):
        oMi, _ = self._kinematics(q)
        terms = []
        for jid in range(1, len(self.joints)):
            body, (R, p) = self.inertias[jid], oMi[jid]
            terms.append(body.mass * (p + R @ body.lever))
        return self._mass_average(terms)

    def com_velocity(self, q, v):
        oMi, vel = self._kinematics(q, v)
        terms = []
        for jid in range(1, len(self.joints)):
            body, (vi, wi) = self.inertias[jid], vel[jid]
            terms.append(body.mass * (oMi[jid][0] @ (vi + ca.cross(wi, body.lever))))
        return self._mass_average(terms)

    def angular_momentum(self, q, v):
        """Whole-body angular momentum about the centre of mass, world axes (pin.computeCentroidalMomentum)."""
        oMi, vel = self._kinematics(q, v)
        linear, angular, weighted = ca.DM.zeros(3), ca.DM.zeros(3), []
        for jid in range(1, len(self.joints)):
            body, (R, p) = self.inertias[jid], oMi[jid]
            f, n = body.times(*vel[jid])           # momentum at the joint frame origin, joint axes
            linear = linear + R @ f
            angular = angular + R @ n + ca.cross(p, R @ f)
            weighted.append(body.mass * (p + R @ body.lever))
        return angular - ca.cross(self._mass_average(weighted), linear)

    def integrate(self, q, v):
        parts = [None] * self.model.nq
        for jid in range(1, len(self.joints)):
            j = self.joints[jid]
            qj = j.integrate(self._q(q, jid), self._v(v, jid))
            for k in range(j.nq):
                parts[j.idx_q + k] = qj[k]
        return ca.vertcat(*parts)


class _PinocchioCasadiBackend:
    """Adapter onto ``pinocchio.casadi`` (conda-forge builds) giving the native backend's API."""

    name = "pinocchio.casadi"

    def __init__(self, model: pin.Model, cpin):
        self.cpin = cpin
        self.cmodel = cpin.Model(model)
        self.cdata = self.cmodel.createData()

    def rnea(self, q, v, a):
        return self.cpin.rnea(self.cmodel, self.cdata, q, v, a)

    def frame_pose(self, q, fid):
        self.cpin.framesForwardKinematics(self.cmodel, self.cdata, q)
        placement = self.cdata.oMf[fid]
        return placement.rotation, placement.translation

    def frame_velocity(self, q, v, fid):
        self.cpin.forwardKinematics(self.cmodel, self.cdata, q, v)
        motion = self.cpin.getFrameVelocity(
            self.cmodel, self.cdata, fid, self.cpin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return ca.vertcat(motion.linear, motion.angular)

    def frame_jacobian(self, q, fid):
        return self.cpin.computeFrameJacobian(
            self.cmodel, self.cdata, q, fid, self.cpin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )

    def com(self, q):
        return self.cpin.centerOfMass(self.cmodel, self.cdata, q)

    def com_velocity(self, q, v):
        self.cpin.centerOfMass(self.cmodel, self.cdata, q, v)
        return self.cdata.vcom[0]

    def angular_momentum(self, q, v):
        return self.cpin.computeCentroidalMomentum(self.cmodel, self.cdata, q, v).angular

    def integrate(self, q, v):
        return self.cpin.integrate(self.cmodel, q, v)


def _pinocchio_casadi():
    """The ``pinocchio.casadi`` module, or None where the Pinocchio build lacks it."""
    try:
        return importlib.import_module("pinocchio.casadi")
    except ImportError:
        return None


def _function_name(text: str) -> str:
    """A valid CasADi Function name built from ``text``."""
    name = re.sub(r"\W", "_", text)
    return name if name[:1].isalpha() else "f_" + name


# ----------------------------------------------------------------------------------------------
# Public API
# ----------------------------------------------------------------------------------------------


class SymbolicDynamics:
    """Symbolic (CasADi) dynamics and kinematics of a numeric ``pin.Model``.

    ``backend``: "auto" (``pinocchio.casadi`` when it imports, else "native"), "native" or
    "pinocchio.casadi".  All methods accept SX, MX, DM or numpy arguments and return CasADi
    matrices of the matching type (DM for numeric input).
    """

    def __init__(self, model: pin.Model, backend: str = "auto"):
        self.model = model
        if backend not in ("auto", "native", "pinocchio.casadi"):
            raise ValueError(f"unknown backend {backend!r}: use 'auto', 'native' or 'pinocchio.casadi'")
        cpin = None if backend == "native" else _pinocchio_casadi()
        if backend == "pinocchio.casadi" and cpin is None:
            raise ImportError("backend 'pinocchio.casadi' requested but pinocchio.casadi does not import")
        self._backend = _NativeBackend(model) if cpin is None else _PinocchioCasadiBackend(model, cpin)
        self._cache: dict[str, ca.Function] = {}

    # -- sizes and constants --------------------------------------------------------------------
    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def backend(self) -> str:
        """Name of the backend in use: "native" or "pinocchio.casadi"."""
        return self._backend.name

    @property
    def total_mass(self) -> float:
        """Mass of all moving bodies (as pin.computeTotalMass: bodies fixed to the world excluded)."""
        return float(sum(self.model.inertias[j].mass for j in range(1, self.model.njoints)))

    def neutral(self) -> np.ndarray:
        """Neutral configuration (numpy, nq)."""
        return np.asarray(pin.neutral(self.model), dtype=float)

    # -- Functions built once ------------------------------------------------------------------
    def _function(self, key: str, build: Callable[[], ca.Function]) -> ca.Function:
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

    def _symbols(self, *names):
        sizes = {"q": self.nq, "v": self.nv, "a": self.nv}
        return [ca.SX.sym(n, sizes[n]) for n in names]

    def _rnea_function(self):
        q, v, a = self._symbols("q", "v", "a")
        return ca.Function("rnea", [q, v, a], [self._backend.rnea(q, v, a)], ["q", "v", "a"], ["tau"])

    def _com_function(self):
        (q,) = self._symbols("q")
        return ca.Function("com", [q], [self._backend.com(q)], ["q"], ["com"])

    def _com_velocity_function(self):
        q, v = self._symbols("q", "v")
        out = self._backend.com_velocity(q, v)
        return ca.Function("com_velocity", [q, v], [out], ["q", "v"], ["com_velocity"])

    def _angular_momentum_function(self):
        q, v = self._symbols("q", "v")
        out = self._backend.angular_momentum(q, v)
        return ca.Function("angular_momentum", [q, v], [out], ["q", "v"], ["angular_momentum"])

    def _integrate_function(self):
        q, v = self._symbols("q", "v")
        out = self._backend.integrate(q, v)
        return ca.Function("integrate", [q, v], [out], ["q", "v"], ["q_next"])

    def functions(self) -> dict[str, ca.Function]:
        """Named CasADi Functions: 'rnea' (q,v,a)->tau, 'com' q->com, 'com_velocity' (q,v)->vcom,
        'angular_momentum' (q,v)->L about the COM, 'integrate' (q,v)->q_next. Each is built once; use
        ``.map(N)`` over nodes."""
        return {
            "rnea": self._function("rnea", self._rnea_function),
            "com": self._function("com", self._com_function),
            "com_velocity": self._function("com_velocity", self._com_velocity_function),
            "angular_momentum": self._function("angular_momentum", self._angular_momentum_function),
            "integrate": self._function("integrate", self._integrate_function),
        }

    def frame_id(self, frame_name: str) -> int:
        """Index of a Pinocchio frame (any type) by name; UserError naming it if unknown."""
        if not isinstance(frame_name, str) or not self.model.existFrame(frame_name):
            known = ", ".join(sorted({f.name for f in self.model.frames}))
            raise UserError(
                f"unknown frame {frame_name!r} in model {self.model.name!r}; known frames: {known}",
                key="frame",
            )
        # a link and its joint may share a name (a URDF link "crank" on joint "crank"): take the link's frame
        matches = [i for i, f in enumerate(self.model.frames) if f.name == frame_name]
        bodies = [i for i in matches if self.model.frames[i].type == pin.FrameType.BODY]
        return int((bodies or matches)[0])

    def frame_functions(self, frame_name: str) -> dict[str, ca.Function]:
        """Named Functions of one frame: 'pose' q->(R, p), 'jacobian' q->J, 'velocity' (q,v)->6."""
        fid = self.frame_id(frame_name)
        base = _function_name(f"{frame_name}_{fid}")
        backend = self._backend

        def pose():
            (q,) = self._symbols("q")
            R, p = backend.frame_pose(q, fid)
            return ca.Function(f"frame_pose_{base}", [q], [R, p], ["q"], ["R", "p"])

        def jacobian():
            (q,) = self._symbols("q")
            J = backend.frame_jacobian(q, fid)
            return ca.Function(f"frame_jacobian_{base}", [q], [J], ["q"], ["J"])

        def velocity():
            q, v = self._symbols("q", "v")
            out = backend.frame_velocity(q, v, fid)
            return ca.Function(f"frame_velocity_{base}", [q, v], [out], ["q", "v"], ["velocity"])

        return {
            "pose": self._function(f"pose{fid}", pose),
            "jacobian": self._function(f"jacobian{fid}", jacobian),
            "velocity": self._function(f"velocity{fid}", velocity),
        }

    # -- algorithms ------------------------------------------------------------------------------
    def rnea(self, q, v, a):
        """Inverse dynamics tau (nv), as pin.rnea: gravity = model.gravity, armature included."""
        return self.functions()["rnea"](q, v, a)

    def frame_pose(self, q, frame_name: str):
        """World placement (R 3x3, p 3x1) of a frame, as data.oMf after pin.framesForwardKinematics."""
        R, p = self.frame_functions(frame_name)["pose"](q)
        return R, p

    def frame_position(self, q, frame_name: str):
        """World position (3x1) of a frame's origin."""
        return self.frame_pose(q, frame_name)[1]

    def frame_velocity(self, q, v, frame_name: str):
        """Frame velocity (6x1, [linear; angular]) in LOCAL_WORLD_ALIGNED: world axes, frame origin."""
        return self.frame_functions(frame_name)["velocity"](q, v)

    def frame_jacobian(self, q, frame_name: str):
        """Frame Jacobian (6 x nv, rows [linear; angular]) in LOCAL_WORLD_ALIGNED."""
        return self.frame_functions(frame_name)["jacobian"](q)

    def com(self, q):
        """Centre of mass position (3x1) in the world frame."""
        return self.functions()["com"](q)

    def com_velocity(self, q, v):
        """Centre of mass velocity (3x1) in the world frame."""
        return self.functions()["com_velocity"](q, v)

    def angular_momentum(self, q, v):
        """Whole-body angular momentum about the centre of mass (3x1, kg m^2/s), world axes."""
        return self.functions()["angular_momentum"](q, v)

    def integrate(self, q, v):
        """Configuration reached from q moving along v for unit time (pin.integrate)."""
        return self.functions()["integrate"](q, v)
