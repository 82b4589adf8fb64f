"""How each coordinate moves: collocated (the problem's transcription), fixed, prescribed (an expression of
time and parameters), a Fourier series or a polynomial in time, or dependent (it follows from loop closures held at every
point); optionally periodic. A ``[coordinates.NAME]`` table that is not a joint drives a linear combination of
joints (the seed's pedal angle: crank + pedal joint angle), at the mesh nodes or, with ``solve_for``, exactly
through one of its joints. See docs/problem_format.md."""

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from iid_pin.base.expressions import expression_names, parse_expression
from iid_pin.base.toml_reader import suggest
from iid_pin.transcription.bspline import basis_matrices
from iid_pin.transcription.fourier import fourier_series, inert_coefficients
from iid_pin.transcription.polynomial import MAX_DEGREE, polynomial_rows
from iid_pin.transcription.prescribed import prescribed

PARAMETERIZATIONS = ("collocated", "bspline", "fixed", "prescribed", "fourier", "polynomial", "dependent")
EXPLICIT = ("prescribed", "fourier", "polynomial")     # moved by an expression of time and parameters


@dataclass
class CoordinateSpec:
    """One ``[coordinates.NAME]`` table."""

    name: str
    parameterization: str
    value: float | None             # fixed
    expression: str | None          # prescribed
    frequency: str | float | None   # fourier: Hz, a number or an expression of parameters and T
    harmonics: int
    combination: dict               # joint -> weight; empty for a joint's own coordinate
    periodic: bool
    offset: float
    key: str
    control_points: int = 12        # bspline
    order: int = 4
    solve_for: str | None = None    # combination: the joint that makes the combination follow its motion exactly
    coefficients_of: str | None = None   # fourier: the coordinate whose coefficients this one shares
    shift: float = 0.0              # fourier: the series at t + shift/f (periods)
    design: bool = False            # bspline: the control points are parameters (spline_design.py)
    start_at_rest: bool = False     # design bspline: the first order − 1 control points are one parameter
    bounds: tuple | None = None     # (lower, upper), rad or m: a collocated joint's range (replacing the URDF's
                                    # limits) or every control point's of a design bspline
    guess: list | None = None       # design bspline: the control points' guesses
    degree: int = 3                 # polynomial: Bernstein degree d (d + 1 coefficients NAME_b0 .. NAME_bd)
    coefficients: list | None = None   # polynomial: the coefficients' guesses (None: from the postures)
    fixed: tuple = ()               # polynomial: indices of the coefficients held at their guesses

    def coefficient_names(self) -> list:
        """Fourier coefficient parameter names, A1..An, B1..Bn prefixed with the name of the coordinate that
        owns them (this one, or ``coefficients_of``)."""
        owner = self.coefficients_of or self.name
        return [f"{owner}_{c}{i}" for c in "AB" for i in range(1, self.harmonics + 1)]

    def inert(self) -> list:
        return [f"{self.name}_{c}" for c in inert_coefficients(self.harmonics)]

    def polynomial_names(self) -> list:
        """Polynomial coefficient parameter names NAME_b0 .. NAME_bd."""
        return [f"{self.name}_b{i}" for i in range(self.degree + 1)]


def read_coordinate(name: str, t) -> tuple[CoordinateSpec, list]:
    """A coordinate table and the parameters it declares (Fourier coefficients: free, B1 fixed at 0; polynomial
    coefficients are declared by the caller, which knows the postures: polynomial_parameters)."""
    kind = t.string("parameterization", "collocated", choices=PARAMETERIZATIONS)
    combination = t.number_map("combination")
    solve_for = t.string("solve_for")
    value = t.number("value", None)
    expression = t.string("expression")
    frequency = t.raw("frequency")
    harmonics = t.number("harmonics", 3, low=1, high=20, integer=True)
    bound = t.number("bound", 1.0, low=0.0)
    guess_a = t.raw("A", [])
    guess_b = t.raw("B", [])
    coefficients_of = t.string("coefficients_of")
    shift = t.number("shift", 0.0, low=-1.0, high=1.0)
    control_points = t.number("control_points", 12, low=4, high=200, integer=True)
    order = t.number("order", 4, low=2, high=8, integer=True)
    if control_points < order:
        raise t.error("control_points", f"must be >= order ({order})")
    periodic = t.boolean("periodic", False)
    offset = t.number("offset", 0.0)
    design = t.boolean("design", False)
    start_at_rest = t.boolean("start_at_rest", False)
    bounds = _bounds(t)
    spline_guess = t.raw("guess")
    degree, coefficients, fixed = _polynomial_keys(t, kind)
    t.finish()
    design_keys = [k for k in ("design", "start_at_rest", "guess") if k in t.data]
    if kind != "bspline" and design_keys:
        raise t.error(design_keys[0], f"{design_keys[0]} is for bspline coordinates, this one is {kind}")
    if bounds is not None and kind not in ("bspline", "polynomial") and (kind != "collocated" or combination):
        raise t.error("bounds", f"bounds are for a collocated joint's own coordinate, design B-spline control "
                                f"points or polynomial coefficients, this one is "
                                f"{'a combination' if combination else kind}")
    if not design and [k for k in design_keys if k != "design"]:
        key = next(k for k in design_keys if k != "design")
        raise t.error(key, f"{key} is for control points that are parameters: add design = true")
    if bounds is not None and kind == "bspline" and not design:
        raise t.error("bounds", "bounds is for control points that are parameters: add design = true")
    if design:
        if bounds is None:
            raise t.error("bounds", "design control points need bounds = [lower, upper] (rad or m): the outer "
                                    "loop scatters its starting designs in them")
        spline_guess = _number_list(t, "guess", spline_guess, control_points, "the control points' guesses")
        if start_at_rest and order < 3:
            raise t.error("start_at_rest", f"order {order} has no acceleration to hold at rest: use order >= 3")
    if kind == "fixed" and value is None:
        raise t.error("value", "a fixed coordinate needs a value (rad or m)")
    if kind != "fixed" and value is not None:
        raise t.error("value", f"value is for fixed coordinates, this one is {kind}")
    if kind == "prescribed":
        if expression is None:
            raise t.error("expression", "a prescribed coordinate needs an expression of t (and parameters)")
        expression_names(expression, t.file, f"{t.key}.expression")
    elif expression is not None:
        raise t.error("expression", f"expression is for prescribed coordinates, this one is {kind}")
    if kind == "fourier":
        if frequency is None:
            raise t.error("frequency", "a Fourier coordinate needs a frequency (Hz): a number or an expression")
        if isinstance(frequency, str):
            expression_names(frequency, t.file, f"{t.key}.frequency")
        elif isinstance(frequency, bool) or not isinstance(frequency, (int, float)) or not frequency > 0:
            raise t.error("frequency", f"must be a number > 0 or an expression, got {frequency!r}")
    elif frequency is not None:
        raise t.error("frequency", f"frequency is for Fourier coordinates, this one is {kind}")
    for key in ("coefficients_of", "shift"):
        if kind != "fourier" and key in t.data:
            raise t.error(key, f"{key} is for Fourier coordinates, this one is {kind}")
    if coefficients_of is not None:
        for key in ("harmonics", "bound", "A", "B"):
            if key in t.data:
                raise t.error(key, f"the coefficients (and their {key}) belong to {coefficients_of!r}")
        if coefficients_of == name:
            raise t.error("coefficients_of", "names this coordinate itself")
    if kind != "bspline" and ("control_points" in t.data or "order" in t.data):
        raise t.error("control_points", f"control_points and order are for bspline coordinates, this one is {kind}")
    if periodic and kind not in ("collocated", "bspline"):
        why = {"prescribed": "its motion is given", "fixed": "it does not move",
               "polynomial": "its ends are its coefficients b0 and bd: tie them with fixed coefficients",
               "fourier": "a Fourier series is periodic by construction",
               "dependent": "it follows its loop closures"}[kind]
        raise t.error("periodic", f"a {kind} coordinate cannot also be periodic: {why}")
    if combination and kind in ("collocated", "bspline", "fixed", "dependent"):
        raise t.error("parameterization", "a combination of joints is driven: use prescribed, fourier or polynomial")
    if solve_for is not None:
        if not combination:
            raise t.error("solve_for", "solve_for is for combinations of joints")
        if solve_for not in combination or combination[solve_for] == 0:
            raise t.error("solve_for", f"{solve_for!r} is not a joint of the combination (with a non-zero weight)")
    spec = CoordinateSpec(name, kind, value, expression, frequency, harmonics, combination, periodic, offset, t.key,
                          control_points, order, solve_for, coefficients_of, shift, design, start_at_rest,
                          bounds, spline_guess, degree, coefficients, fixed)
    parameters = []
    if kind == "fourier" and coefficients_of is None:
        for label, guesses in (("A", guess_a), ("B", guess_b)):
            if not isinstance(guesses, list) or len(guesses) > harmonics or not all(
                    isinstance(g, (int, float)) and not isinstance(g, bool) and np.isfinite(g) for g in guesses):
                raise t.error(label, f"must be a list of at most {harmonics} finite numbers (coefficient guesses)")
        inert = spec.inert()
        for i, pname in enumerate(spec.coefficient_names()):
            guesses = guess_a if i < harmonics else guess_b
            j = i % harmonics
            start = float(guesses[j]) if j < len(guesses) else 0.0
            if pname in inert:
                parameters.append((pname, 0.0, False, 0.0, 0.0))
            else:
                if abs(start) > bound:
                    raise t.error("A" if i < harmonics else "B", f"guess {start} exceeds bound {bound}")
                parameters.append((pname, start, True, -bound, bound))
    return spec, parameters


def _polynomial_keys(t, kind: str) -> tuple:
    """``degree``, ``coefficients`` (guesses) and ``fixed`` (indices held at their guesses) of a polynomial
    coordinate, each checked against the degree; defaults elsewhere (an error naming the key if given)."""
    given = [k for k in ("degree", "coefficients", "fixed") if k in t.data]
    if kind != "polynomial":
        if given:
            raise t.error(given[0], f"{given[0]} is for polynomial coordinates, this one is {kind}")
        return 3, None, ()
    degree = t.raw("degree", 3)
    if isinstance(degree, bool) or not isinstance(degree, int) or not 0 <= degree <= MAX_DEGREE:
        raise t.error("degree", f"must be an integer from 0 to {MAX_DEGREE}, got {degree!r}")
    coefficients = _number_list(t, "coefficients", t.raw("coefficients"), degree + 1,
                                f"the guesses of b0 .. b{degree}")
    fixed = t.raw("fixed", [])
    if not isinstance(fixed, list) or not all(isinstance(i, int) and not isinstance(i, bool) for i in fixed):
        raise t.error("fixed", f"must be a list of coefficient indices (0 .. {degree}), got {fixed!r}")
    outside = [i for i in fixed if not 0 <= i <= degree]
    if outside:
        raise t.error("fixed", f"coefficient index {outside[0]} is not in 0 .. {degree}")
    if len(set(fixed)) != len(fixed):
        raise t.error("fixed", "a coefficient index is listed twice")
    if fixed and coefficients is None:
        raise t.error("fixed", "fixed coefficients are held at their guesses: give coefficients = [...]")
    return degree, coefficients, tuple(sorted(fixed))


def polynomial_parameters(spec: CoordinateSpec, start: float | None, held: bool, end: float | None, t) -> list:
    """(name, guess, free, lower, upper) of each coefficient of a polynomial coordinate. The guesses are the
    file's ``coefficients`` or the straight line from ``start`` to ``end`` (the [initial] and [final_guess]
    postures; a line's Bernstein coefficients are evenly spaced); ``held`` ([initial] holds the start) fixes b0
    at ``start``. Bounds: the file's ``bounds``, else ±10 (rad or m)."""
    lo, hi = spec.bounds or (-10.0, 10.0)
    n = spec.degree + 1
    if spec.coefficients is None:
        first = 0.0 if start is None else start
        last = first if end is None else end
        guess = list(first + (last - first) * np.linspace(0.0, 1.0, n)) if n > 1 else [first]
    else:
        guess = list(spec.coefficients)
    fixed = set(spec.fixed)
    if held and start is not None:
        if spec.coefficients is not None and abs(guess[0] - start) > 1e-6:
            raise t.error("coefficients", f"b0 = q(0) = {guess[0]} must be the held initial posture {start} "
                                          "(initial.posture_deg; list the joint in initial.free to optimize it)")
        guess[0] = start
        fixed.add(0)
    outside = [g for i, g in enumerate(guess) if i not in fixed and not lo <= g <= hi]
    if outside:
        raise t.error("coefficients", f"guess {outside[0]} lies outside bounds = [{lo}, {hi}]")
    return [(name, float(g), i not in fixed, float(g) if i in fixed else lo, float(g) if i in fixed else hi)
            for i, (name, g) in enumerate(zip(spec.polynomial_names(), guess))]


def _number_list(t, key: str, value, size: int, what: str):
    """``value`` as a list of ``size`` finite numbers (None stays None), else an error naming ``key``."""
    if value is None:
        return None
    if not (isinstance(value, list) and len(value) == size and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in value)):
        raise t.error(key, f"must be a list of {size} finite numbers ({what}), got {value!r}")
    return [float(v) for v in value]


def _bounds(t) -> tuple | None:
    """``bounds = [lower, upper]`` (rad or m), lower < upper, or None."""
    value = t.raw("bounds")
    if value is None:
        return None
    if (not isinstance(value, list) or len(value) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in value)):
        raise t.error("bounds", f"must be [lower, upper], two finite numbers (rad or m), got {value!r}")
    if not value[0] < value[1]:
        raise t.error("bounds", f"lower ({value[0]}) must be < upper ({value[1]})")
    return float(value[0]), float(value[1])


def share_coefficients(specs: list, t) -> list:
    """The coordinates with ``coefficients_of`` resolved: the owner must be a Fourier coordinate of the same
    file that owns its coefficients; the sharer takes its number of harmonics. ``t``: the [coordinates] table."""
    owners = {c.name: c for c in specs if c.parameterization == "fourier" and c.coefficients_of is None}
    resolved = []
    for c in specs:
        if c.coefficients_of is not None:
            owner = owners.get(c.coefficients_of)
            if owner is None:
                raise t.error(f"{c.name}.coefficients_of", f"{c.coefficients_of!r} is not a Fourier coordinate with "
                              f"its own coefficients{suggest(c.coefficients_of, owners)}")
            c = replace(c, harmonics=owner.harmonics)
        resolved.append(c)
    return resolved


def explicit_motion(spec: CoordinateSpec, tau, T, parameters: dict, file):
    """(q, v, a) rows (1, K) of a prescribed, Fourier or polynomial coordinate; ``parameters``: name -> MX
    scalar."""
    symbols = dict(parameters)
    if spec.parameterization == "prescribed":
        return prescribed(tau, T, spec.expression, symbols, file, f"{spec.key}.expression")
    if spec.parameterization == "polynomial":
        return polynomial_rows(np.asarray(tau), T, ca.vertcat(*[parameters[x] for x in spec.polynomial_names()]))
    frequency = spec.frequency
    if isinstance(frequency, str):
        frequency = parse_expression(frequency, {**symbols, "T": T}, file, f"{spec.key}.frequency")
    names = spec.coefficient_names()
    n = spec.harmonics
    A = ca.vertcat(*[parameters[x] for x in names[:n]])
    B = ca.vertcat(*[parameters[x] for x in names[n:]])
    return fourier_series(np.asarray(tau), T, frequency, A, B, spec.shift)


def bspline_motion(spec: CoordinateSpec, tau, T, lower: float, upper: float, start: float, end: float,
                   guess_q=None):
    """A B-spline coordinate inside any transcription: control points c (decision variables, within the
    joint limits: a clamped spline stays in their convex hull), q = c·B(τ), v = c·B'(τ)/T, a = c·B''(τ)/T².
    Returns (c, lower, upper, guess, (q, v, a)); ``guess_q`` (values at ``tau``) is fitted by least squares,
    else the guess runs straight from ``start`` to ``end``."""
    n = spec.control_points
    c = ca.MX.sym(f"{spec.name}_control", 1, n)
    rows = spline_rows(spec, tau, T, c)
    if guess_q is not None:
        B0 = basis_matrices(n, spec.order, np.asarray(tau, float))[0]
        guess, *_ = np.linalg.lstsq(B0, np.asarray(guess_q, float).ravel(), rcond=None)
    else:
        guess = start + (end - start) * np.linspace(0.0, 1.0, n)
    return ca.vec(c), np.full(n, lower), np.full(n, upper), np.clip(guess, lower, upper), rows


def spline_rows(spec: CoordinateSpec, tau, T, c) -> tuple:
    """(q, v, a) rows (1, K) of the clamped B-spline with control points ``c`` (1, n) at ``tau``."""
    B0, B1, B2 = basis_matrices(spec.control_points, spec.order, np.asarray(tau, float))
    return ca.mtimes(c, ca.DM(B0.T)), ca.mtimes(c, ca.DM(B1.T)) / T, ca.mtimes(c, ca.DM(B2.T)) / T**2


def rows_of(Q, combination: dict, names: list) -> ca.MX:
    """Σ_j c_j Q_j as a (1, K) row."""
    total = 0
    for joint, weight in combination.items():
        total = total + weight * Q[names.index(joint), :]
    return total


