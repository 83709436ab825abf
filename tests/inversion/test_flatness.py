"""Tests of inversion.flatness: Lie derivatives, relative degrees, linearising laws.

The example models are loaded from ``examples/``; their relative degrees and
decoupling matrices are known in closed form, and the linearising law must
coincide with the bicausal inverse model once the states are written in
terms of the outputs.
"""

from pathlib import Path

import numpy as np
import pytest
import sympy

import bondgraph
from bondgraph import state_equations
from bondgraph.elements import t
from bondgraph.exceptions import InversionError
from inversion import invert
from inversion.flatness import lie_analysis, lie_derivative, linearising_law

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

#: model file -> (inputs, outputs, relative degrees, zero-dynamics dimension)
EXAMPLE_STRUCTURE = {
    "msd_collocated": (["F"], ["v"], [1], 1),
    "two_tanks_h1": (["Q"], ["h1"], [1], 1),
    "two_tanks_h2": (["Q"], ["h2"], [2], 0),
    "dc_motor_speed": (["V"], ["w"], [2], 0),
    "two_by_two": (["F1", "F2"], ["v1", "v2"], [1, 1], 0),
}


def load(name):
    return bondgraph.load(EXAMPLES / f"{name}.toml")


def analysis_of(name, inputs=None, outputs=None):
    spec_inputs, spec_outputs, _, _ = EXAMPLE_STRUCTURE.get(name, (inputs, outputs, None, None))
    inputs, outputs = inputs or spec_inputs, outputs or spec_outputs
    eqs = state_equations(load(name))
    lie = lie_analysis(eqs.states, eqs.rhs, [sympy.Symbol(u) for u in inputs],
                       [eqs.outputs[o] for o in outputs])
    return eqs, lie


def test_lie_derivative_of_a_quadratic():
    x, v, u = sympy.symbols("x v u")
    assert sympy.expand(lie_derivative(x**2 + v, [x, v], [v, u - x]) - (2 * x * v + u - x)) == 0


@pytest.mark.parametrize("name", sorted(EXAMPLE_STRUCTURE))
def test_relative_degrees_and_zero_dynamics(name):
    inputs, _, degrees, zdim = EXAMPLE_STRUCTURE[name]
    eqs, lie = analysis_of(name)
    assert lie.relative_degrees == degrees
    assert lie.total_degree == sum(degrees)
    assert lie.decoupling_rank == len(inputs)
    assert lie.zero_dynamics_dimension == zdim == len(eqs.states) - sum(degrees)
    assert lie.flat == (zdim == 0)
    assert lie.as_dict()["flat"] == lie.flat


@pytest.mark.parametrize("name", sorted(EXAMPLE_STRUCTURE))
def test_derivatives_before_the_relative_degree_do_not_see_the_inputs(name):
    inputs, _, degrees, _ = EXAMPLE_STRUCTURE[name]
    _, lie = analysis_of(name)
    us = [sympy.Symbol(u) for u in inputs]
    for seq, r in zip(lie.derivatives, degrees):
        assert len(seq) == r + 1
        for expr in seq[:-1]:
            assert not expr.free_symbols & set(us)
        assert seq[-1].free_symbols & set(us)


def test_decoupling_matrices_in_closed_form():
    _, lie = analysis_of("dc_motor_speed")
    La, Jrot, kt = sympy.symbols("La Jrot kt")
    assert sympy.simplify(lie.decoupling_matrix - sympy.Matrix([[kt / (La * Jrot)]])) == sympy.zeros(1, 1)
    _, lie = analysis_of("two_by_two")
    m1, m2 = sympy.symbols("m1 m2")
    assert lie.decoupling_matrix == sympy.diag(1 / m1, 1 / m2)
    _, lie = analysis_of("two_tanks_h2")
    C1, C2, R12 = sympy.symbols("C1 C2 R12")
    assert sympy.simplify(lie.decoupling_matrix[0, 0] - 1 / (C1 * C2 * R12)) == 0


def output_derivative(name, order):
    f = sympy.Function(name)(t)
    return f.diff(t, order) if order else f


@pytest.mark.parametrize("name", sorted(EXAMPLE_STRUCTURE))
def test_linearising_law_is_the_inverse_model(name):
    """u(x, w) with x the inverse-model states and w = y^(r) equals the bicausal inverse."""
    inputs, outputs, degrees, _ = EXAMPLE_STRUCTURE[name]
    eqs, lie = analysis_of(name)
    law = linearising_law(lie)
    inv = invert(load(name), inputs, outputs)
    states = {sympy.Symbol(k): v for k, v in inv.states.items()}
    ws = {sympy.Symbol(f"w{i + 1}"): output_derivative(o, r)
          for i, (o, r) in enumerate(zip(outputs, degrees))}
    for u in inputs:
        from_lie = law[sympy.Symbol(u)].xreplace(ws).xreplace(states)
        assert sympy.simplify(from_lie - inv.inputs[u]) == 0


def test_not_invertible_decoupling_matrix_is_singular():
    _, lie = analysis_of("not_invertible", ["F1", "F2"], ["v", "w"])
    assert lie.relative_degrees == [1, 1]
    assert lie.decoupling_rank == 1
    assert lie.zero_dynamics_dimension is None
    assert not lie.flat
    with pytest.raises(InversionError, match="rank 1 for 2 inputs"):
        linearising_law(lie)


def test_output_never_reached_has_no_relative_degree():
    x1, x2, u = sympy.symbols("x1 x2 u")
    lie = lie_analysis([x1, x2], [-x1 + u, -x2], [u], [x2])
    assert lie.relative_degrees == [None]
    assert lie.total_degree is None and lie.zero_dynamics_dimension is None


def test_linearising_law_needs_affine_inputs():
    x, u = sympy.symbols("x u")
    lie = lie_analysis([x], [u**3 + u], [u], [x])
    assert lie.relative_degrees == [1]
    with pytest.raises(InversionError, match="not affine"):
        linearising_law(lie)


@pytest.fixture(scope="module")
def cylinder():
    from pneumatic_case.cylinder.models import control_model, stiffness_expression

    bg = control_model()
    eqs = state_equations(bg)
    us = sympy.symbols("q_P q_N")
    lie = lie_analysis(eqs.states, eqs.rhs, us, [eqs.outputs["y"], stiffness_expression()])
    return bg, eqs, lie


def test_cylinder_outputs_are_flat(cylinder):
    _, eqs, lie = cylinder
    assert lie.relative_degrees == [3, 1]
    assert lie.decoupling_rank == 2
    assert lie.total_degree == len(eqs.states) == 4
    assert lie.flat


def test_cylinder_linearising_law_matches_the_inverse_numerically(cylinder):
    from pneumatic_case.cylinder.models import stiffness_expression

    bg, eqs, lie = cylinder
    law = linearising_law(lie, new_inputs=sympy.symbols("j dK"))
    inv = invert(bg, ["q_P", "q_N"], ["y", "pressure_N"]).with_output(
        "pressure_N", stiffness_expression(), "K")
    y, K = inv.output_functions["y"], inv.output_functions["K"]
    values = inv.parameter_values()
    rng = np.random.default_rng(3)
    for _ in range(3):
        point = {y: rng.uniform(-0.2, 0.2), y.diff(t): rng.uniform(-0.5, 0.5),
                 y.diff(t, 2): rng.uniform(-5, 5), y.diff(t, 3): rng.uniform(-50, 50),
                 K: rng.uniform(2000, 4000), K.diff(t): rng.uniform(-1e4, 1e4)}

        def at(expr):
            derivs = sorted((d for d in point if isinstance(d, sympy.Derivative)),
                            key=lambda d: -d.derivative_count)
            expr = expr.xreplace({d: point[d] for d in derivs}).xreplace({y: point[y], K: point[K]})
            return float(expr.xreplace(values))

        states = {sympy.Symbol(k): at(v) for k, v in inv.states.items() if k in {"p_M", "P_P", "P_N"}}
        states[sympy.Symbol("y")] = point[y]
        ws = {sympy.Symbol("j"): point[y.diff(t, 3)], sympy.Symbol("dK"): point[K.diff(t)]}
        for u in ("q_P", "q_N"):
            from_lie = float(law[sympy.Symbol(u)].xreplace(ws).xreplace(states).xreplace(values))
            assert from_lie == pytest.approx(at(inv.inputs[u]), rel=1e-9)


# ------------------------------------------------------------------ the decoupling rank (issue 15, section 4)


def test_generic_rank_of_matrices_whose_entries_cancel_in_their_sum():
    """A parameter entering one entry with + and another with -: each entry still gets a value."""
    from inversion.flatness import _generic_rank

    a, b, c = sympy.symbols("a b c")
    assert _generic_rank(sympy.Matrix([[a, 0], [0, -a]])) == 2
    assert _generic_rank(sympy.Matrix([[a, b], [-b, -a]])) == 2
    assert _generic_rank(sympy.Matrix([[a, b - c], [c - b, -a]])) == 2
    # a rank that is really deficient stays so, exactly
    assert _generic_rank(sympy.Matrix([[a, -a], [-a, a]])) == 1
    assert _generic_rank(sympy.Matrix([[a * b, -a], [-b * c, c]])) == 1
    # undefined functions (a valve characteristic) and irrational entries
    phi = sympy.Function("phi")(a)
    assert _generic_rank(sympy.Matrix([[phi, 0], [0, -phi]])) == 2
    assert _generic_rank(sympy.Matrix([[sympy.sqrt(a), 0], [0, -sympy.sqrt(a)]])) == 2


def test_generic_rank_refuses_rather_than_reporting_zero():
    from inversion.flatness import _generic_rank

    a = sympy.Symbol("a")
    with pytest.raises(InversionError, match="not finite"):
        _generic_rank(sympy.Matrix([[1 / (a - a), a], [0, 1]]))


def test_decouplable_system_whose_decoupling_entries_cancel_has_a_linearising_law():
    x1, x2, u1, u2, a = sympy.symbols("x1 x2 u1 u2 a")
    lie = lie_analysis([x1, x2], [a * u1 - x2, -a * u2 + x1], [u1, u2], [x1, x2])
    assert lie.decoupling_matrix == sympy.diag(a, -a)
    assert lie.decoupling_rank == 2 and lie.flat
    law = linearising_law(lie)
    w1, w2 = sympy.symbols("w1 w2")
    # the law put into the top derivatives gives the new inputs back
    tops = [seq[-1].xreplace(law) for seq in lie.derivatives]
    assert [sympy.simplify(e) for e in tops] == [w1, w2]


def test_linearising_law_keeps_a_user_symbol_named_like_a_new_input():
    # the mass parameter is called w1, the default name of the first new input: the two merged
    from bondgraph import BondGraph, C, Df, I, OneJunction, R, Se
    from inversion import analyze

    bg = BondGraph("w1_mass", parameters={"w1": 2.0, "b": 0.5, "k": 0.1})
    bg.add(Se("F"), OneJunction("J"), I("mass", parameter="w1"), R("damper", parameter="b"),
           C("spring", parameter="k"), Df("v"))
    for name in ("F", "mass", "damper", "spring", "v"):
        bg.connect(*(("F", "J") if name == "F" else ("J", name)))
    report = analyze(bg, ["F"], ["v"])
    law = linearising_law(report.lie)
    model_symbols = {*report.lie.states, *report.lie.inputs, *map(sympy.Symbol, bg.parameters)}
    new = law[sympy.Symbol("F")].free_symbols - model_symbols
    assert len(new) == 1, law  # one new input, distinct from the parameter w1
    # independent route: with the new input = v'(t), the law is the bicausal inverse
    inv = invert(bg, ["F"], ["v"])
    states = {sympy.Symbol(k): v for k, v in inv.states.items()}
    from_lie = law[sympy.Symbol("F")].xreplace({new.pop(): output_derivative("v", 1)}).xreplace(states)
    assert sympy.simplify(from_lie - inv.inputs["F"]) == 0


def two_masses_pushed_opposite_ways():
    """``F1 -> 1 J1 (I m1, Df v1)`` and ``1 J2 -> F2`` (the source's bond drawn into it), both masses ``m``.

    The decoupling matrix is ``diag(1/m, -1/m)``: its entries cancel in their sum.
    """
    from bondgraph import BondGraph, Df, I, OneJunction, Se

    bg = BondGraph("opposite", parameters={"m": 1.5})
    bg.add(Se("F1"), Se("F2"), OneJunction("J1"), OneJunction("J2"), I("m1", parameter="m"),
           I("m2", parameter="m"), Df("v1"), Df("v2"))
    for a, b in [("F1", "J1"), ("J1", "m1"), ("J1", "v1"), ("J2", "F2"), ("J2", "m2"), ("J2", "v2")]:
        bg.connect(a, b)
    return bg


def test_mimo_model_with_cancelling_decoupling_entries_is_decouplable():
    from inversion import analyze

    bg = two_masses_pushed_opposite_ways()
    report = analyze(bg, ["F1", "F2"], ["v1", "v2"])
    m = sympy.Symbol("m")
    assert report.lie.decoupling_matrix == sympy.diag(1 / m, -1 / m)
    assert report.lie.decoupling_rank == 2
    assert report.lie.flat and report.invertible
    law = linearising_law(report.lie)
    inv = invert(bg, ["F1", "F2"], ["v1", "v2"])
    ws = {sympy.Symbol("w1"): output_derivative("v1", 1), sympy.Symbol("w2"): output_derivative("v2", 1)}
    for u in ("F1", "F2"):
        assert sympy.simplify(law[sympy.Symbol(u)].xreplace(ws) - inv.inputs[u]) == 0
