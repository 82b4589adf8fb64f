"""What an export needs from the problem file stored in a result: its force elements' settings."""

from __future__ import annotations

import tomllib

from iid_pin.base.errors import UserError
from iid_pin.result import Result


def force_tables(result: Result, result_file=None) -> dict:
    """{element name: its [forces.NAME] table} of the problem the result was solved from."""
    try:
        forces = tomllib.loads(result.provenance.problem_text).get("forces", {})
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"the problem text stored in the result is not TOML ({exc})", file=result_file,
                        key="problem/text") from None
    return {name: table for name, table in forces.items() if isinstance(table, dict)}


def muscle_element(forces: dict) -> str | None:
    """Name of the problem's muscles element (None if it has none)."""
    return next((name for name, table in forces.items() if table.get("element") == "muscles"), None)


def contact_frames(result: Result, forces: dict, result_file=None) -> dict:
    """{contact name: frame name} of the result's contacts."""
    frames = {}
    for name in result.forces.contacts.names:
        frame = forces.get(name, {}).get("frame")
        if not isinstance(frame, str):
            raise UserError(f"the stored problem names no frame for contact {name!r} ([forces.{name}] frame = ...)",
                            file=result_file, key="problem/text")
        frames[name] = frame
    return frames
