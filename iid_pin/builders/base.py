"""What the model builders (jumper, cyclist, arm_crank) share: the model description, rigid-body helpers,
geometric scaling and the write through the one URDF writer (iid_pin.model.urdf_tree).

Frames: OpenSim x forward, y up, z right; ours x forward, y left, z up, i.e. ``p_ours = C @ p_osim``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.model.anthropometry import ScaleFactors
from iid_pin.model.muscles import PathPoint
from iid_pin.model.urdf_tree import comment, number, urdf_document
from iid_pin.opensim.mapping import OpenSimMap, opensim_map_lines
from iid_pin.opensim.reader import OsimModel, OsimMuscle

# OpenSim (x fwd, y up, z right) -> ours (x fwd, y left, z up)
C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

SOURCE_GAIT = "2D_gait.osim (opensim-org/opensim-core@0435b081, Apache-2.0)"
SOURCE_ARM = "arm26.osim (opensim-org/opensim-models@20a888b9, CC BY 3.0; Holzbaur et al. 2005)"
ARM_MUSCLES = ("TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA")


@dataclass(frozen=True)
class ModelSpec:
    """A built model before writing: TreeLinks, TreeJoints and Muscles, its reference size (None: no
    ``<iid_reference>``, a model that must not be scaled at load time), notes and the OpenSim map."""

    name: str
    links: tuple
    joints: tuple
    muscles: tuple
    reference_height: float | None
    reference_mass: float | None
    notes: tuple = ()
    opensim: OpenSimMap | None = None


def path(points) -> tuple:
    """((link, xyz), ...) -> PathPoints."""
    return tuple(PathPoint(link, xyz) for link, xyz in points)


def parallel_axis(d: np.ndarray) -> np.ndarray:
    """The inertia of a unit mass at offset ``d`` (parallel-axis theorem)."""
    return float(d @ d) * np.eye(3) - np.outer(d, d)


def combine(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """Rigid union of (mass, com, inertia-about-com) parts, all in one frame."""
    m = sum(p[0] for p in parts)
    c = sum(p[0] * p[1] for p in parts) / m
    inertia = sum(p[2] + p[0] * parallel_axis(p[1] - c) for p in parts)
    return m, c, inertia


def symmetric(i: np.ndarray) -> np.ndarray:
    return 0.5 * (i + i.T)


def rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def sagittal(v: np.ndarray) -> np.ndarray:
    """``v`` without its lateral (OpenSim z) component."""
    return np.array([v[0], v[1], 0.0])


def unrotated(model: OsimModel) -> OsimModel:
    """``model`` if no joint frame is rotated (the builders assume parallel body axes at q = 0)."""
    for j in model.joints.values():
        if np.any(j.parent_orientation != 0.0) or np.any(j.child_orientation != 0.0):
            raise UserError("rotated joint frames are not supported", file=model.path, key=f"joint {j.name}")
    return model


def muscle_vmax(om: OsimMuscle, model: OsimModel) -> float:
    """The muscle's max contraction velocity, which the builders need from the file."""
    if om.max_contraction_velocity is None:
        raise UserError("no <max_contraction_velocity>", file=model.path, key=f"muscle {om.name}")
    return om.max_contraction_velocity


def scale_spec(spec: ModelSpec, factors: ScaleFactors) -> ModelSpec:
    """The same model scaled geometrically (see iid_pin.model.anthropometry)."""
    if factors.is_identity:
        return spec
    s_l = factors.length
    links = tuple(replace(l, mass=l.mass * factors.mass, com=l.com * s_l, inertia=l.inertia * factors.inertia) for l in spec.links)
    joints = tuple(
        replace(j, origin=j.origin * s_l,
                lower=j.lower * (s_l if j.kind == "prismatic" else 1.0), upper=j.upper * (s_l if j.kind == "prismatic" else 1.0))
        for j in spec.joints
    )
    muscles = tuple(
        replace(m, max_isometric_force=m.max_isometric_force * factors.force, optimal_fiber_length=m.optimal_fiber_length * s_l,
                tendon_slack_length=m.tendon_slack_length * s_l, points=tuple(PathPoint(pt.link, pt.position * s_l) for pt in m.points))
        for m in spec.muscles
    )
    return replace(spec, links=links, joints=joints, muscles=muscles, reference_height=spec.reference_height * s_l,
                   reference_mass=spec.reference_mass * factors.mass,
                   opensim=spec.opensim and spec.opensim.scaled(s_l))


def spec_to_urdf(spec: ModelSpec, header: str) -> str:
    """URDF text of ``spec`` with the ``header`` comment, the ``<iid_reference>`` element (if the spec has a
    reference size), the muscles and the ``<opensim>`` map (if it has one)."""
    head = []
    if spec.reference_height is not None:
        head.append(f'  <iid_reference height="{number(spec.reference_height)}" mass="{number(spec.reference_mass)}"'
                    ' source="height: mean landmark height / Winter 2009 Fig. 4.1 ratio; mass: sum of link masses"/>')
    head += [f"  {comment(note)}" for note in spec.notes]
    tail = []
    if spec.opensim is not None:
        tail.append(f"  {comment('Where joints, links and muscles are in the source OpenSim model (iid_pin extension, read by iid-pin export; docs/opensim.md).')}")
        tail += opensim_map_lines(spec.opensim)
    return urdf_document(spec.name, header, spec.links, spec.joints, spec.muscles, head, tail)
