"""A Moco squat-to-stand solution (.sto) as an iid_pin starting point (``build.Guess``), and how our problem
scores it: to tell, when the two tools' optima differ, a local optimum from a model difference."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.io.sto import read_sto

COORDINATES = {"ankle_angle_r": "/jointset/ankle_r/ankle_angle_r", "knee_angle_r": "/jointset/knee_r/knee_angle_r",
               "hip_flexion_r": "/jointset/hip_r/hip_flexion_r"}


def _column(table, label: str, path) -> np.ndarray:
    if label not in table.labels:
        raise UserError(f"no column {label}", file=str(path))
    return table.column(label)


def guess_from_moco(path, template, joint_names: list, muscle_names: list, element: str = "muscles",
                    coordinates: dict = COORDINATES, accelerations: dict | None = None):
    """``template`` (a Guess of the same problem, e.g. ``built.guess_at(x)``) with the coordinates, speeds,
    accelerations, activations and excitations of the Moco solution ``path`` written over it, on the
    solution's own times (nodes and midpoints). ``accelerations`` {coordinate: per point} (e.g. OpenSim's
    forward dynamics at each state); without them the speeds' time derivative."""
    table = read_sto(path)
    time = np.asarray(table.time, float)
    duration = float(time[-1] - time[0])
    q = np.zeros((len(template.q), len(time)))
    v = np.zeros_like(q)
    for name, prefix in coordinates.items():
        i = joint_names.index(name)
        q[i], v[i] = _column(table, f"{prefix}/value", path), _column(table, f"{prefix}/speed", path)
    a = np.gradient(v, time, axis=1)
    for name, values in (accelerations or {}).items():
        a[joint_names.index(name)] = values
    activation = np.array([_column(table, f"/forceset/{m}/activation", path) for m in muscle_names])
    excitation = np.array([_column(table, f"/forceset/{m}", path) for m in muscle_names])
    tau = (time - time[0]) / duration
    outputs = {k: template.at(val, tau) for k, val in template.outputs.items()}
    outputs.update({"q": q, "v": v, "a": a, f"{element}_activation": activation, f"{element}_excitation": excitation})
    return replace(template, tau=tau, duration=duration, q=q, v=v, a=a, outputs=outputs)
