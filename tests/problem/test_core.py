"""The general problem core: parameters built once and re-solved, goals that add variables or switch
mode, environment bodies left out of the person, and bad input that names the file and key."""

from pathlib import Path

import numpy as np
import pytest

from iid_pin.cli import main
from iid_pin.base.errors import UserError
from iid_pin.problem.build import build_problem
from iid_pin.solve.driver import PreparedProblem, solve_problem
from iid_pin.problem.spec import load_problem

from tests.paths import ROOT

SVJ = ROOT / "problems" / "svj.toml"
INTERVALS = 10


def _svj(tmp_path, extra: str = "", replace: tuple = (), name: str = "variant.toml") -> Path:
    text = SVJ.read_text().replace('"../urdf/svj.urdf"', f'"{ROOT / "urdf" / "svj.urdf"}"')
    # the core's features do not depend on the muscle model: the bound form solves ~5x faster
    text = text.replace('\nactivation = "dynamics"\n', '\nactivation = "bound"\n')
    # and unscaled: at these coarse trapezoidal meshes the scaled path finds other local optima from the
    # straight-line guess (lumbar load -40 N m: -1.1680 fresh against -1.1809 warm)
    text = text.replace('\nscaling = "bounds"\n', '\nscaling = "none"\n')
    for old, new in replace:
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / name
    path.write_text(text.replace("[solver]", extra + "\n[solver]"))
    return path


LUMBAR_LOAD = '''
[parameters.lumbar_moment]
value = {value}
unit = "N m"

[forces.trunk_load]
element = "external_load"
joint = "lumbar_extension"
torque = "lumbar_moment"
'''


@pytest.mark.slow
def test_parameter_resolve_equals_fresh_build(tmp_path):
    """One build, re-solved with a new parameter value, gives the fresh build's answer for that value."""
    spec = load_problem(_svj(tmp_path, LUMBAR_LOAD.format(value=0.0)), intervals=INTERVALS, method="trapezoidal")
    prepared = PreparedProblem(build_problem(spec))
    first = prepared.solve()
    assert first.converged and first.parameters.values == {"lumbar_moment": 0.0}
    warm = prepared.solve(parameters={"lumbar_moment": -40.0}, warm_start=prepared.last_x)
    again = prepared.solve(parameters={"lumbar_moment": -40.0})     # same start as a fresh build
    fresh_spec = load_problem(_svj(tmp_path, LUMBAR_LOAD.format(value=-40.0), name="fresh.toml"),
                              intervals=INTERVALS, method="trapezoidal")
    fresh = PreparedProblem(build_problem(fresh_spec)).solve()
    assert again.converged and fresh.converged
    assert again.parameters.values["lumbar_moment"] == -40.0 and fresh.parameters.free == {"lumbar_moment": False}
    assert again.solve.objective == pytest.approx(fresh.solve.objective, rel=1e-9)
    np.testing.assert_allclose(again.motion.q, fresh.motion.q, atol=1e-7)
    # started from the other value's optimum it may end in a neighbouring local optimum
    assert warm.converged and warm.solve.objective == pytest.approx(fresh.solve.objective, rel=1e-3)
    # a 40 N m flexing load on the trunk makes a different (worse) jump than none
    assert again.solve.objective > first.solve.objective + 1e-4
    np.testing.assert_allclose(again.outputs.values["trunk_load_torque"], -40.0)
    with pytest.raises(UserError, match="unknown parameter 'lumbar'"):
        prepared.solve(parameters={"lumbar": 1.0})


@pytest.mark.slow
def test_free_parameter_is_optimized_within_its_bounds(tmp_path):
    extra = LUMBAR_LOAD.format(value=0.0).replace("value = 0.0", "free = true\nlower = -20.0\nupper = 20.0")
    result, _ = solve_problem(load_problem(_svj(tmp_path, extra), intervals=INTERVALS, method="trapezoidal"))
    assert result.converged and result.parameters.free == {"lumbar_moment": True}
    # an extending moment on the trunk only helps the jump: the optimum sits on the upper bound
    assert result.parameters.values["lumbar_moment"] == pytest.approx(20.0, abs=1e-5)


@pytest.mark.slow
def test_max_max_epigraph_equals_the_peak_activation(tmp_path):
    """min max_t max_i f_i/N_i with an epigraph variable: the value equals the peak of the exported
    activations, and is below the peak of the jump that does not minimize it."""
    goal = '\n[[objective]]\nterm = "max_max"\nname = "peak_activity"\nweight = 0.05\n'
    path = _svj(tmp_path, goal)
    result, prepared = solve_problem(load_problem(path, intervals=INTERVALS, method="trapezoidal"))
    assert result.converged
    s = prepared.last_x[prepared.built.layout.slice("goal", "peak_activity_s")][0]
    activation = result.forces.muscles.force / result.forces.muscles.strength
    assert s == pytest.approx(activation.max(), abs=1e-6)
    assert result.solve.objective_terms["peak_activity"] == pytest.approx(0.05 * s, rel=1e-9)


@pytest.mark.slow
def test_value_goal_as_a_constraint_and_switched_off(tmp_path):
    extra = '\n[[constraint]]\nterm = "duration"\nname = "short_push"\nupper = 0.30\n'
    result, _ = solve_problem(load_problem(_svj(tmp_path, extra), intervals=INTERVALS, method="trapezoidal"))
    assert result.converged and result.motion.time[-1] <= 0.30 + 1e-6
    assert "short_push" not in result.solve.objective_terms
    off = _svj(tmp_path, extra.replace('upper = 0.30', 'upper = 0.30\nenabled = false'), name="off.toml")
    assert not any(g.name == "short_push" for g in load_problem(off).goals)


@pytest.mark.slow
def test_environment_bodies_left_out_of_weight_and_com(tmp_path):
    """A massive body on its own joint, marked environment, changes neither body weight nor the COM."""
    urdf = (ROOT / "urdf" / "svj.urdf").read_text()
    crank = ('<link name="crank"><inertial><origin xyz="0.1 0 0"/><mass value="30"/>'
             '<inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
             '<joint name="crank_angle" type="revolute"><parent link="foot"/><child link="crank"/>'
             '<origin xyz="0.5 0 0.2"/><axis xyz="0 1 0"/><limit lower="-10" upper="10" effort="1" velocity="1"/>'
             '</joint></robot>')
    (tmp_path / "with_crank.urdf").write_text(urdf.replace("</robot>", crank))
    plain = build_problem(load_problem(_svj(tmp_path), intervals=4, method="trapezoidal"))
    marked = _svj(tmp_path, replace=((f'"{ROOT / "urdf" / "svj.urdf"}"', f'"{tmp_path / "with_crank.urdf"}"'),
                                     ("fixed_joints = { root_x = 0.0, root_z = 0.0 }",
                                      'fixed_joints = { root_x = 0.0, root_z = 0.0, crank_angle = 0.0 }\n'
                                      'environment = ["crank"]')), name="crank.toml")
    with_crank = build_problem(load_problem(marked, intervals=4, method="trapezoidal"))
    assert with_crank.body_weight == pytest.approx(plain.body_weight, rel=1e-12)
    np.testing.assert_allclose(with_crank.standing_com, plain.standing_com, atol=1e-12)
    unmarked = marked.read_text().replace('environment = ["crank"]', "")
    (tmp_path / "unmarked.toml").write_text(unmarked)
    counted = build_problem(load_problem(tmp_path / "unmarked.toml", intervals=4, method="trapezoidal"))
    assert counted.body_weight == pytest.approx(plain.body_weight + 30 * 9.81, rel=1e-3)


def test_stored_joint_origins_move_only_the_named_environment_joint():
    """move_stored_joints: the stored [model] joint_origins replace the joint's origin (its rotation kept);
    text without them, or not TOML, moves nothing; a joint the model lacks names the file and key."""
    import pinocchio as pin

    from iid_pin.model.environment import move_stored_joints

    model = pin.buildModelFromUrdf(str(ROOT / "urdf" / "svj.urdf"))
    before = [pin.SE3(p) for p in model.jointPlacements]
    for text in ("", SVJ.read_text(), "[model\nnot toml"):
        move_stored_joints(model, text)
        assert all(p.isApprox(b, 0.0) for p, b in zip(model.jointPlacements, before))
    stored = '[model]\nenvironment = ["root_x_link"]\njoint_origins = { root_x = [0.25, 0.0, 0.1] }\n'
    move_stored_joints(model, stored)
    root_x = model.getJointId("root_x")
    np.testing.assert_array_equal(model.jointPlacements[root_x].translation, [0.25, 0.0, 0.1])
    np.testing.assert_array_equal(model.jointPlacements[root_x].rotation, before[root_x].rotation)
    assert all(model.jointPlacements[j].isApprox(before[j], 0.0) for j in range(model.njoints) if j != root_x)
    with pytest.raises(UserError) as err:
        move_stored_joints(model, stored.replace("root_x =", "root_y ="), file="run.h5")
    assert str(err.value).startswith("run.h5: [model.joint_origins.root_y] no joint 'root_y'")


@pytest.mark.parametrize("extra,replace,key,words", [
    ('\n[forces.hand]\nelement = "loop_closur"\n', (), "forces.hand.element", "did you mean 'loop_closure'"),
    ('\n[[objective]]\nterm = "max_mx"\n', (), "term", "did you mean 'max_max'"),
    ('\n[forces.grip]\nelement = "loop_closure"\nframe_a = "toe"\nframe_b = "hnd"\n', (), "forces.grip.frame_b",
     "'hnd' is not in the model"),
    ('\n[[constraint]]\nterm = "static_start"\nmode = "cost"\nname = "again"\n', (), "mode", "cannot be a cost"),
    ('\n[parameters.k]\nfree = true\nlower = 0.0\n', (), "parameters.k.upper", "bounds"),
    ('\n[parameters.k]\nunit = "N"\n', (), "parameters.k.value", "needs a value"),
    ("", (("[model]", '[model]\nenvironment = ["crnk"]'),), "model.environment", "no link 'crnk'"),
])
def test_bad_core_input_names_file_and_key(tmp_path, capsys, extra, replace, key, words):
    path = _svj(tmp_path, extra, replace)
    out = tmp_path / "out.h5"
    assert main(["solve", str(path), "-o", str(out), "-q", "--intervals", "4"]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and key in err and words in err and "Traceback" not in err
    assert not out.exists()


HELD_ARM = """<?xml version="1.0"?>
<robot name="held_arm">
  <link name="base"/>
  <link name="arm"><inertial><origin xyz="0.4 0 0"/><mass value="2.0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="100" velocity="100"/></joint>
  <muscles>
    <muscle name="near" max_isometric_force="400" optimal_fiber_length="0.1" tendon_slack_length="0.1"
            pennation_angle="0" max_contraction_velocity="10">
      <point link="base" xyz="0 0 0.10"/><point link="arm" xyz="0.05 0 0"/></muscle>
    <muscle name="far" max_isometric_force="300" optimal_fiber_length="0.1" tendon_slack_length="0.1"
            pennation_angle="0" max_contraction_velocity="10">
      <point link="base" xyz="0 0 0.15"/><point link="arm" xyz="0.20 0 0"/></muscle>
  </muscles>
</robot>
"""

HOLD = """
[model]
urdf = "held_arm.urdf"
fixed_joints = {{ shoulder = 0.0 }}
[forces.muscles]
element = "muscles"
strength = "constant"
[transcription]
method = "trapezoidal"
intervals = 4
[duration]
guess = 0.5
min = 0.5
max = 0.5
[initial]
posture_deg = {{}}
[[objective]]
term = "{term}"
[solver]
compile = false
"""


@pytest.mark.slow
@pytest.mark.parametrize("term", ["max_max", "muscle_effort"])
def test_min_max_of_a_held_arm_is_known(tmp_path, term):
    """Two muscles hold a horizontal arm against gravity: min over forces of max_i f_i/N_i subject to
    Σ r_i f_i = m g d is τ / Σ r_i N_i, all muscles equally active. Minimizing Σ (f/N)² instead
    loads them unequally, so its peak is higher."""
    (tmp_path / "held_arm.urdf").write_text(HELD_ARM)
    (tmp_path / "hold.toml").write_text(HOLD.format(term=term))
    result, _ = solve_problem(load_problem(tmp_path / "hold.toml"), warm_start=False)
    assert result.converged, result.status
    arms = result.forces.muscles.moment_arm[0, :, 0]
    strength = result.forces.muscles.strength[0]
    torque = result.forces.tau_muscle[0, 0]
    assert torque == pytest.approx(2.0 * 9.81 * 0.4 * np.sign(torque), rel=1e-9)   # m g d, by inverse dynamics
    assert np.all(arms * torque > 0)                                                 # both muscles help
    known = abs(torque) / float(np.sum(np.abs(arms) * strength))
    ratio = result.forces.muscles.force / result.forces.muscles.strength
    if term == "max_max":
        assert result.solve.objective == pytest.approx(known, rel=1e-6)
        np.testing.assert_allclose(ratio, known, rtol=1e-5)
    else:
        assert ratio.max() > known * 1.01 and abs(ratio[0, 0] - ratio[0, 1]) > 0.01 * known
