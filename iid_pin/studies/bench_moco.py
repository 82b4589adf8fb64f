"""Benchmark against OpenSim Moco on Moco's predictive squat-to-stand, both variants (docs/opensim.md).

Per variant and mesh: iid_pin solves its problem file (problems/squat_to_stand*.toml) in this process, its
solution is exported (``iid-pin export --opensim``) and evaluated by Moco's goal on Moco's mesh, then Moco
solves its own problem (iid_pin/studies/moco/squat_study.py) in a subprocess (the opensim wheel's CasADi cannot
share a process with ours). One after the other on the same machine, so both see the same load.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from iid_pin.base.errors import UserError

ROOT = Path(__file__).resolve().parents[2]
OSIM = ROOT / "urdf" / "sources" / "squatToStand_3dof9musc.osim"
URDF = ROOT / "urdf" / "squat_to_stand.urdf"
OUR_MODEL = "Moco, our model"   # the tool of Moco's row on the .osim made like ours
VARIANTS = {   # name -> (problem file, Moco's activation dynamics, tag of our files)
    "activation dynamics": ("problems/squat_to_stand.toml", True, "dynamics"),
    "activations as controls": ("problems/squat_to_stand_activations.toml", False, "activations"),
    # ours with the knee translating as OpenSim's (urdf/squat_to_stand_knee.urdf); Moco's the same solve as above
    "activation dynamics, moving knee": ("problems/squat_to_stand_knee.toml", True, "knee"),
    "activation dynamics, moving knee and patella": ("problems/squat_to_stand_knee_patella.toml", True, "patella"),
}


@dataclass
class Row:
    """One tool's solve of one variant at one mesh."""

    variant: str
    mesh: int
    tool: str
    wall_time: float            # the whole solve: iid_pin's build of the NLP (compile cache warm) and IPOPT
    iterations: int
    objective: float            # by the tool's own evaluation
    moco_objective: float       # by Moco's goal (Moco's own solve: the same number)
    status: str
    ipopt_time: float = float("nan")   # iid_pin: the IPOPT solves alone (no build)


def moco(request: dict, workdir: Path, name: str, timeout: float) -> dict:
    """Run iid_pin.studies.moco.run on ``request`` in a subprocess (log in ``workdir/name.log``); its JSON answer."""
    out = workdir / f"{name}.json"
    request = {**request, "out": str(out)}
    (workdir / f"{name}_request.json").write_text(json.dumps(request, indent=1))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)}
    with open(workdir / f"{name}.log", "w") as log:
        proc = subprocess.run([sys.executable, "-m", "iid_pin.studies.moco.run", str(workdir / f"{name}_request.json")],
                              stdout=log, stderr=subprocess.STDOUT, env=env, timeout=timeout)
    if proc.returncode != 0 or not out.is_file():
        raise UserError(f"Moco failed (exit {proc.returncode}); see its log", file=str(workdir / f"{name}.log"))
    return json.loads(out.read_text())


def ours(problem: str, mesh: int, workdir: Path, name: str) -> tuple[Row, Path]:
    """Solve our problem file at ``mesh`` intervals (a warm compile cache: a first build compiles), write the
    result and its OpenSim states/controls; (row without Moco's evaluation, folder of the .sto files)."""
    from iid_pin.export.command import export_opensim
    from iid_pin.io.hdf5 import write_result
    from iid_pin.solve.driver import solve_problem
    from iid_pin.problem.spec import load_problem

    spec = load_problem(ROOT / problem, intervals=mesh)
    solve_problem(load_problem(ROOT / problem, intervals=4), out=None, warm_start=False)   # fills the compile cache
    started = time.perf_counter()
    result, _ = solve_problem(spec, out=None)
    wall = time.perf_counter() - started
    h5 = workdir / f"{name}.h5"
    write_result(h5, result)
    export_opensim(h5, workdir / name)
    return Row("", mesh, "iid_pin", wall, result.solve.iterations, result.solve.objective, float("nan"), result.status,
               result.solve.wall_time), workdir / name / name


def like_ours(workdir: Path, urdf: Path = URDF) -> Path:
    """The .osim made like our model ``urdf`` (iid_pin/studies/moco/our_paths.py), in ``workdir``: our muscle paths, a
    body our URDF fixes on another (the patella) moved there, and our pin knee where the URDF has one (no
    couplers: the .osim's knee splines rewritten to it), else the .osim's own knee."""
    from iid_pin.model.loading import load_human
    from iid_pin.studies.moco.our_paths import hosted, write_osim_with_our_paths

    pin_knee = not load_human(urdf).couplers
    name = "squat_like_iid_pin.osim" if urdf == URDF else f"like_{Path(urdf).stem}.osim"
    return write_osim_with_our_paths(OSIM, urdf, workdir / name, hosted(urdf, "patella_r"), ("knee_r",) if pin_knee else ())


def _moco_row(tool: str, variant: str, mesh: int, request: dict, workdir: Path, name: str, moco_solve: str,
              timeout: float, out) -> Row | None:
    """Moco's row of one solve: solved, or with ``moco_solve == "reuse"`` read from ``workdir/name.json``
    (None when that is not there: a long solve is never started by "reuse")."""
    previous = workdir / f"{name}.json"
    if moco_solve == "reuse":
        if not previous.is_file():
            out(f"{tool}, {variant}, N = {mesh}: no previous solve ({previous}); left out (--moco solve runs it)")
            return None
        solved = json.loads(previous.read_text())
    else:
        out(f"{tool}, {variant}, N = {mesh}: solving (log: {workdir / f'{name}.log'}) ...")
        solved = moco({**request, "task": "solve", "solution": str(workdir / f"{name}_solution.sto")},
                      workdir, name, timeout)
    out(f"  {tool}: {solved['objective']:.6f}, {solved['iterations']} iterations, {solved['wall_time']:.1f} s")
    return Row(variant, mesh, tool, solved["wall_time"], solved["iterations"], solved["objective"],
               solved["objective"], solved["status"])


def run_variant(variant: str, mesh: int, workdir: Path, threads: int = 2, moco_solve: str = "solve",
                timeout: float = 4 * 3600.0, out=print, on_our_model: bool = False) -> list[Row]:
    """Moco's row (if any), iid_pin's, and with ``on_our_model`` Moco's on the .osim made like ours, of one
    variant at one mesh. ``moco_solve``: "solve"; "reuse" (Moco's solves from a previous run in ``workdir``,
    their JSON; a solve not found there is left out); "skip" (iid_pin's row only)."""
    problem, dynamics, ours_tag = VARIANTS[variant]
    tag = ("dynamics" if dynamics else "activations") + f"_{mesh}"
    base = {"model": str(OSIM), "activation_dynamics": dynamics, "mesh_intervals": mesh, "threads": threads}
    row, stem = ours(problem, mesh, workdir, f"iid_pin_{ours_tag}_{mesh}")
    row.variant = variant
    out(f"iid_pin {variant}, N = {mesh}: {row.objective:.6f}, {row.iterations} iterations, {row.wall_time:.2f} s")
    evaluated = moco({**base, "task": "evaluate", "states": f"{stem}_states.sto", "controls": f"{stem}_controls.sto"},
                     workdir, f"moco_evaluates_iid_pin_{ours_tag}_{mesh}", timeout)
    row.moco_objective = evaluated["objective"]
    out(f"  Moco's goal on it: {row.moco_objective:.6f}")
    if moco_solve == "skip":
        return [row]
    version = evaluated["version"].split("-")[0]
    rows = [_moco_row(f"Moco {version}", variant, mesh, base, workdir, f"moco_{tag}", moco_solve, timeout, out), row]
    if on_our_model:
        from iid_pin.problem.spec import load_problem

        urdf = load_problem(ROOT / problem).urdf
        prefix = "" if urdf == URDF else f"{ours_tag}_"
        rows.append(_moco_row(OUR_MODEL, variant, mesh, {**base, "model": str(like_ours(workdir, urdf))}, workdir,
                              f"moco_like_iid_pin_{prefix}{tag}", moco_solve, timeout, out))
    return [r for r in rows if r is not None]


def _gap(row: Row, reference: Row | None) -> tuple[str, str]:
    """(objective by Moco's goal against the reference's, speed-up) of iid_pin's row."""
    if reference is None:
        return "", ""
    return (f"{100 * (row.moco_objective - reference.objective) / reference.objective:+.2f} %",
            f"{reference.wall_time / row.wall_time:.0f}x")


def table(rows: list[Row]) -> str:
    """The Markdown table: per variant and mesh Moco's row, iid_pin's with its gap and speed-up against it, and
    Moco's on our model with iid_pin's gap and speed-up against that ("iid_pin ...")."""
    lines = ["| variant | N | tool | wall s | of it IPOPT s | iterations | objective (own) | objective (Moco's goal) | "
             "vs Moco | speed-up | status |", "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    moco = {(r.variant, r.mesh): r for r in rows if r.tool.startswith("Moco") and r.tool != OUR_MODEL}
    mine = {(r.variant, r.mesh): r for r in rows if not r.tool.startswith("Moco")}
    for r in rows:
        key = (r.variant, r.mesh)
        if r.tool == OUR_MODEL:
            gap, speed = ("", "") if key not in mine else _gap(mine[key], r)
            gap = gap and f"iid_pin {gap}"
        elif r.tool.startswith("Moco"):
            gap = speed = ""
        else:
            gap, speed = _gap(r, moco.get(key))
        wall = f"{r.wall_time:.1f}" if r.wall_time >= 10 else f"{r.wall_time:.2f}"
        ipopt = "" if r.ipopt_time != r.ipopt_time else f"{r.ipopt_time:.2f}"
        lines.append(f"| {r.variant} | {r.mesh} | {r.tool} | {wall} | {ipopt} | {r.iterations} | {r.objective:.6f} | "
                     f"{r.moco_objective:.6f} | {gap} | {speed} | {r.status} |")
    return "\n".join(lines)


#: the variants by their short names (scripts/bench_moco.py --variant)
SHORT_NAMES = {"dynamics": "activation dynamics", "activations": "activations as controls",
            "knee": "activation dynamics, moving knee", "patella": "activation dynamics, moving knee and patella"}


def run_bench(variants=("dynamics", "activations"), meshes=(50,), out_dir: str | Path = "results/bench_moco",
              threads: int = 2, moco_solve: str = "solve", on_our_model: bool = False, out=print) -> list[Row]:
    """run_variant for every variant (SHORT_NAMES) and mesh, one after the other, results and logs in
    ``out_dir``; UserError before any solve when opensim is missing or a mesh is below 2."""
    import importlib.util

    if importlib.util.find_spec("opensim") is None:
        raise UserError("needs opensim (pip install opensim)")
    if any(n < 2 for n in meshes):
        raise UserError("must be >= 2", key="--mesh")
    unknown = [v for v in variants if v not in SHORT_NAMES]
    if unknown:
        raise UserError(f"unknown variant {unknown[0]!r} (choose {', '.join(SHORT_NAMES)})", key="--variant")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [row for variant in variants for mesh in meshes
            for row in run_variant(SHORT_NAMES[variant], mesh, out_dir.resolve(), threads, moco_solve, out=out,
                                   on_our_model=on_our_model)]


def machine_load() -> str:
    """The load averages and core count, for the table's footnote."""
    one, five, fifteen = os.getloadavg()
    return f"load: {one:.2f} {five:.2f} {fifteen:.2f} (1, 5, 15 min), {os.cpu_count()} cores"
