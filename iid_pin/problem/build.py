"""Build one IPOPT NLP from a problem spec: coordinates and their transcription, force elements at every
constraint point, goals, and parameters.

Decision variables: the transcription's variables (optimized coordinates), the final time T, every force
element's per-point variables, the goals' own variables and the parameters (fixed ones have equal
bounds, so a new value needs no rebuild). At every point: rnea(q, v, a) = Σ_e τ_e (all nv rows) and each
element's rows; the goals add their costs and constraints.
"""

import re
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from iid_pin.elements import ELEMENTS
from iid_pin.elements.model_context import ModelContext
from iid_pin.base.errors import UserError
from iid_pin.goals.context import ConstraintBlock, GoalContext
from iid_pin.model.environment import environment_joints, graded_gravity, move_environment_joints, person_model
from iid_pin.model.loading import load_human
from iid_pin.model.symbolic import SymbolicDynamics
from iid_pin.problem.coordinates import bspline_motion, explicit_motion, rows_of, spline_rows
from iid_pin.problem.dependent import check_partition, consistent_guess, dependent_motion
from iid_pin.problem.derivatives import lifted_derivatives
from iid_pin.problem.point import assemble, output_function, output_size, point_function
from iid_pin.problem.spec import ProblemSpec
from iid_pin.problem.spline_design import check_bounds, control_names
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


@dataclass
class BuiltProblem:
    """The NLP and everything needed to read a solution back."""

    spec: ProblemSpec
    human: object
    elements: list
    nlp: dict
    nlp_options: dict            # nlpsol options: the lifted derivative Functions
    x0: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    g_labels: list
    extract: ca.Function         # x -> named per-point quantities
    objective_terms: ca.Function  # x -> weighted value of each term
    term_names: list
    joint_names: list
    output_meta: dict            # output name -> PointOutput (unit, dims, shape, labels)
    parameter_index: dict        # parameter name -> index in x
    goal_variable_index: dict    # goal variable name -> slice in x
    tau: np.ndarray
    body_weight: float
    standing_com: np.ndarray
    midpoint_acceleration: str = ""     # Hermite–Simpson's midpoint scheme as built ("free"/"linear"), else ""
    last_x: np.ndarray | None = None     # the decision vector of the last solve of this build, if any

    def guess_at(self, x: np.ndarray) -> Guess:
        """The solution ``x`` as a Guess for another mesh of the same problem."""
        out = {k: np.array(v) for k, v in self.extract.call({"x": x}).items()}
        return Guess(self.tau, float(out["time"].ravel()[-1]), out["q"], out["v"], out["a"], out,
                     {n: x[s] for n, s in self.goal_variable_index.items()},
                     {n: float(x[i]) for n, i in self.parameter_index.items()})


def _goal_guesses(spec: ProblemSpec) -> dict:
    """joint -> (start, end) guesses that goals give (``Goal.guess``: a goal that sets where a joint starts and
    ends); such joints need no [initial] posture."""
    hints = {}
    for gs in spec.goals:
        hook = registry().goals[gs.term].guess
        if hook is not None:
            try:
                hints.update(hook(gs.params))
            except KeyError as exc:
                raise UserError(f"{exc.args[0]}", file=spec.path, key=gs.key) from None
    return hints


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


def _full_matrix(rows_free: ca.MX, free: list, fixed_values: np.ndarray, K: int, explicit: dict) -> ca.MX:
    """Stack free rows (decision expressions), explicit rows (functions of time and parameters) and fixed
    rows (constants) into an (n, K) matrix."""
    rows = []
    it = iter(range(rows_free.shape[0]))
    for i in range(len(fixed_values)):
        if i in free:
            rows.append(rows_free[next(it), :])
        elif i in explicit:
            rows.append(explicit[i])
        else:
            rows.append(ca.MX(ca.DM(np.full((1, K), fixed_values[i]))))
    return ca.vertcat(*rows)


def _coordinate_blocks(spec, names, model, Q, V, fourier_q, drives, free, t_labels, nodes) -> list:
    """Driven combinations follow their motion, joints moved by a Fourier series stay within their limits,
    periodic coordinates end where they start (plus ``offset``) with the same velocity."""
    blocks = []
    for c, motion in drives:
        blocks.append(ConstraintBlock.equal(f"drive {c.name}", (rows_of(Q, c.combination, names) - motion)[:, nodes],
                                            [f"drive {c.name} @ {t_labels[k]}" for k in nodes]))
    for i, row in fourier_q.items():
        lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
        blocks.append(ConstraintBlock.between(f"limits {names[i]}", row, [f"limits {names[i]} @ {t}" for t in t_labels],
                                              lo if np.isfinite(lo) else -np.inf, hi if np.isfinite(hi) else np.inf))
    for c in spec.coordinates:
        if c.periodic:
            i = names.index(c.name)
            if i not in free:
                raise UserError(f"{c.name!r} is not optimized: it cannot be periodic", file=spec.path, key=c.key)
            blocks.append(ConstraintBlock.equal(f"periodic {c.name}", ca.vertcat(Q[i, -1] - Q[i, 0], V[i, -1] - V[i, 0]),
                                                [f"periodic q {c.name}", f"periodic v {c.name}"],
                                                np.array([c.offset, 0.0])))
    return blocks


def _solved_joint(c, motion, Q, V, A, names):
    """(q, v, a) rows of the joint that makes combination ``c`` follow ``motion`` exactly:
    q_j = (m − Σ_{k≠j} w_k q_k) / w_j (and the same for v and a)."""
    rows = []
    for level, M in zip(motion, (Q, V, A)):
        rest = level
        for joint, weight in c.combination.items():
            if joint != c.solve_for:
                rest = rest - weight * M[names.index(joint), :]
        rows.append(rest / c.combination[c.solve_for])
    return tuple(rows)


def _element_limits(lo: float, hi: float, bound) -> tuple[float, float]:
    """Joint limits narrowed by a force element's (lower, upper), either None (e.g. a joint an element lets
    move one way only)."""
    if bound is None:
        return lo, hi
    return (lo if bound[0] is None else max(lo, bound[0])), (hi if bound[1] is None else min(hi, bound[1]))


def _limits(model, i) -> tuple[float, float]:
    """Finite joint limits of coordinate i (±10 where the URDF gives none)."""
    lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
    return (float(lo) if np.isfinite(lo) and lo > -1e10 else -10.0, float(hi) if np.isfinite(hi) and hi < 1e10 else 10.0)


def _releases_final(spec, elements) -> bool:
    """Whether the final point is an instant (see collocation.py): a goal (take-off) asks for it, and some
    actuator's forces may change at once there (an element with ``instant_forces``; elements without the
    attribute are not actuators). With force dynamics everywhere (every actuator's force a state) the forces
    at T are continuous, so with Hermite–Simpson the final condition is met by the real dynamics at T. The
    trapezoidal rule keeps the release: its last defect weighs a(T) by h/2 and nothing checks the
    acceleration inside the interval, so the optimizer stretches h until the force states can switch within
    it and buys final speed with a(T) (measured in docs/mesh_convergence.md)."""
    asked = any(registry().goals[gs.term].releases_final_acceleration for gs in spec.goals)
    instant = any(getattr(e, "instant_forces", False) for e in elements)
    return asked and (instant or spec.method == "trapezoidal")


def _midpoint_acceleration(spec: ProblemSpec, elements) -> str:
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
    if spec.midpoint_acceleration == "free" and unsound:
        e = unsound[0]
        raise UserError(f'midpoint_acceleration = "free" needs forces that follow from the state; element '
                        f'{e.name!r} ({e.kind}) sets its own at each point or holds a loop at the nodes',
                        file=spec.path, key="transcription.midpoint_acceleration")
    if spec.method != "hermite_simpson":
        return ""
    if spec.midpoint_acceleration == "auto":
        return "linear" if instant or loops else "free"
    return spec.midpoint_acceleration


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


def _model(spec: ProblemSpec):
    """The loaded model, its symbolic dynamics, the person-only dynamics (for the COM) and body weight."""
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
    return human, SymbolicDynamics(model), SymbolicDynamics(person), mass * g, g, [model.joints[j].idx_v for j in env]


def _supports(spec: ProblemSpec, model, names: list, fixed_given: dict, env_columns: list) -> list:
    """Velocity indices of the supports: fixed coordinates of environment joints (e.g. a wheel's centre and radius).
    The environment's structure carries whatever generalized force they need, so their inverse-dynamics rows
    are not imposed. Every fixed value must lie within its joint's limits."""
    for name, value in fixed_given.items():
        if name not in names:
            continue
        i = names.index(name)
        lo, hi = _limits(model, i)
        if not lo - 1e-12 <= value <= hi + 1e-12:
            unit = "m" if model.joints[model.getJointId(name)].shortname().startswith("JointModelP") else "rad"
            raise UserError(f"{name} = {value:g} {unit} is outside the joint's range [{lo:g}, {hi:g}] {unit} "
                            f"({spec.urdf.name})", file=spec.path, key=f"model.fixed_joints.{name}")
    return [i for i in env_columns if names[i] in fixed_given]


def _build_elements(spec: ProblemSpec, context: ModelContext) -> list:
    return [ELEMENTS[e.element].build(e.name, e.settings, context, e.key) for e in spec.elements]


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


def _guess_parts(traj, T, duration_guess, element_vars, pm, elements, guess, spec):
    """(variables, lower, upper, initial guess) of the trajectory, T and element variable blocks."""
    K = traj.n_points
    parts = [(traj.w, traj.w_lower, traj.w_upper, traj.w_guess),
             (T, [spec.duration_min], [spec.duration_max], [duration_guess])]
    previous = {}
    if guess is not None:
        outputs = {n: guess.at(v, traj.tau) for n, v in guess.outputs.items()}   # resampled once
        for e in elements:
            previous.update({(e.name, b): v for b, v in e.guess_from(outputs).items()})
    for (name, block), symbol in zip(pm.variables, element_vars):
        start = previous.get((name, block.name))
        if start is None:
            start = np.repeat(block.guess[:, None], K, axis=1)
        parts.append((ca.vec(symbol), np.tile(block.lower, K), np.tile(block.upper, K),
                      np.asarray(start, float).ravel(order="F")))
    return parts


def build_problem(spec: ProblemSpec, guess: Guess | None = None) -> BuiltProblem:
    """Turn a checked problem spec into an NLP ready for IPOPT; ``guess`` (a previous solution of the same
    problem, e.g. on a coarser mesh) replaces the straight-line initial guess."""
    human, sym, person_sym, body_weight, g, env_columns = _model(spec)
    model = human.pin_model
    hints = _goal_guesses(spec)
    names, free = _joint_layout(spec, model, frozenset(hints))
    fixed_given = {**spec.fixed_joints, **{c.name: c.value for c in spec.coordinates if c.parameterization == "fixed"}}
    supports = _supports(spec, model, names, fixed_given, env_columns)
    fixed_values = np.array([fixed_given.get(n, 0.0) for n in names])
    context = ModelContext(sym, names, human.muscles, body_weight, g, fixed_values.copy(), spec.path, human.couplers)
    elements = _build_elements(spec, context)
    element_bounds = {}
    for e in elements:
        element_bounds.update(getattr(e, "coordinate_bounds", dict)())
    bounds = _joint_bounds(spec, model, names, free, element_bounds, hints)
    duration_guess = spec.duration_guess
    if guess is not None:
        bounds.profile = lambda tau: tuple(guess.at(x[free], tau) for x in (guess.q, guess.v, guess.a))
        duration_guess = float(np.clip(guess.duration, spec.duration_min, spec.duration_max))

    parameter_names = [p.name for p in spec.parameters]
    pm = assemble(elements, sym, person_sym, body_weight, parameter_names)
    release_final = _releases_final(spec, elements)
    midpoints = _midpoint_acceleration(spec, elements)
    T = ca.MX.sym("T")
    traj = _trajectory(spec, bounds, T, duration_guess, release_final, midpoints)
    K = traj.n_points
    params = ca.MX.sym("parameters", len(parameter_names))
    param_symbols = {n: params[i] for i, n in enumerate(parameter_names)}
    motions = {c.name: explicit_motion(c, traj.tau, T, param_symbols, spec.path)
               for c in spec.coordinates if c.parameterization in ("prescribed", "fourier")}
    explicit = {names.index(n): m for n, m in motions.items() if n in names}
    splines, spline_holds = [], []
    for c in spec.coordinates:
        if c.parameterization == "bspline" and c.design:
            i = names.index(c.name)
            check_bounds(c, *_limits(model, i), element_bounds.get(c.name, (None, None))[0], spec.path)
            explicit[i] = spline_rows(c, traj.tau, T, ca.horzcat(*[param_symbols[n] for n in control_names(c)]))
        elif c.parameterization == "bspline":
            i = names.index(c.name)
            lo, hi = _limits(model, i)
            lo, hi = _element_limits(lo, hi, element_bounds.get(c.name))
            start = spec.initial_posture.get(c.name, 0.0)
            previous = guess.at(guess.q[i], traj.tau) if guess is not None else None
            sym_c, c_lo, c_hi, c_guess, rows = bspline_motion(c, traj.tau, T, lo, hi, start,
                                                               spec.final_guess.get(c.name, start), previous)
            explicit[i] = rows
            splines.append((sym_c, c_lo, c_hi, c_guess))
            if c.name in spec.initial_posture and c.name not in spec.initial_free:
                spline_holds.append(ConstraintBlock.equal(f"initial {c.name}", sym_c[0] - start, [f"initial {c.name}"]))
    dependent_joints = [names.index(c.name) for c in spec.coordinates if c.parameterization == "dependent"]
    position_loops = [e for e in elements if e.kind == "loop" and getattr(e, "level", "") == "position"]
    check_partition(dependent_joints, position_loops, names, spec.path)
    dependent = None
    if dependent_joints:
        limits = np.array([_limits(model, j) for j in dependent_joints])
        previous = None if guess is None else tuple(guess.at(x[dependent_joints], traj.tau)
                                                    for x in (guess.q, guess.v, guess.a))
        dependent = dependent_motion(dependent_joints, K, limits[:, 0], limits[:, 1],
                                     [spec.initial_posture[names[j]] for j in dependent_joints],
                                     bounds.v_max, bounds.a_max, previous)
        explicit.update(dependent.rows)
    optimized = sorted(free + dependent_joints
                       + [names.index(c.name) for c in spec.coordinates if c.parameterization == "bspline"])

    def matrices():
        return (_full_matrix(traj.q, free, fixed_values, K, {i: m[0] for i, m in explicit.items()}),
                _full_matrix(traj.v, free, np.zeros(len(names)), K, {i: m[1] for i, m in explicit.items()}),
                _full_matrix(traj.a, free, np.zeros(len(names)), K, {i: m[2] for i, m in explicit.items()}))

    fourier_q = {names.index(n): m[0] for n, m in motions.items()
                 if n in names and next(c for c in spec.coordinates if c.name == n).parameterization == "fourier"}
    for c in spec.coordinates:       # in file order: a combination may use a joint solved for above it
        if c.solve_for:
            explicit[names.index(c.solve_for)] = _solved_joint(c, motions[c.name], *matrices(), names)
            if c.parameterization == "fourier":
                fourier_q[names.index(c.solve_for)] = explicit[names.index(c.solve_for)][0]
    Q, V, A = matrices()
    element_vars = [ca.MX.sym(f"{name}_{b.name}", b.size, K) for name, b in pm.variables]
    U = ca.vertcat(*element_vars) if element_vars else ca.MX(0, K)
    time_row = T * ca.DM(traj.tau).T
    Z = ca.vertcat(Q, V, A, U, time_row, ca.repmat(params, 1, K))

    # goals, written in output symbols that the point function will provide
    ctx = GoalContext(tau=traj.tau, T=T, weights=traj.weights, q=Q, v=V, a=A, joint_names=names, free_index=optimized,
                      elements={e.name: e for e in elements}, gravity=g, body_weight=body_weight,
                      parameters=param_symbols,
                      output_sizes={n: output_size(o) for n, o in pm.outputs.items()},
                      state_derivatives=[d for _, _, d in pm.states],
                      held_start=[names[i] for i in free if names[i] not in spec.initial_free],
                      model=model, q_reference=fixed_values.copy())
    # Outputs marked in_nlp (COM, activations) are always in the point function: the NLP then has the
    # same sparsity as before goals requested outputs lazily, and IPOPT (sensitive to structural zeros
    # through the linear solver's ordering on these non-convex problems) takes the same path.
    for name, out in pm.outputs.items():
        if out.in_nlp:
            ctx.output(name)
    term_values, term_names = [], []
    for gs in spec.goals:
        ctx.key = gs.name
        try:
            value = registry().goals[gs.term].function(ctx, gs.params)
        except KeyError as exc:
            raise UserError(f"{exc.args[0]}", file=spec.path, key=gs.key) from None
        if value is None:
            continue
        if gs.mode == "cost":
            term_values.append(gs.weight * value)
            term_names.append(gs.name)
        else:
            ctx.constraint(f"goal {gs.name}", value, [gs.name], gs.lower, gs.upper)
    for name, (weight, _) in pm.costs.items():
        term_values.append(weight * ctx.mean(ctx.output(f"cost_{name}")))
        term_names.append(name)

    if not term_values:
        raise UserError("nothing to minimize: give an [[objective]] in cost mode (or an element with a cost)",
                        file=spec.path, key="objective")
    for _, _, derivative in pm.states:
        ctx.output(derivative)
    requested = list(ctx.requested)
    point, sizes = point_function(pm, requested)
    y_sym = ca.MX.sym("physics", sum(sizes), K)
    blocks, pieces = _point_blocks(pm, traj, names, requested, sizes, y_sym, supports)
    held = [j for j, i in enumerate(free) if names[i] not in spec.initial_free]
    if held:
        blocks.append(ConstraintBlock.equal("initial posture", traj.q[held, 0] - ca.DM(bounds.start_guess[held]),
                                            [f"initial {bounds.names[j]}" for j in held]))
    drives = [(c, motions[c.name][0]) for c in spec.coordinates if c.combination and not c.solve_for]
    blocks += spline_holds
    blocks += _state_blocks(pm, element_vars, ctx.requested, traj, T)
    blocks += _coordinate_blocks(spec, names, model, Q, V, fourier_q, drives, optimized,
                                 ctx.point_labels(), [int(k) for k in traj.nodes])
    blocks += ctx.blocks
    # the goals' output symbols become slices of the point function's result
    symbols = [ctx.requested[n] for n in requested]
    slices = [pieces[n] for n in requested]

    def in_points(exprs):
        return ca.substitute(exprs, symbols, slices) if symbols else exprs

    objective = in_points([ca.sum1(ca.vertcat(*term_values))])[0]
    term_exprs = in_points([ca.vertcat(*term_values)])[0]
    g_lifted = ca.vertcat(*in_points([b.expr for b in blocks]))
    lbg = np.concatenate([b.lower for b in blocks])
    ubg = np.concatenate([b.upper for b in blocks])
    g_labels = [label for b in blocks for label in b.labels]
    assert len(g_labels) == g_lifted.shape[0], "constraint labels out of step with rows"

    parts = _guess_parts(traj, T, duration_guess, element_vars, pm, elements, guess, spec)
    parts[2:2] = splines
    if dependent is not None:
        parts.insert(2 + len(splines), (dependent.w, dependent.lower, dependent.upper, dependent.guess))
        dependent_start = sum(int(np.size(p[1])) for p in parts[:2 + len(splines)])
    goal_start = sum(int(np.size(p[1])) for p in parts)
    goal_index, offset = {}, goal_start
    for gv in ctx.variables:
        start = gv.guess if guess is None or gv.name not in guess.goal_variables else guess.goal_variables[gv.name]
        parts.append((gv.symbol, gv.lower, gv.upper, start))
        goal_index[gv.name] = slice(offset, offset + len(gv.lower))
        offset += len(gv.lower)
    p_value = [guess.parameters.get(p.name, p.value) if guess is not None else p.value for p in spec.parameters]
    parts.append((params, [p.lower for p in spec.parameters], [p.upper for p in spec.parameters], p_value))
    parameter_index = {p.name: offset + i for i, p in enumerate(spec.parameters)}

    x = ca.vertcat(*[p[0] for p in parts])
    lbx = np.concatenate([np.asarray(p[1], float).ravel() for p in parts])
    ubx = np.concatenate([np.asarray(p[2], float).ravel() for p in parts])
    x0 = np.concatenate([np.asarray(p[3], float).ravel() for p in parts])
    if dependent is not None:       # close the loops in the starting guess, point by point
        start_q, start_v, start_a = (np.array(m) for m in ca.Function("starting_motion", [x], [Q, V, A])(x0))
        closed = consistent_guess(position_loops, dependent_joints, start_q, start_v, start_a,
                                  limits[:, 0], limits[:, 1], spec.path)
        block = np.concatenate([m.ravel(order="F") for m in closed])
        x0[dependent_start:dependent_start + block.size] = np.clip(
            block, lbx[dependent_start:dependent_start + block.size], ubx[dependent_start:dependent_start + block.size])
    stacked = point
    # the label names generated C functions: only identifier characters (a URDF may be called "model.v2.urdf")
    label = re.sub(r"\W", "_", f"{spec.urdf.stem}_points") if spec.solver.get("compile") else None
    objective, g_expr, y_value, derivatives = lifted_derivatives(x, objective, g_lifted, y_sym, Z, stacked, label)

    def at_solution(expr):
        return ca.substitute([expr], [y_sym], [y_value])[0]

    all_outputs = output_function(pm).map(K)(Z)
    extracted = {"time": time_row, "q": Q, "v": V, "a": A}
    extracted.update(dict(zip(pm.outputs, all_outputs if isinstance(all_outputs, (list, tuple)) else [all_outputs])))
    extract = ca.Function("extract", [x], list(extracted.values()), ["x"], list(extracted))
    terms_fn = ca.Function("objective_terms", [x], [at_solution(term_exprs)], ["x"], ["terms"])
    standing_com = np.array(person_sym.com(fixed_values)).ravel()

    return BuiltProblem(
        spec=spec, human=human, elements=elements,
        nlp={"x": x, "f": objective, "g": g_expr}, nlp_options=derivatives, x0=x0, lbx=lbx, ubx=ubx, lbg=lbg,
        ubg=ubg, g_labels=g_labels, extract=extract, objective_terms=terms_fn, term_names=term_names,
        joint_names=names, output_meta=dict(pm.outputs), parameter_index=parameter_index,
        goal_variable_index=goal_index, tau=traj.tau, body_weight=body_weight, standing_com=standing_com,
        midpoint_acceleration=midpoints)
