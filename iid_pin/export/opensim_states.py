"""A result's motion and muscle states as OpenSim tables (states and controls), by the model's OpenSim map.

States, under OpenSim's state paths, radians and m: the root joint's coordinates from the pose of its
body (a PlanarJoint: rotation about ground z, then x, y of the child frame origin in the parent frame),
the other coordinates as ``scale * q + offset`` (a lumped joint drives every OpenSim coordinate mapped to
it), ``<muscle>/activation`` and, for compliant tendons, the OpenSim muscle class's tendon state
(`TENDON_STATES`: DeGrooteFregly2016's normalized tendon force = tendon force over our max isometric force,
OpenSim's per-leg normalization too; Millard's and Thelen's fibre length). Controls: excitations
(activations when the result has no activation dynamics) under the muscles' paths, and for each mapped
CoordinateActuator the generalized force of our muscles without an OpenSim counterpart plus our reserve
at its coordinate, over its optimal force.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.export.motion import Motion, link_kinematics
from iid_pin.io.sto import Table
from iid_pin.opensim.mapping import OpenSimMap
from iid_pin.result import Result

#: OpenSim muscle class -> (its tendon state, our muscle output, conversion (value, max isometric force)).
TENDON_STATES = {
    "DeGrooteFregly2016Muscle": ("normalized_tendon_force", "tendon_force", lambda x, f_max: x / f_max),
    "Millard2012EquilibriumMuscle": ("fiber_length", "fiber_length", lambda x, f_max: x),
    "Thelen2003Muscle": ("fiber_length", "fiber_length", lambda x, f_max: x),
}


@dataclass
class Columns:
    """Labels and (N,) columns, plus notes on what has no OpenSim counterpart."""

    labels: list = field(default_factory=list)
    values: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    def add(self, label: str, column: np.ndarray) -> None:
        self.labels.append(label)
        self.values.append(np.asarray(column, dtype=float))

    def table(self, name: str, time: np.ndarray, metadata: dict, rows: np.ndarray | None = None) -> Table:
        """The columns as a Table (only the node ``rows`` if given)."""
        data = np.column_stack(self.values) if self.values else np.zeros((time.size, 0))
        rows = np.arange(time.size) if rows is None else rows
        return Table(name, list(self.labels), time[rows], data[rows], dict(metadata))


def muscle_output(result: Result, element: str | None, suffix: str) -> tuple[np.ndarray, list] | None:
    """(values (N, k), muscle labels) of the muscle element's output ``<element>_<suffix>`` (None if absent)."""
    key = f"{element}_{suffix}"
    if element is None or key not in result.outputs.values or key not in result.outputs.labels:
        return None
    return result.outputs.values[key], list(result.outputs.labels[key])


def root_coordinates(motion: Motion, osim: OpenSimMap) -> dict:
    """{coordinate path: (value (N,), speed (N,))} of the root joint, from its body's pose."""
    root = osim.root
    body = osim.body(root.body)
    rot_c = osim.rotation
    r, p, w, v = link_kinematics(motion, motion.link_frame(body.link))
    # child frame origin (in ground axes below): body origin + body-frame child offset, both on our link
    offset = body.xyz + rot_c @ root.child_xyz
    point = p + np.einsum("nij,j->ni", r, offset)
    point_v = v + np.cross(w, point - p)
    r_g = np.einsum("ji,njk,kl->nil", rot_c, r, rot_c)           # OpenSim body axes -> ground axes
    x_g = point @ rot_c - root.parent_xyz                          # rot_c.T @ point, per node
    v_g, w_g = point_v @ rot_c, w @ rot_c
    if np.abs(r_g[:, 2, 2] - 1.0).max() > 1e-6 or np.abs(x_g[:, 2]).max() > 1e-6:
        raise UserError(f"the motion of {root.body} leaves the x-y plane of {root.joint} (a PlanarJoint)",
                        key="opensim root")
    tilt = np.unwrap(np.arctan2(r_g[:, 1, 0], r_g[:, 0, 0]))
    values = ((tilt, w_g[:, 2]), (x_g[:, 0], v_g[:, 0]), (x_g[:, 1], v_g[:, 1]))
    return dict(zip(root.coordinates, values))


def states_columns(result: Result, motion: Motion, osim: OpenSimMap, element: str | None, max_force: dict) -> Columns:
    """The states table's columns; ``element``: the muscles element's name, ``max_force``: our muscle name
    -> max isometric force (N, scaled)."""
    cols = Columns()
    covered = set()
    if osim.root is not None:
        for path, (value, speed) in root_coordinates(motion, osim).items():
            cols.add(f"{path}/value", value)
            cols.add(f"{path}/speed", speed)
        covered |= motion.ancestors(osim.body(osim.root.body).link)
    for c in osim.coordinates:
        j = motion.joint_id(c.joint) - 1
        cols.add(f"{c.path}/value", c.scale * motion.q[:, j] + c.offset)
        cols.add(f"{c.path}/speed", c.scale * motion.v[:, j])
        covered.add(c.joint)
    skipped = [n for n in result.motion.joint_names if n not in covered]
    if skipped:
        cols.notes.append(f"joints without an OpenSim coordinate (not exported): {', '.join(skipped)}")
    activation = muscle_output(result, element, "activation")
    if activation is not None:
        _muscle_columns(cols, osim, *activation, "activation")
    _tendon_columns(cols, result, osim, element, max_force)
    return cols


def _tendon_columns(cols: Columns, result: Result, osim: OpenSimMap, element: str | None, max_force: dict) -> None:
    """The tendon state of every mapped muscle whose tendon is compliant in the result."""
    compliant = muscle_output(result, element, "tendon_force")
    if compliant is None:
        return
    unknown = []
    for m in osim.muscles:
        if m.name not in compliant[1]:
            continue
        state, output, convert = TENDON_STATES.get(m.type, (None, None, None))
        found = muscle_output(result, element, output) if state else None
        if found is None or m.name not in found[1]:
            unknown.append(f"{m.path} ({m.type or 'type not given'})")
            continue
        values, labels = found
        cols.add(f"{m.path}/{state}", convert(values[:, labels.index(m.name)], max_force[m.name]))
    if unknown:
        cols.notes.append(f"compliant tendons whose OpenSim state we cannot give (not exported): {', '.join(unknown)}")


def _muscle_columns(cols: Columns, osim: OpenSimMap, values, labels, state: str | None) -> None:
    """One column per mapped muscle: ``<path>/<state>``, or ``<path>`` (a control) if ``state`` is None."""
    mapped = {m.name for m in osim.muscles}
    for m in osim.muscles:
        if m.name in labels:
            cols.add(m.path if state is None else f"{m.path}/{state}", values[:, labels.index(m.name)])
    skipped = [name for name in labels if name not in mapped]
    if skipped:
        cols.notes.append(f"muscles without an OpenSim counterpart (not exported): {', '.join(skipped)}")


def controls_columns(result: Result, osim: OpenSimMap, element: str | None) -> Columns:
    """The controls table's columns: muscle excitations (or activations) and coordinate actuators."""
    cols = Columns()
    for kind in ("excitation", "activation"):
        control = muscle_output(result, element, kind)
        if control is not None:
            _muscle_columns(cols, osim, *control, None)
            break
    mapped = {m.name for m in osim.muscles}
    unmapped = [i for i, name in enumerate(result.forces.muscles.names) if name not in mapped]
    for a in osim.actuators:
        j = result.motion.joint(a.joint)
        tau = result.forces.tau_reserve[:, j].copy()
        if unmapped:
            muscles = result.forces.muscles
            tau += np.einsum("nm,nm->n", muscles.moment_arm[:, unmapped, j], muscles.force[:, unmapped])
        sharing = sum(1 for b in osim.actuators if b.joint == a.joint)
        scale = next((c.scale for c in osim.coordinates if c.joint == a.joint), 1.0)
        cols.add(a.path, tau / (sharing * scale * a.optimal_force))
    return cols
