"""The seed's jump optimization both ways: Box's Complex method over the joints' B-spline control points
around the inner problem (problems/svj_complex.toml: muscle forces, floor reaction and push-off time for the
given motion), against the single IPOPT NLP of the same B-spline problem (problems/svj.toml, bspline
transcription, 12 control points), and the check that the inner problem at the NLP's control points gives
the NLP's height."""

import time
from dataclasses import dataclass

import numpy as np

from iid_pin.solve.driver import solve_problem
from iid_pin.problem.spec import load_problem
from iid_pin.problem.spline_design import control_names
from iid_pin.studies.compare_complex import SINGLE_MAX_ITER, Side, outer_side, single_nlp
from iid_pin.nlp.criteria import CRITERIA
from iid_pin.solve.inner import build_inner, evaluate
from iid_pin.transcription.bspline import basis_matrices


@dataclass
class JumpComparison:
    """The NLP of svj.toml, the same problem from the Complex's file as one NLP, the inner problem at the
    NLP's control points, and the Complex method; criterion: the jump_height term, −(Y_COM + V_COM²/2g)."""

    nlp: Side
    same_file: Side
    inner_at_nlp: Side
    outer: Side
    bounds: dict                 # design parameter -> (lower, upper)

    @property
    def check_gap(self) -> float:
        """(inner at the NLP's control points − NLP) / |NLP|: 0 up to the solver tolerance."""
        return (self.inner_at_nlp.value - self.nlp.value) / abs(self.nlp.value)

    @property
    def value_gap(self) -> float:
        """(Complex − NLP) / |NLP|: > 0 when the Complex jumps lower."""
        return (self.outer.value - self.nlp.value) / abs(self.nlp.value)

    @property
    def ratio(self) -> float:
        return self.outer.wall_time / self.nlp.wall_time

    def design_gap(self) -> tuple[str, float]:
        """The control point farthest from the NLP's, and how far (rad)."""
        gaps = {n: abs(self.outer.design[n] - self.inner_at_nlp.design[n]) for n in self.bounds}
        worst = max(gaps, key=gaps.get)
        return worst, gaps[worst]


def fitted_design(result, spec) -> dict:
    """The design control points of ``spec``'s coordinates that reproduce ``result``'s joint motion: a
    least-squares fit at its points (exact for a B-spline motion of the same knots), the tied ones from the
    first, clipped into the bounds."""
    tau = result.motion.time / result.motion.time[-1]
    design = {}
    for c in spec.coordinates:
        if c.parameterization != "bspline" or not c.design:
            continue
        basis = basis_matrices(c.control_points, c.order, tau)[0]
        points, *_ = np.linalg.lstsq(basis, result.motion.q[:, result.motion.joint(c.name)], rcond=None)
        for name, value in zip(control_names(c), points):
            design.setdefault(name, float(np.clip(value, *c.bounds)))
    return design


def inner_at(spec, design: dict) -> Side:
    """The inner problem of ``spec`` (cold start) at ``design``."""
    o = spec.outer
    started = time.perf_counter()
    inner = build_inner(spec)
    e = evaluate(inner, o.parameters, np.array([design[n] for n in o.parameters]), None, o.criterion, o.term)
    summary = {} if e.result is None else dict(e.result.summary.values)
    return Side(np.nan if e.value is None else e.value, {n: design[n] for n in o.parameters}, 1, e.iterations,
                time.perf_counter() - started, e.status, summary)


def compare_jump(path, nlp_path, nlp_overrides=(), overrides=(), out=None) -> JumpComparison:
    """``nlp_path`` (with ``nlp_overrides``) as one NLP, ``path`` as one NLP, ``path``'s inner problem at the
    first NLP's control points, and ``path`` through its Complex method (``overrides`` on ``path``)."""
    spec = load_problem(path, overrides=overrides)
    nlp_spec = load_problem(nlp_path, overrides=[*nlp_overrides, f"solver.max_iter={SINGLE_MAX_ITER}"])
    started = time.perf_counter()
    result, _ = solve_problem(nlp_spec)
    o = spec.outer
    nlp = Side(CRITERIA[o.criterion](result, o.term), {}, 1, result.solve.iterations, time.perf_counter() - started,
               result.status, dict(result.summary.values))
    same_file, bounds = single_nlp(path, overrides=overrides)
    check = inner_at(spec, fitted_design(result, spec))
    return JumpComparison(nlp, same_file, check, outer_side(spec, out), bounds)


def jump_table(c: JumpComparison) -> str:
    """A Markdown table of the four solves and the gaps."""
    lines = ["| side | criterion −(Y+V²/2g) m | jump height m | push-off time s | evaluations | iterations | "
             "wall time s | status |", "|---|---|---|---|---|---|---|---|"]
    for label, s in (("single NLP (svj.toml, bspline, 12 control points)", c.nlp),
                     ("single NLP (svj_complex.toml without [solver.outer])", c.same_file),
                     ("inner problem at the NLP's control points", c.inner_at_nlp), ("Complex", c.outer)):
        lines.append(f"| {label} | {s.value:.6f} | {s.summary.get('jump_height', np.nan):.4f} | "
                     f"{s.summary.get('push_off_time', np.nan):.4f} | {s.evaluations} | {s.iterations} | "
                     f"{s.wall_time:.1f} | {s.status} |")
    name, gap = c.design_gap()
    lines += ["", f"inner problem at the NLP's control points vs the NLP: {c.check_gap:+.2e} (relative)",
              f"Complex vs NLP: {c.value_gap:+.2e} (relative), wall-time ratio {c.ratio:.0f}, "
              f"largest control-point gap {np.degrees(gap):.1f} deg ({name})"]
    return "\n".join(lines)
