"""The outer loop of a problem with ``[solver.outer] method = "complex"``: Box's Complex method over the
design parameters; each evaluation solves the inner problem (built once) with those parameters fixed,
warm-started from the solution at the nearest evaluated design, and reads the outer criterion from it.
The starting vertices are evaluated in parallel on Dask workers, the iterations here."""

import contextlib
import sys
import time
from collections import deque
from dataclasses import fields, replace

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.result import OuterHistory, Result, Summary
from iid_pin.nlp.complex import ComplexOptions, initial_draws, minimize
from iid_pin.solve.inner import Evaluation, build_inner, evaluate

#: solutions kept for warm starts: the most recent successful evaluations (the complex moves locally)
WARM_ARCHIVE = 64


class OuterEvaluator:
    """The Complex method's function: one design -> the criterion (None: the inner solve failed). Keeps
    every evaluation's status, the recent solutions for warm starts and the best evaluation."""

    def __init__(self, inner, outer, lower, upper, pool=None, stop=None):
        self.inner, self.outer, self.pool, self.stop = inner, outer, pool, stop
        self.lower, self.upper = lower, upper
        self.records: list[Evaluation] = []
        self.archive = deque(maxlen=WARM_ARCHIVE)
        self.best: Evaluation | None = None

    def warm_start(self, design: np.ndarray):
        """The solution at the nearest evaluated design (scaled by the bound ranges), or None (cold)."""
        if not self.archive:
            return None
        scale = self.upper - self.lower
        distances = [np.linalg.norm((design - d) / scale) for d, _ in self.archive]
        return self.archive[int(np.argmin(distances))][1]

    def _task(self, design):
        o = self.outer
        return o.parameters, design, self.warm_start(design), o.criterion, o.term

    def __call__(self, design: np.ndarray) -> float | None:
        return self._record(design, evaluate(self.inner, *self._task(design)))

    def many(self, _fun, designs: list) -> list:
        """A batch (the starting vertices, or those moved inwards): on the Dask workers when there are any."""
        tasks = [self._task(d) for d in designs]     # warm starts from before the batch, wherever it runs
        if self.pool is None:
            evaluations = [evaluate(self.inner, *task) for task in tasks]
        else:
            evaluations = self.pool.map(tasks, self.stop)
        return [self._record(d, e) for d, e in zip(designs, evaluations)]

    def _record(self, design, evaluation: Evaluation) -> float | None:
        self.records.append(replace(evaluation, x=None, result=None))
        if evaluation.value is not None:
            self.archive.append((np.array(design, float), evaluation.x))
            if self.best is None or evaluation.value < self.best.value:
                self.best = evaluation
        return evaluation.value


@contextlib.contextmanager
def _pool(workers: int, client, spec, guess):
    """A WorkerPool on ``client``, on a LocalCluster of ``workers`` processes, or None (workers = 0)."""
    if workers == 0 and client is None:
        yield None
        return
    from iid_pin.solve.parallel import WorkerPool, local_client   # Dask only where it is used

    with contextlib.ExitStack() as stack:
        if client is None:
            client = stack.enter_context(local_client(workers))
        pool = WorkerPool(client, spec, guess)
        stack.callback(pool.close)
        yield pool


def _progress(out, started):
    def line(it):
        print(f"  outer {it.index:4d}  evaluations {it.evaluations:5d}  best {np.min(it.values):+.6e}  "
              f"spread value {it.value_spread:.1e} point {it.point_spread:.1e}  "
              f"{time.perf_counter() - started:6.1f} s", file=out, flush=True)
    return line if out is not None else None


def solve_outer(spec, out=None, stop=None, client=None) -> Result:
    """Run the outer loop of ``spec`` (its ``outer`` settings); the Result is the inner solution at the best
    vertex with the outer history, solver "complex". ``client``: a Dask client to use instead of a
    LocalCluster. ``stop`` (a threading.Event) ends the run keeping the best vertex, not converged."""
    o = spec.outer
    started = time.perf_counter()
    by_name = {p.name: p for p in spec.parameters}
    lower = np.array([by_name[n].lower for n in o.parameters])
    upper = np.array([by_name[n].upper for n in o.parameters])
    x0 = np.array([by_name[n].value for n in o.parameters])
    options = ComplexOptions(**{f.name: getattr(o, f.name) for f in fields(ComplexOptions)})   # same names
    # No coarse solve of the whole problem first (solve_problem's mesh continuation): it would optimize the
    # design too, and hand every inner solve the single NLP's answer as its start.
    inner = build_inner(spec, None, stop)        # here: user errors of the build surface before any worker
    if stop is not None and stop.is_set():
        raise KeyboardInterrupt                    # Ctrl-C before anything was evaluated: nothing to keep
    k = o.k or 2 * len(o.parameters)
    starts = "" if o.starts == 1 else f", {o.starts} independent starts"
    where = "in this process" if o.workers == 0 and client is None else \
        ("on the given Dask client" if client is not None else f"on {o.workers} Dask worker processes")
    if out is not None:
        print(f"{spec.name}: complex over {', '.join(o.parameters)}, criterion {o.criterion}"
              f"{'' if o.term is None else ' ' + o.term}, {k} vertices (evaluated {where}), "
              f"budget {o.budget}{starts}", file=out, flush=True)
    with _pool(o.workers, client, spec, None) as pool:
        evaluator = OuterEvaluator(inner, o, lower, upper, pool, stop)
        run = minimize(evaluator, lower, upper, x0, options, map_fn=evaluator.many, stop=stop,
                       progress=_progress(out, started))
    if evaluator.best is None:
        if stop is not None and stop.is_set():
            raise KeyboardInterrupt
        statuses = sorted({r.status for r in evaluator.records})
        raise UserError(f"no design could be evaluated: the inner solve failed at all {run.evaluations} "
                        f"designs tried ({', '.join(statuses)}); give the design parameters values at which the "
                        "problem solves", file=spec.path, key="solver.outer")
    return _outer_result(spec, evaluator, run, lower, upper, k, time.perf_counter() - started, options)


def _outer_result(spec, evaluator, run, lower, upper, k, wall_time, options) -> Result:
    o = spec.outer
    history = run.history
    n = len(o.parameters)
    outer = OuterHistory(
        method=o.method, criterion=o.criterion, term=o.term or "", parameter_names=o.parameters,
        lower=lower, upper=upper, vertices=np.array([h.vertices for h in history]).reshape(len(history), k, n),
        values=np.array([h.values for h in history]).reshape(len(history), k),
        evaluations=[h.evaluations for h in history], value_spread=[h.value_spread for h in history],
        point_spread=[h.point_spread for h in history], points=run.points, point_values=run.point_values,
        point_status=[r.status for r in evaluator.records],
        point_iterations=[r.iterations for r in evaluator.records],
        point_wall_time=[r.wall_time for r in evaluator.records], value=evaluator.best.value,
        options={"k": k, "alpha": o.alpha, "value_tol": o.value_tol, "point_tol": o.point_tol,
                 "patience": o.patience, "budget": o.budget, "seed": o.seed, "workers": o.workers,
                 "restarts": o.restarts, "time_limit": o.time_limit or 0.0,
                 "randomization": o.randomization, "forgetting": o.forgetting,
                 "restart_scatter": o.restart_scatter, "starts": o.starts,
                 "initial_draws": initial_draws(options, k), "initial_scatter": o.initial_scatter})
    best = evaluator.best.result
    summary = {**best.summary.values, "outer_criterion": evaluator.best.value, "outer_evaluations": run.evaluations}
    units = {**best.summary.units, "outer_criterion": "1" if o.criterion == "max_max" else "",
             "outer_evaluations": "1"}
    solve = replace(best.solve, solver=o.method, status=run.status, converged=run.converged,
                    iterations=run.iterations, wall_time=wall_time)
    return replace(best, solve=solve, outer=outer, summary=Summary(values=summary, units=units))


def print_outer(result: Result, out=None) -> None:
    """The outer loop's headline: criterion, best design, evaluations."""
    out = out or sys.stdout
    h = result.outer
    design = ", ".join(f"{n} = {result.parameters.values[n]:.6g}" for n in h.parameter_names)
    failed = int(np.isnan(h.point_values).sum())
    print(f"outer criterion       {h.value:+.6e} ({h.criterion}{' ' + h.term if h.term else ''})", file=out)
    print(f"best design           {design}", file=out)
    print(f"outer evaluations     {len(h.point_values)} ({failed} failed inner solves), "
          f"{result.solve.iterations} iterations", file=out)
