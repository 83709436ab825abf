"""Tests of bondgraph.equations: state equations against hand derivations and simulation."""

import numpy as np
import pytest
import sympy
from scipy.integrate import solve_ivp

from bondgraph import (
    C,
    BondGraph,
    BondGraphError,
    ModelError,
    OneJunction,
    R,
    Se,
    ZeroJunction,
    assign_causality,
    state_equations,
    t,
)

S = sympy.Symbol


def rhs_by_name(eqs):
    """Mapping state name -> right-hand side."""
    assert len(eqs.states) == len(eqs.rhs)
    return {s.name: e for s, e in zip(eqs.states, eqs.rhs)}


def same(a, b):
    return sympy.simplify(sympy.sympify(a) - sympy.sympify(b)) == 0


# ------------------------------------------------------------ two-stage RC line


def test_rc_line_states_and_inputs(rc_two_stage):
    eqs = state_equations(rc_two_stage)
    assert sorted(s.name for s in eqs.states) == ["q_C1", "q_C2"]
    assert eqs.inputs == [S("u")]


def test_rc_line_equations_match_hand_derivation(rc_two_stage):
    u, R1, C1, R2, C2, q1, q2 = sympy.symbols("u R1 C1 R2 C2 q_C1 q_C2")
    rhs = rhs_by_name(state_equations(rc_two_stage))
    assert same(rhs["q_C1"], (u - q1 / C1) / R1 - (q1 / C1 - q2 / C2) / R2)
    assert same(rhs["q_C2"], (q1 / C1 - q2 / C2) / R2)


def test_rc_line_is_an_explicit_ode(rc_two_stage):
    eqs = state_equations(rc_two_stage)
    assert (eqs.is_dae, eqs.explicit) == (False, True)
    assert eqs.implicit == [] and eqs.dependent == {}


def test_rc_line_parameters_used(rc_two_stage):
    assert [p.name for p in state_equations(rc_two_stage).parameters] == ["C1", "C2", "R1", "R2"]


def test_equations_accept_an_existing_assignment(rc_two_stage):
    eqs = state_equations(assign_causality(rc_two_stage))
    assert rhs_by_name(eqs) == rhs_by_name(state_equations(rc_two_stage))


# ------------------------------------------------------- parallel capacitors (DAE)


@pytest.mark.parametrize("order", [("C1", "C2"), ("C2", "C1")])
def test_parallel_capacitors_dae_solved_explicitly(models, order):
    eqs = state_equations(models.rc_line(r2=False, capacitor_order=order))
    assert (eqs.is_dae, eqs.explicit) == (True, True)
    assert len(eqs.states) == 1


@pytest.mark.parametrize("order", [("C1", "C2"), ("C2", "C1")])
def test_parallel_capacitors_equation(models, order):
    eqs = state_equations(models.rc_line(r2=False, capacitor_order=order))
    (state,) = eqs.states
    k = state.name[2:]
    u, R1, C1, C2 = sympy.symbols("u R1 C1 C2")
    Ck, q = S(k), state
    # with C2 kept integral: dq_C2/dt = (C2 u - q_C2) / (R1 (C1 + C2))
    assert same(eqs.rhs[0], (Ck * u - q) / (R1 * (C1 + C2)))


@pytest.mark.parametrize("order", [("C1", "C2"), ("C2", "C1")])
def test_parallel_capacitors_dependent_state(models, order):
    eqs = state_equations(models.rc_line(r2=False, capacitor_order=order))
    (state,) = eqs.states
    k = state.name[2:]
    j = "C2" if k == "C1" else "C1"
    assert list(eqs.dependent) == [S(f"q_{j}")]
    assert same(eqs.dependent[S(f"q_{j}")], S(j) * state / S(k))


def test_parallel_capacitors_implicit_form_holds_on_the_solution(rc_without_r2):
    eqs = state_equations(rc_without_r2)
    (state,) = eqs.states
    derivative = sympy.Derivative(sympy.Function(state.name)(t), t)
    (eq,) = eqs.implicit
    assert same(eq.lhs.subs(derivative, eqs.rhs[0]) - eq.rhs.subs(derivative, eqs.rhs[0]), 0)


# ---------------------------------------------------------- series resistors (loop)


def test_series_resistors_loop_solved(rc_without_c1):
    u, R1, R2, C2, q2 = sympy.symbols("u R1 R2 C2 q_C2")
    eqs = state_equations(rc_without_c1)
    assert eqs.states == [q2]
    assert same(eqs.rhs[0], (u - q2 / C2) / (R1 + R2))


def test_series_resistors_flags(rc_without_c1):
    eqs = state_equations(rc_without_c1)
    assert (eqs.is_dae, eqs.explicit) == (True, True)
    assert eqs.algebraic_loops == [["R1", "R2"]]


# ------------------------------------------------------------------- DC motor


def test_motor_voltage_drive_equations(motor_voltage):
    V, Ra, La, K, Jr, bm, pL, pJ = sympy.symbols("V Ra La K Jr bm p_La p_Jr")
    eqs = state_equations(motor_voltage)
    rhs = rhs_by_name(eqs)
    assert sorted(rhs) == ["p_Jr", "p_La"]
    assert same(rhs["p_La"], V - Ra * pL / La - K * pJ / Jr)
    assert same(rhs["p_Jr"], K * pL / La - bm * pJ / Jr)


def test_motor_speed_output(motor_voltage):
    eqs = state_equations(motor_voltage)
    assert list(eqs.outputs) == ["omega"]
    assert same(eqs.outputs["omega"], S("p_Jr") / S("Jr"))


def test_motor_voltage_drive_is_an_ode(motor_voltage):
    eqs = state_equations(motor_voltage)
    assert (eqs.is_dae, eqs.explicit, eqs.dependent) == (False, True, {})


def test_motor_current_drive_equation(motor_current):
    i_s, K, Jr, bm, pJ = sympy.symbols("i_s K Jr bm p_Jr")
    eqs = state_equations(motor_current)
    assert eqs.states == [pJ]
    assert same(eqs.rhs[0], K * i_s - bm * pJ / Jr)


def test_motor_current_drive_dependent_momentum(motor_current):
    eqs = state_equations(motor_current)
    assert list(eqs.dependent) == [S("p_La")]
    assert same(eqs.dependent[S("p_La")], S("La") * S("i_s"))


def test_motor_current_drive_flags(motor_current):
    eqs = state_equations(motor_current)
    assert (eqs.is_dae, eqs.explicit) == (True, True)
    assert eqs.input_derivatives == []


def test_motor_rhs_function_matches_formula(motor_voltage, models):
    p = models.motor_values
    eqs = state_equations(motor_voltage)
    f = eqs.rhs_function()
    x = {"p_La": 0.2, "p_Jr": -0.04}
    V = 5.0
    got = f(0.0, np.array([x[s.name] for s in eqs.states]), np.array([V]))
    want = {
        "p_La": V - p["Ra"] * x["p_La"] / p["La"] - p["K"] * x["p_Jr"] / p["Jr"],
        "p_Jr": p["K"] * x["p_La"] / p["La"] - p["bm"] * x["p_Jr"] / p["Jr"],
    }
    assert np.allclose(got, [want[s.name] for s in eqs.states], rtol=1e-12, atol=1e-12)


# --------------------------------------------------------- mass-spring-damper


def test_mass_spring_damper_equations(msd):
    F, m, k, b, p, q = sympy.symbols("F m k b p_m q_k")
    eqs = state_equations(msd)
    rhs = rhs_by_name(eqs)
    assert same(rhs["p_m"], F - b * p / m - q / k)
    assert same(rhs["q_k"], p / m)


def test_mass_spring_damper_velocity_output(msd):
    assert same(state_equations(msd).outputs["v"], S("p_m") / S("m"))


# ------------------------------------------------ nonlinear loops, forced strokes


def nonlinear_loop(law):
    """RC line without C1 whose R2 follows *law*: a nonlinear algebraic loop R1-R2."""
    bg = BondGraph("nonlinear_loop", parameters={"R1": 1.0, "g2": 1.0, "C2": 1.0})
    bg.add(Se("u"), OneJunction("J1"), R("R1"), ZeroJunction("J2"), OneJunction("J3"),
           R("R2", law=law), ZeroJunction("J4"), C("C2"))
    for a, b in [("u", "J1"), ("J1", "R1"), ("J1", "J2"), ("J2", "J3"), ("J3", "R2"),
                 ("J3", "J4"), ("J4", "C2")]:
        bg.connect(a, b)
    return bg


def test_nonlinear_loop_without_closed_form_is_left_implicit():
    # f = g2 e |e| (an orifice) has no unique closed-form solution in the loop.
    eqs = state_equations(nonlinear_loop("f = g2*e*abs(e)"))
    assert (eqs.is_dae, eqs.explicit) == (True, False)
    assert eqs.algebraic_loops == [["R1", "R2"]]
    assert any(eq.has(S("g2")) for eq in eqs.implicit)


def test_explicit_rhs_refused_when_implicit():
    eqs = state_equations(nonlinear_loop("f = g2*e*abs(e)"))
    with pytest.raises(BondGraphError, match="implicit"):
        eqs.rhs_function()


def test_nonlinear_loop_solved_in_closed_form_satisfies_the_loop():
    # f = g2 exp(e) with e = u - R1 f - q/C2 has the unique solution W(.)/R1.
    eqs = state_equations(nonlinear_loop("f = g2*exp(e)"))
    assert (eqs.is_dae, eqs.explicit) == (True, True)
    flow = eqs.rhs[0]
    u, R1, g2, C2, q = sympy.symbols("u R1 g2 C2 q_C2")
    residual = flow - g2 * sympy.exp(u - R1 * flow - q / C2)
    for values in ({u: 1.0, R1: 2.0, g2: 0.5, C2: 3.0, q: 0.7},
                   {u: -0.3, R1: 0.1, g2: 4.0, C2: 0.2, q: -0.1}):
        assert abs(complex(residual.evalf(subs=values))) < 1e-12


def test_forced_derivative_behind_resistor_gives_dae_or_project_error(models):
    try:
        eqs = state_equations(models.rc_line(c2_effort_to="C2"))
    except BondGraphError:
        return
    assert eqs.is_dae


def test_forced_derivative_dependent_state_is_not_a_tautology(models):
    eqs = state_equations(models.rc_line(c2_effort_to="C2"))
    for state, expr in eqs.dependent.items():
        assert expr != state


def test_forced_derivative_implicit_equations_use_sympy_derivatives(models):
    from bondgraph.causal_graph import Dt

    eqs = state_equations(models.rc_line(c2_effort_to="C2"))
    assert not any(eq.has(Dt) for eq in eqs.implicit)


# ------------------------------------------------------------------ simulation

RTOL, ATOL = 1e-9, 1e-11


def rc_input(time):
    return 1.0 + 0.5 * np.sin(3.0 * time)


def test_rc_line_simulation_matches_hand_written_ode(rc_two_stage, models):
    p = models.rc_values
    x0 = {"q_C1": 0.1, "q_C2": -0.2}
    t_eval = np.linspace(0.0, 4.0, 81)
    res = state_equations(rc_two_stage).simulate(
        (0.0, 4.0), x0, inputs={"u": rc_input}, t_eval=t_eval, rtol=RTOL, atol=ATOL)

    def ode(time, x):
        q1, q2 = x
        e1, e2 = q1 / p["C1"], q2 / p["C2"]
        i2 = (e1 - e2) / p["R2"]
        return [(rc_input(time) - e1) / p["R1"] - i2, i2]

    ref = solve_ivp(ode, (0.0, 4.0), [x0["q_C1"], x0["q_C2"]], t_eval=t_eval,
                    method="LSODA", rtol=RTOL, atol=ATOL)
    assert ref.success
    assert np.allclose(res.t, t_eval)
    assert np.max(np.abs(res["q_C1"] - ref.y[0])) < 1e-6
    assert np.max(np.abs(res["q_C2"] - ref.y[1])) < 1e-6


def test_motor_simulation_matches_hand_written_ode(motor_voltage, models):
    p = models.motor_values
    V = 6.0
    t_eval = np.linspace(0.0, 1.0, 101)
    res = state_equations(motor_voltage).simulate(
        (0.0, 1.0), {"p_La": 0.0, "p_Jr": 0.0}, inputs={"V": V}, t_eval=t_eval,
        rtol=RTOL, atol=ATOL)

    def ode(time, x):
        pL, pJ = x
        current, speed = pL / p["La"], pJ / p["Jr"]
        return [V - p["Ra"] * current - p["K"] * speed, p["K"] * current - p["bm"] * speed]

    ref = solve_ivp(ode, (0.0, 1.0), [0.0, 0.0], t_eval=t_eval, method="LSODA",
                    rtol=RTOL, atol=ATOL)
    assert ref.success
    assert np.max(np.abs(res["p_La"] - ref.y[0])) < 1e-6
    assert np.max(np.abs(res["p_Jr"] - ref.y[1])) < 1e-6
    assert np.max(np.abs(res["omega"] - ref.y[1] / p["Jr"])) < 1e-6


def test_simulation_records_inputs(rc_two_stage):
    t_eval = np.linspace(0.0, 1.0, 11)
    res = state_equations(rc_two_stage).simulate((0.0, 1.0), [0.0, 0.0], inputs={"u": 2.0},
                                                 t_eval=t_eval)
    assert np.allclose(res["u"], 2.0)


def test_simulation_rejects_unknown_input(rc_two_stage):
    with pytest.raises(ModelError, match="unknown input\\(s\\): w"):
        state_equations(rc_two_stage).simulate((0.0, 1.0), [0.0, 0.0], inputs={"w": 1.0})


def test_simulation_rejects_unknown_initial_state(rc_two_stage):
    with pytest.raises(ModelError, match="initial value for unknown state\\(s\\): q_C9"):
        state_equations(rc_two_stage).simulate((0.0, 1.0), {"q_C9": 1.0})


def test_simulation_needs_numeric_parameters():
    bg = BondGraph("rc")
    bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
    for a, b in [("u", "J"), ("J", "R1"), ("J", "C1")]:
        bg.connect(a, b)
    with pytest.raises(ModelError, match="parameters C1, R1 have no value"):
        state_equations(bg).simulate((0.0, 1.0), [0.0])


# -------------------------------------------------------------- serialisation

ROUND_TRIP_MODELS = [
    "rc_line", "rc_line_without_r2", "rc_line_without_c1", "dc_motor_voltage",
    "dc_motor_current", "mass_spring_damper",
]


@pytest.mark.parametrize("model", ROUND_TRIP_MODELS)
def test_as_dict_rhs_parse_back(models, model):
    eqs = state_equations(models.textbook[model]())
    data = eqs.as_dict()
    assert data["states"] == [s.name for s in eqs.states]
    for text, expr in zip(data["rhs"], eqs.rhs, strict=True):
        assert same(sympy.sympify(text), expr)


@pytest.mark.parametrize("model", ROUND_TRIP_MODELS)
def test_as_dict_outputs_and_dependent_parse_back(models, model):
    eqs = state_equations(models.textbook[model]())
    data = eqs.as_dict()
    assert set(data["outputs"]) == set(eqs.outputs)
    for name, text in data["outputs"].items():
        assert same(sympy.sympify(text), eqs.outputs[name])
    assert set(data["dependent"]) == {s.name for s in eqs.dependent}
    for name, text in data["dependent"].items():
        assert same(sympy.sympify(text), eqs.dependent[S(name)])


def test_as_dict_round_trip_with_names_sympy_reserves():
    # E, S and I mean exp(1), the singleton registry and sqrt(-1) to a bare
    # sympify; the name lists of as_dict let a reader parse them as symbols.
    bg = BondGraph("reserved", parameters={"E": 2.0, "S": 3.0})
    # typed as text, "E" would be Euler's number (the model refuses that clash):
    # the parameter is given as a symbol
    bg.add(Se("I"), OneJunction("J"), R("Rx", parameter="S"), C("Cx", parameter=sympy.Symbol("E")))
    for a, b in [("I", "J"), ("J", "Rx"), ("J", "Cx")]:
        bg.connect(a, b)
    eqs = state_equations(bg)
    data = eqs.as_dict()
    names = {n: S(n) for n in data["states"] + data["inputs"] + data["parameters"]}
    assert same(sympy.sympify(data["rhs"][0], locals=names), eqs.rhs[0])


def test_to_json_is_as_dict(rc_two_stage):
    import json

    eqs = state_equations(rc_two_stage)
    assert json.loads(eqs.to_json()) == eqs.as_dict()
