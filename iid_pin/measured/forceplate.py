"""Force-plate processing of a vertical jump: body weight, COM kinematics by integration, events, height.

Steps (as the seed and the data's authors did):
1. body weight W = mean force over a quiet period: the LAST second for a squat jump (the subject stands
   still after landing), the FIRST second for a countermovement jump; mass m = W / g.
2. COM acceleration a = (F - W) / m.
3. velocity and displacement by trapezoidal integration: for a squat jump BACKWARD from the quiet standing
   at the end (v = 0, s = 0 there), for a countermovement jump forward from the quiet start.
4. flight: the longest run of samples below ``threshold`` (N) between two loaded phases; take-off is its
   first sample, landing the first sample after it.  Flight time T = t_landing - t_takeoff.
5. movement start: going back from the push-off, the force's last rise through W + 5 SD (SD of the quiet
   period), then back to the last sample at or below W.
6. jump height from take-off velocity h_v = v_to^2 / (2 g), from flight time h_T = g T^2 / 8.
7. impulse: cumulative integral of F / m from the movement start (N s/kg), force per mass F / m (N/kg).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.measured.readers import read_table, resolve_reference

G = 9.81


@dataclass
class JumpAnalysis:
    """Everything derived from one vertical-force record (time from the record's first sample)."""

    time: np.ndarray            # s
    force: np.ndarray           # N
    rate: float                 # Hz
    jump: str                   # 'sj' or 'cmj'
    body_weight: float          # N
    body_weight_sd: float       # N (SD over the quiet period)
    mass: float                 # kg
    acceleration: np.ndarray    # m/s^2
    velocity: np.ndarray        # m/s
    displacement: np.ndarray    # m (0 at the quiet period the integration starts from)
    force_per_kg: np.ndarray    # N/kg
    impulse_per_kg: np.ndarray  # N s/kg, cumulative from the movement start
    i_start: int
    i_takeoff: int
    i_landing: int
    threshold: float            # N

    @property
    def t_start(self) -> float:
        """Movement (push-off) start, s."""
        return float(self.time[self.i_start])

    @property
    def t_takeoff(self) -> float:
        """Take-off, s."""
        return float(self.time[self.i_takeoff])

    @property
    def t_landing(self) -> float:
        """Landing, s."""
        return float(self.time[self.i_landing])

    @property
    def flight_time(self) -> float:
        """Landing minus take-off, s."""
        return self.t_landing - self.t_takeoff

    @property
    def pushoff_time(self) -> float:
        """Take-off minus movement start, s."""
        return self.t_takeoff - self.t_start

    @property
    def takeoff_velocity(self) -> float:
        """COM vertical velocity at take-off, m/s."""
        return float(self.velocity[self.i_takeoff])

    @property
    def jump_height_velocity(self) -> float:
        """Rise of the COM after take-off from the take-off velocity, v^2 / 2g (m)."""
        return jump_height_from_velocity(self.takeoff_velocity)

    @property
    def jump_height_flight(self) -> float:
        """Rise of the COM after take-off from the flight time, g T^2 / 8 (m)."""
        return jump_height_from_flight_time(self.flight_time)

    def summary(self) -> dict[str, float]:
        """Headline numbers (SI units)."""
        return {
            "body_weight": self.body_weight, "mass": self.mass, "pushoff_time": self.pushoff_time,
            "flight_time": self.flight_time, "takeoff_velocity": self.takeoff_velocity,
            "jump_height_velocity": self.jump_height_velocity, "jump_height_flight": self.jump_height_flight,
        }


def jump_height_from_velocity(v_takeoff: float) -> float:
    """h = v^2 / (2 g): ballistic rise of the COM after take-off (0 for a non-positive v)."""
    return max(0.0, float(v_takeoff)) ** 2 / (2.0 * G)


def jump_height_from_flight_time(flight_time: float) -> float:
    """h = g T^2 / 8: rise of the COM for a flight of T seconds (take-off and landing at one height)."""
    return G * float(flight_time) ** 2 / 8.0


def body_weight(force, rate: float, quiet: str = "last", duration: float = 1.0) -> tuple[float, float]:
    """Mean and SD of the force over the first or last ``duration`` seconds (quiet standing)."""
    force = np.asarray(force, dtype=float)
    n = int(round(duration * rate))
    if n < 2 or n > force.size:
        raise UserError(f"the record ({force.size / rate:.3g} s) is shorter than the quiet period "
                        f"({duration:g} s) used for body weight", key="force")
    seg = force[-n:] if quiet == "last" else force[:n]
    return float(np.mean(seg)), float(np.std(seg))


def cumulative_trapezoid(y, dt: float, backward: bool = False) -> np.ndarray:
    """Running trapezoidal integral of y with step dt: 0 at the first sample (or the last, backward)."""
    y = np.asarray(y, dtype=float)
    steps = 0.5 * (y[1:] + y[:-1]) * dt
    out = np.zeros_like(y)
    if backward:
        out[:-1] = -np.cumsum(steps[::-1])[::-1]
    else:
        out[1:] = np.cumsum(steps)
    return out


def detect_takeoff_landing(force, threshold: float = 20.0) -> tuple[int, int]:
    """Take-off and landing indices: the longest run of samples below ``threshold`` (N) that has a loaded
    phase before and after it is the flight; take-off is its first sample, landing the first one after it."""
    force = np.asarray(force, dtype=float)
    below = np.concatenate([[False], force < threshold, [False]])
    edges = np.flatnonzero(np.diff(below.astype(np.int8)))
    starts, ends = edges[0::2], edges[1::2]  # run k covers samples starts[k] .. ends[k]-1
    inside = (starts > 0) & (ends < force.size)
    if not inside.any():
        if starts.size and starts[0] == 0:
            raise UserError(f"the record starts in the air (force below {threshold:g} N at t = 0) "
                            "and has no flight between loaded phases", key="force")
        raise UserError(f"no flight phase: the force never drops below {threshold:g} N between two loaded "
                        "phases (check the units, N, and --threshold)", key="force")
    k = int(np.argmax(np.where(inside, ends - starts, -1)))
    return int(starts[k]), int(ends[k])


def detect_start(force, i_takeoff: int, weight: float, sd: float, k: float = 5.0) -> int:
    """Movement start: back from take-off to the last rise through W + k SD, then to the last F <= W."""
    force = np.asarray(force, dtype=float)
    level = weight + max(k * sd, 0.01 * weight)
    seg = force[: i_takeoff + 1]
    ipeak = int(np.argmax(seg))
    quiet = np.flatnonzero(seg[:ipeak] <= level)
    if quiet.size == 0:
        raise UserError("no quiet period before the push-off: cannot find the movement start", key="force")
    i = int(quiet[-1])
    while i > 0 and force[i] > weight:
        i -= 1
    return i


def analyse_jump(force, rate: float, jump: str = "sj", threshold: float = 20.0,
                 quiet_duration: float = 1.0, source: str | None = None) -> JumpAnalysis:
    """Process a vertical-force record (N, sampled at ``rate`` Hz) of a squat ('sj') or countermovement ('cmj') jump."""
    force = np.asarray(force, dtype=float).reshape(-1)
    jump = jump.lower()
    if jump not in ("sj", "cmj"):
        raise UserError(f"unknown jump type '{jump}' (sj or cmj)", file=source, key="--jump")
    if not (rate > 0 and math.isfinite(rate)):
        raise UserError(f"sampling rate must be positive, got {rate}", file=source, key="--rate")
    if not np.all(np.isfinite(force)):
        raise UserError("the force has NaN values", file=source, key="force")
    try:
        w, sd = body_weight(force, rate, "last" if jump == "sj" else "first", quiet_duration)
        if w <= threshold:
            raise UserError(f"body weight from the quiet period is {w:.3g} N: not a person standing on the plate",
                            key="force")
        i_to, i_land = detect_takeoff_landing(force, threshold)
        i_start = detect_start(force, i_to, w, sd) if jump == "sj" else _cmj_start(force, i_to, w, sd)
    except UserError as exc:
        raise UserError(exc.detail, file=source or exc.file, key=exc.key) from None
    dt = 1.0 / rate
    m = w / G
    acc = (force - w) / m
    backward = jump == "sj"
    vel = cumulative_trapezoid(acc, dt, backward=backward)
    disp = cumulative_trapezoid(vel, dt, backward=backward)
    fkg = force / m
    imp = cumulative_trapezoid(fkg, dt)
    imp = imp - imp[i_start]
    imp[:i_start] = 0.0
    time = np.arange(force.size) * dt
    return JumpAnalysis(time, force, float(rate), jump, w, sd, m, acc, vel, disp, fkg, imp,
                        i_start, i_to, i_land, float(threshold))


def _cmj_start(force, i_takeoff: int, weight: float, sd: float, k: float = 5.0) -> int:
    """CMJ start: the first departure from W by more than k SD (the unweighting dip or a rise)."""
    force = np.asarray(force, dtype=float)
    level = max(k * sd, 0.01 * weight)
    off = np.flatnonzero(np.abs(force[:i_takeoff] - weight) > level)
    if off.size == 0:
        raise UserError("no movement before take-off", key="force")
    i = int(off[0])
    while i > 0 and abs(force[i] - weight) > sd:
        i -= 1
    return i


def vertical_force(table, columns: list[str] | None = None) -> tuple[np.ndarray, list[str]]:
    """The total vertical ground force of a Table (sum over plates) and the column names used.

    Looks for, case-insensitively: Fz / vGRF / GRF_z / Force_z, OpenSim's ``*ground_force_vy`` (OpenSim's
    y is up), ``FP<i>`` / ``FP<i>_Fz`` (one per plate, summed), or the single data column of a one-column
    file.  ``columns`` names them explicitly.
    """
    if columns:
        cols = [_column_name(table, c) for c in columns]
        return np.sum([table.columns[c] for c in cols], axis=0), cols
    names = list(table.columns)
    low = {n: re.sub(r"[\(\[].*?[\)\]]", "", n.lower()).replace(" ", "").rstrip("_") for n in names}
    picks = [n for n in names if low[n] in ("fz", "vgrf", "grf_z", "grfz", "force_z", "forcez", "fz_total")]
    if not picks:
        picks = [n for n in names if low[n].endswith("ground_force_vy")]
    if not picks:
        picks = [n for n in names if _plate_vertical(low[n])]
    if not picks and len(names) == 1:
        picks = names
    if not picks:
        raise UserError("no vertical force column found (looked for Fz, vGRF, *ground_force_vy, FP1, FP2, ...; "
                        f"columns: {', '.join(names)}); name it with --force-column", file=table.path, key="force")
    return np.sum([table.columns[c] for c in picks], axis=0), picks


def _plate_vertical(name: str) -> bool:
    return re.fullmatch(r"(fp|plate|forceplate)\d+(_?fz)?", name) is not None


def _column_name(table, name: str) -> str:
    table.column(name)  # raises a UserError naming the file and column when missing
    return next(k for k in table.columns if k == name or k.lower() == name.lower())


def analyse_table(table, jump: str = "sj", threshold: float = 20.0, columns: list[str] | None = None) -> JumpAnalysis:
    """Force-plate analysis of a Table on a uniform time base."""
    force, _ = vertical_force(table, columns)
    time = np.asarray(table.time, dtype=float)
    if time.size < 3:
        raise UserError("too few samples for force-plate processing", file=table.path, key="time")
    rate = table.rate or (time.size - 1) / float(time[-1] - time[0])
    uniform = time[0] + np.arange(time.size) / rate
    if np.max(np.abs(time - uniform)) > 0.5 / rate:
        raise UserError("force-plate processing needs uniformly sampled data (gaps or jitter in the time column)",
                        file=table.path, key="time")
    analysis = analyse_jump(force, rate, jump, threshold, source=table.path)
    analysis.time = np.array(table.time, dtype=float)
    return analysis



def reference_body_mass(reference: str) -> float:
    """Body mass (kg) of the subject of a force-plate reference (a table file or a bundled name): the body
    weight over the quiet period, divided by g. For a problem file whose subject mass follows a reference."""
    path, named = resolve_reference(reference)
    table = read_table(path, rate=named.rate if named is not None else None)
    table.path = str(reference) if named is not None else str(path)
    try:
        _, used = vertical_force(table)
    except UserError:
        raise UserError("has no vertical force to weigh the subject", file=table.path, key="force") from None
    return float(analyse_table(table, named.jump if named is not None else "sj", columns=used).mass)
