"""Solve Moco's squat-to-stand, or evaluate a trajectory by its goal: ``python -m iid_pin.studies.moco.run REQUEST.json``.

The request (JSON): {"task": "solve" | "evaluate", "model": .osim path, "activation_dynamics": bool,
"mesh_intervals": N, "threads": n, "out": result JSON path, "solution": .sto path to write (solve),
"states": .sto, "controls": .sto (evaluate; solve: optional, the initial guess instead of Moco's)}. Writes
{"task", "objective", "iterations", "wall_time", "status", "success", "version"} to ``out``. Moco's own
log goes to this process's stdout.

Evaluating: Moco's initial guess of the same problem with the trajectory's states and controls written
over it (its multipliers left at the guess's), solved with zero IPOPT iterations, so the objective is
Moco's goal on Moco's mesh at that point. IPOPT first pushes the point off its bounds (bound_push,
bound_frac); an ``ipopt.opt`` in the working directory sets both to 1e-10 so the point is kept.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

from iid_pin.studies.moco.squat_study import muscle_driven_model, squat_study

IPOPT_KEEP_POINT = "bound_push 1e-10\nbound_frac 1e-10\n"


def _guess_from(solver, states_file: str, controls_file: str):
    """Moco's bounds guess with the named columns of our states and controls tables written over it."""
    import opensim as osim

    guess = solver.createGuess("bounds")
    for file, setter, names in ((states_file, guess.setState, guess.getStateNames()),
                                (controls_file, guess.setControl, guess.getControlNames())):
        table = osim.TimeSeriesTable(file)
        times = list(table.getIndependentColumn())
        if len(times) != guess.getNumTimes():
            raise ValueError(f"{file}: {len(times)} times, Moco's mesh has {guess.getNumTimes()}")
        guess.setTime(osim.Vector(times))
        labels = set(table.getColumnLabels())
        for name in names:
            if name in labels:
                column = table.getDependentColumn(name)
                setter(name, osim.Vector([column[i] for i in range(column.size())]))
    return guess


def run(request: dict) -> dict:
    import opensim as osim

    osim.Logger.removeFileSink()
    model = muscle_driven_model(request["model"], request["activation_dynamics"])
    study, solver = squat_study(model, request.get("mesh_intervals", 50), request.get("threads", 2))
    if request["task"] == "evaluate":
        solver.set_optim_max_iterations(0)
    if request["task"] == "evaluate" or request.get("states"):
        solver.setGuess(_guess_from(solver, request["states"], request["controls"]))
    started = time.perf_counter()
    solution = study.solve()
    wall = time.perf_counter() - started
    success = solution.success()
    if solution.isSealed():
        solution.unseal()
    if request.get("solution"):
        solution.write(request["solution"])
    return {"task": request["task"], "objective": solution.getObjective(), "iterations": solution.getNumIterations(),
            "wall_time": wall, "status": solution.getStatus(), "success": bool(success), "version": osim.GetVersion()}


def main(path: str) -> None:
    request = json.loads(Path(path).read_text())
    workdir = tempfile.mkdtemp(prefix="iid_pin_moco_") if request["task"] == "evaluate" else None
    if workdir:
        Path(workdir, "ipopt.opt").write_text(IPOPT_KEEP_POINT)
        os.chdir(workdir)
    out = run(request)
    target = Path(request["out"])
    temp = target.with_name(target.name + f".tmp-{os.getpid()}")
    temp.write_text(json.dumps(out) + "\n")
    os.replace(temp, target)


if __name__ == "__main__":
    main(sys.argv[1])
