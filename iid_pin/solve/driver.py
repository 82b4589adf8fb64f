"""Solve a problem spec and turn the solution into a Result."""

from dataclasses import replace

import numpy as np

from iid_pin.problem.build import BuiltProblem, build_problem
from iid_pin.problem.dependent import LoopsNotClosed
from iid_pin.problem.spec import ProblemSpec
from iid_pin.result import (Contacts, Forces, Motion, Muscles, Outputs, Parameters, Provenance, Result, Solve,
                            Summary, file_sha256, units_from_model)
from iid_pin.base.errors import UserError
from iid_pin.nlp.ipopt import IpoptSolver, SolveOutcome
from iid_pin.nlp.scaling import variable_scale
from iid_pin.registry import registry

FIXED_OUTPUTS = ("com", "com_velocity", "tau_muscle", "tau_contact", "tau_reserve")


def worst_violations(built: BuiltProblem, g: np.ndarray, count: int = 5, tol: float = 1e-6) -> dict:
    """The ``count`` most violated constraints by label, with the amount (in scaled units)."""
    viol = np.maximum(np.maximum(built.lbg - g, g - built.ubg), 0.0)
    order = np.argsort(-viol)[:count]
    return {built.g_labels[i]: float(viol[i]) for i in order if viol[i] > tol}


def _per_node(values: np.ndarray, shape: tuple) -> np.ndarray:
    """(rows, K) column-major flattened point values -> (K, *shape)."""
    K = values.shape[1]
    if not shape:
        return values.reshape(K)
    return values.T.reshape((K,) + tuple(reversed(shape))).transpose([0] + list(range(len(shape), 0, -1)))


def _muscles(built, out) -> Muscles:
    muscles = [e for e in built.elements if e.kind == "muscle"]
    if not muscles or not muscles[0].names:
        return Muscles()
    m = muscles[0]
    meta = built.readback.output_meta
    return Muscles(names=m.names, **{key: _per_node(out[f"{m.name}_{key}"], meta[f"{m.name}_{key}"].shape)
                                     for key in ("force", "strength", "length", "moment_arm")})


def _contacts(built, out) -> Contacts:
    """Contact arrays of every contact element: force, moment about its frame (zero for a point contact)
    and centre of pressure (from the moment about the frame origin, for a contact that has one; else the
    contact point itself)."""
    contacts = [e for e in built.elements if e.kind == "contact" and f"{e.name}_force" in out]
    if not contacts:
        return Contacts()
    K = out["time"].shape[1]
    forces = np.stack([out[f"{c.name}_force"].T for c in contacts], axis=1)
    moments = np.stack([out.get(f"{c.name}_moment", np.zeros((3, K))).T for c in contacts], axis=1)
    origins = np.stack([out.get(f"{c.name}_origin", out.get(f"{c.name}_position", np.zeros((3, K)))).T
                        for c in contacts], axis=1)
    fz = forces[:, :, 2]
    loaded = fz > 1e-3 * built.body_weight
    with np.errstate(divide="ignore", invalid="ignore"):
        dx = np.where(loaded, -moments[:, :, 1] / fz, np.nan)
    cop = origins.copy()
    cop[:, :, 0] += np.nan_to_num(dx)
    cop[~loaded] = np.nan
    return Contacts(names=[c.name for c in contacts], force=forces, moment=moments, cop=cop)


def _declared_outputs(built, out) -> Outputs:
    """Every element output that has no fixed Result field, by name with unit, dims and labels."""
    fields = {"values": {}, "units": {}, "dims": {}, "labels": {}, "descriptions": {}}
    for name, meta in built.readback.output_meta.items():
        if name in FIXED_OUTPUTS or name.startswith("cost_"):
            continue
        fields["values"][name] = _per_node(out[name], meta.shape)
        fields["units"][name] = meta.unit
        fields["dims"][name] = ["node", *meta.dims]
        if meta.labels and meta.shape:
            fields["labels"][name] = list(meta.labels)
        fields["descriptions"][name] = meta.description
    return Outputs(**fields)


def _with_outputs(result: Result, derived: dict) -> Result:
    """``result`` with the task's derived outputs (name -> (values, unit, dims, labels, description)) added."""
    fields = {k: dict(getattr(result.outputs, k)) for k in ("values", "units", "dims", "labels", "descriptions")}
    for name, (values, unit, dims, labels, description) in derived.items():
        if name in fields["values"]:
            raise ValueError(f"derived output {name!r} clashes with an element output")
        fields["values"][name] = np.asarray(values, float)
        fields["units"][name] = unit
        fields["dims"][name] = list(dims)
        if labels:
            fields["labels"][name] = list(labels)
        fields["descriptions"][name] = description
    return replace(result, outputs=Outputs(**fields))


def result_from_solution(built: BuiltProblem, outcome: SolveOutcome) -> Result:
    """Evaluate every exported quantity at the solution (or last iterate)."""
    out = {k: np.array(v) for k, v in built.readback.extract.call({"x": outcome.x}).items()}
    terms = np.array(built.readback.objective_terms(outcome.x)).ravel()
    gravity = np.array(built.human.pin_model.gravity.linear).ravel()
    joint_units, q_units = units_from_model(built.human.pin_model)
    spec = built.spec
    result = Result(
        motion=Motion(time=out["time"].ravel(), joint_names=built.joint_names, joint_units=joint_units,
                      q_units=q_units, q=out["q"].T, v=out["v"].T, a=out["a"].T,
                      com_position=out["com"].T, com_velocity=out["com_velocity"].T),
        forces=Forces(tau_muscle=out["tau_muscle"].T, tau_contact=out["tau_contact"].T,
                      tau_reserve=out["tau_reserve"].T, muscles=_muscles(built, out), contacts=_contacts(built, out)),
        outputs=_declared_outputs(built, out),
        parameters=Parameters(values=built.parameters(outcome.x), units={p.name: p.unit for p in spec.parameters},
                              free={p.name: p.free for p in spec.parameters}),
        solve=Solve(objective=outcome.objective, objective_terms=dict(zip(built.readback.term_names, terms.tolist())),
                    constraint_violations=worst_violations(built, outcome.g),
                    solver="ipopt", status=outcome.status, converged=outcome.success, iterations=outcome.iterations,
                    wall_time=outcome.wall_time, transcription=spec.method, n_intervals=spec.intervals,
                    midpoint_acceleration=built.midpoint_acceleration),
        provenance=Provenance(problem_text=spec.text, problem_path=str(spec.path), reports=list(spec.reports),
                              model_path=str(spec.urdf), model_sha256=file_sha256(spec.urdf), subject=spec.subject,
                              gravity=gravity),
    )
    tasks = registry()
    for report in spec.reports:
        if report in tasks.derived_outputs:
            result = _with_outputs(result, tasks.derived_outputs[report](result, built))
    goals = [(g, tasks.goals[g.term]) for g in spec.goals]
    for g, goal in goals:
        if goal.outputs is not None:
            result = _with_outputs(result, goal.outputs(result, built, g.params, g.name))
    summary, units = {}, {}
    for report in spec.reports:
        values, value_units = tasks.reports[report](result, built)
        summary.update(values)
        units.update(value_units)
    for g, goal in goals:
        if goal.summary is not None:
            values, value_units = goal.summary(result, g.params, g.name)
            summary.update(values)
            units.update(value_units)
    summary["objective"] = float(outcome.objective)
    units["objective"] = "1"
    return replace(result, summary=Summary(values=summary, units=units))


class PreparedProblem:
    """A problem built (model, derivatives, compiled code, IPOPT instance) once and solved many times with
    new parameter values and warm starts. ``stop``: a threading.Event that ends a running solve."""

    def __init__(self, built: BuiltProblem, stop=None):
        self.built = built
        options = built.spec.solver
        scale = variable_scale(built.lbx, built.ubx) if options.scaling == "bounds" else None
        self.solver = IpoptSolver(built.nlp, built.lbg, built.ubg, options, built.nlp_options, stop, scale)
        self.last_x = None           # the decision vector of the last solve, if any

    def bounds(self, parameters: dict | None) -> tuple[np.ndarray, np.ndarray]:
        """lbx, ubx with the given parameters fixed at their values (others as the problem declares)."""
        lbx, ubx = self.built.lbx.copy(), self.built.ubx.copy()
        declared = self.built.layout.labels("parameters")
        for name, value in (parameters or {}).items():
            if name not in declared:
                known = ", ".join(declared) or "(none)"
                raise UserError(f"unknown parameter {name!r}; the problem's parameters: {known}",
                                file=self.built.spec.path, key="parameters")
            if not np.isfinite(value):
                raise UserError(f"parameter {name!r} must be finite, got {value!r}", key="parameters")
            i = self.built.layout.index("parameters", name)
            lbx[i] = ubx[i] = float(value)
        return lbx, ubx

    def solve(self, parameters: dict | None = None, warm_start: np.ndarray | None = None, out=None) -> Result:
        """Solve with ``parameters`` fixed at the given values, from ``warm_start`` (a previous solution
        vector, e.g. ``last_x``) or the built initial guess. The solution vector is kept in ``last_x``."""
        lbx, ubx = self.bounds(parameters)
        x0 = self.built.x0 if warm_start is None else np.asarray(warm_start, float)
        x0 = np.clip(x0, lbx, ubx)
        outcome = self.solver.run(x0, lbx, ubx, progress_every=self.built.spec.solver.print_every, out=out,
                                  warm=warm_start is not None)
        self.last_x = outcome.x
        return result_from_solution(self.built, outcome)

    def guess(self):
        """The last solution as a build.Guess for another mesh of the same problem."""
        return self.built.guess_at(self.last_x)


COARSE_FACTOR = 6      # the warm-start mesh has N/6 intervals
COARSE_FALLBACK = 3    # ... or N/3 when the first one's solution cannot be closed on the fine mesh
MIN_WARM_START = 24    # meshes finer than this are warm-started from a coarse solve
REVOLUTION_MARGIN = 1.25   # derived duration bounds: T/1.25 .. 1.25 T around one revolution's T
REVOLUTION_GUESS_TOL = 0.01   # a duration guess within 1 % of one revolution's T is kept


def revolution_duration(spec: ProblemSpec) -> ProblemSpec:
    """The spec with its duration following from the cadence where one revolution fixes it (a
    ``one_revolution`` constraint on a fixed cadence parameter: T = 60/cadence): a bound of ``[duration]``
    that would exclude T moves to T/1.25 or 1.25 T, and a guess more than 1 % off becomes T. Other specs are
    returned as they are."""
    parameters = {p.name: p for p in spec.parameters}
    for goal in spec.goals:
        cadence = parameters.get(goal.params.get("cadence")) if goal.term == "one_revolution" else None
        if cadence is None or cadence.free or not cadence.value > 0 or goal.mode != "constraint":
            continue
        T = 60.0 / cadence.value
        low = spec.duration_min if spec.duration_min < T else T / REVOLUTION_MARGIN
        high = spec.duration_max if spec.duration_max > T else T * REVOLUTION_MARGIN
        guess = spec.duration_guess if abs(spec.duration_guess - T) <= REVOLUTION_GUESS_TOL * T else T
        if (guess, low, high) != (spec.duration_guess, spec.duration_min, spec.duration_max):
            spec = replace(spec, duration_guess=guess, duration_min=low, duration_max=high)
    return spec


def coarse_guess(spec: ProblemSpec, out=None, stop=None, factor: int = COARSE_FACTOR):
    """Solve the same problem on a coarse collocation mesh (N/``factor`` intervals, at least 8), as the
    initial guess for the fine one (mesh continuation). Returns (result, guess) of the coarse solve, or
    (None, None) when the mesh is too small to be worth it; the result is not converged when the coarse solve
    failed or was stopped."""
    if spec.intervals < MIN_WARM_START:
        return None, None
    # B-spline problems start from a coarse Hermite–Simpson solve (their control points are fitted to it)
    method = "hermite_simpson" if spec.method == "bspline" else spec.method
    coarse = replace(spec, intervals=coarse_intervals(spec, factor), method=method)
    prepared = PreparedProblem(build_problem(coarse), stop)
    result = prepared.solve(out=None)
    if out is not None:
        print(f"warm start: {coarse.intervals} intervals, {result.solve.iterations} iterations, "
              f"{result.solve.wall_time:.1f} s, {result.status}", file=out, flush=True)
    return result, prepared.guess()


def coarse_intervals(spec: ProblemSpec, factor: int) -> int:
    return max(8, spec.intervals // factor)


def _warm_built(spec: ProblemSpec, out, stop):
    """(coarse result, fine problem built from its solution), trying the coarse meshes in turn; (None, None)
    when there is none to use (too small a mesh, a coarse solve that did not converge, or no coarse solution
    whose resampling closes the loops: the caller builds the cold guess). A stopped coarse solve: (result, None)."""
    tried = set()
    for factor in (COARSE_FACTOR, COARSE_FALLBACK):
        if coarse_intervals(spec, factor) in tried:
            continue
        tried.add(coarse_intervals(spec, factor))
        try:
            coarse, coarse_x = coarse_guess(spec, out, stop, factor=factor)
        except LoopsNotClosed as exc:       # the coarse mesh's own cold guess: the fine one may still close
            _note(out, f"warm start skipped ({exc})")
            continue
        if coarse is None or coarse.status == "Interrupted_By_User":
            return coarse, None
        if not coarse.converged:
            return None, None
        try:
            return coarse, build_problem(spec, guess=coarse_x)
        except LoopsNotClosed as exc:
            _note(out, f"warm start not used ({exc})")
    return None, None


def _note(out, text: str) -> None:
    if out is not None:
        print(text, file=out, flush=True)


def solve_problem(spec: ProblemSpec, out=None, warm_start: bool = True, guess=None,
                  stop=None) -> tuple[Result, "PreparedProblem | None"]:
    """Build, solve and read back one problem; the Result says whether it converged, the PreparedProblem
    (None when stopped during the warm start) holds the build and the solution vector (``last_x``).

    With ``warm_start`` a fine collocation mesh starts from the solution on a mesh six times coarser (the
    reported wall time and iterations include both solves), or three times coarser when that solution cannot
    be closed on the fine mesh, or cold; ``guess`` (a build.Guess) starts from a given solution instead (cold
    when it cannot be closed). The duration follows from the cadence where one revolution fixes it
    (``revolution_duration``). ``stop``: a threading.Event that ends the solve at the next iteration."""
    spec = revolution_duration(spec)
    coarse, built = None, None
    if guess is not None:
        try:
            built = build_problem(spec, guess=guess)
        except LoopsNotClosed as exc:
            _note(out, f"starting guess not used ({exc})")
    elif warm_start:
        coarse, built = _warm_built(spec, out, stop)
        if coarse is not None and coarse.status == "Interrupted_By_User":
            return coarse, None               # Ctrl-C during the warm start: keep what we have
    warm = built is not None                # x0 is a solution: IPOPT's warm-start settings
    if built is None:
        coarse, built = None, build_problem(spec)
    if out is not None:
        n_x, n_g = built.nlp["x"].shape[0], built.nlp["g"].shape[0]
        print(f"{spec.name}: {spec.method}, {spec.intervals} intervals, {n_x} variables, "
              f"{n_g} constraints", file=out, flush=True)
    prepared = PreparedProblem(built, stop)
    result = prepared.solve(warm_start=built.x0 if warm else None, out=out)
    if coarse is not None:
        solve = replace(result.solve, iterations=result.solve.iterations + coarse.solve.iterations,
                        wall_time=result.solve.wall_time + coarse.solve.wall_time)
        result = replace(result, solve=solve)
    return result, prepared
