"""Build urdf/arm_crank.urdf: one arm in the horizontal plane at shoulder height, its hand on a crank handle
(the seed's Example III, after Ohta et al. 2004).

Arm (from ``arm26.osim``, opensim-models, CC BY 3.0, after Holzbaur et al. 2005, read by
iid_pin.opensim.reader): the right humerus and the forearm + hand of one arm (masses, centres of mass,
inertias), the elbow centre, the elbow range and the 6 arm26 muscles (TRIlong, TRIlat, TRImed, BIClong,
BICshort, BRA) with arm26's path points (wrap objects dropped, as in the jumpers). The thorax is fixed.

Plane. arm26 is a sagittal arm (OpenSim x forward, y up, z right, the arm hanging at q = 0). Here the whole arm,
its scapula points included, is turned 90 deg about the forward axis into the horizontal plane: OpenSim's
coordinates are read as ours unchanged (x forward, y left, z up), so OpenSim's up becomes our left and its
right our up. At q = 0 the arm points straight to the right (abducted 90 deg, the scapula turned with it), the
shoulder angle is horizontal flexion (> 0 swings the arm forward, about +z), the elbow angle is arm26's
elbow flexion (about +z); both axes are arm26's, projected on the vertical (3.4 and 3.5 deg off). Gravity
(the problem file's) is normal to this plane, so the arm is supported in it: gravity does no work and
puts no moment about the joint axes.

Shoulder muscles of the horizontal plane, absent from arm26: the anterior deltoid (DELT1) and the clavicular
pectoralis major (PECM1), horizontal flexors, and the posterior deltoid (DELT3), a horizontal extensor, with
Holzbaur et al. (2005)'s parameters as the CusToM toolbox lists them (``SOURCE_SHOULDER``). Their 3D paths wrap
the humeral head, which a planar model of fixed points cannot, so each path is a surrogate (``SHOULDER_PATHS``):
origin on the thorax, a via point on the humeral head (the wrap's stand-in, fixed in the humerus), insertion
on the humerus. The via point and the origin's direction were chosen (grid search) to give the largest
smallest moment arm over 0-120 deg of horizontal flexion with the fibre between 0.7 and 1.35 optimal
lengths; the origin's distance is set here so that the fibre is at its optimal length at 60 deg
(l_MT = l_ts + l_opt cos(alpha)). Moment arms (cm, 0 / 60 / 120 deg): DELT1 1.5 / 3.0 / 1.5, PECM1 2.0 / 3.9 /
2.0, DELT3 -1.7 / -3.3 / -1.8 (the constant-moment-arm planar arm model of J Neurosci 29:12606, 2009,
Table 1, uses ±5.4 cm for its single-joint shoulder pair).

Hand: a ``hand`` frame at the grip, ``GRIP_BEYOND_WRIST`` beyond arm26's radial styloid marker along the
forearm, in the plane. Crank (environment bodies, massless: its inertia and damping are the problem file's
``external_load``): ``crank_x`` and ``crank_y`` slide the crank's centre in the plane (world x forward, y
left, from the shoulder centre), ``crank`` turns the link ``crank_arm`` about +z (0 = handle pointing forward,
+x; counterclockwise seen from above > 0), ``crank_radius`` sets the handle ``handle`` out along the crank
arm. The problem file fixes crank_x, crank_y and crank_radius (``[model] fixed_joints``): a fixed
environment joint is a support, its inverse-dynamics row is not imposed.

The world origin is on the floor below the shoulder centre, which is ``SHOULDER_HEIGHT`` above it (for
display only: nothing depends on it with gravity normal to the plane).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.builders.base import ARM_MUSCLES, SOURCE_ARM, ModelSpec, muscle_vmax, rot_z, spec_to_urdf, unrotated
from iid_pin.model.muscles import Muscle, PathPoint
from iid_pin.model.urdf_tree import TreeJoint, TreeLink
from iid_pin.opensim.reader import parse_osim

SHOULDER_HEIGHT = 1.05      # m above the floor: a seated adult (display only)
GRIP_BEYOND_WRIST = 0.07    # m from the radial styloid to the middle of a power grip (about half the palm)
# Horizontal flexion range from the frontal plane (0 = arm pointing to the side): the usual clinical ranges
# are about 130 deg of horizontal adduction and 30-45 deg of horizontal abduction, measured from 90 deg of
# abduction.
SHOULDER_RANGE_DEG = (-30.0, 130.0)
SOURCE_SHOULDER = ("Holzbaur, Murray & Delp 2005 (Ann Biomed Eng 33:829) as listed by the CusToM toolbox, "
                   "anmuller/CusToM@b26659af Functions/Models/Muscles/ShoulderMuscles.m (BSD-3)")
# F_max (N), l_opt (m), l_ts (m), pennation (rad), from SOURCE_SHOULDER; v_max 10 l_opt/s (as the jumpers' DELT1)
SHOULDER_MUSCLES = {
    "DELT1": (1218.9, 0.0976, 0.093, 0.38397),
    "DELT3": (201.6, 0.1367, 0.038, 0.31416),
    "PECM1": (444.3, 0.1442, 0.0028, 0.29671),
}
# Surrogate paths (see the module docstring): insertion and via point in the humerus frame (x, y; m), the
# origin's direction on the thorax (deg from +x, counterclockwise seen from above). DELT1's insertion is
# Holzbaur's DELT1 humerus point (the deltoid tuberosity, as in the jumpers), DELT3's the same point on the
# posterior side, PECM1's the crest of the greater tubercle about 6 cm below the head centre (estimate).
SHOULDER_PATHS = {
    "DELT1": {"insertion": (0.00896, -0.11883), "via": (0.0193, -0.0230), "origin_direction_deg": 90.0},
    "DELT3": {"insertion": (-0.00896, -0.11883), "via": (-0.0345, -0.0061), "origin_direction_deg": 180.0},
    "PECM1": {"insertion": (0.015, -0.06), "via": (0.0200, -0.0346), "origin_direction_deg": 80.0},
}
OPTIMAL_AT_DEG = 60.0       # shoulder angle where each surrogate's fibre is at its optimal length
CRANK_RANGES = {"crank_x": (0.1, 1.0), "crank_y": (-0.8, 0.8), "crank_radius": (0.02, 0.4)}   # m
Z = np.array([0.0, 0.0, 1.0])
THORAX_COLOR = (0.75, 0.72, 0.68, 1.0)
HANDLE_COLOR = (0.2, 0.2, 0.2, 1.0)


def styloid(arm_path: str | Path) -> np.ndarray:
    """arm26's ``r_radius_styloid`` marker in the r_ulna_radius_hand frame (m)."""
    root = ET.parse(str(arm_path)).getroot()
    for marker in root.iter("Marker"):
        if marker.get("name") == "r_radius_styloid":
            text = marker.findtext("location")
            if text is not None:
                return np.array([float(x) for x in text.split()])
    raise UserError("no marker r_radius_styloid with a <location>", file=str(arm_path), key="MarkerSet")


def _path_length(origin: np.ndarray, points_humerus: list, shoulder: float) -> float:
    """Length of origin (thorax) -> points (humerus frame) at a shoulder angle."""
    world = [origin] + [rot_z(shoulder) @ p for p in points_humerus]
    return float(sum(np.linalg.norm(b - a) for a, b in zip(world[:-1], world[1:])))


def shoulder_surrogate(name: str) -> Muscle:
    """A single-joint shoulder muscle of the horizontal plane: thorax origin at the distance along its
    direction that puts the fibre at optimal length at ``OPTIMAL_AT_DEG``."""
    f_max, l_opt, l_ts, pennation = SHOULDER_MUSCLES[name]
    path = SHOULDER_PATHS[name]
    via, insertion = (np.array([*path[k], 0.0]) for k in ("via", "insertion"))
    angle = math.radians(path["origin_direction_deg"])
    direction = np.array([math.cos(angle), math.sin(angle), 0.0])
    target = l_ts + l_opt * math.cos(pennation)
    q = math.radians(OPTIMAL_AT_DEG)
    lo, hi = np.linalg.norm(via) * 1.01, 1.0
    if _path_length(lo * direction, [via, insertion], q) > target:
        raise UserError("the via point and insertion alone are longer than the musculotendon", key=f"muscle {name}")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _path_length(mid * direction, [via, insertion], q) < target else (lo, mid)
    origin = 0.5 * (lo + hi) * direction
    return Muscle(name, f_max, l_opt, l_ts, pennation, 10.0,
                  (PathPoint("thorax", origin), PathPoint("upper_arm", via), PathPoint("upper_arm", insertion)),
                  f"{SOURCE_SHOULDER} {name}",
                  f"surrogate planar path: thorax origin, via point on the humeral head, insertion on the humerus; "
                  f"fibre at optimal length at {OPTIMAL_AT_DEG:g} deg of horizontal flexion")


def _arm26_muscles(arm) -> list:
    """arm26's 6 muscles in our frames: scapula (base) points on the thorax, others on their bone."""
    shoulder, elbow = arm.joints["r_shoulder"], arm.joints["r_elbow"]
    lateral = np.array([0.0, 0.0, elbow.parent_offset[2]])

    def point(body: str, p: np.ndarray) -> PathPoint:
        if body == "base":
            return PathPoint("thorax", p - shoulder.parent_offset)
        if body == "r_humerus":
            return PathPoint("upper_arm", p.copy())
        return PathPoint("forearm", p + lateral)

    muscles = []
    for name in ARM_MUSCLES:
        om = arm.muscles[name]
        if any(p.kind != "fixed" for p in om.points):
            raise UserError("unexpected non-fixed path point", file=arm.path, key=f"muscle {name}")
        muscles.append(Muscle(name, om.max_isometric_force, om.optimal_fiber_length, om.tendon_slack_length,
                              om.pennation_angle, muscle_vmax(om, arm), tuple(point(p.body, p.location) for p in om.points),
                              f"{SOURCE_ARM} {name}", "wrap objects dropped: straight segments between the path points"))
    return muscles


def arm_crank_spec(arm_path: str | Path) -> ModelSpec:
    """The arm, its muscles and the crank (see the module docstring)."""
    arm = unrotated(parse_osim(arm_path))
    shoulder, elbow = arm.joints["r_shoulder"], arm.joints["r_elbow"]
    humerus, forearm = arm.bodies["r_humerus"], arm.bodies["r_ulna_radius_hand"]
    lateral = np.array([0.0, 0.0, elbow.parent_offset[2]])
    elbow_centre = np.array([elbow.parent_offset[0], elbow.parent_offset[1], 0.0])
    wrist = styloid(arm_path)
    along = np.array([wrist[0], wrist[1], 0.0]) / math.hypot(wrist[0], wrist[1])
    grip = np.array([wrist[0], wrist[1], 0.0]) + GRIP_BEYOND_WRIST * along
    torso_box = ("box", (0.22, 0.34, 0.55), (-0.06, 0.19, -0.2), THORAX_COLOR)
    links = [
        TreeLink("world"),
        TreeLink("thorax", note="fixed thorax (massless: it does not move); origin at the shoulder centre",
             visuals=(torso_box,)),
        TreeLink("upper_arm", humerus.mass, humerus.com.copy(), humerus.inertia.copy(), "arm26 r_humerus (one arm)"),
        TreeLink("forearm", forearm.mass, forearm.com + lateral, forearm.inertia.copy(),
             "arm26 r_ulna_radius_hand (forearm and hand, one arm)"),
        TreeLink("hand", note="the grip on the handle"),
        TreeLink("crank_slide", note="massless: the crank centre's forward slide"),
        TreeLink("crank_base", note="massless: the crank centre"),
        TreeLink("crank_arm", note="massless crank arm: its inertia and damping are in the problem file"),
        TreeLink("handle", note="massless handle", visuals=(("sphere", (0.018,), (0.0, 0.0, 0.0), HANDLE_COLOR),)),
    ]
    height = np.array([0.0, 0.0, SHOULDER_HEIGHT])
    lo, hi = (math.radians(x) for x in SHOULDER_RANGE_DEG)
    el = elbow.coordinates[0]
    joints = [
        TreeJoint("thorax_joint", "fixed", "world", "thorax", height, note=f"shoulder centre {SHOULDER_HEIGHT:g} m above the floor"),
        TreeJoint("shoulder", "revolute", "thorax", "upper_arm", np.zeros(3), Z.copy(), lo, hi,
              note="horizontal flexion from the frontal plane (arm26 r_shoulder_elev turned into the horizontal "
                   "plane; axis projected on the vertical)"),
        TreeJoint("elbow", "revolute", "upper_arm", "forearm", elbow_centre, Z.copy(), float(el.lower), float(el.upper),
              note="arm26 r_elbow_flex (axis projected on the vertical; range of arm26)"),
        TreeJoint("hand_joint", "fixed", "forearm", "hand", grip,
              note=f"grip {GRIP_BEYOND_WRIST:g} m beyond arm26's r_radius_styloid marker along the forearm"),
        TreeJoint("crank_x", "prismatic", "world", "crank_slide", height, np.array([1.0, 0.0, 0.0]),
              *CRANK_RANGES["crank_x"], note="crank centre, forward of the shoulder centre (fixed in a problem)"),
        TreeJoint("crank_y", "prismatic", "crank_slide", "crank_base", np.zeros(3), np.array([0.0, 1.0, 0.0]),
              *CRANK_RANGES["crank_y"], note="crank centre, left of the shoulder centre (fixed in a problem)"),
        TreeJoint("crank", "revolute", "crank_base", "crank_arm", np.zeros(3), Z.copy(), -4 * math.pi, 4 * math.pi,
              note="crank angle: 0 = handle forward (+x), counterclockwise seen from above > 0"),
        TreeJoint("crank_radius", "prismatic", "crank_arm", "handle", np.zeros(3), np.array([1.0, 0.0, 0.0]),
              *CRANK_RANGES["crank_radius"], note="crank radius (fixed in a problem)"),
    ]
    muscles = _arm26_muscles(arm) + [shoulder_surrogate(name) for name in SHOULDER_MUSCLES]
    notes = ("one right arm in the horizontal plane at shoulder height (arm26 turned 90 deg about the forward "
             "axis), thorax fixed; a massless crank with its centre and radius set by fixed joints",)
    return ModelSpec("arm_crank", tuple(links), tuple(joints), tuple(muscles), None, None, notes)


def build_arm_crank_urdf(arm_path: str | Path) -> str:
    """URDF text of the arm on the crank (not scalable at load time: the crank would scale with it)."""
    header = (f"Generated by scripts/build_models.py from {SOURCE_ARM} and {SOURCE_SHOULDER} "
              "(iid_pin/builders/arm_crank.py): one arm in the horizontal plane on a crank handle. "
              "Do not edit by hand: rerun the script.")
    return spec_to_urdf(arm_crank_spec(arm_path), header)
