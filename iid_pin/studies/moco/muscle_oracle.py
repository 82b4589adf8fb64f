"""OpenSim's muscle forces and joint moments on Moco's squat-to-stand model: ``python -m iid_pin.studies.moco.muscle_oracle``.

Reads JSON from stdin: {"model": .osim path, "states": [{"q": {coordinate: value}, "u": {coordinate: speed},
"a": {muscle: activation}}]}, every coordinate given, coupled ones consistent with their couplers (the
patella's knee_angle_r_beta = -knee_angle_r); the model is the example's muscle-driven one
(iid_pin.studies.moco.squat_study, with activation dynamics so that activations are states). Prints one
JSON line: {"muscles": [names], "coordinates": [independent coordinates], "states": [{"length",
"lengthening_speed", "tendon_force" (per muscle), "moment_arm" (per muscle, per coordinate), "acceleration"
(per independent coordinate: the model's forward dynamics at the state)}], "version"}.
"""

from __future__ import annotations

import json
import sys

from iid_pin.studies.moco.squat_study import muscle_driven_model


def evaluate(request: dict) -> dict:
    import opensim as osim

    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("error")
    model = muscle_driven_model(request["model"], activation_dynamics=True)
    state = model.initSystem()
    everything = list(model.getCoordinateSet())
    coords = [c for c in everything if not c.isDependent(state)]
    muscles = [model.getMuscles().get(i) for i in range(model.getMuscles().getSize())]
    out = []
    for s in request["states"]:
        for c in everything:
            c.setValue(state, float(s["q"][c.getName()]), False)
            c.setSpeedValue(state, float(s["u"][c.getName()]))
        for m in muscles:
            m.setActivation(state, float(s["a"][m.getName()]))
        model.realizeAcceleration(state)
        out.append({"length": [m.getLength(state) for m in muscles],
                    "lengthening_speed": [m.getLengtheningSpeed(state) for m in muscles],
                    "tendon_force": [m.getTendonForce(state) for m in muscles],
                    "moment_arm": [[m.computeMomentArm(state, c) for c in coords] for m in muscles],
                    "acceleration": [c.getAccelerationValue(state) for c in coords]})
    return {"muscles": [m.getName() for m in muscles], "coordinates": [c.getName() for c in coords],
            "states": out, "version": osim.GetVersion()}


if __name__ == "__main__":
    print(json.dumps(evaluate(json.loads(sys.stdin.read()))))
