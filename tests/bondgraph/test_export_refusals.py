"""Exports refuse what they cannot take (issue 20, section 5).

* ``linearize`` of a model whose laws or outputs use ``abs``, ``sign``,
  ``Min``/``Max`` or ``floor``: at a regular point the jacobian is the
  finite-difference slope of the same equations (an independent route:
  ``rhs_function`` of the state equations, evaluated numerically); at a
  kink, an :class:`EquationError` naming the term, the law and the point;
  where the kink is smooth (``e*abs(e)`` at 0) the derivative.
* ``to_control`` of a model with a declared function takes the callables
  up front (``functions=``), and simulates like ``StateEquations.simulate``
  with the same callables; a missing, extra or non-callable one is refused
  before any work; ``linearize`` refuses the function by name.
"""

import numpy as np
import pytest
import sympy

import bondgraph
from bondgraph import BondGraph, C, De, OneJunction, R, Sf, ZeroJunction, state_equations
from bondgraph.exceptions import EquationError, ModelError

control = pytest.importorskip("control")


def tank(law, output=None):
    """A tank of section A fed by Q, drained through the law *law*; level h out."""
    bg = BondGraph("tank", parameters={"A": 2.0, "a": 0.5})
    bg.add(Sf("Q"), ZeroJunction("J"), C("tank", parameter="A"), R("out", law=law), De("h"))
    for x, y in [("Q", "J"), ("J", "tank"), ("J", "out"), ("J", "h")]:
        bg.connect(x, y)
    return bg


NON_SMOOTH = ["f = a*abs(e)", "f = a*sign(e)*sqrt(abs(e))", "f = a*Max(e, 0)", "f = a*Min(e, 1) + e",
              "f = a*e*abs(e)", "f = a*sign(e)*e**2", "f = a*Heaviside(e - 1)*e"]


def finite_difference_slope(bg, q, u):
    """d(dq/dt)/dq and d(dq/dt)/dQ by central differences of the simulated right-hand side."""
    f = state_equations(bg).rhs_function()
    h = 1e-6 * (1 + abs(q))
    a = (f(0.0, np.array([q + h]), np.array([u])) - f(0.0, np.array([q - h]), np.array([u])))[0] / (2 * h)
    b = (f(0.0, np.array([q]), np.array([u + 1e-6])) - f(0.0, np.array([q]), np.array([u - 1e-6])))[0] / 2e-6
    return a, b


@pytest.mark.parametrize("law", NON_SMOOTH)
def test_non_smooth_laws_linearise_at_regular_points(law):
    rng = np.random.default_rng(len(law))
    bg = tank(law)
    for q in list(rng.uniform(-6, 6, 6)) + [3.7, -3.7]:
        if abs(q / 2.0) < 1e-3 or abs(q / 2.0 - 1) < 1e-3:
            continue
        lin = bondgraph.linearize(bg, x0={"q_tank": q}, u0={"Q": 0.5})
        a, b = finite_difference_slope(bg, q, 0.5)
        assert float(lin.A[0, 0]) == pytest.approx(a, rel=1e-6, abs=1e-8), (law, q)
        assert float(lin.B[0, 0]) == pytest.approx(b, rel=1e-6, abs=1e-8)
        assert float(lin.C[0, 0]) == pytest.approx(0.5)


@pytest.mark.parametrize("law, q, term", [("f = a*abs(e)", 0.0, "Abs"), ("f = a*sign(e)*sqrt(abs(e))", 0.0, "Abs"),
                                          ("f = a*Max(e, 0)", 0.0, "Max"), ("f = a*Min(e, 1) + e", 2.0, "Min"),
                                          ("f = a*Heaviside(e - 1)*e", 2.0, "Heaviside"),
                                          ("f = a*floor(e) + e", 4.0, "floor")])
def test_at_a_kink_the_error_names_the_term_the_law_and_the_point(law, q, term):
    with pytest.raises(EquationError, match=rf"linearize: .*{term}\(.*not differentiable at the operating point.*"
                                            rf"law of 'out'.*q_tank={q:g}"):
        bondgraph.linearize(tank(law), x0={"q_tank": q}, u0={"Q": 0.5})


@pytest.mark.parametrize("law", ["f = a*e*abs(e)", "f = a*sign(e)*e**2"])
def test_a_smooth_point_of_a_non_smooth_law_has_its_derivative(law):
    lin = bondgraph.linearize(tank(law), x0={"q_tank": 0.0}, u0={"Q": 0.5})
    assert float(lin.A[0, 0]) == 0.0


def test_an_output_at_a_kink_is_named():
    with pytest.raises(EquationError, match=r"in C: Abs\(q_tank/A\) is not differentiable"):
        bondgraph.linearize(tank("f = a*e"), x0={"q_tank": 0.0}, outputs={"level": "abs(h)"})
    lin = bondgraph.linearize(tank("f = a*e"), x0={"q_tank": -3.0}, outputs={"level": "abs(h)"})
    assert float(lin.C[0, 0]) == pytest.approx(-0.5)


# ------------------------------------------------------------------ model functions


def tank_with_function():
    bg = BondGraph("tankf", parameters={"A": 2.0})
    bg.add_function("phi")
    bg.add(Sf("Q"), ZeroJunction("J"), C("tank", parameter="A"), R("out", law="f = phi(e)"), De("h"))
    for x, y in [("Q", "J"), ("J", "tank"), ("J", "out"), ("J", "h")]:
        bg.connect(x, y)
    return bg


def test_to_control_takes_model_functions_as_callables():
    bg = tank_with_function()
    phi = lambda e: 0.5 * np.sqrt(abs(e))  # noqa: E731
    sys = bondgraph.to_control(bg, functions={"phi": phi})
    T = np.linspace(0.0, 4.0, 81)
    run = control.input_output_response(sys, T, 0.3 * np.ones_like(T), [1.0], solve_ivp_kwargs={"rtol": 1e-10,
                                                                                                "atol": 1e-12})
    # independent route: the same ODE written out by hand, integrated by scipy
    from scipy.integrate import solve_ivp

    ref = solve_ivp(lambda _, q: [0.3 - 0.5 * np.sqrt(abs(q[0] / 2.0))], (0.0, 4.0), [1.0], t_eval=T,
                    rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(run.states[0], ref.y[0], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(run.outputs, ref.y[0] / 2.0, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("functions, message", [
    (None, r"to_control: the laws call the model function\(s\) phi: give each as a Python callable"),
    ({}, r"call the model function\(s\) phi"),
    ({"phi": abs, "psi": abs}, r"functions names psi, which the equations do not call"),
    ({"phi": 3.0}, r"functions\['phi'\] must be callable"),
    ("phi", r"functions must be a mapping"),
])
def test_to_control_refuses_missing_or_bad_callables_up_front(functions, message):
    with pytest.raises(ModelError, match=message):
        bondgraph.to_control(tank_with_function(), functions=functions)


def test_linearize_refuses_a_model_function_by_name():
    with pytest.raises(ModelError, match=r"linearize: the laws call the model function\(s\) phi"):
        bondgraph.linearize(tank_with_function(), x0={"q_tank": 1.0})
