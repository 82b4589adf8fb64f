"""A result's contact forces as OpenSim external loads: a ``.mot`` table and the ExternalLoads ``.xml``.

Each contact acts on the link of its frame (named in the problem file). Its load goes to the OpenSim
bodies on that link with a ``load_share`` (the lumped feet: half on calcn_r, half on calcn_l), in ground
axes: force ``<id>_force_vx, vy, vz`` (N, on the body), point ``<id>_force_px, py, pz`` (m) and torque
``<id>_torque_x, y, z`` (N m, about the point), ``<id> = <contact>_<body>``. The point is the centre of
pressure (the contact frame origin where the result has none, e.g. in flight), moved by the body's
offset from the share-weighted centre of the sharing bodies (the right foot's half sits under the right
foot), so that the loads add up to the result's force and moment exactly.
"""

from __future__ import annotations

from xml.sax.saxutils import escape

import numpy as np

from iid_pin.export.motion import Motion, link_kinematics
from iid_pin.export.opensim_states import Columns
from iid_pin.opensim.mapping import OpenSimMap
from iid_pin.result import Result


def loads_columns(result: Result, motion: Motion, osim: OpenSimMap, frames: dict) -> tuple[Columns, list]:
    """(columns of the .mot table, [(identifier, body name)] of the external forces)."""
    cols, forces = Columns(), []
    rot_c = osim.rotation
    model = motion.model
    contacts = result.forces.contacts
    for i, name in enumerate(contacts.names):
        fid = motion.frame(frames[name])
        joint = model.frames[fid].parentJoint
        bodies = [b for b in osim.bodies if b.load_share > 0
                  and model.frames[motion.link_frame(b.link)].parentJoint == joint]
        if not bodies:
            cols.notes.append(f"contact {name!r}: no OpenSim body on its link carries loads (not exported)")
            continue
        _, origin, _, _ = link_kinematics(motion, fid)
        force, moment, cop = (x[:, i] for x in (contacts.force, contacts.moment, contacts.cop))
        point = np.where(np.all(np.isfinite(cop), axis=1)[:, None], cop, origin)
        torque = moment + np.cross(origin - point, force)
        shares = np.array([b.load_share for b in bodies]) / sum(b.load_share for b in bodies)
        places = []
        for b in bodies:
            r, p, _, _ = link_kinematics(motion, motion.link_frame(b.link))
            places.append(p + np.einsum("nij,j->ni", r, b.xyz))
        centre = sum(s * x for s, x in zip(shares, places))
        for b, s, place in zip(bodies, shares, places):
            ident = f"{name}_{b.name}"
            for label, vec in ((f"{ident}_force_v", s * force), (f"{ident}_force_p", point + place - centre),
                               (f"{ident}_torque_", s * torque)):
                ground = vec @ rot_c
                for k, axis in enumerate("xyz"):
                    cols.add(f"{label}{axis}", ground[:, k])
            forces.append((ident, b.name))
    return cols, forces


def external_loads_xml(name: str, datafile: str, forces: list) -> str:
    """ExternalLoads XML naming ``datafile`` (the .mot, beside the .xml) and one ExternalForce per load."""
    out = ['<?xml version="1.0" encoding="UTF-8" ?>', '<OpenSimDocument Version="40000">',
           f'\t<ExternalLoads name="{escape(name)}">', "\t\t<objects>"]
    for ident, body in forces:
        out += [f'\t\t\t<ExternalForce name="{escape(ident)}">',
                f"\t\t\t\t<applied_to_body>{escape(body)}</applied_to_body>",
                "\t\t\t\t<force_expressed_in_body>ground</force_expressed_in_body>",
                "\t\t\t\t<point_expressed_in_body>ground</point_expressed_in_body>",
                f"\t\t\t\t<force_identifier>{escape(ident)}_force_v</force_identifier>",
                f"\t\t\t\t<point_identifier>{escape(ident)}_force_p</point_identifier>",
                f"\t\t\t\t<torque_identifier>{escape(ident)}_torque_</torque_identifier>",
                f"\t\t\t\t<data_source_name>{escape(datafile)}</data_source_name>",
                "\t\t\t</ExternalForce>"]
    out += ["\t\t</objects>", "\t\t<groups />", f"\t\t<datafile>{escape(datafile)}</datafile>",
            "\t</ExternalLoads>", "</OpenSimDocument>", ""]
    return "\n".join(out)
