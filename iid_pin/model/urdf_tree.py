"""A URDF kinematic tree as plain data and the one URDF writer (builders and the OpenSim importer).

Links carry inertia (and display visuals), joints are 1-DOF or fixed with an origin (xyz, rpy) in the parent
link; muscles are written as the ``<muscles>`` extension element (read by iid_pin.model.muscles). Numbers
have ``DIGITS`` significant digits, so that a rebuild on another CPU (last-ulp differences) writes the same
bytes in practice; tests compare generated files by value (iid_pin.model.urdf_compare).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from xml.sax.saxutils import quoteattr

import numpy as np

from iid_pin.model.muscles import OPTIONAL, Muscle

DIGITS = 10
MUSCLE_FIELDS = ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length", "pennation_angle",
                 "max_contraction_velocity")


@dataclass(frozen=True)
class TreeLink:
    """A link: mass (kg), centre of mass and 3x3 inertia about it, in the link frame; ``visuals`` for display:
    (shape, size, xyz, rgba) with shape "box" (size lx, ly, lz) or "sphere" (size (r,))."""

    name: str
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    note: str = ""
    visuals: tuple = ()


@dataclass(frozen=True)
class TreeJoint:
    """A joint: ``kind`` revolute | prismatic | fixed; ``origin`` (xyz) and ``rpy`` the pose of the joint frame
    in the parent link (the child link's frame at q = 0); ``axis`` in the joint frame; limits in rad or m."""

    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray = field(default_factory=lambda: np.zeros(3))
    lower: float = 0.0
    upper: float = 0.0
    note: str = ""
    rpy: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def from_pose(cls, name: str, kind: str, parent: str, child: str, pose: np.ndarray, **rest) -> "TreeJoint":
        """The joint whose frame is the 4x4 ``pose`` in the parent link."""
        pose = np.asarray(pose, dtype=float)
        return cls(name, kind, parent, child, pose[:3, 3].copy(), rpy=rpy(pose[:3, :3]), **rest)


def number(x: float, digits: int = DIGITS) -> str:
    """A number as URDF text: ``digits`` significant digits (17: exact), no negative zero."""
    s = f"{float(x):.{digits}g}"
    return "0" if s in ("-0", "0") else s


def numbers(v, digits: int = DIGITS) -> str:
    return " ".join(number(x, digits) for x in np.ravel(v))


def comment(text: str) -> str:
    """An XML comment holding ``text`` ("--" may not appear inside one)."""
    return "<!-- " + text.replace("--", "- -") + " -->"


def rpy(rotation: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw of a rotation matrix (R = Rz(yaw) Ry(pitch) Rx(roll)); roll = 0 at gimbal lock."""
    r = np.asarray(rotation, dtype=float)
    cos_pitch = math.hypot(r[0, 0], r[1, 0])
    pitch = math.atan2(-r[2, 0], cos_pitch)
    if cos_pitch > 1e-10:
        return np.array([math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])])
    return np.array([0.0, pitch, math.atan2(-r[0, 1], r[1, 1])])


def _visual_lines(visuals, indent: str) -> list[str]:
    out = []
    for shape, size, xyz, rgba in visuals:
        geometry = f'<box size="{numbers(size)}"/>' if shape == "box" else f'<sphere radius="{number(size[0])}"/>'
        out += [f"{indent}<visual>", f'{indent}  <origin xyz="{numbers(xyz)}" rpy="0 0 0"/>',
                f"{indent}  <geometry>{geometry}</geometry>",
                f'{indent}  <material name=""><color rgba="{numbers(rgba)}"/></material>', f"{indent}</visual>"]
    return out


def link_lines(link: TreeLink, indent: str = "  ", digits: int = DIGITS) -> list[str]:
    """One ``<link>`` element (a bare one for a massless link without visuals, its note beside it)."""
    if link.mass == 0.0 and not link.visuals:
        return [f'{indent}<link name="{link.name}"/>' + (f"  {comment(link.note)}" if link.note else "")]
    out = [f'{indent}<link name="{link.name}">'] + ([f"{indent * 2}{comment(link.note)}"] if link.note else [])
    if link.mass != 0.0:
        i = [number(x, digits) for x in np.ravel(link.inertia)]
        out += [
            f"{indent * 2}<inertial>",
            f'{indent * 3}<origin xyz="{numbers(link.com, digits)}" rpy="0 0 0"/>',
            f'{indent * 3}<mass value="{number(link.mass, digits)}"/>',
            f'{indent * 3}<inertia ixx="{i[0]}" ixy="{i[1]}" ixz="{i[2]}" iyy="{i[4]}" iyz="{i[5]}" izz="{i[8]}"/>',
            f"{indent * 2}</inertial>",
        ]
    return out + _visual_lines(link.visuals, indent * 2) + [f"{indent}</link>"]


def joint_lines(j: TreeJoint, indent: str = "  ", digits: int = DIGITS) -> list[str]:
    """One ``<joint>`` element."""
    out = [f'{indent}<joint name="{j.name}" type="{j.kind}">'] + ([f"{indent * 2}{comment(j.note)}"] if j.note else [])
    out += [f'{indent * 2}<parent link="{j.parent}"/>', f'{indent * 2}<child link="{j.child}"/>',
            f'{indent * 2}<origin xyz="{numbers(j.origin, digits)}" rpy="{numbers(j.rpy, digits)}"/>']
    if j.kind != "fixed":
        out += [f'{indent * 2}<axis xyz="{numbers(j.axis, digits)}"/>',
                f'{indent * 2}<limit lower="{number(j.lower, digits)}" upper="{number(j.upper, digits)}" '
                'effort="0" velocity="0"/>']
    return out + [f"{indent}</joint>"]


def tree_lines(links, joints, indent: str = "  ", digits: int = DIGITS) -> list[str]:
    """``<link>`` and ``<joint>`` elements of a tree, in the given order (``digits`` 17: the exact tree, for a
    model built in memory rather than written)."""
    return [line for link in links for line in link_lines(link, indent, digits)] + \
        [line for j in joints for line in joint_lines(j, indent, digits)]


def muscle_lines(m: Muscle, indent: str = "    ") -> list[str]:
    """One ``<muscle>`` element; the OPTIONAL attributes only for a muscle read from an OpenSim class
    (``opensim_type`` set), the others take their defaults when loaded."""
    attrs = [f'name="{m.name}"'] + [f'{k}="{number(getattr(m, k))}"' for k in MUSCLE_FIELDS]
    if m.opensim_type:
        for k, default in OPTIONAL.items():
            v = getattr(m, k)
            attrs.append(f'{k}="{v}"' if isinstance(default, str) else
                         f'{k}="{"true" if v else "false"}"' if isinstance(default, bool) else f'{k}="{number(v)}"')
    attrs += [f"source={quoteattr(m.source)}", f"path_note={quoteattr(m.path_note)}"]
    return ([f"{indent}<muscle {' '.join(attrs)}>"]
            + [f'{indent}  <point link="{p.link}" xyz="{numbers(p.position)}"/>' for p in m.points]
            + [f"{indent}</muscle>"])


def urdf_document(name: str, header: str, links, joints, muscles, head=(), tail=()) -> str:
    """The whole URDF: the ``header`` comment, ``head`` lines (notes, reference size), the tree, the muscles,
    then ``tail`` lines (further extension elements: couplers, the OpenSim map)."""
    out = ['<?xml version="1.0"?>', comment(header), f'<robot name="{name}">', *head, *tree_lines(links, joints),
           f"  {comment('Muscles (iid_pin extension, ignored by URDF parsers): SI units; points in link frames.')}",
           "  <muscles>"]
    for m in muscles:
        out += muscle_lines(m)
    out += ["  </muscles>", *tail, "</robot>", ""]
    return "\n".join(out)
