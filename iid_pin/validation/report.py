"""The seed-style validation table: one row per quantity, columns NRMSE, r2, M, P, C.

With several reference trials the measured curve is their mean on the common grid (the seed's
"experimental mean"), the band is their min..max ("range of experimental variation", ROEV), and the metrics
compare the prediction with the mean.  Writers are atomic (temp file in the same folder + os.replace).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.base.atomic import atomic_path, write_text_atomic
from iid_pin.validation.align import Alignment, aligned_time, common_grid, common_window, resample, trial_span
from iid_pin.validation.metrics import MetricError, compare
from iid_pin.validation.quantities import JUMP_QUANTITIES, Trial, quantity_label

METRIC_COLUMNS = ("NRMSE", "r2", "M", "P", "C")


@dataclass
class Comparison:
    """One quantity: the aligned grid, the predicted curve, the measured trials/mean/range, the metrics."""

    quantity: str
    label: str
    unit: str
    grid: np.ndarray
    predicted: np.ndarray
    trials: np.ndarray            # (n_trials, n_grid)
    metrics: dict[str, float]
    window: tuple[float, float]
    axis_unit: str = "s"
    axis_label: str = "time (s)"
    sources: list[str] = field(default_factory=list)

    @property
    def mean(self) -> np.ndarray:
        """Measured mean over trials."""
        return self.trials.mean(axis=0)

    @property
    def lo(self) -> np.ndarray:
        """Lower edge of the measured range."""
        return self.trials.min(axis=0)

    @property
    def hi(self) -> np.ndarray:
        """Upper edge of the measured range."""
        return self.trials.max(axis=0)

    @property
    def row_label(self) -> str:
        """Row label with unit, as in the seed's table."""
        return f"{self.label} ({self.unit})"


def available_quantities(predicted: Trial, references: list[Trial]) -> list[str]:
    """Quantities every trial can give: the jump rows first, then the predicted joint angles in model order."""
    names = [q for q in JUMP_QUANTITIES if predicted.has(q) and all(r.has(q) for r in references)]
    joints = [q for q in predicted.series if q not in JUMP_QUANTITIES]
    names += [q for q in joints if all(r.has(q) for r in references)]
    return names


def check_quantities(requested: list[str], predicted: Trial, references: list[Trial]) -> list[str]:
    """Validate --quantity names: unknown names and names a reference lacks give a UserError."""
    known = list(JUMP_QUANTITIES) + [q for q in predicted.series if q not in JUMP_QUANTITIES]
    for name in requested:
        if name not in known:
            raise UserError(f"unknown quantity '{name}'; known: {', '.join(known)}", key="--quantity")
        if not predicted.has(name):
            hint = ""
            if name in ("grf", "grf_impulse"):
                hint = " (no contact forces)" if predicted.mass else " (the body mass is unknown: pass --mass KG)"
            raise UserError(f"the result has no '{name}'{hint}", file=predicted.source, key=name)
        for ref in references:
            ref.get(name)  # raises naming the reference file and the quantity
    return list(requested)


def compare_quantity(name: str, predicted: Trial, references: list[Trial], alignment: Alignment,
                     window: tuple[float, float] | None = None, points: int = 501) -> Comparison:
    """Align, resample and compare one quantity of the prediction against the reference trials."""
    tp, vp = predicted.get(name)
    sp = aligned_time(tp, predicted.events, alignment, is_reference=False, source=predicted.source)
    aligned = []
    for ref in references:
        tr, vr = ref.get(name)
        aligned.append((aligned_time(tr, ref.events, alignment, is_reference=True, source=ref.source), vr, ref))
    spans = [trial_span(sp)] + [trial_span(s) for s, _, _ in aligned]
    try:
        lo, hi = common_window(spans, window, alignment.unit)
    except UserError as exc:
        files = ", ".join([predicted.source] + [r.source for r in references])
        raise UserError(exc.detail, file=files, key=name) from None
    grid = common_grid(lo, hi, points)
    pred = resample(sp, vp, grid, source=predicted.source, name=name)
    trials = np.array([resample(s, v, grid, source=ref.source, name=name) for s, v, ref in aligned])
    label, unit = quantity_label(name)
    try:
        metrics = compare(trials.mean(axis=0), pred, grid)
    except MetricError as exc:
        files = ", ".join(r.source for r in references)
        raise UserError(f"{label}: {exc.detail} over the window [{lo:g}, {hi:g}] {alignment.unit}",
                        file=files, key=name) from None
    return Comparison(name, label, unit, grid, pred, trials, metrics, (lo, hi), alignment.unit,
                      alignment.label, [r.source for r in references])


def build_report(predicted: Trial, references: list[Trial], alignment: Alignment,
                 quantities: list[str] | None = None, window: tuple[float, float] | None = None,
                 points: int = 501) -> list[Comparison]:
    """Comparisons for the requested quantities (default: all that every trial has)."""
    if not references:
        raise UserError("no reference given", key="--reference")
    names = check_quantities(quantities, predicted, references) if quantities else \
        available_quantities(predicted, references)
    if not names:
        joints = [q for q in predicted.series if q not in JUMP_QUANTITIES]
        have = "; ".join(f"{r.source}: {', '.join(sorted(r.series)) or '(nothing)'}" for r in references)
        raise UserError("no quantity in common between the result and the reference(s): a reference needs a "
                        "vertical force column (Fz, vGRF, *ground_force_vy, FP1..; or --force-column), "
                        f"columns named like the result's outputs or joints ({', '.join(joints)}, joints "
                        f"optionally _r/_l); found {have}", file=", ".join(r.source for r in references),
                        key="header")
    return [compare_quantity(n, predicted, references, alignment, window, points) for n in names]


def _fmt(x: float) -> str:
    """Three decimals, without a '-0.000'."""
    text = f"{x:.3f}"
    return "0.000" if text == "-0.000" else text


def format_table(rows: list[Comparison]) -> str:
    """Plain-text table for the terminal, in the seed's layout."""
    width = max([len(r.row_label) for r in rows] + [8])
    lines = [f"{'':<{width}}  " + "  ".join(f"{c:>7}" for c in METRIC_COLUMNS)]
    for r in rows:
        lines.append(f"{r.row_label:<{width}}  " + "  ".join(f"{_fmt(r.metrics[c]):>7}" for c in METRIC_COLUMNS))
    return "\n".join(lines)


def table_csv(rows: list[Comparison]) -> str:
    """CSV text of the table (one row per quantity)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["quantity", "label", "unit", *METRIC_COLUMNS, "n_trials", "window_start", "window_end",
                     "window_unit"])
    for r in rows:
        writer.writerow([r.quantity, r.label, r.unit, *(f"{r.metrics[c]:.6g}" for c in METRIC_COLUMNS),
                         r.trials.shape[0], f"{r.window[0]:.6g}", f"{r.window[1]:.6g}", r.axis_unit])
    return buf.getvalue()


def curves_csv(rows: list[Comparison]) -> str:
    """Long-format CSV of the compared curves: quantity, s, predicted, measured mean, min, max."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["quantity", "s", "predicted", "measured_mean", "measured_min", "measured_max"])
    for r in rows:
        for k in range(r.grid.size):
            writer.writerow([r.quantity, f"{r.grid[k]:.6g}", f"{r.predicted[k]:.6g}", f"{r.mean[k]:.6g}",
                             f"{r.lo[k]:.6g}", f"{r.hi[k]:.6g}"])
    return buf.getvalue()


def table_markdown(rows: list[Comparison], meta: dict[str, str] | None = None,
                   notes: list[str] | None = None) -> str:
    """Markdown report: what was compared (meta), the table, and notes (e.g. measured headline numbers)."""
    out = ["# Validation", ""]
    for key, value in (meta or {}).items():
        out.append(f"- {key}: {value}")
    if meta:
        out.append("")
    out.append("| quantity | " + " | ".join(METRIC_COLUMNS) + " |")
    out.append("|---|" + "---:|" * len(METRIC_COLUMNS))
    for r in rows:
        out.append(f"| {r.row_label} | " + " | ".join(_fmt(r.metrics[c]) for c in METRIC_COLUMNS) + " |")
    if notes:
        out += [""] + [f"- {n}" for n in notes]
    out.append("")
    out.append("NRMSE: RMS(predicted - measured) / range(measured); r2: squared Pearson correlation; "
               "M, P, C: Geers (1984) magnitude, phase and combined errors (0 for identical curves).")
    return "\n".join(out) + "\n"


def write_csv(rows: list[Comparison], path) -> Path:
    """The table as CSV (atomic)."""
    return write_text_atomic(path, table_csv(rows))


def write_markdown(rows: list[Comparison], path, meta=None, notes=None) -> Path:
    """The table as Markdown (atomic)."""
    return write_text_atomic(path, table_markdown(rows, meta, notes))


def write_curves(rows: list[Comparison], path) -> Path:
    """The compared curves as long-format CSV (atomic)."""
    return write_text_atomic(path, curves_csv(rows))
