"""Dependent coordinates: joints whose motion follows from loop closures held at the position level
(``level = "position"``) at every constraint point, as in coordinate partitioning (Wehage & Haug 1982).

Their q, v and a are decision variables at every point, with no collocation defects: the loops' rows
φ(q) = 0, J v = 0 and J a + γ = 0 at the same points define them, one row per held component, so the
number of dependent coordinates must equal the number of held components. Nothing is imposed twice
(the rows stay independent where J's columns of the dependent coordinates are regular) and nothing
drifts. The starting guess is made consistent point by point with Newton's method."""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from iid_pin.elements.loop_closure import LoopClosure
from iid_pin.base.errors import UserError

NEWTON_STEPS = 50
NEWTON_TOL = 1e-12    # m | rad


@dataclass
class DependentMotion:
    """The decision variables of the dependent coordinates (indices ``joints`` of the model's)."""

    joints: list
    q: ca.MX            # (n, K)
    v: ca.MX
    a: ca.MX
    lower: np.ndarray   # of vertcat(vec(q), vec(v), vec(a))
    upper: np.ndarray
    guess: np.ndarray

    @property
    def w(self) -> ca.MX:
        return ca.vertcat(ca.vec(self.q), ca.vec(self.v), ca.vec(self.a))

    @property
    def rows(self) -> dict:
        """joint index -> (q, v, a) rows (1, K)."""
        return {j: (self.q[i, :], self.v[i, :], self.a[i, :]) for i, j in enumerate(self.joints)}


def dependent_motion(joints: list, K: int, lower, upper, start, v_max: float = 50.0, a_max: float = 2000.0,
                     previous=None) -> DependentMotion:
    """Variables (n, K) of q, v, a for the dependent ``joints``, within the joint limits; the guess is the
    posture ``start`` (n,) held still, or ``previous`` = (q, v, a) at these points."""
    n = len(joints)
    q, v, a = (ca.MX.sym(f"dependent_{x}", n, K) for x in "qva")
    ones = np.ones((n, K))
    low = np.concatenate([(np.asarray(lower)[:, None] * ones).ravel("F"), np.full(n * K, -v_max), np.full(n * K, -a_max)])
    high = np.concatenate([(np.asarray(upper)[:, None] * ones).ravel("F"), np.full(n * K, v_max), np.full(n * K, a_max)])
    if previous is None:
        previous = (np.asarray(start)[:, None] * ones, 0 * ones, 0 * ones)
    guess = np.concatenate([np.asarray(x, float).reshape(n, K).ravel("F") for x in previous])
    return DependentMotion(list(joints), q, v, a, low, high, np.clip(guess, low, high))


def check_partition(dependent: list, loops: list, names: list, file) -> None:
    """As many dependent coordinates as components held at the position level, and loops at that level only
    with dependent coordinates (they would over-constrain collocated ones)."""
    held = sum(len(loop.components) for loop in loops)
    if len(dependent) != held:
        what = ", ".join(f"{loop.name} ({len(loop.components)})" for loop in loops) or "none"
        raise UserError(f"{len(dependent)} dependent coordinates ({', '.join(names[j] for j in dependent) or 'none'}) "
                        f"for {held} components held at the position level (loops: {what}): give one dependent "
                        f"coordinate per held component{_other_level_hint(loops)}",
                        file=file, key="coordinates")


def _other_level_hint(loops: list) -> str:
    """The alternative the message may offer: loop closures can be held at the acceleration level instead;
    a coordinate coupler holds at the position level only."""
    if any(isinstance(loop, LoopClosure) for loop in loops):
        return ', or hold the loop closures at level = "acceleration"'
    return ""


class LoopsNotClosed(UserError):
    """No posture of the dependent coordinates closes the loops at some point of the starting guess."""


def _stack(loops, fn_name: str, *args) -> np.ndarray:
    return np.vstack([np.array(getattr(loop, fn_name)(*args)) for loop in loops])


def _newton(loops, dependent: list, q: np.ndarray, lower, upper) -> np.ndarray | None:
    """Newton's method on the dependent entries of q (clipped to [lower, upper]); None if it does not close."""
    q = q.copy()
    for _ in range(NEWTON_STEPS):
        phi = _stack(loops, "position", q).ravel()
        if np.max(np.abs(phi)) < NEWTON_TOL:
            return q
        J = _stack(loops, "jacobian", q)[:, dependent]
        q[dependent] = np.clip(q[dependent] - np.linalg.lstsq(J, phi, rcond=None)[0], lower, upper)
    return None


def _damped(loops, dependent: list, q: np.ndarray, lower, upper) -> np.ndarray | None:
    """Levenberg-Marquardt on the dependent entries of q (within [lower, upper]): slower than Newton but it
    crosses near-singular postures (a straight knee) without jumping away; None if it does not close."""
    q = q.copy()
    q[dependent] = np.clip(q[dependent], lower, upper)
    phi = _stack(loops, "position", q).ravel()
    damping = 1e-9
    for _ in range(4 * NEWTON_STEPS):
        if np.max(np.abs(phi)) < NEWTON_TOL:
            return q
        J = _stack(loops, "jacobian", q)[:, dependent]
        normal, gradient = J.T @ J, J.T @ phi
        while damping < 1e6:
            trial = q.copy()
            step = np.linalg.solve(normal + damping * np.eye(len(dependent)), gradient)
            trial[dependent] = np.clip(q[dependent] - step, lower, upper)
            trial_phi = _stack(loops, "position", trial).ravel()
            if trial_phi @ trial_phi < phi @ phi:
                q, phi, damping = trial, trial_phi, max(damping / 10, 1e-12)
                break
            damping *= 10
        else:
            return None           # a least-squares point that does not close (out of reach, at a limit)
    return q if np.max(np.abs(phi)) < NEWTON_TOL else None


def _close(loops, dependent: list, q: np.ndarray, lower, upper) -> np.ndarray | None:
    """q with its dependent entries moved so that the loops close: Newton, else damped; None if neither."""
    closed = _newton(loops, dependent, q, lower, upper)
    return closed if closed is not None else _damped(loops, dependent, q, lower, upper)


def _close_point(loops, dependent, target: np.ndarray, before: np.ndarray | None, lower, upper):
    """The closed posture at one point (``target``: every coordinate's guess there), the first that closes of:
    from the neighbour's closed posture ``before`` (the same branch), from the point's own guess, and by
    continuation from the neighbour in smaller steps of the other coordinates. None if none closes."""
    starts = [target]
    if before is not None:
        continued = target.copy()
        continued[dependent] = before[dependent]
        starts.insert(0, continued)
    for start in starts:
        q = _close(loops, dependent, start, lower, upper)
        if q is not None:
            return q
    if before is None:
        return None
    for pieces in (2, 4, 8, 16, 32):
        q = before.copy()
        for i in range(1, pieces + 1):
            along = before + (target - before) * (i / pieces)
            along[dependent] = q[dependent]
            q = _close(loops, dependent, along, lower, upper)
            if q is None:
                break
        else:
            return q
    return None


def consistent_guess(loops: list, dependent: list, Q: np.ndarray, V: np.ndarray, A: np.ndarray, lower, upper,
                     file=None, source: str = "posture") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, v, a) of the dependent coordinates (n, K) that close the loops at every point, given the other
    coordinates' guess (Q, V, A: (nq, K), the dependent rows as starting values). Each point continues from
    its neighbour's closed posture, so the whole motion stays on one branch (knees bent the same way), and
    falls back on its own starting values or smaller steps (``_close_point``). Raises LoopsNotClosed naming
    the point; ``source``: "posture" (the guess grows from the file's initial posture, the message names
    it) or "guess" (a solution resampled: the caller falls back on another start)."""
    Q, V, A = (np.array(x, float) for x in (Q, V, A))
    K = Q.shape[1]
    before = None
    for k in range(K):
        q = _close_point(loops, dependent, Q[:, k], before, lower, upper)
        if q is None:
            where = f"the loops held at the position level do not close at t = {k}/{K - 1} of the starting guess"
            if source == "posture":
                raise LoopsNotClosed(f"{where}: give a starting posture (initial.posture_deg) near a closed one",
                                     file=file, key="initial.posture_deg")
            raise LoopsNotClosed(f"{where} (a solution resampled on this mesh): the held frames are out of the "
                                 "dependent coordinates' reach there", file=file)
        J = _stack(loops, "jacobian", q)
        v = V[:, k].copy()
        v[dependent] = 0.0
        v[dependent] = np.linalg.solve(J[:, dependent], -J @ v)
        a = A[:, k].copy()
        a[dependent] = 0.0
        a[dependent] = np.linalg.solve(J[:, dependent], -(J @ a + _stack(loops, "drift", q, v).ravel()))
        Q[:, k], V[:, k], A[:, k] = q, v, a
        before = q
    return Q[dependent], V[dependent], A[dependent]
