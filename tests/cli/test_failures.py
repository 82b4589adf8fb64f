"""A failure is a result, never a traceback (issue 26 item 1): a sweep records a failed case and goes on, an
internal error in the CLI prints one line (exit 3) with the traceback in a log file, a closed pipe ends quietly."""

import io
import os
import subprocess
import sys
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from iid_pin import cli
from iid_pin.io.hdf5 import read_result
from iid_pin.result import Forces, Motion, Result, Solve
from iid_pin.sweep import run as sweep_run

from tests.paths import ROOT
PROBLEM = ROOT / "problems" / "pedaling.toml"


def fake_result(status="Solve_Succeeded", converged=True, n=3) -> Result:
    """A tiny consistent Result (one joint, no muscles) standing for a solve."""
    zeros = np.zeros((n, 1))
    return Result(motion=Motion(time=np.linspace(0.0, 1.0, n), joint_names=["crank"], joint_units=["rad"], q=zeros,
                                v=zeros, a=zeros, com_position=np.zeros((n, 3)), com_velocity=np.zeros((n, 3))),
                  forces=Forces(tau_muscle=zeros, tau_contact=zeros, tau_reserve=zeros),
                  solve=Solve(objective=1.0, solver="ipopt", status=status, converged=converged, iterations=7,
                              wall_time=0.5, n_intervals=n - 1,
                              constraint_violations={} if converged else {"T cadence / 60 - 1": 0.2}))


def run_cli(*args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = cli.main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


# ---------------------------------------------------------------- sweep
def study(folder: Path) -> Path:
    path = folder / "study.toml"
    path.write_text(f'[study]\nname = "fails"\nproblem = "{PROBLEM}"\n\n[sweep]\nworkers = 0\n\n'
                    "[criteria]\np = [2]\nq = [2]\n\n"
                    "[conditions.A]\ncadence = 50.0\npower = 100.0\n\n"
                    "[conditions.B]\ncadence = 60.0\npower = 100.0\n\n"
                    "[conditions.C]\ncadence = 70.0\npower = 100.0\n")
    return path


def test_a_case_that_fails_anywhere_is_recorded_and_the_sweep_goes_on(tmp_path, monkeypatch):
    """Case A's solve raises, case B's result cannot be written, case C is solved: the sweep runs all three,
    writes C, and the summary lists A and B with their errors (exit 1, no traceback)."""
    def solve(spec, guess=None, warm_start=True, **kwargs):
        cadence = {p.name: p.value for p in spec.parameters}["cadence"]
        if cadence == 50.0:
            raise RuntimeError("the NLP blew up")
        return fake_result(), None

    real_write = sweep_run.write_result

    def write(path, result):
        if Path(path).stem.startswith("B_"):
            raise OSError("disk full")
        return real_write(path, result)

    monkeypatch.setattr(sweep_run, "solve_problem", solve)
    monkeypatch.setattr(sweep_run, "write_result", write)
    out = tmp_path / "out"
    code, printed, errors = run_cli("sweep", study(tmp_path), "-o", out, "--no-figures")
    assert code == 1, errors
    assert "Traceback" not in errors + printed
    assert read_result(out / "C_p2q2.h5").converged
    assert not (out / "A_p2q2.h5").exists() and not (out / "B_p2q2.h5").exists()
    rows = {line.split(",")[0]: line for line in (out / "summary.csv").read_text().splitlines()[1:]}
    assert ",error," in rows["A_p2q2"] and "RuntimeError: the NLP blew up" in rows["A_p2q2"]
    assert ",error," in rows["B_p2q2"] and "OSError: disk full" in rows["B_p2q2"]
    assert ",solved," in rows["C_p2q2"]
    assert "1/3 cases converged" in printed and "A_p2q2 (RuntimeError" in printed and "B_p2q2 (OSError" in printed


def test_a_case_whose_next_guess_fails_is_still_written(tmp_path, monkeypatch):
    """An error after the solve (taking the warm-start guess for the next case) loses neither the result nor
    the following cases: they start cold."""
    class Prepared:
        def guess(self):
            raise ValueError("no guess")

    monkeypatch.setattr(sweep_run, "solve_problem", lambda spec, **kwargs: (fake_result(), Prepared()))
    outcome = sweep_run.solve_case(None, None)
    assert outcome.result is not None and outcome.result.converged and outcome.guess is None


def test_not_converged_result_with_slashed_labels_is_written(tmp_path, monkeypatch):
    """`iid-pin solve` of a non-converged solve whose worst violations hold '/' writes the file (exit 1)."""
    import iid_pin.solve.driver as driver

    monkeypatch.setattr(driver, "solve_problem",
                        lambda spec, **kwargs: (fake_result("Maximum_Iterations_Exceeded", False), None))
    target = tmp_path / "p.h5"
    code, printed, errors = run_cli("solve", PROBLEM, "-o", target, "-q")
    assert code == 1, errors
    assert read_result(target).solve.constraint_violations == {"T cadence / 60 - 1": 0.2}
    assert "T cadence / 60 - 1: 2.000e-01" in printed


# ---------------------------------------------------------------- internal errors
def broken_solve(args):
    def deep():
        raise ZeroDivisionError("division by zero")
    deep()


def test_an_internal_error_is_one_line_exit_3_and_a_log(tmp_path, monkeypatch):
    monkeypatch.setattr(cli, "run_solve", broken_solve)
    monkeypatch.setenv("IID_PIN_LOG_DIR", str(tmp_path))
    monkeypatch.delenv("IID_PIN_DEBUG", raising=False)
    code, printed, errors = run_cli("solve", PROBLEM)
    assert code == cli.EXIT_INTERNAL == 3
    lines = errors.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in errors, errors
    assert lines[0].startswith("iid-pin: internal error in solve: ZeroDivisionError: division by zero")
    assert "test_failures.py" in lines[0]                       # where it failed
    logs = list(tmp_path.glob("iid-pin-error-*.log"))
    assert len(logs) == 1 and str(logs[0]) in lines[0]
    text = logs[0].read_text()
    assert "Traceback" in text and "in deep" in text and "solve" in text


@pytest.mark.parametrize("how", ["flag", "env"])
def test_debug_shows_the_traceback(tmp_path, monkeypatch, how):
    monkeypatch.setattr(cli, "run_solve", broken_solve)
    monkeypatch.setenv("IID_PIN_LOG_DIR", str(tmp_path))
    args = ["solve", PROBLEM]
    if how == "flag":
        args.insert(0, "--debug")
    else:
        monkeypatch.setenv("IID_PIN_DEBUG", "1")
    code, _, errors = run_cli(*args)
    assert code == 3 and "Traceback" in errors and "in deep" in errors


def test_user_errors_stay_exit_2(tmp_path):
    code, _, errors = run_cli("solve", tmp_path / "missing.toml")
    assert code == 2 and errors.startswith("iid-pin: error:") and "Traceback" not in errors


# ---------------------------------------------------------------- closed pipe
CHATTY = ("import sys\nimport iid_pin.cli as cli\n"
          "def chatty(args):\n    for i in range(200000):\n        print('line', i)\n    return 0\n"
          "cli.run_bench = chatty\nsys.exit(cli.main(['bench']))\n")


def test_a_closed_pipe_ends_quietly():
    """`iid-pin ... | head -1`: the reader goes away; the command stops without a BrokenPipe traceback."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", CHATTY], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env, cwd=ROOT)
    assert proc.stdout.readline().startswith(b"line 0")
    proc.stdout.close()
    errors = proc.stderr.read().decode()
    code = proc.wait(timeout=60)
    assert code in (0, 141), errors
    assert errors == "", errors
