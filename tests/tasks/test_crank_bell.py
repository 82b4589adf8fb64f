"""Issue 23, the crank rotation's speed: the criterion's pieces on known profiles (Margaria on the active fibre
force only, the force-rate cost) and one bell from start A."""

import math
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from iid_pin.goals.metabolics import FORCE_RATE_PARAMS, MARGARIA_PARAMS, force_rate_cost, metabolic_energy
from iid_pin.model.metabolics import margaria_rate
from tests.paths import ROOT



class StubContext:
    """The goal context's few pieces these goals read: one muscle element, point outputs, trapezoid weights."""

    def __init__(self, outputs: dict, tau: np.ndarray, duration: float, muscles):
        self.outputs, self.tau, self.T = outputs, tau, duration
        w = np.zeros(len(tau))
        w[1:] += 0.5 * np.diff(tau)
        w[:-1] += 0.5 * np.diff(tau)
        self.weights = w
        self.muscles = muscles

    @property
    def n_points(self):
        return len(self.tau)

    def element(self, kind, name=None):
        return self.muscles

    def output(self, name):
        return ca.DM(self.outputs[name])

    def integral(self, per_point):
        return self.T * ca.mtimes(ca.reshape(per_point, 1, -1), ca.DM(self.weights))


def _muscles(f_max, l_opt):
    return SimpleNamespace(name="muscles", max_force=np.array(f_max, float),
                           muscles=[SimpleNamespace(max_isometric_force=f, optimal_fiber_length=l)
                                    for f, l in zip(f_max, l_opt)])


def test_margaria_charges_the_active_fibre_force_only():
    """A fibre stretched while its passive part pulls: the passive force's work is elastic, not metabolic."""
    tau = np.linspace(0.0, 1.0, 101)
    velocity = np.vstack([0.05 * np.sin(2 * math.pi * tau), -0.02 * np.ones_like(tau)])    # m/s, > 0 lengthening
    active = np.vstack([100.0 + 50 * tau, 200.0 * tau])
    passive = np.vstack([80.0 * np.ones_like(tau), 30.0 * tau])
    ctx = StubContext({"muscles_fiber_force": active + passive, "muscles_active_fiber_force": active,
                       "muscles_fiber_velocity": velocity}, tau, 0.5, _muscles([500, 800], [0.1, 0.12]))
    params = {**MARGARIA_PARAMS, "smoothing": 0.0}
    rate = np.array(margaria_rate(-active * velocity, 0.25, -1.2)).sum(axis=0)
    expected = 0.5 * float(rate @ ctx.weights)
    assert float(metabolic_energy(ctx, params)) == pytest.approx(expected, rel=1e-12)
    with_passive = 0.5 * float(np.array(margaria_rate(-(active + passive) * velocity, 0.25, -1.2)).sum(axis=0)
                               @ ctx.weights)
    assert abs(with_passive - expected) > 0.1 * abs(expected)


def test_force_rate_cost_of_a_sine_force():
    """f/F_max = A sin(π t/T): ∫ k F_max l_opt (d(f/F_max)/dt)² dt = k F_max l_opt A² π²/(2T), per muscle."""
    T, A, k = 0.8, 0.4, 0.1
    tau = np.linspace(0.0, 1.0, 4001)
    f_max, l_opt = [500.0, 1000.0], [0.1, 0.05]
    force = np.vstack([A * f * np.sin(math.pi * tau) for f in f_max])
    ctx = StubContext({"muscles_force": force}, tau, T, _muscles(f_max, l_opt))
    exact = sum(k * f * l * A**2 * math.pi**2 / (2 * T) for f, l in zip(f_max, l_opt))
    value = float(force_rate_cost(ctx, {**FORCE_RATE_PARAMS, "coefficient": k}))
    assert value == pytest.approx(exact, rel=1e-6)
    with pytest.raises(KeyError, match="coefficient"):
        force_rate_cost(ctx, {**FORCE_RATE_PARAMS, "coefficient": -1.0})


@pytest.mark.slow
def test_start_a_crank_speed_is_one_bell():
    """The bundled problem from start A: one speed maximum near mid-movement, not a plateau."""
    from iid_pin.problem.spec import load_problem
    from iid_pin.solve.driver import solve_problem
    from iid_pin.tasks.crank.report import plateau_fraction, speed_peaks

    spec = load_problem(ROOT / "problems" / "crank_rotation.toml", intervals=16, overrides=["solver.compile=false"])
    result, _ = solve_problem(spec, warm_start=False)
    assert result.converged, result.status
    speed, time = np.asarray(result.outputs.values["handle_speed"]), np.asarray(result.motion.time)
    assert speed_peaks(speed) == 1
    assert 0.3 < time[np.argmax(speed)] / time[-1] < 0.7
    assert plateau_fraction(time, speed) < 0.7
    crank = result.motion.joint("crank")
    assert abs(result.motion.a[0, crank]) < 1e-6 and abs(result.motion.a[-1, crank]) < 1e-6
