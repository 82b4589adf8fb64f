"""Outer-loop criteria: one number read from an inner solution (a Result) for the outer loop to minimize
over the design parameters. They need not be smooth in the design: max-max is not."""

import numpy as np


def objective(result, term: str | None) -> float:
    """The inner problem's objective at its optimum."""
    return float(result.solve.objective)


def max_max(result, term: str | None) -> float:
    """max over the points and the muscles of f_i/N_i, the solution's muscle forces over their strengths."""
    return float(np.max(result.forces.muscles.force / result.forces.muscles.strength))


def objective_term(result, term: str | None) -> float:
    """One weighted term of the inner objective, by its goal name."""
    return float(result.solve.objective_terms[term])


#: name -> f(result, term); ``term`` is the goal name for "term"
CRITERIA = {"objective": objective, "max_max": max_max, "term": objective_term}
