"""``iid-pin sweep STUDY.toml``: every case of a study on Dask (a LocalCluster, or ``--scheduler ADDRESS``), one
HDF5 per case in the output folder, then ``summary.csv``, ``summary.md`` and the comparison figures.

Wire into the CLI with ``add_arguments(subparser)`` and ``run(args) -> exit code`` (0: every case converged,
1: some did not or the sweep was interrupted, 2: bad input, nothing written). Faults (a case's time limit, a
worker that dies or outgrows its memory, a lost scheduler): ``sweep/run.py``."""

import argparse
import contextlib
import functools
import math
import signal
import sys
import threading
import time
from pathlib import Path

from iid_pin.base.errors import UserError
from iid_pin.io.hdf5 import read_result
from iid_pin.sweep.progress import Progress, clock
from iid_pin.sweep.run import execute, plan, prebuild
from iid_pin.sweep.study import make_cases, read_study
from iid_pin.sweep.summary import findings, summary_rows, write_summary
from iid_pin.sweep.validation import find_references, write_validation

EXIT_OK, EXIT_FAILED = 0, 1


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("study", help="study file (TOML): a base problem, its conditions and criteria")
    parser.add_argument("-o", "--output", metavar="DIR", help="folder of the case files (default results/<study name>)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="an existing Dask scheduler (e.g. tcp://host:8786); default: a LocalCluster here")
    parser.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                        help="seconds to wait for --scheduler (default 10)")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="LocalCluster worker processes (default: the study's [sweep] workers; 0: in this process)")
    parser.add_argument("--conditions", nargs="+", metavar="NAME", help="run only these conditions")
    parser.add_argument("--intervals", type=int, help="mesh intervals of every case (overrides the problem)")
    parser.add_argument("--set", action="append", default=[], dest="overrides", metavar="KEY=VALUE",
                        help="override a key of the base problem in every case (repeatable)")
    parser.add_argument("--retry-failed", action="store_true",
                        help="also solve again the cases that ran and failed (not converged, error, worker died, "
                             "timed out); without it a rerun solves only the cases never finished")
    parser.add_argument("--case-time-limit", type=float, metavar="S",
                        help="seconds per case (default: the study's [sweep] case_time_limit; 0: none): IPOPT stops "
                             "at the limit, a case still running a little later is cut off; both are 'timed out'")
    parser.add_argument("--memory-limit", type=float, metavar="GB",
                        help="memory per LocalCluster worker process (default: the study's [sweep] memory_limit, "
                             "else Dask's share of the machine); a worker past it is restarted")
    parser.add_argument("--no-figures", action="store_true", help="do not write the comparison figures")
    parser.add_argument("--reference-dir", metavar="DIR",
                        help="measured curves, one file per condition (<condition>.csv|.txt|.mot|.sto): each "
                             "task's validation table (validation.csv, validation.md) and dashed curves in its figures")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    return parser


@contextlib.contextmanager
def _client(args, study, workers: int):
    """The Dask client the cases run on: the given scheduler's, or a LocalCluster we own (whose workers leave
    Ctrl-C to us), or one worker thread in this process (workers = 0)."""
    from iid_pin.solve.parallel import IgnoreInterrupt, local_client, remote_client

    if args.scheduler:
        with remote_client(args.scheduler, args.connect_timeout) as client:
            yield client
        return
    limit = args.memory_limit if args.memory_limit is not None else study.memory_limit
    with local_client(max(workers, 1), processes=workers > 0, memory_limit=limit * 1e9 if limit else None) as client:
        if workers > 0:
            client.register_plugin(IgnoreInterrupt(), name="iid_pin-ignore-interrupt")
        yield client


def _where(args, workers: int) -> str:
    if args.scheduler:
        return f"on the Dask scheduler {args.scheduler}"
    return "in this process" if workers == 0 else f"on a LocalCluster of {workers} worker processes"


def run(args) -> int:
    """Run the sweep; print progress and the findings; write the files. Returns the exit code."""
    started = time.perf_counter()
    study = read_study(args.study, overrides=args.overrides, conditions=args.conditions, intervals=args.intervals)
    if args.workers is not None and not 0 <= args.workers <= 256:
        raise UserError(f"must be 0 to 256, got {args.workers}", key="--workers")
    workers = study.workers if args.workers is None else args.workers
    for option, value in (("--case-time-limit", args.case_time_limit), ("--memory-limit", args.memory_limit)):
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise UserError(f"must be a number >= 0, got {value:g}", key=option)
    time_limit = study.case_time_limit if args.case_time_limit is None else (args.case_time_limit or None)
    cases = make_cases(study)
    references = {}
    if args.reference_dir is not None:
        references = find_references(args.reference_dir, [c.name for c in study.conditions])
    out_dir = Path(args.output) if args.output else Path("results") / study.name
    records, chains = plan(study, cases, out_dir, args.retry_failed)
    todo = sum(len(chain) for chain in chains.values())
    out = None if args.quiet else sys.stdout
    if out is not None:
        print(f"{study.name}: {len(cases)} cases ({len(study.conditions)} conditions x {len(study.criteria)} "
              f"criteria), {len(records)} already in {out_dir}, {todo} to solve {_where(args, workers)}", file=out,
              flush=True)
    stop = threading.Event()
    interrupted = False
    if todo:
        previous = signal.signal(signal.SIGINT, lambda signum, frame: stop.set())
        try:
            with _client(args, study, workers) as client:     # first: an unreachable scheduler leaves nothing behind
                if args.scheduler or workers > 0:        # in this process the cases build here anyway
                    prebuild(chains)
                out_dir.mkdir(parents=True, exist_ok=True)
                failed_before = sum(not r.converged for r in records.values())
                progress = Progress(len(cases), len(records), failed_before, out)
                records |= execute(study, chains, client, out_dir, progress, stop, time_limit)
        finally:
            signal.signal(signal.SIGINT, previous)
        interrupted = stop.is_set()
    out_dir.mkdir(parents=True, exist_ok=True)
    load = functools.lru_cache(maxsize=None)(read_result)      # each case file is read once
    rows = summary_rows(cases, records, load)
    meta = {"study": str(study.path), "base problem": str(study.problem),
            "cases": f"{len(cases)} ({sum(r.converged for r in rows)} converged)",
            "wall time of this run": clock(time.perf_counter() - started)}
    written = write_summary(rows, out_dir, f"Sweep {study.name}", meta)
    if not args.no_figures:
        from iid_pin.sweep.figures import write_figures

        written += write_figures(cases, rows, out_dir, load, references)
    checked, tables = write_validation(cases, rows, out_dir, load, references) if references else ([], [])
    if out is not None:
        for note in findings(rows):
            print(f"  {note}", file=out)
        for table in tables:
            print(table, file=out)
        print(f"{'interrupted: ' if interrupted else ''}{sum(r.converged for r in rows)}/{len(rows)} cases converged, "
              f"{clock(time.perf_counter() - started)} wall time; wrote {', '.join(str(p) for p in written[:2])}"
              f"{f' and {len(written) - 2} figures' if len(written) > 2 else ''}"
              f"{f', {len(checked)} validation files' if checked else ''}", file=out)
    return EXIT_OK if all(r.converged for r in rows) and not interrupted else EXIT_FAILED
