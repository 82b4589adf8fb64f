#!/usr/bin/env python3
"""The squat-to-stand on the moving knee with the muscle paths fitted with the squat's postures weighted:
`python scripts/squat_fit_weights.py [--near corner|path] [--peak 10] [--width 0.3] [-o DIR]`.

Imports squatToStand_3dof9musc.osim as urdf/squat_to_stand_knee.urdf is made (--fit-wraps, --coupled-translations
joints) but with each fit posture weighted 1 + peak exp(-d²/(2 width²)), d (rad) its distance in the crossed
coordinates to the deep squat (hip, knee, ankle) = (-2, -2, -0.5) (``corner``) or to the straight line from
there to standing (``path``), solves problems/squat_to_stand_knee.toml on it at N = 50 and prints the
objective against Moco's 0.126110 and each fit's (unweighted) RMS errors. Needs opensim (the wrap fits).
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError

ROOT = Path(__file__).resolve().parents[1]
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


def main(args) -> None:
    from iid_pin.opensim.importer import import_osim, urdf_text
    from iid_pin.solve.driver import solve_problem
    from iid_pin.problem.spec import load_problem

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    imported = import_osim(ROOT / "urdf" / "sources" / "squatToStand_3dof9musc.osim", fit_wraps=True,
                           coupled_translations="joints", fit_weight=weight_function(args.near, args.peak, args.width))
    urdf = out / f"squat_knee_weighted_{args.near}.urdf"      # the stem names compiled functions: no dots
    urdf.write_text(urdf_text(imported, urdf))
    problem = out / f"squat_knee_weighted_{args.near}.toml"
    problem.write_text((ROOT / "problems" / "squat_to_stand_knee.toml").read_text()
                       .replace('urdf = "../urdf/squat_to_stand_knee.urdf"', f'urdf = "{urdf.resolve()}"'))
    result, _ = solve_problem(load_problem(problem, intervals=50), out=None)
    print(f"{args.near}, peak {args.peak:g}, width {args.width:g} rad: objective {result.solve.objective:.6f} "
          f"({100 * (result.solve.objective - MOCO) / MOCO:+.2f} % against Moco's {MOCO}), "
          f"{result.solve.iterations} iterations, "
          f"{result.status}")
    for subject, text in imported.approximations:
        if "fixed-point path" in text:
            print(f"  {subject}: {text.split(': ', 1)[1]}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--near", choices=["corner", "path"], default="path")
    parser.add_argument("--peak", type=float, default=10.0)
    parser.add_argument("--width", type=float, default=0.3, help="rad")
    parser.add_argument("-o", "--out", default="results/squat_fit_weights")
    arguments = parser.parse_args()
    try:
        if arguments.width <= 0 or arguments.peak < 0:
            raise UserError("width must be > 0 and peak >= 0", key="--width/--peak")
        main(arguments)
    except UserError as exc:
        print(f"squat_fit_weights: error: {exc}", file=sys.stderr)
        sys.exit(2)
