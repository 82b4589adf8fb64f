"""A coordinate prescribed as an expression of time t (and parameters), e.g. "2*pi*cadence/60*t".

The text is parsed once into an SX expression of a scalar t and the parameters it names,
differentiated twice in t, wrapped in one named Function and mapped over the points t = τ·T.
"""

import re

import casadi as ca
import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.base.expressions import expression_names, parse_expression

TIME = "t"
PARAMETER_PREFIX = "p_"   # keeps parameter inputs apart from the outputs q, v, a


def prescribed(tau: np.ndarray, T, expression_text: str, symbols: dict, file=None, key=None):
    """Value, velocity and acceleration rows (1, K) of ``expression_text`` at t = τ·T.

    ``symbols``: parameter name -> value (MX/SX symbol or number); ``t`` is time and may not be
    one of them. T may be an MX symbol. Unknown names raise UserError naming ``file`` and ``key``."""
    function = prescribed_function(expression_text, symbols, file, key)
    tau = np.asarray(tau, dtype=float).reshape(1, -1)
    points = function.map(tau.shape[1])
    names = [name.removeprefix(PARAMETER_PREFIX) for name in function.name_in()[1:]]
    return tuple(points(ca.DM(tau) * T, *(symbols[name] for name in names)))


def prescribed_function(expression_text: str, symbols: dict, file=None, key=None) -> ca.Function:
    """The SX Function (t, p_<name> for each parameter used) -> (q, v, a) of the expression."""
    if TIME in symbols:
        raise UserError(f"{TIME!r} is time in a prescribed motion and cannot be a parameter name", file, key)
    used = sorted(expression_names(expression_text, file, key) - {TIME})
    t = ca.SX.sym(TIME)
    parameters = {name: ca.SX.sym(name, *_shape(symbols[name])) for name in used if name in symbols}
    q = ca.SX(parse_expression(expression_text, {**symbols, TIME: t, **parameters}, file, key))
    if q.shape != (1, 1):
        raise UserError(f"{expression_text!r} must be a scalar, it is {q.shape[0]}x{q.shape[1]}", file, key)
    v = ca.jacobian(q, t)
    a = ca.jacobian(v, t)
    label = re.sub(r"[^A-Za-z0-9]+", "_", str(key or "motion")).strip("_") or "motion"
    return ca.Function(f"prescribed_{label}", [t, *parameters.values()], [q, v, a],
                       [TIME, *(PARAMETER_PREFIX + name for name in parameters)], ["q", "v", "a"])


def _shape(value):
    if isinstance(value, (ca.SX, ca.MX, ca.DM)):
        return value.shape
    return np.asarray(value, dtype=float).reshape(-1, 1).shape
