"""Muscle metabolic power (W), two models. Every function works on CasADi SX/MX (in the NLP) and on numbers or
DM (reading a solution back): one formula for both.

- Margaria (1968, Int Z angew Physiol 25:339): Ė = P/μ, with the fibre's mechanical power P = −F_fibre·v_fibre
  (> 0 while it shortens under tension), μ = 0.25 while shortening and μ = −1.2 while lengthening.
- Bhargava, Pandy & Anderson (2004, J Biomech 37:81), as OpenSim's ``Bhargava2004SmoothedMuscleMetabolics``
  computes it with ``use_smoothing = true`` (tanh switches) and its defaults: activation, maintenance and
  shortening heat, mechanical work of the contractile element (negative work included), the total per muscle
  never below zero, the heat never below 1 W per kg of muscle; no basal rate.
- The cost of force development (Doke & Kuo 2007, J Exp Biol 210:2390; van der Zee & Kuo 2021, J Exp Biol
  224:jeb233965), which neither of the two prices: Ė = k·F_max·l_opt·(d(f/F_max)/dt)², k in s.
"""

import math

import casadi as ca

MARGARIA_SHORTENING = 0.25      # efficiency of positive work (Margaria 1968)
MARGARIA_LENGTHENING = -1.2     # of negative work: Ė = P/μ > 0 for P < 0
SPECIFIC_TENSION = 0.25e6       # Pa, OpenSim's default
MUSCLE_DENSITY = 1059.7         # kg/m³, OpenSim's default
SLOW_TWITCH_RATIO = 0.5
ACTIVATION_CONSTANTS = (40.0, 133.0)     # W/kg, slow and fast twitch (Bhargava et al. 2004)
MAINTENANCE_CONSTANTS = (74.0, 111.0)    # W/kg
FIBER_LENGTH_CURVE = ((0.0, 0.5), (0.5, 0.5), (1.0, 1.0), (1.5, 0.0), (10.0, 0.0))   # normalized length -> factor
SMOOTHING = 10.0                # OpenSim's velocity, power and heat-rate smoothing (tanh slopes)
MINIMUM_HEAT_RATE = 1.0         # W per kg of muscle (Umberger 2003)
MARGARIA_SMOOTHING = 0.001      # W: the width of the smoothed switch between the two efficiencies

# The settings of the two models as goal parameters (their defaults)
MARGARIA_SETTINGS = {"shortening_efficiency": MARGARIA_SHORTENING, "lengthening_efficiency": MARGARIA_LENGTHENING,
                     "smoothing": MARGARIA_SMOOTHING}
BHARGAVA_SETTINGS = {"slow_twitch_ratio": SLOW_TWITCH_RATIO, "specific_tension": SPECIFIC_TENSION,
                     "density": MUSCLE_DENSITY, "smoothing": SMOOTHING, "fiber_length_smoothing": 0.02,
                     "minimum_heat_rate": True}


def mechanical_power(fiber_force, fiber_velocity):
    """P = −F·v of the fibre (W): > 0 while it shortens (v < 0) under tension."""
    return -fiber_force * fiber_velocity


def margaria_rate(power, shortening=MARGARIA_SHORTENING, lengthening=MARGARIA_LENGTHENING, smoothing=0.0):
    """Ė = P⁺/μ_s + P⁻/μ_l (W) with P⁺ = max(P, 0), P⁻ = min(P, 0), i.e. P/μ with μ = μ_s while shortening
    and μ_l while lengthening. ``smoothing`` ε > 0 (W) replaces the switch by P± = (P ± √(P² + ε²))/2: smooth,
    above the exact rate by at most ε/2 (1/μ_s − 1/μ_l), reached at P = 0."""
    if smoothing > 0:
        root = ca.sqrt(power**2 + smoothing**2)
        positive, negative = 0.5 * (power + root), 0.5 * (power - root)
    else:
        positive, negative = ca.fmax(power, 0), ca.fmin(power, 0)
    return positive / shortening + negative / lengthening


def force_rate_energy(force_steps, dt, capacity, coefficient):
    """J: Σ_i k·W_i Σ_k (Δf̃_ik)²/Δt_k, the time integral of k·W_i·(df̃_i/dt)² by differences between
    consecutive points, with f̃ = f/F_max, W_i = F_max,i·l_opt,i (J) and k = ``coefficient`` (s).
    ``force_steps`` (n, K−1): Δf̃ between consecutive points; ``dt`` (1, K−1) their time steps (s);
    ``capacity`` (n, 1) W_i."""
    per_muscle = force_steps**2 / dt
    return coefficient * ca.sum1(capacity * ca.sum2(per_muscle)) if isinstance(per_muscle, (ca.MX, ca.SX, ca.DM)) \
        else coefficient * float((capacity.reshape(-1, 1) * per_muscle).sum())


def muscle_mass(max_isometric_force: float, optimal_fiber_length: float, specific_tension: float = SPECIFIC_TENSION,
                density: float = MUSCLE_DENSITY) -> float:
    """kg: F_max / σ · ρ · l_opt (OpenSim's estimate when no mass is given)."""
    return max_isometric_force / specific_tension * density * optimal_fiber_length


def muscle_masses(muscles, specific_tension: float = SPECIFIC_TENSION, density: float = MUSCLE_DENSITY):
    """Masses (kg) of iid_pin.model.muscles.Muscle objects, by :func:`muscle_mass`."""
    return [muscle_mass(m.max_isometric_force, m.optimal_fiber_length, specific_tension, density) for m in muscles]


def _switch(condition, left, right, smoothing):
    """OpenSim's tanh conditional: left where condition < 0, right where > 0, blended over ~1/smoothing."""
    return left + (right - left) * (0.5 + 0.5 * ca.tanh(smoothing * condition))


def fiber_length_factor(l_norm, smoothing: float = 0.0):
    """Bhargava's maintenance-heat factor of the normalized fibre length (OpenSim's piecewise-linear curve,
    constant beyond its ends); ``smoothing`` > 0 rounds its corners over about that width in l/l_opt."""
    points = FIBER_LENGTH_CURVE
    value = points[0][1]
    for (x0, y0), (x1, y1) in zip(points[:-1], points[1:]):
        slope = (y1 - y0) / (x1 - x0)
        if smoothing > 0:   # value + slope·(clip(l, x0, x1) − x0), the clip's corners rounded
            lo = 0.5 * (l_norm + x0 + ca.sqrt((l_norm - x0) ** 2 + smoothing**2))
            clipped = 0.5 * (lo + x1 - ca.sqrt((lo - x1) ** 2 + smoothing**2))
        else:
            clipped = ca.fmin(ca.fmax(l_norm, x0), x1)
        value = value + slope * (clipped - x0)
    return value


def bhargava_rate(mass, excitation, l_norm, fiber_velocity, active_force, total_force,
                  slow_twitch: float = SLOW_TWITCH_RATIO, smoothing: float = SMOOTHING, length_smoothing: float = 0.0,
                  minimum_heat: bool = True):
    """Ė of one muscle (W) and its parts (activation, maintenance, shortening heat, mechanical work), as OpenSim's
    Bhargava2004SmoothedMuscleMetabolics with use_smoothing (tanh), the shortening constant 0.25·F (Anderson
    1999), negative work included, negative totals forbidden and the heat floored at 1 W/kg. ``fiber_velocity``
    in m/s (> 0 lengthening); forces along the fibre (N); ``excitation`` 0..1 (with activation bounds only, the
    activation f/N stands for it)."""
    slow = slow_twitch * ca.sin(0.5 * math.pi * excitation)
    fast = (1.0 - slow_twitch) * (1.0 - ca.cos(0.5 * math.pi * excitation))
    activation_heat = mass * (ACTIVATION_CONSTANTS[0] * slow + ACTIVATION_CONSTANTS[1] * fast)
    maintenance_heat = mass * fiber_length_factor(l_norm, length_smoothing) * (
        MAINTENANCE_CONSTANTS[0] * slow + MAINTENANCE_CONSTANTS[1] * fast)
    velocity = fiber_velocity + 1e-16
    alpha = _switch(velocity, 0.25 * total_force, 0.0, smoothing)
    shortening_heat = -alpha * velocity
    work = -active_force * fiber_velocity
    before = activation_heat + maintenance_heat + shortening_heat + work
    shortening_heat = shortening_heat - _switch(-before, 0.0, before, smoothing)
    heat = activation_heat + maintenance_heat + shortening_heat
    if minimum_heat:
        heat = _switch(-heat + MINIMUM_HEAT_RATE * mass, heat, MINIMUM_HEAT_RATE * mass, smoothing)
    return heat + work, (activation_heat, maintenance_heat, shortening_heat, work)
