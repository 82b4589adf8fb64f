"""The human-likeness targets of the three studies (issue 23, item 4), measured for sets of ``--set`` overrides:
the squat jump's take-off knee and ankle angles and its vertical ground force against the bundled jump, the
pedal angle and pedal forces by crank angle, the crank-rotation speed's maxima, and the solve time.

Each variant (a name and overrides applied to every study) is solved on every case; the rows are printed as a
table, one column per variant (``python scripts/human_likeness.py --help``)."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
JUMP_REFERENCE = "gidiel-machado/single-sj"
G = 9.81


@dataclass(frozen=True)
class Case:
    """One problem to solve: a study, its file and the case's own overrides."""

    name: str
    study: str            # "jump", "pedaling" or "crank"
    problem: str
    overrides: tuple = ()


CASES = (
    Case("svj", "jump", "problems/svj.toml"),
    Case("svja", "jump", "problems/svja.toml"),
    Case("pedaling 90 rpm 250 W", "pedaling", "problems/pedaling.toml",
         ("parameters.cadence.value=90.0", "parameters.power.value=250.0")),
    Case("pedaling 60 rpm 150 W", "pedaling", "problems/pedaling.toml",
         ("parameters.cadence.value=60.0", "parameters.power.value=150.0")),
    Case("pedaling LP (bundled)", "pedaling", "problems/pedaling.toml"),
    Case("crank rotation A", "crank", "problems/crank_rotation.toml", ("constraint.crank_rotation.start=A",)),
)

# Passive joint moments per study: the jumpers lump both legs into one (twice the leg joints' moment), the
# cyclist has each leg's own joints (the element's default: every joint with published coefficients); no
# source gives arm coefficients, so the crank rotation has none.
PASSIVE_JOINTS = {
    "jump": ("forces.passive.element=passive_joint",
             "forces.passive.joints={ ankle_angle = { scale = 2.0 }, knee_angle = { scale = 2.0 }, "
             "hip_flexion = { scale = 2.0 }, lumbar_extension = {} }"),
    "pedaling": ("forces.passive.element=passive_joint",),
    "crank": (),
}
PASSIVE_FIBER = ("forces.muscles.passive_fiber_force=true",)

VARIANTS = {
    "baseline": {},
    "passive joints": PASSIVE_JOINTS,
    "passive fibre": {s: PASSIVE_FIBER for s in PASSIVE_JOINTS},
    "both": {s: PASSIVE_JOINTS[s] + PASSIVE_FIBER for s in PASSIVE_JOINTS},
}


def solve_case(case: Case, overrides=(), intervals: int | None = None, out=None):
    """Solve one case with extra overrides; returns (Result, BuiltProblem)."""
    from iid_pin.problem.spec import load_problem
    from iid_pin.solve.driver import solve_problem

    spec = load_problem(ROOT / case.problem, intervals=intervals, overrides=[*case.overrides, *overrides])
    return solve_problem(spec, out=out)


def jump_rows(result) -> dict:
    """Knee and ankle angle at take-off (deg, OpenSim signs) and the vertical ground force against the bundled
    jump: r², and the peak's difference (%)."""
    from iid_pin.validation.align import parse_alignment
    from iid_pin.validation.quantities import result_trial
    from iid_pin.validation.references import load_reference
    from iid_pin.validation.report import build_report

    names = list(result.motion.joint_names)
    rows = {"knee at take-off (deg)": math.degrees(result.motion.q[-1, names.index("knee_angle")]),
            "ankle at take-off (deg)": math.degrees(result.motion.q[-1, names.index("ankle_angle")])}
    predicted = result_trial(result, "prediction")
    reference = load_reference(JUMP_REFERENCE)
    grf = build_report(predicted, [reference], parse_alignment("takeoff"), ["grf"], None, 501)[0]
    rows["GRF r2 vs bundled jump"] = grf.metrics["r2"]
    rows["GRF peak (BW)"] = float(np.max(grf.predicted)) / G
    rows["GRF peak vs bundled (%)"] = 100.0 * (float(np.max(grf.predicted)) / float(np.max(grf.mean)) - 1.0)
    return rows


def pedaling_rows(result) -> dict:
    """Right pedal: angle range, most toe-down and most heel-down (deg, toe down > 0); mean fore-aft foot force
    on the pedal over the top (330-30°) and the bottom (150-210°), N, > 0 forward; the effective share of the
    resultant pedal force over the downstroke (0-180°): ∫F_tangential / ∫|F|."""
    out = result.outputs.values
    angle = np.asarray(out["crank_angle"]) % 360.0
    pedal = np.asarray(out["pedal_angle"])[:, 0]
    normal, tangential = (np.asarray(out[k])[:, 0] for k in ("pedal_force_normal", "pedal_force_tangential"))
    theta = np.radians(angle)
    fore_aft = normal * np.sin(theta) + tangential * np.cos(theta)   # radial (sin, cos), forward (cos, -sin) in x, z
    top = (angle >= 330.0) | (angle <= 30.0)
    bottom = (angle >= 150.0) & (angle <= 210.0)
    down = (angle > 0.0) & (angle < 180.0)
    return {"pedal-angle range (deg)": float(np.ptp(pedal)), "max toe-down (deg)": float(np.max(pedal)),
            "min (heel-down < 0) (deg)": float(np.min(pedal)),
            "fore-aft force over top (N)": float(np.mean(fore_aft[top])),
            "fore-aft force over bottom (N)": float(np.mean(fore_aft[bottom])),
            "effective fraction downstroke":
                float(np.sum(tangential[down]) / np.sum(np.hypot(normal, tangential)[down]))}


def crank_rows(result) -> dict:
    """Number of crank (handle) speed maxima: one for a bell."""
    return {"crank speed maxima": result.summary.values["handle_speed_peaks"]}


ROWS = {"jump": jump_rows, "pedaling": pedaling_rows, "crank": crank_rows}


def measure(case: Case, overrides=(), intervals: int | None = None, out=None) -> dict:
    """The case's target rows, with solve time, iterations, objective and convergence."""
    result, _ = solve_case(case, overrides, intervals, out)
    rows = {"converged": bool(result.converged), "objective": float(result.solve.objective),
            "iterations": int(result.solve.iterations), "solve time (s)": float(result.solve.wall_time)}
    if result.converged or case.study != "crank":
        try:
            rows.update(ROWS[case.study](result))
        except (KeyError, ValueError) as exc:
            rows["rows failed"] = str(exc)
    return rows


def run(case_names=None, variant_names=None, intervals=None, log=None, out=sys.stdout) -> dict:
    """Measure every chosen case under every chosen variant; print and return {case: {variant: rows}}."""
    cases = [c for c in CASES if not case_names or c.name in case_names or c.study in case_names]
    variants = [v for v in VARIANTS if not variant_names or v in variant_names]
    table = {}
    for case in cases:
        table[case.name] = {}
        for variant in variants:
            overrides = VARIANTS[variant].get(case.study, ())
            if variant != "baseline" and not overrides:
                table[case.name][variant] = {"(same as baseline)": True}
                continue
            rows = measure(case, overrides, intervals, log)
            table[case.name][variant] = rows
            print(f"{case.name} / {variant}: " + ", ".join(f"{k} {_fmt(v)}" for k, v in rows.items()),
                  file=out, flush=True)
    print(format_table(table), file=out)
    return table


def _fmt(value) -> str:
    if isinstance(value, bool):
        return "yes" if value else "NO"
    if isinstance(value, float):
        return f"{value:.4g}" if abs(value) < 1e4 else f"{value:.3e}"
    return str(value)


def format_table(table: dict) -> str:
    """Markdown: per case, one row per quantity and one column per variant."""
    lines = []
    for case, by_variant in table.items():
        variants = list(by_variant)
        keys = []
        for rows in by_variant.values():
            keys += [k for k in rows if k not in keys]
        lines += [f"\n**{case}**\n", "| quantity | " + " | ".join(variants) + " |",
                  "|---|" + "---|" * len(variants)]
        for key in keys:
            lines.append(f"| {key} | " + " | ".join(_fmt(by_variant[v].get(key, "")) for v in variants) + " |")
    return "\n".join(lines)
