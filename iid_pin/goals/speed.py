"""Average speed (OpenSim Moco's MocoAverageSpeedGoal): the displacement of a translational coordinate over
the movement's duration."""

import casadi as ca

PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


def is_translation(model, name: str) -> bool:
    """Whether joint ``name`` of the pin.Model is a prismatic (translational) one."""
    return model.joints[model.getJointId(name)].shortname() in PRISMATIC


def _translational(ctx, name) -> int:
    """The row of the optimized translational coordinate ``name`` (KeyError otherwise)."""
    if not isinstance(name, str):
        raise KeyError("'coordinate' must name the horizontal translation of the root (e.g. \"pelvis_tx\")")
    free = [ctx.joint_names[i] for i in ctx.free_index]
    if name not in free:
        raise KeyError(f"'coordinate' = {name!r} is not an optimized coordinate; those are: {', '.join(free)}")
    if ctx.model is not None:
        if not is_translation(ctx.model, name):
            raise KeyError(f"'coordinate' = {name!r} is not a translation (prismatic joint): the average speed needs "
                           "the root's horizontal translation")
    return ctx.joint_names.index(name)


def average_speed(ctx, params):
    """(q_c(T) − q_c(0)) / T (m/s) of the translational ``coordinate`` c; with ``speed`` = v given, the
    squared deviation ((q_c(T) − q_c(0))/T − v)², Moco's cost form. As a constraint: lower = upper = v."""
    i = _translational(ctx, params.get("coordinate"))
    mean = (ctx.q[i, -1] - ctx.q[i, 0]) / ctx.T
    target = params.get("speed")
    if target is None:
        return mean
    if isinstance(target, bool) or not isinstance(target, (int, float)):
        raise KeyError(f"'speed' must be a number (m/s), got {target!r}")
    return ca.power(mean - float(target), 2)


SPEED_PARAMS = {"coordinate": None, "speed": None}
