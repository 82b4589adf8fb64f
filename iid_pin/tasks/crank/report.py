"""The crank task after the solve: its derived outputs (hand force, crank moment, muscle powers) and the
``crank`` report.

Sign conventions of the outputs: the hand force is the force of the hand on the handle (what a transducer in
the handle measures), split along the crank arm (``normal``, > 0 pulling the handle away from the crank
centre) and across it (``tangential``, > 0 turning the crank clockwise, the task's direction). The crank
moment is the hand force's moment about the crank axis (> 0 counterclockwise): with the crank's own dynamics
I θ̈ + B θ̇ = moment (the seed's I θ̈ + B θ̇ = r eᵀF).
"""

import numpy as np
import pinocchio as pin

from iid_pin.base.errors import UserError
from iid_pin.model.metabolics import (BHARGAVA_SETTINGS, MARGARIA_SETTINGS, bhargava_rate, margaria_rate,
                                      mechanical_power, muscle_masses)
from iid_pin.tasks.crank.goals import chain, joint_axis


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
                if crank_id in chain(model, frame):
                    return e, frame, sign
    raise UserError(f"no loop closure holds a frame that the crank joint {crank!r} carries (the handle)",
                    file=built.spec.path, key="forces")


def _muscle_power(result, built) -> dict:
    """Per-muscle metabolic power (W, node × muscle) of both models, with the problem's goal settings."""
    muscles = next((e for e in built.elements if e.kind == "muscle"), None)
    if muscles is None or not muscles.names:
        return {}
    out = result.outputs.values
    name = muscles.name
    power = mechanical_power(out[f"{name}_active_fiber_force"], out[f"{name}_fiber_velocity"])   # as the goal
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
        "fiber_power": (power, "W", ["node", "muscle"], labels, "mechanical power of each fibre's active force, -F v (> 0 shortening)"),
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
    c = result.motion.joint_names.index(crank)
    crank_id = model.getJointId(crank)
    n = result.n_nodes
    force = sign * result.outputs.values[f"{loop.name}_force_on_b"]        # the hand's force on the handle
    normal, tangential, moment, radius = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(n):
        q = result.motion.q[k]
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        axis = joint_axis(model, data, crank_id)
        arm = data.oMf[model.getFrameId(handle)].translation - data.oMi[crank_id].translation
        arm = arm - (arm @ axis) * axis
        radius[k] = np.linalg.norm(arm)
        out = arm / radius[k]
        clockwise = -np.cross(axis, out)
        normal[k], tangential[k] = force[k] @ out, force[k] @ clockwise
        moment[k] = float((np.array(loop.jacobian(q)).T @ result.outputs.values[f"{loop.name}_wrench"][k])[c])
    arm_joints = {name: i for i, name in enumerate(result.motion.joint_names)
                  if i in built_optimized(built) and name != crank}
    derived = {
        "crank_angle": (np.degrees(result.motion.q[:, c]), "deg", ["node"], [],
                        "crank angle: 0 = handle forward, counterclockwise seen from above > 0"),
        "crank_rotation": (np.degrees(result.motion.q[0, c] - result.motion.q[:, c]), "deg", ["node"], [],
                           "clockwise rotation of the crank since the start"),
        "crank_velocity": (np.degrees(result.motion.v[:, c]), "deg/s", ["node"], [], "crank angular velocity"),
        "crank_acceleration": (np.degrees(result.motion.a[:, c]), "deg/s^2", ["node"], [],
                               "crank angular acceleration"),
        "handle_speed": (radius * np.abs(result.motion.v[:, c]), "m/s", ["node"], [],
                         "speed of the handle along the circle"),
        "hand_force": (force, "N", ["node", "xyz"], ["x", "y", "z"], "force of the hand on the handle, world axes"),
        "hand_force_normal": (normal, "N", ["node"], [],
                              "hand force along the crank arm, > 0 away from the crank centre"),
        "hand_force_tangential": (tangential, "N", ["node"], [],
                                  "hand force across the crank arm, > 0 turning the crank clockwise"),
        "crank_moment": (moment, "N m", ["node"], [],
                         "moment of the hand force about the crank axis, > 0 counterclockwise (= I a + B v)"),
        "joint_angles": (np.degrees(result.motion.q[:, list(arm_joints.values())]), "deg", ["node", "joint"],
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
    out = result.outputs.values
    time = result.motion.time
    crank = result.motion.joint_names.index(_crank_joint(built))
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
        "rest_velocity": float(max(abs(result.motion.v[0, crank]), abs(result.motion.v[-1, crank]))),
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
