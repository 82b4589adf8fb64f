"""``iid-pin export RESULT.h5 --opensim DIR``: the result as files OpenSim reads (see docs/opensim.md).

Writes ``<stem>_states.sto`` (coordinates and muscle states; a MocoTrajectory too), ``<stem>_controls.sto``,
``<stem>_grf.mot`` and ``<stem>_external_loads.xml`` (the contact loads) into DIR, all or nothing.
Wire into the CLI with ``add_arguments(subparser)`` and ``run(args) -> exit code``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.export.motion import motion_of
from iid_pin.export.opensim_loads import external_loads_xml, loads_columns
from iid_pin.export.opensim_states import controls_columns, states_columns
from iid_pin.export.problem_text import contact_frames, force_tables, muscle_element
from iid_pin.io.sto import sto_text, write_all
from iid_pin.model.environment import move_stored_joints
from iid_pin.opensim.mapping import read_opensim_map
from iid_pin.result import Result

MOCO_COUNTS = ("num_controls", "num_derivatives", "num_input_controls", "num_multipliers", "num_parameters",
               "num_slacks", "num_states")


@dataclass
class Export:
    """What `export_opensim` wrote, and the notes on what has no OpenSim counterpart."""

    files: list
    osim_file: str
    notes: list = field(default_factory=list)


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("result", metavar="RESULT.h5", help="result file written by `iid-pin solve`")
    parser.add_argument("--opensim", required=True, metavar="DIR",
                        help="folder for the OpenSim files (created if missing)")
    parser.add_argument("--model", metavar="URDF",
                        help="use this URDF instead of the model the result names (warns if it differs)")
    return parser


def run(args: argparse.Namespace) -> int:
    done = export_opensim(args.result, args.opensim, model_file=args.model, progress=print)
    for line in done.notes:
        print(f"note: {line}")
    for path in done.files:
        print(f"wrote {path}")
    print(f"OpenSim model: {done.osim_file}")
    return 0


def _load_model(result: Result, result_file: Path, model_file, say):
    """(URDF, HumanModel, scaled OpenSim map) of the result: its model scaled to its subject, with the
    environment joints its problem moved (``[model] joint_origins``) where the solve had them."""
    from iid_pin.model.loading import load_human
    from iid_pin.viz.geometry import result_model_file

    urdf = result_model_file(result, result_file, model_file, say, command="iid-pin export")
    subject = result.provenance.subject
    human = load_human(urdf, subject_height=subject.get("height"), subject_mass=subject.get("mass"))
    move_stored_joints(human.pin_model, result.provenance.problem_text, file=result_file)
    osim = read_opensim_map(urdf)
    if osim is None:
        raise UserError("the model has no <opensim> map (it names no OpenSim model: see docs/opensim.md)", file=urdf)
    scale = human.subject["height"] / human.reference["height"] if human.subject else 1.0
    return urdf, human, osim.scaled(scale)


def _increasing(time: np.ndarray) -> np.ndarray:
    """Row indices with strictly increasing time (a repeated node time keeps its first row)."""
    keep = np.concatenate([[True], np.diff(time) > 0])
    return np.flatnonzero(keep)


def export_opensim(result_file, out_dir, model_file=None, progress=None) -> Export:
    """Write the OpenSim files of ``result_file`` into ``out_dir``; UserError (nothing written) on bad input."""
    say = progress or (lambda line: None)
    from iid_pin.io.hdf5 import read_result

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UserError("the --opensim folder is a file, not a directory", file=out)
    result_file = Path(result_file)
    result = read_result(result_file)
    urdf, human, osim = _load_model(result, result_file, model_file, say)
    motion = motion_of(result, human.pin_model, urdf)
    max_force = {m.name: m.max_isometric_force for m in human.muscles}
    rows = _increasing(result.motion.time)
    osim_file = (urdf.parent / osim.file).resolve() if osim.file else Path(osim.model)
    meta = {"iid_pin_result": result_file.name, "iid_pin_model": urdf.name, "opensim_model": osim.model,
            "opensim_file": osim_file.name, "length_scale": f"{osim.length_scale:.12g}"}
    tables = force_tables(result, result_file)
    element = muscle_element(tables)
    states = states_columns(result, motion, osim, element, max_force)
    controls = controls_columns(result, osim, element)
    loads, forces = loads_columns(result, motion, osim, contact_frames(result, tables, result_file))
    stem = result_file.stem
    texts = {}
    for cols, suffix, counts in ((states, "states.sto", "num_states"), (controls, "controls.sto", "num_controls")):
        if cols.labels:
            moco = {k: len(cols.labels) if k == counts else 0 for k in MOCO_COUNTS}
            table = cols.table(f"{stem} {suffix[:-4]}", result.motion.time, {**moco, **meta}, rows)
            texts[out / f"{stem}_{suffix}"] = sto_text(table)
    notes = states.notes + [n for n in controls.notes if n not in states.notes] + loads.notes
    if forces:
        mot = f"{stem}_grf.mot"
        texts[out / mot] = sto_text(loads.table(f"{stem} grf", result.motion.time, meta, rows))
        texts[out / f"{stem}_external_loads.xml"] = external_loads_xml(f"{stem}_external_loads", mot, forces)
    elif not result.forces.contacts.names:
        notes.append("the result has no contacts: no external loads written")
    if len(rows) < result.n_nodes:
        notes.append(f"{result.n_nodes - len(rows)} repeated node time(s) dropped (OpenSim needs increasing times)")
    if osim.length_scale != 1.0:
        notes.append(f"the model is {osim.length_scale:.6g} x the size of {osim_file.name}: scale that model by "
                     "this factor (lengths) before loading these files")
    try:
        out.mkdir(parents=True, exist_ok=True)
        files = write_all(texts)
    except OSError as exc:
        raise UserError(f"cannot write the OpenSim files ({exc})", file=out) from exc
    return Export(files, str(osim_file), notes)
