"""What a force element declares: its per-point variables, its generalized force, labelled path
constraints and named outputs. The NLP builder assembles the point function from a list of elements and
reads every output by name (see iid_pin/problem/point.py)."""

from dataclasses import dataclass, field

import casadi as ca
import numpy as np


@dataclass
class PointVariables:
    """A block of decision variables at every constraint point, in scaled (NLP) units."""

    name: str
    lower: np.ndarray
    upper: np.ndarray
    guess: np.ndarray
    labels: list

    @property
    def size(self) -> int:
        return len(self.labels)


@dataclass
class PointRows:
    """lower <= expr <= upper at every point (``at = "all"``), at the mesh nodes only (``"nodes"``: the
    Hermite–Simpson midpoints left out, for conditions that the nodes already fix), or only at the first or
    last point."""

    name: str
    expr: ca.SX
    lower: np.ndarray
    upper: np.ndarray
    labels: list
    at: str = "all"


@dataclass
class PointOutput:
    """A named quantity at every point: ``expr`` is the column-major flattening of ``shape``."""

    name: str
    expr: ca.SX
    unit: str
    dims: list                  # one label per axis of shape, e.g. ["muscle"], ["xyz"], ["muscle", "joint"]
    shape: tuple = ()
    labels: list = field(default_factory=list)   # names along the last axis, if any
    description: str = ""
    in_nlp: bool = False        # always part of the NLP's point function (else only when a goal reads it)


@dataclass
class PointContribution:
    """An element's share of the physics at one point."""

    generalized_force: ca.SX    # (nv,) added to the right-hand side of rnea(q, v, a) = Σ τ_e
    rows: list = field(default_factory=list)
    outputs: list = field(default_factory=list)
    cost: ca.SX | None = None   # per-point integrand; the builder adds weight · mean over time
    derivatives: dict = field(default_factory=dict)   # variable block name -> its time derivative (a state)


@dataclass
class PointInputs:
    """The symbols of one point, and the model's shared per-point helpers."""

    q: ca.SX
    v: ca.SX
    a: ca.SX
    t: ca.SX
    parameters: dict            # name -> SX scalar
    link_pose: object           # callable link name -> (R, p), each link's kinematics computed once


def rows(name: str, expr, labels, lower=-np.inf, upper=0.0, at: str = "all") -> PointRows:
    """A PointRows block with scalar or per-row bounds."""
    expr = ca.vec(expr) if not isinstance(expr, list) else ca.vertcat(*expr)
    n = expr.shape[0]
    return PointRows(name, expr, np.broadcast_to(np.asarray(lower, float), (n,)).copy(),
                     np.broadcast_to(np.asarray(upper, float), (n,)).copy(), list(labels), at)
