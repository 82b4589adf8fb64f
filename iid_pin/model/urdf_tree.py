"""A URDF kinematic tree as plain data (links with inertia, 1-DOF or fixed joints with a 4x4 origin) and its text.

Used by the OpenSim importer (iid_pin.opensim.importer); the text is deterministic (12 significant digits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class TreeLink:
    """A link: mass (kg), centre of mass and 3x3 inertia about it, in the link frame."""

    name: str
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    note: str = ""


@dataclass(frozen=True)
class TreeJoint:
    """A joint: ``kind`` revolute | prismatic | fixed; ``origin`` the 4x4 pose of the joint frame in the
    parent link (the child link's frame at q = 0); ``axis`` in the joint frame; limits in rad or m."""

    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray = field(default_factory=lambda: np.zeros(3))
    lower: float = 0.0
    upper: float = 0.0
    note: str = ""


def number(x: float) -> str:
    """A number as URDF text: 12 significant digits, no negative zero."""
    s = f"{float(x):.12g}"
    return "0" if s in ("-0", "0") else s


def numbers(v) -> str:
    return " ".join(number(x) for x in np.ravel(v))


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


def tree_lines(links, joints, indent: str = "  ") -> list[str]:
    """``<link>`` and ``<joint>`` elements of a tree, in the given order."""
    out = []
    for link in links:
        if link.mass == 0.0:
            out.append(f'{indent}<link name="{link.name}"/>' + (f"  {comment(link.note)}" if link.note else ""))
            continue
        i = link.inertia
        out += [f'{indent}<link name="{link.name}">']
        if link.note:
            out.append(f"{indent * 2}{comment(link.note)}")
        out += [
            f"{indent * 2}<inertial>",
            f'{indent * 3}<origin xyz="{numbers(link.com)}" rpy="0 0 0"/>',
            f'{indent * 3}<mass value="{number(link.mass)}"/>',
            f'{indent * 3}<inertia ixx="{number(i[0, 0])}" ixy="{number(i[0, 1])}" ixz="{number(i[0, 2])}" '
            f'iyy="{number(i[1, 1])}" iyz="{number(i[1, 2])}" izz="{number(i[2, 2])}"/>',
            f"{indent * 2}</inertial>",
            f"{indent}</link>",
        ]
    for j in joints:
        out.append(f'{indent}<joint name="{j.name}" type="{j.kind}">')
        if j.note:
            out.append(f"{indent * 2}{comment(j.note)}")
        out += [f'{indent * 2}<parent link="{j.parent}"/>', f'{indent * 2}<child link="{j.child}"/>',
                f'{indent * 2}<origin xyz="{numbers(j.origin[:3, 3])}" rpy="{numbers(rpy(j.origin[:3, :3]))}"/>']
        if j.kind != "fixed":
            out += [f'{indent * 2}<axis xyz="{numbers(j.axis)}"/>',
                    f'{indent * 2}<limit lower="{number(j.lower)}" upper="{number(j.upper)}" effort="0" velocity="0"/>']
        out.append(f"{indent}</joint>")
    return out
