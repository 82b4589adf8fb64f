"""OpenSim joints as chains of URDF joints (one per coordinate), in our frames.

Frames: every link keeps the axes of its OpenSim body turned by ``C`` (OpenSim x forward, y up, z right ->
ours x forward, y left, z up): a point p in a body is ``C p`` in its link, a transform X is ``C X C^T``.
The world is OpenSim's ground turned the same way, so gravity is along -z.

- WeldJoint: one fixed joint. PinJoint: a revolute joint about the joint frame's z. PlanarJoint: prismatic x,
  prismatic y, revolute z (its coordinates in OpenSim's order rotation, x, y).
- CustomJoint: a revolute joint per rotation axis driven by a coordinate (LinearFunction of slope ±1: the
  URDF joint value is the coordinate's value), a prismatic joint per translation axis driven by a coordinate
  of no rotation (same rule); constant axes are folded into the joint origins. Translations that are
  functions of the rotation's coordinate (the knee's splines) are approximated by the pin joint with the
  best-fit fixed centre: X_FM(q) = T(t(q)) R(q) becomes T(p) R(q) T(s), p and s minimizing
  sum |t(q) - p - R(q) s|^2 over the coordinate's range (linear least squares). The rotation is exact, so
  every point of the child body is displaced by the same error t(q) - p - R(q) s, reported. With
  ``coupled_translations="joints"`` they are kept instead: one prismatic joint per such translation axis
  (named ``<joint>_<translationK>``, before the rotations, as OpenSim applies them) whose value follows the
  rotation's coordinate through a polynomial fitted to OpenSim's function within FIT_TOLERANCE
  (iid_pin.model.couplers; held in a problem by the ``coordinate_coupler`` element).
- A joint moved only by dependent coordinates of CoordinateCouplerConstraints (the patella) is not a
  degree of freedom here: :func:`coupled_attachment` fixes its body to the body relative to which it moves
  least over the independent coordinate's range; with ``coupled_translations="joints"``
  :func:`coupled_body_elements` keeps it as a chain of coupled joints instead.
"""

from __future__ import annotations

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.model.couplers import Coupler, fit_polynomial
from iid_pin.opensim.reader import OsimFunction, OsimJoint, OsimModel, evaluate
from iid_pin.opensim.kinematics import (axis_function, body_poses, child_frame, inverse, joint_chain, joint_motion,
                                           joint_of_body, parent_frame, rotation_about, transform)
from iid_pin.model.urdf_tree import TreeJoint, TreeLink

C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
SUPPORTED = ("PinJoint", "WeldJoint", "PlanarJoint", "CustomJoint")
FIT_SAMPLES = 201      # coordinate values over the range for the pin-centre fit
COUPLED_SAMPLES = 41   # independent-coordinate values over the range for choosing a coupled body's host
FIT_TOLERANCE = 1e-7   # m: max error of a coupled translation's polynomial over its coordinate's range
COUPLED_MODES = ("pin", "joints")


def to_ours(x: np.ndarray) -> np.ndarray:
    """An OpenSim-frame 4x4 transform in our frames: C X C^T."""
    c4 = transform(C)
    return c4 @ x @ c4.T


def dependent_coordinates(model: OsimModel) -> dict:
    """{dependent coordinate: its independent coordinate} of the model's coordinate couplers."""
    out = {}
    for cpl in model.couplers.values():
        if len(cpl.independent) != 1:
            raise UserError(f"a coupler with {len(cpl.independent)} independent coordinates is not supported",
                            file=model.path, key=f"constraint {cpl.name}")
        out[cpl.dependent] = cpl.independent[0]
    return out


def is_coupled(joint: OsimJoint, dependent: dict) -> bool:
    """True if every coordinate of the joint is a dependent one (the joint is not a degree of freedom)."""
    return bool(joint.coordinates) and all(c.name in dependent for c in joint.coordinates)


def _unit_linear(f: OsimFunction) -> tuple | None:
    """(slope sign, intercept) of a LinearFunction with slope ±1, else None."""
    if f.kind != "linear" or len(f.coefficients) != 2:
        return None
    slope, intercept = f.scale * f.coefficients[0], f.scale * f.coefficients[1]
    return (float(np.sign(slope)), float(intercept)) if abs(abs(slope) - 1.0) < 1e-12 else None


def _single_coordinate(joint: OsimJoint, ta) -> str:
    if len(ta.coordinates) > 1:
        raise UserError(f"{ta.name} depends on {len(ta.coordinates)} coordinates (only one is supported)",
                        key=f"joint {joint.name}")
    return ta.coordinates[0]


def _custom_elements(joint: OsimJoint, ranges: dict, coupled_translations: str = "pin") -> tuple[list, list, list]:
    """Elements (see joint_elements) of a CustomJoint's X_FM, the notes on what was approximated and the
    couplers of coupled translations kept as joints."""
    where = f"joint {joint.name}"
    axes = {ta.name: ta for ta in joint.transform}
    rotations, driven = [], {}
    for name in ("rotation1", "rotation2", "rotation3"):
        ta = axes.get(name)
        if ta is None:
            continue
        f = axis_function(ta)
        if not ta.coordinates or f.kind == "constant":
            rotations.append(("static", transform(rotation_about(ta.axis, evaluate(f, 0.0)))))
            continue
        c = _single_coordinate(joint, ta)
        unit = _unit_linear(f)
        if unit is None:
            raise UserError(f"{name} is a {f.tag or f.kind} of {c}: only a LinearFunction of slope 1 or -1 maps to a "
                            "URDF joint", key=where)
        if c in driven:
            raise UserError(f"coordinate {c} drives both {driven[c]} and {name} (one rotation axis per coordinate)",
                            key=where)
        driven[c] = name
        axis = ta.axis / np.linalg.norm(ta.axis)
        rotations += [("static", transform(rotation_about(axis, unit[1]))), ("revolute", unit[0] * axis, c)]
    fixed_t, prismatic, coupled = np.zeros(3), [], []
    for name in ("translation1", "translation2", "translation3"):
        ta = axes.get(name)
        if ta is None:
            continue
        f = axis_function(ta)
        u = ta.axis / np.linalg.norm(ta.axis)
        if not ta.coordinates or f.kind == "constant":
            fixed_t = fixed_t + evaluate(f, 0.0) * u
            continue
        c = _single_coordinate(joint, ta)
        if c in driven:
            coupled.append((name, ta, f, u, c))
            continue
        unit = _unit_linear(f)
        if unit is None:
            raise UserError(f"{name} is a {f.tag or f.kind} of {c}, which drives no rotation: only a LinearFunction of "
                            "slope 1 or -1 maps to a URDF joint", key=where)
        driven[c] = name
        fixed_t = fixed_t + unit[1] * u
        prismatic.append(("prismatic", unit[0] * u, c))
    if not coupled:
        return [("static", transform(None, fixed_t))] + prismatic + rotations, [], []
    if coupled_translations == "joints":
        kept, notes, couplers = coupled_joints(joint, coupled, ranges)
        return [("static", transform(None, fixed_t))] + prismatic + kept + rotations, notes, couplers
    c_star = {item[4] for item in coupled}
    rotating = {c for c, n in driven.items() if n.startswith("rotation")}
    if len(c_star) != 1 or len(rotating) != 1:
        raise UserError("translations coupled to a rotation are supported only in a joint with one rotational "
                        "coordinate (or with --coupled-translations joints)", key=where)
    c = c_star.pop()

    def rotation_at(q: float) -> np.ndarray:
        r = np.eye(3)
        for kind, value, *rest in rotations:
            r = r @ (value[:3, :3] if kind == "static" else rotation_about(value, q))
        return r

    def translation_at(q: float) -> np.ndarray:
        return sum(evaluate(f, q) * u for _, _, f, u, _ in coupled)

    lo, hi = ranges[c]
    p, s, rms, worst = fit_pin_centre(rotation_at, translation_at, lo, hi)
    qs = np.linspace(lo, hi, FIT_SAMPLES)
    h = 1e-6
    slip = np.array([np.linalg.norm((translation_at(q + h) - translation_at(q - h)
                                     - (rotation_at(q + h) - rotation_at(q - h)) @ s) / (2 * h)) for q in qs])
    q0 = float(np.clip(0.0, lo, hi))
    frozen = max(np.linalg.norm(translation_at(q) - translation_at(q0)) for q in qs)
    names = ", ".join(item[0] for item in coupled)
    note = (f"{names} (functions of {c}) replaced by the pin joint with the best-fit fixed centre; over {c} in "
            f"[{lo:.4g}, {hi:.4g}] the child is displaced by {1000 * rms:.2f} mm RMS, {1000 * worst:.2f} mm max (a fixed "
            f"offset at {c} = {q0:.4g}: {1000 * frozen:.2f} mm max) and its points' velocity per unit {c} rate is off "
            f"by {1000 * np.sqrt(np.mean(slip**2)):.2f} mm RMS, {1000 * slip.max():.2f} mm max, a bound on the "
            "moment-arm error this adds to the muscles crossing the joint")
    elements = [("static", transform(None, fixed_t + p))] + prismatic + rotations + [("static", transform(None, s))]
    return elements, [note], []


def coupled_joints(joint: OsimJoint, coupled: list, ranges: dict) -> tuple[list, list, list]:
    """(prismatic elements, notes, couplers) of translations that are functions of a rotation's coordinate:
    each a joint whose value is a polynomial of the coordinate fitted to OpenSim's function (linear
    extension past a spline's knots included, as OpenSim evaluates it) over the coordinate's range."""
    elements, notes, couplers = [], [], []
    for name, _, f, u, c in coupled:
        lower, upper = ranges[c]
        qs = np.linspace(lower, upper, FIT_SAMPLES)
        values = np.array([evaluate(f, q) for q in qs])
        coefficients, degree, error = fit_polynomial(qs, values, FIT_TOLERANCE)
        dof = f"{joint.name}_{name}"
        note = (f"{name} of {joint.name} ({f.tag or f.kind} of {c}) kept as prismatic joint {dof} = f({c}), f the "
                f"degree-{degree} polynomial fitted over {c} in [{lower:.4g}, {upper:.4g}]: {1e3 * error:.2g} mm max error")
        elements.append(("prismatic", u, dof))
        notes.append(note)
        couplers.append(Coupler(dof, c, coefficients, note))
    return elements, notes, couplers


def coupled_body_elements(model: OsimModel, joint: OsimJoint, ranges: dict) -> tuple[list, list, list]:
    """(elements, notes, couplers) of a CustomJoint moved only by dependent coordinates (the patella), kept as
    a chain of coupled joints: each axis with a coordinate a prismatic or revolute joint ``<joint>_<axis>``
    whose value is a polynomial of the independent coordinate fitted to OpenSim's axis function of the
    coupler's function of it, translations before rotations (constant axes folded into the origins)."""
    where = f"joint {joint.name}"
    if joint.type != "CustomJoint":
        raise UserError(f"a coupled {joint.type} cannot be kept as joints (CustomJoint only)", file=model.path, key=where)
    by_dependent = {cpl.dependent: cpl for cpl in model.couplers.values()}
    axes = {ta.name: ta for ta in joint.transform}
    translations, rotations, notes, couplers, fixed_t = [], [], [], [], np.zeros(3)
    for name in ("translation1", "translation2", "translation3", "rotation1", "rotation2", "rotation3"):
        ta = axes.get(name)
        if ta is None:
            continue
        f, u = axis_function(ta), ta.axis / np.linalg.norm(ta.axis)
        if not ta.coordinates or f.kind == "constant":
            value = evaluate(f, 0.0)
            if name.startswith("translation"):
                fixed_t = fixed_t + value * u
            else:
                rotations.append(("static", transform(rotation_about(u, value))))
            continue
        cpl = by_dependent[_single_coordinate(joint, ta)]
        c = cpl.independent[0]
        lower, upper = ranges[c]
        qs = np.linspace(lower, upper, FIT_SAMPLES)
        values = np.array([evaluate(f, evaluate(cpl.function, q)) for q in qs])
        coefficients, degree, error = fit_polynomial(qs, values, FIT_TOLERANCE)
        dof = f"{joint.name}_{name}"
        unit = "mm" if name.startswith("translation") else "mrad"
        note = (f"{name} of {joint.name} ({f.tag or f.kind} of {cpl.dependent} = {cpl.function.tag or cpl.function.kind} "
                f"of {c}) kept as {'prismatic' if unit == 'mm' else 'revolute'} joint {dof} = f({c}), f the degree-{degree} "
                f"polynomial fitted over {c} in [{lower:.4g}, {upper:.4g}]: {1e3 * error:.2g} {unit} max error")
        element = ("prismatic" if unit == "mm" else "revolute", u, dof)
        (translations if unit == "mm" else rotations).append(element)
        notes.append(note)
        couplers.append(Coupler(dof, c, coefficients, note))
    elements = ([("static", parent_frame(joint)), ("static", transform(None, fixed_t))] + translations + rotations
                + [("static", inverse(child_frame(joint)))])
    return elements, notes, couplers


def coupled_range(coupler: Coupler, lower: float, upper: float) -> tuple[float, float]:
    """Limits of a coupled joint: f's range over [lower, upper] widened by 10 % of its span and 1 mm."""
    values = coupler.value(np.linspace(lower, upper, FIT_SAMPLES))
    margin = 0.1 * float(values.max() - values.min()) + 1e-3
    return float(values.min()) - margin, float(values.max()) + margin


def fit_pin_centre(rotation_at, translation_at, lower: float, upper: float, n: int = FIT_SAMPLES):
    """(p, s, RMS error, max error): t(q) ~ p + R(q) s over n values of q in [lower, upper], least squares."""
    qs = np.linspace(lower, upper, n)
    a = np.vstack([np.hstack([np.eye(3), rotation_at(q)]) for q in qs])
    b = np.concatenate([translation_at(q) for q in qs])
    x = np.linalg.lstsq(a, b, rcond=None)[0]
    err = np.linalg.norm((b - a @ x).reshape(n, 3), axis=1)
    return x[:3], x[3:], float(np.sqrt(np.mean(err**2))), float(err.max())


def joint_elements(joint: OsimJoint, ranges: dict, coupled_translations: str = "pin") -> tuple[list, list, list]:
    """X_PB(q) of a joint as a product of elements ("static", 4x4) | ("revolute" | "prismatic", axis, coordinate)
    in OpenSim frames, notes on what was approximated and the couplers of coupled translations kept as
    joints (``coupled_translations`` "joints"; "pin": the best-fit pin). Locked coordinates are fixed at
    their default value (a joint with all its coordinates locked is a fixed transform, exactly)."""
    where = f"joint {joint.name}"
    names = [c.name for c in joint.coordinates]
    locked = {c.name: c.default_value for c in joint.coordinates if c.locked}
    if joint.type in SUPPORTED and locked and len(locked) == len(names):
        x = parent_frame(joint) @ joint_motion(joint, locked) @ inverse(child_frame(joint))
        return [("static", x)], [f"coordinates {', '.join(names)} locked: fixed at their default values"], []
    z, x, y = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    notes, couplers = [], []
    if joint.type == "WeldJoint":
        moving = []
    elif joint.type == "PinJoint":
        moving = [("revolute", z, names[0])]
    elif joint.type == "PlanarJoint":
        moving = [("prismatic", x, names[1]), ("prismatic", y, names[2]), ("revolute", z, names[0])]
    elif joint.type == "CustomJoint":
        moving, notes, couplers = _custom_elements(joint, ranges, coupled_translations)
        moving, couplers = _lock_coupled(moving, couplers, locked)
    else:
        raise UserError(f"joint type {joint.type} is not supported ({', '.join(SUPPORTED)})", key=where)
    for k, element in enumerate(moving):
        if element[0] != "static" and element[2] in locked:
            kind, axis, c = element
            q = locked[c]
            moving[k] = ("static", transform(rotation_about(axis, q)) if kind == "revolute" else transform(None, q * axis))
            notes.append(f"coordinate {c} locked: fixed at its default value {q:.6g}")
    return [("static", parent_frame(joint))] + moving + [("static", inverse(child_frame(joint)))], notes, couplers


def _lock_coupled(elements: list, couplers: list, locked: dict) -> tuple[list, list]:
    """Coupled joints whose coordinate is locked as fixed translations f(default value) (exact), without couplers."""
    fixed = {c.joint: c for c in couplers if c.coordinate in locked}
    out = [("static", transform(None, fixed[e[2]].value(locked[fixed[e[2]].coordinate]) * e[1]))
           if e[0] != "static" and e[2] in fixed else e for e in elements]
    return out, [c for c in couplers if c.joint not in fixed]


def urdf_chain(joint: OsimJoint, elements: list, ranges: dict, used: set) -> tuple[list, list]:
    """(massless intermediate links, URDF joints) from the joint's parent link to its child link: one URDF joint
    per moving element, named after its coordinate; fixed joints only where a transform remains, and they and
    the intermediate links named apart from ``used`` (the names taken, updated)."""
    links, joints = [], []
    parent, pending = joint.parent, np.eye(4)
    moving = [i for i, e in enumerate(elements) if e[0] != "static"]
    for i, element in enumerate(elements):
        if element[0] == "static":
            pending = pending @ element[1]
            continue
        kind, axis, coordinate = element
        rest = np.eye(4)
        for later in elements[i + 1:]:
            rest = rest @ later[1] if later[0] == "static" else rest
        last = i == moving[-1]
        child = joint.child if last and np.allclose(rest, np.eye(4), atol=1e-15) else _unique(f"{coordinate}_frame", used)
        if child != joint.child:
            links.append(TreeLink(child, note=f"frame of OpenSim joint {joint.name} after {coordinate}"))
        lo, hi = ranges[coordinate]
        joints.append(TreeJoint.from_pose(coordinate, kind, parent, child, to_ours(pending), axis=C @ axis,
                                          lower=lo, upper=hi, note=f"OpenSim {joint.type} {joint.name}, coordinate {coordinate}"))
        parent, pending = child, np.eye(4)
    if parent != joint.child:
        name = joint.name if not moving else f"{joint.name}_offset"
        joints.append(TreeJoint.from_pose(_unique(name, used), "fixed", parent, joint.child, to_ours(pending),
                                          note=f"OpenSim {joint.type} {joint.name}" + (" (child frame)" if moving else "")))
    return links, joints


def _unique(name: str, used: set) -> str:
    out, k = name, 1
    while out in used:
        k += 1
        out = f"{name}_{k}"
    used.add(out)
    return out


def subtree(model: OsimModel, body: str) -> set:
    """``body`` and every body below it in the OpenSim tree."""
    by_child = joint_of_body(model)
    out = {body}
    changed = True
    while changed:
        changed = False
        for child, j in by_child.items():
            if j.parent in out and child not in out:
                out.add(child)
                changed = True
    return out


def _tree_distances(model: OsimModel, body: str) -> dict:
    """{body or ground: number of joints between it and ``body`` in the OpenSim tree}."""
    mine = joint_chain(model, body)
    return {b: len(joint_chain(model, b) ^ mine) for b in ["ground", *model.bodies]}


def coupled_attachment(model: OsimModel, joint: OsimJoint, points: list, dependent: dict, excluded: set):
    """(host body, X_host_body (4x4, OpenSim frames), note) for a joint moved only by dependent coordinates.

    Over the independent coordinate's range, the body's origin and ``points`` (its muscle points, body
    frame) are followed in every other body's frame (except its own subtree and ``excluded``); the host is
    the body in which they move least (RMS distance from their mean; on ties, within 1 nm, the nearest in the
    tree); the attachment is the sampled pose nearest that mean."""
    independents = {dependent[c.name] for c in joint.coordinates}
    if len(independents) != 1:
        raise UserError("a coupled joint must follow one independent coordinate", file=model.path, key=f"joint {joint.name}")
    ind = independents.pop()
    coord = next(c for j in model.joints.values() for c in j.coordinates if c.name == ind)
    qs = np.linspace(coord.lower, coord.upper, COUPLED_SAMPLES)
    poses = [body_poses(model, {ind: float(q)}) for q in qs]
    samples = np.vstack([np.zeros(3)] + [np.asarray(p, dtype=float) for p in points])
    homog = np.hstack([samples, np.ones((len(samples), 1))]).T
    skip = subtree(model, joint.child) | set(excluded)
    distance = _tree_distances(model, joint.child)
    candidates = sorted((b for b in ["ground", *model.bodies] if b not in skip), key=lambda b: distance[b])
    best = None
    motions = {}
    for host in candidates:
        rel = [inverse(p[host]) @ p[joint.child] for p in poses]
        seen = np.array([(r @ homog)[:3].T for r in rel])            # (samples over q, points, 3)
        spread = np.mean(np.sum((seen - seen.mean(axis=0)) ** 2, axis=2), axis=1)   # per sample
        motions[host] = float(np.sqrt(np.mean(spread)))
        if best is None or motions[host] < motions[best[0]] - 1e-9:
            k = int(np.argmin(spread))
            best = (host, rel[k], qs[k])
    host, x_hb, q_ref = best
    note = (f"body {joint.child} ({model.bodies[joint.child].mass:.4g} kg), moved by {', '.join(c.name for c in joint.coordinates)} "
            f"(coupled to {ind}): fixed on {host} at {ind} = {q_ref:.4g}; over {ind} in [{coord.lower:.4g}, {coord.upper:.4g}] "
            f"its origin and muscle points move {1000 * motions[host]:.1f} mm RMS relative to {host}"
            + (f" ({1000 * motions[joint.parent]:.1f} mm relative to its OpenSim parent {joint.parent})"
               if host != joint.parent else ""))
    return host, x_hb, note
