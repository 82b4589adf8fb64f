"""OpenSim's own SmoothSphereHalfSpaceForce record values (``getRecordValues``) at given states, run as
``python -m iid_pin.opensim.contact_oracle`` in a subprocess (OpenSim's bundled CasADi cannot share a process
with ours; see iid_pin.opensim.oracle).

Reads JSON from stdin: {"model": .osim path, "coordinates": [names], "values": [[per coordinate] per state],
"speeds": [[per coordinate] per state], "forces": [component paths]}; prints {"records": [[[the 12 values:
sphere force xyz, sphere torque xyz about the body origin, half-space force, torque] per force] per state],
"version": OpenSim's version} as one JSON line. Coordinates are set without enforcing constraints.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from iid_pin.opensim.oracle import open_model


def _records(request: dict) -> dict:
    osim, model, state = open_model(request["model"])
    coords = [model.getCoordinateSet().get(name) for name in request["coordinates"]]
    forces = [osim.SmoothSphereHalfSpaceForce.safeDownCast(model.getComponent(p)) for p in request["forces"]]
    out = []
    for values, speeds in zip(request["values"], request["speeds"]):
        for c, q, u in zip(coords, values, speeds):
            c.setValue(state, float(q), False)
            c.setSpeedValue(state, float(u))
        model.realizeVelocity(state)
        rows = []
        for f in forces:
            r = f.getRecordValues(state)
            rows.append([r.get(i) for i in range(r.size())])
        out.append(rows)
    return {"records": out, "version": osim.GetVersion()}


def opensim_contact_records(osim_path, coordinates: list, values: list, speeds: list, forces: list,
                            timeout: float = 600.0) -> tuple[list, str]:
    """(records [state][force][12], OpenSim's version) from the oracle subprocess; RuntimeError if it fails."""
    request = {"model": str(Path(osim_path).resolve()), "coordinates": coordinates, "values": values,
               "speeds": speeds, "forces": forces}
    package_root = str(Path(__file__).resolve().parents[2])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (package_root, os.environ.get("PYTHONPATH")) if p)}
    proc = subprocess.run([sys.executable, "-m", "iid_pin.opensim.contact_oracle"], input=json.dumps(request),
                          capture_output=True, text=True, timeout=timeout, env=env)
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"OpenSim failed: {proc.stderr.strip()[-500:]}")
    out = json.loads(lines[-1])
    return out["records"], out["version"]


if __name__ == "__main__":
    print(json.dumps(_records(json.loads(sys.stdin.read()))))
