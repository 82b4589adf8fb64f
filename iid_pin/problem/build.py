"""Build one IPOPT NLP from a problem spec: coordinates and their transcription, force elements at every
constraint point, goals, and parameters.

Decision variables (a VariableLayout of named blocks): the transcription's variables (optimized
coordinates), the final time T, the B-spline and dependent coordinates' own variables, every force element's
per-point variables, the goals' own variables and the parameters (fixed ones have equal bounds, so a new value
needs no rebuild). At every point: rnea(q, v, a) = Σ_e τ_e (all nv rows) and each element's rows; the goals add
their costs and constraints.
"""

import re
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from iid_pin.base.errors import UserError
from iid_pin.elements import ELEMENTS
from iid_pin.elements.model_context import ModelContext
from iid_pin.goals.context import ConstraintBlock, GoalContext
from iid_pin.model.environment import environment_joints, graded_gravity, move_environment_joints, person_model
from iid_pin.model.loading import load_human
from iid_pin.model.symbolic import SymbolicDynamics
from iid_pin.measured.readers import read_table
from iid_pin.problem.coordinates import rows_of
from iid_pin.problem.dependent import consistent_guess
from iid_pin.problem.derivatives import lifted_derivatives
from iid_pin.problem.layout import VariableLayout, block
from iid_pin.problem.motions import Motions, Posture, coordinate_motions, joint_limits
from iid_pin.problem.point import assemble, output_function, output_size, point_function
from iid_pin.problem.spec import ProblemSpec
from iid_pin.registry import registry
from iid_pin.transcription.base import JointBounds, mesh_nodes, state_defects
from iid_pin.transcription.bspline import bspline
from iid_pin.transcription.collocation import hermite_simpson, trapezoidal


@dataclass
class Guess:
    """A previous solution as a starting point: normalized times, T, and (rows, K) per-point values of
    q, v, a, every output, every element variable block, plus goal variables and parameters."""

    tau: np.ndarray
    duration: float
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    outputs: dict
    goal_variables: dict
    parameters: dict

    def at(self, values: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """(rows, K_old) values at the new normalized times ``tau``."""
        values = np.atleast_2d(values)
        return np.array([np.interp(tau, self.tau, row) for row in values]).reshape(len(values), len(tau))


@dataclass(frozen=True)
class ReadBack:
    """Functions of the decision vector that give what a Result exports."""

    extract: ca.Function          # x -> named per-point quantities
    objective_terms: ca.Function  # x -> weighted value of each term
    term_names: list
    output_meta: dict             # output name -> PointOutput (unit, dims, shape, labels)


@dataclass
class BuiltProblem:
    """The NLP and everything needed to read a solution back."""

    spec: ProblemSpec
    human: object
    elements: list
    nlp: dict
    nlp_options: dict            # nlpsol options: the lifted derivative Functions
    layout: VariableLayout       # x by named blocks, with its bounds and starting guess
    lbg: np.ndarray
    ubg: np.ndarray
    g_labels: list
    readback: ReadBack
    joint_names: list
    tau: np.ndarray
    body_weight: float
    standing_com: np.ndarray
    midpoint_acceleration: str = ""     # Hermite–Simpson's midpoint scheme as built ("free"/"linear"), else ""

    @property
    def x0(self) -> np.ndarray:
        return self.layout.guess

    @property
    def lbx(self) -> np.ndarray:
        return self.layout.lower

    @property
    def ubx(self) -> np.ndarray:
        return self.layout.upper

    def parameters(self, x: np.ndarray) -> dict:
        """parameter name -> its value in ``x``."""
        return self.layout.entries(x, "parameters")

    def guess_at(self, x: np.ndarray) -> Guess:
        """The solution ``x`` as a Guess for another mesh of the same problem."""
        out = {k: np.array(v) for k, v in self.readback.extract.call({"x": x}).items()}
        return Guess(self.tau, float(out["time"].ravel()[-1]), out["q"], out["v"], out["a"], out,
                     {n: x[s] for n, s in self.layout.group("goal").items()}, self.parameters(x))


@dataclass(frozen=True)
class _Model:
    """The loaded model, its symbolic dynamics, the person-only dynamics (for the COM) and body weight."""

    human: object
    sym: SymbolicDynamics
    person: SymbolicDynamics
    body_weight: float
    g: float
    env_columns: list            # velocity indices of the environment's joints

    @property
    def pin(self):
        return self.human.pin_model


@dataclass(frozen=True)
class _Joints:
    """The model's coordinates: names, the collocated ones (indices), fixed values and supports."""

    names: list
    free: list
    fixed_values: np.ndarray
    supports: list               # velocity indices whose inverse-dynamics rows the environment carries


def build_problem(spec: ProblemSpec, guess: Guess | None = None) -> BuiltProblem:
    """Turn a checked problem spec into an NLP ready for IPOPT; ``guess`` (a previous solution of the same
    problem, e.g. on a coarser mesh) replaces the straight-line initial guess."""
    model = _model(spec)
    posture = Posture(spec.initial_posture, spec.initial_free, spec.final_guess)
    hints = _goal_guesses(spec.goals, spec.path)
    joints = _joints(spec, model, hints)
    elements = _build_elements(spec.elements, model, joints, spec.path)
    element_bounds = _element_bounds(elements)
    bounds = _joint_bounds(spec, model.pin, joints.names, joints.free, element_bounds, hints)
    duration_guess = _warm_profile(bounds, joints.free, guess, spec.duration_guess, spec.duration_min,
                                   spec.duration_max)
    pm = assemble(elements, model.sym, model.person, model.body_weight, [p.name for p in spec.parameters])
    midpoints = _midpoint_acceleration(spec.midpoint_acceleration, spec.method, elements, spec.path)
    T = ca.MX.sym("T")
    traj = _trajectory(spec, bounds, T, duration_guess, _releases_final(spec.goals, spec.method, elements), midpoints)
    params = ca.MX.sym("parameters", len(spec.parameters))
    param_symbols = {p.name: params[i] for i, p in enumerate(spec.parameters)}
    motions = coordinate_motions(spec.coordinates, joints, model.pin, element_bounds, posture, bounds, traj, T,
                                 param_symbols, elements, guess, spec.path)
    element_vars, time_row, Z = _point_inputs(pm, traj, T, motions, params)

    ctx = _goal_context(traj, T, motions, joints, model, elements, pm, param_symbols, posture.free, spec.path)
    term_values, term_names = _goal_terms(spec.goals, ctx, pm.costs, spec.path)
    rows = _rows(pm, traj, T, joints, bounds, posture.free, motions, element_vars, ctx, term_values,
                 spec.coordinates, model.pin, spec.path)
    layout = _decision_vector(traj, T, duration_guess, (spec.duration_min, spec.duration_max), motions,
                              _element_blocks(pm, element_vars, elements, guess, traj), ctx.variables,
                              spec.parameters, params, guess)
    if motions.dependent is not None:
        layout = _close_loops(layout, motions, spec.path, "posture" if guess is None else "guess")
    # the label names generated C functions: only identifier characters (a URDF may be called "model.v2.urdf")
    label = re.sub(r"\W", "_", f"{spec.urdf.stem}_points") if spec.solver.compile else None
    objective, g_expr, y_value, derivatives = lifted_derivatives(layout.x, rows.objective, rows.g, rows.y, Z, rows.point,
                                                                 label)
    readback = _readback(layout.x, pm, Z, time_row, motions, traj.n_points,
                         ca.substitute([rows.terms], [rows.y], [y_value])[0], term_names)
    return BuiltProblem(
        spec=spec, human=model.human, elements=elements, nlp={"x": layout.x, "f": objective, "g": g_expr},
        nlp_options=derivatives, layout=layout, lbg=rows.lower, ubg=rows.upper, g_labels=rows.labels,
        readback=readback, joint_names=joints.names,
        tau=traj.tau, body_weight=model.body_weight, standing_com=np.array(model.person.com(joints.fixed_values)).ravel(),
        midpoint_acceleration=midpoints)


# --- model, joints, elements ---

def _goal_guesses(goals: list, path) -> dict:
    """joint -> (start, end) guesses that goals give (``Goal.guess``: a goal that sets where a joint starts and
    ends); such joints need no [initial] posture."""
    hints = {}
    for gs in goals:
        hook = registry().goals[gs.term].guess
        if hook is not None:
            try:
                hints.update(hook(gs.params))
            except KeyError as exc:
                raise UserError(f"{exc.args[0]}", file=path, key=gs.key) from None
    return hints


def _check_joint_names(spec: ProblemSpec, names: list) -> None:
    """Every joint that the file names (fixed, postures, free, coordinates) is a joint of the model."""
    known = set(names)
    for key, joints in (("model.fixed_joints", spec.fixed_joints), ("initial.posture_deg", spec.initial_posture),
                        ("final_guess.posture_deg", spec.final_guess), ("initial.free", spec.initial_free)):
        for joint in joints:
            if joint not in known:
                raise UserError(f"unknown joint {joint!r}; the model's joints: {', '.join(names)}",
                                file=spec.path, key=key)
    for c in spec.coordinates:
        for joint in (c.combination or {c.name: 1.0}):
            if joint not in known:
                what = f"joint {joint!r} in the combination" if c.combination else f"{joint!r} is not a joint"
                raise UserError(f"{what}; the model's joints: {', '.join(names)} (a table that drives a "
                                "combination of joints needs 'combination')", file=spec.path, key=c.key)


def _joint_layout(spec: ProblemSpec, model, hinted=frozenset()):
    """Coordinate names (1-dof joints) and the indices of the optimized ones (``hinted``: joints whose guess a
    goal gives)."""
    if model.nq != model.nv:
        raise UserError("the NLP supports models whose joints all have nq = nv (no free-flyer or "
                        "continuous joints); model a floating root as prismatic + revolute joints",
                        file=spec.urdf)
    names = [model.names[j] for j in range(1, model.njoints) if model.joints[j].nv == 1]
    if len(names) != model.nv:
        raise UserError("every joint must have exactly one degree of freedom", file=spec.urdf)
    _check_joint_names(spec, names)
    explicit = {c.name for c in spec.coordinates if not c.combination and c.parameterization != "collocated"}
    for c in spec.coordinates:
        if c.solve_for:
            if c.solve_for in explicit or c.solve_for in spec.fixed_joints:
                raise UserError(f"{c.solve_for!r} already has its own motion: it cannot also be solved for",
                                file=spec.path, key=f"{c.key}.solve_for")
            explicit.add(c.solve_for)
        if c.parameterization == "dependent" and c.name not in spec.initial_posture:
            raise UserError(f"dependent coordinate {c.name!r} needs a starting guess in initial.posture_deg (the "
                            "loops are closed from it)", file=spec.path, key="initial.posture_deg")
    free = [i for i, n in enumerate(names) if n not in spec.fixed_joints and n not in explicit]
    for joint in spec.initial_free:
        if joint not in spec.initial_posture and joint not in hinted:
            raise UserError(f"free joint {joint!r} needs a starting guess in initial.posture_deg",
                            file=spec.path, key="initial.free")
    for i in free:
        if names[i] not in spec.initial_posture and names[i] not in hinted:
            raise UserError(f"no starting posture for joint {names[i]!r} (give it in initial.posture_deg, "
                            "or fix it in model.fixed_joints)", file=spec.path, key="initial.posture_deg")
    return names, free


def _joints(spec: ProblemSpec, model: _Model, hints: dict) -> _Joints:
    """The coordinates' layout: names, free ones, fixed values (fixed joints and fixed coordinates), supports."""
    names, free = _joint_layout(spec, model.pin, frozenset(hints))
    fixed_given = {**spec.fixed_joints, **{c.name: c.value for c in spec.coordinates if c.parameterization == "fixed"}}
    supports = _supports(fixed_given, model, names, spec.urdf, spec.path)
    return _Joints(names, free, np.array([fixed_given.get(n, 0.0) for n in names]), supports)


def _supports(fixed_given: dict, model: _Model, names: list, urdf, path) -> list:
    """Velocity indices of the supports: fixed coordinates of environment joints (e.g. a wheel's centre and radius).
    The environment's structure carries whatever generalized force they need, so their inverse-dynamics rows
    are not imposed. Every fixed value must lie within its joint's limits."""
    for name, value in fixed_given.items():
        if name not in names:
            continue
        lo, hi = joint_limits(model.pin, names.index(name))
        if not lo - 1e-12 <= value <= hi + 1e-12:
            unit = "m" if model.pin.joints[model.pin.getJointId(name)].shortname().startswith("JointModelP") else "rad"
            raise UserError(f"{name} = {value:g} {unit} is outside the joint's range [{lo:g}, {hi:g}] {unit} "
                            f"({urdf.name})", file=path, key=f"model.fixed_joints.{name}")
    return [i for i in model.env_columns if names[i] in fixed_given]


def _build_elements(specs: list, model: _Model, joints: _Joints, path) -> list:
    """The force elements of ``[forces]``, built on the model."""
    context = ModelContext(model.sym, joints.names, model.human.muscles, model.body_weight, model.g,
                           joints.fixed_values.copy(), path, model.human.couplers, model.human.contacts)
    return [ELEMENTS[e.element].build(e.name, e.settings, context, e.key) for e in specs]


def _element_bounds(elements: list) -> dict:
    """joint -> (lower, upper) that the elements put on coordinates (either None)."""
    bounds = {}
    for e in elements:
        bounds.update(getattr(e, "coordinate_bounds", dict)())
    return bounds


def _warm_profile(bounds: JointBounds, free: list, guess: Guess | None, duration: float, low: float,
                  high: float) -> float:
    """The duration guess; with a previous solution, its T (within the bounds) and its motion of the free
    coordinates as the transcription's starting profile."""
    if guess is None:
        return duration
    bounds.profile = lambda tau: tuple(guess.at(x[free], tau) for x in (guess.q, guess.v, guess.a))
    return float(np.clip(guess.duration, low, high))




def _point_inputs(pm, traj, T: ca.MX, motions: Motions, params: ca.MX) -> tuple:
    """(element variable symbols (size, K), the time row, Z): the per-point function's inputs at every point."""
    K = traj.n_points
    element_vars = [ca.MX.sym(f"{name}_{b.name}", b.size, K) for name, b in pm.variables]
    time_row = T * ca.DM(traj.tau).T
    Z = ca.vertcat(motions.Q, motions.V, motions.A, ca.vertcat(*element_vars) if element_vars else ca.MX(0, K),
                   time_row, ca.repmat(params, 1, K))
    return element_vars, time_row, Z


# --- goals ---

def _goal_context(traj, T: ca.MX, motions: Motions, joints: _Joints, model: _Model, elements: list, pm,
                  param_symbols: dict, initial_free: list, path) -> GoalContext:
    """What the goals are written in: the trajectory and the per-point outputs as symbols."""
    names = joints.names
    ctx = GoalContext(tau=traj.tau, T=T, weights=traj.weights, q=motions.Q, v=motions.V, a=motions.A,
                      joint_names=names, free_index=motions.optimized, elements={e.name: e for e in elements},
                      gravity=model.g, body_weight=model.body_weight, parameters=param_symbols,
                      output_sizes={n: output_size(o) for n, o in pm.outputs.items()},
                      state_derivatives=[d for _, _, d in pm.states],
                      held_start=[names[i] for i in joints.free if names[i] not in initial_free],
                      model=model.pin, sym=model.sym, q_reference=joints.fixed_values.copy(), file=path,
                      read_table=read_table)
    # Outputs marked in_nlp (COM, activations) are always in the point function: the NLP then has the
    # same sparsity as before goals requested outputs lazily, and IPOPT (sensitive to structural zeros
    # through the linear solver's ordering on these non-convex problems) takes the same path.
    for name, out in pm.outputs.items():
        if out.in_nlp:
            ctx.output(name)
    return ctx


def _goal_terms(goals: list, ctx: GoalContext, costs: dict, path) -> tuple[list, list]:
    """(weighted values, names) of the cost terms: the goals in cost mode, then the elements' costs. Goals in
    constraint mode add their rows to ``ctx``."""
    values, names = [], []
    for gs in goals:
        ctx.key = gs.name
        try:
            value = registry().goals[gs.term].function(ctx, gs.params)
        except KeyError as exc:
            subkey = getattr(exc, "subkey", None)
            raise UserError(f"{exc.args[0]}", file=path, key=f"{gs.key}.{subkey}" if subkey else gs.key) from None
        if value is None:
            continue
        if gs.mode == "cost":
            values.append(gs.weight * value)
            names.append(gs.name)
        else:
            ctx.constraint(f"goal {gs.name}", value, [gs.name], gs.lower, gs.upper)
    for name, (weight, _) in costs.items():
        values.append(weight * ctx.mean(ctx.output(f"cost_{name}")))
        names.append(name)
    if not values:
        raise UserError("nothing to minimize: give an [[objective]] in cost mode (or an element with a cost)",
                        file=path, key="objective")
    return values, names


# --- constraint blocks ---

@dataclass(frozen=True)
class _Rows:
    """The objective, its terms and the constraint rows, written in the point function's results ``y``."""

    objective: ca.MX
    terms: ca.MX
    g: ca.MX
    lower: np.ndarray
    upper: np.ndarray
    labels: list
    point: ca.Function           # the per-point function whose results stand in y
    y: ca.MX                     # (rows, K) symbol of its results


def _rows(pm, traj, T: ca.MX, joints: _Joints, bounds: JointBounds, initial_free: list, motions: Motions,
          element_vars: list, ctx: GoalContext, term_values: list, coordinates: list, model, path) -> _Rows:
    """The constraint blocks in order (point rows, held starts, element states, coordinates, goals) and the
    objective, with the goals' output symbols replaced by slices of the point function's results."""
    for _, _, derivative in pm.states:
        ctx.output(derivative)
    requested = list(ctx.requested)
    point, sizes = point_function(pm, requested)
    y_sym = ca.MX.sym("physics", sum(sizes), traj.n_points)
    blocks, pieces = _point_blocks(pm, traj, joints.names, requested, sizes, y_sym, joints.supports)
    blocks += _held_start(traj, joints, bounds, initial_free) + motions.holds
    blocks += _state_blocks(pm, element_vars, ctx.requested, traj, T)
    blocks += _coordinate_blocks(coordinates, path, joints.names, model, motions, ctx.point_labels(),
                                 [int(k) for k in traj.nodes])
    blocks += ctx.blocks
    symbols, slices = [ctx.requested[n] for n in requested], [pieces[n] for n in requested]

    def in_points(exprs):
        return ca.substitute(exprs, symbols, slices) if symbols else exprs

    g = ca.vertcat(*in_points([b.expr for b in blocks]))
    labels = [label for b in blocks for label in b.labels]
    assert len(labels) == g.shape[0], "constraint labels out of step with rows"
    return _Rows(in_points([ca.sum1(ca.vertcat(*term_values))])[0], in_points([ca.vertcat(*term_values)])[0], g,
                 np.concatenate([b.lower for b in blocks]), np.concatenate([b.upper for b in blocks]), labels, point,
                 y_sym)

def _held_start(traj, joints: _Joints, bounds: JointBounds, initial_free: list) -> list:
    """The collocated coordinates not free at the start begin at the initial posture."""
    held = [j for j, i in enumerate(joints.free) if joints.names[i] not in initial_free]
    if not held:
        return []
    return [ConstraintBlock.equal("initial posture", traj.q[held, 0] - ca.DM(bounds.start_guess[held]),
                                  [f"initial {bounds.names[j]}" for j in held])]


def _coordinate_blocks(coordinates: list, path, names: list, model, motions: Motions, t_labels: list,
                       nodes: list) -> list:
    """Driven combinations follow their motion, joints moved by a Fourier series or a polynomial stay within
    their limits, periodic coordinates end where they start (plus ``offset``) with the same velocity."""
    Q, V = motions.Q, motions.V
    blocks = []
    for c in coordinates:
        if c.combination and not c.solve_for:
            motion = motions.named[c.name][0]
            blocks.append(ConstraintBlock.equal(f"drive {c.name}", (rows_of(Q, c.combination, names) - motion)[:, nodes],
                                                [f"drive {c.name} @ {t_labels[k]}" for k in nodes]))
    for i, row in motions.fourier_q.items():
        lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
        blocks.append(ConstraintBlock.between(f"limits {names[i]}", row, [f"limits {names[i]} @ {t}" for t in t_labels],
                                              lo if np.isfinite(lo) else -np.inf, hi if np.isfinite(hi) else np.inf))
    for c in coordinates:
        if c.periodic:
            i = names.index(c.name)
            if i not in motions.optimized:
                raise UserError(f"{c.name!r} is not optimized: it cannot be periodic", file=path, key=c.key)
            blocks.append(ConstraintBlock.equal(f"periodic {c.name}", ca.vertcat(Q[i, -1] - Q[i, 0], V[i, -1] - V[i, 0]),
                                                [f"periodic q {c.name}", f"periodic v {c.name}"],
                                                np.array([c.offset, 0.0])))
    return blocks


# --- the decision vector ---

def _element_blocks(pm, element_vars: list, elements: list, guess: Guess | None, traj) -> list:
    """A Block per element variable block (K columns), started from ``guess`` where an element reads one."""
    K = traj.n_points
    previous = {}
    if guess is not None:
        outputs = {n: guess.at(v, traj.tau) for n, v in guess.outputs.items()}   # resampled once
        for e in elements:
            previous.update({(e.name, b): v for b, v in e.guess_from(outputs).items()})
    blocks = []
    for (name, b), symbol in zip(pm.variables, element_vars):
        start = previous.get((name, b.name))
        if start is None:
            start = np.repeat(b.guess[:, None], K, axis=1)
        blocks.append(block("element", f"{name}.{b.name}", ca.vec(symbol), np.tile(b.lower, K), np.tile(b.upper, K),
                            np.asarray(start, float).ravel(order="F")))
    return blocks


def _decision_vector(traj, T: ca.MX, duration_guess: float, duration_range: tuple, motions: Motions,
                     element_blocks: list, goal_variables: list, parameters: list, params: ca.MX,
                     guess: Guess | None) -> VariableLayout:
    """x by blocks: trajectory, T, B-spline control points, dependent coordinates, element variables, goal
    variables, parameters (a guess's values where it has them)."""
    blocks = [block("trajectory", "", traj.w, traj.w_lower, traj.w_upper, traj.w_guess),
              block("duration", "", T, [duration_range[0]], [duration_range[1]], [duration_guess]), *motions.splines]
    if motions.dependent is not None:
        d = motions.dependent.motion
        blocks.append(block("dependent", "", d.w, d.lower, d.upper, d.guess))
    blocks += element_blocks
    previous = guess.goal_variables if guess is not None else {}
    blocks += [block("goal", gv.name, gv.symbol, gv.lower, gv.upper, previous.get(gv.name, gv.guess))
               for gv in goal_variables]
    values = [guess.parameters.get(p.name, p.value) if guess is not None else p.value for p in parameters]
    blocks.append(block("parameters", "", params, [p.lower for p in parameters], [p.upper for p in parameters], values,
                        labels=[p.name for p in parameters]))
    return VariableLayout.of(blocks)


def _close_loops(layout: VariableLayout, motions: Motions, path, source: str) -> VariableLayout:
    """The layout with the dependent coordinates' guess closing the loops, point by point; ``source`` says
    where the unclosed guess came from ("posture" of the file, or a previous solution's "guess")."""
    d = motions.dependent
    start = (np.array(m) for m in ca.Function("starting_motion", [layout.x], [motions.Q, motions.V, motions.A])(layout.guess))
    closed = consistent_guess(d.loops, d.joints, *start, d.limits[:, 0], d.limits[:, 1], path, source)
    return layout.with_guess("dependent", np.concatenate([m.ravel(order="F") for m in closed]))


# --- read-back ---

def _readback(x: ca.MX, pm, Z: ca.MX, time_row: ca.MX, motions: Motions, K: int, term_exprs: ca.MX,
              term_names: list) -> ReadBack:
    """The functions of x that a Result is read from: time, q, v, a, every output, the objective terms."""
    all_outputs = output_function(pm).map(K)(Z)
    extracted = {"time": time_row, "q": motions.Q, "v": motions.V, "a": motions.A}
    extracted.update(dict(zip(pm.outputs, all_outputs if isinstance(all_outputs, (list, tuple)) else [all_outputs])))
    return ReadBack(ca.Function("extract", [x], list(extracted.values()), ["x"], list(extracted)),
                    ca.Function("objective_terms", [x], [term_exprs], ["x"], ["terms"]), term_names,
                    dict(pm.outputs))


# --- helpers ---

def _joint_bounds(spec, model, names, free, element_bounds: dict, hints=None) -> JointBounds:
    lower = np.array([model.lowerPositionLimit[i] for i in free])
    upper = np.array([model.upperPositionLimit[i] for i in free])
    lower = np.where(np.isfinite(lower) & (lower > -1e10), lower, -10.0)
    upper = np.where(np.isfinite(upper) & (upper < 1e10), upper, 10.0)
    for c in spec.coordinates:       # a collocated joint's own bounds replace the URDF's limits
        if c.parameterization == "collocated" and c.bounds is not None and names.index(c.name) in free:
            lower[free.index(names.index(c.name))], upper[free.index(names.index(c.name))] = c.bounds
    if np.any(lower > upper):
        bad = names[free[int(np.argmax(lower > upper))]]
        raise UserError(f"joint {bad!r} has lower limit > upper limit", file=spec.urdf)
    hints = hints or {}
    start = np.array([hints[names[i]][0] if names[i] in hints else spec.initial_posture[names[i]] for i in free])
    for j, i in enumerate(free):
        if not lower[j] - 1e-9 <= start[j] <= upper[j] + 1e-9:
            raise UserError(f"{names[i]} = {np.degrees(start[j]):.1f}° is outside the joint limits "
                            f"[{np.degrees(lower[j]):.1f}, {np.degrees(upper[j]):.1f}]°",
                            file=spec.path, key="initial.posture_deg")
    free_names = [names[i] for i in free]
    splines = {c.name for c in spec.coordinates if c.parameterization == "bspline"}
    for joint, (lo, hi) in element_bounds.items():
        if joint in splines:
            continue                     # a B-spline coordinate: its control points take the bound
        if joint not in free_names:
            raise UserError(f"joint {joint!r} is bounded by a force element but is not optimized (fixed?)",
                            file=spec.path, key="forces")
        j = free_names.index(joint)
        lower[j] = lower[j] if lo is None else max(lower[j], lo)
        upper[j] = upper[j] if hi is None else min(upper[j], hi)
    end = np.array([hints[names[i]][1] if names[i] in hints else spec.final_guess.get(names[i], 0.0) for i in free])
    end = np.clip(end, lower, upper)
    return JointBounds(lower, upper, start, end, free_names)


def _releases_final(goals: list, method: str, elements) -> bool:
    """Whether the final point is an instant (see collocation.py): a goal (take-off) asks for it, and some
    actuator's forces may change at once there (an element with ``instant_forces``; elements without the
    attribute are not actuators). With force dynamics everywhere (every actuator's force a state) the forces
    at T are continuous, so with Hermite–Simpson the final condition is met by the real dynamics at T. The
    trapezoidal rule keeps the release: its last defect weighs a(T) by h/2 and nothing checks the
    acceleration inside the interval, so the optimizer stretches h until the force states can switch within
    it and buys final speed with a(T) (measured in docs/mesh_convergence.md)."""
    asked = any(registry().goals[gs.term].releases_final_acceleration for gs in goals)
    instant = any(getattr(e, "instant_forces", False) for e in elements)
    return asked and (instant or method == "trapezoidal")


def _midpoint_acceleration(requested: str, method: str, elements, path) -> str:
    """The Hermite–Simpson midpoint scheme as built ("" for the other transcriptions). "free" needs every force
    at a midpoint to follow from the state there: no element whose forces are free at each point
    (``instant_forces``: they would absorb a node/midpoint zig-zag of the accelerations) and no loop held at the
    acceleration level (its rows hold at the nodes only); position-level loops hold at every point with
    dependent coordinates, so they allow it. "auto" takes "free" where there is no such element and no loop
    at all (free midpoints with loops are not measured yet), else "linear"; an explicit "free" that does not
    hold is an error whatever the transcription."""
    instant = [e for e in elements if getattr(e, "instant_forces", False)]
    loops = [e for e in elements if e.kind == "loop"]
    unsound = instant + [e for e in loops if getattr(e, "level", "") != "position"]
    if requested == "free" and unsound:
        e = unsound[0]
        raise UserError(f'midpoint_acceleration = "free" needs forces that follow from the state; element '
                        f'{e.name!r} ({e.kind}) sets its own at each point or holds a loop at the nodes',
                        file=path, key="transcription.midpoint_acceleration")
    if method != "hermite_simpson":
        return ""
    if requested == "auto":
        return "linear" if instant or loops else "free"
    return requested


def _trajectory(spec: ProblemSpec, bounds: JointBounds, T: ca.MX, duration_guess: float, release_final: bool,
                midpoint_acceleration: str):
    """The transcription named in the spec, on its (possibly graded) mesh."""
    nodes = mesh_nodes(spec.intervals, spec.refine_after, spec.refine_factor)
    if spec.method == "hermite_simpson":
        return hermite_simpson(spec.intervals, bounds, T, duration_guess, release_final=release_final, nodes=nodes,
                               midpoint_acceleration=midpoint_acceleration)
    if spec.method == "trapezoidal":
        return trapezoidal(spec.intervals, bounds, T, duration_guess, release_final=release_final, nodes=nodes)
    breaks = mesh_nodes(spec.control_points - spec.spline_order + 1, spec.refine_after, spec.refine_factor)
    return bspline(spec.intervals, bounds, T, duration_guess, spec.control_points, spec.spline_order,
                   nodes=nodes, breaks=breaks)


def _model(spec: ProblemSpec) -> _Model:
    """The ``[model]`` and ``[subject]`` tables: the model loaded, scaled, under gravity, environment in place."""
    human = load_human(spec.urdf, spec.subject.get("height"), spec.subject.get("mass"))
    model = human.pin_model
    model.gravity = pin.Motion(np.array([*spec.gravity, 0.0, 0.0, 0.0]))
    if spec.grade:
        model.gravity = pin.Motion(graded_gravity(model.gravity.linear, spec.grade), np.zeros(3))
    env = environment_joints(model, spec.environment, file=spec.path)
    move_environment_joints(model, spec.joint_origins, env, file=spec.path)
    person = person_model(model, env)
    mass = float(sum(inertia.mass for inertia in person.inertias))
    g = float(np.linalg.norm(model.gravity.linear))
    return _Model(human, SymbolicDynamics(model), SymbolicDynamics(person), mass * g, g,
                  [model.joints[j].idx_v for j in env])


def _point_blocks(pm, traj, names, requested_sizes, sizes, y_sym, supports=()) -> tuple[list, dict]:
    """Constraint blocks of the point rows (inverse dynamics but the supports' rows, element rows) and the MX
    slices standing for the requested outputs."""
    K = traj.n_points
    t_labels = [f"t={tau:.3f}T" for tau in traj.tau]
    offsets = np.cumsum([0] + sizes)
    pieces = [y_sym[int(offsets[i]):int(offsets[i + 1]), :] for i in range(len(sizes))]
    blocks = []
    if traj.defects.shape[0]:
        per_name = traj.defects.shape[0] // len(traj.defect_names)
        labels = [f"{traj.name} {name} #{i}" for name in traj.defect_names for i in range(per_name)]
        blocks.append(ConstraintBlock.equal("collocation defects", traj.defects, labels))
    held = [i for i in range(len(names)) if i not in supports]
    blocks.append(ConstraintBlock.equal("inverse dynamics", pieces[0][held, :] if supports else pieces[0],
                                        [f"inverse dynamics {names[i]} @ {t}" for t in t_labels for i in held]))
    for (element, r), piece in zip(pm.rows, pieces[1:1 + len(pm.rows)]):
        columns = {"all": list(range(K)), "nodes": list(traj.nodes), "first": [0], "last": [K - 1]}[r.at]
        points = [t_labels[k] for k in columns]
        n = r.expr.shape[0]
        blocks.append(ConstraintBlock.between(f"{element} {r.name}", piece[:, columns],
                                              [f"{label} @ {t}" for t in points for label in r.labels],
                                              np.tile(r.lower, len(points)), np.tile(r.upper, len(points))))
        assert len(blocks[-1].labels) == n * len(points)
    requested = dict(zip(requested_sizes, pieces[1 + len(pm.rows):]))
    return blocks, requested


def _state_blocks(pm, element_vars, requested: dict, traj, T) -> list:
    """Collocation defects of the element states (e.g. activations), in the goals' output symbols."""
    blocks = []
    variables = {(name, b.name): (b, symbol) for (name, b), symbol in zip(pm.variables, element_vars)}
    for element, block, derivative in pm.states:
        b, x = variables[(element, block)]
        defects, kinds = state_defects(traj, x, requested[derivative], T)
        per_kind = defects.shape[0] // len(kinds)
        n = len(b.labels)
        labels = [f"{element} {block} {kind} {b.labels[i % n]} #{i // n}" for kind in kinds for i in range(per_kind)]
        blocks.append(ConstraintBlock.equal(f"{element} {block} dynamics", defects, labels))
    return blocks
