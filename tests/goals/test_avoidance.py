"""Obstacle and self avoidance: the smooth distances against brute force, a point swept past a sphere (the path
goes around, the smallest clearance is the margin), a plane, and bad input."""

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import minimize

from iid_pin.base.errors import UserError
from iid_pin.goals import geometry
from iid_pin.problem.build import build_problem
from iid_pin.problem.spec import load_problem
from iid_pin.solve.driver import solve_problem
from tests.paths import ROOT

URDF = """<?xml version="1.0"?>
<robot name="slider">
  <link name="base"/>
  <link name="carriage">
    <inertial><origin xyz="0 0 0"/><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="ball">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="tip"/>
  <joint name="x" type="prismatic"><parent link="base"/><child link="carriage"/><axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" effort="100" velocity="100"/></joint>
  <joint name="y" type="prismatic"><parent link="carriage"/><child link="ball"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="100" velocity="100"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="ball"/><child link="tip"/><origin xyz="0.2 0 0"/></joint>
</robot>
"""


def _dm(*xs):
    return [ca.DM(np.asarray(x, float)) for x in xs]


def _brute_segments(p0, p1, q0, q1, n=51):
    """The least distance by brute force: the best of an n x n grid of segment parameters, then a bounded
    local search from there (independent of the closed-form clamp under test)."""
    s = np.linspace(0, 1, n)[:, None]
    P, Q = p0 + s * (p1 - p0), q0 + s * (q1 - q0)
    grid = np.linalg.norm(P[:, None, :] - Q[None, :, :], axis=2)
    i, j = np.unravel_index(np.argmin(grid), grid.shape)

    def gap(st):
        return np.linalg.norm(p0 + st[0] * (p1 - p0) - q0 - st[1] * (q1 - q0))

    found = minimize(gap, [s[i, 0], s[j, 0]], bounds=[(0, 1), (0, 1)], method="L-BFGS-B", options={"ftol": 1e-14})
    return min(found.fun, grid[i, j])


@pytest.mark.slow
def test_segment_distance_matches_brute_force_on_random_pairs():
    rng = np.random.default_rng(7)
    ends = [ca.SX.sym(name, 3) for name in ("p0", "p1", "q0", "q1")]
    distance = ca.Function("segment_segment", ends, [geometry.segment_segment(*ends)])
    worst = 0.0
    for _ in range(150):
        p0, p1, q0, q1 = rng.normal(size=(4, 3))
        worst = max(worst, abs(float(distance(p0, p1, q0, q1)) - _brute_segments(p0, p1, q0, q1)))
    assert worst < 1e-4


def test_crossing_and_parallel_segments():
    # two capsules crossing at right angles 0.3 apart, and parallel overlapping ones
    assert float(geometry.segment_segment(*_dm([-1, 0, 0], [1, 0, 0], [0, -1, 0.3], [0, 1, 0.3]))) == \
        pytest.approx(0.3, abs=1e-6)
    assert float(geometry.segment_segment(*_dm([0, 0, 0], [1, 0, 0], [0.5, 0.2, 0], [2, 0.2, 0]))) == \
        pytest.approx(0.2, abs=1e-6)
    assert float(geometry.point_segment(*_dm([2, 1, 0], [0, 0, 0], [1, 0, 0]))) == pytest.approx(np.sqrt(2), abs=1e-6)


def test_box_and_plane_signed_distances():
    centre, R, half = ca.DM([1, 0, 0]), ca.DM.eye(3), [0.5, 0.2, 0.1]
    for point, expected in (([2, 0, 0], 0.5), ([1, 0, 0], -0.1), ([2, 1.2, 0], np.sqrt(0.5**2 + 1.0**2)),
                            ([1.4, 0.05, 0], -0.1)):
        assert float(geometry.box_signed(ca.DM(point), centre, R, half)) == pytest.approx(expected, abs=1e-5)
    assert float(geometry.plane_signed(*_dm([0, 0.5, 0], [0, 0.1, 0], [0, 1, 0]))) == pytest.approx(0.4)


def _problem(tmp_path, obstacle: str, body: str = '{ frame = "ball" }', goal: str = "obstacle_avoidance",
             margin: float = 0.05) -> Path:
    (tmp_path / "slider.urdf").write_text(URDF)
    key = "other" if goal == "self_avoidance" else "obstacle"
    path = tmp_path / "slider.toml"
    path.write_text(f"""
[model]
urdf = "slider.urdf"
gravity = [0.0, 0.0, -9.81]
[transcription]
method = "hermite_simpson"
intervals = 30
[duration]
guess = 1.0
min = 1.0
max = 1.0
[initial]
posture = {{ x = -1.0, y = 0.0 }}
[final_guess]
posture = {{ x = 1.0, y = 0.0 }}
[forces.drive]
element = "reserve"
joints = ["x", "y"]
max = 20.0
[[objective]]
term = "acceleration_smoothing"
weight = 1e-6
[[constraint]]
term = "static_start"
[[constraint]]
term = "final_rest"
[[constraint]]
term = "final_posture"
posture = {{ x = 1.0, y = 0.0 }}
[[constraint]]
term = "{goal}"
name = "clear"
body = {body}
{key} = {obstacle}
margin = {margin}
[solver]
print_every = 1000
""")
    return path


def test_point_swept_past_a_sphere_goes_around_at_the_margin(tmp_path):
    """Straight from x = −1 to 1 would cross the sphere (r 0.3 at the origin, a little off the line so that the
    way round is unique): the path bends around it and touches the margin."""
    path = _problem(tmp_path, '{ shape = "sphere", centre = [0.0, -0.02, 0.0], radius = 0.3 }', margin=0.05)
    built = build_problem(load_problem(path))
    labels = [lab for lab in built.g_labels if lab.startswith("goal clear point")]
    assert len(labels) == 61 and labels[0] == "goal clear point 0"
    result, _ = solve_problem(built.spec)
    assert result.converged, result.status
    clearance = result.outputs.values["clear_clearance"]
    assert result.outputs.units["clear_clearance"] == "m"
    assert clearance.min() == pytest.approx(0.05, abs=1e-6)
    assert result.summary.values["clear_min_clearance"] == pytest.approx(0.05, abs=1e-6)
    assert result.motion.q[:, 1].max() > 0.3                 # went round above the sphere
    distance = np.hypot(result.motion.q[:, 0], result.motion.q[:, 1] + 0.02)
    assert distance.min() == pytest.approx(0.35, abs=1e-6)


def test_a_segment_keeps_off_a_plane(tmp_path):
    """The segment ball–tip (0.2 m along x) with radius 0.05 under a ceiling y ≤ 0.1: rows for both ends, and a
    near-straight path at y ≈ 0 has clearance ≈ 0.05 everywhere (inactive; the rows hold)."""
    body = '{ frame_a = "ball", frame_b = "tip", radius = 0.05 }'
    path = _problem(tmp_path, '{ shape = "plane", point = [0.0, 0.1, 0.0], normal = [0.0, -1.0, 0.0] }', body,
                    margin=0.0)
    result, _ = solve_problem(load_problem(path))
    assert result.converged, result.status
    np.testing.assert_allclose(result.outputs.values["clear_clearance"], 0.05, atol=1e-4)
    built = build_problem(load_problem(path))
    assert "goal clear point 3 sample 1" in built.g_labels      # the two ends of the segment: two rows a point


def test_self_avoidance_of_a_frame_against_a_fixed_segment(tmp_path):
    """The ball against a segment of the model: base frame points (the world here) — a capsule that never moves,
    so the path must go round it as round a capsule obstacle."""
    path = _problem(tmp_path, '{ frame_a = "base", offset_a = [0.0, -0.5, 0.0], frame_b = "base", '
                              'offset_b = [0.0, -0.01, 0.0], radius = 0.1 }', goal="self_avoidance", margin=0.02)
    result, _ = solve_problem(load_problem(path))
    assert result.converged, result.status
    assert result.outputs.values["clear_clearance"].min() == pytest.approx(0.02, abs=1e-6)
    assert result.motion.q[:, 1].max() > 0.1


@pytest.mark.parametrize("obstacle, body, key", [
    ('{ shape = "sphere", frame = "nowhere", centre = [0.0, 0.0, 0.0], radius = 0.3 }', '{ frame = "ball" }',
     "obstacle.frame"),
    ('{ shape = "sphere", centre = [0.0, 0.0, 0.0], radius = -0.3 }', '{ frame = "ball" }', "obstacle.radius"),
    ('{ shape = "sphere", centre = [0.0, nan, 0.0], radius = 0.3 }', '{ frame = "ball" }', "obstacle.centre"),
    ('{ shape = "cone", centre = [0.0, 0.0, 0.0] }', '{ frame = "ball" }', "obstacle.shape"),
    ('{ shape = "box", centre = [0.0, 0.0, 0.0], half_size = [0.1, 0.0, 0.1] }', '{ frame = "ball" }',
     "obstacle.half_size"),
    ('{ shape = "sphere", centre = [0.0, 0.0, 0.0], radius = 0.3 }', '{ frame_a = "ball", frame_b = "ball" }',
     "body.frame_b"),
    ('{ shape = "sphere", centre = [0.0, 0.0, 0.0], radius = 0.3 }', '{ frame = "hand" }', "body.frame"),
    ('{ shape = "capsule", point_a = [0.0, 0.0, 0.0], point_b = [0.0, 0.0, 0.0], radius = 0.1 }',
     '{ frame = "ball" }', "obstacle.point_b"),
])
def test_bad_obstacle_input_names_file_and_key(tmp_path, obstacle, body, key):
    path = _problem(tmp_path, obstacle, body)
    with pytest.raises(UserError) as info:
        build_problem(load_problem(path))
    assert info.value.file == str(path) and info.value.key.endswith(key), info.value


def test_negative_margin_is_refused(tmp_path):
    path = _problem(tmp_path, '{ shape = "sphere", centre = [0.0, 0.0, 0.0], radius = 0.3 }', margin=-0.01)
    with pytest.raises(UserError) as info:
        build_problem(load_problem(path))
    assert info.value.key.endswith("margin")


@pytest.mark.slow
def test_bundled_obstacle_study_builds_with_labelled_rows_and_a_clearance_figure():
    from dataclasses import replace

    from iid_pin.viz.plots import figures
    spec = load_problem(ROOT / "problems" / "crank_rotation_obstacle.toml")
    spec = replace(spec, intervals=4)
    built = build_problem(spec)
    assert sum(lab.startswith("goal hub point") for lab in built.g_labels) == 9
    assert "clearance" in [stem for stem, _, _ in figures()]


def test_an_obstacle_on_an_unknown_frame_exits_2_and_writes_nothing(tmp_path, capsys):
    from iid_pin.cli import main
    path = _problem(tmp_path, '{ shape = "box", frame = "crank_hub", centre = [0.0, 0.0, 0.0], '
                              'half_size = [0.1, 0.1, 0.1] }')
    out = tmp_path / "out.h5"
    assert main(["solve", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "slider.toml" in err and "obstacle.frame" in err and "crank_hub" in err
    assert not out.exists()


@pytest.mark.parametrize("obstacle", [
    '{ shape = "box", centre = [0.0, -0.05, 0.0], half_size = [0.2, 0.2, 0.2] }',
    '{ shape = "capsule", point_a = [0.0, -0.6, 0.0], point_b = [0.0, -0.02, 0.0], radius = 0.2 }',
])
def test_point_swept_past_a_box_or_a_capsule_touches_the_margin(tmp_path, obstacle):
    path = _problem(tmp_path, obstacle, margin=0.03)
    result, _ = solve_problem(load_problem(path))
    assert result.converged, result.status
    assert result.outputs.values["clear_clearance"].min() == pytest.approx(0.03, abs=1e-5)
    assert result.motion.q[:, 1].max() > 0.15
