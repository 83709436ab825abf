"""Generated code against sympy's own evaluation on random rational expressions.

The first release printed ``x/y**2`` as ``x/y*y`` (a power in a denominator
without parentheses); every case-study quantity with a squared volume in a
denominator was wrong in the generated controller.  These expressions are
drawn to contain small integer powers in numerators and denominators.
"""

import numpy as np
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

from inversion.codegen import compile_function, compile_scalar_function

X, Y, Z = sympy.symbols("x y z")
ATOMS = (X, Y, Z, X + Y, Y * Z + 1)
POINT = {X: 1.3, Y: 2.0, Z: -0.7}


@st.composite
def power_products(draw):
    terms = []
    for _ in range(draw(st.integers(1, 3))):
        factor = sympy.Integer(draw(st.integers(1, 5)))
        for _ in range(draw(st.integers(1, 3))):
            factor *= draw(st.sampled_from(ATOMS)) ** draw(st.integers(-4, 4))
        terms.append(factor)
    return sympy.Add(*terms)


def exact(expr):
    return float(expr.xreplace({k: sympy.Rational(v).limit_denominator(100) for k, v in POINT.items()}))


@settings(max_examples=60, deadline=None)
@given(power_products())
def test_scalar_code_equals_exact_value(expr):
    f = compile_scalar_function([expr], [X, Y, Z])
    (value,) = np.atleast_1d(f(*(float(sympy.Rational(v).limit_denominator(100)) for v in POINT.values())))
    assert value == np.float64(exact(expr)) or abs(value - exact(expr)) <= 1e-12 * max(1.0, abs(exact(expr)))


@settings(max_examples=40, deadline=None)
@given(power_products())
def test_vectorised_code_equals_exact_value(expr):
    f = compile_function({"r": expr}, [X, Y, Z])
    args = [np.full(3, float(sympy.Rational(v).limit_denominator(100))) for v in POINT.values()]
    out = np.asarray(f(*args)["r"], dtype=float).ravel()
    assert np.allclose(out, exact(expr), rtol=1e-12, atol=0)


def test_power_in_a_denominator():
    f = compile_scalar_function([X / Y**2], [X, Y])
    assert float(np.atleast_1d(f(1.0, 2.0))[0]) == 0.25
