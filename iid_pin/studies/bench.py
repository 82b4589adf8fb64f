"""Benchmark: solve the jump problems under each transcription and print size, iterations and times."""

import itertools
import math
import os
import time
from pathlib import Path

from iid_pin.base.errors import UserError
from iid_pin.problem.build import build_problem
from iid_pin.solve.driver import PreparedProblem, coarse_guess, solve_problem
from iid_pin.problem.spec import load_problem

DEFAULT_PROBLEMS = ("problems/svj.toml", "problems/svja.toml")


def solve_row(problem, method: str, intervals: int, overrides=()) -> dict:
    """Solve one problem file with one transcription at ``intervals``; its sizes, iterations, times and
    headline numbers (NaN where the problem has no such number)."""
    spec = load_problem(problem, intervals=intervals, method=method, overrides=list(overrides))
    started = time.perf_counter()
    result, prepared = solve_problem(spec, out=None)
    built = prepared.built
    total = time.perf_counter() - started
    names, solve = list(result.motion.joint_names), result.solve
    knee = math.degrees(result.motion.q[-1, names.index("knee_angle")]) if "knee_angle" in names else float("nan")
    return {
        "problem": Path(problem).stem, "transcription": method, "intervals": intervals,
        "variables": built.nlp["x"].shape[0], "constraints": built.nlp["g"].shape[0],
        "iterations": solve.iterations, "solve_time": solve.wall_time, "build_time": total - solve.wall_time,
        "ms_per_iteration": 1e3 * solve.wall_time / max(solve.iterations, 1), "objective": solve.objective,
        "push_off_time": result.summary.values.get("push_off_time", float("nan")),
        "jump_height": result.summary.values.get("jump_height", float("nan")), "knee_takeoff_deg": knee,
        "status": result.status,
    }


def fine_solve_row(problem, intervals: int, overrides=()) -> dict:
    """Per-iteration cost of one problem's fine solve alone: solved at ``intervals`` from its coarse warm start
    (as ``solve_problem`` does), with the IPOPT run of the fine mesh timed by itself (wall and process CPU)."""
    spec = load_problem(problem, intervals=intervals, overrides=list(overrides))
    _, guess = coarse_guess(spec)
    built = build_problem(spec, guess=guess)
    prepared = PreparedProblem(built)
    cpu = time.process_time()
    result = prepared.solve(warm_start=built.x0 if guess is not None else None)
    cpu = time.process_time() - cpu
    iterations = max(result.solve.iterations, 1)
    return {"N": intervals, "variables": built.nlp["x"].shape[0], "iterations": result.solve.iterations,
            "wall_ms": 1e3 * result.solve.wall_time / iterations, "cpu_ms": 1e3 * cpu / iterations,
            "objective": result.solve.objective, "status": result.status, "load": os.getloadavg()[0]}


def check_runs(problems, transcriptions, sizes, overrides=()) -> None:
    """Load every problem × transcription × mesh size a run will solve, so that a bad problem file,
    override, transcription or size fails (UserError) before the first solve, not hours into the run."""
    for problem, method, intervals in itertools.product(problems, transcriptions, sizes):
        load_problem(problem, intervals=intervals, method=method, overrides=list(overrides))


def run_benchmark(problems=None, intervals=50, transcriptions=("trapezoidal", "hermite_simpson", "bspline"),
                  out=print, overrides=()) -> list[dict]:
    """Solve each problem × transcription once per mesh size in ``intervals`` (an int or a list; with the
    problem-file ``overrides``); print and return one row per solve. ms/iter over several sizes is the
    per-iteration scaling of docs/formulation.md, Solver."""
    sizes = [intervals] if isinstance(intervals, int) else list(intervals)
    problems = problems or DEFAULT_PROBLEMS
    check_runs(problems, transcriptions, sizes, overrides)
    rows = []
    header = (f"{'problem':<8} {'transcription':<16} {'N':>4} {'vars':>6} {'cons':>6} {'iter':>5} "
              f"{'build s':>8} {'solve s':>8} {'ms/iter':>8} {'objective':>10} {'T s':>6} {'h m':>6} status")
    out(header)
    for problem, method, intervals in itertools.product(problems, transcriptions, sizes):
        row = solve_row(problem, method, intervals, overrides)
        rows.append(row)
        out(f"{row['problem']:<8} {method:<16} {intervals:>4} {row['variables']:>6} {row['constraints']:>6} "
            f"{row['iterations']:>5} {row['build_time']:>8.2f} {row['solve_time']:>8.2f} "
            f"{row['ms_per_iteration']:>8.1f} {row['objective']:>10.5f} {row['push_off_time']:>6.3f} "
            f"{row['jump_height']:>6.3f} {row['status']}")
    return rows


def mesh_convergence(problems=None, intervals: int = 50, transcriptions=("trapezoidal", "hermite_simpson", "bspline"),
                     factors=(1, 2, 4), overrides=(), out=print) -> list[dict]:
    """Solve each problem × transcription at N·factor intervals and print a Markdown table of the headline
    numbers with their change against the previous mesh (the mesh-dependence check of docs/mesh_convergence.md)."""
    if any(factor < 1 for factor in factors):
        raise UserError(f"mesh factors must be whole numbers >= 1, got {list(factors)}", key="--factors")
    problems = problems or DEFAULT_PROBLEMS
    check_runs(problems, transcriptions, [intervals * factor for factor in factors], overrides)
    rows = []
    out("| problem | transcription | N | iterations | solve s | jump height m | Δ % | push-off s | Δ % "
        "| knee at take-off ° | status |")
    out("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for problem, method in itertools.product(problems, transcriptions):
        previous = None
        for factor in factors:
            row = solve_row(problem, method, intervals * factor, overrides)
            current = (row["jump_height"], row["push_off_time"])
            change = ("", "") if previous is None else tuple(f"{100 * (x / p - 1):+.1f}" for x, p in zip(current, previous))
            previous = current
            rows.append(row)
            out(f"| {row['problem']} | {method} | {row['intervals']} | {row['iterations']} | {row['solve_time']:.1f} "
                f"| {current[0]:.4f} | {change[0]} | {current[1]:.4f} | {change[1]} | {row['knee_takeoff_deg']:.1f} "
                f"| {row['status']} |")
    return rows


def per_iteration(problem, intervals=(50, 100, 200, 400), overrides=(), out=print) -> list[dict]:
    """The fine solve's cost per IPOPT iteration (fine_solve_row) at each mesh, a table through ``out``, and the
    least-squares exponent of ms/iteration over N when there are several meshes (docs/formulation.md, Solver)."""
    import numpy as np

    rows = []
    out(f"{'N':>5} {'vars':>6} {'iter':>5} {'ms/iter':>8} {'cpu ms':>7} {'objective':>11} {'load':>5} status")
    for n in intervals:
        row = fine_solve_row(problem, n, overrides)
        rows.append(row)
        out(f"{n:>5} {row['variables']:>6} {row['iterations']:>5} {row['wall_ms']:>8.1f} {row['cpu_ms']:>7.1f} "
            f"{row['objective']:>11.6f} {row['load']:>5.1f} {row['status']}")
    if len(rows) > 1:
        slope = np.polyfit(np.log([r["N"] for r in rows]), np.log([r["wall_ms"] for r in rows]), 1)[0]
        out(f"exponent of ms/iteration over N: {slope:.2f}")
    return rows
