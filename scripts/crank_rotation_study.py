#!/usr/bin/env python
"""The crank-rotation study (the seed's Example III): solve one problem file from each start point A-D, write one
HDF5 result per start point, a summary table, the figures and (with measured curves) the seed's validation table.

    python scripts/crank_rotation_study.py                                   # problems/crank_rotation.toml, A-D
    python scripts/crank_rotation_study.py -o results/crank_bhargava --set 'objective.0={term="bhargava_energy"}'
    python scripts/crank_rotation_study.py --reference-dir measured/       # measured/A.csv ... D.csv

A simple loop in this process; ``iid-pin sweep problems/crank_rotation_study.toml`` runs A-D too (Dask, resumable,
the same solutions, as ``<start>_base.h5``) but has no validation table. The start points are the problem's crank_rotation goal's
``start_points`` (or ``--starts``); ``--set`` overrides apply to every start point, then the start point is set.
Writes ``crank_<start>.h5``, ``summary.csv``, ``summary.md``, ``crank.png`` (crank angle and hand forces of every
start point), ``activity.png`` (muscle f/N) and, with ``--reference-dir`` (files ``<start>.csv|.txt|.mot|.sto``
with columns ``time``, ``crank_angle`` and/or ``hand_force_normal``, as ``iid-pin validate`` reads them),
``validation.csv`` and ``validation.md``: NRMSE, r², M, P, C of each quantity per start point, aligned on the
movement start. Exit code 0 when every start point converged, 1 when one did not, 2 on bad input.
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUMMARY = (("start_angle", "start angle (deg)", ".1f"), ("crank_angle_travelled", "travelled (deg)", ".2f"),
           ("duration", "duration (s)", ".3f"), ("peak_crank_velocity", "peak crank velocity (deg/s)", ".1f"),
           ("peak_hand_force_normal", "peak normal force (N)", ".1f"),
           ("peak_hand_force_tangential", "peak tangential force (N)", ".1f"),
           ("metabolic_energy", "metabolic energy (J)", ".3f"), ("bhargava_energy", "Bhargava energy (J)", ".3f"))
QUANTITIES = ("crank_angle", "hand_force_normal")
REFERENCE_SUFFIXES = (".csv", ".txt", ".mot", ".sto")


def _rotation_goal(spec):
    goals = [g for g in spec.goals if g.term == "crank_rotation"]
    if len(goals) != 1:
        from iid_pin.base.errors import UserError

        raise UserError(f"the study needs exactly one crank_rotation goal, found {len(goals)}", file=spec.path,
                        key="constraint")
    return goals[0]


def summary_rows(results: dict) -> list[list[str]]:
    """One row per start point: the report's headline numbers, iterations, wall time, status."""
    rows = []
    for start, r in results.items():
        s = r.summary
        rows.append([start] + [format(round(s.get(key, float("nan")), 6) + 0.0, fmt) for key, _, fmt in SUMMARY]
                    + [str(r.iterations), f"{r.wall_time:.2f}", r.status])
    return rows


def summary_header() -> list[str]:
    return ["start"] + [label for _, label, _ in SUMMARY] + ["iterations", "wall time (s)", "status"]


def markdown(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows]) + "\n"


def csv_text(header: list[str], rows: list[list[str]]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return buf.getvalue()


def find_reference(directory: Path, start: str) -> Path | None:
    for suffix in REFERENCE_SUFFIXES:
        path = directory / f"{start}{suffix}"
        if path.is_file():
            return path
    return None


def validation_rows(results: dict, paths: dict, predicted_paths: dict) -> tuple[list[list[str]], dict]:
    """The seed's table: per start point and quantity, NRMSE, r², M, P, C (movement start aligned); and the
    measured curves for the figure."""
    from iid_pin.validation.align import Alignment
    from iid_pin.validation.quantities import result_trial
    from iid_pin.validation.references import load_reference
    from iid_pin.validation.report import METRIC_COLUMNS, build_report

    rows, curves = [], {}
    for start, path in paths.items():
        reference = load_reference(str(path))
        names = [q for q in QUANTITIES if reference.has(q)]
        if not names:
            from iid_pin.base.errors import UserError

            raise UserError(f"has none of the columns {', '.join(QUANTITIES)}", file=str(path), key="header")
        predicted = result_trial(results[start], str(predicted_paths[start]))
        for c in build_report(predicted, [reference], Alignment("start"), names):
            rows.append([start, c.label, c.unit] + [f"{c.metrics[m]:.3f}" for m in METRIC_COLUMNS])
        curves[start] = {q: (reference.get(q)[0] - reference.events["start"], reference.get(q)[1]) for q in names}
    return rows, curves


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("problem", nargs="?", default=str(ROOT / "problems" / "crank_rotation.toml"))
    ap.add_argument("-o", "--out-dir", default="results/crank_study", help="folder of the results and the tables")
    ap.add_argument("--starts", nargs="+", metavar="NAME", help="start points (default: every one of start_points)")
    ap.add_argument("--set", action="append", default=[], dest="overrides", metavar="KEY=VALUE",
                    help="override a problem-file key for every start point (repeatable)")
    ap.add_argument("--intervals", type=int, help="mesh intervals (overrides the file)")
    ap.add_argument("--reference-dir", type=Path, help="measured curves, one file per start point: <start>.csv ...")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    args = ap.parse_args(argv)

    from iid_pin.base.errors import UserError
    from iid_pin.io.hdf5 import write_result
    from iid_pin.solve.driver import solve_problem
    from iid_pin.problem.spec import load_problem
    from iid_pin.validation.report import METRIC_COLUMNS, write_text_atomic

    try:
        base = load_problem(args.problem, intervals=args.intervals, overrides=args.overrides)
        goal = _rotation_goal(base)
        starts = args.starts or list(goal.params["start_points"])
        for start in starts:
            if start not in goal.params["start_points"]:
                raise UserError(f"unknown start point {start!r}; known: {', '.join(goal.params['start_points'])}",
                                file=base.path, key=f"{goal.key}.start_points")
        references = {}
        if args.reference_dir is not None:
            if not args.reference_dir.is_dir():
                raise UserError("no such folder", file=str(args.reference_dir), key="--reference-dir")
            references = {s: p for s in starts if (p := find_reference(args.reference_dir, s)) is not None}
            if not references:
                raise UserError(f"no reference file for any start point ({', '.join(starts)}; "
                                f"{'|'.join(REFERENCE_SUFFIXES)})", file=str(args.reference_dir), key="--reference-dir")
        out = Path(args.out_dir)
        out.mkdir(parents=True, exist_ok=True)
        results, paths = {}, {}
        for start in starts:
            spec = load_problem(args.problem, intervals=args.intervals,
                                overrides=[*args.overrides, f'constraint.{goal.name}.start="{start}"'])
            if not args.quiet:
                print(f"--- start point {start} ({goal.params['start_points'][start]:g} deg)", flush=True)
            result, _ = solve_problem(spec, out=None if args.quiet else sys.stdout)
            paths[start] = write_result(out / f"crank_{start}.h5", result)
            results[start] = result
        header, rows = summary_header(), summary_rows(results)
        write_text_atomic(out / "summary.csv", csv_text(header, rows))
        write_text_atomic(out / "summary.md", markdown(header, rows))
        print(markdown(header, rows))
        curves = {}
        if references:
            vrows, curves = validation_rows(results, references, paths)
            vheader = ["start", "quantity", "unit", *METRIC_COLUMNS]
            write_text_atomic(out / "validation.csv", csv_text(vheader, vrows))
            write_text_atomic(out / "validation.md", markdown(vheader, vrows))
            print(markdown(vheader, vrows))
        if not args.no_figures:
            from iid_pin.viz.crank_plots import plot_activity, plot_crank
            from iid_pin.viz.style import save_png

            save_png(plot_crank(results, curves), out / "crank.png")
            save_png(plot_activity(results), out / "activity.png")
        print(f"wrote {len(results)} results and the tables to {out}/")
    except UserError as exc:
        print(f"crank_rotation_study: error: {exc}", file=sys.stderr)
        return 2
    return 0 if all(r.converged for r in results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
