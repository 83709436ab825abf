"""Linear algebraic loops and coupled derivatives solved as the sparse linear systems they are.

Checked by routes that share no code with the derivation: the acausal
linear formulation of :mod:`tests.oracle` (resistive ladders, capacitors on
one junction) and sympy's dense ``Matrix.LUsolve`` at random numeric points
(random sparse systems); the work is bounded by the size of the result with
its shared subexpressions counted once (no clock).
"""

import random
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy

from bondgraph import C, BondGraph, De, OneJunction, R, Se, ZeroJunction, state_equations
from bondgraph.derivation import derive
from bondgraph.exceptions import LawInversionError
from bondgraph.relations import Relation
from bondgraph.sparse_linear import Residues, linear_coefficients, solve_sparse_linear

from ..oracle import linear_formulation

REPO = Path(__file__).resolve().parents[2]


def _builders():
    """The model builders of benchmarks/algebraic_loops.py (one builder for the benchmark and the tests)."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        import algebraic_loops
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    return algebraic_loops


_BUILDERS = _builders()


def resistive_ladder(n):
    """``Se u -> 1 S1 (R Rs1) -> 0 P1 (R Rp1) -> 1 S2 ... -> 0 Pn (De y)``: SCAP leaves every R free."""
    return _BUILDERS.resistive_ladder(n, series=lambda k: 1.0 + 0.37 * k, shunt=lambda k: 2.0 + 0.61 * k)


def capacitors_on_one_junction(n):
    """``Se u -> 1 J (R R0) -> 0 K (C1 ... Cn, De y)``: all but one capacitor in derivative causality."""
    return _BUILDERS.capacitors(n, capacitance=lambda k: 0.5 + 0.23 * k, resistance=0.7)


def shared_size(exprs):
    """Distinct subexpressions of *exprs* (each counted once however often it is shared)."""
    seen, stack = set(), list(exprs)
    while stack:
        node = stack.pop()
        if node in seen:
            continue
        seen.add(node)
        stack.extend(node.args)
    return len(seen)


def numeric(expr, bg):
    return complex(expr.xreplace({sympy.Symbol(k): sympy.Float(v) for k, v in bg.parameters.items()}))


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_resistive_ladder_gives_the_oracle_gain(n):
    bg = resistive_ladder(n)
    eqs = state_equations(bg)
    assert eqs.explicit and not eqs.states
    gain = numeric(eqs.outputs["y"].xreplace({sympy.Symbol("u"): sympy.Integer(1)}), bg)
    assert gain == pytest.approx(complex(linear_formulation(bg).transfer(1.0, ["u"], ["y"])[0, 0]), rel=1e-10)
    assert any(note.startswith("algebraic loop solved") for note in eqs.notes), eqs.notes


def test_ladder_work_is_linear_in_the_cells():
    """Up to 48 cells (an algebraic loop of 382 variables): the result, shared parts and the
    definitions of its named intermediates once, grows by the same amount per cell.

    The dense solve this replaces grew about 25-fold per cell (1261 operations at 3 cells, 34224 at 4).
    """
    sizes = {}
    for n in (12, 24, 48):
        eqs = state_equations(resistive_ladder(n))
        sizes[n] = shared_size([eqs.outputs["y"]] + [e for _, e in eqs.intermediates])
    assert sizes[48] - sizes[24] <= 2 * (sizes[24] - sizes[12]) + 20, sizes
    assert sizes[48] <= 14 * 48, sizes


@pytest.mark.parametrize("n", [2, 5, 12])
def test_capacitors_on_one_junction_share_the_current(n):
    """The independent capacitor charges with C1 / (C1 + ... + Cn) of the resistor's current."""
    bg = capacitors_on_one_junction(n)
    eqs = state_equations(bg)
    assert eqs.explicit and len(eqs.states) == 1
    (q,) = eqs.states
    caps = sum(0.5 + 0.23 * k for k in range(1, n + 1))
    c1 = 0.5 + 0.23
    rate = eqs.rhs[0].xreplace({sympy.Symbol("u"): 1.0, q: 0.3})
    assert numeric(rate, bg) == pytest.approx(c1 / caps * (1.0 - 0.3 / c1) / 0.7, rel=1e-12)
    assert shared_size(eqs.rhs) <= 10 * n + 30
    # and the oracle agrees on the transfer function u -> y
    s = 0.4 + 0.9j
    want = linear_formulation(bg).transfer(s, ["u"], ["y"])[0, 0]
    got = (numeric(eqs.outputs["y"].xreplace({q: 1.0, sympy.Symbol("u"): 0.0}), bg)
           * numeric(eqs.rhs[0].xreplace({q: 0.0, sympy.Symbol("u"): 1.0}), bg)
           / (s - numeric(eqs.rhs[0].xreplace({q: 1.0, sympy.Symbol("u"): 0.0}), bg)))
    assert got == pytest.approx(complex(want), rel=1e-10)


def random_sparse_system(rng, n):
    """A random sparse system (a diagonal, a chain and a few random entries) in symbols and rationals."""
    xs = sympy.symbols(f"x0:{n}")
    ps = sympy.symbols(f"p0:{n}")
    equations = []
    for i in range(n):
        terms = [(ps[i] + rng.randint(1, 3)) * xs[i]]
        if i + 1 < n:
            terms.append(sympy.Rational(rng.randint(-5, 5), rng.randint(1, 4)) * xs[i + 1])
        for _ in range(rng.randint(0, 2)):
            j = rng.randrange(n)
            terms.append(rng.choice([ps[j], -ps[j], sympy.Integer(rng.randint(-3, 3))]) * xs[j])
        terms.append(rng.choice([ps[(i + 1) % n], sympy.Integer(rng.randint(-2, 2))]))
        equations.append(sympy.Add(*terms))
    return equations, list(xs), list(ps)


@pytest.mark.parametrize("seed", range(6))
def test_sparse_solution_matches_a_dense_solve_at_random_points(seed):
    rng = random.Random(seed)
    n = rng.randint(3, 9)
    equations, xs, ps = random_sparse_system(rng, n)
    solution = solve_sparse_linear(equations, xs, "random system")
    point = {p: sympy.Rational(rng.randint(1, 50), rng.randint(1, 7)) for p in ps}
    A, b = sympy.linear_eq_to_matrix([e.xreplace(point) for e in equations], xs)
    if A.det() == 0:
        pytest.skip("singular draw")  # the draws are fixed: this never happens for seeds 0-5
    dense = A.LUsolve(b)
    for x, want in zip(xs, dense):
        assert solution[x].xreplace(point) - want == 0


def test_cancellation_is_seen_without_simplifying():
    x, y, a, b = sympy.symbols("x y a b")
    # the coefficient of y in the second equation is (a + b)**2 - a**2 - 2ab - b**2 = 0
    zero = (a + b) ** 2 - a**2 - 2 * a * b - b**2
    with pytest.raises(LawInversionError, match="singular"):
        solve_sparse_linear([x - 1, zero * y + x], [x, y], "hidden zero")
    assert Residues().of(zero) == 0 and Residues().of(zero + 1) == 1


def test_nonlinear_systems_are_left_to_the_general_solver():
    x, y = sympy.symbols("x y")
    assert linear_coefficients([x * y + 1], [x, y]) is None
    assert solve_sparse_linear([x - sympy.sin(y), y - 1], [x, y], "nonlinear") is None


def test_notes_say_which_loops_were_solved_and_which_left_implicit():
    solved = state_equations(resistive_ladder(2))
    assert [n for n in solved.notes if "algebraic loop" in n] == [
        n for n in solved.notes if n.startswith("algebraic loop solved (14 variables")]
    # one loop solved, one with three branches (no unique explicit solution) left implicit
    x, y, v, w, u = sympy.symbols("x y v w u")
    derivation = derive([Relation(x, u - y, "alg", "R1"), Relation(y, x**3 + x, "alg", "R2"),
                         Relation(v, u - w, "alg", "R3"), Relation(w, 2 * v, "alg", "R4")])
    assert derivation.loops == [[v, w]] and derivation.implicit_loops == [[x, y]]
    notes = [n for n in derivation.notes if "algebraic loop" in n]
    assert notes == ["algebraic loop solved (2 variables solved together): v, w",
                     "algebraic loop left implicit (no unique explicit solution for its 2 variables): x, y"]
    assert not derivation.explicit


def test_oracle_agrees_on_the_linear_system_directly():
    """The ladder's loop variables against numpy's solve of the oracle's acausal system."""
    bg = resistive_ladder(3)
    eqs = state_equations(bg)
    oracle = linear_formulation(bg)
    z = oracle.response(0.0, ["u"])[:, 0]
    for k, bond in enumerate(oracle.bonds):
        e = eqs.causal_model.derivation.value(sympy.Symbol(f"e_{bond}"))
        assert numeric(e.xreplace({sympy.Symbol("u"): sympy.Integer(1)}), bg) == pytest.approx(z[2 * k], rel=1e-10, abs=1e-12)
    assert np.isfinite(z).all()


# ---------------------------------------------------------------- long ladders against nodal analysis


def _nodal_ladder_voltages(series, shunt, u):
    """Node voltages of the ladder by nodal analysis (numpy), shared with nothing in the toolkit.

    Node 0 is the source (voltage u); node k (1..n) joins Rs_k (from node k - 1), Rp_k (to ground)
    and Rs_{k+1}: KCL (V_{k-1} - V_k)/Rs_k = V_k/Rp_k + (V_k - V_{k+1})/Rs_{k+1}.
    """
    n = len(series)
    G = np.zeros((n, n))
    b = np.zeros(n)
    for k in range(n):
        g_in, g_shunt = 1.0 / series[k], 1.0 / shunt[k]
        G[k, k] += g_in + g_shunt
        if k == 0:
            b[0] += g_in * u
        else:
            G[k, k - 1] -= g_in
            G[k - 1, k] -= g_in
            G[k - 1, k - 1] += g_in
    return np.linalg.solve(G, b)


@pytest.mark.parametrize("n, seed", [(30, 1), (60, 2)])
def test_long_ladders_agree_with_nodal_analysis_at_random_values(n, seed):
    """Named intermediates (the result is too large to write flat) evaluate to the nodal solution,
    by substitution and through the generated numeric function alike."""
    eqs = state_equations(resistive_ladder(n))
    assert eqs.intermediates, "a ladder of this length keeps named intermediates"
    assert shared_size([eqs.outputs["y"]] + [e for _, e in eqs.intermediates]) <= 14 * n
    rng = np.random.default_rng(seed)
    series, shunt, u = rng.uniform(0.2, 5.0, n), rng.uniform(0.2, 5.0, n), rng.uniform(-2.0, 2.0)
    values = {f"Rs{k + 1}": series[k] for k in range(n)} | {f"Rp{k + 1}": shunt[k] for k in range(n)}
    want = _nodal_ladder_voltages(series, shunt, u)[-1]
    point = {sympy.Symbol(name): sympy.Float(v, 30) for name, v in values.items()} | {sympy.Symbol("u"): u}
    assert complex(eqs.outputs["y"].xreplace(point).evalf(20)) == pytest.approx(want, rel=1e-9)
    assert eqs.output_function(values)(0.0, [], [u])["y"] == pytest.approx(want, rel=1e-9)
    # every parameter is found through the intermediates; the report and the JSON list them in order
    assert len(eqs.parameters) == 2 * n
    names = [name for name, _ in eqs.as_dict()["intermediates"]]
    assert names == [str(w) for w, _ in eqs.intermediates] and f"{names[0]} = " in str(eqs)


def test_loop_variables_of_a_long_ladder_are_the_nodal_voltages():
    """Every node voltage (the effort on the bond into Rp_k) against nodal analysis."""
    n = 40
    bg = resistive_ladder(n)
    eqs = state_equations(bg)
    derivation = eqs.causal_model.derivation
    assert derivation.intermediates
    series = [1.0 + 0.37 * k for k in range(1, n + 1)]
    shunt = [2.0 + 0.61 * k for k in range(1, n + 1)]
    want = _nodal_ladder_voltages(series, shunt, 1.0)
    point = {sympy.Symbol(k): sympy.Float(v, 30) for k, v in bg.parameters.items()} | {sympy.Symbol("u"): 1}
    for k in (1, n // 2, n):
        (bond,) = [b for b in bg.bonds.values() if b.head == f"Rp{k}"]
        e = derivation.value(bond.effort).xreplace(point)
        assert complex(e.evalf(20)) == pytest.approx(want[k - 1], rel=1e-9)


def _rc_terminated_ladder(n):
    """The ladder with a capacitor ``Cend`` on its last node: one state behind a long loop."""
    bg = resistive_ladder(n)
    bg.add(C("Cend"))
    bg.add_parameter("Cend", 0.8)
    bg.connect(f"P{n}", "Cend")
    return bg


def test_rates_behind_a_long_loop_drive_every_numeric_consumer():
    """dq/dt of the capacitor behind a 30-cell ladder, kept with named intermediates, against nodal
    analysis (the capacitor's voltage q/C as a known node voltage): the numpy right-hand side, the
    generated Python function, python-control's linearisation and its nonlinear system."""
    control = pytest.importorskip("control")
    from bondgraph.control_export import linearize, to_control
    from inversion.codegen import compile_function

    n = 30
    bg = _rc_terminated_ladder(n)
    eqs = state_equations(bg)
    assert [s.name for s in eqs.states] == ["q_Cend"] and eqs.intermediates
    series = [1.0 + 0.37 * k for k in range(1, n + 1)]
    shunt = [2.0 + 0.61 * k for k in range(1, n + 1)]

    def nodal_rate(q, u):
        # nodes 1..n-1 unknown, node n held at q/Cend; the capacitor takes what Rs_n brings minus Rp_n
        vn = q / 0.8
        G = np.zeros((n - 1, n - 1))
        b = np.zeros(n - 1)
        for k in range(n - 1):
            G[k, k] += 1 / series[k] + 1 / shunt[k] + 1 / series[k + 1]
            if k == 0:
                b[0] += u / series[0]
            else:
                G[k, k - 1] -= 1 / series[k]
                G[k - 1, k] -= 1 / series[k]
        b[-1] += vn / series[n - 1]
        volts = np.linalg.solve(G, b)
        return (volts[-1] - vn) / series[n - 1] - vn / shunt[n - 1]

    f = eqs.rhs_function()
    for q, u in [(0.3, 1.0), (-0.7, 0.4)]:
        assert f(0.0, [q], [u])[0] == pytest.approx(nodal_rate(q, u), rel=1e-9)
    values = {sympy.Symbol(k): v for k, v in bg.parameters.items()}
    rate = eqs.rhs[0].xreplace(values)
    generated = compile_function({"rate": rate}, [sympy.Symbol("q_Cend"), sympy.Symbol("u")])
    assert float(generated(0.3, 1.0)["rate"]) == pytest.approx(nodal_rate(0.3, 1.0), rel=1e-9)
    ss = linearize(eqs, [0.0], [0.0])
    assert ss.A[0, 0] == pytest.approx(nodal_rate(1.0, 0.0), rel=1e-9)
    assert ss.B[0, 0] == pytest.approx(nodal_rate(0.0, 1.0), rel=1e-9)
    system = to_control(eqs)
    assert float(system.updfcn(0.0, [0.3], [1.0], {})[0]) == pytest.approx(nodal_rate(0.3, 1.0), rel=1e-9)


# ---------------------------------------------------------------- the inverse of a ladder


def _ladder_source_voltage(series, shunt, capacitance, y, dy):
    """The source voltage that gives the capacitor voltage *y* and its rate *dy*, walking the ladder
    back from its end (Kirchhoff's laws, shared with nothing in the toolkit)."""
    volts, current = y, capacitance * dy
    for k in reversed(range(len(series))):
        current += volts / shunt[k]  # the shunt resistor at node k+1
        volts += series[k] * current  # back across the series resistor into node k
    return volts


@pytest.mark.parametrize("n", [2, 4])
def test_the_inverse_of_a_short_ladder_gives_the_source_voltage_of_kirchhoffs_laws(n):
    import inversion

    inverse = inversion.invert(_rc_terminated_ladder(n), ["u"], ["y"])
    y = inverse.output_functions["y"]
    series = [1.0 + 0.37 * k for k in range(1, n + 1)]
    shunt = [2.0 + 0.61 * k for k in range(1, n + 1)]
    values = {sympy.Symbol(k): v for k, v in _rc_terminated_ladder(n).parameters.items()}
    for level, rate in [(0.3, 1.0), (-1.2, 0.25)]:
        got = inverse.inputs["u"].xreplace(values).subs(sympy.Derivative(y, "t"), rate).subs(y, level)
        assert float(got) == pytest.approx(_ladder_source_voltage(series, shunt, 0.8, level, rate), rel=1e-12)


def test_the_inverse_of_a_long_ladder_keeps_its_shared_values_named():
    """Each cell of the inverse ladder uses the value of the next one twice: written flat it grows
    about 2.6 times per cell (over a million tree nodes well before 40 cells).  The inverse keeps
    the values they share as intermediates, linear in the cells, and its evaluation gives the
    source voltage of Kirchhoff's laws walked back from the capacitor."""
    import inversion
    from bondgraph.intermediates import flat_size

    n = 40
    inverse = inversion.invert(_rc_terminated_ladder(n), ["u"], ["y"])
    assert flat_size(list(inverse.inputs.values()), most=10**6) > 10**6
    written = [inverse.inputs["u"]] + [d for _, d in inverse.intermediates]
    assert sum(sum(1 for _ in sympy.preorder_traversal(e)) for e in written) < 60 * n
    series = [1.0 + 0.37 * k for k in range(1, n + 1)]
    shunt = [2.0 + 0.61 * k for k in range(1, n + 1)]
    time = np.array([0.0, 0.5, 1.0])
    y = {"y": lambda tt, derivative=0: np.cos(tt + derivative * np.pi / 2)}
    got = inverse.evaluate(y, time)["u"]
    want = [_ladder_source_voltage(series, shunt, 0.8, np.cos(x), -np.sin(x)) for x in time]
    assert got == pytest.approx(want, rel=1e-9)
