"""The ``iid-pin`` command: solve, sweep, validate, play, plot, export, bench."""

import argparse
import datetime
import io
import os
import signal
import sys
import tempfile
import threading
import traceback
from pathlib import Path

from iid_pin.base.errors import UserError

#: exit codes of every subcommand (README): 0 done (converged), 1 failed (not converged, results still
#: written), 2 bad input, 3 internal error (one line, the traceback in a log file), 141 closed pipe (128 + SIGPIPE)
EXIT_OK, EXIT_FAILED, EXIT_USER, EXIT_INTERNAL, EXIT_PIPE = 0, 1, 2, 3, 141
DEBUG_ENV = "IID_PIN_DEBUG"        # set (not "" or "0"): an internal error prints its traceback
LOG_DIR_ENV = "IID_PIN_LOG_DIR"    # where internal-error logs go (default: the system's temp folder)


def _print_summary(result, out_path, out=None) -> None:
    out = out or sys.stdout
    s, u = result.summary.values, result.summary.units
    print(f"status                {result.status} ({'converged' if result.converged else 'NOT converged'})", file=out)
    print(f"objective             {result.solve.objective:+.6f}", file=out)
    from iid_pin.registry import registry

    for key, label in registry().labels:
        if key in s:
            print(f"{label:<22}{s[key]:.4f} {u.get(key, '')}", file=out)
    for name, value in result.solve.objective_terms.items():
        share = value / result.solve.objective * 100 if result.solve.objective else float("nan")
        print(f"  term {name:<24}{value:+.6f} ({share:.2f} % of objective)", file=out)
    if result.outer is not None:
        from iid_pin.solve.outer import print_outer

        print_outer(result, out)
    solve = result.solve
    scheme = f" ({solve.midpoint_acceleration} midpoint accelerations)" if solve.midpoint_acceleration else ""
    print(f"transcription         {solve.transcription}, {solve.n_intervals} intervals{scheme}", file=out)
    print(f"iterations            {result.solve.iterations}", file=out)
    print(f"wall time             {result.solve.wall_time:.2f} s", file=out)
    print(f"written               {out_path}", file=out)
    if not result.converged and result.solve.constraint_violations:
        print("worst violated constraints:", file=out)
        for label, value in result.solve.constraint_violations.items():
            print(f"  {label}: {value:.3e}", file=out)


def run_solve(args) -> int:
    """``iid-pin solve``: build and solve one problem file (through its outer loop if it has one), write its
    HDF5 result."""
    from dataclasses import replace

    from iid_pin.io.hdf5 import write_result
    from iid_pin.solve.driver import solve_problem
    from iid_pin.problem.spec import load_problem

    spec = load_problem(args.problem, intervals=args.intervals, method=args.transcription, overrides=args.overrides)
    if args.no_compile:
        spec = replace(spec, solver=replace(spec.solver, compile=False))
    out_path = Path(args.output) if args.output else Path("results") / f"{Path(args.problem).stem}.h5"
    if out_path.parent and not out_path.parent.exists():
        out_path.parent.mkdir(parents=True, exist_ok=True)
    stop = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda signum, frame: stop.set())   # Ctrl-C: stop, keep the iterate
    out = None if args.quiet else sys.stdout
    try:
        if spec.outer is not None:
            from iid_pin.solve.outer import solve_outer

            result = solve_outer(spec, out=out, stop=stop)
        else:
            result, _ = solve_problem(spec, out=out, stop=stop)
    finally:
        signal.signal(signal.SIGINT, previous)
    write_result(out_path, result)
    _print_summary(result, out_path)
    return EXIT_OK if result.converged else EXIT_FAILED


def run_bench(args) -> int:
    """``iid-pin bench``: time the bundled jump problems under every transcription."""
    from iid_pin.studies.bench import run_benchmark

    run_benchmark(args.problems, args.intervals, args.transcriptions, overrides=args.overrides)
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="iid-pin", description=__doc__.splitlines()[0] if __doc__ else "")
    parser.add_argument("--debug", action="store_true",
                        help=f"on an internal error print the Python traceback (also: {DEBUG_ENV}=1)")
    sub = parser.add_subparsers(dest="command", required=True)

    solve = sub.add_parser("solve", help="solve a problem file and write an HDF5 result")
    solve.add_argument("problem", help="problem file (TOML)")
    solve.add_argument("-o", "--output", help="result file (.h5); default results/<problem>.h5")
    solve.add_argument("--intervals", type=int, help="number of mesh intervals (overrides the file)")
    solve.add_argument("--transcription", help="trapezoidal | hermite_simpson | bspline (overrides the file)")
    solve.add_argument("--set", action="append", default=[], dest="overrides", metavar="KEY=VALUE",
                       help="override a problem-file key, e.g. --set objective.jump_height.weight=2 (repeatable)")
    solve.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    solve.add_argument("--no-compile", action="store_true",
                       help="evaluate the model functions in CasADi's virtual machine (no C compile; slower)")
    solve.set_defaults(run=run_solve)

    from iid_pin.sweep import command as sweep_cmd

    sweep = sub.add_parser("sweep", help="solve a study's cases (conditions x criteria) on Dask, one HDF5 each")
    sweep_cmd.add_arguments(sweep)
    sweep.set_defaults(run=sweep_cmd.run)

    bench = sub.add_parser("bench", help="time the jump problems with each transcription")
    bench.add_argument("problems", nargs="*", help="problem files (default: problems/svj.toml problems/svja.toml)")
    bench.add_argument("--intervals", type=int, nargs="+", default=[50], help="one or more mesh sizes")
    bench.add_argument("--transcriptions", nargs="*", default=["trapezoidal", "hermite_simpson", "bspline"])
    bench.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                       help="override a problem-file key, e.g. --set forces.muscles.activation=bound (repeatable)")
    bench.set_defaults(run=run_bench)

    from iid_pin.opensim import import_command

    p = sub.add_parser("import-osim", help="turn an OpenSim model (.osim) into a URDF with its muscles")
    import_command.add_arguments(p)
    p.set_defaults(run=import_command.run)

    _add_view_commands(sub)
    return parser


def _add_view_commands(sub) -> None:
    """validate / play / plot / export, defined by their own packages."""
    from iid_pin.export import command as export_cmd
    from iid_pin.validation import command as validate_cmd
    from iid_pin.viz import command as viz_cmd

    p = sub.add_parser("validate", help="compare a result with measurements (Geers M/P/C, NRMSE, r²)")
    validate_cmd.add_arguments(p)
    p.set_defaults(run=validate_cmd.run)
    p = sub.add_parser("play", help="play a result in the browser (meshcat) or write a static HTML page")
    viz_cmd.add_play_arguments(p)
    p.set_defaults(run=viz_cmd.run_play)
    p = sub.add_parser("plot", help="write PNG figures of a result")
    viz_cmd.add_plot_arguments(p)
    p.set_defaults(run=viz_cmd.run_plot)
    p = sub.add_parser("export", help="write a result as OpenSim files (states, controls, external loads)")
    export_cmd.add_arguments(p)
    p.set_defaults(run=export_cmd.run)


def main(argv=None) -> int:
    """Entry point of the console script. User errors print one message (exit 2); an internal error prints one
    line naming what failed and the log file with its traceback (exit 3; ``--debug``: the traceback); a closed
    output pipe (``| head``) ends quietly (exit 141)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv or os.environ.get(DEBUG_ENV, "") not in ("", "0")
    command = next((a for a in argv if not a.startswith("-")), "iid-pin")
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        code = args.run(args)
        sys.stdout.flush()           # a closed pipe shows here, not at the interpreter's exit
        return code
    except UserError as exc:
        print(f"iid-pin: error: {exc}", file=sys.stderr)
        return EXIT_USER
    except KeyboardInterrupt:
        print("iid-pin: interrupted", file=sys.stderr)
        return EXIT_FAILED
    except BrokenPipeError:
        _drop_stdout()
        return EXIT_PIPE
    except Exception as exc:         # noqa: BLE001 - the last resort: one line, never a traceback
        return _internal_error(exc, command, argv, debug)


def _drop_stdout() -> None:
    """The reader of our output has gone: send what is still buffered to /dev/null (a real stdout only)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError, io.UnsupportedOperation):
        pass


def _internal_error(exc: Exception, command: str, argv: list, debug: bool) -> int:
    """Print one line (what failed, where, the log file with the traceback), or the traceback with ``debug``."""
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" at {Path(frames[-1].filename).name}:{frames[-1].lineno} ({frames[-1].name})" if frames else ""
    lines = str(exc).strip().splitlines()
    what = f"{type(exc).__name__}: {lines[0][:200] if lines else ''}"
    details = "".join(traceback.format_exception(exc))
    if debug:
        print(details, end="", file=sys.stderr)
    log = _write_log(command, argv, details)
    see = f"traceback in {log}" if log else "run again with --debug for the traceback"
    print(f"iid-pin: internal error in {command}: {what}{where}; {see}", file=sys.stderr)
    return EXIT_INTERNAL


def _write_log(command: str, argv: list, details: str) -> Path | None:
    """The internal error's log file (IID_PIN_LOG_DIR or the temp folder), or None if it cannot be written."""
    from iid_pin import __version__

    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    try:
        folder = Path(os.environ.get(LOG_DIR_ENV) or tempfile.gettempdir())
        folder.mkdir(parents=True, exist_ok=True)
        handle, name = tempfile.mkstemp(prefix=f"iid-pin-error-{stamp}-", suffix=".log", dir=folder)
        with os.fdopen(handle, "w", encoding="utf-8") as f:
            f.write(f"iid-pin {__version__}, Python {sys.version.split()[0]}, command: iid-pin {' '.join(argv)}\n"
                    f"internal error in {command}:\n{details}")
        return Path(name)
    except OSError:
        return None


if __name__ == "__main__":
    sys.exit(main())
