"""One evaluation of an outer loop: the inner problem, built once, solved with the design parameters fixed
at given values, and the outer criterion read from its solution."""

from dataclasses import dataclass

import numpy as np

from iid_pin.problem.build import build_problem
from iid_pin.solve.driver import PreparedProblem
from iid_pin.result import Result
from iid_pin.nlp.criteria import CRITERIA


@dataclass
class InnerProblem:
    """The build-once solver and the start of a cold solve (the built guess when it came from a coarse
    solve, else None: IPOPT's cold start from the built x0)."""

    prepared: PreparedProblem
    start: np.ndarray | None


@dataclass
class Evaluation:
    """One inner solve: the criterion (None when the solve failed: an implicit-constraint violation), the
    solver's status, and the solution (vector and Result) when it succeeded."""

    value: float | None
    status: str
    iterations: int
    wall_time: float
    x: np.ndarray | None = None
    result: Result | None = None


def build_inner(spec, guess=None, stop=None) -> InnerProblem:
    """Build the problem once (from ``guess``, a build.Guess, if given)."""
    built = build_problem(spec, guess=guess)
    return InnerProblem(PreparedProblem(built, stop), built.x0 if guess is not None else None)


def evaluate(inner: InnerProblem, names: list, design, warm, criterion: str, term: str | None) -> Evaluation:
    """Solve with the parameters ``names`` fixed at ``design``, from ``warm`` (a neighbour's solution
    vector) or the cold start, and read the criterion from the solution."""
    parameters = {name: float(v) for name, v in zip(names, design)}
    start = inner.start if warm is None else warm
    try:
        result = inner.prepared.solve(parameters=parameters, warm_start=start)
    except RuntimeError as exc:          # CasADi evaluation errors (NaN in a function, ...)
        return Evaluation(None, f"Error: {str(exc).strip().splitlines()[-1][:200]}", 0, float("nan"))
    if not result.converged:
        return Evaluation(None, result.status, result.solve.iterations, result.solve.wall_time)
    value = CRITERIA[criterion](result, term)
    if not np.isfinite(value):
        return Evaluation(None, f"{result.status} (criterion {value})", result.solve.iterations, result.solve.wall_time)
    return Evaluation(value, result.status, result.solve.iterations, result.solve.wall_time,
                      inner.prepared.last_x.copy(), result)
