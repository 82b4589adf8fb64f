"""The benchmark command: several mesh sizes in one run, problem-file overrides applied to every solve."""

from pathlib import Path

import pytest

from iid_pin.bench import mesh_convergence, run_benchmark
from iid_pin.cli import main
from iid_pin.problem.solve import solve_problem
from iid_pin.problem.spec import load_problem

ROOT = Path(__file__).resolve().parents[1]
SVJ = str(ROOT / "problems" / "svj.toml")


def test_bench_rows_per_size_with_overrides():
    lines = []
    rows = run_benchmark([SVJ], [4, 6], ["trapezoidal"], out=lines.append,
                         overrides=["forces.muscles.activation=bound"])
    assert [r["intervals"] for r in rows] == [4, 6]
    assert len(lines) == 3 and all(r["iterations"] > 0 for r in rows)
    dynamics = run_benchmark([SVJ], 4, ["trapezoidal"], out=lambda line: None)
    # activation dynamics add activation, excitation and rate variables per point: 3 x 12 muscles x 5 points
    assert dynamics[0]["variables"] - rows[0]["variables"] == (3 - 1) * 12 * 5


def test_bench_bad_override_exits_2(capsys):
    assert main(["bench", SVJ, "--intervals", "4", "--set", "forces.muscles.activatio=bound"]) == 2
    assert "did you mean 'activation'" in capsys.readouterr().err


def test_mesh_convergence_changes_are_against_the_previous_mesh():
    lines = []
    rows = mesh_convergence([SVJ], 4, ["trapezoidal"], factors=(1, 2), overrides=["forces.muscles.activation=bound"],
                            out=lines.append)
    assert [r["intervals"] for r in rows] == [4, 8] and len(lines) == 4
    change = 100 * (rows[1]["jump_height"] / rows[0]["jump_height"] - 1)
    assert f"| {change:+.1f} |" in lines[3] and f"| {rows[1]['knee_takeoff_deg']:.1f} |" in lines[3]
    assert -90 < rows[1]["knee_takeoff_deg"] < 0


def test_fine_solve_row_counts_the_fine_mesh_alone():
    """solve_problem reports coarse + fine iterations; fine_solve_row the fine IPOPT run only, same optimum."""
    from iid_pin.bench import fine_solve_row
    from iid_pin.problem.solve import coarse_guess

    problem, sets = ROOT / "problems" / "svj.toml", ["forces.muscles.activation=bound", "solver.scaling=none"]
    row = fine_solve_row(problem, 24, sets)
    spec = load_problem(problem, intervals=24, overrides=sets)
    coarse, _ = coarse_guess(spec)
    total, _ = solve_problem(spec)
    assert row["status"] == "Solve_Succeeded" and coarse.converged
    assert row["iterations"] == total.iterations - coarse.iterations
    assert row["objective"] == pytest.approx(total.objective, rel=1e-9)
    assert row["wall_ms"] > 0 and row["variables"] > 0
