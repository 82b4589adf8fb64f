"""What every transcription hands to the NLP builder."""

from dataclasses import dataclass, field

import casadi as ca
import numpy as np


@dataclass
class Trajectory:
    """Joint trajectories of the free coordinates at the constraint points of one transcription.

    ``tau`` are the constraint points as fractions of the free final time ``T`` (0 = start, 1 = end);
    ``q``, ``v``, ``a`` are CasADi expressions of shape (n, K) in the decision variables ``w`` (and T);
    ``defects`` are the transcription's own equality constraints (zero at a feasible point);
    ``weights`` integrate a per-point quantity over [0, 1]: ∫ g dτ ≈ Σ weights_k g_k.
    """

    name: str
    tau: np.ndarray
    w: ca.MX
    w_lower: np.ndarray
    w_upper: np.ndarray
    w_guess: np.ndarray
    q: ca.MX
    v: ca.MX
    a: ca.MX
    defects: ca.MX
    weights: np.ndarray
    defect_names: list = field(default_factory=list)
    node_points: np.ndarray | None = None   # indices of the mesh nodes among the points (None: every point)

    @property
    def n_points(self) -> int:
        return len(self.tau)

    @property
    def nodes(self) -> np.ndarray:
        """Indices of the points where the motion has its own freedom: the mesh nodes. Hermite–Simpson
        midpoints follow from their nodes, so a position or acceleration condition there would be one
        too many."""
        return np.arange(self.n_points) if self.node_points is None else self.node_points


@dataclass
class JointBounds:
    """Bounds and guesses for the free coordinates (shape (n,) each; guesses at τ = 0 and τ = 1)."""

    lower: np.ndarray
    upper: np.ndarray
    start_guess: np.ndarray
    end_guess: np.ndarray
    names: list
    v_max: float = 50.0
    a_max: float = 2000.0
    profile: object = None   # optional callable τ -> (q, v, a), each (n, len(τ)): a known motion to start from


def linear_guess(bounds: JointBounds, tau: np.ndarray, duration: float):
    """The initial guess of (q, v, a) at ``tau``: ``bounds.profile`` when given, else a straight line
    from the start to the end guess with its (constant) velocity."""
    if bounds.profile is not None:
        q, v, a = bounds.profile(tau)
        return np.clip(q, bounds.lower[:, None], bounds.upper[:, None]), v, a
    q = bounds.start_guess[:, None] + (bounds.end_guess - bounds.start_guess)[:, None] * tau[None, :]
    v = np.repeat(((bounds.end_guess - bounds.start_guess) / duration)[:, None], len(tau), axis=1)
    a = np.zeros_like(q)
    return q, v, a


def mesh_nodes(n_intervals: int, refine_after: float | None = None, refine_factor: float = 4.0) -> np.ndarray:
    """Mesh nodes as fractions of the final time: uniform, or, with ``refine_after``, piecewise uniform with
    intervals ``refine_factor`` times shorter after that fraction (where the motion changes fastest, e.g.
    the last ~15 % before a take-off)."""
    if refine_after is None:
        return np.linspace(0.0, 1.0, n_intervals + 1)
    share = (1.0 - refine_after) * refine_factor
    fine = int(round(n_intervals * share / (refine_after + share)))
    fine = min(max(fine, 1), n_intervals - 1)
    coarse = n_intervals - fine
    return np.concatenate([np.linspace(0.0, refine_after, coarse + 1), np.linspace(refine_after, 1.0, fine + 1)[1:]])


def stack_columns(parts):
    """Column-major flattening of a list of (n, K) blocks into one vector, for bounds and guesses."""
    return np.concatenate([np.asarray(p, dtype=float).reshape(-1, order="F") for p in parts])


def trapezoid_defects(x, xdot, h):
    """x_{k+1} − x_k − h/2 (ẋ_k + ẋ_{k+1}) between consecutive points ((n, K) each, h (n, K−1) in s)."""
    return x[:, 1:] - x[:, :-1] - h / 2 * (xdot[:, 1:] + xdot[:, :-1])


def hermite_simpson_defects(x, xdot, h):
    """(midpoint, Simpson) defects of x' = ẋ on nodes and midpoints (2N+1 points; h (n, N) in s): Hermite
    interpolation at each midpoint and Simpson quadrature across each interval."""
    k, m, k1 = slice(0, -1, 2), slice(1, None, 2), slice(2, None, 2)
    midpoint = x[:, m] - (x[:, k] + x[:, k1]) / 2 - h / 8 * (xdot[:, k] - xdot[:, k1])
    simpson = x[:, k1] - x[:, k] - h / 6 * (xdot[:, k] + 4 * xdot[:, m] + xdot[:, k1])
    return midpoint, simpson


def state_defects(traj: Trajectory, x, xdot, T) -> tuple:
    """Defects of first-order states x' = xdot (each (n, K) at the trajectory's points): Hermite–Simpson
    when the points are nodes and midpoints, else the trapezoidal rule between consecutive points.
    Returns (defects (column), names)."""
    tau = traj.tau
    if traj.node_points is not None and len(traj.node_points) * 2 - 1 == traj.n_points:
        h = ca.repmat(ca.DM(np.diff(tau[::2])).T, x.shape[0], 1) * T
        midpoint, simpson = hermite_simpson_defects(x, xdot, h)
        return ca.vertcat(ca.vec(midpoint), ca.vec(simpson)), ["state midpoint", "state simpson"]
    h = ca.repmat(ca.DM(np.diff(tau)).T, x.shape[0], 1) * T
    return ca.vec(trapezoid_defects(x, xdot, h)), ["state trapezoid"]
