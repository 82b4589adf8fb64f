"""OpenSim muscle paths as paths of fixed points on URDF links, and their sampling over the coordinate ranges.

A muscle's path here is straight segments between points fixed in links. What OpenSim has beyond that is
approximated, each case named in the notes:

- a ConditionalPathPoint is dropped, or kept as a fixed via point at the location that best reproduces the
  OpenSim point path (below), whichever reproduces it better;
- a MovingPathPoint, and any point on a body that has no joint of its own here (a body moved by coupled
  coordinates, see iid_pin.opensim.joints), becomes a fixed point on its link at the location that best
  reproduces the OpenSim point path;
- wrap objects are ignored (straight segments between the points) or, given OpenSim's own lengths, each
  replaced by a fixed via point on its body fitted to them (:func:`wrap_vias`).

"Best reproduces" is least squares on the musculotendon length and the moment arms r = -dL/dq (both in m)
over a grid of the coordinates the muscle crosses (each over its range), the OpenSim point path being
computed exactly here (joint functions, moving and conditional points; no wrapping). :func:`rule_path`
applies explicit rules instead (the bundled jumper models').
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from iid_pin.opensim.reader import OsimModel, OsimMuscle, path_point_location
from iid_pin.opensim.joints import C
from iid_pin.opensim.kinematics import body_poses, complete_values, joint_chain
from iid_pin.model.muscles import PathPoint

GRID = {1: 21, 2: 9, 3: 6}   # values per coordinate by number of coordinates crossed (4 or more: 4)
STEP = 1e-6                  # rad or m, central differences for the moment arms
JUMP = 1.0                   # m/rad: one-sided differences disagreeing by more are a jump of the path, not a slope


@dataclass(frozen=True)
class Sampling:
    """Postures over the coordinates a muscle crosses: the grid ``base`` (dicts of every independent
    coordinate's value), then for each crossed coordinate the grid shifted by +STEP and by -STEP."""

    coordinates: tuple
    base: tuple

    def postures(self) -> list:
        out = list(self.base)
        for c in self.coordinates:
            for sign in (1.0, -1.0):
                out += [{**p, c: p[c] + sign * STEP} for p in self.base]
        return out

    def split(self, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lengths on the grid, moment arms r = -dL/dq (grid, coordinates)) from lengths at every posture:
        central differences, or the one-sided difference of the smaller magnitude where the two sides differ by
        more than JUMP (a conditional point switching between q - STEP and q + STEP)."""
        n = len(self.base)
        base = lengths[:n]
        r = []
        for k in range(len(self.coordinates)):
            forward = (lengths[n * (1 + 2 * k):n * (2 + 2 * k)] - base) / STEP
            backward = (base - lengths[n * (2 + 2 * k):n * (3 + 2 * k)]) / STEP
            one_sided = np.where(np.abs(forward) < np.abs(backward), forward, backward)
            r.append(-np.where(np.abs(forward - backward) > JUMP, one_sided, 0.5 * (forward + backward)))
        return base, np.array(r).T.reshape(n, len(self.coordinates))


@dataclass(frozen=True)
class PathApproximation:
    """The fixed-point path of one muscle, the notes on what was approximated and the RMS errors of length
    and moment arms against the exact OpenSim point path (m)."""

    points: tuple
    notes: tuple
    length_rms: float
    moment_arm_rms: float


def independent_coordinates(model: OsimModel, dependent: dict) -> list:
    """The model's coordinates that are degrees of freedom (not dependent, not locked), in file order."""
    return [c for j in model.joints.values() for c in j.coordinates if c.name not in dependent and not c.locked]


def crossed_coordinates(model: OsimModel, muscle: OsimMuscle, dependent: dict) -> tuple:
    """Independent coordinates that move the muscle's points relative to each other: those of the joints
    between consecutive path points' bodies, of conditional and moving points (dependent ones replaced by
    their independent coordinate)."""
    names = set()
    bodies = [p.body for p in muscle.points]
    for a, b in zip(bodies[:-1], bodies[1:]):
        for j in joint_chain(model, a) ^ joint_chain(model, b):
            names |= {c.name for c in model.joints[j].coordinates}
    for p in muscle.points:
        names |= {p.coordinate} if p.kind == "conditional" else set(p.coordinates.values())
    names = {dependent.get(n, n) for n in names}
    return tuple(c.name for c in independent_coordinates(model, dependent) if c.name in names)


def muscle_sampling(model: OsimModel, muscle: OsimMuscle, dependent: dict) -> Sampling:
    """The grid of a muscle's crossed coordinates (GRID values each over its range, 2 STEP in from its ends so
    that the differences stay inside: OpenSim's paths may kink there), the others at their default."""
    coords = crossed_coordinates(model, muscle, dependent)
    ranges = {c.name: (c.lower, c.upper) for c in independent_coordinates(model, dependent)}
    defaults = {c.name: c.default_value for c in independent_coordinates(model, dependent)}
    n = GRID.get(len(coords), 4)
    axes = [np.linspace(ranges[c][0] + 2 * STEP, ranges[c][1] - 2 * STEP, n) for c in coords]   # q +- STEP inside
    base = tuple({**defaults, **{c: float(v) for c, v in zip(coords, values)}} for values in itertools.product(*axes))
    return Sampling(coords, base)


class ExactPaths:
    """OpenSim point-path lengths (no wrapping) computed from the .osim's kinematics; body poses cached per posture."""

    def __init__(self, model: OsimModel):
        self.model = model
        self._poses = {}

    def poses(self, posture: dict) -> tuple[dict, dict]:
        key = tuple(sorted(posture.items()))
        if key not in self._poses:
            self._poses[key] = (body_poses(self.model, posture), complete_values(self.model, posture))
        return self._poses[key]

    def lengths(self, muscle: OsimMuscle, postures: list) -> np.ndarray:
        out = []
        for posture in postures:
            poses, values = self.poses(posture)
            world = []
            for p in muscle.points:
                loc = path_point_location(p, values)
                if loc is not None:
                    world.append(poses[p.body][:3, :3] @ loc + poses[p.body][:3, 3])
            out.append(sum(np.linalg.norm(b - a) for a, b in zip(world[:-1], world[1:])))
        return np.array(out)


def fixed_path_lengths(links: list, positions: np.ndarray, link_poses: dict) -> np.ndarray:
    """Lengths (postures,) of straight segments through points fixed in links: ``positions`` (points, 3) in the
    link frames, ``link_poses[link]`` (postures, 4, 4) world poses."""
    world = np.stack([link_poses[l][:, :3, :3] @ x + link_poses[l][:, :3, 3] for l, x in zip(links, positions)])
    return np.linalg.norm(np.diff(world, axis=0), axis=2).sum(axis=0)


@dataclass(frozen=True)
class WrapVia:
    """A wrap object replaced by a fixed via point on its ``body``: ``start`` its first guess (link frame), ``after``
    the original path points it may follow (the via goes between point i and i + 1)."""

    name: str
    body: str
    start: np.ndarray
    after: tuple


def wrap_vias(model: OsimModel, muscle: OsimMuscle, exact: ExactPaths) -> list:
    """A WrapVia per wrap object of the muscle: it may sit in the segments of its PathWrap range whose bodies'
    tree path contains the wrap object's body (any segment in range if none); first guess: the point of the
    nearest such segment (default posture) closest to the wrap surface's centre, pushed out to its size."""
    poses, values = exact.poses(complete_values(model))
    points = muscle.points
    world = [poses[p.body][:3, :3] @ (path_point_location(p, values) if p.kind != "conditional" else p.location)
             + poses[p.body][:3, 3] for p in points]
    out = []
    for name, (first, last) in zip(muscle.wrap_objects, muscle.wrap_ranges):
        w = model.wrap_objects.get(name)
        if w is None:
            continue
        segments = range(len(points) - 1) if first < 1 else range(first - 1, min(last, len(points)) - 1)
        allowed = [i for i in segments if w.body in _tree_path(model, points[i].body, points[i + 1].body)] or list(segments)
        centre = poses[w.body][:3, :3] @ w.translation + poses[w.body][:3, 3]
        best = min(allowed, key=lambda i: np.linalg.norm(_closest(world[i], world[i + 1], centre) - centre))
        d = _closest(world[best], world[best + 1], centre) - centre
        d = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else poses[w.body][:3, 0]
        guess = poses[w.body][:3, :3].T @ (centre + w.size * d - poses[w.body][:3, 3])
        out.append(WrapVia(name, w.body, C @ guess, tuple(allowed)))
    return out


def _tree_path(model: OsimModel, a: str, b: str) -> set:
    """Bodies on the tree path between bodies a and b, both included."""
    out = {a, b}
    for j in joint_chain(model, a) ^ joint_chain(model, b):
        out |= {model.joints[j].parent, model.joints[j].child}
    return out


def _closest(a: np.ndarray, b: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The point of segment ab closest to x."""
    ab = b - a
    t = float(np.clip((x - a) @ ab / max(ab @ ab, 1e-18), 0.0, 1.0))
    return a + t * ab


def approximate_path(model: OsimModel, muscle: OsimMuscle, coupled: set, dependent: dict, exact: ExactPaths,
                     link_poses, target: np.ndarray | None = None, vias: tuple = (), weight=None) -> PathApproximation:
    """The fixed-point path of ``muscle`` (see the module docstring). ``coupled``: bodies without a joint of
    their own; ``link_poses(postures) -> {link: (postures, 4, 4)}`` the URDF's forward kinematics; ``target``:
    the lengths to fit at ``muscle_sampling(...).postures()`` (default: the exact OpenSim point path),
    ``vias``: wrap objects to replace by fitted via points (wrap_vias; then ``target`` should be OpenSim's
    wrapped lengths); ``weight(posture, crossed coordinates) -> w >= 0``: each grid posture's weight in the fit
    (default 1; the reported RMS errors stay unweighted)."""
    from scipy.optimize import least_squares

    sampling = muscle_sampling(model, muscle, dependent)
    w = np.sqrt(np.array([1.0 if weight is None else float(weight(p, sampling.coordinates)) for p in sampling.base]))
    postures = sampling.postures()
    target_l, target_r = sampling.split(exact.lengths(muscle, postures) if target is None else target)
    poses = link_poses(postures)
    defaults = complete_values(model)
    conditional = [i for i, p in enumerate(muscle.points) if p.kind == "conditional"]
    best = None
    for keep in itertools.product((True, False), repeat=len(conditional)):
        dropped = {i for i, k in zip(conditional, keep) if not k}
        for places in itertools.product(*[v.after for v in vias]):
            path = _ordered(model, muscle, dropped, vias, places)
            if len(path) < 2:
                continue
            links = [muscle.points[i].body if isinstance(i, int) else vias[i[1]].body for i in path]
            start = np.array([vias[i[1]].start if not isinstance(i, int) else
                              C @ path_point_location(muscle.points[i], defaults) if muscle.points[i].kind == "moving"
                              else C @ muscle.points[i].location for i in path])
            free = [k for k, i in enumerate(path) if not isinstance(i, int)
                    or muscle.points[i].kind in ("moving", "conditional") or muscle.points[i].body in coupled]

            def residual(x: np.ndarray, start=start, free=free, links=links) -> np.ndarray:
                positions = start.copy()
                positions[free] = x.reshape(len(free), 3)
                length, r = sampling.split(fixed_path_lengths(links, positions, poses))
                return np.concatenate([w * (length - target_l), (w[:, None] * (r - target_r)).ravel()])

            x = start[free].ravel()
            if free:
                x = least_squares(residual, x, xtol=1e-12, ftol=1e-12, gtol=1e-12).x
            res = residual(x)
            cost = float(res @ res)
            res = _unweighted(res, w)
            if best is None or cost < best[0] - 1e-15:
                positions = start.copy()
                positions[free] = x.reshape(len(free), 3)
                best = (cost, path, dropped, free, positions, res, links)
    _, path, dropped, free, positions, res, links = best
    n = len(sampling.base)
    notes = _notes(muscle, path, dropped, free, vias, target is not None)
    return PathApproximation(
        points=tuple(PathPoint(link, tuple(float(v) for v in x)) for link, x in zip(links, positions)),
        notes=tuple(notes),
        length_rms=float(np.sqrt(np.mean(res[:n] ** 2))),
        moment_arm_rms=float(np.sqrt(np.mean(res[n:] ** 2))) if len(res) > n else 0.0,
    )


def _unweighted(res: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Residuals of approximate_path without the posture weights ``w`` (lengths, then moment arms per posture)."""
    n = len(w)
    safe = np.where(w > 0, w, 1.0)
    return np.concatenate([res[:n] / safe, (res[n:].reshape(n, -1) / safe[:, None]).ravel()])


def _ordered(model: OsimModel, muscle: OsimMuscle, dropped: set, vias: tuple, places: tuple) -> list:
    """Path entries in order: kept point indices (int) and ("via", k) after original point places[k], vias in
    one segment ordered by tree distance from the segment's first body."""
    entries = [((i, 0, 0), i) for i in range(len(muscle.points)) if i not in dropped]
    for k, (via, after) in enumerate(zip(vias, places)):
        distance = len(_tree_path(model, muscle.points[after].body, via.body))
        entries.append(((after, 1, distance + k / 100.0), ("via", k)))
    return [e for _, e in sorted(entries, key=lambda item: item[0])]


def _notes(muscle: OsimMuscle, path: list, dropped: set, free: list, vias: tuple, to_opensim: bool) -> list:
    fitted = {path[k] for k in free}
    target = "OpenSim's length and moment arms" + (" (wrapping included)" if to_opensim else "")
    notes = []
    for i, p in enumerate(muscle.points):
        fit = f"at the location on {p.body} fitted to {target}"
        if p.kind == "conditional":
            active = f"active for {p.coordinate} in [{p.range[0]:.4g}, {p.range[1]:.4g}]"
            notes.append(f"conditional point {p.name} ({active}) " + ("dropped" if i in dropped else f"kept as a fixed via point {fit}"))
        elif p.kind == "moving":
            notes.append(f"moving point {p.name} replaced by a fixed point {fit}")
        elif i in fitted:
            notes.append(f"point {p.name} on {p.body}, which has no joint of its own here: fixed {fit}")
    for k, entry in enumerate(path):
        if not isinstance(entry, int):
            via = vias[entry[1]]
            before = [muscle.points[i].name for i in path[:k] if isinstance(i, int)]
            notes.append(f"wrap object {via.name} replaced by a fixed via point on {via.body}"
                         + (f" after {before[-1]}" if before else "") + f", fitted to {target}")
    ignored = [w for w in muscle.wrap_objects if w not in {v.name for v in vias}]
    if ignored:
        notes.append(f"wrap object{'s' if len(ignored) > 1 else ''} {', '.join(ignored)} ignored (straight segments)")
    return notes


def rule_path(model: OsimModel, muscle: OsimMuscle, rules: dict) -> tuple:
    """The fixed-point path of ``muscle`` by explicit rules per non-fixed point (name -> rule): "drop"; "keep"
    (fixed at its file location); ("knot", x): a moving point frozen at its spline knot x; ("point", xyz): fixed
    at xyz (OpenSim body frame). Wrap objects are ignored. Returns the PathPoints (our link frames)."""
    from iid_pin.base.errors import UserError
    from iid_pin.opensim.reader import moving_point_at_knot

    out = []
    for p in muscle.points:
        rule = "keep" if p.kind == "fixed" else rules.get(p.name)
        if rule is None:
            raise UserError(f"no approximation rule for {p.kind} point {p.name}", file=model.path, key=f"muscle {muscle.name}")
        if rule == "drop":
            continue
        if rule == "keep":
            location = p.location
        elif rule[0] == "knot":
            location = moving_point_at_knot(p, rule[1])
        elif rule[0] == "point":
            location = np.asarray(rule[1], dtype=float)
        else:
            raise UserError(f"unknown rule {rule!r} for point {p.name}", file=model.path, key=f"muscle {muscle.name}")
        out.append(PathPoint(p.body, tuple(float(v) for v in C @ location)))
    return tuple(out)


def urdf_link_poses(pin_model, postures: list) -> dict:
    """{link: (postures, 4, 4)} world poses of every link (Pinocchio BODY frame) of ``pin_model`` at
    ``postures`` (dicts coordinate -> value; coordinates that are not URDF joints are ignored)."""
    import pinocchio as pin

    data = pin_model.createData()
    index = {name: pin_model.joints[pin_model.getJointId(name)].idx_q for name in list(pin_model.names)[1:]}
    frames = {f.name: k for k, f in enumerate(pin_model.frames) if f.type == pin.FrameType.BODY}
    out = {name: np.empty((len(postures), 4, 4)) for name in frames}
    for n, posture in enumerate(postures):
        q = pin.neutral(pin_model)
        for name, value in posture.items():
            if name in index:
                q[index[name]] = value
        pin.framesForwardKinematics(pin_model, data, q)
        for name, k in frames.items():
            out[name][n] = data.oMf[k].homogeneous
    return out
