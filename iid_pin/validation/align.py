"""Putting curves on one time base: event alignment, normalized time, windows, a common grid.

An *alignment* maps each trial's own time t to an aligned time s:
- ``start``      s = t - t_start           (both curves begin at s = 0)
- ``takeoff``    s = t - t_takeoff         (s = 0 at take-off; the push-off is s < 0)
- ``time:<T>``   s = t - T for a reference, s = t for the result (the reference's time T is the
                 result's t = 0)
- ``normalized`` s = 100 (t - t_start) / (t_end - t_start), in % of the movement (start to take-off,
                 or to the end event of a cycle)
The comparison window is the intersection of all aligned spans, cut further by a user window
[s1, s2] (seconds, or % for ``normalized``); the curves are interpolated linearly onto a uniform grid there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iid_pin.base.errors import UserError

ALIGN_CHOICES = ("takeoff", "start", "time:<s>", "normalized")


@dataclass(frozen=True)
class Alignment:
    """How to align: ``kind`` in {'takeoff', 'start', 'time', 'normalized'}; ``at`` for 'time'."""

    kind: str
    at: float = 0.0

    @property
    def unit(self) -> str:
        """Unit of the aligned axis."""
        return "%" if self.kind == "normalized" else "s"

    @property
    def label(self) -> str:
        """Axis label for plots and reports."""
        return {
            "takeoff": "time from take-off (s)",
            "start": "time from movement start (s)",
            "time": f"time (s; reference t = {self.at:g} s at result t = 0)",
            "normalized": "movement (%)",
        }[self.kind]


def parse_alignment(text: str) -> Alignment:
    """Parse ``takeoff | start | time:<s> | normalized`` (as given to --align)."""
    text = str(text).strip().lower()
    if text in ("takeoff", "take-off", "start", "normalized", "normalised"):
        kind = {"take-off": "takeoff", "normalised": "normalized"}.get(text, text)
        return Alignment(kind)
    if text.startswith("time:"):
        try:
            value = float(text[5:])
        except ValueError:
            value = float("nan")
        if not np.isfinite(value):
            raise UserError(f"'{text}' is not time:<seconds> (e.g. time:1.75)", key="--align")
        return Alignment("time", value)
    raise UserError(f"unknown alignment '{text}'; choose one of: {', '.join(ALIGN_CHOICES)}", key="--align")


def parse_window(text: str | None) -> tuple[float, float] | None:
    """Parse ``s1:s2`` (either side may be empty for 'open') into a (s1, s2) pair, or None."""
    if text is None or str(text).strip() == "":
        return None
    parts = str(text).split(":")
    if len(parts) != 2:
        raise UserError(f"'{text}' is not s1:s2 (e.g. -0.5:0)", key="--window")
    try:
        lo = float(parts[0]) if parts[0].strip() else -np.inf
        hi = float(parts[1]) if parts[1].strip() else np.inf
    except ValueError:
        raise UserError(f"'{text}' is not s1:s2 with numbers", key="--window") from None
    if not lo < hi:
        raise UserError(f"window '{text}' is empty (s1 must be < s2)", key="--window")
    return lo, hi


def aligned_time(time, events: dict[str, float], alignment: Alignment, is_reference: bool,
                 source: str | None = None) -> np.ndarray:
    """Map a trial's own time to aligned time, using its events ('start', 'takeoff', 'end')."""
    time = np.asarray(time, dtype=float)
    kind = alignment.kind
    if kind == "time":
        return time - alignment.at if is_reference else time.copy()
    if kind == "start":
        return time - _event(events, "start", alignment, source)
    if kind == "takeoff":
        return time - _event(events, "takeoff", alignment, source)
    t0 = _event(events, "start", alignment, source)
    t1 = events.get("takeoff", events.get("end"))
    if t1 is None:
        raise UserError("has no take-off/end event: normalized time needs both ends of the movement",
                        file=source, key="--align")
    if not t1 > t0:
        raise UserError(f"movement end ({t1:g} s) is not after its start ({t0:g} s)", file=source, key="--align")
    return 100.0 * (time - t0) / (t1 - t0)


def _event(events, name, alignment, source):
    if name not in events or events[name] is None:
        what = {"takeoff": "take-off", "start": "movement start"}.get(name, name)
        raise UserError(f"has no {what} event to align on (--align {alignment.kind}; files without a vertical "
                        "force have only their first and last sample); use --align start, time:<s> or "
                        "normalized", file=source, key="--align")
    return float(events[name])


def common_window(spans, window=None, unit: str = "s") -> tuple[float, float]:
    """Intersection of the (lo, hi) spans, cut by the user window; UserError when empty."""
    lo = max(float(s[0]) for s in spans)
    hi = min(float(s[1]) for s in spans)
    if window is not None:
        lo, hi = max(lo, window[0]), min(hi, window[1])
    if not hi > lo:
        where = "" if window is None else f" and the window [{window[0]:g}, {window[1]:g}] {unit}"
        listing = ", ".join(f"[{s[0]:g}, {s[1]:g}]" for s in spans)
        raise UserError(f"the time bases do not overlap: aligned spans {listing} {unit}{where} "
                        "have no common part; check --align, --window and the reference's time column",
                        key="--align")
    return lo, hi


def common_grid(lo: float, hi: float, n: int = 201) -> np.ndarray:
    """Uniform grid of n points from lo to hi inclusive."""
    if n < 2:
        raise UserError(f"need at least 2 grid points, got {n}", key="--points")
    return np.linspace(lo, hi, int(n))


def resample(time, values, grid, source: str | None = None, name: str | None = None) -> np.ndarray:
    """Linear interpolation of values(time) onto grid; the grid must lie within [time[0], time[-1]]."""
    time = np.asarray(time, dtype=float)
    values = np.asarray(values, dtype=float)
    grid = np.asarray(grid, dtype=float)
    if time.size < 2 or np.any(np.diff(time) <= 0):
        raise UserError("time must have at least 2 strictly increasing samples", file=source, key=name)
    tol = 1e-9 * max(1.0, abs(time[-1] - time[0]))
    if grid[0] < time[0] - tol or grid[-1] > time[-1] + tol:
        raise UserError(f"grid [{grid[0]:g}, {grid[-1]:g}] reaches outside the data "
                        f"[{time[0]:g}, {time[-1]:g}]", file=source, key=name)
    if not np.all(np.isfinite(values)):
        raise UserError("has NaN/inf values", file=source, key=name)
    return np.interp(grid, time, values)


def trial_span(time_aligned) -> tuple[float, float]:
    """(first, last) of an aligned time array."""
    return float(time_aligned[0]), float(time_aligned[-1])
