"""The Lie-derivative route (relative degrees, zero tests, flat systems) through named intermediates.

State equations and inverses of long chains and ladders refer to named
intermediate values (:mod:`bondgraph.intermediates`): an intermediate is a
symbol to sympy, so ``has(u)`` misses an input inside its definition and
``simplify`` cannot see that two of them are equal.  The relative degrees
found here are checked against an independent route, the derivative
orders of the bicausal inverse (inverted with the default limits, written
flat), on ladders, chains and random models of :mod:`tests.oracle`.
"""

import math
import pathlib
import sys

import numpy as np
import pytest
import sympy
from hypothesis import HealthCheck, assume, given, note, settings

import bondgraph.derivation
import inversion
import inversion.inverse
from bondgraph import C, state_equations
from bondgraph.intermediates import Intermediate, has_intermediates
from bondgraph.writing import dumps
from inversion.flatness import is_identically_zero, lie_analysis
from inversion.inverse import derivative_order

from ..oracle import linear_models

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "benchmarks"))
from algebraic_loops import resistive_ladder, transformer_chain  # noqa: E402

x, y, u = sympy.symbols("x y u")


def nested(depth, seed):
    """An intermediate of *depth* levels whose flat tree has about 3**depth nodes (its values stay
    moderate: w**2/(w + 1) is about w)."""
    w = x + seed
    for k in range(depth):
        w = Intermediate(w * w / (w + 1) + y / (k + 1), f"n{seed}_{k}")
    return w


# ---------------------------------------------------------------- the zero test


def test_zero_test_sees_through_intermediates_without_writing_them_flat():
    # two different intermediates with equal definitions, each 3**30 nodes flat: simplify sees two
    # symbols, the modular evaluation sees the same value
    a, b = nested(30, 0), nested(30, 0)
    assert a != b
    assert is_identically_zero(a - b)
    assert is_identically_zero(a * (x + 1) - a * x - b)
    assert not is_identically_zero(a - b + 2**-40)
    assert not is_identically_zero(a - nested(30, 1))


def test_zero_test_of_a_small_rational_expression_is_exact():
    # 1e-9 absolute screening at floats called this nonzero (values near 2**39 rounded)
    w = Intermediate(sum(x**k / (y + k) for k in range(40)), "w")
    assert is_identically_zero(w * (x + 1) - w * x - w)
    assert not is_identically_zero(w - x)
    assert is_identically_zero(sympy.sqrt(x + 1) ** 2 - x - 1)


def test_zero_test_of_a_large_expression_with_functions_uses_precise_floats():
    a, b = nested(12, 0), nested(12, 0)
    assert is_identically_zero(sympy.exp(a) - sympy.exp(b))
    assert is_identically_zero(sympy.sqrt(a + 1) ** 2 - b - 1)
    assert not is_identically_zero(sympy.exp(a) - sympy.exp(nested(12, 1)))
    assert not is_identically_zero(sympy.sqrt(a) - sympy.sqrt(b) + 1e-20)
    assert is_identically_zero(sympy.sin(sympy.pi * a) - sympy.sin(sympy.pi * b))
    assert not is_identically_zero(sympy.sin(sympy.pi * a) - sympy.cos(sympy.pi * b))


# ---------------------------------------------------------------- relative degrees


def test_an_input_inside_an_intermediate_is_seen():
    inner = Intermediate(u * (x + 2) ** 3 + sum(x**k for k in range(30)), "w")
    lie = lie_analysis([x], [inner], [u], [x])
    assert lie.relative_degrees == [1] and lie.decoupling_rank == 1
    # the input's coefficient is identically 0 through two equal intermediates: no degree 1
    a, b = nested(30, 0), nested(30, 0)
    lie = lie_analysis([x, y], [y, Intermediate(u * (a - b) + x, "z")], [u], [x])
    assert lie.relative_degrees == [None]


def rc_ladder(n):
    bg = resistive_ladder(n)
    bg.add(C("Cend"))
    bg.add_parameter("Cend", 0.8)
    bg.connect(f"P{n}", "Cend")
    return bg


def lie_degree(bg, output, source):
    eqs = state_equations(bg)
    lie = lie_analysis(eqs.states, eqs.rhs, [sympy.Symbol(source)], [eqs.outputs[output]])
    return eqs, lie.relative_degrees[0]


def test_ladder_of_20_cells_with_a_capacitor(monkeypatch):
    eqs, degree = lie_degree(rc_ladder(20), "y", "u")
    assert has_intermediates(list(eqs.rhs))
    assert degree == 1
    # independent route: the bicausal inverse's derivative order (its values, 2e8 nodes written flat,
    # are refused by default before anything is written flat; the order is read through intermediates)
    monkeypatch.setattr(inversion.inverse, "INVERSE_FLAT_LIMIT", 10**12)
    inverse = inversion.invert(rc_ladder(20), ["u"], ["y"])
    assert inverse.intermediates
    assert derivative_order(inverse.inputs["u"], inverse.output_functions["y"]) == 1


@pytest.mark.parametrize("n, flat_limit", [(30, 10), (400, None)])
def test_transformer_chains(n, flat_limit, monkeypatch):
    reference = inversion.invert(transformer_chain(n), ["u"], ["v"])  # default limit (written flat at 30)
    if flat_limit is not None:
        monkeypatch.setattr(bondgraph.derivation, "CHAIN_FLAT_LIMIT", flat_limit)
    eqs, degree = lie_degree(transformer_chain(n), "v", "u")
    assert has_intermediates(list(eqs.rhs) + list(eqs.outputs.values()))
    assert degree == reference.orders["v"] == 1
    assert derivative_order(reference.inputs["u"], reference.output_functions["v"]) == 1


@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(drawn=linear_models(max_storage=6, n_sources=(1, 1), n_detectors=(1, 1)))
def test_random_models_relative_degree_is_the_inverse_order(drawn):
    """Every value of more than 3 nodes named in the state equations; the inverse as usual."""
    bg, source, detector = drawn.bg, drawn.sources[0], drawn.detectors[0]
    note(dumps(bg))
    try:
        inverse = inversion.invert(bg, [source], [detector])
    except bondgraph.BondGraphError:
        assume(False)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(bondgraph.derivation, "CHAIN_FLAT_LIMIT", 0)
        mp.setattr(bondgraph.derivation, "CHAIN_NAME_FROM", 3)
        eqs = state_equations(bg)
    assume(eqs.explicit and not eqs.input_derivatives and detector in eqs.outputs)
    lie = lie_analysis(eqs.states, eqs.rhs, [sympy.Symbol(source)], [eqs.outputs[detector]])
    # the highest derivative of the output in the input the inverse gives (not inverse.orders: the
    # port variables of storage in derivative causality may need one more)
    order = derivative_order(inverse.inputs[source], inverse.output_functions[detector])
    assert lie.relative_degrees == [order]


# ---------------------------------------------------------------- python-control flat systems


@pytest.mark.parametrize("n, flat_limit", [(30, 10), (400, None)])
def test_flat_systems_of_transformer_chains(n, flat_limit, monkeypatch):
    pytest.importorskip("control")
    from inversion.flatsys_export import to_flatsys

    if flat_limit is not None:
        monkeypatch.setattr(bondgraph.derivation, "CHAIN_FLAT_LIMIT", flat_limit)
    inverse = inversion.invert(transformer_chain(n), ["u"], ["v"])
    assert inverse.intermediates
    system = to_flatsys(inverse)
    product = math.prod(1.0 + (k % 3) / 10 for k in range(1, n + 1))
    for v, dv in [(0.5, 2.0), (-1.0, 0.25)]:
        state, force = system.reverse([[v, dv]])
        # closed form: p_m0 = m0 v / prod T, u = Rl prod T v + m0 v' / prod T (m0 = Rl = 1)
        assert state.tolist() == pytest.approx([v / product], rel=1e-12)
        assert force.tolist() == pytest.approx([product * v + dv / product], rel=1e-12)
        (flag,) = system.forward(state, force)
        # v' = (u - Rl prod T v) / prod T loses all its digits to cancellation when prod T is 1e16
        checked = 2 if product < 1e3 else 1
        assert flag.tolist()[:checked] == pytest.approx([v, dv][:checked], rel=1e-9)
