"""The benchmark command: several mesh sizes in one run, problem-file overrides applied to every solve; the
benchmark and the mesh study (scripts bench.py and mesh_convergence.py) refuse bad input with one UserError
before any solve, the scripts exit 2 with its message."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from iid_pin.base.errors import UserError
from iid_pin.studies import bench
from iid_pin.studies.bench import mesh_convergence, run_benchmark
from iid_pin.cli import main
from iid_pin.solve.driver import solve_problem
from iid_pin.problem.spec import load_problem

from tests.paths import ROOT

SVJ = str(ROOT / "problems" / "svj.toml")


@pytest.mark.slow
def test_bench_rows_per_size_with_overrides():
    lines = []
    rows = run_benchmark([SVJ], [4, 6], ["trapezoidal"], out=lines.append,
                         overrides=["forces.muscles.activation=bound"])
    assert [r["intervals"] for r in rows] == [4, 6]
    assert len(lines) == 3 and all(r["iterations"] > 0 for r in rows)
    dynamics = run_benchmark([SVJ], 4, ["trapezoidal"], out=lambda line: None)
    # activation dynamics add activation and rate variables per point (svj.toml eliminates the excitations),
    # in place of the bound form's force: 2 - 1 per muscle, 12 muscles, 5 points
    assert dynamics[0]["variables"] - rows[0]["variables"] == (2 - 1) * 12 * 5


def test_bench_bad_override_exits_2(capsys):
    assert main(["bench", SVJ, "--intervals", "4", "--set", "forces.muscles.activatio=bound"]) == 2
    assert "did you mean 'activation'" in capsys.readouterr().err


@pytest.mark.slow
def test_mesh_convergence_changes_are_against_the_previous_mesh():
    lines = []
    rows = mesh_convergence([SVJ], 4, ["trapezoidal"], factors=(1, 2), overrides=["forces.muscles.activation=bound"],
                            out=lines.append)
    assert [r["intervals"] for r in rows] == [4, 8] and len(lines) == 4
    change = 100 * (rows[1]["jump_height"] / rows[0]["jump_height"] - 1)
    assert f"| {change:+.1f} |" in lines[3] and f"| {rows[1]['knee_takeoff_deg']:.1f} |" in lines[3]
    assert -90 < rows[1]["knee_takeoff_deg"] < 0


@pytest.mark.slow
def test_fine_solve_row_counts_the_fine_mesh_alone():
    """solve_problem reports coarse + fine iterations; fine_solve_row the fine IPOPT run only, same optimum."""
    from iid_pin.studies.bench import fine_solve_row
    from iid_pin.solve.driver import coarse_guess

    problem, sets = ROOT / "problems" / "svj.toml", ["forces.muscles.activation=bound", "solver.scaling=none"]
    row = fine_solve_row(problem, 24, sets)
    spec = load_problem(problem, intervals=24, overrides=sets)
    coarse, _ = coarse_guess(spec)
    total, _ = solve_problem(spec)
    assert row["status"] == "Solve_Succeeded" and coarse.converged
    assert row["iterations"] == total.solve.iterations - coarse.solve.iterations
    assert row["objective"] == pytest.approx(total.solve.objective, rel=1e-9)
    assert row["wall_ms"] > 0 and row["variables"] > 0


SCRIPTS = ("bench", "mesh_convergence")
TRANSCRIPTIONS = ["trapezoidal", "hermite_simpson", "bspline"]


def _run(name, problems, intervals=50, transcriptions=TRANSCRIPTIONS, overrides=()):
    """What scripts/<name>.py runs, with its defaults."""
    if name == "bench":
        return run_benchmark(problems, [intervals], transcriptions, out=lambda line: None, overrides=overrides)
    return mesh_convergence(problems, intervals, transcriptions, overrides=overrides, out=lambda line: None)


@pytest.fixture
def no_solve(monkeypatch):
    """Any solve fails the test: bad input must be refused before the first one."""
    def solve(*args, **kwargs):
        raise AssertionError("a solve started before the input was checked")
    monkeypatch.setattr(bench, "solve_row", solve)


@pytest.mark.slow
@pytest.mark.parametrize("name", SCRIPTS)
def test_script_on_a_missing_problem_file_exits_2(tmp_path, name):
    missing = tmp_path / "nowhere.toml"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / f"{name}.py"), str(missing), "-N", "4"],
                          capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith(f"{name}: error: {missing}: problem file not found")
    assert "Traceback" not in done.stderr and done.stdout == ""


@pytest.mark.parametrize("name", SCRIPTS)
@pytest.mark.parametrize("kwargs,words", [
    (dict(overrides=["forces.muscles.activatio=bound"]), ["svj.toml: [forces.muscles.activatio] unknown key",
                                                          "did you mean 'activation'", "--set forces.muscles.activatio"]),
    (dict(overrides=["transcription.intervals"]), ["[--set transcription.intervals] expected KEY=VALUE"]),
    (dict(intervals=0), ["[--intervals] must be >= 2, got 0"]),
    (dict(transcriptions=["trapezoidl"]), ["[--transcription] unknown transcription 'trapezoidl'"]),
])
def test_bad_input_is_a_user_error_before_any_solve(no_solve, name, kwargs, words):
    with pytest.raises(UserError) as info:
        _run(name, [SVJ], **kwargs)
    assert all(w in str(info.value) for w in words), str(info.value)


@pytest.mark.slow
def test_wrong_key_in_a_later_problem_file_stops_before_the_first_solve(tmp_path, no_solve):
    """The second problem file's typo is found before the (valid) first one is solved."""
    bad = tmp_path / "typo.toml"
    text = (ROOT / "problems" / "svj.toml").read_text().replace('"../urdf/svj.urdf"', f'"{ROOT / "urdf" / "svj.urdf"}"')
    bad.write_text(text.replace("[transcription]", "[transcription]\nintervalz = 4", 1))
    for name in SCRIPTS:
        with pytest.raises(UserError) as info:
            _run(name, [SVJ, str(bad)], intervals=4)
        assert f"{bad}: [transcription.intervalz] unknown key" in str(info.value)
        assert "did you mean 'intervals'" in str(info.value)


def test_mesh_convergence_refuses_a_factor_below_1(no_solve):
    with pytest.raises(UserError) as info:
        mesh_convergence([SVJ], 4, TRANSCRIPTIONS, factors=(1, 0), out=lambda line: None)
    assert "[--factors] mesh factors must be whole numbers >= 1" in str(info.value)
