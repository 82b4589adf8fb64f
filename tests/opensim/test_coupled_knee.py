"""The knee's coupled translations kept as joints (`import-osim --coupled-translations joints`), the URDF's
<couplers> and the coordinate_coupler element that holds them in a problem (docs/opensim.md)."""

import importlib.util
import re
from pathlib import Path
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from tests.paths import ROOT

OSIM = ROOT / "urdf" / "sources" / "squatToStand_3dof9musc.osim"
KNEE_URDF = ROOT / "urdf" / "squat_to_stand_knee.urdf"
KNEE_PROBLEM = ROOT / "problems" / "squat_to_stand_knee.toml"
PATELLA_URDF = ROOT / "urdf" / "squat_to_stand_knee_patella.urdf"
TRANSLATIONS = ("knee_r_translation1", "knee_r_translation2")


def _imported(tmp_path, osim=OSIM, mode="joints", name="knee.urdf", bodies="fixed"):
    from iid_pin.opensim.importer import import_osim, urdf_text

    model = import_osim(osim, coupled_translations=mode, coupled_bodies=bodies)
    urdf = tmp_path / name
    urdf.write_text(urdf_text(model, urdf))
    return model, urdf


@pytest.mark.slow
def test_moving_knee_reproduces_the_osim_kinematics(tmp_path):
    """Every body but the patella (fixed on the tibia) where the .osim puts it, to 1e-9 m (the file keeps 10 significant digits), at random postures
    with the translations set by the couplers; the pin's femur is millimetres off."""
    from iid_pin.model.couplers import complete_posture
    from iid_pin.model.loading import load_human
    from iid_pin.opensim.reader import parse_osim
    from iid_pin.opensim.joints import to_ours
    from iid_pin.opensim.kinematics import body_poses
    from iid_pin.opensim.paths import urdf_link_poses

    model, urdf = _imported(tmp_path)
    assert model.dofs == [*TRANSLATIONS, "knee_angle_r", "ankle_angle_r", "hip_flexion_r"]
    assert [c.joint for c in model.couplers] == list(TRANSLATIONS)
    assert all(len(c.coefficients) == 2 and "max error" in c.note for c in model.couplers)   # linear: OpenSim's extension
    assert [c.joint for c in model.opensim.coordinates if c.joint in TRANSLATIONS] == []    # OpenSim computes them
    human = load_human(urdf)
    assert [(c.joint, c.coordinate) for c in human.couplers] == [(c.joint, c.coordinate) for c in model.couplers]
    for read, made in zip(human.couplers, model.couplers):          # the URDF's 12 digits
        np.testing.assert_allclose(read.coefficients, made.coefficients, rtol=1e-9, atol=1e-18)
    osim = parse_osim(OSIM)
    rng = np.random.default_rng(7)
    postures = [{"knee_angle_r": rng.uniform(-2.09, 0.0), "ankle_angle_r": rng.uniform(-0.5, 0.7),
                 "hip_flexion_r": rng.uniform(-2.0, 0.5)} for _ in range(5)]
    ours = urdf_link_poses(human.pin_model, [complete_posture(p, human.couplers) for p in postures])
    _, pin_urdf = _imported(tmp_path, mode="pin", name="pin.urdf")
    pinned = urdf_link_poses(load_human(pin_urdf).pin_model, postures)
    off = 0.0
    for k, posture in enumerate(postures):
        for body, pose in body_poses(osim, posture).items():
            if body in ("ground", "patella_r"):
                continue
            np.testing.assert_allclose(ours[body][k], to_ours(pose), atol=1e-9, err_msg=body)
            off = max(off, np.linalg.norm(pinned[body][k][:3, 3] - to_ours(pose)[:3, 3]))
    assert off > 5e-4


@pytest.mark.slow
def test_patella_on_coupled_joints_follows_the_osim_kinematics(tmp_path):
    """--coupled-bodies joints: the patella on three coupled joints (its splines of knee_angle_r_beta =
    -knee_angle_r, as polynomials of knee_angle_r), every body where the .osim puts it within the stated fit
    errors (0.03 mm, 0.56 mrad); its coupled coordinate still mapped as -knee_angle_r."""
    from iid_pin.model.couplers import complete_posture
    from iid_pin.model.loading import load_human
    from iid_pin.opensim.reader import parse_osim
    from iid_pin.opensim.joints import to_ours
    from iid_pin.opensim.kinematics import body_poses, complete_values
    from iid_pin.opensim.paths import urdf_link_poses

    model, urdf = _imported(tmp_path, bodies="joints")
    patella = ["patellofemoral_r_translation1", "patellofemoral_r_translation2", "patellofemoral_r_rotation1"]
    assert [c.joint for c in model.couplers] == [*TRANSLATIONS, *patella]
    assert all(c.coordinate == "knee_angle_r" and "max error" in c.note for c in model.couplers)
    assert [(c.joint, c.scale) for c in model.opensim.coordinates if c.path.endswith("beta")] == [("knee_angle_r", -1.0)]
    human = load_human(urdf)
    osim = parse_osim(OSIM)
    postures = [{"knee_angle_r": q, "ankle_angle_r": 0.3, "hip_flexion_r": -1.0} for q in np.linspace(-2.09, 0.0, 9)]
    ours = urdf_link_poses(human.pin_model, [complete_posture(p, human.couplers) for p in postures])
    worst = 0.0
    for k, posture in enumerate(postures):
        for body, pose in body_poses(osim, complete_values(osim, posture)).items():
            if body != "ground":
                worst = max(worst, np.linalg.norm(ours[body][k][:3, 3] - to_ours(pose)[:3, 3]),
                            0.05 * np.abs(ours[body][k][:3, :3] - to_ours(pose)[:3, :3]).max())
    assert 1e-7 < worst < 1e-4


def _strip_wraps(tmp_path) -> Path:
    """The squat .osim without wrap objects on the paths (OpenSim's lengths are then its point paths')."""
    text = re.sub(r"<PathWrapSet>.*?</PathWrapSet>", "<PathWrapSet><objects /><groups /></PathWrapSet>",
                  OSIM.read_text(), flags=re.S)
    path = tmp_path / "squat_no_wraps.osim"
    path.write_text(text)
    return path


@pytest.mark.slow
def test_moving_knee_path_lengths_and_moment_arms_equal_opensims(tmp_path):
    """Without wrap objects, the muscles not on the patella have OpenSim's lengths to 1e-9 m and its moment
    arms (the total derivative through the couplers) to 1e-7 m, where the pin knee is off by millimetres; with
    the patella on its joints its muscles have them within its polynomials' error."""
    if importlib.util.find_spec("opensim") is None:
        pytest.skip("opensim not installed (pip install opensim)")
    from iid_pin.opensim.check import compare_with_opensim

    osim = _strip_wraps(tmp_path)
    exact = {"bifemsh_r", "med_gas_r", "semimem_r", "glut_max2_r", "psoas_r", "soleus_r", "tib_ant_r"}
    for mode, name, bodies in (("joints", "knee.urdf", "fixed"), ("pin", "pin.urdf", "fixed"),
                               ("joints", "patella.urdf", "joints")):
        _, urdf = _imported(tmp_path, osim, mode, name, bodies)
        errors = {e.name: e for e in compare_with_opensim(osim, urdf)[0]}
        knee = [errors[m] for m in ("bifemsh_r", "med_gas_r", "semimem_r")]
        if bodies == "joints":        # the patella's muscles too, within its polynomials' error
            for m in ("rect_fem_r", "vas_int_r"):
                assert errors[m].length_max < 1e-4 and max(errors[m].moment_arm_rms) < 1e-3, errors[m]
        if mode == "joints":
            for m in exact:
                assert errors[m].length_max < 1e-9 and max(errors[m].moment_arm_rms) < 1e-7, errors[m]
        else:
            assert all(e.length_max > 5e-4 for e in knee)


def _coupler_context(coefficients):
    """A ModelContext of the knee URDF whose translations follow ``coefficients`` (one polynomial for both)."""
    from iid_pin.elements.model_context import ModelContext
    from iid_pin.model.couplers import Coupler
    from iid_pin.model.loading import load_human
    from iid_pin.model.symbolic import SymbolicDynamics

    human = load_human(KNEE_URDF)
    couplers = tuple(Coupler(j, "knee_angle_r", tuple(s * c for c in coefficients)) for j, s in zip(TRANSLATIONS, (1, -0.5)))
    return human, couplers, ModelContext(SymbolicDynamics(human.pin_model), human.joint_names(), human.muscles,
                                         500.0, 9.81, np.zeros(human.pin_model.nq), Path("p.toml"), couplers)


def _motion(t, names, couplers):
    """q(t) of a smooth motion of the independent coordinates, the translations at f."""
    base = {"knee_angle_r": -1.0 + 0.6 * np.sin(2 * t), "ankle_angle_r": 0.2 * np.cos(3 * t),
            "hip_flexion_r": -0.8 + 0.5 * np.sin(t + 0.3)}
    for c in couplers:
        base[c.joint] = c.value(base[c.coordinate])
    return np.array([base[n] for n in names])


def test_coupler_rows_and_inverse_dynamics_are_the_1dof_lagrangians():
    """With a cubic f: φ = 0 along f, J v = 0 and J a + γ = 0 along a motion (finite differences), and the
    independent coordinates' inverse dynamics with the coupler's force Jᵀ λ (λ from the translations' rows)
    equal the Euler-Lagrange equations of L(q, q̇) = T − V of the reduced model, by finite differences."""
    import pinocchio as pin

    from iid_pin.elements.coordinate_coupler import CoordinateCoupler

    human, couplers, ctx = _coupler_context((0.004, 0.01, -0.006, 0.003))
    element = CoordinateCoupler.build("knee", {"joints": [], "max": 50.0}, ctx, "forces.knee")
    model, data = human.pin_model, human.pin_model.createData()
    names = human.joint_names()
    dep = [names.index(j) for j in TRANSLATIONS]
    ind = [i for i in range(len(names)) if i not in dep]
    h = 1e-4

    def state(t):
        q = _motion(t, names, couplers)
        return q, (_motion(t + h, names, couplers) - _motion(t - h, names, couplers)) / (2 * h), \
            (_motion(t + h, names, couplers) - 2 * q + _motion(t - h, names, couplers)) / h**2

    def full(qi):
        q = np.zeros(len(names))
        q[ind] = qi
        for c in couplers:
            q[names.index(c.joint)] = c.value(q[names.index(c.coordinate)])
        return q

    def lagrangian(qi, vi):
        G = np.array([(full(qi + 1e-6 * d) - full(qi - 1e-6 * d)) / 2e-6 for d in np.eye(len(ind))]).T   # dq/dq_ind
        q = full(qi)
        return pin.computeKineticEnergy(model, data, q, G @ vi) - pin.computePotentialEnergy(model, data, q)

    def grad(f, x, e=1e-5):
        return np.array([(f(x + e * d) - f(x - e * d)) / (2 * e) for d in np.eye(len(x))])

    for t in (0.1, 0.7, 1.9):
        q, v, a = state(t)
        assert np.abs(np.array(element.position(q))).max() < 1e-15
        assert np.abs(np.array(element.jacobian(q)) @ v).max() < 1e-7
        assert np.abs(np.array(element.jacobian(q)) @ a + np.array(element.drift(q, v)).ravel()).max() < 1e-5
        tau = pin.rnea(model, data, q, v, a)
        J = np.array(element.jacobian(q))
        lam = np.linalg.solve(J[:, dep].T, tau[dep])          # the translations' rows: rnea = Jᵀ λ there
        inputs = SimpleNamespace(q=ca.DM(q), v=ca.DM(v), a=ca.DM(a))
        contribution = element.point(inputs, {"force": ca.DM(lam / ctx.body_weight)})
        residual = tau - np.array(contribution.generalized_force).ravel()   # the inverse-dynamics rows' τ
        assert np.abs(residual[dep]).max() < 1e-9
        reduced = residual[ind]
        qi, vi, ai = q[ind], v[ind], a[ind]
        dt = 1e-4
        momentum = [grad(lambda x, s=s: lagrangian(qi + s * vi + 0.5 * s**2 * ai, x), vi + s * ai) for s in (-dt, dt)]
        euler_lagrange = (momentum[1] - momentum[0]) / (2 * dt) - grad(lambda x: lagrangian(x, vi), qi)
        np.testing.assert_allclose(reduced, euler_lagrange, rtol=1e-4, atol=1e-3)


def test_bad_couplers_are_user_errors(tmp_path):
    """A coupler naming an unknown joint, bad coefficients, or a coordinate_coupler on a model without
    couplers: one message naming the file and the key."""
    from iid_pin.elements.coordinate_coupler import CoordinateCoupler
    from iid_pin.base.errors import UserError
    from iid_pin.model.loading import load_human

    text = KNEE_URDF.read_text()
    cases = [(text.replace('joint="knee_r_translation2"', 'joint="knee_r_translation9"'),
              "coupler knee_r_translation9", "is not a joint"),
             (text.replace('coordinate="knee_angle_r" polynomial="-8.67', 'coordinate="knee_r_translation1" polynomial="-8.67'),
              "coupler knee_r_translation2", "itself coupled"),
             (re.sub(r'polynomial="[^"]*"', 'polynomial="1 x"', text, count=1), "coupler knee_r_translation1",
              "not a list of numbers")]
    for k, (edited, key, words) in enumerate(cases):
        path = tmp_path / f"bad{k}.urdf"
        path.write_text(edited)
        with pytest.raises(UserError) as info:
            load_human(path)
        assert info.value.key == key and words in str(info.value) and str(path) in str(info.value.file)
    ctx = SimpleNamespace(couplers=(), problem_file=tmp_path / "p.toml")
    with pytest.raises(UserError) as info:
        CoordinateCoupler.build("knee", {"joints": [], "max": 50.0}, ctx, "forces.knee")
    assert info.value.key == "forces.knee" and "--coupled-translations joints" in str(info.value)


@pytest.mark.slow
@pytest.mark.parametrize("urdf, bodies", [(KNEE_URDF, "fixed"), (PATELLA_URDF, "joints")])
def test_bundled_knee_urdfs_are_fresh_imports(urdf, bodies):
    """urdf/squat_to_stand_knee.urdf = `import-osim ... --fit-wraps --coupled-translations joints`, and
    squat_to_stand_knee_patella.urdf with `--coupled-bodies joints` too (points to 1e-9 m: fitted to OpenSim's
    lengths); without opensim, the links, joints and couplers."""
    from iid_pin.opensim.check import fresh_import_differences, opensim_available
    from iid_pin.opensim.importer import import_osim

    fit = opensim_available()
    imported = import_osim(OSIM, fit_wraps=fit, coupled_translations="joints", coupled_bodies=bodies)
    assert fresh_import_differences(imported, urdf, muscles=fit) == []


@pytest.mark.slow
@pytest.mark.parametrize("problem", ["squat_to_stand_knee.toml", "squat_to_stand_knee_patella.toml"])
def test_squat_to_stand_on_the_moving_knee_solves(problem):
    """N = 10: converges with every coupled joint on its f at every point and the coupler's force carrying
    the knee's reaction along the translations."""
    from iid_pin.model.loading import load_human
    from iid_pin.solve.driver import solve_problem
    from iid_pin.problem.spec import load_problem

    spec = load_problem(ROOT / "problems" / problem, intervals=10, overrides=["solver.compile=false"])
    result, _ = solve_problem(spec, out=None, warm_start=False)
    assert result.converged
    names = list(result.motion.joint_names)
    knee = result.motion.q[:, names.index("knee_angle_r")]
    couplers = load_human(spec.urdf).couplers
    assert len(couplers) == (5 if "patella" in problem else 2)
    for c in couplers:
        np.testing.assert_allclose(result.motion.q[:, names.index(c.joint)], c.value(knee), atol=5e-8)   # within IPOPT's constraint tolerance
    assert np.abs(result.outputs.values["knee_translations_force"]).max() > 100.0     # N: the knee's reaction along them


def test_osim_with_our_paths_and_its_own_knee_has_our_lengths(tmp_path):
    """iid_pin/studies/moco/our_paths.py with the moving knee's URDF and the .osim's own knee (no joint rewritten):
    every muscle has our length in every posture to 1e-9 m (the .osim's exact kinematics, no opensim)."""
    from iid_pin.model.couplers import complete_posture
    from iid_pin.model.loading import link_pose_numeric, load_human
    from iid_pin.model.muscles import path_length
    from iid_pin.opensim.reader import parse_osim
    from iid_pin.opensim.kinematics import body_poses
    from iid_pin.studies.moco.our_paths import write_osim_with_our_paths

    osim = parse_osim(write_osim_with_our_paths(OSIM, KNEE_URDF, tmp_path / "like_ours.osim", {"patella_r": "tibia_r"}))
    human = load_human(KNEE_URDF)
    names = human.joint_names()
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(8):
        posture = {"hip_flexion_r": rng.uniform(-2.0, 0.5), "knee_angle_r": rng.uniform(-2.0, 0.0),
                   "ankle_angle_r": rng.uniform(-0.5, 0.7)}
        poses = body_poses(osim, posture)
        full = complete_posture(posture, human.couplers)
        q = np.array([full.get(n, 0.0) for n in names])
        pose = link_pose_numeric(human.pin_model, human.pin_model.createData(), q)
        for m in human.muscles:
            points = [poses[p.body][:3, :3] @ p.location + poses[p.body][:3, 3] for p in osim.muscles[m.name].points]
            theirs = sum(np.linalg.norm(b - a) for a, b in zip(points[:-1], points[1:]))
            worst = max(worst, abs(theirs - float(path_length(m, pose))))
    assert worst < 1e-9


@pytest.mark.slow
def test_weighted_path_fit_trades_the_range_for_the_weighted_postures(tmp_path):
    """``fit_weight`` moves the fitted points (vas_int's on the patella) towards the weighted deep flexion: its
    unweighted residual grows over the range (the uniform fit is the least-squares one) while the length error
    near knee -2 rad shrinks; a uniform weight of 1 is the default fit."""
    from iid_pin.model.couplers import complete_posture
    from iid_pin.model.loading import load_human
    from iid_pin.opensim.reader import parse_osim
    from iid_pin.opensim.importer import import_osim, urdf_text
    from iid_pin.opensim.paths import ExactPaths, fixed_path_lengths, urdf_link_poses

    def deep(p, crossed):
        return 1.0 + 100.0 * (p["knee_angle_r"] < -1.8)

    fits = {name: import_osim(OSIM, only={"vas_int_r"}, coupled_translations="joints", fit_weight=w)
            for name, w in (("uniform", None), ("one", lambda p, c: 1.0), ("deep", deep))}
    assert fits["one"].muscles == fits["uniform"].muscles
    assert fits["deep"].muscles[0].points != fits["uniform"].muscles[0].points
    osim = parse_osim(OSIM)
    postures = [{"knee_angle_r": q, "ankle_angle_r": 0.0, "hip_flexion_r": 0.0} for q in np.linspace(-2.09, 0.0, 43)]
    exact = ExactPaths(osim).lengths(osim.muscles["vas_int_r"], postures)
    errors = {}
    for name in ("uniform", "deep"):
        m = fits[name].muscles[0]
        path = tmp_path / f"{name}.urdf"
        path.write_text(urdf_text(fits[name], path))
        human = load_human(path)
        poses = urdf_link_poses(human.pin_model, [complete_posture(p, human.couplers) for p in postures])
        ours = fixed_path_lengths([p.link for p in m.points], np.array([p.position for p in m.points]),
                                  {link: poses[link] for link in {p.link for p in m.points}})
        errors[name] = np.abs(ours - exact)
    near = np.array([p["knee_angle_r"] < -1.8 for p in postures])
    assert errors["deep"][near].max() < errors["uniform"][near].max()
    assert np.sqrt(np.mean(errors["deep"] ** 2)) > np.sqrt(np.mean(errors["uniform"] ** 2))


@pytest.mark.parametrize("edit, key, words", [
    (('element = "coordinate_coupler"', 'element = "coordinate_coupler"\njoints = ["knee_angle_r"]'),
     "[forces.knee_translations.joints]", "has no coupler in the model"),
    (('[coordinates.knee_r_translation2]\nparameterization = "dependent"\n', ""), "[coordinates]",
     "1 dependent coordinates (knee_r_translation1) for 2 components"),
    (('[coordinates.knee_r_translation2]\nparameterization = "dependent"\n', ""), "[coordinates]",
     "(loops: knee_translations (2)): give one dependent coordinate per held component\n"),   # no level hint
])
def test_bad_knee_problem_exits_2(tmp_path, capsys, edit, key, words):
    from iid_pin.cli import main

    text = KNEE_PROBLEM.read_text().replace('urdf = "../urdf/', f'urdf = "{ROOT}/urdf/')
    assert edit[0] in text
    path = tmp_path / "p.toml"
    path.write_text(text.replace(edit[0], edit[1]))
    assert main(["solve", str(path), "-o", str(tmp_path / "r.h5"), "-q", "--intervals", "4", "--no-compile"]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and key in err and words in err and "Traceback" not in err


def test_scaled_subject_scales_the_translations_polynomials(tmp_path):
    """A subject twice the reference height: the prismatic couplers' polynomials double with the lengths."""
    from iid_pin.model.loading import load_human

    path = tmp_path / "knee_ref.urdf"
    path.write_text(KNEE_URDF.read_text().replace("<couplers>", '<iid_reference height="1.7" mass="53.2653"/>\n  <couplers>'))
    plain, tall = load_human(path), load_human(path, subject_height=3.4, subject_mass=53.2653)
    for a, b in zip(plain.couplers, tall.couplers):
        np.testing.assert_allclose(b.coefficients, 2.0 * np.array(a.coefficients), rtol=1e-12)
