"""Crank rotation with the arm (the seed's Example III, after Ohta et al. 2004): the crank_rotation goal, the
derived outputs and the crank report.

Names it relies on, those of urdf/arm_crank.urdf and problems/crank_rotation.toml: the crank joint (the goal's
``crank``, default ``"crank"``: a revolute joint about the crank axis, 0 = handle forward, counterclockwise seen
from above > 0) and one ``loop_closure`` holding the hand on a frame that the crank carries (the handle).

Sign conventions of the outputs: the hand force is the force of the hand on the handle (what a transducer in
the handle measures), split along the crank arm (``normal``, > 0 pulling the handle away from the crank
centre) and across it (``tangential``, > 0 turning the crank clockwise, the task's direction). The crank
moment is the hand force's moment about the crank axis (> 0 counterclockwise): with the crank's own dynamics
I θ̈ + B θ̇ = moment (the seed's I θ̈ + B θ̇ = r eᵀF).
"""

import math

import numpy as np
import pinocchio as pin

from iid_pin.base.errors import UserError
from iid_pin.model.metabolics import (BHARGAVA_SETTINGS, MARGARIA_SETTINGS, bhargava_rate, margaria_rate,
                                      mechanical_power, muscle_masses)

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
    turning clockwise by ``angle`` degrees. Checks before the solve that the arm can reach the handle along the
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
    if ctx.model is not None:
        check_reach(ctx.model, ctx.q_reference, crank, first, last,
                    ctx.element("loop", params.get("loop")), [ctx.joint_names[j] for j in ctx.free_index])


def _chain(model: pin.Model, frame: str) -> list:
    """Joint ids from the root to the joint that carries ``frame``."""
    return list(model.supports[model.frames[model.getFrameId(frame)].parentJoint])


def _axis(model: pin.Model, data: pin.Data, joint_id: int) -> np.ndarray:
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
    on_crank = [f for f in frames if crank_id in _chain(model, f)]
    if len(on_crank) != 1:
        return
    handle, hand = model.getFrameId(on_crank[0]), model.getFrameId(frames[1 - frames.index(on_crank[0])])
    arm = [j for j in _chain(model, model.frames[hand].name) if j > 0 and model.names[j] in optimized]
    if len(arm) != 2 or any(model.joints[j].nv != 1 for j in arm):
        return
    shoulder, elbow = arm
    data = model.createData()
    q = np.array(q_reference, float)
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    normal = _axis(model, data, crank_id) / np.linalg.norm(_axis(model, data, crank_id))
    sign = float(np.sign(_axis(model, data, shoulder) @ normal)) or 1.0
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


# --- after the solve ------------------------------------------------------------------------------------------
def _goal_params(built, term: str, defaults: dict) -> dict:
    for goal in built.spec.goals:
        if goal.term == term:
            return goal.params
    return defaults


def _crank_joint(built) -> str:
    for goal in built.spec.goals:
        if goal.term == "crank_rotation":
            return goal.params["crank"]
    return "crank"


def _crank_loop(built, crank: str):
    """(loop element, frame on the crank, sign of the force on the handle relative to the loop's force on b)."""
    model = built.human.pin_model
    if crank not in built.joint_names:
        raise UserError(f"the crank outputs need a joint {crank!r}; the model's: {', '.join(built.joint_names)}",
                        file=built.spec.path, key="study.reports")
    crank_id = model.getJointId(crank)
    for e in built.elements:
        if e.kind == "loop":
            for frame, sign in ((e.frame_a, -1.0), (e.frame_b, 1.0)):
                if crank_id in _chain(model, frame):
                    return e, frame, sign
    raise UserError(f"no loop closure holds a frame that the crank joint {crank!r} carries (the handle)",
                    file=built.spec.path, key="forces")


def _muscle_power(result, built) -> dict:
    """Per-muscle metabolic power (W, node × muscle) of both models, with the problem's goal settings."""
    muscles = next((e for e in built.elements if e.kind == "muscle"), None)
    if muscles is None or not muscles.names:
        return {}
    out = result.outputs
    name = muscles.name
    power = mechanical_power(out[f"{name}_fiber_force"], out[f"{name}_fiber_velocity"])
    m = _goal_params(built, "metabolic_energy", MARGARIA_SETTINGS)
    margaria = np.array(margaria_rate(power, m["shortening_efficiency"], m["lengthening_efficiency"], m["smoothing"]))
    b = _goal_params(built, "bhargava_energy", BHARGAVA_SETTINGS)
    excitation = out[f"{name}_excitation" if muscles.activation == "dynamics" else f"{name}_activation"]
    l_opt = np.array([mu.optimal_fiber_length for mu in muscles.muscles])
    masses = muscle_masses(muscles.muscles, b["specific_tension"], b["density"])
    rate, _ = bhargava_rate(np.tile(masses, (result.n_nodes, 1)), excitation,
                            out[f"{name}_fiber_length"] / l_opt, out[f"{name}_fiber_velocity"],
                            out[f"{name}_active_fiber_force"], out[f"{name}_fiber_force"], b["slow_twitch_ratio"],
                            b["smoothing"], b["fiber_length_smoothing"], b["minimum_heat_rate"])
    labels = list(muscles.names)
    return {
        "fiber_power": (power, "W", ["node", "muscle"], labels, "mechanical power of each fibre, -F v (> 0 shortening)"),
        "metabolic_power": (margaria, "W", ["node", "muscle"], labels,
                            "metabolic power P/mu of each muscle (Margaria 1968; the problem's efficiencies and switch)"),
        "bhargava_power": (np.array(rate), "W", ["node", "muscle"], labels,
                           "metabolic power of each muscle, Bhargava et al. 2004 as OpenSim smooths it"),
    }


def crank_outputs(result, built) -> dict:
    """Per-point crank quantities, name -> (values (N, ...), unit, dims, labels, description)."""
    crank = _crank_joint(built)
    loop, handle, sign = _crank_loop(built, crank)
    model = built.human.pin_model
    data = model.createData()
    c = result.joint_names.index(crank)
    crank_id = model.getJointId(crank)
    n = result.n_nodes
    force = sign * result.outputs[f"{loop.name}_force_on_b"]        # the hand's force on the handle
    normal, tangential, moment, radius = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(n):
        q = result.q[k]
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        axis = _axis(model, data, crank_id)
        arm = data.oMf[model.getFrameId(handle)].translation - data.oMi[crank_id].translation
        arm = arm - (arm @ axis) * axis
        radius[k] = np.linalg.norm(arm)
        out = arm / radius[k]
        clockwise = -np.cross(axis, out)
        normal[k], tangential[k] = force[k] @ out, force[k] @ clockwise
        moment[k] = float((np.array(loop.jacobian(q)).T @ result.outputs[f"{loop.name}_wrench"][k])[c])
    arm_joints = {name: i for i, name in enumerate(result.joint_names)
                  if i in built_optimized(built) and name != crank}
    derived = {
        "crank_angle": (np.degrees(result.q[:, c]), "deg", ["node"], [],
                        "crank angle: 0 = handle forward, counterclockwise seen from above > 0"),
        "crank_rotation": (np.degrees(result.q[0, c] - result.q[:, c]), "deg", ["node"], [],
                           "clockwise rotation of the crank since the start"),
        "crank_velocity": (np.degrees(result.v[:, c]), "deg/s", ["node"], [], "crank angular velocity"),
        "crank_acceleration": (np.degrees(result.a[:, c]), "deg/s^2", ["node"], [], "crank angular acceleration"),
        "handle_speed": (radius * np.abs(result.v[:, c]), "m/s", ["node"], [], "speed of the handle along the circle"),
        "hand_force": (force, "N", ["node", "xyz"], ["x", "y", "z"], "force of the hand on the handle, world axes"),
        "hand_force_normal": (normal, "N", ["node"], [],
                              "hand force along the crank arm, > 0 away from the crank centre"),
        "hand_force_tangential": (tangential, "N", ["node"], [],
                                  "hand force across the crank arm, > 0 turning the crank clockwise"),
        "crank_moment": (moment, "N m", ["node"], [],
                         "moment of the hand force about the crank axis, > 0 counterclockwise (= I a + B v)"),
        "joint_angles": (np.degrees(result.q[:, list(arm_joints.values())]), "deg", ["node", "joint"],
                         list(arm_joints), "arm joint angles (shoulder horizontal flexion, elbow flexion)"),
    }
    derived.update(_muscle_power(result, built))
    return derived


def built_optimized(built) -> list:
    """Velocity indices of the coordinates that move (optimized, dependent, prescribed)."""
    fixed = set(built.spec.fixed_joints) | {c.name for c in built.spec.coordinates if c.parameterization == "fixed"}
    return [i for i, name in enumerate(built.joint_names) if name not in fixed]


def _peak(values: np.ndarray) -> float:
    """The value of largest magnitude (signed)."""
    return float(values[int(np.argmax(np.abs(values)))])


def _integral(time: np.ndarray, values: np.ndarray) -> float:
    return float(np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(time)))


def speed_peaks(speed: np.ndarray, prominence: float = 0.05) -> int:
    """Peaks of a speed profile that stand out by more than ``prominence`` of the largest speed: on each side the
    speed falls that much below the peak before it rises above it again (a bell-shaped reach: one)."""
    speed = np.asarray(speed, float)
    drop = prominence * float(np.max(speed))
    count = 0
    for k in range(1, len(speed) - 1):
        if not (speed[k] > speed[k - 1] and speed[k] >= speed[k + 1]):
            continue
        sides = []
        for step in (-1, 1):
            j, low = k, speed[k]
            while 0 <= j + step < len(speed) and speed[j + step] <= speed[k]:
                j += step
                low = min(low, speed[j])
            sides.append(speed[k] - low)
        count += min(sides) > drop
    return count


def plateau_fraction(time: np.ndarray, speed: np.ndarray, level: float = 0.8) -> float:
    """Share of the duration with the speed above ``level`` of its peak (a sine bell: 0.41; a plateau: near 1)."""
    grid = np.linspace(time[0], time[-1], 2001)
    return float(np.mean(np.interp(grid, time, speed) >= level * float(np.max(speed))))


def crank_report(result, built) -> tuple[dict, dict]:
    """Crank angle travelled, duration, peak crank velocity, peak hand forces, metabolic energy (both models)."""
    out = result.outputs
    time = result.time
    crank = result.joint_names.index(_crank_joint(built))
    m = _goal_params(built, "metabolic_energy", MARGARIA_SETTINGS)
    values = {
        "start_angle": round(float(out["crank_angle"][0]), 9) + 0.0,     # no "-0.0000"
        "crank_angle_travelled": float(out["crank_rotation"][-1]),
        "duration": float(time[-1]),
        "peak_crank_velocity": _peak(-out["crank_velocity"]),
        "peak_handle_speed": float(np.max(out["handle_speed"])),
        "handle_speed_peaks": float(speed_peaks(out["handle_speed"])),
        "handle_speed_plateau": plateau_fraction(time, out["handle_speed"]),
        "peak_hand_force_normal": _peak(out["hand_force_normal"]),
        "peak_hand_force_tangential": _peak(out["hand_force_tangential"]),
        "rest_velocity": float(max(abs(result.v[0, crank]), abs(result.v[-1, crank]))),
    }
    units = {"start_angle": "deg", "crank_angle_travelled": "deg", "duration": "s", "peak_crank_velocity": "deg/s",
             "peak_handle_speed": "m/s", "handle_speed_peaks": "1", "handle_speed_plateau": "1",
             "peak_hand_force_normal": "N", "peak_hand_force_tangential": "N", "rest_velocity": "rad/s"}
    if "fiber_power" in out:
        exact = np.array(margaria_rate(out["fiber_power"], m["shortening_efficiency"], m["lengthening_efficiency"], 0.0))
        values["metabolic_energy"] = _integral(time, exact.sum(axis=1))
        values["metabolic_energy_smoothed"] = _integral(time, out["metabolic_power"].sum(axis=1))
        values["bhargava_energy"] = _integral(time, out["bhargava_power"].sum(axis=1))
        values["positive_fiber_work"] = _integral(time, np.clip(out["fiber_power"], 0, None).sum(axis=1))
        values["negative_fiber_work"] = _integral(time, np.clip(out["fiber_power"], None, 0).sum(axis=1))
        units.update({k: "J" for k in ("metabolic_energy", "metabolic_energy_smoothed", "bhargava_energy",
                                       "positive_fiber_work", "negative_fiber_work")})
    return values, units


LABELS = [("start_angle", "start crank angle"), ("crank_angle_travelled", "crank angle travelled"),
          ("duration", "duration"), ("peak_crank_velocity", "peak crank velocity"),
          ("peak_handle_speed", "peak handle speed"), ("peak_hand_force_normal", "peak normal force"),
          ("peak_hand_force_tangential", "peak tangential force"), ("metabolic_energy", "metabolic energy"),
          ("metabolic_energy_smoothed", "  smoothed criterion"), ("bhargava_energy", "Bhargava energy")]
