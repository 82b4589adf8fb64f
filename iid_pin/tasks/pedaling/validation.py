"""Pedaling against measured curves indexed by crank angle over one revolution, averaged over conditions, in
the seed's table (NRMSE, r², M, P, C per criterion).

A reference is a CSV/text table with a crank-angle column in degrees (``crank_angle`` or ``crank_angle_deg``;
0 = the right crank arm up; any start and direction of listing, wrapped onto one revolution) and any of the
columns of ``QUANTITIES``: the right pedal's angle and forces, and the crank moment of both pedals (what the
seed's law prescribes). The predictions are the ``pedaling`` outputs of result files (a sweep's folder: one per
case, named by its ``/case`` condition and criterion). Both are interpolated periodically onto a 1° grid; the
metrics (``metrics.compare``, time means over the grid) are computed per condition and averaged."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.validation.metrics import MetricError, compare
from iid_pin.measured.readers import read_text_table
from iid_pin.base.atomic import write_text_atomic
from iid_pin.validation.report import METRIC_COLUMNS

QUANTITIES = {"pedal_angle": ("Pedal angle", "deg"), "crank_moment": ("Crank moment", "N m"),
              "pedal_force_normal": ("Pedal force normal to the crank", "N"),
              "pedal_force_tangential": ("Pedal force tangential to the crank", "N")}
ANGLE_COLUMNS = ("crank_angle", "crank_angle_deg")
GRID = np.linspace(0.0, 360.0, 361)
MAX_GAP = 30.0          # deg: a reference must cover the revolution at least this densely


@dataclass
class CrankCurves:
    """Curves of one trial or result on its own crank angles (deg, sorted, within [0, 360))."""

    source: str
    angle: np.ndarray
    curves: dict

    def on_grid(self, name: str) -> np.ndarray:
        return np.interp(GRID, self.angle, self.curves[name], period=360.0)


@dataclass
class Prediction:
    """One result: its criterion and condition (from ``/case``, else the file name and "")."""

    criterion: str
    condition: str
    curves: CrankCurves


@dataclass
class CrankRow:
    """One criterion and quantity: the metrics averaged over the conditions, and per condition."""

    criterion: str
    quantity: str
    metrics: dict
    per_condition: dict = field(default_factory=dict)

    @property
    def conditions(self) -> list:
        return list(self.per_condition)


def _revolution(source: str, angle: np.ndarray, columns: dict, key: str) -> CrankCurves:
    """Angles wrapped to [0, 360) and sorted, values at a repeated angle (0 and 360) averaged."""
    wrapped = np.mod(np.asarray(angle, float), 360.0)
    wrapped[np.isclose(wrapped, 360.0)] = 0.0
    unique, inverse = np.unique(np.round(wrapped, 9), return_inverse=True)
    if unique.size < 3:
        raise UserError(f"needs at least 3 distinct crank angles, got {unique.size}", file=source, key=key)
    gaps = np.diff(np.concatenate([unique, [unique[0] + 360.0]]))
    if gaps.max() > MAX_GAP:
        i = int(np.argmax(gaps))
        raise UserError(f"does not cover one revolution: no sample between {unique[i]:g} and "
                        f"{(unique[i] + gaps[i]) % 360:g} deg (gaps up to {MAX_GAP:g} deg are bridged)",
                        file=source, key=key)
    counts = np.bincount(inverse)
    curves = {name: np.bincount(inverse, weights=np.asarray(v, float)) / counts for name, v in columns.items()}
    return CrankCurves(source, unique, curves)


def read_crank_reference(path) -> CrankCurves:
    """A measured revolution: the crank-angle column and the known quantity columns (others are ignored)."""
    table = read_text_table(path, rate=1.0)          # a time column, if any, is not needed
    by_lower = {k.lower(): k for k in table.columns}
    angle_key = next((by_lower[a] for a in ANGLE_COLUMNS if a in by_lower), None)
    if angle_key is None:
        raise UserError(f"has no crank-angle column ({' or '.join(ANGLE_COLUMNS)}, degrees); its columns: "
                        f"{', '.join(table.columns)}", file=str(path), key="header")
    found = {q: table.columns[by_lower[q]] for q in QUANTITIES if q in by_lower}
    if not found:
        raise UserError(f"has none of the pedaling columns {', '.join(QUANTITIES)}; its columns: "
                        f"{', '.join(table.columns)}", file=str(path), key="header")
    return _revolution(str(path), table.columns[angle_key], found, angle_key)


def result_prediction(result, source: str) -> Prediction:
    """The pedaling outputs of a result as crank-angle curves (right side of two-sided outputs)."""
    out = result.outputs.values
    if "crank_angle" not in out:
        raise UserError("is not a pedaling result (no crank_angle output: its problem needs "
                        '[study] reports = ["pedaling"])', file=source, key="outputs")
    curves = {q: (out[q][:, 0] if out[q].ndim == 2 else out[q]) for q in QUANTITIES if q in out}
    case = result.provenance.case
    return Prediction(case.get("criterion") or Path(source).stem, case.get("condition", ""),
                      _revolution(source, out["crank_angle"], curves, "crank_angle"))


def parse_references(specs: list) -> dict:
    """``COND=FILE`` (that condition's measurements) or ``FILE`` (every condition's) -> {condition or None: path}."""
    refs = {}
    for spec in specs:
        name, sep, path = spec.partition("=")
        if not sep or Path(spec).is_file():
            name, path = None, spec
        if name in refs:
            raise UserError(f"two references for {'every condition' if name is None else 'condition ' + name}",
                            key="--reference")
        refs[name] = path
    return refs


def _quantities(requested, predictions: list, references: list) -> list:
    common = [q for q in QUANTITIES if all(q in p.curves.curves for p in predictions)
              and all(q in r.curves for r in references)]
    if not requested:
        if not common:
            raise UserError(f"no quantity in common between the results and the references (known: "
                            f"{', '.join(QUANTITIES)})", file=", ".join(r.source for r in references), key="header")
        return common
    for name in requested:
        if name not in QUANTITIES:
            raise UserError(f"unknown quantity {name!r}; the pedaling quantities: {', '.join(QUANTITIES)}",
                            key="--quantity")
        for r in references:
            if name not in r.curves:
                raise UserError(f"has no column {name!r}", file=r.source, key=name)
    return list(requested)


def crank_report(predictions: list, references: dict, quantities=None) -> tuple[list, list]:
    """(rows, notes): per criterion (in the order first seen) and quantity the metrics of each condition that
    has a reference, and their mean over those conditions."""
    matched = [(p, references.get(p.condition, references.get(None))) for p in predictions]
    notes = [f"no reference for condition {p.condition or '(none)'}: {p.curves.source} left out"
             for p, r in matched if r is None]
    matched = [(p, r) for p, r in matched if r is not None]
    if not matched:
        raise UserError(f"no result has a reference: the results' conditions are "
                        f"{', '.join(sorted({p.condition or '(none)' for p in predictions}))}, the references' "
                        f"{', '.join(sorted(k or '(every)' for k in references))}", key="--reference")
    names = _quantities(quantities, [p for p, _ in matched], list({id(r): r for _, r in matched}.values()))
    rows = []
    for criterion in dict.fromkeys(p.criterion for p, _ in matched):
        for name in names:
            per = {}
            for p, ref in matched:
                if p.criterion != criterion:
                    continue
                if p.condition in per:
                    raise UserError(f"two results of criterion {criterion} for condition {p.condition or '(none)'}",
                                    file=p.curves.source, key="case")
                try:
                    per[p.condition] = compare(ref.on_grid(name), p.curves.on_grid(name), GRID)
                except MetricError as exc:
                    raise UserError(f"{QUANTITIES[name][0]}: {exc.detail}", file=f"{p.curves.source}, {ref.source}",
                                    key=name) from None
            mean = {m: float(np.mean([v[m] for v in per.values()])) for m in METRIC_COLUMNS}
            rows.append(CrankRow(criterion, name, mean, per))
    return rows, notes


def _fmt(x: float) -> str:
    text = f"{x:.3f}"
    return "0.000" if text == "-0.000" else text


def format_crank_table(rows: list) -> str:
    """For the terminal: a block per quantity, a row per criterion."""
    width = max([len(r.criterion) for r in rows] + [10])
    lines = []
    for name in dict.fromkeys(r.quantity for r in rows):
        label, unit = QUANTITIES[name]
        lines.append(f"{label} ({unit}), mean over conditions")
        lines.append(f"  {'criterion':<{width}}  " + "  ".join(f"{c:>7}" for c in METRIC_COLUMNS) + "  conditions")
        for r in (r for r in rows if r.quantity == name):
            lines.append(f"  {r.criterion:<{width}}  " + "  ".join(f"{_fmt(r.metrics[c]):>7}" for c in METRIC_COLUMNS)
                         + f"  {len(r.per_condition)}")
    return "\n".join(lines)


def crank_csv(rows: list, per_condition: bool = False) -> str:
    """Long CSV: a row per criterion and quantity (the means), or per criterion, quantity and condition."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["criterion", "quantity", "unit", *(["condition"] if per_condition else []), *METRIC_COLUMNS,
                     *([] if per_condition else ["n_conditions", "conditions"])])
    for r in rows:
        unit = QUANTITIES[r.quantity][1]
        if per_condition:
            for condition, metrics in r.per_condition.items():
                writer.writerow([r.criterion, r.quantity, unit, condition,
                                 *(f"{metrics[c]:.6g}" for c in METRIC_COLUMNS)])
        else:
            writer.writerow([r.criterion, r.quantity, unit, *(f"{r.metrics[c]:.6g}" for c in METRIC_COLUMNS),
                             len(r.per_condition), " ".join(r.conditions)])
    return buf.getvalue()


def crank_markdown(rows: list, meta: dict, notes: list) -> str:
    """A table per quantity in the seed's layout (criteria down, NRMSE r² M P C across), means over conditions."""
    out = ["# Pedaling validation", ""] + [f"- {k}: {v}" for k, v in meta.items()] + [""]
    for name in dict.fromkeys(r.quantity for r in rows):
        label, unit = QUANTITIES[name]
        out += [f"## {label} ({unit})", "", "| criterion | " + " | ".join(METRIC_COLUMNS) + " | conditions |",
                "|---|" + "---:|" * len(METRIC_COLUMNS) + "---|"]
        out += [f"| {r.criterion} | " + " | ".join(_fmt(r.metrics[c]) for c in METRIC_COLUMNS)
                + f" | {', '.join(c or '-' for c in r.conditions)} |" for r in rows if r.quantity == name]
        out.append("")
    out += [f"- {n}" for n in notes] + ([""] if notes else [])
    out.append("Curves by crank angle on a 1 deg grid over one revolution (periodic interpolation); metrics per "
               "condition, then their mean. NRMSE: RMS(predicted - measured) / range(measured); r2: squared Pearson "
               "correlation; M, P, C: Geers (1984).")
    return "\n".join(out) + "\n"


def write_crank_report(rows: list, out_dir: Path, meta: dict, notes: list) -> list:
    """validation.csv (means), validation_conditions.csv (per condition), validation.md; atomic."""
    out_dir = Path(out_dir)
    return [write_text_atomic(out_dir / "validation.csv", crank_csv(rows)),
            write_text_atomic(out_dir / "validation_conditions.csv", crank_csv(rows, per_condition=True)),
            write_text_atomic(out_dir / "validation.md", crank_markdown(rows, meta, notes))]


def validate_results(args, results: list, quantities) -> int:
    """``iid-pin validate`` of pedaling results (``results``: [(source, Result)]) against curves by crank angle,
    averaged over conditions: prints the table, writes the report; the exit code."""
    notes = [f"{source}: NOT converged ({r.status}), left out" for source, r in results if not r.converged]
    predictions = [result_prediction(r, source) for source, r in results if r.converged]
    if not predictions:
        raise UserError("no converged pedaling result to validate", file=str(args.result))
    references = {k: read_crank_reference(v) for k, v in parse_references(args.reference).items()}
    rows, more = crank_report(predictions, references, quantities)
    notes += more
    print(f"validation of {args.result} ({len(predictions)} result(s)) against {', '.join(args.reference)}, "
          "by crank angle")
    print(format_crank_table(rows))
    for n in notes:
        print(f"  {n}")
    res = Path(args.result)
    out = Path(args.output) if args.output else res.with_name(res.stem + "_validation")
    meta = {"results": str(args.result), "references": ", ".join(args.reference),
            "command": "iid-pin validate " + " ".join([str(args.result), "--reference", *args.reference])}
    written = write_crank_report(rows, out, meta, notes)
    print(f"wrote {len(written)} files to {out}/")
    return 0
