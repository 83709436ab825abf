"""The two control laws: gains by pole placement, integral action, anti-windup, friction feedforward."""

import numpy as np
import pytest
import sympy

from bondgraph.exceptions import ModelError
from inversion.trajectories import constant
from pneumatic_case.control.controller import LAWS, FlatnessController, improved_gains, paper_gains
from pneumatic_case.cylinder.parameters import CylinderParameters
from pneumatic_case.bench.scenarios import Scenario
from pneumatic_case.bench.simulation import initial_pressures

PARAMS = CylinderParameters()
HOLD = Scenario("hold", 1.0, constant(-0.15), constant(2500.0), "rest")


def _desired(y=-0.15, K=2500.0):
    return {"y": y, "v": 0.0, "a": 0.0, "j": 0.0, "K": K, "dK": 0.0}


@pytest.mark.parametrize("w, wi", [(40.0, 10.0), (25.0, 3.0)])
def test_improved_position_gains_place_the_error_poles(w, wi):
    g = improved_gains(PARAMS, position_pole=w, integral_pole=wi)
    s = sympy.Symbol("s")
    placed = sympy.expand((s + w) ** 3 * (s + wi))
    loop = s**4 + g["lambda_a"] * s**3 + g["lambda_v"] * s**2 + g["lambda_y"] * s + g["lambda_i"]
    assert sympy.simplify(placed - loop) == 0
    roots = np.roots([1.0, g["lambda_a"], g["lambda_v"], g["lambda_y"], g["lambda_i"]])
    assert np.allclose(np.sort(roots.real), np.sort([-w, -w, -w, -wi]), atol=1e-3 * w)


def test_improved_stiffness_gains_place_two_poles():
    g = improved_gains(PARAMS)
    roots = np.roots([1.0, g["lambda_K"], g["lambda_Ki"]])
    assert np.allclose(np.sort(roots.real), [-PARAMS.stiffness_pole, -PARAMS.stiffness_integral_pole])


def test_paper_gains_are_the_parameters():
    assert paper_gains(PARAMS) == {"lambda_K": 150.0, "lambda_y": 64000.0, "lambda_v": 4800.0, "lambda_a": 120.0}


def test_bad_law_and_unknown_gain_are_named():
    with pytest.raises(ModelError, match="law must be one of paper, improved"):
        FlatnessController(HOLD, PARAMS, law="pid")
    with pytest.raises(ModelError, match="unknown name.*lambda_i.*for law 'paper'"):
        FlatnessController(HOLD, PARAMS, law="paper", gains={"lambda_i": 1.0})
    assert set(LAWS) == {"paper", "improved"}


def _rest_readings(y=-0.15, K=2500.0):
    return initial_pressures(y, K, PARAMS)


def test_paper_law_has_no_memory_and_improved_law_integrates_the_error():
    P_P, P_N = _rest_readings()
    y = -0.15 + 0.2e-3  # a constant 0.2 mm offset, small enough not to saturate
    outputs = {}
    for law in LAWS:
        ctrl = FlatnessController(HOLD, PARAMS, law=law)
        ctrl.reset(y)
        outputs[law] = [ctrl(_desired(), y, P_P, P_N)[2]["q_P"] for _ in range(50)]
    assert outputs["paper"][0] == pytest.approx(outputs["paper"][-1], rel=1e-12)
    assert abs(outputs["improved"][-1] - outputs["improved"][0]) > 1e-3 * abs(outputs["improved"][0]) + 1e-9
    assert ctrl.states["integral_y"] == pytest.approx(50 * PARAMS.Ts * 0.2e-3, rel=1e-9)


def test_anti_windup_freezes_the_integrators_while_saturated():
    P_P, P_N = _rest_readings()
    y = -0.15 + 20e-3  # 20 mm off: the commands saturate
    ctrl = FlatnessController(HOLD, PARAMS, law="improved")
    ctrl.reset(y)
    voltages = [ctrl(_desired(), y, P_P, P_N)[:2] for _ in range(30)]
    assert all(max(abs(u) for u in pair) == PARAMS.u_max for pair in voltages)
    # only the first sample (before any saturated command) is integrated
    assert ctrl.states["integral_y"] == pytest.approx(PARAMS.Ts * 20e-3, rel=1e-9)


def test_commands_are_clipped_to_the_valve_range():
    P_P, P_N = _rest_readings()
    for law in LAWS:
        ctrl = FlatnessController(HOLD, PARAMS, law=law)
        ctrl.reset(0.0)
        uP, uN, _ = ctrl(_desired(), 0.1, P_P, P_N)
        assert -PARAMS.u_max <= uP <= PARAMS.u_max and -PARAMS.u_max <= uN <= PARAMS.u_max


def test_friction_feedforward_adds_the_coulomb_force_along_the_desired_velocity():
    P_P, P_N = _rest_readings()
    d = dict(_desired(), v=0.2)
    flows = {}
    for compensate in (False, True):
        ctrl = FlatnessController(HOLD, PARAMS, law="paper", friction_compensation=compensate)
        ctrl.reset(-0.15)
        flows[compensate] = ctrl(d, -0.15, P_P, P_N)[2]["q_P"]
    # the same law with the acceleration demand raised by F_c / M, applied by hand
    ctrl = FlatnessController(HOLD, PARAMS, law="paper", friction_compensation=False)
    ctrl.reset(-0.15)
    shift = np.tanh(0.2 / PARAMS.v_stribeck) * PARAMS.F_coulomb / PARAMS.M
    by_hand = ctrl(dict(d, j=ctrl.gains["lambda_a"] * shift), -0.15, P_P, P_N)[2]["q_P"]
    assert flows[True] == pytest.approx(by_hand, rel=1e-9)
    assert flows[True] != pytest.approx(flows[False], rel=1e-6)
    assert FlatnessController(HOLD, PARAMS, law="improved").friction_compensation
    assert not FlatnessController(HOLD, PARAMS, law="paper").friction_compensation
