"""The mutation fuzzer (iid_pin/studies/fuzz.py): a seeded sample of mutants of every bundled file, in this
process, ends in no traceback and every rejection names its file and key; and the mutants that found defects."""

import math
import tomllib

import pytest

from iid_pin.studies import fuzz

FILES = fuzz.bundled_files()


def test_mutants_are_seeded_and_cover_the_kinds():
    source = fuzz.PROBLEMS / "pedaling.toml"
    _, first = fuzz.plan_file(source, 200, seed=3)
    _, again = fuzz.plan_file(source, 200, seed=3)
    _, other = fuzz.plan_file(source, 200, seed=4)
    assert len(first) == 200 and first == again and first != other
    every = fuzz.mutations(tomllib.loads(source.read_text()), __import__("random").Random(0))
    kinds = {m.kind for m in every}
    assert {"removed", "renamed", "retype", "nan", "inf", "huge", "negative", "zero", "unknown table",
            "swapped bounds", "empty array", "wrong length"} <= kinds


def test_a_mutant_changes_only_its_key(tmp_path):
    source = fuzz.PROBLEMS / "pedaling.toml"
    data = tomllib.loads(source.read_text())
    mutation = fuzz.Mutation("nan", ("duration", "max"), math.nan)
    changed = fuzz.apply(fuzz.localize(data, source, mutation), mutation)
    assert math.isnan(changed["duration"]["max"]) and data["duration"]["max"] == 1.5
    assert changed["model"]["urdf"] == str((source.parent / data["model"]["urdf"]).resolve())
    renamed = fuzz.apply(data, fuzz.Mutation("renamed", ("duration", "max"), rename="mxa"))
    assert list(renamed["duration"]) == ["guess", "min", "mxa"]


def test_classify_sees_tracebacks_partial_files_and_unnamed_keys(tmp_path):
    mutant = tmp_path / "x.toml"
    mutant.write_text("")
    m = fuzz.Mutation("zero", ("duration", "max"), 0.0)
    trace = fuzz.classify(fuzz.Outcome("x", 0, m, 1, "Traceback (most recent call last):\n  ...", []), mutant)
    assert trace.category == "traceback"
    assert fuzz.classify(fuzz.Outcome("x", 0, m, None, "timeout", []), mutant).category == "traceback"
    assert fuzz.classify(fuzz.Outcome("x", 0, m, 2, "", ["x.h5"]), mutant).category == "partial"
    named = fuzz.classify(fuzz.Outcome("x", 0, m, 2, f"iid-pin: error: {mutant}: [duration.max] bad", []), mutant)
    assert named.category == "rejected" and not named.why
    unnamed = fuzz.classify(fuzz.Outcome("x", 0, m, 2, f"iid-pin: error: {mutant}: [model] bad", []), mutant)
    assert unnamed.why == "the message does not name the key"
    (tmp_path / "half.h5").write_bytes(b"\x89HDF")
    assert fuzz.leftovers(tmp_path, mutant) == ["half.h5"]


@pytest.mark.parametrize("source", FILES, ids=[p.stem for p in FILES])
def test_sample_of_mutants_loads_cleanly(source, tmp_path):
    """A handful of seeded mutants per file, read as the CLI reads them: no traceback, rejections name the key."""
    for mutant in fuzz.write_mutants([source], 6, seed=2024, workdir=tmp_path):
        outcome = fuzz.run_here(mutant)
        assert outcome.category in ("accepted", "rejected") and not outcome.why, \
            f"{mutant.mutation.describe()}: {outcome.category} {outcome.why}\n{outcome.stderr}"


def _mutant(tmp_path, stem: str, mutation: fuzz.Mutation, mode: str = "load") -> fuzz.Outcome:
    source = fuzz.PROBLEMS / f"{stem}.toml"
    mutant = fuzz.write_mutant(source, tomllib.loads(source.read_text()), mutation, tmp_path / "m")
    return fuzz.run_here(mutant, mode)


@pytest.mark.parametrize("value", [[1.0, 2.0], {"fuzz": 1.0}])
def test_a_goal_parameter_of_the_wrong_type_is_rejected_by_the_reader(tmp_path, value):
    """Found by the fuzzer (pedaling#38, #137): a list as one_revolution's cadence was a TypeError in the build."""
    outcome = _mutant(tmp_path, "pedaling", fuzz.Mutation("retype", ("constraint", 0, "cadence"), value))
    assert outcome.category == "rejected" and not outcome.why
    assert "[constraint[0].cadence] must be a string" in outcome.stderr


def test_a_nan_fourier_coefficient_guess_is_rejected(tmp_path):
    """Found by the fuzzer (pedaling#188): A = [.., nan] passed the bound check and ended in a LinAlgError."""
    outcome = _mutant(tmp_path, "pedaling", fuzz.Mutation("nan", ("coordinates", "pedal_angle_r", "A", 2), math.nan))
    assert outcome.category == "rejected" and "[coordinates.pedal_angle_r.A]" in outcome.stderr


def test_an_element_named_by_a_list_is_rejected(tmp_path):
    """Found by the fuzzer (svj#136): takeoff's contact = [1.0, 2.0] was a TypeError (unhashable) in the build."""
    outcome = _mutant(tmp_path, "svj", fuzz.Mutation("retype", ("constraint", 3, "contact"), [1.0, 2.0]), "build")
    assert outcome.category == "rejected" and not outcome.why, outcome.stderr
    assert "[constraint[3]]" in outcome.stderr and "by its name" in outcome.stderr
