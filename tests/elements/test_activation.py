"""Activation dynamics (``[[constraint]] term = "activation_dynamics"``): every muscle's activation
a = f/N changes no faster than first-order activation dynamics allows, checked from the exported forces."""

from pathlib import Path

import numpy as np
import pytest

from iid_pin.cli import main
from iid_pin.solve.driver import solve_problem
from iid_pin.problem.spec import load_problem

from tests.paths import ROOT

T_ACT, T_DEACT = 0.015, 0.060
INTERVALS = 16


def _problem(tmp_path, extra: str) -> Path:
    text = (ROOT / "problems" / "svj.toml").read_text().replace("../urdf/", f"{ROOT / 'urdf'}/")
    text = text.replace('\nactivation = "dynamics"\n', '\nactivation = "bound"\n')    # the goal is for the bound form
    path = tmp_path / "svj_activation.toml"
    path.write_text(text.replace("[solver]", extra + "\n[solver]"))
    return path


def _rates(result):
    """(da/dt, mean a) between consecutive points, per muscle."""
    a = result.forces.muscles.force / result.forces.muscles.strength
    dt = np.diff(result.motion.time)[:, None]
    return np.diff(a, axis=0) / dt, 0.5 * (a[1:] + a[:-1])


def _solve(path, guess=None):
    return solve_problem(load_problem(path, intervals=INTERVALS, method="trapezoidal"), out=None, guess=guess)


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """(free, limited): the free problem starts from the limited optimum, which it may only improve on
    (both are non-convex: started apart they may end in different local optima)."""
    tmp = tmp_path_factory.mktemp("activation")
    term = f'[[constraint]]\nterm = "activation_dynamics"\nactivation_time = {T_ACT}\ndeactivation_time = {T_DEACT}\n'
    limited, prepared = _solve(_problem(tmp, term))
    free, _ = _solve(_problem(tmp, ""), guess=prepared.guess())
    return free, limited


@pytest.mark.slow
def test_activation_rates_stay_within_first_order_dynamics(pair):
    _, result = pair
    assert result.converged, result.status
    rate, mean = _rates(result)
    assert np.all(rate <= (1 - mean) / T_ACT + 1e-4)   # 1/s
    assert np.all(rate >= -mean / T_DEACT - 1e-4)


@pytest.mark.slow
def test_without_it_forces_switch_faster_than_muscles_can(pair):
    free, limited = pair
    rate, mean = _rates(free)
    too_fast = (rate > (1 - mean) / T_ACT + 1e-3) | (rate < -mean / T_DEACT - 1e-3)
    assert too_fast.any()
    # slower force changes cost height
    assert limited.summary.values["jump_height"] < free.summary.values["jump_height"]


def test_bad_time_constant_is_a_user_error(tmp_path, capsys):
    path = _problem(tmp_path, '[[constraint]]\nterm = "activation_dynamics"\ndeactivation_time = -0.06\n')
    assert main(["solve", str(path), "-o", str(tmp_path / "out.h5")]) == 2
    err = capsys.readouterr().err
    assert "deactivation_time" in err and "svj_activation.toml" in err
    assert not (tmp_path / "out.h5").exists()
