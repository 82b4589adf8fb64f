"""Muscle forces and joint moments Σ_i F_i r_i, ours (URDF paths, the muscles element's force) and OpenSim's
(iid_pin.studies.moco.muscle_oracle in a subprocess), at the same states: along Moco's optimum they show where the
two models differ (docs/opensim.md, Against Moco). States: {"q", "u": {coordinate: value}, "a": {muscle: a}}."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.io.sto import read_sto

ROOT = Path(__file__).resolve().parents[3]


def opensim_muscles(osim_path, states: list, timeout: float = 600.0) -> dict:
    """OpenSim's answer (iid_pin.studies.moco.muscle_oracle) for ``states`` on Moco's model built from ``osim_path``."""
    proc = subprocess.run([sys.executable, "-m", "iid_pin.studies.moco.muscle_oracle"], capture_output=True, text=True,
                          input=json.dumps({"model": str(osim_path), "states": states}), timeout=timeout, cwd=ROOT)
    if proc.returncode != 0:
        raise UserError(f"OpenSim failed: {proc.stderr.strip()[-500:]}", file=str(osim_path))
    return json.loads(proc.stdout.strip().splitlines()[-1])


def our_moments(element, urdf_path, states: list, coordinates: list) -> tuple[np.ndarray, np.ndarray]:
    """(forces (state, muscle) in the element's muscle order, moments (state, coordinate)) of our model:
    lengths from the URDF paths, moment arms r = -dL/dq by central differences (the URDF's coupled joints
    following their coordinates: the total derivative), forces by ``element.rigid_force``."""
    import pinocchio as pin

    from iid_pin.model.loading import link_pose_numeric, load_human
    from iid_pin.model.muscles import path_length

    human = load_human(urdf_path)
    model, data = human.pin_model, human.pin_model.createData()
    joints = human.joint_names()
    couplers = [(joints.index(c.joint), joints.index(c.coordinate), c) for c in human.couplers]

    def lengths(q):
        q = q.copy()
        for j, k, c in couplers:
            q[j] = c.value(q[k])
        pose = link_pose_numeric(model, data, q)
        return np.array([float(path_length(m, pose)) for m in element.muscles])

    forces, moments = [], []
    for s in states:
        q, v = pin.neutral(model), np.zeros(model.nv)
        for c in coordinates:
            q[joints.index(c)], v[joints.index(c)] = s["q"][c], s["u"][c]
        arms = np.array([-(lengths(q + e) - lengths(q - e)) / 2e-6 for e in 1e-6 * np.eye(model.nq)]).T
        length, speed = lengths(q), -arms @ v
        f = np.array([float(element.rigid_force(i, length[i], speed[i], s["a"][m.name]))
                      for i, m in enumerate(element.muscles)])
        forces.append(f)
        moments.append([f @ arms[:, joints.index(c)] for c in coordinates])
    return np.array(forces), np.array(moments)


def opensim_moments(answer: dict, muscle_order: list) -> np.ndarray:
    """OpenSim's Σ_i F_i r_i (state, coordinate) from an oracle answer."""
    order = [answer["muscles"].index(m) for m in muscle_order]
    return np.array([np.array(s["tendon_force"])[order] @ np.array(s["moment_arm"])[order] for s in answer["states"]])


def states_from_solution(path, coordinate_paths: dict, muscles: list, coupled: dict) -> tuple[np.ndarray, list]:
    """(times, states) of a Moco solution (.sto): ``coordinate_paths`` {name: /jointset/.../name}, the muscles'
    activations (states, else the controls), ``coupled`` {dependent: (independent, scale)}."""
    table = read_sto(path)

    def column(label):
        if label not in table.labels:
            raise UserError(f"no column {label}", file=str(path))
        return table.column(label)

    activation = {m: column(f"/forceset/{m}/activation" if f"/forceset/{m}/activation" in table.labels
                            else f"/forceset/{m}") for m in muscles}
    values = {c: column(f"{p}/value") for c, p in coordinate_paths.items()}
    speeds = {c: column(f"{p}/speed") for c, p in coordinate_paths.items()}
    states = []
    for k in range(len(table.time)):
        q = {c: float(values[c][k]) for c in values}
        u = {c: float(speeds[c][k]) for c in speeds}
        for name, (of, scale) in coupled.items():
            q[name], u[name] = scale * q[of], scale * u[of]
        states.append({"q": q, "u": u, "a": {m: float(activation[m][k]) for m in muscles}})
    return table.time, states


SQUAT_URDF = ROOT / "urdf" / "squat_to_stand.urdf"
SQUAT_OSIM = ROOT / "urdf" / "sources" / "squatToStand_3dof9musc.osim"
SQUAT_COORDINATES = {"knee_angle_r": "/jointset/knee_r/knee_angle_r", "ankle_angle_r": "/jointset/ankle_r/ankle_angle_r",
                     "hip_flexion_r": "/jointset/hip_r/hip_flexion_r"}
SQUAT_COUPLED = {"knee_angle_r_beta": ("knee_angle_r", -1.0)}


def moment_table(solution, every: int = 10, urdf=SQUAT_URDF, out=print) -> None:
    """Muscle joint moments along a Moco squat-to-stand ``solution`` (.sto), every ``every``-th state, as a
    Markdown table through ``out``: ours (``urdf`` with problems/squat_to_stand.toml's muscles), OpenSim's on
    the original .osim and OpenSim's on the .osim with our paths (scripts/moco_moments.py). Needs opensim."""
    import tempfile
    from types import SimpleNamespace

    from iid_pin.elements.muscles import Muscles
    from iid_pin.model.muscles import load_muscles
    from iid_pin.problem.spec import load_problem
    from iid_pin.studies.moco.our_paths import hosted, write_osim_with_our_paths

    urdf = Path(urdf)
    problem = ROOT / "problems" / "squat_to_stand.toml"
    element = Muscles.build("muscles", load_problem(problem).elements[0].settings,
                            SimpleNamespace(muscles=load_muscles(urdf), problem_file=str(problem)), "forces.muscles")
    names = [m.name for m in element.muscles]
    times, states = states_from_solution(solution, SQUAT_COORDINATES, names, SQUAT_COUPLED)
    _, ours = our_moments(element, urdf, states, list(SQUAT_COORDINATES))
    original = opensim_moments(opensim_muscles(SQUAT_OSIM, states), names)
    with tempfile.TemporaryDirectory() as tmp:
        paths = write_osim_with_our_paths(SQUAT_OSIM, urdf, Path(tmp) / "our_paths.osim", hosted(urdf, "patella_r"))
        with_ours = opensim_moments(opensim_muscles(paths, states), names)
    out("| t s | " + " | ".join(f"{c}: ours / OpenSim / OpenSim, our paths (N m)" for c in SQUAT_COORDINATES) + " |")
    out("|---:|" + "---:|" * len(SQUAT_COORDINATES))
    for k in range(0, len(times), max(1, every)):
        out(f"| {times[k]:.2f} | " + " | ".join(f"{ours[k, j]:.1f} / {original[k, j]:.1f} / {with_ours[k, j]:.1f}"
                                               for j in range(len(SQUAT_COORDINATES))) + " |")
