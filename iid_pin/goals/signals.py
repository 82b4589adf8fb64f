"""Measured columns made ready for tracking: a zero-phase low-pass filter and the resampling at the
problem's points (the data's time window mapped onto the normalized time 0..1)."""

import numpy as np
from scipy.signal import butter, filtfilt


def uniform(time: np.ndarray, values: np.ndarray) -> tuple:
    """(time, values) on a uniform grid of as many samples over the same span (linear interpolation)."""
    grid = np.linspace(time[0], time[-1], len(time))
    return grid, np.interp(grid, time, values)


def lowpass(time: np.ndarray, values: np.ndarray, cutoff: float, order: int = 4) -> np.ndarray:
    """``values`` through a Butterworth low-pass of ``order`` at ``cutoff`` Hz run forwards and backwards
    (scipy.signal.filtfilt: zero phase, the magnitude response squared; the data extended by odd reflection over
    three cutoff periods), on the uniform grid of ``time``
    (the result at the original times). KeyError when the cutoff is at or above Nyquist or the data too short."""
    grid, on_grid = uniform(time, values)
    rate = (len(grid) - 1) / (grid[-1] - grid[0])
    if not 0 < cutoff < 0.5 * rate:
        raise KeyError(f"'lowpass' = {cutoff} Hz must lie in (0, {0.5 * rate:g}) Hz, below the data's Nyquist "
                       f"frequency ({rate:g} Hz sampling)")
    b, a = butter(order, cutoff / (0.5 * rate))
    shortest = 3 * max(len(a), len(b))
    if len(grid) <= shortest:
        raise KeyError(f"the data has {len(grid)} samples: too few for a Butterworth filter of order {order} "
                       f"(filtfilt needs more than {shortest})")
    # padded by odd reflection over three cutoff periods (at most the data): the edge transients die out there
    padlen = min(len(grid) - 1, max(shortest, int(3 * rate / cutoff)))
    return np.interp(time, grid, filtfilt(b, a, on_grid, padlen=padlen))


def window(time: np.ndarray, start, end) -> tuple:
    """(start, end) s of the data window: the whole span by default, else within it (KeyError otherwise)."""
    t0 = time[0] if start is None else start
    t1 = time[-1] if end is None else end
    for key, value in (("start", start), ("end", end)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise KeyError(f"'{key}' must be a time in s, got {value!r}")
    if not time[0] - 1e-9 <= t0 < t1 <= time[-1] + 1e-9:
        raise KeyError(f"the window [start, end] = [{t0:g}, {t1:g}] s must be increasing and within the data's "
                       f"[{time[0]:g}, {time[-1]:g}] s")
    return float(t0), float(t1)


def at_points(time: np.ndarray, values: np.ndarray, tau: np.ndarray, span: tuple) -> np.ndarray:
    """The values at the data times start + τ (end − start), one per point τ (linear interpolation)."""
    return np.interp(span[0] + np.asarray(tau, float) * (span[1] - span[0]), time, values)


def prepared(table, column: str, params, tau: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """One column of a measured Table filtered (``lowpass`` Hz, 0: none), windowed and at the points."""
    values = np.asarray(table.columns[column], float) * scale
    if not np.all(np.isfinite(values)):
        raise KeyError(f"column {column!r} of {table.path} has missing or non-finite values")
    cutoff = params.get("lowpass", 0.0)
    if cutoff:
        values = lowpass(table.time, values, cutoff, int(params.get("lowpass_order", 4)))
    return at_points(table.time, values, tau, window(table.time, params.get("start"), params.get("end")))
