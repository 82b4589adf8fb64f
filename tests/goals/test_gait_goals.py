"""The generic gait goals on hand-made trajectories with known answers: symmetric periodicity, average speed,
control effort with an exponent, tracking of coordinates and ground forces, the low-pass filter."""

import math
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from iid_pin.goals import GENERIC_GOALS
from iid_pin.goals.context import GoalContext
from iid_pin.goals.signals import lowpass
from iid_pin.measured.readers import read_table
from iid_pin.opensim.external_loads import read_external_loads
from iid_pin.opensim.joints import C
from tests.paths import ROOT

K = 21
NAMES = ["pelvis_tx", "hip_r", "hip_l", "knee_r", "knee_l", "lumbar"]


def _context(names=NAMES, elements=None, outputs=None, model=None, file=None, body_weight=700.0):
    tau = np.linspace(0.0, 1.0, K)
    weights = np.full(K, 1.0 / (K - 1))
    weights[[0, -1]] *= 0.5
    n = len(names)
    return GoalContext(tau=tau, T=ca.MX.sym("T"), weights=weights, q=ca.MX.sym("q", n, K), v=ca.MX.sym("v", n, K),
                       a=ca.MX.sym("a", n, K), joint_names=list(names), free_index=list(range(n)),
                       elements=elements or {}, gravity=9.81, body_weight=body_weight, parameters={},
                       output_sizes=outputs or {}, model=model, file=file, read_table=read_table)


def _evaluate(ctx, expr, T, q, v=None, outputs=None):
    """The value of ``expr`` with the trajectory and the requested outputs given as numbers."""
    v = np.zeros_like(q) if v is None else v
    names = list(ctx.requested)
    f = ca.Function("f", [ctx.T, ctx.q, ctx.v, *[ctx.requested[n] for n in names]], [expr])
    return np.array(f(T, q, v, *[(outputs or {})[n] for n in names])).ravel()


def _goal(term, **params):
    return {**GENERIC_GOALS[term].params, **params}


def _rows(ctx, T, q, v=None, outputs=None):
    return {label: value for block in ctx.blocks
            for label, value in zip(block.labels, _evaluate(ctx, block.expr, T, q, v, outputs))}


# --- periodicity ---

def _symmetric_half_cycle():
    """A half cycle whose end is its start mirrored: hip_r(t) = hip_l(t + T) for a motion of period 2T."""
    t = np.linspace(0.0, 1.0, K)
    phase = np.pi * t
    q = np.vstack([1.2 * t, np.sin(phase), np.sin(phase + np.pi), np.cos(phase) - 1.0, np.cos(phase + np.pi) - 1.0,
                   0.1 + 0.05 * np.sin(2 * phase)])
    v = np.vstack([np.full(K, 1.2), np.pi * np.cos(phase), np.pi * np.cos(phase + np.pi), -np.pi * np.sin(phase),
                   -np.pi * np.sin(phase + np.pi), 0.1 * np.pi * np.cos(2 * phase)])
    return q, v


def test_periodicity_rows_zero_on_symmetric_motion_and_not_when_broken():
    ctx = _context()
    assert GENERIC_GOALS["periodicity"].function(ctx, _goal("periodicity", exclude=["pelvis_tx"])) is None
    q, v = _symmetric_half_cycle()
    rows = _rows(ctx, 1.0, q, v)
    assert "periodic q hip_r(T) = hip_l(0)" in rows and "periodic q lumbar(T) = lumbar(0)" in rows
    assert not any("q pelvis_tx" in label for label in rows) and "periodic v pelvis_tx(T) = pelvis_tx(0)" in rows
    assert len(rows) == 2 * len(NAMES) - 1
    assert max(abs(x) for x in rows.values()) < 1e-12
    broken = q.copy()
    broken[3, -1] += 0.1                                   # knee_r ends 0.1 rad off knee_l's start
    rows = _rows(ctx, 1.0, broken, v)
    assert rows["periodic q knee_r(T) = knee_l(0)"] == pytest.approx(0.1)
    assert sum(abs(x) > 1e-12 for x in rows.values()) == 1


def test_periodicity_element_states_and_controls():
    muscles = SimpleNamespace(kind="muscle", name="muscles", names=["vas_r", "vas_l", "core"], activation="dynamics",
                              compliant=[], compliant_names=[])
    lumbar = SimpleNamespace(kind="reserve", name="lumbar_act", joints=["lumbar"], indices=[5], maximum=100.0)
    ctx = _context(elements={"muscles": muscles, "lumbar_act": lumbar},
                   outputs={"muscles_activation": 3, "muscles_excitation": 3, "lumbar_act_torque": len(NAMES)})
    GENERIC_GOALS["periodicity"].function(ctx, _goal("periodicity", speeds=False, controls=["lumbar_act"]))
    q, _ = _symmetric_half_cycle()
    activation = np.vstack([np.linspace(0.1, 0.3, K), np.linspace(0.3, 0.1, K), np.full(K, 0.2)])
    torque = np.zeros((len(NAMES), K))
    torque[5] = [10.0] * (K - 1) + [30.0]
    rows = _rows(ctx, 1.0, q, None, {"muscles_activation": activation, "lumbar_act_torque": torque})
    assert rows["periodic muscles activation vas_r(T) = vas_l(0)"] == pytest.approx(0.0)
    assert rows["periodic muscles activation core(T) = core(0)"] == pytest.approx(0.0)
    assert rows["periodic lumbar_act control lumbar(T) = lumbar(0)"] == pytest.approx(0.2)


@pytest.mark.parametrize("params,words", [
    ({"exclude": ["pelvis_ty"]}, "not one of the optimized coordinates"),
    ({"pairs": [["_r"]]}, "two different suffixes"),
    ({"controls": ["nope"]}, "not one of the force elements"),
])
def test_periodicity_bad_params(params, words):
    with pytest.raises(KeyError, match=words):
        GENERIC_GOALS["periodicity"].function(_context(), _goal("periodicity", **params))


def test_periodicity_missing_partner():
    ctx = _context(names=["pelvis_tx", "hip_r", "knee"])
    with pytest.raises(KeyError, match="pairs q 'hip_r' with 'hip_l'"):
        GENERIC_GOALS["periodicity"].function(ctx, _goal("periodicity"))


# --- average speed ---

def _pelvis_model():
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "pelvis_tx")
    model.addJoint(j, pin.JointModelRY(), pin.SE3.Identity(), "pelvis_tilt")
    return model


def test_average_speed_of_a_prescribed_motion():
    ctx = _context(names=["pelvis_tx", "pelvis_tilt"], model=_pelvis_model())
    q = np.vstack([0.2 + 0.6 * np.linspace(0, 1, K) ** 2, np.zeros(K)])    # 0.6 m in 0.5 s, not uniformly
    value = GENERIC_GOALS["average_speed"].function(ctx, _goal("average_speed", coordinate="pelvis_tx"))
    assert _evaluate(ctx, value, 0.5, q)[0] == pytest.approx(1.2)
    value = GENERIC_GOALS["average_speed"].function(ctx, _goal("average_speed", coordinate="pelvis_tx", speed=1.0))
    assert _evaluate(ctx, value, 0.5, q)[0] == pytest.approx(0.04)
    with pytest.raises(KeyError, match="not a translation"):
        GENERIC_GOALS["average_speed"].function(ctx, _goal("average_speed", coordinate="pelvis_tilt"))
    with pytest.raises(KeyError, match="must name the horizontal translation"):
        GENERIC_GOALS["average_speed"].function(ctx, _goal("average_speed"))


# --- effort ---

def test_control_effort_of_constant_controls():
    muscles = SimpleNamespace(kind="muscle", name="muscles", names=["m1", "m2"], activation="dynamics")
    lumbar = SimpleNamespace(kind="reserve", name="lumbar_act", joints=["lumbar"], indices=[5], maximum=100.0)
    outputs = {"muscles_excitation": np.full((2, K), 0.5), "lumbar_act_torque": np.zeros((6, K)),
               "com": np.vstack([np.linspace(0, 0.6, K), np.zeros(K), np.ones(K)])}
    outputs["lumbar_act_torque"][5] = -20.0                # u = -0.2: |u|^3
    sizes = {"muscles_excitation": 2, "lumbar_act_torque": 6, "com": 3}
    q = np.zeros((6, K))
    for divide, expected in ((False, 0.5 * (2 * 0.125 + 0.125 + 0.008)), (True, 0.5 * (0.383) / 0.6)):
        ctx = _context(elements={"muscles": muscles, "lumbar_act": lumbar}, outputs=sizes)
        value = GENERIC_GOALS["control_effort"].function(ctx, _goal("control_effort", exponent=3.0, weights={"m1": 2.0},
                                                                    divide_by_displacement=divide))
        assert _evaluate(ctx, value, 0.5, q, None, outputs)[0] == pytest.approx(expected)
    ctx = _context(elements={"muscles": muscles, "lumbar_act": lumbar}, outputs=sizes)
    value = GENERIC_GOALS["control_effort"].function(ctx, _goal("control_effort", elements=["muscles"]))
    assert _evaluate(ctx, value, 0.5, q, None, outputs)[0] == pytest.approx(0.5 * 2 * 0.25)
    for params, words in (({"exponent": 1.0}, "exponent"), ({"weights": {"m3": 1.0}}, "m3"),
                          ({"elements": ["com"]}, "not a muscles or reserve element")):
        with pytest.raises(KeyError, match=words):
            GENERIC_GOALS["control_effort"].function(ctx, _goal("control_effort", **params))


# --- filter ---

def test_lowpass_keeps_a_slow_sine_and_removes_30_hz():
    t = np.arange(0.0, 2.0 + 1e-9, 0.005)                  # 200 Hz
    slow = np.sin(2 * np.pi * 1.0 * t)
    fast = np.sin(2 * np.pi * 30.0 * t)
    assert np.max(np.abs(lowpass(t, slow, 6.0) - slow)[40:-40]) < 2e-3
    assert np.max(np.abs(lowpass(t, fast, 6.0))[40:-40]) < 2e-3
    with pytest.raises(KeyError, match="Nyquist"):
        lowpass(t, slow, 150.0)


# --- tracking ---

def write_sto(path, time, columns: dict, in_degrees=False):
    """An OpenSim .sto table."""
    lines = ["version=1", f"nRows={len(time)}", f"nColumns={len(columns) + 1}",
             f"inDegrees={'yes' if in_degrees else 'no'}", "endheader", "\t".join(["time", *columns])]
    lines += ["\t".join(f"{x:.12g}" for x in [t, *(c[i] for c in columns.values())]) for i, t in enumerate(time)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_coordinate_tracking_zero_on_the_data(tmp_path):
    time = np.linspace(0.3, 0.8, 2 * K - 1)
    hip = np.degrees(0.5 * np.sin(2 * np.pi * (time - 0.3) / 0.5))
    write_sto(tmp_path / "ref.sto", time, {"/jointset/groundPelvis/pelvis_tx/value": 1.2 * (time - 0.3),
                                           "/jointset/hip_r/hip_r/value": hip,
                                           "/forceset/soleus_r/activation": np.zeros_like(time)}, in_degrees=True)
    model = _pelvis_model()
    model.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "hip_r")
    ctx = _context(names=["pelvis_tx", "pelvis_tilt", "hip_r"], model=model, file=tmp_path / "problem.toml")
    value = GENERIC_GOALS["coordinate_tracking"].function(ctx, _goal("coordinate_tracking", file="ref.sto",
                                                                     weights={"hip_r": 4.0}, allow_unused=True))
    tau = np.linspace(0, 1, K)
    q = np.vstack([0.6 * tau, np.zeros(K), 0.5 * np.sin(2 * np.pi * tau)])
    assert abs(_evaluate(ctx, value, 0.5, q)[0]) < 1e-6        # the linear interpolation of the data's sine
    q[2] += 0.1
    assert _evaluate(ctx, value, 0.5, q)[0] == pytest.approx(0.5 * 4.0 * 0.01, rel=1e-3)   # ∫ w δ² dt
    for params, words in (({"file": "nope.sto"}, "not found"), ({"weights": {"knee": 1.0}}, "knee"),
                          ({"lowpass": 500.0}, "Nyquist"), ({"start": 0.1}, "window")):
        ctx = _context(names=["pelvis_tx", "pelvis_tilt", "hip_r"], model=model, file=tmp_path / "problem.toml")
        with pytest.raises(KeyError, match=words):
            GENERIC_GOALS["coordinate_tracking"].function(ctx, _goal("coordinate_tracking", **{
                "file": "ref.sto", "allow_unused": True, **params}))
    ctx = _context(names=["pelvis_tx", "pelvis_tilt"], model=model, file=tmp_path / "problem.toml")
    with pytest.raises(KeyError, match="hip_r/value.*allow_unused"):
        GENERIC_GOALS["coordinate_tracking"].function(ctx, _goal("coordinate_tracking", file="ref.sto"))


EXTERNAL_LOADS = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="30000">
  <ExternalLoads name="grf">
    <objects>
      <ExternalForce name="Right_GRF">
        <applied_to_body>calcn_r</applied_to_body>
        <force_expressed_in_body>ground</force_expressed_in_body>
        <force_identifier>ground_force_r_v</force_identifier>
        <point_identifier>ground_force_r_p</point_identifier>
      </ExternalForce>
    </objects>
    <datafile>grf.sto</datafile>
  </ExternalLoads>
</OpenSimDocument>
"""


def test_force_tracking_zero_on_the_data(tmp_path):
    time = np.linspace(0.0, 0.5, K)
    fy = 700.0 * np.sin(np.pi * time / 0.5)
    write_sto(tmp_path / "grf.sto", time, {"ground_force_r_vx": 0.1 * fy, "ground_force_r_vy": fy,
                                           "ground_force_r_vz": np.zeros_like(time)})
    (tmp_path / "grf.xml").write_text(EXTERNAL_LOADS)
    loads = read_external_loads(tmp_path / "grf.xml")
    assert loads.forces["Right_GRF"].body == "calcn_r" and loads.datafile == tmp_path / "grf.sto"
    contacts = {n: SimpleNamespace(kind="sphere_contact", name=n) for n in ("heel_r", "front_r")}
    outputs = {"heel_r_force": 3, "front_r_force": 3}
    tau = np.linspace(0, 1, K)
    reference = C @ np.vstack([0.1, 1.0, 0.0])[:, :1] * (700.0 * np.sin(np.pi * tau))
    values = {"heel_r_force": 0.25 * reference, "front_r_force": 0.75 * reference}
    ctx = _context(elements=contacts, outputs=outputs, file=tmp_path / "p.toml")
    params = _goal("force_tracking", file="grf.xml", groups={"Right_GRF": ["heel_r", "front_r"]},
                   weights={"Right_GRF": 2.0})
    value = GENERIC_GOALS["force_tracking"].function(ctx, params)
    q = np.zeros((len(NAMES), K))
    assert abs(_evaluate(ctx, value, 0.5, q, None, values)[0]) < 1e-5
    values["front_r_force"] = values["front_r_force"] + np.array([[0.0], [0.0], [70.0]])    # +70 N up
    assert _evaluate(ctx, value, 0.5, q, None, values)[0] == pytest.approx(2.0 * 70.0**2 * 0.5 / 700.0, rel=1e-3)
    ctx = _context(elements=contacts, outputs=outputs, file=tmp_path / "p.toml")
    value = GENERIC_GOALS["force_tracking"].function(ctx, {**params, "divide_by_duration": True})
    assert _evaluate(ctx, value, 0.5, q, None, values)[0] == pytest.approx(2.0 * 70.0**2 / 700.0, rel=1e-3)
    for bad, words in (({"groups": {"Left_GRF": ["heel_r"]}}, "not an ExternalForce"),
                       ({"groups": {"Right_GRF": ["toe"]}}, "not a contact element"),
                       ({"directions": ["y", "w"]}, "directions")):
        ctx = _context(elements=contacts, outputs=outputs, file=tmp_path / "p.toml")
        with pytest.raises(KeyError, match=words):
            GENERIC_GOALS["force_tracking"].function(ctx, {**params, "weights": {}, **bad})


def test_bundled_example_data_read():
    from pathlib import Path
    base = ROOT / "iid_pin" / "data" / "reference" / "example2DWalking"
    table = read_table(base / "referenceCoordinates.sto")
    assert "/jointset/hip_r/hip_flexion_r/value" in table.columns and table.in_degrees is False
    loads = read_external_loads(base / "referenceGRF.xml")
    assert set(loads.forces) == {"Right_GRF", "Left_GRF"} and loads.datafile.is_file()
    assert math.isclose(read_table(loads.datafile).time[-1], table.time[-1], rel_tol=1e-6)


# --- a tiny problem: one joint tracking a prescribed sine ---


KNEE_TRACKING = f"""
[model]
urdf = "{ROOT / 'urdf' / 'squat_to_stand.urdf'}"
fixed_joints = {{ hip_flexion_r = 0.0, ankle_angle_r = 0.0 }}
[initial]
posture = {{ knee_angle_r = -1.0 }}
free = ["knee_angle_r"]
[transcription]
intervals = 20
[duration]
guess = 1.0
min = 1.0
max = 1.0
[forces.knee]
element = "reserve"
joints = ["hip_flexion_r", "knee_angle_r", "ankle_angle_r"]   # the held joints' rows need their torques too
weight = 0.0
max = 5000.0
[[objective]]
term = "coordinate_tracking"
file = "knee.sto"
weights = {{ knee_angle_r = 10.0 }}
lowpass = 6.0
[[objective]]
term = "control_effort"
weight = 1e-6
exponent = 3
[[constraint]]
term = "periodicity"
pairs = []                       # one leg: plain periodicity
[solver]
compile = false
"""


def _knee_problem(tmp_path, text=KNEE_TRACKING):
    time = np.linspace(0.0, 1.0, 101)
    write_sto(tmp_path / "knee.sto", time, {"knee_angle_r": np.degrees(-1.0 + 0.5 * np.sin(2 * np.pi * time))},
              in_degrees=True)
    (tmp_path / "knee.toml").write_text(text)
    return tmp_path / "knee.toml"


def test_one_joint_tracks_a_prescribed_sine(tmp_path):
    from iid_pin.problem.spec import load_problem
    from iid_pin.solve.driver import solve_problem

    result, _ = solve_problem(load_problem(_knee_problem(tmp_path)), warm_start=False)
    assert result.converged, result.status
    knee = result.motion.q[:, result.motion.joint("knee_angle_r")]
    expected = -1.0 + 0.5 * np.sin(2 * np.pi * np.asarray(result.motion.time))
    assert np.abs(knee - expected).max() < 2e-3            # the 1 Hz sine passes the 6 Hz filter
    assert knee[-1] == pytest.approx(knee[0], abs=1e-8)     # periodic


@pytest.mark.parametrize("old,new,key,words", [
    ("lowpass = 6.0", "lowpas = 6.0", "objective[0].lowpas", "did you mean 'lowpass'"),
    ("lowpass = 6.0", 'lowpass = "six"', "objective[0].lowpass", "must be a number"),
    ("exponent = 3", "exponent = [3]", "objective[1].exponent", "must be a number"),
    ('term = "periodicity"', 'term = "periodicity"\nspeeds = 1', "constraint[0].speeds", "true or false"),
])
def test_bad_goal_keys_name_file_and_key(tmp_path, old, new, key, words):
    from iid_pin.base.errors import UserError
    from iid_pin.problem.spec import load_problem

    path = _knee_problem(tmp_path, KNEE_TRACKING.replace(old, new, 1))
    with pytest.raises(UserError) as err:
        load_problem(path)
    assert str(path) in str(err.value) and f"[{key}]" in str(err.value) and words in str(err.value)


@pytest.mark.parametrize("old,new,words", [
    ('term = "periodicity"', 'term = "periodicity"\nexclude = ["pelvis_tx"]', "pelvis_tx"),
    ('file = "knee.sto"', 'file = "none.sto"', "not found"),
    ("[[constraint]]", '[[constraint]]\nterm = "average_speed"\nlower = 1.0\nupper = 1.0\n'
                       'coordinate = "knee_angle_r"\n[[constraint]]', "not a translation"),
])
def test_bad_goal_values_fail_at_build_naming_file_and_key(tmp_path, old, new, words):
    from iid_pin.base.errors import UserError
    from iid_pin.problem.build import build_problem
    from iid_pin.problem.spec import load_problem

    path = _knee_problem(tmp_path, KNEE_TRACKING.replace(old, new, 1))
    with pytest.raises(UserError) as err:
        build_problem(load_problem(path))
    assert str(path) in str(err.value) and words in str(err.value)


# --- small solved problems with known answers ---

def _link(name, parent, joint, kind, axis, origin, mass=1.0, com=(0.0, 0.0, 0.0), limit=(-3.0, 3.0)):
    return f"""
  <joint name="{joint}" type="{kind}">
    <parent link="{parent}"/><child link="{name}"/>
    <origin xyz="{' '.join(map(str, origin))}" rpy="0 0 0"/><axis xyz="{' '.join(map(str, axis))}"/>
    <limit lower="{limit[0]}" upper="{limit[1]}" effort="1000" velocity="100"/>
  </joint>
  <link name="{name}">
    <inertial><origin xyz="{' '.join(map(str, com))}" rpy="0 0 0"/><mass value="{mass}"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>"""


def _urdf(path, *links):
    path.write_text(f'<?xml version="1.0"?>\n<robot name="test">\n  <link name="world"/>{"".join(links)}\n</robot>\n')
    return path


def test_block_at_an_average_speed_with_a_free_final_time(tmp_path):
    """A 1 kg block from rest to rest at 1.2 m/s on average, T free in [0.4, 0.6] s, minimum ∫ u² dt (u = F/20):
    the optimum is a(t) linear (12 m/s² at most), ∫ a² dt = 12 d²/T³ with d = 1.2 T, falling with T: T = 0.6 s,
    ∫ u² dt = 28.8/400."""
    from iid_pin.problem.spec import load_problem
    from iid_pin.solve.driver import solve_problem

    _urdf(tmp_path / "block.urdf", _link("block", "world", "slide_x", "prismatic", (1, 0, 0), (0, 0, 0)))
    (tmp_path / "block.toml").write_text("""
[model]
urdf = "block.urdf"
[initial]
posture = { slide_x = 0.0 }
[final_guess]
posture = { slide_x = 0.6 }
[transcription]
intervals = 20
[duration]
min = 0.4
max = 0.6
guess = 0.5
[forces.push]
element = "reserve"
joints = ["slide_x"]
weight = 0.0
max = 20.0
[[objective]]
term = "control_effort"
[[constraint]]
term = "average_speed"
coordinate = "slide_x"
lower = 1.2
upper = 1.2
[[constraint]]
term = "initial_rest"
[[constraint]]
term = "final_rest"
[solver]
compile = false
""")
    result, _ = solve_problem(load_problem(tmp_path / "block.toml"), warm_start=False)
    assert result.converged, result.status
    assert result.motion.time[-1] == pytest.approx(0.6, abs=1e-6)
    x = result.motion.q[:, result.motion.joint("slide_x")]
    assert (x[-1] - x[0]) / result.motion.time[-1] == pytest.approx(1.2, rel=1e-8)
    assert result.solve.objective == pytest.approx(0.072, rel=1e-6)


def test_symmetric_pendulum_pair_swings_at_its_natural_half_period(tmp_path):
    """Two equal pendulums hanging side by side, started at +0.3 and −0.3 rad, with symmetric periodicity
    (swing_r(T) = swing_l(0), swing_l(T) = swing_r(0), the speeds likewise) and T free: the effort-free
    answer is each swinging passively for half its period, 2 √(I/(m g d)) K(sin² 0.15) (elliptic K)."""
    from scipy.special import ellipk

    from iid_pin.problem.spec import load_problem
    from iid_pin.solve.driver import solve_problem

    links = [_link(f"bob_{s}", "world", f"swing_{s}", "revolute", (0, 1, 0), (0, y, 0), com=(0, 0, -0.5))
             for s, y in (("r", -0.2), ("l", 0.2))]
    _urdf(tmp_path / "pair.urdf", *links)
    inertia, mgd = 0.01 + 0.25, 9.81 * 0.5
    half_period = 2 * math.sqrt(inertia / mgd) * ellipk(math.sin(0.15) ** 2)
    (tmp_path / "pair.toml").write_text(f"""
[model]
urdf = "pair.urdf"
gravity = [0.0, 0.0, -9.81]
[initial]
posture = {{ swing_r = 0.3, swing_l = -0.3 }}
[final_guess]
posture = {{ swing_r = -0.3, swing_l = 0.3 }}
[transcription]
intervals = 30
[duration]
min = 0.5
max = 1.5
guess = 1.0
[forces.hold]
element = "reserve"
joints = ["swing_r", "swing_l"]
weight = 0.0
max = 10.0
[[objective]]
term = "control_effort"
[[constraint]]
term = "periodicity"
[solver]
compile = false
""")
    result, _ = solve_problem(load_problem(tmp_path / "pair.toml"), warm_start=False)
    assert result.converged, result.status
    assert result.motion.time[-1] == pytest.approx(half_period, rel=1e-5)     # 1e-7 measured (HS, 30 intervals)
    assert result.solve.objective < 1e-6
    r, left = result.motion.joint("swing_r"), result.motion.joint("swing_l")
    assert result.motion.q[-1, r] == pytest.approx(-0.3, abs=1e-8) and result.motion.q[-1, left] == pytest.approx(0.3, abs=1e-8)
    assert result.motion.v[-1, r] == pytest.approx(result.motion.v[0, left], abs=1e-8)


@pytest.mark.slow
def test_force_and_effort_goals_build_on_a_bundled_problem(tmp_path):
    """svj.toml with the gait goals added (its foot_contact tracking Moco's right-foot force, the muscle effort
    per displacement): the problem builds and the terms are finite at the initial guess."""
    from dataclasses import replace

    from iid_pin.problem.build import build_problem
    from iid_pin.problem.spec import load_problem

    data = ROOT / "iid_pin" / "data" / "reference" / "example2DWalking" / "referenceGRF.xml"
    text = (ROOT / "problems" / "svj.toml").read_text().replace('"../urdf/svj.urdf"', f'"{ROOT / "urdf" / "svj.urdf"}"')
    text += f"""
[[objective]]
term = "force_tracking"
weight = 1e-3
file = "{data}"
groups = {{ Right_GRF = ["foot"] }}
directions = ["x", "z"]
lowpass = 6.0
[[objective]]
term = "control_effort"
name = "effort3"
weight = 1e-3
exponent = 3
divide_by_displacement = true
"""
    (tmp_path / "svj.toml").write_text(text)
    spec = load_problem(tmp_path / "svj.toml", intervals=6)
    built = build_problem(replace(spec, solver=replace(spec.solver, compile=False)))
    f = ca.Function("f", [built.nlp["x"]], [built.nlp["f"]])
    assert np.isfinite(float(f(built.x0)))


def test_muscle_effort_per_displacement():
    muscles = SimpleNamespace(kind="muscle", name="muscles", names=["m1", "m2"], activation="dynamics",
                              excitation_output=lambda: "muscles_excitation")
    sizes = {"muscles_excitation": 2, "com": 3}
    outputs = {"muscles_excitation": np.full((2, K), 0.5), "com": np.vstack([np.zeros(K), np.linspace(0, 0.3, K),
                                                                                np.linspace(1, 1.4, K)])}
    ctx = _context(elements={"muscles": muscles}, outputs=sizes)
    value = GENERIC_GOALS["muscle_effort"].function(ctx, _goal("muscle_effort", normalize="excitation",
                                                               divide_by_displacement=True))
    assert _evaluate(ctx, value, 2.0, np.zeros((6, K)), None, outputs)[0] == pytest.approx(2.0 * 0.5 / 0.5)
