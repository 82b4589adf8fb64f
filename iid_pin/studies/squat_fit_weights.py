"""The squat-to-stand on the moving knee with the muscle paths fitted with the squat's postures weighted
(scripts/squat_fit_weights.py): squatToStand_3dof9musc.osim imported as urdf/squat_to_stand_knee.urdf is made
(--fit-wraps, --coupled-translations joints) but with each fit posture weighted 1 + peak exp(-d²/(2 width²)),
d (rad) its distance in the crossed coordinates to the deep squat (hip, knee, ankle) = (-2, -2, -0.5)
(``corner``) or to the straight line from there to standing (``path``). Needs opensim (the wrap fits)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError

ROOT = Path(__file__).resolve().parents[2]
SQUAT = {"hip_flexion_r": -2.0, "knee_angle_r": -2.0, "ankle_angle_r": -0.5}
MOCO = 0.126110   # Moco on the original .osim, N = 50 (docs/opensim.md)


def weight_function(near: str, peak: float, width: float):
    """weight(posture, crossed coordinates) of the fits."""
    def weight(posture: dict, crossed) -> float:
        names = [c for c in crossed if c in SQUAT]
        x = np.array([posture[c] for c in names])
        a = np.array([SQUAT[c] for c in names])
        target = np.clip(x @ a / (a @ a), 0.0, 1.0) * a if near == "path" else a
        return 1.0 + peak * float(np.exp(-0.5 * np.sum((x - target) ** 2) / width**2))
    return weight


def weighted_fit(near: str = "path", peak: float = 10.0, width: float = 0.3,
                 out_dir: str | Path = "results/squat_fit_weights", out=print):
    """Import the squat model with the fits weighted by weight_function(near, peak, width) into ``out_dir``,
    solve problems/squat_to_stand_knee.toml on it at N = 50 and report (``out``) the objective against
    Moco's and each fit's RMS errors; the Result. UserError on a bad width or peak, before any work."""
    from iid_pin.opensim.importer import import_osim, urdf_text
    from iid_pin.problem.spec import load_problem
    from iid_pin.solve.driver import solve_problem

    if width <= 0 or peak < 0:
        raise UserError("width must be > 0 and peak >= 0", key="--width/--peak")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    imported = import_osim(ROOT / "urdf" / "sources" / "squatToStand_3dof9musc.osim", fit_wraps=True,
                           coupled_translations="joints", fit_weight=weight_function(near, peak, width))
    urdf = out_dir / f"squat_knee_weighted_{near}.urdf"      # the stem names compiled functions: no dots
    urdf.write_text(urdf_text(imported, urdf))
    problem = out_dir / f"squat_knee_weighted_{near}.toml"
    problem.write_text((ROOT / "problems" / "squat_to_stand_knee.toml").read_text()
                       .replace('urdf = "../urdf/squat_to_stand_knee.urdf"', f'urdf = "{urdf.resolve()}"'))
    result, _ = solve_problem(load_problem(problem, intervals=50), out=None)
    out(f"{near}, peak {peak:g}, width {width:g} rad: objective {result.solve.objective:.6f} "
        f"({100 * (result.solve.objective - MOCO) / MOCO:+.2f} % against Moco's {MOCO}), {result.solve.iterations} iterations, "
        f"{result.status}")
    for subject, text in imported.approximations:
        if "fixed-point path" in text:
            out(f"  {subject}: {text.split(': ', 1)[1]}")
    return result
