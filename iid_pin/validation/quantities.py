"""The compared quantities of a trial, from a predicted Result or from a measurement.

A :class:`Trial` holds, per quantity name, a (time, values) pair on the trial's own time base, plus its
events (``start``, ``takeoff``, ``end``; seconds) and the body mass used for the per-kg quantities.

Jump quantities (the seed's table):
    com_displacement  COM vertical displacement from the movement start (m)
    com_velocity      COM vertical velocity (m/s)
    grf               vertical ground reaction force / body mass (N/kg)
    grf_impulse       cumulative vertical GRF impulse / body mass from the movement start (N s/kg)
Task quantities: per-point outputs that a task registers (``registry().validation_quantities``: name ->
(row label, unit), e.g. the crank task's crank_angle and hand_force_normal, the seed's crank-rotation table),
compared under their own name; a reference column of the same name matches.
Joint angles use the model's coordinate names (OpenSim's, e.g. ``knee_angle``) and are compared in degrees;
a reference column ``<name>``, ``<name>_r`` or ``<name>_l`` matches (right and left are averaged).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.registry import registry

JUMP_QUANTITIES = ("com_displacement", "com_velocity", "grf", "grf_impulse")


def output_quantities() -> dict:
    """Per-point outputs of a result compared under their own name: name -> (row label, unit), as the tasks
    register them."""
    return registry().validation_quantities


def quantity_label(name: str) -> tuple[str, str]:
    """(row label, unit) of a quantity for tables and plots."""
    fixed = {
        "com_displacement": ("COM vertical displacement", "m"),
        "com_velocity": ("COM vertical velocity", "m/s"),
        "grf": ("Vertical GRF", "N/kg"),
        "grf_impulse": ("Vertical GRF impulse", "N s/kg"),
    }
    if name in fixed:
        return fixed[name]
    if name in output_quantities():
        return output_quantities()[name]
    text = name.replace("_", " ").strip()
    text = text[:1].upper() + text[1:]
    if not text.lower().endswith("angle"):
        text += " angle"
    return text, "deg"


def is_translational(name: str) -> bool:
    """True for translational coordinates (root_x, root_z, pelvis_tx, ...): not compared as angles."""
    return re.fullmatch(r"root_[xyz]|.*_t[xyz]", name.lower()) is not None


@dataclass
class Trial:
    """One predicted or measured movement: quantity -> (time, values), events, mass, headline numbers."""

    source: str
    series: dict[str, tuple[np.ndarray, np.ndarray]]
    events: dict[str, float]
    mass: float | None = None
    info: dict[str, float] = field(default_factory=dict)
    kind: str = "measured"

    def get(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """The (time, values) of a quantity; UserError naming the source when it is not there."""
        if name in self.series:
            return self.series[name]
        joint = _match_joint(self.series, name)
        if joint is not None:
            return joint
        have = ", ".join(sorted(self.series)) or "(none)"
        raise UserError(f"has no '{name}' (it has: {have})", file=self.source, key=name)

    def has(self, name: str) -> bool:
        """Whether the quantity can be had from this trial."""
        return name in self.series or _match_joint(self.series, name) is not None


def _match_joint(series, name):
    """A joint angle by the model's name: exact, else the mean of <name>_r and <name>_l present."""
    if is_translational(name):
        return None
    found = [series[k] for k in (f"{name}_r", f"{name}_l") if k in series]
    if not found:
        return None
    if len(found) == 1:
        return found[0]
    (t, a), (t2, b) = found
    return t, 0.5 * (a + np.interp(t, t2, b))


def cumulative_integral(t, y) -> np.ndarray:
    """Running trapezoidal integral of y(t) (any time steps), 0 at t[0]."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))
    return out


def result_mass(result, source: str | None = None) -> float | None:
    """Body mass of a Result: subject['mass'], a summary mass, or the mass of its URDF model without the
    environment bodies its stored problem names (a crank is not the person)."""
    provenance = result.provenance
    subject = provenance.subject
    if subject.get("mass"):
        return float(subject["mass"])
    summary = result.summary.values
    for key in ("mass", "body_mass", "subject_mass", "model_mass"):
        if summary.get(key):
            return float(summary[key])
    if summary.get("body_weight"):
        gravity = np.asarray(provenance.gravity, dtype=float)
        return float(summary["body_weight"]) / float(np.linalg.norm(gravity))
    path = provenance.model_path
    if path and Path(path).is_file():
        try:
            import pinocchio as pin

            from iid_pin.model.environment import stored_environment_joints

            model = pin.buildModelFromUrdf(str(path))
            environment = set(stored_environment_joints(model, provenance.problem_text))
        except Exception:  # an unreadable model or stored problem: the caller asks for --mass
            return None
        return float(sum(model.inertias[j].mass for j in range(model.njoints) if j not in environment))
    return None


def result_trial(result, source: str, mass: float | None = None, displacement_origin: str = "start") -> Trial:
    """Quantities of a predicted Result (fields per CONVENTIONS.md); time 0 = start, t[-1] = take-off.

    ``displacement_origin``: 'start' (COM height minus its value at t = 0) or 'standing' (minus the
    summary's standing_com_height, the model standing upright).
    """
    time = np.asarray(result.motion.time, dtype=float).reshape(-1)
    if time.size < 2 or np.any(np.diff(time) <= 0):
        raise UserError("result time must have at least 2 strictly increasing nodes", file=source, key="time")
    mass = mass if mass is not None else result_mass(result, source)
    series: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    com = np.asarray(result.motion.com_position, dtype=float)
    series["com_displacement"] = (time, com[:, 2] - _origin(result, com, displacement_origin, source))
    series["com_velocity"] = (time, np.asarray(result.motion.com_velocity, dtype=float)[:, 2])
    forces = np.asarray(result.forces.contacts.force, dtype=float)
    if mass is not None and forces.ndim == 3 and forces.shape[1] > 0:
        fz = np.sum(forces[:, :, 2], axis=1) / mass
        series["grf"] = (time, fz)
        series["grf_impulse"] = (time, cumulative_integral(time, fz))
    q = np.asarray(result.motion.q, dtype=float)
    names = list(result.motion.joint_names)
    units = list(result.motion.joint_units)
    if q.ndim == 2 and q.shape[1] == len(names) and result.motion.q_units is None:
        for j, name in enumerate(names):
            rotational = units[j] == "rad" if len(units) == len(names) else not is_translational(name)
            if rotational:
                series[name] = (time, np.degrees(q[:, j]))
    outputs = result.outputs.values
    for name in output_quantities():
        if name in outputs and np.asarray(outputs[name]).shape == time.shape:
            series[name] = (time, np.asarray(outputs[name], dtype=float))
    events = {"start": float(time[0]), "takeoff": float(time[-1]), "end": float(time[-1])}
    info = {k: float(v) for k, v in result.summary.values.items()
            if isinstance(v, (int, float, np.floating))}
    if mass is not None:
        info.setdefault("mass", float(mass))
    return Trial(source, series, events, mass, info, kind="predicted")


def _origin(result, com, origin: str, source) -> float:
    """Height the COM displacement of a result is measured from."""
    if origin == "start":
        return float(com[0, 2])
    if origin == "standing":
        summary = result.summary.values
        if "standing_com_height" not in summary:
            raise UserError("has no summary 'standing_com_height' for --displacement-origin standing",
                            file=source, key="standing_com_height")
        return float(summary["standing_com_height"])
    raise UserError(f"unknown displacement origin '{origin}' (start or standing)", key="--displacement-origin")


def forceplate_trial(analysis, source: str, displacement_origin: str = "start") -> Trial:
    """Quantities of a processed force-plate jump (forceplate.JumpAnalysis).

    COM displacement from the movement start ('start'), or from quiet standing ('standing': where the
    integration started, the end of a squat jump record or the start of a countermovement jump record).
    """
    a = analysis
    t = a.time
    if displacement_origin not in ("start", "standing"):
        raise UserError(f"unknown displacement origin '{displacement_origin}' (start or standing)",
                        key="--displacement-origin")
    origin = a.displacement[a.i_start] if displacement_origin == "start" else 0.0
    series = {
        "com_displacement": (t, a.displacement - origin),
        "com_velocity": (t, a.velocity),
        "grf": (t, a.force_per_kg),
        "grf_impulse": (t, a.impulse_per_kg),
    }
    events = {"start": float(t[a.i_start]), "takeoff": float(t[a.i_takeoff]),
              "end": float(t[a.i_takeoff]), "landing": float(t[a.i_landing])}
    return Trial(source, series, events, a.mass, a.summary(), kind="measured")


def kinematic_series(table, exclude: list[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The table's columns other than ``exclude``, rotational ones in degrees.

    OpenSim tables follow their inDegrees flag; plain text and C3D columns are taken as degrees.
    """
    out, known = {}, output_quantities()
    for name, col in table.columns.items():
        if name in exclude:
            continue
        values = np.asarray(col, dtype=float)
        angle = name not in known or known[name][1] == "deg"
        if table.in_degrees is False and angle and not is_translational(name):
            values = np.degrees(values)
        out[name] = (table.time, values)
    return out
