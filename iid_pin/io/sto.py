"""OpenSim's tab-separated tables (``.sto`` states/controls, ``.mot`` loads): write, read back, and write
several files all or nothing.

Layout (OpenSim's Storage format, version 1, read by TimeSeriesTable, Storage and MocoTrajectory)::

    NAME
    version=1
    nRows=N
    nColumns=C          (time included)
    inDegrees=no
    key=value           (any further metadata)
    endheader
    time<TAB>label...
    t<TAB>value...
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.base.atomic import atomic_path


@dataclass
class Table:
    """A time series: ``data`` (N, len(labels)) against ``time`` (N,), with ``metadata`` key -> text."""

    name: str
    labels: list
    time: np.ndarray
    data: np.ndarray
    metadata: dict = field(default_factory=dict)

    def column(self, label: str) -> np.ndarray:
        return self.data[:, self.labels.index(label)]


def _clean(text: str) -> str:
    """Metadata text on one line without ``=`` (OpenSim splits header lines at it)."""
    return " ".join(str(text).replace("=", ":").split())


def sto_text(table: Table) -> str:
    """The table as OpenSim ``.sto``/``.mot`` text; numbers with 17 significant digits (exact round trip)."""
    n, c = table.data.shape
    if table.time.shape != (n,) or len(table.labels) != c:
        raise ValueError(f"table {table.name!r}: {len(table.labels)} labels, data {table.data.shape}, time {table.time.shape}")
    if not np.all(np.isfinite(table.data)) or not np.all(np.isfinite(table.time)):
        raise ValueError(f"table {table.name!r}: NaN or inf values")
    bad = [s for s in table.labels if not s or any(ch.isspace() for ch in s)]
    if bad:
        raise ValueError(f"table {table.name!r}: labels must be non-empty without spaces: {bad}")
    head = [_clean(table.name) or "table", "version=1", f"nRows={n}", f"nColumns={c + 1}", "inDegrees=no"]
    head += [f"{_clean(k).replace(' ', '_')}={_clean(v)}" for k, v in table.metadata.items()]
    lines = head + ["endheader", "\t".join(["time", *table.labels])]
    block = np.column_stack([table.time, table.data])
    lines += ["\t".join(format(float(x), ".17g") for x in row) for row in block]
    return "\n".join(lines) + "\n"


def read_sto(path: str | os.PathLike) -> Table:
    """A table written by `sto_text` (or any OpenSim version-1 table with an ``endheader`` line)."""
    name = str(path)
    try:
        lines = Path(path).read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"cannot read the table ({exc})", file=name) from exc
    try:
        end = [s.strip() for s in lines].index("endheader")
    except ValueError:
        raise UserError("no 'endheader' line: not an OpenSim table", file=name) from None
    title, metadata = "", {}
    for line in lines[:end]:
        if "=" in line:
            key, _, value = line.partition("=")
            metadata[key.strip()] = value.strip()
        elif line.strip() and not title:
            title = line.strip()
    labels = lines[end + 1].split("\t")
    rows = [line.split("\t") for line in lines[end + 2:] if line.strip()]
    try:
        block = np.array(rows, dtype=float).reshape(len(rows), len(labels))
    except ValueError as exc:
        raise UserError(f"malformed table body ({exc})", file=name) from exc
    return Table(title, labels[1:], block[:, 0], block[:, 1:], metadata)


def write_all(texts: dict) -> list[Path]:
    """Write {path: text} all or nothing: every file goes to a temporary name first, and only when all are
    complete are they renamed onto their targets (the directories must exist)."""
    with contextlib.ExitStack() as stack:
        for path, text in texts.items():
            temp = stack.enter_context(atomic_path(path))
            temp.write_text(text)
    return [Path(p) for p in texts]
