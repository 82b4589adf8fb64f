"""Our muscle lengths and moment arms against OpenSim's own: legs (urdf/svj.urdf) on 2D_gait.osim, arms
(urdf/svja.urdf, and the crank study's urdf/arm_crank.urdf turned into the horizontal plane) on arm26.osim.

OpenSim is an optional dependency (``pip install opensim``). Its wheel bundles its own CasADi library,
which clashes with the ``casadi`` package in one process (whichever is imported second fails with an
undefined symbol), so OpenSim runs in a subprocess: this file executed as a script prints OpenSim's
lengths and moment arms as JSON. OpenSim lumps nothing: our per-leg lengths are compared directly
(the lumped model doubles forces, not lengths).

Tolerance (per muscle and coordinate, over 60 postures of a squat-jump range: hip 0..1.5 rad,
knee -1.8..-0.2 rad, ankle -0.5..0.35 rad): signs agree wherever |OpenSim r| > 5 mm, and the RMS moment-arm
error is < 30 % of OpenSim's RMS moment arm or < 1 cm; lengths within 1 cm. Muscles with fixed path
points only must match to 1e-6 m (this checks the frame conversion and the reversed chain).
Arms: 24 postures, shoulder -60..150 deg, elbow 10..110 deg, same moment-arm rule; lengths within 1.5 cm
(arm26 wraps BIClong over the humeral head and the triceps over the elbow; we use fixed via points).
"""

from __future__ import annotations

import importlib.util
import itertools
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.paths import ROOT

# this file runs itself as the OpenSim oracle script: the repo root on its path for tests.paths
_SCRIPT_ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
OSIM = ROOT / "urdf" / "sources" / "2D_gait.osim"
COORDS = ("hip_flexion", "knee_angle", "ankle_angle")
POSTURES = [list(p) for p in itertools.product([0.0, 0.5, 1.0, 1.5], [-0.2, -0.6, -1.0, -1.4, -1.8], [-0.5, 0.0, 0.35])]
ARM_OSIM = ROOT / "urdf" / "sources" / "arm26.osim"
ARM_COORDS = ("shoulder_elev", "elbow_flex")
ARM_POSTURES = [[float(np.radians(s)), float(np.radians(e))] for s in (-60, -30, 0, 30, 60, 90, 120, 150)
                for e in (10, 60, 110)]
EXACT = ("hamstrings", "bifemsh", "glut_max", "soleus", "tib_ant")


def _opensim_oracle(path: str, coords: list, postures: list) -> list:
    """Run in a separate process (no casadi here): {muscle: [length, r per coordinate]} per posture."""
    import opensim as osim

    model = osim.Model(path)
    state = model.initSystem()
    cs = model.getCoordinateSet()
    out = []
    for posture in postures:
        for n, v in zip(coords, posture):
            cs.get(n).setValue(state, v, False)
        model.realizePosition(state)
        rec = {}
        for comp in model.getComponentsList():
            m = osim.Muscle.safeDownCast(comp)
            if m is not None:
                rec[m.getName()] = [m.getLength(state)] + [m.computeMomentArm(state, cs.get(n)) for n in coords]
        out.append(rec)
    return out


def _compare(osim_file, osim_coords, urdf, coords, postures, rename):
    """{muscle: (ours, OpenSim)} arrays (posture, [length, r per coordinate]); ``rename`` maps OpenSim's
    muscle names to ours (None: not compared)."""
    import numpy as np
    import pinocchio as pin

    from iid_pin.model.loading import link_pose_numeric, load_human
    from iid_pin.model.muscles import path_length

    proc = subprocess.run([sys.executable, __file__, str(osim_file), json.dumps(osim_coords), json.dumps(postures)],
                          env=_SCRIPT_ENV, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    oracle = json.loads(proc.stdout.strip().splitlines()[-1])
    human = load_human(urdf)
    model, data = human.pin_model, human.pin_model.createData()
    iq = [human.joint_names().index(c) for c in coords]

    def lengths(q):
        lp = link_pose_numeric(model, data, q)
        return {m.name: float(path_length(m, lp)) for m in human.muscles}

    ours, theirs = {}, {}
    for posture, rec in zip(postures, oracle):
        q = pin.neutral(model)
        q[iq] = posture
        base = lengths(q)
        r = []
        for j in iq:
            e = np.zeros(model.nq)
            e[j] = 1e-6
            lp_, lm_ = lengths(q + e), lengths(q - e)
            r.append({k: -(lp_[k] - lm_[k]) / 2e-6 for k in base})
        for osim_name, values in rec.items():
            name = rename(osim_name)
            if name is None:
                continue
            ours.setdefault(name, []).append([base[name]] + [r[k][name] for k in range(len(iq))])
            theirs.setdefault(name, []).append(values)
    table = {name: (np.array(ours[name]), np.array(theirs[name])) for name in theirs}
    lines = [f"{'muscle':11s} {'max|dL| mm':>10s}" + "".join(f" | {c}: rms err / rms osim / max err mm" for c in coords)]
    for name, (a, b) in table.items():
        d = a - b
        row = f"{name:11s} {1000 * np.abs(d[:, 0]).max():10.2f}"
        for k in range(1, len(iq) + 1):
            row += f" | {1000 * np.sqrt(np.mean(d[:, k] ** 2)):6.2f} {1000 * np.sqrt(np.mean(b[:, k] ** 2)):6.2f} {1000 * np.abs(d[:, k]).max():6.2f}"
        lines.append(row)
    print("\n" + "\n".join(lines))
    return table


def _within_tolerance(table, coords, length_tolerance):
    import numpy as np

    for name, (a, b) in table.items():
        assert np.abs(a[:, 0] - b[:, 0]).max() < length_tolerance, f"{name} length"
        for k, coord in enumerate(coords, start=1):
            big = np.abs(b[:, k]) > 0.005
            assert np.all(np.sign(a[big, k]) == np.sign(b[big, k])), f"{name} {coord}: moment arm sign"
            rms_err = np.sqrt(np.mean((a[:, k] - b[:, k]) ** 2))
            rms_ref = np.sqrt(np.mean(b[:, k] ** 2))
            assert rms_err < max(0.3 * rms_ref, 0.01), f"{name} {coord}: rms error {rms_err:.4f} m vs {rms_ref:.4f} m"


def _need_opensim():
    if importlib.util.find_spec("opensim") is None:
        pytest.skip("opensim not installed (pip install opensim)")


@pytest.fixture(scope="module")
def comparison():
    _need_opensim()
    return _compare(OSIM, [f"{c}_r" for c in COORDS], ROOT / "urdf" / "svj.urdf", COORDS, POSTURES,
                    lambda name: name[:-2] if name.endswith("_r") else None)


@pytest.fixture(scope="module")
def arm_comparison():
    _need_opensim()
    return _compare(ARM_OSIM, ["r_shoulder_elev", "r_elbow_flex"], ROOT / "urdf" / "svja.urdf", ARM_COORDS,
                    ARM_POSTURES, lambda name: name)


@pytest.mark.slow
def test_all_nine_leg_muscles_compared(comparison):
    assert sorted(comparison) == sorted(["hamstrings", "bifemsh", "glut_max", "iliopsoas", "rect_fem", "vasti",
                                         "gastroc", "soleus", "tib_ant"])


@pytest.mark.slow
def test_fixed_path_muscles_match_exactly(comparison):
    import numpy as np

    for name in EXACT:
        a, b = comparison[name]
        np.testing.assert_allclose(a, b, atol=1e-6, err_msg=name)


@pytest.mark.slow
def test_lengths_and_moment_arms_within_tolerance(comparison):
    _within_tolerance(comparison, COORDS, 0.01)


@pytest.fixture(scope="module")
def crank_arm_comparison():
    _need_opensim()
    return _compare(ARM_OSIM, ["r_shoulder_elev", "r_elbow_flex"], ROOT / "urdf" / "arm_crank.urdf",
                    ("shoulder", "elbow"), ARM_POSTURES, lambda name: name)


@pytest.mark.slow
def test_crank_arm_muscles_match_arm26(crank_arm_comparison):
    """arm26's shoulder elevation is the crank arm's horizontal flexion, its elbow flexion the elbow's."""
    assert sorted(crank_arm_comparison) == sorted(["TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA"])
    _within_tolerance(crank_arm_comparison, ("shoulder", "elbow"), 0.015)


@pytest.mark.slow
def test_arm_muscles_match_arm26(arm_comparison):
    assert sorted(arm_comparison) == sorted(["TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA"])
    _within_tolerance(arm_comparison, ARM_COORDS, 0.015)


if __name__ == "__main__":
    print(json.dumps(_opensim_oracle(sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3]))))
