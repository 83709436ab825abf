"""Tests of inversion.inverse: inverse models, their transfer functions, round trips.

* For the linear examples the inverse model is compared, in the Laplace
  domain, with the inverse of the transfer matrix ``G(s) = C (sI - A)^-1 B + D``
  built here from the jacobians of the state equations.
* Every derived inverse is checked by a round trip: the forward model,
  driven by the inputs the inverse computes along a smooth rest-to-rest
  trajectory, must reproduce that trajectory to solver tolerance.
"""

from pathlib import Path

import numpy as np
import pytest
import sympy
from scipy.integrate import solve_ivp

import bondgraph
from bondgraph import state_equations
from bondgraph.elements import t
from bondgraph.exceptions import InversionError, NotInvertibleError, TrajectoryError
from inversion import invert
from inversion.inverse import InverseEvaluation, derivative_order
from inversion.trajectories import constant, rest_to_rest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

#: model file -> (inputs, outputs, orders, zero-dynamics states)
LINEAR = {
    "msd_collocated": (["F"], ["v"], {"v": 1}, ["q_k"]),
    "two_tanks_h1": (["Q"], ["h1"], {"h1": 1}, ["q_C2"]),
    "two_tanks_h2": (["Q"], ["h2"], {"h2": 2}, []),
    "dc_motor_speed": (["V"], ["w"], {"w": 2}, []),
    "two_by_two": (["F1", "F2"], ["v1", "v2"], {"v1": 1, "v2": 1}, []),
}

s = sympy.Symbol("s")


def load(name):
    return bondgraph.load(EXAMPLES / f"{name}.toml")


# ------------------------------------------------------------------ helpers


def state_space(eqs, inputs, outputs):
    """A, B, C, D of linear state equations, by jacobians of their rhs."""
    x = sympy.Matrix(eqs.states)
    u = sympy.Matrix([sympy.Symbol(i) for i in inputs])
    f = sympy.Matrix(eqs.rhs)
    h = sympy.Matrix([eqs.outputs[o] for o in outputs])
    A, B, C, D = f.jacobian(x), f.jacobian(u), h.jacobian(x), h.jacobian(u)
    assert sympy.simplify(f - A * x - B * u) == sympy.zeros(len(x), 1), "model is not linear"
    assert sympy.simplify(h - C * x - D * u) == sympy.zeros(len(outputs), 1)
    return A, B, C, D


def transfer_matrix(eqs, inputs, outputs):
    A, B, C, D = state_space(eqs, inputs, outputs)
    n = A.shape[0]
    return sympy.simplify(C * (s * sympy.eye(n) - A).inv() * B + D)


def laplace(expr, outputs):
    """Replace Derivative(y(t), (t, k)) by s**k Y and y(t) by Y (zero initial values)."""
    rep = {}
    for d in expr.atoms(sympy.Derivative):
        name = d.expr.func.__name__
        rep[d] = s ** derivative_order(d, d.expr) * sympy.Symbol(f"{name}_L")
    expr = expr.xreplace(rep)
    expr = expr.xreplace({sympy.Function(o)(t): sympy.Symbol(f"{o}_L") for o in outputs})
    assert not expr.has(t), f"left-over time functions in {expr}"
    return expr


def inverse_transfer_matrix(inv, inputs, outputs):
    """dU_i/dY_j of the Laplace transform of the inverse model, zero dynamics solved."""
    zs = list(inv.zero_dynamics)
    zeq = [s * z - laplace(rate, outputs) for z, rate in inv.zero_dynamics.items()]
    zsol = sympy.solve(zeq, zs, dict=True)[0] if zs else {}
    Y = [sympy.Symbol(f"{o}_L") for o in outputs]
    rows = []
    for i in inputs:
        U = laplace(inv.inputs[i], outputs).xreplace(zsol)
        rows.append([sympy.diff(U, y) for y in Y])
        assert sympy.simplify(U - sum(sympy.diff(U, y) * y for y in Y)) == 0
    return sympy.Matrix(rows)


def plain(expr, inv):
    """The expression with y(t) -> y__0, Derivative(y(t), (t, k)) -> y__k."""
    rep = {}
    for d in expr.atoms(sympy.Derivative):
        rep[d] = sympy.Symbol(f"{d.expr.func.__name__}__{derivative_order(d, d.expr)}")
    expr = expr.xreplace(rep)
    return expr.xreplace({f: sympy.Symbol(f"{name}__0") for name, f in inv.output_functions.items()})


def round_trip(bg, inv, trajectories, t_end, *, z0=None, samples=201, expression_outputs=None):
    """Drive the forward model with the inverse's inputs; return the worst output error.

    The zero-dynamics states (if any) are integrated alongside the forward
    model, and the forward model starts from the state the inverse gives at
    t = 0 (its zero-dynamics states from *z0*).  Outputs that are not
    detectors are computed from the forward states by *expression_outputs*.

    Returns
    -------
    (relative error, times, input values by name)
    """
    eqs = state_equations(bg)
    pvals = inv.parameter_values()
    # highest derivative of each output used by the inputs or the zero dynamics
    top = {o: max([inv.orders[o]] + [derivative_order(e, f) for e in inv.zero_dynamics.values()])
           for o, f in inv.output_functions.items()}
    dsyms = [sympy.Symbol(f"{o}__{k}") for o in inv.outputs for k in range(top[o] + 1)]
    zsyms = list(inv.zero_dynamics)
    args = dsyms + zsyms
    u_names = [u.name for u in eqs.inputs]
    u_func = sympy.lambdify(args, [plain(inv.inputs[u], inv).xreplace(pvals) for u in u_names])
    z_func = sympy.lambdify(args, [plain(e, inv).xreplace(pvals) for e in inv.zero_dynamics.values()])
    f = eqs.rhs_function()
    detectors = eqs.output_function()
    extra = {name: sympy.lambdify(eqs.states, sympy.sympify(e).xreplace(pvals))
             for name, e in dict(expression_outputs or {}).items()}

    def h(tt, x, u):
        out = detectors(tt, x, u)
        out.update({name: g(*x) for name, g in extra.items()})
        return out

    z0 = dict(z0 or {})

    def derivs(tt):
        return [float(trajectories[o](tt, derivative=k)) for o in inv.outputs for k in range(top[o] + 1)]

    def inputs_at(tt, z):
        return [float(v) for v in u_func(*derivs(tt), *z)]

    x0 = []
    for sym in eqs.states:
        if sym.name in inv.output_functions:  # an integrated detector's state (Dq y)
            x0.append(float(trajectories[sym.name](0.0)))
        elif sym.name in inv.states:
            value = plain(inv.states[sym.name], inv).xreplace(pvals)
            x0.append(float(sympy.lambdify(dsyms, value)(*derivs(0.0))))
        else:
            assert sym in zsyms, f"state {sym} neither fixed by the outputs nor zero dynamics"
            x0.append(float(z0.get(sym.name, 0.0)))
    n = len(x0)

    def rhs(tt, xz):
        x, z = xz[:n], xz[n:]
        dz = [float(v) for v in z_func(*derivs(tt), *z)] if zsyms else []
        return np.concatenate([f(tt, x, inputs_at(tt, z)), dz])

    times = np.linspace(0.0, t_end, samples)
    start = x0 + [float(z0.get(z.name, 0.0)) for z in zsyms]
    sol = solve_ivp(rhs, (0.0, t_end), start, t_eval=times, method="LSODA", rtol=1e-11, atol=1e-13)
    assert sol.success, sol.message
    worst = 0.0
    for o in inv.outputs:
        target = trajectories[o](times)
        got = np.array([h(tt, sol.y[:n, i], inputs_at(tt, sol.y[n:, i]))[o]
                        for i, tt in enumerate(times)], dtype=float)
        scale = max(np.max(np.abs(target)), 1e-300)
        worst = max(worst, float(np.max(np.abs(got - target)) / scale))
    us = {u: np.array([inputs_at(tt, sol.y[n:, i]) for i, tt in enumerate(times)])[:, j]
          for j, u in enumerate(u_names)}
    return worst, times, us


# ------------------------------------------------------------------ structure


@pytest.mark.parametrize("name", sorted(LINEAR))
def test_orders_and_zero_dynamics_states(name):
    inputs, outputs, orders, zstates = LINEAR[name]
    inv = invert(load(name), inputs, outputs)
    assert inv.orders == orders
    assert [z.name for z in inv.zero_dynamics] == zstates
    assert inv.is_flat == (not zstates)
    assert set(inv.inputs) == set(inputs)


def test_msd_inverse_is_exact():
    inv = invert(load("msd_collocated"), ["F"], ["v"])
    v = sympy.Function("v")(t)
    m, b, k_s, q_k = sympy.symbols("m b k_s q_k")
    assert sympy.simplify(inv.inputs["F"] - (m * v.diff(t) + b * v + k_s * q_k)) == 0
    assert inv.zero_dynamics == {q_k: v}
    assert sympy.simplify(inv.states["p_m"] - m * v) == 0


@pytest.mark.parametrize("name", ["two_tanks_h2", "dc_motor_speed", "two_by_two"])
def test_flat_inverse_is_a_polynomial_in_the_output_derivatives(name):
    inputs, outputs, orders, _ = LINEAR[name]
    inv = invert(load(name), inputs, outputs)
    dsyms = {(o, k): sympy.Symbol(f"{o}__{k}") for o in outputs for k in range(orders[o] + 1)}
    for u in inputs:
        expr = plain(inv.inputs[u], inv)
        assert expr.free_symbols & set(dsyms.values())
        assert sympy.Poly(sympy.expand(expr), *dsyms.values()).total_degree() == 1
        assert not expr.free_symbols & {sympy.Symbol(x) for x in inv.graph.state_names()}


# ------------------------------------------------------------------ transfer functions


@pytest.mark.parametrize("name", sorted(LINEAR))
def test_inverse_transfer_matrix_is_inverse_of_transfer_matrix(name):
    inputs, outputs, _, _ = LINEAR[name]
    bg = load(name)
    G = transfer_matrix(state_equations(bg), inputs, outputs)
    H = inverse_transfer_matrix(invert(bg, inputs, outputs), inputs, outputs)
    assert sympy.simplify(H * G - sympy.eye(len(inputs))) == sympy.zeros(len(inputs))
    assert sympy.simplify(H - G.inv()) == sympy.zeros(len(inputs))


def test_dc_motor_transfer_function_in_closed_form():
    bg = load("dc_motor_speed")
    Ra, La, kt, Jrot, bf = sympy.symbols("Ra La kt Jrot bf")
    expected = kt / ((La * s + Ra) * (Jrot * s + bf) + kt**2)
    G = transfer_matrix(state_equations(bg), ["V"], ["w"])
    assert sympy.simplify(G[0, 0] - expected) == 0


def test_tank1_zero_is_the_pole_of_the_zero_dynamics():
    bg = load("two_tanks_h1")
    R12, R2, C2 = sympy.symbols("R12 R2 C2")
    zero = -(1 / (R12 * C2) + 1 / (R2 * C2))
    G = transfer_matrix(state_equations(bg), ["Q"], ["h1"])[0, 0]
    numerator, _ = sympy.fraction(sympy.together(G))
    roots = sympy.solve(numerator, s)
    assert len(roots) == 1 and sympy.simplify(roots[0] - zero) == 0
    inv = invert(bg, ["Q"], ["h1"])
    (z, rate), = inv.zero_dynamics.items()
    assert z == sympy.Symbol("q_C2")
    assert sympy.simplify(sympy.diff(rate, z) - zero) == 0
    assert float(zero.xreplace(inv.parameter_values())) == pytest.approx(-3.0, rel=1e-12)


def test_msd_zero_is_at_the_origin():
    G = transfer_matrix(state_equations(load("msd_collocated")), ["F"], ["v"])[0, 0]
    numerator, _ = sympy.fraction(sympy.together(G))
    assert sympy.solve(numerator, s) == [0]


# ------------------------------------------------------------------ round trips

ROUND_TRIPS = {
    # name: trajectories, end time, zero-dynamics initial state
    "msd_collocated": ({"v": rest_to_rest(0.2, 1.2, 0.0, 0.4, smoothness=3)}, 2.0, {"q_k": 0.05}),
    # tank 2 starts at the equilibrium of h1 = 0.5: h2 = h1 R2 / (R12 + R2), q_C2 = C2 h2
    "two_tanks_h1": ({"h1": rest_to_rest(0.5, 3.0, 0.5, 1.0, smoothness=3)}, 5.0,
                     {"q_C2": 0.5 * 0.5 * 1.0 / 3.0}),
    "two_tanks_h2": ({"h2": rest_to_rest(0.5, 3.0, 0.2, 0.6, smoothness=3)}, 5.0, None),
    "dc_motor_speed": ({"w": rest_to_rest(0.1, 0.6, 0.0, 100.0, smoothness=3)}, 1.0, None),
    "two_by_two": ({"v1": rest_to_rest(0.0, 1.0, 0.0, 1.0, smoothness=3),
                    "v2": rest_to_rest(0.5, 2.0, 0.5, -0.5, smoothness=3)}, 2.5, None),
}


@pytest.mark.parametrize("name", sorted(ROUND_TRIPS))
def test_round_trip_recovers_the_output(name):
    inputs, outputs, _, _ = LINEAR[name]
    trajectories, t_end, z0 = ROUND_TRIPS[name]
    bg = load(name)
    inv = invert(bg, inputs, outputs)
    error, times, us = round_trip(bg, inv, trajectories, t_end, z0=z0)
    assert error < 1e-6
    # InverseModel.evaluate integrates the zero dynamics itself: same inputs
    ev = inv.evaluate(trajectories, times, z0=z0)
    for u in inputs:
        scale = np.max(np.abs(us[u]))
        assert np.max(np.abs(ev[u] - us[u])) <= 1e-6 * scale


def test_round_trip_detects_a_model_mismatch():
    # the check has teeth: an inverse of a slightly different plant misses the target
    inv = invert(load("two_tanks_h1"), ["Q"], ["h1"])
    plant = load("two_tanks_h1")
    plant.parameters["R12"] *= 1.01
    trajectories, t_end, z0 = ROUND_TRIPS["two_tanks_h1"]
    error, _, _ = round_trip(plant, inv, trajectories, t_end, z0=z0)
    assert error > 1e-4


def test_evaluate_zero_dynamics_start_from_z0():
    inv = invert(load("two_tanks_h1"), ["Q"], ["h1"])
    trajectories, _, z0 = ROUND_TRIPS["two_tanks_h1"]
    time = np.linspace(0.0, 5.0, 51)
    good = inv.evaluate(trajectories, time, z0=z0)
    wrong = inv.evaluate(trajectories, time, z0={"q_C2": 0.0})
    assert good["q_C2"][0] == z0["q_C2"] and wrong["q_C2"][0] == 0.0
    # from the equilibrium, tank 2 stays at rest until the move starts at t = 0.5
    assert np.allclose(good["q_C2"][time <= 0.5], z0["q_C2"], rtol=1e-9)
    assert np.max(np.abs(wrong["Q"] - good["Q"])) > 1e-2


@pytest.fixture(scope="module")
def cylinder_inverse():
    from pneumatic_case.cylinder.models import control_model, stiffness_expression

    bg = control_model()
    inv = invert(bg, ["q_P", "q_N"], ["y", "pressure_N"]).with_output(
        "pressure_N", stiffness_expression(), "K")
    return bg, inv


def test_cylinder_inverse_orders(cylinder_inverse):
    _, inv = cylinder_inverse
    assert inv.outputs == ["y", "K"]
    assert inv.orders == {"y": 3, "K": 1}
    assert inv.is_flat


def test_cylinder_round_trip(cylinder_inverse):
    bg, inv = cylinder_inverse
    trajectories = {"y": rest_to_rest(0.1, 0.6, -0.1, 0.1, smoothness=3),
                    "K": rest_to_rest(0.2, 0.7, 2500.0, 4000.0, smoothness=2)}
    from pneumatic_case.cylinder.models import stiffness_expression

    error, _, us = round_trip(bg, inv, trajectories, 0.8, samples=161,
                              expression_outputs={"K": stiffness_expression()})
    assert error < 1e-6
    assert np.max(np.abs(us["q_P"])) > 1e-4  # the servos do work


def test_cylinder_pressures_match_the_hand_derivation(cylinder_inverse):
    from pneumatic_case.cylinder.reference_model import hand_mass_flows, hand_pressures

    _, inv = cylinder_inverse
    y, K = inv.output_functions["y"], inv.output_functions["K"]
    P_P, P_N = hand_pressures(y, K, t)
    q_P, q_N = hand_mass_flows(y, K, t)
    point = {sympy.Symbol(n): v for n, v in
             {"y": 0.03, "y_1": 0.2, "y_2": -1.5, "y_3": 20.0, "K": 3000.0, "K_1": 500.0}.items()}

    def at(expr):
        expr = plain(expr, inv).xreplace(inv.parameter_values())
        expr = expr.xreplace({sympy.Symbol("y__0"): point[sympy.Symbol("y")],
                              sympy.Symbol("K__0"): point[sympy.Symbol("K")],
                              **{sympy.Symbol(f"y__{k}"): point[sympy.Symbol(f"y_{k}")] for k in (1, 2, 3)},
                              sympy.Symbol("K__1"): point[sympy.Symbol("K_1")]})
        return float(expr)

    assert at(inv.states["P_P"]) == pytest.approx(at(P_P), rel=1e-10)
    assert at(inv.states["P_N"]) == pytest.approx(at(P_N), rel=1e-10)
    assert at(inv.inputs["q_P"]) == pytest.approx(at(q_P), rel=1e-9)
    assert at(inv.inputs["q_N"]) == pytest.approx(at(q_N), rel=1e-9)


# ------------------------------------------------------------------ evaluation, limits


def test_evaluate_columns_and_states():
    inv = invert(load("two_tanks_h2"), ["Q"], ["h2"])
    traj = rest_to_rest(0.0, 2.0, 0.2, 0.6, smoothness=2)
    time = np.linspace(-0.5, 2.5, 61)
    ev = inv.evaluate({"h2": traj}, time)
    C2 = inv.graph.parameters["C2"]
    assert np.allclose(ev["q_C2"], C2 * traj(time), rtol=1e-12)
    assert np.allclose(ev["Q"], ev["Q.flow"], rtol=0, atol=0)
    # at rest the pump feeds exactly the outlet: Q = h2 / R2
    R2 = inv.graph.parameters["R2"]
    assert ev["Q"][0] == pytest.approx(0.2 / R2, rel=1e-12)
    assert ev["Q"][-1] == pytest.approx(0.6 / R2, rel=1e-12)


def test_evaluate_rejects_an_unknown_zero_dynamics_state():
    inv = invert(load("msd_collocated"), ["F"], ["v"])
    with pytest.raises((InversionError, TrajectoryError, ValueError), match="q_kk"):
        inv.evaluate({"v": constant(0.0)}, np.linspace(0.0, 1.0, 3), z0={"q_kk": 1.0})


def test_evaluate_needs_a_smooth_enough_trajectory():
    inv = invert(load("two_tanks_h2"), ["Q"], ["h2"])
    rough = rest_to_rest(0.0, 1.0, 0.2, 0.6, smoothness=1)
    with pytest.raises(TrajectoryError):
        inv.evaluate({"h2": rough}, np.linspace(0.0, 1.0, 11))


def test_evaluate_names_a_missing_trajectory():
    inv = invert(load("two_by_two"), ["F1", "F2"], ["v1", "v2"])
    with pytest.raises(TrajectoryError, match="v2"):
        inv.evaluate({"v1": constant(1.0)}, np.linspace(0.0, 1.0, 5))


def test_evaluate_refuses_a_trajectory_that_names_no_signal():
    # a misspelt key used to be ignored: here the known input F2 would silently be missing
    inv = invert(load("two_by_two"), ["F1"], ["v1"])
    assert list(inv.known_inputs) == ["F2"]
    good = {"v1": constant(1.0), "F2": 0.5}
    inv.evaluate(good, np.linspace(0.0, 1.0, 3))
    for key in ("f2", "v2", "q_C1"):
        with pytest.raises(TrajectoryError, match=rf"'{key}' names no signal .*expected: v1, F2\)"):
            inv.evaluate({**good, key: 0.0}, np.linspace(0.0, 1.0, 3))


def test_check_limits_reports_where_and_how_much():
    inv = invert(load("two_tanks_h2"), ["Q"], ["h2"])
    traj = rest_to_rest(1.0, 2.0, 0.2, 0.6, smoothness=3)
    time = np.linspace(0.0, 3.0, 301)
    ev = inv.evaluate({"h2": traj}, time)
    Q = ev["Q"]
    high = 0.5 * (Q.max() + 0.6)  # above the final rest inflow 0.6, below the peak
    report = ev.check_limits({"Q": (Q.min(), high), "q_C2": (None, None)})
    assert len(report) == 1
    (entry,) = report
    over = np.flatnonzero(Q > high)
    assert entry["name"] == "Q" and entry["bound"] == "high" and entry["limit"] == high
    assert entry["worst"] == pytest.approx(Q.max())
    assert entry["excess"] == pytest.approx(Q.max() - high)
    assert entry["t_worst"] == time[np.argmax(Q)]
    assert entry["t_first"] == time[over[0]] and entry["t_last"] == time[over[-1]]
    assert 1.0 < entry["t_first"] < entry["t_last"] < 2.0
    assert entry["fraction"] == pytest.approx(over.size / time.size)


def test_check_limits_low_bound_and_nothing_to_report():
    ev = InverseEvaluation(np.array([0.0, 1.0, 2.0, 3.0]), {"P": np.array([3.0, -1.0, -2.0, 1.0])})
    (low,) = ev.check_limits({"P": (0.0, 10.0)})
    assert (low["bound"], low["worst"], low["excess"], low["t_worst"]) == ("low", -2.0, 2.0, 2.0)
    assert (low["t_first"], low["t_last"], low["fraction"]) == (1.0, 2.0, 0.5)
    assert ev.check_limits({"P": (-5.0, 5.0)}) == []
    with pytest.raises(KeyError, match="'Q'"):
        ev.check_limits({"Q": (0.0, 1.0)})


def test_cylinder_pressures_leave_the_supply_range_on_a_fast_move(cylinder_inverse):
    from pneumatic_case.cylinder.parameters import CylinderParameters

    _, inv = cylinder_inverse
    p = CylinderParameters()
    K = constant(3000.0)
    limits = {"P_P": (p.P_E, p.P_S), "P_N": (p.P_E, p.P_S)}
    time = np.linspace(0.0, 1.0, 201)
    slow = inv.evaluate({"y": rest_to_rest(0.0, 1.0, -0.1, 0.1, smoothness=3), "K": K}, time)
    assert slow.check_limits(limits) == []
    fast = inv.evaluate({"y": rest_to_rest(0.0, 0.1, -0.2, 0.2, smoothness=3), "K": K}, time)
    report = fast.check_limits(limits)
    assert report
    assert {e["name"] for e in report} <= {"P_P", "P_N"}
    for e in report:
        assert 0.0 <= e["t_first"] <= e["t_worst"] <= e["t_last"] <= 0.1
        assert e["excess"] > 0


# ------------------------------------------------------------------ errors and with_output


def test_not_invertible_model_raises():
    with pytest.raises(NotInvertibleError, match="share"):
        invert(load("not_invertible"), ["F1", "F2"], ["v", "w"])


def test_inputs_and_outputs_must_pair_up():
    with pytest.raises(NotInvertibleError, match="2 inputs, 1 outputs"):
        invert(load("two_by_two"), ["F1", "F2"], ["v1"])


def test_with_output_rejects_an_unknown_output():
    inv = invert(load("two_tanks_h2"), ["Q"], ["h2"])
    with pytest.raises(InversionError, match="'h9' is not an output"):
        inv.with_output("h9", "q_C1", "V1")


def test_with_output_changes_the_imposed_output():
    # impose the stored volume of tank 2 instead of its level: V2 = C2 h2
    inv = invert(load("two_tanks_h2"), ["Q"], ["h2"]).with_output("h2", "q_C2", "V2")
    assert inv.outputs == ["V2"] and inv.orders == {"V2": 2}
    V2 = sympy.Function("V2")(t)
    C1, C2, R12, R2 = sympy.symbols("C1 C2 R12 R2")
    h2 = V2 / C2
    expected = (C1 * R12 * C2 * h2.diff(t, 2) + (C1 * R12 / R2 + C1 + C2) * h2.diff(t) + h2 / R2)
    assert sympy.simplify(inv.inputs["Q"] - expected) == 0


def test_causal_zero_dynamics_stop_at_a_singularity_naming_the_time(monkeypatch):
    # the boost converter held at v = 24 V: L di/dt = Vs - L v**2/(Rl i) for the coil's momentum
    # p = L i; below the equilibrium p* = L v**2/(Rl Vs) the current falls to 0 in finite time,
    # where the rate is infinite: the solver's step shrank to nothing and the integration burnt its
    # whole evaluation bound (about 400 s) without moving. The bound is lowered here so the
    # test's work is bounded either way; the singularity must be reported well before it.
    import bondgraph.numeric_checks as numeric_checks
    from inversion.stable_inversion import DivergenceWarning

    monkeypatch.setattr(numeric_checks, "MAX_RHS_EVALUATIONS", 40_000)
    inv = invert(load("boost_converter"), ["d"], ["v"])
    Vs, L, Rl, v, p0 = 12.0, 1e-3, 10.0, 24.0, 4e-3
    a = L * v**2 / Rl
    # independent route: dt = p dp/(Vs p - a) integrated by hand from p0 down to 0
    t_zero = -p0 / Vs + a / Vs**2 * np.log(a / (a - Vs * p0))
    with pytest.warns(DivergenceWarning), pytest.raises(InversionError, match="singularity") as stopped:
        inv.evaluate({"v": v}, np.linspace(0.0, 5 * t_zero, 51), z0={"p_coil": p0})
    message = str(stopped.value)
    assert "'boost'" in message and "p_coil = " in message, message
    reported = float(message.split("at t = ")[1].split(" ")[0])
    assert reported == pytest.approx(t_zero, rel=1e-3), message


def test_evaluate_does_not_depend_on_how_many_dummies_sympy_made_before():
    """The same expression (Q and Q.flow) evaluates bit for bit the same whatever sympy's global
    Dummy counter: lambdify named Dummy arguments after it, and the printed order of a sum's terms
    (so the rounding) changed where the names crossed a power of ten (why
    test_evaluate_columns_and_states passed or failed with the tests run before it)."""
    inv = invert(load("two_tanks_h2"), ["Q"], ["h2"])
    traj = rest_to_rest(0.0, 2.0, 0.2, 0.6, smoothness=2)
    time = np.linspace(-0.5, 2.5, 61)
    first = inv.evaluate({"h2": traj}, time)
    for offset in range(1, 41):
        # only ever increased (a lower counter could repeat a dummy): just below the next power of ten
        sympy.Dummy._count = 10 ** (len(str(sympy.Dummy._count)) + 1) - offset
        ev = inv.evaluate({"h2": traj}, time)
        assert np.array_equal(ev["Q"], ev["Q.flow"]) and np.array_equal(ev["Q"], first["Q"]), offset
