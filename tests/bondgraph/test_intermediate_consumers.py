"""Forward consumers of state equations that hold named intermediate values (issue 20).

A loop's or a chain's named value (:class:`bondgraph.intermediates.Intermediate`)
is a symbol to sympy: ``has`` and ``atoms`` stop at it.  Each consumer here
must look inside: the kink check of ``linearize``, the model functions of
``to_control``, the infinite-value check of ``substitute_parameters`` and the
parameters and input derivatives ``StateEquations`` lists.

Checked by routes that share no code with the toolkit: numpy nodal analysis
of the ladder (the capacitor's voltage as a known node voltage) and the same
model derived with the default limits, written flat, at random points.
"""

import sys
from pathlib import Path

import numpy as np
import pytest
import sympy
from sympy.core.function import AppliedUndef

import bondgraph.derivation
from bondgraph import TF, BondGraph, C, OneJunction, R, Se, ZeroJunction, Df, state_equations
from bondgraph.exceptions import EquationError, ModelError
from bondgraph.intermediates import atoms_within, has_intermediates

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "benchmarks"))
try:
    import algebraic_loops
finally:
    sys.path.remove(str(REPO / "benchmarks"))

CELLS = 30


def _ladder_with_a_capacitor_at_its_source(law, function=None):
    """A 30-cell resistive ladder with a capacitor ``Cx`` on its first node: the capacitor's law
    enters the rest of the ladder (one algebraic loop kept with named values) and the rate only
    through the loop's values."""
    bg = algebraic_loops.resistive_ladder(CELLS)
    if function:
        bg.add_function(function)
    bg.add(C("Cx", law=law))
    bg.add_parameter("Cx", 0.8)
    bg.connect("P1", "Cx")
    return bg


def _random_ladder_values(rng):
    series, shunt = rng.uniform(0.2, 5.0, CELLS), rng.uniform(0.2, 5.0, CELLS)
    values = {f"Rs{k + 1}": float(series[k]) for k in range(CELLS)}
    values |= {f"Rp{k + 1}": float(shunt[k]) for k in range(CELLS)}
    return series, shunt, values


def _nodal_rest(series, shunt):
    """Conductance into the ladder behind node 1 and the voltage it gives at node n, per volt on
    node 1 (numpy nodal analysis of cells 2..n, shared with nothing in the toolkit)."""
    n = len(series) - 1
    G = np.zeros((n, n))
    b = np.zeros(n)
    for k in range(n):
        g_in = 1.0 / series[k + 1]
        G[k, k] += g_in + 1.0 / shunt[k + 1]
        if k == 0:
            b[0] += g_in  # node 1 held at 1 V
        else:
            G[k, k - 1] -= g_in
            G[k - 1, k] -= g_in
            G[k - 1, k - 1] += g_in
    volts = np.linalg.solve(G, b)
    return (1.0 - volts[0]) / series[1], volts[-1]


def _nodal_rate_and_output(series, shunt, u, voltage):
    """dq/dt of the capacitor at node 1 (voltage *voltage*) and the output voltage at node n."""
    conductance, gain = _nodal_rest(series, shunt)
    rate = (u - voltage) / series[0] - voltage / shunt[0] - voltage * conductance
    return rate, voltage * gain


def test_a_kink_inside_a_loop_value_is_refused_at_the_kink_and_linearised_elsewhere():
    control = pytest.importorskip("control")  # noqa: F841
    from bondgraph.control_export import linearize

    eqs = state_equations(_ladder_with_a_capacitor_at_its_source("e = abs(q)/Cx"))
    exprs = list(eqs.rhs) + list(eqs.outputs.values())
    # the abs is only inside the named values: what sympy's atoms cannot see
    assert eqs.intermediates and not any(e.atoms(sympy.Abs) for e in exprs)
    assert atoms_within(exprs, sympy.Abs) == {sympy.Abs(sympy.Symbol("q_Cx"))}
    rng = np.random.default_rng(7)
    series, shunt, values = _random_ladder_values(rng)
    with pytest.raises(EquationError, match=r"linearize: dq_Cx/dq_Cx in A: Abs\(q_Cx\) is not differentiable at "
                                            r"the operating point \(its argument is 0\) \(the law of 'Cx'"):
        linearize(eqs, [0.0], [0.4], parameters=values)
    conductance, gain = _nodal_rest(series, shunt)
    # off the kink (left of it: the slope of |q| is -1)
    ss = linearize(eqs, [-0.6], [float(rng.uniform(-1, 1))], parameters=values)
    slope = -1 / 0.8  # d(|q|/Cx)/dq
    assert ss.A[0, 0] == pytest.approx(-(1 / series[0] + 1 / shunt[0] + conductance) * slope, rel=1e-9)
    assert ss.B[0, 0] == pytest.approx(1 / series[0], rel=1e-9)
    assert ss.C[0, 0] == pytest.approx(gain * slope, rel=1e-9)
    assert ss.D[0, 0] == pytest.approx(0.0, abs=1e-15)


def test_a_model_function_inside_a_loop_value_is_bound_for_python_control_and_refused_by_linearize():
    pytest.importorskip("control")
    from bondgraph.control_export import linearize, to_control

    eqs = state_equations(_ladder_with_a_capacitor_at_its_source("e = phi(q)", function="phi"))
    exprs = list(eqs.rhs) + list(eqs.outputs.values())
    assert eqs.intermediates and not any(e.atoms(AppliedUndef) for e in exprs)
    assert [str(c) for c in atoms_within(exprs, AppliedUndef)] == ["phi(q_Cx)"]

    def phi(q):
        return q**3 + 0.5 * q

    rng = np.random.default_rng(3)
    series, shunt, values = _random_ladder_values(rng)
    system = to_control(eqs, functions={"phi": phi}, parameters=values)
    for _ in range(3):
        q, u = rng.uniform(-1.5, 1.5, 2)
        rate, y = _nodal_rate_and_output(series, shunt, u, phi(q))
        assert float(system.updfcn(0.0, [q], [u], {})[0]) == pytest.approx(rate, rel=1e-9)
        assert float(system.outfcn(0.0, [q], [u], {})[0]) == pytest.approx(y, rel=1e-9, abs=1e-14)
    # up front, naming the function: without a callable, and for a linearisation (no derivative)
    with pytest.raises(ModelError, match=r"to_control: the laws call the model function\(s\) phi: give each"):
        to_control(eqs)
    with pytest.raises(ModelError, match=r"linearize: the laws call the model function\(s\) phi, which have no "
                                         r"symbolic derivative"):
        linearize(eqs, [0.1], [0.0])


@pytest.fixture
def chains_keep_their_names(monkeypatch):
    """A small chain keeps its named values (as 300+ transformers do with the default limit)."""
    monkeypatch.setattr(bondgraph.derivation, "CHAIN_FLAT_LIMIT", 10)


def _flat(build):
    """The equations of the model *build* makes, derived with the default limits (written flat)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(bondgraph.derivation, "CHAIN_FLAT_LIMIT", 100_000)
        eqs = state_equations(build())
    assert not eqs.intermediates
    return eqs


def test_a_zero_parameter_inside_a_chain_value_is_named(chains_keep_their_names):
    build = lambda: algebraic_loops.transformer_chain(30)  # noqa: E731
    eqs = state_equations(build())
    assert eqs.intermediates and not eqs.rhs[0].has(sympy.Symbol("m0"))
    flat = _flat(build)
    rng = np.random.default_rng(11)
    for _ in range(3):
        x, u = rng.uniform(-2, 2, 2)
        assert eqs.rhs_function()(0.0, [x], [u])[0] == pytest.approx(flat.rhs_function()(0.0, [x], [u])[0],
                                                                     rel=1e-12)
    message = r"model 'transformers_30': parameter 'm0' = 0 makes a result infinite \(a law divides by it\): " \
              r"element\(s\) m0"
    for equations in (flat, eqs):
        with pytest.raises(ModelError, match=message):
            equations.rhs_function({"m0": 0.0})


def _capacitor_chain(n):
    """``Se u -> 1 A (Df i) -> 0 J0 (C c0) -> TF T1 -> 0 J1 -> ... -> 0 Jn (C cn, R Rl)``: every capacitor
    in derivative causality, so the current ``i`` needs du/dt through the whole chain."""
    bg = BondGraph(f"capacitor_chain_{n}", parameters={"c0": 1.5, "cn": 2.0, "Rl": 0.7})
    bg.add(Se("u"), OneJunction("A"), Df("i"), ZeroJunction("J0"), C("c0"))
    for a, b in [("u", "A"), ("A", "i"), ("A", "J0"), ("J0", "c0")]:
        bg.connect(a, b)
    previous = "J0"
    for k in range(1, n + 1):
        bg.add(TF(f"T{k}"), ZeroJunction(f"J{k}"))
        bg.add_parameter(f"T{k}", 1.0 + (k % 3) / 10)
        bg.connect(previous, f"T{k}")
        bg.connect(f"T{k}", f"J{k}")
        previous = f"J{k}"
    bg.add(C("cn"), R("Rl"))
    bg.connect(previous, "cn")
    bg.connect(previous, "Rl")
    return bg


def test_parameters_and_input_derivatives_are_found_inside_chain_values(chains_keep_their_names):
    build = lambda: _capacitor_chain(30)  # noqa: E731
    eqs = state_equations(build())
    flat = _flat(build)
    current = eqs.outputs["i"]
    assert has_intermediates([current])
    assert eqs.parameters == flat.parameters and len(eqs.parameters) == 33
    assert eqs.input_derivatives == flat.input_derivatives and len(eqs.input_derivatives) == 1
    # the same current at random points (u and du/dt given as numbers)
    (du,) = eqs.input_derivatives
    u = sympy.Function("u")(sympy.Symbol("t"))
    rng = np.random.default_rng(5)
    values = {p: sympy.Float(v) for p, v in eqs.parameter_values().items()}
    for _ in range(3):
        a, b = (sympy.Float(v) for v in rng.uniform(-2, 2, 2))
        point = {**values, du: b, u: a, sympy.Symbol("u"): a}
        assert complex(current.xreplace(point).evalf()) == pytest.approx(
            complex(flat.outputs["i"].xreplace(point).evalf()), rel=1e-12)
