"""Agreement metrics between a measured curve m and a computed (predicted) curve c.

Geers (1984), as used by the seed:
    v_mm = <m^2>, v_cc = <c^2>, v_mc = <m c>   (time means over the window [t1, t2])
    M = sqrt(v_cc / v_mm) - 1
    P = arccos(v_mc / sqrt(v_mm v_cc)) / pi
    C = sqrt(M^2 + P^2)
NRMSE = RMS(c - m) / (max(m) - min(m))   (normalized by the MEASURED signal's range)
r2    = squared Pearson correlation of m and c.

The time means are trapezoidal integrals divided by (t2 - t1) when ``t`` is given, plain sample means
otherwise (a uniform grid without its duplicated end point).  Degenerate input never gives a silent NaN:
it raises :class:`MetricError` (both a ``ValueError`` and an ``iid_pin.base.errors.UserError``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from iid_pin.base.errors import UserError


class MetricError(UserError, ValueError):
    """A metric cannot be computed from these curves (empty, NaN, constant or all-zero signal)."""


class Geers(NamedTuple):
    """Geers' magnitude, phase and combined error."""

    M: float
    P: float
    C: float


def _as_pair(m, c, t=None):
    """Check and return m, c (and t) as 1-D float arrays of one length."""
    m = np.asarray(m, dtype=float).reshape(-1)
    c = np.asarray(c, dtype=float).reshape(-1)
    if m.size == 0 or c.size == 0:
        raise MetricError("empty window: no samples to compare", key="window")
    if m.shape != c.shape:
        raise MetricError(f"measured and computed curves differ in length ({m.size} vs {c.size})")
    if m.size < 2:
        raise MetricError("a window needs at least 2 samples", key="window")
    for name, x in (("measured", m), ("computed", c)):
        if not np.all(np.isfinite(x)):
            bad = int(np.count_nonzero(~np.isfinite(x)))
            raise MetricError(f"the {name} curve has {bad} NaN/inf sample(s)")
    if t is not None:
        t = np.asarray(t, dtype=float).reshape(-1)
        if t.shape != m.shape:
            raise MetricError(f"time has {t.size} samples, curves have {m.size}")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
            raise MetricError("time must be finite and strictly increasing")
    return m, c, t


def _tmean(x, t):
    """Time mean of x over the window: trapezoid / duration, or the plain mean without t."""
    if t is None:
        return float(np.mean(x))
    return float(np.trapezoid(x, t) / (t[-1] - t[0]))


def geers(m, c, t=None) -> Geers:
    """Geers (1984) magnitude M, phase P and combined C errors of computed c against measured m."""
    m, c, t = _as_pair(m, c, t)
    vmm, vcc, vmc = _tmean(m * m, t), _tmean(c * c, t), _tmean(m * c, t)
    if vmm <= 0.0:
        raise MetricError("the measured curve is all zero: Geers' M and P are undefined")
    if vcc <= 0.0:
        raise MetricError("the computed curve is all zero: Geers' P is undefined")
    mag = math.sqrt(vcc / vmm) - 1.0
    cosphi = min(1.0, max(-1.0, vmc / math.sqrt(vmm * vcc)))
    phase = math.acos(cosphi) / math.pi
    return Geers(mag, phase, math.hypot(mag, phase))


def nrmse(m, c, t=None) -> float:
    """RMS of (c - m) divided by the range max(m) - min(m) of the measured curve."""
    m, c, t = _as_pair(m, c, t)
    span = float(np.max(m) - np.min(m))
    if span <= 0.0:
        raise MetricError("the measured curve is constant: NRMSE (normalized by its range) is undefined")
    return math.sqrt(_tmean((c - m) ** 2, t)) / span


def r2(m, c, t=None) -> float:
    """Squared Pearson correlation coefficient of m and c (time-weighted when t is given)."""
    m, c, t = _as_pair(m, c, t)
    dm, dc = m - _tmean(m, t), c - _tmean(c, t)
    smm, scc, smc = _tmean(dm * dm, t), _tmean(dc * dc, t), _tmean(dm * dc, t)
    scale_m, scale_c = max(1.0, float(np.max(np.abs(m)))), max(1.0, float(np.max(np.abs(c))))
    if smm <= (1e-14 * scale_m) ** 2:
        raise MetricError("the measured curve is constant: r2 is undefined")
    if scc <= (1e-14 * scale_c) ** 2:
        raise MetricError("the computed curve is constant: r2 is undefined")
    return min(1.0, smc * smc / (smm * scc))


def compare(m, c, t=None) -> dict[str, float]:
    """All five numbers of the seed's table: {'NRMSE', 'r2', 'M', 'P', 'C'}."""
    g = geers(m, c, t)
    return {"NRMSE": nrmse(m, c, t), "r2": r2(m, c, t), "M": g.M, "P": g.P, "C": g.C}
