"""OpenSim's own musculotendon lengths, for iid_pin.opensim.check: run as ``python -m iid_pin.opensim.oracle``.

A separate process because the ``opensim`` wheel bundles a CasADi library that clashes with the ``casadi``
package in one process. Reads JSON from stdin: {"model": .osim path, "coordinates": [names],
"postures": [[values, one per coordinate]], "muscles": [names]}; prints {"lengths": [[per muscle] per
posture], "version": OpenSim's version} as one JSON line. Coordinates are set without enforcing constraints
(the caller gives dependent coordinates their coupled values).
"""

from __future__ import annotations

import json
import sys


def open_model(path: str):
    """(opensim module, model, initial state) of an .osim file, OpenSim's log kept quiet and out of the folder."""
    import opensim as osim

    osim.Logger.removeFileSink()          # no opensim.log in the caller's folder
    osim.Logger.setLevelString("error")
    model = osim.Model(path)
    return osim, model, model.initSystem()


def lengths(request: dict) -> dict:
    osim, model, state = open_model(request["model"])
    coords = [model.getCoordinateSet().get(name) for name in request["coordinates"]]
    muscles = {}
    for comp in model.getComponentsList():
        m = osim.Muscle.safeDownCast(comp)
        if m is not None:
            muscles[m.getName()] = m
    wanted = [muscles[name] for name in request["muscles"]]
    out = []
    for posture in request["postures"]:
        for c, v in zip(coords, posture):
            c.setValue(state, float(v), False)
        model.realizePosition(state)
        out.append([m.getLength(state) for m in wanted])
    return {"lengths": out, "version": osim.GetVersion()}


if __name__ == "__main__":
    print(json.dumps(lengths(json.loads(sys.stdin.read()))))
