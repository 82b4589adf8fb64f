"""Fourier-series and prescribed coordinates: exact derivatives, periodicity, fitting, errors."""

import casadi as ca
import numpy as np
import pytest

from iid_pin.base.errors import UserError
from iid_pin.transcription.fourier import fit_fourier, fourier_series, inert_coefficients
from iid_pin.transcription.prescribed import prescribed, prescribed_function

A = np.array([0.4, -0.3, 0.2, 0.05])
B = np.array([0.0, 0.25, -0.1, 0.02])
F = 1.5          # Hz
T = 0.9          # s


def _rows(q, v, a):
    return [np.asarray(ca.DM(x)).ravel() for x in (q, v, a)]


def _series(t, A, B, f):
    """Reference value of the series written out term by term."""
    return sum(A[i] * np.cos(2 * np.pi * f * i * t) + B[i] * np.sin(2 * np.pi * f * i * t) for i in range(len(A)))


def test_value_matches_the_written_out_sum():
    tau = np.linspace(0, 1, 31)
    q, _, _ = _rows(*fourier_series(tau, T, F, A, B))
    np.testing.assert_allclose(q, _series(tau * T, A, B, F), atol=1e-13)


def test_derivatives_match_finite_differences():
    tau = np.linspace(0.1, 0.9, 9)
    h = 1e-5
    q, v, a = _rows(*fourier_series(tau, T, F, A, B))
    plus = _rows(*fourier_series(tau + h / T, T, F, A, B))
    minus = _rows(*fourier_series(tau - h / T, T, F, A, B))
    np.testing.assert_allclose(v, (plus[0] - minus[0]) / (2 * h), rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(a, (plus[1] - minus[1]) / (2 * h), rtol=1e-7, atol=1e-6)
    np.testing.assert_allclose(a, (plus[0] - 2 * q + minus[0]) / h**2, rtol=1e-4, atol=1e-3)


def test_derivatives_match_casadi_jacobian_in_time():
    t = ca.SX.sym("t")
    q, v, a = fourier_series(np.array([1.0]), t, F, A, B)   # τ = 1 so that t is the time itself
    derivatives = ca.Function("d", [t], [v - ca.jacobian(q, t), a - ca.jacobian(ca.jacobian(q, t), t)])
    for value in np.random.default_rng(0).uniform(0, 2, 10):
        dv, da = derivatives(value)
        assert abs(float(dv)) < 1e-12 and abs(float(da)) < 1e-10


def test_one_period_ends_where_it_starts():
    tau = np.array([0.0, 0.37, 1.0])
    for rows in (fourier_series(tau, 1 / F, F, A, B), fourier_series(tau, 2 / F, F, A, B)):
        for row in _rows(*rows):
            assert row[-1] == pytest.approx(row[0], abs=1e-12)
            assert abs(row[1] - row[0]) > 1e-3      # and does move in between
    # not periodic on a non-integer number of periods
    q, _, _ = _rows(*fourier_series(tau, 0.8 / F, F, A, B))
    assert abs(q[-1] - q[0]) > 1e-3


def test_symbolic_and_numeric_frequency_and_duration_agree():
    tau = np.linspace(0, 1, 17)
    numeric = _rows(*fourier_series(tau, T, F, A, B))
    f, duration = ca.MX.sym("f"), ca.MX.sym("T")
    a_sym, b_sym = ca.MX.sym("A", len(A)), ca.MX.sym("B", len(B))
    rows = fourier_series(tau, duration, f, a_sym, b_sym)
    function = ca.Function("series", [duration, f, a_sym, b_sym], list(rows))
    for got, expected in zip(function(T, F, A, B), numeric):
        np.testing.assert_allclose(got.full().ravel(), expected, atol=1e-12)
    # symbolic coefficients with numeric T and f: the rows are linear in A and B
    q = fourier_series(tau, T, F, a_sym, b_sym)[0]
    assert ca.is_linear(q, ca.vertcat(a_sym, b_sym))


def test_b1_is_inert():
    assert inert_coefficients(4) == ["B1"]
    tau = np.linspace(0, 1, 11)
    changed = B.copy()
    changed[0] = 7.0
    for base, other in zip(_rows(*fourier_series(tau, T, F, A, B)), _rows(*fourier_series(tau, T, F, A, changed))):
        np.testing.assert_allclose(base, other, atol=1e-12)
    b = [ca.SX.sym(f"B{i + 1}") for i in range(len(B))]
    q, v, a = fourier_series(tau, T, F, A, ca.vertcat(*b))
    assert not ca.depends_on(ca.vertcat(q.T, v.T, a.T), b[0])
    assert all(ca.depends_on(q, bi) for bi in b[1:])


def test_fit_recovers_known_coefficients():
    tau = np.linspace(0, 1, 50, endpoint=False)
    values = _series(tau * (1 / F), A, B, F)
    fitted_a, fitted_b = fit_fourier(tau, 1 / F, F, values, len(A))
    np.testing.assert_allclose(fitted_a, A, atol=1e-12)
    np.testing.assert_allclose(fitted_b, B, atol=1e-12)   # B1 = 0 here, and the fit sets it to 0
    noisy = values + 0.01 * np.random.default_rng(3).standard_normal(values.size)
    fitted_a, fitted_b = fit_fourier(tau, 1 / F, F, noisy, len(A))
    np.testing.assert_allclose(fitted_a, A, atol=0.01)
    assert fitted_b[0] == 0.0


def test_fit_needs_enough_points():
    with pytest.raises(ValueError, match="cannot determine"):
        fit_fourier(np.linspace(0, 1, 5), 1.0, 1.0, np.zeros(5), 4)


# --- prescribed coordinates -------------------------------------------------------------------

def test_prescribed_constant_cadence():
    tau = np.linspace(0, 1, 7)
    q, v, a = _rows(*prescribed(tau, 2.0, "2*pi*1.5*t", {}, "p.toml", "crank.angle"))
    np.testing.assert_allclose(q, 3 * np.pi * tau * 2.0, atol=1e-12)
    np.testing.assert_allclose(v, 3 * np.pi, atol=1e-12)
    np.testing.assert_allclose(a, 0.0, atol=1e-12)


def test_prescribed_sine_with_symbolic_duration_and_parameter():
    tau = np.linspace(0, 1, 13)
    duration, amplitude = ca.MX.sym("T"), ca.MX.sym("amp")
    rows = prescribed(tau, duration, "amp*sin(2*pi*t)", {"amp": amplitude, "unused": 4.0}, "p.toml", "pedal")
    assert all(isinstance(r, ca.MX) and r.shape == (1, tau.size) for r in rows)
    values = ca.Function("rows", [duration, amplitude], list(rows))(1.3, 0.3)
    t = tau * 1.3
    w = 2 * np.pi
    for got, expected in zip(values, [0.3 * np.sin(w * t), 0.3 * w * np.cos(w * t), -0.3 * w**2 * np.sin(w * t)]):
        np.testing.assert_allclose(got.full().ravel(), expected, atol=1e-12)


def test_prescribed_function_is_named_and_takes_only_used_parameters():
    function = prescribed_function("cadence/60*t + q", {"cadence": 90.0, "q": 1.0, "x": 2.0}, key="crank.angle")
    assert function.name() == "prescribed_crank_angle"
    assert function.name_in() == ["t", "p_cadence", "p_q"]
    assert function.name_out() == ["q", "v", "a"]


def test_prescribed_unknown_name_fails_naming_the_key():
    with pytest.raises(UserError) as info:
        prescribed(np.linspace(0, 1, 3), 1.0, "cadance*t", {"cadence": 1.0}, "p.toml", "crank.angle")
    assert info.value.key == "crank.angle" and info.value.file == "p.toml"
    assert "crank.angle" in str(info.value) and "did you mean 'cadence'" in str(info.value)


def test_prescribed_time_is_not_a_parameter():
    with pytest.raises(UserError, match="'t' is time"):
        prescribed(np.linspace(0, 1, 3), 1.0, "t", {"t": 1.0}, "p.toml", "crank.angle")


def test_a_shift_of_s_periods_is_the_series_s_periods_later():
    """fourier_series(..., shift=s) at t equals the series at t + s/f (the left pedal half a turn after the
    right), values and derivatives, with numeric and symbolic coefficients."""
    tau = np.linspace(0.0, 1.0, 13)
    T = 1.0 / F
    for shift in (0.5, 0.25, -0.3):
        later = _rows(*fourier_series(tau + shift / (F * T), T, F, A, B))
        shifted = _rows(*fourier_series(tau, T, F, A, B, shift=shift))
        for x, y in zip(later, shifted):
            np.testing.assert_allclose(x, y, atol=1e-12)
    a_sym, b_sym, t_sym = ca.SX.sym("a", len(A)), ca.SX.sym("b", len(B)), ca.SX.sym("T")
    rows = fourier_series(tau, t_sym, F, a_sym, b_sym, shift=0.5)
    value = ca.Function("f", [a_sym, b_sym, t_sym], [rows[0]])
    np.testing.assert_allclose(np.array(value(A, B, T)).ravel(),
                               _rows(*fourier_series(tau + 0.5, T, F, A, B))[0], atol=1e-12)
