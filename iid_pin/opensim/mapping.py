"""Where our model's joints, links and muscles are in the OpenSim model it was built from.

The URDF carries this as an ``<opensim>`` element (an iid_pin extension, ignored by URDF parsers; see
docs/opensim.md), written by the model builder and read by ``iid-pin export --opensim``:

```xml
<opensim model="2D_gait" file="sources/2D_gait.osim" rotation="1 0 0 0 0 -1 0 1 0" length_scale="1">
  <root joint="/jointset/groundPelvis" type="PlanarJoint" body="/bodyset/pelvis"
        coordinates="/jointset/groundPelvis/pelvis_tilt /jointset/groundPelvis/pelvis_tx /jointset/groundPelvis/pelvis_ty"
        parent_xyz="0 0 0" child_xyz="0 0 0"/>
  <body path="/bodyset/femur_r" link="thigh" xyz="..." load_share="0.5"/>
  <coordinate joint="knee_angle" path="/jointset/knee_r/knee_angle_r" scale="1" offset="0"/>
  <muscle name="vasti" path="/vasti_r" type="DeGrooteFregly2016Muscle"/>
  <actuator path="/lumbarAct" joint="lumbar_extension" optimal_force="1"/>
</opensim>
```

``rotation`` R (row-major): p_ours = R p_osim, both for the world (ours) and ground (OpenSim) and for each
mapped link and its bodies (a link keeps its bodies' axes). A body's ``xyz`` is its origin in the link
frame (m); several bodies on one link are lumped (both legs), ``load_share`` is the part of a contact load
on that link the body carries. A coordinate is ``scale * q + offset`` of our joint. The root joint's
coordinates come from the pose of its body. ``length_scale``: the URDF's size relative to the .osim.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.model.urdf_tree import number, numbers

#: Root joint types the exporter turns into coordinates.
ROOT_TYPES = ("PlanarJoint",)


@dataclass(frozen=True)
class MappedRoot:
    """The OpenSim joint between ground and ``body``; its coordinates in OpenSim's order (tilt, tx, ty)."""

    joint: str
    type: str
    body: str
    coordinates: tuple
    parent_xyz: np.ndarray
    child_xyz: np.ndarray


@dataclass(frozen=True)
class MappedBody:
    """An OpenSim body rigidly on our ``link``: its origin ``xyz`` in the link frame (m)."""

    path: str
    link: str
    xyz: np.ndarray
    load_share: float = 0.0

    @property
    def name(self) -> str:
        return self.path.rstrip("/").split("/")[-1]


@dataclass(frozen=True)
class MappedCoordinate:
    """OpenSim coordinate ``path`` = scale * q + offset of our joint ``joint`` (speed = scale * v)."""

    joint: str
    path: str
    scale: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class MappedMuscle:
    """An OpenSim muscle (``path``, of OpenSim class ``type``) that takes our muscle ``name``'s activation
    (lumped muscles: several)."""

    name: str
    path: str
    type: str = ""


@dataclass(frozen=True)
class MappedActuator:
    """An OpenSim CoordinateActuator on our ``joint``'s coordinate: it takes the generalized force that our
    muscles without an OpenSim counterpart produce there, control = force / optimal_force."""

    path: str
    joint: str
    optimal_force: float


@dataclass(frozen=True)
class OpenSimMap:
    """The whole ``<opensim>`` element; ``file`` is relative to the URDF's folder."""

    model: str
    file: str
    rotation: np.ndarray
    length_scale: float = 1.0
    root: MappedRoot | None = None
    bodies: tuple = ()
    coordinates: tuple = ()
    muscles: tuple = ()
    actuators: tuple = ()

    def scaled(self, factor: float) -> "OpenSimMap":
        """The map of the model scaled by ``factor`` in length."""
        if factor == 1.0:
            return self
        root = self.root and replace(self.root, parent_xyz=self.root.parent_xyz * factor,
                                     child_xyz=self.root.child_xyz * factor)
        bodies = tuple(replace(b, xyz=b.xyz * factor) for b in self.bodies)
        return replace(self, length_scale=self.length_scale * factor, root=root, bodies=bodies)

    def body(self, path: str) -> MappedBody:
        for b in self.bodies:
            if b.path == path:
                return b
        raise UserError(f"no <body path={path!r}> in the <opensim> map", key="opensim")




def opensim_map_lines(m: OpenSimMap, indent: str = "  ") -> list[str]:
    """The ``<opensim>`` element as URDF lines (deterministic)."""
    out = [f'{indent}<opensim model="{m.model}" file="{m.file}" rotation="{numbers(m.rotation)}" '
           f'length_scale="{number(m.length_scale)}">']
    i = indent * 2
    if m.root is not None:
        r = m.root
        out.append(f'{i}<root joint="{r.joint}" type="{r.type}" body="{r.body}" coordinates="{" ".join(r.coordinates)}" '
                   f'parent_xyz="{numbers(r.parent_xyz)}" child_xyz="{numbers(r.child_xyz)}"/>')
    out += [f'{i}<body path="{b.path}" link="{b.link}" xyz="{numbers(b.xyz)}" load_share="{number(b.load_share)}"/>'
            for b in m.bodies]
    out += [f'{i}<coordinate joint="{c.joint}" path="{c.path}" scale="{number(c.scale)}" offset="{number(c.offset)}"/>'
            for c in m.coordinates]
    out += [f'{i}<muscle name="{c.name}" path="{c.path}" type="{c.type}"/>' for c in m.muscles]
    out += [f'{i}<actuator path="{a.path}" joint="{a.joint}" optimal_force="{number(a.optimal_force)}"/>'
            for a in m.actuators]
    return out + [f"{indent}</opensim>"]


def _attr(node: ET.Element, name: str, where: str, path: str, default: str | None = None) -> str:
    value = node.get(name, default)
    if value is None or not value.strip():
        raise UserError(f"<{node.tag}> needs {name}=...", file=path, key=where)
    return value.strip()


def _numbers(node: ET.Element, name: str, n: int, where: str, path: str, default: str | None = None) -> np.ndarray:
    text = _attr(node, name, where, path, default)
    try:
        v = np.array([float(t) for t in text.split()])
    except ValueError:
        raise UserError(f"{name}={text!r} is not {n} number(s)", file=path, key=where) from None
    if v.size != n or not np.all(np.isfinite(v)):
        raise UserError(f"{name}={text!r} is not {n} finite number(s)", file=path, key=where)
    return v


def read_opensim_map(urdf_path: str | Path) -> OpenSimMap | None:
    """The ``<opensim>`` element of a URDF (None if it has none); UserError naming the element if malformed."""
    path = str(urdf_path)
    try:
        node = ET.parse(path).getroot().find("opensim")
    except (OSError, ET.ParseError) as exc:
        raise UserError(f"cannot read the model: {exc}", file=path) from exc
    if node is None:
        return None
    where = "opensim"
    rotation = _numbers(node, "rotation", 9, where, path).reshape(3, 3)
    if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-9) or np.linalg.det(rotation) < 0:
        raise UserError("rotation is not a proper rotation matrix", file=path, key=where)
    root = None
    r = node.find("root")
    if r is not None:
        w = "opensim root"
        kind = _attr(r, "type", w, path)
        if kind not in ROOT_TYPES:
            raise UserError(f"root joint type {kind!r} is not supported (only {', '.join(ROOT_TYPES)})", file=path, key=w)
        coords = tuple(_attr(r, "coordinates", w, path).split())
        if len(coords) != 3:
            raise UserError("a PlanarJoint root has 3 coordinates (rotation, x, y)", file=path, key=w)
        root = MappedRoot(_attr(r, "joint", w, path), kind, _attr(r, "body", w, path), coords,
                          _numbers(r, "parent_xyz", 3, w, path, "0 0 0"), _numbers(r, "child_xyz", 3, w, path, "0 0 0"))
    bodies = tuple(
        MappedBody(_attr(b, "path", f"opensim body {i}", path), _attr(b, "link", f"opensim body {i}", path),
                   _numbers(b, "xyz", 3, f"opensim body {i}", path),
                   float(_numbers(b, "load_share", 1, f"opensim body {i}", path, "0")[0]))
        for i, b in enumerate(node.findall("body")))
    coordinates = tuple(
        MappedCoordinate(_attr(c, "joint", f"opensim coordinate {i}", path), _attr(c, "path", f"opensim coordinate {i}", path),
                         float(_numbers(c, "scale", 1, f"opensim coordinate {i}", path, "1")[0]),
                         float(_numbers(c, "offset", 1, f"opensim coordinate {i}", path, "0")[0]))
        for i, c in enumerate(node.findall("coordinate")))
    muscles = tuple(MappedMuscle(_attr(c, "name", f"opensim muscle {i}", path), _attr(c, "path", f"opensim muscle {i}", path),
                                 c.get("type", "").strip())
                    for i, c in enumerate(node.findall("muscle")))
    actuators = tuple(
        MappedActuator(_attr(a, "path", f"opensim actuator {i}", path), _attr(a, "joint", f"opensim actuator {i}", path),
                       float(_numbers(a, "optimal_force", 1, f"opensim actuator {i}", path, "1")[0]))
        for i, a in enumerate(node.findall("actuator")))
    if root is not None and root.body not in {b.path for b in bodies}:
        raise UserError(f"the root body {root.body!r} has no <body> entry", file=path, key="opensim root")
    return OpenSimMap(_attr(node, "model", where, path), node.get("file", "").strip(), rotation,
                      float(_numbers(node, "length_scale", 1, where, path, "1")[0]), root, bodies, coordinates,
                      muscles, actuators)
