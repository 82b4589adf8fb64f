"""Build the pedaling model urdf/cyclist.urdf: a seated rider, both legs, on a bicycle's crank and pedals.

Rider (from ``2D_gait.osim``, opensim-core, Apache-2.0, read by iid_pin.opensim.reader): the pelvis and torso
(welded to the world: the pelvis sits on the saddle, the trunk is held still), both legs with hip, knee and
ankle (subtalar and toes welded, as in the jumpers), segment masses and inertias, joint centres and ranges,
and the 9 DeGrooteFregly2016 muscles of each leg with one leg's max isometric force and the jumpers' path
approximations (``legs.LEG_PATH_APPROXIMATION``). The chain runs forward from the pelvis as in OpenSim:
``hip_flexion_s``, ``knee_angle_s``, ``ankle_angle_s`` (s = r, l) have OpenSim's names, signs and ranges and
rotate about our -y. Every joint centre keeps its OpenSim position, lateral offsets included, so each leg
moves in its own sagittal plane and every muscle point is OpenSim's. Scaled geometrically
(iid_pin.model.anthropometry) from the 2D_gait reference size of the jumpers (1.706 m, 62 kg) to the seed's
rider, 1.766 m and 69.8 kg.

Shoe and pedal (``BikeFit``): the spindle axis lies ``sole_thickness`` + ``cleat_stack`` below the bare sole
under the ball of the foot and ``cleat_setback`` behind it, fixed sizes (a shoe does not scale with the rider):
10 mm of sole (an estimate for a road cycling shoe's carbon sole and insole; the brief's range is 1-2 cm) and
15.8 mm from the shoe's underside to the spindle axis (Shimano Ultegra PD-R8000 pedal + SPD-SL cleat, the
stack heights tabulated by BikeRadar, "Which clipless road bike pedals have the lowest stack height?"), no
setback (the ball of the foot over the spindle, the usual cleat position). Each pedal body weighs 0.124 kg (half
the 248 g a pair Shimano claims for the PD-R8000: quoted from memory, an estimate to within ~10 %) with its
centre of mass on the spindle axis and the inertia of a 70 × 90 × 20 mm box (``PEDAL_INERTIA``, an estimate).

Bike (environment bodies; the crank massless: no source gives its inertia, and at a constant cadence the
crank's own inertia does no work): the ``crank`` joint turns the link ``crank_arms`` about +y at the bottom bracket, the world origin; its angle is 0 with
the right arm up (top dead centre of the right leg) and grows as the pedal goes forward and down; the arms
are ``crank_length`` long and half a turn apart. The joints ``pedal_r`` and ``pedal_l`` turn the links
``pedal_body_r`` and ``pedal_body_l`` (origin on the spindle axis) about +y, relative to the crank; a pedal's angle to the horizontal (toe down > 0) is crank + pedal joint angle. Each
foot's ``cleat_s`` frame is on the pedal spindle axis below the ball of the foot (the 2D_gait
metatarsophalangeal joint centre, projected on the sole, then moved by the shoe and pedal above).

Saddle geometry (``BikeFit``; all of it builder values, since moving the saddle moves a welded body):
the hip centres lie on the seat-tube line, ``seat_tube_angle_deg`` (73°, the most common road-frame seat
angle: Terry Bicycles, "Bicycle frame geometry", and Cyclefit, "Are current road bike frame geometries
outdated?", both report 73° as typical, range 72-74°) from the horizontal through the bottom bracket, at the
distance that flexes the knee ``knee_flexion_bdc_deg`` (30°, the middle of the 25-35° recommended for
saddle height: Holmes, Pruitt & Whalen 1994, Clin Sports Med 13:187; Bini, Hume & Croft 2011, Sports Med
41:463) with the right crank at bottom dead centre and the pedal at ``pedal_angle_bdc_deg`` toe down. The
pelvis is tilted forward by ``pelvis_tilt_deg`` (25°: seated road cyclists hold the pelvis 25-30° forward
of upright, LEOMO's "Pelvic Angle" reference of 60-65° to the horizontal for a normal seated posture).

Frames: OpenSim x forward, y up, z right; ours x forward, y left, z up (``base.C``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from iid_pin.base.errors import UserError
from iid_pin.builders.base import (C, SOURCE_GAIT, ModelSpec, combine, muscle_vmax, rot_y, sagittal, scale_spec,
                                   spec_to_urdf, symmetric, unrotated)
from iid_pin.builders.jumper import build_spec
from iid_pin.builders.legs import LEG_MUSCLES, LEG_PATH_APPROXIMATION, fit_moving_point, foot_floor, limb_offsets, rule_note
from iid_pin.model.anthropometry import scale_factors
from iid_pin.model.muscles import Muscle, PathPoint
from iid_pin.model.urdf_tree import TreeJoint, TreeLink
from iid_pin.opensim.reader import moving_point_at_knot, parse_osim

RIDER_HEIGHT, RIDER_MASS = 1.766, 69.8     # the seed's rider (Example II)
SIDES = ("r", "l")
# A clipless road pedal as a uniform box 70 mm long (x), 90 mm wide (y, along the spindle), 20 mm thick (z) of
# the pedal mass: an estimate (no maker publishes pedal inertias); I = m (a² + b²) / 12 about each axis.
PEDAL_INERTIA = (8.78e-5, 5.48e-5, 1.343e-4)
MINUS_Y = np.array([0.0, -1.0, 0.0])
PLUS_Y = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True)
class BikeFit:
    """Crank and saddle geometry (see the module docstring for the sources of the defaults)."""

    crank_length: float = 0.170             # m
    seat_tube_angle_deg: float = 73.0       # seat-tube line to the horizontal
    knee_flexion_bdc_deg: float = 30.0      # sets the saddle height
    pedal_angle_bdc_deg: float = 20.0       # foot angle (toe down) assumed at BDC when setting the saddle height
    pelvis_tilt_deg: float = 25.0           # forward (anterior) tilt from upright standing
    hip_distance: float | None = None       # m, bottom bracket to hip centre along the seat tube (None: from the knee)
    sole_thickness: float = 0.010           # m, shoe sole between the foot's plantar surface and the cleat
    cleat_stack: float = 0.0158             # m, shoe sole's underside to the pedal spindle axis (cleat + pedal)
    cleat_setback: float = 0.0              # m, spindle axis behind the metatarsal heads (along the sole)
    pedal_mass: float = 0.124               # kg per pedal, centre of mass on the spindle axis
    pedal_inertia: tuple = PEDAL_INERTIA    # kg m², per pedal about its centre of mass (x, y = spindle, z)

    def spindle_offset(self) -> np.ndarray:
        """The spindle axis relative to the bare sole below the metatarsal heads, foot frame (x forward, z up)."""
        return np.array([-self.cleat_setback, 0.0, -(self.sole_thickness + self.cleat_stack)])

    def check(self) -> None:
        for key, value, low, high in (("crank_length", self.crank_length, 0.1, 0.25),
                                      ("seat_tube_angle_deg", self.seat_tube_angle_deg, 60.0, 90.0),
                                      ("knee_flexion_bdc_deg", self.knee_flexion_bdc_deg, 5.0, 60.0),
                                      ("pedal_angle_bdc_deg", self.pedal_angle_bdc_deg, -30.0, 60.0),
                                      ("pelvis_tilt_deg", self.pelvis_tilt_deg, -10.0, 60.0)):
            if not low <= value <= high:
                raise UserError(f"must lie in [{low}, {high}], got {value}", key=key)
        if self.hip_distance is not None and not 0.4 <= self.hip_distance <= 1.2:
            raise UserError(f"must lie in [0.4, 1.2] m, got {self.hip_distance}", key="hip_distance")
        for key, value, low, high in (("sole_thickness", self.sole_thickness, 0.0, 0.05),
                                      ("cleat_stack", self.cleat_stack, 0.0, 0.05),
                                      ("cleat_setback", self.cleat_setback, -0.05, 0.1),
                                      ("pedal_mass", self.pedal_mass, 0.0, 1.0)):
            if not low <= value <= high:
                raise UserError(f"must lie in [{low}, {high}], got {value}", key=key)
        if len(self.pedal_inertia) != 3 or min(self.pedal_inertia) < 0.0:
            raise UserError(f"must be 3 principal moments >= 0, got {self.pedal_inertia}", key="pedal_inertia")


def _leg_links(gait, off: dict, side: str, floor_y: float) -> tuple[list, dict, np.ndarray]:
    """Thigh, shank, foot (talus + calcn + toes) and cleat links of one leg, their origins in the limb frame,
    and the cleat position in the foot frame (OpenSim axes)."""
    s = side
    origin = {"thigh": np.zeros(3), "shank": off[f"tibia_{s}"], "foot": off[f"talus_{s}"]}
    parts = {"thigh": ("femur",), "shank": ("tibia",), "foot": ("talus", "calcn", "toes")}
    links = []
    for link, bodies in parts.items():
        m, c, inertia = combine([(gait.bodies[f"{b}_{s}"].mass, off[f"{b}_{s}"] + gait.bodies[f"{b}_{s}"].com
                                  - origin[link], gait.bodies[f"{b}_{s}"].inertia) for b in bodies])
        links.append(TreeLink(f"{link}_{s}", float(m), C @ c, symmetric(C @ inertia @ C.T),
                          f"2D_gait {' + '.join(f'{b}_{s}' for b in bodies)}"))
    cleat = np.array([off[f"toes_{s}"][0], floor_y, 0.0]) - origin["foot"]
    links.append(TreeLink(f"cleat_{s}", note="sole below the 2D_gait mtp joint centre (ball of the foot)"))
    return links, origin, cleat


def _right_leg_muscles(gait, off: dict, origin: dict) -> list:
    """The 9 right-leg muscles in our link frames (one leg's force), paths as in the jumpers."""
    link_of = {"femur": "thigh_r", "tibia": "shank_r", "talus": "foot_r", "calcn": "foot_r", "toes": "foot_r"}
    origin_of = {"thigh_r": origin["thigh"], "shank_r": origin["shank"], "foot_r": origin["foot"]}

    def point(body: str, p: np.ndarray) -> PathPoint:
        if body == "pelvis":
            return PathPoint("pelvis", C @ p)
        link = link_of[body[:-2]]
        return PathPoint(link, C @ (off[body] + p - origin_of[link]))

    muscles = []
    for base in LEG_MUSCLES:
        om = gait.muscles[f"{base}_r"]
        rules = LEG_PATH_APPROXIMATION.get(base, {})
        points, notes = [], []
        for p in om.points:
            rule = "fixed" if p.kind == "fixed" else rules.get(p.name)
            if rule is None:
                raise UserError(f"no approximation rule for {p.kind} point {p.name}", key=f"muscle {base}")
            if rule in ("fixed", "keep"):
                points.append(point(p.body, p.location))
            elif rule[0] == "knot":
                points.append(point(p.body, moving_point_at_knot(p, rule[1])))
            elif rule != "drop":
                points.append(point(p.body, fit_moving_point(gait, om, p, rule[1], rule[2])))
            if rule != "fixed":
                notes.append(rule_note(p, rule))
        muscles.append(Muscle(f"{base}_r", om.max_isometric_force, om.optimal_fiber_length, om.tendon_slack_length,
                              om.pennation_angle, muscle_vmax(om, gait), tuple(points), f"{SOURCE_GAIT} {om.name}",
                              "; ".join(notes) or "exact (fixed path points only)"))
    return muscles


def _mirrored(muscle: Muscle, gait) -> Muscle:
    """The left-leg twin of a right-leg muscle (our y -> -y), checked against 2D_gait's left muscle."""
    name = muscle.name[:-2] + "_l"
    om = gait.muscles[name]
    for key in ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length", "pennation_angle"):
        if not math.isclose(getattr(om, key), getattr(muscle, key), rel_tol=1e-12, abs_tol=1e-12):
            raise UserError(f"left and right {key} differ: the model is not mirror-symmetric", key=f"muscle {name}")
    points = tuple(PathPoint(p.link[:-2] + "_l" if p.link.endswith("_r") else p.link,
                             np.array([p.position[0], -p.position[1], p.position[2]])) for p in muscle.points)
    return replace(muscle, name=name, points=points, source=f"{SOURCE_GAIT} {om.name}")


def rider_spec(gait_path: str | Path) -> ModelSpec:
    """Pelvis, torso and both legs with their muscles, at the OpenSim model's size; the pelvis is the root
    (no joint to the world yet)."""
    gait = unrotated(parse_osim(gait_path))
    off = {s: limb_offsets(gait, s) for s in SIDES}
    floor_y = foot_floor(gait, off["r"])[0]
    pelvis, torso = gait.bodies["pelvis"], gait.bodies["torso"]
    links = [TreeLink("world"),
             TreeLink("pelvis", pelvis.mass, C @ pelvis.com, C @ pelvis.inertia @ C.T, "2D_gait pelvis"),
             TreeLink("torso", torso.mass, C @ torso.com, C @ torso.inertia @ C.T, "2D_gait torso (head, arms, trunk)")]
    joints = [TreeJoint("lumbar", "fixed", "pelvis", "torso", C @ gait.joints["lumbar"].parent_offset,
                    note="2D_gait lumbar, welded at 0 (the trunk is held still on the handlebar)")]
    muscles, cleats = [], {}
    for s in SIDES:
        leg, origin, cleats[s] = _leg_links(gait, off[s], s, floor_y)
        links += leg

        def rng(name: str) -> tuple[float, float]:
            c = gait.joints[name].coordinates[0]
            return float(c.lower), float(c.upper)

        joints += [
            TreeJoint(f"hip_flexion_{s}", "revolute", "pelvis", f"thigh_{s}", C @ gait.joints[f"hip_{s}"].parent_offset,
                  MINUS_Y.copy(), *rng(f"hip_{s}"), note=f"2D_gait hip_{s}"),
            TreeJoint(f"knee_angle_{s}", "revolute", f"thigh_{s}", f"shank_{s}", C @ sagittal(origin["shank"]),
                  MINUS_Y.copy(), *rng(f"knee_{s}"), note=f"2D_gait knee_{s}, a pin joint"),
            TreeJoint(f"ankle_angle_{s}", "revolute", f"shank_{s}", f"foot_{s}",
                  C @ sagittal(origin["foot"] - origin["shank"]), MINUS_Y.copy(), *rng(f"ankle_{s}"),
                  note=f"2D_gait ankle_{s}"),
            TreeJoint(f"cleat_{s}_joint", "fixed", f"foot_{s}", f"cleat_{s}", C @ cleats[s],
                  note="sole below the ball of the foot: on the pedal spindle"),
        ]
        if s == "r":
            muscles += _right_leg_muscles(gait, off[s], origin)
    muscles += [_mirrored(m, gait) for m in muscles]
    notes = ("pelvis and torso welded to the world (the pelvis on the saddle)",)
    return ModelSpec("cyclist", tuple(links), tuple(joints), tuple(muscles), None, None, notes)


def shod(spec: ModelSpec, fit: BikeFit) -> ModelSpec:
    """The rider with each cleat frame moved from the bare sole below the metatarsal heads to the pedal
    spindle axis of ``fit`` (sole thickness and cleat stack below, setback behind); not scaled with the rider."""
    offset = fit.spindle_offset()
    if not offset.any():
        return spec
    note = (f"pedal spindle axis {fit.sole_thickness * 1e3:g} mm sole + {fit.cleat_stack * 1e3:g} mm cleat stack "
            f"below the sole, {fit.cleat_setback * 1e3:g} mm behind the ball of the foot")
    joints = tuple(replace(j, origin=j.origin + offset, note=note) if j.name in ("cleat_r_joint", "cleat_l_joint")
                   else j for j in spec.joints)
    return replace(spec, joints=joints)


def _joint(spec: ModelSpec, name: str) -> TreeJoint:
    return next(j for j in spec.joints if j.name == name)


def _segments(spec: ModelSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Right-leg thigh (hip -> knee) and shank (knee -> ankle) vectors (x, z), and the cleat in the foot frame."""
    return (_joint(spec, "knee_angle_r").origin[[0, 2]], _joint(spec, "ankle_angle_r").origin[[0, 2]],
            _joint(spec, "cleat_r_joint").origin)


def _bent(shank: np.ndarray, knee: float) -> np.ndarray:
    """The shank vector (x, z) turned about -y by the knee angle, in the thigh frame."""
    c, s = math.cos(knee), math.sin(knee)
    return np.array([shank[0] * c - shank[1] * s, shank[0] * s + shank[1] * c])


def ankle_at(spec: ModelSpec, cleat_world: np.ndarray, pedal_angle: float) -> np.ndarray:
    """Ankle centre (x, z) with the cleat at ``cleat_world`` and the foot at ``pedal_angle`` (toe down > 0)."""
    return cleat_world - (rot_y(pedal_angle) @ _segments(spec)[2])[[0, 2]]


def knee_angle_at(spec: ModelSpec, hip: np.ndarray, cleat_world: np.ndarray, pedal_angle: float) -> float:
    """Knee angle (rad, < 0 flexed) of the right leg with the hip centre at ``hip`` and the cleat at
    ``cleat_world`` (x, z), the foot at ``pedal_angle``: planar two-link inverse kinematics."""
    thigh, shank, _ = _segments(spec)
    reach = float(np.linalg.norm(ankle_at(spec, cleat_world, pedal_angle) - hip))
    knee = _joint(spec, "knee_angle_r")

    def gap(q: float) -> float:
        return float(np.linalg.norm(thigh + _bent(shank, q))) - reach

    if gap(knee.lower) > 0 or gap(-1e-3) < 0:
        raise UserError(f"the foot cannot reach the pedal (hip-ankle distance {reach:.3f} m)", key="hip_distance")
    return brentq(gap, knee.lower, -1e-3, xtol=1e-14)


def place_rider(spec: ModelSpec, fit: BikeFit) -> tuple[np.ndarray, float]:
    """The hip centre (x, z) relative to the bottom bracket and its distance along the seat-tube line: given,
    or the one at which the knee is ``knee_flexion_bdc_deg`` flexed at bottom dead centre."""
    angle = math.radians(fit.seat_tube_angle_deg)
    along = np.array([-math.cos(angle), math.sin(angle)])
    if fit.hip_distance is not None:
        return fit.hip_distance * along, fit.hip_distance
    thigh, shank, _ = _segments(spec)
    reach = float(np.linalg.norm(thigh + _bent(shank, -math.radians(fit.knee_flexion_bdc_deg))))
    ankle = ankle_at(spec, np.array([0.0, -fit.crank_length]), math.radians(fit.pedal_angle_bdc_deg))
    # |d·along − ankle| = reach, the root beyond the ankle's projection on the line
    b = float(along @ ankle)
    d = b + math.sqrt(b * b - float(ankle @ ankle) + reach * reach)
    return d * along, d


def bike_joints(spec: ModelSpec, fit: BikeFit, hip: np.ndarray) -> tuple[list, list]:
    """Links and joints of the bike and the saddle weld (world -> pelvis), around the scaled rider."""
    tilt = math.radians(fit.pelvis_tilt_deg)
    hip_in_pelvis = _joint(spec, "hip_flexion_r").origin
    rotated = rot_y(tilt) @ hip_in_pelvis
    pelvis_origin = np.array([hip[0] - rotated[0], 0.0, hip[1] - rotated[2]])
    r = fit.crank_length
    half_width = {s: float((rot_y(tilt) @ _joint(spec, f"hip_flexion_{s}").origin)[1]) for s in SIDES}
    links = [TreeLink("crank_arms", note="massless crank, both arms")]
    for s in SIDES:
        if fit.pedal_mass > 0.0:
            links.append(TreeLink(f"pedal_body_{s}", fit.pedal_mass, np.zeros(3), np.diag(fit.pedal_inertia),
                                  f"pedal body, {fit.pedal_mass:g} kg, centre of mass on the spindle axis"))
        else:
            links.append(TreeLink(f"pedal_body_{s}", note="massless pedal"))
    joints = [
        TreeJoint("saddle", "fixed", "world", "pelvis", pelvis_origin, rpy=np.array([0.0, tilt, 0.0]),
              note=f"pelvis on the saddle, tilted {fit.pelvis_tilt_deg:g} deg forward; hip centres "
                   f"{-hip[0]:.4f} m behind and {hip[1]:.4f} m above the bottom bracket"),
        TreeJoint("crank", "revolute", "world", "crank_arms", np.zeros(3), PLUS_Y.copy(), -2 * math.pi, 4 * math.pi,
              note="bottom bracket; 0 = right arm up (right TDC), > 0 = pedal forward and down"),
        TreeJoint("pedal_r", "revolute", "crank_arms", "pedal_body_r", np.array([0.0, half_width["r"], r]), PLUS_Y.copy(),
              -3 * math.pi, 3 * math.pi, note=f"right spindle, crank length {r:g} m; pedal angle = crank + pedal_r"),
        TreeJoint("pedal_l", "revolute", "crank_arms", "pedal_body_l", np.array([0.0, half_width["l"], -r]), PLUS_Y.copy(),
              -3 * math.pi, 3 * math.pi, note="left spindle, half a turn from the right; pedal angle = crank + pedal_l"),
    ]
    return links, joints


def build_cyclist_urdf(gait_path: str | Path, fit: BikeFit | None = None, height: float = RIDER_HEIGHT,
                       mass: float = RIDER_MASS) -> str:
    """URDF text of the rider (scaled to ``height`` m, ``mass`` kg) on the bike ``fit``."""
    fit = fit or BikeFit()
    fit.check()
    reference = build_spec(gait_path)      # the jumpers' 2D_gait reference size (same bodies)
    factors = scale_factors(reference.reference_height, reference.reference_mass, height, mass)
    rider = scale_spec(replace(rider_spec(gait_path), reference_height=reference.reference_height,
                               reference_mass=reference.reference_mass), factors)
    rider = shod(rider, fit)
    hip, distance = place_rider(rider, fit)
    knee = knee_angle_at(rider, hip, np.array([0.0, -fit.crank_length]), math.radians(fit.pedal_angle_bdc_deg))
    links, joints = bike_joints(rider, fit, hip)
    notes = rider.notes + (
        f"rider {height:g} m, {mass:g} kg (scaled from the 2D_gait reference {reference.reference_height:.4f} m, "
        f"{reference.reference_mass:.4f} kg); built at this size: do not scale at load time (the bike would scale)",
        f"fit: crank {fit.crank_length:g} m, seat tube {fit.seat_tube_angle_deg:g} deg, hip {distance:.4f} m from "
        f"the bottom bracket along it (knee {-math.degrees(knee):.4g} deg flexed at BDC with the pedal "
        f"{fit.pedal_angle_bdc_deg:g} deg toe down), pelvis tilted {fit.pelvis_tilt_deg:g} deg forward",
    ) + ((f"shoe and pedal: sole {fit.sole_thickness * 1e3:g} mm, cleat stack {fit.cleat_stack * 1e3:g} mm, "
          f"setback {fit.cleat_setback * 1e3:g} mm, pedal {fit.pedal_mass:g} kg",)
         if fit.spindle_offset().any() or fit.pedal_mass > 0.0 else ())
    spec = replace(rider, links=rider.links + tuple(links), joints=(joints[0],) + rider.joints + tuple(joints[1:]),
                   reference_height=None, reference_mass=None, notes=notes)
    header = (f"Generated by scripts/build_models.py from {SOURCE_GAIT} (iid_pin/builders/cyclist.py): "
              "a seated rider on a crank and pedals. Do not edit by hand: rerun the script.")
    return spec_to_urdf(spec, header=header)
