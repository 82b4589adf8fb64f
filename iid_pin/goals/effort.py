"""Control effort with an exponent (OpenSim Moco's MocoControlGoal): ∫ Σ_i w_i |u_i|^p dt over the muscle
excitations (activations with activation bounds) and the reserve controls, optionally divided by the
displacement of the centre of mass or by the duration."""

import casadi as ca


def displacement(ctx) -> ca.MX:
    """|com(T) − com(0)| (m), the person's centre of mass (Moco's system displacement)."""
    com = ctx.output("com")
    step = com[:, -1] - com[:, 0]
    return ca.sqrt(ca.sumsqr(step))


def divided(ctx, params, value):
    """``value`` divided by the displacement and/or the duration when the goal's flags ask for it."""
    for key in ("divide_by_displacement", "divide_by_duration"):
        if not isinstance(params.get(key, False), bool):
            raise KeyError(f"'{key}' must be true or false")
    if params.get("divide_by_displacement"):
        value = value / displacement(ctx)
    if params.get("divide_by_duration"):
        value = value / ctx.T
    return value


def controls(ctx, names) -> list:
    """(labels, (n, K) controls) per element: muscles' excitations (dynamics) or activations (bounds), reserve
    torques over their maximum; ``names`` the elements (None: every muscles and reserve element)."""
    if names is None:
        names = [n for n, e in ctx.elements.items() if e.kind in ("muscle", "reserve")]
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise KeyError("'elements' must be a list of force element names")
    found = []
    for name in names:
        element = ctx.elements.get(name)
        if element is None or element.kind not in ("muscle", "reserve"):
            known = [n for n, e in ctx.elements.items() if e.kind in ("muscle", "reserve")]
            raise KeyError(f"'elements' names {name!r}, not a muscles or reserve element; known: "
                           f"{', '.join(known) or '(none)'}")
        if element.kind == "reserve":
            if element.joints:
                found.append((list(element.joints), ctx.output(f"{name}_torque")[element.indices, :] / element.maximum))
        elif element.names:
            output = f"{name}_excitation" if element.activation == "dynamics" else f"{name}_activation"
            found.append((element.names, ctx.output(output)))
    return found


def _power(u, p: float):
    """|u|^p; as (u²)^(p/2) its Hessian would be 0 · ∞ = NaN at u = 0, through |u| it is p(p−1)|u|^(p−2)."""
    return u * u if p == 2 else ca.fabs(u) ** p


def control_effort(ctx, params):
    """∫ Σ_i w_i |u_i|^p dt (u: excitations or activations of the muscles, reserve torque / max), p =
    ``exponent`` >= 2, w_i from ``weights`` {control = w} (a muscle's name, a reserve's joint; default 1),
    divided by the centre of mass displacement (``divide_by_displacement``) and/or T (``divide_by_duration``)."""
    p = params["exponent"]
    if not p >= 2:
        raise KeyError(f"'exponent' must be >= 2 (|u|^p smooth at u = 0, as Moco requires), got {p}")
    weights = params["weights"]
    found = controls(ctx, params.get("elements"))
    if not found:
        raise KeyError("no controls: the problem has no muscles or reserve element with controls")
    unknown = set(weights) - {label for labels, _ in found for label in labels}
    if unknown:
        raise KeyError(f"'weights' names {', '.join(sorted(unknown))}: not a control of the chosen elements")
    total = sum(ca.mtimes(ca.DM([weights.get(label, 1.0) for label in labels]).T, _power(u, p)) for labels, u in found)
    return divided(ctx, params, ctx.integral(total))


EFFORT_PARAMS = {"exponent": 2.0, "weights": {}, "elements": None, "divide_by_displacement": False,
                 "divide_by_duration": False}
