"""Reader of OpenSim 4 model files (``.osim`` XML), parsed with xml.etree: OpenSim is not needed.

``parse_osim`` returns plain frozen dataclasses in OpenSim's own frames and units: bodies, joints (type,
coordinates and ranges, parent/child offset frames, custom-joint transform axes), coordinate couplers,
muscles (any ``*Muscle`` force with a geometry path: parameters, path points marked by kind, wrap
objects), coordinate actuators and contact spheres; every component with its path in the model
(``/jointset/hip_r``, ``/forceset/soleus_r`` or ``/soleus_r`` for one listed under ``<components>``), the
name OpenSim gives its state variables and controls. The helpers below evaluate OpenSim functions (Constant, LinearFunction,
SimmSpline, MultiplierFunction) and path points (conditional, moving) at given coordinate values.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError

_POINT_KINDS = {"PathPoint": "fixed", "ConditionalPathPoint": "conditional", "MovingPathPoint": "moving"}


@dataclass(frozen=True)
class OsimFunction:
    """An OpenSim function of one variable, times ``scale`` (MultiplierFunction).

    kind: "constant" (coefficients = (value,)), "linear" (coefficients = (slope, intercept)),
    "spline" (SimmSpline knots x, values y) or "unsupported" (tag names the OpenSim element).
    """

    kind: str
    coefficients: tuple = ()
    x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    y: np.ndarray = field(default_factory=lambda: np.zeros(0))
    scale: float = 1.0
    tag: str = ""


@dataclass(frozen=True)
class OsimBody:
    """A rigid body: mass, centre of mass and 3x3 inertia about the COM in body axes."""

    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    path: str = ""


@dataclass(frozen=True)
class OsimCoordinate:
    """A joint coordinate (rad or m) with its range and default value."""

    name: str
    lower: float
    upper: float
    default_value: float = 0.0
    clamped: bool = False
    locked: bool = False


@dataclass(frozen=True)
class OsimTransformAxis:
    """One axis of a CustomJoint's SpatialTransform (rotation1..3, translation1..3)."""

    name: str
    coordinates: tuple
    axis: np.ndarray
    function: OsimFunction | None


@dataclass(frozen=True)
class OsimJoint:
    """A joint: its parent/child bodies, the joint frame in each (translation, x-y-z body-fixed orientation),
    coordinates and, for CustomJoints, the transform axes. ``axis`` is rotation1's axis (z for pin joints)."""

    name: str
    type: str
    parent: str
    child: str
    parent_offset: np.ndarray
    child_offset: np.ndarray
    axis: np.ndarray
    coordinates: tuple
    parent_orientation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    child_orientation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    transform: tuple = ()
    path: str = ""

    def coordinate_path(self, name: str) -> str:
        """OpenSim path of one of this joint's coordinates (its states are ``<path>/value`` and ``/speed``)."""
        return f"{self.path}/{name}"


@dataclass(frozen=True)
class OsimCoupler:
    """A CoordinateCouplerConstraint: dependent = function(independent)."""

    name: str
    independent: tuple
    dependent: str
    function: OsimFunction


@dataclass(frozen=True)
class OsimPathPoint:
    """A muscle path point in its body's frame.

    kind "fixed"; "conditional" (active while ``coordinate`` is within ``range``); or "moving"
    (``functions[axis]`` of ``coordinates[axis]`` give the location; ``location`` is the file's nominal one).
    """

    name: str
    body: str
    location: np.ndarray
    kind: str
    coordinate: str = ""
    range: np.ndarray = field(default_factory=lambda: np.zeros(0))
    functions: dict = field(default_factory=dict)
    coordinates: dict = field(default_factory=dict)


@dataclass(frozen=True)
class OsimMuscle:
    """A muscle: type (OpenSim class), Hill parameters and path (points in order; wrap object names).
    ``wrap_ranges``: per wrap object, the (first, last) path points (1-based) it may act between, -1 -1 for all.
    ``properties``: the text of its other scalar properties, curve properties as ``Curve/property``
    (``TendonForceLengthCurve/strain_at_one_norm_force``), as written in the file."""

    name: str
    type: str
    points: tuple
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation_angle: float
    max_contraction_velocity: float | None
    wrap_objects: tuple = ()
    path: str = ""
    properties: dict = field(default_factory=dict)
    wrap_ranges: tuple = ()


@dataclass(frozen=True)
class OsimActuator:
    """A CoordinateActuator: generalized force = control x optimal_force on ``coordinate``."""

    name: str
    path: str
    coordinate: str
    optimal_force: float


@dataclass(frozen=True)
class OsimWrapObject:
    """A wrap surface fixed in ``body`` (WrapCylinder, WrapEllipsoid, WrapSphere, WrapTorus): its centre
    ``translation`` and x-y-z body-fixed ``rotation`` in the body, ``size`` its largest radius (m)."""

    name: str
    kind: str
    body: str
    translation: np.ndarray
    rotation: np.ndarray
    size: float


@dataclass(frozen=True)
class OsimModel:
    """Everything parse_osim reads from one file (``spheres``: name -> (body, location, radius))."""

    path: str
    name: str
    gravity: np.ndarray
    bodies: dict
    joints: dict
    couplers: dict
    muscles: dict
    spheres: dict
    actuators: dict = field(default_factory=dict)
    wrap_objects: dict = field(default_factory=dict)


def vec(text: str | None, where: str, path: str) -> np.ndarray:
    """Whitespace-separated numbers as a finite array; a UserError naming file and element otherwise."""
    try:
        v = np.array([float(t) for t in (text or "").split()])
    except ValueError as exc:
        raise UserError(f"non-numeric value {text!r}", file=path, key=where) from exc
    if not np.all(np.isfinite(v)):
        raise UserError(f"non-finite value {text!r}", file=path, key=where)
    return v


def socket_name(socket: str | None) -> str:
    """Last component of an OpenSim socket path (``/bodyset/femur_r`` -> ``femur_r``)."""
    return (socket or "").strip().rstrip("/").split("/")[-1]


def _children(node: ET.Element | None, tag: str) -> list:
    """Child elements of ``node.find(tag)`` (none if absent)."""
    found = None if node is None else node.find(tag)
    return [] if found is None else list(found)


def _number(node: ET.Element, tag: str, where: str, path: str, default: float | None = None) -> float | None:
    text = node.findtext(tag)
    if text is None:
        if default is None:
            raise UserError(f"missing <{tag}>", file=path, key=where)
        return default
    return float(vec(text, where, path)[0])


def _function(node: ET.Element, where: str, path: str) -> OsimFunction:
    """The OpenSim function element ``node`` (Constant, LinearFunction, SimmSpline, MultiplierFunction)."""
    if node.tag == "MultiplierFunction":
        inner = next(iter(_children(node, "function")), None)
        if inner is None:
            return OsimFunction("unsupported", tag="MultiplierFunction without a function")
        f = _function(inner, where, path)
        return OsimFunction(f.kind, f.coefficients, f.x, f.y, f.scale * _number(node, "scale", where, path, 1.0), f.tag)
    if node.tag == "Constant":
        return OsimFunction("constant", (_number(node, "value", where, path),), tag=node.tag)
    if node.tag == "LinearFunction":
        return OsimFunction("linear", tuple(vec(node.findtext("coefficients"), where, path)), tag=node.tag)
    if node.tag == "SimmSpline":
        x, y = vec(node.findtext("x"), where, path), vec(node.findtext("y"), where, path)
        if len(x) != len(y) or len(x) < 2 or np.any(np.diff(x) <= 0):
            raise UserError("SimmSpline needs >= 2 increasing knots and as many values", file=path, key=where)
        return OsimFunction("spline", x=x, y=y, tag=node.tag)
    return OsimFunction("unsupported", tag=node.tag)


def _child_function(node: ET.Element | None, where: str, path: str) -> OsimFunction | None:
    """The single function element inside ``node`` (e.g. a TransformAxis or x_location), if any."""
    if node is None:
        return None
    for child in node:
        if child.tag in ("Constant", "LinearFunction", "SimmSpline", "MultiplierFunction") or child.tag.endswith("Function"):
            return _function(child, where, path)
    return None


def simm_spline(x: np.ndarray, y: np.ndarray, at: float) -> float:
    """Value of OpenSim's SimmSpline through (x, y) at ``at``.

    A cubic spline whose end pieces have the third derivative of the cubic through the four end knots
    (Forsythe, Malcolm & Moler 1977); with 3 knots the parabola through them, with 2 the line.
    Outside the knots it continues linearly with the end slope, as OpenSim does.
    """
    x, y, n = np.asarray(x, float), np.asarray(y, float), len(x)
    if n == 2:
        slope = (y[1] - y[0]) / (x[1] - x[0])
        return float(y[0] + slope * (at - x[0]))
    h = np.diff(x)
    delta = np.diff(y) / h
    # unknowns: second derivatives m_i at the knots
    a = np.zeros((n, n))
    rhs = np.zeros(n)
    for i in range(1, n - 1):
        a[i, i - 1:i + 2] = h[i - 1], 2.0 * (h[i - 1] + h[i]), h[i]
        rhs[i] = 6.0 * (delta[i] - delta[i - 1])

    def third_difference(k: int) -> float:
        d2a = (delta[k + 1] - delta[k]) / (x[k + 2] - x[k])
        d2b = (delta[k + 2] - delta[k + 1]) / (x[k + 3] - x[k + 1])
        return (d2b - d2a) / (x[k + 3] - x[k])

    a[0, :2] = -1.0 / h[0], 1.0 / h[0]
    a[-1, -2:] = -1.0 / h[-1], 1.0 / h[-1]
    if n >= 4:
        rhs[0], rhs[-1] = 6.0 * third_difference(0), 6.0 * third_difference(n - 4)
    m = np.linalg.solve(a, rhs)
    slope = delta - h * (2.0 * m[:-1] + m[1:]) / 6.0  # s'(x_k) on piece k
    if at <= x[0]:
        return float(y[0] + slope[0] * (at - x[0]))
    if at >= x[-1]:
        end_slope = delta[-1] + h[-1] * (m[-2] + 2.0 * m[-1]) / 6.0
        return float(y[-1] + end_slope * (at - x[-1]))
    k = int(np.searchsorted(x, at, side="right")) - 1
    dx = at - x[k]
    return float(y[k] + dx * (slope[k] + dx * (m[k] / 2.0 + dx * (m[k + 1] - m[k]) / (6.0 * h[k]))))


def evaluate(function: OsimFunction, at: float) -> float:
    """Value of an OpenSim function at ``at``."""
    if function.kind == "constant":
        value = function.coefficients[0]
    elif function.kind == "linear":
        value = function.coefficients[0] * at + function.coefficients[1]
    elif function.kind == "spline":
        value = simm_spline(function.x, function.y, at)
    else:
        raise UserError(f"OpenSim function {function.tag} cannot be evaluated (only Constant, LinearFunction, "
                        "SimmSpline, MultiplierFunction)")
    return float(function.scale * value)


def path_point_location(point: OsimPathPoint, values: dict) -> np.ndarray | None:
    """Location of a path point in its body frame at coordinate ``values`` (name -> value); None if a
    conditional point is inactive there. Coordinates a point depends on must be in ``values``."""
    if point.kind == "conditional":
        q = values[point.coordinate]
        return point.location.copy() if point.range[0] <= q <= point.range[1] else None
    if point.kind == "moving":
        out = point.location.copy()
        for i, ax in enumerate("xyz"):
            if ax in point.functions:
                out[i] = evaluate(point.functions[ax], values[point.coordinates[ax]])
        return out
    return point.location.copy()


def moving_point_at_knot(point: OsimPathPoint, knot: float) -> np.ndarray:
    """A MovingPathPoint's location at one of its spline knots (exact: the knot values, no interpolation);
    axes with a two-knot constant spline take their constant anywhere."""
    out = point.location.copy()
    for i, ax in enumerate("xyz"):
        f = point.functions.get(ax)
        if f is None:
            continue
        if f.kind != "spline":
            raise UserError(f"{ax}_location of {point.name} is not a SimmSpline", key=point.name)
        k = int(np.argmin(np.abs(f.x - knot)))
        if abs(f.x[k] - knot) > 1e-4 and not np.allclose(f.y, f.y[0]):
            raise UserError(f"{knot} is not a knot of {point.name}", key=point.name)
        out[i] = f.y[k] * f.scale
    return out


def _wrap_objects(model: ET.Element, path: str) -> dict:
    """{name: OsimWrapObject} of every body's (and ground's) WrapObjectSet."""
    out = {}
    owners = [(b.get("name"), b) for b in _children(model, "BodySet/objects")] + [("ground", model.find("Ground"))]
    for body, node in owners:
        for w in _children(node, "WrapObjectSet/objects"):
            where = f"wrap object {w.get('name')}"
            if w.findtext("radius") is not None:
                size = _number(w, "radius", where, path)
            elif w.findtext("dimensions") is not None:
                size = float(vec(w.findtext("dimensions"), where, path).max())
            else:
                size = _number(w, "outer_radius", where, path, 0.0)
            out[w.get("name")] = OsimWrapObject(
                w.get("name"), w.tag, body, vec(w.findtext("translation") or "0 0 0", where, path),
                vec(w.findtext("xyz_body_rotation") or "0 0 0", where, path), size)
    return out


def _bodies(model: ET.Element, path: str) -> dict:
    bodies = {}
    for b in _children(model, "BodySet/objects"):
        where = f"body {b.get('name')}"
        ixx, iyy, izz, ixy, ixz, iyz = vec(b.findtext("inertia"), where, path)
        bodies[b.get("name")] = OsimBody(
            name=b.get("name"),
            mass=_number(b, "mass", where, path),
            com=vec(b.findtext("mass_center"), where, path),
            inertia=np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]),
            path=f"/bodyset/{b.get('name')}",
        )
    return bodies


def _coordinate(c: ET.Element, path: str) -> OsimCoordinate:
    where = f"coordinate {c.get('name')}"
    lo, hi = vec(c.findtext("range"), where, path)
    return OsimCoordinate(
        name=c.get("name"), lower=float(lo), upper=float(hi),
        default_value=_number(c, "default_value", where, path, 0.0),
        clamped=(c.findtext("clamped") or "").strip() == "true",
        locked=(c.findtext("locked") or "").strip() == "true",
    )


def _joint(j: ET.Element, path: str, prefix: str) -> OsimJoint:
    where = f"joint {j.get('name')}"
    frames = {}
    for f in j.findall("frames/PhysicalOffsetFrame"):
        frames[f.get("name")] = (
            socket_name(f.findtext("socket_parent")),
            vec(f.findtext("translation"), where, path),
            vec(f.findtext("orientation") or "0 0 0", where, path),
        )

    def frame(socket: str | None) -> tuple:
        name = socket_name(socket)
        if not name:
            raise UserError("joint without a parent or child frame", file=path, key=where)
        return frames.get(name, (name, np.zeros(3), np.zeros(3)))  # a body used directly as the frame

    parent = frame(j.findtext("socket_parent_frame"))
    child = frame(j.findtext("socket_child_frame"))
    transform = tuple(
        OsimTransformAxis(
            name=ta.get("name"),
            coordinates=tuple((ta.findtext("coordinates") or "").split()),
            axis=vec(ta.findtext("axis"), where, path),
            function=_child_function(ta, where, path),
        )
        for ta in j.iter("TransformAxis")
    )
    axis = next((t.axis for t in transform if t.name == "rotation1"), np.array([0.0, 0.0, 1.0]))
    return OsimJoint(
        name=j.get("name"), type=j.tag, parent=parent[0], child=child[0],
        parent_offset=parent[1], child_offset=child[1], axis=axis,
        coordinates=tuple(_coordinate(c, path) for c in j.iter("Coordinate")),
        parent_orientation=parent[2], child_orientation=child[2], transform=transform,
        path=f"{prefix}/{j.get('name')}",
    )


def _couplers(model: ET.Element, path: str) -> dict:
    out = {}
    for c in _children(model, "ConstraintSet/objects"):
        if c.tag != "CoordinateCouplerConstraint":
            continue
        where = f"constraint {c.get('name')}"
        f = _child_function(c.find("coupled_coordinates_function"), where, path)
        out[c.get("name")] = OsimCoupler(
            name=c.get("name"),
            independent=tuple((c.findtext("independent_coordinate_names") or "").split()),
            dependent=(c.findtext("dependent_coordinate_name") or "").strip(),
            function=f if f is not None else OsimFunction("unsupported", tag="missing function"),
        )
    return out


def _path_point(p: ET.Element, muscle: str, path: str) -> OsimPathPoint:
    kind = _POINT_KINDS.get(p.tag)
    where = f"muscle {muscle} point {p.get('name')}"
    if kind is None:
        raise UserError(f"unsupported path point type {p.tag}", file=path, key=where)
    common = dict(name=p.get("name"), body=socket_name(p.findtext("socket_parent_frame")),
                  location=vec(p.findtext("location"), where, path), kind=kind)
    if kind == "conditional":
        coordinate = socket_name(p.findtext("socket_coordinate")) or (p.findtext("coordinate") or "").strip()
        return OsimPathPoint(**common, coordinate=coordinate, range=vec(p.findtext("range"), where, path))
    if kind == "moving":
        functions, coordinates = {}, {}
        for ax in "xyz":
            f = _child_function(p.find(f"{ax}_location"), where, path)
            if f is not None:
                functions[ax] = f
                coordinates[ax] = socket_name(p.findtext(f"socket_{ax}_coordinate"))
        return OsimPathPoint(**common, functions=functions, coordinates=coordinates)
    return OsimPathPoint(**common)


def _muscle(m: ET.Element, path: str, prefix: str) -> OsimMuscle:
    where = f"muscle {m.get('name')}"
    gp = m.find("GeometryPath")
    return OsimMuscle(
        name=m.get("name"),
        type=m.tag,
        points=tuple(_path_point(p, m.get("name"), path) for p in _children(gp, "PathPointSet/objects")),
        max_isometric_force=_number(m, "max_isometric_force", where, path),
        optimal_fiber_length=_number(m, "optimal_fiber_length", where, path),
        tendon_slack_length=_number(m, "tendon_slack_length", where, path),
        pennation_angle=_number(m, "pennation_angle_at_optimal", where, path, 0.0),
        max_contraction_velocity=(None if m.find("max_contraction_velocity") is None
                                  else _number(m, "max_contraction_velocity", where, path)),
        wrap_objects=tuple((w.findtext("wrap_object") or "").strip() for w in gp.iter("PathWrap")),
        path=f"{prefix}/{m.get('name')}",
        properties=_scalar_properties(m),
        wrap_ranges=tuple(tuple(int(v) for v in vec(w.findtext("range") or "-1 -1", where, path)) for w in gp.iter("PathWrap")),
    )


def _scalar_properties(m: ET.Element) -> dict:
    """{tag: text} of the element's childless children and, for its ``*Curve`` children, {Curve/tag: text}."""
    out = {}
    for child in m:
        if len(child) == 0 and child.text is not None and child.text.strip():
            out[child.tag] = child.text.strip()
        elif child.tag.endswith("Curve"):
            out.update({f"{child.tag}/{g.tag}": g.text.strip() for g in child if len(g) == 0 and (g.text or "").strip()})
    return out


def _actuator(a: ET.Element, path: str, prefix: str) -> OsimActuator:
    where = f"actuator {a.get('name')}"
    return OsimActuator(name=a.get("name"), path=f"{prefix}/{a.get('name')}",
                        coordinate=socket_name(a.findtext("coordinate")),
                        optimal_force=_number(a, "optimal_force", where, path, 1.0))


def _listed(model: ET.Element, tag: str, prefix: str) -> list:
    """(element, path prefix) of the objects of ``tag`` (e.g. ForceSet, prefix /forceset) and of the
    model's ``<components>`` (prefix "")."""
    return [(e, prefix) for e in _children(model, f"{tag}/objects")] + [(e, "") for e in _children(model, "components")]


def parse_osim(path: str | Path) -> OsimModel:
    """Read bodies, joints, coordinate couplers, muscles, coordinate actuators and contact spheres of an
    OpenSim 4 model file."""
    path = str(path)
    if not Path(path).is_file():
        raise UserError("OpenSim model file not found", file=path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise UserError(f"not an OpenSim model: not valid XML ({exc})", file=path) from exc
    model = root.find("Model")
    if model is None:
        raise UserError(f"not an OpenSim model: no <Model> element in <{root.tag}> (expected <OpenSimDocument>)", file=path)
    joints = {j.get("name"): _joint(j, path, prefix) for j, prefix in _listed(model, "JointSet", "/jointset")
              if j.tag.endswith("Joint")}
    forces = _listed(model, "ForceSet", "/forceset")
    muscles = {m.get("name"): _muscle(m, path, prefix) for m, prefix in forces
               if m.tag.endswith("Muscle") and m.find("GeometryPath/PathPointSet/objects") is not None}
    actuators = {a.get("name"): _actuator(a, path, prefix) for a, prefix in forces if a.tag == "CoordinateActuator"}
    spheres = {
        s.get("name"): (socket_name(s.findtext("socket_frame")), vec(s.findtext("location"), s.get("name"), path),
                        _number(s, "radius", f"contact sphere {s.get('name')}", path))
        for s in _children(model, "ContactGeometrySet/objects") + _children(model, "components")
        if s.tag == "ContactSphere"
    }
    gravity = model.findtext("gravity")
    return OsimModel(
        path=path, name=model.get("name") or "",
        gravity=vec(gravity, "gravity", path) if gravity else np.array([0.0, -9.80665, 0.0]),
        bodies=_bodies(model, path), joints=joints, couplers=_couplers(model, path),
        muscles=muscles, spheres=spheres, actuators=actuators, wrap_objects=_wrap_objects(model, path),
    )
