"""Crank rotation with the arm (the seed's Example III, after Ohta et al. 2004): the crank_rotation goal and its
reach check (the outputs and the ``crank`` report: report.py).

Names it relies on, those of urdf/arm_crank.urdf and problems/crank_rotation.toml: the crank joint (the goal's
``crank``, default ``"crank"``: a revolute joint about the crank axis, 0 = handle forward, counterclockwise seen
from above > 0) and one ``loop_closure`` holding the hand on a frame that the crank carries (the handle).
"""

import math

import numpy as np
import pinocchio as pin


START_POINTS = {"A": 0.0, "B": 90.0, "C": 180.0, "D": 270.0}   # deg, crank angle of each start point
ROTATION_DEG = 100.0            # the seed's "100 clockwise circular reaching movement"
REACH_SAMPLES = 181             # crank angles along the arc and elbow angles over the range, for the reach check


def rotation(params) -> tuple[str, float, float]:
    """(crank joint, start angle, end angle) in rad of a crank_rotation goal: clockwise seen from above, so the
    crank angle falls by ``angle``; a KeyError names the wrong parameter."""
    points, start, angle = params["start_points"], params["start"], params["angle"]
    if not isinstance(points, dict) or not points or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in points.values()):
        raise KeyError(f"start_points must be a table of start-point names and crank angles in degrees, got {points!r}")
    if not isinstance(start, str) or start not in points:
        raise KeyError(f"unknown start point {start!r}; known: {', '.join(points)} (start_points)")
    if not 0 < angle < 720:
        raise KeyError(f"angle must be a clockwise rotation in degrees, 0 < angle < 720, got {angle}")
    crank = params["crank"]
    if not isinstance(crank, str):
        raise KeyError(f"crank must be the name of the crank joint, got {crank!r}")
    first = math.radians(points[start])
    return crank, first, first - math.radians(angle)


def rotation_guess(params) -> dict:
    """The crank's straight-line guess: from the start point to the end of the rotation."""
    crank, first, last = rotation(params)
    return {crank: (first, last)}


def crank_rotation(ctx, params):
    """Rest to rest: the crank starts at its start point with zero velocity and stops, at zero velocity, after
    turning clockwise by ``angle`` degrees; with ``rest_acceleration`` also at zero acceleration (the crank held
    at rest before and after, the hand's force on it continuous). Checks before the solve that the arm can reach the handle along the
    whole arc."""
    crank, first, last = rotation(params)
    if crank not in ctx.joint_names:
        raise KeyError(f"no joint {crank!r} (crank); the model's joints: {', '.join(ctx.joint_names)}")
    i = ctx.joint_names.index(crank)
    if i not in ctx.free_index:
        raise KeyError(f"the crank {crank!r} is not an optimized coordinate (fixed or prescribed?)")
    if crank not in ctx.held_start:     # [initial] does not hold it: this goal puts it at the start point
        ctx.constraint("crank start", ctx.q[i, 0] - first, [f"{crank}(0) at start point {params['start']}"])
    ctx.constraint("crank end", ctx.q[i, -1] - last, [f"{crank}(T) after {params['angle']:g} deg clockwise"])
    ctx.constraint("crank rest", ctx.v[i, [0, -1]], [f"v {crank}(0)", f"v {crank}(T)"])
    still = params["rest_acceleration"]
    if not isinstance(still, bool):
        raise KeyError(f"rest_acceleration must be true or false, got {still!r}")
    if still:   # at rest before and after: no net moment on the crank, so no acceleration either
        ctx.constraint("crank still", ctx.a[i, [0, -1]], [f"a {crank}(0)", f"a {crank}(T)"])
    if ctx.model is not None:
        check_reach(ctx.model, ctx.q_reference, crank, first, last,
                    ctx.element("loop", params.get("loop")), [ctx.joint_names[j] for j in ctx.free_index])


def chain(model: pin.Model, frame: str) -> list:
    """Joint ids from the root to the joint that carries ``frame``."""
    return list(model.supports[model.frames[model.getFrameId(frame)].parentJoint])


def joint_axis(model: pin.Model, data: pin.Data, joint_id: int) -> np.ndarray:
    """World axis of a revolute joint (after computeJointJacobians at the current configuration)."""
    local = pin.getJointJacobian(model, data, joint_id, pin.LOCAL)[3:6, model.joints[joint_id].idx_v]
    return data.oMi[joint_id].rotation @ np.array(local)


def _limits(model, joint_id: int) -> tuple[float, float]:
    i = model.joints[joint_id].idx_q
    return float(model.lowerPositionLimit[i]), float(model.upperPositionLimit[i])


def _set(model, q: np.ndarray, values: dict) -> np.ndarray:
    """A copy of ``q`` with the given joint ids at the given values."""
    q = q.copy()
    for joint_id, value in values.items():
        q[model.joints[joint_id].idx_q] = value
    return q


def check_reach(model, q_reference, crank: str, first: float, last: float, loop, optimized: list) -> None:
    """A clear error before the solve when the handle leaves the reach of a planar two-joint arm (shoulder and
    elbow about the crank axis) somewhere on the arc from ``first`` to ``last``: the handle's distance from the
    shoulder outside the range the elbow allows, or a direction beyond the shoulder's range. Other arms are not
    checked here (the loop closure of the starting guess still is)."""
    crank_id = model.getJointId(crank)
    frames = [loop.frame_a, loop.frame_b]
    on_crank = [f for f in frames if crank_id in chain(model, f)]
    if len(on_crank) != 1:
        return
    handle, hand = model.getFrameId(on_crank[0]), model.getFrameId(frames[1 - frames.index(on_crank[0])])
    arm = [j for j in chain(model, model.frames[hand].name) if j > 0 and model.names[j] in optimized]
    if len(arm) != 2 or any(model.joints[j].nv != 1 for j in arm):
        return
    shoulder, elbow = arm
    data = model.createData()
    q = np.array(q_reference, float)
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    normal = joint_axis(model, data, crank_id) / np.linalg.norm(joint_axis(model, data, crank_id))
    sign = float(np.sign(joint_axis(model, data, shoulder) @ normal)) or 1.0
    centre = data.oMi[shoulder].translation.copy()

    def planar(frame_id: int, qq: np.ndarray) -> np.ndarray:
        """The frame's position from the shoulder centre, in the crank plane."""
        pin.framesForwardKinematics(model, data, qq)
        x = data.oMf[frame_id].translation - centre
        return x - (x @ normal) * normal

    lo, hi = _limits(model, elbow)
    hand_at = np.array([planar(hand, _set(model, q, {shoulder: 0.0, elbow: e})) for e in np.linspace(lo, hi, REACH_SAMPLES)])
    reach = np.linalg.norm(hand_at, axis=1)
    s_lo, s_hi = _limits(model, shoulder)
    fix = "move the crank centre or change its radius ([model] fixed_joints crank_x, crank_y, crank_radius)"
    for theta in np.linspace(first, last, REACH_SAMPLES):
        target = planar(handle, _set(model, q, {crank_id: theta}))
        d = float(np.linalg.norm(target))
        where = (f"at crank angle {math.degrees(theta):.0f} deg the handle is {d:.4f} m from the shoulder centre "
                 f"(in the crank plane)")
        if not reach.min() - 1e-9 <= d <= reach.max() + 1e-9:
            side = (f"nearer than the arm's shortest reach, {reach.min():.4f} m ({model.names[elbow]} at its "
                    f"{math.degrees(hi):.0f} deg limit)" if d < reach.min() else
                    f"farther than the arm's longest reach, {reach.max():.4f} m ({model.names[elbow]} at "
                    f"{math.degrees(lo):.0f} deg)")
            raise KeyError(f"the crank is out of the arm's reach: {where}, {side}; the arm reaches "
                           f"{reach.min():.3f} to {reach.max():.3f} m: {fix}")
        k = int(np.argmin(np.abs(reach - d)))
        turn = sign * math.atan2(np.cross(hand_at[k], target) @ normal, hand_at[k] @ target)
        if not any(s_lo - 1e-6 <= turn + 2 * math.pi * n <= s_hi + 1e-6 for n in (-1, 0, 1)):
            raise KeyError(f"the crank is out of the arm's reach: {where}, which needs {model.names[shoulder]} "
                           f"near {math.degrees(turn):.0f} deg, outside its range {math.degrees(s_lo):.0f} to "
                           f"{math.degrees(s_hi):.0f} deg: {fix}")
