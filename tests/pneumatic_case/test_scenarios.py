"""Tests of pneumatic_case.bench.scenarios: the desired trajectories of figures 7 and 8."""

import math

import numpy as np
import pytest
import sympy

from bondgraph.exceptions import TrajectoryError
from inversion.trajectories import constant
from pneumatic_case.cylinder.parameters import CylinderParameters
from pneumatic_case.cylinder.reference_model import hand_mass_flows, hand_pressures, reference_signals
from pneumatic_case.bench.scenarios import MOVES, Scenario, figure7, figure8, position_profile, scenarios

PARAMS = CylinderParameters()


@pytest.fixture(scope="module", params=["fig7", "fig8"])
def scenario(request):
    return scenarios()[request.param]


def test_both_scenarios_are_listed():
    found = scenarios()
    assert set(found) == {"fig7", "fig8"}
    assert all(isinstance(s, Scenario) and s.duration == 5.0 and s.description for s in found.values())


def test_position_holds_and_moves(scenario):
    y = scenario.y
    np.testing.assert_array_equal(y([0.0, 0.25, 0.5]), -0.15)
    np.testing.assert_array_equal(y([1.5, 2.0, 2.5]), 0.15)
    np.testing.assert_array_equal(y([3.5, 4.2, 5.0]), -0.15)
    assert y(1.0) == pytest.approx(0.0, abs=1e-15) and y(3.0) == pytest.approx(0.0, abs=1e-15)
    assert MOVES == ((0.5, 1.5), (2.5, 3.5))


def test_position_is_c3_with_degree_7_moves(scenario):
    y = scenario.y
    assert y.smoothness == 3
    assert y.degree == 7
    for t_edge in (0.5, 1.5, 2.5, 3.5):
        for order in (1, 2, 3):
            assert y(t_edge, order, side="left") == 0.0 and y(t_edge, order, side="right") == 0.0
    y.require(3)


def test_position_peak_velocity_of_the_degree_7_move():
    y = figure7().y
    # p'(1/2) = 35/16 for the degree-7 shape; amplitude 0.3 m over 1 s
    assert y(1.0, 1) == pytest.approx(0.3 * 35 / 16)
    assert y(3.0, 1) == pytest.approx(-0.3 * 35 / 16)


def test_fig7_stiffness_is_constant():
    K = figure7().K
    t = np.linspace(0, 5, 51)
    np.testing.assert_array_equal(K(t), 2500.0)
    np.testing.assert_array_equal(K(t, 1), 0.0)
    assert K.smoothness == math.inf
    assert figure7().differentiability() == (3, math.inf)


def test_fig8_stiffness_profile():
    K = figure8().K
    for t0, t1 in MOVES:
        s = np.linspace(0.0, 1.0, 11)
        np.testing.assert_allclose(K(t0 + s * (t1 - t0)), 2000 + 1000 * 4 * s * (1 - s))
    np.testing.assert_array_equal(K([0.0, 0.4, 2.0, 4.0, 5.0]), 2000.0)
    assert K(1.0) == 3000.0 and K(3.0) == 3000.0


def test_fig8_stiffness_is_only_c0():
    """Value continuous, dK/dt jumps by 4000 N/m/s at each move start and end.

    The paper says "only once differentiable": differentiable piecewise, with a
    bounded dK/dt; in continuity-class terms it is C^0.
    """
    K = figure8().K
    assert K.smoothness == 0
    assert K.smoothness_limit == (0.5, 1)
    assert K(0.5, 1, side="left") == 0.0 and K(0.5, 1, side="right") == 4000.0
    assert K(1.5, 1, side="left") == -4000.0 and K(1.5, 1, side="right") == 0.0
    with pytest.raises(TrajectoryError, match=r"only C\^0"):
        K.require(1)


def test_evaluate_returns_every_needed_signal(scenario):
    t = scenario.times(1e-3)
    assert len(t) == 5001
    signals = scenario.evaluate(t)
    assert set(signals) == {"t", "y", "v", "a", "j", "K", "dK"}
    assert all(signals[key].shape == (5001,) for key in signals)
    np.testing.assert_array_equal(signals["j"], scenario.y(t, 3))


def test_sympy_forms_match(scenario):
    t = sympy.Symbol("t")
    y_expr = scenario.y.sympy_expression(t)
    K_expr = scenario.K.sympy_expression(t)
    for time in (0.3, 0.9, 2.2, 3.1, 4.9):
        assert float(y_expr.subs(t, time)) == pytest.approx(scenario.y(time), abs=1e-12)
        assert float(K_expr.subs(t, time)) == pytest.approx(scenario.K(time), rel=1e-12)


def test_position_profile_is_configurable():
    y = position_profile(0.0, 0.1, moves=((0.0, 1.0), (2.0, 2.5)), duration=3.0, smoothness=2)
    assert y(1.5) == 0.1 and y(3.0) == 0.0 and y.smoothness == 2


def test_scenario_validation():
    with pytest.raises(TrajectoryError, match="duration must be > 0"):
        Scenario("bad", 0.0, constant(0.0), constant(1.0))
    with pytest.raises(TrajectoryError, match="K must be a Trajectory"):
        Scenario("bad", 1.0, constant(0.0), 2500.0)


def _inverse_model_functions():
    """(7), (14), (15) as numpy functions of (y, v, a, j, K, dK)."""
    t, y, K = reference_signals()
    names = sympy.symbols("y v a j K dK")
    replacements = [
        (y.diff(t, 3), names[3]),
        (y.diff(t, 2), names[2]),
        (y.diff(t), names[1]),
        (K.diff(t), names[5]),
        (y, names[0]),
        (K, names[4]),
    ]
    subs = PARAMS.numeric_substitutions()
    expressions = hand_pressures(y, K, t) + hand_mass_flows(y, K, t)
    functions = []
    for expression in expressions:
        for old, new in replacements:
            expression = expression.subs(old, new)
        functions.append(sympy.lambdify(names, expression.subs(subs), "numpy"))
    return functions


def test_scenarios_are_feasible_for_the_default_bench(scenario):
    """Pressures from (7) stay inside [P_E, P_S] and flows from (14)-(15) below q_max.

    Measured: fig7 P in [2.26, 4.34] bar, |q| <= 2.8 g/s; fig8 P in [1.95, 5.15] bar,
    |q| <= 3.4 g/s (dry friction omitted).
    """
    signals = scenario.evaluate(scenario.times(1e-3))
    arguments = [signals[key] for key in ("y", "v", "a", "j", "K", "dK")]
    P_P, P_N, q_P, q_N = (f(*arguments) for f in _inverse_model_functions())
    for P in (P_P, P_N):
        assert np.all((P > 1.5e5) & (P < 6e5))
    for q in (q_P, q_N):
        assert np.max(np.abs(q)) < 0.5 * PARAMS.q_max
