"""`iid-pin import-osim` (iid_pin.opensim.importer) on the three OpenSim models of the shared data folder.

What is checked, and against what:
- the URDF loads in Pinocchio; its degrees of freedom are the .osim's independent coordinates, named after
  them, with their ranges as limits (2D_gait: 10, arm26: 2, squatToStand: 3, its patella coordinate coupled);
- every link's mass, centre of mass and inertia are the .osim body's (turned by C), the total mass the .osim's;
- the numpy kinematics of the .osim (iid_pin.opensim.kinematics) equal OpenSim's body poses (subprocess),
  also on a synthetic CustomJoint with two rotation axes, a constant rotation, a spline and a linear translation;
- the URDF's link poses equal those kinematics exactly (1e-9 m) where nothing is approximated (2D_gait,
  arm26), and within the reported pin-centre error for squatToStand's knee (2.5 mm);
- muscle parameters equal OpenSim's own values (subprocess: the file's or the class default);
- muscle lengths and moment arms against OpenSim (subprocess), over each muscle's coordinate grid. Tolerances:
  muscles with fixed path points and nothing approximated on their way to 1e-6 m (this checks frames,
  reversed chains, offsets); the others, the rule of tests/test_opensim_moment_arms.py for the bundled models:
  RMS moment-arm error < 30 % of OpenSim's RMS moment arm or < 1 cm, signs equal where |r| > 5 mm, lengths
  within 1.5 cm max and 5 mm RMS, for 2D_gait as imported and for arm26 and squatToStand with --fit-wraps
  (without it, straight segments past wrap surfaces miss up to 12 mm of moment arm: listed, not within the rule);
- bad input: one message, exit 2, nothing written.
"""

from __future__ import annotations

import importlib.util
import json
import os
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.paths import ROOT, SHARED_DATA

# this file runs itself as the OpenSim oracle script: the repo root on its path for tests.paths
_SCRIPT_ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
SHARED = SHARED_DATA / "models" / "opensim"
SOURCES = ROOT / "urdf" / "sources"
C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def _osim(name: str) -> Path:
    for folder in (SHARED, SOURCES):
        if (folder / name).is_file():
            return folder / name
    pytest.skip(f"{name} not found in {SHARED} (the shared data folder next to the repo root)")


def _need_opensim():
    if importlib.util.find_spec("opensim") is None:
        pytest.skip("opensim not installed (pip install opensim)")


MINI = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000"><Model name="mini"><gravity>0 -9.80665 0</gravity>
<BodySet><objects>
 <Body name="a"><mass>2</mass><mass_center>0.1 -0.2 0.05</mass_center><inertia>0.03 0.02 0.04 0.001 -0.002 0.003</inertia></Body>
 <Body name="b"><mass>1</mass><mass_center>0 -0.1 0</mass_center><inertia>0.01 0.01 0.01 0 0 0</inertia></Body>
</objects></BodySet>
<JointSet><objects>
 <CustomJoint name="j1"><socket_parent_frame>ground_offset</socket_parent_frame><socket_child_frame>a_offset</socket_child_frame>
  <coordinates><Coordinate name="q1"><range>-1 1</range></Coordinate><Coordinate name="q2"><range>-1 1</range></Coordinate>
   <Coordinate name="q3"><range>-0.2 0.2</range></Coordinate></coordinates>
  <frames>
   <PhysicalOffsetFrame name="ground_offset"><socket_parent>/ground</socket_parent><translation>0.1 1 0.2</translation><orientation>0.3 -0.2 0.5</orientation></PhysicalOffsetFrame>
   <PhysicalOffsetFrame name="a_offset"><socket_parent>/bodyset/a</socket_parent><translation>0.01 0.02 -0.03</translation><orientation>-0.1 0.4 0.2</orientation></PhysicalOffsetFrame>
  </frames>
  <SpatialTransform>
   <TransformAxis name="rotation1"><coordinates>q1</coordinates><axis>1 0 0</axis><LinearFunction name="function"><coefficients>1 0</coefficients></LinearFunction></TransformAxis>
   <TransformAxis name="rotation2"><coordinates>q2</coordinates><axis>0 1 1</axis><LinearFunction name="function"><coefficients>-1 0.2</coefficients></LinearFunction></TransformAxis>
   <TransformAxis name="rotation3"><coordinates></coordinates><axis>0 0 1</axis><Constant name="function"><value>0.3</value></Constant></TransformAxis>
   <TransformAxis name="translation1"><coordinates>TRANSLATION1_COORDINATE</coordinates><axis>1 0 0</axis><SimmSpline name="function"><x>-1 0 0.5 1</x><y>0.01 0 0.02 0.05</y></SimmSpline></TransformAxis>
   <TransformAxis name="translation2"><coordinates>q3</coordinates><axis>0 1 0</axis><LinearFunction name="function"><coefficients>1 0</coefficients></LinearFunction></TransformAxis>
   <TransformAxis name="translation3"><coordinates></coordinates><axis>0 0 1</axis><Constant name="function"><value>0.05</value></Constant></TransformAxis>
  </SpatialTransform></CustomJoint>
 <JOINT2 name="j2"><socket_parent_frame>a_offset</socket_parent_frame><socket_child_frame>b_offset</socket_child_frame>
  <coordinates><Coordinate name="q4"><range>0 2</range></Coordinate></coordinates>
  <frames>
   <PhysicalOffsetFrame name="a_offset"><socket_parent>/bodyset/a</socket_parent><translation>0 -0.4 0</translation><orientation>0 0 0.2</orientation></PhysicalOffsetFrame>
   <PhysicalOffsetFrame name="b_offset"><socket_parent>/bodyset/b</socket_parent><translation>0 0.1 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame>
  </frames></JOINT2>
</objects></JointSet>
<ForceSet><objects>
 <MUSCLE name="m1"><GeometryPath><PathPointSet><objects>
  <PathPoint name="p1"><socket_parent_frame>/bodyset/a</socket_parent_frame><location>0.02 -0.1 0.01</location></PathPoint>
  <PathPoint name="p2"><socket_parent_frame>/bodyset/b</socket_parent_frame><location>0.03 -0.05 0</location></PathPoint>
 </objects></PathPointSet></GeometryPath>
 <max_isometric_force>500</max_isometric_force><optimal_fiber_length>0.1</optimal_fiber_length><tendon_slack_length>0.2</tendon_slack_length>
 </MUSCLE>
</objects></ForceSet>
</Model></OpenSimDocument>
"""


def _mini(tmp_path: Path, translation1: str = "", joint2: str = "PinJoint", muscle: str = "DeGrooteFregly2016Muscle",
          lock_q3: bool = False) -> Path:
    """The synthetic model: CustomJoint j1 (rotation1 = q1, rotation2 = -q2 + 0.2 about (0 1 1), rotation3 = 0.3,
    translation1 = spline of ``translation1`` (none: the spline's value at 0), translation2 = q3 (``lock_q3``:
    locked at 0.05), translation3 = 0.05), then ``joint2`` j2, one muscle of class ``muscle``."""
    path = tmp_path / f"mini_{translation1 or 'none'}_{joint2}_{muscle}_{lock_q3}.osim"
    text = MINI.replace("TRANSLATION1_COORDINATE", translation1).replace("JOINT2", joint2).replace("MUSCLE", muscle)
    if lock_q3:
        text = text.replace('<Coordinate name="q3"><range>-0.2 0.2</range>',
                            '<Coordinate name="q3"><range>-0.2 0.2</range><default_value>0.05</default_value><locked>true</locked>')
    path.write_text(text)
    return path


# ------------------------------------------------------------------------------------------------
# OpenSim oracles, run in a subprocess (this file as a script): OpenSim's wheel clashes with casadi
# ------------------------------------------------------------------------------------------------
def _oracle_poses(path: str, coords: list, postures: list, bodies: list) -> list:
    import opensim as osim

    osim.Logger.removeFileSink()
    model = osim.Model(path)
    state = model.initSystem()
    cs = model.getCoordinateSet()
    out = []
    for posture in postures:
        for n, v in zip(coords, posture):
            cs.get(n).setValue(state, v, False)
        model.realizePosition(state)
        rec = {}
        for b in bodies:
            t = model.getBodySet().get(b).getTransformInGround(state)
            rec[b] = [[t.R().get(i, j) for j in range(3)] + [t.p().get(i)] for i in range(3)]
        out.append(rec)
    return out


def _oracle_parameters(path: str) -> dict:
    import opensim as osim

    osim.Logger.removeFileSink()
    model = osim.Model(path)
    model.initSystem()
    out = {"mass": model.getTotalMass(model.initSystem())}
    for comp in model.getComponentsList():
        m = osim.Muscle.safeDownCast(comp)
        if m is None:
            continue
        rec = {"max_isometric_force": m.getMaxIsometricForce(), "optimal_fiber_length": m.getOptimalFiberLength(),
               "tendon_slack_length": m.getTendonSlackLength(),
               "pennation_angle": m.getPennationAngleAtOptimalFiberLength(),
               "max_contraction_velocity": m.getMaxContractionVelocity(), "opensim_type": m.getConcreteClassName()}
        dg = osim.DeGrooteFregly2016Muscle.safeDownCast(m)
        mi = osim.Millard2012EquilibriumMuscle.safeDownCast(m)
        th = osim.Thelen2003Muscle.safeDownCast(m)
        if dg is not None:
            rec.update(active_force_width_scale=dg.get_active_force_width_scale(),
                       tendon_strain=dg.get_tendon_strain_at_one_norm_force(),
                       passive_fiber_strain=dg.get_passive_fiber_strain_at_one_norm_force(),
                       fiber_damping=dg.get_fiber_damping(), activation_time_constant=dg.get_activation_time_constant(),
                       deactivation_time_constant=dg.get_deactivation_time_constant(),
                       ignore_passive_fiber_force=bool(dg.get_ignore_passive_fiber_force()))
        if mi is not None:
            rec.update(tendon_strain=mi.getTendonForceLengthCurve().get_strain_at_one_norm_force(),
                       passive_fiber_strain=mi.getFiberForceLengthCurve().get_strain_at_one_norm_force(),
                       fiber_damping=mi.get_fiber_damping(), activation_time_constant=mi.get_activation_time_constant(),
                       deactivation_time_constant=mi.get_deactivation_time_constant())
        if th is not None:
            rec.update(tendon_strain=th.get_FmaxTendonStrain(), passive_fiber_strain=th.get_FmaxMuscleStrain(),
                       activation_time_constant=th.get_activation_time_constant(),
                       deactivation_time_constant=th.get_deactivation_time_constant())
        out[m.getName()] = rec
    return out


def _run_oracle(mode: str, *args) -> object:
    proc = subprocess.run([sys.executable, __file__, mode, *[json.dumps(a) for a in args]], env=_SCRIPT_ENV,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


# ------------------------------------------------------------------------------------------------
# fixtures
# ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    """{name: (osim path, ImportedModel, written URDF)} of the three models, wraps ignored."""
    from iid_pin.opensim.importer import import_osim, urdf_text

    out = {}
    folder = tmp_path_factory.mktemp("imported")
    for name, file in (("2D_gait", "2D_gait.osim"), ("arm26", "arm26.osim"), ("squat", "squatToStand_3dof9musc.osim")):
        path = _osim(file)
        model = import_osim(path)
        urdf = folder / f"{name}.urdf"
        urdf.write_text(urdf_text(model, urdf))
        out[name] = (path, model, urdf)
    return out


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """arm26 and squatToStand imported with --fit-wraps."""
    _need_opensim()
    from iid_pin.opensim.importer import import_osim, urdf_text

    out = {}
    folder = tmp_path_factory.mktemp("fitted")
    for name, file in (("arm26", "arm26.osim"), ("squat", "squatToStand_3dof9musc.osim")):
        path = _osim(file)
        model = import_osim(path, fit_wraps=True)
        urdf = folder / f"{name}.urdf"
        urdf.write_text(urdf_text(model, urdf))
        out[name] = (path, model, urdf)
    return out


# ------------------------------------------------------------------------------------------------
# structure, masses, joints
# ------------------------------------------------------------------------------------------------
EXPECTED_DOFS = {
    "2D_gait": ["pelvis_tx", "pelvis_ty", "pelvis_tilt", "hip_flexion_l", "hip_flexion_r", "knee_angle_l",
                "knee_angle_r", "ankle_angle_l", "ankle_angle_r", "lumbar"],
    "arm26": ["r_shoulder_elev", "r_elbow_flex"],
    "squat": ["knee_angle_r", "ankle_angle_r", "hip_flexion_r"],
}


@pytest.mark.slow
def test_urdf_loads_with_the_osim_coordinates_as_joints(imported):
    from iid_pin.model.loading import load_human
    from iid_pin.opensim.reader import parse_osim

    for name, (path, model, urdf) in imported.items():
        human = load_human(urdf)
        osim = parse_osim(path)
        assert sorted(human.joint_names()) == sorted(EXPECTED_DOFS[name]), name
        assert model.dofs == EXPECTED_DOFS[name]
        ranges = {c.name: (c.lower, c.upper) for j in osim.joints.values() for c in j.coordinates}
        pm = human.pin_model
        for dof in human.joint_names():
            iq = pm.joints[pm.getJointId(dof)].idx_q
            assert (pm.lowerPositionLimit[iq], pm.upperPositionLimit[iq]) == pytest.approx(ranges[dof], abs=1e-9), dof   # the file's 10 digits
        assert len(human.muscles) == len(osim.muscles), name
        # every OpenSim joint is a URDF joint or chain: welds by name, the patella's coupled joint as a fixed joint
        fixed = {j.name for j in model.joints if j.kind == "fixed"}
        for j in osim.joints.values():
            if j.type == "WeldJoint" or j.child == "patella_r":
                assert j.name in fixed, j.name


@pytest.mark.slow
def test_masses_and_inertias_are_the_osim_bodies(imported):
    import xml.etree.ElementTree as ET

    from iid_pin.model.loading import load_human
    from iid_pin.opensim.reader import parse_osim

    for name, (path, model, urdf) in imported.items():
        osim = parse_osim(path)
        links = {l.get("name"): l for l in ET.parse(urdf).getroot().findall("link")}
        for b in osim.bodies.values():
            inertial = links[b.name].find("inertial")
            if b.mass == 0.0:
                assert inertial is None
                continue
            assert float(inertial.find("mass").get("value")) == pytest.approx(b.mass, rel=1e-9)
            com = [float(v) for v in inertial.find("origin").get("xyz").split()]
            np.testing.assert_allclose(com, C @ b.com, atol=1e-10)     # the file's 10 significant digits
            i = inertial.find("inertia")
            tensor = np.array([[i.get("ixx"), i.get("ixy"), i.get("ixz")], [i.get("ixy"), i.get("iyy"), i.get("iyz")],
                               [i.get("ixz"), i.get("iyz"), i.get("izz")]], dtype=float)
            np.testing.assert_allclose(tensor, C @ b.inertia @ C.T, atol=1e-10, err_msg=f"{name} {b.name}")
        assert load_human(urdf).total_mass == pytest.approx(sum(b.mass for b in osim.bodies.values()), rel=1e-9)


@pytest.mark.slow
def test_link_poses_follow_the_osim_kinematics(imported):
    """Pinocchio's link frames = C-turned OpenSim body frames from iid_pin's exact kinematics, at random postures."""
    from iid_pin.model.loading import load_human
    from iid_pin.opensim.reader import parse_osim
    from iid_pin.opensim.joints import to_ours
    from iid_pin.opensim.kinematics import body_poses
    from iid_pin.opensim.paths import urdf_link_poses

    rng = np.random.default_rng(3)
    for name, (path, model, urdf) in imported.items():
        osim = parse_osim(path)
        human = load_human(urdf)
        coords = [c for j in osim.joints.values() for c in j.coordinates if c.name in model.dofs]
        postures = [{c.name: float(rng.uniform(max(c.lower, -2.0), min(c.upper, 2.0))) for c in coords} for _ in range(6)]
        ours = urdf_link_poses(human.pin_model, postures)
        for k, posture in enumerate(postures):
            exact = body_poses(osim, posture)
            for body in osim.bodies:
                if body == "patella_r":          # fixed on the tibia: its own approximation
                    continue
                x = to_ours(exact[body])
                np.testing.assert_allclose(ours[body][k][:3, :3], x[:3, :3], atol=1e-9, err_msg=f"{name} {body}")
                moved = np.linalg.norm(ours[body][k][:3, 3] - x[:3, 3])
                assert moved < (2.5e-3 if name == "squat" and body in ("femur_r", "pelvis", "torso") else 1e-9), \
                    (name, body, moved)


@pytest.mark.slow
def test_osim_kinematics_match_opensim(imported, tmp_path):
    """iid_pin's numpy kinematics of the .osim against OpenSim's body poses (the conventions everything rests on)."""
    _need_opensim()
    from iid_pin.opensim.reader import parse_osim
    from iid_pin.opensim.kinematics import body_poses, complete_values

    rng = np.random.default_rng(5)
    cases = [path for path, _, _ in imported.values()] + [_mini(tmp_path, "q1")]
    for path in cases:
        osim = parse_osim(path)
        dependent = {c.dependent for c in osim.couplers.values()}
        coords = [c for j in osim.joints.values() for c in j.coordinates if c.name not in dependent]
        postures = [complete_values(osim, {c.name: float(rng.uniform(max(c.lower, -2.0), min(c.upper, 2.0)))
                                           for c in coords}) for _ in range(4)]
        names = list(postures[0])
        ref = _run_oracle("poses", str(path), names, [[p[n] for n in names] for p in postures], list(osim.bodies))
        for posture, rec in zip(postures, ref):
            ours = body_poses(osim, posture)
            for body, pose in rec.items():
                np.testing.assert_allclose(ours[body][:3], np.array(pose), atol=1e-12, err_msg=f"{path.name} {body}")


def test_custom_joint_with_prismatic_and_constant_axes(tmp_path):
    """A CustomJoint with two rotation coordinates (one of slope -1 with an intercept), a constant rotation and
    a translation coordinate becomes revolute, revolute, prismatic URDF joints reproducing it exactly."""
    from iid_pin.model.loading import load_human
    from iid_pin.opensim.reader import parse_osim
    from iid_pin.opensim.importer import import_osim, urdf_text
    from iid_pin.opensim.joints import to_ours
    from iid_pin.opensim.kinematics import body_poses
    from iid_pin.opensim.paths import urdf_link_poses

    path = _mini(tmp_path)
    model = import_osim(path)
    assert model.dofs == ["q3", "q1", "q2", "q4"]          # prismatic translations come before the rotations
    assert [j.kind for j in model.joints if j.kind != "fixed"] == ["prismatic", "revolute", "revolute", "revolute"]
    urdf = tmp_path / "mini.urdf"
    urdf.write_text(urdf_text(model, urdf))
    osim = parse_osim(path)
    postures = [{"q1": 0.3, "q2": -0.5, "q3": 0.1, "q4": 1.0}, {"q1": -0.7, "q2": 0.8, "q3": -0.1, "q4": 0.2}]
    ours = urdf_link_poses(load_human(urdf).pin_model, postures)
    for k, posture in enumerate(postures):
        for body, pose in body_poses(osim, posture).items():
            if body != "ground":
                np.testing.assert_allclose(ours[body][k], to_ours(pose), atol=1e-11, err_msg=body)


def test_locked_coordinate_is_fixed_at_its_default(tmp_path):
    from iid_pin.model.loading import load_human
    from iid_pin.opensim.reader import parse_osim
    from iid_pin.opensim.importer import import_osim, urdf_text
    from iid_pin.opensim.joints import to_ours
    from iid_pin.opensim.kinematics import body_poses
    from iid_pin.opensim.paths import urdf_link_poses

    path = _mini(tmp_path, lock_q3=True)
    model = import_osim(path)
    assert model.dofs == ["q1", "q2", "q4"]
    assert ("joint j1", "coordinate q3 locked: fixed at its default value 0.05") in model.approximations
    urdf = tmp_path / "locked.urdf"
    urdf.write_text(urdf_text(model, urdf))
    posture = {"q1": 0.3, "q2": -0.5, "q4": 1.0}
    ours = urdf_link_poses(load_human(urdf).pin_model, [posture])
    for body, pose in body_poses(parse_osim(path), posture).items():     # q3 at its default 0.05
        if body != "ground":
            np.testing.assert_allclose(ours[body][0], to_ours(pose), atol=1e-11, err_msg=body)


@pytest.mark.slow
def test_coupled_knee_translations_are_fitted_and_reported(imported):
    """squatToStand's knee: spline translations of knee_angle_r -> the pin joint with the best-fit centre, its
    error reported (and smaller than a fixed offset at the default angle); the patella fixed on the tibia."""
    _, model, _ = imported["squat"]
    notes = dict(model.approximations)
    knee = notes["joint knee_r"]
    assert "translation1, translation2 (functions of knee_angle_r)" in knee
    rms, worst, frozen = (float(v) for v in
                          __import__("re").findall(r"displaced by ([\d.]+) mm RMS, ([\d.]+) mm max \(a fixed offset at "
                                                   r"knee_angle_r = 0: ([\d.]+) mm max", knee)[0])
    assert 0 < rms < worst < 2.5 < frozen
    assert "fixed on tibia_r" in notes["body patella_r"]
    assert [j.parent for j in model.joints if j.child == "patella_r"] == ["tibia_r"]


def test_unsupported_coupling_is_a_user_error(tmp_path):
    from iid_pin.base.errors import UserError
    from iid_pin.opensim.importer import import_osim

    with pytest.raises(UserError, match="one rotational coordinate"):
        import_osim(_mini(tmp_path, "q1"))   # a spline translation of q1 in a joint that also rotates with q2


def test_spline_translation_of_one_of_two_rotations_kept_as_a_coupled_joint(tmp_path):
    """--coupled-translations joints on the synthetic joint the pin refuses (a spline translation of q1 in a
    joint rotating with q1 and q2): a prismatic joint j1_translation1 = polynomial of q1 (degree and max error
    in the note); every body where the .osim's kinematics put it, within that error."""
    import re

    from iid_pin.model.couplers import complete_posture
    from iid_pin.model.loading import load_human
    from iid_pin.opensim.reader import parse_osim
    from iid_pin.opensim.importer import import_osim, urdf_text
    from iid_pin.opensim.joints import to_ours
    from iid_pin.opensim.kinematics import body_poses
    from iid_pin.opensim.paths import urdf_link_poses

    path = _mini(tmp_path, "q1")
    model = import_osim(path, coupled_translations="joints")
    assert model.dofs == ["q3", "j1_translation1", "q1", "q2", "q4"]
    (coupler,) = model.couplers
    assert (coupler.joint, coupler.coordinate) == ("j1_translation1", "q1")
    degree, error = re.search(r"degree-(\d+) polynomial .*: ([\d.e+-]+) mm max error", coupler.note).groups()
    error = float(error) * 1e-3
    assert int(degree) >= 3 and error < 1e-3
    urdf = tmp_path / "mini.urdf"
    urdf.write_text(urdf_text(model, urdf))
    human = load_human(urdf)
    rng = np.random.default_rng(2)
    postures = [{"q1": rng.uniform(-1, 1), "q2": rng.uniform(-1, 1), "q3": rng.uniform(-0.2, 0.2), "q4": rng.uniform(0, 2)}
                for _ in range(6)]
    ours = urdf_link_poses(human.pin_model, [complete_posture(p, human.couplers) for p in postures])
    worst = 0.0
    for k, posture in enumerate(postures):
        for body, pose in body_poses(parse_osim(path), posture).items():
            if body != "ground":
                np.testing.assert_allclose(ours[body][k][:3, :3], to_ours(pose)[:3, :3], atol=1e-12)
                worst = max(worst, np.linalg.norm(ours[body][k][:3, 3] - to_ours(pose)[:3, 3]))
    assert worst <= 1.01 * error + 1e-9


# ------------------------------------------------------------------------------------------------
# muscles
# ------------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_muscle_parameters_equal_opensim(imported):
    _need_opensim()
    from iid_pin.model.loading import load_human

    for name, (path, _, urdf) in imported.items():
        ref = _run_oracle("parameters", str(path))
        muscles = load_human(urdf).muscles
        assert {m.name for m in muscles} == set(ref) - {"mass"}
        for m in muscles:
            for key, value in ref[m.name].items():
                got = getattr(m, key)
                assert got == (pytest.approx(value, rel=1e-9) if isinstance(value, float) else value), (name, m.name, key)


@pytest.mark.slow
def test_load_muscles_reads_and_checks_the_optional_attributes(imported, tmp_path):
    from iid_pin.base.errors import UserError
    from iid_pin.model.muscles import OPTIONAL, load_muscles

    _, model, urdf = imported["squat"]
    loaded = {m.name: m for m in load_muscles(urdf)}
    for m in model.muscles:
        for key in OPTIONAL:
            assert getattr(loaded[m.name], key) == getattr(m, key)
    assert loaded["soleus_r"].opensim_type == "Millard2012EquilibriumMuscle"
    assert loaded["soleus_r"].passive_fiber_strain == 0.7   # Millard's FiberForceLengthCurve default
    text = urdf.read_text()
    for bad, message in (('tendon_strain="0.049"', "tendon_strain='-1' must be finite and > 0"),
                         ('ignore_passive_fiber_force="false"', "must be true or false")):
        broken = tmp_path / "broken.urdf"
        broken.write_text(text.replace(bad, bad.split("=")[0] + ('="-1"' if "strain" in bad else '="maybe"'), 1))
        with pytest.raises(UserError, match=message.replace("(", r"\(")):
            load_muscles(broken)


@pytest.mark.slow
def test_path_lengths_agree_with_the_casadi_model(imported):
    """The comparison's numpy path lengths = iid_pin.model.muscles.path_length on the loaded model."""
    import pinocchio as pin

    from iid_pin.model.loading import link_pose_numeric, load_human
    from iid_pin.model.muscles import path_length
    from iid_pin.opensim.paths import fixed_path_lengths, urdf_link_poses

    human = load_human(imported["squat"][2])
    q = pin.neutral(human.pin_model)
    q[:] = [-1.2, 0.3, -0.8]
    posture = dict(zip(human.joint_names(), q))
    poses = urdf_link_poses(human.pin_model, [posture])
    lp = link_pose_numeric(human.pin_model, human.pin_model.createData(), q)
    for m in human.muscles:
        ours = fixed_path_lengths([p.link for p in m.points], np.array([p.position for p in m.points]), poses)[0]
        assert ours == pytest.approx(float(path_length(m, lp)), abs=1e-12)


def _errors(osim_path, urdf):
    from iid_pin.opensim.check import compare_with_opensim

    errors, _ = compare_with_opensim(osim_path, urdf)
    return {e.name: e for e in errors}


# muscles with fixed points only, no wrap object, nothing approximated between their bodies
EXACT = {"2D_gait": ("hamstrings_r", "bifemsh_r", "glut_max_r", "soleus_r", "tib_ant_r", "hamstrings_l", "soleus_l"),
         "arm26": ("BICshort",), "squat": ("soleus_r", "tib_ant_r")}


def _within_rule(e) -> None:
    assert e.length_rms < 5e-3 and e.length_max < 1.5e-2, (e.name, e.length_rms, e.length_max)
    for c, err, ref in zip(e.coordinates, e.moment_arm_rms, e.moment_arm_reference):
        assert err < max(0.3 * ref, 0.01), (e.name, c, err, ref)


@pytest.mark.slow
def test_exact_muscles_match_opensim(imported):
    _need_opensim()
    for name, names in EXACT.items():
        path, _, urdf = imported[name]
        errors = _errors(path, urdf)
        for m in names:
            assert errors[m].length_max < 1e-6 and max(errors[m].moment_arm_rms) < 1e-6, (name, m)


@pytest.mark.slow
def test_2d_gait_conditional_and_moving_points_within_the_rule(imported):
    _need_opensim()
    path, _, urdf = imported["2D_gait"]
    errors = _errors(path, urdf)
    assert len(errors) == 18
    for e in errors.values():
        _within_rule(e)


@pytest.mark.slow
def test_wrap_fits_within_the_rule_and_better_than_straight_lines(imported, fitted):
    for name in ("arm26", "squat"):
        path, model, urdf = fitted[name]
        with_fit = _errors(path, urdf)
        without = _errors(imported[name][0], imported[name][2])
        for e in with_fit.values():
            _within_rule(e)
        for m, e in with_fit.items():
            assert e.length_rms <= without[m].length_rms + 1e-4, (name, m)
            assert max(e.moment_arm_rms) <= max(without[m].moment_arm_rms) + 5e-4, (name, m)
        notes = " ".join(text for _, text in model.approximations)
        assert "replaced by a fixed via point" in notes and "ignored" not in notes


# At r_shoulder_elev = -90 deg (the range's end, 9 postures of the 9 x 9 grid) arm26's BIClong wraps the humeral
# head and its shoulder moment arm turns negative (-11.7 mm at 65 deg of elbow flexion, +19.6 mm at -56 deg); a
# path of fixed points cannot follow that flip (+1.6 mm there, with or without --fit-wraps). Likewise
# squatToStand's bifemsh_r at knee_angle_r = -2.094 (the range's end): OpenSim's wrap over the gastrocnemius
# cylinder makes it a knee extensor there (+9.2 mm), ours is a flexor (-3.4 mm fitted, -22.4 mm straight).
KNOWN_SIGN_ERRORS = {("arm26.osim", "BIClong"): (9, 0), ("squatToStand_3dof9musc.osim", "bifemsh_r"): (1,)}


@pytest.mark.slow
def test_moment_arm_signs_agree_with_opensim(imported, fitted):
    """Where OpenSim's moment arm exceeds 5 mm ours has the same sign, on every grid posture (but the one above)."""
    for path, _, urdf in (imported["2D_gait"], fitted["arm26"], fitted["squat"]):
        for e in _errors(path, urdf).values():
            expected = KNOWN_SIGN_ERRORS.get((path.name, e.name), (0,) * len(e.coordinates))
            assert e.sign_errors == expected, (path.name, e.name, e.sign_errors)


@pytest.mark.slow
def test_approximations_are_listed_in_the_urdf(imported):
    _, model, urdf = imported["2D_gait"]
    text = urdf.read_text()
    for subject, note in model.approximations:
        assert f"approximated: {subject}: {note}".replace("--", "- -") in text
    assert "conditional point vas_int_r-P3" in text and "moving point vas_int_r-P4" in text
    _, arm, arm_urdf = imported["arm26"]
    assert "wrap objects TRI, TRIlonghh, TRIlongglen ignored" in arm_urdf.read_text()


@pytest.mark.slow
def test_opensim_map_names_every_coordinate(imported):
    """The <opensim> map: one coordinate per URDF joint, the patella's coupled coordinate as -knee_angle_r."""
    from iid_pin.opensim.mapping import read_opensim_map

    osim = read_opensim_map(imported["squat"][2])
    coords = {c.path: (c.joint, c.scale, c.offset) for c in osim.coordinates}
    assert coords["/jointset/knee_r/knee_angle_r"] == ("knee_angle_r", 1.0, 0.0)
    assert coords["/jointset/patellofemoral_r/knee_angle_r_beta"] == ("knee_angle_r", -1.0, 0.0)
    assert osim.root is None and {m.name for m in osim.muscles} == {m.name for m in imported["squat"][1].muscles}
    assert Path(imported["squat"][2].parent / osim.file).resolve() == imported["squat"][0].resolve()


@pytest.mark.slow
def test_bundled_squat_to_stand_is_a_fresh_import():
    """urdf/squat_to_stand.urdf = `iid-pin import-osim urdf/sources/squatToStand_3dof9musc.osim -o
    urdf/squat_to_stand.urdf --fit-wraps` by value (iid_pin.opensim.check.fresh_import_differences); without
    opensim, the links and joints."""
    from iid_pin.opensim.check import fresh_import_differences, opensim_available
    from iid_pin.opensim.importer import import_osim

    fit = opensim_available()
    imported = import_osim(SOURCES / "squatToStand_3dof9musc.osim", fit_wraps=fit)
    assert fresh_import_differences(imported, ROOT / "urdf" / "squat_to_stand.urdf", muscles=fit) == []



# ------------------------------------------------------------------------------------------------
# the command
# ------------------------------------------------------------------------------------------------
def _cli(argv, capsys):
    from iid_pin.cli import main

    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.slow
def test_command_writes_the_urdf_and_reports(tmp_path, capsys):
    target = tmp_path / "deep" / "squat.urdf"
    code, out, err = _cli(["import-osim", str(_osim("squatToStand_3dof9musc.osim")), "-o", str(target)], capsys)
    assert code == 0, err
    assert target.is_file() and not list(target.parent.glob("*.tmp-*"))
    assert "3 degrees of freedom (knee_angle_r, ankle_angle_r, hip_flexion_r), 9 muscles" in out
    assert "joint knee_r: translation1, translation2" in out and "body patella_r:" in out
    assert "wrap object KnExt_at_fem_r ignored" in out
    if importlib.util.find_spec("opensim") is not None:
        assert "against OpenSim 4." in out
        rows = {line.split()[0]: line.split() for line in out.splitlines() if line.strip().startswith(("vas_int_r ", "soleus_r "))}
        assert rows["soleus_r"][2] == "0.00" and float(rows["vas_int_r"][2]) > 0   # soleus: exact
    else:
        assert "no comparison with OpenSim" in out


def test_bad_input_is_one_message_and_exit_2(tmp_path, capsys):
    target = tmp_path / "out.urdf"
    target.write_text("previous")
    not_xml = tmp_path / "notes.osim"
    not_xml.write_text("not xml at all")
    cases = [
        (tmp_path / "missing.osim", "OpenSim model file not found"),
        (not_xml, "not an OpenSim model: not valid XML"),
        (ROOT / "urdf" / "svj.urdf", "not an OpenSim model: no <Model> element in <robot>"),
        (_mini(tmp_path, joint2="BallJoint"), "[joint j2] joint type BallJoint is not supported"),
        (_mini(tmp_path, muscle="RigidTendonMuscle"), "[muscle m1] muscle class RigidTendonMuscle is not supported"),
    ]
    for path, message in cases:
        code, out, err = _cli(["import-osim", str(path), "-o", str(target), "--no-check"], capsys)
        assert code == 2, (path, out, err)
        assert err.count("\n") == 1 and message in err and "Traceback" not in err, err
        assert target.read_text() == "previous"
    code, out, err = _cli(["import-osim", str(_mini(tmp_path, muscle="RigidTendonMuscle")), "-o", str(target),
                           "--no-check", "--skip-unknown"], capsys)
    assert code == 0 and "muscle m1: class RigidTendonMuscle is not supported (--skip-unknown)" in out
    assert "<muscles>\n  </muscles>" in target.read_text()


PROBE = """[study]
name = "probe"
[model]
urdf = "URDF"
[forces.muscles]
element = "muscles"
strength = "hill_rigid_tendon"
[transcription]
method = "hermite_simpson"
intervals = 6
[duration]
guess = 1.0
min = 1.0
max = 1.0
[initial]
posture_deg = { hip_flexion_r = -60.0, knee_angle_r = -60.0, ankle_angle_r = -15.0 }
[[objective]]
term = "muscle_effort"
[[constraint]]
term = "static_start"
[solver]
compile = false
"""


@pytest.mark.slow
def test_imported_model_solves_and_exports_to_its_osim(tmp_path, capsys):
    """The bundled import in a small problem (6 intervals, holding a squat for 1 s), then `iid-pin export`: the
    states name squatToStand's coordinates (the patella's as -knee_angle_r) and MocoTrajectory reads them."""
    problem = tmp_path / "probe.toml"
    problem.write_text(PROBE.replace("URDF", str(ROOT / "urdf" / "squat_to_stand.urdf")))
    code, out, err = _cli(["solve", str(problem), "-o", str(tmp_path / "probe.h5"), "-q"], capsys)
    assert code == 0, out + err
    code, out, err = _cli(["export", str(tmp_path / "probe.h5"), "--opensim", str(tmp_path / "osim")], capsys)
    assert code == 0, out + err
    states = (tmp_path / "osim" / "probe_states.sto").read_text()
    labels = states.split("endheader\n")[1].splitlines()[0].split("\t")
    assert "/jointset/patellofemoral_r/knee_angle_r_beta/value" in labels
    row = dict(zip(labels, (float(v) for v in states.split("endheader\n")[1].splitlines()[1].split("\t"))))
    assert row["/jointset/patellofemoral_r/knee_angle_r_beta/value"] == pytest.approx(-row["/jointset/knee_r/knee_angle_r/value"])
    assert row["/jointset/knee_r/knee_angle_r/value"] == pytest.approx(-math.pi / 3)
    if importlib.util.find_spec("opensim") is not None:
        code = ("import opensim as osim, sys; osim.Logger.removeFileSink(); t = osim.MocoTrajectory(sys.argv[1]); "
                "print(t.getNumTimes(), len(t.getStateNames()))")
        proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "osim" / "probe_states.sto")],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr[-1000:]
        assert proc.stdout.split()[-1] == str(len(labels) - 1)


def test_rpy_round_trip():
    from iid_pin.opensim.kinematics import rotation_about
    from iid_pin.model.urdf_tree import rpy

    def from_rpy(r, p, y):
        return rotation_about((0, 0, 1), y) @ rotation_about((0, 1, 0), p) @ rotation_about((1, 0, 0), r)

    rng = np.random.default_rng(7)
    for r, p, y in list(rng.uniform(-3, 3, (20, 3))) + [(0.3, math.pi / 2, 1.0), (-0.2, -math.pi / 2, 0.4)]:
        m = from_rpy(r, p, y)
        np.testing.assert_allclose(from_rpy(*rpy(m)), m, atol=1e-12)


if __name__ == "__main__":
    mode, *rest = sys.argv[1:]
    args = [json.loads(a) for a in rest]
    print(json.dumps(_oracle_poses(*args) if mode == "poses" else _oracle_parameters(*args)))


def test_locked_coordinate_fixes_its_coupled_translation(tmp_path):
    """--coupled-translations joints with q1 locked (its spline translation then fixed at f(q1's default),
    no coupler): every body where the .osim puts it, exactly."""
    from iid_pin.model.loading import load_human
    from iid_pin.opensim.reader import parse_osim
    from iid_pin.opensim.importer import import_osim, urdf_text
    from iid_pin.opensim.joints import to_ours
    from iid_pin.opensim.kinematics import body_poses
    from iid_pin.opensim.paths import urdf_link_poses

    path = _mini(tmp_path, "q1")
    path.write_text(path.read_text().replace('<Coordinate name="q1"><range>-1 1</range>',
                                             '<Coordinate name="q1"><range>-1 1</range><default_value>0.4</default_value>'
                                             '<locked>true</locked>'))
    model = import_osim(path, coupled_translations="joints")
    assert model.dofs == ["q3", "q2", "q4"] and model.couplers == ()
    urdf = tmp_path / "locked.urdf"
    urdf.write_text(urdf_text(model, urdf))
    posture = {"q2": -0.5, "q3": 0.1, "q4": 1.0}
    ours = urdf_link_poses(load_human(urdf).pin_model, [posture])
    for body, pose in body_poses(parse_osim(path), {**posture, "q1": 0.4}).items():
        if body != "ground":
            np.testing.assert_allclose(ours[body][0], to_ours(pose), atol=1e-11, err_msg=body)
