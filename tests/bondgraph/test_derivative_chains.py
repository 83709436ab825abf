"""Long chains downstream of derivative causality: values holding ``Dt`` are named like any other.

A chain of transformers with a storage element in derivative causality at
its far end (``benchmarks/derivative_chains.py``: an inertia behind 1-junctions,
a capacitor behind 0-junctions, a cubic capacitor) carries the time
derivative of that element's state in every effort (or flow) back along the
chain.  Those values are named (:mod:`bondgraph.intermediates`) and every
step that looks for ``Dt`` looks through the names, so the derivation stays
linear in the chain.  Checked, with the names kept (``CHAIN_FLAT_LIMIT``
lowered), against

* the closed forms of the chains, derived by hand from the transformers'
  laws (every flow is the first one times a product of ratios), exactly at
  random rational points (the linear chains also as a symbolic identity);
* the same chains written flat (the default limit);

through ``Derivation``, ``state_equations`` (its rhs and outputs, expanded)
and ``invert`` (its inputs, expanded).  Bounded work: the size of each value
as the tree it prints as.
"""

import random
import sys
from pathlib import Path

import pytest
import sympy

import bondgraph.derivation as derivation
import inversion
from bondgraph import state_equations
from bondgraph.elements import t
from bondgraph.expression_walks import distinct_nodes
from bondgraph.intermediates import Intermediate, atoms_within, definitions, expand, has_intermediates
from bondgraph.relations import Dt, Relation
from bondgraph.sparse_linear import linear_coefficients

REPO = Path(__file__).resolve().parents[2]
CUBIC = "e = (q/kc)**(1/3)"  # the charge is cubic in the effort: q = kc e**3 in derivative causality


def _builders():
    """The chain builders of benchmarks/derivative_chains.py (one builder for the benchmark and the tests)."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        import derivative_chains
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    return derivative_chains


CHAINS = _builders()


@pytest.fixture
def named(monkeypatch):
    """Chains keep their named values, however short (the flat rewrite is turned off)."""
    monkeypatch.setattr(derivation, "CHAIN_FLAT_LIMIT", 50)


def S(name):
    return sympy.Symbol(name)


def ratios(n):
    return sympy.Mul(*[S(f"T{k}") for k in range(1, n + 1)])


# ---------------------------------------------------------------- closed forms, by hand
# TF: e1 = T e2, f2 = T f1; P = T1*...*Tn.  Inertia chain: every flow is P_k p0/m0, the effort at J0
# is P times the effort at Jn.  Capacitor chain: every effort is e0/P_k, the flow at J0 is the flow at
# Jn over P.


def inertia_forward(n):
    P, m0, mn, Rl, p, u = ratios(n), S("m0"), S("mn"), S("Rl"), S("p_m0"), S("u")
    # dp/dt = u - P (Rl f_n + mn df_n/dt), f_n = P p/m0
    return (m0 * u - P**2 * Rl * p) / (m0 + P**2 * mn), {"v": P * p / m0}


def inertia_inverse(n, v):
    P, m0, mn, Rl = ratios(n), S("m0"), S("mn"), S("Rl")
    dv = sympy.Derivative(v, t)
    return m0 * dv / P + P * (Rl * v + mn * dv)


def capacitor_forward(n, cubic=False):
    P, c0, Rl, q, u = ratios(n), S("c0"), S("Rl"), S("q_c0"), S("u")
    en = q / (c0 * P)
    # dq/dt = u - f_n/P, f_n = e_n/Rl + dq_n/dt, q_n = cn e_n (or kc e_n**3), de_n/dt = (dq/dt)/(c0 P)
    stiffness = 3 * S("kc") * en**2 if cubic else S("cn")
    return (u - en / (Rl * P)) / (1 + stiffness / (c0 * P**2)), {"y": en}


def capacitor_inverse(n, y, cubic=False):
    P, c0, Rl = ratios(n), S("c0"), S("Rl")
    dy = sympy.Derivative(y, t)
    stiffness = 3 * S("kc") * y**2 if cubic else S("cn")
    return c0 * P * dy + (y / Rl + stiffness * dy) / P


def random_point(exprs, rng):
    """Random positive rationals for every symbol, output function and derivative of *exprs*."""
    point = {}
    for d in atoms_within(exprs, sympy.Derivative):
        point[d] = sympy.Rational(rng.randint(-40, 40), rng.randint(1, 9))
    for f in atoms_within(exprs, sympy.core.function.AppliedUndef):
        point[f] = sympy.Rational(rng.randint(1, 40), rng.randint(1, 9))
    for s in set().union(*(e.free_symbols for e in exprs)) - {t}:
        point[s] = sympy.Rational(rng.randint(1, 40), rng.randint(1, 9))
    return point


def at(expr, point):
    """*expr* (flat) at *point*: derivatives first, then the functions they are of, then symbols."""
    derivatives = {k: v for k, v in point.items() if isinstance(k, sympy.Derivative)}
    return expr.xreplace(derivatives).xreplace({k: v for k, v in point.items() if k not in derivatives})


def assert_agree(got, want, points=3, seed=0):
    rng = random.Random(seed)
    got = expand(got)
    for _ in range(points):
        point = random_point([got, want], rng)
        assert at(got, point) == at(want, point)


def forward(bg):
    eqs = state_equations(bg)
    assert len(eqs.rhs) == 1 and eqs.explicit
    return eqs


def inverse_input(bg, output):
    inv = inversion.invert(bg, inputs=["u"], outputs=[output])
    return inv.inputs["u"], inv.output_functions[output]


# ---------------------------------------------------------------- the chains against their closed forms


@pytest.mark.parametrize("n", [30])
def test_inertia_chain_forward_and_inverse_match_the_closed_form(named, n):
    bg = CHAINS.inertia_chain(n)
    eqs = forward(bg)
    assert has_intermediates(eqs.rhs)  # the test is about the named chain
    rate, outputs = inertia_forward(n)
    assert_agree(eqs.rhs[0], rate)
    assert_agree(eqs.outputs["v"], outputs["v"])
    u, v = inverse_input(bg, "v")
    assert has_intermediates([u])
    assert_agree(u, inertia_inverse(n, v))


@pytest.mark.parametrize("n", [30])
def test_capacitor_chain_forward_and_inverse_match_the_closed_form(named, n):
    bg = CHAINS.capacitor_chain(n)
    eqs = forward(bg)
    assert has_intermediates(eqs.rhs)
    rate, outputs = capacitor_forward(n)
    assert_agree(eqs.rhs[0], rate)
    assert_agree(eqs.outputs["y"], outputs["y"])
    u, y = inverse_input(bg, "y")
    assert has_intermediates([u])
    assert_agree(u, capacitor_inverse(n, y))


@pytest.mark.parametrize("n", [30])
def test_cubic_capacitor_in_derivative_causality_matches_the_closed_form_at_random_points(named, n):
    bg = CHAINS.capacitor_chain(n, law=CUBIC)
    eqs = forward(bg)
    assert has_intermediates(eqs.rhs)
    rate, outputs = capacitor_forward(n, cubic=True)
    assert_agree(eqs.rhs[0], rate, points=5, seed=1)
    assert_agree(eqs.outputs["y"], outputs["y"], seed=2)
    u, y = inverse_input(bg, "y")
    assert has_intermediates([u])
    assert_agree(u, capacitor_inverse(n, y, cubic=True), points=5, seed=3)


def test_short_linear_chains_are_the_closed_forms_identically(named):
    """A symbolic identity (not only at points): 6 links, names kept."""
    n = 6
    monkey = derivation.CHAIN_NAME_FROM
    try:
        derivation.CHAIN_NAME_FROM = 4  # names even in a chain this short
        inertia, capacitor = forward(CHAINS.inertia_chain(n)), forward(CHAINS.capacitor_chain(n))
        u, v = inverse_input(CHAINS.inertia_chain(n), "v")
    finally:
        derivation.CHAIN_NAME_FROM = monkey
    assert has_intermediates(inertia.rhs) and has_intermediates(capacitor.rhs) and has_intermediates([u])
    assert sympy.cancel(expand(inertia.rhs[0]) - inertia_forward(n)[0]) == 0
    assert sympy.cancel(expand(capacitor.rhs[0]) - capacitor_forward(n)[0]) == 0
    assert sympy.cancel(expand(u) - inertia_inverse(n, v)) == 0


# ---------------------------------------------------------------- named against flat


@pytest.mark.parametrize("build, output", [
    (lambda n: CHAINS.inertia_chain(n), "v"),
    (lambda n: CHAINS.capacitor_chain(n), "y"),
    (lambda n: CHAINS.capacitor_chain(n, law=CUBIC), "y"),
], ids=["inertia", "capacitor", "cubic"])
def test_the_named_chain_is_the_chain_written_flat(monkeypatch, build, output):
    n = 30
    flat_eqs, (flat_u, _) = forward(build(n)), inverse_input(build(n), output)
    assert not has_intermediates(flat_eqs.rhs + [flat_u])  # the default: a chain this short is flat
    monkeypatch.setattr(derivation, "CHAIN_FLAT_LIMIT", 50)
    eqs, (u, _) = forward(build(n)), inverse_input(build(n), output)
    assert has_intermediates(eqs.rhs) and has_intermediates([u])
    assert_agree(eqs.rhs[0], flat_eqs.rhs[0], seed=4)
    assert_agree(eqs.outputs[output], flat_eqs.outputs[output], seed=5)
    assert_agree(u, flat_u, seed=6)


# ---------------------------------------------------------------- bounded work


def _tree_size(expr):
    """Nodes of the tree *expr* prints as, an intermediate counted as the symbol it is."""
    return sum(1 for _ in sympy.preorder_traversal(expr))


@pytest.mark.parametrize("build", [CHAINS.inertia_chain, CHAINS.capacitor_chain], ids=["inertia", "capacitor"])
def test_every_value_behind_derivative_causality_stays_small(named, build):
    """The values carrying the far element's Dt are named as they grow (they were products of every
    ratio back to the far end, a quadratic derivation); expanding them all shares the names."""
    n = 200
    bg = build(n)
    d = state_equations(bg).causal_model.derivation
    carrying = [v for v in d.values.values() if atoms_within([v], Dt)]
    assert len(carrying) > 2 * n  # both bonds of every link carry it (their efforts, or flows)
    assert max(_tree_size(v) for v in d.values.values()) <= 3 * derivation.CHAIN_NAME_FROM
    # every value expanded through the rates: the expanded chain shares its names (one rewrite each)
    expanded = [d.expand(v) for v in d.values.values()]
    assert not atoms_within(expanded, Dt)
    assert len(definitions(expanded)) <= 3 * len(definitions(list(d.values.values())))
    assert sum(len(node.args) for node in distinct_nodes(
        expanded, lambda node: (node.definition,) if isinstance(node, Intermediate) else node.args)) < 60 * n


# ---------------------------------------------------------------- the pieces


def test_linear_coefficients_split_an_unknown_inside_a_chain_of_intermediates():
    x, y, a = sympy.symbols("x y a")
    w = x + 1
    for k in range(40):
        w = Intermediate(sympy.Symbol(f"c{k}") * w + a, f"w{k}")
    [(coefficients, constant)] = linear_coefficients([w + y], [x, y])
    assert coefficients[y] == 1
    c = sympy.Mul(*sympy.symbols("c0:40"))
    assert sympy.expand(expand(coefficients[x]) - c) == 0
    assert sympy.expand(expand(constant) - expand(w.xreplace({x: 0}))) == 0


def test_a_loop_behind_derivative_causality_keeps_its_named_solution(monkeypatch):
    """A cyclic loop x1 = a1 x2 + Dt(m2 f), ..., xL = b x1 + Rl f, solved with its values named
    (FLAT_LIMIT lowered), the rate of p against the loop solved by hand:
    x1 = (A Rl f + S D)/(1 - A b), A = a1...a_{L-1}, S = 1 + a1 + ... + a1...a_{L-2}, D = m2 dp/dt / m."""
    monkeypatch.setattr(derivation, "FLAT_LIMIT", 5)
    L = 12
    p, u, m, m2, Rl, b, f, e1 = sympy.symbols("p u m m2 Rl b f e1")
    a = sympy.symbols(f"a1:{L}")
    x = sympy.symbols(f"x1:{L + 1}")
    rels = [Relation(p, u - e1, "rate", "I1"), Relation(f, p / m, "alg", "I1"), Relation(e1, x[0], "alg", "J")]
    rels += [Relation(x[k], a[k] * x[k + 1] + Dt(m2 * f), "alg", f"R{k}") for k in range(L - 1)]
    rels.append(Relation(x[L - 1], b * x[0] + Rl * f, "alg", "RL"))
    d = derivation.derive(rels, inputs=[u])
    assert any(atoms_within([w.definition], Dt) for w, _ in definitions(list(d.values.values())))
    A = sympy.Mul(*a)
    S_ = sum(sympy.Mul(*a[:k]) for k in range(L - 1))
    rate = sympy.Symbol("rate")
    by_hand = sympy.solve(rate - (u - (A * Rl * p / m + S_ * m2 * rate / m) / (1 - A * b)), rate)[0]
    assert_agree(d.rates[p], by_hand, points=4, seed=7)
