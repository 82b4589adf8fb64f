"""The squat-jump models (urdf/svj.urdf, urdf/svja.urdf): build, content, muscles, scaling."""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from iid_pin.base.errors import UserError
from iid_pin.builders import jumper
from iid_pin.builders.models import build_models
from iid_pin.model.loading import link_pose_numeric, load_human
from iid_pin.model.muscles import (active_force_length, force_velocity, load_muscles, passive_force_length,
                                   path_length, strength)
from iid_pin.model.urdf_compare import urdf_differences

from tests.paths import ROOT

URDF = ROOT / "urdf"
SOURCES = URDF / "sources"
OSIM_TOTAL_MASS = 62.00000000000004  # 2D_gait.osim: sum of its body masses (OpenSim getTotalMass)

SQUAT = dict(ankle_angle=0.35, knee_angle=-1.5, hip_flexion=1.3, lumbar_extension=-0.3, shoulder_elev=0.5,
             elbow_flex=0.5)


@pytest.fixture(scope="module")
def svj():
    return load_human(URDF / "svj.urdf")


@pytest.fixture(scope="module")
def svja():
    return load_human(URDF / "svja.urdf")


def _q(human, posture):
    q = pin.neutral(human.pin_model)
    names = human.joint_names()
    for k, v in posture.items():
        if k in names:
            q[names.index(k)] = v
    return q


def _moment_arms(human, q):
    """r = -dL/dq (muscles x nv) by central differences on numeric Pinocchio placements wrapped in DM."""
    model, data = human.pin_model, human.pin_model.createData()

    def lengths(qq):
        lp = link_pose_numeric(model, data, qq)
        return np.array([float(path_length(m, lambda name: tuple(ca.DM(a) for a in lp(name)))) for m in human.muscles])

    r = np.zeros((len(human.muscles), model.nv))
    h = 1e-6
    for j in range(model.nv):
        e = np.zeros(model.nq)
        e[j] = h
        r[:, j] = -(lengths(q + e) - lengths(q - e)) / (2 * h)
    return r


def test_urdfs_regenerate_identically(tmp_path):
    """The bundled jumpers are what the builder writes, by value (a rebuild on another CPU may differ in the
    last digits of a fitted number)."""
    for name, arms in (("svj", False), ("svja", True)):
        text = jumper.build_urdf(SOURCES / "2D_gait.osim", SOURCES / "arm26.osim", with_arms=arms, urdf_dir=URDF)
        assert urdf_differences(text, (URDF / f"{name}.urdf").read_text(), abs_=1e-9) == [], \
            f"{name}.urdf differs from a fresh build: rerun scripts/build_models.py"


@pytest.mark.slow
def test_build_models_writes_every_model(tmp_path):
    assert build_models(SOURCES, tmp_path) == [tmp_path / f"{n}.urdf" for n in ("svj", "svja", "cyclist", "arm_crank")]
    # the <opensim> map names the source .osim relative to where the URDF is written
    here = Path(os.path.relpath(SOURCES / "2D_gait.osim", tmp_path)).as_posix()
    for name in ("svj", "svja", "cyclist", "arm_crank"):
        text = (tmp_path / f"{name}.urdf").read_text()
        if name.startswith("svj"):
            assert f'file="{here}"' in text
            text = text.replace(f'file="{here}"', 'file="sources/2D_gait.osim"')
        assert urdf_differences(text, (URDF / f"{name}.urdf").read_text(), abs_=1e-9) == [], name


def test_masses_sum_to_the_osim_total(svj, svja):
    assert svj.total_mass == pytest.approx(OSIM_TOTAL_MASS, abs=1e-6)
    assert svja.total_mass == pytest.approx(svj.total_mass, abs=1e-6)
    assert svj.reference["mass"] == pytest.approx(OSIM_TOTAL_MASS, abs=1e-6)
    # the arms are taken out of the torso, not added
    torso = svja.pin_model.inertias[svja.pin_model.getJointId("lumbar_extension")]
    assert torso.mass == pytest.approx(svj.pin_model.inertias[svj.pin_model.getJointId("lumbar_extension")].mass
                                       - 2 * (1.864572 + 1.534315), abs=1e-6)


def test_standing_geometry_is_plausible(svj, svja):
    for human in (svj, svja):
        model = human.pin_model
        data = model.createData()
        q = pin.neutral(model)
        com = pin.centerOfMass(model, data, q)
        height = human.reference["height"]
        assert 1.6 < height < 1.85
        assert 0.53 * height < com[2] < 0.59 * height  # COM at ~55-57 % of standing height
        assert abs(com[1]) < 1e-9  # lumped limbs: no lateral offset
        pin.framesForwardKinematics(model, data, q)
        for frame in ("heel", "toe", "sole"):
            assert abs(data.oMf[model.getFrameId(frame)].translation[2]) < 1e-12  # on the floor at q_root = 0
        heel = data.oMf[model.getFrameId("heel")].translation[0]
        toe = data.oMf[model.getFrameId("toe")].translation[0]
        assert heel < 0.0 < toe and 0.1 < toe - heel < 0.2
        ankle = data.oMi[model.getJointId("ankle_angle")].translation
        knee = data.oMi[model.getJointId("knee_angle")].translation
        hip = data.oMi[model.getJointId("hip_flexion")].translation
        assert 0.05 < ankle[2] < 0.09 and knee[2] - ankle[2] == pytest.approx(0.41569482537490499)
        np.testing.assert_allclose(hip - knee, [0.0045122123214679797, 0.0, 0.39690724592144699], atol=1e-12)


def test_knee_flexion_is_negative_and_moves_the_thigh_back(svj):
    """Same sign meaning as OpenSim: knee_angle < 0 is flexion, hip_flexion > 0 brings the thigh forward."""
    model, data = svj.pin_model, svj.pin_model.createData()
    pin.framesForwardKinematics(model, data, _q(svj, {"knee_angle": -0.5}))
    hip = data.oMi[model.getJointId("hip_flexion")].translation
    assert hip[0] < -0.1  # shank fixed on the foot: a flexed knee puts the hip behind the knee
    pin.framesForwardKinematics(model, data, _q(svj, {"ankle_angle": 0.3}))
    assert data.oMi[model.getJointId("knee_angle")].translation[0] > 0.1  # dorsiflexion tilts the shank forward


def test_joint_limits_present(svj, svja):
    expected = {"ankle_angle": (-0.698131700797732, 0.523598775598299), "knee_angle": (-2.094395102393195, 0.174532925199433),
                "hip_flexion": (-1.047197551196598, 2.094395102393195), "lumbar_extension": (-math.pi / 2, math.pi / 2),
                "shoulder_elev": (-1.57079633, 3.14159265), "elbow_flex": (0.0, 2.26892803)}
    for human in (svj, svja):
        model = human.pin_model
        for name in human.joint_names():
            iq = model.joints[model.getJointId(name)].idx_q
            lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
            assert lo < hi, name
            if name in expected:
                assert (lo, hi) == pytest.approx(expected[name]), name


def test_every_trunk_and_arm_dof_has_muscles_on_both_sides(svja):
    r = _moment_arms(svja, _q(svja, SQUAT))
    names = svja.joint_names()
    for dof in ("lumbar_extension", "shoulder_elev", "elbow_flex", "ankle_angle", "knee_angle", "hip_flexion"):
        col = r[:, names.index(dof)]
        assert col.max() > 0.005 and col.min() < -0.005, dof


@pytest.mark.parametrize(
    "muscle, dof, sign",
    [("vasti", "knee_angle", +1), ("rect_fem", "knee_angle", +1), ("hamstrings", "knee_angle", -1),
     ("bifemsh", "knee_angle", -1), ("soleus", "ankle_angle", -1),
     ("gastroc", "ankle_angle", -1), ("tib_ant", "ankle_angle", +1), ("glut_max", "hip_flexion", -1),
     ("hamstrings", "hip_flexion", -1), ("iliopsoas", "hip_flexion", +1), ("rect_fem", "hip_flexion", +1),
     ("ercspn", "lumbar_extension", +1), ("intobl", "lumbar_extension", -1), ("extobl", "lumbar_extension", -1),
     ("DELT1", "shoulder_elev", +1), ("BIClong", "shoulder_elev", +1), ("TRIlong", "shoulder_elev", -1),
     ("BIClong", "elbow_flex", +1), ("BICshort", "elbow_flex", +1), ("BRA", "elbow_flex", +1),
     ("TRIlong", "elbow_flex", -1), ("TRIlat", "elbow_flex", -1), ("TRImed", "elbow_flex", -1)],
)
def test_moment_arm_signs_in_a_squat(svja, muscle, dof, sign):
    """Knee/ankle/hip extension = + knee_angle, - ankle_angle (plantarflexion), - hip_flexion."""
    r = _moment_arms(svja, _q(svja, SQUAT))
    value = r[svja.muscle_names().index(muscle), svja.joint_names().index(dof)]
    assert sign * value > 0.005, f"{muscle} on {dof}: r = {value:.4f} m"


def test_lumbar_can_be_held_in_a_squat(svj):
    """Erector spinae strength x moment arm exceeds the torso's gravity moment about the lumbar joint."""
    posture = dict(SQUAT, lumbar_extension=-0.4)
    q = _q(svj, posture)
    model, data = svj.pin_model, svj.pin_model.createData()
    tau = pin.rnea(model, data, q, np.zeros(model.nv), np.zeros(model.nv))
    j = svj.joint_names().index("lumbar_extension")
    r = _moment_arms(svj, q)[:, j]
    lp = link_pose_numeric(model, data, q)
    capacity = sum(max(r[i], 0.0) * float(strength(m, path_length(m, lp), 0.0)) for i, m in enumerate(svj.muscles))
    assert capacity > 1.5 * abs(tau[j]) > 10.0


def test_muscle_parameters_come_from_the_osim(svj):
    vasti = svj.muscle("vasti")
    assert vasti.max_isometric_force == pytest.approx(2 * 5000)
    assert vasti.optimal_fiber_length == pytest.approx(0.107708763662917)
    assert vasti.tendon_slack_length == pytest.approx(0.116768379298115)
    assert vasti.pennation_angle == pytest.approx(0.05235988)
    assert "2D_gait" in vasti.source
    assert len([m for m in svj.muscles]) == 9 + 3


def _write_muscles(tmp_path, body: str) -> Path:
    text = (URDF / "svj.urdf").read_text()
    start, end = text.index("  <muscles>"), text.index("</muscles>") + len("</muscles>")
    path = tmp_path / "bad.urdf"
    path.write_text(text[:start] + "  <muscles>\n" + body + "\n  </muscles>" + text[end:])
    return path


GOOD = ('max_isometric_force="100" optimal_fiber_length="0.1" tendon_slack_length="0.2" pennation_angle="0" '
        'max_contraction_velocity="10"')


@pytest.mark.parametrize(
    "body, message",
    [
        (f'<muscle name="m1" {GOOD}><point link="thigh" xyz="0 0 0"/><point link="nowhere" xyz="0 0 0.1"/></muscle>',
         "unknown link"),
        ('<muscle name="m1" max_isometric_force="100" optimal_fiber_length="0.1" pennation_angle="0" '
         'max_contraction_velocity="10"><point link="thigh" xyz="0 0 0"/><point link="shank" xyz="0 0 0"/></muscle>',
         "missing attribute tendon_slack_length"),
        (f'<muscle name="m1" {GOOD.replace("100", "nan")}><point link="thigh" xyz="0 0 0"/><point link="shank" xyz="0 0 0"/></muscle>',
         "not finite"),
        (f'<muscle name="m1" {GOOD.replace("100", "abc")}><point link="thigh" xyz="0 0 0"/><point link="shank" xyz="0 0 0"/></muscle>',
         "not a number"),
        (f'<muscle name="m1" {GOOD.replace("100", "-5")}><point link="thigh" xyz="0 0 0"/><point link="shank" xyz="0 0 0"/></muscle>',
         "must be > 0"),
        (f'<muscle name="m1" {GOOD}><point link="thigh" xyz="0 0 0"/></muscle>', "at least 2 points"),
        (f'<muscle name="m1" {GOOD}><point link="thigh" xyz="0 0 nan"/><point link="shank" xyz="0 0 0"/></muscle>',
         "3 finite numbers"),
    ],
)
def test_bad_muscle_xml_names_file_and_muscle(tmp_path, body, message):
    path = _write_muscles(tmp_path, body)
    model = pin.buildModelFromUrdf(str(path))
    for kwargs in ({"model": model}, {}):
        with pytest.raises(UserError) as exc:
            load_muscles(path, **kwargs)
        assert exc.value.key == "muscle m1" and exc.value.file == str(path)
        assert message in str(exc.value)
    with pytest.raises(UserError):
        load_human(path)


def test_missing_model_file_is_a_user_error(tmp_path):
    with pytest.raises(UserError) as exc:
        load_human(tmp_path / "nope.urdf")
    assert exc.value.file == str(tmp_path / "nope.urdf")


def test_scaling_doubles_lengths_and_sets_the_mass(svja):
    ref = svja.reference
    big = load_human(URDF / "svja.urdf", subject_height=2 * ref["height"], subject_mass=1.5 * ref["mass"])
    assert big.subject == pytest.approx({"height": 2 * ref["height"], "mass": 1.5 * ref["mass"]})
    # to the file's precision: its link masses and reference mass are written with 10 significant digits
    assert big.total_mass == pytest.approx(1.5 * ref["mass"], rel=1e-9)
    q = _q(svja, SQUAT)
    m0, m1 = svja.pin_model, big.pin_model
    d0, d1 = m0.createData(), m1.createData()
    c0, c1 = pin.centerOfMass(m0, d0, q), pin.centerOfMass(m1, d1, q)
    np.testing.assert_allclose(c1, 2 * c0, atol=1e-12)
    # inertia about the COM scales with mass * length^2
    i0 = m0.inertias[m0.getJointId("knee_angle")].inertia
    i1 = m1.inertias[m1.getJointId("knee_angle")].inertia
    np.testing.assert_allclose(i1, 1.5 * 4 * i0, rtol=1e-12)
    # muscle lengths double, forces x 1.5^(2/3), strength curves unchanged at the same posture
    lp0, lp1 = link_pose_numeric(m0, d0, q), link_pose_numeric(m1, d1, q)
    for a, b in zip(svja.muscles, big.muscles):
        assert float(path_length(b, lp1)) == pytest.approx(2 * float(path_length(a, lp0)), rel=1e-12)
        assert b.max_isometric_force == pytest.approx(a.max_isometric_force * 1.5 ** (2 / 3))
        assert b.tendon_slack_length == pytest.approx(2 * a.tendon_slack_length)
        n0 = float(strength(a, path_length(a, lp0), 0.0)) / a.max_isometric_force
        n1 = float(strength(b, path_length(b, lp1), 0.0)) / b.max_isometric_force
        assert n1 == pytest.approx(n0, rel=1e-9)
    # the build script's --height/--mass gives the same model as scaling in memory
    text = jumper.build_urdf(SOURCES / "2D_gait.osim", SOURCES / "arm26.osim", with_arms=True,
                                   height=2 * ref["height"], mass=1.5 * ref["mass"])
    root = ET.fromstring(text)
    assert float(root.find("iid_reference").get("height")) == pytest.approx(2 * ref["height"])
    built = pin.buildModelFromXML(text)
    assert sum(i.mass for i in built.inertias) == pytest.approx(1.5 * ref["mass"], rel=1e-9)
    np.testing.assert_allclose(pin.centerOfMass(built, built.createData(), q), c1, atol=1e-9)


def test_bad_subject_is_a_user_error():
    with pytest.raises(UserError) as exc:
        load_human(URDF / "svj.urdf", subject_height=-1.0)
    assert exc.value.key == "subject_height"


def test_strength_curves():
    assert float(active_force_length(1.0)) == pytest.approx(1.0, abs=1e-4)
    assert float(force_velocity(0.0)) == pytest.approx(1.0, abs=1e-3)
    assert float(force_velocity(-1.0)) == pytest.approx(0.0, abs=1e-3)
    assert float(force_velocity(0.5)) > 1.4  # eccentric enhancement
    assert float(passive_force_length(1.0)) < 0.02 < float(passive_force_length(1.4))
    m = load_human(URDF / "svj.urdf").muscle("soleus")
    l_opt_mt = m.tendon_slack_length + m.optimal_fiber_length * math.cos(m.pennation_angle)
    at_opt = float(strength(m, l_opt_mt, 0.0))
    assert at_opt == pytest.approx(m.max_isometric_force * math.cos(m.pennation_angle), rel=2e-3)
    # bounded below by a positive floor, smooth, and symbolic
    lmt, vmt = ca.SX.sym("l"), ca.SX.sym("v")
    f = ca.Function("soleus_strength", [lmt, vmt], [strength(m, lmt, vmt)], ["l_mt", "v_mt"], ["N"])
    grid = [(l, v) for l in np.linspace(0.5 * m.tendon_slack_length, 2 * l_opt_mt, 25) for v in (-2.0, -0.5, 0.0, 0.5)]
    values = np.array([float(f(l, v)) for l, v in grid])
    assert np.all(values >= 0.9e-3 * m.max_isometric_force)
    assert np.all(values <= 1.9 * m.max_isometric_force)
    grad = ca.Function("g", [lmt, vmt], [ca.gradient(strength(m, lmt, vmt), ca.vertcat(lmt, vmt))])
    assert np.all(np.isfinite(np.array([grad(l, v).full().ravel() for l, v in grid])))


def test_solve_path_does_not_import_the_builders():
    """The builders are offline tools: solving must not import them (fresh interpreter, clean sys.modules)."""
    import subprocess
    import sys

    code = ("import sys, iid_pin.solve.driver; "
            "print([m for m in sys.modules if 'builders' in m or 'build_jumper' in m])")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip().splitlines()[-1] == "[]"


# Postures (rad) of the push-off: upright, the bundled squat, the bundled SVJ's take-off.
INERTIA_POSTURES = [
    dict(ankle_angle=0.0, knee_angle=0.0, hip_flexion=0.0, lumbar_extension=0.0),
    dict(ankle_angle=0.52, knee_angle=-1.571, hip_flexion=1.74, lumbar_extension=-0.49),
    dict(ankle_angle=-0.52, knee_angle=-0.43, hip_flexion=0.36, lumbar_extension=-0.04),
]


def _osim_body_in_shank(gait, posture):
    """2D_gait.osim with both legs at ``posture``: whole-body mass, COM in the right tibia's axes relative to
    the right ankle centre (turned into our axes by C), and the central moment of inertia about the sagittal
    normal (OpenSim's z)."""
    from iid_pin.opensim.kinematics import body_poses, parent_frame

    values = {}
    for ours, theirs in (("ankle_angle", "ankle_angle"), ("knee_angle", "knee_angle"), ("hip_flexion", "hip_flexion")):
        values[f"{theirs}_r"] = values[f"{theirs}_l"] = posture[ours]
    values["lumbar"] = posture["lumbar_extension"]
    poses = body_poses(gait, values)
    bodies = [b for b in gait.bodies.values() if b.mass > 0]
    mass = sum(b.mass for b in bodies)
    com = sum(b.mass * (poses[b.name][:3, :3] @ b.com + poses[b.name][:3, 3]) for b in bodies) / mass
    izz = 0.0
    for b in bodies:
        rot = poses[b.name][:3, :3]
        d = rot @ b.com + poses[b.name][:3, 3] - com
        izz += (rot @ b.inertia @ rot.T)[2, 2] + b.mass * (d[0] ** 2 + d[1] ** 2)
    ankle = poses["tibia_r"] @ parent_frame(gait.joints["ankle_r"])
    rel = poses["tibia_r"][:3, :3].T @ (com - ankle[:3, 3])
    return mass, jumper.C @ rel, izz


@pytest.mark.parametrize("posture", INERTIA_POSTURES)
def test_lumped_body_has_the_osim_mass_distribution(svj, posture):
    """The two-leg lumping keeps 2D_gait's whole-body mass, centre of mass (relative to the ankle, in the shank's
    axes; sagittal components, the lateral offsets being dropped by design) and central sagittal moment of
    inertia at any posture of both legs (2D_gait.osim's own kinematics, iid_pin.opensim.kinematics)."""
    from iid_pin.opensim.reader import parse_osim

    mass, com_osim, izz_osim = _osim_body_in_shank(parse_osim(SOURCES / "2D_gait.osim"), posture)
    model, data = svj.pin_model, svj.pin_model.createData()
    q = _q(svj, posture)
    com = pin.centerOfMass(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    shank = data.oMf[model.getFrameId("shank")]
    pin.ccrba(model, data, q, np.zeros(model.nv))
    assert sum(i.mass for i in model.inertias) == pytest.approx(mass, rel=1e-9)     # the file's 10 digits
    np.testing.assert_allclose((shank.rotation.T @ (com - shank.translation))[[0, 2]], com_osim[[0, 2]], atol=1e-9)
    assert data.Ig.inertia[1, 1] == pytest.approx(izz_osim, rel=1e-9)
