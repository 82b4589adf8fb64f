"""The sweep's summary: one row per case (its condition and criterion, how it ran, and the headline numbers of
its result file, the reports' summary), as CSV and Markdown, with a few findings across the criteria. A pedaling
study's Markdown has the pedaling columns and findings; any other study's has every headline number with its
unit."""

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iid_pin.result import muscle_ratio
from iid_pin.base.atomic import write_text_atomic

#: the Markdown table's headline columns: (summary key, header)
MARKDOWN_COLUMNS = (("criterion", "criterion value"), ("peak_crank_moment", "peak M (N m)"),
                    ("peak_after_tdc", "at (deg after TDC)"), ("pedal_angle_range", "pedal-angle range (deg)"),
                    ("knee_flexion_bdc", "knee at BDC (deg)"), ("peak_activation", "max f/N"))


@dataclass
class Row:
    """One case in the summary."""

    case: str
    condition: str
    criterion: str
    p: int | None
    q: int | None
    cadence: float          # nan for a set condition
    power: float
    grade: float
    sets: tuple             # a set condition's overrides (empty for cadence/power)
    ran: str
    converged: bool
    status: str
    iterations: int
    wall_time: float
    file: str
    start: str = ""
    values: dict = field(default_factory=dict)      # summary key -> number (the result's headline numbers)
    units: dict = field(default_factory=dict)


def _headline(result) -> tuple[dict, dict]:
    values, units = dict(result.summary), dict(result.summary_units)
    if result.n_muscles:
        values["peak_activation"], units["peak_activation"] = float(np.nanmax(muscle_ratio(result))), "1"
    return values, units


def summary_rows(cases: list, records: dict, load) -> list:
    """A row per case, in the study's order; cases without a record were not run (the sweep stopped).
    ``load``: path -> Result (e.g. a cached read_result)."""
    rows = []
    for case in cases:
        record = records.get(case.name)
        c, k = case.condition, case.criterion
        pedal = [getattr(c, name, math.nan) for name in ("cadence", "power", "grade")]
        row = Row(case.name, c.name, k.name, k.p, k.q, *pedal, getattr(c, "sets", ()), "not run", False, "", 0,
                  math.nan, "")
        if record is not None:
            row.ran, row.converged, row.status = record.ran, record.converged, record.status
            row.iterations, row.wall_time, row.file = record.iterations, record.wall_time, record.file
            row.start = record.start
            if record.file:
                row.values, row.units = _headline(load(record.file))
        rows.append(row)
    return rows


def _keys(rows: list) -> list:
    keys = []
    for row in rows:
        keys += [k for k in row.values if k not in keys]
    return keys


def _units(rows: list) -> dict:
    return {k: u for row in rows for k, u in row.units.items()}


def is_pedaling(rows: list) -> bool:
    """Whether the rows are a pedaling study's (cadence/power conditions)."""
    return bool(rows) and not rows[0].sets


def _condition_columns(rows: list) -> tuple[list, object]:
    """The header and a row -> cells function of what the conditions set."""
    if is_pedaling(rows):
        return (["set_cadence [rpm]", "set_power [W]", "set_grade [1]"],
                lambda r: [f"{r.cadence:g}", f"{r.power:g}", f"{r.grade:g}"])
    return ["set"], lambda r: ["; ".join(r.sets)]


def summary_csv(rows: list) -> str:
    """Every column: the case, what its condition set, how it ran, then each headline number as ``key [unit]``."""
    keys, units = _keys(rows), _units(rows)
    header, cells = _condition_columns(rows)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["case", "condition", "criterion", "p", "q", *header, "ran", "converged", "status", "iterations",
                     "wall_time [s]", "start", "file", *(f"{k} [{units.get(k, '')}]" for k in keys)])
    for r in rows:
        writer.writerow([r.case, r.condition, r.criterion, "" if r.p is None else r.p, "" if r.q is None else r.q,
                         *cells(r), r.ran, int(r.converged), r.status, r.iterations, f"{r.wall_time:.3f}", r.start,
                         Path(r.file).name if r.file else "", *(f"{r.values[k]:.6g}" if k in r.values else ""
                                                                 for k in keys)])
    return buf.getvalue()


def _cell(row: Row, key: str) -> str:
    value = row.values.get(key)
    if value is None or not math.isfinite(value):
        return ""
    return f"{value:.4g}" if key == "criterion" else f"{value:.1f}" if abs(value) >= 10 else f"{value:.3f}"


def findings(rows: list) -> list:
    """Per condition (pedaling): the criterion with the largest and the smallest peak crank moment (and where),
    the spread of the pedal-angle ranges; then the cases that did not converge or were not run."""
    notes = []
    for condition in dict.fromkeys(r.condition for r in rows if not r.sets):
        solved = [r for r in rows if r.condition == condition and r.converged and "peak_crank_moment" in r.values]
        if not solved:
            continue
        high = max(solved, key=lambda r: r.values["peak_crank_moment"])
        low = min(solved, key=lambda r: r.values["peak_crank_moment"])
        ranges = [r.values["pedal_angle_range"] for r in solved if "pedal_angle_range" in r.values]
        angles = [r.values["peak_after_tdc"] for r in solved if "peak_after_tdc" in r.values]
        note = (f"{condition}: peak crank moment highest with {high.criterion} ({high.values['peak_crank_moment']:.1f} "
                f"N m at {high.values.get('peak_after_tdc', math.nan):.0f} deg after TDC), lowest with {low.criterion} "
                f"({low.values['peak_crank_moment']:.1f} N m at {low.values.get('peak_after_tdc', math.nan):.0f} deg)")
        if angles:
            note += f"; peaks at {min(angles):.0f}-{max(angles):.0f} deg after TDC"
        if ranges:
            note += f"; pedal-angle range {min(ranges):.0f}-{max(ranges):.0f} deg"
        notes.append(note)
    failed = [f"{r.case} ({r.status})" for r in rows if not r.converged and r.ran != "not run"]
    if failed:
        notes.append(f"not converged: {', '.join(failed)}")
    waiting = [r.case for r in rows if r.ran == "not run"]
    if waiting:
        notes.append(f"not run: {len(waiting)} case(s), {', '.join(waiting[:4])}{', ...' if len(waiting) > 4 else ''} "
                     "(the sweep stopped; the same command resumes it)")
    return notes


def markdown_columns(rows: list) -> list:
    """(summary key, header) of the Markdown table: pedaling's main columns, else every headline number."""
    if is_pedaling(rows):
        return list(MARKDOWN_COLUMNS)
    units = _units(rows)
    return [(k, f"{k} ({units[k]})" if units.get(k, "1") != "1" else k) for k in _keys(rows)]


def summary_markdown(rows: list, title: str, meta: dict | None = None) -> str:
    """The headline table (one row per case) and the findings."""
    out = [f"# {title}", ""]
    if meta:
        out += [f"- {k}: {v}" for k, v in meta.items()] + [""]
    columns = markdown_columns(rows)
    out += ["| case | criterion | status | " + " | ".join(h for _, h in columns) + " | iterations | time (s) |",
            "|---|---|---|" + "---:|" * (len(columns) + 2)]
    for r in rows:
        status = r.status if r.converged else f"**{r.status or r.ran}**"
        out.append(f"| {r.case} | {r.criterion} | {status} | " + " | ".join(_cell(r, k) for k, _ in columns)
                   + f" | {r.iterations} | {'' if math.isnan(r.wall_time) else f'{r.wall_time:.2f}'} |")
    notes = findings(rows)
    if notes:
        out += ["", "Findings:", ""] + [f"- {n}" for n in notes]
    return "\n".join(out) + "\n"


def write_summary(rows: list, out_dir: Path, title: str, meta: dict | None = None) -> list:
    """``summary.csv`` and ``summary.md`` in ``out_dir`` (atomic)."""
    return [write_text_atomic(Path(out_dir) / "summary.csv", summary_csv(rows)),
            write_text_atomic(Path(out_dir) / "summary.md", summary_markdown(rows, title, meta))]
