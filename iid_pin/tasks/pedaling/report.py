"""Seated pedaling (the seed's Example II): the derived outputs and the ``pedaling`` summary report.

Names it relies on, those of urdf/cyclist.urdf and problems/pedaling.toml: the joints ``crank``, ``pedal_r`` and
``pedal_l`` (a pedal's angle to the horizontal is crank + pedal joint angle, toe down > 0), the loop closures
that join each foot to a pedal (any ``loop_closure`` element with a frame on a pedal joint as ``frame_a`` or
``frame_b``), and the parameter ``power`` (W, for the summary).

The crank moment is the generalized force of the pedal loops on the crank joint, Σ (J_cᵀ λ)_crank: with
massless pedals it is the moment of the pedal forces about the bottom bracket, r × F. Each pedal force (the
foot's force on the pedal, which a massless pedal passes to its spindle) is split along the crank arm
(``normal``, > 0 pulling away from the bottom bracket) and across it (``tangential``, > 0 driving the crank
forward).
"""

import math

import numpy as np
import pinocchio as pin

from iid_pin.base.errors import UserError

PEDALS = ("pedal_r", "pedal_l")
SIDES = ("right", "left")


def _index(result, joint: str, file) -> int:
    names = result.motion.joint_names
    if joint not in names:
        raise UserError(f"the pedaling outputs need a joint {joint!r}; the model's: {', '.join(names)}",
                        file=file, key="study.reports")
    return names.index(joint)


def _pedal_loops(built) -> dict:
    """pedal joint -> (loop element, sign of the force on the pedal relative to the loop's force on frame b)."""
    model = built.human.pin_model

    def joint_of(frame: str) -> str:
        return next(model.names[f.parentJoint] for f in model.frames if f.name == frame)

    loops = {}
    for e in built.elements:
        if e.kind == "loop":
            for pedal in PEDALS:
                if pedal in (joint_of(e.frame_a), joint_of(e.frame_b)):
                    loops[pedal] = (e, -1.0 if joint_of(e.frame_a) == pedal else 1.0)
    missing = [p for p in PEDALS if p not in loops]
    if missing:
        raise UserError(f"no loop closure joins a foot to the pedal joint(s) {', '.join(missing)}",
                        file=built.spec.path, key="forces")
    return loops


def pedaling_outputs(result, built) -> dict:
    """Per-point pedaling quantities, name -> (values (N, ...), unit, dims, labels, description)."""
    file = built.spec.path
    crank = _index(result, "crank", file)
    pedals = [_index(result, p, file) for p in PEDALS]
    model = built.human.pin_model
    data = model.createData()
    loops = _pedal_loops(built)
    n = result.n_nodes
    moment, normal, tangential = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
    for k in range(n):
        q = result.motion.q[k]
        pin.forwardKinematics(model, data, q)
        centre = data.oMi[model.getJointId("crank")].translation
        for side, pedal in enumerate(PEDALS):
            loop, sign = loops[pedal]
            wrench = result.outputs.values[f"{loop.name}_wrench"][k]
            moment[k, side] = float((np.array(loop.jacobian(q)).T @ wrench)[crank])
            force = sign * result.outputs.values[f"{loop.name}_force_on_b"][k]
            arm = data.oMi[model.getJointId(pedal)].translation - centre
            radial = np.array([arm[0], 0.0, arm[2]]) / math.hypot(arm[0], arm[2])
            forward = np.array([radial[2], 0.0, -radial[0]])     # +y × radial: the spindle's direction of travel
            normal[k, side], tangential[k, side] = float(force @ radial), float(force @ forward)
    angles = {name: i for i, name in enumerate(result.motion.joint_names) if i != crank and i not in pedals}
    pedal_angle = np.degrees(np.stack([result.motion.q[:, crank] + result.motion.q[:, p] for p in pedals], axis=1))
    return {
        "crank_angle": (np.degrees(result.motion.q[:, crank]), "deg", ["node"], [],
                        "crank angle after the right top dead centre"),
        "pedal_angle": (pedal_angle, "deg", ["node", "side"], list(SIDES),
                        "pedal angle to the horizontal, toe down > 0 (crank + pedal joint angle)"),
        "crank_moment": (moment.sum(axis=1), "N m", ["node"], [],
                         "moment both pedals apply to the crank about the bottom bracket"),
        "crank_moment_by_leg": (moment, "N m", ["node", "side"], list(SIDES), "each pedal's share of the crank moment"),
        "crank_power": (moment.sum(axis=1) * result.motion.v[:, crank], "W", ["node"], [],
                        "crank moment x crank angular velocity"),
        "pedal_force_normal": (normal, "N", ["node", "side"], list(SIDES),
                               "foot force on the pedal along the crank arm, > 0 away from the bottom bracket"),
        "pedal_force_tangential": (tangential, "N", ["node", "side"], list(SIDES),
                                   "foot force on the pedal across the crank arm, > 0 driving the crank"),
        "joint_angles": (np.degrees(result.motion.q[:, list(angles.values())]), "deg", ["node", "joint"], list(angles),
                         "leg joint angles (OpenSim signs: knee flexion < 0, ankle dorsiflexion > 0)"),
    }


def _mean(time: np.ndarray, values: np.ndarray) -> float:
    """Time average over the revolution (trapezoidal rule over the points)."""
    return float(np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(time)) / (time[-1] - time[0]))


def _at_angle(angle_deg: np.ndarray, values: np.ndarray, target: float) -> float:
    return float(np.interp(target, angle_deg, values))


def _peak(angle_deg: np.ndarray, values: np.ndarray) -> tuple[float, float]:
    """(value, angle) of the largest value, refined by the parabola through it and its two neighbours (the
    points wrap around the revolution: the last point is the first)."""
    k = int(np.argmax(values[:-1]))
    n = len(values) - 1
    left, right = values[(k - 1) % n], values[(k + 1) % n]
    step = angle_deg[1] - angle_deg[0] if k == 0 else angle_deg[k] - angle_deg[k - 1]
    curvature = left - 2 * values[k] + right
    shift = 0.5 * (left - right) / curvature if curvature < 0 else 0.0
    return float(values[k] - 0.25 * (left - right) * shift), float(angle_deg[k] + shift * step)


def pedaling_report(result, built) -> tuple[dict, dict]:
    """Cadence, mean crank power (and the condition's), peak crank moment and the crank angle where it occurs,
    pedal-angle range, the criterion, the knee angle at bottom dead centre and how the work splits by leg."""
    out = result.outputs.values
    time = result.motion.time
    crank_angle = out["crank_angle"]
    moment = out["crank_moment"]
    peak, peak_angle = _peak(crank_angle, moment)
    velocity = result.motion.v[:, result.motion.joint_names.index("crank")]
    total = _mean(time, out["crank_power"])
    knees = [result.motion.joint_names.index(n) for n in ("knee_angle_r",) if n in result.motion.joint_names]
    values = {
        "cadence": _mean(time, velocity) * 60.0 / (2 * math.pi),
        "mean_crank_power": total,
        "condition_power": float(result.parameters.values.get("power", math.nan)),
        "peak_crank_moment": peak,
        "peak_crank_angle": peak_angle % 360.0,
        "peak_after_tdc": peak_angle % 180.0,
        "min_crank_moment": float(np.min(moment)),
        "pedal_angle_min": float(np.min(out["pedal_angle"][:, 0])),
        "pedal_angle_max": float(np.max(out["pedal_angle"][:, 0])),
        "pedal_angle_range": float(np.ptp(out["pedal_angle"][:, 0])),
        "criterion": float(result.solve.objective),
        "right_leg_work_share": _mean(time, out["crank_moment_by_leg"][:, 0] * velocity) / total if total else math.nan,
    }
    units = {"cadence": "rpm", "mean_crank_power": "W", "condition_power": "W", "peak_crank_moment": "N m",
             "peak_crank_angle": "deg", "peak_after_tdc": "deg", "min_crank_moment": "N m",
             "pedal_angle_min": "deg", "pedal_angle_max": "deg", "pedal_angle_range": "deg", "criterion": "1",
             "right_leg_work_share": "1"}
    if knees:
        values["knee_flexion_bdc"] = -math.degrees(_at_angle(crank_angle, result.motion.q[:, knees[0]], 180.0))
        units["knee_flexion_bdc"] = "deg"
    return values, units


LABELS = [("cadence", "cadence"), ("mean_crank_power", "mean crank power"), ("condition_power", "condition power"),
          ("peak_crank_moment", "peak crank moment"), ("peak_crank_angle", "  at crank angle"),
          ("peak_after_tdc", "  after its leg's TDC"), ("min_crank_moment", "least crank moment"),
          ("pedal_angle_range", "pedal-angle range"), ("pedal_angle_min", "  pedal angle from"),
          ("pedal_angle_max", "  pedal angle to"), ("knee_flexion_bdc", "knee flexion at BDC"),
          ("right_leg_work_share", "right leg work share"), ("criterion", "criterion")]
