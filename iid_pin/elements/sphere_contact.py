"""Smooth sphere–plane contacts equal to OpenSim's SmoothSphereHalfSpaceForce (iid_pin.model.contacts): a
force that is a smooth function of the state, so stance and swing need no phases and no variables.

Problem file:

```toml
[forces.ground]
element = "sphere_contact"
spheres = ["contactHeel_r", "contactFront_r"]   # of the model's <contacts>; default all of them
stiffness = 1e6                                  # optional: any parameter, for every sphere of the element
[[forces.ground.add]]                            # optional: spheres of the problem's own
name = "ball"
link = "body"
xyz = [0, 0, 0]
radius = 0.05
dissipation = 1.0                                # any parameter (OpenSim's defaults otherwise)
plane_normal = [0, 0, 1]                         # the plane n·p = plane_height, world axes
plane_height = 0.0
```
"""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.base.toml_reader import suggest
from iid_pin.elements.base import PointContribution, PointOutput
from iid_pin.model.contacts import PARAMETERS, POSITIVE, SphereContact, contact_force


def _vector(table, name: str, default=None) -> list:
    value = table.raw(name, default, required=default is None)
    if (not isinstance(value, list) or len(value) != 3
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)
            or not np.all(np.isfinite(value))):
        raise table.error(name, f"must be a vector of three numbers, got {value!r}")
    return [float(x) for x in value]


def _parameters(table) -> dict:
    out = {k: table.number(k, low=0.0) for k in PARAMETERS if table.has(k)}
    for k in POSITIVE:
        if out.get(k) == 0:
            raise table.error(k, "must be > 0")
    return out


def _added(table) -> dict:
    normal = _vector(table, "plane_normal", [0.0, 0.0, 1.0])
    if np.linalg.norm(normal) < 1e-9:
        raise table.error("plane_normal", "must not be zero")
    if table.number("radius", required=True) <= 0:
        raise table.error("radius", "must be > 0")
    out = {"name": table.string("name", required=True), "link": table.string("link", required=True),
           "xyz": _vector(table, "xyz"), "radius": table.number("radius", required=True, low=0.0),
           "plane_normal": normal, "plane_height": table.number("plane_height", 0.0), "parameters": _parameters(table)}
    table.finish()
    return out


@dataclass
class SphereContactElement:
    """No variables: each sphere's force follows from q and v."""

    name: str
    contacts: list            # SphereContact, their links checked against the model
    jacobians: dict           # link -> Function q -> 6 x nv (world axes, link origin)
    kind: str = "contact"

    @staticmethod
    def read(table) -> dict:
        """The element's settings from its problem-file table (checked strictly)."""
        spheres = table.raw("spheres")
        if spheres is not None:
            spheres = table.string_list("spheres")
        return {"spheres": spheres, "parameters": _parameters(table),
                "add": [_added(t) for t in table.tables("add")]}

    @classmethod
    def build(cls, name, settings, model, key):
        known = {c.name: c for c in getattr(model, "contacts", ())}
        chosen = list(known) if settings["spheres"] is None else settings["spheres"]
        for i, s in enumerate(chosen):
            if s not in known:
                have = f"the model's: {', '.join(known)}" if known else "the model has no <contacts>"
                raise UserError(f"unknown contact sphere {s!r}{suggest(s, known)}; {have}",
                                file=model.problem_file, key=f"{key}.spheres[{i}]")
        contacts = [known[s] for s in chosen]
        for i, a in enumerate(settings["add"]):
            model.check_frame(a["link"], f"{key}.add[{i}].link")
            if any(a["name"] == c.name for c in contacts):
                raise UserError(f"contact sphere {a['name']!r} is already in this element", file=model.problem_file,
                                key=f"{key}.add[{i}].name")
            normal = np.asarray(a["plane_normal"]) / np.linalg.norm(a["plane_normal"])
            contacts.append(SphereContact(a["name"], a["link"], tuple(a["xyz"]), a["radius"],
                                          {**PARAMETERS, **a["parameters"]}, tuple(normal), a["plane_height"]))
        if not contacts:
            raise UserError("no contact spheres: the model has no <contacts> and [[...add]] gives none",
                            file=model.problem_file, key=key)
        contacts = [c.with_parameters(**settings["parameters"]) for c in contacts]
        q = ca.SX.sym("q", model.sym.nq)
        jacobians = {link: ca.Function(f"jacobian_{name}_{link}", [q], [model.sym.frame_jacobian(q, link)])
                     for link in dict.fromkeys(c.link for c in contacts)}
        return cls(name, contacts, jacobians)

    def variables(self) -> list:
        return []

    def guess_from(self, outputs: dict) -> dict:
        return {}

    def point(self, inputs, u: dict) -> PointContribution:
        tau = ca.SX(inputs.v.shape[0], 1)
        forces, points, depths = [], [], []
        for c in self.contacts:
            R, origin = inputs.link_pose(c.link)
            jac = self.jacobians[c.link](inputs.q)
            twist = jac @ inputs.v
            centre = origin + R @ ca.DM(c.xyz)
            force, point, depth = contact_force(
                c, centre, lambda p, o=origin, tw=twist: tw[0:3] + ca.cross(tw[3:6], p - o))
            tau = tau + jac.T @ ca.vertcat(force, ca.cross(point - origin, force))
            forces.append(force)
            points.append(point)
            depths.append(depth)
        names = [c.name for c in self.contacts]
        n = len(names)
        outputs = [
            PointOutput(f"{self.name}_force", ca.vec(ca.horzcat(*forces)), "N", ["xyz", "sphere"], (3, n), names,
                        "contact force on each sphere, world frame"),
            PointOutput(f"{self.name}_point", ca.vec(ca.horzcat(*points)), "m", ["xyz", "sphere"], (3, n), names,
                        "contact point of each sphere (midway into the overlap), world frame"),
            PointOutput(f"{self.name}_penetration", ca.vertcat(*depths), "m", ["sphere"], (n,), names,
                        "penetration of each sphere into its plane (< 0: above it)"),
        ]
        return PointContribution(tau, [], outputs)
