"""Box's constrained Complex method (M. J. Box 1965, "A new method of constrained optimization and a
comparison with other methods", Computer J. 8(1) 42-52): derivative-free minimization of f(x) within
explicit bounds l <= x <= u and implicit constraints that are known only by evaluating a point.

Options, all off by default (then it is Box's method): Krus and Andersson's Complex-RF (P. Krus, J.
Andersson, "Optimizing optimization for design optimization", ASME DETC 2003; J. Andersson, "Multiobjective
optimization in engineering design", Linköping 2001) adds a random perturbation to every new point,
proportional to the complex's spread (``randomization``), and ages the values of the vertices that stay
(``forgetting``); ``restart_scatter`` puts a restart's fresh complex in a box around the best vertex;
``starts`` runs independent complexes (multi-start: seeds seed, seed + 1, ...) and keeps the best.
``initial = "feasible_random"`` draws the starting vertices until k of them are feasible (a global stage
for problems where almost every random point violates an implicit constraint, so that Box's start pulls
them all to x0), within ``initial_scatter`` of each bound range around x0.

``fun(x)`` returns the value of a point; None, NaN or inf marks a point that violates an implicit
constraint (in the outer loop: an inner solve that failed). The k starting vertices are evaluated together
through ``map_fn(fun, points)`` (a process pool's or a Dask client's map); the iterations then move one
point at a time, as Box's method does.
"""

import time
from dataclasses import dataclass

import numpy as np

#: a point is set this fraction of its bound range inside a bound it crossed (Box's small distance δ)
INSIDE = 1e-6
#: halvings towards the centroid before a failing point goes halfway towards the best vertex instead
#: (Guin 1968's remedy for a centroid outside a non-convex feasible region), and as many again before
#: the method gives up ("Stalled")
HALVINGS = 10

#: how the starting vertices are found: Box's (random, the infeasible ones moved halfway towards the
#: feasible ones) or random draws until k are feasible (then Box's for the rest)
INITIAL = ("box", "feasible_random")

CONVERGED, BUDGET, INTERRUPTED = "Converged", "Budget_Exhausted", "Interrupted_By_User"
STALLED, NO_FEASIBLE_START, TIME_LIMIT = "Stalled", "No_Feasible_Start", "Time_Limit_Reached"


@dataclass(frozen=True)
class ComplexOptions:
    """Settings of the method; ``k`` None means 2n vertices."""

    k: int | None = None
    alpha: float = 1.3           # over-reflection through the centroid of the other vertices
    value_tol: float = 1e-6      # spread of the vertices' values, relative to max(1, |best value|)
    point_tol: float = 1e-4      # spread of the vertices, as a fraction of each variable's bound range
    patience: int = 5            # iterations in a row with both spreads below tolerance to stop
    budget: int = 1000           # evaluations at most (the starting vertices included)
    seed: int = 0                # of the numpy Generator that scatters the starting vertices
    restarts: int = 0            # after convergence: a fresh complex around the best vertex, this many times
    time_limit: float | None = None   # s of wall time at most (checked between evaluations)
    randomization: float = 0.0   # Complex-RF's R: noise of ±R/2 of the complex's spread on each new point
    forgetting: float = 0.0      # Complex-RF's γ: the values of the vertices that stay worsen each iteration
    restart_scatter: float = 1.0  # a restart's fresh points: in this fraction of each bound range around the best
    starts: int = 1              # independent complexes (seeds seed, seed + 1, ...), the budget shared; the best wins
    initial: str = "box"         # the starting vertices: "box" (Box's) or "feasible_random" (drawn until feasible)
    initial_draws: int | None = None   # feasible_random: random draws at most per start (None: 10 k), in the budget
    initial_scatter: float = 1.0  # the starting vertices: in this fraction of each bound range around x0


@dataclass(frozen=True)
class Iteration:
    """The complex after one iteration (index 0: the starting complex)."""

    index: int
    vertices: np.ndarray         # (k, n)
    values: np.ndarray           # (k,)
    evaluations: int             # evaluations so far
    value_spread: float
    point_spread: float


@dataclass(frozen=True)
class ComplexResult:
    """The best vertex, how the run ended, every iteration and every evaluated point."""

    x: np.ndarray | None         # None when no feasible point was found
    value: float
    status: str
    converged: bool
    iterations: int
    evaluations: int
    history: list                # Iteration, one per iteration
    points: np.ndarray           # (E, n) every evaluated point, in order
    point_values: np.ndarray     # (E,) their values, NaN where an implicit constraint was violated
    wall_time: float


def check_options(options: ComplexOptions, lower, upper, x0=None) -> tuple[np.ndarray, np.ndarray, int]:
    """Bounds as arrays and the number of vertices; ValueError naming the bad option."""
    lower, upper = np.asarray(lower, float).ravel(), np.asarray(upper, float).ravel()
    n = lower.size
    if n < 1 or upper.size != n:
        raise ValueError(f"lower and upper must have the same length >= 1 (got {lower.size} and {upper.size})")
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
        raise ValueError("every variable needs finite explicit bounds (the starting vertices are scattered in them)")
    if np.any(lower >= upper):
        j = int(np.argmax(lower >= upper))
        raise ValueError(f"variable {j}: lower ({lower[j]}) must be < upper ({upper[j]})")
    k = 2 * n if options.k is None else options.k
    if k < n + 1:
        raise ValueError(f"k = {k} vertices: the complex needs at least n + 1 = {n + 1}")
    if options.budget <= 0:
        raise ValueError(f"budget = {options.budget}: it must be > 0")
    if options.budget < k:
        raise ValueError(f"budget = {options.budget} is less than the k = {k} starting vertices")
    if not options.alpha > 0:
        raise ValueError(f"alpha = {options.alpha}: it must be > 0 (Box: 1.3)")
    if options.patience < 1 or options.value_tol < 0 or options.point_tol < 0:
        raise ValueError("patience must be >= 1 and the tolerances >= 0")
    if options.restarts < 0:
        raise ValueError(f"restarts = {options.restarts}: it must be >= 0")
    if options.time_limit is not None and not options.time_limit > 0:
        raise ValueError(f"time_limit = {options.time_limit}: it must be > 0 s")
    if not options.randomization >= 0 or not options.forgetting >= 0:
        raise ValueError(f"randomization = {options.randomization}, forgetting = {options.forgetting}: "
                         "they must be >= 0 (Krus and Andersson: 0.3 each)")
    if options.starts < 1:
        raise ValueError(f"starts = {options.starts}: it must be >= 1")
    if options.budget < options.starts * k:
        raise ValueError(f"budget = {options.budget} is less than starts × k = {options.starts} × {k} starting vertices")
    if not 0 < options.restart_scatter <= 1:
        raise ValueError(f"restart_scatter = {options.restart_scatter}: it must be in (0, 1]")
    if options.initial not in INITIAL:
        raise ValueError(f"initial = {options.initial!r}: it must be one of {', '.join(INITIAL)}")
    if options.initial_draws is not None and options.initial_draws < 1:
        raise ValueError(f"initial_draws = {options.initial_draws}: it must be >= 1")
    if not 0 < options.initial_scatter <= 1:
        raise ValueError(f"initial_scatter = {options.initial_scatter}: it must be in (0, 1]")
    if x0 is not None:
        x0 = np.asarray(x0, float).ravel()
        if x0.size != n or np.any(x0 < lower) or np.any(x0 > upper):
            raise ValueError(f"x0 = {x0.tolist()} must have {n} entries within the bounds")
    return lower, upper, k


def inside(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """``x`` with every coordinate beyond a bound set just inside that bound."""
    delta = INSIDE * (upper - lower)
    return np.where(x < lower, lower + delta, np.where(x > upper, upper - delta, x))


def spreads(vertices: np.ndarray, values: np.ndarray, lower, upper) -> tuple[float, float]:
    """(value spread relative to max(1, |best|), largest vertex spread as a fraction of the bound range)."""
    value = float((values.max() - values.min()) / max(1.0, abs(values.min())))
    point = float(np.max((vertices.max(axis=0) - vertices.min(axis=0)) / (upper - lower)))
    return value, point


def _value(v) -> float:
    """A point's value as a float; NaN for a violated implicit constraint."""
    v = np.nan if v is None else float(v)
    return v if np.isfinite(v) else np.nan


class _Run:
    """The state of one minimization: evaluations so far and the archive of evaluated points."""

    def __init__(self, fun, map_fn, budget: int, stop, deadline=None):
        self.fun, self.map_fn, self.budget, self.stop, self.deadline = fun, map_fn, budget, stop, deadline
        self.points, self.values = [], []

    @property
    def left(self) -> int:
        return self.budget - len(self.values)

    def stopped(self) -> bool:
        return self.stop is not None and self.stop.is_set()

    def many(self, points: list) -> list:
        values = [_value(v) for v in self.map_fn(self.fun, [p.copy() for p in points])]
        self.points += [p.copy() for p in points]
        self.values += values
        return values

    def single(self, x: np.ndarray) -> float:
        value = _value(self.fun(x.copy()))
        self.points.append(x.copy())
        self.values.append(value)
        return value


def _out_of_time(run) -> str:
    """BUDGET, INTERRUPTED or TIME_LIMIT when the run must end now, else ""."""
    if run.left <= 0:
        return BUDGET
    if run.stopped():
        return INTERRUPTED
    if run.deadline is not None and time.perf_counter() >= run.deadline:
        return TIME_LIMIT
    return ""


def _retreat(x, centroid, best, tries: int):
    """Halfway towards the centroid (Box), after HALVINGS tries towards the best vertex; None: give up."""
    if tries > 2 * HALVINGS:
        return None
    return 0.5 * (x + (centroid if tries <= HALVINGS else best))


def _scatter_box(lower, upper, x, fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """A box of ``fraction`` of each bound range centred on ``x``, shifted to lie within the bounds (the bounds
    themselves for a fraction of 1)."""
    if fraction >= 1:
        return lower, upper
    width = fraction * (upper - lower)
    low = np.clip(x - 0.5 * width, lower, upper - width)
    return low, low + width


def _draw(rng, box, count: int) -> np.ndarray:
    """``count`` points uniform in ``box`` (low, high)."""
    low, high = box
    return low + rng.random((count, low.size)) * (high - low)


def _pull_in(run: _Run, vertices, values) -> tuple[np.ndarray | None, np.ndarray | None, str]:
    """Box's start: the vertices that violate an implicit constraint moved halfway towards the centroid of
    the feasible ones (after HALVINGS, towards the best) until all are feasible, evaluated in batches."""
    tries = np.zeros(len(values), int)
    while np.isnan(values).any():
        feasible = ~np.isnan(values)
        if not feasible.any():
            return None, None, NO_FEASIBLE_START
        if _out_of_time(run):
            return vertices, values, _out_of_time(run)
        centroid = vertices[feasible].mean(axis=0)
        best = vertices[int(np.nanargmin(values))]
        bad = [int(i) for i in np.flatnonzero(~feasible)][:run.left]
        if not bad:
            return vertices, values, BUDGET
        for i in bad:
            tries[i] += 1
            moved = _retreat(vertices[i], centroid, best, tries[i])
            if moved is None:
                return vertices, values, STALLED
            vertices[i] = moved
        values[bad] = run.many([vertices[i] for i in bad])
    return vertices, values, ""


def _start(run: _Run, lower, upper, k: int, x0, rng, box=None) -> tuple[np.ndarray | None, np.ndarray | None, str]:
    """Box's starting complex: x0 (if given) and random points within ``box`` (default: the bounds), those
    that violate an implicit constraint moved halfway towards the centroid of the feasible ones."""
    vertices = _draw(rng, (lower, upper) if box is None else box, k)
    if x0 is not None:
        vertices[0] = x0
    return _pull_in(run, vertices, np.array(run.many(list(vertices))))


def _feasible_start(run: _Run, k: int, x0, rng, box, draws: int) -> tuple:
    """The starting complex from random draws: x0 (if given) and points drawn uniformly in ``box``, in
    batches of as many as are still missing, until k are feasible or ``draws`` points were drawn; the
    missing vertices are then the last infeasible draws (and, with fewer than that, new random points),
    moved in by Box's halving (``_pull_in``)."""
    kept, failed = [], []                  # (point, value) of the feasible ones; the infeasible points

    def sort_in(points):
        for x, value in zip(points, run.many(list(points))):
            if np.isnan(value):
                failed.append(x)
            else:
                kept.append((x, value))

    if x0 is not None:
        sort_in([np.asarray(x0, float)])
    while len(kept) < k and draws > 0 and not _out_of_time(run):
        batch = _draw(rng, box, min(k - len(kept), draws, run.left))
        draws -= len(batch)
        sort_in(batch)
    missing = k - len(kept)
    points, values = [x for x, _ in kept], [v for _, v in kept]
    if missing == 0:
        return np.array(points), np.array(values), ""
    if _out_of_time(run):                  # cut short (budget, time, Ctrl-C): keep what was found
        return (np.array(points), np.array(values), _out_of_time(run)) if kept else (None, None, _out_of_time(run))
    rest = failed[max(len(failed) - missing, 0):]
    fresh = list(_draw(rng, box, missing - len(rest)))      # too few draws failed: Box's random points
    rest_values = [np.nan] * len(rest) + (run.many(fresh) if fresh else [])
    return _pull_in(run, np.array(points + rest + fresh), np.array(values + rest_values))


def initial_draws(options: ComplexOptions, k: int) -> int:
    """The random draws per start of a feasible_random start (default 10 k); 0 for Box's start."""
    if options.initial != "feasible_random":
        return 0
    return 10 * k if options.initial_draws is None else options.initial_draws


def _initial(run: _Run, lower, upper, k: int, x0, rng, options: ComplexOptions) -> tuple:
    """A start's complex as ``options.initial`` says, within ``initial_scatter`` of the ranges around x0
    (the centre of the bounds without x0)."""
    centre = 0.5 * (lower + upper) if x0 is None else np.asarray(x0, float)
    box = _scatter_box(lower, upper, centre, options.initial_scatter)
    if options.initial == "box":
        return _start(run, lower, upper, k, x0, rng, box)
    return _feasible_start(run, k, x0, rng, box, initial_draws(options, k))


def _forgetting_rate(options: ComplexOptions, k: int) -> float:
    """Krus and Andersson's K = 1 − (α/2)^(γ/k): each iteration the vertices' ranking values rise by K times
    their spread, so a vertex that stays long enough becomes the worst whatever its value."""
    return 1.0 - (options.alpha / 2.0) ** (options.forgetting / k) if options.forgetting > 0 else 0.0


def _noise(rng, vertices, lower, upper, size: float) -> np.ndarray | float:
    """Complex-RF's perturbation, uniform in ±size/2 of each bound range times the complex's largest relative
    spread (the largest over the variables, not each one's: a complex that collapsed in one direction along a
    ridge opens up again in it). 0 (and no random draw, so Box's runs stay as they were) when size is 0."""
    if size <= 0:
        return 0.0
    spread = np.max((vertices.max(axis=0) - vertices.min(axis=0)) / (upper - lower))
    return size * spread * (upper - lower) * (rng.random(lower.size) - 0.5)


def _iterate(run, vertices, values, lower, upper, options, history, progress, rng) -> str:
    """Box's iterations on the complex (changed in place) until it converges or must end; its status. With
    Complex-RF's options, each new point is perturbed (by half as much at every retreat, so a retreat still
    reaches the centroid when the region there is convex) and the vertices are ranked
    by their aged values."""
    k = len(values)
    aged = values.copy()                   # the ranking values: the values plus the forgetting's ageing
    rate = _forgetting_rate(options, k)
    calm = 0
    while True:
        status = CONVERGED if calm >= options.patience else _out_of_time(run)
        if status:
            return status
        aged += rate * (aged.max() - aged.min())
        worst = int(np.argmax(aged))
        others = np.arange(k) != worst
        centroid = vertices[others].mean(axis=0)
        best = vertices[int(np.argmin(values))]
        step = centroid + options.alpha * (centroid - vertices[worst])
        x = inside(step + _noise(rng, vertices, lower, upper, options.randomization), lower, upper)
        tries = 0
        while True:
            value = run.single(x)
            if not np.isnan(value) and value <= aged[others].max():
                break                      # feasible and no longer the worst: accepted
            tries += 1
            x = _retreat(x, centroid, best, tries)
            status = STALLED if x is None else _out_of_time(run)
            if status:
                return status
            size = options.randomization * 0.5 ** tries   # it shrinks with the step: the retreat still ends
            x = inside(x + _noise(rng, vertices, lower, upper, size), lower, upper)
        vertices[worst], values[worst], aged[worst] = x, value, value
        record = Iteration(len(history), vertices.copy(), values.copy(), len(run.values),
                           *spreads(vertices, values, lower, upper))
        history.append(record)
        calm = calm + 1 if record.value_spread <= options.value_tol and record.point_spread <= options.point_tol else 0
        if progress is not None:
            progress(record)


def _best_seen(run: _Run, x, value: float, first: int = 0) -> tuple[np.ndarray, float]:
    """``x`` and ``value``, or the best point evaluated since evaluation ``first`` (this start's) if it is
    better (the forgetting can drop the best vertex from the complex; without it the best vertex is the best
    point seen)."""
    values = np.array(run.values[first:])
    if values.size == 0 or np.isnan(values).all() or not np.nanmin(values) < value:
        return x, value
    i = int(np.nanargmin(values))
    return run.points[first + i].copy(), float(values[i])


def _one_start(run, lower, upper, k, x0, options, rng, history, progress) -> tuple:
    """One complex from its random start (with its restarts): (best x, best value, status, incomplete), where
    incomplete is True for a start that never had a whole feasible complex (x None if nothing was feasible)."""
    first = len(run.values)
    vertices, values, status = _initial(run, lower, upper, k, x0, rng, options)
    if status:
        best = None if values is None or np.isnan(values).all() else int(np.nanargmin(values))
        return (None if best is None else vertices[best].copy(), np.nan if best is None else float(values[best]),
                status, True)
    for restart in range(options.restarts + 1):
        history.append(Iteration(len(history), vertices.copy(), values.copy(), len(run.values),
                                 *spreads(vertices, values, lower, upper)))
        if progress is not None:
            progress(history[-1])
        status = _iterate(run, vertices, values, lower, upper, options, history, progress, rng)
        best = int(np.argmin(values))
        x, value = _best_seen(run, vertices[best].copy(), float(values[best]), first)
        if restart > 0 and value >= previous - options.value_tol * max(1.0, abs(previous)):
            break                          # the fresh complex came back to the same best: accepted
        if status != CONVERGED or restart == options.restarts:
            break
        previous = value
        if run.left < k:
            status = BUDGET                # not enough evaluations left for a fresh complex
            break
        box = _scatter_box(lower, upper, x, options.restart_scatter)
        fresh, fresh_values, start_status = _start(run, lower, upper, k, x, rng, box)
        if start_status:                   # no whole fresh complex (budget, time, Ctrl-C): keep the best seen
            status = start_status
            if fresh_values is not None and np.nanmin(fresh_values, initial=np.inf) < value:
                best = int(np.nanargmin(fresh_values))
                x, value = fresh[best].copy(), float(fresh_values[best])
            break
        vertices, values = fresh, fresh_values
    return x, value, status, False


def minimize(fun, lower, upper, x0=None, options: ComplexOptions = ComplexOptions(), map_fn=map,
             stop=None, progress=None) -> ComplexResult:
    """Minimize ``fun`` over the box [lower, upper] and its implicit constraints by Box's Complex method.

    ``x0``: a feasible starting point (Box's first vertex), else all k vertices are random. ``map_fn(fun,
    points)`` evaluates the starting vertices (default: one after the other). ``stop``: a threading.Event
    that ends the run between evaluations, keeping the best vertex. ``progress(iteration)`` is called after
    every iteration with its Iteration record.

    With ``options.restarts``, a converged complex is replaced by a fresh one, the best vertex and k − 1
    new random points (Box's remedy for a complex that collapsed early, far from the optimum; within
    ``options.restart_scatter`` of each bound range around the best vertex), until a
    restart no longer improves the best value by more than ``value_tol``·max(1, |best|), or the restarts, the
    budget or the time run out. The history runs on through the restarts.

    With ``options.starts`` = S > 1 (multi-start), S independent complexes run one after the other, start j
    as the run of seed + j would (x0 its first vertex, its own Generator), each with an equal share of the
    evaluations left ((budget − used)/(S − j): what a start that converged early leaves goes to the next);
    the answer is the best of all, with the status of the start that found it (Interrupted or
    Time_Limit_Reached when the run was cut short). The history runs on through the starts."""
    lower, upper, k = check_options(options, lower, upper, x0)
    started = time.perf_counter()
    deadline = None if options.time_limit is None else started + options.time_limit
    run = _Run(fun, map_fn, options.budget, stop, deadline)
    x0 = None if x0 is None else np.asarray(x0, float)
    history, best = [], None               # best: (x, value, status, incomplete)
    for j in range(options.starts):
        run.budget = len(run.values) + (options.budget - len(run.values)) // (options.starts - j)
        found = _one_start(run, lower, upper, k, x0, options, np.random.default_rng(options.seed + j), history,
                           progress)
        if best is None or (found[0] is not None and (best[0] is None or found[1] < best[1])):
            best = found
        cut = found[2] in (INTERRUPTED, TIME_LIMIT)
        run.budget = options.budget
        if cut:
            best = (*best[:2], found[2], best[3])
            break
    x, value, status, incomplete = best
    return ComplexResult(x, value, status, status == CONVERGED and not incomplete, max(len(history) - 1, 0),
                         len(run.values), history, np.array(run.points).reshape(len(run.points), -1),
                         np.array(run.values), time.perf_counter() - started)
