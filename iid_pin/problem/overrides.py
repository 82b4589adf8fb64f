"""``--set dotted.path=value``: change one key of a problem file's data before it is checked.

The path walks tables by key and arrays of tables (``[[objective]]``) by integer index or by an
entry's name (its ``name``, else its ``term``): ``objective.1.weight=0.01``,
``objective.muscle_effort.weight=2``. Existing keys are replaced; missing keys and tables are created,
and the strict loader then rejects those it does not know. The value is TOML (``12``, ``0.6``,
``"text"``, ``[1, 2]``, ``{ knee = -90.0 }``); a bare word that is not TOML (``bspline``) is a string.
"""

import copy
import re
import tomllib

from iid_pin.base.errors import UserError
from iid_pin.problem.toml_writer import dumps

_BARE_WORD = re.compile(r"[A-Za-z0-9_-]+")


def apply_overrides(data: dict, overrides: list[str], file=None) -> dict:
    """A deep copy of ``data`` with every ``path=value`` override applied, in order."""
    return _apply(data, overrides, file)[0]


def effective_text(path, overrides: list[str], data: dict) -> str:
    """The file of record: a comment naming the file and the overrides, then the modified data as TOML."""
    sets = ", ".join(f"--set {text}" for text in overrides).replace("\n", "\\n")
    return f"# effective problem: {path} with {sets}\n{dumps(data)}"


def blame(error: UserError, data: dict, overrides: list[str], file=None) -> UserError:
    """``error`` with " (set by --set ...)" appended when its key lies in a key an override set or created."""
    if error.key is None:
        return error
    for key, text in reversed(_apply(data, overrides, file)[1]):
        if error.key == key or error.key.startswith((key + ".", key + "[")):
            return UserError(f"{error.detail} (set by --set {text})", file=error.file, key=error.key)
    return error


def _apply(data: dict, overrides: list[str], file) -> tuple[dict, list]:
    """The modified copy and, per override, the loader's key for what it set (or the first table it created)."""
    result = copy.deepcopy(data)
    keys = []
    for text in overrides:
        steps, value = _parse(text)
        keys.append((_set(result, steps, value, text, file), text))
    return result, keys


def _parse(text: str) -> tuple[list[str], object]:
    path, sep, raw = text.partition("=")
    if not sep:
        raise _error(text, "expected KEY=VALUE, e.g. --set transcription.intervals=30")
    steps = [s.strip() for s in path.split(".")]
    if not path.strip() or "" in steps:
        raise _error(text, f"empty key in the path {path.strip()!r}")
    return steps, _value(raw.strip(), text)


def _value(raw: str, text: str):
    """The value as TOML, or the text itself when it is a bare word that is not TOML."""
    try:
        parsed = tomllib.loads("v = " + raw)
    except tomllib.TOMLDecodeError:
        if _BARE_WORD.fullmatch(raw):
            return raw
        raise _error(text, f"the value {raw!r} is not TOML; quote strings: --set 'key=\"some text\"'") from None
    if list(parsed) != ["v"]:
        raise _error(text, f"the value {raw!r} is not a single TOML value")
    return parsed["v"]


def _set(root: dict, steps: list[str], value, text: str, file) -> str:
    """Walk ``steps`` from ``root``, creating missing tables, and set the last one; return the loader's key."""
    node, key, created = root, "", None
    for i, step in enumerate(steps):
        last = i == len(steps) - 1
        if isinstance(node, dict):
            if step not in node:
                if created is None:
                    created = _join(key, step)
                if not last:
                    node[step] = {}
            if last:
                node[step] = value
            else:
                node = node[step]
            key = _join(key, step)
        elif isinstance(node, list):
            index = _index(node, step, key, text, file)
            if last:
                node[index] = value
            else:
                node = node[index]
            key = f"{key}[{index}]"
        else:
            raise _error(text, f"{key} is {_kind(node)} {node!r}, not a table: it has no key {step!r}", file)
    return created or key


def _index(entries: list, step: str, key: str, text: str, file) -> int:
    """The entry of an array named by its position or by its name (else term)."""
    if step.isdigit():
        if int(step) >= len(entries):
            raise _error(text, f"{key} has {len(entries)} entries (0 to {len(entries) - 1}): no entry {step}", file)
        return int(step)
    names = [e.get("name", e.get("term")) if isinstance(e, dict) else None for e in entries]
    found = [i for i, name in enumerate(names) if name == step]
    if not found:
        known = ", ".join(str(n) for n in names if n is not None) or "(none)"
        raise _error(text, f"no {key} entry named {step!r}; named here: {known}; or use an index", file)
    if len(found) > 1:
        raise _error(text, f"{len(found)} {key} entries are named {step!r} (indices "
                           f"{', '.join(map(str, found))}): use the index or give them names", file)
    return found[0]


def _join(key: str, step: str) -> str:
    return f"{key}.{step}" if key else step


def _kind(value) -> str:
    return "a string" if isinstance(value, str) else "a number" if not isinstance(value, bool) else "a boolean"


def _error(text: str, message: str, file=None) -> UserError:
    return UserError(message, file=file, key=f"--set {text}")
