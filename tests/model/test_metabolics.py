"""Muscle metabolic power (iid_pin/model/metabolics.py): Margaria's efficiencies with their smoothed switch, and
Bhargava et al. 2004 against OpenSim's own Bhargava2004SmoothedMuscleMetabolics (in a subprocess: OpenSim's
wheel bundles a CasADi that clashes with ours in one process), on a DeGrooteFregly2016 muscle with a rigid
tendon, no passive force and activation = excitation, as our bound-form muscles are."""

import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest

from iid_pin.goals.metabolics import check_margaria
from iid_pin.model.metabolics import (FIBER_LENGTH_CURVE, bhargava_rate, fiber_length_factor, margaria_rate,
                                      mechanical_power, muscle_mass)
from iid_pin.model.muscles import active_force_length, force_velocity

MUSCLE = (800.0, 0.1, 0.15, 0.2, 10.0)     # F_max, l_opt, l_ts, pennation, v_max
CASES = [(0.25, 0.8, 0.0), (0.2, 1.1, -0.3), (0.6, 1.0, 0.4), (0.05, 0.7, -0.05), (0.9, 1.3, 0.2), (0.4, 0.55, -0.8),
         (1.0, 1.6, 0.05)]                  # excitation, l/l_opt, v/(v_max l_opt)

ORACLE = r'''
import json, math, sys

import opensim as osim

cases = json.loads(sys.argv[1])
F, lopt, lts, alpha, vmax = json.loads(sys.argv[2])
model = osim.Model()
body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(0.01))
model.addBody(body)
joint = osim.SliderJoint("s", model.getGround(), body)
joint.updCoordinate().setName("x")
model.addJoint(joint)
m = osim.DeGrooteFregly2016Muscle()
m.setName("m")
m.set_max_isometric_force(F)
m.set_optimal_fiber_length(lopt)
m.set_tendon_slack_length(lts)
m.set_pennation_angle_at_optimal(alpha)
m.set_max_contraction_velocity(vmax)
m.set_ignore_tendon_compliance(True)
m.set_ignore_activation_dynamics(True)
m.set_ignore_passive_fiber_force(True)
m.set_fiber_damping(0.0)
m.addNewPathPoint("o", model.getGround(), osim.Vec3(0))
m.addNewPathPoint("i", body, osim.Vec3(0))
model.addForce(m)
probe = osim.Bhargava2004SmoothedMuscleMetabolics()
probe.setName("met")
probe.set_use_smoothing(True)
probe.addMuscle("m", m)
model.addComponent(probe)
state = model.initSystem()
out = []
for u, lnorm, vnorm in cases:
    # rigid tendon: l_MT = lts + l_f cos a with constant thickness
    h = lopt * math.sin(alpha)
    lf = lnorm * lopt
    along = math.sqrt(lf * lf - h * h)
    lmt = lts + along
    vf = vnorm * vmax * lopt
    vmt = vf * lf / along
    cs = model.getCoordinateSet().get("x")
    cs.setValue(state, lmt)
    cs.setSpeedValue(state, vmt)
    controls = model.updControls(state)
    controls.set(0, u)
    model.setControls(state, controls)
    model.realizeDynamics(state)
    out.append({"u": m.getControl(state), "a": m.getActivation(state), "l": m.getNormalizedFiberLength(state),
                "v": m.getFiberVelocity(state), "fa": m.getActiveFiberForce(state), "ft": m.getFiberForce(state),
                "rate": probe.getMuscleMetabolicRate(state, m.getAbsolutePathString()),
                "act": probe.getTotalActivationRate(state), "main": probe.getTotalMaintenanceRate(state),
                "short": probe.getTotalShorteningRate(state), "work": probe.getTotalMechanicalWorkRate(state)})
print(json.dumps(out))
'''


def test_margaria_rate_and_its_smoothed_switch():
    power = np.array([-10.0, -1.0, -1e-4, 0.0, 1e-4, 1.0, 10.0])
    exact = np.array(margaria_rate(power, 0.25, -1.2, 0.0)).ravel()
    np.testing.assert_allclose(exact, np.where(power > 0, power / 0.25, power / -1.2), atol=1e-15)
    assert np.all(exact >= 0)
    for eps in (1e-3, 1e-2, 0.1):
        smooth = np.array(margaria_rate(power, 0.25, -1.2, eps)).ravel()
        assert np.all(smooth >= exact) and np.all(smooth - exact <= eps / 2 * (1 / 0.25 + 1 / 1.2) + 1e-15)
        assert smooth[3] == pytest.approx(eps / 2 * (1 / 0.25 + 1 / 1.2))
    assert mechanical_power(100.0, -0.2) == pytest.approx(20.0)          # shortening under tension: positive


@pytest.mark.parametrize("params,words", [
    ({"shortening_efficiency": 0.0, "lengthening_efficiency": -1.2, "smoothing": 0.001}, "shortening_efficiency"),
    ({"shortening_efficiency": 0.25, "lengthening_efficiency": 1.2, "smoothing": 0.001}, "lengthening_efficiency"),
    ({"shortening_efficiency": 0.25, "lengthening_efficiency": -1.2, "smoothing": -1.0}, "smoothing"),
])
def test_efficiencies_of_the_wrong_sign_are_refused(params, words):
    with pytest.raises(KeyError, match=words):
        check_margaria(params)


def test_fiber_length_curve_and_its_rounded_corners():
    for x, y in FIBER_LENGTH_CURVE:
        assert float(fiber_length_factor(x)) == pytest.approx(y)
    grid = np.linspace(0.2, 2.0, 91)
    exact = np.array(fiber_length_factor(grid)).ravel()
    smooth = np.array(fiber_length_factor(grid, 0.02)).ravel()
    assert np.abs(smooth - exact).max() < 0.75 * 0.02 * 3       # at the peak the slope turns from +1 to -2
    far = np.array([min(abs(g - k) for k in (0.5, 1.0, 1.5)) > 0.1 for g in grid])
    assert np.abs(smooth - exact)[far].max() < 3e-3


def test_bhargava_rate_matches_opensim():
    if importlib.util.find_spec("opensim") is None:
        pytest.skip("opensim not installed (pip install opensim)")
    proc = subprocess.run([sys.executable, "-c", ORACLE, json.dumps(CASES), json.dumps(MUSCLE)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    theirs = json.loads(proc.stdout.strip().splitlines()[-1])
    f_max, l_opt, _, _, v_max = MUSCLE
    mass = muscle_mass(f_max, l_opt)
    for (u, l_norm, v_norm), t in zip(CASES, theirs):
        assert (t["u"], t["a"], t["l"]) == pytest.approx((u, u, l_norm))
        assert t["v"] == pytest.approx(v_norm * v_max * l_opt)
        active = u * float(active_force_length(l_norm)) * float(force_velocity(v_norm)) * f_max
        assert active == pytest.approx(t["fa"], rel=1e-9)             # the same DeGroote-Fregly curves
        total, parts = bhargava_rate(mass, u, t["l"], t["v"], t["fa"], t["ft"])
        assert float(total) == pytest.approx(t["rate"], rel=1e-9, abs=1e-9)
        for ours, key in zip(parts, ("act", "main", "short", "work")):
            assert float(ours) == pytest.approx(t[key], rel=1e-9, abs=1e-9), key
    assert any(t["work"] < 0 for t in theirs) and any(t["short"] > 0 for t in theirs)
