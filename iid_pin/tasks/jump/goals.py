"""The squat jump's goals: its criterion, take-off, take-off rotation, no countermovement."""

import casadi as ca
import numpy as np


def jump_height(ctx, params):
    """−(Y_COM + V_COM²/2g) at the final point: the seed's criterion, as a cost to minimize (m)."""
    com, com_velocity = ctx.output("com"), ctx.output("com_velocity")
    return -(com[2, -1] + com_velocity[2, -1] ** 2 / (2 * ctx.gravity))


def takeoff(ctx, params):
    """Leave the ground at the final time: the contact's normal force reaches zero, COM rising.

    Muscle forces may change at once, so at the take-off instant inverse dynamics admits huge
    accelerations (the body is unloaded but the foot still held). That instant has no effect on the
    motion: the transcription integrates the last interval with the acceleration of the point before T
    (see collocation.py), and the final acceleration enters inverse dynamics at T only."""
    contact = ctx.element("contact", params.get("contact"))
    force = ctx.output(f"{contact.name}_force")
    ctx.constraint("takeoff normal force", force[2, -1], [f"{contact.name} Fz(T)"])
    ctx.constraint("takeoff COM rising", ctx.output("com_velocity")[2, -1], ["COM vz(T)"], 0.0, np.inf)


def takeoff_rotation(ctx, params):
    """Leave the ground without spinning: |L(T)| <= ``limit`` (kg m²/s) for the whole-body angular momentum
    about the centre of mass, each world component in ``axes`` (default the sagittal one, "y"). After
    take-off L is conserved; a jumper who must land on the feet cannot take off rotating freely."""
    limit = params["limit"]
    if not isinstance(limit, (int, float)) or isinstance(limit, bool) or limit < 0:
        raise KeyError(f"'limit' must be a number >= 0 (kg m^2/s), got {limit!r}")
    axes = params["axes"]
    if not isinstance(axes, list) or not axes or any(a not in ("x", "y", "z") for a in axes):
        raise KeyError(f"'axes' must be a list of \"x\", \"y\", \"z\", got {axes!r}")
    rows = [("xyz".index(a), a) for a in axes]
    momentum = ctx.output("angular_momentum")
    ctx.constraint("takeoff rotation", ca.vertcat(*[momentum[i, -1] for i, _ in rows]),
                   [f"L{a}(T)" for _, a in rows], -float(limit), float(limit))


def no_countermovement(ctx, params):
    """A squat jump: the centre of mass never moves down (v_z,COM >= 0 at every point)."""
    labels = [f"COM vz @ {t}" for t in ctx.point_labels()]
    ctx.constraint("no countermovement", ctx.output("com_velocity")[2, :], labels, 0.0, np.inf)
