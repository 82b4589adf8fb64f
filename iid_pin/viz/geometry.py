"""Generic visual geometry of a model moving through a Result, independent of any viewer.

A `Scene` is a set of *nodes* (named frames that move) carrying fixed *parts* (shapes), plus the motion of
every node as `Track`s sampled at the frame times. What is drawn, for any URDF and any study:

- every link but the root: its URDF ``<visual>`` meshes/primitives if it has any, otherwise capsules from the
  link origin to the origins of its child joints and frames (radius from the segment length), or, for a leaf
  link, a capsule to twice its centre of mass (a sphere if the COM is at the origin); capsules are measured with
  the result's constant coordinates at their values (a crank radius set by a fixed joint), and drawn in the
  environment colour on a joint without mass (a crank, pedals);
- muscles (the URDF ``<muscles>`` extension) as chains of thin cylinders through their path points,
  coloured by f/N in `levels` colour bins (a visibility switch per bin, so a static page can animate it);
- each contact force as an arrow at its centre of pressure, the COM as a sphere with its floor projection,
  and the floor.

Environment objects (crank, pedals, handle) are links of the model and are drawn by the same code.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from iid_pin.base.errors import UserError
from iid_pin.model.environment import move_stored_joints
from iid_pin.result import Result, file_sha256
from iid_pin.viz import style
from iid_pin.result import muscle_ratio

#: Mesh formats meshcat can display.
MESH_FORMATS = (".stl", ".obj", ".dae")
#: Arrow length per body weight of contact force, m.
ARROW_LENGTH_PER_BODY_WEIGHT = 0.5
MUSCLE_RADIUS = 0.009


# ----------------------------------------------------------------------------------------------- data
@dataclass(frozen=True)
class Shape:
    """A primitive or mesh. Sizes: box (lx, ly, lz); sphere (r,); cylinder and cone (radius, length),
    both along the local y axis and centred on the origin (cone: apex at +y)."""

    kind: str
    size: tuple[float, ...] = ()
    mesh_file: str = ""


@dataclass(frozen=True)
class Part:
    """A shape fixed in a node: `path` is the node path plus a part name; `placement` 4x4 in the node frame
    (its upper-left block may carry a scale, e.g. a URDF mesh scale)."""

    path: str
    shape: Shape
    color: tuple[float, float, float, float]
    placement: np.ndarray


@dataclass
class Track:
    """Motion of one node over the F frames; a field left None is not animated (stays at its default:
    identity pose, unit scale, visible)."""

    path: str
    position: np.ndarray | None = None    # (F, 3) m, world (or parent node) frame
    quaternion: np.ndarray | None = None  # (F, 4) x, y, z, w
    scale: np.ndarray | None = None       # (F, 3)
    visible: np.ndarray | None = None     # (F,) bool


@dataclass
class Scene:
    """Everything a viewer needs: parts, tracks over `times` (s of motion), a camera suggestion."""

    times: np.ndarray
    parts: list[Part]
    tracks: list[Track]
    camera_target: np.ndarray
    camera_position: np.ndarray
    warnings: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Visual:
    """One URDF <visual> of a link: shape, optional rgba colour, placement in the link frame."""

    link: str
    shape: Shape
    color: tuple[float, float, float, float] | None
    placement: np.ndarray


# ----------------------------------------------------------------------------------------------- model lookup
def project_urdf_dir() -> Path:
    """The project's urdf/ folder (beside the iid_pin package in a source checkout)."""
    return Path(__file__).resolve().parents[2] / "urdf"


def locate_model(result: Result, result_file: str | os.PathLike | None = None,
                 search_dirs: list[Path] | None = None, command: str = "iid-pin play") -> Path:
    """Find the URDF a result names: Result.model_path if its sha256 matches Result.model_sha256, else a
    file with the same name and hash next to the result file, in the project's urdf/ folder or in
    `search_dirs`. Raises UserError naming the missing file otherwise. An empty model_sha256 accepts the
    first file with the right name. ``command`` is the one the message suggests with ``--model``."""
    if not result.provenance.model_path:
        raise UserError("the result names no model (model_path is empty)", file=result_file, key="model_path")
    recorded = Path(result.provenance.model_path)
    base = Path(result_file).resolve().parent if result_file is not None else Path.cwd()
    candidates = [recorded if recorded.is_absolute() else base / recorded]
    if not recorded.is_absolute():
        candidates.append(Path.cwd() / recorded)
    dirs = [base, base / "urdf", project_urdf_dir(), Path.cwd() / "urdf", *(search_dirs or [])]
    candidates += [d / recorded.name for d in dirs]
    seen, changed = set(), []
    for path in candidates:
        key = os.path.abspath(path)
        if key in seen or not path.is_file():
            continue
        seen.add(key)
        if not result.provenance.model_sha256 or file_sha256(path) == result.provenance.model_sha256:
            return path
        changed.append(str(path))
    looked = ", ".join(dict.fromkeys(str(p) for p in candidates))
    msg = (f"model file {recorded.name!r} (recorded as {result.provenance.model_path!r}, sha256 "
           f"{result.provenance.model_sha256[:12]}...) not found; looked in: {looked}.")
    if changed:
        msg += (f" A file of that name exists but its content differs (the model changed after the solve): "
                f"{', '.join(changed)}.")
    msg += (" Put the URDF the result was computed with next to the result file or into urdf/"
            f" (or use another file: {command} --model URDF).")
    raise UserError(msg, file=result_file, key="model_path")


def load_model(urdf_path: str | os.PathLike, subject: dict[str, float] | None = None) -> tuple[pin.Model, list]:
    """(pin.Model, muscles) of a URDF, scaled to `subject` ({"height": m, "mass": kg}) if not empty, with the
    project's loader (`iid_pin.model.loading.load_human`); muscles as `iid_pin.model.muscles.Muscle`."""
    from iid_pin.model.loading import load_human
    subject = subject or {}
    human = load_human(urdf_path, subject_height=subject.get("height"), subject_mass=subject.get("mass"))
    return human.pin_model, list(human.muscles)


def result_model_file(result: Result, result_file=None, model_file=None, say=None,
                      command: str = "iid-pin play") -> Path:
    """The URDF of a result: ``model_file`` if given (a warning through ``say`` when its sha256 is not the
    result's), else the one `locate_model` finds."""
    if model_file is None:
        return locate_model(result, result_file, command=command)
    urdf = Path(model_file)
    if not urdf.is_file():
        raise UserError("model file not found", file=urdf)
    if result.provenance.model_sha256 and file_sha256(urdf) != result.provenance.model_sha256 and say is not None:
        say(f"warning: {urdf} is not the model the result was computed with (sha256 differs)")
    return urdf


def load_scene(result: Result, result_file: str | os.PathLike | None = None, *, fps: float = 30.0,
               model_file: str | os.PathLike | None = None, progress=None) -> Scene:
    """The Scene of a result read from `result_file`: finds its model (`locate_model`, or `model_file`
    if given), loads it scaled to the result's subject, and builds the scene."""
    say = progress or (lambda line: None)
    urdf = result_model_file(result, result_file, model_file, say)
    say(f"model: {urdf}")
    model, muscles = load_model(urdf, result.provenance.subject)
    move_stored_joints(model, result.provenance.problem_text, file=result_file)
    scene = build_scene(model, urdf, result, muscles=muscles, fps=fps, progress=say)
    for line in scene.warnings:
        say(f"warning: {line}")
    return scene


# ----------------------------------------------------------------------------------------------- URDF parsing
def read_visuals(urdf_path: str | os.PathLike) -> tuple[dict[str, list[Visual]], list[str]]:
    """Parse a URDF's <visual> elements, per link. Returns (visuals by link, warnings about visuals that
    cannot be shown, e.g. a missing mesh file)."""
    urdf_path = Path(urdf_path)
    try:
        root = ET.parse(urdf_path).getroot()
    except ET.ParseError as exc:
        raise UserError(f"not valid XML: {exc}", file=urdf_path) from None
    materials = {m.get("name"): _rgba(m) for m in root.findall("material") if m.get("name")}
    visuals: dict[str, list[Visual]] = {}
    warnings: list[str] = []
    for link in root.findall("link"):
        name = link.get("name", "")
        for vis in link.findall("visual"):
            shape, problem = _urdf_shape(vis.find("geometry"), urdf_path)
            if shape is None:
                if problem:
                    warnings.append(f"link {name!r}: {problem}; drawn as a capsule instead")
                continue
            material = vis.find("material")
            color = None
            if material is not None:
                color = _rgba(material) or materials.get(material.get("name"))
            placement = _origin(vis.find("origin"))
            geom = vis.find("geometry")
            if shape.kind == "mesh":
                scale = _floats(geom.find("mesh").get("scale"), 3, default=(1.0, 1.0, 1.0))
                placement = placement @ np.diag([*scale, 1.0])
            elif shape.kind == "cylinder":  # URDF cylinders lie along z, ours along y
                placement = placement @ _rot4(np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]))
            visuals.setdefault(name, []).append(Visual(name, shape, color, placement))
    return visuals, warnings


def resolve_mesh(filename: str, urdf_path: Path) -> Path | None:
    """Resolve a URDF mesh file name (package://, file:// or relative) to an existing file, or None.
    package://PKG/rest is looked for in the URDF's ancestor folders and ROS_PACKAGE_PATH."""
    if filename.startswith("file://"):
        path = Path(filename[len("file://"):])
        return path if path.is_file() else None
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        roots = list(urdf_path.resolve().parents)
        roots += [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
        for root in roots:
            for candidate in (root / rest if root.name == package else None, root / package / rest):
                if candidate is not None and candidate.is_file():
                    return candidate
        return None
    path = Path(filename)
    path = path if path.is_absolute() else urdf_path.parent / path
    return path if path.is_file() else None


def _urdf_shape(geom, urdf_path: Path) -> tuple[Shape | None, str]:
    if geom is None or len(geom) == 0:
        return None, "visual without geometry"
    g = geom[0]
    if g.tag == "box":
        return Shape("box", tuple(_floats(g.get("size"), 3))), ""
    if g.tag == "sphere":
        return Shape("sphere", (float(g.get("radius", "0")),)), ""
    if g.tag == "cylinder":
        return Shape("cylinder", (float(g.get("radius", "0")), float(g.get("length", "0")))), ""
    if g.tag == "mesh":
        filename = g.get("filename", "")
        path = resolve_mesh(filename, urdf_path)
        if path is None:
            return None, f"mesh file {filename!r} not found"
        if path.suffix.lower() not in MESH_FORMATS:
            return None, f"mesh format {path.suffix!r} not supported (use {', '.join(MESH_FORMATS)})"
        return Shape("mesh", (), str(path)), ""
    return None, f"geometry <{g.tag}> not supported"


def _floats(text: str | None, n: int, default=None) -> list[float]:
    if text is None:
        if default is None:
            return [0.0] * n
        return list(default)
    values = [float(x) for x in text.split()]
    if len(values) != n:
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return values


def _rgba(material) -> tuple[float, float, float, float] | None:
    color = material.find("color")
    if color is None or color.get("rgba") is None:
        return None
    return tuple(_floats(color.get("rgba"), 4))


def _origin(origin) -> np.ndarray:
    xyz = _floats(None if origin is None else origin.get("xyz"), 3)
    rpy = _floats(None if origin is None else origin.get("rpy"), 3)
    m = np.eye(4)
    m[:3, :3] = pin.rpy.rpyToMatrix(*rpy)
    m[:3, 3] = xyz
    return m


def _rot4(rotation: np.ndarray, translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = translation
    return m


# ----------------------------------------------------------------------------------------------- geometry
def quaternion_y_to(direction: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w), shape (..., 4), of the shortest rotations taking +y onto `direction`
    (..., 3); identity for zero vectors, a half turn about x for -y."""
    d = np.asarray(direction, dtype=float)
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    u = np.divide(d, norm, out=np.zeros_like(d), where=norm > 1e-12)
    u[..., 1] = np.where(norm[..., 0] > 1e-12, u[..., 1], 1.0)
    # q = (y x u, 1 + y . u), normalized
    q = np.stack([u[..., 2], np.zeros_like(u[..., 0]), -u[..., 0], 1.0 + u[..., 1]], axis=-1)
    qn = np.linalg.norm(q, axis=-1, keepdims=True)
    flip = qn[..., 0] < 1e-9
    q = np.divide(q, qn, out=np.zeros_like(q), where=qn > 1e-9)
    q[flip] = [1.0, 0.0, 0.0, 0.0]
    return q


def _segment_parts(path: str, start: np.ndarray, end: np.ndarray, radius: float, color) -> list[Part]:
    """A capsule (cylinder + two spheres) from `start` to `end` in the node frame."""
    vec = end - start
    length = float(np.linalg.norm(vec))
    q = quaternion_y_to(vec)
    rot = pin.Quaternion(q[3], q[0], q[1], q[2]).matrix()
    return [
        Part(f"{path}/shaft", Shape("cylinder", (radius, length)), color, _rot4(rot, 0.5 * (start + end))),
        Part(f"{path}/end0", Shape("sphere", (radius,)), color, _rot4(np.eye(3), start)),
        Part(f"{path}/end1", Shape("sphere", (radius,)), color, _rot4(np.eye(3), end)),
    ]


def static_configuration(model: pin.Model, result: Result) -> np.ndarray:
    """The neutral configuration with every coordinate that stays constant through the result at its value (the
    fixed ones: a crank's centre and radius set by fixed prismatic joints), for drawing the links' shapes."""
    q = pin.neutral(model)
    if result.motion.nq == model.nq == model.nv and result.n_nodes:
        constant = np.ptp(result.motion.q, axis=0) == 0.0
        q[constant] = result.motion.q[0, constant]
    return q


def link_parts(model: pin.Model, visuals: dict[str, list[Visual]], q: np.ndarray | None = None
               ) -> tuple[list[Part], list[tuple[str, int]]]:
    """Parts of every link and the (node path, frame id) of each link node that carries parts; capsules are
    measured at ``q`` (default: the neutral configuration)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model) if q is None else q)
    color = style.rgba(style.COLORS["segment"])
    environment = style.rgba(style.COLORS["environment"])    # massless moving links: a crank, pedals
    parts: list[Part] = []
    nodes: list[tuple[str, int]] = []
    for fid, frame in enumerate(model.frames):
        if frame.type != pin.FrameType.BODY:
            continue
        node = f"links/{frame.name}"
        own = []
        for i, vis in enumerate(visuals.get(frame.name, [])):
            own.append(Part(f"{node}/visual{i}", vis.shape, vis.color or color, vis.placement))
        if not own and frame.parentFrame != 0:     # the root link (the world) gets no capsules
            massless = frame.parentJoint > 0 and model.inertias[frame.parentJoint].mass == 0.0
            own = _capsules(model, data, fid, node, environment if massless else color)
        if own:
            parts += own
            nodes.append((node, fid))
    return parts, nodes


def _capsules(model, data, fid: int, node: str, color) -> list[Part]:
    """Capsules from the link origin to its child joints/frames; for a leaf, towards twice its COM."""
    inv = data.oMf[fid].inverse()
    ends = [(inv * data.oMf[c]).translation.copy() for c, f in enumerate(model.frames)
            if c != fid and f.parentFrame == fid and f.type != pin.FrameType.BODY]
    ends = [p for p in ends if np.linalg.norm(p) > 1e-3]
    frame = model.frames[fid]
    inertia = model.inertias[frame.parentJoint]
    parent_type = model.frames[frame.parentFrame].type
    if not ends and frame.parentJoint > 0 and parent_type == pin.FrameType.JOINT:
        # a joint's inertia lumps every link fixed to it: use it only for the link the joint moves
        lever = (frame.placement.inverse() * pin.SE3(np.eye(3), inertia.lever)).translation
        if inertia.mass > 1e-6 and np.linalg.norm(lever) > 1e-2:
            ends = [2.0 * lever]
        elif inertia.mass > 1e-6:
            r = float(np.clip((3 * inertia.mass / (4 * math.pi * 1000.0)) ** (1 / 3), 0.03, 0.15))
            return [Part(f"{node}/mass", Shape("sphere", (r,)), color, np.eye(4))]
    if not ends:
        return []
    # thin, bone-like capsules, so that muscles (drawn outside the bones) stay visible
    radius = float(np.clip(0.06 * max(np.linalg.norm(p) for p in ends), 0.012, 0.035))
    parts = []
    for i, end in enumerate(ends):
        parts += _segment_parts(f"{node}/capsule{i}", np.zeros(3), end, radius, color)
    return parts


# ----------------------------------------------------------------------------------------------- motion
def frame_times(result: Result, fps: float) -> np.ndarray:
    """Frame times from 0 to the final time at `fps` frames per second (the final time included)."""
    t_end = float(result.motion.time[-1] - result.motion.time[0])
    n = max(int(math.floor(t_end * fps + 1e-9)), 0)
    times = np.arange(n + 1) / fps
    if t_end - times[-1] > 1e-9:
        times = np.append(times, t_end)
    return times


def _interp(result_time: np.ndarray, times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation of (N, ...) `values` at `times` (relative to result_time[0])."""
    flat = values.reshape(values.shape[0], -1)
    t = result_time - result_time[0]
    if t.size == 1:
        out = np.repeat(flat[:1], times.size, axis=0)
    else:
        out = np.stack([np.interp(times, t, flat[:, j]) for j in range(flat.shape[1])], axis=1)
        # a NaN at either neighbour makes the sample NaN (np.interp would not always)
        idx = np.clip(np.searchsorted(t, times, side="right"), 1, t.size - 1)
        bad = np.isnan(flat[idx - 1]) | np.isnan(flat[idx])
        out[bad] = np.nan
    return out.reshape((times.size,) + values.shape[1:])


def _configurations(model: pin.Model, result: Result, times: np.ndarray) -> np.ndarray:
    t = result.motion.time - result.motion.time[0]
    qs = np.empty((times.size, model.nq))
    for i, ti in enumerate(times):
        k = int(np.clip(np.searchsorted(t, ti, side="right") - 1, 0, max(t.size - 2, 0)))
        if t.size == 1:
            qs[i] = result.motion.q[0]
            continue
        u = float(np.clip((ti - t[k]) / max(t[k + 1] - t[k], 1e-15), 0.0, 1.0))
        qs[i] = pin.interpolate(model, result.motion.q[k], result.motion.q[k + 1], u)
    return qs


def check_compatible(model: pin.Model, result: Result, model_file=None) -> None:
    """Raise UserError if the result's coordinates do not belong to `model`."""
    if result.motion.nq != model.nq or result.motion.nv != model.nv:
        raise UserError(f"the result has nq={result.motion.nq}, nv={result.motion.nv} but the model has nq={model.nq}, "
                        f"nv={model.nv}", file=model_file, key="joint_names")
    names = [model.names[j] for j in range(1, model.njoints) if model.joints[j].nv == 1]
    if len(names) == model.nv and names != result.motion.joint_names:
        diff = [f"{a}!={b}" for a, b in zip(result.motion.joint_names, names) if a != b][:4]
        raise UserError(f"the result's joint names do not match the model's ({', '.join(diff)})",
                        file=model_file, key="joint_names")


def build_scene(model: pin.Model, urdf_path: str | os.PathLike, result: Result, *, muscles: list | None = None,
                fps: float = 30.0, levels: int = 8, progress=None) -> Scene:
    """The full scene of `result` moving `model` (built from `urdf_path`), sampled at `fps`.

    `muscles` (objects with .name and .points, each point with .link and .position in the link frame)
    default to the URDF's <muscles>."""
    urdf_path = Path(urdf_path)
    check_compatible(model, result, urdf_path)
    say = progress or (lambda line: None)
    if muscles is None:
        from iid_pin.model.muscles import load_muscles
        muscles = load_muscles(urdf_path, model)
    visuals, warnings = read_visuals(urdf_path)
    parts, link_nodes = link_parts(model, visuals, static_configuration(model, result))
    times = frame_times(result, fps)
    qs = _configurations(model, result, times)
    data = model.createData()
    link_pos = np.empty((len(link_nodes), times.size, 3))
    link_quat = np.empty((len(link_nodes), times.size, 4))
    points = _muscle_points(model, muscles, urdf_path)
    point_pos = {key: np.empty((times.size, 3)) for key in points}
    local = [np.array([p.placement[:3, 3] for p in parts if p.path.startswith(path + "/")]).reshape(-1, 3)
             for path, _ in link_nodes]
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    step = max(times.size // 10, 1) if times.size >= 100 else times.size
    for i, q in enumerate(qs):
        pin.framesForwardKinematics(model, data, q)
        for n, (_, fid) in enumerate(link_nodes):
            m = data.oMf[fid]
            link_pos[n, i] = m.translation
            link_quat[n, i] = pin.Quaternion(m.rotation).coeffs()
            if local[n].size:
                world = local[n] @ m.rotation.T + m.translation
                lo, hi = np.minimum(lo, world.min(axis=0)), np.maximum(hi, world.max(axis=0))
        for key, (fid, xyz) in points.items():
            point_pos[key][i] = data.oMf[fid].act(xyz)
        if (i + 1) % step == 0 or i + 1 == times.size:
            say(f"kinematics: frame {i + 1}/{times.size}")
    tracks = [Track(path, link_pos[n], link_quat[n]) for n, (path, _) in enumerate(link_nodes)]

    ratio = _muscle_ratio_at(result, times)
    for m in muscles:
        col = result.forces.muscles.names.index(m.name) if m.name in result.forces.muscles.names else None
        p, t = _muscle(m, point_pos, None if col is None else ratio[:, col], levels)
        parts += p
        tracks += t
    if muscles and any(m.name not in result.forces.muscles.names for m in muscles):
        missing = [m.name for m in muscles if m.name not in result.forces.muscles.names]
        warnings.append(f"no force data for muscle(s) {', '.join(missing)}: drawn grey")

    mass = float(pin.computeTotalMass(model))
    weight = mass * float(np.linalg.norm(result.provenance.gravity)) if mass > 0 else 1000.0
    p, t = _contacts(result, times, ARROW_LENGTH_PER_BODY_WEIGHT / weight)
    parts += p
    tracks += t
    p, t = _com(result, times)
    parts += p
    tracks += t

    all_points = [link_pos.reshape(-1, 3), _interp(result.motion.time, times, result.motion.com_position), lo[None],
                  hi[None]]
    all_points += [v for v in point_pos.values()]
    pts = np.concatenate(all_points, axis=0)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    lo, hi = (pts.min(axis=0), pts.max(axis=0)) if pts.size else (np.zeros(3), np.ones(3))
    parts.append(_floor(lo, hi))
    moving = np.ptp(link_pos.reshape(-1, 3), axis=0) if link_pos.size else np.zeros(3)
    target, camera = side_camera(lo, hi, elevated=bool(moving[2] < 0.25 * max(moving[0], moving[1], 1e-9)))
    return Scene(times, parts, tracks, target, camera, warnings)


def side_camera(lo: np.ndarray, hi: np.ndarray, fov_deg: float = 75.0, aspect: float = 4 / 3,
                elevated: bool = False):
    """(target, position) of a camera on the -y side (x to the right, z up) framing the box [lo, hi]; ``elevated``
    looks down on it from behind and above instead (a motion in a horizontal plane, the crank study's)."""
    target = 0.5 * (lo + hi)
    half = math.tan(math.radians(fov_deg) / 2)
    height, width = max(hi[2] - lo[2], 0.5), max(hi[0] - lo[0], 0.5)
    distance = 1.25 * max(height / (2 * half), width / (2 * half * aspect)) + 0.5 * (hi[1] - lo[1])
    if elevated:
        return target, target + distance * np.array([-0.45, -0.45, 0.8])
    return target, target + np.array([0.0, -distance, 0.2 * distance])


def _muscle_points(model, muscles: list, urdf_path) -> dict:
    points = {}
    for m in muscles:
        if len(m.points) < 2:
            raise UserError(f"muscle {m.name!r} needs at least two path points", file=urdf_path,
                            key=f"muscle {m.name}")
        for j, point in enumerate(m.points):
            link, xyz = point.link, point.position
            if not model.existFrame(link, pin.FrameType.BODY):
                raise UserError(f"muscle {m.name!r}: path point {j} is on link {link!r}, which the model "
                                f"does not have", file=urdf_path, key=f"muscle {m.name}")
            points[(m.name, j)] = (model.getFrameId(link, pin.FrameType.BODY), np.array(xyz, dtype=float))
    return points


def _muscle_ratio_at(result: Result, times: np.ndarray) -> np.ndarray:
    if result.forces.muscles.count == 0:
        return np.zeros((times.size, 0))
    return _interp(result.motion.time, times, muscle_ratio(result))


def _muscle(m, point_pos: dict, ratio: np.ndarray | None, levels: int):
    """Parts and tracks of one muscle: per segment a unit cylinder scaled to length, one child per colour."""
    parts, tracks = [], []
    colors = style.muscle_colors(levels)
    if ratio is not None:
        level = np.clip(np.floor(np.nan_to_num(ratio, nan=0.0) * levels), 0, levels - 1).astype(int)
    for j in range(len(m.points) - 1):
        a, b = point_pos[(m.name, j)], point_pos[(m.name, j + 1)]
        node = f"muscles/{m.name}/{j}"
        length = np.linalg.norm(b - a, axis=1)
        scale = np.stack([np.ones_like(length), np.maximum(length, 1e-6), np.ones_like(length)], axis=1)
        tracks.append(Track(node, a.copy(), quaternion_y_to(b - a), scale))
        unit = _rot4(np.eye(3), (0.0, 0.5, 0.0))
        cyl = Shape("cylinder", (MUSCLE_RADIUS, 1.0))
        if ratio is None:
            parts.append(Part(f"{node}/cyl", cyl, style.rgba(style.COLORS["muscle_off"]), unit))
            continue
        for k in range(levels):
            parts.append(Part(f"{node}/f{k}/cyl", cyl, colors[k], unit))
            tracks.append(Track(f"{node}/f{k}", visible=level == k))
    return parts, tracks


def _contacts(result: Result, times: np.ndarray, length_per_newton: float):
    parts, tracks = [], []
    color = style.rgba(style.COLORS["force"])
    head = 0.06
    for c, name in enumerate(result.forces.contacts.names):
        force = _interp(result.motion.time, times, result.forces.contacts.force[:, c, :])
        cop = _interp(result.motion.time, times, result.forces.contacts.cop[:, c, :])
        magnitude = np.linalg.norm(force, axis=1)
        visible = np.all(np.isfinite(cop), axis=1) & np.isfinite(magnitude) & (magnitude > 1.0)
        origin = np.where(visible[:, None], cop, 0.0)
        quat = quaternion_y_to(np.where(visible[:, None], force, [0.0, 1.0, 0.0]))
        length = np.where(visible, magnitude * length_per_newton, 1e-6)
        scale = np.stack([np.ones_like(length), length, np.ones_like(length)], axis=1)
        node = f"contacts/{name}"
        tracks.append(Track(node, origin, quat, scale, visible))
        parts.append(Part(f"{node}/shaft", Shape("cylinder", (0.012, 1.0)), color,
                          _rot4(np.eye(3), (0.0, 0.5, 0.0))))
        direction = np.where(visible[:, None], force / np.maximum(magnitude, 1e-12)[:, None], 0.0)
        tip = origin + direction * length[:, None]
        tracks.append(Track(f"{node}_head", tip, quat, None, visible))
        parts.append(Part(f"{node}_head/cone", Shape("cone", (0.03, head)), color,
                          _rot4(np.eye(3), (0.0, 0.5 * head, 0.0))))
    return parts, tracks


def _com(result: Result, times: np.ndarray):
    com = _interp(result.motion.time, times, result.motion.com_position)
    ground = com * np.array([1.0, 1.0, 0.0])
    color = style.rgba(style.COLORS["com"])
    disc = _rot4(np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]), (0.0, 0.0, 0.002))
    parts = [Part("com/sphere", Shape("sphere", (0.035,)), color, np.eye(4)),
             Part("com_floor/disc", Shape("cylinder", (0.03, 0.004)), color, disc)]
    return parts, [Track("com", com), Track("com_floor", ground)]


def _floor(lo: np.ndarray, hi: np.ndarray) -> Part:
    size_x = max(hi[0] - lo[0] + 1.0, 2.0)
    size_y = max(hi[1] - lo[1] + 1.0, 1.0)
    centre = (0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), -0.005)
    return Part("floor/box", Shape("box", (size_x, size_y, 0.01)), style.rgba(style.COLORS["floor"]),
                _rot4(np.eye(3), centre))
