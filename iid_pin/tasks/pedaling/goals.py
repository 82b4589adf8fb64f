"""The pedaling goal: the duration is one crank revolution at the cadence."""


def one_revolution(ctx, params):
    """The duration is one crank revolution at the cadence: T · cadence / 60 = 1 (``cadence``: the name of a
    parameter in rpm)."""
    name = params["cadence"]
    if name not in ctx.parameters:
        raise KeyError(f"no parameter {name!r} (the cadence in rpm); known: {', '.join(ctx.parameters) or '(none)'}")
    ctx.constraint("one revolution", ctx.T * ctx.parameters[name] / 60.0 - 1.0, ["T cadence / 60 - 1"])
