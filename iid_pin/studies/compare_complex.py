"""The outer loop against the single NLP: one problem file with ``[solver.outer]`` solved both ways, the
Complex method around the inner problem and IPOPT with the design parameters free (the same file without
its outer table), and the table of criterion, design, effort and wall time."""

import time
from dataclasses import dataclass, field, replace

import numpy as np

from iid_pin.problem.build import build_problem
from iid_pin.solve.driver import PreparedProblem, solve_problem
from iid_pin.problem.spec import load_problem
from iid_pin.nlp.criteria import CRITERIA
from iid_pin.solve.outer import solve_outer

#: IPOPT iterations of the single NLP
SINGLE_MAX_ITER = 1000


@dataclass
class Side:
    """One way of solving: criterion, design, evaluations (inner solves; 1 for the NLP), iterations,
    wall time (build included), status, and the solution's report (Result.summary)."""

    value: float
    design: dict
    evaluations: int
    iterations: int
    wall_time: float
    status: str
    summary: dict = field(default_factory=dict)


@dataclass
class Comparison:
    """Both sides of one problem file and how far apart they are."""

    name: str
    criterion: str
    outer: Side
    single: Side
    restart: Side                # the single NLP again, started at the Complex's best design
    bounds: dict                 # design parameter -> (lower, upper)

    @property
    def value_gap(self) -> float:
        """(outer − single) / |single|: > 0 when the Complex method stopped above the NLP's optimum."""
        return (self.outer.value - self.single.value) / abs(self.single.value)

    def design_gap(self) -> dict:
        """Per design parameter: |outer − single| as a fraction of its bound range."""
        return {n: abs(self.outer.design[n] - self.single.design[n]) / (hi - lo)
                for n, (lo, hi) in self.bounds.items()}

    @property
    def best_gap(self) -> float:
        """(outer − the better NLP) / |the better NLP|: the NLP can stop in a local optimum the Complex avoids."""
        best = min(self.single.value, self.restart.value)
        return (self.outer.value - best) / abs(best)

    @property
    def ratio(self) -> float:
        """Outer wall time over the single NLP's."""
        return self.outer.wall_time / self.single.solve.wall_time


def single_nlp(path, intervals: int | None = None, overrides=()) -> tuple[Side, dict]:
    """``path`` without its outer table, one NLP with the design free (``SINGLE_MAX_ITER`` IPOPT iterations:
    the file's ``max_iter`` is the inner solves'), as a Side; and the design bounds by parameter."""
    spec = load_problem(path, intervals=intervals, overrides=[*overrides, f"solver.max_iter={SINGLE_MAX_ITER}"])
    o = spec.outer
    by_name = {p.name: p for p in spec.parameters}
    started = time.perf_counter()
    single, _ = solve_problem(replace(spec, outer=None), out=None)
    side = Side(CRITERIA[o.criterion](single, o.term), {n: single.parameters.values[n] for n in o.parameters}, 1,
                single.solve.iterations, time.perf_counter() - started, single.status, dict(single.summary.values))
    return side, {n: (by_name[n].lower, by_name[n].upper) for n in o.parameters}


def outer_side(spec, out=None) -> Side:
    """``spec`` through its outer loop, as a Side (wall time with the build)."""
    started = time.perf_counter()
    result = solve_outer(spec, out=out)
    h = result.outer
    return Side(float(h.value), {n: result.parameters.values[n] for n in spec.outer.parameters}, len(h.point_values),
                result.solve.iterations, time.perf_counter() - started, result.status, dict(result.summary.values))


def compare(path, intervals: int | None = None, overrides=(), out=None) -> Comparison:
    """Solve ``path`` (a file with ``[solver.outer]``) through its outer loop and as one NLP."""
    spec = load_problem(path, intervals=intervals, overrides=overrides)
    single, bounds = single_nlp(path, intervals, overrides)
    outer = outer_side(spec, out)
    single_spec = load_problem(path, intervals=intervals, overrides=[*overrides, f"solver.max_iter={SINGLE_MAX_ITER}"])
    return Comparison(spec.name, spec.outer.criterion, outer, single, _restart(single_spec, outer.design), bounds)


def _restart(spec, design: dict) -> Side:
    """The single NLP from the solution at ``design`` (solved with the design fixed, then freed)."""
    return restarts_from(spec, [design])[0]


def restarts_from(spec, designs: list) -> list:
    """The single NLP from the solution at each of ``designs`` (solved with it fixed, then freed; one build)."""
    prepared = PreparedProblem(build_problem(replace(spec, outer=None)))
    o = spec.outer
    sides = []
    for design in designs:
        started = time.perf_counter()
        fixed = prepared.solve(parameters=design)
        result = prepared.solve(warm_start=prepared.last_x) if fixed.converged else fixed
        value = CRITERIA[o.criterion](result, o.term) if result.converged else float("nan")
        sides.append(Side(value, {n: result.parameters.values[n] for n in o.parameters}, 2,
                          fixed.solve.iterations + result.solve.iterations, time.perf_counter() - started,
                          result.status))
    return sides


def multistart(path, count: int, seed: int = 0, intervals: int | None = None, overrides=()) -> list:
    """The single NLP of ``path``, cold, from ``count`` designs drawn uniformly within the bounds (seeded; the
    rest of the built guess unchanged): where its local optima lie."""
    spec = load_problem(path, intervals=intervals, overrides=[*overrides, f"solver.max_iter={SINGLE_MAX_ITER}"])
    by_name = {p.name: p for p in spec.parameters}
    prepared = PreparedProblem(build_problem(replace(spec, outer=None)))
    built, start = prepared.built, prepared.built.layout
    o = spec.outer
    sides = []
    for row in np.random.default_rng(seed).random((count, len(o.parameters))):
        x0 = start.guess.copy()
        for n, u in zip(o.parameters, row):
            x0[built.layout.index("parameters", n)] = by_name[n].lower + u * (by_name[n].upper - by_name[n].lower)
        built.layout = replace(start, guess=x0)
        started = time.perf_counter()
        result = prepared.solve()
        value = CRITERIA[o.criterion](result, o.term) if result.converged else float("nan")
        sides.append(Side(value, {n: result.parameters.values[n] for n in o.parameters}, 1, result.solve.iterations,
                          time.perf_counter() - started, result.status))
    built.layout = start
    return sides


def multistart_table(name: str, sides: list, digits: int = 5) -> str:
    """The local optima the starts reached (values rounded to ``digits``), how often, and the failures."""
    found = {}
    for s in sides:
        if np.isfinite(s.value):
            found.setdefault(round(s.value, digits), []).append(s)
    lines = [f"| {name}: NLP local optimum | starts that reach it | median wall time s |", "|---|---|---|"]
    for value in sorted(found):
        lines.append(f"| {value:.{digits}f} | {len(found[value])} | "
                     f"{np.median([s.wall_time for s in found[value]]):.1f} |")
    failed = [s for s in sides if not np.isfinite(s.value)]
    lines.append(f"| failed | {len(failed)} | – |")
    return "\n".join(lines)


def table(rows: list) -> str:
    """A Markdown table of the comparisons, one block of lines per problem."""
    lines = ["| problem, criterion | side | criterion value | evaluations | iterations | wall time s | status |",
             "|---|---|---|---|---|---|---|"]
    for c in rows:
        for label, s in (("Complex", c.outer), ("single NLP", c.single), ("NLP from Complex's design", c.restart)):
            lines.append(f"| {c.name}, {c.criterion} | {label} | {s.value:.6f} | {s.evaluations} | "
                         f"{s.iterations} | {s.wall_time:.1f} | {s.status} |")
    lines += ["", "| problem | criterion gap (rel) | gap to the better NLP | wall-time ratio Complex/NLP | "
                  "largest design gap (of range) |", "|---|---|---|---|---|"]
    for c in rows:
        gaps = c.design_gap()
        worst = max(gaps, key=gaps.get)
        lines.append(f"| {c.name} | {c.value_gap:+.2e} | {c.best_gap:+.2e} | {c.ratio:.0f} | "
                     f"{gaps[worst]:.3f} ({worst}) |")
    names = list(rows[0].bounds) if rows else []
    lines += ["", "| problem | side | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
    for c in rows:
        for label, s in (("Complex", c.outer), ("single NLP", c.single), ("NLP from Complex's design", c.restart)):
            lines.append(f"| {c.name} | {label} | " + " | ".join(f"{s.design[n]:+.4f}" for n in names) + " |")
    return "\n".join(lines)


def inner_gap(path, design: dict, intervals: int | None = None, overrides=()) -> float:
    """The max-max criterion of ``path``'s own inner sharing (e.g. p = q = 2) at ``design``: how far a
    sharing other than the min-max one sits above the max-max optimum."""
    from iid_pin.solve.inner import build_inner, evaluate

    spec = load_problem(path, intervals=intervals, overrides=overrides)
    names = list(design)
    e = evaluate(build_inner(spec), names, np.array([design[n] for n in names]), None, "max_max", None)
    return float("nan") if e.value is None else e.value


@dataclass
class Variant:
    """The outer loop of a problem file under other settings (label: what changed)."""

    label: str
    outer: Side


def variants(path, settings: dict, intervals: int | None = None, overrides=(), out=None) -> list:
    """The outer loop of ``path`` once per entry of ``settings`` (label -> overrides on top of ``overrides``)."""
    return [Variant(label, outer_side(load_problem(path, intervals=intervals, overrides=[*overrides, *extra]), out))
            for label, extra in settings.items()]


def variant_table(name: str, reference: Side, bounds: dict, rows: list) -> str:
    """A Markdown table of the variants against ``reference`` (an NLP's optimum)."""
    lines = [f"| {name} setting | criterion value | gap to the NLP's {reference.value:.6f} | evaluations | "
             "wall time s | status | largest design gap (of range) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        gaps = {n: abs(r.outer.design[n] - reference.design[n]) / (hi - lo) for n, (lo, hi) in bounds.items()}
        worst = max(gaps, key=gaps.get)
        gap = (r.outer.value - reference.value) / abs(reference.value)
        lines.append(f"| {r.label} | {r.outer.value:.6f} | {gap:+.2e} | {r.outer.evaluations} | "
                     f"{r.outer.wall_time:.0f} | {r.outer.status} | {gaps[worst]:.3f} ({worst}) |")
    return "\n".join(lines)


def line_scan(inner, names: list, a, b, points: int = 21, criterion: str = "max_max") -> list:
    """The outer criterion at ``points`` designs evenly spaced on the segment from ``a`` to ``b`` (each inner
    solve warm-started from the one before; None where it failed): one basin (it decreases towards the
    better end) or two (it rises in between)."""
    from iid_pin.solve.inner import evaluate

    a, b = np.asarray(a, float), np.asarray(b, float)
    warm, values = None, []
    for t in np.linspace(0.0, 1.0, points):
        e = evaluate(inner, names, (1.0 - t) * a + t * b, warm, criterion, None)
        warm = e.x if e.value is not None else warm
        values.append(e.value)
    return values


def scan_row(label: str, values: list) -> str:
    """A Markdown row: the label, whether the values only decrease, their largest, and the values."""
    finite = [v for v in values if v is not None]
    falling = all(y <= x + 1e-9 for x, y in zip(values, values[1:]) if x is not None and y is not None)
    return (f"| {label} | {'yes' if falling else 'no'} | {max(finite):.5f} | "
            + " ".join("fail" if v is None else f"{v:.5f}" for v in values) + " |")
