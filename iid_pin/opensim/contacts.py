"""An OpenSim model's SmoothSphereHalfSpaceForce contacts as our SphereContact (iid_pin.model.contacts), in our
axes: the sphere's centre C · location in its body's link, the half-space's outward normal and height in the
world (the half-space's solid is on the +x side of its frame in OpenSim, so the outward normal is −x).

Supported: a sphere on a body and a half-space on ground (each ContactGeometry directly on the frame, with its
own location and orientation). Others are left out with a note, as is a property that OpenSim itself ignores
(``derivative_smoothing``, OpenSim 4.0's name of ``constant_contact_force``).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.model.contacts import PARAMETERS, SphereContact
from iid_pin.opensim.joints import C
from iid_pin.opensim.kinematics import xyz_body_fixed
from iid_pin.opensim.reader import OsimModel, socket_name, vec


def _geometry(model: ET.Element) -> dict:
    """{path: element} of the ContactGeometry objects (/contactgeometryset/NAME, or /NAME under components)."""
    out = {}
    for e in model.findall("ContactGeometrySet/objects/*"):
        out[f"/contactgeometryset/{e.get('name')}"] = e
    for e in model.findall("components/*"):
        if e.tag.startswith("Contact"):
            out[f"/{e.get('name')}"] = e
    return out


def _number(node: ET.Element, tag: str, default: float, path: str, key: str) -> float:
    text = node.findtext(tag)
    if text is None or not text.strip():
        return default
    try:
        return float(text)
    except ValueError:
        raise UserError(f"<{tag}> {text!r} is not a number", file=path, key=key) from None


def _placement(e: ET.Element, path: str, key: str) -> tuple:
    location = e.findtext("location")
    orientation = e.findtext("orientation")
    return (vec(location, key, path) if location else np.zeros(3),
            xyz_body_fixed(vec(orientation, key, path)) if orientation else np.eye(3))


def osim_contacts(osim: OsimModel) -> tuple[tuple, list, list]:
    """(SphereContact per supported SmoothSphereHalfSpaceForce, approximations (subject, text), left out (text))."""
    path = osim.path
    model = ET.parse(path).getroot().find("Model")
    geometry = _geometry(model)
    forces = [(e, "/forceset") for e in model.findall("ForceSet/objects/SmoothSphereHalfSpaceForce")]
    forces += [(e, "") for e in model.findall("components/SmoothSphereHalfSpaceForce")]
    contacts, notes, left_out = [], [], []
    for e, prefix in forces:
        name = e.get("name")
        key = f"force {name}"
        sphere, half_space = (geometry.get(e.findtext(s, "").strip()) for s in ("socket_sphere", "socket_half_space"))
        if sphere is None or half_space is None or sphere.tag != "ContactSphere" or half_space.tag != "ContactHalfSpace":
            raise UserError("its socket_sphere / socket_half_space do not name a ContactSphere / ContactHalfSpace",
                            file=path, key=key)
        body, ground = socket_name(sphere.findtext("socket_frame")), socket_name(half_space.findtext("socket_frame"))
        if body not in osim.bodies or ground != "ground":
            left_out.append(f"{prefix}/{name}: SmoothSphereHalfSpaceForce with its sphere on {body} and its half-space "
                            f"on {ground}: only a sphere on a body against a half-space on ground is imported")
            continue
        centre, _ = _placement(sphere, path, f"{key} sphere")
        origin, rotation = _placement(half_space, path, f"{key} half-space")
        normal = -C @ rotation[:, 0]
        parameters = {k: _number(e, k, default, path, key) for k, default in PARAMETERS.items()}
        old = _number(e, "derivative_smoothing", parameters["constant_contact_force"], path, key)
        if old != parameters["constant_contact_force"]:
            notes.append((f"contact {name}", f"derivative_smoothing {old:g} ignored, as OpenSim does: "
                                             f"constant_contact_force {parameters['constant_contact_force']:g}"))
        radius = _number(sphere, "radius", float("nan"), path, f"{key} sphere")
        if not radius > 0:
            raise UserError(f"the sphere's radius must be > 0, got {radius:g}", file=path, key=f"{key} sphere")
        contacts.append(SphereContact(name, body, tuple(float(x) for x in C @ centre), radius, parameters,
                                      tuple(float(x) for x in normal), float(normal @ (C @ origin)),
                                      f"{os.path.basename(path)} {prefix}/{name}"))
    return tuple(contacts), notes, left_out
