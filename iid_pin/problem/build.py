"""Build one IPOPT NLP from a problem spec: transcription + physics path constraints + named terms.

Decision variables: the transcription's joint variables (free coordinates), the final time T,
normalized muscle forces f_i/F_i, contact wrenches in body weights, and reserve torques if asked for.
At every constraint point: rnea(q, v, a) = Σ r_i f_i + Σ J_cᵀ w_c + τ_reserve (all nv rows, root
rows included, so contact is the only thing holding the body), 0 ≤ f_i ≤ N_i(q, v), F_z ≥ 0,
|F_x| ≤ μ F_z and the centre of pressure between heel and toe.
"""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from iid_pin.constraints.terms import CONSTRAINTS
from iid_pin.errors import UserError
from iid_pin.model.loading import load_human
from iid_pin.model.symbolic import SymbolicDynamics
from iid_pin.objectives.terms import OBJECTIVES
from iid_pin.problem.context import ConstraintBlock, ContactPoints, NodeContext
from iid_pin.problem.derivatives import lifted_derivatives
from iid_pin.problem.functions import build_model_functions, build_point_function, numeric_frame_offsets
from iid_pin.problem.spec import ProblemSpec
from iid_pin.transcription.base import JointBounds, mesh_nodes
from iid_pin.transcription.bspline import bspline
from iid_pin.transcription.collocation import hermite_simpson, trapezoidal

MAX_FORCE_RATIO = 2.0   # eccentric force can exceed F_max (force–velocity curve tops out near 1.8)


@dataclass
class BuiltProblem:
    """The NLP and everything needed to read a solution back."""

    spec: ProblemSpec
    human: object
    sym: SymbolicDynamics
    functions: object            # ModelFunctions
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
    muscle_names: list
    contact_names: list
    tau: np.ndarray
    body_weight: float
    standing_com: np.ndarray


def _joint_layout(spec: ProblemSpec, model):
    """Coordinate names (1-dof joints), which are fixed and which are decision variables."""
    if model.nq != model.nv:
        raise UserError("the NLP supports models whose joints all have nq = nv (no free-flyer or "
                        "continuous joints); model a floating root as prismatic + revolute joints",
                        file=spec.urdf)
    names = [model.names[j] for j in range(1, model.njoints) if model.joints[j].nv == 1]
    if len(names) != model.nv:
        raise UserError("every joint must have exactly one degree of freedom", file=spec.urdf)
    known = set(names)
    for key, mapping in (("model.fixed_joints", spec.fixed_joints), ("initial.posture_deg", spec.initial_posture),
                         ("final_guess.posture_deg", spec.final_guess)):
        for joint in mapping:
            if joint not in known:
                raise UserError(f"unknown joint {joint!r}; the model's joints: {', '.join(names)}",
                                file=spec.path, key=key)
    for c in spec.contacts:
        if c.pivot and c.pivot not in known:
            raise UserError(f"unknown joint {c.pivot!r}; the model's joints: {', '.join(names)}",
                            file=spec.path, key=f"contact.{c.name}.heel_rise_joint")
        if c.pivot and c.pivot in spec.fixed_joints:
            raise UserError(f"the heel-rise joint {c.pivot!r} cannot also be in model.fixed_joints",
                            file=spec.path, key=f"contact.{c.name}.heel_rise_joint")
    for key, joints in (("initial.free", spec.initial_free), ("reserve.joints", spec.reserve_joints)):
        for joint in joints:
            if joint not in known:
                raise UserError(f"unknown joint {joint!r}; the model's joints: {', '.join(names)}",
                                file=spec.path, key=key)
    free = [i for i, n in enumerate(names) if n not in spec.fixed_joints]
    for joint in spec.initial_free:
        if joint not in spec.initial_posture:
            raise UserError(f"free joint {joint!r} needs a starting guess in initial.posture_deg",
                            file=spec.path, key="initial.free")
    for i in free:
        if names[i] not in spec.initial_posture:
            raise UserError(f"no starting posture for joint {names[i]!r} (give it in initial.posture_deg, "
                            "or fix it in model.fixed_joints)", file=spec.path, key="initial.posture_deg")
    return names, free


def _joint_bounds(spec, model, names, free) -> JointBounds:
    lower = np.array([model.lowerPositionLimit[i] for i in free])
    upper = np.array([model.upperPositionLimit[i] for i in free])
    lower = np.where(np.isfinite(lower) & (lower > -1e10), lower, -10.0)
    upper = np.where(np.isfinite(upper) & (upper < 1e10), upper, 10.0)
    if np.any(lower > upper):
        bad = names[free[int(np.argmax(lower > upper))]]
        raise UserError(f"joint {bad!r} has lower limit > upper limit", file=spec.urdf)
    start = np.array([spec.initial_posture[names[i]] for i in free])
    for j, i in enumerate(free):
        if not lower[j] - 1e-9 <= start[j] <= upper[j] + 1e-9:
            raise UserError(f"{names[i]} = {np.degrees(start[j]):.1f}° is outside the joint limits "
                            f"[{np.degrees(lower[j]):.1f}, {np.degrees(upper[j]):.1f}]°",
                            file=spec.path, key="initial.posture_deg")
    for c in spec.contacts:
        if c.pivot:   # the heel only lifts: pivot angle >= 0
            j = [names[i] for i in free].index(c.pivot)
            lower[j] = max(lower[j], 0.0)
    end = np.array([spec.final_guess.get(names[i], 0.0) for i in free])
    end = np.clip(end, lower, upper)
    return JointBounds(lower, upper, start, end, [names[i] for i in free])


def _full_matrix(rows_free: ca.MX, free: list, fixed_values: np.ndarray, K: int) -> ca.MX:
    """Stack free rows (decision expressions) and fixed rows (constants) into an (n, K) matrix."""
    rows = []
    it = iter(range(rows_free.shape[0]))
    for i in range(len(fixed_values)):
        if i in free:
            rows.append(rows_free[next(it), :])
        else:
            rows.append(ca.MX(ca.DM(np.full((1, K), fixed_values[i]))))
    return ca.vertcat(*rows)


def _resample(result, tau: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Columns of a result's per-node ``values`` (N, ...) at normalized times ``tau``, as (..., len(tau))."""
    source = result.time / result.time[-1]
    flat = values.reshape(len(source), -1)
    out = np.stack([np.interp(tau, source, flat[:, j]) for j in range(flat.shape[1])])
    return out.reshape(values.shape[1:] + (len(tau),))


def _physics_blocks(spec, traj, names, muscles, contacts, contact_vars, Q, physics) -> list:
    """The always-on constraints: collocation defects, inverse dynamics, strength, friction, centre of
    pressure and heel-rise complementarity, each row labelled with its point."""
    id_residual, margin, friction, cop = physics[:4]
    t_labels = [f"t={tau:.3f}T" for tau in traj.tau]
    blocks = []
    if traj.defects.shape[0]:
        per_name = traj.defects.shape[0] // len(traj.defect_names)
        labels = [f"{traj.name} {name} #{i}" for name in traj.defect_names for i in range(per_name)]
        blocks.append(ConstraintBlock.equal("collocation defects", traj.defects, labels))
    blocks.append(ConstraintBlock.equal("inverse dynamics", id_residual,
                                        [f"inverse dynamics {n} @ {t}" for t in t_labels for n in names]))
    if margin.shape[0]:
        blocks.append(ConstraintBlock.between("muscle strength", margin,
                                              [f"strength {m.name} @ {t}" for t in t_labels for m in muscles],
                                              -np.inf, 0.0))
    if contacts:
        blocks.append(ConstraintBlock.between(
            "friction", friction, [f"friction {c} {s} @ {t}" for t in t_labels for c in contacts for s in "+-"],
            -np.inf, 0.0))
        blocks.append(ConstraintBlock.between(
            "centre of pressure", cop,
            [f"COP {c} {s} @ {t}" for t in t_labels for c in contacts for s in ("heel", "toe")], -np.inf, 0.0))
    for c in spec.contacts:
        if c.pivot:
            # Heel rise: while the heel is up (angle > 0) the floor pushes only at the toe, so the moment about
            # the toe vanishes. Complementarity angle · M_y/BW = 0, relaxed to <= tolerance.
            w_c = contact_vars[[cc.name for cc in spec.contacts].index(c.name)]
            product = Q[names.index(c.pivot), :] * w_c[2, :]
            blocks.append(ConstraintBlock.between(
                f"heel rise {c.name}", product, [f"heel rise {c.name} @ {t}" for t in t_labels],
                -np.inf, c.pivot_tolerance))
    return blocks


def _decision_parts(spec, traj, T, duration_guess, f_norm, max_force, contacts, contact_vars, tau_res_norm,
                    guess, body_weight) -> list:
    """(variables, lower, upper, initial guess) of each block of the decision vector."""
    K, nm = traj.n_points, f_norm.shape[0]
    f_upper = 1.0 if spec.strength == "constant" else MAX_FORCE_RATIO
    parts = [(traj.w, traj.w_lower, traj.w_upper, traj.w_guess),
             (T, [spec.duration_min], [spec.duration_max], [duration_guess])]
    f_guess = np.full((nm, K), 0.05)
    if guess is not None and nm:
        f_guess = np.clip(_resample(guess, traj.tau, guess.muscle_force) / max_force[:, None], 0.0, f_upper)
    parts.append((ca.vec(f_norm), np.zeros(nm * K), np.full(nm * K, f_upper), f_guess.ravel(order="F")))
    for c, (cp, w_c) in enumerate(zip(contacts.values(), contact_vars)):
        mid = 0.5 * (cp.heel_offset + cp.toe_offset)
        lo = np.tile([-10.0, 0.0, -2.0], K)
        hi = np.tile([10.0, 10.0, 2.0], K)
        w_guess = np.tile([0.0, 1.0, -mid], K)
        if guess is not None:
            wrench = np.stack([guess.contact_force[:, c, 0], guess.contact_force[:, c, 2],
                               guess.contact_moment[:, c, 1]], axis=1) / body_weight
            w_guess = np.clip(_resample(guess, traj.tau, wrench), lo.reshape(K, 3).T, hi.reshape(K, 3).T)
            w_guess = w_guess.ravel(order="F")
        parts.append((ca.vec(w_c), lo, hi, w_guess))
    if tau_res_norm.numel():
        parts.append((ca.vec(tau_res_norm), -np.ones(tau_res_norm.numel()), np.ones(tau_res_norm.numel()),
                      np.zeros(tau_res_norm.numel())))
    return parts


def _exported(fns, traj, T, Q, V, A, F_muscle, tau_res, com, com_vel, contacts) -> dict:
    """Named per-point quantities written to the result (evaluated once, after the solve)."""
    K, nm, nv = traj.n_points, F_muscle.shape[0], Q.shape[0]
    lengths, arms, lengthening = fns.muscle_geometry.map(K)(Q, V)
    outputs = {
        "time": T * ca.DM(traj.tau).T, "q": Q, "v": V, "a": A, "muscle_force": F_muscle,
        "muscle_strength": fns.muscle_strength.map(K)(lengths, lengthening) if nm else ca.MX(0, K),
        "muscle_length": lengths, "muscle_moment_arm": arms,
        "tau_muscle": fns.muscle_generalized.map(K)(Q, F_muscle) if nm else ca.MX(nv, K),
        "tau_reserve": tau_res, "tau_rnea": fns.inverse_dynamics.map(K)(Q, V, A),
        "com": com, "com_velocity": com_vel,
    }
    tau_contact = ca.MX(nv, K)
    for name, cp in contacts.items():
        outputs[f"contact_force_{name}"] = cp.force
        outputs[f"contact_moment_{name}"] = cp.moment
        tau_contact += fns.contact_generalized[name].map(K)(Q, cp.force, cp.moment)
    outputs["tau_contact"] = tau_contact
    return outputs


def _trajectory(spec: ProblemSpec, bounds: JointBounds, T: ca.MX, duration_guess: float):
    """The transcription named in the spec, on its (possibly graded) mesh."""
    nodes = mesh_nodes(spec.intervals, spec.refine_after, spec.refine_factor)
    make = {"trapezoidal": trapezoidal, "hermite_simpson": hermite_simpson}.get(spec.method)
    if make is not None:
        return make(spec.intervals, bounds, T, duration_guess,
                    takeoff=any(t.term == "takeoff" for t in spec.constraints), nodes=nodes)
    breaks = mesh_nodes(spec.control_points - spec.spline_order + 1, spec.refine_after, spec.refine_factor)
    return bspline(spec.intervals, bounds, T, duration_guess, spec.control_points, spec.spline_order,
                   nodes=nodes, breaks=breaks)


def _contact_variables(spec: ProblemSpec, sym, K: int, body_weight: float, q_neutral: np.ndarray):
    """Per contact a (3, K) wrench variable [F_x, F_z in body weights; M_y in body weight · m] and its
    ContactPoints (world force and moment in N, N m; support limits from the neutral posture)."""
    contact_vars, contacts = [], {}
    for c in spec.contacts:
        w_c = ca.MX.sym(f"contact_{c.name}", 3, K)
        contact_vars.append(w_c)
        zero = ca.MX(1, K)
        force = ca.vertcat(w_c[0, :], zero, w_c[1, :]) * body_weight
        moment = ca.vertcat(zero, w_c[2, :] * body_weight, zero)
        heel, toe = numeric_frame_offsets(sym, c.frame, c.heel, c.toe, q_neutral)
        contacts[c.name] = ContactPoints(c.name, c.frame, force, moment, heel, toe, c.friction)
    return contact_vars, contacts


def _reserve_torques(spec: ProblemSpec, names: list, K: int):
    """Normalized reserve-torque variables (listed joints × K) and the full (nv, K) torque in N m."""
    reserve_idx = [names.index(j) for j in spec.reserve_joints]
    tau_res_norm = ca.MX.sym("tau_reserve", len(reserve_idx), K)
    tau_res = ca.vertcat(*[tau_res_norm[reserve_idx.index(i), :] * spec.reserve_max if i in reserve_idx
                           else ca.MX(1, K) for i in range(len(names))])
    return tau_res_norm, tau_res


def _objective_terms(spec: ProblemSpec, ctx: NodeContext, tau_res_norm: ca.MX):
    """Weighted objective terms of the problem file (and the reserve-torque penalty), with unique names."""
    term_values, term_names = [], []
    for term in spec.objectives:
        term_values.append(term.weight * OBJECTIVES[term.term].function(ctx, term.params))
        term_names.append(term.term if term.term not in term_names else f"{term.term}_{len(term_names)}")
    if tau_res_norm.numel():
        term_values.append(spec.reserve_weight * ctx.integral(ca.sum1(tau_res_norm**2)) / ctx.T)
        term_names.append("reserve_torques")
    return term_values, term_names


def build_problem(spec: ProblemSpec, guess=None) -> BuiltProblem:
    """Turn a checked problem spec into an NLP ready for IPOPT; ``guess`` (a Result of the same problem,
    e.g. on a coarser mesh) replaces the straight-line initial guess."""
    human = load_human(spec.urdf, spec.subject.get("height"), spec.subject.get("mass"))
    model = human.pin_model
    sym = SymbolicDynamics(model)
    names, free = _joint_layout(spec, model)
    bounds = _joint_bounds(spec, model, names, free)
    duration_guess = spec.duration_guess
    if guess is not None:
        bounds.profile = lambda tau: tuple(_resample(guess, tau, x[:, free]) for x in (guess.q, guess.v, guess.a))
        duration_guess = float(np.clip(guess.time[-1], spec.duration_min, spec.duration_max))
    frame_names = {f.name for f in model.frames}
    for c in spec.contacts:
        for field_name in ("frame", "heel", "toe"):
            if getattr(c, field_name) not in frame_names:
                raise UserError(f"frame {getattr(c, field_name)!r} is not in the model {spec.urdf.name}",
                                file=spec.path, key=f"contact.{c.name}.{field_name}")

    muscles = human.muscles
    nm = len(muscles)
    fns = build_model_functions(sym, muscles, {c.name: c.frame for c in spec.contacts}, spec.strength)
    mass = float(sum(inertia.mass for inertia in model.inertias))
    g = float(np.linalg.norm(model.gravity.linear))
    body_weight = mass * g

    T = ca.MX.sym("T")
    traj = _trajectory(spec, bounds, T, duration_guess)
    K = traj.n_points

    fixed_values = np.array([spec.fixed_joints.get(n, 0.0) for n in names])
    Q = _full_matrix(traj.q, free, fixed_values, K)
    V = _full_matrix(traj.v, free, np.zeros(len(names)), K)
    A = _full_matrix(traj.a, free, np.zeros(len(names)), K)

    f_norm = ca.MX.sym("f_norm", nm, K)
    max_force = np.array([m.max_isometric_force for m in muscles])
    F_muscle = f_norm * ca.DM(max_force) if nm else ca.MX(0, K)
    q_neutral = fixed_values.copy()
    contact_vars, contacts = _contact_variables(spec, sym, K, body_weight, q_neutral)
    W = ca.vertcat(*contact_vars) if contact_vars else ca.MX(0, K)
    tau_res_norm, tau_res = _reserve_torques(spec, names, K)

    point = build_point_function(fns, muscles, list(contacts.values()), body_weight, spec.strength,
                                 model.nq, model.nv)
    # The per-point physics enters the NLP through symbols y_sym = point(z) per column; the lifted
    # derivatives (derivatives.py) substitute them and differentiate point by point.
    z_parts = [ca.SX.sym(point.name_in(i), point.sparsity_in(i)) for i in range(point.n_in())]
    stacked = ca.Function("point_physics_stacked", [ca.vertcat(*z_parts)], [ca.vertcat(*point(*z_parts))],
                          ["z"], ["y"], {"cse": True})
    sizes = [point.size1_out(i) for i in range(point.n_out())]
    y_sym = ca.MX.sym("physics", sum(sizes), K)
    physics = ca.vertsplit(y_sym, list(np.cumsum([0] + sizes)))
    com, com_vel = physics[4], physics[5]
    Z = ca.vertcat(Q, V, A, f_norm, W, tau_res)

    blocks = _physics_blocks(spec, traj, names, muscles, contacts, contact_vars, Q, physics)
    held = [j for j, i in enumerate(free) if names[i] not in spec.initial_free]
    if held:
        start = ca.DM(bounds.start_guess[held])
        blocks.append(ConstraintBlock.equal("initial posture", traj.q[held, 0] - start,
                                            [f"initial {bounds.names[j]}" for j in held]))

    ctx = NodeContext(tau=traj.tau, T=T, weights=traj.weights, q=Q, v=V, a=A, free_index=free,
                      muscle_force=F_muscle, muscle_max_force=max_force,
                      muscle_activation=physics[6],
                      muscle_names=[m.name for m in muscles],
                      com=com, com_velocity=com_vel, contacts=contacts, body_weight=body_weight,
                      gravity=g, joint_names=names)
    for term in spec.constraints:
        try:
            blocks.extend(CONSTRAINTS[term.term].function(ctx, term.params))
        except KeyError as exc:
            raise UserError(f"{exc.args[0]}", file=spec.path, key=term.key) from None

    term_values, term_names = _objective_terms(spec, ctx, tau_res_norm)
    objective = ca.sum1(ca.vertcat(*term_values))

    parts = _decision_parts(spec, traj, T, duration_guess, f_norm, max_force, contacts, contact_vars,
                            tau_res_norm, guess, body_weight)
    x = ca.vertcat(*[p[0] for p in parts])
    lbx = np.concatenate([np.asarray(p[1], float).ravel() for p in parts])
    ubx = np.concatenate([np.asarray(p[2], float).ravel() for p in parts])
    x0 = np.concatenate([np.asarray(p[3], float).ravel() for p in parts])

    g_lifted = ca.vertcat(*[b.expr for b in blocks])
    lbg = np.concatenate([b.lower for b in blocks])
    ubg = np.concatenate([b.upper for b in blocks])
    g_labels = [label for b in blocks for label in b.labels]
    assert len(g_labels) == g_lifted.shape[0], "constraint labels out of step with rows"
    label = f"{spec.urdf.stem}_points" if spec.solver.get("compile") else None
    objective, g_expr, y_value, derivatives = lifted_derivatives(x, objective, g_lifted, y_sym, Z, stacked, label)

    def at_solution(expr):
        return ca.substitute([expr], [y_sym], [y_value])[0]

    outputs = _exported(fns, traj, T, Q, V, A, F_muscle, tau_res, com, com_vel, contacts)
    extract = ca.Function("extract", [x], [at_solution(v) for v in outputs.values()], ["x"], list(outputs.keys()))
    terms_fn = ca.Function("objective_terms", [x], [at_solution(ca.vertcat(*term_values))], ["x"], ["terms"])
    standing_com = np.array(fns.com(q_neutral, np.zeros(model.nv))[0]).ravel()

    return BuiltProblem(
        spec=spec, human=human, sym=sym, functions=fns,
        nlp={"x": x, "f": objective, "g": g_expr}, nlp_options=derivatives, x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg,
        g_labels=g_labels, extract=extract, objective_terms=terms_fn, term_names=term_names,
        joint_names=names, muscle_names=[m.name for m in muscles], contact_names=list(contacts),
        tau=traj.tau, body_weight=body_weight, standing_com=standing_com)
