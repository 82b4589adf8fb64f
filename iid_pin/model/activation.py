"""First-order activation dynamics driven by excitation: the smooth form of De Groote et al. (2016),
Ann Biomed Eng 44:2922, as OpenSim's DeGrooteFregly2016Muscle implements it."""

import casadi as ca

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
