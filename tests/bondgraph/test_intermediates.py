"""Named intermediate values behave as their definitions (bondgraph.intermediates).

Checked against the same expressions written flat (small chains), and on a
chain of thousands of intermediates (a continued fraction nested far past
Python's recursion limit if written flat) against a plain float recurrence.
"""

import random

import pytest
import sympy

from bondgraph.intermediates import Intermediate, Namer, definitions, expand, flat_size, has_intermediates, substitute


def _chain(n, xs, named=True):
    """w_k = x_(k mod m) + 1/(1 + w_(k-1)): named (each step an intermediate) or flat."""
    w = xs[0] + 0
    for k in range(1, n):
        value = xs[k % len(xs)] + 1 / (1 + w)
        w = Intermediate(value, f"w{k}") if named else value
    return w


@pytest.mark.parametrize("seed", range(4))
def test_small_chains_match_their_flat_form(seed):
    rng = random.Random(seed)
    xs = sympy.symbols("x0:4")
    named, flat = _chain(9, xs), _chain(9, xs, named=False)
    expr, flat_expr = 3 * named - xs[1] * named**2, 3 * flat - xs[1] * flat**2
    point = {x: sympy.Rational(rng.randint(1, 30), rng.randint(1, 7)) for x in xs}
    assert expr.free_symbols == flat_expr.free_symbols == set(xs)
    assert sympy.simplify(expand(expr) - flat_expr) == 0
    assert flat_size([expand(expr)]) <= flat_size([expr])  # an estimate: sympy merges sums written flat
    assert expr.xreplace(point) == flat_expr.xreplace(point)
    assert expr.subs(xs[2], 5).xreplace(point) == flat_expr.subs(xs[2], 5).xreplace(point)
    for x in xs:
        assert sympy.diff(expr, x).xreplace(point) == sympy.diff(flat_expr, x).xreplace(point)
    partial = {xs[0]: point[xs[0]]}
    assert expand(expr.xreplace(partial)).xreplace(point) == flat_expr.xreplace(point)
    assert substitute([expr], partial)[0].xreplace(point) == flat_expr.xreplace(point)
    numeric = {x: sympy.Float(v) for x, v in point.items()}
    assert float(expr.xreplace({xs[0]: numeric[xs[0]]}).subs(numeric).evalf()) == pytest.approx(
        float(flat_expr.xreplace(numeric)), rel=1e-12)


def _recurrence(n, values):
    expected = values[0]
    for k in range(1, n):
        expected = values[k % len(values)] + 1 / (1 + expected)
    return expected


def test_a_chain_of_thousands_is_walked_in_order_without_recursion():
    xs = sympy.symbols("x0:3")
    n = 1200
    w = _chain(n, xs)
    values = [0.5, 1.5, 2.5]
    point = {x: sympy.Float(v) for x, v in zip(xs, values)}
    assert float(w.xreplace(point)) == pytest.approx(_recurrence(n, values), rel=1e-12)
    partial = w.xreplace({xs[1]: sympy.Float(values[1])})
    assert float(partial.xreplace(point)) == pytest.approx(_recurrence(n, values), rel=1e-12)
    assert w.free_symbols == set(xs) and partial.free_symbols == {xs[0], xs[2]}
    assert len(definitions([w + 1])) == n - 1
    assert flat_size([w], most=5_000) > 5_000  # nested 1200 deep written flat


def test_derivatives_follow_the_chain_rule_through_intermediates():
    """d w / d x0 on a chain of 120 intermediates, against a central difference of the recurrence."""
    xs = sympy.symbols("x0:3")
    n, h = 120, 1e-6
    values = [0.5, 1.5, 2.5]
    w = _chain(n, xs)
    point = {x: sympy.Float(v) for x, v in zip(xs, values)}
    slope = (_recurrence(n, [values[0] + h] + values[1:]) - _recurrence(n, [values[0] - h] + values[1:])) / (2 * h)
    assert float(sympy.diff(w, xs[0]).xreplace(point)) == pytest.approx(slope, rel=1e-5)
    assert sympy.diff(w, sympy.Symbol("elsewhere")) == 0


def test_the_namer_names_only_large_expressions_and_keeps_visible_ones():
    x, y = sympy.symbols("x y")
    big = sum(sympy.symbols("a0:10")) * x
    namer = Namer(visible=(sympy.Derivative,))
    assert namer.name(x + y) == x + y
    assert isinstance(namer.name(big), Intermediate)
    with_derivative = big + sympy.Derivative(sympy.Function("u")(x), x)
    assert namer.name(with_derivative) is with_derivative
    assert has_intermediates([namer.name(big) + 1]) and not has_intermediates([big])
