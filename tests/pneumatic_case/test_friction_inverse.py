"""Dry friction in the inverse (issue 18, item 4): the control model with a smooth
Coulomb/Stribeck R element, inverted by the toolkit, against the hand forms (14)-(15)
with ``M j + b a`` replaced by ``M j + b a + dF_f/dt`` (friction differentiated here by hand)."""

import math

import numpy as np
import pytest
import sympy

import pneumatic_case
from bondgraph import state_equations
from bondgraph.exceptions import ModelError
from inversion import lie_analysis
from pneumatic_case.cylinder.inversion_study import inverse_model
from pneumatic_case.cylinder.models import control_model, smooth_friction_parameters, stiffness_expression
from pneumatic_case.cylinder.parameters import CylinderParameters
from pneumatic_case.cylinder.reference_model import hand_mass_flows, hand_pressures, reference_signals

SEAL = CylinderParameters(F_coulomb=25.0, F_static=40.0)


def _hand_friction(y, t):
    """F_f(v) and dF_f/dt = F_f'(v) a, typed by hand (shares nothing with models.py)."""
    F_c, F_s, v_s, v_st = sympy.symbols("F_c F_s v_s v_st")
    v, a = y.diff(t), y.diff(t, 2)
    th = sympy.tanh(v / v_s)
    ts = sympy.tanh(v / v_st)
    g = 1 - ts**2  # the Stribeck bell sech^2(v / v_st)
    force = (F_c + (F_s - F_c) * g) * th
    # d/dv [(F_c + (F_s-F_c) g) th] = (F_s-F_c) g' th + (F_c + (F_s-F_c) g) (1 - th^2) / v_s,
    # g' = -2 ts (1 - ts^2) / v_st
    slope = (F_s - F_c) * (-2 * ts * (1 - ts**2) / v_st) * th + (F_c + (F_s - F_c) * g) * (1 - th**2) / v_s
    return force, slope * a


def _random_points(rng, n):
    names = ("y", "v", "a", "j", "K", "dK")
    for _ in range(n):
        yield dict(zip(names, (rng.uniform(-0.2, 0.2), rng.uniform(-0.05, 0.05) * rng.choice([1, 10]),
                               rng.uniform(-3, 3), rng.uniform(-50, 50), rng.uniform(1000, 4000),
                               rng.uniform(-2000, 2000))))


_SIGNALS = sympy.symbols("y_ v_ a_ j_ K_ dK_")


def _numeric(expr, t, y, K):
    """Compile *expr* (in y(t), K(t) and their derivatives) to f(point, params)."""
    yy, v, a, j, KK, dK = _SIGNALS
    plain = expr.xreplace({y.diff(t, 3): j, y.diff(t, 2): a, y.diff(t): v, K.diff(t): dK})
    plain = plain.xreplace({y: yy, K: KK})
    names = sorted(s.name for s in plain.free_symbols - set(_SIGNALS))
    f = sympy.lambdify(list(_SIGNALS) + [sympy.Symbol(n) for n in names], plain, "math")
    return lambda point, params: float(f(*(point[k] for k in ("y", "v", "a", "j", "K", "dK")),
                                         *(params[n] for n in names)))


def _at(expr, t, y, K, point, params):
    return _numeric(expr, t, y, K)(point, params)


@pytest.fixture(scope="module")
def friction_flows():
    return pneumatic_case.inverse_mass_flows(friction=True)


def test_orders_stay_3_and_1():
    assert inverse_model(friction="smooth").orders == {"y": 3, "K": 1}
    eqs = state_equations(control_model(friction="smooth"))
    analysis = lie_analysis(eqs.states, eqs.rhs, [sympy.Symbol("q_P"), sympy.Symbol("q_N")],
                            [sympy.Symbol("y"), stiffness_expression()])
    assert list(analysis.relative_degrees) == [3, 1]


def test_default_model_unchanged():
    assert "dry_friction" not in control_model().elements
    assert not pneumatic_case.inverse_mass_flows()["q_P"].has(sympy.Symbol("F_c"))
    with pytest.raises(ModelError, match="friction"):
        control_model(friction="coulomb")


@pytest.mark.parametrize("name, index", [("q_P", 0), ("q_N", 1)])
def test_flows_equal_hand_14_15_with_friction_rate(friction_flows, name, index):
    t, y, K = reference_signals()
    hand = hand_mass_flows(y, K, t, dry_friction=_hand_friction(y, t))[index]
    params = CylinderParameters(F_coulomb=25.0, F_static=40.0, v_stribeck=0.01).numeric(
        ("S_P", "S_N", "V_Pd", "V_Nd", "l", "k", "r", "T_S", "M", "b", "F_ext"))
    rng = np.random.default_rng(18 + index)
    got_f, want_f = _numeric(friction_flows[name], t, y, K), _numeric(hand, t, y, K)
    for point in _random_points(rng, 20):
        # random friction parameters too, so no coincidence of the defaults hides a term
        params.update(F_c=rng.uniform(5, 40), v_s=rng.uniform(1e-3, 1e-2), v_st=rng.uniform(5e-3, 3e-2))
        params["F_s"] = params["F_c"] + rng.uniform(0, 30)
        got, want = got_f(point, params), want_f(point, params)
        assert got == pytest.approx(want, rel=1e-9, abs=1e-15)
    # and the friction term matters: without it the hand form differs
    frictionless = _at(hand_mass_flows(y, K, t)[index], t, y, K, point, params)
    assert abs(frictionless - want) > 1e-6 * abs(want)


def test_pressures_equal_hand_7_with_friction():
    t, y, K = reference_signals()
    inv = inverse_model(friction="smooth")
    hand = hand_pressures(y, K, t, dry_friction=_hand_friction(y, t))
    params = SEAL.numeric(("S_P", "S_N", "V_Pd", "V_Nd", "l", "k", "r", "T_S", "M", "b", "F_ext"))
    params.update(smooth_friction_parameters(SEAL))
    pairs = [(_numeric(inv.states[name], t, y, K), _numeric(want, t, y, K))
             for name, want in zip(("P_P", "P_N"), hand)]
    for point in _random_points(np.random.default_rng(7), 20):
        for got, want in pairs:
            assert got(point, params) == pytest.approx(want(point, params), rel=1e-10)


def test_friction_parameters_from_the_plant_levels():
    values = smooth_friction_parameters(SEAL)
    assert values == {"F_c": 25.0, "F_s": 40.0, "v_s": 0.0025, "v_st": 0.01}
    assert control_model(SEAL, friction="smooth").parameters["F_s"] == 40.0
    with pytest.raises(ModelError, match="v_stribeck"):
        smooth_friction_parameters(CylinderParameters(v_stribeck=0.0))


def test_compiled_inverse_finite_at_speed():
    """The compiled inverse stays finite at any speed (no exp(+v^2) overflow), and at rest a
    constant stiffness needs no flow; the pressures' net force carries F_f(v) exactly."""
    from pneumatic_case.studies.feasibility import _numeric_parameters

    values = _numeric_parameters(SEAL) | smooth_friction_parameters(SEAL)
    f = inverse_model(friction="smooth").to_numpy(parameters=values)
    g = inverse_model().to_numpy(parameters=_numeric_parameters(SEAL))
    v = np.array([0.0, 1e-3, 0.01, 0.5, 2.0])
    args = (np.zeros(5), v, np.zeros(5), np.zeros(5), np.full(5, 2500.0), np.zeros(5))
    with_friction, without = f(*args), g(*args)
    assert all(np.all(np.isfinite(with_friction[k])) for k in ("P_P", "P_N", "q_P", "q_N"))
    # the force balance: S_P P_P - S_N P_N carries the friction
    force = lambda out: SEAL.S_P * out["P_P"] - SEAL.S_N * out["P_N"]
    seal = (25.0 + 15.0 * (1 - np.tanh(v / 0.01) ** 2)) * np.tanh(v / 0.0025)
    np.testing.assert_allclose(force(with_friction) - force(without), seal, rtol=1e-9, atol=1e-9)


# -- the controller's friction feedforward -------------------------------------------------------

def test_feedforward_friction_matches_hand_law_and_its_derivative():
    from pneumatic_case.control.controller import _smooth_friction_function

    f = _smooth_friction_function(SEAL, 1.0)
    v_s = v_st = 0.01
    hand = lambda v: (25.0 + 15.0 * (1 - math.tanh(v / v_st) ** 2)) * math.tanh(v / v_s)
    for v, a in ((-0.2, 1.5), (-3e-3, -2.0), (0.0, 4.0), (2e-3, 0.7), (0.3, -1.0)):
        F, dF = f(v, a)
        assert F == pytest.approx(hand(v), rel=1e-12, abs=1e-12)
        h = 1e-7
        assert dF == pytest.approx((hand(v + h) - hand(v - h)) / (2 * h) * a, rel=1e-6, abs=1e-6)


def test_smooth_feedforward_in_closed_loop_cuts_breakaway_saturation():
    """Seal 25 N / 40 N in the plant, fig7's first breakaway (0.5 s): today's improved law
    (10 N Coulomb feedforward) saturates a valve, the smooth feedforward does not."""
    from pneumatic_case.control.controller import FlatnessController
    from pneumatic_case.bench.plant import PlantParameters
    from pneumatic_case.bench.scenarios import figure7
    from pneumatic_case.bench.simulation import simulate

    scenario, plant = figure7(), PlantParameters(cylinder=SEAL)

    def saturated_samples(params, **options):
        controller = FlatnessController(scenario, params, law="improved", **options)
        run = simulate(scenario, params=params, plant_params=plant, controller=controller, duration=0.75,
                       seed=0, start_on_desired=True)
        u = np.maximum(np.abs(run["u_P"]), np.abs(run["u_N"]))
        return int(np.count_nonzero(u >= 10.0 * (1 - 1e-9))), float(np.abs(run["e_y"]).max())

    before, _ = saturated_samples(CylinderParameters())
    after, error = saturated_samples(SEAL, friction_compensation="smooth")
    assert before > 0 and after == 0  # measured: 4 samples at +-10 V before, none after
    assert error < 2.5e-3


def test_open_loop_feedforward_uses_the_inverse_with_friction():
    from pneumatic_case.control.controller import FlatnessController
    from pneumatic_case.bench.scenarios import figure7

    sc = figure7()
    d = {"y": 0.0, "v": 0.2, "a": 0.0, "j": 0.0, "K": 2500.0, "dK": 0.0}
    plain = FlatnessController(sc, SEAL, feedback=False, friction_compensation=False)
    smooth = FlatnessController(sc, SEAL, feedback=False, friction_compensation="smooth")
    (_, _, a), (_, _, b) = plain(d, 0.0, 0.0, 0.0), smooth(d, 0.0, 0.0, 0.0)
    assert b["q_P"] > a["q_P"]  # pushing against 25 N needs more inflow to chamber P while moving out
    with pytest.raises(ModelError, match="friction_compensation"):
        FlatnessController(sc, SEAL, friction_compensation="lugre")


# -- sizing with the friction margin ------------------------------------------------------------

def test_sizing_with_friction_margin():
    from pneumatic_case.studies.sizing import size_cylinder

    durations = (0.8, 1.0, 1.5)
    frictionless = CylinderParameters(F_coulomb=0.0, F_static=0.0)
    plain = size_cylinder(0.032, 0.012, durations, (12e-3,), base=SEAL)
    zero = size_cylinder(0.032, 0.012, durations, (12e-3,), base=frictionless, friction=True)
    np.testing.assert_allclose(zero.q_max_min, plain.q_max_min, rtol=1e-12)  # no friction, no margin
    seal = size_cylinder(0.032, 0.012, durations, (12e-3,), base=SEAL, friction=True)
    assert np.all(seal.q_max_min > 1.2 * plain.q_max_min)
    assert seal.pressure_range[-1, 0] < plain.pressure_range[-1, 0] < plain.pressure_range[-1, 1] < \
        seal.pressure_range[-1, 1]
