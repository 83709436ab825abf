"""Tests of bondgraph.expressions: safe parsing of expression text."""

import builtins
import operator
import time

import pytest
import sympy
from hypothesis import HealthCheck, given, reject, settings
from hypothesis import strategies as st

import bondgraph.expressions as expressions
from bondgraph.exceptions import ExpressionError, ModelError
from bondgraph.expressions import (
    KNOWN_CONSTANTS,
    KNOWN_FUNCTIONS,
    expression_to_text,
    free_names,
    parse_equation,
    parse_expression,
)

e, f, r, x, y, z = sympy.symbols("e f r x y z")
EFR = {"e": e, "f": f, "r": r}
XYZ = {"x": x, "y": y, "z": z}


def same(a, b):
    """Structural equality, plus a symbolic check of the difference."""
    return a == b and sympy.simplify(a - b) == 0


# --- exceptions --------------------------------------------------------------


def test_expression_error_is_a_value_error_and_model_error():
    with pytest.raises(ValueError):
        parse_expression("q", names={})
    assert issubclass(ExpressionError, ModelError)


# --- correct parses ----------------------------------------------------------


def test_parses_a_pneumatic_law():
    k, T_S, V, f1, f2 = sympy.symbols("k T_S V f1 f2")
    names = {"k": k, "r": r, "T_S": T_S, "V": V, "f1": f1, "f2": f2, "e": e}
    got = parse_expression("k*r*T_S/V*(f1 - e/(r*T_S)*f2)", names=names)
    assert same(got, k * r * T_S / V * (f1 - e / (r * T_S) * f2))


def test_parses_undefined_functions_given_in_functions():
    phi, psi = sympy.Function("phi_P"), sympy.Function("psi_P")
    u = sympy.Symbol("u_P")
    got = parse_expression("phi_P(e) + psi_P(e)*u_P", names={"e": e, "u_P": u},
                           functions={"phi_P": phi, "psi_P": psi})
    assert same(got, phi(e) + psi(e) * u)


def test_integer_division_stays_exact():
    assert parse_expression("1/3", names={}) == sympy.Rational(1, 3)
    assert parse_expression("2/4*x", names=XYZ) == x / 2


def test_int_becomes_integer_and_float_becomes_float():
    assert parse_expression("7", names={}) == sympy.Integer(7)
    got = parse_expression("0.1", names={})
    assert isinstance(got, sympy.Float) and got == sympy.Float(0.1)


def test_constants_and_float_arithmetic():
    got = parse_expression("pi/4*0.032**2", names={})
    assert got == sympy.pi / 4 * sympy.Float(0.032) ** 2
    assert parse_expression("E", names={}) is sympy.E


def test_names_take_precedence_over_constants():
    young = sympy.Symbol("E")
    assert parse_expression("E*x", names={"E": young, "x": x}) == young * x


def test_names_may_map_to_expressions_and_numbers():
    assert parse_expression("2*x", names={"x": y + 1}) == 2 * y + 2
    assert parse_expression("x + c", names={"x": x, "c": 2}) == x + 2


def test_names_may_be_a_collection_of_strings():
    assert parse_expression("x*y", names=["x", "y"]) == x * y


def test_unary_operators():
    assert parse_expression("-x + +y - -z", names=XYZ) == -x + y + z


def test_negative_numbers_and_powers():
    assert parse_expression("-2**2", names={}) == -4
    assert parse_expression("(-2)**2", names={}) == 4
    assert parse_expression("x**-1", names=XYZ) == 1 / x


def test_surrounding_whitespace_is_ignored():
    assert parse_expression("  \t x + 1 \n", names=XYZ) == x + 1


@pytest.mark.parametrize("name", sorted(KNOWN_FUNCTIONS))
def test_every_known_function_is_callable(name):
    two = name in ("atan2", "min", "max", "Min", "Max")
    text = f"{name}(x, y)" if two else f"{name}(x)"
    want = KNOWN_FUNCTIONS[name](x, y) if two else KNOWN_FUNCTIONS[name](x)
    assert parse_expression(text, names=XYZ) == want


def test_lowercase_aliases():
    assert parse_expression("abs(x) + min(x, y) + max(x, y)", names=XYZ) == (
        sympy.Abs(x) + sympy.Min(x, y) + sympy.Max(x, y))


def test_extra_functions_override_known_ones():
    g = sympy.Function("sin")
    assert parse_expression("sin(x)", names=XYZ, functions={"sin": g}) == g(x)


def test_known_constants():
    assert KNOWN_CONSTANTS == {"pi": sympy.pi, "E": sympy.E}


# --- rejections --------------------------------------------------------------


@pytest.mark.parametrize("text, match", [
    ("x.real", r"attribute access is not allowed \('x\.real'\)"),
    ("x[0]", "subscript is not allowed"),
    ("lambda: 1", "lambda is not allowed"),
    ("[i for i in x]", "comprehension is not allowed"),
    ("{i for i in x}", "comprehension is not allowed"),
    ("{i: 1 for i in x}", "comprehension is not allowed"),
    ("sum(i for i in x)", "unknown function 'sum'"),
    ("sin(i for i in x)", "comprehension is not allowed"),
    ("x if y else z", r"conditional expression \(if/else\) is not allowed"),
    ("x < y", "comparison is not allowed"),
    ("x == y", "comparison is not allowed"),
    ("x and y", "boolean operator"),
    ("x or y", "boolean operator"),
    ("not x", "operator 'not' is not allowed"),
    ("~x", "operator '~' is not allowed"),
    ("sin(*x)", "starred expression is not allowed"),
    ("(y := 1)", r"assignment expression \(:=\) is not allowed"),
    ("f'{x}'", "f-string is not allowed"),
    ("(x, y)", "tuple is not allowed"),
    ("[x]", "list is not allowed"),
    ("{x: y}", "dict is not allowed"),
    ("{x}", "set is not allowed"),
    ("await x", "await is not allowed"),
    ("(yield x)", "yield is not allowed"),
    ("x^2", r"use \*\* for powers"),
    ("x % 2", "operator '%' is not allowed"),
    ("x // 2", "operator '//' is not allowed"),
    ("x @ y", "operator '@' is not allowed"),
    ("x << 1", "operator '<<' is not allowed"),
    ("x | y", r"operator '\|' is not allowed"),
    ("x & y", "operator '&' is not allowed"),
    ("'abc'", "string literal is not allowed"),
    ("b'abc'", "bytes literal is not allowed"),
    ("True", "boolean is not allowed"),
    ("None", "None is not allowed"),
    ("2j", "complex number is not allowed"),
    ("...", "ellipsis is not allowed"),
    ("__x + 1", "dunder names are not allowed"),
    ("__import__('os')", r"dunder names are not allowed \('__import__'\)"),
    ("sin(x, k=1)", "keyword arguments are not allowed"),
    ("sin(**x)", "keyword arguments are not allowed"),
    ("sin(x)(y)", "only named functions can be called"),
    ("(x + 1)(y)", "only named functions can be called"),
    ("x(1)", r"call to unknown function 'x' \('x' is a variable\)"),
    ("q2 + x", r"unknown name 'q2' \(known: x, y, z\)"),
    ("sin + 1", "'sin' is a function, call it as sin"),
    ("1/0", "infinite or undefined"),
    ("x/0", "infinite or undefined"),
    ("log(0)", "infinite or undefined"),
    ("atan2(0, 0)", "infinite or undefined"),
    ("1e999", "number out of range"),
    ("1e308*10", "out of floating-point range"),
    ("sin(x, y)", "cannot apply 'sin'"),
    ("", "empty expression"),
    ("   ", "empty expression"),
    ("x +", "syntax error"),
    ("x = 1", "syntax error"),
    ("import os", "syntax error"),
    ("a\0b", "null bytes"),
])
def test_rejects_forbidden_or_bad_text(text, match):
    with pytest.raises(ExpressionError, match=match):
        parse_expression(text, names=XYZ)


@pytest.mark.parametrize("text, match", [
    ("__import__('os').system('touch /tmp/x')", "attribute access is not allowed"),
    ("open('f', 'w')", "call to unknown function 'open'"),
    ("().__class__", "attribute access is not allowed"),
    ("().__class__.__bases__[0].__subclasses__()", "attribute access is not allowed"),
    ("(lambda: 1)()", "lambda is not allowed"),
    ("os.system", r"attribute access is not allowed \('os\.system'\)"),
    ("eval('1')", "call to unknown function 'eval'"),
    ("exec('1')", "call to unknown function 'exec'"),
    ("getattr(x, 'y')", "call to unknown function 'getattr'"),
    ("sympify('x')", "call to unknown function 'sympify'"),
    ("globals()", "call to unknown function 'globals'"),
    ("Symbol('x')", "call to unknown function 'Symbol'"),
    ("'x'", "string literal is not allowed"),
])
def test_rejects_code_execution_attempts(text, match):
    with pytest.raises(ExpressionError, match=match):
        parse_expression(text, names=XYZ)


@pytest.mark.parametrize("template", [
    "__import__('os').system('touch {path}')",
    "open('{path}', 'w')",
    "exp(open('{path}', 'w'))",
    "x + (lambda: open('{path}', 'w'))()",
    "[open('{path}', 'w') for i in (1,)]",
    "x if open('{path}', 'w') else y",
])
def test_nothing_is_executed(tmp_path, template):
    marker = tmp_path / "marker"
    text = template.format(path=marker)
    with pytest.raises(ExpressionError):
        parse_expression(text, names=XYZ)
    with pytest.raises(ExpressionError):
        free_names(text)
    assert not marker.exists()


def test_no_eval_exec_or_sympify_is_used(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("forbidden call")

    monkeypatch.setattr(builtins, "eval", forbidden)
    monkeypatch.setattr(builtins, "exec", forbidden)
    monkeypatch.setattr(sympy, "sympify", forbidden)
    monkeypatch.setattr(sympy, "parse_expr", forbidden)
    monkeypatch.setattr(sympy.parsing.sympy_parser, "parse_expr", forbidden)
    got = parse_expression("sin(x)**2 + 1/3*pi - abs(y)", names=XYZ)
    assert got == sympy.sin(x) ** 2 + sympy.pi / 3 - sympy.Abs(y)


@pytest.mark.parametrize("text", [
    "(" * 500 + "1" + ")" * 500,
    "-" * 5000 + "1",
    "1+" * 4999 + "1",
    "sin(" * 100 + "x" + ")" * 100,
])
def test_rejects_deep_nesting(text):
    with pytest.raises(ExpressionError, match="nested|too complex"):
        parse_expression(text, names=XYZ)


def test_max_depth_is_enforced():
    text = "+".join(["x"] * 20)
    assert parse_expression(text, names=XYZ) == 20 * x
    with pytest.raises(ExpressionError, match=r"nested too deeply \(more than 10 levels\)"):
        parse_expression(text, names=XYZ, max_depth=10)


def test_rejects_huge_sum_quickly():
    start = time.perf_counter()
    with pytest.raises(ExpressionError, match=r"too long \(200001 characters, at most 10000\)"):
        parse_expression("1+" * 100000 + "1", names={})
    assert time.perf_counter() - start < 1


def test_huge_sum_with_raised_length_limit_does_not_crash():
    with pytest.raises(ExpressionError, match="nested|too complex"):
        parse_expression("1+" * 100000 + "1", names={}, max_length=10**6)


@pytest.mark.parametrize("text, match", [
    ("9**9**9**9", "number too large"),
    ("(2*x)**1000000000", "number too large"),
    ("(sqrt(3)*x)**100000", "number too large"),
    ("2**600", "number too large"),
    ("3**300*3**300", "number too large"),
    ("1" * 200, "integer too large"),
    ("1" * 5000, "syntax error"),
    ("exp(exp(exp(10)))", "argument too large"),
    ("pi**(pi**(pi**10))", "power too large"),
    ("1e300**1e300", "power too large"),
    ("floor(exp(10**6))", "argument too large"),
    ("floor(pi*10**150)", "argument too large"),
])
def test_rejects_number_bombs_quickly(text, match):
    start = time.perf_counter()
    with pytest.raises(ExpressionError, match=match):
        parse_expression(text, names=XYZ)
    assert time.perf_counter() - start < 2


def test_moderate_numbers_are_fine():
    assert parse_expression("2**500", names={}) == sympy.Integer(2) ** 500
    assert parse_expression("floor(exp(20))", names={}) == 485165195


def test_rejects_non_text():
    with pytest.raises(ExpressionError, match="expected text, got int"):
        parse_expression(3, names={})


def test_rejects_bad_names_value_with_type_error():
    with pytest.raises(TypeError, match="must be a sympy object"):
        parse_expression("x", names={"x": "os.system('ls')"})


# --- messages ----------------------------------------------------------------


def test_message_names_where_and_line():
    with pytest.raises(ExpressionError) as info:
        parse_expression("os.system", names={}, where="element 'R1' law", line=12)
    assert str(info.value) == (
        "element 'R1' law, line 12: attribute access is not allowed ('os.system')")


def test_message_lists_all_unknown_names_and_known_ones():
    with pytest.raises(ExpressionError) as info:
        parse_expression("q2 + e*q1", names=EFR, where="parameter 'c'")
    assert str(info.value) == "parameter 'c': unknown names 'q1', 'q2' (known: e, f, r)"


def test_message_for_unknown_function():
    with pytest.raises(ExpressionError) as info:
        parse_expression("open(e)", names=EFR, where="element 'X' law")
    assert str(info.value) == "element 'X' law: call to unknown function 'open'"


def test_syntax_error_message_has_column():
    with pytest.raises(ExpressionError, match=r"syntax error: .*\(column 5\)"):
        parse_expression("x + )", names=XYZ)


@pytest.mark.parametrize("text", ["x.y", "x +\n y", "'a\nb'", "q", "1/0", "sin(x, y)"])
def test_messages_are_one_line(text):
    with pytest.raises(ExpressionError) as info:
        parse_expression(text, names=XYZ, line=3)
    assert "\n" not in str(info.value) and "line 3" in str(info.value)


# --- equations ---------------------------------------------------------------


def test_parse_equation():
    assert parse_equation("e = r*f**2", lhs={"e", "f"}, names=EFR) == ("e", r * f**2)


def test_parse_equation_accepts_a_single_lhs_name():
    assert parse_equation("T_S = 2*r", lhs="T_S", names=EFR) == ("T_S", 2 * r)
    with pytest.raises(ExpressionError, match="left-hand side 'T' is not allowed"):
        parse_equation("T = 2*r", lhs="T_S", names=EFR)


def test_equation_lhs_may_appear_on_rhs_only_if_in_names():
    assert parse_equation("f = f + e", lhs={"f"}, names=EFR) == ("f", f + e)
    with pytest.raises(ExpressionError, match="unknown name 'f'"):
        parse_equation("f = f + e", lhs={"f"}, names={"e": e})


@pytest.mark.parametrize("text, match", [
    ("r*f**2", r"expected an equation 'e = \.\.\.' or 'f = \.\.\.'"),
    ("q = r*f", r"left-hand side 'q' is not allowed; expected 'e = \.\.\.' or 'f = \.\.\.'"),
    ("e = f = r", "chained assignment"),
    ("e, f = r, r", "left-hand side must be one name"),
    ("x.e = r", "left-hand side must be one name"),
    ("e = r; f = r", "expected an equation"),
    ("import os", "expected an equation"),
    ("e += r", "expected an equation"),
    ("e: int = r", "expected an equation"),
    ("e == r", "expected an equation"),
    ("e = os.system('ls')", "attribute access is not allowed"),
    ("e = q", "unknown name 'q'"),
    ("__e = r", "dunder names are not allowed"),
    ("e = ", "syntax error"),
])
def test_parse_equation_rejections(text, match):
    with pytest.raises(ExpressionError, match=match):
        parse_equation(text, lhs={"e", "f"}, names=EFR, where="element 'R1' law")


def test_parse_equation_does_not_execute(tmp_path):
    marker = tmp_path / "marker"
    with pytest.raises(ExpressionError):
        parse_equation(f"e = open('{marker}', 'w')", lhs={"e"}, names=EFR)
    with pytest.raises(ExpressionError):
        parse_equation(f"import os; os.system('touch {marker}')", lhs={"e"}, names=EFR)
    assert not marker.exists()


# --- free_names --------------------------------------------------------------


def test_free_names_lists_variables_not_functions():
    assert free_names("phi_P(e) + psi_P(e)*u_P") == {"e", "u_P"}


def test_free_names_includes_constants_and_unknown_names():
    assert free_names("pi*q + E") == {"pi", "q", "E"}


@pytest.mark.parametrize("text", ["os.system", "x[0]", "'a'", "__x", "x ^ 2", "x +"])
def test_free_names_rejects_like_parse_expression(text):
    with pytest.raises(ExpressionError):
        free_names(text)


# --- expression_to_text ------------------------------------------------------

phi = sympy.Function("phi_P")
ROUND_TRIP = [
    sympy.Abs(x - 1),
    sympy.Min(x, y, 2),
    sympy.Max(x, -y),
    sympy.sign(x) * y,
    phi(x, y) + 1,
    sympy.Rational(1, 3) * x,
    sympy.Rational(-7, 3),
    sympy.Float(0.1) * x,
    sympy.Float(1 / 3),
    sympy.Float(1.5e300) * x,
    sympy.Float(1e-20) + x,
    sympy.Float(-2.5) * x**2,
    sympy.Integer(-3) * x,
    -x - y,
    sympy.pi * x / 4,
    sympy.E**x,
    sympy.sqrt(x) + 1 / sympy.sqrt(y),
    x ** sympy.Rational(-1, 3),
    sympy.Integer(-2) ** x,
    x ** sympy.Float(-0.5),
    sympy.Heaviside(x),
    sympy.Heaviside(x, 0),
    sympy.floor(x) + sympy.ceiling(y),
    sympy.atan2(y, x),
    sympy.I * x + sympy.sqrt(-2),
    sympy.Integer(0),
    sympy.Integer(10) ** 100,
]


@pytest.mark.parametrize("expr", ROUND_TRIP, ids=str)
def test_expression_to_text_round_trip(expr):
    text = expression_to_text(expr)
    back = parse_expression(text, names=XYZ, functions={"phi_P": phi})
    assert back == expr, text


def test_expression_to_text_prints_floats_exactly():
    assert expression_to_text(sympy.Float(0.1)) == "0.1"
    assert expression_to_text(sympy.Float(1 / 3)) == repr(1 / 3)


def test_expression_to_text_accepts_python_numbers():
    assert expression_to_text(2) == "2"
    assert expression_to_text(0.25) == "0.25"


@pytest.mark.parametrize("expr", [
    sympy.oo,
    sympy.zoo * x,
    sympy.nan,
    sympy.Derivative(phi(x), x),
    sympy.Symbol("x y"),
    sympy.Symbol("lambda"),
    sympy.Symbol("__x"),
    sympy.Function("bad name")(x),
    sympy.EulerGamma,
    sympy.Piecewise((x, x > 0), (0, True)),
    sympy.Eq(x, 1),
    "x + 1",
])
def test_expression_to_text_rejects_what_cannot_be_read_back(expr):
    with pytest.raises(ExpressionError, match="cannot write"):
        expression_to_text(expr)


# --- property: printing and parsing back --------------------------------------

SYMBOLS = (x, y, z)
UNARY = sorted({fn for name, fn in KNOWN_FUNCTIONS.items()
                if name not in ("atan2", "min", "max", "Min", "Max")}, key=str)
BINARY_FUNCTIONS = (sympy.atan2, sympy.Min, sympy.Max)
OPERATORS = (operator.add, operator.sub, operator.mul, operator.truediv)

leaves = st.one_of(
    st.sampled_from(SYMBOLS),
    st.integers(-6, 6).map(sympy.Integer),
    st.floats(-1e6, 1e6).filter(lambda v: v == 0 or abs(v) > 1e-6).map(sympy.Float),
)


def _extend(children):
    return st.one_of(
        st.tuples(st.sampled_from(OPERATORS), children, children),
        st.tuples(st.just(operator.pow), children,
                  st.integers(-3, 3).map(sympy.Integer)
                  | st.sampled_from([sympy.Rational(1, 2), sympy.Rational(-2, 3)])
                  | st.sampled_from(SYMBOLS)),
        st.tuples(st.sampled_from(UNARY), children),
        st.tuples(st.sampled_from(BINARY_FUNCTIONS), children, children),
    )


trees = st.recursive(leaves, _extend, max_leaves=10)


def _nesting(expr):
    """Depth of the expression tree (atoms are 0)."""
    return 0 if not expr.args else 1 + max(_nesting(a) for a in expr.args)


def _build(tree):
    if not isinstance(tree, tuple):
        return tree
    fn, *args = tree
    value = fn(*(_build(arg) for arg in args))
    # Keep numbers moderate: sympy itself takes minutes on sinh(sinh(1e6)), and
    # its evalf of a constant nested five deep in pow/log/trig can run for
    # tens of minutes: bound the work by the nesting before evaluating.
    if value.is_number and _nesting(value) > 4:
        reject()
    if value.is_number and not abs(complex(value.evalf(5))) < 1e6:
        reject()
    return value


def _numerically_equal(a, b, points=((0.3, 0.7, 1.1), (1.3, -0.4, 2.2), (-0.8, 1.9, 0.5))):
    for values in points:
        sub = dict(zip(sympy.symbols("x y z"), values))
        try:
            va, vb = complex(a.xreplace(sub).evalf()), complex(b.xreplace(sub).evalf())
        except (TypeError, ValueError):
            return False
        if abs(va - vb) > 1e-9 * (1 + abs(va)):
            return False
    return True


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(trees)
def test_printed_expressions_parse_back_equal(tree):
    try:
        expr = _build(tree)
    except (TypeError, ValueError, ArithmeticError):
        reject()  # e.g. Min of a complex number
    if expr.has(sympy.zoo, sympy.oo, -sympy.oo, sympy.nan):
        reject()
    if any(sympy.Float(float(a)) != a for a in expr.atoms(sympy.Float)):
        reject()  # a float outside double range, e.g. sinh(711.0)
    text = expression_to_text(expr)
    try:
        back = parse_expression(text, names=XYZ, max_depth=200)
    except ExpressionError as error:
        if "too large" in str(error):
            reject()  # documented limits on numeric magnitudes
        raise
    # sympy occasionally leaves its own results unflattened, e.g.
    # Mul(1/2, 2**(2/3), Mul(-1, I**(4/3))); the parsed one is then canonical,
    # and floating-point evaluation order may differ in the last digits
    assert back == expr or sympy.simplify(back - expr) == 0 or _numerically_equal(back, expr), text
    again = expression_to_text(back)
    assert parse_expression(again, names=XYZ, max_depth=200) == back, again


def test_module_exports():
    assert set(expressions.__all__) == {
        "KNOWN_FUNCTIONS", "KNOWN_CONSTANTS", "parse_expression", "parse_equation",
        "expression_to_text", "free_names"}
