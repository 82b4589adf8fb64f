"""The pedaling study (issue 10): the uphill grade, the study file, `iid-pin sweep` on Dask (a worker killed
mid-case loses nothing, resume, a failed case, bad input), the figures and the validation by crank angle.
A mini sweep on a coarse mesh: condition UP (uphill) × {p = q = 2, max-max}."""

import io
import math
import os
import signal
import socket
import threading
import time
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from distributed import Client, LocalCluster

from iid_pin.cli import main
from iid_pin.base.errors import UserError
from iid_pin.io.hdf5 import read_result, write_result
from iid_pin.model.environment import graded_gravity
from iid_pin.problem.spec import load_problem
from iid_pin.sweep.run import plan
from iid_pin.sweep.study import Criterion, chain_order, make_cases, read_study
from iid_pin.tasks.pedaling.validation import CrankCurves, Prediction, crank_report
from iid_pin.tasks.pedaling.figures import plot_criteria

from tests.paths import ROOT

PROBLEM = ROOT / "problems" / "pedaling.toml"
INTERVALS = "8"
CONDITIONS = """
[conditions.UP]
cadence = 82.2
power = 246.5
grade = 0.048

[conditions.LP]
cadence = 94.7
power = 239.5
"""


def study_text(criteria="p = [2]\nq = [2]\nmax_max = true", conditions=CONDITIONS, sweep="", problem=PROBLEM):
    return (f'[study]\nname = "mini"\nproblem = "{problem}"\n\n[sweep]\nset = ["solver.compile=false"]\n{sweep}\n'
            f"[criteria]\n{criteria}\n{conditions}")


def write_study(folder: Path, **kwargs) -> Path:
    path = folder / "study.toml"
    path.write_text(study_text(**kwargs))
    return path


def run_cli(*args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(["sweep", *map(str, args)])
    return code, out.getvalue(), err.getvalue()


def _kill_a_busy_worker(address: str, killed: dict, done: threading.Event) -> None:
    """Kill (SIGKILL) the worker process that is solving the first case, once it has been at it a moment."""
    with Client(address, timeout=10, set_as_default=False) as client:
        pids = client.run(os.getpid)
        while not done.is_set():
            busy = {w: keys for w, keys in client.processing().items() if keys}
            if busy:
                time.sleep(0.5)
                busy = {w: keys for w, keys in client.processing().items() if keys}
                if busy:
                    worker, keys = next(iter(busy.items()))
                    os.kill(pids[worker], signal.SIGKILL)
                    killed.update(worker=worker, key=keys[0], pid=pids[worker])
                    return
            time.sleep(0.05)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """The mini sweep on a cluster of 2 worker processes, one of them killed while it solves the first case."""
    folder = tmp_path_factory.mktemp("sweep")
    study = write_study(folder)
    out = folder / "results"
    killed, done = {}, threading.Event()
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        killer = threading.Thread(target=_kill_a_busy_worker, args=(cluster.scheduler_address, killed, done))
        killer.start()
        try:
            code, printed, errors = run_cli(study, "-o", out, "--scheduler", cluster.scheduler_address,
                                            "--intervals", INTERVALS, "--conditions", "UP")
        finally:
            done.set()
            killer.join()
    return code, printed, errors, out, killed, study


# ---------------------------------------------------------------- the uphill grade
def test_graded_gravity_turns_backwards_by_the_grade():
    g = np.array([0.0, 0.0, -9.81])
    np.testing.assert_allclose(graded_gravity(g, 0.0), g)
    np.testing.assert_allclose(graded_gravity(g, 1.0), 9.81 * np.array([-1.0, 0.0, -1.0]) / math.sqrt(2))


@pytest.mark.slow
def test_uphill_case_solves_against_the_pitched_gravity(swept):
    """The UP case's gravity is pitched by atan(0.048) (backwards, |g| kept), and the joint torques re-check
    with Pinocchio's rnea under that gravity, not under level gravity."""
    *_, out, _, _ = swept
    result = read_result(out / "UP_p2q2.h5")
    g = result.provenance.gravity
    assert np.linalg.norm(g) == pytest.approx(9.81)
    assert g[0] < 0 and g[1] == 0 and g[0] / g[2] == pytest.approx(0.048)
    model = pin.buildModelFromUrdf(str(ROOT / "urdf" / "cyclist.urdf"))
    data = model.createData()
    states = list(zip(result.motion.q, result.motion.v, result.motion.a, result.forces.tau_total))
    level = [pin.rnea(model, data, q, v, a) - tau for q, v, a, tau in states]
    model.gravity = pin.Motion(g, np.zeros(3))
    pitched = [pin.rnea(model, data, q, v, a) - tau for q, v, a, tau in states]
    assert np.abs(pitched).max() < 1e-6 * 685
    assert np.abs(level).max() > 1.0          # N m: the grade matters to the legs' weight


def test_grade_is_read_strictly(tmp_path):
    with pytest.raises(UserError, match=r"\[model.grade\] must be <= 0.5, got 0.9"):
        load_problem(PROBLEM, overrides=["model.grade=0.9"])
    code, _, errors = run_cli(write_study(tmp_path, conditions="[conditions.Z]\ncadence = 80.0\npower = 200.0\n"
                                                              "grade = -0.6\n"), "-o", tmp_path / "out")
    assert code == 2 and "[conditions.Z.grade] must be >= -0.5, got -0.6" in errors


# ---------------------------------------------------------------- the study file
def test_bundled_study_has_the_seed_conditions_and_criteria():
    study = read_study(ROOT / "problems" / "pedaling_study.toml")
    table = {c.name: (c.cadence, c.power, c.grade) for c in study.conditions}
    assert table == {"LL": (87.8, 240.0, 0.0), "LP": (94.7, 239.5, 0.0), "LH": (101.9, 238.9, 0.0),
                     "UL": (74.9, 245.2, 0.048), "UP": (82.2, 246.5, 0.048), "UH": (87.7, 242.8, 0.048)}
    assert len(study.criteria) == 16 and Criterion(None, None) in study.criteria
    cases = make_cases(study)
    assert len(cases) == 96 and len({c.sha256 for c in cases}) == 96
    uh = next(c for c in cases if c.name == "UH_p3q4")
    assert uh.spec.grade == 0.048 and uh.spec.goals[0].params["p"] == 3 and uh.spec.goals[0].params["q"] == 4
    assert {p.name: p.value for p in uh.spec.parameters}["cadence"] == 87.7
    assert next(c for c in cases if c.name == "LL_maxmax").spec.goals[0].term == "max_max"


def test_warm_start_chain_changes_one_exponent_at_a_time():
    criteria = [Criterion(p, q) for p in (1, 2, 3) for q in (1, 2, 3, 4, 5)] + [Criterion(None, None)]
    order = chain_order(criteria)
    assert sorted(order, key=criteria.index) == criteria
    for a, b in zip(order[:-2], order[1:-1]):
        assert abs(a.p - b.p) + abs(a.q - b.q) == 1
    assert order[-2] == Criterion(3, 5) and order[-1].p is None


@pytest.mark.slow
def test_a_changed_problem_is_solved_again(swept, tmp_path):
    """plan() skips the files that match their case, not those of another mesh or model."""
    *_, out, _, study_file = swept
    study = read_study(study_file, conditions=["UP"], intervals=int(INTERVALS))
    done, todo = plan(study, make_cases(study), out)
    assert sorted(done) == ["UP_maxmax", "UP_p2q2"] and not todo
    other = read_study(study_file, conditions=["UP"], intervals=int(INTERVALS) + 1)
    done, todo = plan(other, make_cases(other), out)
    assert not done and [c.name for c in todo["UP"]] == ["UP_p2q2", "UP_maxmax"]


# ---------------------------------------------------------------- the sweep
@pytest.mark.slow
def test_sweep_survives_a_killed_worker(swept):
    code, printed, errors, out, killed, _ = swept
    assert killed, "no worker was busy to be killed"
    assert killed["key"].startswith("UP_p2q2")
    assert code == 0, errors
    for name in ("UP_p2q2", "UP_maxmax"):
        result = read_result(out / f"{name}.h5")
        assert result.converged and result.provenance.case["case"] == name and result.provenance.case["condition"] == "UP"
    assert read_result(out / "UP_maxmax.h5").provenance.notes == "sweep start: UP_p2q2"      # warm-started
    assert "2/2 done" in printed and "failed" in printed and "left" in printed
    assert sorted(p.name for p in out.iterdir()) == ["UP_maxmax.h5", "UP_p2q2.h5", "figures", "summary.csv",
                                                      "summary.md"]


@pytest.mark.slow
def test_summary_tables_hold_every_case_headline(swept):
    *_, out, _, _ = swept
    lines = (out / "summary.csv").read_text().splitlines()
    header = lines[0].split(",")
    rows = [dict(zip(header, line.split(","))) for line in lines[1:]]
    assert [r["case"] for r in rows] == ["UP_p2q2", "UP_maxmax"]
    result = read_result(out / "UP_p2q2.h5")
    assert float(rows[0]["peak_crank_moment [N m]"]) == pytest.approx(result.summary.values["peak_crank_moment"], rel=1e-5)
    assert float(rows[0]["pedal_angle_range [deg]"]) == pytest.approx(result.summary.values["pedal_angle_range"], rel=1e-5)
    assert rows[0]["converged"] == "1" and rows[1]["criterion"] == "maxmax" and rows[1]["start"] == "UP_p2q2"
    markdown = (out / "summary.md").read_text()
    assert "| UP_maxmax | maxmax | Solve_Succeeded |" in markdown and "UP: peak crank moment highest with" in markdown


@pytest.mark.slow
def test_an_interrupted_sweep_resumes(swept, tmp_path):
    """Only the case whose file is missing is solved again (here in this process); the other is kept."""
    *_, out, _, study_file = swept
    folder = tmp_path / "resumed"
    folder.mkdir()
    for name in ("UP_p2q2.h5", "UP_maxmax.h5"):
        (folder / name).write_bytes((out / name).read_bytes())
    (folder / "UP_maxmax.h5").unlink()
    kept = (folder / "UP_p2q2.h5").stat().st_mtime_ns
    code, printed, errors = run_cli(study_file, "-o", folder, "--workers", "0", "--intervals", INTERVALS,
                                    "--conditions", "UP", "--no-figures")
    assert code == 0, errors
    assert "1 already in" in printed and "1 to solve in this process" in printed
    assert (folder / "UP_p2q2.h5").stat().st_mtime_ns == kept
    assert read_result(folder / "UP_maxmax.h5").converged
    assert read_result(folder / "UP_maxmax.h5").provenance.notes == "sweep start: cold"      # its warm start was skipped
    code, printed, _ = run_cli(study_file, "-o", folder, "--intervals", INTERVALS, "--conditions", "UP",
                               "--no-figures")
    assert code == 0 and "0 to solve" in printed


@pytest.mark.slow
def test_a_failed_case_is_recorded_and_the_others_run(tmp_path):
    conditions = CONDITIONS + "\n[conditions.HARD]\ncadence = 94.7\npower = 4000.0\n"
    study = write_study(tmp_path, criteria="p = [2]\nq = [2]", conditions=conditions,
                        sweep='conditions = ["HARD", "LP"]\n')
    out = tmp_path / "out"
    code, printed, errors = run_cli(study, "-o", out, "--workers", "0", "--intervals", "6",
                                    "--set", "solver.max_iter=40", "--no-figures")
    assert code == 1, errors
    hard, lp = read_result(out / "HARD_p2q2.h5"), read_result(out / "LP_p2q2.h5")
    assert not hard.converged and lp.converged
    rows = (out / "summary.csv").read_text().splitlines()[1:]
    assert rows[0].startswith(f"HARD_p2q2,HARD,p2q2,2,2,94.7,4000,0,solved,0,{hard.status},")
    assert "1 failed" in printed and f"not converged: HARD_p2q2 ({hard.status})" in printed


# ---------------------------------------------------------------- bad input
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("kwargs, args, message", [
    ({}, ["--conditions", "UP", "XX"], "[--conditions] unknown condition 'XX'"),
    ({"sweep": 'conditions = ["LP", "UPP"]\n'}, [], "[sweep.conditions] unknown condition 'UPP' (did you mean 'UP'?)"),
    ({"conditions": "[conditions.Z]\ncadence = 0.0\npower = 200.0\n"}, [], "[conditions.Z.cadence] must be > 0 rpm"),
    ({"conditions": "[conditions.Z]\ncadence = -80\npower = 200.0\n"}, [], "[conditions.Z.cadence] must be > 0 rpm"),
    ({"criteria": "p = [0, 2]\nq = [2]"}, [], "[criteria.p] p = 0 is outside its range 1..5"),
    ({"criteria": "p = [2]\nq = [1, 6]"}, [], "[criteria.q] q = 6 is outside its range 1..5"),
    ({"criteria": "p = [2.5]\nq = [1]"}, [], "[criteria.p] must be integers"),
    ({"problem": ROOT / "problems" / "no_such.toml"}, [], "[study.problem] the base problem file does not exist"),
])
def test_bad_study_input_exits_2_and_writes_nothing(tmp_path, kwargs, args, message):
    code, _, errors = run_cli(write_study(tmp_path, **kwargs), "-o", tmp_path / "out", *args)
    assert code == 2 and message in errors, errors
    assert str(tmp_path / "study.toml") in errors or "--conditions" in message
    assert not (tmp_path / "out").exists()


def test_unreachable_scheduler_exits_2_and_writes_nothing(tmp_path):
    address = f"tcp://127.0.0.1:{_free_port()}"
    code, _, errors = run_cli(write_study(tmp_path), "-o", tmp_path / "out", "--scheduler", address,
                              "--connect-timeout", "1", "--conditions", "LP")
    assert code == 2 and f"[--scheduler] cannot reach a Dask scheduler at '{address}' within 1 s" in errors
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------- figures
@pytest.mark.slow
def test_plot_writes_the_pedaling_figures_and_the_sweep_the_comparisons(swept, tmp_path):
    *_, out, _, _ = swept
    with redirect_stdout(io.StringIO()):
        assert main(["plot", str(out / "UP_p2q2.h5"), "-o", str(tmp_path)]) == 0
    for name in ("pedaling.png", "activity_revolution.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    assert (out / "figures" / "UP_criteria.png").stat().st_size > 10_000


@pytest.mark.slow
def test_criteria_figure_has_a_panel_per_p_with_the_q_curves_and_max_max(swept):
    *_, out, _, _ = swept
    r = read_result(out / "UP_p2q2.h5")
    m = read_result(out / "UP_maxmax.h5")
    fig = plot_criteria([(1, 1, r), (1, 3, r), (2, 2, r), (None, None, m)], "UP")
    axes = fig.axes
    assert [ax.get_title() for ax in axes[:2]] == ["p = 1", "p = 2"] and len(axes) == 4
    assert [line.get_label() for line in axes[0].get_lines()] == ["q = 1", "q = 3", "max-max"]
    np.testing.assert_allclose(axes[1].get_lines()[-1].get_ydata(), m.outputs.values["crank_moment"])


# ---------------------------------------------------------------- validation by crank angle
def _curves(source, angle, **values):
    return CrankCurves(source, np.asarray(angle, float), {k: np.asarray(v, float) for k, v in values.items()})


def test_crank_metrics_of_a_phase_shift_and_a_scale_averaged_over_conditions():
    """Sinusoids: measured sin θ, predicted sin(θ + 30°) (P = 1/6, M = 0) in condition A and 1.5 sin θ (M = 0.5,
    P = 0) in B; the criterion's row is their mean."""
    theta = np.arange(0.0, 360.0, 5.0)
    m = np.sin(np.radians(theta))
    ref = _curves("ref.csv", theta, crank_moment=m)
    predictions = [Prediction("p2q2", "A", _curves("a.h5", theta, crank_moment=np.sin(np.radians(theta + 30)))),
                   Prediction("p2q2", "B", _curves("b.h5", theta, crank_moment=1.5 * m))]
    (row,), notes = crank_report(predictions, {None: ref})
    assert not notes and row.conditions == ["A", "B"]
    a, b = row.per_condition["A"], row.per_condition["B"]
    assert a["P"] == pytest.approx(1 / 6, abs=2e-3) and a["M"] == pytest.approx(0.0, abs=2e-3)
    assert b["M"] == pytest.approx(0.5, abs=1e-3) and b["P"] == pytest.approx(0.0, abs=1e-6)
    assert b["r2"] == pytest.approx(1.0) and b["NRMSE"] == pytest.approx(0.5 * math.sqrt(0.5) / 2.0, rel=2e-3)
    assert row.metrics["M"] == pytest.approx((a["M"] + b["M"]) / 2) and row.metrics["C"] == pytest.approx(
        (a["C"] + b["C"]) / 2)


@pytest.mark.slow
def test_validate_a_sweep_against_references_by_crank_angle(swept, tmp_path):
    """Condition UP's reference is its p2q2 prediction itself (listed 360° on, backwards), condition B's the
    same curves with the crank moment divided by 1.25: p2q2's mean M is (0 + 0.25)/2, P = 0, r² = 1."""
    *_, out, _, _ = swept
    folder = tmp_path / "results"
    folder.mkdir()
    r = read_result(out / "UP_p2q2.h5")
    write_result(folder / "UP_p2q2.h5", r)
    write_result(folder / "B_p2q2.h5", replace(r, provenance=replace(r.provenance, case={**r.provenance.case, "condition": "B", "case": "B_p2q2"})))
    write_result(folder / "UP_maxmax.h5", read_result(out / "UP_maxmax.h5"))
    angle, moment, pedal = r.outputs.values["crank_angle"], r.outputs.values["crank_moment"], r.outputs.values["pedal_angle"][:, 0]
    for name, scale in (("up.csv", 1.0), ("b.csv", 1.25)):
        rows = [f"{a + 360:.12g},{c / scale:.12g},{p:.12g}" for a, c, p in zip(angle, moment, pedal)][::-1]
        (tmp_path / name).write_text("crank_angle_deg,crank_moment,pedal_angle\n" + "\n".join(rows) + "\n")
    printed = io.StringIO()
    with redirect_stdout(printed):
        code = main(["validate", str(folder), "--reference", f"UP={tmp_path / 'up.csv'}", f"B={tmp_path / 'b.csv'}",
                     "-o", str(tmp_path / "report")])
    assert code == 0
    lines = (tmp_path / "report" / "validation.csv").read_text().splitlines()
    header = lines[0].split(",")
    table = {(d["criterion"], d["quantity"]): d for d in (dict(zip(header, line.split(","))) for line in lines[1:])}
    moment_row = table[("p2q2", "crank_moment")]
    assert float(moment_row["M"]) == pytest.approx(0.125, abs=1e-5) and float(moment_row["P"]) < 1e-5
    assert float(moment_row["r2"]) == pytest.approx(1.0) and moment_row["n_conditions"] == "2"
    pedal_row = table[("p2q2", "pedal_angle")]
    assert all(abs(float(pedal_row[k])) < 1e-6 for k in ("NRMSE", "M", "P", "C"))
    assert table[("maxmax", "crank_moment")]["conditions"] == "UP"
    assert float(table[("maxmax", "crank_moment")]["C"]) > 0.01        # another criterion, another curve
    assert "## Crank moment (N m)" in (tmp_path / "report" / "validation.md").read_text()


@pytest.mark.slow
def test_crank_reference_must_cover_the_revolution(tmp_path, swept):
    *_, out, _, _ = swept
    (tmp_path / "half.csv").write_text("crank_angle,crank_moment\n" + "\n".join(f"{a},{a}" for a in range(0, 181, 10)))
    err = io.StringIO()
    with redirect_stderr(err), redirect_stdout(io.StringIO()):
        code = main(["validate", str(out / "UP_p2q2.h5"), "--reference", str(tmp_path / "half.csv")])
    assert code == 2 and "does not cover one revolution: no sample between 180 and 0 deg" in err.getvalue()
    with pytest.raises(UserError, match="has no crank-angle column"):
        (tmp_path / "x.csv").write_text("angle,crank_moment\n0,1\n90,2\n")
        from iid_pin.tasks.pedaling.validation import read_crank_reference

        read_crank_reference(tmp_path / "x.csv")
