"""An .osim with iid_pin's muscle paths: to tell, in the comparison with Moco, what the model's approximations
(fitted via points instead of wrap objects, the patella fixed on the tibia) change from what the solvers do.

Every muscle of the URDF's ``<opensim>`` map gets the URDF's points as plain PathPoints (no wrap objects,
no conditional or moving points) on the OpenSim body of their link; a point on a link that the URDF fixes on
another but OpenSim moves (``moved``, e.g. the patella) goes onto that other link's body, where the URDF has
it. The rest of the .osim (bodies, joints, the knee's splines) is kept. Needs no opensim (XML only).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from iid_pin.errors import UserError
from iid_pin.model.loading import link_pose_numeric, load_human
from iid_pin.model.opensim_map import read_opensim_map


def our_points(urdf_path, moved: dict) -> dict:
    """{OpenSim muscle name: [(body path, location in the body)]} from the URDF's muscles and map."""
    import pinocchio as pin

    human = load_human(urdf_path)
    mapping = read_opensim_map(urdf_path)
    pose = link_pose_numeric(human.pin_model, human.pin_model.createData(), pin.neutral(human.pin_model))
    bodies = {b.link: b for b in mapping.bodies}
    muscles = {m.name: m.path.rsplit("/", 1)[-1] for m in mapping.muscles}
    out = {}
    for muscle in human.muscles:
        points = []
        for point in muscle.points:
            link, p = point.link, np.asarray(point.position, float)
            if link in moved:              # where the URDF holds it: in the other link's frame
                (r_a, p_a), (r_b, p_b) = pose(link), pose(moved[link])
                p, link = r_b.T @ (r_a @ p + p_a - p_b), moved[link]
            if link not in bodies:
                raise UserError(f"muscle {muscle.name}: link {link!r} has no OpenSim body in the map", file=str(urdf_path))
            body = bodies[link]
            points.append((body.path, mapping.rotation.T @ (p - body.xyz)))
        out[muscles[muscle.name]] = points
    return out


def write_osim_with_our_paths(osim_path, urdf_path, out_path, moved: dict) -> Path:
    """Write ``out_path``: the .osim with the URDF's muscle paths (see the module docstring)."""
    points = our_points(urdf_path, moved)
    tree = ET.parse(osim_path)
    found = set()
    for muscle in tree.getroot().iter():
        name = muscle.get("name")
        path = muscle.find("GeometryPath")
        if name not in points or path is None:
            continue
        found.add(name)
        objects = path.find("PathPointSet/objects")
        for child in list(objects):
            objects.remove(child)
        for i, (body, location) in enumerate(points[name]):
            point = ET.SubElement(objects, "PathPoint", name=f"{name}-iid_pin-{i + 1}")
            ET.SubElement(point, "socket_parent_frame").text = body
            ET.SubElement(point, "location").text = " ".join(f"{v:.17g}" for v in location)
        wraps = path.find("PathWrapSet/objects")
        if wraps is not None:
            for child in list(wraps):
                wraps.remove(child)
    missing = sorted(set(points) - found)
    if missing:
        raise UserError(f"muscles not in the .osim: {', '.join(missing)}", file=str(osim_path))
    target = Path(out_path)
    tree.write(target, encoding="UTF-8", xml_declaration=True)
    return target
