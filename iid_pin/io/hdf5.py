"""HDF5 result files (schema "iid_pin.result", see docs/hdf5_schema.md): write_result / read_result, and
read_provenance for how a file was made."""

from __future__ import annotations

import datetime
import os
import re
from pathlib import Path

import h5py
import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.base.atomic import atomic_path
from iid_pin.result import (Contacts, Forces, Motion, Muscles, OuterHistory, Outputs, Parameters, Provenance, Result,
                            Solve, Summary)

SCHEMA = "iid_pin.result"
SCHEMA_VERSION = "1.4"
#: Files with this major version can be read (any minor: minor versions only add things).
SUPPORTED_MAJOR = 1

_COMPRESS_MIN_SIZE = 4096  # arrays with at least this many elements are gzip-compressed
_SUBJECT_UNITS = {"height": "m", "mass": "kg"}
_NO_DESCRIPTION = "(no description given)"  # description attribute of an output/parameter the problem left bare
CASE_DESCRIPTIONS = {"study": "the study file's name", "case": "the case's name (condition_criterion)",
                     "condition": "the condition's name", "criterion": "the criterion (p1q2, ..., maxmax)",
                     "problem_sha256": "SHA-256 of the case's effective problem text (/problem/text)"}


# ====================================================================== labels as dataset names
_ESCAPED = {"%": "%25", "/": "%2F", "\0": "%00"}
_EMPTY_NAME = "%"   # never an escape's result otherwise: every literal "%" becomes "%25"


def dataset_name(key: str) -> str:
    """The dataset name of a label (a key of a dict-keyed group): the label itself when HDF5 takes it as a
    name, else the label with "%", "/" and NUL written as %XX ("." and ".." as %2E), "" as "%". Reversible
    (``unescape``); the file also keeps the verbatim label in the dataset's ``key`` attribute."""
    name = "".join(_ESCAPED.get(c, c) for c in key)
    if name in (".", ".."):
        return "%2E" * len(name)
    return name or _EMPTY_NAME


def unescape(name: str) -> str:
    """The label of a dataset name made by ``dataset_name``."""
    if name == _EMPTY_NAME:
        return ""
    return re.sub(r"%([0-9A-F]{2})", lambda m: chr(int(m.group(1), 16)), name)


def key_of(name: str, ds: h5py.Dataset) -> str:
    """The label a dataset stands for: its ``key`` attribute (escaped names, schema 1.4), else its name
    (then no escape was needed, and files before 1.4 hold the labels verbatim)."""
    return _text(ds.attrs["key"]) if "key" in ds.attrs else name


def _keep_key(ds: h5py.Dataset, key: str) -> h5py.Dataset:
    """Record the verbatim label on a dataset whose name had to be escaped."""
    if dataset_name(key) != key:
        ds.attrs["key"] = key
    return ds


# ====================================================================== writing
def write_result(path: str | os.PathLike, result: Result) -> Path:
    """Write `result` to the HDF5 file `path` atomically (the old file, if any, stays until the new one is
    complete). Raises ValueError if the result is inconsistent, UserError if the file cannot be written.
    Returns the path written."""
    result.validate()
    target = Path(path)
    with atomic_path(target) as temp:
        try:
            handle = h5py.File(temp, "w", track_order=True)
        except OSError as exc:
            raise UserError(f"cannot write the result file ({exc})", file=str(target)) from exc
        with handle as f:
            _write_all(f, result)
            f.flush()
    return target


def _write_all(f: h5py.File, r: Result) -> None:
    from iid_pin import __version__

    f.attrs["schema"] = SCHEMA
    f.attrs["schema_version"] = SCHEMA_VERSION
    f.attrs["converged"] = np.int8(r.converged)
    f.attrs["status"] = r.status
    f.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    f.attrs["iid_pin_version"] = __version__
    f.attrs["notes"] = r.provenance.notes

    g = _group(f, "solver")
    _string(g, "name", r.solve.solver, "solver used (ipopt, complex, ...)")
    _string(g, "status", r.status, "solver return status")
    _scalar(g, "converged", np.int8(r.converged), "1", "1 if the solver converged, else 0")
    _scalar(g, "iterations", np.int64(r.solve.iterations), "1", "solver iterations")
    _scalar(g, "wall_time", r.solve.wall_time, "s", "wall-clock time of the solve")
    _string(g, "transcription", r.solve.transcription, "transcription (collocation scheme or parameterization)")
    _scalar(g, "n_intervals", np.int64(r.solve.n_intervals), "1", "number of time intervals of the transcription")
    _string(g, "midpoint_acceleration", r.solve.midpoint_acceleration,
            "Hermite-Simpson midpoint accelerations as solved: free (own dynamics) or linear (mean of the nodes)")
    _scalar_dict(_group(g, "constraint_violations"), r.solve.constraint_violations, {},
                 "worst violation of this named constraint, in the constraint's own units")

    g = _group(f, "problem")
    _string(g, "text", r.provenance.problem_text,
            "the problem file's text, verbatim (with --set overrides: the effective problem)")
    _string(g, "path", r.provenance.problem_path, "path of the problem file")
    _strings(g, "reports", r.provenance.reports, "summary reports the problem selected")

    g = _group(f, "model")
    _string(g, "urdf_path", r.provenance.model_path, "path of the URDF model (muscles inside it)")
    _string(g, "urdf_sha256", r.provenance.model_sha256, "SHA-256 of the URDF file's bytes")
    _array(g, "gravity", r.provenance.gravity, "m/s^2", "gravity vector, world frame", "xyz")
    _scalar_dict(_group(g, "subject"), r.provenance.subject, _SUBJECT_UNITS,
                 "subject dimension used to scale the model (empty group: unscaled)")

    g = _group(f, "time")
    _array(g, "t", r.motion.time, "s", "node times; t[0] = 0, t[-1] = final time", "node")

    g = _group(f, "joints")
    _strings(g, "names", r.motion.joint_names, "joint (velocity) coordinate names, the columns of v, a, tau")
    _strings(g, "units", r.motion.joint_units, "rad (revolute) or m (prismatic) per coordinate")
    if r.motion.q_units is not None:
        _strings(g, "q_units", r.motion.q_units, "unit of each configuration entry (nq != nv)")
    _array(g, "q", r.motion.q, r.motion.config_units, "joint configuration", "node x q")
    _array(g, "v", r.motion.v, r.motion.velocity_units, "joint velocity", "node x joint")
    _array(g, "a", r.motion.a, r.motion.acceleration_units, "joint acceleration", "node x joint")

    g = _group(f, "muscles")
    _strings(g, "names", r.forces.muscles.names, "muscle names, the columns of the muscle arrays")
    _array(g, "force", r.forces.muscles.force, "N", "muscle force f_i", "node x muscle")
    _array(g, "strength", r.forces.muscles.strength, "N", "muscle strength N_i (upper bound of f_i)", "node x muscle")
    _array(g, "length", r.forces.muscles.length, "m", "muscle-tendon path length L_i", "node x muscle")
    _array(g, "moment_arm", r.forces.muscles.moment_arm, r.motion.moment_arm_units,
           "moment arm r = -dL/dq; tau_muscle = sum_i r_i f_i", "node x muscle x joint")

    g = _group(f, "contact")
    _strings(g, "names", r.forces.contacts.names, "contact names")
    _array(g, "force", r.forces.contacts.force, "N", "contact force on the body, world frame", "node x contact x xyz")
    _array(g, "moment", r.forces.contacts.moment, "N m",
           "contact moment about the contact frame origin, world frame", "node x contact x xyz")
    _array(g, "cop", r.forces.contacts.cop, "m", "centre of pressure, world frame (NaN where the normal force is ~0)",
           "node x contact x xyz")

    g = _group(f, "generalized_forces")
    units = r.motion.generalized_force_units
    _array(g, "muscles", r.forces.tau_muscle, units, "generalized force of the muscles", "node x joint")
    _array(g, "contact", r.forces.tau_contact, units, "generalized force of the contacts", "node x joint")
    _array(g, "reserve", r.forces.tau_reserve, units, "reserve (residual) actuators", "node x joint")
    _array(g, "total", r.forces.tau_total, units, "muscles + contact + reserve = rnea(q, v, a)", "node x joint")

    g = _group(f, "com")
    _array(g, "position", r.motion.com_position, "m", "whole-body centre of mass, world frame", "node x xyz")
    _array(g, "velocity", r.motion.com_velocity, "m/s", "centre-of-mass velocity, world frame", "node x xyz")

    g = _group(f, "objective")
    _scalar(g, "value", r.solve.objective, "", "objective value (units of the criterion) = sum of the terms")
    _scalar_dict(_group(g, "terms"), r.solve.objective_terms, {}, "weighted value of this objective term")

    g = _group(f, "summary")
    _scalar_dict(g, r.summary.values, r.summary.units, "headline number")

    g = _group(f, "outputs")
    for key, data in r.outputs.values.items():
        description = r.outputs.descriptions[key] or _NO_DESCRIPTION
        ds = _keep_key(_array(g, dataset_name(key), data, r.outputs.units[key], description,
                              " x ".join(r.outputs.dims[key])), key)
        if key in r.outputs.labels:
            ds.attrs.create("labels", np.array(r.outputs.labels[key], dtype=object), dtype=h5py.string_dtype("utf-8"))

    g = _group(f, "parameters")
    for key, value in r.parameters.values.items():
        ds = _scalar(g, dataset_name(key), value, r.parameters.units[key],
                     r.parameters.descriptions[key] or _NO_DESCRIPTION)
        _keep_key(ds, key).attrs["free"] = np.int8(r.parameters.free[key])

    if r.outer is not None:
        _write_outer(_group(f, "outer"), r.outer)
    if r.provenance.case:
        g = _group(f, "case")
        for key, value in r.provenance.case.items():
            _keep_key(_string(g, dataset_name(key), value, "sweep case: " + CASE_DESCRIPTIONS.get(key, key)), key)


def _write_outer(g: h5py.Group, h: OuterHistory) -> None:
    """The outer loop's history (schema 1.2; only in results of an outer method)."""
    _string(g, "method", h.method, "outer method (complex: Box 1965)")
    _string(g, "criterion", h.criterion, "outer criterion minimized over the design parameters")
    _string(g, "term", h.term, "the objective term, for criterion = term (else empty)")
    _strings(g, "parameter_names", h.parameter_names, "design parameters, the last axis of vertices and points")
    _array(g, "lower", h.lower, "", "lower bound of each design parameter (its own unit)", "parameter")
    _array(g, "upper", h.upper, "", "upper bound of each design parameter (its own unit)", "parameter")
    _scalar(g, "value", h.value, "", "outer criterion at the best vertex")
    _array(g, "vertices", h.vertices, "", "the complex after each iteration (0: the starting complex)",
           "iteration x vertex x parameter")
    _array(g, "values", h.values, "", "criterion at each vertex", "iteration x vertex")
    _array(g, "evaluations", h.evaluations, "1", "evaluations (inner solves) spent up to this iteration", "iteration")
    _array(g, "value_spread", h.value_spread, "1", "(max - min) of the values over max(1, |best|)", "iteration")
    _array(g, "point_spread", h.point_spread, "1", "largest vertex spread as a fraction of the bound range",
           "iteration")
    _array(g, "points", h.points, "", "every evaluated design, in order", "evaluation x parameter")
    _array(g, "point_values", h.point_values, "", "criterion of each evaluation; NaN: the inner solve failed "
                                                  "(an implicit-constraint violation)", "evaluation")
    _strings(g, "point_status", h.point_status, "inner solver status of each evaluation")
    _array(g, "point_iterations", h.point_iterations, "1", "inner solver iterations of each evaluation", "evaluation")
    _array(g, "point_wall_time", h.point_wall_time, "s", "wall time of each inner solve", "evaluation")
    _scalar_dict(_group(g, "options"), h.options, {}, "outer method option")


def _group(parent: h5py.Group, name: str) -> h5py.Group:
    return parent.create_group(name, track_order=True)


def _describe(ds: h5py.Dataset, unit: str, description: str) -> None:
    ds.attrs["unit"] = unit
    ds.attrs["description"] = description


def _string(g: h5py.Group, name: str, value: str, description: str) -> h5py.Dataset:
    ds = g.create_dataset(name, data=value, dtype=h5py.string_dtype("utf-8"))
    _describe(ds, "", description)
    return ds


def _strings(g: h5py.Group, name: str, values: list[str], description: str) -> None:
    data = np.array(list(values), dtype=object).reshape(len(values))
    ds = g.create_dataset(name, data=data, dtype=h5py.string_dtype("utf-8"))
    _describe(ds, "", description)


def _scalar(g: h5py.Group, name: str, value, unit: str, description: str) -> h5py.Dataset:
    data = value if isinstance(value, np.generic) else np.float64(value)
    ds = g.create_dataset(name, data=data)
    _describe(ds, unit, description)
    return ds


def _scalar_dict(g: h5py.Group, values: dict[str, float], units: dict[str, str], description: str) -> None:
    """One scalar dataset per label (any string: escaped where HDF5 needs it, see dataset_name)."""
    for key, value in values.items():
        _keep_key(_scalar(g, dataset_name(key), value, units.get(key, ""), description), key)


def _array(g: h5py.Group, name: str, data: np.ndarray, unit: str | list[str], description: str,
           dims: str) -> h5py.Dataset:
    data = np.asarray(data, dtype=np.float64)
    options = {}
    if data.size >= _COMPRESS_MIN_SIZE and all(data.shape):
        options = {"compression": "gzip", "compression_opts": 4, "chunks": True}
    ds = g.create_dataset(name, data=data, **options)
    if isinstance(unit, str):
        _describe(ds, unit, description)
    else:
        columns = list(unit)
        _describe(ds, columns[0] if len(set(columns)) == 1 else "mixed (see column_units)", description)
        ds.attrs.create("column_units", np.array(columns, dtype=object), dtype=h5py.string_dtype("utf-8"))
    ds.attrs["dims"] = dims
    return ds


# ====================================================================== reading
def read_result(path: str | os.PathLike) -> Result:
    """Read a result file written by write_result. Raises UserError naming the file (and the dataset) if
    it is missing, not HDF5, not an iid_pin result, of a newer unsupported schema version, or incomplete."""
    source = Path(path)
    name = str(source)
    if not source.exists():
        raise UserError("result file not found", file=name)
    if source.is_dir():
        raise UserError("expected a result file, got a directory", file=name)
    if not h5py.is_hdf5(source):
        raise UserError("not an HDF5 file (expected an iid_pin result .h5)", file=name)
    try:
        with h5py.File(source, "r") as f:
            minor = _check_schema(f, name)
            result = _read_all(f, name, minor)
    except UserError:
        raise
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise UserError(f"malformed result file ({exc})", file=name) from exc
    try:
        return result.validate()
    except ValueError as exc:
        raise UserError(f"inconsistent result file: {exc}", file=name) from exc


def read_provenance(path: str | os.PathLike) -> dict:
    """What a result file says about how it was made, without its arrays: ``problem_text``, ``model_sha256``,
    ``converged``, ``status``, ``iterations``, ``wall_time``, ``notes`` (for deciding whether to solve again).
    UserError as read_result's when it is not a readable result file."""
    name = str(path)
    if not Path(path).is_file() or not h5py.is_hdf5(path):
        raise UserError("not an iid_pin result file", file=name)
    try:
        with h5py.File(path, "r") as f:
            _check_schema(f, name)
            return {"problem_text": str(f["problem/text"].asstr()[()]),
                    "model_sha256": str(f["model/urdf_sha256"].asstr()[()]),
                    "converged": bool(f["solver/converged"][()]), "status": str(f["solver/status"].asstr()[()]),
                    "iterations": int(f["solver/iterations"][()]), "wall_time": float(f["solver/wall_time"][()]),
                    "notes": _text(f.attrs.get("notes", ""))}
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise UserError(f"malformed result file ({exc})", file=name) from exc


def _check_schema(f: h5py.File, name: str) -> int:
    """Refuse foreign files and other majors; return the file's minor version."""
    schema = _text(f.attrs.get("schema"))
    if schema != SCHEMA:
        raise UserError(f"not an iid_pin result file (root attribute schema = {schema!r}, "
                        f"expected {SCHEMA!r})", file=name, key="schema")
    version = _text(f.attrs.get("schema_version"))
    major_text, _, minor_text = str(version).partition(".")
    try:
        major, minor = int(major_text), int(minor_text or 0)
    except ValueError:
        raise UserError(f"unreadable schema_version {version!r}", file=name, key="schema_version") from None
    if major > SUPPORTED_MAJOR:
        raise UserError(f"schema_version {version} is newer than this iid_pin can read "
                        f"({SUPPORTED_MAJOR}.x); upgrade iid_pin", file=name, key="schema_version")
    if major < SUPPORTED_MAJOR:
        raise UserError(f"schema_version {version} is no longer supported (this iid_pin reads "
                        f"{SUPPORTED_MAJOR}.x)", file=name, key="schema_version")
    return minor


def _read_all(f: h5py.File, name: str, minor: int) -> Result:
    def get(key: str) -> h5py.Dataset:
        obj = f.get(key)
        if not isinstance(obj, h5py.Dataset):
            raise UserError(f"missing dataset {key!r}", file=name, key=key)
        return obj

    def group(key: str) -> h5py.Group:
        obj = f.get(key)
        if not isinstance(obj, h5py.Group):
            raise UserError(f"missing group {key!r}", file=name, key=key)
        return obj

    def array(key: str) -> np.ndarray:
        return np.asarray(get(key)[()], dtype=np.float64)

    def string(key: str) -> str:
        return str(get(key).asstr()[()])

    def strings(key: str) -> list[str]:
        return [str(s) for s in get(key).asstr()[()]]

    def number(key: str) -> float:
        return float(get(key)[()])

    def scalars(key: str) -> tuple[dict[str, float], dict[str, str]]:
        values, units = {}, {}
        for k, ds in _datasets(group(key), name):
            values[k] = float(ds[()])
            units[k] = _text(ds.attrs.get("unit", ""))
        return values, units

    q_units = strings("/joints/q_units") if "q_units" in group("/joints") else None
    summary, summary_units = scalars("/summary")
    declared = _read_declared(group, name) if minor >= 1 else (Outputs(), Parameters())  # 1.0: none
    reports = strings("/problem/reports") if minor >= 1 else []
    outer = _read_outer(f, name) if minor >= 2 and "outer" in f else None
    case = {k: str(ds.asstr()[()]) for k, ds in _datasets(group("/case"), name)} if minor >= 3 and "case" in f else {}
    motion = Motion(time=array("/time/t"), joint_names=strings("/joints/names"), joint_units=strings("/joints/units"),
                    q=array("/joints/q"), v=array("/joints/v"), a=array("/joints/a"), q_units=q_units,
                    com_position=array("/com/position"), com_velocity=array("/com/velocity"))
    muscles = Muscles(names=strings("/muscles/names"), force=array("/muscles/force"),
                      strength=array("/muscles/strength"), length=array("/muscles/length"),
                      moment_arm=array("/muscles/moment_arm"))
    contacts = Contacts(names=strings("/contact/names"), force=array("/contact/force"),
                        moment=array("/contact/moment"), cop=array("/contact/cop"))
    forces = Forces(tau_muscle=array("/generalized_forces/muscles"), tau_contact=array("/generalized_forces/contact"),
                    tau_reserve=array("/generalized_forces/reserve"), muscles=muscles, contacts=contacts)
    midpoint = string("/solver/midpoint_acceleration") if "/solver/midpoint_acceleration" in f else ""
    solve = Solve(objective=number("/objective/value"), objective_terms=scalars("/objective/terms")[0],
                  constraint_violations=scalars("/solver/constraint_violations")[0], solver=string("/solver/name"),
                  status=string("/solver/status"), converged=bool(get("/solver/converged")[()]),
                  iterations=int(get("/solver/iterations")[()]), wall_time=number("/solver/wall_time"),
                  transcription=string("/solver/transcription"), midpoint_acceleration=midpoint,
                  n_intervals=int(get("/solver/n_intervals")[()]))
    provenance = Provenance(problem_text=string("/problem/text"), problem_path=string("/problem/path"),
                            reports=reports, model_path=string("/model/urdf_path"),
                            model_sha256=string("/model/urdf_sha256"), subject=scalars("/model/subject")[0],
                            gravity=array("/model/gravity"), notes=_text(f.attrs.get("notes", "")), case=case)
    outputs, parameters = declared
    return Result(motion=motion, forces=forces, solve=solve, outputs=outputs, parameters=parameters,
                  summary=Summary(values=summary, units=summary_units), provenance=provenance, outer=outer)


def _read_declared(group, name: str) -> tuple[Outputs, Parameters]:
    """The /outputs and /parameters groups (schema 1.1)."""
    outputs: dict[str, dict] = {k: {} for k in ("values", "units", "dims", "labels", "descriptions")}
    parameters: dict[str, dict] = {k: {} for k in ("values", "units", "free", "descriptions")}
    for key, ds in _datasets(group("/outputs"), name):
        outputs["values"][key] = np.asarray(ds[()], dtype=np.float64)
        outputs["units"][key] = _text(ds.attrs["unit"])
        outputs["dims"][key] = _text(ds.attrs["dims"]).split(" x ")
        outputs["descriptions"][key] = _description(ds)
        if "labels" in ds.attrs:
            outputs["labels"][key] = [_text(s) for s in ds.attrs["labels"]]
    for key, ds in _datasets(group("/parameters"), name):
        parameters["values"][key] = float(ds[()])
        parameters["units"][key] = _text(ds.attrs["unit"])
        parameters["free"][key] = bool(ds.attrs["free"])
        parameters["descriptions"][key] = _description(ds)
    return Outputs(**outputs), Parameters(**parameters)


def _read_outer(f: h5py.File, name: str) -> OuterHistory:
    """The /outer group (schema 1.2) as an OuterHistory."""
    g = f["outer"]
    arrays = {key: np.asarray(g[key][()], dtype=np.float64) for key in (
        "lower", "upper", "vertices", "values", "evaluations", "value_spread", "point_spread", "points",
        "point_values", "point_iterations", "point_wall_time")}
    return OuterHistory(method=g["method"].asstr()[()], criterion=g["criterion"].asstr()[()],
                        term=g["term"].asstr()[()], parameter_names=[str(s) for s in g["parameter_names"].asstr()[()]],
                        point_status=[str(s) for s in g["point_status"].asstr()[()]], value=float(g["value"][()]),
                        options={k: float(ds[()]) for k, ds in _datasets(g["options"], name)}, **arrays)


def _datasets(g: h5py.Group, name: str):
    """(label, dataset) of each dataset of a dict-keyed group, in the file's order."""
    for key, ds in g.items():
        if not isinstance(ds, h5py.Dataset):
            raise UserError(f"unexpected group {ds.name!r}", file=name, key=ds.name)
        yield key_of(key, ds), ds


def _description(ds: h5py.Dataset) -> str:
    text = _text(ds.attrs.get("description", ""))
    return "" if text == _NO_DESCRIPTION else text


def _text(value) -> str | None:
    """An attribute value as str (h5py may return bytes for fixed-length strings)."""
    if value is None:
        return None
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    return str(value)
