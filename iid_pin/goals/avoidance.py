"""Obstacle and self avoidance: a point or a segment of the person (a capsule: two frame points and a radius)
keeps a clearance ≥ ``margin`` from an obstacle (sphere, capsule, plane or box, fixed in the world or carried by
a frame of the model) or from another segment of the person, at every constraint point.

Clearance = distance between the two primitives minus their radii (m; geometry.py, smooth). One row per point
(``goal NAME point k``), or one per end (plane) or per sample along the segment (box): ``... sample j``. After
the solve the result carries ``NAME_clearance`` (node): the smallest clearance of the pair at each node, and the
summary ``NAME_min_clearance``: its minimum over time."""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from iid_pin.goals import geometry
from iid_pin.goals.context import GoalInputError
from iid_pin.model.symbolic import SymbolicDynamics

SHAPES = ("sphere", "capsule", "plane", "box")
_BODY_KEYS = {"frame", "offset", "frame_a", "offset_a", "frame_b", "offset_b", "radius"}
_SHAPE_KEYS = {"sphere": {"centre", "radius"}, "capsule": {"point_a", "point_b", "radius"},
               "plane": {"point", "normal"}, "box": {"centre", "half_size"}}


@dataclass(frozen=True)
class Primitive:
    """A point (``b`` None) or a segment a–b, each end (frame or None for the world, offset in that frame), with
    a radius (m)."""

    a: tuple
    b: tuple | None
    radius: float


@dataclass(frozen=True)
class Obstacle:
    shape: str
    frame: str | None
    geometry: dict               # the shape's numbers, in the frame (m)


def _vector(table: dict, key: str, where: str, default=None, size: int = 3) -> np.ndarray:
    value = table.get(key, default)
    if value is None:
        raise GoalInputError(f"{where}.{key}", f"needs {key} = [x, y, z] (m)")
    if not (isinstance(value, list) and len(value) == size and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in value)):
        raise GoalInputError(f"{where}.{key}", f"must be {size} finite numbers (m), got {value!r}")
    return np.asarray(value, float)


def _length(table: dict, key: str, where: str, default=None, positive: bool = False) -> float:
    value = table.get(key, default)
    where = f"{where}.{key}" if where else key
    if value is None:
        raise GoalInputError(where, f"needs {key} (m)")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0 \
            or (positive and value == 0):
        raise GoalInputError(where, f"must be a finite number {'> 0' if positive else '>= 0'} (m), "
                                               f"got {value!r}")
    return float(value)


def _frame(model, name, key: str) -> str | None:
    if name is None:
        return None
    if not isinstance(name, str) or not model.existFrame(name):
        known = sorted({f.name for f in model.frames})
        raise GoalInputError(key, f"frame {name!r} is not in the model; its frames: {', '.join(known)}")
    return name


def _table(value, where: str, allowed: set) -> dict:
    if not isinstance(value, dict):
        raise GoalInputError(where, f"needs a table {{ {', '.join(sorted(allowed))} }}, got {value!r}")
    unknown = sorted(set(value) - allowed)
    if unknown:
        raise GoalInputError(f"{where}.{unknown[0]}", f"unknown key; known: {', '.join(sorted(allowed))}")
    return value


def read_primitive(value, model, where: str) -> Primitive:
    """A ``{ frame, offset, radius }`` point or ``{ frame_a, offset_a, frame_b, offset_b, radius }`` segment."""
    t = _table(value, where, _BODY_KEYS)
    radius = _length(t, "radius", where, 0.0)
    if "frame" in t:
        extra = sorted(k for k in t if k.endswith(("_a", "_b")))
        if extra:
            raise GoalInputError(f"{where}.{extra[0]}", "a point has frame and offset; a segment frame_a and frame_b")
        return Primitive((_frame(model, t["frame"], f"{where}.frame"), _vector(t, "offset", where, [0.0] * 3)),
                         None, radius)
    for key in ("frame_a", "frame_b"):
        if key not in t:
            raise GoalInputError(f"{where}.{key}", "needs frame (a point) or frame_a and frame_b (a segment)")
    ends = tuple((_frame(model, t[f"frame_{e}"], f"{where}.frame_{e}"), _vector(t, f"offset_{e}", where, [0.0] * 3))
                 for e in "ab")
    if ends[0][0] == ends[1][0] and np.linalg.norm(ends[0][1] - ends[1][1]) < 1e-9:
        raise GoalInputError(f"{where}.frame_b", "the segment has zero length: its two ends are the same point")
    return Primitive(ends[0], ends[1], radius)


def read_obstacle(value, model, where: str) -> Obstacle:
    """``{ shape, frame, ... }``: sphere (centre, radius), capsule (point_a, point_b, radius), plane (point,
    normal: the free side), box (centre, half_size along the frame's axes); numbers in the frame (world: none)."""
    if not isinstance(value, dict):
        raise GoalInputError(where, f"needs a table {{ shape = {' | '.join(SHAPES)}, ... }}, got {value!r}")
    shape = value.get("shape")
    if shape not in SHAPES:
        raise GoalInputError(f"{where}.shape", f"must be one of {', '.join(SHAPES)}, got {shape!r}")
    t = _table(value, where, {"shape", "frame"} | _SHAPE_KEYS[shape])
    frame = _frame(model, t.get("frame"), f"{where}.frame")
    if shape == "sphere":
        numbers = {"centre": _vector(t, "centre", where), "radius": _length(t, "radius", where, positive=True)}
    elif shape == "capsule":
        numbers = {"point_a": _vector(t, "point_a", where), "point_b": _vector(t, "point_b", where),
                   "radius": _length(t, "radius", where, 0.0)}
        if np.linalg.norm(numbers["point_a"] - numbers["point_b"]) < 1e-9:
            raise GoalInputError(f"{where}.point_b", "the capsule has zero length: use a sphere")
    elif shape == "plane":
        normal = _vector(t, "normal", where)
        if np.linalg.norm(normal) < 1e-9:
            raise GoalInputError(f"{where}.normal", "the normal must not be zero")
        numbers = {"point": _vector(t, "point", where, [0.0] * 3), "normal": normal / np.linalg.norm(normal)}
    else:
        half = _vector(t, "half_size", where)
        if (half <= 0).any():
            raise GoalInputError(f"{where}.half_size", f"must be three lengths > 0 (m), got {half.tolist()}")
        numbers = {"centre": _vector(t, "centre", where), "half_size": half}
    return Obstacle(shape, frame, numbers)


def _margin(params) -> float:
    return _length(params, "margin", "", 0.0)


def _samples(params) -> int:
    n = params.get("samples", 5)
    if isinstance(n, bool) or not isinstance(n, (int, float)) or n != int(n) or not 2 <= n <= 50:
        raise GoalInputError("samples", f"must be an integer from 2 to 50, got {n!r}")
    return int(n)


def _placer(sym, q):
    """frame name (or None: world) -> (R, p) at q, each frame's kinematics once."""
    poses = {}

    def place(frame):
        if frame is None:
            return ca.DM.eye(3), ca.DM.zeros(3)
        if frame not in poses:
            poses[frame] = sym.frame_pose(q, frame)
        return poses[frame]

    return place


def _point(place, end: tuple):
    R, p = place(end[0])
    return p + ca.mtimes(R, ca.DM(end[1]))


def clearance_rows(sym, q, body: Primitive, other, samples: int):
    """The clearance rows (m) at configuration ``q`` of ``body`` against ``other`` (an Obstacle or a Primitive)."""
    place = _placer(sym, q)
    a = _point(place, body.a)
    b = None if body.b is None else _point(place, body.b)
    if isinstance(other, Primitive):
        c = _point(place, other.a)
        d = None if other.b is None else _point(place, other.b)
        return _primitive_distance(a, b, c, d) - body.radius - other.radius
    R, p = place(other.frame)
    g = other.geometry

    def world(x):
        return p + ca.mtimes(R, ca.DM(x))

    if other.shape == "sphere":
        return _primitive_distance(a, b, world(g["centre"]), None) - body.radius - g["radius"]
    if other.shape == "capsule":
        return _primitive_distance(a, b, world(g["point_a"]), world(g["point_b"])) - body.radius - g["radius"]
    points = [a] if b is None else ([a, b] if other.shape == "plane" else
                                    [a + s * (b - a) for s in np.linspace(0.0, 1.0, samples)])
    if other.shape == "plane":
        normal = ca.mtimes(R, ca.DM(g["normal"]))
        return ca.vertcat(*[geometry.plane_signed(x, world(g["point"]), normal) for x in points]) - body.radius
    return ca.vertcat(*[geometry.box_signed(x, world(g["centre"]), R, g["half_size"]) for x in points]) - body.radius


def _primitive_distance(a, b, c, d):
    if b is None and d is None:
        return geometry.smooth_norm(a - c)
    if d is None:
        return geometry.point_segment(c, a, b)
    if b is None:
        return geometry.point_segment(a, c, d)
    return geometry.segment_segment(a, b, c, d)


def _pair(params, model, self_avoidance: bool):
    body = read_primitive(params.get("body"), model, "body")
    other = (read_primitive(params.get("other"), model, "other") if self_avoidance
             else read_obstacle(params.get("obstacle"), model, "obstacle"))
    return body, other


def clearance_function(sym, params, self_avoidance: bool) -> ca.Function:
    """q -> clearance rows (m) of the goal's pair, as a CasADi Function of one configuration."""
    body, other = _pair(params, sym.model, self_avoidance)
    q = ca.SX.sym("q", sym.nq)
    return ca.Function("clearance", [q], [clearance_rows(sym, q, body, other, _samples(params))])


def _goal(ctx, params, self_avoidance: bool):
    margin = _margin(params)
    f = clearance_function(ctx.sym, params, self_avoidance)
    rows = f.map(ctx.n_points)(ctx.q)           # (n_rows, K)
    n = rows.shape[0]
    labels = [f"goal {ctx.key} point {k}" + (f" sample {j}" if n > 1 else "")
              for k in range(ctx.n_points) for j in range(n)]
    ctx.constraint(f"avoidance {ctx.key}", rows, labels, margin, np.inf)


def obstacle_avoidance(ctx, params):
    """A point or segment of the person (``body``) keeps clearance ≥ ``margin`` (m) from ``obstacle`` (sphere,
    capsule, plane or box) at every point."""
    _goal(ctx, params, False)


def self_avoidance(ctx, params):
    """A point or segment of the person (``body``) keeps clearance ≥ ``margin`` (m) from another of its
    segments (``other``) at every point."""
    _goal(ctx, params, True)


def clearance_outputs(result, built, params, name: str, self_avoidance: bool) -> dict:
    """``NAME_clearance`` (node, m): the pair's smallest clearance at each node of the result."""
    f = clearance_function(SymbolicDynamics(built.human.pin_model, "native"), params, self_avoidance)
    values = np.array([float(np.min(np.array(f(q)))) for q in result.motion.q])
    return {f"{name}_clearance": (values, "m", ["node"], [],
                                  f"clearance of goal {name}: distance minus radii, the smallest over its rows")}


def clearance_summary(result, params, name: str) -> tuple:
    """``NAME_min_clearance`` (m): the smallest clearance over time, and its margin."""
    values = result.outputs.values[f"{name}_clearance"]
    return ({f"{name}_min_clearance": float(np.min(values)), f"{name}_margin": _margin(params)},
            {f"{name}_min_clearance": "m", f"{name}_margin": "m"})
