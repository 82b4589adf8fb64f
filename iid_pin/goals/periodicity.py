"""Symmetric periodicity (OpenSim Moco's MocoPeriodicityGoal with name pairs): half a gait cycle whose end is
its start mirrored, x_r(T) = x_l(0) and x_l(T) = x_r(0), every unpaired quantity equal at both ends."""

import casadi as ca

DEFAULT_PAIRS = (("_r", "_l"),)


def read_pairs(value) -> tuple:
    """The suffix pairs of ``pairs`` (default _r ↔ _l), or a KeyError saying what is wrong."""
    if value is None:
        return DEFAULT_PAIRS
    if not isinstance(value, list) or not all(
            isinstance(p, list) and len(p) == 2 and all(isinstance(s, str) and s for s in p) and p[0] != p[1]
            for p in value):
        raise KeyError(f"'pairs' must be a list of two different suffixes each, e.g. [[\"_r\", \"_l\"]], got {value!r}")
    return tuple(tuple(p) for p in value)


def partner(name: str, pairs) -> str:
    """The mirror name of ``name`` (its suffix swapped by the first pair that matches), or ``name`` itself."""
    for a, b in pairs:
        if name.endswith(a):
            return name[:-len(a)] + b
        if name.endswith(b):
            return name[:-len(b)] + a
    return name


def _names(params, key: str, known: list, what: str) -> list:
    names = params.get(key) or []
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise KeyError(f"'{key}' must be a list of {what} names")
    for name in names:
        if name not in known:
            raise KeyError(f"'{key}' names {name!r}, not one of the {what}s: {', '.join(known) or '(none)'}")
    return names


def mirrored_rows(start, end, labels: list, pairs, skip=(), negate=(), what: str = "") -> tuple:
    """(end − mirror(start) rows, their labels) for the rows named ``labels`` of two (n, 1) columns, the rows
    in ``skip`` left out, those in ``negate`` mirrored with a sign change (a lateral coordinate)."""
    rows, names = [], []
    for i, label in enumerate(labels):
        if label in skip:
            continue
        other = partner(label, pairs)
        if other not in labels:
            raise KeyError(f"the symmetry map pairs {what} {label!r} with {other!r}, which the problem does not have; "
                           f"known: {', '.join(labels)}")
        sign = -1.0 if label in negate else 1.0
        rows.append(end[i] - sign * start[labels.index(other)])
        names.append(f"periodic {what} {label}(T) = {'-' if sign < 0 else ''}{other}(0)")
    return (ca.vertcat(*rows) if rows else ca.MX(0, 1)), names


def _element_rows(ctx, params, pairs) -> list:
    """(name, expr, labels) per element quantity made periodic: the muscles' states, the named controls."""
    blocks = []
    if params["muscle_states"]:
        for element in ctx.elements.values():
            if element.kind == "muscle":
                blocks.append((f"{element.name} activation", ctx.output(f"{element.name}_activation"), element.names))
                if element.activation == "dynamics" and element.compliant:
                    blocks.append((f"{element.name} tendon force", ctx.output(f"{element.name}_tendon_force"),
                                   element.compliant_names))
    for name in _names(params, "controls", list(ctx.elements), "force element"):
        element = ctx.elements[name]
        if element.kind == "reserve":
            torque = ctx.output(f"{name}_torque")
            blocks.append((f"{name} control", torque[element.indices, :] / element.maximum, list(element.joints)))
        elif element.kind == "muscle":
            if element.activation != "dynamics":
                raise KeyError(f"'controls' names {name!r}: its muscles have no excitations (activation bounds)")
            blocks.append((f"{name} excitation", ctx.output(f"{name}_excitation"), element.names))
        else:
            raise KeyError(f"'controls' names {name!r}, a {element.kind} element: name reserve or muscles elements")
    return blocks


def periodicity(ctx, params):
    """Symmetric periodicity: q_c(T) = q_c'(0) for every optimized coordinate c, c' its mirror by ``pairs``
    (itself when unpaired), the same for the speeds (``speeds``), the muscle activations (``muscle_states``)
    and the controls of the ``controls`` elements (reserve torques, muscle excitations); ``exclude`` leaves
    coordinates' positions out (pelvis_tx), ``exclude_speeds`` their speeds, ``negate`` flips the sign."""
    pairs = read_pairs(params.get("pairs"))
    free = [ctx.joint_names[i] for i in ctx.free_index]
    exclude = _names(params, "exclude", free, "optimized coordinate")
    exclude_speeds = _names(params, "exclude_speeds", free, "optimized coordinate")
    negate = _names(params, "negate", free, "optimized coordinate")
    index = list(ctx.free_index)
    quantities = [("q", ctx.q, exclude)] + ([("v", ctx.v, exclude_speeds)] if params["speeds"] else [])
    for what, values, skip in quantities:
        expr, labels = mirrored_rows(values[index, 0], values[index, -1], free, pairs, skip, negate, what)
        if labels:
            ctx.constraint(f"periodic {what}", expr, labels)
    for what, values, labels in _element_rows(ctx, params, pairs):
        expr, rows = mirrored_rows(values[:, 0], values[:, -1], list(labels), pairs, what=what)
        if rows:
            ctx.constraint(f"periodic {what}", expr, rows)


PERIODICITY_PARAMS = {"pairs": None, "exclude": [], "exclude_speeds": [], "negate": [], "speeds": True,
                      "muscle_states": True, "controls": []}
