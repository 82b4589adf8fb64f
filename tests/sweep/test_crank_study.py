"""The crank-rotation study through `iid-pin sweep` (issue 12 item 1): generic `set` conditions (the start
points), no [criteria] (the base problem's objective), one HDF5 per start point, resume, the summary with the
crank report's numbers, the figures, and bad input. A mini sweep on a coarse mesh: start points A and C."""

import io
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

from iid_pin.cli import main
from iid_pin.io.hdf5 import read_result
from iid_pin.sweep.study import BaseCriterion, make_cases, read_study

from tests.paths import ROOT

PROBLEM = ROOT / "problems" / "crank_rotation.toml"
INTERVALS = "10"
STARTS = {"A": 0.0, "C": 180.0}
CONDITIONS = "".join(f'\n[conditions.{s}]\nset = ["constraint.crank_rotation.start={s}"]\n' for s in STARTS)


def study_text(conditions=CONDITIONS, extra=""):
    return (f'[study]\nname = "crank_mini"\nproblem = "{PROBLEM}"\n\n[sweep]\nworkers = 0\n'
            f'set = ["solver.compile=false"]\n{extra}{conditions}')


def write_study(folder: Path, **kwargs) -> Path:
    path = folder / "study.toml"
    path.write_text(study_text(**kwargs))
    return path


def run_cli(*args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(["sweep", *map(str, args)])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """The mini sweep, in this process."""
    folder = tmp_path_factory.mktemp("crank_sweep")
    study = write_study(folder)
    out = folder / "results"
    code, printed, errors = run_cli(study, "-o", out, "--intervals", INTERVALS)
    return code, printed, errors, out, study


def _rows(path: Path) -> list:
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    return [dict(zip(header, line.split(","))) for line in lines[1:]]


def test_bundled_study_has_the_four_start_points():
    study = read_study(ROOT / "problems" / "crank_rotation_study.toml")
    assert [c.name for c in study.conditions] == ["A", "B", "C", "D"] and study.kind == "set"
    assert study.criteria == [BaseCriterion()] and study.objective_index is None
    cases = make_cases(study)
    assert [c.name for c in cases] == ["A_base", "B_base", "C_base", "D_base"]
    starts = [next(g for g in c.spec.goals if g.term == "crank_rotation").params["start"] for c in cases]
    assert starts == ["A", "B", "C", "D"]
    costs = [g.term for g in cases[0].spec.goals if g.mode == "cost"]
    assert costs == ["metabolic_energy", "muscle_effort", "force_rate_energy"]   # the base objective, unchanged
    assert cases[0].spec.text != cases[1].spec.text and len({c.sha256 for c in cases}) == 4


@pytest.mark.slow
def test_sweep_writes_one_file_per_start_point_at_its_angle(swept):
    code, printed, errors, out, _ = swept
    assert code == 0, errors
    assert "2 cases (2 conditions x 1 criteria)" in printed
    for start, angle in STARTS.items():
        result = read_result(out / f"{start}_base.h5")
        assert result.converged and result.provenance.case["condition"] == start and result.provenance.case["criterion"] == "base"
        assert result.outputs.values["crank_angle"][0] == pytest.approx(angle, abs=1e-6)        # θ(0), deg
        assert result.outputs.values["crank_angle"][-1] == pytest.approx(angle - 100.0, abs=1e-6)   # 100° clockwise
        assert result.summary.values["start_angle"] == pytest.approx(angle, abs=1e-6)
    assert sorted(p.name for p in out.iterdir()) == ["A_base.h5", "C_base.h5", "figures", "summary.csv",
                                                      "summary.md"]
    for name in ("crank_base.png", "activity_base.png"):
        assert (out / "figures" / name).stat().st_size > 10_000


@pytest.mark.slow
def test_summary_holds_the_crank_report_numbers(swept):
    *_, out, _ = swept
    rows = _rows(out / "summary.csv")
    assert [r["case"] for r in rows] == ["A_base", "C_base"]
    assert rows[1]["set"] == "constraint.crank_rotation.start=C" and rows[1]["criterion"] == "base"
    assert "set_cadence [rpm]" not in rows[0]
    for row in rows:
        result = read_result(out / row["file"])
        for key, unit in (("start_angle", "deg"), ("peak_hand_force_normal", "N"), ("metabolic_energy", "J"),
                          ("peak_crank_velocity", "deg/s"), ("crank_angle_travelled", "deg")):
            assert float(row[f"{key} [{unit}]"]) == pytest.approx(result.summary.values[key], rel=1e-5, abs=1e-9)
    markdown = (out / "summary.md").read_text()
    assert "| metabolic_energy (J) |" in markdown and "| peak_hand_force_normal (N) |" in markdown
    c = read_result(out / "C_base.h5").summary.values
    assert f"| C_base | base | Solve_Succeeded | {c['start_angle']:.1f} |" in markdown
    assert "peak crank moment" not in markdown                       # no pedaling findings


@pytest.mark.slow
def test_a_rerun_skips_the_matching_files_and_solves_the_missing_one(swept):
    *_, out, study = swept
    kept = (out / "A_base.h5").stat().st_mtime_ns
    (out / "C_base.h5").unlink()
    code, printed, errors = run_cli(study, "-o", out, "--intervals", INTERVALS, "--no-figures")
    assert code == 0, errors
    assert "1 already in" in printed and "1 to solve in this process" in printed
    assert (out / "A_base.h5").stat().st_mtime_ns == kept
    assert read_result(out / "C_base.h5").outputs.values["crank_angle"][0] == pytest.approx(180.0, abs=1e-6)
    code, printed, _ = run_cli(study, "-o", out, "--intervals", INTERVALS, "--no-figures")
    assert code == 0 and "0 to solve" in printed and (out / "A_base.h5").stat().st_mtime_ns == kept


@pytest.mark.parametrize("conditions, key, message", [
    ('[conditions.X]\nset = ["constraint.crank_rotation.start=B"]\ncadence = 80.0\n', "conditions.X.set",
     "either a set of overrides or cadence/power/grade, not both (here also cadence)"),
    ('[conditions.X]\nset = ["constraint.crank_rotation.start"]\n', "conditions.X.set",
     "'constraint.crank_rotation.start' is not KEY=VALUE"),
    ('[conditions.X]\nset = ["=B"]\n', "conditions.X.set", "'=B' is not KEY=VALUE"),
    ('[conditions.X]\nset = []\n', "conditions.X.set", "empty"),
    ('[conditions.X]\nset = ["constraint.crank_rotation.strt=B"]\n', "conditions.X.set",
     "[constraint[1].strt] unknown key (did you mean 'start'?)"),
    ('[conditions.X]\nset = ["nosuch.key=1"]\n', "conditions.X.set", "[nosuch] unknown key"),
    ('[conditions.X]\nset = ["constraint.crank_rotation.start=B"]\n[conditions.Y]\ncadence = 80.0\npower = 200.0\n',
     "conditions", "mixes cadence/power conditions with set conditions (X)"),
])
def test_bad_set_condition_exits_2_naming_the_study_file_and_key(tmp_path, conditions, key, message):
    code, _, errors = run_cli(write_study(tmp_path, conditions=conditions), "-o", tmp_path / "out")
    assert code == 2 and f"{tmp_path / 'study.toml'}: [{key}]" in errors and message in errors, errors
    assert not (tmp_path / "out").exists()
