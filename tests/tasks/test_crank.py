"""The crank-rotation study (the seed's Example III): problems/crank_rotation.toml solved on a coarse mesh and
re-checked with numeric Pinocchio and numpy: the hand stays on the handle, the crank's own dynamics hold with the
hand force of the solution, inverse dynamics, the metabolic power formula, rest to rest; bad input; validation
against a constructed reference; the A-D study script."""

import csv
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from iid_pin.cli import main
from iid_pin.io.hdf5 import read_result, write_result
from iid_pin.model.loading import link_pose_numeric, load_human
from iid_pin.model.muscles import path_length
from iid_pin.solve.driver import solve_problem
from iid_pin.problem.spec import load_problem

from tests.paths import ROOT

PROBLEM = ROOT / "problems" / "crank_rotation.toml"
FAST = ["solver.compile=false"]
I, B = 0.02, 0.37


@pytest.fixture(scope="module")
def solved():
    spec = load_problem(PROBLEM, intervals=12, overrides=FAST)
    result, prepared = solve_problem(spec, warm_start=False)
    built = prepared.built
    assert result.converged, result.status
    return result, built


def _state(result, k):
    return result.motion.q[k], result.motion.v[k], result.motion.a[k]


@pytest.mark.slow
def test_hand_stays_on_the_handle_and_the_crank_obeys_its_dynamics(solved):
    """At every point (Hermite-Simpson midpoints included) the hand and the handle coincide in the plane to
    1e-6 m, and I θ'' + B θ' equals the moment of the hand's force about the crank axis, r eᵀF, computed
    here from the solved hand force and Pinocchio's placement of the handle."""
    result, built = solved
    model = built.human.pin_model
    data = model.createData()
    hand, handle = model.getFrameId("hand"), model.getFrameId("handle")
    c = result.motion.joint("crank")
    worst_gap = worst_law = 0.0
    for k in range(result.n_nodes):
        q, v, a = _state(result, k)
        pin.framesForwardKinematics(model, data, q)
        gap = data.oMf[hand].translation - data.oMf[handle].translation
        worst_gap = max(worst_gap, np.abs(gap[:2]).max())
        force = -result.outputs.values["grip_force_on_b"][k]          # the hand's force on the handle
        arm = data.oMf[handle].translation - data.oMi[model.getJointId("crank")].translation
        moment = np.cross(arm, force)[2]
        worst_law = max(worst_law, abs(I * a[c] + B * v[c] - moment))
        assert result.outputs.values["crank_moment"][k] == pytest.approx(moment, abs=1e-9)
    assert worst_gap < 1e-6, worst_gap
    assert worst_law < 1e-8, worst_law
    assert np.abs(result.outputs.values["grip_drift"]).max() < 1e-9
    # the force split: normal along the arm, tangential across it (clockwise > 0), and F = Fn e_r + Ft e_t
    fn, ft = result.outputs.values["hand_force_normal"], result.outputs.values["hand_force_tangential"]
    np.testing.assert_allclose(np.hypot(fn, ft), np.linalg.norm(result.outputs.values["hand_force"][:, :2], axis=1),
                               atol=1e-9)
    np.testing.assert_allclose(-0.10 * ft, result.outputs.values["crank_moment"], atol=1e-9)


@pytest.mark.slow
def test_inverse_dynamics_and_muscle_moments_recheck_with_pinocchio(solved):
    """rnea(q, v, a) from numeric Pinocchio equals the muscles' Σ r_i f_i (moment arms by finite differences of
    the path lengths) plus the loop's Jᵀλ and the crank load, in every row but the supports' (the crank's
    centre and radius: fixed environment joints, whose rows the NLP does not impose)."""
    result, built = solved
    model = built.human.pin_model
    data = model.createData()
    human = built.human
    supports = [result.motion.joint(n) for n in ("crank_x", "crank_y", "crank_radius")]
    rows = [i for i in range(result.motion.nv) if i not in supports]
    assert not any(label.startswith("inverse dynamics crank_x") for label in built.g_labels)
    c = result.motion.joint("crank")
    for k in range(0, result.n_nodes, 3):
        q, v, a = _state(result, k)
        tau = pin.rnea(model, data, q, v, a)
        lengths = lambda x: np.array([float(path_length(m, link_pose_numeric(model, data, x))) for m in human.muscles])
        arms = np.zeros((len(human.muscles), model.nv))
        for j in range(model.nv):
            e = np.zeros(model.nq)
            e[j] = 1e-6
            arms[:, j] = -(lengths(q + e) - lengths(q - e)) / 2e-6
        muscle = arms.T @ result.forces.muscles.force[k]
        np.testing.assert_allclose(muscle[rows], result.forces.tau_muscle[k][rows], atol=1e-5)
        grip = next(e for e in built.elements if e.name == "grip")
        loop = np.array(grip.jacobian(q)).T @ result.outputs.values["grip_wrench"][k]
        load = np.zeros(model.nv)
        load[c] = -(I * a[c] + B * v[c])
        np.testing.assert_allclose(tau[rows], (muscle + loop + load)[rows], atol=1e-5)


@pytest.mark.slow
def test_rest_to_rest_clockwise_by_the_given_angle(solved):
    result, _ = solved
    c = result.motion.joint("crank")
    assert result.motion.q[0, c] == pytest.approx(0.0, abs=1e-9)                       # start point A
    assert result.motion.q[-1, c] == pytest.approx(-math.radians(100.0), abs=1e-9)     # clockwise seen from above
    np.testing.assert_allclose(result.motion.v[[0, -1]], 0.0, atol=1e-8)              # the arm too, through the loop
    s = result.summary.values
    assert s["crank_angle_travelled"] == pytest.approx(100.0, abs=1e-6)
    assert s["duration"] == pytest.approx(1.0)
    assert s["peak_crank_velocity"] > 100.0 / 1.0                               # faster than the mean somewhere


@pytest.mark.slow
def test_metabolic_power_formula(solved):
    """Each muscle's Ė = P/0.25 while it shortens, P/(-1.2) while it lengthens, P = -F_fibre v_fibre, recomputed
    from the muscle forces and the path lengths (rigid tendon, constant-thickness pennation: v_fibre = v_MT cos α,
    F_fibre = f / cos α); the smoothed rate stays within ε/2 (1/0.25 + 1/1.2) above it; the summary's F is its
    integral; the objective term is the smoothed rate's Simpson integral."""
    result, built = solved
    model = built.human.pin_model
    data = model.createData()
    muscles = built.human.muscles
    eps = 0.001
    exact = np.zeros((result.n_nodes, len(muscles)))
    for k in range(result.n_nodes):
        q, v, _ = _state(result, k)
        dt = 1e-7
        l0 = np.array([float(path_length(m, link_pose_numeric(model, data, q - dt * v))) for m in muscles])
        l1 = np.array([float(path_length(m, link_pose_numeric(model, data, q + dt * v))) for m in muscles])
        lm = 0.5 * (l0 + l1)
        v_mt = (l1 - l0) / (2 * dt)
        for i, m in enumerate(muscles):
            h = m.optimal_fiber_length * math.sin(m.pennation_angle)
            cos_a = (lm[i] - m.tendon_slack_length) / math.hypot(h, lm[i] - m.tendon_slack_length)
            power = -(result.forces.muscles.force[k, i] / cos_a) * (v_mt[i] * cos_a)
            exact[k, i] = power / 0.25 if power > 0 else power / -1.2
    # rigid tendon: the fibre's power is the musculotendon unit's, -f v_MT
    np.testing.assert_allclose(result.outputs.values["fiber_power"],
                               -result.forces.muscles.force * result.outputs.values["muscles_lengthening_velocity"], atol=1e-8)
    smoothed = result.outputs.values["metabolic_power"]
    assert np.all(smoothed >= exact - 1e-6)
    assert np.all(smoothed - exact <= eps / 2 * (1 / 0.25 + 1 / 1.2) + 1e-6)
    t = result.motion.time
    trapezoid = float(np.sum(0.5 * (exact[1:] + exact[:-1]).sum(axis=1) * np.diff(t)))
    assert result.summary.values["metabolic_energy"] == pytest.approx(trapezoid, rel=1e-5)
    h = np.diff(t[::2])
    total = smoothed.sum(axis=1)
    simpson = float(np.sum(h / 6 * (total[0:-1:2] + 4 * total[1::2] + total[2::2])))
    assert result.solve.objective_terms["metabolic_energy"] == pytest.approx(simpson, rel=1e-9)
    # almost all of it pays for the work the crank's damping dissipates, B ∫ θ'² dt, at 25 % efficiency
    c = result.motion.joint("crank")
    damping = float(np.sum(h / 6 * (B * result.motion.v[0:-1:2, c] ** 2 + 4 * B * result.motion.v[1::2, c] ** 2
                                    + B * result.motion.v[2::2, c] ** 2)))
    assert result.summary.values["positive_fiber_work"] == pytest.approx(damping, rel=0.1)


def test_arm26_muscles_keep_their_lengths_in_the_horizontal_plane():
    """Turning arm26 into the horizontal plane is a rigid rotation: the six arm26 muscles have the lengths they
    have on the jumper's (sagittal) arm at the same shoulder and elbow angles."""
    crank, svja = load_human(ROOT / "urdf" / "arm_crank.urdf"), load_human(ROOT / "urdf" / "svja.urdf")
    names = ["TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA"]
    for shoulder, elbow in ((0.0, 0.3), (0.8, 1.2), (1.6, 2.0), (-0.4, 0.0)):
        found = []
        for human, joints in ((crank, ("shoulder", "elbow")), (svja, ("shoulder_elev", "elbow_flex"))):
            model = human.pin_model
            q = pin.neutral(model)
            for joint, value in zip(joints, (shoulder, elbow)):
                q[model.joints[model.getJointId(joint)].idx_q] = value
            pose = link_pose_numeric(model, model.createData(), q)
            found.append([float(path_length(human.muscle(n), pose)) for n in names])
        np.testing.assert_allclose(found[0], found[1], atol=1e-12)


@pytest.mark.parametrize("change,words", [
    ("model.fixed_joints.crank_radius=-0.1", "crank_radius = -0.1 m is outside the joint's range"),
    ("model.fixed_joints.crank_radius=0.0", "crank_radius = 0 m is outside"),
    ("constraint.crank_rotation.start=E", "unknown start point 'E'; known: A, B, C, D"),
    ("constraint.crank_rotation.angle=0", "angle must be a clockwise rotation"),
    ("model.fixed_joints.crank_x=0.9", "out of the arm's reach"),
    ("model.fixed_joints.crank_x=0.2", "nearer than the arm's shortest reach"),
    ("model.fixed_joints={crank_x=0.1, crank_y=0.5, crank_radius=0.1}", "needs shoulder near 131 deg, outside its range"),
    ("objective.metabolic_energy.lengthening_efficiency=1.2", "lengthening_efficiency must be < 0"),
    ("objective.metabolic_energy.shortening_efficiency=-0.25", "shortening_efficiency must lie in (0, 1]"),
])
def test_bad_input_exits_2_with_a_clear_message(tmp_path, capsys, change, words):
    out = tmp_path / "bad.h5"
    code = main(["solve", str(PROBLEM), "-o", str(out), "-q", "--set", change, "--set", FAST[0]])
    err = capsys.readouterr().err
    assert code == 2 and words in err and "Traceback" not in err, err
    assert "crank_rotation.toml" in err
    assert not out.exists()


def _reference(result, path, scale=1.25):
    """A reference at the result's own points: the crank angle as predicted, the normal force scaled."""
    t = result.motion.time
    rows = np.c_[t, result.outputs.values["crank_angle"], scale * result.outputs.values["hand_force_normal"]]
    np.savetxt(path, rows, delimiter=",", header="time,crank_angle,hand_force_normal", comments="")


@pytest.mark.slow
def test_validate_against_a_constructed_reference(solved, tmp_path, capsys):
    """The crank angle as measured gives NRMSE = M = P = C = 0, r2 = 1; the normal force measured 1.25 times the
    prediction gives Geers M = 1/1.25 - 1 = -0.2, P = 0, C = 0.2, r2 = 1 and NRMSE = 0.25 rms(F) / (1.25 range(F))
    (time means by the trapezoid, the grid on the result's own uniform points)."""
    result, _ = solved
    h5 = write_result(tmp_path / "crank_A.h5", result)
    _reference(result, tmp_path / "A.csv")
    code = main(["validate", str(h5), "--reference", str(tmp_path / "A.csv"), "--align", "start",
                 "--points", str(result.n_nodes), "-o", str(tmp_path / "val"), "--no-figures"])
    assert code == 0, capsys.readouterr().err
    rows = {r["quantity"]: r for r in csv.DictReader((tmp_path / "val" / "validation.csv").open())}
    assert sorted(rows) == ["crank_angle", "hand_force_normal"]
    angle, force = rows["crank_angle"], rows["hand_force_normal"]
    for key in ("NRMSE", "M", "P", "C"):
        assert float(angle[key]) == pytest.approx(0.0, abs=1e-6)
    assert float(angle["r2"]) == pytest.approx(1.0, abs=1e-9)
    fn = result.outputs.values["hand_force_normal"]
    grid = np.linspace(0.0, result.motion.time[-1], result.n_nodes)
    f = np.interp(grid, result.motion.time, fn)
    assert float(force["M"]) == pytest.approx(-0.2, abs=1e-4)
    assert float(force["P"]) == pytest.approx(0.0, abs=1e-4)
    assert float(force["C"]) == pytest.approx(0.2, abs=1e-4)
    assert float(force["r2"]) == pytest.approx(1.0, abs=1e-9)
    rms = math.sqrt(float(np.sum(0.5 * (f[1:] ** 2 + f[:-1] ** 2) * np.diff(grid))) / grid[-1])   # time mean
    assert float(force["NRMSE"]) == pytest.approx(0.25 * rms / (1.25 * np.ptp(f)), rel=1e-6)
    assert "Normal hand contact force (N)" in capsys.readouterr().out


@pytest.mark.slow
def test_study_sweep_writes_the_seed_table_per_start_point(tmp_path):
    """The crank study through `iid-pin sweep --reference-dir`: two start points on a coarse mesh, one HDF5
    each, the summary, the figures, and the validation table (iid_pin/tasks/crank/sweep.py) of the start
    point that has a measured file in the folder."""
    refs = tmp_path / "measured"
    refs.mkdir()
    first = solve_problem(load_problem(PROBLEM, intervals=8, overrides=FAST + ['constraint.crank_rotation.start="C"']),
                          warm_start=False)[0]
    _reference(first, refs / "C.csv", scale=1.0)
    study = tmp_path / "study.toml"
    study.write_text(f'[study]\nname = "crank_mini"\nproblem = "{PROBLEM}"\n\n[sweep]\nworkers = 0\n'
                     + "".join(f'\n[conditions.{s}]\nset = ["constraint.crank_rotation.start={s}"]\n' for s in "AC"))
    out = tmp_path / "study"
    args = ["sweep", str(study), "-o", str(out), "--intervals", "8", "--set", FAST[0], "-q"]
    assert main([*args, "--reference-dir", str(refs)]) == 0
    for name in ("A_base.h5", "C_base.h5", "summary.csv", "summary.md", "figures/crank_base.png",
                 "figures/activity_base.png", "validation.csv", "validation.md"):
        assert (out / name).is_file(), name
    assert read_result(out / "C_base.h5").outputs.values["crank_angle"][0] == pytest.approx(180.0)
    assert [r["condition"] for r in csv.DictReader((out / "summary.csv").open())] == ["A", "C"]
    table = list(csv.DictReader((out / "validation.csv").open()))
    assert [(r["condition"], r["quantity"]) for r in table] == [("C", "Crank angle"), ("C", "Normal hand contact force")]
    assert all(float(r["C"]) < 1e-3 for r in table)     # the reference is that very solution
    assert main([*args, "--reference-dir", str(tmp_path / "nosuch")]) == 2
    (refs / "C.csv").rename(refs / "E.csv")
    assert main([*args, "--reference-dir", str(refs)]) == 2          # no file for any condition


def test_arm_crank_model_regenerates_and_holds_the_crank():
    """urdf/arm_crank.urdf is what the builder writes; one arm (arm26's masses), nine muscles, the crank and its
    handle massless, the handle at crank_radius along the crank arm from the centre (crank_x, crank_y)."""
    from iid_pin.builders.arm_crank import build_arm_crank_urdf

    from iid_pin.model.urdf_compare import urdf_differences

    fresh = build_arm_crank_urdf(ROOT / "urdf" / "sources" / "arm26.osim")
    assert urdf_differences(fresh, (ROOT / "urdf" / "arm_crank.urdf").read_text(), abs_=1e-9) == [], \
        "arm_crank.urdf differs from a fresh build: rerun scripts/build_models.py"
    human = load_human(ROOT / "urdf" / "arm_crank.urdf")
    model = human.pin_model
    assert human.total_mass == pytest.approx(1.864572 + 1.534315, abs=1e-9)
    assert human.muscle_names() == ["TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA", "DELT1", "DELT3",
                                    "PECM1"]
    data = model.createData()
    q = pin.neutral(model)
    for name, value in (("crank_x", 0.45), ("crank_y", -0.05), ("crank", 0.7), ("crank_radius", 0.12)):
        q[model.joints[model.getJointId(name)].idx_q] = value
    pin.framesForwardKinematics(model, data, q)
    shoulder = data.oMi[model.getJointId("shoulder")].translation
    handle = data.oMf[model.getFrameId("handle")].translation - shoulder
    np.testing.assert_allclose(handle, [0.45 + 0.12 * math.cos(0.7), -0.05 + 0.12 * math.sin(0.7), 0.0], atol=1e-12)
