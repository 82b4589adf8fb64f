"""Goals that any task may use. Each is ``f(ctx, params)``: it returns a value (a cost to minimize, or
in constraint mode a quantity to bound) or None when it only adds constraints (ctx.constraint)."""

import casadi as ca
import numpy as np

from iid_pin.goals.effort import divided

NORMALIZATIONS = ("strength", "max_isometric_force", "excitation")


def _muscle_ratio(ctx, params) -> ca.MX:
    """(nm, K) muscle force over strength f_i/N_i (the seed's criteria; the activation with activation
    dynamics), over F_max, or the excitation (muscles with activation dynamics)."""
    muscles = ctx.element("muscle", params.get("muscles"))
    if params["normalize"] not in NORMALIZATIONS:
        raise KeyError(f"normalize must be one of {', '.join(NORMALIZATIONS)}")
    if params["normalize"] == "excitation":
        return ctx.output(muscles.excitation_output())
    if params["normalize"] == "strength":
        return ctx.output(f"{muscles.name}_activation")
    return ctx.output(f"{muscles.name}_force") / muscles.max_force[:, None]


def muscle_activity(ctx, params):
    """(1/T) ∫ [(Σ_i (f_i/N_i)^p)^(1/p)]^q dt: the seed's pedaling criterion (f/N by default)."""
    p, q = params["p"], params["q"]
    inner = ca.sum1(_muscle_ratio(ctx, params) ** p)
    return ctx.mean(inner if p == q else inner ** (q / p))


def muscle_effort(ctx, params):
    """∫ Σ_i (f_i/N_i)^p dt over the movement (grows with duration, unlike the mean), divided by the centre of
    mass displacement with ``divide_by_displacement`` (control_effort for reserves, weights, |u|^p)."""
    return divided(ctx, params, ctx.integral(ca.sum1(_muscle_ratio(ctx, params) ** params["p"])))


def max_max(ctx, params):
    """max over time and muscles of f_i/N_i, written with an epigraph variable s: f_i/N_i <= s at every
    point, value s (smooth for IPOPT, exact at the optimum)."""
    ratio = _muscle_ratio(ctx, params)
    s = ctx.variable(f"{ctx.key}_s", 1, 0.0, params["upper_bound"], 0.5)
    muscles = ctx.element("muscle", params.get("muscles"))
    labels = [f"max-max {m} @ {t}" for t in ctx.point_labels() for m in muscles.names]
    ctx.constraint("max-max epigraph", ratio - ca.repmat(s, ratio.shape[0], ratio.shape[1]), labels,
                   -np.inf, 0.0)
    return s


def acceleration_smoothing(ctx, params):
    """Mean over point pairs of Σ_j (Δa_j · Δτ)², (rad/s²)²: penalizes point-to-point acceleration jumps
    and vanishes with mesh refinement. Collocation needs it: accelerations alternating +A, −A, or spiking at
    one point, move nothing yet would satisfy inverse dynamics point by point."""
    dtau = ca.repmat(ca.DM(np.diff(ctx.tau)).T, ctx.a.shape[0], 1)
    jumps = (ctx.a[:, 1:] - ctx.a[:, :-1]) * dtau
    return ca.sum2(ca.sum1(jumps**2)) / (ctx.a.shape[1] - 1)


def duration(ctx, params):
    """The final time T (s)."""
    return ctx.T


def _chosen(ctx, params) -> tuple[list, list]:
    """The optimized coordinates named in ``joints`` (default: all of them), as (indices, names). In a closed
    chain name only independent ones: the loop's own rows already hold the others."""
    joints = params.get("joints")
    free_names = [ctx.joint_names[i] for i in ctx.free_index]
    if joints is None:
        return list(ctx.free_index), free_names
    if not isinstance(joints, list) or not all(isinstance(j, str) for j in joints):
        raise KeyError("'joints' must be a list of joint names")
    for joint in joints:
        if joint not in free_names:
            raise KeyError(f"{joint!r} is not an optimized coordinate; those are: {', '.join(free_names)}")
    return [ctx.joint_names.index(j) for j in joints], list(joints)


def static_start(ctx, params):
    """Start at rest, statically held: v = 0 and a = 0 at t = 0 for the optimized coordinates (or ``joints``),
    and every element state steady (muscle activations, tendon forces: their derivatives 0 at t = 0)."""
    free, names = _chosen(ctx, params)
    ctx.constraint("static start v", ctx.v[free, 0], [f"v0 {n}" for n in names])
    ctx.constraint("static start a", ctx.a[free, 0], [f"a0 {n}" for n in names])
    for derivative in ctx.state_derivatives:
        rows = ctx.output(derivative)
        ctx.constraint(f"static start {derivative}", rows[:, 0], [f"{derivative}(0) #{i}" for i in range(rows.shape[0])])


def final_rest(ctx, params):
    """End at rest: v = 0 at the final time for the optimized coordinates (or ``joints``)."""
    free, names = _chosen(ctx, params)
    ctx.constraint("final rest v", ctx.v[free, -1], [f"v(T) {n}" for n in names])


def initial_rest(ctx, params):
    """Start at rest: v = 0 at t = 0 for the optimized coordinates (or ``joints``); unlike static_start the
    accelerations and element states at t = 0 are free (OpenSim Moco's zero initial speeds)."""
    free, names = _chosen(ctx, params)
    ctx.constraint("initial rest v", ctx.v[free, 0], [f"v0 {n}" for n in names])


def final_posture(ctx, params):
    """End in a posture: q(T) = ``posture`` ({joint: value}, rad or m) for the optimized coordinates named."""
    posture = params.get("posture")
    if not isinstance(posture, dict) or not posture or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in posture.values()):
        raise KeyError("'posture' must be a table {joint = value} of finite numbers (rad or m)")
    free, names = _chosen(ctx, {"joints": list(posture)})
    ctx.constraint("final posture", ctx.q[free, -1], [f"q(T) {n}" for n in names],
                   np.array([posture[n] for n in names], float), np.array([posture[n] for n in names], float))


def monotonic(ctx, params):
    """Coordinates that only move one way: v >= 0 for ``increasing``, v <= 0 for ``decreasing``."""
    for key, low, high in (("increasing", 0.0, np.inf), ("decreasing", -np.inf, 0.0)):
        joints = params.get(key) or []
        if not isinstance(joints, list) or not all(isinstance(j, str) for j in joints):
            raise KeyError(f"'{key}' must be a list of joint names")
        for joint in joints:
            if joint not in ctx.joint_names:
                raise KeyError(f"unknown joint {joint!r} in '{key}'; the model's joints: {', '.join(ctx.joint_names)}")
            i = ctx.joint_names.index(joint)
            ctx.constraint(f"monotonic {joint}", ctx.v[i, :], [f"{joint} {key} @ {t}" for t in ctx.point_labels()],
                           low, high)


def activation_dynamics(ctx, params):
    """First-order activation dynamics in bound form: with a_i = f_i/N_i(q, v),
    −a/τ_deact <= da/dt <= (1 − a)/τ_act between consecutive points (trapezoidal in a; s).

    Exactly the activation histories that da/dt = (e − a)/τ(e, a) reaches with some excitation
    0 <= e <= 1 (τ = τ_act when e > a, τ_deact otherwise), so no excitation variables are needed."""
    t_act, t_deact = params["activation_time"], params["deactivation_time"]
    if not (isinstance(t_act, (int, float)) and isinstance(t_deact, (int, float)) and t_act > 0 and t_deact > 0):
        raise KeyError("activation_time and deactivation_time must be numbers > 0 (s)")
    muscles = ctx.element("muscle", params.get("muscles"))
    if muscles.activation == "dynamics":
        raise KeyError('the muscles already have activation = "dynamics": drop this bound-form goal')
    n = len(muscles.names)
    if n == 0:
        return
    activation = ctx.output(f"{muscles.name}_activation")
    step = activation[:, 1:] - activation[:, :-1]
    mean = 0.5 * (activation[:, 1:] + activation[:, :-1])
    dt = ca.repmat(ca.DM(np.diff(ctx.tau)).T, n, 1) * ctx.T
    labels = [f"activation {name} @ {t}" for t in ctx.point_labels(slice(1, None)) for name in muscles.names]
    ctx.constraint("activation rise", step * t_act - dt * (1.0 - mean), labels, -np.inf, 0.0)
    ctx.constraint("activation fall", -step * t_deact - dt * mean, labels, -np.inf, 0.0)
