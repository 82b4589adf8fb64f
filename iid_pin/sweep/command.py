"""``iid-pin sweep STUDY.toml``: every case of a study on Dask (a LocalCluster, or ``--scheduler ADDRESS``), one
HDF5 per case in the output folder, then ``summary.csv``, ``summary.md`` and the comparison figures.

Wire into the CLI with ``add_arguments(subparser)`` and ``run(args) -> exit code`` (0: every case converged,
1: some did not or the sweep was interrupted, 2: bad input, nothing written)."""

import argparse
import contextlib
import functools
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
                        help="solve again the cases whose file exists but did not converge")
    parser.add_argument("--no-figures", action="store_true", help="do not write the comparison figures")
    parser.add_argument("--reference-dir", metavar="DIR",
                        help="measured curves, one file per condition (<condition>.csv|.txt|.mot|.sto): each "
                             "task's validation table (validation.csv, validation.md) and dashed curves in its figures")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    return parser


@contextlib.contextmanager
def _client(args, workers: int):
    """The Dask client the cases run on: the given scheduler's, or a LocalCluster we own (whose workers leave
    Ctrl-C to us), or one worker thread in this process (workers = 0)."""
    from iid_pin.solve.parallel import IgnoreInterrupt, local_client, remote_client

    if args.scheduler:
        with remote_client(args.scheduler, args.connect_timeout) as client:
            yield client
        return
    with local_client(max(workers, 1), processes=workers > 0) as client:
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
            with _client(args, workers) as client:     # first: an unreachable scheduler leaves nothing behind
                if args.scheduler or workers > 0:        # in this process the cases build here anyway
                    prebuild(chains)
                out_dir.mkdir(parents=True, exist_ok=True)
                failed_before = sum(not r.converged for r in records.values())
                progress = Progress(len(cases), len(records), failed_before, out)
                records |= execute(study, chains, client, out_dir, progress, stop)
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
