"""An .osim made like iid_pin's model: to tell, in the comparison with Moco, what the model's approximations
(fitted via points instead of wrap objects, the patella fixed on the tibia, the knee's pin centre) change
from what the solvers do.

Every muscle of the URDF's ``<opensim>`` map gets the URDF's points as plain PathPoints (no wrap objects,
no conditional or moving points) on the OpenSim body of their link; a point on a link that the URDF fixes on
another but OpenSim moves (``moved``, e.g. the patella) goes onto that other link's body, where the URDF has
it. Optionally (``joints``) a one-coordinate CustomJoint's translations become splines of its coordinate that
give the child body the URDF's pose in the parent's (our pin centre). The rest of the .osim is kept. Needs no
opensim (XML only).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.model.loading import link_pose_numeric, load_human
from iid_pin.opensim.mapping import read_opensim_map


def hosted(urdf_path, link: str) -> dict:
    """{link: its parent} if the URDF fixes ``link`` on its parent (a coupled body of the pin-knee import: the
    patella on the tibia), else {} (the link on joints of its own, --coupled-translations joints)."""
    import xml.etree.ElementTree as ET

    for joint in ET.parse(urdf_path).getroot().findall("joint"):
        if joint.find("child").get("link") == link:
            return {link: joint.find("parent").get("link")} if joint.get("type") == "fixed" else {}
    return {}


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


def our_translations(osim_path, urdf_path, joint_name: str, knots: np.ndarray) -> np.ndarray:
    """(knots, 3) translations in the joint's parent frame F that, with the joint's own rotation, give the
    child body the URDF's pose in the parent body at each value of the joint's coordinate."""
    import pinocchio as pin

    from iid_pin.opensim.reader import parse_osim
    from iid_pin.opensim.kinematics import child_frame, inverse, joint_motion, parent_frame, transform

    model = parse_osim(osim_path)
    joint = model.joints[joint_name]
    coordinate = joint.coordinates[0].name
    mapping = read_opensim_map(urdf_path)
    links = {b.path.rsplit("/", 1)[-1]: b.link for b in mapping.bodies}
    human = load_human(urdf_path)
    names = human.joint_names()
    c = mapping.rotation
    out = []
    for value in knots:
        q = pin.neutral(human.pin_model)
        q[names.index(coordinate)] = value
        pose = link_pose_numeric(human.pin_model, human.pin_model.createData(), q)
        g = {}
        for body in (joint.parent, joint.child):
            r, p = pose(links[body])
            g[body] = transform(c.T @ r @ c, c.T @ p)
        wanted = inverse(parent_frame(joint)) @ inverse(g[joint.parent]) @ g[joint.child] @ child_frame(joint)
        own = joint_motion(joint, {coordinate: value})
        if np.abs(wanted[:3, :3] - own[:3, :3]).max() > 1e-9:
            raise UserError(f"joint {joint_name}: the URDF's rotation is not OpenSim's", file=str(urdf_path))
        out.append(wanted[:3, 3])
    return np.array(out)


def _set_translations(joint_node: ET.Element, coordinate: str, knots: np.ndarray, translations: np.ndarray) -> None:
    """The CustomJoint's translation axes as SimmSplines of ``coordinate`` through ``translations`` (in F)."""
    for axis_node in joint_node.iter("TransformAxis"):
        if not axis_node.get("name", "").startswith("translation"):
            continue
        axis = np.array([float(v) for v in axis_node.find("axis").text.split()])
        for child in list(axis_node):
            if child.tag not in ("axis", "coordinates"):
                axis_node.remove(child)
        axis_node.find("coordinates").text = coordinate
        spline = ET.SubElement(axis_node, "SimmSpline", name="function")
        ET.SubElement(spline, "x").text = " ".join(f"{v:.17g}" for v in knots)
        ET.SubElement(spline, "y").text = " ".join(f"{v:.17g}" for v in translations @ (axis / np.linalg.norm(axis)))


def write_osim_with_our_paths(osim_path, urdf_path, out_path, moved: dict, joints: tuple = ()) -> Path:
    """Write ``out_path``: the .osim with the URDF's muscle paths and, for ``joints``, its joint kinematics
    (see the module docstring)."""
    points = our_points(urdf_path, moved)
    tree = ET.parse(osim_path)
    for joint_name in joints:
        node = next((n for n in tree.getroot().iter("CustomJoint") if n.get("name") == joint_name), None)
        if node is None:
            raise UserError(f"no CustomJoint {joint_name!r}", file=str(osim_path))
        coordinate = node.find("coordinates/Coordinate").get("name")
        low, high = (float(v) for v in node.find("coordinates/Coordinate/range").text.split())
        knots = np.linspace(low - 0.05, high + 0.05, 61)
        _set_translations(node, coordinate, knots, our_translations(osim_path, urdf_path, joint_name, knots))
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
