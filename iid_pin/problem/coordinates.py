"""How each coordinate moves: collocated (the problem's transcription), fixed, prescribed (an expression of
time and parameters) or a Fourier series in time; optionally periodic. A ``[coordinates.NAME]`` table that
is not a joint drives a linear combination of joints (the seed's pedal angle: a sum of joint angles).
See docs/problem_format.md."""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from iid_pin.problem.expressions import expression_names, parse_expression
from iid_pin.transcription.bspline import basis_matrices
from iid_pin.transcription.fourier import fourier_series, inert_coefficients
from iid_pin.transcription.prescribed import prescribed

PARAMETERIZATIONS = ("collocated", "bspline", "fixed", "prescribed", "fourier")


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

    def coefficient_names(self) -> list:
        """Fourier coefficient parameter names, A1..An, B1..Bn prefixed with the coordinate's name."""
        return [f"{self.name}_{c}{i}" for c in "AB" for i in range(1, self.harmonics + 1)]

    def inert(self) -> list:
        return [f"{self.name}_{c}" for c in inert_coefficients(self.harmonics)]


def read_coordinate(name: str, t) -> tuple[CoordinateSpec, list]:
    """A coordinate table and the parameters it declares (Fourier coefficients: free, B1 fixed at 0)."""
    kind = t.string("parameterization", "collocated", choices=PARAMETERIZATIONS)
    combination = t.number_map("combination")
    value = t.number("value", None)
    expression = t.string("expression")
    frequency = t.raw("frequency")
    harmonics = t.number("harmonics", 3, low=1, high=20, integer=True)
    bound = t.number("bound", 1.0, low=0.0)
    guess_a = t.raw("A", [])
    guess_b = t.raw("B", [])
    control_points = t.number("control_points", 12, low=4, high=200, integer=True)
    order = t.number("order", 4, low=2, high=8, integer=True)
    if control_points < order:
        raise t.error("control_points", f"must be >= order ({order})")
    periodic = t.boolean("periodic", False)
    offset = t.number("offset", 0.0)
    t.finish()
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
    if kind != "bspline" and ("control_points" in t.data or "order" in t.data):
        raise t.error("control_points", f"control_points and order are for bspline coordinates, this one is {kind}")
    if periodic and kind not in ("collocated", "bspline"):
        why = {"prescribed": "its motion is given", "fixed": "it does not move",
               "fourier": "a Fourier series is periodic by construction"}[kind]
        raise t.error("periodic", f"a {kind} coordinate cannot also be periodic: {why}")
    if combination and kind in ("collocated", "bspline", "fixed"):
        raise t.error("parameterization", "a combination of joints is driven: use prescribed or fourier")
    spec = CoordinateSpec(name, kind, value, expression, frequency, harmonics, combination, periodic, offset, t.key,
                          control_points, order)
    parameters = []
    if kind == "fourier":
        for label, guesses in (("A", guess_a), ("B", guess_b)):
            if not isinstance(guesses, list) or len(guesses) > harmonics or not all(
                    isinstance(g, (int, float)) and not isinstance(g, bool) for g in guesses):
                raise t.error(label, f"must be a list of at most {harmonics} numbers (coefficient guesses)")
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


def explicit_motion(spec: CoordinateSpec, tau, T, parameters: dict, file):
    """(q, v, a) rows (1, K) of a prescribed or Fourier coordinate; ``parameters``: name -> MX scalar."""
    symbols = dict(parameters)
    if spec.parameterization == "prescribed":
        return prescribed(tau, T, spec.expression, symbols, file, f"{spec.key}.expression")
    frequency = spec.frequency
    if isinstance(frequency, str):
        frequency = parse_expression(frequency, {**symbols, "T": T}, file, f"{spec.key}.frequency")
    names = spec.coefficient_names()
    n = spec.harmonics
    A = ca.vertcat(*[parameters[x] for x in names[:n]])
    B = ca.vertcat(*[parameters[x] for x in names[n:]])
    return fourier_series(np.asarray(tau), T, frequency, A, B)


def bspline_motion(spec: CoordinateSpec, tau, T, lower: float, upper: float, start: float, end: float,
                   guess_q=None):
    """A B-spline coordinate inside any transcription: control points c (decision variables, within the
    joint limits: a clamped spline stays in their convex hull), q = c·B(τ), v = c·B'(τ)/T, a = c·B''(τ)/T².
    Returns (c, lower, upper, guess, (q, v, a)); ``guess_q`` (values at ``tau``) is fitted by least squares,
    else the guess runs straight from ``start`` to ``end``."""
    n = spec.control_points
    B0, B1, B2 = basis_matrices(n, spec.order, np.asarray(tau, float))
    c = ca.MX.sym(f"{spec.name}_control", 1, n)
    rows = (ca.mtimes(c, ca.DM(B0.T)), ca.mtimes(c, ca.DM(B1.T)) / T, ca.mtimes(c, ca.DM(B2.T)) / T**2)
    if guess_q is not None:
        guess, *_ = np.linalg.lstsq(B0, np.asarray(guess_q, float).ravel(), rcond=None)
    else:
        guess = start + (end - start) * np.linspace(0.0, 1.0, n)
    return ca.vec(c), np.full(n, lower), np.full(n, upper), np.clip(guess, lower, upper), rows


def rows_of(Q, combination: dict, names: list) -> ca.MX:
    """Σ_j c_j Q_j as a (1, K) row."""
    total = 0
    for joint, weight in combination.items():
        total = total + weight * Q[names.index(joint), :]
    return total


