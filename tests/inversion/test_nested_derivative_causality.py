"""Nested derivative causality in a loop (issue 15, section 3): derived, not refused.

The hand models put a derivative-causality loop (two springs between the
same masses, one of them forced into derivative causality by the
inversion: the deflection of the other needs its own rate) upstream of a
chain of storage elements in derivative causality, and an inertia on that
chain whose rate needs the *second* derivative of the loop's state.  Each
inverse is checked against the acausal oracle (``G(s)^-1``), a route that
shares no code with the derivation.  The nonlinear loops are checked at
random points against sympy's own differentiation of the hand-eliminated
equations.
"""

import random

import pytest
import sympy

import inversion
from bondgraph import TF, BondGraph, C, De, Df, I, OneJunction, R, Se, Sf, ZeroJunction
from bondgraph.derivation import derive, explicit_rates
from bondgraph.elements import t
from bondgraph.exceptions import LawInversionError
from bondgraph.relations import Dt, Relation

from .. import test_inverse_oracle as routes


def build(name, parameters, elements, bonds):
    bg = BondGraph(name, parameters=parameters)
    bg.add(*elements)
    for tail, head in bonds:
        bg.connect(tail, head)
    return bg


def springs_in_a_loop_behind_a_chain(*, transformer=False, damper=False):
    """``F`` on mC -- spring kBC (with an inertia mw on its node) -- mB -- springs kAB, kz side by side -- mA (v).

    Inverting ``F`` for ``y`` (the velocity of mA): the path puts mA, kAB,
    mB, kBC and mC in derivative causality; kz stays integral and its rate
    needs the rate of kAB's charge, which needs kz's rate (a loop); mw's
    rate needs the second derivative of kz's charge.  *transformer* puts a
    lever between mB and the spring kBC, *damper* a damper on mB.
    """
    params = {"mA": 1.0, "mB": 1.3, "mC": 0.7, "kAB": 0.5, "kz": 0.8, "kBC": 0.6, "mw": 1.7}
    elements = [Se("F"), OneJunction("JC"), I("mC"), ZeroJunction("ZBC"), C("kBC"), I("mw"), OneJunction("JB"),
                I("mB"), ZeroJunction("ZAB"), C("kAB"), ZeroJunction("Zz"), C("kz"), OneJunction("JA"), I("mA"),
                Df("y")]
    bonds = [("F", "JC"), ("JC", "mC"), ("JC", "ZBC"), ("ZBC", "kBC"), ("ZBC", "mw"), ("JB", "mB"),
             ("JB", "ZAB"), ("ZAB", "kAB"), ("ZAB", "JA"), ("JB", "Zz"), ("Zz", "kz"), ("Zz", "JA"),
             ("JA", "mA"), ("JA", "y")]
    if transformer:
        params["n"] = 1.6
        elements += [TF("n"), OneJunction("JL")]
        bonds += [("ZBC", "JL"), ("JL", "n"), ("n", "JB")]
    else:
        bonds.append(("ZBC", "JB"))
    if damper:
        params["b"] = 0.4
        elements.append(R("b"))
        bonds.append(("JB", "b"))
    return build("springs_loop_chain", params, elements, bonds)


def capacitors_in_a_loop_behind_a_ladder():
    """The electrical dual: a source current ``i`` into a ladder whose far node's voltage ``v`` is imposed.

    ``Sf i -> 0 (C3) -> 1 (L3, Cw in series) -> 0 (C2) -> inductors La, Lz side by side -> 0 (C1, De v)``:
    every 1 and 0, I and C, Se and Sf, Df and De of the springs model swapped.
    """
    params = {"C1": 1.1, "C2": 0.9, "C3": 0.6, "La": 0.5, "Lz": 0.8, "L3": 0.7, "Cw": 1.4}
    return build(
        "capacitors_loop_ladder", params,
        [Sf("i"), ZeroJunction("NC"), C("C3"), OneJunction("MBC"), I("L3"), C("Cw"), ZeroJunction("NB"),
         C("C2"), OneJunction("MAB"), I("La"), OneJunction("Mz"), I("Lz"), ZeroJunction("NA"), C("C1"), De("v")],
        [("i", "NC"), ("NC", "C3"), ("NC", "MBC"), ("MBC", "L3"), ("MBC", "Cw"), ("MBC", "NB"), ("NB", "C2"),
         ("NB", "MAB"), ("MAB", "La"), ("MAB", "NA"), ("NB", "Mz"), ("Mz", "Lz"), ("Mz", "NA"), ("NA", "C1"),
         ("NA", "v")],
    )


MODELS = [
    (springs_in_a_loop_behind_a_chain, "F", "y"),
    (lambda: springs_in_a_loop_behind_a_chain(transformer=True, damper=True), "F", "y"),
    (capacitors_in_a_loop_behind_a_ladder, "i", "v"),
]


@pytest.mark.parametrize("model, u, y", MODELS, ids=["springs", "lever and damper", "electrical dual"])
def test_nested_derivative_causality_in_a_loop_is_the_oracle_inverse(model, u, y):
    bg = model()
    inv = inversion.invert(bg, [u], [y])
    notes = inv.causal_model.derivation.notes
    assert any("nested derivative causality solved" in n for n in notes), notes
    assert inv.zero_dynamics
    routes.assert_forward_agrees(bg, [u], [y])
    routes.assert_inverse_agrees(inv, [u], seed=5)


# ------------------------------------------------------------------ the derivation on its own


def random_point(symbols, rng):
    return {s: sympy.Rational(rng.randint(-9, 9), rng.randint(1, 5)) for s in symbols}


def test_a_state_downstream_of_a_nonlinear_loop_gets_the_derivative_of_its_solved_rate():
    """``z' = u - z**3 + Dt(x*z)/2``, ``x' = -x``, ``w' = Dt(Dt(z**2))``: w needs z''.

    Hand elimination: ``z' (1 - x/2) = u - z**3 + x' z/2``; sympy then
    differentiates ``z(t)**2`` twice with that rate, independently of the
    toolkit's expansion.
    """
    x, z, w, u = sympy.symbols("x z w u")
    du = sympy.Symbol("du")
    rates = explicit_rates({z: u - z**3 + Dt(x * z) / 2, x: -x, w: Dt(Dt(z**2))}, {u: du}, "demo")
    X, Z, U = (sympy.Function(n)(t) for n in "xzu")
    z_rate = (U - Z**3 - X * Z / 2) / (1 - X / 2)  # x' = -x
    on_path = {sympy.Derivative(Z, t): z_rate, sympy.Derivative(X, t): -X}
    second = sympy.diff(sympy.diff(Z**2, t).subs(on_path), t).subs(on_path)
    second = second.subs(sympy.Derivative(U, t), du).subs({X: x, Z: z, U: u})
    rng = random.Random(3)
    for _ in range(4):
        point = random_point([x, z, u, du], rng)
        assert rates[z].subs(point) == z_rate.subs({X: x, Z: z, U: u}).subs(point)
        assert sympy.nsimplify(rates[w].subs(point) - second.subs(point)) == 0


def test_a_loop_nested_within_itself_closes_at_first_order():
    """``x1' = Dt(x2 - k Dt(x1)) - x1**3``, ``x2' = Dt(k Dt(x1)) + u``: the second derivatives cancel.

    By hand ``x1' = u - x1**3`` and ``x2' = k x1'' + u``, with x1'' taken by
    sympy from that rate.
    """
    x1, x2, k, u, du = sympy.symbols("x1 x2 k u du")
    derivation = derive([Relation(x1, Dt(x2 - k * Dt(x1)) - x1**3, "rate", "C1"),
                         Relation(x2, Dt(k * Dt(x1)) + u, "rate", "I2")], inputs=[u])
    X1, U = sympy.Function("x1")(t), sympy.Function("u")(t)
    x1_rate = U - X1**3
    x1_second = sympy.diff(x1_rate, t).subs(sympy.Derivative(X1, t), x1_rate)
    x2_rate = (k * x1_second + U).subs(sympy.Derivative(U, t), du).subs({X1: x1, U: u})
    got = {s: e.subs(sympy.Derivative(U, t), du) for s, e in derivation.rates.items()}
    rng = random.Random(5)
    for _ in range(4):
        point = random_point([x1, x2, k, u, du], rng)
        assert got[x1].subs(point) == x1_rate.subs({X1: x1, U: u}).subs(point)
        assert got[x2].subs(point) == x2_rate.subs(point)
    assert any("nested derivative causality solved" in n for n in derivation.notes)


def test_a_loop_with_dynamics_beyond_its_states_is_refused_naming_its_elements():
    """``x1' = x2' - k x1'' - x1**3``, ``x2' = 2 k x1'' + u``: ``x1' = k x1'' + ...`` is a second-order ODE."""
    x1, x2, k, u = sympy.symbols("x1 x2 k u")
    with pytest.raises(LawInversionError, match=r"x1 \('C1'\), x2 \('I2'\).*order 2 of x1"):
        explicit_rates({x1: Dt(x2 - k * Dt(x1)) - x1**3, x2: Dt(2 * k * Dt(x1)) + u},
                       {u: sympy.Symbol("du")}, "demo", elements={x1: "C1", x2: "I2"})
