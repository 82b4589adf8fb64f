"""Exact forward kinematics of a parsed OpenSim model (iid_pin.opensim.reader), in numpy: OpenSim is not needed.

Conventions (OpenSim 4 / Simbody, checked against OpenSim in tests/opensim/test_import_osim.py): an offset frame's
``orientation`` is a body-fixed x-y-z sequence; a joint moves its child frame M in its parent frame F by
X_FM(q); the body follows as X_PB = X_PF X_FM X_BM^-1. PinJoint: rotation about F's z. PlanarJoint
(coordinates rotation, x, y): translation along F's x and y, then rotation about z. CustomJoint: the
translation sum_i f_i(q) u_i along the three translation axes (in F), then the rotations about rotation1,
rotation2, rotation3 in that order, each axis in the frame left by the previous rotation. Dependent
coordinates of CoordinateCouplerConstraints follow their independent coordinate.
"""

from __future__ import annotations

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.opensim.reader import OsimFunction, OsimJoint, OsimModel, OsimTransformAxis, evaluate


def rotation_about(axis, angle: float) -> np.ndarray:
    """3x3 rotation by ``angle`` (rad) about ``axis`` (normalized here)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def xyz_body_fixed(angles) -> np.ndarray:
    """Rotation of a body-fixed x-y-z sequence (OpenSim's ``orientation`` of an offset frame)."""
    rx, ry, rz = (float(a) for a in angles)
    return rotation_about((1, 0, 0), rx) @ rotation_about((0, 1, 0), ry) @ rotation_about((0, 0, 1), rz)


def transform(rotation=None, translation=None) -> np.ndarray:
    """4x4 homogeneous transform."""
    out = np.eye(4)
    if rotation is not None:
        out[:3, :3] = rotation
    if translation is not None:
        out[:3, 3] = translation
    return out


def inverse(x: np.ndarray) -> np.ndarray:
    """Inverse of a 4x4 rigid transform."""
    r = x[:3, :3].T
    return transform(r, -r @ x[:3, 3])


def parent_frame(joint: OsimJoint) -> np.ndarray:
    """X_PF: the joint's frame F in its parent body."""
    return transform(xyz_body_fixed(joint.parent_orientation), joint.parent_offset)


def child_frame(joint: OsimJoint) -> np.ndarray:
    """X_BM: the joint's frame M in its child body."""
    return transform(xyz_body_fixed(joint.child_orientation), joint.child_offset)


def axis_function(ta: OsimTransformAxis) -> OsimFunction:
    """The function of a transform axis; OpenSim's defaults when absent (identity of its coordinate, else 0)."""
    if ta.function is not None:
        return ta.function
    return OsimFunction("linear", (1.0, 0.0)) if ta.coordinates else OsimFunction("constant", (0.0,))


def axis_value(joint: OsimJoint, ta: OsimTransformAxis, values: dict) -> float:
    """Displacement (rad or m) of one CustomJoint transform axis at coordinate ``values``."""
    if len(ta.coordinates) > 1:
        raise UserError(f"{ta.name} depends on {len(ta.coordinates)} coordinates (only one is supported)",
                        key=f"joint {joint.name}")
    at = values[ta.coordinates[0]] if ta.coordinates else 0.0
    return evaluate(axis_function(ta), at)


def joint_motion(joint: OsimJoint, values: dict) -> np.ndarray:
    """X_FM(q) of a PinJoint, WeldJoint, PlanarJoint or CustomJoint at coordinate ``values`` (name -> value)."""
    q = [values[c.name] for c in joint.coordinates]
    if joint.type == "WeldJoint":
        return np.eye(4)
    if joint.type == "PinJoint":
        return transform(rotation_about((0, 0, 1), q[0]))
    if joint.type == "PlanarJoint":
        return transform(rotation_about((0, 0, 1), q[0]), (q[1], q[2], 0.0))
    if joint.type == "CustomJoint":
        axes = {ta.name: ta for ta in joint.transform}
        rotation, translation = np.eye(3), np.zeros(3)
        for name in ("rotation1", "rotation2", "rotation3"):
            if name in axes:
                rotation = rotation @ rotation_about(axes[name].axis, axis_value(joint, axes[name], values))
        for name in ("translation1", "translation2", "translation3"):
            if name in axes:
                a = axes[name].axis / np.linalg.norm(axes[name].axis)
                translation = translation + axis_value(joint, axes[name], values) * a
        return transform(rotation, translation)
    raise UserError(f"joint type {joint.type} is not supported (PinJoint, WeldJoint, PlanarJoint, CustomJoint)",
                    key=f"joint {joint.name}")


def complete_values(model: OsimModel, values: dict | None = None) -> dict:
    """Every coordinate's value: ``values`` where given, else the default; dependent coordinates of
    coordinate couplers from their (single) independent coordinate."""
    out = {c.name: c.default_value for j in model.joints.values() for c in j.coordinates}
    out.update(values or {})
    for cpl in model.couplers.values():
        if len(cpl.independent) != 1:
            raise UserError(f"a coupler with {len(cpl.independent)} independent coordinates is not supported",
                            file=model.path, key=f"constraint {cpl.name}")
        out[cpl.dependent] = evaluate(cpl.function, out[cpl.independent[0]])
    return out


def joint_of_body(model: OsimModel) -> dict:
    """{child body: the joint that moves it}."""
    return {j.child: j for j in model.joints.values()}


def joint_chain(model: OsimModel, body: str) -> set:
    """Names of the joints between ``body`` and ground."""
    by_child = joint_of_body(model)
    out = set()
    while body in by_child and by_child[body].name not in out:
        out.add(by_child[body].name)
        body = by_child[body].parent
    return out


def body_poses(model: OsimModel, values: dict | None = None) -> dict:
    """{body: 4x4 pose in ground} at ``values`` (completed by complete_values); ground is the identity."""
    q = complete_values(model, values)
    by_child = joint_of_body(model)
    poses = {"ground": np.eye(4)}

    def pose(body: str, seen: tuple = ()) -> np.ndarray:
        if body in poses:
            return poses[body]
        if body not in by_child or body in seen:
            raise UserError(f"body {body} is not connected to ground by a chain of joints", file=model.path)
        j = by_child[body]
        poses[body] = pose(j.parent, seen + (body,)) @ parent_frame(j) @ joint_motion(j, q) @ inverse(child_frame(j))
        return poses[body]

    for name in model.bodies:
        pose(name)
    return poses
