"""The sweep's summary: one row per case (its condition and criterion, how it ran, and the headline numbers of
its result file, the reports' summary), as CSV and Markdown, with a few findings across the criteria. A study
whose condition kind is registered (``registry().condition_kinds``, e.g. pedaling's) has that kind's Markdown
columns and findings; any other study's Markdown has every headline number with its unit."""

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iid_pin.result import muscle_ratio
from iid_pin.base.atomic import write_text_atomic
from iid_pin.registry import registry

@dataclass
class Row:
    """One case in the summary."""

    case: str
    condition: str
    criterion: str
    p: int | None
    q: int | None
    kind: str               # the condition's kind: "set" or a registered one
    columns: tuple          # the CSV headers of what the condition sets, and its cells
    cells: list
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
    values, units = dict(result.summary.values), dict(result.summary.units)
    if result.forces.muscles.count:
        values["peak_activation"], units["peak_activation"] = float(np.nanmax(muscle_ratio(result))), "1"
    return values, units


def summary_rows(cases: list, records: dict, load) -> list:
    """A row per case, in the study's order; cases without a record were not run (the sweep stopped).
    ``load``: path -> Result (e.g. a cached read_result)."""
    rows = []
    for case in cases:
        record = records.get(case.name)
        c, k = case.condition, case.criterion
        row = Row(case.name, c.name, k.name, k.p, k.q, c.kind, tuple(c.columns), c.cells(), "not run", False, "", 0,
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


def _kind(rows: list):
    """The registered condition kind of the rows (None: set conditions, or no rows)."""
    return registry().condition_kinds.get(rows[0].kind) if rows else None


def summary_csv(rows: list) -> str:
    """Every column: the case, what its condition set, how it ran, then each headline number as ``key [unit]``."""
    keys, units = _keys(rows), _units(rows)
    header = list(rows[0].columns) if rows else ["set"]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["case", "condition", "criterion", "p", "q", *header, "ran", "converged", "status", "iterations",
                     "wall_time [s]", "start", "file", *(f"{k} [{units.get(k, '')}]" for k in keys)])
    for r in rows:
        writer.writerow([r.case, r.condition, r.criterion, "" if r.p is None else r.p, "" if r.q is None else r.q,
                         *r.cells, r.ran, int(r.converged), r.status, r.iterations, f"{r.wall_time:.3f}", r.start,
                         Path(r.file).name if r.file else "", *(f"{r.values[k]:.6g}" if k in r.values else ""
                                                                 for k in keys)])
    return buf.getvalue()


def _cell(row: Row, key: str) -> str:
    value = row.values.get(key)
    if value is None or not math.isfinite(value):
        return ""
    return f"{value:.4g}" if key == "criterion" else f"{value:.1f}" if abs(value) >= 10 else f"{value:.3f}"


def findings(rows: list) -> list:
    """The condition kind's findings (pedaling: per condition the criteria with the largest and the smallest
    peak crank moment); then the cases that did not converge or were not run."""
    kind = _kind(rows)
    notes = list(kind.findings(rows)) if kind is not None and kind.findings is not None else []
    failed = [f"{r.case} ({r.status})" for r in rows if not r.converged and r.ran != "not run"]
    if failed:
        notes.append(f"not converged: {', '.join(failed)}")
    waiting = [r.case for r in rows if r.ran == "not run"]
    if waiting:
        notes.append(f"not run: {len(waiting)} case(s), {', '.join(waiting[:4])}{', ...' if len(waiting) > 4 else ''} "
                     "(the sweep stopped; the same command resumes it)")
    return notes


def markdown_columns(rows: list) -> list:
    """(summary key, header) of the Markdown table: the condition kind's main columns, else every headline
    number."""
    kind = _kind(rows)
    if kind is not None and kind.markdown_columns:
        return list(kind.markdown_columns)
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
