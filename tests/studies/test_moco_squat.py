"""Moco's squat-to-stand in iid_pin (problems/squat_to_stand*.toml): the muscle forces the problem adds
(doubled forces, active_force_width_scale 1.5, passive fibre force but the soleus's, fibre damping) against
OpenSim's DeGrooteFregly2016Muscle on the example's own model, and the problem-file keys that express it.

OpenSim runs in a subprocess (iid_pin.studies.moco.muscle_oracle; its wheel's CasADi clashes with ours)."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from iid_pin.elements.muscles import Muscles
from iid_pin.studies.moco.moments import opensim_moments, opensim_muscles, our_moments
from iid_pin.model.muscles import load_muscles
from iid_pin.problem.spec import load_problem

from tests.paths import ROOT

OSIM = ROOT / "urdf" / "sources" / "squatToStand_3dof9musc.osim"
URDF = ROOT / "urdf" / "squat_to_stand.urdf"
PROBLEM = ROOT / "problems" / "squat_to_stand.toml"
COUPLED = {"knee_angle_r_beta": ("knee_angle_r", -1.0)}      # the patella's coupler (the URDF's <opensim> map)


def _states() -> list:
    """18 states over Moco's bounds: postures on a grid, speeds and activations drawn with a fixed seed."""
    rng = np.random.default_rng(13)
    names = [m.name for m in load_muscles(URDF)]
    states = []
    for hip in (-2.0, -0.8, 0.4):
        for knee in (-2.0, -1.0, -0.1):
            for ankle in (-0.45, 0.6):
                q = {"hip_flexion_r": hip, "knee_angle_r": knee, "ankle_angle_r": ankle}
                u = {k: float(rng.uniform(-3, 3)) for k in q}
                for name, (of, scale) in COUPLED.items():
                    q[name], u[name] = scale * q[of], scale * u[of]
                states.append({"q": q, "u": u, "a": {n: float(rng.choice([0.0, rng.uniform(0, 1), 1.0])) for n in names}})
    return states


@pytest.fixture(scope="module")
def oracle():
    if importlib.util.find_spec("opensim") is None:
        pytest.skip("opensim not installed (pip install opensim)")
    states = _states()
    return states, opensim_muscles(OSIM, states)


def _element(width: float | None = 1.5, **changes) -> Muscles:
    """The muscles element of problems/squat_to_stand.toml (``width``: its active_force_width_scale, None: the
    model's; ``changes``: other settings replaced), on the URDF's muscles."""
    settings = dict(load_problem(PROBLEM).elements[0].settings, **changes)
    settings["muscle"] = {**settings["muscle"], "": {**settings["muscle"][""], "active_force_width_scale": width}}
    return Muscles.build("muscles", settings, SimpleNamespace(muscles=load_muscles(URDF), problem_file=str(PROBLEM)),
                         "forces.muscles")


def _forces_at_opensim_paths(element, states, answer) -> np.ndarray:
    """Our force of each muscle at OpenSim's own length and lengthening speed (state, muscle)."""
    names = answer["muscles"]
    index = {m.name: i for i, m in enumerate(element.muscles)}
    return np.array([[float(element.rigid_force(index[n], s["length"][k], s["lengthening_speed"][k], st["a"][n]))
                      for k, n in enumerate(names)] for st, s in zip(states, answer["states"])])


@pytest.mark.slow
def test_muscle_forces_match_opensim_at_the_same_paths(oracle):
    """Force = a F_max f_L f_V cos α + F_max (f_PE + β ṽ) cos α with F_max doubled, width 1.5, soleus passive
    off: equal to OpenSim's tendon force to 1e-5 F_max (the strength's smooth floor, ~1e-6 F_max / (f_L f_V)) wherever the musculotendon is taut (l > l_ts). Slack
    (l < l_ts), OpenSim's cos α turns negative and the muscle pushes; our strength keeps a floor of
    1e-3 F_max there instead (model/muscles.py), so slack states are left out."""
    states, answer = oracle
    element = _element()
    theirs = np.array([s["tendon_force"] for s in answer["states"]])
    muscles = [next(m for m in element.muscles if m.name == n) for n in answer["muscles"]]
    fmax = np.array([m.max_isometric_force for m in muscles])
    taut = np.array([[s["length"][k] > m.tendon_slack_length for k, m in enumerate(muscles)] for s in answer["states"]])
    assert 0.7 < taut.mean() < 1.0
    ours = np.where(taut, _forces_at_opensim_paths(element, states, answer), theirs)
    print(f"\nworst |ours - OpenSim| / F_max over taut states: {(np.abs(ours - theirs) / fmax).max():.2e}")
    assert np.all(np.abs(ours - theirs) <= 1e-5 * fmax)
    # the added forces matter here: without them (or with the plain width) the forces are off by far more
    passive = np.array([[float(element.rigid_force(element.muscles.index(m), s["length"][k], s["lengthening_speed"][k],
                                                   0.0)) for k, m in enumerate(muscles)] for s in answer["states"]])
    assert (passive / fmax).max() > 0.05                         # some muscle is stretched into passive force
    soleus = answer["muscles"].index("soleus_r")
    assert np.all(np.abs(passive[:, soleus]) < 0.02 * fmax[soleus])   # the soleus: damping only
    for wrong in (_element(width=None), _element(passive_fiber_force=False), _element(fiber_damping=False)):
        off = np.abs(np.where(taut, _forces_at_opensim_paths(wrong, states, answer), theirs) - theirs).max()
        assert off > 100 * np.abs(ours - theirs).max() + 1.0


@pytest.mark.slow
def test_joint_moments_match_opensim(oracle):
    """Σ_i F_i r_i per coordinate with our paths (fitted via points, the patella on the tibia, the knee's pin
    centre) against OpenSim's, over states at the corners of Moco's bounds with random activations: RMS error
    within 20 % of OpenSim's RMS moment, signs agreeing. Measured (9 states): knee 96 / 680 N m, ankle 7 /
    275, hip 48 / 349 (the moment-arm errors of docs/models.md, up to 10 % at the knee, times forces of up to 19 kN)."""
    states, answer = oracle
    element = _element()
    coords = answer["coordinates"]
    _, ours = our_moments(element, URDF, states[::2], coords)
    theirs = opensim_moments({**answer, "states": answer["states"][::2]}, [m.name for m in element.muscles])
    rms = np.sqrt(np.mean(theirs**2, axis=0))
    err = np.sqrt(np.mean((ours - theirs) ** 2, axis=0))
    print("\n" + "\n".join(f"{c}: RMS moment {r:.1f} N m, RMS error {e:.2f} N m" for c, r, e in zip(coords, rms, err)))
    assert np.all(err < 0.20 * rms)
    big = np.abs(theirs) > 0.2 * rms
    assert np.mean(np.sign(ours[big]) == np.sign(theirs[big])) > 0.95


def test_problem_settings_reach_the_muscles():
    """Forces doubled, width 1.5, passive force on for all but the soleus, the model's time constants."""
    model = {m.name: m for m in load_muscles(URDF)}
    element = _element()
    for m in element.muscles:
        assert m.max_isometric_force == pytest.approx(2 * model[m.name].max_isometric_force, rel=1e-15)
        assert m.active_force_width_scale == 1.5
        assert m.ignore_passive_fiber_force == (m.name == "soleus_r")
    assert element.damping and element.zero_activation_force
    assert element.time_constants[:2] == (0.01, 0.04)       # Millard's values, kept by Moco's replaceMuscles
    plain = Muscles.build("m", dict(load_problem(PROBLEM).elements[0].settings, passive_fiber_force=None,
                                    muscle={"": {}}, fiber_damping=False),
                          SimpleNamespace(muscles=list(model.values()), problem_file="p"), "forces.m")
    assert not plain.zero_activation_force                 # the default: no passive force with rigid tendons
    settings = dict(load_problem(PROBLEM).elements[0].settings)
    settings["muscle"] = {**settings["muscle"], "vas_int_r": {"max_isometric_force_scale": 3.0}}
    own = Muscles.build("m", settings, SimpleNamespace(muscles=list(model.values()), problem_file="p"), "forces.m")
    assert own.muscles[-1].max_isometric_force == pytest.approx(3 * model["vas_int_r"].max_isometric_force)   # replaces 2


@pytest.mark.slow
def test_squat_to_stand_boundary_conditions_and_bounds():
    """A coarse solve (N = 4) of the activations variant: held start, q(T) = 0, v = 0 at both ends but free
    accelerations at t = 0 (initial_rest, not static_start), and the ankle on the problem's bound -0.5 rad
    (the URDF's range reaches -0.524), never past it."""
    from iid_pin.solve.driver import solve_problem

    spec = load_problem(ROOT / "problems" / "squat_to_stand_activations.toml", intervals=4,
                        overrides=["solver.compile=false"])
    result, _ = solve_problem(spec, out=None, warm_start=False)
    assert result.converged
    j = {n: result.motion.joint_names.index(n) for n in ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")}
    assert [result.motion.q[0, j[n]] for n in j] == [-2.0, -2.0, -0.5]
    assert np.abs(result.motion.q[-1]).max() < 1e-8 and np.abs(result.motion.v[[0, -1]]).max() < 1e-8
    assert np.abs(result.motion.a[0]).max() > 1.0
    ankle = result.motion.q[:, j["ankle_angle_r"]]
    assert ankle.min() >= -0.5 - 1e-7 and np.sum(ankle < -0.4999) >= 2


@pytest.mark.parametrize("edit,key,words", [
    (("[forces.muscles.muscle.soleus_r]", "[forces.muscles.muscle.soleus]"), "forces.muscles.muscle.soleus",
     "did you mean 'soleus_r'"),
    (("passive_fiber_force = false", "passive_force = false"), "forces.muscles.muscle.soleus_r.passive_force",
     "unknown key"),
    (("max_isometric_force_scale = 2.0", "max_isometric_force_scale = 0.0"), "forces.muscles.max_isometric_force_scale",
     ">= 0.001"),
    (("bounds = [-2.0, 0.5]", "bounds = [0.5, -2.0]"), "coordinates.hip_flexion_r.bounds", "must be <"),
    (("bounds = [-2.0, 0.5]", "bounds = [-2.0]"), "coordinates.hip_flexion_r.bounds", "[lower, upper]"),
    (("posture = { hip_flexion_r = -2.0,", "posture_deg = { knee_angle_r = -90.0 }\nposture = { hip_flexion_r = -2.0,"),
     "initial.posture", "also in posture_deg"),
    (("posture = { hip_flexion_r = 0.0, knee_angle_r = 0.0, ankle_angle_r = 0.0 }\n\n[[constraint]]",
      "posture = { hip = 0.0 }\n\n[[constraint]]"), "constraint", "'hip' is not an optimized coordinate"),
])
def test_bad_squat_settings_exit_2(tmp_path, capsys, edit, key, words):
    from iid_pin.cli import main

    text = PROBLEM.read_text().replace('urdf = "../urdf/', f'urdf = "{ROOT}/urdf/')
    assert edit[0] in text
    path = tmp_path / "p.toml"
    path.write_text(text.replace(edit[0], edit[1], 1))
    out = tmp_path / "out.h5"
    assert main(["solve", str(path), "-o", str(out), "-q", "--intervals", "4", "--no-compile"]) == 2
    err = capsys.readouterr().err
    assert key in err and words in err and "Traceback" not in err
    assert not out.exists()


def test_free_midpoint_accelerations_need_forces_that_follow_the_state(tmp_path):
    """midpoint_acceleration = "free" is refused with bound-form muscles (forces free at each point)."""
    from iid_pin.base.errors import UserError
    from iid_pin.problem.build import build_problem

    text = (ROOT / "problems" / "squat_to_stand_activations.toml").read_text()
    path = tmp_path / "p.toml"
    path.write_text(text.replace('urdf = "../urdf/', f'urdf = "{ROOT}/urdf/').replace(
        'method = "hermite_simpson"', 'method = "hermite_simpson"\nmidpoint_acceleration = "free"'))
    with pytest.raises(UserError) as info:
        build_problem(load_problem(path, intervals=4, overrides=["solver.compile=false"]))
    assert info.value.key == "transcription.midpoint_acceleration" and "'muscles'" in str(info.value)


@pytest.mark.slow
def test_squat_to_stand_reaches_mocos_optimum_on_our_model():
    """With Moco's explicit Hermite–Simpson (free midpoint accelerations) the squat-to-stand at N = 25 reaches
    Moco's optimum on the .osim made like ours (0.130019 at N = 50, docs/opensim.md) within 0.5 %; the
    midpoints tied linearly to their nodes end 3.8 % above it (excitations alternating node to midpoint)."""
    from iid_pin.solve.driver import solve_problem

    objective = {}
    for setting in ("free", "linear"):
        spec = load_problem(PROBLEM, intervals=25, overrides=[f'transcription.midpoint_acceleration="{setting}"'])
        result, _ = solve_problem(spec, out=None, warm_start=False)
        assert result.converged
        objective[setting] = result.solve.objective
    assert objective["free"] == pytest.approx(0.130019, rel=5e-3)
    assert objective["linear"] > 1.03 * objective["free"]


@pytest.mark.slow
def test_moco_solution_as_our_guess(tmp_path):
    """A solution written with Moco's column labels (iid_pin/studies/moco/guess.py) starts our problem at that
    solution: the built initial point has its objective, and its accelerations where OpenSim's are given."""
    import casadi as ca

    from iid_pin.io.sto import Table, sto_text
    from iid_pin.studies.moco.guess import COORDINATES, guess_from_moco
    from iid_pin.problem.build import build_problem
    from iid_pin.solve.driver import solve_problem

    spec = load_problem(PROBLEM, intervals=4, overrides=["solver.compile=false"])
    result, prepared = solve_problem(spec, out=None, warm_start=False)
    built = prepared.built
    template = prepared.guess()
    out, names = template.outputs, built.elements[0].names
    labels, columns = [], []
    for c, prefix in COORDINATES.items():
        i = built.joint_names.index(c)
        labels += [f"{prefix}/value", f"{prefix}/speed"]
        columns += [out["q"][i], out["v"][i]]
    for k, m in enumerate(names):
        labels += [f"/forceset/{m}/activation", f"/forceset/{m}"]
        columns += [out["muscles_activation"][k], out["muscles_excitation"][k]]
    path = tmp_path / "solution.sto"
    path.write_text(sto_text(Table("moco", labels, out["time"].ravel(), np.array(columns).T)))
    knee = built.joint_names.index("knee_angle_r")
    guess = guess_from_moco(path, template, built.joint_names, names, accelerations={"knee_angle_r": out["a"][knee]})
    assert np.allclose(guess.a[knee], out["a"][knee]) and np.allclose(guess.q, out["q"])
    again = build_problem(spec, guess=guess)
    assert float(ca.Function("f", [again.nlp["x"]], [again.nlp["f"]])(again.x0)) == pytest.approx(result.solve.objective, rel=1e-9)


def test_bench_table_compares_against_mocos_row():
    """The gap is iid_pin's objective by Moco's goal against Moco's optimum, the speed-up Moco's wall time over ours."""
    from iid_pin.studies.bench_moco import Row, table

    rows = [Row("v", 50, "Moco 4.6", 1500.0, 541, 0.126, 0.126, "Solve_Succeeded"),
            Row("v", 50, "iid_pin", 1.5, 55, 0.13, 0.1323, "Solve_Succeeded"),
            Row("v", 50, "Moco, our model", 1200.0, 400, 0.132, 0.132, "Solve_Succeeded"),
            Row("w", 10, "iid_pin", 1.0, 20, 0.2, 0.2, "Solve_Succeeded")]
    lines = table(rows).splitlines()
    assert "| iid_pin +0.23 % | 800x |" in lines[4]            # Moco on our model: iid_pin against its optimum
    assert "| +5.00 % | 1000x |" in lines[3] and "| 1.50 |  | 55 |" in lines[3]
    assert "0.200000 |  |  | Solve" in lines[5]       # no Moco row for it: no gap, no speed-up
    alone = table(rows[1:3]).splitlines()              # Moco's own solve not there (--moco reuse without it)
    assert "| 0.130000 | 0.132300 |  |  |" in alone[2] and "| iid_pin +0.23 % | 800x |" in alone[3]


def test_osim_made_like_ours_has_our_lengths(tmp_path):
    """The .osim of iid_pin/studies/moco/our_paths.py (our paths, our knee) gives every muscle our length in every
    posture, by the exact kinematics of the .osim (no opensim needed), to 1e-9 m; the original is mm off."""
    import pinocchio as pin

    from iid_pin.studies.bench_moco import like_ours
    from iid_pin.model.loading import link_pose_numeric, load_human
    from iid_pin.model.muscles import path_length
    from iid_pin.opensim.reader import parse_osim
    from iid_pin.opensim.kinematics import body_poses

    human = load_human(URDF)
    names = human.joint_names()

    def errors(osim_path):
        model = parse_osim(osim_path)
        worst = 0.0
        for state in _states()[::6]:
            poses = body_poses(model, state["q"])
            q = pin.neutral(human.pin_model)
            for c in ("hip_flexion_r", "knee_angle_r", "ankle_angle_r"):
                q[names.index(c)] = state["q"][c]
            pose = link_pose_numeric(human.pin_model, human.pin_model.createData(), q)
            for m in human.muscles:
                points = [poses[p.body][:3, :3] @ p.location + poses[p.body][:3, 3] for p in model.muscles[m.name].points]
                theirs = sum(np.linalg.norm(b - a) for a, b in zip(points[:-1], points[1:]))
                worst = max(worst, abs(theirs - float(path_length(m, pose))))
        return worst

    assert errors(like_ours(tmp_path)) < 1e-9
    assert errors(OSIM) > 1e-3
