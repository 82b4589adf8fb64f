#!/usr/bin/env python3
"""Per-iteration cost of the fine solve alone (the coarse warm start excluded), at several meshes:
`python scripts/per_iteration.py problems/svj.toml -N 50 100 200 400 [--set KEY=VALUE]`. Prints wall and
process CPU per IPOPT iteration and the least-squares exponent of ms/iteration over N (docs/formulation.md,
Solver)."""

import argparse
import os
import time

import numpy as np

from iid_pin.problem.build import build_problem
from iid_pin.problem.solve import PreparedProblem, coarse_guess
from iid_pin.problem.spec import load_problem


def fine_solve_cost(problem, intervals: int, overrides=()) -> dict:
    """Solve ``problem`` at ``intervals`` from its coarse warm start; time the fine IPOPT run only."""
    spec = load_problem(problem, intervals=intervals, overrides=list(overrides))
    _, guess = coarse_guess(spec)
    built = build_problem(spec, guess=guess)
    prepared = PreparedProblem(built)
    cpu, wall = time.process_time(), time.perf_counter()
    result = prepared.solve(warm_start=built.x0 if guess is not None else None)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    iterations = max(result.iterations, 1)
    return {"N": intervals, "variables": built.nlp["x"].shape[0], "iterations": result.iterations,
            "wall_ms": 1e3 * wall / iterations, "cpu_ms": 1e3 * cpu / iterations, "objective": result.objective,
            "status": result.status, "load": os.getloadavg()[0]}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("problem")
    parser.add_argument("-N", "--intervals", type=int, nargs="+", default=[50, 100, 200, 400])
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="problem-file override")
    args = parser.parse_args()
    rows = []
    print(f"{'N':>5} {'vars':>6} {'iter':>5} {'ms/iter':>8} {'cpu ms':>7} {'objective':>11} {'load':>5} status")
    for n in args.intervals:
        row = fine_solve_cost(args.problem, n, args.set)
        rows.append(row)
        print(f"{n:>5} {row['variables']:>6} {row['iterations']:>5} {row['wall_ms']:>8.1f} {row['cpu_ms']:>7.1f} "
              f"{row['objective']:>11.6f} {row['load']:>5.1f} {row['status']}", flush=True)
    if len(rows) > 1:
        slope = np.polyfit(np.log([r["N"] for r in rows]), np.log([r["wall_ms"] for r in rows]), 1)[0]
        print(f"exponent of ms/iteration over N: {slope:.2f}")
