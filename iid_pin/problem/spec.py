"""The problem file (TOML), read strictly into plain dataclasses. See docs/problem_format.md."""

import math
from dataclasses import dataclass, field
from pathlib import Path

from iid_pin.elements import ELEMENTS
from iid_pin.base.errors import UserError
from iid_pin.problem.coordinates import polynomial_parameters, read_coordinate, share_coefficients
from iid_pin.problem.overrides import apply_overrides, blame, effective_text
from iid_pin.problem.spline_design import control_parameters
from iid_pin.registry import registry
from iid_pin.base.toml_reader import Table, check_number, read_toml, suggest
from iid_pin.measured.forceplate import reference_body_mass
from iid_pin.nlp.complex import INITIAL
from iid_pin.nlp.criteria import CRITERIA
from iid_pin.nlp.options import SolverOptions, read_solver_options
from iid_pin.transcription.bspline import TRANSCRIPTIONS
from iid_pin.transcription.collocation import MIDPOINT_ACCELERATIONS

MODES = ("cost", "constraint")
OUTER_METHODS = ("complex",)


@dataclass
class GoalSpec:
    """One goal of the problem file: its registry term, unique name, mode, weight or bounds, parameters."""

    term: str
    name: str
    mode: str
    weight: float
    lower: float
    upper: float
    params: dict
    key: str


@dataclass
class ElementSpec:
    """One ``[forces.NAME]`` table: the element type and its settings (read by the element)."""

    name: str
    element: str
    settings: dict
    key: str


@dataclass
class ParameterSpec:
    """A named scalar: a design variable within [lower, upper] (free) or a fixed value."""

    name: str
    value: float
    free: bool
    lower: float
    upper: float
    unit: str
    origin: str = ""             # where it was declared when not in [parameters] (a Fourier coefficient)


@dataclass
class OuterSpec:
    """``[solver.outer]``: a derivative-free loop over design parameters around the inner NLP."""

    method: str
    parameters: list             # names of the design parameters (free parameters of the problem)
    criterion: str               # a name in solvers.criteria.CRITERIA
    term: str | None             # the goal name, for criterion = "term"
    k: int | None                # vertices; None: 2n
    alpha: float
    value_tol: float
    point_tol: float
    patience: int
    budget: int
    seed: int
    workers: int                 # Dask worker processes for the starting vertices; 0: in this process
    restarts: int = 0            # fresh complexes around the best vertex after convergence
    time_limit: float | None = None   # s of wall time at most
    randomization: float = 0.0   # Complex-RF (Krus and Andersson 2003): noise on new points, of the spread
    forgetting: float = 0.0      # Complex-RF: the ageing of the vertices that stay
    restart_scatter: float = 1.0  # a restart's fresh points: this fraction of each bound range around the best
    starts: int = 1              # independent complexes (multi-start, seeds seed, seed + 1, ...), the budget shared
    initial: str = "box"         # the starting vertices: Box's, or "feasible_random" (drawn until k are feasible)
    initial_draws: int | None = None   # feasible_random: random draws at most per start; None: 10 k
    initial_scatter: float = 1.0  # the random starting vertices: this fraction of each bound range around x0


@dataclass
class ProblemSpec:
    path: Path
    text: str
    name: str
    description: str
    reports: list
    urdf: Path
    fixed_joints: dict           # joint name -> value (SI: rad or m)
    environment: list            # links that are not the person (crank, pedals, ...)
    gravity: tuple               # m/s², world axes
    subject: dict                # height (m), mass (kg), optional
    method: str
    intervals: int
    control_points: int
    spline_order: int
    refine_after: float | None
    refine_factor: float
    duration_guess: float
    duration_min: float
    duration_max: float
    initial_posture: dict        # joint -> rad (from degrees in the file)
    initial_free: list
    final_guess: dict            # joint -> rad
    elements: list               # ElementSpec
    goals: list                  # GoalSpec, objectives and constraints in file order
    parameters: list             # ParameterSpec (Fourier coefficients included)
    coordinates: list = field(default_factory=list)   # coordinates.CoordinateSpec
    solver: SolverOptions = field(default_factory=SolverOptions)
    outer: OuterSpec | None = None
    grade: float = 0.0           # slope (rise over run) the model stands on: gravity pitched by atan(grade)
    joint_origins: dict = field(default_factory=dict)   # environment joint -> origin xyz in its parent (m)
    midpoint_acceleration: str = "auto"     # Hermite–Simpson: "linear" across an interval, "free", or "auto" (build.py)


def _goals(tables: list, default_mode: str, taken: set) -> list:
    goals = []
    for t in tables:
        term = t.string("term", required=True)
        registered = registry().goals
        if term not in registered:
            raise t.error("term", f"unknown goal {term!r}{suggest(term, registered)}; "
                                  f"known: {', '.join(sorted(registered))}")
        goal = registered[term]
        name = t.string("name", term if term not in taken else f"{term}_{len(taken)}")
        if name in taken:
            raise t.error("name", f"goal name {name!r} is used twice")
        if not name.isidentifier():
            raise t.error("name", f"goal name {name!r}: use letters, digits and underscores")
        mode = t.string("mode", default_mode if default_mode in goal.modes else goal.modes[0], choices=MODES)
        if mode not in goal.modes:
            raise t.error("mode", f"goal {term!r} only adds constraints: it cannot be a cost")
        weight = t.number("weight", 1.0)
        lower = t.number("lower", None)
        upper = t.number("upper", None)
        lower = -math.inf if lower is None else lower
        upper = math.inf if upper is None else upper
        enabled = t.boolean("enabled", True)
        params = {}
        for pname, default in goal.params.items():
            params[pname] = _goal_param(t, pname, default)
        t.finish()
        if mode == "constraint" and goal.modes == ("cost", "constraint") and not (math.isfinite(lower)
                                                                                or math.isfinite(upper)):
            raise t.error("mode", f"goal {term!r} as a constraint needs lower and/or upper")
        taken.add(name)
        if enabled:
            goals.append(GoalSpec(term, name, mode, weight, lower, upper, params, t.key))
    return goals


def _goal_param(t: Table, name: str, default):
    """A goal parameter, of its default's type (a name, a flag, a list of names, a table of numbers); a
    parameter without a default (None) is checked by its goal."""
    if isinstance(default, bool):
        return t.boolean(name, default)
    if isinstance(default, (int, float)):
        return t.number(name, default)
    if isinstance(default, str):
        return t.string(name, default)
    if isinstance(default, list):
        return t.string_list(name, default)
    if isinstance(default, dict):
        return t.number_map(name, default)
    return t.raw(name, default)


def _elements(root: Table) -> list:
    forces = root.table("forces")
    specs = []
    for name in list(forces.data):
        t = forces.table(name)
        if not name.isidentifier():
            raise forces.error(name, "element names use letters, digits and underscores")
        kind = t.string("element", required=True)
        if kind not in ELEMENTS:
            raise t.error("element", f"unknown force element {kind!r}{suggest(kind, ELEMENTS)}; "
                                     f"known: {', '.join(sorted(ELEMENTS))}")
        settings = ELEMENTS[kind].read(t)
        t.finish()
        specs.append(ElementSpec(name, kind, settings, t.key))
    forces.finish()
    return specs


def _parameters(root: Table) -> list:
    table = root.table("parameters")
    specs = []
    for name in list(table.data):
        t = table.table(name)
        if not name.isidentifier():
            raise table.error(name, "parameter names use letters, digits and underscores")
        free = t.boolean("free", False)
        lower = t.number("lower", None)
        upper = t.number("upper", None)
        value = t.number("value", None)
        unit = t.string("unit", "")
        t.finish()
        if free:
            if lower is None or upper is None:
                raise t.error("lower" if lower is None else "upper", "a free parameter needs lower and upper bounds")
            if lower > upper:
                raise t.error("lower", f"lower ({lower}) > upper ({upper})")
            value = 0.5 * (lower + upper) if value is None else value
            if not lower <= value <= upper:
                raise t.error("value", f"the guess {value} lies outside [lower, upper] = [{lower}, {upper}]")
        elif value is None:
            raise t.error("value", "a fixed parameter needs a value (or free = true with bounds)")
        specs.append(ParameterSpec(name, value, free, lower if free else value, upper if free else value, unit))
    table.finish()
    return specs


def _posture(table: Table) -> dict:
    """A posture given in degrees (``posture_deg``) and/or in SI units (``posture``: rad, m), in rad/m; a joint
    in both is an error."""
    posture = _degrees(table.number_map("posture_deg"))
    si = table.number_map("posture")
    for joint in si:
        if joint in posture:
            raise table.error("posture", f"{joint!r} is also in posture_deg: give it once")
    return {**posture, **si}


def _coordinates(root: Table, fixed: dict, parameters: list, posture: dict, initial_free: list,
                 final: dict) -> tuple[list, list]:
    """The ``[coordinates.NAME]`` tables, and the parameters they add (Fourier and polynomial coefficients,
    design control points)."""
    table = root.table("coordinates")
    specs, added = [], []
    taken = {p.name for p in parameters}
    for name in list(table.data):
        t = table.table(name)
        if name in fixed:
            raise t.error("parameterization", f"{name!r} is also in model.fixed_joints: say it in one place")
        spec, declared = read_coordinate(name, t)
        held = name in posture and name not in initial_free
        if spec.design:
            declared = control_parameters(spec, posture.get(name), held, final.get(name), t)
        elif spec.parameterization == "polynomial":
            declared = polynomial_parameters(spec, posture.get(name), held, final.get(name), t)
        for pname, value, free, lower, upper in declared:
            if pname in taken:
                raise t.error("parameterization", f"its parameter {pname!r} clashes with a parameter name")
            taken.add(pname)
            if spec.design:
                origin = f"a control point of [coordinates.{name}]" + (
                    "" if free else ", fixed at the initial posture that [initial] holds")
            elif spec.parameterization == "polynomial":
                origin = f"a polynomial coefficient of [coordinates.{name}]" + (
                    "" if free else ", fixed (coordinates fixed, or b0 at the posture that [initial] holds)")
            else:
                origin = f"a Fourier coefficient of [coordinates.{name}]" + (
                    "" if free else ", fixed at 0 because it multiplies sin(ω_1 t) with ω_1 = 0")
            added.append(ParameterSpec(pname, value, free, lower, upper, "rad", origin))
        specs.append(spec)
    specs = share_coefficients(specs, table)
    table.finish()
    return specs, added


def _outer(sol: Table, parameters: list, goals: list, elements: list) -> OuterSpec | None:
    """The ``[solver.outer]`` table, checked against the problem's parameters, goals and elements."""
    if not sol.has("outer"):
        return None
    t = sol.table("outer")
    method = t.string("method", required=True, choices=OUTER_METHODS)
    by_name = {p.name: p for p in parameters}
    names = t.string_list("parameters", [p.name for p in parameters if p.free])
    criterion = t.string("criterion", "objective", choices=CRITERIA)
    term = t.string("term")
    k = t.number("k", None, integer=True)
    alpha = t.number("alpha", 1.3)
    value_tol = t.number("value_tol", 1e-6, low=0.0)
    point_tol = t.number("point_tol", 1e-4, low=0.0)
    patience = t.number("patience", 5, low=1, integer=True)
    budget = t.number("budget", 1000, integer=True)
    seed = t.number("seed", 0, low=0, integer=True)
    workers = t.number("workers", 2, low=0, high=256, integer=True)
    restarts = t.number("restarts", 0, low=0, high=1000, integer=True)
    time_limit = t.number("time_limit", None)
    randomization = t.number("randomization", 0.0, low=0.0, high=2.0)
    forgetting = t.number("forgetting", 0.0, low=0.0, high=10.0)
    restart_scatter = t.number("restart_scatter", 1.0, high=1.0)
    starts = t.number("starts", 1, low=1, high=1000, integer=True)
    initial = t.string("initial", "box", choices=INITIAL)
    initial_draws = t.number("initial_draws", None, low=1, high=10**6, integer=True)
    initial_scatter = t.number("initial_scatter", 1.0, high=1.0)
    t.finish()
    for key, fraction in (("initial_scatter", initial_scatter), ("restart_scatter", restart_scatter)):
        if not fraction > 0:
            raise t.error(key, f"the fraction of the bound ranges must be in (0, 1], got {fraction}")
    if initial_draws is not None and initial != "feasible_random":
        raise t.error("initial_draws", 'is for initial = "feasible_random" (Box\'s start draws k points)')
    if time_limit is not None and not time_limit > 0:
        raise t.error("time_limit", f"the wall-time limit must be > 0 s, got {time_limit}")
    for name in names:
        if name not in by_name:
            raise t.error("parameters", f"unknown parameter {name!r}{suggest(name, by_name)}; the problem's "
                                        f"parameters: {', '.join(by_name) or '(none)'}")
        p = by_name[name]
        if not p.free or not p.lower < p.upper:
            how = (p.origin if p.origin and not p.free else
                   f"give [parameters.{name}] free = true with lower < upper" if not p.origin else
                   f"{p.origin} with an empty range (its bound)")
            raise t.error("parameters", f"{name!r} is not a design parameter: {how}")
    if not names:
        raise t.error("parameters", "the outer loop needs design parameters: declare [parameters.NAME] with "
                                    "free = true, lower and upper")
    if len(set(names)) != len(names):
        raise t.error("parameters", "a design parameter is named twice")
    n = len(names)
    if k is not None and k < n + 1:
        raise t.error("k", f"k = {k} vertices for {n} design parameters: the complex needs at least n + 1 = {n + 1}")
    if budget <= 0:
        raise t.error("budget", f"the evaluation budget must be > 0, got {budget}")
    if budget < (k or 2 * n):
        raise t.error("budget", f"budget = {budget} is less than the k = {k or 2 * n} starting vertices")
    if budget < starts * (k or 2 * n):
        raise t.error("starts", f"starts = {starts} complexes of k = {k or 2 * n} starting vertices need a budget of at "
                                f"least {starts * (k or 2 * n)}, got {budget}")
    if alpha <= 0:
        raise t.error("alpha", f"the reflection factor must be > 0 (Box: 1.3), got {alpha}")
    costs = [g.name for g in goals if g.mode == "cost"]
    if criterion == "term" and term not in costs:
        what = "needs the name of an objective term" if term is None else \
            f"unknown objective term {term!r}{suggest(term, costs)}"
        raise t.error("term", f'criterion = "term" {what}; known: {", ".join(costs)}')
    if criterion != "term" and term is not None:
        raise t.error("term", 'is for criterion = "term"')
    if criterion == "max_max" and not any(e.element == "muscles" for e in elements):
        raise t.error("criterion", "max_max reads the muscle forces: the problem has no muscles element")
    return OuterSpec(method, names, criterion, term, k, alpha, value_tol, point_tol, patience, budget, seed, workers,
                     restarts, time_limit, randomization, forgetting, restart_scatter, starts, initial, initial_draws,
                     initial_scatter)


def _joint_origins(table: Table) -> dict:
    """``{joint = [x, y, z]}``: where an environment joint sits in its parent link (m), replacing the URDF's
    origin (bike fit: the bottom bracket, the crank length). Checked against the model when it is built."""
    origins = {}
    for name, value in table.data.items():
        table.allowed.add(name)
        if not (isinstance(value, list) and len(value) == 3):
            raise table.error(name, f"must be a list of three numbers [x, y, z] (m), got {value!r}")
        origins[name] = tuple(check_number(v, table, name) for v in value)
    return origins


def _gravity(model: Table) -> tuple:
    """``[model] gravity``: three finite numbers (m/s², world axes), not all zero (forces are scaled by body
    weight)."""
    value = model.raw("gravity", [0.0, 0.0, -9.81])
    if not isinstance(value, list) or len(value) != 3:
        raise model.error("gravity", f"must be three numbers [gx, gy, gz] in m/s², got {value!r}")
    sub = Table({str(i): v for i, v in enumerate(value)}, model.file, f"{model.key}.gravity")
    g = tuple(check_number(v, sub, str(i)) for i, v in enumerate(value))
    if math.hypot(*g) < 1e-6:
        raise model.error("gravity", "must not be zero: forces and the inverse-dynamics rows are scaled by body "
                                     "weight (gravity normal to a planar model's plane does no work there)")
    return g


def _degrees(mapping: dict) -> dict:
    return {k: math.radians(v) for k, v in mapping.items()}


def _subject(root: Table, path: Path) -> dict:
    subject_t = root.table("subject")
    subject = {}
    for key, low, high in (("height", 0.5, 2.5), ("mass", 10.0, 250.0)):
        value = subject_t.number(key, None, low=low, high=high)
        if value is not None:
            subject[key] = value
    weigh_on = subject_t.string("mass_from_reference")
    subject_t.finish()
    if weigh_on is not None:
        if "mass" in subject:
            raise subject_t.error("mass_from_reference", "give either mass or mass_from_reference, not both")
        reference = weigh_on if "/" in weigh_on and not (path.parent / weigh_on).exists() \
            else str(path.parent / weigh_on)
        subject["mass"] = reference_body_mass(reference)
    return subject


# --- --set overrides (iid_pin/problem/overrides.py) ---
def load_problem(path, intervals: int | None = None, method: str | None = None, overrides=()) -> ProblemSpec:
    """Read and check a problem file; ``intervals`` and ``method`` override the file's transcription,
    ``overrides`` (``["table.key=value", ...]``) its keys; the text of record is then the effective problem."""
    path = Path(path)
    data, text = read_toml(path)
    if not overrides:
        return _check(path, data, text, intervals, method)
    changed = apply_overrides(data, list(overrides), path)
    try:
        return _check(path, changed, effective_text(path, list(overrides), changed), intervals, method)
    except UserError as exc:
        raise blame(exc, data, list(overrides), path) from None
# --- end --set overrides ---


def _check(path: Path, data: dict, text: str, intervals: int | None, method: str | None) -> ProblemSpec:
    """The strict reading of a parsed problem file into a ProblemSpec."""
    root = Table(data, path, "")

    study = root.table("study")
    name = study.string("name", path.stem)
    description = study.string("description", "")
    reports = study.string_list("reports")
    for report in reports:
        known = registry().reports
        if report not in known:
            raise study.error("reports", f"unknown report {report!r}{suggest(report, known)}; "
                                         f"known: {', '.join(sorted(known))}")
    study.finish()

    model = root.table("model", required=True)
    urdf = (path.parent / model.string("urdf", required=True)).resolve()
    if not urdf.is_file():
        raise model.error("urdf", f"model file not found: {urdf}")
    fixed = model.number_map("fixed_joints")
    environment = model.string_list("environment")
    grade = model.number("grade", 0.0, low=-0.5, high=0.5)
    joint_origins = _joint_origins(model.table("joint_origins"))
    gravity = _gravity(model)
    model.finish()
    subject = _subject(root, path)

    tr = root.table("transcription")
    file_method = tr.string("method", "hermite_simpson", choices=TRANSCRIPTIONS)
    file_intervals = tr.number("intervals", 50, low=2, high=2000, integer=True)
    control_points = tr.number("control_points", 12, low=4, high=200, integer=True)
    order = tr.number("order", 4, low=2, high=8, integer=True)
    # optional mesh grading: intervals refine_factor times shorter after the fraction refine_after of T
    refine_after = tr.number("refine_after", None, low=0.05, high=0.95)
    refine_factor = tr.number("refine_factor", 4.0, low=1.0, high=50.0)
    midpoint_acceleration = tr.string("midpoint_acceleration", "auto", choices=MIDPOINT_ACCELERATIONS)
    tr.finish()
    if control_points < order:
        raise tr.error("control_points", f"must be >= order ({order})")
    if method is not None and method not in TRANSCRIPTIONS:
        raise UserError(f"unknown transcription {method!r}; known: {', '.join(TRANSCRIPTIONS)}",
                        key="--transcription")
    if intervals is not None and intervals < 2:
        raise UserError(f"must be >= 2, got {intervals}", key="--intervals")

    dur = root.table("duration")
    d_min = dur.number("min", 0.05, low=1e-3)
    d_max = dur.number("max", 2.0, low=1e-3)
    d_guess = dur.number("guess", 0.5 * (d_min + d_max), low=1e-3)
    dur.finish()
    if d_min > d_max:
        raise dur.error("min", f"min ({d_min}) > max ({d_max})")
    if not d_min <= d_guess <= d_max:
        raise dur.error("guess", f"must lie in [min, max] = [{d_min}, {d_max}]")

    init = root.table("initial", required=True)
    posture = _posture(init)
    free = init.string_list("free")
    init.finish()
    final = root.table("final_guess")
    final_posture = _posture(final)
    final.finish()

    elements = _elements(root)
    parameters = _parameters(root)
    coordinates, coefficients = _coordinates(root, fixed, parameters, posture, free, final_posture)
    parameters += coefficients
    taken: set = set()
    goals = _goals(root.tables("objective"), "cost", taken) + _goals(root.tables("constraint"), "constraint", taken)

    sol = root.table("solver")
    solver = read_solver_options(sol)
    outer = _outer(sol, parameters, goals, elements)
    sol.finish()
    root.finish()

    return ProblemSpec(
        path=path, text=text, name=name, description=description, reports=reports, urdf=urdf,
        fixed_joints=fixed, environment=environment, gravity=gravity, subject=subject, method=method or file_method,
        intervals=intervals or file_intervals, control_points=control_points, spline_order=order,
        refine_after=refine_after, refine_factor=refine_factor,
        duration_guess=d_guess, duration_min=d_min, duration_max=d_max, initial_posture=posture,
        initial_free=free, final_guess=final_posture, elements=elements, goals=goals, parameters=parameters,
        coordinates=coordinates, solver=solver, outer=outer, grade=grade,
        joint_origins=joint_origins, midpoint_acceleration=midpoint_acceleration)
