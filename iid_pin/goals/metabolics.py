"""Metabolic-energy goals: ∫ Σ_i Ė_i dt (J) over the muscles of a muscles element, Ė from
iid_pin.model.metabolics (Margaria 1968, or Bhargava et al. 2004 as OpenSim smooths it)."""

import casadi as ca
import numpy as np

from iid_pin.model.metabolics import (BHARGAVA_SETTINGS, MARGARIA_SETTINGS, bhargava_rate, force_rate_energy,
                                      margaria_rate, mechanical_power, muscle_masses)


def check_margaria(params) -> tuple:
    """(μ shortening, μ lengthening, ε) of a goal's parameters, or a KeyError saying which is wrong."""
    mu_s, mu_l, eps = params["shortening_efficiency"], params["lengthening_efficiency"], params["smoothing"]
    if not 0 < mu_s <= 1:
        raise KeyError(f"shortening_efficiency must lie in (0, 1] (Margaria: 0.25), got {mu_s}")
    if not mu_l < 0:
        raise KeyError(f"lengthening_efficiency must be < 0: Ė = P/μ with P < 0 while the muscle lengthens, so "
                       f"a negative μ makes the cost of negative work positive (Margaria: -1.2), got {mu_l}")
    if eps < 0:
        raise KeyError(f"smoothing must be >= 0 W, got {eps}")
    return mu_s, mu_l, eps


def check_bhargava(params) -> dict:
    """The Bhargava goal's settings, or a KeyError saying which is wrong."""
    for key, low, high in (("slow_twitch_ratio", 0.0, 1.0), ("specific_tension", 1e3, 1e8), ("density", 1.0, 1e5),
                           ("smoothing", 1e-3, 1e6), ("fiber_length_smoothing", 0.0, 1.0)):
        if not low <= params[key] <= high:
            raise KeyError(f"{key} must lie in [{low:g}, {high:g}], got {params[key]}")
    if not isinstance(params["minimum_heat_rate"], bool):
        raise KeyError(f"minimum_heat_rate must be true or false, got {params['minimum_heat_rate']!r}")
    return params


def fiber_power(ctx, muscles):
    """(nm, K) mechanical power of each fibre's contractile part, −F_active·v_fibre (W): the passive fibre
    force is elastic, its work is stored and returned, not paid for by the muscle's metabolism."""
    return mechanical_power(ctx.output(f"{muscles.name}_active_fiber_force"),
                            ctx.output(f"{muscles.name}_fiber_velocity"))


def metabolic_energy(ctx, params):
    """∫ Σ_i Ė_i dt (J), Ė_i = P_i/μ with μ = 0.25 while muscle i shortens and −1.2 while it lengthens
    (Margaria 1968), P_i = −F_i v_i of its fibre's active force; the switch smoothed over ``smoothing`` W."""
    mu_s, mu_l, eps = check_margaria(params)
    muscles = ctx.element("muscle", params.get("muscles"))
    return ctx.integral(ca.sum1(margaria_rate(fiber_power(ctx, muscles), mu_s, mu_l, eps)))


def bhargava_energy(ctx, params):
    """∫ Σ_i Ė_i dt (J) with Bhargava et al.'s (2004) heat and work rates as OpenSim's smoothed model computes
    them; the excitation is the muscles' own (activation dynamics) or f/N (activation bounds)."""
    check_bhargava(params)
    muscles = ctx.element("muscle", params.get("muscles"))
    name = muscles.name
    excitation = ctx.output(muscles.excitation_output() if muscles.activation == "dynamics" else f"{name}_activation")
    l_opt = ca.DM([m.optimal_fiber_length for m in muscles.muscles])
    K = ctx.n_points
    masses = muscle_masses(muscles.muscles, params["specific_tension"], params["density"])
    rate, _ = bhargava_rate(ca.repmat(ca.DM(masses), 1, K), excitation,
                            ctx.output(f"{name}_fiber_length") / ca.repmat(l_opt, 1, K),
                            ctx.output(f"{name}_fiber_velocity"), ctx.output(f"{name}_active_fiber_force"),
                            ctx.output(f"{name}_fiber_force"), params["slow_twitch_ratio"], params["smoothing"],
                            params["fiber_length_smoothing"], params["minimum_heat_rate"])
    return ctx.integral(ca.sum1(rate))


def check_force_rate(params) -> float:
    """The force-rate goal's coefficient k (s), or a KeyError."""
    k = params["coefficient"]
    if isinstance(k, bool) or not isinstance(k, (int, float)) or not k >= 0:
        raise KeyError(f"coefficient must be a number >= 0 (s), got {k!r}")
    return float(k)


def force_rate_cost(ctx, params):
    """∫ Σ_i k·F_max,i·l_opt,i·(d(f_i/F_max,i)/dt)² dt (J): the metabolic cost of developing force (Doke & Kuo
    2007; van der Zee & Kuo 2021), by differences between consecutive points."""
    k = check_force_rate(params)
    muscles = ctx.element("muscle", params.get("muscles"))
    force = ctx.output(f"{muscles.name}_force") / muscles.max_force[:, None]
    dt = ca.DM(np.diff(ctx.tau)).T * ctx.T
    capacity = ca.DM([m.max_isometric_force * m.optimal_fiber_length for m in muscles.muscles])
    return force_rate_energy(force[:, 1:] - force[:, :-1], ca.repmat(dt, force.shape[0], 1), capacity, k)


MARGARIA_PARAMS = {**MARGARIA_SETTINGS, "muscles": None}
BHARGAVA_PARAMS = {**BHARGAVA_SETTINGS, "muscles": None}
FORCE_RATE_PARAMS = {"coefficient": 0.01, "muscles": None}
