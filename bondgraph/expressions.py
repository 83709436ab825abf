"""Safe parsing of expression text found in model files.

Model files carry constitutive laws and parameter values as text, such as
``"k*r*T_S/V*(f1 - e/(r*T_S)*f2)"`` or ``"e = r*f**2"``.  Reading a model file
must never execute code from it, so the text is parsed with :mod:`ast` and the
sympy expression is built here from a small whitelist of node types: numbers,
names, ``+ - * / **``, unary ``+``/``-`` and calls of named functions.  Nothing
is passed to ``eval``, ``exec``, ``sympy.sympify`` or ``sympy.parse_expr``.

Every rejection raises :class:`~bondgraph.exceptions.ExpressionError` with a
one-line message naming the place (``where``), the line when known, and what
was found.

Examples
--------
>>> import sympy
>>> e, f, r = sympy.symbols("e f r")
>>> parse_equation("e = r*f**2", lhs={"e", "f"}, names={"f": f, "r": r})
('e', f**2*r)
>>> expression_to_text(parse_expression("pi/4*0.032**2", names={}))
'0.000256*pi'
"""

import ast
import keyword
import math
import threading
import warnings
from collections.abc import Mapping

import sympy
from sympy.calculus.accumulationbounds import AccumBounds
from sympy.core.function import AppliedUndef
from sympy.printing.str import StrPrinter

from bondgraph.exceptions import ExpressionError

#: CPython 3.11's compiler (``ast.parse``, ``compile``) is not safe to run from
#: several threads at once (``SystemError: AST constructor recursion depth
#: mismatch``, seen in a threaded sweep); every parse and compile the toolkit
#: makes holds this lock.
PYTHON_COMPILER_LOCK = threading.RLock()

__all__ = [
    "KNOWN_FUNCTIONS",
    "KNOWN_CONSTANTS",
    "parse_expression",
    "parse_equation",
    "expression_to_text",
    "free_names",
]
# also public (tests/bondgraph/test_expressions.py pins __all__ above):
# check_expression_size, quote, the limits MAX_*, and the reserved names RESERVED_NAMES,
# RESERVED_FUNCTION_NAMES with reserved_name_problem

KNOWN_FUNCTIONS = {
    "sin": sympy.sin, "cos": sympy.cos, "tan": sympy.tan,
    "asin": sympy.asin, "acos": sympy.acos, "atan": sympy.atan, "atan2": sympy.atan2,
    "sinh": sympy.sinh, "cosh": sympy.cosh, "tanh": sympy.tanh,
    "asinh": sympy.asinh, "acosh": sympy.acosh, "atanh": sympy.atanh,
    "exp": sympy.exp, "log": sympy.log, "sqrt": sympy.sqrt,
    "abs": sympy.Abs, "Abs": sympy.Abs, "sign": sympy.sign,
    "min": sympy.Min, "max": sympy.Max, "Min": sympy.Min, "Max": sympy.Max,
    "Heaviside": sympy.Heaviside, "floor": sympy.floor, "ceiling": sympy.ceiling,
    # sympy itself may bring these in, e.g. Abs(exp(x)) -> exp(re(x)):
    "re": sympy.re, "im": sympy.im,
}
"""Functions callable from expression text, by name."""

KNOWN_CONSTANTS = {"pi": sympy.pi, "E": sympy.E}
"""Constants usable in expression text unless ``names`` defines the same name."""

RESERVED_NAMES = {"t": "the time symbol of every model"}
"""Names a model may give to nothing it names (element, signal, state, port,
parameter, function, output): the toolkit reads each as what it says here."""

RESERVED_FUNCTION_NAMES = {**{name: "a built-in function of expressions" for name in KNOWN_FUNCTIONS},
                           "Dt": "the toolkit's time-derivative operator",
                           "Derivative": "the toolkit's time-derivative operator"}
"""Names a model may not give to one of its functions."""


def reserved_name_problem(name, what):
    """Why *name* may not name a model's *what*, or None (one rule for every user name).

    Parameters
    ----------
    name : str
    what : str
        What is named: ``"element"``, ``"input"``, ``"state"``, ``"port"``,
        ``"parameter"``, ``"function"``...

    Examples
    --------
    >>> reserved_name_problem("t", "input")
    "input name 't' is the time symbol of every model: choose another name"
    >>> reserved_name_problem("sqrt", "function")
    "function name 'sqrt' is a built-in function of expressions: choose another name"
    >>> reserved_name_problem("sqrt", "parameter") is None
    True
    """
    meaning = RESERVED_NAMES.get(name)
    if meaning is None and what == "function":
        meaning = RESERVED_FUNCTION_NAMES.get(name)
    if meaning is None:
        return None
    return f"{what} name {name!r} is {meaning}: choose another name"

#: Exact rationals are limited to this many bits (about 1e154): sympy's exact
#: arithmetic on huge numbers (roots, factoring, evalf) can take minutes.
_MAX_NUMBER_BITS = 512
#: Largest abs(x) accepted in exp(x) (and sinh, cosh, numeric powers) for numeric x:
#: towers such as pi**(pi**(pi**10)) make sympy's evalf, hence sign or Max, hang.
_MAX_GROWTH = 10_000
_SNIPPET_LENGTH = 40

#: A numeric exponent of an expression of variables is a rational p/q (a
#: decimal counts as the fraction it writes, 1.5 = 3/2) with abs(p) and q at
#: most this: ``(f + 1)**(10**9)`` or ``f**1.234567891`` would make law
#: inversion and simplification expand or factor huge polynomials.
MAX_EXPONENT = 100
#: Largest polynomial degree an expression may reach once expanded, estimated
#: from its tree (exponents of nested powers multiply, degrees of factors
#: add): twenty nested squares reach 2**20.
MAX_DEGREE = 1_000
#: Largest number of terms an expression may reach once expanded, estimated
#: from its tree (a power of a sum counts its multinomial terms):
#: ``(a + b + c + d + g)**60`` has 635,376.
MAX_EXPANDED_TERMS = 100_000
#: Default budget of :func:`check_expression_size`: the number of nodes of an
#: equation handed to ``sympy.solve``.
MAX_SOLVE_OPS = 2_000
#: Error messages quote at most this many characters of the text at fault.
MAX_QUOTED = 200

_BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_BAD_OPERATORS = {
    ast.Mod: "%", ast.FloorDiv: "//", ast.MatMult: "@", ast.LShift: "<<",
    ast.RShift: ">>", ast.BitOr: "|", ast.BitAnd: "&", ast.Invert: "~", ast.Not: "not",
}
_FORBIDDEN = {
    ast.Attribute: "attribute access", ast.Subscript: "subscript", ast.Slice: "slice",
    ast.Lambda: "lambda", ast.ListComp: "comprehension", ast.SetComp: "comprehension",
    ast.DictComp: "comprehension", ast.GeneratorExp: "comprehension",
    ast.IfExp: "conditional expression (if/else)", ast.Compare: "comparison",
    ast.BoolOp: "boolean operator (and/or)", ast.Starred: "starred expression",
    ast.NamedExpr: "assignment expression (:=)", ast.JoinedStr: "f-string",
    ast.FormattedValue: "f-string", ast.Tuple: "tuple", ast.List: "list",
    ast.Dict: "dict", ast.Set: "set", ast.Await: "await", ast.Yield: "yield",
    ast.YieldFrom: "yield",
}
_LITERALS = {str: "string literal", bytes: "bytes literal", bool: "boolean",
             complex: "complex number", type(None): "None", type(...): "ellipsis"}
_UNDEFINED = (sympy.zoo, sympy.oo, -sympy.oo, sympy.nan)


class _Source:
    """Text being parsed, and how to word errors about it."""

    def __init__(self, text, where, line, max_length):
        self.where, self.line = where, line
        if not isinstance(text, str):
            self.fail(f"expected text, got {type(text).__name__}")
        if len(text) > max_length:
            self.fail(f"text is too long ({len(text)} characters, at most {max_length})")
        if not text.isascii():
            # Python folds identifiers to NFKC: a fullwidth 'ｒ' would be read as 'r'
            column, char = next((k, c) for k, c in enumerate(text, 1) if not c.isascii())
            self.fail(f"non-ASCII character {char!r} (U+{ord(char):04X}) at column {column}: "
                      "expressions are written in ASCII only")
        self.text = text.strip()
        self.shift = len(text) - len(text.lstrip())
        if not self.text:
            self.fail("empty expression")

    def fail(self, what):
        place = self.where if self.line is None else f"{self.where}, line {self.line}"
        raise ExpressionError(f"{place}: {what}")

    def snippet(self, node):
        piece = " ".join((ast.get_source_segment(self.text, node) or "").split())
        if len(piece) > _SNIPPET_LENGTH:
            piece = piece[: _SNIPPET_LENGTH - 3] + "..."
        return f"({piece!r})"

    def parse(self, mode):
        try:
            with PYTHON_COMPILER_LOCK, warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return ast.parse(self.text, mode=mode)
        except SyntaxError as error:
            if "integer string conversion" in str(error.msg):  # Python's 4,300-digit limit
                error.msg = "integer literal too long (more than 4300 digits)"
            where = ""
            if error.offset and error.offset > 0:
                column = error.offset + (self.shift if (error.lineno or 1) == 1 else 0)
                row = f"text line {error.lineno}, " if (error.lineno or 1) > 1 else ""
                where = f" ({row}column {column})"
            self.fail(f"syntax error: {error.msg}{where}")
        except (RecursionError, MemoryError):
            self.fail("expression is too deeply nested or too complex to parse")
        except ValueError as error:
            self.fail(f"cannot parse: {_one_line(error)}")


def _scan(body, src, max_depth, functions=None, names=()):
    """Check the tree below ``body``; return the variable names used.

    Called names are checked against ``functions`` unless it is None.
    """
    variables = []
    stack = [(body, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > max_depth:
            src.fail(f"expression is nested too deeply (more than {max_depth} levels)")
        children = []
        if isinstance(node, ast.BinOp):
            if isinstance(node.op, ast.BitXor):
                src.fail(f"operator '^' is not allowed (use ** for powers) {src.snippet(node)}")
            if type(node.op) not in _BINARY:
                src.fail(f"operator '{_BAD_OPERATORS.get(type(node.op), '?')}' is not allowed "
                         f"{src.snippet(node)}")
            children = [node.left, node.right]
        elif isinstance(node, ast.UnaryOp):
            if not isinstance(node.op, (ast.USub, ast.UAdd)):
                src.fail(f"operator '{_BAD_OPERATORS.get(type(node.op), '?')}' is not allowed "
                         f"{src.snippet(node)}")
            children = [node.operand]
        elif isinstance(node, ast.Constant):
            kind = type(node.value)
            if kind not in (int, float):
                src.fail(f"{_LITERALS.get(kind, kind.__name__)} is not allowed {src.snippet(node)}")
            if kind is float and not math.isfinite(node.value):
                src.fail(f"number out of range {src.snippet(node)}")
            if kind is int and node.value.bit_length() > _MAX_NUMBER_BITS:
                src.fail(f"integer too large (use a float) {src.snippet(node)}")
        elif isinstance(node, ast.Name):
            _check_name(node.id, src)
            variables.append(node.id)
        elif isinstance(node, ast.Call):
            func = node.func
            if not isinstance(func, ast.Name):
                what = _FORBIDDEN.get(type(func))
                if what:
                    src.fail(f"{what} is not allowed {src.snippet(func)}")
                src.fail(f"only named functions can be called {src.snippet(node)}")
            _check_name(func.id, src)
            if functions is not None and func.id not in functions:
                hint = f" ({quote(func.id)} is a variable)" if func.id in names else ""
                src.fail(f"call to unknown function {quote(func.id)}{hint}")
            if node.keywords:
                src.fail(f"keyword arguments are not allowed {src.snippet(node)}")
            children = node.args
        elif type(node) in _FORBIDDEN:
            src.fail(f"{_FORBIDDEN[type(node)]} is not allowed {src.snippet(node)}")
        else:
            src.fail(f"{type(node).__name__} is not allowed {src.snippet(node)}")
        stack.extend((child, depth + 1) for child in reversed(children))
    return variables


def _check_name(name, src):
    if name.startswith("__"):
        src.fail(f"dunder names are not allowed ({quote(name)})")


def quote(text, limit=MAX_QUOTED):
    """*text* quoted for an error message, cut to *limit* characters.

    Control characters are escaped (the message stays on one line) and a
    text longer than *limit* ends with an ellipsis.

    Examples
    --------
    >>> quote("R1")
    "'R1'"
    >>> quote("x" * 1000, limit=10)
    "'xxxxxxx...'"
    >>> print(quote("a" + chr(10) + "b"))
    'a\\nb'
    """
    text = str(text)
    if len(text) > limit:
        text = text[: max(limit - 3, 0)] + "..."
    return repr(text)


def _one_line(error):
    text = " ".join(str(error).split()) or type(error).__name__
    return text if len(text) <= MAX_QUOTED else text[: MAX_QUOTED - 3] + "..."


def _listing(items, limit=20):
    items = sorted(items)
    text = ", ".join(quote(item, 40)[1:-1] for item in items[:limit])
    return text + (f", ... ({len(items)} in all)" if len(items) > limit else "")


def _as_names(names):
    if isinstance(names, Mapping):
        return names
    return {name: sympy.Symbol(name) for name in names}


def _as_sympy(value, name):
    if isinstance(value, sympy.Basic):
        return value
    if isinstance(value, int) and not isinstance(value, bool):
        return sympy.Integer(value)
    if isinstance(value, float):
        return sympy.Float(value)
    raise TypeError(f"names[{name!r}] must be a sympy object, got {type(value).__name__}")


def _too_large(number):
    return max(int(number.p).bit_length(), int(number.q).bit_length()) > _MAX_NUMBER_BITS


def _power_bits(base):
    """Estimated bits of the exact numbers sympy would raise to a power with ``base``."""
    if base.is_Rational:
        return 0 if base in (0, 1, -1) else max(math.log2(abs(base.p)), math.log2(base.q))
    if base.is_Mul:
        return sum(_power_bits(factor) for factor in base.args)
    if base.is_Pow and base.exp.is_Rational:
        return _power_bits(base.base) * abs(base.exp)
    return 0


def _size(value):
    """Approximate absolute value of a numeric sympy value (inf if unknown)."""
    try:
        return abs(complex(value.evalf(5)))
    except (TypeError, ValueError, ArithmeticError):
        return math.inf


def _check_value(value, src, node):
    """Reject a node's value that is infinite, undefined or holds a huge number."""
    number = value.args[0] if (value.is_Mul or value.is_Add) else value
    if number in _UNDEFINED or isinstance(value, AccumBounds):
        src.fail(f"value is infinite or undefined (division by zero?) {src.snippet(node)}")
    if number.is_Rational and _too_large(number):
        src.fail(f"number too large (more than {_MAX_NUMBER_BITS} bits) {src.snippet(node)}")
    if number.is_Float and not math.isfinite(float(number)):
        src.fail(f"number out of floating-point range {src.snippet(node)}")
    return value


def _magnitude(number):
    """|number| as a float for a numeric sympy value, cheaply for rationals and floats."""
    if number.is_Rational:
        try:
            return abs(number.p) / number.q
        except OverflowError:
            return math.inf
    if number.is_Float:
        return abs(float(number))
    return _size(number)


def _exponent_problem(exponent, limit=MAX_EXPONENT, *, decimals_as_fractions=False):
    """Why a numeric *exponent* of an expression of variables is refused, or None.

    Exact rationals p/q need |p|, q <= *limit*.  With *decimals_as_fractions*
    a float counts as the simple fraction it is within 1e-12 (1.4 = 7/5, as
    ``sympy.solve`` reads it), and a float that is none is refused.
    """
    size = _magnitude(exponent)
    if not size <= limit:
        return f"exponent too large (|exponent| at most {limit})"
    if exponent.is_Float and decimals_as_fractions:
        value = float(exponent)
        fraction = sympy.Rational(value).limit_denominator(limit)
        if abs(float(fraction) - value) > 1e-12 * max(abs(value), 1.0):
            return (f"exponent {value!r} is not a fraction p/q with q at most {limit} "
                    "(symbolic solving would need a root of huge degree)")
        exponent = fraction
    if exponent.is_Rational and max(abs(exponent.p), exponent.q) > limit:
        return (f"exponent {exponent.p}/{exponent.q} has a numerator or denominator "
                f"above {limit}")
    return None


def _multinomial_terms(terms, power):
    """Terms of a sum of *terms* terms raised to the integer *power* (as a float)."""
    if power == 0 or terms <= 1:
        return 1.0
    if terms < 1e9 and power <= 10 * MAX_EXPONENT:  # exact: C(terms + power - 1, power)
        count = math.comb(round(terms) + power - 1, power)
        return float(count) if count.bit_length() < 1000 else math.inf
    log = math.lgamma(terms + power) - math.lgamma(power + 1) - math.lgamma(terms)
    return math.exp(log) if log < 700 else math.inf


def _expansion(expr, memo=None):
    """(degree, terms) that *expr* may reach once fully expanded, estimated.

    Degrees of factors add and are multiplied by numeric exponents; terms of
    sums add, of products multiply, and a power of a sum counts its
    multinomial terms.  Function arguments count as if expanded in place.
    Each distinct subexpression is visited once (*memo*, filled here, maps
    them to their estimates), so shared subexpressions cost nothing extra.
    """
    memo = {} if memo is None else memo
    stack = [(expr, False)]
    while stack:
        node, ready = stack.pop()
        if node in memo:
            continue
        args = node.args
        if not ready and args:
            stack.append((node, True))
            stack.extend((arg, False) for arg in args if arg not in memo)
            continue
        if not args:
            memo[node] = (0.0 if node.is_number else 1.0, 1.0)
            continue
        parts = [memo[arg] for arg in args]
        if node.is_Add:
            memo[node] = (max(d for d, _ in parts), math.fsum(t for _, t in parts))
        elif node.is_Mul:
            memo[node] = (math.fsum(d for d, _ in parts), math.prod(t for _, t in parts))
        elif node.is_Pow and node.exp.is_number and not node.base.is_number:
            power = _magnitude(node.exp)
            (degree, terms) = parts[0]
            whole = int(power) if math.isfinite(power) and power == int(power) else math.ceil(power)
            memo[node] = (degree * power, _multinomial_terms(terms, whole))
        elif node.is_number:
            memo[node] = (0.0, 1.0)
        else:  # functions, symbolic powers, derivatives: their arguments expanded in place
            memo[node] = (math.fsum(d for d, _ in parts), math.fsum(t for _, t in parts))
    return memo[expr]


def _growth_problem(expr, max_degree=MAX_DEGREE, max_terms=MAX_EXPANDED_TERMS,
                    max_exponent=MAX_EXPONENT, decimals_as_fractions=False):
    """Why *expr* would grow too large once expanded, or None."""
    memo = {}
    degree, terms = _expansion(expr, memo)
    for node in memo:  # every distinct subexpression once
        if node.is_Pow and node.exp.is_number and not node.base.is_number:
            problem = _exponent_problem(node.exp, max_exponent,
                                        decimals_as_fractions=decimals_as_fractions)
            if problem:
                return problem
    if degree > max_degree:
        return (f"the expression would reach degree {_rounded(degree)} once expanded "
                f"(at most {max_degree}; nested powers multiply their exponents)")
    if terms > max_terms:
        return (f"the expression would reach {_rounded(terms)} terms once expanded "
                f"(at most {max_terms})")
    return None


def _rounded(number):
    return "more than 1e300" if not math.isfinite(number) else f"{number:.3g}"


def check_expression_size(expr, where, *, max_ops=MAX_SOLVE_OPS, max_degree=MAX_DEGREE,
                          max_terms=MAX_EXPANDED_TERMS, max_exponent=MAX_EXPONENT,
                          error=ExpressionError):
    """Refuse an expression too large to hand to ``sympy.solve`` or ``expand``.

    The budget is checked without expanding anything: the number of nodes of
    the expression tree (counting stops at the budget), every numeric
    exponent of an expression of variables (a rational p/q with |p|, q at
    most *max_exponent*; a float counts as the simple fraction it is, and one
    that is no such fraction, like 1.852, is refused: ``sympy.solve`` reads
    it as 463/250 and searches roots of degree 463), and the degree and the
    number of terms the expression would reach once expanded, estimated
    from its tree.

    Parameters
    ----------
    expr : sympy.Basic
        The expression or equation (a ``sympy.Eq`` counts both sides).
    where : str
        Place for the message, e.g. ``"element 'R1' law"``.
    max_ops : int
        Largest number of nodes of the tree (default :data:`MAX_SOLVE_OPS`).
    max_degree, max_terms : int
        Largest estimated degree and number of terms once expanded (defaults
        :data:`MAX_DEGREE` and :data:`MAX_EXPANDED_TERMS`).
    max_exponent : int
        Largest numerator and denominator of a numeric exponent (default
        :data:`MAX_EXPONENT`).
    error : type
        The exception class raised, called with the message: law inversion
        passes :class:`~bondgraph.exceptions.LawInversionError`.

    Raises
    ------
    ExpressionError
        (or *error*) naming *where* and the budget exceeded.

    Examples
    --------
    >>> import sympy
    >>> e, f = sympy.symbols("e f")
    >>> check_expression_size(e - (f + 1)**3, "element 'R1' law")
    >>> check_expression_size(e - (f + 1)**(10**9), "element 'R1' law")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ExpressionError: element 'R1' law: exponent too large (|exponent| at most 100)
    """
    if not isinstance(expr, sympy.Basic):
        raise error(f"{where}: expected a sympy expression, got {type(expr).__name__}")
    count = 0
    for _ in sympy.preorder_traversal(expr):
        count += 1
        if count > max_ops:
            raise error(f"{where}: the expression has more than {max_ops} operations, "
                        "too many to solve symbolically")
    problem = _growth_problem(expr, max_degree, max_terms, max_exponent,
                              decimals_as_fractions=True)
    if problem:
        raise error(f"{where}: {problem}")


def _build(node, env):
    """Build the sympy object for an already scanned node."""
    src = env["src"]
    if isinstance(node, ast.Constant):
        return sympy.Integer(node.value) if isinstance(node.value, int) else sympy.Float(node.value)
    if isinstance(node, ast.Name):
        return env["values"][node.id]
    if isinstance(node, ast.UnaryOp):
        operand = _build(node.operand, env)
        return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.Call):
        name = node.func.id
        function = env["functions"].get(name, KNOWN_FUNCTIONS.get(name))
        args = [_build(arg, env) for arg in node.args]
        if len(args) == 1 and args[0].is_number:
            if function in (sympy.exp, sympy.sinh, sympy.cosh) and _size(args[0]) > _MAX_GROWTH:
                src.fail(f"argument too large {src.snippet(node)}")
            if (function in (sympy.floor, sympy.ceiling) and not args[0].is_Rational
                    and not args[0].is_Float and _size(args[0]) > 2.0**53):
                src.fail(f"argument too large {src.snippet(node)}")
        try:
            return _check_value(function(*args), src, node)
        except ExpressionError:
            raise
        except Exception as error:  # sympy may raise many kinds while evaluating
            src.fail(f"cannot apply '{name}': {_one_line(error)}")
    left, right = _build(node.left, env), _build(node.right, env)
    op = type(node.op)
    if op is ast.Add:
        value = left + right
    elif op is ast.Sub:
        value = left - right
    elif op is ast.Mult:
        value = left * right
    elif op is ast.Div:
        value = left / right
    else:
        if right.is_Rational and _power_bits(left) * abs(right) > _MAX_NUMBER_BITS:
            src.fail(f"number too large (more than {_MAX_NUMBER_BITS} bits) {src.snippet(node)}")
        if right.is_number and not left.is_number:
            problem = _exponent_problem(right)
            if problem:
                src.fail(f"{problem} {src.snippet(node)}")
        if left.is_number and right.is_number and not (left.is_Rational and right.is_Rational):
            base = _size(left)
            growth = 0 if base == 0 else _size(right) * abs(math.log(base))
            if not growth <= _MAX_GROWTH:
                src.fail(f"power too large {src.snippet(node)}")
        value = left**right
    return _check_value(value, src, node)


def _convert(body, src, names, functions, max_depth):
    """Scan, check names and functions, and build the expression for ``body``."""
    names = _as_names(names)
    functions = dict(functions or {})
    for name, function in functions.items():
        if not callable(function):
            raise TypeError(f"functions[{name!r}] must be callable")
    variables = _scan(body, src, max_depth, {**KNOWN_FUNCTIONS, **functions}, names)
    unknown = sorted({n for n in variables if n not in names and n not in KNOWN_CONSTANTS})
    if unknown:
        listed = ", ".join(quote(n) for n in unknown[:20])
        if len(unknown) > 20:
            listed += f", ... ({len(unknown)} in all)"
        hint = ""
        if len(unknown) == 1 and (unknown[0] in KNOWN_FUNCTIONS or unknown[0] in functions):
            hint = f"; '{unknown[0]}' is a function, call it as {unknown[0]}(...)"
        src.fail(f"unknown name{'s' if len(unknown) > 1 else ''} {listed} "
                 f"(known: {_listing(names) or 'none'}){hint}")
    values = {name: KNOWN_CONSTANTS[name] for name in variables if name not in names}
    values.update((name, _as_sympy(names[name], name)) for name in variables if name in names)
    env = {"src": src, "values": values, "functions": functions}
    try:
        expr = _build(body, env)
    except ExpressionError:
        raise
    except (RecursionError, MemoryError):
        src.fail("expression is too deeply nested or too large")
    except Exception as error:  # sympy may raise many kinds while evaluating
        src.fail(f"cannot build expression: {_one_line(error)}")
    for atom in expr.atoms():  # also checks what came in through ``names``
        if atom in _UNDEFINED:
            src.fail(f"value is infinite or undefined ({atom}; division by zero?)")
        if atom.is_Float and not math.isfinite(float(atom)):
            src.fail("number out of floating-point range")
        if atom.is_Rational and _too_large(atom):
            src.fail(f"number too large (more than {_MAX_NUMBER_BITS} bits)")
    problem = _growth_problem(expr)
    if problem:
        src.fail(problem)
    return expr


def parse_expression(text, *, names, functions=None, where="expression", line=None,
                     max_length=10_000, max_depth=60):
    """Parse expression text into a sympy expression, executing nothing.

    Parameters
    ----------
    text : str
        The expression, e.g. ``"phi_P(e) + psi_P(e)*u_P"``.
    names : mapping of str to sympy object, or iterable of str
        Names allowed in the text, each mapped to a Symbol or to an expression
        substituted for it.  A plain collection of strings maps each to a
        Symbol of that name.  ``names`` takes precedence over
        :data:`KNOWN_CONSTANTS` (a parameter may be called ``E``).
    functions : mapping of str to callable, optional
        Extra functions allowed in calls, e.g. ``{"phi_P":
        sympy.Function("phi_P")}``, on top of (and overriding)
        :data:`KNOWN_FUNCTIONS`.
    where : str
        Place of the text, for error messages, e.g. ``"element 'C1' law"``.
    line : int, optional
        Line number in the source file, for error messages.
    max_length : int
        Longest text accepted, in characters.
    max_depth : int
        Deepest nesting of operations accepted.  A chain ``a + b + c``
        nests one level per operator.

    Returns
    -------
    sympy.Expr
        Integers stay exact (``1/3`` is ``Rational(1, 3)``); floats become
        ``sympy.Float``.

    Raises
    ------
    ExpressionError
        For a syntax error, a forbidden construct, an unknown name or
        function, a text too long or nested too deeply, a number too large,
        or a value that is infinite or undefined (``1/0``).

    Examples
    --------
    >>> import sympy
    >>> x, y = sympy.symbols("x y")
    >>> parse_expression("2*x**2 + y/3", names={"x": x, "y": y})
    2*x**2 + y/3
    >>> parse_expression("os.system('ls')", names={}, where="element 'R1' law")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ExpressionError: element 'R1' law: attribute access is not allowed ('os.system')
    """
    src = _Source(text, where, line, max_length)
    return _convert(src.parse("eval").body, src, names, functions, max_depth)


def parse_equation(text, *, lhs, names, functions=None, where="equation", line=None,
                   max_length=10_000, max_depth=60):
    """Parse ``"name = expression"`` where ``name`` is one of ``lhs``.

    Parameters
    ----------
    text : str
        The equation, e.g. ``"e = r*f**2"``.
    lhs : collection of str
        Names accepted on the left-hand side, e.g. ``{"e", "f"}`` (or one name).
    names, functions, where, line, max_length, max_depth
        As for :func:`parse_expression`, applied to the right-hand side.  The
        left-hand name may appear on the right only if it is in ``names``.

    Returns
    -------
    tuple of (str, sympy.Expr)
        The left-hand name and the right-hand expression.

    Raises
    ------
    ExpressionError
        For anything :func:`parse_expression` rejects, a bare expression, a
        left-hand side not in ``lhs``, or more than one statement.

    Examples
    --------
    >>> import sympy
    >>> f, r = sympy.symbols("f r")
    >>> parse_equation("e = r*f**2", lhs={"e", "f"}, names={"f": f, "r": r})
    ('e', f**2*r)
    >>> parse_equation("r*f", lhs={"e"}, names={"f": f, "r": r})
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ExpressionError: equation: expected an equation 'e = ...'
    """
    src = _Source(text, where, line, max_length)
    lhs = {lhs} if isinstance(lhs, str) else set(lhs)
    expected = " or ".join(f"'{name} = ...'" for name in sorted(lhs))
    module = src.parse("exec")
    if len(module.body) != 1 or not isinstance(module.body[0], ast.Assign):
        src.fail(f"expected an equation {expected}")
    statement = module.body[0]
    if len(statement.targets) != 1:
        src.fail("chained assignment is not allowed")
    target = statement.targets[0]
    if not isinstance(target, ast.Name):
        src.fail(f"left-hand side must be one name, {expected} {src.snippet(target)}")
    _check_name(target.id, src)
    if target.id not in lhs:
        src.fail(f"left-hand side {quote(target.id)} is not allowed; expected {expected}")
    return target.id, _convert(statement.value, src, names, functions, max_depth)


def free_names(text, *, where="expression", line=None, max_length=10_000, max_depth=60):
    """Names used as variables in expression text, without building sympy.

    Function names in calls are not included; constants such as ``pi`` are
    (subtract :data:`KNOWN_CONSTANTS` if needed).  Forbidden constructs are
    rejected exactly as by :func:`parse_expression`.

    Parameters
    ----------
    text : str
        The expression.
    where, line, max_length, max_depth
        As for :func:`parse_expression`.

    Returns
    -------
    set of str

    Raises
    ------
    ExpressionError
        For a syntax error or a forbidden construct.

    Examples
    --------
    >>> sorted(free_names("phi_P(e) + psi_P(e)*u_P + pi"))
    ['e', 'pi', 'u_P']
    """
    src = _Source(text, where, line, max_length)
    return set(_scan(src.parse("eval").body, src, max_depth))


class _TextPrinter(StrPrinter):
    """sympy's str printer, with floats printed to full double precision."""

    def _print_Float(self, expr):
        value = float(expr)
        if math.isfinite(value) and sympy.Float(value) == expr:
            return repr(value)
        return super()._print_Float(expr)

    def _print_ImaginaryUnit(self, expr):
        return "sqrt(-1)"


_PRINTABLE_FUNCTIONS = tuple({f for f in KNOWN_FUNCTIONS.values() if isinstance(f, type)})


def _printable_name(name):
    return name.isidentifier() and not keyword.iskeyword(name) and not name.startswith("__")


def expression_to_text(expr):
    """Text that :func:`parse_expression` reads back to an identical expression.

    Floats are printed with all the digits of a double.  Symbols and
    undefined functions print as their names, so reading the text back needs
    ``names`` and ``functions`` that map those names to the same objects.

    Parameters
    ----------
    expr : sympy.Expr or int or float

    Returns
    -------
    str

    Raises
    ------
    ExpressionError
        If the expression holds something the parser does not read, such as
        ``oo``, a ``Derivative`` or a symbol whose name is not an identifier.

    Examples
    --------
    >>> import sympy
    >>> x = sympy.Symbol("x")
    >>> expression_to_text(sympy.Abs(x)**sympy.Rational(1, 3) - 0.1*x)
    '-0.1*x + Abs(x)**(1/3)'
    """
    if isinstance(expr, int) and not isinstance(expr, bool):
        expr = sympy.Integer(expr)
    elif isinstance(expr, float):
        expr = sympy.Float(expr)
    if not isinstance(expr, sympy.Expr):
        raise ExpressionError(f"cannot write {type(expr).__name__} as expression text")
    for node in sympy.preorder_traversal(expr):
        if node.is_Symbol or isinstance(node, AppliedUndef):
            name = node.name if node.is_Symbol else type(node).__name__
            ok = _printable_name(str(node) if node.is_Symbol else name)
        elif node.is_Number:
            ok = node.is_Rational or (node.is_Float and math.isfinite(float(node)))
        else:
            ok = (node.is_Add or node.is_Mul or node.is_Pow or node in (sympy.pi, sympy.E, sympy.I)
                  or isinstance(node, _PRINTABLE_FUNCTIONS))
        if not ok:
            raise ExpressionError(f"cannot write as expression text: '{node}' is not supported")
    return _TextPrinter().doprint(expr)
