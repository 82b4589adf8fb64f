"""Convert an OpenSim model (.osim) into our URDF with its muscles (``iid-pin import-osim``).

Bodies become links (mass, centre of mass and inertia of the .osim, axes turned by ``C``: see
iid_pin.opensim.joints), joints become one URDF joint per coordinate (named after the coordinate, its
range as limits), muscles of the supported OpenSim classes become ``<muscle>`` elements with their
parameters and a path of fixed points (iid_pin.opensim.paths). Everything approximated is listed in
``ImportedModel.approximations`` and as comments in the URDF. The URDF also gets the ``<opensim>`` map
(iid_pin.opensim.mapping) so that results export back to the same .osim.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.model.contacts import contact_lines
from iid_pin.model.couplers import complete_posture, coupler_lines
from iid_pin.model.muscles import Muscle
from iid_pin.opensim.contacts import osim_contacts
from iid_pin.opensim.reader import OsimModel, OsimMuscle, parse_osim
from iid_pin.opensim.mapping import MappedActuator, MappedBody, MappedCoordinate, MappedMuscle, OpenSimMap, opensim_map_lines
from iid_pin.opensim.joints import (C, COUPLED_MODES, SUPPORTED, coupled_attachment, coupled_body_elements,
                                       coupled_range, dependent_coordinates, is_coupled, joint_elements, to_ours,
                                       urdf_chain)
from iid_pin.opensim.paths import (ExactPaths, approximate_path, muscle_sampling, rule_path, urdf_link_poses,
                                     wrap_vias)
from iid_pin.model.urdf_tree import TreeJoint, TreeLink, comment, numbers, tree_lines, urdf_document

# OpenSim muscle class -> {our Muscle field: (property in the .osim, OpenSim 4.6's default for the class)}
MUSCLE_PROPERTIES = {
    "DeGrooteFregly2016Muscle": {
        "active_force_width_scale": ("active_force_width_scale", 1.0),
        "tendon_strain": ("tendon_strain_at_one_norm_force", 0.049),
        "passive_fiber_strain": ("passive_fiber_strain_at_one_norm_force", 0.6),
        "fiber_damping": ("fiber_damping", 0.0),
        "activation_time_constant": ("activation_time_constant", 0.015),
        "deactivation_time_constant": ("deactivation_time_constant", 0.060),
        "ignore_passive_fiber_force": ("ignore_passive_fiber_force", False),
    },
    "Millard2012EquilibriumMuscle": {
        "tendon_strain": ("TendonForceLengthCurve/strain_at_one_norm_force", 0.049),
        "passive_fiber_strain": ("FiberForceLengthCurve/strain_at_one_norm_force", 0.7),
        "fiber_damping": ("fiber_damping", 0.1),
        "activation_time_constant": ("activation_time_constant", 0.01),
        "deactivation_time_constant": ("deactivation_time_constant", 0.04),
    },
    "Thelen2003Muscle": {
        "tendon_strain": ("FmaxTendonStrain", 0.04),
        "passive_fiber_strain": ("FmaxMuscleStrain", 0.6),
        "activation_time_constant": ("activation_time_constant", 0.015),
        "deactivation_time_constant": ("deactivation_time_constant", 0.05),
    },
}
# what of each class has no counterpart in our muscle model (DeGroote-Fregly curves, rigid or DeGroote tendon)
NOT_KEPT = {
    "Millard2012EquilibriumMuscle": "its curve shapes (ActiveForceLengthCurve, ForceVelocityCurve, the curves' other "
                                    "parameters) are not kept: iid_pin uses the DeGroote-Fregly 2016 curves",
    "Thelen2003Muscle": "its curve shapes (KshapeActive, KshapePassive, Af, Flen) are not kept: iid_pin uses the "
                        "DeGroote-Fregly 2016 curves",
}
DEFAULT_MAX_CONTRACTION_VELOCITY = 10.0   # OpenSim 4.6, all three classes
FIT_DIGITS = 12     # significant digits of the tree the path fits run on (see import_osim)


@dataclass(frozen=True)
class ImportedModel:
    """What ``import_osim`` makes of a .osim: the tree, the muscles, what was approximated (subject, text)
    and what was left out (text)."""

    name: str
    source: str
    links: tuple
    joints: tuple
    muscles: tuple
    approximations: tuple
    left_out: tuple
    opensim: OpenSimMap
    couplers: tuple = ()     # iid_pin.model.couplers.Coupler: coupled translations kept as joints
    contacts: tuple = ()     # iid_pin.model.contacts.SphereContact: the SmoothSphereHalfSpaceForces

    @property
    def dofs(self) -> list:
        return [j.name for j in self.joints if j.kind != "fixed"]

    def link(self, name: str) -> TreeLink:
        for link in self.links:
            if link.name == name:
                return link
        raise KeyError(name)

    def muscle(self, name: str) -> Muscle:
        for m in self.muscles:
            if m.name == name:
                return m
        raise KeyError(name)


def _bool(text: str, where: str, path: str) -> bool:
    if text not in ("true", "false"):
        raise UserError(f"expected true or false, got {text!r}", file=path, key=where)
    return text == "true"


def muscle_parameters(om: OsimMuscle, path: str) -> dict:
    """Our Muscle fields from an OpenSim muscle of a supported class (its defaults where the file has none)."""
    where = f"muscle {om.name}"
    out = {"max_isometric_force": om.max_isometric_force, "optimal_fiber_length": om.optimal_fiber_length,
           "tendon_slack_length": om.tendon_slack_length, "pennation_angle": om.pennation_angle,
           "max_contraction_velocity": (DEFAULT_MAX_CONTRACTION_VELOCITY if om.max_contraction_velocity is None
                                        else om.max_contraction_velocity),
           "opensim_type": om.type}
    for ours, (prop, default) in MUSCLE_PROPERTIES[om.type].items():
        text = om.properties.get(prop)
        if text is None:
            out[ours] = default
        elif isinstance(default, bool):
            out[ours] = _bool(text, where, path)
        else:
            try:
                out[ours] = float(text)
            except ValueError:
                raise UserError(f"<{prop}> {text!r} is not a number", file=path, key=where) from None
    return out


def _tree(model: OsimModel, dependent: dict, coupled_translations: str = "pin",
          coupled_bodies: str = "fixed") -> tuple[list, list, list, set, list]:
    """(links, joints, approximations, bodies without a joint of their own, couplers) of the model's tree."""
    for j in model.joints.values():
        if j.type not in SUPPORTED:
            raise UserError(f"joint type {j.type} is not supported ({', '.join(SUPPORTED)})", file=model.path,
                            key=f"joint {j.name}")
    ranges = {c.name: (c.lower, c.upper) for j in model.joints.values() for c in j.coordinates}
    used = {"ground", *model.bodies, *ranges}
    links = [TreeLink("ground", note=f"OpenSim ground of {os.path.basename(model.path)}, turned so that z is up")]
    for b in model.bodies.values():
        links.append(TreeLink(b.name, b.mass, C @ b.com, C @ b.inertia @ C.T, note=f"OpenSim body {b.name}"))
    joints, approximations, couplers = [], [], []
    coupled = {j.child for j in model.joints.values() if is_coupled(j, dependent)}
    kept = coupled if coupled_bodies == "joints" else set()     # coupled bodies on joints of their own
    for j in model.joints.values():
        if j.child in coupled - kept:
            continue
        if j.child in kept:
            elements, notes, new_couplers = coupled_body_elements(model, j, ranges)
        else:
            elements, notes, new_couplers = joint_elements(j, ranges, coupled_translations)
        for c in new_couplers:
            if c.joint in used:
                raise UserError(f"the coupled translation's joint name {c.joint} is taken", file=model.path,
                                key=f"joint {j.name}")
            used.add(c.joint)
            ranges[c.joint] = coupled_range(c, *ranges[c.coordinate])
        couplers += new_couplers
        new_links, new_joints = urdf_chain(j, elements, ranges, used)
        links += new_links
        joints += new_joints
        approximations += [(f"joint {j.name}", n) for n in notes]
    coupled = coupled - kept
    for j in model.joints.values():
        if j.child not in coupled:
            continue
        points = [p.location for m in model.muscles.values() for p in m.points if p.body == j.child]
        host, x_hb, note = coupled_attachment(model, j, points, dependent, coupled - {j.child})
        joints.append(TreeJoint.from_pose(j.name, "fixed", host, j.child, to_ours(x_hb), note=note))
        approximations.append((f"body {j.child}", note))
    return links, joints, approximations, coupled, couplers


def _opensim_map(model: OsimModel, joints: list, muscles: list, dependent: dict) -> OpenSimMap:
    """Every body on its own link (origin at the link's), every URDF joint of an OpenSim coordinate = it (coupled
    translations have none: OpenSim computes them); dependent coordinates of linear couplers as scale * q +
    offset of their independent coordinate."""
    coordinate_path = {c.name: j.coordinate_path(c.name) for j in model.joints.values() for c in j.coordinates}
    dofs = {j.name for j in joints if j.kind != "fixed"}
    coords = [MappedCoordinate(j.name, coordinate_path[j.name]) for j in joints
              if j.kind != "fixed" and j.name in coordinate_path]
    for cpl in model.couplers.values():
        f = cpl.function
        if f.kind == "linear" and cpl.independent[0] in dofs:
            coords.append(MappedCoordinate(cpl.independent[0], coordinate_path[cpl.dependent],
                                           f.scale * f.coefficients[0], f.scale * f.coefficients[1]))
    bodies = [MappedBody(b.path, b.name, np.zeros(3), 1.0) for b in model.bodies.values()]
    mapped = [MappedMuscle(m.name, model.muscles[m.name].path, model.muscles[m.name].type) for m in muscles]
    actuators = [MappedActuator(a.path, a.coordinate, a.optimal_force) for a in model.actuators.values()
                 if a.coordinate in dofs]
    return OpenSimMap(model.name, os.path.basename(model.path), C.copy(), 1.0, None, tuple(bodies), tuple(coords),
                      tuple(mapped), tuple(actuators))


def _opensim_targets(model: OsimModel, muscles: list, dependent: dict) -> dict:
    """{muscle name: OpenSim's lengths at its muscle_sampling postures} for the muscles with wrap objects."""
    from iid_pin.opensim.check import opensim_available, sampled_opensim_lengths

    wrapped = [m for m in muscles if m.wrap_objects]
    if not wrapped:
        return {}
    if not opensim_available():
        raise UserError("fitting wrap objects needs OpenSim's lengths: install the opensim package (pip install opensim)")
    return sampled_opensim_lengths(model, {m.name: muscle_sampling(model, m, dependent) for m in wrapped})[0]


def import_osim(path: str | Path, skip_unknown: bool = False, fit_wraps: bool = False, only=None,
                rules: dict | None = None, coupled_translations: str = "pin", coupled_bodies: str = "fixed",
                fit_weight=None) -> ImportedModel:
    """Read ``path`` and convert it (see the module docstring). A muscle of another class than
    MUSCLE_PROPERTIES' is a UserError naming it, or, with ``skip_unknown``, left out and listed. ``fit_wraps``:
    replace each wrap object by a via point fitted to OpenSim's own lengths (needs ``opensim``), else ignore
    wrap objects (straight segments). ``only``: the names of the muscles to import (default all); ``rules``:
    {muscle: {point: rule}} explicit path rules (iid_pin.opensim.paths.rule_path) instead of the fits.
    ``coupled_translations``: "pin" (a CustomJoint's translations that follow its rotation replaced by the
    best-fit pin) or "joints" (kept as prismatic joints with couplers, iid_pin.opensim.joints).
    ``coupled_bodies``: "fixed" (a body moved only by dependent coordinates, the patella, fixed on the body
    it moves least against) or "joints" (on a chain of coupled joints, iid_pin.opensim.joints).
    ``fit_weight(posture, crossed coordinates) -> weight``: the postures' weights in the path fits (default uniform)."""
    if coupled_translations not in COUPLED_MODES:
        raise UserError(f"coupled translations {coupled_translations!r}: choose {' or '.join(COUPLED_MODES)}",
                        key="--coupled-translations")
    if coupled_bodies not in ("fixed", "joints"):
        raise UserError(f"coupled bodies {coupled_bodies!r}: choose fixed or joints", key="--coupled-bodies")
    model = parse_osim(path)
    rules = rules or {}
    dependent = dependent_coordinates(model)
    links, joints, approximations, coupled, couplers = _tree(model, dependent, coupled_translations, coupled_bodies)
    left_out = []
    g = model.gravity
    if np.linalg.norm(g) > 0 and not np.allclose(g / np.linalg.norm(g), (0.0, -1.0, 0.0)):
        approximations.append(("gravity", f"OpenSim's gravity {numbers(g)} is not along -y: the URDF assumes it is"))
    supported = []
    for om in model.muscles.values():
        if only is not None and om.name not in only:
            continue
        if om.type in MUSCLE_PROPERTIES:
            supported.append(om)
        elif skip_unknown:
            left_out.append(f"muscle {om.name}: class {om.type} is not supported (--skip-unknown)")
        else:
            raise UserError(f"muscle class {om.type} is not supported ({', '.join(MUSCLE_PROPERTIES)}); "
                            "rerun with --skip-unknown to import the model without it", file=model.path,
                            key=f"muscle {om.name}")
    left_out += [f"{a.path}: CoordinateActuator on {a.coordinate}, not imported (iid_pin models muscles)"
                 for a in model.actuators.values()]
    import pinocchio as pin

    # the path fits run on the tree at FIT_DIGITS, not at the file's digits: they are ill-conditioned (a change
    # of 1e-12 in the tree can move a fitted wrap point by millimetres), so this keeps the fits they always were
    pin_model = pin.buildModelFromXML("\n".join(['<robot name="tree">', *tree_lines(links, joints, digits=FIT_DIGITS),
                                                 "</robot>"]))
    cache = {}

    def link_poses(postures: list) -> dict:
        key = tuple(tuple(sorted(p.items())) for p in postures)
        if key not in cache:
            cache[key] = urdf_link_poses(pin_model, [complete_posture(p, couplers) for p in postures])
        return cache[key]

    exact = ExactPaths(model)
    targets = _opensim_targets(model, supported, dependent) if fit_wraps else {}
    muscles = []
    for om in supported:
        if om.name in rules:
            points = rule_path(model, om, rules[om.name])
            parts = [f"{pt.kind} point {pt.name}: rule {_rule_text(rules[om.name][pt.name])}" for pt in om.points
                     if pt.kind != "fixed" and pt.name in rules[om.name]]
            parts += [f"wrap objects {', '.join(om.wrap_objects)} ignored (straight segments)"] if om.wrap_objects else []
            note = "; ".join(parts) or "exact (fixed path points only)"
            muscles.append(Muscle(name=om.name, points=points, source=f"{os.path.basename(model.path)} {om.path}",
                                  path_note=note, **muscle_parameters(om, model.path)))
            approximations.append((f"muscle {om.name}", note))
            continue
        vias = tuple(wrap_vias(model, om, exact)) if om.name in targets else ()
        approx = approximate_path(model, om, coupled, dependent, exact, link_poses, targets.get(om.name), vias,
                                  fit_weight)
        note = "; ".join(approx.notes) or "exact (fixed path points only)"
        muscles.append(Muscle(name=om.name, points=approx.points, source=f"{os.path.basename(model.path)} {om.path}",
                              path_note=note, **muscle_parameters(om, model.path)))
        against = "OpenSim's path (wrapping included)" if om.name in targets else "OpenSim's point path (no wrapping)"
        fit = (f"fixed-point path vs {against}: length {1000 * approx.length_rms:.2f} mm RMS, "
               f"moment arms {1000 * approx.moment_arm_rms:.2f} mm RMS")
        approximations += [(f"muscle {om.name}", n) for n in approx.notes]
        if max(approx.length_rms, approx.moment_arm_rms) > 1e-6:
            approximations.append((f"muscle {om.name}", fit))
    for kind in sorted({m.type for m in supported} & set(NOT_KEPT)):
        approximations.append((kind, NOT_KEPT[kind]))
    contacts, contact_notes, contacts_left_out = osim_contacts(model)
    return ImportedModel(model.name, str(path), tuple(links), tuple(joints), tuple(muscles),
                         tuple(approximations + contact_notes), tuple(left_out + contacts_left_out),
                         _opensim_map(model, joints, muscles, dependent), tuple(couplers), contacts)


def _rule_text(rule) -> str:
    if isinstance(rule, tuple) and rule[0] == "point":
        return f"fixed at ({numbers(rule[1])})"
    return str(rule)


def urdf_text(imported: ImportedModel, urdf_path: str | Path | None = None) -> str:
    """The URDF (iid_pin.model.urdf_tree's writer); ``urdf_path``: where it goes, so that the ``<opensim>`` map
    names the .osim relative to it."""
    osim = imported.opensim
    if urdf_path is not None:
        rel = os.path.relpath(os.path.abspath(imported.source), os.path.abspath(Path(urdf_path).parent))
        osim = replace(osim, file=Path(rel).as_posix())
    head = [f"  {comment(f'approximated: {subject}: {text}')}" for subject, text in imported.approximations]
    head += [f"  {comment(f'left out: {text}')}" for text in imported.left_out]
    tail = []
    if imported.couplers:
        tail.append(f"  {comment('Coupled joints (iid_pin extension): joint = polynomial of coordinate, powers 0, 1, ...')}")
        tail += coupler_lines(imported.couplers)
    tail += contact_lines(imported.contacts)
    tail.append(f"  {comment('Where joints, links and muscles are in the source OpenSim model (read by iid-pin export).')}")
    tail += opensim_map_lines(osim)
    header = (f"Generated by iid-pin import-osim from {os.path.basename(imported.source)} (OpenSim model "
              f"{imported.name}). Do not edit by hand: rerun the import.")
    return urdf_document(imported.name, header, imported.links, imported.joints, imported.muscles, head, tail)
