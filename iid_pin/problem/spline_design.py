"""B-spline control points as named parameters (``[coordinates.NAME] parameterization = "bspline"`` with
``design = true``): the coordinate's motion is then a function of parameters alone, so an outer loop can take
the control points as its design and leave the inner problem the forces and the duration.

``start_at_rest`` ties the first ``order − 1`` control points into one parameter, ``NAME_c1``: a clamped
spline has v = a = 0 at τ = 0 exactly when they are equal (the static start by construction, not as rows a
random design would violate). A coordinate whose start ``[initial]`` holds has ``NAME_c1`` fixed there."""

import numpy as np

from iid_pin.base.errors import UserError


def control_names(spec) -> list:
    """The parameter name of each control point: NAME_c1 .. NAME_cn, the tied ones all NAME_c1."""
    tied = spec.order - 1 if spec.start_at_rest else 1
    return [f"{spec.name}_c{1 if i <= tied else i}" for i in range(1, spec.control_points + 1)]


def control_parameters(spec, start: float | None, held: bool, end: float | None, t) -> list:
    """(name, guess, free, lower, upper) of each distinct control-point parameter of a design spline.
    ``start``/``end``: the [initial] and [final_guess] postures (None: not given); ``held``: [initial] holds
    the start. The guess is the file's ``guess`` or a straight line from start to end; ``t``: the table."""
    lo, hi = spec.bounds
    n = spec.control_points
    names = control_names(spec)
    if spec.guess is None:
        first = float(np.clip(0.0 if start is None else start, lo, hi))
        last = float(np.clip(first if end is None else end, lo, hi))
        guess = list(first + (last - first) * np.linspace(0.0, 1.0, n))
        guess = [first if name == names[0] else g for name, g in zip(names, guess)]
    else:
        guess = [float(g) for g in spec.guess]
        if len(guess) != n:
            raise t.error("guess", f"{len(guess)} control points given, control_points = {n}")
        tied = [g for name, g in zip(names, guess) if name == names[0]]
        if max(tied) - min(tied) > 1e-12:
            raise t.error("guess", f"start_at_rest ties the first {len(tied)} control points: they must be equal, "
                                   f"got {tied}")
    if held and start is not None and abs(guess[0] - start) > 1e-6:
        raise t.error("guess", f"the first control point {guess[0]} must be the held initial posture {start} "
                               "(initial.posture_deg; list the joint in initial.free to optimize it)")
    if held and start is not None:
        guess = [start if name == names[0] else g for name, g in zip(names, guess)]
    outside = [g for g in guess if not lo <= g <= hi]
    if outside:
        raise t.error("guess", f"control point {outside[0]} lies outside bounds = [{lo}, {hi}]")
    parameters, seen = [], set()
    for name, value in zip(names, guess):
        if name in seen:
            continue
        seen.add(name)
        fixed = held and name == names[0]
        parameters.append((name, value, not fixed, value if fixed else lo, value if fixed else hi))
    return parameters


def check_bounds(spec, joint_lower: float, joint_upper: float, element_lower: float | None, file):
    """The design bounds within the joint's limits (and an element's bound, e.g. one that lets the joint move
    one way only): a UserError naming ``[coordinates.NAME.bounds]`` otherwise."""
    lo, hi = spec.bounds
    floor = joint_lower if element_lower is None else max(joint_lower, element_lower)
    if lo < floor - 1e-9 or hi > joint_upper + 1e-9:
        raise UserError(f"bounds = [{lo}, {hi}] leave the joint's range [{floor}, {joint_upper}] (the URDF limits"
                        f"{'' if element_lower is None else ' and a force element'})", file=file,
                        key=f"{spec.key}.bounds")
