"""`iid-pin validate RESULT.h5 --reference FILE [FILE...]`: the seed-style validation table, CSV/Markdown, PNGs.
A result whose task registers its own comparison (``registry().validators``, by report name), or a sweep's
folder of such results, is compared that task's way instead: a pedaling one by crank angle,
`iid-pin validate results/pedaling_study --reference [COND=]FILE ...` (iid_pin/tasks/pedaling/validation.py).

Wire into the CLI with ``add_arguments(subparser)`` and ``run(args) -> exit code`` (0 ok, 2 bad input).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from iid_pin.base.errors import UserError
from iid_pin.registry import registry
from iid_pin.validation.align import ALIGN_CHOICES, parse_alignment, parse_window
from iid_pin.validation.quantities import result_trial
from iid_pin.measured.readers import load_result, named_references
from iid_pin.validation.references import ReferenceOptions, load_reference
from iid_pin.validation.report import build_report, format_table, write_csv, write_curves, write_markdown


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the validate options to a (sub)parser."""
    parser.add_argument("result", help="predicted result (HDF5 written by iid-pin solve), or a sweep's folder of "
                                       "pedaling results")
    parser.add_argument("--reference", "-r", nargs="+", required=True, metavar="FILE",
                        help="measured trial(s): .txt/.csv columns, OpenSim .mot/.sto, .c3d, an iid_pin .h5, "
                             f"or a bundled name ({', '.join(named_references())}); several = mean and range. "
                             "Pedaling: CSV by crank angle (deg), COND=FILE per condition or FILE for all")
    parser.add_argument("--quantity", "-q", nargs="+", metavar="NAME",
                        help="rows to compare: com_displacement com_velocity grf grf_impulse, crank_angle "
                             "crank_rotation hand_force_normal hand_force_tangential, and joint names (e.g. "
                             "knee_angle); comma lists allowed; default: all in common")
    parser.add_argument("--align", default="takeoff", metavar="|".join(ALIGN_CHOICES),
                        help="event to align on (default takeoff); time:<s> puts reference time s at result t=0; "
                             "normalized = 0-100%% of the movement")
    parser.add_argument("--window", metavar="S1:S2",
                        help="comparison window in aligned time (s, or %% when normalized); "
                             "write --window=-0.3:0 when S1 is negative")
    parser.add_argument("--rate", type=float, metavar="HZ",
                        help="sampling rate of reference files without a time column")
    parser.add_argument("--jump", choices=("sj", "cmj"), help="jump type of force-plate references (default sj)")
    parser.add_argument("--threshold", type=float, default=20.0, metavar="N",
                        help="force threshold for take-off/landing detection (default 20 N)")
    parser.add_argument("--force-column", action="append", default=[], metavar="NAME",
                        help="vertical force column(s) of the references (summed); default: detected")
    parser.add_argument("--displacement-origin", choices=("start", "standing"), default="start",
                        help="COM displacement from the movement start (default) or from quiet standing "
                             "(the result's standing_com_height; the force plate's quiet standing)")
    parser.add_argument("--mass", type=float, metavar="KG",
                        help="body mass of the prediction (default: from the result)")
    parser.add_argument("--points", type=int, default=501, help="points of the common grid (default 501)")
    parser.add_argument("-o", "--output", metavar="DIR", help="report folder (default: <result>_validation/)")
    parser.add_argument("--no-figures", action="store_true", help="do not write PNG figures")
    return parser


def _quantities(values):
    if not values:
        return None
    out = []
    for v in values:
        out += [s.strip() for s in v.split(",") if s.strip()]
    return out


def _trial_notes(trials) -> list[str]:
    notes = []
    for t in trials:
        i = t.info
        if "body_weight" in i:
            notes.append(f"{t.source}: body weight {i['body_weight']:.1f} N ({i['mass']:.2f} kg), push-off "
                         f"{i['pushoff_time']:.3f} s, flight {i['flight_time']:.3f} s, take-off velocity "
                         f"{i['takeoff_velocity']:.3f} m/s, jump height {i['jump_height_velocity']:.3f} m "
                         f"(take-off velocity) / {i['jump_height_flight']:.3f} m (flight time)")
    return notes


def run(args: argparse.Namespace) -> int:
    """Run the validation; print the table; write the report. Returns the exit code."""
    try:
        return _run(args)
    except UserError as exc:
        print(f"iid-pin validate: error: {exc}", file=sys.stderr)
        return 2


def _run(args) -> int:
    alignment = parse_alignment(args.align)
    window = parse_window(args.window)
    if args.mass is not None and not args.mass > 0:
        raise UserError(f"must be a positive mass in kg, got {args.mass}", key="--mass")
    if args.rate is not None and not args.rate > 0:
        raise UserError(f"must be a positive rate in Hz, got {args.rate}", key="--rate")
    if Path(args.result).is_dir():
        results = _folder_results(Path(args.result))
        return _task_validator(results, str(args.result))(args, results, _quantities(args.quantity))
    result = load_result(args.result)
    own = [report for report in result.provenance.reports if report in registry().validators]
    if own:                 # e.g. pedaling, by crank angle; a crank-rotation result is compared over time
        return registry().validators[own[0]](args, [(str(args.result), result)], _quantities(args.quantity))
    predicted = result_trial(result, str(args.result), mass=args.mass, displacement_origin=args.displacement_origin)
    options = ReferenceOptions(args.rate, args.jump, args.threshold, tuple(args.force_column),
                               args.displacement_origin)
    references = [load_reference(spec, options) for spec in args.reference]
    rows = build_report(predicted, references, alignment, _quantities(args.quantity), window, args.points)

    notes = _trial_notes(references)
    if not result.converged:
        notes.insert(0, f"the result did NOT converge (status: {result.status})")
    pred = ", ".join(f"{k} {v:.4g}" for k, v in predicted.info.items())
    if pred:
        notes.insert(0, f"predicted: {pred}")
    print(f"validation of {args.result} against {', '.join(args.reference)} (align {args.align}, "
          f"{rows[0].trials.shape[0]} trial(s))")
    print(format_table(rows))
    for n in notes:
        print(f"  {n}")

    res = Path(args.result)
    out = Path(args.output) if args.output else res.with_name(res.stem + "_validation")
    meta = {
        "result": str(args.result),
        "references": ", ".join(args.reference),
        "alignment": args.align + ("" if window is None else f", window {args.window}"),
        "window": "; ".join(sorted({f"[{r.window[0]:.4g}, {r.window[1]:.4g}] {r.axis_unit}" for r in rows})),
        "command": "iid-pin validate " + " ".join(_argv(args)),
    }
    written = [write_csv(rows, out / "validation.csv"), write_markdown(rows, out / "validation.md", meta, notes),
               write_curves(rows, out / "curves.csv")]
    if not args.no_figures:
        from iid_pin.validation.figures import plot_comparison, plot_panel

        written.append(plot_panel(rows, out / "validation.png", title=f"{Path(args.result).name} vs "
                                  f"{', '.join(Path(r).name for r in args.reference)}"))
        written += [plot_comparison(r, out / f"{r.quantity}.png") for r in rows]
    print(f"wrote {len(written)} files to {out}/")
    return 0


def _task_validator(results: list, folder: str):
    """The validator of the task whose report the folder's results carry (one task per folder)."""
    validators = registry().validators
    owners = list(dict.fromkeys(report for _, r in results for report in r.provenance.reports if report in validators))
    if len(owners) != 1:
        found = ", ".join(owners) or "none"
        raise UserError(f"a folder of results is validated by its task (reports with their own comparison: "
                        f"{', '.join(validators) or 'none'}); its results have {found}: give one "
                        "result file instead", file=folder)
    return validators[owners[0]]


def _folder_results(folder: Path) -> list:
    """(source, Result) of every result file in a sweep's folder."""
    files = sorted(p for p in folder.glob("*.h5") if ".tmp-" not in p.name)
    if not files:
        raise UserError("has no result files (*.h5)", file=str(folder))
    return [(str(p), load_result(p)) for p in files]


def _argv(args) -> list[str]:
    parts = [str(args.result), "--reference", *args.reference, "--align", args.align]
    for flag, value in (("--window", args.window), ("--rate", args.rate), ("--jump", args.jump),
                        ("--mass", args.mass)):
        if value is not None:
            parts += [flag, str(value)]
    if args.quantity:
        parts += ["--quantity", *args.quantity]
    if args.displacement_origin != "start":
        parts += ["--displacement-origin", args.displacement_origin]
    if args.threshold != 20.0:
        parts += ["--threshold", str(args.threshold)]
    for col in args.force_column:
        parts += ["--force-column", col]
    return parts


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry point (python -m iid_pin.validation.command)."""
    parser = add_arguments(argparse.ArgumentParser(prog="iid-pin validate", description=__doc__.splitlines()[0]))
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
