"""Smooth sphere–plane contacts: the model's ``<contacts>`` (an iid_pin extension of the URDF, ignored by URDF
parsers) and the force law of OpenSim's ``SmoothSphereHalfSpaceForce`` (Simbody's, by Falisse and Serrancolí).

```xml
<contacts>
  <sphere name="contactHeel_r" link="calcn_r" xyz="0.0313 0 0.0104" radius="0.035" plane_normal="0 0 1"
          plane_height="0" stiffness="3067776" dissipation="2" static_friction="0.8" .../>
</contacts>
```

A sphere of ``radius`` with its centre at ``xyz`` in ``link``'s frame against the half-space
n·p <= plane_height (n = ``plane_normal``, the outward normal, world axes). Parameters carry OpenSim's names
and defaults (PARAMETERS); any left out takes the default.

The force law, with δ the penetration, v_n its rate (the sphere's contact point moving into the plane) and
v_t the tangential slip velocity of that point:

  k = ½ E^(2/3);  F_h = 4/3 k √(R k) (δ² + c_f)^(3/4) · ½(1 + tanh(b_d δ))
  F_hc = F_h (1 + 3/2 c v_n) · ½(1 + tanh(b_v (v_n + 2/(3c))))          (c = dissipation)
  v_s = √(|v_t|² + c_f),  r = v_s / v_tr
  F_f = F_hc (min(r, 1) (μ_d + 2(μ_s − μ_d)/(1 + r²)) + μ_v v_s)
  force on the sphere = F_hc n − F_f v_t / v_s

applied at the point midway into the overlap, c − (R − δ/2) n (c the sphere's centre).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from xml.sax.saxutils import quoteattr

import casadi as ca
import numpy as np

from iid_pin.base.errors import UserError

#: OpenSim's property names and its defaults (OpenSim 4.x SmoothSphereHalfSpaceForce).
PARAMETERS = {
    "stiffness": 1.0,
    "dissipation": 0.0,
    "static_friction": 0.0,
    "dynamic_friction": 0.0,
    "viscous_friction": 0.0,
    "transition_velocity": 0.01,
    "constant_contact_force": 1e-5,
    "hertz_smoothing": 300.0,
    "hunt_crossley_smoothing": 50.0,
}
POSITIVE = ("stiffness", "transition_velocity", "constant_contact_force")


@dataclass(frozen=True)
class SphereContact:
    """One sphere against the plane n·p = plane_height (world axes, n the outward normal)."""

    name: str
    link: str
    xyz: tuple
    radius: float
    parameters: dict = field(default_factory=lambda: dict(PARAMETERS))
    plane_normal: tuple = (0.0, 0.0, 1.0)
    plane_height: float = 0.0
    source: str = ""

    def with_parameters(self, **changes) -> "SphereContact":
        return replace(self, parameters={**self.parameters, **changes})

    def scaled(self, length: float) -> "SphereContact":
        """Centre and radius times ``length`` (a subject scaled geometrically)."""
        return replace(self, xyz=tuple(length * x for x in self.xyz), radius=length * self.radius)


def _tanh_step(x):
    return 0.5 + 0.5 * ca.tanh(x)


def normal_force(p: dict, radius: float, penetration, rate):
    """F_hc (N, >= 0 up to the smoothing): the smoothed Hertz force with Hunt–Crossley damping; ``rate``: dδ/dt."""
    k = 0.5 * p["stiffness"] ** (2.0 / 3.0)
    hertz = (4.0 / 3.0) * k * np.sqrt(radius * k) * (penetration**2 + p["constant_contact_force"]) ** 0.75
    hertz = hertz * _tanh_step(p["hertz_smoothing"] * penetration)
    c = p["dissipation"]
    damped = hertz * (1.0 + 1.5 * c * rate)
    # with c = 0 the switch sits at v_n = -inf: always on
    return damped if c == 0 else damped * _tanh_step(p["hunt_crossley_smoothing"] * (rate + 2.0 / (3.0 * c)))


def friction_coefficient(p: dict, slip_speed):
    """F_f / F_hc at the (smoothed) slip speed v_s."""
    ratio = slip_speed / p["transition_velocity"]
    mu_s, mu_d = p["static_friction"], p["dynamic_friction"]
    return (ca.fmin(ratio, 1.0) * (mu_d + 2.0 * (mu_s - mu_d) / (1.0 + ratio**2))
            + p["viscous_friction"] * slip_speed)


def contact_force(contact: SphereContact, centre, point_velocity):
    """(force on the sphere (3), contact point (3), penetration) for the sphere's centre in the world and the
    velocity of the sphere's body at the contact point (a callable point -> velocity, CasADi or numpy)."""
    n = ca.DM(contact.plane_normal)
    penetration = contact.radius - (ca.dot(n, centre) - contact.plane_height)
    point = centre - (contact.radius - 0.5 * penetration) * n
    v = point_velocity(point)
    rate = -ca.dot(v, n)
    tangential = v + rate * n
    p = contact.parameters
    slip = ca.sqrt(ca.sumsqr(tangential) + p["constant_contact_force"])
    fn = normal_force(p, contact.radius, penetration, rate)
    force = fn * n - fn * friction_coefficient(p, slip) * tangential / slip
    return force, point, penetration


# -- the URDF's <contacts> -----------------------------------------------------------------------------------

def _floats(text: str | None, n: int, path: str, key: str) -> tuple:
    try:
        values = tuple(float(x) for x in (text or "").split())
    except ValueError:
        values = ()
    if len(values) != n or not all(np.isfinite(values)):
        raise UserError(f"expected {n} finite numbers, got {text!r}", file=path, key=key)
    return values


def load_contacts(root: ET.Element, path: str, links) -> tuple:
    """The ``<contacts>`` of a parsed URDF: SphereContact per ``<sphere>``; UserError naming file and
    ``contact <name>.<attribute>`` for an unknown link, a missing or bad number, a duplicate name."""
    node = root.find("contacts")
    if node is None:
        return ()
    out, seen = [], set()
    for i, s in enumerate(node.findall("sphere")):
        name = s.get("name")
        key = f"contact {name}" if name else f"contact #{i + 1}"
        if not name or name in seen:
            raise UserError("a contact sphere needs a name of its own", file=path, key=key)
        seen.add(name)
        link = s.get("link")
        if link not in links:
            raise UserError(f"link {link!r} is not in the model", file=path, key=f"{key}.link")
        radius = _floats(s.get("radius"), 1, path, f"{key}.radius")[0]
        if radius <= 0:
            raise UserError(f"radius must be > 0, got {radius:g}", file=path, key=f"{key}.radius")
        normal = np.array(_floats(s.get("plane_normal", "0 0 1"), 3, path, f"{key}.plane_normal"))
        if np.linalg.norm(normal) < 1e-9:
            raise UserError("plane_normal must not be zero", file=path, key=f"{key}.plane_normal")
        parameters = dict(PARAMETERS)
        for prop in PARAMETERS:
            if s.get(prop) is not None:
                parameters[prop] = _floats(s.get(prop), 1, path, f"{key}.{prop}")[0]
        bad = [k for k in PARAMETERS if parameters[k] < 0 or (k in POSITIVE and parameters[k] == 0)]
        if bad:
            raise UserError(f"must be {'> 0' if bad[0] in POSITIVE else '>= 0'}, got {parameters[bad[0]]:g}",
                            file=path, key=f"{key}.{bad[0]}")
        out.append(SphereContact(name, link, _floats(s.get("xyz"), 3, path, f"{key}.xyz"), radius, parameters,
                                 tuple(normal / np.linalg.norm(normal)),
                                 _floats(s.get("plane_height", "0"), 1, path, f"{key}.plane_height")[0],
                                 s.get("source", "")))
    return tuple(out)


def _number(x: float) -> str:
    return repr(float(x)) if x != int(x) or abs(x) >= 1e15 else str(int(x))


def contact_lines(contacts, indent: str = "  ") -> list:
    """The ``<contacts>`` element (lines) of ``contacts``; nothing when there are none."""
    if not contacts:
        return []
    out = [f"{indent}<!-- Contact spheres (iid_pin extension, ignored by URDF parsers): SI units; xyz in the link "
           "frame, the plane in world axes; OpenSim's SmoothSphereHalfSpaceForce parameters. -->",
           f"{indent}<contacts>"]
    for c in contacts:
        attrs = [f'name="{c.name}"', f'link="{c.link}"', f'xyz="{" ".join(_number(x) for x in c.xyz)}"',
                 f'radius="{_number(c.radius)}"', f'plane_normal="{" ".join(_number(x) for x in c.plane_normal)}"',
                 f'plane_height="{_number(c.plane_height)}"']
        attrs += [f'{k}="{_number(c.parameters[k])}"' for k in PARAMETERS]
        attrs += [f"source={quoteattr(c.source)}"] if c.source else []
        out.append(f"{indent}  <sphere {' '.join(attrs)}/>")
    out.append(f"{indent}</contacts>")
    return out
