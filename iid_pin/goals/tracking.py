"""Tracking of measured data (OpenSim MocoTrack's state and contact tracking): coordinates from an OpenSim
.sto/.mot table, ground forces per foot from an OpenSim ExternalLoads .xml, each optionally low-pass filtered
and resampled at the problem's points, the data's time window mapped onto the normalized time 0..1."""

import math

import casadi as ca
import numpy as np

from iid_pin.goals.signals import prepared
from iid_pin.goals.speed import is_translation
from iid_pin.opensim.external_loads import read_external_loads
from iid_pin.opensim.joints import C as OPENSIM_TO_MODEL

AXES = ("x", "y", "z")
FRAMES = ("opensim", "model")


def coordinate_column(label: str) -> tuple:
    """(coordinate, "value" | "speed") of a column: an OpenSim state path ``/jointset/J/C/value`` or ``.../speed``,
    or a plain coordinate name (a .mot file); (None, None) for any other state path."""
    if not label.startswith("/"):
        return label, "value"
    parts = label.split("/")
    if len(parts) >= 4 and parts[1] == "jointset" and parts[-1] in ("value", "speed"):
        return parts[-2], parts[-1]
    return None, None


def _check_common(params) -> None:
    cutoff = params["lowpass"]
    if not (math.isfinite(cutoff) and cutoff >= 0):
        raise KeyError(f"'lowpass' must be a cutoff in Hz (0: no filter), got {cutoff}")
    order = params["lowpass_order"]
    if order != int(order) or not 1 <= order <= 8:
        raise KeyError(f"'lowpass_order' must be an integer in [1, 8], got {order}")
    for key in ("divide_by_duration", "allow_unused"):
        if key in params and not isinstance(params[key], bool):
            raise KeyError(f"'{key}' must be true or false")


def _read(ctx, path):
    """The measured Table at ``path`` through the reader the problem builder gives the goals."""
    if ctx.read_table is None:
        raise KeyError("this problem's goals were built without a table reader: tracking needs one")
    return ctx.read_table(path)


def _squared_error(ctx, params, per_point):
    """The integral ∫ dt of a (1, K) row (Moco's), or its mean over time with ``divide_by_duration``."""
    return ctx.mean(per_point) if params["divide_by_duration"] else ctx.integral(per_point)


def _tracked_columns(ctx, params, table) -> list:
    """(column, coordinate row, "value" | "speed", weight) of every column tracked."""
    free = [ctx.joint_names[i] for i in ctx.free_index]
    weights = params["weights"]
    tracked, unused = [], []
    for column in table.columns:
        coordinate, kind = coordinate_column(column)
        if kind == "speed" and not params["speeds"]:
            continue
        if coordinate not in free:
            unused.append(column)
            continue
        weight = weights.get(coordinate, 1.0)
        if weight < 0:
            raise KeyError(f"'weights': {coordinate} = {weight} must be >= 0")
        if weight > 0:
            tracked.append((column, ctx.joint_names.index(coordinate), kind, weight))
    if unused and not params["allow_unused"]:
        raise KeyError(f"columns of {table.path} that are no optimized coordinate: {', '.join(unused)} "
                       f"(the optimized ones: {', '.join(free)}); set allow_unused = true to ignore them")
    names = {coordinate_column(c)[0] for c in table.columns}
    stray = [w for w in weights if w not in names]
    if stray:
        raise KeyError(f"'weights' names {', '.join(stray)}, not a column of {table.path}")
    if not tracked:
        raise KeyError(f"nothing to track: no column of {table.path} is an optimized coordinate with weight > 0")
    return tracked


def coordinate_tracking(ctx, params):
    """Σ_c w_c (x_c − d_c(τ))² over the tracked columns c (coordinate values; speeds with ``speeds``), the
    data d from ``file`` (.sto/.mot; degrees converted by its inDegrees header, translations left in m),
    low-pass filtered at ``lowpass`` Hz, its window [start, end] s mapped onto 0..T; the integral over time
    (OpenSim Moco's MocoStateTrackingGoal) or, with ``divide_by_duration``, the mean."""
    _check_common(params)
    table = _read(ctx, ctx.data_path(params["file"]))
    total = 0
    for column, row, kind, weight in _tracked_columns(ctx, params, table):
        name = ctx.joint_names[row]
        scale = math.pi / 180 if table.in_degrees and not (ctx.model is not None and is_translation(ctx.model, name)) \
            else 1.0
        reference = prepared(table, column, params, ctx.tau, scale)
        values = ctx.q if kind == "value" else ctx.v
        total = total + weight * (values[row, :] - ca.DM(reference).T) ** 2
    return _squared_error(ctx, params, total)


def _groups(ctx, params, loads) -> dict:
    """ExternalForce name -> the contact elements whose forces add up to it (checked)."""
    groups = params.get("groups")
    if not isinstance(groups, dict) or not groups or not all(
            isinstance(v, list) and v and all(isinstance(n, str) for n in v) for v in groups.values()):
        raise KeyError("'groups' must be a table {ExternalForce name = [contact element names]}, e.g. "
                       "{Right_GRF = [\"heel_r\", \"front_r\"]}")
    contacts = [n for n, e in ctx.elements.items() if e.kind != "muscle" and ctx.output_sizes.get(f"{n}_force") == 3]
    for group, members in groups.items():
        if group not in loads.forces:
            raise KeyError(f"'groups' names {group!r}, not an ExternalForce of {loads.path}: "
                           f"{', '.join(loads.forces)}")
        for member in members:
            if member not in contacts:
                raise KeyError(f"'groups.{group}' names {member!r}, not a contact element with a force output; "
                               f"known: {', '.join(contacts) or '(none)'}")
    for key in params["weights"]:
        if key not in groups:
            raise KeyError(f"'weights' names {key!r}, not one of the groups: {', '.join(groups)}")
    return groups


def _key(table, name: str) -> str:
    """The table's own spelling of column ``name`` (a UserError naming the file and column when missing)."""
    table.column(name)
    return name if name in table.columns else next(k for k in table.columns if k.lower() == name.lower())


def force_tracking(ctx, params):
    """(1/BW) Σ_g w_g Σ_d (F_g,d − R_g,d(τ))² over the groups g (ExternalForce name -> contact elements, their
    ``{element}_force`` outputs summed) and the ``directions`` d, BW the body weight (Moco's
    MocoContactTrackingGoal, N s as an integral); the reference R from the ExternalLoads ``file`` and its data
    file, turned from OpenSim's ground (y up) into the model's world (z up) unless ``frame`` = "model";
    filter, window and integral/mean as coordinate_tracking."""
    _check_common(params)
    if params["frame"] not in FRAMES:
        raise KeyError(f"'frame' must be one of {', '.join(FRAMES)}, got {params['frame']!r}")
    directions = params["directions"]
    if not directions or any(d not in AXES for d in directions) or len(set(directions)) != len(directions):
        raise KeyError(f"'directions' must be distinct axes among x, y, z (the model's world), got {directions!r}")
    try:
        loads = read_external_loads(ctx.data_path(params["file"]))
    except ValueError as exc:
        raise KeyError(str(exc)) from None
    if not loads.datafile.is_file():
        raise KeyError(f"the ExternalLoads' datafile not found: {loads.datafile}")
    table = _read(ctx, loads.datafile)
    rows = [AXES.index(d) for d in directions]
    total = 0
    for group, members in _groups(ctx, params, loads).items():
        force = loads.forces[group]
        if force.force_expressed_in != "ground":
            raise KeyError(f"ExternalForce {group!r} is expressed in {force.force_expressed_in!r}: only ground")
        data = np.array([prepared(table, _key(table, c), params, ctx.tau) for c in force.force_columns()])
        if params["frame"] == "opensim":
            data = OPENSIM_TO_MODEL @ data
        model = sum(ctx.output(f"{m}_force") for m in members)
        error = model[rows, :] - ca.DM(data[rows, :])
        total = total + params["weights"].get(group, 1.0) * ca.sum1(error ** 2)
    return _squared_error(ctx, params, total) / ctx.body_weight


_COMMON = {"file": None, "lowpass": 0.0, "lowpass_order": 4, "start": None, "end": None, "divide_by_duration": False}
COORDINATE_TRACKING_PARAMS = {**_COMMON, "weights": {}, "speeds": False, "allow_unused": False}
FORCE_TRACKING_PARAMS = {**_COMMON, "groups": None, "weights": {}, "directions": ["x", "y", "z"], "frame": "opensim"}
