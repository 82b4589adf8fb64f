"""The OpenSim XML reader (iid_pin.opensim.reader) on the three OpenSim models the project uses.

Expected numbers were read by eye from the XML files named in each test's comments. 2D_gait.osim and
arm26.osim are the repo's copies in urdf/sources/; squatToStand_3dof9musc.osim is only in the shared data
folder (../shared next to the repo root), so its tests skip when that folder is absent.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from iid_pin.base.errors import UserError
from iid_pin.opensim.reader import (OsimFunction, evaluate, moving_point_at_knot, parse_osim, path_point_location,
                                   simm_spline, vec)

from tests.paths import ROOT, SHARED_DATA

GAIT = ROOT / "urdf" / "sources" / "2D_gait.osim"
ARM = ROOT / "urdf" / "sources" / "arm26.osim"
SQUAT = SHARED_DATA / "models" / "opensim" / "squatToStand_3dof9musc.osim"


def _coords(model) -> dict:
    return {c.name: (c.lower, c.upper) for j in model.joints.values() for c in j.coordinates}


@pytest.fixture(scope="module")
def gait():
    return parse_osim(GAIT)


@pytest.fixture(scope="module")
def arm():
    return parse_osim(ARM)


@pytest.fixture(scope="module")
def squat():
    if not SQUAT.is_file():
        pytest.skip(f"{SQUAT} not found (the shared data folder ../shared next to the repo root is absent)")
    return parse_osim(SQUAT)


def test_2d_gait_bodies_joints_coordinates(gait):
    # 2D_gait.osim: 12 bodies, <mass> values sum to 62 kg (pelvis 9.7143336091724, torso 28.240278003209)
    assert len(gait.bodies) == 12
    assert sum(b.mass for b in gait.bodies.values()) == pytest.approx(62.0, abs=1e-9)
    assert gait.bodies["torso"].mass == pytest.approx(28.240278003209)
    assert len(gait.joints) == 12
    assert gait.joints["groundPelvis"].type == "PlanarJoint"
    assert (gait.joints["knee_r"].parent, gait.joints["knee_r"].child) == ("femur_r", "tibia_r")
    assert gait.joints["mtp_r"].type == "WeldJoint" and gait.joints["mtp_r"].coordinates == ()
    coords = _coords(gait)
    assert set(coords) == {"pelvis_tilt", "pelvis_tx", "pelvis_ty", "hip_flexion_l", "hip_flexion_r", "knee_angle_l",
                           "knee_angle_r", "ankle_angle_l", "ankle_angle_r", "lumbar"}
    # 2D_gait.osim <range> of knee_angle_r, ankle_angle_r, pelvis_tx
    np.testing.assert_allclose(coords["knee_angle_r"], (-2.094395102393195, 0.174532925199433))
    np.testing.assert_allclose(coords["ankle_angle_r"], (-0.698131700797732, 0.523598775598299))
    np.testing.assert_allclose(coords["pelvis_tx"], (-5.0, 5.0))
    np.testing.assert_allclose(gait.gravity, (0.0, -9.80665, 0.0))
    # 2D_gait.osim: 4 contact spheres, heel_r on calcn_r with radius 0.035
    assert len(gait.spheres) == 4
    assert gait.spheres["heel_r"][0] == "calcn_r" and gait.spheres["heel_r"][2] == pytest.approx(0.035)


def test_2d_gait_muscles(gait):
    # 2D_gait.osim: 18 DeGrooteFregly2016Muscle (9 per leg)
    assert len(gait.muscles) == 18
    assert {m.type for m in gait.muscles.values()} == {"DeGrooteFregly2016Muscle"}
    sol = gait.muscles["soleus_r"]  # 2D_gait.osim soleus_r
    assert sol.max_isometric_force == 5137.0
    assert sol.optimal_fiber_length == pytest.approx(0.0481705511245028)
    assert sol.tendon_slack_length == pytest.approx(0.240852755622514)
    assert sol.pennation_angle == pytest.approx(0.43633231)
    assert sol.max_contraction_velocity == 10.0
    assert [p.name for p in sol.points] == ["soleus_r-P1", "soleus_r-P2"]
    kinds = {m.name: [p.kind for p in m.points] for m in gait.muscles.values()}
    assert kinds["vasti_r"] == ["fixed", "fixed", "conditional", "moving"]
    assert kinds["iliopsoas_r"] == ["fixed", "fixed", "conditional", "fixed", "fixed"]
    assert sum(k.count("moving") for k in kinds.values()) == 4
    assert sum(k.count("conditional") for k in kinds.values()) == 8
    # 2D_gait.osim vas_int_r-P3: ConditionalPathPoint on femur_r, knee_angle_r in [-2.61799, -1.42]
    cond = gait.muscles["vasti_r"].points[2]
    assert (cond.name, cond.body, cond.coordinate) == ("vas_int_r-P3", "femur_r", "knee_angle_r")
    np.testing.assert_allclose(cond.range, (-2.61799, -1.42))
    # 2D_gait.osim rect_fem_r-P3: MovingPathPoint on tibia_r, MultiplierFunction(SimmSpline) scale 0.966732152034662
    mov = gait.muscles["rect_fem_r"].points[2]
    assert (mov.name, mov.body, mov.kind) == ("rect_fem_r-P3", "tibia_r", "moving")
    assert mov.coordinates == {"x": "knee_angle_r", "y": "knee_angle_r", "z": "knee_angle_r"}
    fx = mov.functions["x"]
    assert fx.kind == "spline" and len(fx.x) == 17 and fx.scale == pytest.approx(0.966732152034662)
    assert (fx.x[0], fx.y[0]) == (-2.0944, 0.0155805)


def test_component_paths(gait, arm):
    """State and control names are component paths: 2D_gait lists its muscles and lumbarAct under
    <components> (/vasti_r), arm26 under <ForceSet> (/forceset/BIClong); joints and bodies in their sets."""
    assert gait.muscles["vasti_r"].path == "/vasti_r" and arm.muscles["BIClong"].path == "/forceset/BIClong"
    assert gait.joints["groundPelvis"].coordinate_path("pelvis_tilt") == "/jointset/groundPelvis/pelvis_tilt"
    assert gait.bodies["calcn_l"].path == "/bodyset/calcn_l"
    act = gait.actuators["lumbarAct"]
    assert (act.path, act.coordinate, act.optimal_force) == ("/lumbarAct", "lumbar", 1.0)
    assert arm.actuators == {}


def test_path_point_evaluation(gait):
    mov = gait.muscles["rect_fem_r"].points[2]
    fx, fy = mov.functions["x"], mov.functions["y"]
    for k in (0, 5, 10, 16):
        at_knot = path_point_location(mov, {"knee_angle_r": fx.x[k]})
        np.testing.assert_allclose(at_knot[:2], (fx.scale * fx.y[k], fy.scale * fy.y[k]), rtol=1e-12)
        np.testing.assert_allclose(moving_point_at_knot(mov, fx.x[k]), at_knot, rtol=1e-12)
    # at knee 0 the file's nominal <location> is the spline value (0.0617576 * scale)
    np.testing.assert_allclose(path_point_location(mov, {"knee_angle_r": 0.0}), mov.location, atol=1e-6)
    cond = gait.muscles["vasti_r"].points[2]
    assert path_point_location(cond, {"knee_angle_r": -0.5}) is None
    np.testing.assert_allclose(path_point_location(cond, {"knee_angle_r": -2.0}), cond.location)
    fixed = gait.muscles["soleus_r"].points[0]
    np.testing.assert_allclose(path_point_location(fixed, {}), fixed.location)


def test_arm26(arm):
    # arm26.osim: bodies base (mass 0), r_humerus 1.864572, r_ulna_radius_hand 1.534315
    assert set(arm.bodies) == {"base", "r_humerus", "r_ulna_radius_hand"}
    assert sum(b.mass for b in arm.bodies.values()) == pytest.approx(3.398887, abs=1e-12)
    coords = _coords(arm)
    assert set(coords) == {"r_shoulder_elev", "r_elbow_flex"}
    np.testing.assert_allclose(coords["r_shoulder_elev"], (-1.57079633, 3.14159265))
    np.testing.assert_allclose(coords["r_elbow_flex"], (0.0, 2.26892803))
    np.testing.assert_allclose(arm.gravity, (0.0, -9.8066, 0.0))  # sic: arm26.osim <gravity>
    elbow = arm.joints["r_elbow"]
    assert elbow.type == "CustomJoint" and (elbow.parent, elbow.child) == ("r_humerus", "r_ulna_radius_hand")
    rot1 = elbow.transform[0]
    assert rot1.name == "rotation1" and rot1.coordinates == ("r_elbow_flex",)
    assert evaluate(rot1.function, 0.7) == pytest.approx(0.7)  # LinearFunction coefficients "1 0"
    np.testing.assert_allclose(rot1.axis, elbow.axis)
    # arm26.osim: 6 Thelen2003Muscle; BIClong 624.3 N, l_opt 0.1157, l_ts 0.2723, 9 path points, wrap BIClonghh
    assert len(arm.muscles) == 6 and {m.type for m in arm.muscles.values()} == {"Thelen2003Muscle"}
    bic = arm.muscles["BIClong"]
    assert (bic.max_isometric_force, bic.optimal_fiber_length, bic.tendon_slack_length) == (624.3, 0.1157, 0.2723)
    assert bic.pennation_angle == 0.0 and bic.max_contraction_velocity == 10.0
    assert len(bic.points) == 9 and all(p.kind == "fixed" for p in bic.points)
    assert bic.wrap_objects == ("BIClonghh",)
    assert arm.muscles["TRIlong"].wrap_objects == ("TRI", "TRIlonghh", "TRIlongglen")


def test_squat_to_stand(squat):
    # squatToStand_3dof9musc.osim: 8 bodies incl. patella_r, masses sum to 53.2653 kg
    assert len(squat.bodies) == 8 and "patella_r" in squat.bodies
    assert sum(b.mass for b in squat.bodies.values()) == pytest.approx(53.2653, abs=1e-9)
    coords = _coords(squat)
    assert set(coords) == {"knee_angle_r", "knee_angle_r_beta", "ankle_angle_r", "hip_flexion_r"}
    np.testing.assert_allclose(coords["knee_angle_r"], (-2.0944, 0.0))
    np.testing.assert_allclose(coords["knee_angle_r_beta"], (-5.0, 5.0))
    np.testing.assert_allclose(coords["ankle_angle_r"], (-0.52359878, 0.6981317))
    np.testing.assert_allclose(coords["hip_flexion_r"], (-2.0943951, 0.52359878))
    # the chain is reversed: foot welded to ground, tibia parent of femur, femur parent of pelvis
    assert (squat.joints["foot_ground_r"].parent, squat.joints["foot_ground_r"].child) == ("ground", "calcn_r")
    assert (squat.joints["knee_r"].parent, squat.joints["knee_r"].child) == ("tibia_r", "femur_r")
    assert (squat.joints["hip_r"].parent, squat.joints["hip_r"].child) == ("femur_r", "pelvis")
    # rotated joint frames are read, not refused (ankle_r tibia_r_offset <orientation>0 -0.105208 0.0186622)
    np.testing.assert_allclose(squat.joints["ankle_r"].parent_orientation, (0.0, -0.105208, 0.0186622))
    knee = squat.joints["knee_r"]
    assert [t.function.kind for t in knee.transform] == ["linear", "constant", "constant", "spline", "spline", "constant"]
    assert evaluate(knee.transform[4].function, 1.5708) == pytest.approx(0.00613)  # translation2 knot value
    # CoordinateCouplerConstraint: knee_angle_r_beta = -1 * knee_angle_r + 0
    cpl = squat.couplers["patellofemoral_knee_angle_r_con"]
    assert (cpl.independent, cpl.dependent) == (("knee_angle_r",), "knee_angle_r_beta")
    assert evaluate(cpl.function, -1.2) == pytest.approx(1.2)
    # 9 Millard2012EquilibriumMuscle in the ForceSet (the <defaults> template muscle is not one of them)
    assert len(squat.muscles) == 9 and {m.type for m in squat.muscles.values()} == {"Millard2012EquilibriumMuscle"}
    vas = squat.muscles["vas_int_r"]  # squatToStand_3dof9musc.osim vas_int_r
    assert vas.max_isometric_force == pytest.approx(9593.95082)
    assert vas.optimal_fiber_length == pytest.approx(0.1293)
    assert vas.tendon_slack_length == pytest.approx(0.172210670345763)
    assert vas.pennation_angle == pytest.approx(0.06309973)
    assert vas.max_contraction_velocity is None  # not given per muscle in this file
    assert [p.body for p in vas.points] == ["femur_r", "femur_r", "patella_r", "patella_r", "tibia_r"]
    assert vas.wrap_objects == ("KnExt_at_fem_r",)
    assert all(p.kind == "fixed" for m in squat.muscles.values() for p in m.points)


def test_simm_spline_properties():
    rng = np.random.default_rng(0)
    x = np.sort(rng.uniform(-2.0, 2.0, 9))
    cubic = lambda t: 0.3 * t**3 - t**2 + 0.5 * t + 2.0  # noqa: E731
    y = cubic(x)
    # interpolates; reproduces a cubic exactly inside (its end condition is the cubic's third derivative)
    np.testing.assert_allclose([simm_spline(x, y, t) for t in x], y, atol=1e-12)
    inside = np.linspace(x[0], x[-1], 25)
    np.testing.assert_allclose([simm_spline(x, y, t) for t in inside], cubic(inside), atol=1e-10)
    # linear continuation outside, with the end slope
    slope = 0.9 * x[-1] ** 2 - 2.0 * x[-1] + 0.5
    assert simm_spline(x, y, x[-1] + 0.5) == pytest.approx(y[-1] + 0.5 * slope, rel=1e-9)
    # 3 knots: the parabola through them; 2 knots: the line
    assert simm_spline([0.0, 1.0, 3.0], [0.0, 2.0, 1.0], 0.5) == pytest.approx(29.0 / 24.0)
    assert simm_spline([0.0, 1.0], [1.0, 3.0], 2.0) == pytest.approx(5.0)
    assert evaluate(OsimFunction("spline", x=np.array([0.0, 1.0]), y=np.array([1.0, 3.0]), scale=2.0), 0.5) == 4.0


_ORACLE = """
import json, sys
import opensim as osim
out = []
for x, y, ats in json.loads(sys.argv[1]):
    s = osim.SimmSpline()
    for a, b in zip(x, y):
        s.addPoint(a, b)
    v = osim.Vector(1, 0.0)
    vals = []
    for at in ats:
        v.set(0, at)
        vals.append(s.calcValue(v))
    out.append(vals)
print(json.dumps(out))
"""


@pytest.mark.skipif(importlib.util.find_spec("opensim") is None, reason="opensim not installed (optional)")
def test_simm_spline_matches_opensim(gait):
    """Against OpenSim's own SimmSpline (in a subprocess: its wheel clashes with casadi in one process)."""
    mov = gait.muscles["rect_fem_r"].points[2]
    ats = list(np.linspace(-2.5, 2.5, 41))
    cases = [(mov.functions[ax].x.tolist(), mov.functions[ax].y.tolist(), ats) for ax in "xy"]
    cases += [([0.0, 1.0, 3.0], [0.0, 2.0, 1.0], [-1.0, 0.5, 2.0, 4.0]), ([0.0, 1.0], [1.0, 3.0], [-1.0, 0.5, 2.0])]
    proc = subprocess.run([sys.executable, "-c", _ORACLE, json.dumps(cases)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    for (x, y, at), ref in zip(cases, json.loads(proc.stdout.strip().splitlines()[-1])):
        np.testing.assert_allclose([simm_spline(x, y, t) for t in at], ref, atol=1e-12)


def test_bad_files_are_user_errors(tmp_path):
    with pytest.raises(UserError, match="not found"):
        parse_osim(tmp_path / "missing.osim")
    bad = tmp_path / "bad.osim"
    bad.write_text('<OpenSimDocument><Model name="m"><BodySet><objects><Body name="b"><mass>x</mass>'
                   "<mass_center>0 0 0</mass_center><inertia>1 1 1 0 0 0</inertia></Body></objects></BodySet>"
                   "</Model></OpenSimDocument>")
    with pytest.raises(UserError) as exc:
        parse_osim(bad)
    assert exc.value.file == str(bad) and exc.value.key == "body b"
    with pytest.raises(UserError, match="non-finite"):
        vec("1 nan", "here", "f.osim")
    with pytest.raises(UserError, match="cannot be evaluated"):
        evaluate(OsimFunction("unsupported", tag="PolynomialFunction"), 0.0)
