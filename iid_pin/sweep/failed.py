"""A sweep's record of a case that ended without a result file (its solve raised, its worker kept dying, it
timed out, its file could not be written): ``DIR/<case>.failed.json``, written atomically by the driver, so
that a rerun knows the case was run and how it ended (it is solved again only with ``--retry-failed``).

The record holds the case's problem SHA-256 and model SHA-256: a record of another problem does not count.
Writing the case's HDF5 removes its record."""

import contextlib
import json
from pathlib import Path

from iid_pin.base.atomic import write_text_atomic

SUFFIX = ".failed.json"
FIELDS = ("case", "problem_sha256", "model_sha256", "ran", "status", "iterations", "wall_time", "start")


def failed_path(out_dir: Path, name: str) -> Path:
    return Path(out_dir) / f"{name}{SUFFIX}"


def write_failed(path: Path, **fields) -> Path:
    """Write the record (the keys of ``FIELDS``; a NaN wall time is stored as null)."""
    data = {k: fields[k] for k in FIELDS}
    if data["wall_time"] != data["wall_time"]:
        data["wall_time"] = None
    return write_text_atomic(Path(path), json.dumps(data, indent=1) + "\n")


def read_failed(path: Path) -> dict | None:
    """The record at ``path``, or None when there is none or it cannot be read (the case is then missing)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or any(k not in data for k in FIELDS):
        return None
    if data["wall_time"] is None:
        data["wall_time"] = float("nan")
    return data


def clear_failed(path: Path) -> None:
    """Remove the record (the case now has its HDF5)."""
    with contextlib.suppress(FileNotFoundError):
        Path(path).unlink()
