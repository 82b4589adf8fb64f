"""The 2D_gait legs as the jumpers and the cyclist build them: where each leg body sits in the limb frame,
the foot's floor contact, and how each leg muscle's conditional and moving path points become fixed points
(``LEG_PATH_APPROXIMATION``)."""

from __future__ import annotations

import numpy as np

from iid_pin.builders.base import rot_z
from iid_pin.opensim.reader import OsimModel, OsimMuscle, OsimPathPoint, moving_point_at_knot

# How each 2D_gait leg muscle's ConditionalPathPoint / MovingPathPoint is approximated by a fixed point
# (applied by the importer, iid_pin.opensim.paths.rule_path; "fit" computed here by fit_moving_point).
#   "drop": the conditional point is left out (it is active only outside the jump range or adds little);
#   "keep": the conditional point is kept as a fixed via point at all postures;
#   ("knot", x): the moving point is frozen at its spline knot x (rad of the knee angle), tibia frame;
#   ("fit", lo, hi): the moving point is replaced by the fixed tibia point (x, y; z kept) whose path length
#       best matches (least squares) the OpenSim path's length at the spline knots in [lo, hi] (knee angle,
#       hip at 0), the OpenSim length being computed exactly from the knot values and the conditional point.
# Chosen by comparing lengths and moment arms with OpenSim over the jump range (tests/opensim/test_opensim_moment_arms.py).
LEG_PATH_APPROXIMATION = {
    "iliopsoas": {"psoas_r-P3": "drop"},
    "rect_fem": {"rect_fem_r-P2": "drop", "rect_fem_r-P3": ("fit", -2.0944, 0.0)},
    "vasti": {"vas_int_r-P3": "drop", "vas_int_r-P4": ("fit", -2.0944, 0.0)},
    "gastroc": {"med_gas_r-P2": "drop"},
}
LEG_MUSCLES = ("glut_max", "iliopsoas", "hamstrings", "rect_fem", "vasti", "bifemsh", "gastroc", "soleus", "tib_ant")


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
        return knee + rot_z(q) @ loc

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
            pts = [in_femur(p, q) for p in fixed_before] + [knee + rot_z(q) @ pt]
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


def rule_note(p, rule) -> str:
    """The path note of one LEG_PATH_APPROXIMATION rule."""
    if rule == "drop":
        return f"{p.kind} point {p.name} dropped"
    if rule == "keep":
        return f"{p.kind} point {p.name} kept as a fixed via point"
    if rule[0] == "knot":
        return f"{p.kind} point {p.name} frozen at knee_angle = {rule[1]} rad"
    return (f"{p.kind} point {p.name} replaced by the fixed tibia point fitting OpenSim's length "
            f"at the spline knots for knee_angle in [{rule[1]}, {rule[2]}]")
