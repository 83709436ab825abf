"""The case study as the toolkit derives it, against hand derivations."""

import numpy as np
import pytest
import sympy

import pneumatic_case
from bondgraph import state_equations
from inversion import lie_derivative
from pneumatic_case.control.controller import W_K, W_Y, control_analysis, flatness_law
from pneumatic_case.cylinder.inversion_study import inverse_model, structural_reports
from pneumatic_case.cylinder.models import control_model, stiffness_expression, thermal_model
from pneumatic_case.cylinder.parameters import CylinderParameters
from pneumatic_case.bench.plant import Plant, friction_expression, orifice_flow_expression
from pneumatic_case.cylinder.reference_model import (
    control_model_rhs,
    hand_mass_flows,
    hand_pressures,
    printed_q_P_paper,
    reference_signals,
    thermal_plant_rhs,
)
from pneumatic_case.bench.friction import stribeck_friction
from pneumatic_case.bench.servovalve import orifice_mass_flow, static_flows

PARAMETER_NAMES = {"S_P", "S_N", "V_Pd", "V_Nd", "l", "k", "r", "T_S", "M", "b", "F_ext"}


@pytest.fixture(scope="module")
def flows():
    return pneumatic_case.inverse_mass_flows()


@pytest.fixture(scope="module")
def reference():
    t, y, K = reference_signals()
    return t, y, K


def test_inverse_mass_flows_names(flows, reference):
    t, y, K = reference
    assert set(flows) == {"q_P", "q_N"}
    for expr in flows.values():
        names = {s.name for s in expr.free_symbols} - {"t"}
        assert names <= PARAMETER_NAMES
        assert expr.has(y) and expr.has(K)


@pytest.mark.parametrize("name, index", [("q_P", 0), ("q_N", 1)])
def test_mass_flows_equal_hand_derived_14_15(flows, reference, name, index):
    t, y, K = reference
    hand = hand_mass_flows(y, K, t)[index]
    assert sympy.simplify(flows[name] - hand) == 0


def test_pressures_equal_hand_derived_7(reference):
    t, y, K = reference
    inv = inverse_model()
    P_P, P_N = hand_pressures(y, K, t)
    assert sympy.simplify(inv.states["P_P"] - P_P) == 0
    assert sympy.simplify(inv.states["P_N"] - P_N) == 0


def test_printed_15_has_a_sign_error(flows, reference):
    """The paper prints the last term of (15) with a minus: the derivation gives a plus."""
    t, y, K = reference
    printed = printed_q_P_paper(y, K, t)
    difference = sympy.simplify(flows["q_P"] - printed)
    assert difference != 0
    # the difference is exactly twice the last term, S_N V_P (M j + b a) times the prefactor
    s = {n: sympy.Symbol(n) for n in PARAMETER_NAMES}
    V_P = s["V_Pd"] + s["S_P"] * (s["l"] / 2 + y)
    V_N = s["V_Nd"] + s["S_N"] * (s["l"] / 2 - y)
    D = s["S_N"] * V_P + s["S_P"] * V_N
    last = V_P / (s["k"] * s["r"] * s["T_S"] * s["S_P"] * D) * s["S_N"] * V_P * (
        s["M"] * y.diff(t, 3) + s["b"] * y.diff(t, 2))
    assert sympy.simplify(difference - 2 * last) == 0


def test_orders_of_the_inverse():
    assert inverse_model().orders == {"y": 3, "K": 1}
    assert inverse_model().is_flat


def test_voltages_by_inverting_the_servo_law_16():
    inv = inverse_model(servo="polynomial")
    P_P = inv.states["P_P"]
    phi = sympy.Function("phi_P")
    psi = sympy.Function("psi_P")
    q_P = inverse_model().inputs["q_P"]
    assert sympy.simplify(inv.inputs["u_P"] - (q_P - phi(P_P)) / psi(P_P)) == 0


def test_control_model_equations_match_hand_ode():
    p = CylinderParameters()
    eqs = state_equations(control_model(p))
    f = eqs.rhs_function()
    rng = np.random.default_rng(3)
    names = [s.name for s in eqs.states]
    for _ in range(5):
        y, v, P_P, P_N = rng.uniform(-0.2, 0.2), rng.uniform(-0.5, 0.5), rng.uniform(1e5, 7e5), rng.uniform(1e5, 7e5)
        q = rng.uniform(-5e-3, 5e-3, 2)
        x = {"y": y, "p_M": p.M * v, "P_P": P_P, "P_N": P_N}
        got = dict(zip(names, f(0.0, [x[n] for n in names], q)))
        ref = control_model_rhs(0.0, [y, v, P_P, P_N], q, p)
        assert got["y"] == pytest.approx(ref[0], rel=1e-12)
        assert got["p_M"] / p.M == pytest.approx(ref[1], rel=1e-10)
        assert got["P_P"] == pytest.approx(ref[2], rel=1e-10)
        assert got["P_N"] == pytest.approx(ref[3], rel=1e-10)


def test_thermal_model_equations_match_hand_ode():
    p = CylinderParameters()
    eqs = state_equations(thermal_model(p))
    f = eqs.rhs_function()
    names = [s.name for s in eqs.states]
    inputs = [u.name for u in eqs.inputs]
    rng = np.random.default_rng(4)
    for _ in range(5):
        y, v = rng.uniform(-0.2, 0.2), rng.uniform(-0.5, 0.5)
        P_P, P_N, T_P, T_N = rng.uniform(1e5, 7e5), rng.uniform(1e5, 7e5), rng.uniform(250, 350), rng.uniform(250, 350)
        V_P, V_N = p.V_P(y), p.V_N(y)
        m_P, m_N = P_P * V_P / (p.r * T_P), P_N * V_N / (p.r * T_N)
        x = {"y": y, "p_M": p.M * v, "m_P": m_P, "U_P": m_P * p.c_v * T_P, "m_N": m_N, "U_N": m_N * p.c_v * T_N}
        q_in_P, q_out_P, q_in_N, q_out_N = rng.uniform(0, 5e-3, 4)
        F_f = rng.uniform(-15, 15)
        u = {"F_f": F_f, "q_P": q_in_P - q_out_P, "q_N": q_in_N - q_out_N,
             "H_P": p.c_p * (p.T_S * q_in_P - T_P * q_out_P), "H_N": p.c_p * (p.T_S * q_in_N - T_N * q_out_N)}
        got = dict(zip(names, f(0.0, [x[n] for n in names], [u[n] for n in inputs])))
        ref = thermal_plant_rhs(0.0, [y, v, x["m_P"], x["U_P"], x["m_N"], x["U_N"]],
                                [q_in_P, q_out_P, q_in_N, q_out_N, F_f], p)
        assert got["y"] == pytest.approx(ref[0], rel=1e-10)
        assert got["p_M"] / p.M == pytest.approx(ref[1], rel=1e-9, abs=1e-9)
        for i, n in enumerate(["m_P", "U_P", "m_N", "U_N"], start=2):
            assert got[n] == pytest.approx(ref[i], rel=1e-9, abs=1e-12)


def test_plant_orifice_expression_matches_servovalve_module():
    p = CylinderParameters()
    C = p.valve_conductance
    for p_up, p_down, T in [(7e5, 1e5, 293.15), (7e5, 5e5, 300.0), (3e5, 2.9e5, 280.0), (2e5, 3e5, 293.15)]:
        expected = orifice_mass_flow(p_up, p_down, T, C, p.b_cr)
        assert float(orifice_flow_expression(p_up, p_down, T, C, p.b_cr)) == pytest.approx(float(expected), rel=1e-12, abs=1e-15)
    for v in (-0.3, -1e-3, 0.0, 2e-4, 0.05):
        assert float(friction_expression(v, p, 1e-3)) == pytest.approx(float(stribeck_friction(v, p, v_eps=1e-3)), abs=1e-12)


def test_plant_rhs_matches_hand_ode_with_servovalve_flows():
    p = CylinderParameters()
    plant = Plant(p)
    x = plant.initial_state(0.05, 4e5, 3e5)
    x[plant.state_names.index("p_M")] = p.M * 0.1
    x[plant.state_names.index("s_P")] = 4.0
    x[plant.state_names.index("s_N")] = -2.0
    dx = dict(zip(plant.state_names, plant.derivative(x, 0.0, 0.0)))
    m = plant.measure(x)
    q_in_P, q_out_P = static_flows(4.0, m["P_P"], m["T_P"], p)
    q_in_N, q_out_N = static_flows(-2.0, m["P_N"], m["T_N"], p)
    F_f = float(stribeck_friction(0.1, p, v_eps=1e-3))
    s = dict(zip(plant.state_names, x))
    ref = thermal_plant_rhs(0.0, [s["y"], 0.1, s["m_P"], s["U_P"], s["m_N"], s["U_N"]],
                            [float(q_in_P), float(q_out_P), float(q_in_N), float(q_out_N), F_f], p)
    assert dx["U_P"] == pytest.approx(ref[3], rel=1e-9)
    assert dx["m_N"] == pytest.approx(ref[4], rel=1e-9)
    assert dx["p_M"] / p.M == pytest.approx(ref[1], rel=1e-9)
    # the spool is driven towards the command by the valve dynamics
    assert dx["w_P"] < 0 and dx["w_N"] > 0


def test_flatness_law_linearises_position_and_stiffness():
    eqs, analysis = control_analysis()
    assert analysis.relative_degrees == [3, 1]
    law = flatness_law()
    closed = [e.xreplace(law) for e in eqs.rhs]
    y = sympy.Symbol("y")
    d3y = lie_derivative(lie_derivative(lie_derivative(y, eqs.states, closed), eqs.states, closed), eqs.states, closed)
    dK = lie_derivative(stiffness_expression(), eqs.states, closed)
    assert sympy.simplify(d3y - W_Y) == 0
    assert sympy.simplify(dK - W_K) == 0


def test_structural_reports_of_both_models():
    reports = structural_reports()
    control = reports["control"]
    assert [p.order for p in control.path_set.paths] == [3, 1]
    assert control.total_order == control.n_states == 4 and control.flat
    assert all(pr["valid"] and pr["total_order"] == 4 for pr in control.pairings)
    thermal = reports["thermal"]
    assert thermal.n_states == 6
    assert thermal.lie.relative_degrees == [3, 1]
    assert [p.order for p in thermal.path_set.paths] == [3, 1]
    assert thermal.zero_dynamics_dimension == 2 and not thermal.flat
