"""Bad problem files give one clear message naming the file and the key, exit code 2, nothing written."""

from pathlib import Path

import pytest

from iid_pin.cli import main
from iid_pin.base.errors import UserError
from iid_pin.problem.spec import load_problem

from tests.paths import ROOT

SVJ = ROOT / "problems" / "svj.toml"


def _variant(tmp_path, old: str, new: str) -> Path:
    """A copy of svj.toml (model path made absolute) with one textual change."""
    text = SVJ.read_text().replace('"../urdf/svj.urdf"', f'"{ROOT / "urdf" / "svj.urdf"}"')
    assert old in text, old
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    return path


def test_bundled_problems_load():
    spec = load_problem(SVJ)
    assert spec.method == "hermite_simpson" and spec.intervals == 50
    assert spec.initial_posture["knee_angle"] == pytest.approx(-1.5707963, rel=1e-6)
    over = load_problem(SVJ, intervals=12, method="bspline")
    assert (over.intervals, over.method) == (12, "bspline")


@pytest.mark.parametrize("old,new,key,words", [
    ("intervals = 50", "intervls = 50", "transcription.intervls", "did you mean 'intervals'"),
    ('method = "hermite_simpson"', 'method = "simpson"', "transcription.method", "unknown value"),
    ('term = "jump_height"', 'term = "jump_hieght"', "objective[0].term", "did you mean 'jump_height'"),
    ("guess = 0.5", 'guess = "half"', "duration.guess", "must be a number"),
    ("min = 0.15", "min = 3.0", "duration.min", "min (3.0) > max"),
    ("friction = 0.8", "friction = nan", "forces.foot.friction", "finite"),
    ("[study]", "[studdy]", "studdy", "unknown key"),
    ("order = 4", "order = 4\nrefine_after = 1.2", "transcription.refine_after", "0.95"),
])
def test_bad_keys_and_values_name_file_and_key(tmp_path, old, new, key, words):
    path = _variant(tmp_path, old, new)
    with pytest.raises(UserError) as err:
        load_problem(path)
    message = str(err.value)
    assert str(path) in message and f"[{key}]" in message and words in message


def test_missing_model_file(tmp_path):
    path = _variant(tmp_path, "svj.urdf", "nope.urdf")
    with pytest.raises(UserError, match=r"model\.urdf.*not found.*nope\.urdf"):
        load_problem(path)


def test_cli_bad_input_exit_2_no_traceback_nothing_written(tmp_path, capsys):
    path = _variant(tmp_path, "intervals = 50", "intervals = -3")
    out = tmp_path / "out.h5"
    code = main(["solve", str(path), "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in err and "transcription.intervals" in err
    assert not out.exists() and not list(tmp_path.glob("out.h5*"))


@pytest.mark.parametrize("old,new,key", [
    ("knee_angle = -90.0", "knee_angel = -90.0", "initial.posture_deg"),
    ('frame = "toe"', 'frame = "tow"', "forces.foot.frame"),
    ("root_z = 0.0", "root_zz = 0.0", "model.fixed_joints"),
    ('heel_rise_joint = "root_pitch"', 'heel_rise_joint = "root_pich"', "forces.foot.heel_rise_joint"),
    ('increasing = ["knee_angle"]', 'increasing = ["knee"]', "constraint[2]"),
])
def test_unknown_model_names_fail_before_solving(tmp_path, capsys, old, new, key):
    path = _variant(tmp_path, old, new)
    out = tmp_path / "out.h5"
    assert main(["solve", str(path), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert key in err and "Traceback" not in err
    assert not out.exists()
