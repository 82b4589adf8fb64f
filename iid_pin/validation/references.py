"""A reference (file path or bundled name) -> a measured :class:`~iid_pin.validation.quantities.Trial`.

- ``.h5`` / ``.hdf5``: another iid_pin result (e.g. a prediction to compare against).
- a table with a vertical-force column: force-plate processing of a jump (jump quantities), plus any
  other columns as joint angles.
- a table without one (e.g. an OpenSim inverse-kinematics .mot): joint angles; events start = first sample,
  end = last sample, no take-off.
"""

from __future__ import annotations

from dataclasses import dataclass

from iid_pin.base.errors import UserError
from iid_pin.measured.forceplate import analyse_table, vertical_force
from iid_pin.validation.quantities import Trial, forceplate_trial, kinematic_series, result_trial
from iid_pin.measured.readers import load_result, read_table, resolve_reference


@dataclass(frozen=True)
class ReferenceOptions:
    """How to read references: rate for files without time, jump type, take-off threshold, force columns."""

    rate: float | None = None
    jump: str | None = None
    threshold: float = 20.0
    force_columns: tuple[str, ...] = ()
    displacement_origin: str = "start"


def load_reference(spec: str, options: ReferenceOptions | None = None) -> Trial:
    """Read and process one reference into a Trial (see the module docstring)."""
    options = options or ReferenceOptions()
    path, named = resolve_reference(spec)
    source = str(spec) if named is not None else str(path)
    if path.suffix.lower() in (".h5", ".hdf5"):
        trial = result_trial(load_result(path), source, displacement_origin=options.displacement_origin)
        trial.kind = "measured"
        return trial
    rate = named.rate if named is not None else options.rate
    jump = options.jump or (named.jump if named is not None else "sj")
    table = read_table(path, rate=rate)
    table.path = source
    try:
        _, used = vertical_force(table, list(options.force_columns) or None)
    except UserError:
        if options.force_columns:
            raise
        used = []
    series = kinematic_series(table, exclude=used)
    if not used:
        if not series:
            raise UserError("has neither a vertical force nor joint-angle columns", file=source, key="header")
        events = {"start": float(table.time[0]), "end": float(table.time[-1])}
        return Trial(source, series, events, None, {}, kind="measured")
    analysis = analyse_table(table, jump, options.threshold, used)
    trial = forceplate_trial(analysis, source, options.displacement_origin)
    for name, value in series.items():
        trial.series.setdefault(name, value)
    return trial
