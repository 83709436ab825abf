"""Tests of pneumatic_case.cylinder.reference_model: the hand-written reference equations."""

import numpy as np
import pytest
import sympy

from bondgraph.exceptions import ModelError
from pneumatic_case.cylinder.parameters import CylinderParameters
from pneumatic_case.cylinder.reference_model import (
    SYMBOL_NAMES,
    control_model_rhs,
    hand_force,
    hand_mass_flows,
    hand_pressures,
    hand_stiffness,
    hand_volumes,
    printed_q_P_paper,
    reference_signals,
    reference_symbols,
    thermal_chamber_states,
    thermal_initial_state,
    thermal_plant_rhs,
)

PARAMS = CylinderParameters()
S = reference_symbols()
t, y, K = reference_signals()


@pytest.fixture(scope="module")
def pressures():
    return hand_pressures(y, K, t)


@pytest.fixture(scope="module")
def flows():
    return hand_mass_flows(y, K, t)


def by_definition(P, V):
    """(V dP/dt + k P dV/dt) / (k r T_S): the mass flow that the polytropic model (12)-(13) needs."""
    return (V * sympy.diff(P, t) + S["k"] * P * sympy.diff(V, t)) / (S["k"] * S["r"] * S["T_S"])


# -- symbols --------------------------------------------------------------------


def test_symbols_are_plain_and_match_the_parameters():
    assert tuple(S) == SYMBOL_NAMES
    assert S == CylinderParameters.symbols()
    assert all(symbol.assumptions0 == sympy.Symbol(name).assumptions0 for name, symbol in S.items())
    assert (t, y, K) == (sympy.Symbol("t"), sympy.Function("y")(t), sympy.Function("K")(t))


def test_volume_rates():
    V_P, V_N = hand_volumes(y)
    assert sympy.simplify(sympy.diff(V_P, t) - S["S_P"] * y.diff(t)) == 0
    assert sympy.simplify(sympy.diff(V_N, t) + S["S_N"] * y.diff(t)) == 0


def test_D_is_constant_along_motion():
    V_P, V_N = hand_volumes(y)
    assert sympy.simplify(sympy.diff(S["S_N"] * V_P + S["S_P"] * V_N, t)) == 0


# -- (5) and (7) ------------------------------------------------------------------


def test_pressures_7_give_the_stiffness_5(pressures):
    P_P, P_N = pressures
    assert sympy.simplify(hand_stiffness(y, P_P, P_N) - K) == 0


def test_pressures_7_give_the_force_balance(pressures):
    P_P, P_N = pressures
    F = hand_force(y, t)
    assert sympy.simplify(S["S_P"] * P_P - S["S_N"] * P_N - F) == 0
    mechanics = S["S_P"] * P_P - S["S_N"] * P_N - S["b"] * y.diff(t) - S["F_ext"]
    assert sympy.simplify(mechanics - S["M"] * y.diff(t, 2)) == 0


# -- (14), (15) and the erratum ------------------------------------------------------


def test_closed_form_q_N_equals_its_definition(pressures, flows):
    _, P_N = pressures
    _, V_N = hand_volumes(y)
    assert sympy.simplify(flows[1] - by_definition(P_N, V_N)) == 0


def test_closed_form_q_P_equals_its_definition(pressures, flows):
    P_P, _ = pressures
    V_P, _ = hand_volumes(y)
    assert sympy.simplify(flows[0] - by_definition(P_P, V_P)) == 0


def test_printed_q_P_differs_from_the_derivation(pressures):
    """Erratum: the paper prints the last term of (15) with a minus sign.

    Differentiating (7) gives a plus sign; the printed form is off by twice that term.
    """
    P_P, _ = pressures
    V_P, V_N = hand_volumes(y)
    derived = by_definition(P_P, V_P)
    printed = printed_q_P_paper(y, K, t)
    difference = sympy.simplify(derived - printed)
    assert difference != 0
    D = S["S_N"] * V_P + S["S_P"] * V_N
    load_rate = S["M"] * y.diff(t, 3) + S["b"] * y.diff(t, 2)
    expected = 2 * V_P * S["S_N"] * V_P * load_rate / (S["k"] * S["r"] * S["T_S"] * S["S_P"] * D)
    assert sympy.simplify(difference - expected) == 0


def _mirror(expression):
    """Swap the chambers and reverse the axis: S_P<->S_N, V_Pd<->V_Nd, F_ext->-F_ext, y->-y."""
    swapped = expression.subs(
        {S["S_P"]: S["S_N"], S["S_N"]: S["S_P"], S["V_Pd"]: S["V_Nd"], S["V_Nd"]: S["V_Pd"], S["F_ext"]: -S["F_ext"]},
        simultaneous=True,
    )
    return swapped.subs(y, -y).doit()


def test_symmetry_maps_corrected_q_P_onto_q_N(flows):
    q_P, q_N = flows
    assert sympy.simplify(_mirror(q_P) - q_N) == 0
    assert sympy.simplify(_mirror(printed_q_P_paper(y, K, t)) - q_N) != 0


def test_no_flow_at_rest_with_constant_stiffness():
    q_P, q_N = hand_mass_flows(sympy.Rational(1, 10) + 0 * t, sympy.Integer(2500) + 0 * t, t)
    assert (q_P, q_N) == (0, 0)


def test_symbol_table_is_checked():
    with pytest.raises(ModelError, match="misses"):
        hand_pressures(y, K, t, {"S_P": S["S_P"]})


# -- numeric control model -------------------------------------------------------------


def _numeric(expression, subs):
    """Evaluate an expression of y(t), K(t) and their derivatives at numbers."""
    return float(expression.subs(subs).subs(PARAMS.numeric_substitutions()).doit())


def test_control_model_is_at_rest_on_the_pressures_7():
    P_P, P_N = hand_pressures(sympy.Float(-0.15) + 0 * t, sympy.Float(2500.0) + 0 * t, t)
    P_P = float(P_P.subs(PARAMS.numeric_substitutions()))
    P_N = float(P_N.subs(PARAMS.numeric_substitutions()))
    dx = control_model_rhs(0.0, [-0.15, 0.0, P_P, P_N], [0.0, 0.0], PARAMS)
    np.testing.assert_allclose(dx, 0.0, atol=1e-9)
    assert PARAMS.P_E < P_N < PARAMS.P_S and PARAMS.P_E < P_P < PARAMS.P_S


def test_hand_flows_drive_the_control_model_along_a_trajectory():
    """Round trip: feed (14)-(15) to (12)-(13) and get back the rates of (7)."""
    y_des = sympy.Rational(1, 10) * sympy.sin(2 * t)
    K_des = 2500 + 300 * sympy.cos(3 * t)
    P_P, P_N = hand_pressures(y_des, K_des, t)
    q_P, q_N = hand_mass_flows(y_des, K_des, t)
    subs = PARAMS.numeric_substitutions()
    functions = [sympy.lambdify(t, e.subs(subs)) for e in (y_des, y_des.diff(t), P_P, P_N, q_P, q_N)]
    rates = [sympy.lambdify(t, e.diff(t).subs(subs)) for e in (y_des.diff(t), P_P, P_N)]
    for time in (0.1, 0.4, 0.9, 1.3):
        y0, v0, pp, pn, qp, qn = (f(time) for f in functions)
        dx = control_model_rhs(time, [y0, v0, pp, pn], [qp, qn], PARAMS)
        expected = [v0] + [g(time) for g in rates]
        np.testing.assert_allclose(dx, expected, rtol=1e-9, atol=1e-9)


def test_control_model_is_vectorised():
    x = np.array([[0.0, 0.1], [0.0, 0.2], [3e5, 4e5], [3e5, 2e5]])
    dx = control_model_rhs(0.0, x, np.zeros((2, 2)), PARAMS)
    assert dx.shape == (4, 2)
    np.testing.assert_allclose(dx[:, 1], control_model_rhs(0.0, x[:, 1], [0.0, 0.0], PARAMS))


# -- numeric thermal plant ----------------------------------------------------------------

RNG = np.random.default_rng(20030901)


def random_thermal_states(n, params, temperature=None):
    y = RNG.uniform(-0.2, 0.2, n)
    v = RNG.uniform(-0.5, 0.5, n)
    P_P = RNG.uniform(1e5, 7e5, n)
    P_N = RNG.uniform(1e5, 7e5, n)
    T_P = RNG.uniform(250.0, 350.0, n) if temperature is None else np.full(n, temperature)
    T_N = RNG.uniform(250.0, 350.0, n) if temperature is None else np.full(n, temperature)
    states = []
    for i in range(n):
        xp = thermal_initial_state(y[i], P_P[i], P_N[i], T_P[i], params)
        xn = thermal_initial_state(y[i], P_P[i], P_N[i], T_N[i], params)
        states.append([y[i], v[i], xp[2], xp[3], xn[4], xn[5]])
    return np.array(states).T


def random_flows(n):
    return RNG.uniform(0.0, 12e-3, (4, n))


def test_initial_state_round_trip():
    x0 = thermal_initial_state(0.05, 4e5, 2.5e5, 300.0, PARAMS)
    P_P, T_P, P_N, T_N = thermal_chamber_states(x0, PARAMS)
    assert (P_P, T_P, P_N, T_N) == pytest.approx((4e5, 300.0, 2.5e5, 300.0))
    assert x0[1] == 0.0


def test_thermal_mass_is_conserved_without_flows():
    x = random_thermal_states(20, PARAMS)
    dx = thermal_plant_rhs(0.0, x, np.zeros((5, 20)), PARAMS)
    np.testing.assert_array_equal(dx[2], 0.0)
    np.testing.assert_array_equal(dx[4], 0.0)


def test_thermal_mass_balance_follows_the_flows():
    x = random_thermal_states(10, PARAMS)
    q = random_flows(10)
    inputs = {"q_in_P": q[0], "q_out_P": q[1], "q_in_N": q[2], "q_out_N": q[3], "F_f": 0.0}
    dx = thermal_plant_rhs(0.0, x, inputs, PARAMS)
    np.testing.assert_allclose(dx[2], q[0] - q[1])
    np.testing.assert_allclose(dx[4], q[2] - q[3])


def test_thermal_energy_balance_without_flows_or_heat():
    """Closed adiabatic chambers: d(U_P + U_N + M v^2 / 2)/dt = -(b v + F_f + F_ext) v."""
    params = PARAMS.replace(K_th=0.0)
    x = random_thermal_states(20, params)
    F_f = RNG.uniform(-15.0, 15.0, 20)
    inputs = np.vstack([np.zeros((4, 20)), F_f])
    dx = thermal_plant_rhs(0.0, x, inputs, params)
    v = x[1]
    power = dx[3] + dx[5] + params.M * v * dx[1]
    np.testing.assert_allclose(power, -(params.b * v + F_f + params.F_ext) * v, rtol=1e-9, atol=1e-9)


def test_thermal_pressure_rate_reduces_to_the_polytropic_model():
    """k = gamma, no heat exchange, gas at T_S: the thermal dP/dt is (12)-(13)."""
    params = PARAMS.replace(k=PARAMS.gamma, K_th=0.0)
    n = 25
    x = random_thermal_states(n, params, temperature=params.T_S)
    q = random_flows(n)
    dx = thermal_plant_rhs(0.0, x, np.vstack([q, np.zeros(n)]), params)
    y, v, m_P, U_P, m_N, U_N = x
    V_P, V_N = params.V_P(y), params.V_N(y)
    # P = r U / (c_v V)  =>  dP/dt = r / c_v (dU/dt / V - U dV/dt / V^2)
    dP_P = params.r / params.c_v * (dx[3] / V_P - U_P * params.S_P * v / V_P**2)
    dP_N = params.r / params.c_v * (dx[5] / V_N + U_N * params.S_N * v / V_N**2)
    P_P, _, P_N, _ = thermal_chamber_states(x, params)
    polytropic = control_model_rhs(0.0, np.vstack([y, v, P_P, P_N]), np.vstack([q[0] - q[1], q[2] - q[3]]), params)
    np.testing.assert_allclose(dP_P, polytropic[2], rtol=1e-9)
    np.testing.assert_allclose(dP_N, polytropic[3], rtol=1e-9)
    np.testing.assert_allclose(dx[1], polytropic[1], rtol=1e-9, atol=1e-9)


def test_heat_exchange_pulls_the_gas_to_the_wall_temperature():
    x = thermal_initial_state(0.0, 3e5, 3e5, 320.0, PARAMS)
    dx = thermal_plant_rhs(0.0, x, np.zeros(5), PARAMS)
    assert dx[3] < 0 and dx[5] < 0
    assert dx[3] == pytest.approx(PARAMS.K_th * PARAMS.A_P(0.0) * (PARAMS.T_cyl - 320.0))


def test_thermal_inputs_are_checked():
    x = thermal_initial_state(0.0, 3e5, 3e5, 293.15, PARAMS)
    with pytest.raises(ModelError, match="miss q_out_N, F_f"):
        thermal_plant_rhs(0.0, x, {"q_in_P": 0.0, "q_out_P": 0.0, "q_in_N": 0.0}, PARAMS)
    with pytest.raises(ModelError, match="array of 5"):
        thermal_plant_rhs(0.0, x, [0.0, 0.0], PARAMS)
