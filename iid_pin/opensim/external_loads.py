"""OpenSim ExternalLoads files (.xml): which data file holds the loads, and per ExternalForce the body it acts
on and the column prefixes of its force, point and torque (``ground_force_r_v`` -> ``..._vx, _vy, _vz``)."""

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class ExternalForce:
    name: str
    body: str                    # applied_to_body
    force_expressed_in: str
    force: str                   # force_identifier: the column prefix
    point: str
    torque: str

    def force_columns(self) -> list:
        """The three force columns of the data file (x, y, z in the OpenSim frame it is expressed in)."""
        return [f"{self.force}{axis}" for axis in "xyz"]


@dataclass(frozen=True)
class ExternalLoads:
    path: Path
    datafile: Path               # resolved against the .xml's folder
    forces: dict                 # name -> ExternalForce


def read_external_loads(path) -> ExternalLoads:
    """The ExternalLoads of an OpenSim .xml; ValueError naming what is missing (the caller names the key)."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ValueError(f"{path}: not XML ({exc})") from None
    loads = root if root.tag == "ExternalLoads" else root.find("ExternalLoads")
    if loads is None:
        raise ValueError(f"{path}: no <ExternalLoads> element")
    datafile = (loads.findtext("datafile") or "").strip()
    if not datafile:
        raise ValueError(f"{path}: the ExternalLoads name no <datafile>")
    forces = {}
    for item in loads.iter("ExternalForce"):
        name = item.get("name", "")

        def text(tag, default=""):
            return (item.findtext(tag) or default).strip()
        if not text("applied_to_body") or not text("force_identifier"):
            raise ValueError(f"{path}: ExternalForce {name!r} lacks applied_to_body or force_identifier")
        forces[name] = ExternalForce(name, text("applied_to_body"), text("force_expressed_in_body", "ground"),
                                     text("force_identifier"), text("point_identifier"), text("torque_identifier"))
    if not forces:
        raise ValueError(f"{path}: no <ExternalForce> in the ExternalLoads")
    return ExternalLoads(path, path.parent / datafile, forces)
