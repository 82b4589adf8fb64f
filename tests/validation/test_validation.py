"""Validation: Geers M/P/C, NRMSE, r2; alignment; readers; force-plate processing; the validate command."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from iid_pin.base.errors import UserError
from iid_pin.cli import main as cli_main
from iid_pin.io.hdf5 import write_result
from iid_pin.result import Contacts, Forces, Motion, Provenance, Result, Solve, Summary
from iid_pin.validation.align import (Alignment, aligned_time, common_window, parse_alignment, parse_window,
                                      resample)
from iid_pin.measured.forceplate import (G, analyse_jump, jump_height_from_flight_time,
                                           jump_height_from_velocity)
from iid_pin.validation.metrics import MetricError, compare, geers, nrmse, r2
from iid_pin.validation.quantities import Trial, kinematic_series
from iid_pin.measured.readers import named_references, read_opensim_table, read_table, read_text_table
from iid_pin.measured.forceplate import reference_body_mass
from iid_pin.validation.references import ReferenceOptions, load_reference
from iid_pin.validation.report import build_report, compare_quantity

SJ = "gidiel-machado/single-sj"


# ============================================================================ metrics
def test_identical_curves_give_zero_errors():
    t = np.linspace(0.0, 1.0, 301)
    m = np.sin(3 * t) + 0.3 * t**2 + 1.0
    out = compare(m, m.copy(), t)
    assert out["M"] == pytest.approx(0.0, abs=1e-12)
    assert out["P"] == pytest.approx(0.0, abs=1e-6)
    assert out["C"] == pytest.approx(0.0, abs=1e-6)
    assert out["NRMSE"] == 0.0
    assert out["r2"] == pytest.approx(1.0, abs=1e-12)


def test_scaled_curve_gives_magnitude_error_only():
    t = np.linspace(0.0, 2.0, 401)
    m = 1.0 + np.cos(2 * t) * np.exp(-t)
    g = geers(m, 1.1 * m, t)
    assert g.M == pytest.approx(0.1, abs=1e-12)
    assert g.P == pytest.approx(0.0, abs=1e-6)
    assert g.C == pytest.approx(0.1, abs=1e-6)
    g_small = geers(m, 0.8 * m)
    assert g_small.M == pytest.approx(-0.2, abs=1e-12)  # negative M: under-prediction, as in the seed's tables


@pytest.mark.parametrize("phi", [0.1, 0.5, 1.0, 2.0, 3.0])
def test_phase_shift_over_full_period(phi):
    t = np.linspace(0.0, 2 * np.pi, 2001)
    g = geers(np.sin(t), np.sin(t - phi), t)
    assert g.P == pytest.approx(phi / np.pi, abs=1e-9)
    assert g.M == pytest.approx(0.0, abs=1e-9)
    # the plain sample mean over one period without the repeated end point gives the same
    tt = t[:-1]
    assert geers(np.sin(tt), np.sin(tt - phi)).P == pytest.approx(phi / np.pi, abs=1e-9)


def test_nrmse_r2_and_geers_against_hand_values():
    m = np.array([0.0, 1.0, 2.0, 3.0])
    c = np.array([0.0, 1.0, 2.0, 4.0])
    # RMS(c - m) = sqrt(1/4) = 0.5; range(m) = 3
    assert nrmse(m, c) == pytest.approx(0.5 / 3.0, abs=1e-15)
    # dm = [-1.5,-.5,.5,1.5], dc = [-1.75,-.75,.25,2.25]: sum dm dc = 6.5, sum dm^2 = 5, sum dc^2 = 8.75
    assert r2(m, c) == pytest.approx(6.5**2 / (5.0 * 8.75), abs=1e-15)
    # v_mm = 14/4, v_cc = 21/4, v_mc = 17/4
    g = geers(m, c)
    assert g.M == pytest.approx(math.sqrt(21 / 14) - 1, abs=1e-15)
    assert g.P == pytest.approx(math.acos(17 / math.sqrt(14 * 21)) / math.pi, abs=1e-15)
    assert g.C == pytest.approx(math.hypot(g.M, g.P), abs=1e-15)


def test_nrmse_is_normalized_by_measured_range_not_computed():
    m = np.array([0.0, 2.0, 0.0, 2.0])
    c = np.array([1.0, 1.0, 1.0, 1.0])  # constant prediction is fine for NRMSE
    assert nrmse(m, c) == pytest.approx(1.0 / 2.0)


@pytest.mark.parametrize("m, c, what", [
    (np.ones(5), np.arange(5.0), "constant"),                       # constant measured
    (np.zeros(5), np.arange(5.0), "zero"),                           # all-zero measured
    (np.arange(5.0), np.zeros(5), "zero"),                           # all-zero computed
    (np.array([1.0, np.nan, 2.0]), np.array([1.0, 2.0, 3.0]), "NaN"),
    (np.array([]), np.array([]), "empty"),
    (np.arange(4.0), np.arange(5.0), "length"),
])
def test_degenerate_input_raises_clear_error(m, c, what):
    with pytest.raises(MetricError) as info:
        compare(m, c)
    assert what.lower() in str(info.value).lower()
    assert isinstance(info.value, ValueError) and isinstance(info.value, UserError)


def test_constant_computed_curve_has_no_r2():
    with pytest.raises(MetricError, match="computed curve is constant"):
        r2(np.arange(5.0), np.full(5, 2.0))


# ============================================================================ alignment
def test_parse_alignment_and_window():
    assert parse_alignment("takeoff") == Alignment("takeoff")
    assert parse_alignment("time:1.75") == Alignment("time", 1.75)
    assert parse_alignment("normalized").unit == "%"
    for bad in ("landing", "time:abc", "time:"):
        with pytest.raises(UserError, match="--align"):
            parse_alignment(bad)
    assert parse_window("-0.3:0") == (-0.3, 0.0)
    assert parse_window(":0")[0] == -np.inf
    with pytest.raises(UserError, match="--window"):
        parse_window("0:-1")


def test_takeoff_start_time_and_normalized_alignment():
    t = np.linspace(0.0, 3.0, 31)
    ev = {"start": 1.0, "takeoff": 1.5}
    assert aligned_time(t, ev, Alignment("takeoff"), True)[15] == pytest.approx(0.0)
    assert aligned_time(t, ev, Alignment("start"), True)[10] == pytest.approx(0.0)
    assert aligned_time(t, ev, Alignment("time", 1.0), True)[10] == pytest.approx(0.0)
    assert aligned_time(t, ev, Alignment("time", 1.0), False)[10] == pytest.approx(1.0)  # result unshifted
    s = aligned_time(t, ev, Alignment("normalized"), True)
    assert s[10] == pytest.approx(0.0) and s[15] == pytest.approx(100.0)
    with pytest.raises(UserError, match="take-off"):
        aligned_time(t, {"start": 0.0}, Alignment("takeoff"), True, source="kin.mot")


def test_common_window_and_resample():
    assert common_window([(-0.5, 0.0), (-2.0, 3.0)]) == (-0.5, 0.0)
    assert common_window([(-0.5, 0.0), (-2.0, 3.0)], (-0.2, 5.0)) == (-0.2, 0.0)
    with pytest.raises(UserError, match="do not overlap"):
        common_window([(0.0, 1.0), (2.0, 3.0)])
    t = np.linspace(0, 1, 11)
    assert resample(t, 2 * t, [0.25, 0.5]) == pytest.approx([0.5, 1.0])
    with pytest.raises(UserError, match="outside"):
        resample(t, t, [0.5, 1.5], source="f.csv", name="x")


# ============================================================================ readers
MOT = """Coordinates
version=1
nRows={n}
nColumns=4
inDegrees={deg}
endheader
time\tknee_angle_r\tknee_angle_l\tpelvis_ty
{rows}
"""


def _mot(tmp_path, name="kin.mot", deg="yes", n=None, values=None):
    t = np.linspace(0.0, 0.5, 11)
    v = np.degrees(np.linspace(-1.5, 0.0, 11)) if values is None else values
    rows = "\n".join(f"{a:.4f}\t{b:.6f}\t{b:.6f}\t{0.9:.3f}" for a, b in zip(t, v))
    path = tmp_path / name
    path.write_text(MOT.format(n=len(t) if n is None else n, deg=deg, rows=rows))
    return path


def test_read_mot_in_degrees(tmp_path):
    table = read_opensim_table(_mot(tmp_path))
    assert table.in_degrees is True
    assert list(table.columns) == ["knee_angle_r", "knee_angle_l", "pelvis_ty"]
    assert table.time[-1] == pytest.approx(0.5)
    assert table.columns["knee_angle_r"][0] == pytest.approx(np.degrees(-1.5), abs=1e-5)


def test_read_sto_in_radians_is_converted_to_degrees(tmp_path):
    path = _mot(tmp_path, "kin.sto", deg="no", values=np.linspace(-1.5, 0.0, 11))
    table = read_table(path)
    series = kinematic_series(table, exclude=[])
    assert series["knee_angle_r"][1][0] == pytest.approx(np.degrees(-1.5), abs=1e-4)
    assert series["pelvis_ty"][1][0] == pytest.approx(0.9)  # translations stay in m


def test_opensim_table_bad_header(tmp_path):
    with pytest.raises(UserError, match="nRows") as info:
        read_opensim_table(_mot(tmp_path, n=99))
    assert "kin.mot" in str(info.value)
    bad = tmp_path / "noend.mot"
    bad.write_text("name\nnRows=1\ntime\tx\n0\t1\n")
    with pytest.raises(UserError, match="endheader"):
        read_opensim_table(bad)
    notime = tmp_path / "notime.sto"
    notime.write_text("inDegrees=yes\nendheader\nframe\tx\n0\t1\n1\t2\n")
    with pytest.raises(UserError, match="no 'time' column") as info:
        read_opensim_table(notime)
    assert "notime.sto" in str(info.value) and "[time]" in str(info.value)
    baddeg = tmp_path / "baddeg.mot"
    baddeg.write_text("inDegrees=maybe\nendheader\ntime\tx\n0\t1\n1\t2\n")
    with pytest.raises(UserError, match="inDegrees"):
        read_opensim_table(baddeg)


def test_read_csv_with_time_and_with_rate(tmp_path):
    p = tmp_path / "grf.csv"
    p.write_text("time,Fz\n0.0,700\n0.01,710\n0.02,720\n")
    table = read_text_table(p)
    assert table.time == pytest.approx([0.0, 0.01, 0.02]) and list(table.columns) == ["Fz"]
    q = tmp_path / "plain.txt"
    q.write_text("700\n710\n720\n730\n")
    table = read_text_table(q, rate=200.0)
    assert table.time[-1] == pytest.approx(3 / 200.0) and list(table.columns) == ["col1"]
    with pytest.raises(UserError, match="--rate") as info:
        read_text_table(q)
    assert "plain.txt" in str(info.value)


def test_text_table_bad_cells_name_file_and_column(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("time,Fz,Fx\n0,700,1\n0.01,abc,2\n")
    with pytest.raises(UserError, match="not a number") as info:
        read_text_table(p)
    assert "bad.csv" in str(info.value) and "[Fz]" in str(info.value)
    p.write_text("time,Fz\n0,700\n0.01,nan\n0.02,1\n")
    with pytest.raises(UserError, match="NaN") as info:
        read_text_table(p)
    assert "[Fz]" in str(info.value)
    p.write_text("time,Fz,Fz\n0,1,2\n")
    with pytest.raises(UserError, match="twice"):
        read_text_table(p)
    p.write_text("time,Fz\n0,1,2\n")
    with pytest.raises(UserError, match="3 field"):
        read_text_table(p)
    p.write_text("time,Fz\n0,1\n1,2\n")
    with pytest.raises(UserError, match="no column 'Fy'") as info:
        read_text_table(p).column("Fy")
    assert "bad.csv" in str(info.value) and "[Fy]" in str(info.value)


def test_c3d_analog_channels(tmp_path):
    ezc3d = pytest.importorskip("ezc3d")
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = np.array([100.0])
    c["parameters"]["POINT"]["LABELS"]["value"] = ("m1",)
    c["parameters"]["ANALOG"]["RATE"]["value"] = np.array([1000.0])
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("Fz", "Fx")
    c["data"]["points"] = np.ones((4, 1, 10))
    c["data"]["analogs"] = np.vstack([np.full(100, 700.0), np.zeros(100)]).reshape(1, 2, 100)
    c.write(str(tmp_path / "t.c3d"))
    table = read_table(tmp_path / "t.c3d")
    assert table.columns["Fz"] == pytest.approx(np.full(100, 700.0))
    assert table.time[1] == pytest.approx(1e-3)


# ============================================================================ force plate
def test_ideal_jump_heights_agree_with_ballistics():
    """Quiet at mg, push at 2 mg for 0.3 s: v_to = g * 0.3, flight 2 v / g, both heights = v^2 / 2g."""
    rate, m = 1000.0, 70.0
    w = m * G
    seg = [np.full(1000, w), np.full(300, 2 * w)]
    v_to = G * 0.3
    flight = 2 * v_to / G
    seg += [np.zeros(int(round(flight * rate))), np.full(300, 2 * w), np.full(1500, w)]
    a = analyse_jump(np.concatenate(seg), rate, "sj")
    exact = v_to**2 / (2 * G)
    assert a.body_weight == pytest.approx(w)
    assert a.takeoff_velocity == pytest.approx(v_to, rel=0.01)
    assert a.flight_time == pytest.approx(flight, abs=2e-3)
    assert a.jump_height_velocity == pytest.approx(exact, abs=0.01)
    assert a.jump_height_flight == pytest.approx(exact, abs=0.01)
    assert a.t_start == pytest.approx(1.0, abs=2e-3) and a.pushoff_time == pytest.approx(0.3, abs=2e-3)
    assert abs(a.velocity[0]) < 0.02  # backward integration closes at the quiet start
    assert jump_height_from_flight_time(flight) == pytest.approx(exact)
    assert jump_height_from_velocity(v_to) == pytest.approx(exact)


def test_record_without_flight_is_a_clear_error():
    w = 700.0
    with pytest.raises(UserError, match="no flight phase") as info:
        analyse_jump(np.concatenate([np.full(1500, w), np.full(300, 1.5 * w), np.full(1500, w)]), 1000.0,
                     source="stand.txt")
    assert "stand.txt" in str(info.value)
    with pytest.raises(UserError, match="quiet period"):
        analyse_jump(np.full(500, w), 1000.0)  # shorter than the quiet second


def test_bundled_squat_jump():
    """Single-plate SJ at 1000 Hz: body weight 660.6 N; heights 0.269 m (take-off velocity 2.296 m/s)
    and 0.272 m (flight 0.471 s): they agree within 4 mm (the issue asks within 2 cm)."""
    trial = load_reference(SJ)
    i = trial.info
    assert i["body_weight"] == pytest.approx(660.6, abs=1.0)
    assert i["mass"] == pytest.approx(660.6 / G, abs=0.1)
    assert i["flight_time"] == pytest.approx(0.471, abs=0.002)
    assert i["jump_height_velocity"] == pytest.approx(0.269, abs=0.002)
    assert i["jump_height_flight"] == pytest.approx(0.272, abs=0.002)
    assert abs(i["jump_height_velocity"] - i["jump_height_flight"]) < 0.02
    assert i["pushoff_time"] == pytest.approx(0.319, abs=0.01)
    t, v = trial.series["com_velocity"]
    assert abs(v[0]) < 0.02  # integrated back from the quiet standing at the end, ~0 at the quiet squat
    t, s = trial.series["com_displacement"]
    k = int(np.searchsorted(t, trial.events["takeoff"]))
    assert 0.25 < s[k] < 0.4  # COM rise from the squat to take-off
    t, imp = trial.series["grf_impulse"]
    # total impulse over the push-off / m = take-off velocity + g * push-off time (momentum balance)
    assert imp[k] == pytest.approx(i["takeoff_velocity"] + G * i["pushoff_time"], abs=0.02)


def test_bundled_dual_plate_and_cmj():
    dual = load_reference("gidiel-machado/dual-sj")
    assert dual.info["body_weight"] == pytest.approx(660.6, abs=1.0)  # FP1 + FP2 summed
    cmj = load_reference("gidiel-machado/single-cmj")
    assert abs(cmj.info["jump_height_velocity"] - cmj.info["jump_height_flight"]) < 0.02
    assert cmj.info["body_weight"] == pytest.approx(663.0, abs=1.5)
    assert reference_body_mass(SJ) == pytest.approx(660.6 / G, abs=0.1)
    assert set(named_references()) >= {SJ}


def test_force_column_errors(tmp_path):
    p = tmp_path / "two.csv"
    p.write_text("time,Fx,Fy\n" + "\n".join(f"{k / 100},1,2" for k in range(5)))
    trial = load_reference(str(p))  # no vertical force: taken as (non-matching) kinematics
    assert not trial.has("grf")
    with pytest.raises(UserError, match="no column 'Fz'") as info:
        load_reference(str(p), ReferenceOptions(force_columns=("Fz",)))
    assert "two.csv" in str(info.value)


# ============================================================================ report with a Result
def _synthetic_result(force_scale=1.0, nodes=201, summary=None):
    """A 'predicted' SVJ that is the bundled measurement itself from movement start to take-off."""
    trial = load_reference(SJ)
    ts, te = trial.events["start"], trial.events["takeoff"]
    t = np.linspace(0.0, te - ts, nodes)

    def at(name):
        tt, v = trial.series[name]
        return np.interp(t + ts, tt, v)

    names = ["root_x", "root_z", "root_pitch", "ankle_angle", "knee_angle", "hip_flexion", "lumbar_extension"]
    units = ["m", "m", "rad", "rad", "rad", "rad", "rad"]
    n = t.size
    q = np.zeros((n, 7))
    s = t / t[-1]
    q[:, 4] = np.radians(-90.0 + 90.0 * s**2)  # knee: -90 deg (flexed, OpenSim sign) to 0
    com = np.zeros((n, 3))
    com[:, 2] = 0.7 + at("com_displacement")
    comv = np.zeros((n, 3))
    comv[:, 2] = at("com_velocity")
    cf = np.zeros((n, 1, 3))
    cf[:, 0, 2] = force_scale * at("grf") * trial.mass
    zero = np.zeros((n, 7))
    contacts = Contacts(names=["foot"], force=cf, moment=np.zeros((n, 1, 3)), cop=np.zeros((n, 1, 3)))
    return Result(
        motion=Motion(time=t, joint_names=names, joint_units=units, q=q, v=zero, a=zero,
                                 com_position=com, com_velocity=comv),
        forces=Forces(tau_muscle=zero, tau_contact=zero, tau_reserve=zero, contacts=contacts),
        solve=Solve(objective=-1.0, converged=True, status="synthetic"),
        provenance=Provenance(subject={} if summary else {"mass": trial.mass}),
        summary=Summary(values=summary or {"jump_height": 0.27},
                                   units={k: "m" for k in (summary or {"jump_height": 0})}))


def test_report_prediction_equal_to_measurement_gives_zero():
    from iid_pin.validation.quantities import result_trial

    pred = result_trial(_synthetic_result(), "synthetic.h5")
    rows = build_report(pred, [load_reference(SJ)], parse_alignment("takeoff"))
    assert [r.quantity for r in rows] == ["com_displacement", "com_velocity", "grf", "grf_impulse"]
    for r in rows:
        assert r.metrics["C"] < 2e-3, r.quantity
        assert r.metrics["r2"] > 0.9999, r.quantity
        assert r.window == pytest.approx((-0.319, 0.0), abs=1e-9)


def test_report_scaled_force_gives_magnitude_error():
    from iid_pin.validation.quantities import result_trial

    pred = result_trial(_synthetic_result(force_scale=1.1), "synthetic.h5")
    (row,) = build_report(pred, [load_reference(SJ)], parse_alignment("normalized"), ["grf"])
    assert row.metrics["M"] == pytest.approx(0.1, abs=2e-3)
    assert row.metrics["P"] < 2e-3
    assert row.window == pytest.approx((0.0, 100.0))


def test_displacement_from_standing_and_mass_from_body_weight():
    """The force plate's displacement is relative to quiet standing (s = 0 after landing); a result with
    standing_com_height = 0.7 m + squat depth compares equal. No subject mass: mass = body_weight / g."""
    from iid_pin.validation.quantities import result_trial

    measured = load_reference(SJ, ReferenceOptions(displacement_origin="standing"))
    t, s = measured.series["com_displacement"]
    depth = -s[int(np.searchsorted(t, measured.events["start"]))]
    assert depth == pytest.approx(0.246, abs=0.01)  # squat depth of the COM below standing
    summary = {"standing_com_height": 0.7 + depth, "body_weight": measured.info["body_weight"]}
    result = _synthetic_result(summary=summary)
    pred = result_trial(result, "synthetic.h5", displacement_origin="standing")
    assert pred.mass == pytest.approx(measured.mass, rel=1e-9)
    (row,) = build_report(pred, [measured], Alignment("takeoff"), ["com_displacement"])
    assert row.metrics["C"] < 5e-3 and row.metrics["NRMSE"] < 5e-3
    with pytest.raises(UserError, match="standing_com_height"):
        result_trial(_synthetic_result(), "x.h5", displacement_origin="standing")


def test_mean_and_range_of_several_trials():
    t = np.linspace(0.0, 1.0, 101)
    ev = {"start": 0.0, "takeoff": 1.0, "end": 1.0}
    a = Trial("a.csv", {"com_velocity": (t, np.sin(t))}, ev)
    b = Trial("b.csv", {"com_velocity": (t, 1.2 * np.sin(t))}, ev)
    pred = Trial("p.h5", {"com_velocity": (t, 1.1 * np.sin(t))}, ev, kind="predicted")
    c = compare_quantity("com_velocity", pred, [a, b], Alignment("start"), points=51)
    assert c.trials.shape == (2, 51)
    assert c.mean == pytest.approx(1.1 * np.sin(c.grid))
    assert c.lo == pytest.approx(np.sin(c.grid)) and c.hi == pytest.approx(1.2 * np.sin(c.grid))
    assert c.metrics["C"] == pytest.approx(0.0, abs=1e-6)  # prediction = the experimental mean


def test_unknown_quantity_and_missing_quantity():
    t = np.linspace(0.0, 1.0, 11)
    ev = {"start": 0.0, "takeoff": 1.0}
    pred = Trial("p.h5", {"com_velocity": (t, t), "knee_angle": (t, t)}, ev, kind="predicted")
    ref = Trial("kin.mot", {"hip_flexion_r": (t, t)}, {"start": 0.0})
    with pytest.raises(UserError, match="unknown quantity 'kneee'"):
        build_report(pred, [ref], Alignment("start"), ["kneee"])
    with pytest.raises(UserError, match="has no 'knee_angle'") as info:
        build_report(pred, [ref], Alignment("start"), ["knee_angle"])
    assert "kin.mot" in str(info.value)


# ============================================================================ the command
def _write_h5(tmp_path, result):
    path = tmp_path / "svj.h5"
    write_result(path, result)
    return path


@pytest.mark.slow
def test_validate_command_writes_table_and_figures(tmp_path, capsys):
    from iid_pin.validation.command import main

    h5 = _write_h5(tmp_path, _synthetic_result())
    kin = _mot(tmp_path, "ik.mot", values=-90.0 + 90.0 * np.linspace(0, 1, 11) ** 2)
    out = tmp_path / "report"
    rc = main([str(h5), "--reference", SJ, "-o", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "COM vertical displacement (m)" in text and "Vertical GRF impulse (N s/kg)" in text
    assert "660.6 N" in text
    rows = list(csv.DictReader((out / "validation.csv").open()))
    assert [r["quantity"] for r in rows] == ["com_displacement", "com_velocity", "grf", "grf_impulse"]
    assert all(float(r["C"]) < 2e-3 for r in rows)
    assert "| COM vertical velocity (m/s) |" in (out / "validation.md").read_text()
    for name in ("validation.png", "grf.png", "curves.csv"):
        assert (out / name).stat().st_size > 0
    assert (out / "validation.png").read_bytes()[:4] == b"\x89PNG"
    # joint angles from an OpenSim .mot (knee_angle_r/_l averaged; 0.5 s long, the result 0.319 s) on
    # normalized time: the same posture curve
    rc = main([str(h5), "--reference", str(kin), "--align", "normalized", "--quantity", "knee_angle",
               "-o", str(out), "--no-figures"])
    assert rc == 0
    (row,) = list(csv.DictReader((out / "validation.csv").open()))
    assert row["label"] == "Knee angle" and row["unit"] == "deg"
    assert float(row["r2"]) > 0.999 and abs(float(row["M"])) < 0.01


@pytest.mark.parametrize("extra, message", [
    (["--quantity", "jump_power"], "unknown quantity 'jump_power'"),
    (["--align", "time:100"], "do not overlap"),
    (["--align", "sideways"], "unknown alignment"),
    (["--mass", "-3"], "--mass"),
])
def test_validate_command_bad_options(tmp_path, capsys, extra, message):
    from iid_pin.validation.command import main

    h5 = _write_h5(tmp_path, _synthetic_result(nodes=21))
    rc = main([str(h5), "--reference", SJ, "-o", str(tmp_path / "r"), "--no-figures", *extra])
    assert rc == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "r" / "validation.csv").exists()


def test_validate_command_bad_reference_files(tmp_path, capsys):
    from iid_pin.validation.command import main

    h5 = _write_h5(tmp_path, _synthetic_result(nodes=21))
    nan = tmp_path / "nan.csv"
    nan.write_text("time,Fz\n0,700\n0.001,\n0.002,700\n")
    assert main([str(h5), "--reference", str(nan), "--no-figures", "-o", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "nan.csv" in err and "[Fz]" in err
    assert main([str(h5), "--reference", str(tmp_path / "missing.txt")]) == 2
    assert "missing.txt" in capsys.readouterr().err
    wrong = tmp_path / "wrong.csv"
    wrong.write_text("time,Fx,Fy\n" + "\n".join(f"{k / 1000},1,2" for k in range(50)))
    assert main([str(h5), "--reference", str(wrong), "--no-figures", "-o", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "wrong.csv" in err and "vertical force column" in err and "Fx" in err
    plain = tmp_path / "plain.txt"
    plain.write_text("\n".join(["700"] * 50))
    assert main([str(h5), "--reference", str(plain)]) == 2
    assert "--rate" in capsys.readouterr().err


def test_iid_pin_cli_has_validate(tmp_path, capsys):
    h5 = _write_h5(tmp_path, _synthetic_result(nodes=41))
    rc = cli_main(["validate", str(h5), "--reference", SJ, "--quantity", "com_velocity,grf", "--no-figures",
                   "-o", str(tmp_path / "r")])
    assert rc == 0
    rows = list(csv.DictReader((tmp_path / "r" / "validation.csv").open()))
    assert [r["quantity"] for r in rows] == ["com_velocity", "grf"]


def test_mass_from_the_model_leaves_out_the_environment_bodies(tmp_path, root):
    """A result without subject or summary mass weighs its URDF's person, not the crank and pedals."""
    from types import SimpleNamespace

    import pinocchio as pin

    from iid_pin.validation.quantities import result_mass

    text = (root / "urdf" / "cyclist.urdf").read_text()
    # the bundled crank is massless: give it 2 kg (each bundled pedal weighs 0.124 kg)
    for link, mass in (("crank_arms", 2.0),):
        text = text.replace(f'<link name="{link}"/>', f'<link name="{link}"><inertial><mass value="{mass}"/>'
                            '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>')
    urdf = tmp_path / "cyclist.urdf"
    urdf.write_text(text)
    total = sum(inertia.mass for inertia in pin.buildModelFromUrdf(str(urdf)).inertias)
    stored = (root / "problems" / "pedaling.toml").read_text()
    def bare(problem_text):
        return SimpleNamespace(summary=Summary(), provenance=Provenance(model_path=str(urdf), problem_text=problem_text))

    assert result_mass(bare(stored)) == pytest.approx(total - 2.0 - 2 * 0.124, rel=1e-12)
    assert result_mass(bare("")) == pytest.approx(total, rel=1e-12)
