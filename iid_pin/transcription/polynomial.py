"""A coordinate as a polynomial in normalized time, in the Bernstein basis of degree d on τ = t/T ∈ [0, 1]:

q(τ) = Σ_{i=0..d} b_i C(d, i) τ^i (1 − τ)^(d−i),   v = dq/dτ / T,   a = d²q/dτ² / T².

The coefficients are the control values of a Bézier curve, so each has a meaning in the joint's own unit:
b_0 = q(0), b_d = q(T); q̇(0) = d (b_1 − b_0) / T, q̇(T) = d (b_d − b_{d−1}) / T (rest at an end: two equal
coefficients there); and the curve stays between the smallest and largest coefficient (bounds on the b_i
bound the motion). The basis is a partition of unity, non-negative on [0, 1], and far better conditioned
there than the monomials τ^i for the degrees a movement needs (up to ~15).
"""

from math import comb

import casadi as ca
import numpy as np

MAX_DEGREE = 15


def bernstein_basis(degree: int, tau: np.ndarray) -> tuple:
    """Basis values and their first two τ-derivatives at ``tau``: three (K, degree + 1) numpy matrices."""
    if not isinstance(degree, int) or isinstance(degree, bool) or degree < 0:
        raise ValueError(f"the degree must be an integer >= 0, got {degree!r}")
    tau = np.asarray(tau, dtype=float).reshape(-1, 1)
    return tuple(_derivative_matrix(degree, tau, order) for order in range(3))


def _derivative_matrix(degree: int, tau: np.ndarray, order: int) -> np.ndarray:
    """d^order/dτ^order of every basis polynomial: the order-th derivative of a Bernstein polynomial of
    degree d is d!/(d−r)! times the r-th forward difference of the degree d − r basis."""
    n = degree + 1
    if order > degree:
        return np.zeros((tau.shape[0], n))
    low = degree - order
    i = np.arange(low + 1)
    lower = np.array([comb(low, k) for k in i], float) * tau**i * (1.0 - tau) ** (low - i)   # (K, low + 1)
    factor = float(np.prod(np.arange(low + 1, degree + 1)))
    out = np.zeros((tau.shape[0], n))
    for j in range(order + 1):   # Δ^r b_i = Σ_j (−1)^(r−j) C(r, j) b_{i+j}
        out[:, j:j + low + 1] += (-1.0) ** (order - j) * comb(order, j) * lower
    return factor * out


def polynomial_rows(tau: np.ndarray, T, coefficients) -> tuple:
    """(q, v, a), three (1, K) rows of the Bernstein polynomial with ``coefficients`` (d + 1 of them: a CasADi
    column or numbers) at t = τ·T; exact derivatives, linear in the coefficients."""
    c = coefficients if isinstance(coefficients, (ca.SX, ca.MX)) else ca.DM(np.asarray(coefficients, float))
    c = ca.vec(c)
    B0, B1, B2 = bernstein_basis(int(c.shape[0]) - 1, tau)
    return (ca.mtimes(c.T, ca.DM(B0.T)), ca.mtimes(c.T, ca.DM(B1.T)) / T, ca.mtimes(c.T, ca.DM(B2.T)) / T**2)


def fit_polynomial(tau: np.ndarray, values: np.ndarray, degree: int) -> np.ndarray:
    """Least-squares Bernstein coefficients (degree + 1) of the samples ``values`` at ``tau``: for guesses."""
    tau = np.asarray(tau, dtype=float).ravel()
    values = np.asarray(values, dtype=float).ravel()
    if values.shape != tau.shape:
        raise ValueError(f"{values.size} values for {tau.size} points")
    if tau.size < degree + 1:
        raise ValueError(f"{tau.size} points cannot determine the {degree + 1} coefficients of degree {degree}")
    coefficients, *_ = np.linalg.lstsq(bernstein_basis(degree, tau)[0], values, rcond=None)
    return coefficients
