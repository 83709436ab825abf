"""Derivative notation (sympy, primes, dots) and the notebook displays of inverses and reports."""

import pytest
import sympy

import bondgraph
import inversion
from bondgraph import ModelError, t
from inversion.notation import (derivative_notation, format_expression, get_derivative_notation,
                                latex_expression, set_derivative_notation)

y = sympy.Function("y")(t)
K = sympy.Function("K")(t)


@pytest.mark.parametrize("notation, expected", [
    ("prime", "K' + 2*y' + y'''"),
    ("dot", "K\u0307 + 2*y\u0307 + y\u20db"),
])
def test_derivatives_printed_in_each_notation(notation, expected):
    expr = y.diff(t, 3) + 2 * y.diff(t) + K.diff(t)
    assert format_expression(expr, notation) == expected


def test_sympy_notation_is_sympys_own_text():
    expr = y.diff(t, 2) * K
    assert format_expression(expr, "sympy") == str(expr)
    assert sympy.sympify(format_expression(expr, "sympy"), locals={"y": sympy.Function("y"),
                                                                   "K": sympy.Function("K")}) == expr


def test_high_orders_and_long_names():
    v = sympy.Function("v_load")(t)
    assert format_expression(v.diff(t, 5), "prime") == "v_load^(5)"
    assert format_expression(v.diff(t), "dot") == "v_load_dot"
    assert latex_expression(y.diff(t, 2), "dot") == r"\ddot{y}"
    assert latex_expression(y.diff(t, 2), "prime") == "y''"


def test_notation_setting_is_checked_and_restored():
    assert get_derivative_notation() == "sympy"
    with derivative_notation("prime"):
        assert get_derivative_notation() == "prime"
    assert get_derivative_notation() == "sympy"
    with pytest.raises(ModelError, match="one of sympy, prime, dot"):
        set_derivative_notation("leibniz")


def test_inverse_and_report_display_in_the_chosen_notation():
    bg = bondgraph.BondGraph("m", parameters={"m": 2.0, "b": 0.5})
    bg.add(bondgraph.Se("F"), bondgraph.OneJunction("J"), bondgraph.I("mass", parameter="m"),
           bondgraph.R("damper", parameter="b"), bondgraph.Df("v"))
    bg.connect("F", "J")
    for name in ("mass", "damper", "v"):
        bg.connect("J", name)
    inv = inversion.invert(bg, inputs=["F"], outputs=["v"])
    report = inversion.analyze(bg, inputs=["F"], outputs=["v"])
    with derivative_notation("prime"):
        assert "F = b*v + m*v'" in str(inv)
        assert "F = b*v + m*v'" in str(report)
    with derivative_notation("dot"):
        latex = inv._repr_latex_()
    assert latex.startswith("$\\begin{aligned}") and r"\dot{v}" in latex
    html = report._repr_html_()
    assert "<table>" in html and "structurally invertible" in html and "yes" in html
    assert "flat" in inv._repr_html_()
