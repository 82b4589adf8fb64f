"""Atomic file writes: write to a temporary file beside the target, rename it over the target on success."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

from iid_pin.base.errors import UserError


def temp_path_for(path: str | os.PathLike) -> Path:
    """The temporary name used for `path`: ``<path>.tmp-<pid><suffix>`` in the same directory.

    The target's suffix is repeated at the end so that writers that pick the format from the file name
    (matplotlib's savefig, for one) still see ``.png`` / ``.html``.
    """
    target = Path(path)
    return target.with_name(f"{target.name}.tmp-{os.getpid()}{target.suffix}")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path to write to; on success fsync it and ``os.replace`` it onto `path`.

    If the block raises (including KeyboardInterrupt), the temporary file is removed and `path` is left
    untouched: either the previous file or nothing, never a half-written one. The block must close the
    file it writes before leaving the ``with``. Raises UserError if the target directory does not exist.
    """
    target = Path(path)
    directory = target.parent
    if not directory.is_dir():
        raise UserError(f"cannot write here: directory {str(directory)!r} does not exist", file=str(target))
    if target.is_dir():
        raise UserError("cannot write here: the path is a directory", file=str(target))
    temp = temp_path_for(target)
    try:
        yield temp
        if not temp.exists():
            raise FileNotFoundError(f"atomic_path: nothing was written to {temp}")
        _fsync_file(temp)
        os.replace(temp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(temp)
        raise
    _fsync_directory(directory)


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_directory(directory: Path) -> None:
    # Makes the rename durable on POSIX; not possible (and not needed) everywhere.
    with contextlib.suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_text_atomic(path, text: str) -> Path:
    """Write text to path atomically (``atomic_path``), creating its folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as temp:
        temp.write_text(text, encoding="utf-8", newline="")
    return path
