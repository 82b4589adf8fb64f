"""Strict reading of TOML tables: unknown keys, wrong types and bad numbers fail with the file and key."""

import difflib
import math
import tomllib
from pathlib import Path

from iid_pin.base.errors import UserError


def read_toml(path) -> tuple[dict, str]:
    """Parse a TOML file; return (table, text). Errors name the file."""
    path = Path(path)
    if not path.is_file():
        raise UserError("problem file not found", file=path)
    text = path.read_text(encoding="utf-8")
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"not valid TOML: {exc}", file=path) from None


class Table:
    """A view of one TOML table that remembers which keys were read, to reject the rest."""

    def __init__(self, data: dict, file, key: str):
        if not isinstance(data, dict):
            raise UserError(f"must be a table, got {type(data).__name__}", file=file, key=key)
        self.data = data
        self.file = file
        self.key = key
        self.allowed: set[str] = set()

    def _path(self, name: str) -> str:
        return f"{self.key}.{name}" if self.key else name

    def error(self, name: str, message: str) -> UserError:
        return UserError(message, file=self.file, key=self._path(name))

    def has(self, name: str) -> bool:
        self.allowed.add(name)
        return name in self.data

    def raw(self, name: str, default=None, required: bool = False):
        self.allowed.add(name)
        if name not in self.data:
            if required:
                raise self.error(name, "is required")
            return default
        return self.data[name]

    def number(self, name: str, default=None, required: bool = False, low=None, high=None,
               integer: bool = False):
        value = self.raw(name, default, required)
        if value is None:
            return None
        return check_number(value, self, name, low, high, integer)

    def string(self, name: str, default=None, required: bool = False, choices=None) -> str | None:
        value = self.raw(name, default, required)
        if value is None:
            return None
        if not isinstance(value, str):
            raise self.error(name, f"must be a string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.error(name, f"unknown value {value!r}{suggest(value, choices)}; "
                                   f"known: {', '.join(sorted(choices))}")
        return value

    def boolean(self, name: str, default=None) -> bool | None:
        value = self.raw(name, default)
        if value is not None and not isinstance(value, bool):
            raise self.error(name, f"must be true or false, got {value!r}")
        return value

    def string_list(self, name: str, default=None) -> list[str]:
        value = self.raw(name, default if default is not None else [])
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.error(name, f"must be a list of strings, got {value!r}")
        return list(value)

    def number_map(self, name: str, default=None) -> dict[str, float]:
        value = self.raw(name, default if default is not None else {})
        sub = Table(value, self.file, self._path(name))
        return {k: check_number(v, sub, k) for k, v in value.items()}

    def table(self, name: str, required: bool = False) -> "Table":
        value = self.raw(name, None, required)
        return Table({} if value is None else value, self.file, self._path(name))

    def tables(self, name: str) -> list["Table"]:
        value = self.raw(name, [])
        if not isinstance(value, list):
            raise self.error(name, "must be an array of tables ([[...]])")
        return [Table(v, self.file, f"{self._path(name)}[{i}]") for i, v in enumerate(value)]

    def finish(self):
        """Reject keys that nobody asked for, suggesting the closest known key."""
        for name in self.data:
            if name not in self.allowed:
                known = sorted(self.allowed)
                raise self.error(name, f"unknown key{suggest(name, known)}; known keys here: "
                                       f"{', '.join(known) if known else '(none)'}")


def check_number(value, table: Table, name: str, low=None, high=None, integer: bool = False) -> float:
    """A finite number (an int when ``integer``) within [low, high]."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise table.error(name, f"must be a number, got {value!r}")
    if not math.isfinite(value):
        raise table.error(name, f"must be finite, got {value!r}")
    if integer and not isinstance(value, int):
        raise table.error(name, f"must be an integer, got {value!r}")
    if low is not None and value < low:
        raise table.error(name, f"must be >= {low}, got {value!r}")
    if high is not None and value > high:
        raise table.error(name, f"must be <= {high}, got {value!r}")
    return int(value) if integer else float(value)


def suggest(name: str, known) -> str:
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""
