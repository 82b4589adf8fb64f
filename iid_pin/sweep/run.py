"""Solving a sweep's cases on a Dask client, one HDF5 per case.

The driver keeps one chain per condition: it submits a condition's next case when the previous one came back,
with that case's solution as the starting guess (warm start), so up to one case per condition runs at a time.
Workers only solve: they receive the case's spec (plain data) and the guess, build and solve the problem and
send the Result back; the driver writes every file (atomically), so a worker that dies loses nothing but
the case it was solving, which Dask runs again on another worker. A case whose file exists, was solved from
the same effective problem text (SHA-256) and the same model file is skipped: an interrupted sweep resumes."""

import uuid
from dataclasses import dataclass, replace
from pathlib import Path

from distributed import wait

from iid_pin.base.errors import UserError
from iid_pin.io.hdf5 import read_provenance, write_result
from iid_pin.problem.build import Guess, build_problem
from iid_pin.solve.driver import solve_problem
from iid_pin.result import Result, file_sha256
from iid_pin.sweep.study import chain_order, text_sha256

POLL = 0.25     # s between looks at the running cases (progress, Ctrl-C)
START_NOTE = "sweep start: "     # the result's notes say where its solve started (cold or a case's solution)


@dataclass
class CaseOutcome:
    """What a worker sends back: the Result (None when the solve raised), the guess for the next case of the
    condition (None unless it converged) and the status."""

    result: Result | None
    guess: Guess | None
    status: str


@dataclass
class CaseRecord:
    """One case's line in the summary. ``ran``: "solved" in this run, "skipped" (its file matched), "error"
    (no file: the solve raised, its worker kept dying or its file could not be written) or "not run" (the
    sweep was interrupted)."""

    name: str
    ran: str
    converged: bool
    status: str
    iterations: int
    wall_time: float
    file: str
    start: str = ""          # "cold", or the case whose solution it started from


def solve_case(spec, guess) -> CaseOutcome:
    """A task: solve one case from ``guess`` (None: cold, with the coarse-mesh warm start). Any error becomes
    the case's status, so one bad case does not stop the others."""
    try:
        result, prepared = solve_problem(spec, guess=guess, warm_start=guess is None)
    except Exception as exc:      # noqa: BLE001 - recorded as the case's status
        return CaseOutcome(None, None, error_status(exc))
    try:
        following = prepared.guess() if prepared is not None and result.converged else None
    except Exception:             # noqa: BLE001 - the next case of the condition starts cold instead
        following = None
    return CaseOutcome(result, following, result.status)


def error_status(exc: BaseException) -> str:
    """A case's status for an exception: its type and the last line of its message (at most 200 characters)."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[-1][:200] if text else ''}"


def case_path(out_dir: Path, case) -> Path:
    return Path(out_dir) / f"{case.name}.h5"


def existing(case, path: Path, retry_failed: bool = False) -> CaseRecord | None:
    """The record of a case whose file is there and matches it (same effective problem text, same model file),
    else None: it is to be solved. ``retry_failed``: a file that did not converge does not count."""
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


def _outcome(future) -> CaseOutcome:
    if future.status == "finished":
        return future.result()
    if future.status == "cancelled":
        return CaseOutcome(None, None, "Cancelled")
    return CaseOutcome(None, None, error_status(future.exception()))


def _store(study, case, outcome: CaseOutcome, out_dir: Path, start: str) -> CaseRecord:
    """Write the case's file (marked not converged when it did not), or record the error (also the file's:
    the case then has no file and the sweep goes on)."""
    if outcome.result is None:
        return CaseRecord(case.name, "error", False, outcome.status, 0, float("nan"), "", start)
    try:
        r = outcome.result
        r = replace(r, provenance=replace(r.provenance, case=case.identity(study), notes=START_NOTE + start))
        path = write_result(case_path(out_dir, case), r)
    except Exception as exc:      # noqa: BLE001 - recorded as the case's status
        result = outcome.result
        return CaseRecord(case.name, "error", False, error_status(exc), result.solve.iterations,
                          result.solve.wall_time, "", start)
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


def execute(study, chains: dict, client, out_dir: Path, progress, stop=None) -> dict:
    """Solve the chained cases on ``client``; write each case's file as it comes back. Returns the records by
    case name. ``stop`` (a threading.Event) cancels the running cases and returns what is done."""
    queues = {condition: list(chain) for condition, chain in chains.items() if chain}
    guesses, active, records = {}, {}, {}

    def submit(condition):
        if queues[condition]:
            case = queues[condition].pop(0)
            source, guess = guesses.get(condition, ("cold", None)) if study.warm_start else ("cold", None)
            future = client.submit(solve_case, case.spec, guess, key=f"{case.name}-{uuid.uuid4().hex[:8]}",
                                   pure=False)
            active[future] = (condition, case, source)

    for condition in queues:
        submit(condition)
    while active:
        try:
            wait(list(active), timeout=POLL, return_when="FIRST_COMPLETED")
        except TimeoutError:
            pass
        if stop is not None and stop.is_set():
            client.cancel(list(active))
            break
        for future in [f for f in active if f.done()]:
            condition, case, source = active.pop(future)
            outcome = _outcome(future)
            records[case.name] = _store(study, case, outcome, out_dir, source)
            if outcome.guess is not None:
                guesses[condition] = (case.name, outcome.guess)
            progress.finished(records[case.name])
            submit(condition)
        progress.tick(_running(client, active))
    progress.close()
    return records
