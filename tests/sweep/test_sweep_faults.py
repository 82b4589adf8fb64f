"""Dask under faults (issue 26 item 6): a case that hangs (the time limit's soft and hard cut), a worker that
dies mid-case, a worker past its memory limit, the scheduler restarted between runs: the sweep finishes, every
case is accounted for, and a rerun solves exactly the missing ones (with --retry-failed also the failed ones).

Fake cases: the case function is replaced by one that acts on the case's ``solver.max_iter`` (a tag set by the
condition) and sleeps, exits its process, fills its memory or returns a tiny result; it reaches the worker
processes by reference to this module (on their sys.path). One real tiny sweep is killed and resumed.
Every Dask address is on 127.0.0.1; every wait is bounded."""

import csv
import io
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from iid_pin.cli import main
from iid_pin.io.hdf5 import read_result
from iid_pin.result import Forces, Motion, Provenance, Result, Solve, file_sha256
from iid_pin.sweep import command as sweep_command
from iid_pin.sweep import run as sweep_run
from iid_pin.sweep.failed import read_failed

from tests.paths import ROOT
CRANK = ROOT / "problems" / "crank_rotation.toml"
HANG, SOFT, CRASH, HOG = 11, 12, 13, 14            # solver.max_iter tags of the fake cases' behaviour
TAGS = {"OK1": None, "HANG": HANG, "SOFT": SOFT, "CRASH": CRASH, "HOG": HOG, "OK2": None}
LIMIT = 2.0         # s, the fake sweep's case time limit
MEMORY = 0.8        # GB per worker
HOG_STEP, HOG_STEPS = 100_000_000, 30              # bytes at a time, at most 3 GB: the nanny stops it first


def fake_result(spec, status="Solve_Succeeded", converged=True, n=3) -> Result:
    """A tiny Result (one joint, no muscles) of the case's problem, as the worker's solve would send back."""
    zeros = np.zeros((n, 1))
    return Result(motion=Motion(time=np.linspace(0.0, 1.0, n), joint_names=["crank"], joint_units=["rad"], q=zeros,
                                v=zeros, a=zeros, com_position=np.zeros((n, 3)), com_velocity=np.zeros((n, 3))),
                  forces=Forces(tau_muscle=zeros, tau_contact=zeros, tau_reserve=zeros),
                  solve=Solve(objective=1.0, solver="ipopt", status=status, converged=converged, iterations=7,
                              wall_time=0.1, n_intervals=n - 1),
                  provenance=Provenance(problem_text=spec.text, model_sha256=file_sha256(spec.urdf)))


def fake_case(spec, guess, stop=None):
    """The case function on the workers: the behaviour its tag asks for."""
    tag = spec.solver.max_iter
    if tag == HANG:                   # hung outside IPOPT: does not look at the stop request
        time.sleep(60)
    elif tag == SOFT:                 # IPOPT honours the stop request at its next iteration
        stop.wait(30)
        return sweep_run.CaseOutcome(fake_result(spec, "Interrupted_By_User", False), None, "Interrupted_By_User")
    elif tag == CRASH:
        os._exit(1)
    elif tag == HOG:
        hoard = []
        for _ in range(HOG_STEPS):
            hoard.append(np.ones(HOG_STEP // 8))
            time.sleep(0.05)
    return sweep_run.CaseOutcome(fake_result(spec), None, "Solve_Succeeded")


def healthy_case(spec, guess, stop=None):
    """The case function of a retry: every case now solves."""
    return sweep_run.CaseOutcome(fake_result(spec), None, "Solve_Succeeded")


def write_study(folder: Path, names) -> Path:
    conditions = "".join(f'[conditions.{name}]\nset = ["solver.max_iter={TAGS[name] or 3000}"]\n\n' for name in names)
    path = folder / "study.toml"
    path.write_text(f'[study]\nname = "faults"\nproblem = "{CRANK}"\n\n[sweep]\nworkers = 2\n'
                    f'set = ["solver.compile=false"]\n\n{conditions}')
    return path


def run_cli(*args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(["sweep", *map(str, args)])
    return code, out.getvalue(), err.getvalue()


def rows(out: Path) -> dict:
    with open(out / "summary.csv", newline="") as f:
        return {row["case"]: row for row in csv.DictReader(f)}


def fake_on_workers(monkeypatch, case=fake_case):
    monkeypatch.setattr(sweep_run, "solve_case", case)
    monkeypatch.setattr(sweep_command, "prebuild", lambda chains: None)     # nothing real to build


@pytest.fixture(scope="module")
def faulty(tmp_path_factory):
    """One fake sweep on a LocalCluster of 2 workers: every fault at once."""
    folder = tmp_path_factory.mktemp("faults")
    study = write_study(folder, TAGS)
    out = folder / "out"
    with pytest.MonkeyPatch.context() as monkeypatch:
        fake_on_workers(monkeypatch)
        started = time.perf_counter()
        code, printed, errors = run_cli(study, "-o", out, "--case-time-limit", LIMIT, "--no-figures",
                                        "--conditions", "OK1", "HANG", "SOFT", "OK2")
        assert code == 1 and "4/4 done" in printed and "2/4 cases converged" in printed, errors
        first = rows(out)
        # the workers that die (a crash, a memory hog) in a sweep of their own: no time limit races them
        code, printed, errors = run_cli(study, "-o", out, "--memory-limit", MEMORY, "--no-figures")
    return code, printed, errors, out, study, time.perf_counter() - started, first


def test_every_case_is_accounted_for(faulty):
    code, printed, errors, out, _, seconds, _ = faulty
    assert code == 1, errors
    assert "Traceback" not in printed + errors
    table = rows(out)
    assert list(table) == [f"{name}_base" for name in TAGS]
    assert all(r["ran"] in ("solved", "skipped", "error") for r in table.values()), table
    assert table["OK1_base"]["converged"] == "1" and table["OK2_base"]["converged"] == "1"
    assert "4 already in" in printed and "6/6 done" in printed and "2/6 cases converged" in printed
    assert seconds < 150


def test_a_hung_case_is_cut_off_and_recorded_timed_out(faulty):
    *_, out, _, _, first = faulty
    row = first["HANG_base"]
    assert row["ran"] == "timed out" and row["status"] == f"timed out after {LIMIT:g} s" and not row["file"]
    assert not (out / "HANG_base.h5").exists()
    assert read_failed(out / "HANG_base.failed.json")["status"] == f"timed out after {LIMIT:g} s"


def test_a_case_stopped_at_its_limit_keeps_its_last_iterate(faulty):
    *_, out, _, _, first = faulty
    row = first["SOFT_base"]
    assert row["ran"] == "solved" and row["converged"] == "0" and row["status"] == f"timed out after {LIMIT:g} s"
    result = read_result(out / "SOFT_base.h5")
    assert not result.converged and result.status == f"timed out after {LIMIT:g} s"


@pytest.mark.parametrize("name", ["CRASH", "HOG"])
def test_a_case_that_kills_its_worker_is_retried_once_then_recorded(faulty, name):
    """A crash (os._exit) or a worker past its memory limit (restarted by its nanny): 2 tries, then an error."""
    *_, out, _, _, _ = faulty
    row = rows(out)[f"{name}_base"]
    assert row["ran"] == "error" and row["status"].startswith("worker died (2 times"), row
    assert read_failed(out / f"{name}_base.failed.json")["status"] == row["status"]


def test_a_rerun_solves_nothing_and_retry_failed_exactly_the_failed(faulty, monkeypatch, tmp_path):
    *_, out, study, _, _ = faulty
    kept = {p.name: p.stat().st_mtime_ns for p in out.glob("*.h5")}
    code, printed, errors = run_cli(study, "-o", out, "--no-figures")
    assert code == 1 and "6 already in" in printed and "0 to solve" in printed, errors
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.h5")} == kept
    (out / "OK2_base.h5").unlink()                       # a missing case: only it is solved
    fake_on_workers(monkeypatch, healthy_case)
    code, printed, errors = run_cli(study, "-o", out, "--workers", "0", "--no-figures")
    assert code == 1 and "5 already in" in printed and "1 to solve" in printed, errors
    assert rows(out)["OK2_base"]["ran"] == "solved" and rows(out)["HANG_base"]["ran"] == "skipped"
    code, printed, errors = run_cli(study, "-o", out, "--workers", "0", "--retry-failed", "--no-figures")
    assert code == 0 and "2 already in" in printed and "4 to solve" in printed, errors
    table = rows(out)
    assert [n for n, r in table.items() if r["ran"] == "solved"] == ["HANG_base", "SOFT_base", "CRASH_base",
                                                                     "HOG_base"]
    assert all(r["converged"] == "1" for r in table.values())
    assert not list(out.glob("*.failed.json"))
    assert (out / "OK1_base.h5").stat().st_mtime_ns == kept["OK1_base.h5"]


# ---------------------------------------------------------------- the scheduler restarted between runs
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(*command) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(Path(__file__).parent),
                                                        os.environ.get("PYTHONPATH", "")])}
    return subprocess.Popen([sys.executable, "-m", *command], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)


def _cluster(address: str, port: int) -> list:
    scheduler = _start("distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port),
                       "--no-dashboard")
    worker = _start("distributed.cli.dask_worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                    "--nworkers", "1", "--no-dashboard")
    return [scheduler, worker]


def _stop_when(path: Path, process: subprocess.Popen, done: threading.Event) -> None:
    deadline = time.monotonic() + 120
    while not path.exists() and not done.is_set() and time.monotonic() < deadline:
        time.sleep(0.1)
    _stop(process)


def test_a_scheduler_lost_mid_run_and_restarted_serves_the_resume(tmp_path, monkeypatch):
    """The scheduler is killed while the second case runs (the sweep ends: 1 solved, 2 not run, exit 1, no
    traceback); a new scheduler at the same address, with a new worker, serves the rerun, which solves the 2."""
    fake_on_workers(monkeypatch)
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    study = write_study(tmp_path, ["OK1", "HANG", "OK2"])
    out = tmp_path / "out"
    processes, done = _cluster(address, port), threading.Event()
    killer = threading.Thread(target=_stop_when, args=(out / "OK1_base.h5", processes[0], done))
    killer.start()
    try:        # (the connect timeout is also how long the client waits for a lost scheduler to come back)
        code, printed, errors = run_cli(study, "-o", out, "--scheduler", address, "--connect-timeout", "30",
                                        "--no-figures")
        done.set()
        killer.join()
        assert code == 1 and "Traceback" not in printed + errors, errors
        assert {n: r["ran"] for n, r in rows(out).items()} == {"OK1_base": "solved", "HANG_base": "not run",
                                                               "OK2_base": "not run"}
        assert "not run: 2 case(s)" in printed and not list(out.glob("*.failed.json"))
        for process in processes:
            _stop(process)
        processes = _cluster(address, port)
        fake_on_workers(monkeypatch, healthy_case)
        code, printed, errors = run_cli(study, "-o", out, "--scheduler", address, "--connect-timeout", "30",
                                        "--no-figures")
        assert code == 0 and "1 already in" in printed and "2 to solve on the Dask scheduler" in printed, errors
        assert read_result(out / "HANG_base.h5").converged and read_result(out / "OK2_base.h5").converged
    finally:
        done.set()
        for process in processes:
            _stop(process)


# ---------------------------------------------------------------- a real tiny sweep killed and resumed
def test_a_real_sweep_killed_mid_run_resumes_the_missing_cases(tmp_path):
    """The crank study's A, B, C at 6 intervals on one worker process: the sweep (driver and workers) is
    killed when the first case file is there; the rerun keeps that file and solves the other two."""
    study = tmp_path / "study.toml"
    study.write_text((ROOT / "problems" / "crank_rotation_study.toml").read_text()
                     .replace('problem = "crank_rotation.toml"', f'problem = "{CRANK}"'))
    out = tmp_path / "out"
    args = ["iid_pin.cli", "sweep", str(study), "-o", str(out), "--workers", "1", "--intervals", "6",
            "--conditions", "A", "B", "C", "--set", "solver.compile=false", "--no-figures", "-q"]
    process = _start(*args)
    try:
        deadline = time.monotonic() + 240
        while not list(out.glob("*_base.h5")) and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.2)
    finally:
        _stop(process)
    first = sorted(out.glob("*_base.h5"))      # not a file being written (<case>.h5.tmp-<pid>.h5)
    assert len(first) == 1, "the sweep ended or no case came back before the kill"
    kept = first[0].stat().st_mtime_ns
    code, printed, errors = run_cli(*args[2:-1])
    assert code == 0, errors
    assert "1 already in" in printed and "2 to solve" in printed
    assert first[0].stat().st_mtime_ns == kept
    assert sorted(p.name for p in out.glob("*_base.h5")) == ["A_base.h5", "B_base.h5", "C_base.h5"]
    assert all(r["converged"] == "1" for r in rows(out).values())


# ---------------------------------------------------------------- the options
def test_the_limits_are_read_from_the_study_and_checked(tmp_path):
    from iid_pin.sweep.study import read_study

    study = write_study(tmp_path, ["OK1"])
    study.write_text(study.read_text().replace("workers = 2\n", "workers = 2\ncase_time_limit = 90.0\n"
                                                                "memory_limit = 1.5\n"))
    read = read_study(study)
    assert read.case_time_limit == 90.0 and read.memory_limit == 1.5
    study.write_text(study.read_text().replace("case_time_limit = 90.0", "case_time_limit = -1.0"))
    code, _, errors = run_cli(study, "-o", tmp_path / "out")
    assert code == 2 and "[sweep.case_time_limit] must be >= 0" in errors and not (tmp_path / "out").exists()
    code, _, errors = run_cli(write_study(tmp_path, ["OK1"]), "-o", tmp_path / "out", "--case-time-limit", "-2")
    assert code == 2 and "[--case-time-limit] must be a number >= 0" in errors
    assert not (tmp_path / "out").exists()
