"""The seed's parameterization: each free joint angle as a B-spline in normalized time.

q_j(τ) = Σ_i c_ij B_i,k(τ) on clamped uniform knots over [0, 1] (order k = 4: cubic pieces, C² joints),
v = dq/dτ / T and a = d²q/dτ² / T². Only the control points (and T) are decision variables; the
dynamics are enforced at ``n_intervals + 1`` evenly spaced constraint points.
"""

import casadi as ca
import numpy as np
from scipy.interpolate import BSpline

from iid_pin.transcription.base import JointBounds, Trajectory, stack_columns


def basis_matrices(n_control: int, order: int, tau: np.ndarray, breaks: np.ndarray | None = None):
    """Basis values and their first two τ-derivatives at ``tau``: three (K, n_control) matrices.
    ``breaks``: the n_control − order + 2 knot-span boundaries from 0 to 1 (default: uniform)."""
    degree = order - 1
    if n_control < order:
        raise ValueError(f"a B-spline of order {order} needs at least {order} control points")
    if breaks is None:
        breaks = np.linspace(0.0, 1.0, n_control - degree + 1)
    interior = np.asarray(breaks, dtype=float)[1:-1]
    knots = np.concatenate([np.zeros(order), interior, np.ones(order)])
    eye = np.eye(n_control)
    spline = BSpline(knots, eye, degree, extrapolate=False)
    values = [np.nan_to_num(spline.derivative(d)(tau) if d else spline(tau)) for d in range(3)]
    # extrapolate=False gives NaN exactly at τ = 1 for some SciPy versions; the clamped end is c_last.
    values[0][tau >= 1.0] = eye[-1]
    for d in (1, 2):
        values[d][tau >= 1.0] = BSpline(knots, eye, degree, extrapolate=True).derivative(d)(1.0)
    return values


def bspline(n_intervals: int, bounds: JointBounds, T: ca.MX, duration_guess: float,
            n_control: int = 12, order: int = 4, nodes: np.ndarray | None = None,
            breaks: np.ndarray | None = None) -> Trajectory:
    """B-spline joint trajectories with ``n_control`` control points per free joint, checked at
    ``n_intervals + 1`` constraint points, evenly spaced or at ``nodes``; knot spans uniform or at
    ``breaks`` (see basis_matrices)."""
    n = len(bounds.names)
    tau = np.linspace(0.0, 1.0, n_intervals + 1) if nodes is None else np.asarray(nodes, dtype=float)
    B0, B1, B2 = basis_matrices(n_control, order, tau, breaks)
    C = ca.MX.sym("c", n, n_control)
    # sparse basis matrices: each point depends only on the `order` control points around it
    q = ca.mtimes(C, ca.sparsify(ca.DM(B0.T)))
    v = ca.mtimes(C, ca.sparsify(ca.DM(B1.T))) / T
    a = ca.mtimes(C, ca.sparsify(ca.DM(B2.T))) / T**2
    # Clamped splines stay inside the convex hull of their control points, so bounding the control
    # points by the joint limits keeps the whole motion inside them.
    ones = np.ones((n, n_control))
    lower = stack_columns([bounds.lower[:, None] * ones])
    upper = stack_columns([bounds.upper[:, None] * ones])
    if bounds.profile is not None:   # least-squares fit of the control points to the given motion
        dense = np.linspace(0.0, 1.0, 10 * n_control)
        control, *_ = np.linalg.lstsq(basis_matrices(n_control, order, dense, breaks)[0], bounds.profile(dense)[0].T,
                                      rcond=None)
        guess = stack_columns([np.clip(control.T, bounds.lower[:, None], bounds.upper[:, None])])
    else:
        s = np.linspace(0.0, 1.0, n_control)
        guess = stack_columns([bounds.start_guess[:, None] + (bounds.end_guess - bounds.start_guess)[:, None] * s])
    dtau = np.diff(tau)
    weights = np.zeros(n_intervals + 1)
    weights[:-1] += dtau / 2
    weights[1:] += dtau / 2
    return Trajectory("bspline", tau, ca.vec(C), lower, upper, guess, q, v, a,
                      ca.MX(0, 1), weights, [])


TRANSCRIPTIONS = ("trapezoidal", "hermite_simpson", "bspline")
