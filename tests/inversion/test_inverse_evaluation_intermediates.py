"""Inverse models that keep named intermediate values, evaluated without ever being written flat.

The inverse of a resistive ladder ending in a capacitor uses each cell's value twice in the next
one (2.2e9 tree nodes flat at 20 cells), and the inverse of a chain of hundreds of transformers
carries the chain's named products: :func:`inversion.invert` keeps the values they share as
intermediates, and every numeric consumer (evaluation, zero dynamics, operating points,
sensitivities) computes through them.  Checked by routes that share no code with the
derivation: nodal analysis of the ladder in the s-domain with numpy, a simulation of the forward
state equations driven by the inverse's input, the closed form of the transformer chain derived
by hand, and the same model derived flat (the default limits) where it is small enough.
"""

import functools
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy

import inversion
from bondgraph import C, I, OneJunction, R, state_equations
from bondgraph.intermediates import Intermediate, atoms_within, definitions, flat_size

REPO = Path(__file__).resolve().parents[2]


def _benchmark_builders():
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        import algebraic_loops
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    return algebraic_loops


BUILDERS = _benchmark_builders()


def series(k):
    return 0.2 + 0.01 * (k % 7)


def shunt(k):
    return 20.0 + 0.5 * (k % 5)


CEND = 0.8


def ladder_with_capacitor(n):
    """``Se u -> 1 S1 (R Rs1) -> 0 P1 (R Rp1) -> ... -> 0 Pn (R Rpn, C Cend, De y)``."""
    bg = BUILDERS.resistive_ladder(n, series=series, shunt=shunt)
    bg.add(C("Cend"))
    bg.add_parameter("Cend", CEND)
    bg.connect(f"P{n}", "Cend")
    return bg


@functools.lru_cache(maxsize=None)
def ladder_inverse(n):
    bg = ladder_with_capacitor(n)
    return bg, inversion.invert(bg, ["u"], ["y"])


def smooth(t, derivative=0):
    """``y = 0.4 + 0.3 sin(3t) + 0.1 cos(t)`` and its derivatives."""
    t = np.asarray(t, dtype=float)
    k = derivative
    shift = k * np.pi / 2
    value = 0.3 * 3.0 ** k * np.sin(3 * t + shift) + 0.1 * np.cos(t + shift)
    return value + (0.4 if k == 0 else 0.0)


def nodal_transfer(n, s):
    """``Y(s)/U(s)`` of the ladder: Kirchhoff's current law at each node, solved by numpy."""
    G = np.zeros((n, n), dtype=complex)
    b = np.zeros(n, dtype=complex)
    for k in range(1, n + 1):
        i = k - 1
        G[i, i] += 1 / series(k) + 1 / shunt(k)
        if k > 1:
            G[i, i - 1] -= 1 / series(k)
        else:
            b[0] = 1 / series(1)  # the source, u = 1, through Rs1
        if k < n:
            G[i, i] += 1 / series(k + 1)
            G[i, i + 1] -= 1 / series(k + 1)
    G[n - 1, n - 1] += s * CEND
    return np.linalg.solve(G, b)[-1]


def nodal_input(n, y, dy):
    """The source voltage for the capacitor voltage *y* (rate *dy*): ``U(s) = Y(s) / H(s)``, where
    ``1/H(s)`` is affine in s (one storage element, no zero): read at s = 0 and s = 1, checked at s = 2j."""
    a = 1 / nodal_transfer(n, 0.0)
    b = 1 / nodal_transfer(n, 1.0) - a
    assert 1 / nodal_transfer(n, 2j) == pytest.approx(a + 2j * b, rel=1e-10)
    return a.real * y + b.real * dy


@pytest.mark.parametrize("n", [20, 50, 100])
def test_the_inverse_of_a_ladder_with_a_capacitor_gives_the_nodal_analysis_input(n):
    bg, inverse = ladder_inverse(n)
    inputs = list(inverse.inputs.values())
    assert inverse.intermediates and isinstance(inverse.inputs["u"], (Intermediate, sympy.Expr))
    assert flat_size(inputs, most=10**6) > 10**6  # what it would be written flat
    assert inverse.orders == {"y": 1}
    written = sum(sum(1 for _ in sympy.preorder_traversal(e)) for e in inputs + [d for _, d in inverse.intermediates])
    assert written < 60 * n  # linear in the cells (flat: 2.6 times more per cell)
    time = np.linspace(0.0, 2.0, 41)
    got = inverse.evaluate({"y": smooth}, time)["u"]
    want = nodal_input(n, smooth(time), smooth(time, derivative=1))
    assert got == pytest.approx(want, rel=1e-9)


@pytest.mark.parametrize("n", [20, 50, 100])
def test_the_forward_model_driven_by_the_inverse_input_follows_the_output(n):
    from scipy.integrate import solve_ivp
    from scipy.interpolate import CubicSpline

    bg, inverse = ladder_inverse(n)
    grid = np.linspace(0.0, 2.0, 2001)
    u = CubicSpline(grid, inverse.evaluate({"y": smooth}, grid)["u"])
    eqs = state_equations(bg)
    assert [s.name for s in eqs.states] == ["q_Cend"]
    f = eqs.rhs_function()
    sol = solve_ivp(lambda tt, q: f(tt, q, [float(u(tt))]), (0.0, 2.0), [CEND * float(smooth(0.0))],
                    t_eval=grid[::100], rtol=1e-10, atol=1e-12, method="LSODA")
    assert sol.success
    assert sol.y[0] / CEND == pytest.approx(smooth(sol.t), abs=1e-6)


def test_a_transformer_chain_inverse_with_intermediates_is_its_closed_form():
    """``u = m0 v'/P + P Rl v`` with ``P`` the product of the ratios: each TF has ``e1 = m e2`` and
    ``f2 = m f1``, so the flow at J0 is ``v/P`` and the effort the chain takes from J0 is ``P Rl v``."""
    n = 420
    bg = BUILDERS.transformer_chain(n)
    inverse = inversion.invert(bg, ["u"], ["v"])
    assert inverse.intermediates
    assert atoms_within(inverse.inputs.values(), sympy.Derivative) and not inverse.inputs["u"].atoms(sympy.Derivative)
    assert inverse.orders == {"v": 1}
    ratios = np.array([1.0 + (k % 3) / 10 for k in range(1, n + 1)])
    P = np.prod(ratios)
    time = np.linspace(0.0, 1.5, 31)
    ev = inverse.evaluate({"v": smooth}, time)
    m0, Rl = bg.parameters["m0"], bg.parameters["Rl"]
    assert ev["u"] == pytest.approx(m0 * smooth(time, derivative=1) / P + P * Rl * smooth(time), rel=1e-10)
    assert ev["u.flow"] == pytest.approx(smooth(time) / P, rel=1e-10)
    # at other parameter values (no new derivation): every ratio 1.05, m0 = 2
    values = {f"T{k}": 1.05 for k in range(1, n + 1)} | {"m0": 2.0}
    ev = inverse.evaluate({"v": smooth}, time, parameters=values)
    P = 1.05 ** n
    assert ev["u"] == pytest.approx(2.0 * smooth(time, derivative=1) / P + P * smooth(time), rel=1e-9)


# ---------------------------------------------------------------- zero dynamics, operating points, sensitivities


def ladder_with_a_branch(n):
    """The ladder with a capacitor, and a branch ``1 B (I Lb, R Rb)`` on its first node: the
    inductor is off the path from u to y, in integral causality (the inverse's zero dynamics)."""
    bg = ladder_with_capacitor(n)
    bg.add(OneJunction("B"), I("Lb"), R("Rb"))
    bg.add_parameter("Lb", 0.05)
    bg.add_parameter("Rb", 3.0)
    for a, b in [("P1", "B"), ("B", "Lb"), ("B", "Rb")]:
        bg.connect(a, b)
    return bg


@functools.lru_cache(maxsize=None)
def branch_inverses(n=6):
    """The same model inverted flat (the default limits) and with intermediates (limits lowered)."""
    import bondgraph.derivation as derivation

    flat = inversion.invert(ladder_with_a_branch(n), ["u"], ["y"])
    saved = derivation.CHAIN_FLAT_LIMIT
    derivation.CHAIN_FLAT_LIMIT = 50
    try:
        named = inversion.invert(ladder_with_a_branch(n), ["u"], ["y"])
    finally:
        derivation.CHAIN_FLAT_LIMIT = saved
    assert named.intermediates and definitions(named.zero_dynamics.values())  # what every test here is about
    return flat, named


def test_the_branch_model_keeps_intermediates_only_when_the_limit_is_lowered():
    flat, named = branch_inverses()
    assert not flat.intermediates and named.intermediates
    assert [z.name for z in named.zero_dynamics] == ["p_Lb"] == [z.name for z in flat.zero_dynamics]
    assert any(isinstance(w, Intermediate) for w in named.inputs["u"].atoms(Intermediate))
    assert named.orders == flat.orders == {"y": 1}


def test_zero_dynamics_through_intermediates_integrate_as_the_flat_ones():
    flat, named = branch_inverses()
    time = np.linspace(0.0, 1.0, 51)
    z0 = {"p_Lb": 0.01}
    a = flat.evaluate({"y": smooth}, time, z0=z0)
    b = named.evaluate({"y": smooth}, time, z0=z0)
    assert np.ptp(a["p_Lb"]) > 1e-3  # the zero dynamics move
    assert b["p_Lb"] == pytest.approx(a["p_Lb"], rel=1e-7, abs=1e-12)
    assert b["u"] == pytest.approx(a["u"], rel=1e-7)
    # Kirchhoff's laws walked back from the capacitor to the first node, independently: the branch
    # takes the node's voltage, L dp/dt = v1 - Rb p/L, and the source feeds the rest through Rs1
    from scipy.integrate import solve_ivp

    def node_one(tt):
        volts, current = smooth(tt), CEND * smooth(tt, derivative=1)
        for k in range(6, 1, -1):
            current = current + volts / shunt(k)
            volts = volts + series(k) * current
        return volts, current  # v1, the current through Rs2

    sol = solve_ivp(lambda tt, p: [float(node_one(tt)[0]) - 3.0 * p[0] / 0.05], (0.0, 1.0), [0.01],
                    t_eval=time, rtol=1e-11, atol=1e-13)
    assert b["p_Lb"] == pytest.approx(sol.y[0], rel=1e-6, abs=1e-10)
    v1, current = node_one(time)
    # the stable (non-causal) solution, bounded between the rest points at the ends, likewise
    stable = named.evaluate({"y": smooth}, time, zero_dynamics="stable")
    assert stable["p_Lb"] == pytest.approx(flat.evaluate({"y": smooth}, time, zero_dynamics="stable")["p_Lb"],
                                           rel=1e-6, abs=1e-9)
    assert b["u"] == pytest.approx(v1 + series(1) * (current + v1 / shunt(1) + b["p_Lb"] / 0.05), rel=1e-9)


def test_an_operating_point_through_intermediates_is_the_flat_one():
    flat, named = branch_inverses()
    assert named.zero_dynamics and definitions(named.zero_dynamics.values())
    a = flat.operating_point({"y": 0.7})
    b = named.operating_point({"y": 0.7})
    assert b.inputs["u"] == pytest.approx(a.inputs["u"], rel=1e-9)
    assert b.states["p_Lb"] == pytest.approx(a.states["p_Lb"], rel=1e-9)
    assert b.minimum_phase and a.minimum_phase
    assert b.verdict.eigenvalues == pytest.approx(a.verdict.eigenvalues, rel=1e-9)  # -Rb/Lb
    assert b.verdict.eigenvalues[0].real == pytest.approx(-3.0 / 0.05, rel=1e-9)


def test_sympy_solvers_are_never_given_rates_with_intermediates():
    """sympy takes an intermediate for an independent symbol: ``w = z + 1`` "has no z", so
    ``solve([w], [z])`` would find no rest point; such rates go to the numeric route instead."""
    from inversion.operating_point import _symbolic_solutions

    z = sympy.Symbol("z")
    w = Intermediate(z**3 + 2 * z + 3, "w")
    assert sympy.solve([w], [z], dict=True) == []  # what sympy alone would answer
    assert _symbolic_solutions([w], [z], "test") is None
    assert _symbolic_solutions([z**3 + 2 * z + 3], [z], "test")  # the same rate written flat: solved


def test_sensitivities_through_intermediates_are_the_flat_ones_and_the_finite_differences():
    flat, named = branch_inverses()
    time = np.linspace(0.0, 1.0, 21)
    z0 = {"p_Lb": 0.01}
    a = flat.evaluate({"y": smooth}, time, z0=z0, sensitivities=["Rs1", "Rp3", "Lb"])
    b = named.evaluate({"y": smooth}, time, z0=z0, sensitivities=["Rs1", "Rp3", "Lb"])
    values = named.graph.parameters
    for p in ["Rs1", "Rp3", "Lb"]:
        assert b.sensitivities["u"][p] == pytest.approx(a.sensitivities["u"][p], rel=1e-6, abs=1e-9)
        h = 1e-6 * values[p]
        up = named.evaluate({"y": smooth}, time, z0=z0, parameters={p: values[p] + h}, rtol=1e-12, atol=1e-14)
        down = named.evaluate({"y": smooth}, time, z0=z0, parameters={p: values[p] - h}, rtol=1e-12, atol=1e-14)
        assert b.sensitivities["u"][p] == pytest.approx((up["u"] - down["u"]) / (2 * h), rel=1e-4, abs=1e-6)


def test_the_numeric_zero_dynamics_compile_through_intermediates():
    from inversion.zero_dynamics import NumericZeroDynamics

    flat, named = branch_inverses()
    zf, zn = NumericZeroDynamics(flat), NumericZeroDynamics(named)
    signals = {("y", 0): 0.3, ("y", 1): -0.2}
    assert zn.rate_at([0.02], signals)[0] == pytest.approx(float(zf.rate_at([0.02], signals)[0]), rel=1e-10)
    assert zn.jacobian_at([0.02], signals) == pytest.approx(zf.jacobian_at([0.02], signals), rel=1e-10)


def test_nested_derivative_causality_keeps_its_shared_derivatives_named_and_evaluates_as_flat():
    """The derivatives that nested derivative causality takes share their subexpressions (the
    derivation's namer leaves them to ``invert``): with the limit lowered, ``invert`` names them
    (``name_shared``) and the input (7th derivative of y) and the five zero-dynamics states
    evaluate as those of the flat derivation."""
    import bondgraph.derivation as derivation

    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        from nested_derivative_causality import looped_chain
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    flat = inversion.invert(looped_chain(3), ["F"], ["y"])
    saved = derivation.CHAIN_FLAT_LIMIT
    derivation.CHAIN_FLAT_LIMIT = 2000
    try:
        named = inversion.invert(looped_chain(3), ["F"], ["y"])
    finally:
        derivation.CHAIN_FLAT_LIMIT = saved
    assert not flat.intermediates
    assert any(str(w).startswith("_s") for w, _ in named.intermediates)  # named by invert, not the derivation
    assert named.orders == flat.orders == {"y": 7} and len(named.zero_dynamics) == 5
    time = np.linspace(0.0, 1.0, 21)
    z0 = {"p_w1": 0.1, "q_k0b": -0.05}
    a, b = flat.evaluate({"y": smooth}, time, z0=z0), named.evaluate({"y": smooth}, time, z0=z0)
    assert b["F"] == pytest.approx(a["F"], rel=1e-8)
    for z in flat.zero_dynamics:
        assert b[str(z)] == pytest.approx(a[str(z)], rel=1e-7, abs=1e-10)
