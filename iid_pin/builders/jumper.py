"""Build the squat-jump models urdf/svj.urdf and urdf/svja.urdf from OpenSim models.

Sources (read by iid_pin.opensim.reader; bodies and muscles converted by the OpenSim importer
iid_pin.opensim.importer, the leg muscles' paths by the rules of ``LEG_PATH_APPROXIMATION``; OpenSim is not
needed to build):

- ``2D_gait.osim`` (opensim-core, Apache-2.0): segments, masses, inertias, joint centres, joint
  ranges and the 9 DeGrooteFregly2016 muscles of the right leg;
- ``arm26.osim`` (opensim-models, CC BY 3.0, after Holzbaur et al. 2005): upper arm and forearm+hand
  masses/inertias, elbow centre, shoulder/elbow ranges, the 6 elbow/shoulder muscles;
- the named literature tables below (``LITERATURE``) for what the two files do not contain.

Frames. OpenSim: x forward, y up, z right. Ours: x forward, y left, z up, i.e.
``p_ours = C @ p_osim`` (``C`` of iid_pin.builders.base). A rotation about OpenSim's +z is a rotation about our -y.
The chain is reversed (our root is the foot, OpenSim's is the pelvis); each reversed joint
(ankle, knee, hip) rotates about +y and each forward joint (lumbar, shoulder, elbow) about -y, so
that a coordinate value means the same relative posture as in OpenSim (knee_angle < 0 = flexion,
ankle_angle > 0 = dorsiflexion, hip_flexion > 0 = flexion, lumbar_extension > 0 = extension,
shoulder_elev > 0 = flexion, elbow_flex > 0 = flexion). All q = 0: standing upright.

Each link frame keeps the orientation of its OpenSim body; its origin is the joint centre towards
our root (foot: the sole point below the ankle). Lateral offsets of joint centres are dropped (both
legs and both arms are lumped into the sagittal plane y = 0); each muscle point keeps its lateral
coordinate measured from its limb's plane (hip plane, shoulder plane or mid-sagittal plane for the
trunk), so OpenSim's muscle lengths are reproduced exactly where the path is not approximated.

Lumping: a lumped segment is the rigid union of the right and left OpenSim bodies (parallel-axis
theorem), i.e. twice the mass and (mirror-symmetrically) twice the inertia; muscle max isometric
forces are doubled, their lengths are not.
"""

from __future__ import annotations

import math
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.builders.base import (ARM_MUSCLES, C, SOURCE_ARM, SOURCE_GAIT, ModelSpec, combine, muscle_vmax,
                                   parallel_axis, path, sagittal, scale_spec, spec_to_urdf, symmetric, unrotated)
from iid_pin.builders.legs import (LEG_MUSCLES, LEG_PATH_APPROXIMATION, fit_moving_point, foot_floor, limb_offsets,
                                   rule_note)
from iid_pin.model.anthropometry import scale_factors
from iid_pin.model.muscles import Muscle
from iid_pin.model.urdf_tree import TreeJoint, TreeLink
from iid_pin.opensim.importer import ImportedModel, import_osim
from iid_pin.opensim.mapping import MappedActuator, MappedBody, MappedCoordinate, MappedMuscle, MappedRoot, OpenSimMap
from iid_pin.opensim.reader import OsimJoint, OsimModel, OsimMuscle, parse_osim

SOURCE_GAIT2392 = (
    "gait2392 (opensim-org/opensim-models@07927ac7 Models/Gait2392_Simbody/gait2392_millard2012muscle.osim, "
    "CC BY 3.0; low back after Anderson & Pandy 1999)"
)
SOURCE_HOLZBAUR = "Holzbaur, Murray & Delp 2005, Ann Biomed Eng 33:829-840, Table 2"
SOURCE_RAJAGOPAL = "Rajagopal et al. 2016, IEEE TBME 63:2068 (Rajagopal2016.osim acromial_r joint)"
SOURCE_WINTER = "Winter 2009, Biomechanics and Motor Control of Human Movement, Fig. 4.1 (Drillis & Contini 1966)"

# Named literature values (every number not read from the two .osim files is here, with its source).
LITERATURE = {
    # gait2392 generic-model frame landmarks, used to carry gait2392 trunk-muscle points into the
    # (scaled) 2D_gait pelvis and torso frames: scale factor per axis = 2D_gait value / gait2392 value.
    "gait2392_back_in_pelvis": ((-0.1007, 0.0815, 0.0), SOURCE_GAIT2392),
    "gait2392_hip_r_in_pelvis": ((-0.0707, -0.0661, 0.0835), SOURCE_GAIT2392),
    "gait2392_torso_com": ((-0.03, 0.32, 0.0), SOURCE_GAIT2392),
    # shoulder (glenohumeral) centre in the gait2392/Rajagopal torso frame (sagittal components used,
    # scaled like the torso); the lateral offset comes from arm26's r_shoulder location.
    "rajagopal_acromial_r_in_torso": ((0.003155, 0.3715, 0.17), SOURCE_RAJAGOPAL),
    # landmark heights / standing height (Drillis & Contini), to state the model's reference height.
    "winter_height_ratio": ({"ankle": 0.039, "knee": 0.285, "hip": 0.530, "shoulder": 0.818}, SOURCE_WINTER),
    # foot length (back of the heel to the tip of the longest toe) / standing height: places the toe tip of
    # the toe segment (2D_gait's toes body has a mesh but no contact point in front of the metatarsal heads).
    "winter_foot_length_ratio": (0.152, SOURCE_WINTER),
}
# The MTP joint's range when the toes are a segment (2D_gait welds them): not a joint limit, only a bound that
# keeps the solver in the physiological region (passive MTP extension reaches about 60-90 deg); the MTP's
# passive moment is the problem's (a linear spring, docs/models.md).
MTP_RANGE = (math.radians(-30.0), math.radians(90.0))

# Trunk muscles of gait2392 (right side; the lumped model doubles the force). Points: (body, location).
TRUNK_MUSCLES = {
    "ercspn": dict(  # erector spinae: lumbar extensor
        max_isometric_force=2500.0, optimal_fiber_length=0.12, tendon_slack_length=0.03, pennation_angle=0.0,
        max_contraction_velocity=10.0,
        points=(("pelvis", (-0.14, 0.0439, 0.0436)), ("torso", (-0.055, 0.11, 0.0241))),
    ),
    "intobl": dict(  # internal oblique: lumbar flexor
        max_isometric_force=900.0, optimal_fiber_length=0.1, tendon_slack_length=0.1, pennation_angle=0.0,
        max_contraction_velocity=10.0,
        points=(("pelvis", (-0.04, 0.07, 0.1157)), ("torso", (0.07, 0.16, 0.015))),
    ),
    "extobl": dict(  # external oblique: lumbar flexor
        max_isometric_force=900.0, optimal_fiber_length=0.12, tendon_slack_length=0.14, pennation_angle=0.0,
        max_contraction_velocity=10.0,
        points=(("pelvis", (-0.03, -0.0636, 0.01)), ("torso", (0.065, 0.11, 0.11))),
    ),
}

# Single-joint shoulder flexor, parameters from Holzbaur et al. 2005 (Table 2, DELT1, anterior deltoid).
# Its 3D path runs over the scapula/clavicle with wrapping, which this planar model lacks, so the path
# is a surrogate (see _shoulder_surrogate): insertion at Holzbaur's DELT1 humerus insertion (deltoid
# tuberosity), origin on the torso straight above it at the height where the fibre is at optimal length
# with the arm hanging (q = 0). The same construction for the posterior deltoid (DELT3) turns into a
# flexor beyond ~0.3 rad of flexion, so it is left out: shoulder extension comes from arm26's TRIlong
# (and BICshort, an extensor above ~0.3 rad in arm26 as in OpenSim).
SHOULDER_MUSCLES = {
    "DELT1": dict(max_isometric_force=1142.6, optimal_fiber_length=0.0976, tendon_slack_length=0.0930,
                  pennation_angle=math.radians(22.0), max_contraction_velocity=10.0, side=+1.0),
}
HOLZBAUR_DELT1_INSERTION_HUMERUS = ((0.00896, -0.11883, 0.00585), SOURCE_HOLZBAUR + " (DELT1 path point 1)")


def _subtract(whole, parts) -> tuple[float, np.ndarray, np.ndarray]:
    """Rigid body left when ``parts`` are removed from ``whole`` (inertias about their own COM, OpenSim axes).

    Mass, centre of mass and the sagittal moment of inertia (about OpenSim's z, our y) are removed
    exactly. The generic 2D_gait torso inertia is not consistent with arm26's arms out of the plane (an
    exact 3D subtraction breaks the triangle inequality), so the two out-of-plane moments, which do not
    enter the sagittal dynamics, are scaled by the same factor as the sagittal one (the torso keeps its
    proportions) and the products of inertia are set to zero.
    """
    m_w, c_w, i_w = whole
    m = m_w - sum(p[0] for p in parts)
    c = (m_w * c_w - sum(p[0] * p[1] for p in parts)) / m
    exact = i_w + m_w * parallel_axis(c_w - c) - sum(p[2] + p[0] * parallel_axis(p[1] - c) for p in parts)
    if m <= 0 or exact[2, 2] <= 0:
        raise UserError("removing the arms from the torso leaves no mass or no sagittal inertia", key="torso")
    ratio = exact[2, 2] / i_w[2, 2]
    inertia = np.diag([i_w[0, 0] * ratio, i_w[1, 1] * ratio, exact[2, 2]])
    return m, c, inertia


# ----------------------------------------------------------------------------------------------
# The build
# ----------------------------------------------------------------------------------------------
def build_spec(gait_path: str | Path, arm_path: str | Path | None = None, with_arms: bool = False,
               toes: bool = False) -> ModelSpec:
    """Assemble the SVJ (``with_arms=False``) or SVJA model at the OpenSim model's own size.

    ``toes``: the toes are their own segment on an MTP joint (``mtp_angle``, > 0 = MTP dorsiflexion, the heel
    up with the toes flat) at 2D_gait's mtp centre, and the chain's root pivots about the toe tip
    (``root_pitch`` > 0: the toes roll onto their tip); frames ``heel`` (foot), ``ball`` (on the floor below
    the MTP centre) and ``toe`` (the toe tip) on the toe segment. Without: the rigid foot turns about the
    front of 2D_gait's forefoot sphere (``root_pitch`` is the heel rise)."""
    gait = unrotated(parse_osim(gait_path))
    arm = unrotated(parse_osim(arm_path)) if with_arms else None
    # bodies and muscles through the OpenSim importer: the leg muscles by LEG_PATH_APPROXIMATION's rules (a "fit"
    # computed here, passed as the point it gives), the arm muscles (fixed points only) with their wraps ignored
    leg_rules = {f"{base}_r": _importer_rules(gait, gait.muscles[f"{base}_r"], LEG_PATH_APPROXIMATION.get(base, {}))
                 for base in LEG_MUSCLES}
    gait_in = import_osim(gait_path, only=set(leg_rules), rules=leg_rules)
    arm_in = import_osim(arm_path, only=set(ARM_MUSCLES), rules={n: {} for n in ARM_MUSCLES}) if with_arms else None
    off = {s: limb_offsets(gait, s) for s in ("r", "l")}
    floor_y, heel_x, toe_x = foot_floor(gait, off["r"])
    knee_r, ankle_r = off["r"]["tibia_r"], off["r"]["talus_r"]
    hip_r = gait.joints["hip_r"].parent_offset
    lumbar = gait.joints["lumbar"].parent_offset
    # link origins in the limb frame (lateral 0)
    o_foot = np.array([ankle_r[0], floor_y, 0.0])  # the sole point below the ankle centre
    link_origin = {"foot": o_foot, "shank": sagittal(ankle_r), "thigh": sagittal(knee_r), "pelvis": np.zeros(3)}
    leg_link = {"femur": "thigh", "tibia": "shank", "talus": "foot", "calcn": "foot", "toes": "foot"}
    mtp_r = sagittal(off["r"]["toes_r"])   # the 2D_gait mtp joint centre (its toes body's origin)
    if toes:
        link_origin["toes"] = mtp_r
        leg_link["toes"] = "toes"

    def leg_point(body: str, p: np.ndarray) -> tuple[str, np.ndarray]:
        """A right-leg-side point (body frame) in our link frame; lateral from the hip plane."""
        link = "pelvis" if body == "pelvis" else leg_link[body[:-2]]
        return link, C @ (off["r"][body] + p - link_origin[link])

    def trunk_point(body: str, p: np.ndarray) -> tuple[str, np.ndarray]:
        """A pelvis or torso point, lateral from the mid-sagittal plane."""
        if body == "pelvis":
            return "pelvis", C @ (p - sagittal(hip_r))
        return "torso", C @ p

    # ---- segments
    links = [TreeLink("world"), TreeLink("root_x_link"), TreeLink("root_z_link"), TreeLink("toe_pivot")]
    lumped = {}
    feet = (("foot", ("talus", "calcn")), ("toes", ("toes",))) if toes else (("foot", ("talus", "calcn", "toes")),)
    for link_name, bodies in (*feet, ("shank", ("tibia",)), ("thigh", ("femur",))):
        parts = []
        for s in ("r", "l"):
            for b in bodies:
                mass, com, inertia = _inertial(gait_in, f"{b}_{s}")
                parts.append((mass, off[s][f"{b}_{s}"] + com - link_origin[link_name], inertia))
        lumped[link_name] = combine(parts)
    pel_mass, pel_com, pel_inertia = _inertial(gait_in, "pelvis")
    lumped["pelvis"] = (pel_mass, pel_com - sagittal(hip_r), pel_inertia)
    torso = _inertial(gait_in, "torso")
    tor_com = torso[1]
    notes = []

    lit = {k: np.array(v[0]) if not isinstance(v[0], dict) else v[0] for k, v in LITERATURE.items()}
    s_torso = np.array([tor_com[0] / lit["gait2392_torso_com"][0], tor_com[1] / lit["gait2392_torso_com"][1], 1.0])
    s_pelvis = np.array([
        lumbar[0] / lit["gait2392_back_in_pelvis"][0],
        lumbar[1] / lit["gait2392_back_in_pelvis"][1],
        hip_r[2] / lit["gait2392_hip_r_in_pelvis"][2],
    ])
    s_torso[2] = s_pelvis[2]
    shoulder_torso = sagittal(lit["rajagopal_acromial_r_in_torso"] * s_torso)

    arm_parts = {}
    if arm is not None:
        sh = arm.joints["r_shoulder"]
        el = arm.joints["r_elbow"]
        lateral = sh.parent_offset[2]
        for link_name, body, origin in (("upper_arm", "r_humerus", np.zeros(3)),
                                        ("forearm", "r_ulna_radius_hand", el.parent_offset)):
            mass, com, inertia = _inertial(arm_in, body)
            parts = []
            for sign in (+1.0, -1.0):
                mirror = np.diag([1.0, 1.0, sign])
                c = mirror @ (origin + com - sagittal(el.parent_offset) * (link_name == "forearm"))
                parts.append((mass, c, mirror @ inertia @ mirror))
            lumped[link_name] = combine(parts)
            # the same two bodies in the torso frame, arms hanging (q = 0), to remove them from the torso
            for sign in (+1.0, -1.0):
                mirror = np.diag([1.0, 1.0, sign])
                pos = shoulder_torso + mirror @ (np.array([0.0, 0.0, lateral]) + origin + com)
                arm_parts.setdefault("torso", []).append((mass, pos, mirror @ inertia @ mirror))
        torso = _subtract(torso, arm_parts["torso"])
        notes.append("torso = 2D_gait torso (head-arms-trunk) minus both arm26 arms hanging at q = 0")
    lumped["torso"] = torso

    body_notes = {
        "foot": "2D_gait talus+calcn, both feet" if toes else "2D_gait talus+calcn+toes, both feet",
        "toes": "2D_gait toes, both feet",
        "shank": "2D_gait tibia, both legs",
        "thigh": "2D_gait femur, both legs",
        "pelvis": "2D_gait pelvis",
        "torso": "2D_gait torso (head, arms, trunk)" if arm is None else "2D_gait torso minus 2 arm26 arms",
        "upper_arm": "arm26 r_humerus, both arms",
        "forearm": "arm26 r_ulna_radius_hand, both arms",
    }
    order = (["toes"] if toes else []) + ["foot", "shank", "thigh", "pelvis", "torso"]
    order += ["upper_arm", "forearm"] if arm is not None else []
    if toes:
        links.append(TreeLink("mtp_link"))
    for name in order:
        m, c, inertia = lumped[name]
        links.append(TreeLink(name, float(m), C @ c, symmetric(C @ inertia @ C.T), body_notes[name]))
    for fname in ("heel", "toe", "sole") + (("ball",) if toes else ()):
        links.append(TreeLink(fname))

    # ---- joints
    y, ny = np.array([0.0, 1.0, 0.0]), np.array([0.0, -1.0, 0.0])

    def rng(j: OsimJoint) -> tuple[float, float]:
        return float(j.coordinates[0].lower), float(j.coordinates[0].upper)

    pelvis_coords = {c.name: (c.lower, c.upper) for c in gait.joints["groundPelvis"].coordinates}
    if toes:
        ref_h = _reference_height(off["r"], floor_y, shoulder_torso, lumbar, hip_r, lit["winter_height_ratio"])
        toe_x = heel_x + LITERATURE["winter_foot_length_ratio"][0] * ref_h   # the toe tip
        root_child, pivot_note = "toes", "toe segment's pitch about the toe tip: > 0 rolls the toes onto their tip"
        pivot_offset = np.array([toe_x - mtp_r[0], floor_y - mtp_r[1], 0.0])   # toe tip from the MTP centre (OpenSim axes)
    else:
        root_child, pivot_note = "foot", "foot pitch about the toe (forefoot) point: > 0 lifts the heel"
        pivot_offset = np.array([toe_x - o_foot[0], 0.0, 0.0])
    toe_offset = C @ pivot_offset if toes else pivot_offset
    joints = [
        TreeJoint("root_x", "prismatic", "world", "root_x_link", np.zeros(3), np.array([1.0, 0, 0]), *pelvis_coords["pelvis_tx"],
              note="range of 2D_gait pelvis_tx"),
        TreeJoint("root_z", "prismatic", "root_x_link", "root_z_link", np.zeros(3), np.array([0, 0, 1.0]), *pelvis_coords["pelvis_ty"],
              note="range of 2D_gait pelvis_ty"),
        # the pivot on the floor z = 0 (the toes' MTP centre sits above it)
        TreeJoint("root_pitch", "revolute", "root_z_link", "toe_pivot", np.array([toe_offset[0], 0.0, 0.0]), y.copy(),
              *pelvis_coords["pelvis_tilt"], note=f"{pivot_note}; range of 2D_gait pelvis_tilt"),
        TreeJoint("toe_pivot_joint", "fixed", "toe_pivot", root_child, -toe_offset,
              note="back from the pivot at the toe to the " + ("MTP centre" if toes else
                                                               "foot origin (on the sole below the ankle)")),
    ]
    if toes:
        joints += [
            TreeJoint("mtp_angle", "revolute", "toes", "mtp_link", np.zeros(3), y.copy(), *MTP_RANGE,
                      note="2D_gait mtp_r centre (a weld there) as a pin: > 0 dorsiflexes the MTP (heel up, toes flat)"),
            TreeJoint("mtp_link_joint", "fixed", "mtp_link", "foot", C @ (o_foot - mtp_r),
                      note="from the MTP centre to the foot origin (on the sole below the ankle)"),
        ]
    joints += [
        TreeJoint("ankle_angle", "revolute", "foot", "shank", C @ (sagittal(ankle_r) - o_foot), y.copy(), *rng(gait.joints["ankle_r"]),
              note="2D_gait ankle_r (reversed: child is the shank)"),
        TreeJoint("knee_angle", "revolute", "shank", "thigh", C @ (sagittal(knee_r) - sagittal(ankle_r)), y.copy(),
              *rng(gait.joints["knee_r"]), note="2D_gait knee_r, a pin joint (fixed knee centre)"),
        TreeJoint("hip_flexion", "revolute", "thigh", "pelvis", C @ (-sagittal(knee_r)), y.copy(), *rng(gait.joints["hip_r"]),
              note="2D_gait hip_r (reversed: child is the pelvis)"),
        TreeJoint("lumbar_extension", "revolute", "pelvis", "torso", C @ (sagittal(lumbar) - sagittal(hip_r)), ny.copy(),
              *rng(gait.joints["lumbar"]), note="2D_gait lumbar"),
    ]
    if arm is not None:
        sh, el = arm.joints["r_shoulder"], arm.joints["r_elbow"]
        joints += [
            TreeJoint("shoulder_elev", "revolute", "torso", "upper_arm", C @ shoulder_torso, ny.copy(), *rng(sh),
                  note="arm26 r_shoulder_elev; axis projected on the sagittal normal; centre from " + SOURCE_RAJAGOPAL),
            TreeJoint("elbow_flex", "revolute", "upper_arm", "forearm", C @ sagittal(el.parent_offset), ny.copy(), *rng(el),
                  note="arm26 r_elbow_flex; axis projected on the sagittal normal"),
        ]
    joints += [
        TreeJoint("heel_joint", "fixed", "foot", "heel", np.array([heel_x - o_foot[0], 0.0, 0.0]),
              note="back of the 2D_gait heel contact sphere, on the floor"),
        TreeJoint("toe_joint", "fixed", "toes", "toe", toe_offset.copy(),
                  note="the toe tip on the floor: back of the heel sphere + foot length (Winter ratio)")
        if toes else
        TreeJoint("toe_joint", "fixed", "foot", "toe", np.array([toe_x - o_foot[0], 0.0, 0.0]),
              note="front of the 2D_gait forefoot contact sphere, on the floor"),
        TreeJoint("sole_joint", "fixed", "foot", "sole", np.zeros(3), note="below the ankle centre, on the floor"),
    ]
    if toes:
        joints.append(TreeJoint("ball_joint", "fixed", "toes", "ball", C @ np.array([0.0, floor_y - mtp_r[1], 0.0]),
                                note="below the MTP centre, on the floor (the metatarsal heads)"))

    # ---- muscles
    muscles = []
    for base in LEG_MUSCLES:
        m = gait_in.muscle(f"{base}_r")
        notes_m = [rule_note(p, LEG_PATH_APPROXIMATION[base][p.name]) for p in gait.muscles[m.name].points
                   if p.kind != "fixed"]
        muscles.append(Muscle(
            base, 2.0 * m.max_isometric_force, m.optimal_fiber_length, m.tendon_slack_length, m.pennation_angle,
            muscle_vmax(gait.muscles[m.name], gait),
            path(leg_point(p.link, C.T @ np.array(p.position)) for p in m.points),
            f"{SOURCE_GAIT} {m.name}, force x2 (both legs)", "; ".join(notes_m) or "exact (fixed path points only)",
        ))
    for base, d in TRUNK_MUSCLES.items():
        pts = tuple(trunk_point(b, np.array(p) * (s_pelvis if b == "pelvis" else s_torso)) for b, p in d["points"])
        muscles.append(Muscle(
            base, 2.0 * d["max_isometric_force"], d["optimal_fiber_length"], d["tendon_slack_length"], d["pennation_angle"],
            d["max_contraction_velocity"], path(pts), f"{SOURCE_GAIT2392} {base}_r, force x2 (both sides)",
            "points scaled from gait2392 into the 2D_gait pelvis/torso frames",
        ))
    if arm is not None:
        sh, el = arm.joints["r_shoulder"], arm.joints["r_elbow"]

        def arm_point(body: str, p: np.ndarray) -> tuple[str, np.ndarray]:
            if body == "base":  # thorax/scapula of arm26, axes aligned with the torso at q = 0
                return "torso", C @ (shoulder_torso + p - sh.parent_offset)
            if body == "r_humerus":
                return "upper_arm", C @ p
            return "forearm", C @ (p + np.array([0.0, 0.0, el.parent_offset[2]]))

        for name in ARM_MUSCLES:
            m = arm_in.muscle(name)
            muscles.append(Muscle(
                name, 2.0 * m.max_isometric_force, m.optimal_fiber_length, m.tendon_slack_length, m.pennation_angle,
                muscle_vmax(arm.muscles[name], arm),
                path(arm_point(p.link, C.T @ np.array(p.position)) for p in m.points),
                f"{SOURCE_ARM} {name}, force x2 (both arms)", "wrap objects dropped: straight segments between the path points",
            ))
        ins = np.array(HOLZBAUR_DELT1_INSERTION_HUMERUS[0])
        for name, d in SHOULDER_MUSCLES.items():
            muscles.append(_shoulder_surrogate(name, d, ins, shoulder_torso))
    ref_h = _reference_height(off["r"], floor_y, shoulder_torso, lumbar, hip_r, lit["winter_height_ratio"])
    total = sum(link.mass for link in links)
    osim_map = _opensim_map(gait, off, link_origin, leg_link, hip_r)
    return ModelSpec("svja" if with_arms else "svj", tuple(links), tuple(joints), tuple(muscles), ref_h, total, tuple(notes),
                      osim_map)


# Our joint -> the 2D_gait joints whose coordinate it drives (both legs take the lumped leg's angles).
OPENSIM_JOINTS = {"ankle_angle": ("ankle_r", "ankle_l"), "knee_angle": ("knee_r", "knee_l"),
                  "hip_flexion": ("hip_r", "hip_l"), "lumbar_extension": ("lumbar",)}
# Share of a contact load on our link carried by each OpenSim body (the lumped feet: half each on calcn).
OPENSIM_LOAD_SHARE = {"pelvis": 1.0, "torso": 1.0, "femur": 0.5, "tibia": 0.5, "calcn": 0.5}


def _opensim_map(gait: OsimModel, off: dict, link_origin: dict, leg_link: dict, hip_r: np.ndarray) -> OpenSimMap:
    """Where our joints, links and leg muscles are in 2D_gait (see iid_pin.opensim.mapping): each OpenSim
    body's origin in our link frame, lateral offsets kept (from the mid-sagittal plane); the pelvis joint
    (PlanarJoint, unrotated frames) is the root, its coordinates follow from the pelvis pose."""
    root = gait.joints["groundPelvis"]
    if root.type != "PlanarJoint" or np.any(root.parent_orientation != 0) or np.any(root.child_orientation != 0):
        raise UserError("expected a PlanarJoint with unrotated frames", file=gait.path, key="joint groundPelvis")
    bodies = [MappedBody(gait.bodies["pelvis"].path, "pelvis", C @ -sagittal(hip_r), OPENSIM_LOAD_SHARE["pelvis"]),
              MappedBody(gait.bodies["torso"].path, "torso", np.zeros(3), OPENSIM_LOAD_SHARE["torso"])]
    for s in ("r", "l"):
        lateral = np.array([0.0, 0.0, gait.joints[f"hip_{s}"].parent_offset[2]])
        for base in ("femur", "tibia", "talus", "calcn", "toes"):
            body, link = gait.bodies[f"{base}_{s}"], leg_link[base]
            bodies.append(MappedBody(body.path, link, C @ (off[s][body.name] + lateral - link_origin[link]),
                                     OPENSIM_LOAD_SHARE.get(base, 0.0)))
    coordinates = [MappedCoordinate(ours, gait.joints[j].coordinate_path(gait.joints[j].coordinates[0].name))
                   for ours, joints in OPENSIM_JOINTS.items() for j in joints]
    muscles = [MappedMuscle(base, gait.muscles[f"{base}_{s}"].path, gait.muscles[f"{base}_{s}"].type)
               for base in LEG_MUSCLES for s in ("r", "l")]
    by_coordinate = {gait.joints[j].coordinates[0].name: ours for ours, joints in OPENSIM_JOINTS.items() for j in joints}
    actuators = [MappedActuator(a.path, by_coordinate[a.coordinate], a.optimal_force)
                 for a in gait.actuators.values() if a.coordinate in by_coordinate]
    return OpenSimMap(
        gait.name, os.path.basename(gait.path), C.copy(), 1.0,
        MappedRoot(root.path, root.type, gait.bodies[root.child].path,
                   tuple(root.coordinate_path(c.name) for c in root.coordinates), root.parent_offset.copy(),
                   root.child_offset.copy()),
        tuple(bodies), tuple(coordinates), tuple(muscles), tuple(actuators))


def _importer_rules(gait: OsimModel, om: OsimMuscle, rules: dict) -> dict:
    """LEG_PATH_APPROXIMATION's rules of one muscle as the importer's (iid_pin.opensim.paths.rule_path):
    ("fit", lo, hi) becomes ("point", the fitted location)."""
    points = {p.name: p for p in om.points}
    return {name: ("point", fit_moving_point(gait, om, points[name], rule[1], rule[2])) if rule[0] == "fit" else rule
            for name, rule in rules.items()}


def _inertial(imported: ImportedModel, body: str) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, centre of mass, inertia about it) of an OpenSim body, from the importer's link, in OpenSim axes."""
    link = imported.link(body)
    return link.mass, C.T @ link.com, C.T @ link.inertia @ C


def _shoulder_surrogate(name: str, d: dict, insertion: np.ndarray, shoulder_torso: np.ndarray) -> Muscle:
    """Two-point shoulder muscle: insertion on the humerus, origin on the torso straight above it such that
    the musculotendon length at q = 0 is l_ts + l_opt cos(alpha) (fibre at optimal length, arm hanging)."""
    ins = np.array([d["side"] * abs(insertion[0]), insertion[1], insertion[2]])
    length = d["tendon_slack_length"] + d["optimal_fiber_length"] * math.cos(d["pennation_angle"])
    origin_torso = shoulder_torso + np.array([ins[0], ins[1] + length, ins[2]])
    return Muscle(
        name, 2.0 * d["max_isometric_force"], d["optimal_fiber_length"], d["tendon_slack_length"], d["pennation_angle"],
        d["max_contraction_velocity"], path((("torso", C @ origin_torso), ("upper_arm", C @ ins))),
        f"{SOURCE_HOLZBAUR} {name}, force x2 (both arms)",
        "surrogate path: insertion at Holzbaur DELT1 humerus insertion, origin above it at optimal fibre length at q=0",
    )


def _reference_height(off, floor_y, shoulder_torso, lumbar, hip_r, ratios) -> float:
    """Standing height of the model: mean of landmark height / (Drillis & Contini ratio) over the ankle,
    knee, hip and shoulder centres at q = 0."""
    heights = {
        "ankle": off["talus_r"][1] - floor_y,
        "knee": off["tibia_r"][1] - floor_y,
        "hip": -floor_y,
        "shoulder": -floor_y + (lumbar[1] - hip_r[1]) + shoulder_torso[1],
    }
    est = [heights[k] / ratios[k] for k in ("ankle", "knee", "hip", "shoulder")]
    return float(np.mean(est))


def build_urdf(gait_path, arm_path=None, with_arms: bool = False, height: float | None = None,
               mass: float | None = None, urdf_dir: str | Path | None = None, toes: bool = False) -> str:
    """URDF text of SVJ/SVJA, scaled to (height m, mass kg) if given (None: the OpenSim model's size).
    ``urdf_dir``: the folder the URDF goes to, so that it names 2D_gait.osim relative to itself; ``toes``: a
    toe segment on an MTP joint (see build_spec)."""
    spec = build_spec(gait_path, arm_path, with_arms, toes)
    if urdf_dir is not None:
        rel = os.path.relpath(os.path.abspath(gait_path), os.path.abspath(urdf_dir))
        spec = replace(spec, opensim=replace(spec.opensim, file=Path(rel).as_posix()))
    factors = scale_factors(spec.reference_height, spec.reference_mass, height, mass)
    header = (f"Generated by scripts/build_models.py from {SOURCE_GAIT}" + (f" and {SOURCE_ARM}" if with_arms else "")
              + " and the literature tables in iid_pin/builders/jumper.py. Do not edit by hand: rerun the script.")
    return spec_to_urdf(scale_spec(spec, factors), header)
