"""Direct collocation of the joint kinematics: trapezoidal and Hermite–Simpson.

The free coordinates q, their velocities v and accelerations a are decision variables at every
constraint point; a is the control (piecewise linear for trapezoidal, piecewise quadratic for
Hermite–Simpson), and the defects tie q and v to it. Time is τ·T with the final time T free.
"""

import casadi as ca
import numpy as np

from iid_pin.transcription.base import (JointBounds, Trajectory, hermite_simpson_defects, linear_guess, stack_columns,
                                        trapezoid_defects)

MIDPOINT_ACCELERATIONS = ("auto", "linear", "free")   # Hermite–Simpson's midpoint accelerations (hermite_simpson);
# "auto": the problem builder picks "free" where it is sound, else "linear" (problem/build.py)


def _point_variables(prefix: str, n: int, K: int, bounds: JointBounds, tau: np.ndarray, duration: float):
    q = ca.MX.sym(f"{prefix}q", n, K)
    v = ca.MX.sym(f"{prefix}v", n, K)
    a = ca.MX.sym(f"{prefix}a", n, K)
    w = ca.vertcat(ca.vec(q), ca.vec(v), ca.vec(a))
    ones = np.ones((n, K))
    lower = stack_columns([bounds.lower[:, None] * ones, -bounds.v_max * ones, -bounds.a_max * ones])
    upper = stack_columns([bounds.upper[:, None] * ones, bounds.v_max * ones, bounds.a_max * ones])
    guess = stack_columns(linear_guess(bounds, tau, duration))
    return q, v, a, w, lower, upper, guess


def _steps(nodes: np.ndarray, n: int, T: ca.MX) -> ca.MX:
    """Interval lengths (s) as an (n, N) row-repeated matrix."""
    return ca.repmat(ca.DM(np.diff(nodes)).T, n, 1) * T


def trapezoidal(n_intervals: int, bounds: JointBounds, T: ca.MX, duration_guess: float,
                release_final: bool = False, nodes: np.ndarray | None = None) -> Trajectory:
    """Trapezoidal collocation on ``n_intervals`` intervals (N+1 constraint points), equal or at the given
    ``nodes`` (fractions of T, see base.mesh_nodes).

    With ``release_final`` the final point's acceleration belongs to an instant (a take-off, a release): it
    enters inverse dynamics at T only, and the last interval is integrated with the acceleration of the
    point before it."""
    N = n_intervals
    n = len(bounds.names)
    tau = np.linspace(0.0, 1.0, N + 1) if nodes is None else np.asarray(nodes, dtype=float)
    q, v, a, w, lower, upper, guess = _point_variables("", n, N + 1, bounds, tau, duration_guess)
    h = _steps(tau, n, T)
    a_kin = ca.horzcat(a[:, :-1], a[:, -2]) if release_final else a
    dq = trapezoid_defects(q, v, h)
    dv = trapezoid_defects(v, a_kin, h)
    dtau = np.diff(tau)
    weights = np.zeros(N + 1)
    weights[:-1] += dtau / 2
    weights[1:] += dtau / 2
    return Trajectory("trapezoidal", tau, w, lower, upper, guess, q, v, a,
                      ca.vertcat(ca.vec(dq), ca.vec(dv)), weights,
                      ["defect q", "defect v"])


def hermite_simpson(n_intervals: int, bounds: JointBounds, T: ca.MX, duration_guess: float,
                    release_final: bool = False, nodes: np.ndarray | None = None,
                    midpoint_acceleration: str = "linear") -> Trajectory:
    """Separated Hermite–Simpson collocation: nodes and interval midpoints are constraint points (2N+1).

    q and v are variables at nodes and midpoints. The acceleration (the control), ``midpoint_acceleration``:
    "linear", a variable at the nodes and linear across each interval, a_mid = (a_k + a_k+1)/2: free
    midpoint accelerations would let a "+A at nodes, −A/2 at midpoints" pattern satisfy inverse dynamics
    point by point without moving the body (Simpson's rule integrates it to zero) where forces are free
    at each point. "free", a variable at every point, set at a midpoint by the dynamics there (OpenSim
    Moco's explicit Hermite–Simpson): sound where every force follows from the state (activation
    dynamics); there the linear tie over-constrains the midpoints (docs/opensim.md, Against Moco).
    ``release_final``: as in trapezoidal ("linear" only).
    """
    N = n_intervals
    n = len(bounds.names)
    node_tau = np.linspace(0.0, 1.0, N + 1) if nodes is None else np.asarray(nodes, dtype=float)
    tau = np.empty(2 * N + 1)
    tau[0::2] = node_tau
    tau[1::2] = 0.5 * (node_tau[:-1] + node_tau[1:])
    if midpoint_acceleration == "free":
        return _hermite_simpson_free(tau, node_tau, bounds, T, duration_guess)
    q = ca.MX.sym("q", n, 2 * N + 1)
    v = ca.MX.sym("v", n, 2 * N + 1)
    a_nodes = ca.MX.sym("a", n, N + 1)
    w = ca.vertcat(ca.vec(q), ca.vec(v), ca.vec(a_nodes))
    ones, node_ones = np.ones((n, 2 * N + 1)), np.ones((n, N + 1))
    lower = stack_columns([bounds.lower[:, None] * ones, -bounds.v_max * ones, -bounds.a_max * node_ones])
    upper = stack_columns([bounds.upper[:, None] * ones, bounds.v_max * ones, bounds.a_max * node_ones])
    q0, v0, _ = linear_guess(bounds, tau, duration_guess)
    guess = stack_columns([q0, v0, linear_guess(bounds, tau[::2], duration_guess)[2]])
    # one sparse linear map from node to point accelerations (midpoints average their two nodes)
    spread = np.zeros((N + 1, 2 * N + 1))
    spread[np.arange(N + 1), np.arange(0, 2 * N + 1, 2)] = 1.0
    spread[np.arange(N), np.arange(1, 2 * N, 2)] = 0.5
    spread[np.arange(1, N + 1), np.arange(1, 2 * N, 2)] = 0.5
    if release_final:
        spread[N, 2 * N - 1], spread[N - 1, 2 * N - 1] = 0.0, 1.0
    a = ca.mtimes(a_nodes, ca.sparsify(ca.DM(spread)))
    a_kin = ca.horzcat(a[:, :-1], a_nodes[:, -2]) if release_final else a
    return _hs_trajectory(tau, node_tau, q, v, a, a_kin, w, lower, upper, guess, T)


def _hs_trajectory(tau, node_tau, q, v, a, a_kin, w, lower, upper, guess, T) -> Trajectory:
    """The Hermite–Simpson Trajectory of point variables q, v and point accelerations a (a_kin integrated)."""
    n = q.shape[0]
    h = _steps(node_tau, n, T)
    q_mid, q_simpson = hermite_simpson_defects(q, v, h)
    v_mid, v_simpson = hermite_simpson_defects(v, a_kin, h)
    dtau = np.diff(node_tau)
    weights = np.zeros(len(tau))
    weights[0:-1:2] += dtau / 6
    weights[2::2] += dtau / 6
    weights[1::2] += 4 * dtau / 6
    return Trajectory("hermite_simpson", tau, w, lower, upper, guess, q, v, a,
                      ca.vertcat(ca.vec(q_mid), ca.vec(v_mid), ca.vec(q_simpson), ca.vec(v_simpson)),
                      weights, ["midpoint q", "midpoint v", "simpson q", "simpson v"],
                      node_points=np.arange(0, len(tau), 2))


def _hermite_simpson_free(tau, node_tau, bounds: JointBounds, T: ca.MX, duration_guess: float) -> Trajectory:
    """Hermite–Simpson with q, v and a variables at every point (``midpoint_acceleration = "free"``)."""
    q, v, a, w, lower, upper, guess = _point_variables("", len(bounds.names), len(tau), bounds, tau, duration_guess)
    return _hs_trajectory(tau, node_tau, q, v, a, a, w, lower, upper, guess, T)
