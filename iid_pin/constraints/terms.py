"""Optional constraint terms, looked up by name (``[[constraint]] term = "..."``).

Each term is ``f(ctx, params) -> list[ConstraintBlock]``. The physics itself (inverse dynamics,
muscle strength, contact unilaterality, friction, centre of pressure) is always on and lives in
the NLP builder, not here.
"""

import casadi as ca
import numpy as np

from iid_pin.objectives.terms import Term
from iid_pin.problem.context import ConstraintBlock, NodeContext


def takeoff(ctx: NodeContext, params: dict) -> list:
    """Leave the ground at the final time: the contact's normal force reaches zero, COM rising.

    Muscle forces may change at once, so at the take-off instant inverse dynamics admits huge
    accelerations (the body is unloaded but the foot still held). That instant has no effect on the
    motion: with collocation the transcription integrates the last interval with the acceleration of the
    point before T (see collocation.py), and the final acceleration enters inverse dynamics at T only."""
    contact = ctx.contact(params.get("contact"))
    blocks = [
        ConstraintBlock.equal("takeoff normal force", contact.force[2, -1], [f"{contact.name} Fz(T)"]),
        ConstraintBlock.between("takeoff COM rising", ctx.com_velocity[2, -1], ["COM vz(T)"], 0.0, np.inf),
    ]
    return blocks


def static_start(ctx: NodeContext, params: dict) -> list:
    """Start at rest, statically held: v = 0 and a = 0 at t = 0."""
    free = ctx.free_index
    names = [ctx.joint_names[i] for i in free]
    return [
        ConstraintBlock.equal("static start v", ctx.v[free, 0], [f"v0 {n}" for n in names]),
        ConstraintBlock.equal("static start a", ctx.a[free, 0], [f"a0 {n}" for n in names]),
    ]


def no_countermovement(ctx: NodeContext, params: dict) -> list:
    """A squat jump: the centre of mass never moves down (v_z,COM ≥ 0 at every point)."""
    labels = [f"COM vz @ t={tau:.3f}T" for tau in ctx.tau]
    return [ConstraintBlock.between("no countermovement", ctx.com_velocity[2, :], labels, 0.0, np.inf)]


def monotonic(ctx: NodeContext, params: dict) -> list:
    """Joints that only move one way: v ≥ 0 for ``increasing``, v ≤ 0 for ``decreasing`` (e.g. a push-off
    that only extends)."""
    blocks = []
    for key, low, high in (("increasing", 0.0, np.inf), ("decreasing", -np.inf, 0.0)):
        joints = params.get(key) or []
        if not isinstance(joints, list) or not all(isinstance(j, str) for j in joints):
            raise KeyError(f"'{key}' must be a list of joint names")
        for joint in joints:
            if joint not in ctx.joint_names:
                raise KeyError(f"unknown joint {joint!r} in '{key}'; the model's joints: {', '.join(ctx.joint_names)}")
            i = ctx.joint_names.index(joint)
            labels = [f"{joint} {key} @ t={tau:.3f}T" for tau in ctx.tau]
            blocks.append(ConstraintBlock.between(f"monotonic {joint}", ctx.v[i, :], labels, low, high))
    return blocks


def activation_dynamics(ctx: NodeContext, params: dict) -> list:
    """First-order activation dynamics in bound form: with activation a_i = f_i / N_i(q, v),
    −a/τ_deact ≤ da/dt ≤ (1 − a)/τ_act between consecutive points (trapezoidal in a, time constants in s).

    This is exactly the set of activation histories that da/dt = (e − a)/τ(e, a) reaches with some
    excitation 0 ≤ e ≤ 1 (τ = τ_act when e > a, τ_deact otherwise), so no excitation variables are needed.
    Without it the strength bound lets forces switch at once: the optimum is near bang-bang, finer meshes
    keep finding sharper switches, and at take-off the floor force can vanish within one interval."""
    t_act, t_deact = params["activation_time"], params["deactivation_time"]
    if not (isinstance(t_act, (int, float)) and isinstance(t_deact, (int, float)) and t_act > 0 and t_deact > 0):
        raise KeyError("activation_time and deactivation_time must be numbers > 0 (s)")
    n = ctx.muscle_force.shape[0]
    if n == 0:
        return []
    activation = ctx.muscle_activation
    step = activation[:, 1:] - activation[:, :-1]
    mean = 0.5 * (activation[:, 1:] + activation[:, :-1])
    dt = ca.repmat(ca.DM(np.diff(ctx.tau)).T, n, 1) * ctx.T
    labels = [f"activation {name} @ t={tau:.3f}T" for tau in ctx.tau[1:] for name in ctx.muscle_names]
    return [
        ConstraintBlock.between("activation rise", step * t_act - dt * (1.0 - mean), labels, -np.inf, 0.0),
        ConstraintBlock.between("activation fall", -step * t_deact - dt * mean, labels, -np.inf, 0.0),
    ]


def final_rest(ctx: NodeContext, params: dict) -> list:
    """End at rest: v = 0 at the final time (crank turns, reaching tasks)."""
    free = ctx.free_index
    names = [ctx.joint_names[i] for i in free]
    return [ConstraintBlock.equal("final rest v", ctx.v[free, -1], [f"v(T) {n}" for n in names])]


CONSTRAINTS = {
    "takeoff": Term(takeoff, {"contact": None}, takeoff.__doc__),
    "static_start": Term(static_start, {}, static_start.__doc__),
    "no_countermovement": Term(no_countermovement, {}, no_countermovement.__doc__),
    "monotonic": Term(monotonic, {"increasing": [], "decreasing": []}, monotonic.__doc__),
    # time constants: De Groote et al. 2016 (Ann Biomed Eng 44:2922), OpenSim DeGrooteFregly2016Muscle defaults
    "activation_dynamics": Term(activation_dynamics, {"activation_time": 0.015, "deactivation_time": 0.060},
                                activation_dynamics.__doc__),
    "final_rest": Term(final_rest, {}, final_rest.__doc__),
}
