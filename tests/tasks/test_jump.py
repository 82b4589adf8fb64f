"""The squat vertical jump end to end: SVJ and SVJA solve, the physics holds at every node, and the
three transcriptions agree on the optimum."""

import os
import signal
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from iid_pin.cli import main
from iid_pin.io.hdf5 import read_result
from iid_pin.model.loading import load_human
from iid_pin.solve.driver import solve_problem
from iid_pin.problem.spec import load_problem

from tests.paths import ROOT

INTERVALS = 50


def _solve(name, method="hermite_simpson", intervals=INTERVALS):
    spec = load_problem(ROOT / "problems" / f"{name}.toml", intervals=intervals, method=method)
    result, prepared = solve_problem(spec, out=None)
    return result, prepared.built


@pytest.fixture(scope="module")
def svj():
    return _solve("svj")


@pytest.fixture(scope="module")
def svja():
    return _solve("svja")


@pytest.mark.slow
@pytest.mark.parametrize("which", ["svj", "svja"])
def test_jump_converges_in_human_range(which, request):
    result, _ = request.getfixturevalue(which)
    s = result.summary.values
    assert result.converged, result.status
    assert 0.3 <= s["push_off_time"] <= 0.8
    assert 0.2 <= s["jump_height"] <= 0.6
    assert 1.5 <= s["peak_vertical_grf"] <= 4.0
    assert s["takeoff_com_vertical_velocity"] > 1.5


@pytest.mark.slow
@pytest.mark.parametrize("which", ["svj", "svja"])
def test_every_node_satisfies_the_physics(which, request):
    result, built = request.getfixturevalue(which)
    tol = 1e-6
    # muscle forces within 0 <= f <= N
    assert np.all(result.forces.muscles.force >= -tol * result.forces.muscles.strength.max())
    max_force = np.array([m.max_isometric_force for m in built.human.muscles])
    assert np.all(result.forces.muscles.force <= result.forces.muscles.strength + 1e-6 * max_force)
    force = result.forces.contacts.force[:, 0, :]
    bw = result.summary.values["body_weight"]
    assert np.all(force[:, 2] >= -1e-6 * bw)
    assert np.all(np.abs(force[:, 0]) <= 0.8 * force[:, 2] + 1e-6 * bw)
    # centre of pressure between heel and toe wherever the foot is loaded
    model = built.human.pin_model
    data = model.createData()
    q_stand = np.zeros(model.nq)
    pin.framesForwardKinematics(model, data, q_stand)
    heel_x = data.oMf[model.getFrameId("heel")].translation[0]   # the foot is flat at q = 0
    toe_x = data.oMf[model.getFrameId("toe")].translation[0]
    loaded = force[:, 2] > 0.05 * bw
    assert np.all(result.motion.q[:, result.motion.joint("root_pitch")] >= -1e-8)   # the heel only rises
    cop = result.forces.contacts.cop[loaded, 0, 0]
    assert np.all(cop >= heel_x - 1e-6) and np.all(cop <= toe_x + 1e-6)
    # numeric Pinocchio's inverse dynamics equals the exported generalized forces
    total = result.forces.tau_total
    for k in range(result.n_nodes):
        tau = pin.rnea(model, data, result.motion.q[k], result.motion.v[k], result.motion.a[k])
        scale = max(np.max(np.abs(tau)), 1.0)
        assert np.max(np.abs(tau - total[k])) <= 1e-6 * scale, k
    # the only generalized force on the root joints is the contact
    root = [result.motion.joint(n) for n in ("root_x", "root_z", "root_pitch")]
    assert np.allclose(result.forces.tau_muscle[:, root], 0.0, atol=1e-9)
    assert np.all(np.abs(result.forces.tau_reserve) < 1e-12)


@pytest.mark.slow
def test_static_start_and_takeoff(svj):
    result, _ = svj
    free = [result.motion.joint(n) for n in ("root_pitch", "ankle_angle", "knee_angle", "hip_flexion", "lumbar_extension")]
    assert np.allclose(result.motion.v[0, free], 0.0, atol=1e-6)
    assert np.allclose(result.motion.a[0, free], 0.0, atol=1e-5)
    assert np.degrees(result.motion.q[0, result.motion.joint("knee_angle")]) == pytest.approx(-90.0, abs=1e-6)
    bw = result.summary.values["body_weight"]
    assert result.forces.contacts.force[0, 0, 2] == pytest.approx(bw, rel=1e-5)   # statically held
    assert result.forces.contacts.force[-1, 0, 2] == pytest.approx(0.0, abs=1e-5 * bw)


@pytest.mark.slow
def test_arm_swing_raises_the_rise_of_the_com(svj, svja):
    gain = svja[0].summary.values["jump_height"] / svj[0].summary.values["jump_height"] - 1
    assert gain >= 0.02, gain


@pytest.mark.slow
def test_arm_swing_gain_in_the_seed_range(svj, svja):
    """The seed reports arm swing raising Y_COM@take-off by 8 % and "jump height" by 6 %. An 8 % higher
    take-off COM (~8 cm) with only 6 % more rise above standing (~2 cm) would need a lower take-off
    velocity, the opposite of what arm swing does, so the seed's jump height is its criterion, the apex
    height Y_COM + V_COM^2/2g. Compared the same way, our gain must lie in the issue's 2-20 %."""
    gain = svja[0].summary.values["apex_com_height"] / svj[0].summary.values["apex_com_height"] - 1
    assert 0.02 <= gain <= 0.20, gain


@pytest.mark.slow
def test_regularization_is_a_small_share(svj):
    result, _ = svj
    regularization = sum(v for k, v in result.solve.objective_terms.items() if k != "jump_height")
    assert 0 < regularization < 0.02 * abs(result.solve.objective)


@pytest.fixture(scope="module")
def other_transcriptions():
    return {(name, method): _solve(name, method=method)[0]
            for name in ("svj", "svja") for method in ("trapezoidal", "bspline")}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["svj", "svja"])
def test_bspline_with_25_control_points_stays_a_little_below_hermite_simpson(name, other_transcriptions, request):
    """Hermite–Simpson with free midpoint accelerations (the bundled "auto") is the consistent scheme; a cubic
    B-spline with 25 control points over the push-off cannot follow its activation-driven accelerations, so
    it lands a little lower (measured SVJ 4.6 %), never above (docs/mesh_convergence.md). With activation
    dynamics the SVJA B-spline solve reaches local optima that depend on rounding: within 1 % of
    Hermite-Simpson (1 thread), 2.7 % below (-1.3004 against -1.3364, 2 threads), 7.5 % below as measured
    on this tree (-1.3336 against -1.4421; SVJ -1.2409 against -1.2990, 4.5 %): the SVJA band is 15 % below
    to 1 % above."""
    reference, _ = request.getfixturevalue(name)
    other = other_transcriptions[name, "bspline"]
    assert other.converged, other.status
    low, high = (0.90, 1.0) if name == "svj" else (0.85, 1.01)
    assert low < other.solve.objective / reference.solve.objective < high


@pytest.mark.slow
@pytest.mark.parametrize("name", ["svj", "svja"])
def test_trapezoidal_approaches_hermite_simpson_from_below(name, other_transcriptions, request):
    """The trapezoidal rule has no midpoints (no tie between them and the nodes, no node/midpoint pattern)
    and converges O(h) to the free Hermite–Simpson optimum from below (SVJ jump height 0.326 / 0.345 /
    0.354 m at N = 50/100/200 against 0.358): at N = 50 its objective is a few percent short (measured SVJ
    2.3 %, SVJA 2.9 %). The linear midpoint scheme of session 5 lay ~20 % below both."""
    reference, _ = request.getfixturevalue(name)
    other = other_transcriptions[name, "trapezoidal"]
    assert other.converged, other.status
    assert 0.94 < other.solve.objective / reference.solve.objective < 1.0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["svj", "svja"])
@pytest.mark.parametrize("method", ["hermite_simpson", "trapezoidal", "bspline"])
def test_takeoff_momentum_comes_from_the_floor(name, method, other_transcriptions, request):
    """Impulse-momentum over the push-off: m v_z(T) = ∫ (F_z − m g) dt. A transcription that integrated
    the take-off instant's acceleration over the last interval would create momentum the floor never
    gave (trapezoidal did, ~47 cm of apex); allow 1 % quadrature error that way, 5 % the other."""
    result = request.getfixturevalue(name)[0] if method == "hermite_simpson" else other_transcriptions[name, method]
    bw = result.summary.values["body_weight"]
    impulse = np.trapezoid(result.forces.contacts.force[:, 0, 2] - bw, result.motion.time)
    momentum = bw / np.linalg.norm(result.provenance.gravity) * result.motion.com_velocity[-1, 2]
    assert 0.95 * impulse <= momentum <= 1.01 * impulse, (momentum, impulse)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["svj", "svja"])
@pytest.mark.parametrize("method", ["trapezoidal", "bspline"])
def test_transcriptions_agree_on_push_off_time(name, method, other_transcriptions, request):
    """The push-off times of the transcriptions within 25 % of Hermite-Simpson's. The criterion is nearly flat
    in T, so the optimum T moves with the discretization and with rounding at N = 50 (local optima whose
    objectives lie within a few percent). Measured (N = 50, this tree): SVJ Hermite-Simpson 0.415 s,
    trapezoidal 0.346 s (-16.7 %), B-spline 0.366 s (-11.7 %); SVJA Hermite-Simpson 0.463 s, trapezoidal
    0.416 s (-10.1 %), B-spline 0.396 s (-14.4 %). Earlier trees gave SVJ 0.319-0.331 s against a
    B-spline 0.338-0.358 s (+12 % at worst) and SVJA 0.350 s against 0.358-0.383 s (+9 %): the sign changes,
    the size stays under 17 %; 25 % leaves margin and still fails on a transcription that moves take-off
    to a bound (0.3 or 0.8 s). The muscle-dynamics issue (mesh dependence) is where they should converge."""
    reference, _ = request.getfixturevalue(name)
    other = other_transcriptions[name, method]
    assert other.summary.values["push_off_time"] == pytest.approx(reference.summary.values["push_off_time"], rel=0.25)


@pytest.mark.slow
def test_cli_writes_result_and_summary(tmp_path, capsys):
    out = tmp_path / "svj.h5"
    code = main(["solve", str(ROOT / "problems" / "svj.toml"), "-o", str(out), "--intervals", "20"])
    printed = capsys.readouterr().out
    assert code == 0
    for words in ("push-off time", "jump height", "peak vertical GRF", "iterations", "wall time", "iter "):
        assert words in printed
    back = read_result(out)
    assert back.converged and back.solve.n_intervals == 20
    assert back.provenance.problem_text == (ROOT / "problems" / "svj.toml").read_text()
    assert len(back.provenance.model_sha256) == 64


@pytest.mark.slow
def test_compiled_and_virtual_machine_solves_agree(tmp_path, capsys):
    """The C-compiled point functions (native.py) and CasADi's SX virtual machine give the same solve."""
    results = []
    for flags in ([], ["--no-compile"]):
        out = tmp_path / f"svj{len(flags)}.h5"
        assert main(["solve", str(ROOT / "problems" / "svj.toml"), "-o", str(out), "--intervals", "12", "-q", *flags]) == 0
        results.append(read_result(out))
    compiled, interpreted = results
    assert compiled.solve.objective == pytest.approx(interpreted.solve.objective, rel=1e-7)
    np.testing.assert_allclose(compiled.motion.q, interpreted.motion.q, atol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("intervals", ["10", "30"])   # 30: stopped during the coarse warm-start solve
def test_interrupted_solve_writes_last_iterate(tmp_path, monkeypatch, capsys, intervals):
    from iid_pin.nlp import ipopt

    original = ipopt._Progress.eval

    def interrupt_at_5(self, args):
        if self.iteration == 5:
            os.kill(os.getpid(), signal.SIGINT)
        return original(self, args)

    monkeypatch.setattr(ipopt._Progress, "eval", interrupt_at_5)
    out = tmp_path / "partial.h5"
    code = main(["solve", str(ROOT / "problems" / "svj.toml"), "-o", str(out), "--intervals", intervals, "-q"])
    assert code == 1
    back = read_result(out)
    assert not back.converged and back.status == "Interrupted_By_User"
    assert back.solve.iterations <= 6


@pytest.mark.slow
def test_infeasible_task_exit_1_with_worst_constraints(tmp_path, capsys):
    text = (ROOT / "problems" / "svj.toml").read_text()
    text = text.replace('"../urdf/svj.urdf"', f'"{ROOT / "urdf" / "svj.urdf"}"')
    text = text.replace("max_iter = 3000", "max_iter = 60")
    # a push-off that must take at most 30 ms cannot be done by human muscles
    text = text.replace("min = 0.15\nmax = 1.5", "min = 0.01\nmax = 0.03").replace("guess = 0.5", "guess = 0.02")
    path = tmp_path / "fast.toml"
    path.write_text(text)
    out = tmp_path / "fast.h5"
    code = main(["solve", str(path), "-o", str(out), "--intervals", "10", "-q"])
    printed = capsys.readouterr().out
    assert code == 1
    assert "NOT converged" in printed and "worst violated constraints" in printed
    assert not read_result(out).converged


@pytest.mark.slow
def test_reserve_torques_only_where_asked_and_reported(tmp_path):
    text = (ROOT / "problems" / "svj.toml").read_text()
    text = text.replace('"../urdf/svj.urdf"', f'"{ROOT / "urdf" / "svj.urdf"}"')
    text = text.replace('\nactivation = "dynamics"\n', '\nactivation = "bound"\n')   # faster; muscles not the point
    text += '\n[forces.reserve_torques]\nelement = "reserve"\njoints = ["lumbar_extension"]\nweight = 10.0\nmax = 50.0\n'
    path = tmp_path / "reserve.toml"
    path.write_text(text)
    spec = load_problem(path, intervals=10)
    result, _ = solve_problem(spec, out=None)
    assert result.converged
    lumbar = result.motion.joint("lumbar_extension")
    others = [i for i in range(result.motion.nv) if i != lumbar]
    assert np.all(result.forces.tau_reserve[:, others] == 0.0)
    assert np.max(np.abs(result.forces.tau_reserve[:, lumbar])) <= 50.0 + 1e-6
    assert result.solve.objective_terms["reserve_torques"] >= 0.0
    assert sum(result.solve.objective_terms.values()) == pytest.approx(result.solve.objective, rel=1e-9)


@pytest.mark.slow
def test_takeoff_without_rotation_holds_the_angular_momentum(tmp_path):
    """takeoff_rotation: the whole-body angular momentum about the COM at T (checked with numeric
    Pinocchio on the solved state) is within the limit; unconstrained, the jump takes off spinning."""
    text = (ROOT / "problems" / "svj.toml").read_text()
    text = text.replace('"../urdf/svj.urdf"', f'"{ROOT / "urdf" / "svj.urdf"}"')
    text = text.replace('\nactivation = "dynamics"\n', '\nactivation = "bound"\n')   # faster; muscles not the point
    (tmp_path / "free.toml").write_text(text)
    path = tmp_path / "rotation.toml"
    path.write_text(text + '\n[[constraint]]\nterm = "takeoff_rotation"\nlimit = 0.5\n')
    free, _ = solve_problem(load_problem(tmp_path / "free.toml", intervals=12), out=None)
    held, _ = solve_problem(load_problem(path, intervals=12), out=None)
    assert free.converged and held.converged
    model = load_human(ROOT / "urdf" / "svj.urdf").pin_model
    data = model.createData()

    def spin(result):
        return pin.computeCentroidalMomentum(model, data, result.motion.q[-1], result.motion.v[-1]).angular[1]

    assert abs(spin(held)) <= 0.5 + 1e-6
    assert abs(spin(free)) > 2.0
    np.testing.assert_allclose(held.outputs.values["angular_momentum"][-1, 1], spin(held), atol=1e-9)


@pytest.mark.slow
def test_a_urdf_name_with_dots_compiles(tmp_path):
    """The compiled point functions are named after the URDF; a name like svj.v2.urdf must still compile."""
    (tmp_path / "svj.v2.urdf").write_text((ROOT / "urdf" / "svj.urdf").read_text())
    text = (ROOT / "problems" / "svj.toml").read_text().replace('"../urdf/svj.urdf"', f'"{tmp_path / "svj.v2.urdf"}"')
    (tmp_path / "p.toml").write_text(text.replace('\nactivation = "dynamics"\n', '\nactivation = "bound"\n'))
    result, _ = solve_problem(load_problem(tmp_path / "p.toml", intervals=4), out=None, warm_start=False)
    assert result.converged
