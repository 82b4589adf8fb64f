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
