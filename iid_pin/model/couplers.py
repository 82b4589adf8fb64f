"""Coordinate couplers stored in the URDF's ``<couplers>`` extension element: joint q_t = f(q_c), f a polynomial.

XML format (SI units: the coupled joint's value in m or rad, the coordinate in rad)::

    <couplers>
      <coupler joint="knee_r_translation1" coordinate="knee_angle_r" polynomial="c0 c1 c2 ..."
               note="where f comes from and its fit error"/>
    </couplers>

f(q) = c0 + c1 q + c2 q² + ... (any degree). Written by ``iid-pin import-osim --coupled-translations joints``
for a CustomJoint's translations that are functions of its rotation's coordinate (the knee's splines); held
in a problem by the ``coordinate_coupler`` element (the coupled joints are dependent coordinates).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.model.urdf_tree import numbers


@dataclass(frozen=True)
class Coupler:
    """URDF joint ``joint`` follows ``coordinate``: q_joint = Σ_k coefficients[k] q_coordinate^k."""

    joint: str
    coordinate: str
    coefficients: tuple
    note: str = ""

    def value(self, q):
        """f(q) (numbers or CasADi expressions), Horner's scheme."""
        out = 0.0 * q + self.coefficients[-1]
        for c in reversed(self.coefficients[:-1]):
            out = out * q + c
        return out

    def scaled(self, factor: float) -> Coupler:
        """The coupler of a model scaled in length by ``factor`` (a translation's f scales with it)."""
        return Coupler(self.joint, self.coordinate, tuple(factor * c for c in self.coefficients), self.note)


def complete_posture(posture: dict, couplers) -> dict:
    """``posture`` with every coupled joint whose coordinate it has set to f(coordinate)."""
    out = dict(posture)
    for c in couplers:
        if c.coordinate in out:
            out[c.joint] = float(c.value(float(out[c.coordinate])))
    return out


def coupler_lines(couplers, indent: str = "  ") -> list[str]:
    """The ``<couplers>`` element (nothing if there are none)."""
    if not couplers:
        return []
    out = [f"{indent}<couplers>"]
    for c in couplers:
        out.append(f'{indent * 2}<coupler joint="{c.joint}" coordinate="{c.coordinate}" '
                   f'polynomial="{numbers(c.coefficients)}" note={quoteattr(c.note)}/>')
    return out + [f"{indent}</couplers>"]


def load_couplers(root: ET.Element, path: str, joints: list) -> tuple:
    """The couplers of a parsed URDF; UserError naming the file and ``coupler <joint>`` for an unknown joint or
    coordinate, a joint coupled twice or to itself, or coefficients that are not finite numbers."""
    node = root.find("couplers")
    if node is None:
        return ()
    out, seen = [], set()
    for i, c in enumerate(node.findall("coupler")):
        joint, coordinate = c.get("joint"), c.get("coordinate")
        key = f"coupler {joint}" if joint else f"coupler #{i + 1}"
        for attr, name in (("joint", joint), ("coordinate", coordinate)):
            if name not in joints:
                raise UserError(f"{attr}={name!r} is not a joint of the model", file=path, key=key)
        if joint == coordinate or joint in seen:
            raise UserError("a joint coupled to itself or twice", file=path, key=key)
        seen.add(joint)
        try:
            coefficients = tuple(float(x) for x in (c.get("polynomial") or "").split())
        except ValueError:
            raise UserError(f"polynomial={c.get('polynomial')!r} is not a list of numbers", file=path, key=key) from None
        if not coefficients or not all(math.isfinite(x) for x in coefficients):
            raise UserError(f"polynomial={c.get('polynomial')!r}: give at least one finite coefficient", file=path, key=key)
        out.append(Coupler(joint, coordinate, coefficients, c.get("note") or ""))
    coupled = {c.joint for c in out}
    for c in out:
        if c.coordinate in coupled:
            raise UserError(f"coordinate {c.coordinate} is itself coupled (chains of couplers are not supported)",
                            file=path, key=f"coupler {c.joint}")
    return tuple(out)


def fit_polynomial(qs: np.ndarray, values: np.ndarray, tolerance: float, max_degree: int = 9) -> tuple:
    """(coefficients in powers of q, degree, max error) of the lowest-degree least-squares polynomial through
    (qs, values) within ``tolerance`` (else the max_degree one)."""
    for degree in range(1, max_degree + 1):
        p = np.polynomial.Polynomial.fit(qs, values, degree).convert()
        coefficients = np.zeros(degree + 1)
        coefficients[:len(p.coef)] = p.coef
        error = float(np.abs(np.polynomial.polynomial.polyval(qs, coefficients) - values).max())
        if error <= tolerance:
            break
    return tuple(float(c) for c in coefficients), degree, error
