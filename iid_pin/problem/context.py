"""The symbolic quantities of one NLP that objective and constraint terms are written in."""

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass
class ContactPoints:
    """One contact's wrench at every constraint point, world-aligned at its frame's origin."""

    name: str
    frame: str
    force: ca.MX          # (3, K) N
    moment: ca.MX         # (3, K) N m
    heel_offset: float    # support limits along x, relative to the frame origin (m)
    toe_offset: float
    friction: float


@dataclass
class NodeContext:
    """Everything a term may use, evaluated at the K constraint points (columns)."""

    tau: np.ndarray                 # normalized time of each point, 0..1
    T: ca.MX                        # free final time (s)
    weights: np.ndarray             # ∫_0^1 g dτ ≈ Σ weights_k g_k
    q: ca.MX                        # (nq, K) all coordinates, fixed ones included
    v: ca.MX
    a: ca.MX
    free_index: list                # rows of q that are decision variables
    muscle_force: ca.MX             # (nm, K) N
    muscle_max_force: np.ndarray    # (nm,) N, max isometric force
    muscle_activation: ca.MX        # (nm, K) f_i / N_i(q, v) (f_i / F_i where strength is constant)
    muscle_names: list
    com: ca.MX                      # (3, K) m
    com_velocity: ca.MX             # (3, K) m/s
    contacts: dict                  # name -> ContactPoints
    body_weight: float              # N
    gravity: float                  # m/s², magnitude
    joint_names: list

    def integral(self, per_point: ca.MX) -> ca.MX:
        """∫_0^T g dt for a (1, K) row of point values."""
        return self.T * ca.mtimes(ca.reshape(per_point, 1, -1), ca.DM(self.weights))

    def contact(self, name: str | None) -> ContactPoints:
        """The named contact, or the only one when ``name`` is None."""
        if name is None:
            if len(self.contacts) != 1:
                raise KeyError("several contacts: name one with 'contact = ...'")
            return next(iter(self.contacts.values()))
        return self.contacts[name]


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
        expr = _column(expr)
        n = expr.shape[0]
        return ConstraintBlock(name, expr, np.full(n, value, dtype=float), np.full(n, value, dtype=float),
                               list(labels))

    @staticmethod
    def between(name: str, expr, labels, lower, upper) -> "ConstraintBlock":
        expr = _column(expr)
        n = expr.shape[0]
        return ConstraintBlock(name, expr, np.broadcast_to(np.asarray(lower, dtype=float), (n,)).copy(),
                               np.broadcast_to(np.asarray(upper, dtype=float), (n,)).copy(), list(labels))


def _column(expr):
    """Any CasADi expression (or number) as one column vector."""
    if not isinstance(expr, (ca.MX, ca.SX, ca.DM)):
        expr = ca.DM(expr)
    return ca.vec(expr)
