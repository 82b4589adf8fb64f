"""First-order activation dynamics driven by excitation: the smooth form of De Groote et al. (2016),
Ann Biomed Eng 44:2922, as OpenSim's DeGrooteFregly2016Muscle implements it."""

import casadi as ca
import numpy as np

ACTIVATION_TIME = 0.015     # s, De Groote et al. 2016 and OpenSim's default
DEACTIVATION_TIME = 0.060   # s
# tanh smoothing of the switch between the two time constants: De Groote et al. published 0.1; OpenSim
# recommends 10, which gives rise and fall times close to the intended time constants.
SMOOTHING = 10.0


def activation_derivative(activation, excitation, activation_time=ACTIVATION_TIME,
                          deactivation_time=DEACTIVATION_TIME, smoothing=SMOOTHING):
    """da/dt = [(f + ½)/(τ_a (½ + 3a/2)) + (½ − f)(½ + 3a/2)/τ_d] (e − a), f = ½ tanh(b (e − a)).

    Rising (e > a) the time constant is τ_a (½ + 3a/2), falling τ_d / (½ + 3a/2). Works on floats and
    CasADi expressions."""
    factor = 0.5 + 1.5 * activation
    switch = 0.5 * ca.tanh(smoothing * (excitation - activation))
    rate = (switch + 0.5) / (activation_time * factor) + (0.5 - switch) * factor / deactivation_time
    return rate * (excitation - activation)


def excitation_from_rate(activation, rate, activation_time=ACTIVATION_TIME, deactivation_time=DEACTIVATION_TIME,
                         smoothing=SMOOTHING, steps: int = 30):
    """The excitation e in [0, 1] whose activation_derivative(a, e) is ``rate`` (clipped to [0, 1] when no e
    reaches it). da/dt increases with e, so Newton steps on the smooth form, kept inside a bracket that
    bisection shrinks, converge for any smoothing; they start from the unsmoothed inverse."""
    factor = 0.5 + 1.5 * activation
    low, high = 0.0 * rate, 0.0 * rate + 1.0
    e = activation + ca.if_else(rate >= 0, rate * activation_time * factor, rate * deactivation_time / factor)
    for _ in range(steps):
        e = ca.if_else((e > low) * (e < high), e, 0.5 * (low + high))
        switch = 0.5 * ca.tanh(smoothing * (e - activation))
        rate_factor = (switch + 0.5) / (activation_time * factor) + (0.5 - switch) * factor / deactivation_time
        residual = rate_factor * (e - activation) - rate
        low, high = ca.if_else(residual < 0, e, low), ca.if_else(residual < 0, high, e)
        d_switch = 2.0 * smoothing * (0.25 - switch ** 2)
        factor_change = 1.0 / (activation_time * factor) - factor / deactivation_time
        slope = rate_factor + (e - activation) * d_switch * factor_change
        e = e - residual / slope
    return ca.fmin(ca.fmax(e, 0.0), 1.0)


def increases_with_excitation(activation_time=ACTIVATION_TIME, deactivation_time=DEACTIVATION_TIME,
                              smoothing=SMOOTHING, points: int = 201) -> bool:
    """Whether da/dt grows with e at every activation (checked on a grid): then 0 <= e <= 1 is the same as
    da/dt between its values at e = 0 and e = 1. True for OpenSim's smoothing of 10 and below; a much
    sharper switch (20 and above with the default time constants) dips between the two."""
    grid = np.linspace(0.0, 1.0, points)
    a, e = (ca.DM(x.ravel()) for x in np.meshgrid(grid, grid))
    rate = np.array(activation_derivative(a, e, activation_time, deactivation_time, smoothing)).reshape(points, points)
    return bool(np.all(np.diff(rate, axis=0) >= 0.0))
