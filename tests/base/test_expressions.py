"""Expressions from problem files: right values and derivatives, and nothing outside the whitelist."""

import casadi as ca
import numpy as np
import pytest

from iid_pin.base.errors import UserError
from iid_pin.base.expressions import MAX_DEPTH, MAX_LENGTH, expression_names, parse_expression

FILE, KEY = "problems/pedaling.toml", "crank.resistance"

# name -> (numpy reference, sampler of valid arguments)
NUMPY = {
    "sin": (np.sin, lambda r: [r.uniform(-5, 5)]),
    "cos": (np.cos, lambda r: [r.uniform(-5, 5)]),
    "tan": (np.tan, lambda r: [r.uniform(-1.4, 1.4)]),
    "asin": (np.arcsin, lambda r: [r.uniform(-0.99, 0.99)]),
    "acos": (np.arccos, lambda r: [r.uniform(-0.99, 0.99)]),
    "atan": (np.arctan, lambda r: [r.uniform(-5, 5)]),
    "atan2": (np.arctan2, lambda r: [r.uniform(-5, 5), r.uniform(-5, 5)]),
    "sinh": (np.sinh, lambda r: [r.uniform(-3, 3)]),
    "cosh": (np.cosh, lambda r: [r.uniform(-3, 3)]),
    "tanh": (np.tanh, lambda r: [r.uniform(-3, 3)]),
    "exp": (np.exp, lambda r: [r.uniform(-3, 3)]),
    "log": (np.log, lambda r: [r.uniform(0.01, 10)]),
    "sqrt": (np.sqrt, lambda r: [r.uniform(0.0, 10)]),
    "abs": (np.abs, lambda r: [r.uniform(-5, 5)]),
    "min": (np.minimum, lambda r: [r.uniform(-5, 5), r.uniform(-5, 5)]),
    "max": (np.maximum, lambda r: [r.uniform(-5, 5), r.uniform(-5, 5)]),
}


def _evaluate(text, values, kind=ca.SX):
    """Numeric value of ``text`` with its names as ``kind`` symbols set to ``values``."""
    symbols = {name: kind.sym(name) for name in values}
    expression = parse_expression(text, symbols)
    function = ca.Function("f", list(symbols.values()), [expression])
    return float(function(*values.values()))


@pytest.mark.parametrize("name", sorted(NUMPY))
def test_each_function_matches_numpy(name):
    reference, sample = NUMPY[name]
    rng = np.random.default_rng(len(name))
    for _ in range(20):
        args = sample(rng)
        values = {f"x{i}": a for i, a in enumerate(args)}
        text = f"{name}({', '.join(values)})"
        expected = reference(*args)
        assert _evaluate(text, values) == pytest.approx(expected, rel=1e-12, abs=1e-12)
        assert _evaluate(text, values, ca.MX) == pytest.approx(expected, rel=1e-12, abs=1e-12)
        # with numbers only, the result is a float
        constant = parse_expression(f"{name}({', '.join(repr(a) for a in args)})", {})
        assert isinstance(constant, float) and constant == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_arithmetic_follows_python_precedence():
    rng = np.random.default_rng(1)
    for _ in range(20):
        a, b, c = rng.uniform(0.5, 2.0, 3)
        values = {"a": a, "b": b, "c": c}
        assert _evaluate("a + b*c - a/b", values) == pytest.approx(a + b * c - a / b)
        assert _evaluate("-a**2 + +b", values) == pytest.approx(-(a**2) + b)
        assert _evaluate("a**b**c", values) == pytest.approx(a ** (b**c))
        assert _evaluate("(a - b)*(c + 2*pi)", values) == pytest.approx((a - b) * (c + 2 * np.pi))


def test_crank_torque_value_and_derivatives():
    text = "-(M_offset + (M_offset - M_top)*sin(4*pi*f*t + alpha))"
    names = ["M_offset", "M_top", "f", "t", "alpha"]
    symbols = {n: ca.SX.sym(n) for n in names}
    torque = parse_expression(text, symbols)
    x = ca.vertcat(*symbols.values())
    function = ca.Function("torque", [x], [torque, ca.jacobian(torque, x)])
    rng = np.random.default_rng(2)
    for _ in range(10):
        mo, mt, f, t, al = rng.uniform(-2, 2, 5)
        value, jac = function([mo, mt, f, t, al])
        arg = 4 * np.pi * f * t + al
        expected = [-(1 + np.sin(arg)), np.sin(arg), -(mo - mt) * np.cos(arg) * 4 * np.pi * t,
                    -(mo - mt) * np.cos(arg) * 4 * np.pi * f, -(mo - mt) * np.cos(arg)]
        assert float(value) == pytest.approx(-(mo + (mo - mt) * np.sin(arg)))
        np.testing.assert_allclose(jac.full().ravel(), expected, rtol=1e-12, atol=1e-12)


def test_if_else_selects_branch_and_differentiates_piecewise():
    t = ca.SX.sym("t")
    e = parse_expression("if_else(0 <= t < 1, t**2, 3*t)", {"t": t})
    function = ca.Function("f", [t], [e, ca.jacobian(e, t)])
    for value, expected, slope in [(0.5, 0.25, 1.0), (2.0, 6.0, 3.0), (-1.0, -3.0, 3.0)]:
        got, d = function(value)
        assert float(got) == pytest.approx(expected) and float(d) == pytest.approx(slope)
    assert parse_expression("if_else(2 > 1, 5, 6)", {}) == 5.0
    assert parse_expression("if_else(1 > 2, 5, 6)", {}) == 6.0


def test_numbers_only_give_a_float_and_symbols_may_be_numbers():
    assert parse_expression("2*pi*cadence/60", {"cadence": 90}) == pytest.approx(3 * np.pi)
    assert isinstance(parse_expression("1 + 2", {}), float)


def test_expression_names_are_the_free_names():
    text = "-(M_offset + (M_offset - M_top)*sin(4*pi*f*t + alpha)) + if_else(t < T0, max(v, 0), 0)"
    assert expression_names(text) == {"M_offset", "M_top", "f", "t", "alpha", "T0", "v"}
    assert expression_names("2*pi") == set()


def _error(text, symbols=None):
    with pytest.raises(UserError) as info:
        parse_expression(text, {"x": ca.SX.sym("x"), "t": ca.SX.sym("t")} if symbols is None else symbols,
                         file=FILE, key=KEY)
    message = str(info.value)
    assert FILE in message and KEY in message
    return message


@pytest.mark.parametrize("text, says", [
    ("__import__('os')", "unknown function '__import__'"),
    ("__import__('os').system('true')", "attribute access"),
    ("().__class__", "attribute access"),
    ("x.real", "attribute access"),
    ("[1]", "lists"),
    ("x[0]", "indexing"),
    ("lambda: 1", "lambda"),
    ("sin(x=1)", "keyword arguments"),
    ("'a'", "string"),
    ("f'{x}'", "f-strings"),
    ("[i for i in x]", "comprehensions"),
    ("x if t else 1", "if_else(c, a, b)"),
    ("x and t", "'and'/'or'"),
    ("x // 2", "'//'"),
    ("x % 2", "'%'"),
    ("not x", "'not'"),
    ("x < 1", "comparisons outside"),
    ("sin(x < 1)", "comparisons outside"),
    ("if_else(x == 1, 1, 2)", "'=='"),
    ("if_else(x, 1, 2)", "must be a comparison"),
    ("if_else(x < 1, t < 1, 2)", "comparisons outside"),
    ("True", "True"),
    ("sin", "is a function"),
    ("sin(x, t)", "sin takes 1 argument, got 2"),
    ("min(x)", "min takes 2 arguments, got 1"),
    ("x(1)", "unknown function 'x'"),
    ("sin(x)(1)", "only functions named by themselves"),
    ("(x := 1)", "':='"),
    ("sin(*x)", "unpacking"),
    ("1 +", "not a valid expression"),
    ("", "not a valid expression"),
    ("x = 1", "not a valid expression"),
    ("1/0", "division by zero"),
    ("10.0**400", "overflows"),
    ("(-8)**(1/3)", "not a real number"),
    ("log(-1)", "evaluates to nan"),
    ("1e999", "not finite"),
])
def test_not_allowed_raises_user_error_naming_file_and_key(text, says):
    assert says in _error(text)


def test_unknown_name_lists_known_names_and_suggests():
    message = _error("cadance*t", {"cadence": 1.0, "t": ca.SX.sym("t")})
    assert "unknown name 'cadance'" in message
    assert "did you mean 'cadence'?" in message
    assert "known names: cadence, pi, t" in message


def test_unknown_function_suggests_the_close_one():
    message = _error("sn(t)")
    assert "did you mean 'sin'?" in message and "known functions:" in message
    with pytest.raises(UserError, match="did you mean 'sin'"):
        expression_names("sn(t)", file=FILE, key=KEY)


def test_pi_cannot_be_a_symbol():
    assert "reserved" in _error("2*pi", {"pi": 3.0})


def test_absurd_inputs_fail_clearly():
    assert f"at most {MAX_LENGTH}" in _error("x+" * MAX_LENGTH + "x")
    assert "nested too deeply" in _error("-" * 200 + "x")
    assert "nested too deeply" in _error("sin(" * (MAX_DEPTH + 1) + "x" + ")" * (MAX_DEPTH + 1))
    assert "nested" in _error("(" * 300 + "x" + ")" * 300)   # Python's parser stops at 200
    assert "must be a string" in _error(1.5)
    # a reasonable depth still parses
    assert parse_expression("sin(" * 10 + "0" + ")" * 10, {}) == 0.0
