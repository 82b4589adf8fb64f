"""Reading measured data: plain text/CSV columns, OpenSim .mot/.sto, C3D (optional ezc3d), our HDF5 results.

Every reader returns a :class:`Table` (time + named columns) except :func:`load_result`, which returns the
project's Result.  Bad input raises ``UserError`` naming the file and the column/field.
Named references bundled with the package (e.g. ``gidiel-machado/single-sj``) resolve through
:func:`resolve_reference`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError

TIME_NAMES = ("time", "t", "time_s", "time(s)", "time (s)", "seconds")


@dataclass
class Table:
    """Columns of a measurement file on one time base.

    ``in_degrees``: True/False from an OpenSim header (rotational columns in deg/rad), None if unknown.
    ``rate``: sampling rate in Hz when the file had none of its own time column (else None).
    """

    path: str
    time: np.ndarray
    columns: dict[str, np.ndarray]
    in_degrees: bool | None = None
    rate: float | None = None
    header: dict[str, str] = field(default_factory=dict)
    kind: str = "text"

    def column(self, name: str) -> np.ndarray:
        """The column called ``name`` (exact, then case-insensitive); UserError naming file and column."""
        if name in self.columns:
            return self.columns[name]
        for key, val in self.columns.items():
            if key.lower() == name.lower():
                return val
        raise UserError(f"has no column '{name}'; its columns are: {', '.join(self.columns) or '(none)'}",
                        file=self.path, key=name)


@dataclass(frozen=True)
class NamedReference:
    """A measurement shipped with iid_pin: file path, sampling rate and jump type."""

    name: str
    path: Path
    rate: float
    jump: str
    description: str


def named_references() -> dict[str, NamedReference]:
    """The bundled references, by name (see iid_pin/data/reference/*/README.md)."""
    base = Path(str(resources.files("iid_pin"))) / "data" / "reference" / "gidiel-machado"
    items = [
        ("gidiel-machado/single-sj", "Single-SJ-Fz.txt", "sj", "squat jump, one force plate, 1000 Hz"),
        ("gidiel-machado/dual-sj", "Dual-SJ-Fz.txt", "sj", "squat jump, two force plates (summed), 1000 Hz"),
        ("gidiel-machado/single-cmj", "Single-CMJ-Fz.txt", "cmj", "countermovement jump, one plate, 1000 Hz"),
    ]
    return {name: NamedReference(name, base / fname, 1000.0, jump, desc) for name, fname, jump, desc in items}


def resolve_reference(spec: str) -> tuple[Path, NamedReference | None]:
    """Path of a reference given as a file path or a bundled name; UserError if neither exists."""
    named = named_references()
    key = str(spec).strip().lower()
    if key in named:
        return named[key].path, named[key]
    path = Path(spec)
    if not path.is_file():
        raise UserError("no such file, and not a bundled reference name "
                        f"(bundled: {', '.join(named)})", file=str(spec), key="--reference")
    return path, None


def read_table(path, rate: float | None = None, time_column: str | None = None) -> Table:
    """Read a measurement table, choosing the reader by suffix (.mot/.sto, .c3d, else text/CSV)."""
    suffix = Path(path).suffix.lower()
    if suffix in (".mot", ".sto"):
        return read_opensim_table(path)
    if suffix == ".c3d":
        return read_c3d(path)
    return read_text_table(path, rate=rate, time_column=time_column)


def _read_lines(path) -> list[str]:
    try:
        return Path(path).read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as exc:
        raise UserError(f"cannot read: {exc.strerror or exc}", file=str(path)) from None


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _delimiter(line: str) -> str | None:
    for d in (",", ";", "\t"):
        if d in line:
            return d
    return None  # whitespace


def _split(line: str, delim: str | None) -> list[str]:
    parts = line.split(delim) if delim else line.split()
    return [p.strip().strip('"').strip("'").strip() for p in parts]


def _parse_rows(path, rows: list[tuple[int, str]], names: list[str], delim: str | None) -> dict[str, np.ndarray]:
    """Parse numeric rows (line number, text) into columns; UserError naming file, line and column."""
    data = np.empty((len(rows), len(names)))
    for i, (lineno, line) in enumerate(rows):
        cells = _split(line, delim)
        if len(cells) != len(names):
            raise UserError(f"line {lineno} has {len(cells)} field(s), the header has {len(names)} "
                            f"({', '.join(names)})", file=str(path), key=f"line {lineno}")
        for j, cell in enumerate(cells):
            try:
                data[i, j] = float(cell) if cell else math.nan
            except ValueError:
                raise UserError(f"line {lineno}: '{cell}' is not a number", file=str(path),
                                key=names[j]) from None
    columns = {}
    for j, name in enumerate(names):
        col = data[:, j]
        bad = ~np.isfinite(col)
        if bad.any():
            first = rows[int(np.argmax(bad))][0]
            raise UserError(f"column has {int(bad.sum())} missing/NaN value(s), first at line {first}",
                            file=str(path), key=name)
        columns[name] = col
    return columns


def _check_names(path, names: list[str]) -> None:
    seen = set()
    for name in names:
        if not name:
            raise UserError("the header has an empty column name", file=str(path), key="header")
        if name in seen:
            raise UserError(f"the header names column '{name}' twice", file=str(path), key=name)
        seen.add(name)


def _pop_time(path, columns: dict[str, np.ndarray], time_column: str | None):
    """Remove and return the time column (by name), or None when there is none."""
    if time_column is not None:
        for key in columns:
            if key.lower() == time_column.lower():
                return key, columns.pop(key)
        raise UserError(f"has no time column '{time_column}'; columns: {', '.join(columns)}",
                        file=str(path), key=time_column)
    for key in list(columns):
        if key.lower() in TIME_NAMES:
            return key, columns.pop(key)
    return None, None


def _check_time(path, name: str, time: np.ndarray) -> None:
    if time.size < 2 or np.any(np.diff(time) <= 0):
        raise UserError("the time column must have at least 2 strictly increasing values",
                        file=str(path), key=name)


def read_text_table(path, rate: float | None = None, time_column: str | None = None) -> Table:
    """Plain text or CSV columns (comma, semicolon, tab or blank separated; optional header line).

    Without a header the columns are named col1, col2, ...  A column named time/t is the time base;
    without one, ``rate`` (Hz) must be given and time = i / rate.  Lines starting with '#' are skipped.
    """
    lines = [(i + 1, ln) for i, ln in enumerate(_read_lines(path)) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise UserError("is empty: no data rows", file=str(path))
    delim = _delimiter(lines[0][1])
    first = _split(lines[0][1], delim)
    if all(_is_number(tok) for tok in first):
        names = [f"col{j + 1}" for j in range(len(first))]
        rows = lines
    else:
        names = first
        _check_names(path, names)
        rows = lines[1:]
        if not rows:
            raise UserError("has a header but no data rows", file=str(path), key="header")
        if delim is None and len(rows) and _delimiter(rows[0][1]):
            delim = _delimiter(rows[0][1])
    columns = _parse_rows(path, rows, names, delim)
    tname, time = _pop_time(path, columns, time_column)
    if time is not None:
        _check_time(path, tname, time)
        used_rate = None
    else:
        if rate is None:
            raise UserError("has no time column (time/t) and no sampling rate was given: "
                            "pass --rate HZ", file=str(path), key="time")
        if not (rate > 0 and math.isfinite(rate)):
            raise UserError(f"sampling rate must be a positive number of Hz, got {rate}", file=str(path), key="--rate")
        time = np.arange(len(rows)) / float(rate)
        used_rate = float(rate)
    if not columns:
        raise UserError("has a time column but no data column", file=str(path), key="header")
    return Table(str(path), time, columns, None, used_rate, {}, "text")


def _parse_bool(path, key: str, value: str) -> bool:
    v = value.strip().lower()
    if v in ("yes", "true", "1"):
        return True
    if v in ("no", "false", "0"):
        return False
    raise UserError(f"'{key}={value}' must be yes or no", file=str(path), key=key)


def read_opensim_table(path) -> Table:
    """OpenSim .mot/.sto: header lines (key=value, e.g. inDegrees=yes) up to 'endheader', then labels, rows.

    ``in_degrees`` comes from the inDegrees header field (OpenSim's default when absent: no, radians).
    nRows/nColumns, when present, must match the data.
    """
    lines = _read_lines(path)
    end = next((i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader"), None)
    if end is None:
        raise UserError("has no 'endheader' line: not an OpenSim .mot/.sto table", file=str(path), key="endheader")
    header: dict[str, str] = {}
    for ln in lines[:end]:
        if "=" in ln:
            key, _, value = ln.partition("=")
            header[key.strip()] = value.strip()
        elif ln.strip() and "name" not in header:
            header["name"] = ln.strip()
    body = [(i + 1, ln) for i, ln in enumerate(lines) if i > end and ln.strip()]
    if not body:
        raise UserError("has no column labels after 'endheader'", file=str(path), key="header")
    delim = "\t" if "\t" in body[0][1] else None
    names = _split(body[0][1], delim)
    _check_names(path, names)
    if not any(n.lower() == "time" for n in names):
        raise UserError(f"has no 'time' column; labels: {', '.join(names)}", file=str(path), key="time")
    rows = body[1:]
    if not rows:
        raise UserError("has no data rows", file=str(path), key="nRows")
    if delim == "\t" and "\t" not in rows[0][1]:
        delim = None
    for key, count in (("nColumns", len(names)), ("nRows", len(rows))):
        if key in header:
            try:
                declared = int(header[key])
            except ValueError:
                raise UserError(f"'{key}={header[key]}' is not an integer", file=str(path), key=key) from None
            if declared != count:
                raise UserError(f"header says {key}={declared} but the table has {count}", file=str(path), key=key)
    in_degrees = _parse_bool(path, "inDegrees", header["inDegrees"]) if "inDegrees" in header else False
    columns = _parse_rows(path, rows, names, delim)
    tname, time = _pop_time(path, columns, "time")
    _check_time(path, tname, time)
    return Table(str(path), time, columns, in_degrees, None, header, "opensim")


def read_c3d(path) -> Table:
    """C3D analog channels (and force-platform forces as FP<i>_Fx/Fy/Fz) through the optional ezc3d."""
    try:
        import ezc3d
    except ImportError:
        raise UserError("reading C3D needs the optional package ezc3d (pip install ezc3d)", file=str(path)) from None
    try:
        try:
            c3d = ezc3d.c3d(str(path), extract_forceplat_data=True)
        except Exception:  # no/odd FORCE_PLATFORM parameters: analogs only
            c3d = ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises plain RuntimeError/IOError on unreadable files
        raise UserError(f"cannot read as C3D: {exc}", file=str(path)) from None
    analog = c3d["parameters"]["ANALOG"]
    labels = [str(s).strip() for s in analog["LABELS"]["value"]]
    rate = float(np.ravel(analog["RATE"]["value"])[0]) if len(np.ravel(analog["RATE"]["value"])) else 0.0
    values = np.asarray(c3d["data"]["analogs"])
    if not labels or values.size == 0 or rate <= 0:
        raise UserError("has no analog channels", file=str(path), key="ANALOG")
    values = values.reshape(len(labels), -1)
    columns = {name: values[j].astype(float) for j, name in enumerate(labels)}
    for i, plate in enumerate(c3d["data"].get("platform", []) or []):
        force = np.asarray(plate.get("force", []), dtype=float)
        if force.ndim == 2 and force.shape[0] == 3 and force.shape[1] == values.shape[1]:
            for axis, row in zip("xyz", force):
                columns[f"FP{i + 1}_F{axis}"] = row
    _check_names(path, list(columns))
    for name, col in columns.items():
        if not np.all(np.isfinite(col)):
            raise UserError("channel has NaN values", file=str(path), key=name)
    first = int(c3d["header"]["analogs"].get("first_frame", 0))
    time = (first + np.arange(values.shape[1])) / rate
    return Table(str(path), time, columns, None, rate, {}, "c3d")


def load_result(path):
    """Our HDF5 result file -> iid_pin.result.Result (through iid_pin.io.hdf5.read_result)."""
    try:
        from iid_pin.io.hdf5 import read_result
    except ImportError:
        raise UserError("reading HDF5 results needs iid_pin.io.hdf5 (not available in this install)",
                        file=str(path)) from None
    if not Path(path).is_file():
        raise UserError("no such result file", file=str(path))
    try:
        return read_result(path)
    except UserError:
        raise
    except (OSError, KeyError, ValueError) as exc:
        raise UserError(f"cannot read as an iid_pin HDF5 result: {exc}", file=str(path)) from None
