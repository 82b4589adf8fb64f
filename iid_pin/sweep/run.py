"""Solving a sweep's cases on a Dask client, one HDF5 per case.

The driver keeps one chain per condition: it submits a condition's next case when the previous one came back,
with that case's solution as the starting guess (warm start), so up to one case per condition runs at a time.
Workers only solve: they receive the case's spec (plain data) and the guess, build and solve the problem and
send the Result back; the driver writes every file (atomically), so a worker that dies loses nothing but
the case it was solving, which Dask runs again on another worker. A case whose file exists, was solved from
the same effective problem text (SHA-256) and the same model file is skipped: an interrupted sweep resumes.

Faults (docs/problem_format.md, Sweeps): a case with a time limit is stopped at IPOPT's next iteration when the
limit is reached (the soft cut: its last iterate is written, status "timed out after S s"); one that is still
running a grace period later, hung outside IPOPT, is cancelled and its worker restarted (the hard cut: recorded
"timed out", no file). A case whose worker died more often than the scheduler allows (Dask's KilledWorker:
a crash, or the nanny's memory limit) is recorded "worker died". A case that ended without a file leaves a
record (``sweep/failed.py``), so a rerun solves only the cases never finished, unless ``retry_failed``. A
scheduler lost mid-run ends the run: the cases lost with it and those not started are not recorded, so the
rerun solves them."""

import collections
import contextlib
import threading
import time
import uuid
from concurrent.futures import CancelledError
from dataclasses import dataclass, replace
from pathlib import Path

from distributed import KilledWorker, wait

from iid_pin.base.errors import UserError
from iid_pin.io.hdf5 import read_provenance, write_result
from iid_pin.problem.build import Guess, build_problem
from iid_pin.solve.driver import solve_problem
from iid_pin.result import Result, file_sha256
from iid_pin.sweep.failed import clear_failed, failed_path, read_failed, write_failed
from iid_pin.sweep.faults import (START_TOPIC, CaseStarts, announce_start, hard_cut_after, has_nanny, queued_on,
                                  restart_worker, timed_out_status, worker_died_status, worker_threads)
from iid_pin.sweep.study import chain_order, text_sha256

POLL = 0.25     # s between looks at the running cases (progress, Ctrl-C, time limits)
START_NOTE = "sweep start: "     # the result's notes say where its solve started (cold or a case's solution)
NO_WORKERS_TIMEOUT = 120.0   # s without any worker after which the sweep stops (the rest: not run)


@dataclass
class CaseOutcome:
    """What a worker sends back: the Result (None when the solve raised), the guess for the next case of the
    condition (None unless it converged) and the status."""

    result: Result | None
    guess: Guess | None
    status: str


@dataclass
class CaseRecord:
    """One case's line in the summary. ``ran``: "solved" in this run, "skipped" (its file or failure record
    matched), "error" (no file: the solve raised, its worker kept dying or its file could not be written),
    "timed out" (cut off by the driver, no file) or "not run" (the sweep was interrupted or lost the case)."""

    name: str
    ran: str
    converged: bool
    status: str
    iterations: int
    wall_time: float
    file: str
    start: str = ""          # "cold", or the case whose solution it started from


def solve_case(spec, guess, stop=None) -> CaseOutcome:
    """Solve one case from ``guess`` (None: cold, with the coarse-mesh warm start); ``stop`` (a
    threading.Event) ends it at IPOPT's next iteration. Any error becomes the case's status, so one bad case
    does not stop the others."""
    try:
        result, prepared = solve_problem(spec, guess=guess, warm_start=guess is None, stop=stop)
    except Exception as exc:      # noqa: BLE001 - recorded as the case's status
        return CaseOutcome(None, None, error_status(exc))
    try:
        following = prepared.guess() if prepared is not None and result.converged else None
    except Exception:             # noqa: BLE001 - the next case of the condition starts cold instead
        following = None
    return CaseOutcome(result, following, result.status)


def run_case(solve, spec, guess, time_limit, topic: str) -> CaseOutcome:
    """A task: tell the driver the case started (``topic``), then ``solve(spec, guess, stop)`` with ``stop``
    set after ``time_limit`` seconds (None: no limit); a case stopped so is "timed out"."""
    announce_start(topic)
    stop = threading.Event()
    timer = threading.Timer(time_limit, stop.set) if time_limit else None
    if timer is not None:
        timer.daemon = True
        timer.start()
    try:
        outcome = solve(spec, guess, stop)
    finally:
        if timer is not None:
            timer.cancel()
    if stop.is_set() and not (outcome.result is not None and outcome.result.converged):
        status = timed_out_status(time_limit)
        result = None if outcome.result is None else \
            replace(outcome.result, solve=replace(outcome.result.solve, status=status, converged=False))
        outcome = CaseOutcome(result, None, status)
    return outcome


def error_status(exc: BaseException) -> str:
    """A case's status for an exception: its type and the last line of its message (at most 200 characters)."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[-1][:200] if text else ''}"


def case_path(out_dir: Path, case) -> Path:
    return Path(out_dir) / f"{case.name}.h5"


def existing(case, path: Path, retry_failed: bool = False) -> CaseRecord | None:
    """The record of a case whose file (or failure record) is there and matches it (same effective problem
    text, same model file), else None: it is to be solved. ``retry_failed``: a file that did not converge, or
    a failure record, does not count."""
    failed = read_failed(failed_path(path.parent, case.name))
    if failed is not None and failed["problem_sha256"] == case.sha256 \
            and failed["model_sha256"] == file_sha256(case.spec.urdf):
        if retry_failed:
            return None
        return CaseRecord(case.name, "skipped", False, failed["status"], failed["iterations"], failed["wall_time"],
                          "", failed["start"])
    if not path.is_file():
        return None
    try:
        made = read_provenance(path)
    except UserError:
        return None
    if text_sha256(made["problem_text"]) != case.sha256 or made["model_sha256"] != file_sha256(case.spec.urdf):
        return None
    if retry_failed and not made["converged"]:
        return None
    return CaseRecord(case.name, "skipped", made["converged"], made["status"], made["iterations"], made["wall_time"],
                      str(path), made["notes"].removeprefix(START_NOTE))


def plan(study, cases: list, out_dir: Path, retry_failed: bool = False) -> tuple[dict, dict]:
    """(records of the cases already done, {condition: cases to solve, in warm-start order})."""
    order = {c.name: i for i, c in enumerate(chain_order(study.criteria))}
    done, chains = {}, {}
    for case in sorted(cases, key=lambda c: order[c.criterion.name]):
        record = existing(case, case_path(out_dir, case), retry_failed)
        if record is not None:
            done[case.name] = record
        else:
            chains.setdefault(case.condition.name, []).append(case)
    return done, chains


def prebuild(chains: dict) -> None:
    """Build one case of each model variant (grade) here before the workers start: the compiled point
    functions land in the on-disk cache once instead of in every worker at the same time, and a problem that
    cannot be built stops the sweep with its message before anything is written."""
    variants = {}
    for chain in chains.values():
        for case in chain:
            variants.setdefault(case.spec.grade, case)
    for case in variants.values():
        build_problem(case.spec)


def _outcome(future) -> CaseOutcome | None:
    """What came back; None when the case was lost (cancelled by someone else than us, e.g. the scheduler
    went away): it stays unrecorded, to be solved by the next run."""
    if future.status == "finished":
        return future.result()
    if future.status == "cancelled":
        return None
    exc = future.exception()
    if isinstance(exc, KilledWorker):
        return CaseOutcome(None, None, worker_died_status(exc))
    return CaseOutcome(None, None, error_status(exc))


def _failed(case, out_dir: Path, record: CaseRecord) -> CaseRecord:
    """Leave the failure record of a case that has no file (if even that cannot be written, the case is
    solved again by the next run)."""
    with contextlib.suppress(Exception):
        write_failed(failed_path(out_dir, case.name), case=case.name, problem_sha256=case.sha256,
                     model_sha256=file_sha256(case.spec.urdf), ran=record.ran, status=record.status,
                     iterations=record.iterations, wall_time=record.wall_time, start=record.start)
    return record


def _store(study, case, outcome: CaseOutcome, out_dir: Path, start: str) -> CaseRecord:
    """Write the case's file (marked not converged when it did not), or record the error (also the file's:
    the case then has no file and the sweep goes on)."""
    if outcome.result is None:
        record = CaseRecord(case.name, "error", False, outcome.status, 0, float("nan"), "", start)
        return _failed(case, out_dir, record)
    try:
        r = outcome.result
        r = replace(r, provenance=replace(r.provenance, case=case.identity(study), notes=START_NOTE + start))
        path = write_result(case_path(out_dir, case), r)
    except Exception as exc:      # noqa: BLE001 - recorded as the case's status
        result = outcome.result
        record = CaseRecord(case.name, "error", False, error_status(exc), result.solve.iterations,
                            result.solve.wall_time, "", start)
        return _failed(case, out_dir, record)
    clear_failed(failed_path(out_dir, case.name))
    return CaseRecord(case.name, "solved", r.converged, r.status, r.solve.iterations, r.solve.wall_time, str(path),
                      start)


def _running(client, active: dict) -> int:
    """Our cases on the workers (those assigned to a worker, at most one per worker thread)."""
    keys = {f.key for f in active}
    try:
        assigned = sum(1 for tasks in client.processing().values() for key in tasks if key in keys)
        return min(assigned, sum(client.nthreads().values()))
    except Exception:             # noqa: BLE001 - a count for the progress line only
        return 0


def execute(study, chains: dict, client, out_dir: Path, progress, stop=None,
            time_limit: float | None = None) -> dict:
    """Solve the chained cases on ``client``; write each case's file as it comes back. Returns the records by
    case name. ``stop`` (a threading.Event) cancels the running cases and returns what is done;
    ``time_limit``: seconds per case (None: none), the soft cut on the worker, the hard cut here.

    At most one case per worker thread is submitted at a time: Dask sends a task with nothing to wait for
    straight to a worker, and every task queued on a worker that dies counts that death against its own
    retries (an innocent case would end "worker died"); the clock of a case's limit starts on its worker."""
    queues = {condition: list(chain) for condition, chain in chains.items() if chain}
    guesses, active, records = {}, {}, {}
    ready = collections.deque(queues)          # conditions whose next case may be submitted
    starts = CaseStarts(client) if time_limit else None
    workers, idle_since = worker_threads(client, {}), time.monotonic()

    def submit(condition):
        case = queues[condition].pop(0)
        source, guess = guesses.get(condition, ("cold", None)) if study.warm_start else ("cold", None)
        try:
            future = client.submit(run_case, solve_case, case.spec, guess, time_limit,
                                   starts.topic if starts else START_TOPIC,
                                   key=f"{case.name}-{uuid.uuid4().hex[:8]}", pure=False)
        except Exception:         # noqa: BLE001 - the scheduler is gone: the rest waits for the next run
            ready.clear()
            return
        active[future] = (condition, case, source)

    def finished(condition, case, record):
        records[case.name] = record
        progress.finished(record)
        if queues[condition]:
            ready.append(condition)

    def cut_off(future, worker):
        condition, case, source = active.pop(future)
        client.cancel([future])
        for other in queued_on(client, worker, active):    # a restart counts against their retries too
            again, queued, _ = active.pop(other)
            client.cancel([other])
            queues[again].insert(0, queued)
            ready.appendleft(again)
        restart_worker(client, worker)
        record = CaseRecord(case.name, "timed out", False, timed_out_status(time_limit), 0, float("nan"), "", source)
        finished(condition, case, _failed(case, out_dir, record))

    while active or ready:
        if stop is not None and stop.is_set():
            client.cancel(list(active))
            break
        workers = worker_threads(client, workers)
        while ready and len(active) < sum(workers.values()):
            submit(ready.popleft())
        if not active:
            if ready and time.monotonic() - idle_since > NO_WORKERS_TIMEOUT:
                break                 # no worker for a long while: the rest is not run
            time.sleep(POLL)
            continue
        idle_since = time.monotonic()
        try:
            wait(list(active), timeout=POLL, return_when="FIRST_COMPLETED")
        except (TimeoutError, CancelledError):     # cancelled: lost with the scheduler, read below
            pass
        if stop is not None and stop.is_set():
            client.cancel(list(active))
            break
        for future in [f for f in active if f.done()]:
            condition, case, source = active.pop(future)
            outcome = _outcome(future)
            future.release()              # else a worker lost later would make Dask solve it again
            if outcome is None:           # lost (the scheduler went away): the rest waits for the next run
                ready.clear()
                continue
            if outcome.guess is not None:
                guesses[condition] = (case.name, outcome.guess)
            finished(condition, case, _store(study, case, outcome, out_dir, source))
        if starts is not None:
            for future in list(active):
                worker = starts.overdue(future.key, hard_cut_after(time_limit), workers)
                if worker is None or future.done():
                    continue
                if has_nanny(client, worker):
                    cut_off(future, worker)
                else:                 # a thread of this process or a worker without nanny: IPOPT's cut only
                    starts.seen.pop(future.key, None)
        progress.tick(_running(client, active))
    if starts is not None:
        starts.close()
    progress.close()
    return records
