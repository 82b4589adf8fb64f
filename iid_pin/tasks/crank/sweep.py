"""The crank-rotation study's part of a sweep (problems/crank_rotation_study.toml: one ``set`` condition per
start point): the seed's validation table per condition against measured curves over time, and those curves
for the figures. A measured file has columns ``time``, ``crank_angle`` and/or ``hand_force_normal`` (as
``iid-pin validate`` reads them); it is aligned with the prediction on the movement start."""

import csv
import io
from pathlib import Path

from iid_pin.base.atomic import write_text_atomic
from iid_pin.base.errors import UserError
from iid_pin.validation.align import Alignment
from iid_pin.validation.quantities import result_trial
from iid_pin.validation.references import load_reference
from iid_pin.validation.report import METRIC_COLUMNS, build_report

QUANTITIES = ("crank_angle", "hand_force_normal")


def _measured(path: Path):
    """(trial, the QUANTITIES it has); a file with none of them is an error naming it."""
    reference = load_reference(str(path))
    names = [q for q in QUANTITIES if reference.has(q)]
    if not names:
        raise UserError(f"has none of the columns {', '.join(QUANTITIES)}", file=str(path), key="header")
    return reference, names


def measured_curves(references: dict) -> dict:
    """condition -> {quantity: (time from the movement start, values)} of each measured file."""
    curves = {}
    for condition, path in references.items():
        reference, names = _measured(path)
        curves[condition] = {q: (reference.get(q)[0] - reference.events["start"], reference.get(q)[1]) for q in names}
    return curves


def validation_rows(cases: list, results: dict, references: dict) -> list:
    """The seed's table: per case with a measured file for its condition and per quantity, NRMSE, r², M, P, C
    (movement start aligned). ``results``: case name -> Result."""
    rows = []
    for case in cases:
        if case.name not in results or case.condition.name not in references:
            continue
        reference, names = _measured(references[case.condition.name])
        predicted = result_trial(results[case.name], case.name)
        for c in build_report(predicted, [reference], Alignment("start"), names):
            rows.append([case.condition.name, case.criterion.name, c.label, c.unit]
                        + [f"{c.metrics[m]:.3f}" for m in METRIC_COLUMNS])
    return rows


def validate(cases: list, results: dict, references: dict, out_dir: Path) -> tuple[list, str]:
    """``validation.csv`` and ``validation.md`` in ``out_dir`` (atomic); (written paths, the Markdown table)."""
    header = ["condition", "criterion", "quantity", "unit", *METRIC_COLUMNS]
    rows = validation_rows(cases, results, references)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows([header, *rows])
    table = "\n".join(["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
                      + ["| " + " | ".join(row) + " |" for row in rows]) + "\n"
    return [write_text_atomic(Path(out_dir) / "validation.csv", buf.getvalue()),
            write_text_atomic(Path(out_dir) / "validation.md", table)], table
