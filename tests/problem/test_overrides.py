"""``--set table.key=value``: overrides change the loaded problem, and the text of record is the effective problem."""

import math
import tomllib
from pathlib import Path

import pytest

from iid_pin.cli import main
from iid_pin.base.errors import UserError
from iid_pin.problem.overrides import apply_overrides
from iid_pin.problem.spec import load_problem
from iid_pin.problem.toml_writer import dumps

from tests.paths import ROOT

SVJ = ROOT / "problems" / "svj.toml"


def _svj() -> dict:
    return tomllib.loads(SVJ.read_text())


@pytest.mark.parametrize("name", ["svj.toml", "svja.toml"])
def test_bundled_problems_round_trip(name):
    data = tomllib.loads((ROOT / "problems" / name).read_text())
    assert tomllib.loads(dumps(data)) == data


@pytest.mark.parametrize("data", [
    {"s": 'say "hi" \\ back\\slash', "u": "ünïcødé ∫ 🦘", "nl": "one\ntwo\r\n\ttab", "ctl": "\x00\x1f\x7f"},
    {"a.b": 1, "with space": {"x": "y"}, "": 2, "é": {"q": [1, 2]}, "'\"": True},
    {"empty": {}, "nested": {"empty": {}, "deeper": {"empty": {}}}, "list": []},
    {"objective": [{"term": "a", "sub": [{"k": 1}, {"k": 2, "more": [{"z": "w"}]}]}, {"term": "b", "t": {"s": "x"}}]},
    {"t": {"nums": {"knee": -90.0, "n": 3}, "mixed": {"a": 1, "b": "x"}}, "only_tables": {"a": {"b": {"c": 1}}}},
    {"f": [0.1, -0.0, 1e-300, 1.5e300, 12345678901234.5, math.inf, -math.inf], "i": [0, -7, 2**62], "b": [True, False]},
    {"ll": [[1, 2], ["a", [3.0]], [{"inline": {"deep": "x"}}]], "mixed": [1, {"a": 1}]},
])
def test_round_trip_tricky_values(data):
    assert tomllib.loads(dumps(data)) == data


def test_nan_is_written_as_toml_nan():
    back = tomllib.loads(dumps({"t": {"x": math.nan}, "y": [math.nan]}))
    assert math.isnan(back["t"]["x"]) and math.isnan(back["y"][0])


def test_small_number_tables_are_inline_and_sections_are_headers():
    text = dumps(_svj())
    assert "posture_deg = { root_pitch = 0.0," in text
    assert "[forces.foot]\n" in text and text.count("[[objective]]") == 4 and "[forces]" not in text


def test_overrides_change_the_spec():
    spec = load_problem(SVJ, overrides=["transcription.intervals=12", "forces.foot.friction=0.6",
                                        "objective.jump_height.weight=2.0", "objective.1.weight=0.01",
                                        "transcription.method=bspline"])
    assert (spec.intervals, spec.method) == (12, "bspline")
    foot = next(e for e in spec.elements if e.name == "foot")
    assert foot.settings["friction"] == pytest.approx(0.6)
    weights = {g.name: g.weight for g in spec.goals}
    assert weights["jump_height"] == 2.0 and weights["muscle_effort"] == 0.01
    assert weights["duration"] == 0.05             # untouched


def test_effective_text_is_the_modified_problem():
    overrides = ["transcription.intervals=12", 'study.description="a b"']
    spec = load_problem(SVJ, overrides=overrides)
    first, _, _ = spec.text.partition("\n")
    assert first == f"# effective problem: {SVJ} with --set transcription.intervals=12, --set study.description=\"a b\""
    expected = _svj()
    expected["transcription"]["intervals"] = 12
    expected["study"]["description"] = "a b"
    assert tomllib.loads(spec.text) == expected


def test_without_overrides_text_is_the_file():
    assert load_problem(SVJ).text == SVJ.read_text()


def test_apply_overrides_copies_and_creates_missing_tables():
    data = _svj()
    out = apply_overrides(data, ["subject.mass=70", "initial.posture_deg.knee_angle=-80",
                                 'objective.1={ term = "duration" }'])
    assert out["subject"] == {"mass": 70} and out["initial"]["posture_deg"]["knee_angle"] == -80
    assert out["objective"][1] == {"term": "duration"}
    assert data == _svj()                           # the input is not modified


def test_value_parsing():
    out = apply_overrides({"t": {}}, ["t.word=bspline", "t.quoted='x=y'", "t.list=[1, 2]", "t.flag=true",
                                      "t.int=3", "t.float=3.0", "t.eq=\"a=b\""])
    assert out["t"] == {"word": "bspline", "quoted": "x=y", "list": [1, 2], "flag": True, "int": 3,
                        "float": 3.0, "eq": "a=b"}
    assert isinstance(out["t"]["int"], int) and isinstance(out["t"]["float"], float)


def test_name_lookup_prefers_name_over_term():
    data = {"objective": [{"term": "duration", "name": "slow"}, {"term": "slow"}, {"term": "duration"}]}
    out = apply_overrides(data, ["objective.duration.weight=2"])
    assert "weight" not in out["objective"][0] and out["objective"][2]["weight"] == 2
    with pytest.raises(UserError, match=r"2 objective entries are named 'slow'"):
        apply_overrides(data, ["objective.slow.weight=2"])


def test_unknown_key_from_override_names_key_and_set():
    with pytest.raises(UserError) as err:
        load_problem(SVJ, overrides=["transcription.intervls=5"])
    message = str(err.value)
    assert err.value.key == "transcription.intervls"
    assert "did you mean 'intervals'" in message and "set by --set transcription.intervls=5" in message


@pytest.mark.parametrize("override,key", [
    ("objective.jump_height.wieght=2", "objective[0].wieght"),
    ("objective.1.weight=\"heavy\"", "objective[1].weight"),
    ("subjct.mass=70", "subjct"),
    ("model.fixed_joints={ root_x = \"a\" }", "model.fixed_joints.root_x"),
])
def test_bad_value_from_override_says_set(override, key):
    with pytest.raises(UserError) as err:
        load_problem(SVJ, overrides=[override])
    assert err.value.key == key and f"(set by --set {override})" in str(err.value)


def test_errors_not_caused_by_an_override_are_not_blamed(tmp_path):
    text = SVJ.read_text().replace('"../urdf/svj.urdf"', f'"{ROOT / "urdf" / "svj.urdf"}"')
    path = tmp_path / "bad.toml"
    path.write_text(text.replace("friction = 0.8", "friction = nan"))
    with pytest.raises(UserError) as err:
        load_problem(path, overrides=["transcription.intervals=12", "forces.foot.heel=\"heel\""])
    assert err.value.key == "forces.foot.friction" and "set by" not in str(err.value)
    with pytest.raises(UserError) as err:
        load_problem(SVJ, method="simpson", overrides=["transcription.intervals=12"])
    assert "set by" not in str(err.value)


@pytest.mark.parametrize("override,words", [
    ("transcription.intervals", "expected KEY=VALUE"),
    ("=3", "empty key"),
    ("transcription..intervals=3", "empty key"),
    ("transcription.intervals.x=3", "is a number"),
    ("objective.9.weight=1", "4 entries"),
    ("objective.jump.weight=1", "no objective entry named 'jump'"),
    ("study.name=two words", "not TOML"),
    ("study.name=1\nx = 2", "not a single TOML value"),
    ("study.name=", "not TOML"),
])
def test_malformed_overrides(override, words):
    with pytest.raises(UserError) as err:
        load_problem(SVJ, overrides=[override])
    assert err.value.key == f"--set {override}" and words in str(err.value)


def test_cli_bad_set_exits_2_one_line_nothing_written(tmp_path, capsys):
    out = tmp_path / "sub" / "out.h5"
    code = main(["solve", str(SVJ), "-o", str(out), "-q", "--set", "transcription.intervals=12",
                 "--set", "transcription.intervls=5"])
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert "transcription.intervls" in err and "--set" in err
    assert not out.exists() and not out.parent.exists()


@pytest.mark.slow
def test_cli_passes_overrides_to_the_solve(monkeypatch, capsys, tmp_path):
    import iid_pin.solve.driver as solve

    seen = []

    def fake_solve(spec, out=None, stop=None):
        seen.append(spec)
        raise UserError("stopped before solving")

    monkeypatch.setattr(solve, "solve_problem", fake_solve)
    code = main(["solve", str(SVJ), "-o", str(tmp_path / "out.h5"), "-q",
                 "--set", "transcription.intervals=7", "--set", "objective.jump_height.weight=3"])
    assert code == 2 and "stopped before solving" in capsys.readouterr().err
    (spec,) = seen
    assert spec.intervals == 7 and spec.goals[0].weight == 3.0
    assert spec.text.startswith(f"# effective problem: {SVJ} with --set transcription.intervals=7, --set ")
