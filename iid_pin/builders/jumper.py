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
``p_ours = C @ p_osim`` with ``C`` below. A rotation about OpenSim's +z is a rotation about our -y.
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
from dataclasses import dataclass, field, replace
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.model.anthropometry import ScaleFactors, scale_factors
from iid_pin.model.muscles import Muscle, PathPoint
from iid_pin.opensim.reader import OsimJoint, OsimModel, OsimMuscle, OsimPathPoint, moving_point_at_knot, parse_osim
from iid_pin.opensim.importer import ImportedModel, import_osim
from iid_pin.opensim.mapping import (MappedActuator, MappedBody, MappedCoordinate, MappedMuscle, MappedRoot,
                                       OpenSimMap, opensim_map_lines)

# OpenSim (x fwd, y up, z right) -> ours (x fwd, y left, z up)
C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

SOURCE_GAIT = "2D_gait.osim (opensim-org/opensim-core@0435b081, Apache-2.0)"
SOURCE_ARM = "arm26.osim (opensim-org/opensim-models@20a888b9, CC BY 3.0; Holzbaur et al. 2005)"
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
}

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

# How each 2D_gait leg muscle's ConditionalPathPoint / MovingPathPoint is approximated by a fixed point
# (applied by the importer, iid_pin.opensim.paths.rule_path; "fit" computed here by fit_moving_point).
#   "drop": the conditional point is left out (it is active only outside the jump range or adds little);
#   "keep": the conditional point is kept as a fixed via point at all postures;
#   ("knot", x): the moving point is frozen at its spline knot x (rad of the knee angle), tibia frame;
#   ("fit", lo, hi): the moving point is replaced by the fixed tibia point (x, y; z kept) whose path length
#       best matches (least squares) the OpenSim path's length at the spline knots in [lo, hi] (knee angle,
#       hip at 0), the OpenSim length being computed exactly from the knot values and the conditional point.
# Chosen by comparing lengths and moment arms with OpenSim over the jump range (tests/test_opensim_moment_arms.py).
LEG_PATH_APPROXIMATION = {
    "iliopsoas": {"psoas_r-P3": "drop"},
    "rect_fem": {"rect_fem_r-P2": "drop", "rect_fem_r-P3": ("fit", -2.0944, 0.0)},
    "vasti": {"vas_int_r-P3": "drop", "vas_int_r-P4": ("fit", -2.0944, 0.0)},
    "gastroc": {"med_gas_r-P2": "drop"},
}
LEG_MUSCLES = ("glut_max", "iliopsoas", "hamstrings", "rect_fem", "vasti", "bifemsh", "gastroc", "soleus", "tib_ant")
ARM_MUSCLES = ("TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA")


# ----------------------------------------------------------------------------------------------
# Our model description
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Link:
    name: str
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    note: str = ""
    visuals: tuple = ()     # (shape, size, xyz, rgba) for display: "box" (lx, ly, lz), "sphere" (r,)


@dataclass(frozen=True)
class Joint:
    name: str
    kind: str  # revolute | prismatic | fixed
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray = field(default_factory=lambda: np.zeros(3))
    lower: float = 0.0
    upper: float = 0.0
    note: str = ""
    rpy: np.ndarray = field(default_factory=lambda: np.zeros(3))   # origin rotation (roll, pitch, yaw), rad


def _path(points) -> tuple:
    """((link, xyz), ...) -> PathPoints."""
    return tuple(PathPoint(link, xyz) for link, xyz in points)


@dataclass(frozen=True)
class JumperSpec:
    name: str
    links: tuple
    joints: tuple
    muscles: tuple
    reference_height: float | None     # None: no <iid_reference> (a model that must not be scaled at load time)
    reference_mass: float | None
    notes: tuple = ()
    opensim: OpenSimMap | None = None


def _parallel_axis(d: np.ndarray) -> np.ndarray:
    return float(d @ d) * np.eye(3) - np.outer(d, d)


def combine(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """Rigid union of (mass, com, inertia-about-com) parts, all in one frame."""
    m = sum(p[0] for p in parts)
    c = sum(p[0] * p[1] for p in parts) / m
    inertia = sum(p[2] + p[0] * _parallel_axis(p[1] - c) for p in parts)
    return m, c, inertia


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
    exact = i_w + m_w * _parallel_axis(c_w - c) - sum(p[2] + p[0] * _parallel_axis(p[1] - c) for p in parts)
    if m <= 0 or exact[2, 2] <= 0:
        raise UserError("removing the arms from the torso leaves no mass or no sagittal inertia", key="torso")
    ratio = exact[2, 2] / i_w[2, 2]
    inertia = np.diag([i_w[0, 0] * ratio, i_w[1, 1] * ratio, exact[2, 2]])
    return m, c, inertia


def _sym(i: np.ndarray) -> np.ndarray:
    return 0.5 * (i + i.T)


# ----------------------------------------------------------------------------------------------
# The build
# ----------------------------------------------------------------------------------------------
def limb_offsets(gait: OsimModel, side: str) -> dict:
    """Per OpenSim leg body: position of its origin in the limb frame (origin at the hip, axes of the
    pelvis at q = 0), lateral measured from the hip plane."""
    s = side
    hip = gait.joints[f"hip_{s}"].parent_offset
    knee = gait.joints[f"knee_{s}"].parent_offset
    ankle = gait.joints[f"ankle_{s}"].parent_offset
    sub = gait.joints[f"subtalar_{s}"].parent_offset
    mtp = gait.joints[f"mtp_{s}"].parent_offset
    return {
        "pelvis": -hip,
        f"femur_{s}": np.zeros(3),
        f"tibia_{s}": knee.copy(),
        f"talus_{s}": knee + ankle,
        f"calcn_{s}": knee + ankle + sub,
        f"toes_{s}": knee + ankle + sub + mtp,
    }


def sagittal(v: np.ndarray) -> np.ndarray:
    return np.array([v[0], v[1], 0.0])


def _rot_z(q: float) -> np.ndarray:
    c, s = math.cos(q), math.sin(q)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def fit_moving_point(gait: OsimModel, om: OsimMuscle, moving: OsimPathPoint, lo: float, hi: float) -> np.ndarray:
    """Fixed tibia point replacing a knee MovingPathPoint (see LEG_PATH_APPROXIMATION, rule "fit").

    Points are put in the femur frame (hip and all other coordinates at 0); the OpenSim length at a knot
    x uses the moving point's knot values and the conditional points active at x (their range is read
    from the file). Least squares over the distinct knots (>= 0.01 rad apart) in [lo, hi].
    """
    from scipy.optimize import least_squares

    knee = gait.joints["knee_r"].parent_offset
    hip = gait.joints["hip_r"].parent_offset
    xs = sorted(set(float(x) for x in moving.functions["x"].x if lo - 1e-9 <= x <= hi + 1e-9))
    knots = [xs[0]]
    for x in xs[1:]:
        if x - knots[-1] >= 0.01:
            knots.append(x)

    def in_femur(p: OsimPathPoint, q: float, loc=None) -> np.ndarray:
        loc = p.location if loc is None else loc
        if p.body == "pelvis":
            return loc - hip
        if p.body.startswith("femur"):
            return loc
        return knee + _rot_z(q) @ loc

    def opensim_length(q: float) -> float:
        pts = []
        for p in om.points:
            if p.kind == "conditional" and not (p.range[0] <= q <= p.range[1]):
                continue
            pts.append(in_femur(p, q, moving_point_at_knot(p, q) if p is moving else None))
        return float(sum(np.linalg.norm(b - a) for a, b in zip(pts[:-1], pts[1:])))

    fixed_before = [p for p in om.points if p.kind == "fixed" and om.points.index(p) < om.points.index(moving)]
    target = np.array([opensim_length(q) for q in knots])

    def residual(xy: np.ndarray) -> np.ndarray:
        pt = np.array([xy[0], xy[1], moving.location[2]])
        out = []
        for q in knots:
            pts = [in_femur(p, q) for p in fixed_before] + [knee + _rot_z(q) @ pt]
            out.append(sum(np.linalg.norm(b - a) for a, b in zip(pts[:-1], pts[1:])))
        return np.array(out) - target

    sol = least_squares(residual, moving.location[:2], xtol=1e-12, ftol=1e-12, gtol=1e-12)
    return np.array([sol.x[0], sol.x[1], moving.location[2]])


def foot_floor(gait: OsimModel, off: dict) -> tuple[float, float, float]:
    """(floor y, heel x, toe x) in the limb frame, from the right foot's contact spheres: the floor touches
    the lower sphere at q = 0 (the heel sphere's bottom is 6 mm higher; both contact points are put on the floor).
    The support runs from the back of the heel sphere to the front of the forefoot sphere (centre ∓ radius):
    the extent over which those spheres can carry load, i.e. the sole from heel pad to metatarsal heads."""
    heel_b, heel_p, heel_r = gait.spheres["heel_r"]
    toe_b, toe_p, toe_r = gait.spheres["front_r"]
    heel = off[heel_b] + heel_p
    toe = off[toe_b] + toe_p
    floor = min(heel[1] - heel_r, toe[1] - toe_r)
    return floor, heel[0] - heel_r, toe[0] + toe_r


def unrotated(model: OsimModel) -> OsimModel:
    """``model`` if no joint frame is rotated (the construction here assumes parallel body axes at q = 0)."""
    for j in model.joints.values():
        if np.any(j.parent_orientation != 0.0) or np.any(j.child_orientation != 0.0):
            raise UserError("rotated joint frames are not supported", file=model.path, key=f"joint {j.name}")
    return model


def build_spec(gait_path: str | Path, arm_path: str | Path | None = None, with_arms: bool = False) -> JumperSpec:
    """Assemble the SVJ (``with_arms=False``) or SVJA model at the OpenSim model's own size."""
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
    links = [Link("world"), Link("root_x_link"), Link("root_z_link"), Link("toe_pivot")]
    lumped = {}
    for link_name, bodies in (("foot", ("talus", "calcn", "toes")), ("shank", ("tibia",)), ("thigh", ("femur",))):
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
        "foot": "2D_gait talus+calcn+toes, both feet",
        "shank": "2D_gait tibia, both legs",
        "thigh": "2D_gait femur, both legs",
        "pelvis": "2D_gait pelvis",
        "torso": "2D_gait torso (head, arms, trunk)" if arm is None else "2D_gait torso minus 2 arm26 arms",
        "upper_arm": "arm26 r_humerus, both arms",
        "forearm": "arm26 r_ulna_radius_hand, both arms",
    }
    order = ["foot", "shank", "thigh", "pelvis", "torso"] + (["upper_arm", "forearm"] if arm is not None else [])
    for name in order:
        m, c, inertia = lumped[name]
        links.append(Link(name, float(m), C @ c, _sym(C @ inertia @ C.T), body_notes[name]))
    for fname in ("heel", "toe", "sole"):
        links.append(Link(fname))

    # ---- joints
    y, ny = np.array([0.0, 1.0, 0.0]), np.array([0.0, -1.0, 0.0])

    def rng(j: OsimJoint) -> tuple[float, float]:
        return float(j.coordinates[0].lower), float(j.coordinates[0].upper)

    pelvis_coords = {c.name: (c.lower, c.upper) for c in gait.joints["groundPelvis"].coordinates}
    toe_offset = np.array([toe_x - o_foot[0], 0.0, 0.0])
    joints = [
        Joint("root_x", "prismatic", "world", "root_x_link", np.zeros(3), np.array([1.0, 0, 0]), *pelvis_coords["pelvis_tx"],
              note="range of 2D_gait pelvis_tx"),
        Joint("root_z", "prismatic", "root_x_link", "root_z_link", np.zeros(3), np.array([0, 0, 1.0]), *pelvis_coords["pelvis_ty"],
              note="range of 2D_gait pelvis_ty"),
        Joint("root_pitch", "revolute", "root_z_link", "toe_pivot", toe_offset.copy(), y.copy(),
              *pelvis_coords["pelvis_tilt"],
              note="foot pitch about the toe (forefoot) point: > 0 lifts the heel; range of 2D_gait pelvis_tilt"),
        Joint("toe_pivot_joint", "fixed", "toe_pivot", "foot", -toe_offset,
              note="back from the pivot at the toe to the foot origin (on the sole below the ankle)"),
        Joint("ankle_angle", "revolute", "foot", "shank", C @ (sagittal(ankle_r) - o_foot), y.copy(), *rng(gait.joints["ankle_r"]),
              note="2D_gait ankle_r (reversed: child is the shank)"),
        Joint("knee_angle", "revolute", "shank", "thigh", C @ (sagittal(knee_r) - sagittal(ankle_r)), y.copy(),
              *rng(gait.joints["knee_r"]), note="2D_gait knee_r, a pin joint (fixed knee centre)"),
        Joint("hip_flexion", "revolute", "thigh", "pelvis", C @ (-sagittal(knee_r)), y.copy(), *rng(gait.joints["hip_r"]),
              note="2D_gait hip_r (reversed: child is the pelvis)"),
        Joint("lumbar_extension", "revolute", "pelvis", "torso", C @ (sagittal(lumbar) - sagittal(hip_r)), ny.copy(),
              *rng(gait.joints["lumbar"]), note="2D_gait lumbar"),
    ]
    if arm is not None:
        sh, el = arm.joints["r_shoulder"], arm.joints["r_elbow"]
        joints += [
            Joint("shoulder_elev", "revolute", "torso", "upper_arm", C @ shoulder_torso, ny.copy(), *rng(sh),
                  note="arm26 r_shoulder_elev; axis projected on the sagittal normal; centre from " + SOURCE_RAJAGOPAL),
            Joint("elbow_flex", "revolute", "upper_arm", "forearm", C @ sagittal(el.parent_offset), ny.copy(), *rng(el),
                  note="arm26 r_elbow_flex; axis projected on the sagittal normal"),
        ]
    joints += [
        Joint("heel_joint", "fixed", "foot", "heel", np.array([heel_x - o_foot[0], 0.0, 0.0]),
              note="back of the 2D_gait heel contact sphere, on the floor"),
        Joint("toe_joint", "fixed", "foot", "toe", np.array([toe_x - o_foot[0], 0.0, 0.0]),
              note="front of the 2D_gait forefoot contact sphere, on the floor"),
        Joint("sole_joint", "fixed", "foot", "sole", np.zeros(3), note="below the ankle centre, on the floor"),
    ]

    # ---- muscles
    muscles = []
    for base in LEG_MUSCLES:
        m = gait_in.muscle(f"{base}_r")
        notes_m = [_rule_note(p, LEG_PATH_APPROXIMATION[base][p.name]) for p in gait.muscles[m.name].points
                   if p.kind != "fixed"]
        muscles.append(Muscle(
            base, 2.0 * m.max_isometric_force, m.optimal_fiber_length, m.tendon_slack_length, m.pennation_angle,
            muscle_vmax(gait.muscles[m.name], gait),
            _path(leg_point(p.link, C.T @ np.array(p.position)) for p in m.points),
            f"{SOURCE_GAIT} {m.name}, force x2 (both legs)", "; ".join(notes_m) or "exact (fixed path points only)",
        ))
    for base, d in TRUNK_MUSCLES.items():
        pts = tuple(trunk_point(b, np.array(p) * (s_pelvis if b == "pelvis" else s_torso)) for b, p in d["points"])
        muscles.append(Muscle(
            base, 2.0 * d["max_isometric_force"], d["optimal_fiber_length"], d["tendon_slack_length"], d["pennation_angle"],
            d["max_contraction_velocity"], _path(pts), f"{SOURCE_GAIT2392} {base}_r, force x2 (both sides)",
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
                _path(arm_point(p.link, C.T @ np.array(p.position)) for p in m.points),
                f"{SOURCE_ARM} {name}, force x2 (both arms)", "wrap objects dropped: straight segments between the path points",
            ))
        ins = np.array(HOLZBAUR_DELT1_INSERTION_HUMERUS[0])
        for name, d in SHOULDER_MUSCLES.items():
            muscles.append(_shoulder_surrogate(name, d, ins, shoulder_torso))
    ref_h = _reference_height(off["r"], floor_y, shoulder_torso, lumbar, hip_r, lit["winter_height_ratio"])
    total = sum(link.mass for link in links)
    osim_map = _opensim_map(gait, off, link_origin, leg_link, hip_r)
    return JumperSpec("svja" if with_arms else "svj", tuple(links), tuple(joints), tuple(muscles), ref_h, total, tuple(notes),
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


def _rule_note(p, rule) -> str:
    """The path note of one LEG_PATH_APPROXIMATION rule."""
    if rule == "drop":
        return f"{p.kind} point {p.name} dropped"
    if rule == "keep":
        return f"{p.kind} point {p.name} kept as a fixed via point"
    if rule[0] == "knot":
        return f"{p.kind} point {p.name} frozen at knee_angle = {rule[1]} rad"
    return (f"{p.kind} point {p.name} replaced by the fixed tibia point fitting OpenSim's length "
            f"at the spline knots for knee_angle in [{rule[1]}, {rule[2]}]")


def muscle_vmax(om: OsimMuscle, model: OsimModel) -> float:
    """The muscle's max contraction velocity, which this builder needs from the file."""
    if om.max_contraction_velocity is None:
        raise UserError("no <max_contraction_velocity>", file=model.path, key=f"muscle {om.name}")
    return om.max_contraction_velocity


def _shoulder_surrogate(name: str, d: dict, insertion: np.ndarray, shoulder_torso: np.ndarray) -> Muscle:
    """Two-point shoulder muscle: insertion on the humerus, origin on the torso straight above it such that
    the musculotendon length at q = 0 is l_ts + l_opt cos(alpha) (fibre at optimal length, arm hanging)."""
    ins = np.array([d["side"] * abs(insertion[0]), insertion[1], insertion[2]])
    length = d["tendon_slack_length"] + d["optimal_fiber_length"] * math.cos(d["pennation_angle"])
    origin_torso = shoulder_torso + np.array([ins[0], ins[1] + length, ins[2]])
    return Muscle(
        name, 2.0 * d["max_isometric_force"], d["optimal_fiber_length"], d["tendon_slack_length"], d["pennation_angle"],
        d["max_contraction_velocity"], _path((("torso", C @ origin_torso), ("upper_arm", C @ ins))),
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


# ----------------------------------------------------------------------------------------------
# Scaling and writing
# ----------------------------------------------------------------------------------------------
def scale_spec(spec: JumperSpec, factors: ScaleFactors) -> JumperSpec:
    """The same model scaled geometrically (see iid_pin.model.anthropometry)."""
    if factors.is_identity:
        return spec
    s_l = factors.length
    links = tuple(replace(l, mass=l.mass * factors.mass, com=l.com * s_l, inertia=l.inertia * factors.inertia) for l in spec.links)
    joints = tuple(
        replace(j, origin=j.origin * s_l,
                lower=j.lower * (s_l if j.kind == "prismatic" else 1.0), upper=j.upper * (s_l if j.kind == "prismatic" else 1.0))
        for j in spec.joints
    )
    muscles = tuple(
        replace(m, max_isometric_force=m.max_isometric_force * factors.force, optimal_fiber_length=m.optimal_fiber_length * s_l,
                tendon_slack_length=m.tendon_slack_length * s_l, points=tuple(PathPoint(pt.link, pt.position * s_l) for pt in m.points))
        for m in spec.muscles
    )
    return replace(spec, links=links, joints=joints, muscles=muscles, reference_height=spec.reference_height * s_l,
                   reference_mass=spec.reference_mass * factors.mass,
                   opensim=spec.opensim and spec.opensim.scaled(s_l))


def _f(x: float) -> str:
    s = f"{float(x):.12g}"
    return "0" if s in ("-0", "0") else s


def _v(v) -> str:
    return " ".join(_f(x) for x in v)


def _visual_lines(visuals) -> list:
    """URDF <visual> elements (display only) of a link's (shape, size, xyz, rgba) tuples."""
    lines = []
    for shape, size, xyz, rgba in visuals:
        geometry = f'<box size="{_v(size)}"/>' if shape == "box" else f'<sphere radius="{_f(size[0])}"/>'
        lines += ["    <visual>", f'      <origin xyz="{_v(xyz)}" rpy="0 0 0"/>', f"      <geometry>{geometry}</geometry>",
                  f'      <material name=""><color rgba="{_v(rgba)}"/></material>', "    </visual>"]
    return lines


def spec_to_urdf(spec: JumperSpec, command: str = "scripts/build_models.py", header: str | None = None) -> str:
    """URDF text (deterministic) with the <muscles> and (if the spec has a reference size) <iid_reference>
    extension elements; ``header`` replaces the jumpers' provenance comment."""
    if header is None:
        header = (f"Generated by {command} from {SOURCE_GAIT}"
                  + (f" and {SOURCE_ARM}" if any(l.name == "upper_arm" for l in spec.links) else "")
                  + " and the literature tables in iid_pin/builders/jumper.py. Do not edit by hand: rerun the script.")
    out = ['<?xml version="1.0"?>', f"<!-- {header} -->", f'<robot name="{spec.name}">']
    if spec.reference_height is not None:
        out.append(f'  <iid_reference height="{_f(spec.reference_height)}" mass="{_f(spec.reference_mass)}"'
                   ' source="height: mean landmark height / Winter 2009 Fig. 4.1 ratio; mass: sum of link masses"/>')
    for note in spec.notes:
        out.append(f"  <!-- {note} -->")
    for link in spec.links:
        if link.mass == 0.0 and not link.visuals:
            out.append(f'  <link name="{link.name}"/>')
            continue
        out.append(f'  <link name="{link.name}">')
        if link.note or link.mass != 0.0:
            out.append(f"    <!-- {link.note} -->")
        if link.mass != 0.0:
            i = link.inertia
            out += [
                "    <inertial>",
                f'      <origin xyz="{_v(link.com)}" rpy="0 0 0"/>',
                f'      <mass value="{_f(link.mass)}"/>',
                f'      <inertia ixx="{_f(i[0, 0])}" ixy="{_f(i[0, 1])}" ixz="{_f(i[0, 2])}" iyy="{_f(i[1, 1])}" '
                f'iyz="{_f(i[1, 2])}" izz="{_f(i[2, 2])}"/>',
                "    </inertial>",
            ]
        out += _visual_lines(link.visuals)
        out.append("  </link>")
    for j in spec.joints:
        out.append(f'  <joint name="{j.name}" type="{j.kind}">')
        if j.note:
            out.append(f"    <!-- {j.note} -->")
        out += [f'    <parent link="{j.parent}"/>', f'    <child link="{j.child}"/>',
                f'    <origin xyz="{_v(j.origin)}" rpy="{_v(j.rpy)}"/>']
        if j.kind != "fixed":
            out += [f'    <axis xyz="{_v(j.axis)}"/>',
                    f'    <limit lower="{_f(j.lower)}" upper="{_f(j.upper)}" effort="0" velocity="0"/>']
        out.append("  </joint>")
    out.append("  <!-- Muscles (iid_pin extension, ignored by URDF parsers): SI units; points in link frames. -->")
    out.append("  <muscles>")
    for m in spec.muscles:
        out.append(
            f'    <muscle name="{m.name}" max_isometric_force="{_f(m.max_isometric_force)}" '
            f'optimal_fiber_length="{_f(m.optimal_fiber_length)}" tendon_slack_length="{_f(m.tendon_slack_length)}" '
            f'pennation_angle="{_f(m.pennation_angle)}" max_contraction_velocity="{_f(m.max_contraction_velocity)}" '
            f'source={quoteattr(m.source)} path_note={quoteattr(m.path_note)}>'
        )
        for pt in m.points:
            out.append(f'      <point link="{pt.link}" xyz="{_v(pt.position)}"/>')
        out.append("    </muscle>")
    out.append("  </muscles>")
    if spec.opensim is not None:
        out.append("  <!-- Where joints, links and muscles are in the source OpenSim model (iid_pin extension, "
                   "read by iid-pin export; docs/opensim.md). -->")
        out += opensim_map_lines(spec.opensim)
    out += ["</robot>", ""]
    return "\n".join(out)


def build_urdf(gait_path, arm_path=None, with_arms: bool = False, height: float | None = None,
               mass: float | None = None, urdf_dir: str | Path | None = None) -> str:
    """URDF text of SVJ/SVJA, scaled to (height m, mass kg) if given (None: the OpenSim model's size).
    ``urdf_dir``: the folder the URDF goes to, so that it names 2D_gait.osim relative to itself."""
    spec = build_spec(gait_path, arm_path, with_arms)
    if urdf_dir is not None:
        rel = os.path.relpath(os.path.abspath(gait_path), os.path.abspath(urdf_dir))
        spec = replace(spec, opensim=replace(spec.opensim, file=Path(rel).as_posix()))
    factors = scale_factors(spec.reference_height, spec.reference_mass, height, mass)
    return spec_to_urdf(scale_spec(spec, factors))
