"""What a goal is written in: the trajectory, the per-point outputs by name, and a way to add variables
and labelled constraints (``ctx.variable``, ``ctx.constraint``)."""

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import casadi as ca
import numpy as np


class GoalInputError(KeyError):
    """A goal parameter that is wrong: ``subkey`` (e.g. "obstacle.radius") is appended to the goal's key."""

    def __init__(self, subkey: str, message: str):
        super().__init__(f"{subkey}: {message}")
        self.subkey = subkey


@dataclass
class ConstraintBlock:
    """lower <= expr <= upper, with one label per row for reporting violations by name."""

    name: str
    expr: ca.MX
    lower: np.ndarray
    upper: np.ndarray
    labels: list

    @staticmethod
    def equal(name: str, expr, labels, value=0.0) -> "ConstraintBlock":
        return ConstraintBlock.between(name, expr, labels, value, value)

    @staticmethod
    def between(name: str, expr, labels, lower, upper) -> "ConstraintBlock":
        expr = _column(expr)
        n = expr.shape[0]
        return ConstraintBlock(name, expr, np.broadcast_to(np.asarray(lower, dtype=float), (n,)).copy(),
                               np.broadcast_to(np.asarray(upper, dtype=float), (n,)).copy(), list(labels))


@dataclass
class GoalVariable:
    """A decision variable a goal added (e.g. the epigraph variable of max-max)."""

    name: str
    symbol: ca.MX
    lower: np.ndarray
    upper: np.ndarray
    guess: np.ndarray


@dataclass
class GoalContext:
    """Everything a goal may use, at the K constraint points (columns)."""

    tau: np.ndarray                 # normalized time of each point, 0..1
    T: ca.MX                        # final time (s)
    weights: np.ndarray             # ∫_0^1 g dτ ≈ Σ weights_k g_k
    q: ca.MX                        # (nv, K) every coordinate
    v: ca.MX
    a: ca.MX
    joint_names: list
    free_index: list                # coordinates whose motion is optimized
    elements: dict                  # name -> force element
    gravity: float                  # m/s², magnitude
    body_weight: float              # N, the person only
    parameters: dict                # name -> MX scalar
    output_sizes: dict              # name -> rows of each point output the goals may read
    state_derivatives: list = field(default_factory=list)   # output names of the element states' derivatives
    held_start: list = field(default_factory=list)  # coordinates whose value at t = 0 the [initial] table holds
    model: object = None            # the pin.Model (numbers), for goals that check the geometry
    sym: object = None              # its SymbolicDynamics, for goals that place frames (avoidance)
    q_reference: np.ndarray | None = None   # the fixed coordinates' values (others 0)
    requested: dict = field(default_factory=dict)     # output name -> MX symbol (rows, K), filled lazily
    blocks: list = field(default_factory=list)
    variables: list = field(default_factory=list)
    key: str = ""                   # the problem-file key of the goal being built (for messages)
    file: Path | None = None        # the problem file: data files a goal names are relative to its folder
    read_table: Callable | None = None   # path -> measured Table (time + columns), for goals that track data

    def data_path(self, name: str) -> Path:
        """A data file a goal names, relative to the problem file's folder (KeyError when missing)."""
        if not isinstance(name, str) or not name:
            raise KeyError(f"the data file must be a path (a string), got {name!r}")
        path = Path(name) if self.file is None else self.file.parent / name
        if not path.is_file():
            raise KeyError(f"data file not found: {path}")
        return path

    @property
    def n_points(self) -> int:
        return len(self.tau)

    def output(self, name: str) -> ca.MX:
        """A named per-point output (rows, K) of the model or a force element."""
        if name not in self.output_sizes:
            raise KeyError(f"no output {name!r}; known: {', '.join(sorted(self.output_sizes))}")
        if name not in self.requested:
            self.requested[name] = ca.MX.sym(f"out_{name}", self.output_sizes[name], self.n_points)
        return self.requested[name]

    def element(self, kind: str, name: str | None = None):
        """The force element called ``name``, or the only one of this kind when ``name`` is None."""
        if name is not None:
            if not isinstance(name, str):
                raise KeyError(f"the {kind} element must be given by its name (a string), got {name!r}")
            if name not in self.elements or self.elements[name].kind != kind:
                known = [n for n, e in self.elements.items() if e.kind == kind]
                raise KeyError(f"no {kind} element {name!r}; known: {', '.join(known) or '(none)'}")
            return self.elements[name]
        found = [e for e in self.elements.values() if e.kind == kind]
        if len(found) != 1:
            raise KeyError(f"{len(found)} {kind} elements: name one of them")
        return found[0]

    def variable(self, name: str, size: int = 1, lower=-np.inf, upper=np.inf, guess=0.0) -> ca.MX:
        """A new decision variable of the goal (column of ``size``)."""
        symbol = ca.MX.sym(name, size)
        self.variables.append(GoalVariable(name, symbol, np.broadcast_to(np.asarray(lower, float), (size,)).copy(),
                                           np.broadcast_to(np.asarray(upper, float), (size,)).copy(),
                                           np.broadcast_to(np.asarray(guess, float), (size,)).copy()))
        return symbol

    def constraint(self, name: str, expr, labels, lower=0.0, upper=0.0) -> None:
        """lower <= expr <= upper, one label per row of ``vec(expr)``."""
        self.blocks.append(ConstraintBlock.between(name, expr, labels, lower, upper))

    def point_labels(self, points=None) -> list:
        """'t=0.123T' for each point (or for the given point indices)."""
        tau = self.tau if points is None else self.tau[points]
        return [f"t={t:.3f}T" for t in tau]

    def integral(self, per_point) -> ca.MX:
        """∫_0^T g dt for a (1, K) row of point values."""
        return self.T * ca.mtimes(ca.reshape(per_point, 1, -1), ca.DM(self.weights))

    def mean(self, per_point) -> ca.MX:
        """(1/T) ∫_0^T g dt."""
        return ca.mtimes(ca.reshape(per_point, 1, -1), ca.DM(self.weights))


def _column(expr):
    """Any CasADi expression (or number) as one column vector."""
    if not isinstance(expr, (ca.MX, ca.SX, ca.DM)):
        expr = ca.DM(expr)
    return ca.vec(expr)
