"""Load a human model (URDF with muscles inside) into a pin.Model + muscles, scaled to a subject if asked."""

from __future__ import annotations

import hashlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from iid_pin.base.errors import UserError
from iid_pin.model.anthropometry import ScaleFactors, scale_factors
from iid_pin.model.contacts import load_contacts
from iid_pin.model.couplers import load_couplers
from iid_pin.model.muscles import Muscle, PathPoint, load_muscles


@dataclass
class HumanModel:
    """A loaded human model. ``subject`` is {} when unscaled, else {"height": m, "mass": kg}."""

    pin_model: pin.Model
    muscles: tuple
    urdf_path: str
    urdf_sha256: str
    subject: dict = field(default_factory=dict)
    reference: dict = field(default_factory=dict)  # {"height": m, "mass": kg} of the URDF as written
    couplers: tuple = ()  # iid_pin.model.couplers.Coupler of the URDF's <couplers>
    contacts: tuple = ()  # iid_pin.model.contacts.SphereContact of the URDF's <contacts>

    def joint_names(self) -> list[str]:
        """Names of the joints (each 1 DOF here), in velocity-vector order."""
        return list(self.pin_model.names)[1:]

    def frame_names(self) -> list[str]:
        """Names of all Pinocchio frames."""
        return [f.name for f in self.pin_model.frames]

    def muscle_names(self) -> list[str]:
        return [m.name for m in self.muscles]

    def muscle(self, name: str) -> Muscle:
        for m in self.muscles:
            if m.name == name:
                return m
        raise KeyError(name)

    @property
    def total_mass(self) -> float:
        return float(sum(i.mass for i in self.pin_model.inertias))


def _reference(root: ET.Element, path: str) -> dict:
    node = root.find("iid_reference")
    if node is None:
        return {}
    out = {}
    for key in ("height", "mass"):
        try:
            out[key] = float(node.get(key))
        except (TypeError, ValueError):
            raise UserError(f"<iid_reference {key}=...> missing or not a number", file=path, key="iid_reference") from None
    return out


def scale_pin_model(model: pin.Model, factors: ScaleFactors) -> pin.Model:
    """A copy of ``model`` with joint/frame offsets x s_L, masses x s_M, COM x s_L, inertia x s_M s_L^2,
    prismatic joint limits x s_L."""
    m = pin.Model(model)
    s_l = factors.length
    for j in range(1, m.njoints):
        placement = m.jointPlacements[j]
        m.jointPlacements[j] = pin.SE3(placement.rotation, placement.translation * s_l)
        inertia = m.inertias[j]
        m.inertias[j] = pin.Inertia(inertia.mass * factors.mass, inertia.lever * s_l, inertia.inertia * factors.inertia)
        joint = m.joints[j]
        if joint.shortname().startswith("JointModelP"):
            iq = joint.idx_q
            m.lowerPositionLimit[iq] *= s_l
            m.upperPositionLimit[iq] *= s_l
    for f in m.frames:
        f.placement = pin.SE3(f.placement.rotation, f.placement.translation * s_l)
        f.inertia = pin.Inertia(f.inertia.mass * factors.mass, f.inertia.lever * s_l, f.inertia.inertia * factors.inertia)
    return m


def scale_muscle(muscle: Muscle, factors: ScaleFactors) -> Muscle:
    """Muscle scaled: points, optimal fibre and tendon slack lengths x s_L, max force x s_M^(2/3)."""
    s_l = factors.length
    return replace(
        muscle,
        max_isometric_force=muscle.max_isometric_force * factors.force,
        optimal_fiber_length=muscle.optimal_fiber_length * s_l,
        tendon_slack_length=muscle.tendon_slack_length * s_l,
        points=tuple(PathPoint(p.link, tuple(float(x) * s_l for x in p.position)) for p in muscle.points),
    )


def load_human(urdf_path: str | Path, subject_height: float | None = None,
               subject_mass: float | None = None) -> HumanModel:
    """Load ``urdf_path`` (muscles inside) and scale it in memory to the subject (height m, mass kg) if given.

    Scaling is geometric (iid_pin.model.anthropometry) from the reference size stored in the URDF's
    ``<iid_reference height=".." mass=".."/>`` element; the file itself is never changed.
    """
    path = str(urdf_path)
    if not Path(path).is_file():
        raise UserError("model file not found", file=path)
    raw = Path(path).read_bytes()
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as exc:
        raise UserError(f"not valid XML: {exc}", file=path) from exc
    try:
        model = pin.buildModelFromUrdf(path)
    except (ValueError, RuntimeError) as exc:
        raise UserError(f"Pinocchio cannot read this URDF: {exc}", file=path) from exc
    muscles = tuple(load_muscles(path, model))
    couplers = load_couplers(root, path, list(model.names)[1:])
    contacts = load_contacts(root, path, {f.name for f in model.frames if f.type == pin.FrameType.BODY})
    reference = _reference(root, path)
    subject = {}
    if subject_height is not None or subject_mass is not None:
        if not reference:
            raise UserError("scaling to a subject needs <iid_reference height=.. mass=..> in the model",
                            file=path, key="iid_reference")
        factors = scale_factors(reference["height"], reference["mass"], subject_height, subject_mass, source=path)
        model = scale_pin_model(model, factors)
        muscles = tuple(scale_muscle(m, factors) for m in muscles)
        couplers = tuple(c.scaled(factors.length) if _prismatic(model, c.joint) else c for c in couplers)
        contacts = tuple(c.scaled(factors.length) for c in contacts)
        subject = {"height": float(reference["height"] * factors.length), "mass": float(reference["mass"] * factors.mass)}
    return HumanModel(pin_model=model, muscles=muscles, urdf_path=path, urdf_sha256=hashlib.sha256(raw).hexdigest(),
                      subject=subject, reference=reference, couplers=couplers, contacts=contacts)


def _prismatic(model: pin.Model, joint: str) -> bool:
    return model.joints[model.getJointId(joint)].shortname().startswith("JointModelP")


def link_pose_numeric(model: pin.Model, data: pin.Data, q: np.ndarray):
    """``link_pose(name) -> (R, p)`` as numpy, from numeric forward kinematics at ``q`` (for muscle paths)."""
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))

    def link_pose(name: str):
        placement = data.oMf[model.getFrameId(name, pin.FrameType.BODY)]
        return placement.rotation.copy(), placement.translation.copy()

    return link_pose
