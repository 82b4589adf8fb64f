"""Safe arithmetic expressions from problem files, turned into CasADi expressions.

A problem file may give a function of time, state and parameters as text, e.g.
``"-(M_offset + (M_offset - M_top)*sin(4*pi*f*t + alpha))"``. Input files never run code: the
text is parsed with :mod:`ast` and only a whitelist of node types is walked.

Allowed: numbers; names given by the caller; the constant ``pi``; unary ``+``/``-``; binary
``+ - * / **``; parentheses; calls of :data:`FUNCTIONS` with positional arguments; and
``if_else(cond, a, b)``, whose first argument (only) is a comparison ``< <= > >=`` (chains such
as ``0 < x < 1`` mean both comparisons hold).
"""

import ast
import math
import operator

import casadi as ca

from iid_pin.base.errors import UserError
from iid_pin.base.toml_reader import suggest

MAX_LENGTH = 2000
MAX_DEPTH = 50
CONSTANTS = {"pi": math.pi}

# name -> (CasADi function, number of arguments)
FUNCTIONS = {
    "sin": (ca.sin, 1), "cos": (ca.cos, 1), "tan": (ca.tan, 1),
    "asin": (ca.asin, 1), "acos": (ca.acos, 1), "atan": (ca.atan, 1), "atan2": (ca.atan2, 2),
    "sinh": (ca.sinh, 1), "cosh": (ca.cosh, 1), "tanh": (ca.tanh, 1),
    "exp": (ca.exp, 1), "log": (ca.log, 1), "sqrt": (ca.sqrt, 1), "abs": (ca.fabs, 1),
    "min": (ca.fmin, 2), "max": (ca.fmax, 2),
    "if_else": (None, 3),
}

_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
           ast.Pow: operator.pow}
_COMPARE = {ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge}
_OTHER_OPERATORS = {ast.FloorDiv: "//", ast.Mod: "%", ast.MatMult: "@", ast.BitAnd: "&", ast.BitOr: "|",
                    ast.BitXor: "^", ast.LShift: "<<", ast.RShift: ">>", ast.Not: "not", ast.Invert: "~",
                    ast.Eq: "==", ast.NotEq: "!=", ast.Is: "is", ast.IsNot: "is not", ast.In: "in",
                    ast.NotIn: "not in"}
_ALLOWED = ("allowed are numbers, names, pi, + - * / **, parentheses and calls of "
            + ", ".join(FUNCTIONS))
_DESCRIPTIONS = {
    ast.Attribute: "attribute access (x.y)", ast.Subscript: "indexing (x[i])", ast.Lambda: "lambda",
    ast.List: "lists", ast.Tuple: "tuples", ast.Dict: "dicts", ast.Set: "sets",
    ast.ListComp: "comprehensions", ast.SetComp: "comprehensions", ast.DictComp: "comprehensions",
    ast.GeneratorExp: "comprehensions", ast.JoinedStr: "f-strings", ast.BoolOp: "'and'/'or'",
    ast.IfExp: "'a if c else b' (write if_else(c, a, b))", ast.NamedExpr: "':='",
    ast.Starred: "'*' unpacking", ast.Await: "await", ast.Yield: "yield", ast.YieldFrom: "yield",
    ast.Slice: "slices", ast.Compare: "comparisons outside the first argument of if_else",
}


def parse_expression(text: str, symbols: dict, file=None, key=None):
    """The CasADi expression that ``text`` describes, with its names taken from ``symbols``
    (SX, MX or numbers); a float when no symbol occurs. Raises UserError on anything not allowed."""
    tree = _parse(text, file, key)
    reserved = sorted(set(symbols) & (set(CONSTANTS) | set(FUNCTIONS)))
    if reserved:
        raise UserError(f"{reserved[0]!r} is reserved (a constant or function) and cannot name a symbol",
                        file, key)
    for name in sorted(_collect_names(tree, file, key)):
        if name not in symbols:
            known = sorted(set(symbols) | set(CONSTANTS))
            raise UserError(f"unknown name {name!r} in {text!r}{suggest(name, known)}; "
                            f"known names: {', '.join(known)}", file, key)
    result = _Builder(symbols, file, key).build(tree.body)
    if isinstance(result, (ca.SX, ca.MX)):
        return result
    value = float(result)
    if not math.isfinite(value):
        raise UserError(f"{text!r} evaluates to {value}", file, key)
    return value


def expression_names(text: str, file=None, key=None) -> set[str]:
    """The free names in ``text`` (not functions, not ``pi``), after checking that it is allowed."""
    return _collect_names(_parse(text, file, key), file, key)


def _parse(text, file, key) -> ast.Expression:
    if not isinstance(text, str):
        raise UserError(f"an expression must be a string, got {text!r}", file, key)
    if len(text) > MAX_LENGTH:
        raise UserError(f"expression is {len(text)} characters long; at most {MAX_LENGTH} are allowed",
                        file, key)
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as error:
        raise UserError(f"not a valid expression: {text!r} ({error.msg})", file, key) from None
    except (RecursionError, MemoryError):
        raise UserError(f"expression is nested too deeply (more than {MAX_DEPTH} levels)", file, key) from None
    _check_depth(tree.body, file, key)
    return tree


def _check_depth(root, file, key):
    stack = [(root, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise UserError(f"expression is nested too deeply (more than {MAX_DEPTH} levels)", file, key)
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node))


def _collect_names(tree, file, key) -> set[str]:
    names = set()

    def lookup(name):
        names.add(name)
        return ca.SX.sym(name)

    _Builder(lookup, file, key).build(tree.body)
    return names


class _Builder:
    """Walks one parsed expression; ``symbols`` is a dict or a function of a name."""

    def __init__(self, symbols, file, key):
        self.lookup = symbols if callable(symbols) else symbols.__getitem__
        self.file = file
        self.key = key

    def error(self, message):
        return UserError(message, self.file, self.key)

    def build(self, node):
        if isinstance(node, ast.Constant):
            return self.constant(node.value)
        if isinstance(node, ast.Name):
            return self.name(node.id)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
            operand = self.build(node.operand)
            return operand if isinstance(node.op, ast.UAdd) else -operand
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            return self.binary(node.op, self.build(node.left), self.build(node.right))
        if isinstance(node, ast.Call):
            return self.call(node)
        op = getattr(node, "op", None)
        if type(op) in _OTHER_OPERATORS:
            raise self.error(f"operator {_OTHER_OPERATORS[type(op)]!r} is not allowed; "
                             "allowed: + - * / ** (and < <= > >= inside if_else)")
        if isinstance(node, ast.Compare):
            other = [op for op in node.ops if type(op) not in _COMPARE]
            if other:
                raise self.error(f"operator {_OTHER_OPERATORS.get(type(other[0]), '?')!r} is not allowed; "
                                 "comparisons are < <= > >=")
        what = _DESCRIPTIONS.get(type(node), type(node).__name__)
        raise self.error(f"not allowed in an expression: {what}; {_ALLOWED}")

    def constant(self, value):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            kind = "text (a string)" if isinstance(value, str) else repr(value)
            raise self.error(f"{kind} is not allowed in an expression; only numbers are")
        try:
            number = float(value)
        except OverflowError:
            raise self.error(f"number {value} is too large") from None
        if not math.isfinite(number):
            raise self.error(f"number {value!r} is not finite")
        return number

    def name(self, name):
        if name in FUNCTIONS:
            raise self.error(f"{name!r} is a function; call it as {name}(...)")
        if name in CONSTANTS:
            return CONSTANTS[name]
        return self.lookup(name)

    def binary(self, op, left, right):
        try:
            result = _BINARY[type(op)](left, right)
        except ZeroDivisionError:
            raise self.error("division by zero") from None
        except OverflowError:
            raise self.error("a number in the expression overflows") from None
        if isinstance(result, complex):
            raise self.error(f"{left!r} ** {right!r} is not a real number")
        return result

    def call(self, node: ast.Call):
        if not isinstance(node.func, ast.Name):
            self.build(node.func)   # the specific complaint about x.f or x[i], if any
            raise self.error(f"only functions named by themselves can be called; {_ALLOWED}")
        name = node.func.id
        if name not in FUNCTIONS:
            raise self.error(f"unknown function {name!r}{suggest(name, FUNCTIONS)}; "
                             f"known functions: {', '.join(FUNCTIONS)}")
        if node.keywords:
            raise self.error(f"keyword arguments are not allowed ({name}(... {node.keywords[0].arg}=...))")
        function, arity = FUNCTIONS[name]
        if len(node.args) != arity:
            raise self.error(f"{name} takes {arity} argument{'s' if arity > 1 else ''}, got {len(node.args)}")
        if name == "if_else":
            condition = self.condition(node.args[0])
            a, b = self.build(node.args[1]), self.build(node.args[2])
            if not isinstance(condition, (ca.SX, ca.MX)):
                return a if condition else b
            return ca.if_else(condition, a, b)
        return function(*(self.build(arg) for arg in node.args))

    def condition(self, node):
        if not isinstance(node, ast.Compare):
            raise self.error("the first argument of if_else must be a comparison (< <= > >=)")
        operands = [self.build(node.left)] + [self.build(c) for c in node.comparators]
        result = None
        for op, left, right in zip(node.ops, operands, operands[1:]):
            if type(op) not in _COMPARE:
                raise self.error(f"operator {_OTHER_OPERATORS.get(type(op), '?')!r} is not allowed; "
                                 "comparisons are < <= > >=")
            test = _COMPARE[type(op)](left, right)
            if result is None:
                result = test
            elif isinstance(result, (ca.SX, ca.MX)) or isinstance(test, (ca.SX, ca.MX)):
                result = ca.logic_and(result, test)
            else:
                result = bool(result) and bool(test)
        return result
