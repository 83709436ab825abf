"""Tests of pneumatic_case.bench.servovalve: orifices, static characteristic, lag, polynomial model."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bondgraph.exceptions import ModelError
from pneumatic_case.cylinder.parameters import CylinderParameters
from pneumatic_case.bench.servovalve import (
    PolynomialValveModel,
    ValveDynamics,
    enthalpy_flows,
    fit_polynomial_model,
    net_mass_flow,
    orifice_mass_flow,
    orifice_openings,
    static_flows,
)

PARAMS = CylinderParameters()
C = PARAMS.valve_conductance


@pytest.fixture(scope="module")
def model():
    return fit_polynomial_model(PARAMS)


# -- orifice -----------------------------------------------------------------


def test_no_flow_at_equal_pressures():
    p = np.array([1e5, 3e5, 7e5])
    np.testing.assert_array_equal(orifice_mass_flow(p, p, 293.15, C, 0.3), 0.0)


def test_no_reverse_flow():
    assert orifice_mass_flow(2e5, 3e5, 293.15, C, 0.3) == 0.0


def test_choked_flow_does_not_depend_on_downstream_pressure():
    downstream = np.linspace(0.0, 0.3 * 7e5, 9)
    flows = orifice_mass_flow(7e5, downstream, 293.15, C, 0.3)
    np.testing.assert_allclose(flows, flows[0], rtol=1e-14)
    assert orifice_mass_flow(7e5, 0.31 * 7e5, 293.15, C, 0.3) < flows[0]


def test_subsonic_flow_decreases_to_zero():
    downstream = np.linspace(0.3 * 7e5, 7e5, 20)
    flows = orifice_mass_flow(7e5, downstream, 293.15, C, 0.3)
    assert np.all(np.diff(flows) < 0) and flows[-1] == 0.0


def test_flow_scales_with_conductance_and_inverse_root_temperature():
    base = orifice_mass_flow(5e5, 1e5, 293.15, C, 0.3)
    assert orifice_mass_flow(5e5, 1e5, 293.15, 2 * C, 0.3) == pytest.approx(2 * base)
    assert orifice_mass_flow(5e5, 1e5, 4 * 293.15, C, 0.3) == pytest.approx(base / 2)


# -- static characteristic ---------------------------------------------------------


def test_max_flow_is_about_12_grams_per_second():
    q_in, q_out = static_flows(PARAMS.u_max, PARAMS.P_atm, None, PARAMS)
    assert q_in == pytest.approx(12e-3, rel=1e-12)
    assert q_out < 1e-3 * q_in  # only the null leak (P_atm is a bit above P_E)
    # and about the same into the exhaust-pressure chamber (still choked)
    q_in_E, _ = static_flows(PARAMS.u_max, PARAMS.P_E, None, PARAMS)
    assert q_in_E == pytest.approx(12e-3, rel=1e-12)


def test_input_is_saturated():
    np.testing.assert_array_equal(
        net_mass_flow([10.0, 25.0], 3e5, PARAMS)[0], net_mass_flow([10.0, 25.0], 3e5, PARAMS)[1]
    )
    a_in, a_out = orifice_openings([-100.0, 100.0], PARAMS)
    assert a_in.tolist() == [0.01, 1.0] and a_out.tolist() == [1.0, 0.01]


def test_closed_valve_flows_are_the_null_leak_only():
    P = np.linspace(PARAMS.P_E, PARAMS.P_S, 13)
    q_in, q_out = static_flows(0.0, P, None, PARAMS)
    leak_in = orifice_mass_flow(PARAMS.P_S, P, PARAMS.T_S, C * PARAMS.valve_leak, PARAMS.b_cr)
    leak_out = orifice_mass_flow(P, PARAMS.P_E, PARAMS.T_S, C * PARAMS.valve_leak, PARAMS.b_cr)
    np.testing.assert_allclose(q_in, leak_in)
    np.testing.assert_allclose(q_out, leak_out)
    assert q_in[-1] == 0.0 and q_out[0] == 0.0  # equal pressures on one side
    assert np.max(q_in) <= 1.01 * PARAMS.valve_leak * 12e-3


def test_no_leak_no_flow_at_zero_input():
    tight = PARAMS.replace(valve_leak=0.0)
    np.testing.assert_array_equal(net_mass_flow(0.0, np.linspace(1e5, 7e5, 5), tight), 0.0)


def test_flows_are_non_negative():
    u, P = np.meshgrid(np.linspace(-12, 12, 25), np.linspace(0.5e5, 8e5, 25))
    q_in, q_out = static_flows(u, P, 250.0, PARAMS)
    assert np.all(q_in >= 0) and np.all(q_out >= 0)


@pytest.mark.parametrize("P", [1.2e5, 3e5, 5e5, 6.8e5])
def test_net_flow_is_increasing_in_u(P):
    u = np.linspace(-10, 10, 201)
    q = net_mass_flow(u, P, PARAMS)
    assert np.all(np.diff(q) > 0)


def test_outflow_depends_on_chamber_temperature():
    _, cold = static_flows(-10.0, 4e5, 250.0, PARAMS)
    _, warm = static_flows(-10.0, 4e5, 350.0, PARAMS)
    assert cold > warm
    assert cold / warm == pytest.approx(np.sqrt(350.0 / 250.0))


def test_enthalpy_flows():
    H_in, H_out = enthalpy_flows(2e-3, 1e-3, 280.0, PARAMS)
    assert H_in == pytest.approx(2e-3 * PARAMS.c_p * PARAMS.T_S)
    assert H_out == pytest.approx(1e-3 * PARAMS.c_p * 280.0)


# -- dynamics ---------------------------------------------------------------------


def test_valve_lag_step_response():
    lag = ValveDynamics.from_parameters(PARAMS)
    sol = solve_ivp(lambda t, x: lag.derivative(x, 5.0), (0, 0.05), [0.0, 0.0], rtol=1e-9, atol=1e-12, dense_output=True)
    final = sol.y[:, -1]
    assert final[0] == pytest.approx(5.0, rel=1e-3)
    overshoot = sol.sol(np.linspace(0, 0.05, 2001))[0].max() / 5.0 - 1.0
    assert overshoot == pytest.approx(np.exp(-np.pi * 0.7 / np.sqrt(1 - 0.49)), rel=1e-2)


def test_valve_lag_matrices_and_discretisation():
    lag = ValveDynamics(80.0, 0.7, 10.0)
    eig = np.linalg.eigvals(lag.A)
    np.testing.assert_allclose(np.abs(eig), 2 * np.pi * 80.0)
    Ad, Bd = lag.discretise(1e-3)
    x = np.zeros(2)
    for _ in range(200):
        x = Ad @ x + Bd[:, 0] * 3.0
    assert x[0] == pytest.approx(3.0, rel=1e-9)


def test_valve_lag_output_saturates():
    lag = ValveDynamics(80.0, 0.7, 10.0)
    np.testing.assert_array_equal(lag.output(np.array([[10.5, -11.0, 3.0], [0.0, 0.0, 0.0]])), [10.0, -10.0, 3.0])


def test_valve_lag_vectorised_state():
    lag = ValveDynamics(80.0, 0.7, 10.0)
    states = np.array([[0.0, 1.0], [0.0, 0.0]])
    out = lag.derivative(states, 1.0)
    assert out.shape == (2, 2) and out[1, 1] == 0.0


def test_valve_lag_rejects_bad_parameters():
    with pytest.raises(ModelError, match="frequency must be a positive number"):
        ValveDynamics(0.0, 0.7, 10.0)


# -- polynomial model ------------------------------------------------------------------


def test_fit_returns_a_model(model):
    assert isinstance(model, PolynomialValveModel)
    assert model.pressure_range == (PARAMS.P_E, PARAMS.P_S)
    coefficients = model.coefficients
    assert {len(c) for c in coefficients.values()} == {4}


def test_psi_is_positive_over_the_pressure_range(model):
    P = np.linspace(PARAMS.P_E, PARAMS.P_S, 1001)
    assert np.all(model.psi(P, 1) > 0)
    assert np.all(model.psi(P, -1) > 0)


def test_phi_is_the_zero_voltage_leak_flow(model):
    leak_scale = PARAMS.valve_leak * 12e-3
    P = np.linspace(PARAMS.P_E, PARAMS.P_S, 41)
    leak = net_mass_flow(0.0, P, PARAMS)
    # cubic fit of a curve with square-root ends: 16 % of the leak at P_S, ~1 % inside
    np.testing.assert_allclose(model.phi(P), leak, atol=0.2 * leak_scale)
    np.testing.assert_allclose(model.phi(P[2:-2]), leak[2:-2], atol=0.05 * leak_scale)


def test_fit_error_statistics_are_honest(model):
    """Measured: max 16.8 % of 12 g/s (at the ends of the pressure range), RMS 1.2 %."""
    stats = model.statistics
    assert np.isfinite(stats.max_abs_error) and np.isfinite(stats.rms_error)
    assert stats.max_flow == pytest.approx(12e-3, rel=1e-6)
    assert 0.0 < stats.rms_relative_error < 0.02
    assert 0.05 < stats.max_relative_error < 0.20  # a real residual, not affine in P
    assert "g/s" in str(stats)


def test_fit_error_is_small_away_from_the_range_ends(model):
    P, u = np.meshgrid(np.linspace(1.3e5, 6.7e5, 40), np.linspace(-10, 10, 41))
    error = model.flow(u, P) - net_mass_flow(u, P, PARAMS)
    assert np.max(np.abs(error)) < 0.06 * 12e-3


def test_higher_degree_fits_better(model):
    better = fit_polynomial_model(PARAMS, degree_phi=5, degree_psi=5)
    assert better.statistics.rms_error < model.statistics.rms_error
    assert better.statistics.max_abs_error < model.statistics.max_abs_error


def test_inverse_voltage_round_trip(model):
    P, u = np.meshgrid(np.linspace(1e5, 7e5, 13), np.linspace(-10, 10, 21))
    q = model.flow(u, P)
    np.testing.assert_allclose(model.voltage(q, P), u, atol=1e-9)


def test_inverse_voltage_clips_unless_asked(model):
    q = model.flow(30.0, 3e5)
    assert model.voltage(q, 3e5) == 10.0
    assert model.voltage(q, 3e5, clip=False) == pytest.approx(30.0)


def test_inverse_of_the_leak_is_zero_voltage(model):
    assert model.voltage(model.phi(4e5), 4e5) == 0.0


def test_fit_validates_its_arguments():
    with pytest.raises(ModelError, match="degree_psi must be a non-negative integer"):
        fit_polynomial_model(PARAMS, degree_psi=-1)
    with pytest.raises(ModelError, match="pressure grid has 3 points"):
        fit_polynomial_model(PARAMS, pressures=[1e5, 2e5, 3e5])
    with pytest.raises(ModelError, match="positive and negative"):
        fit_polynomial_model(PARAMS, voltages=[0.0, 5.0])


@pytest.mark.parametrize("spike, q", [(9e5, 3e-3), (10e5, 1e-3), (0.5e5, -2e-3), (0.2e5, -0.5e-3)])
def test_a_pressure_spike_beyond_the_fitted_range_does_not_flip_the_command(spike, q):
    """psi's polynomials change sign outside the fitted range; the guarded inversion keeps the sign of q - phi."""
    model = fit_polynomial_model(PARAMS)
    edge = model.clamped_pressure(spike)
    assert edge in model.pressure_range
    sign = math.copysign(1.0, q - float(model.phi(edge)))
    # the bare polynomials at the spike do flip it (the hazard the guard removes)
    raw = float(model.voltage(q, spike, clip=False, guard=False))
    assert math.copysign(1.0, raw) != sign
    for u in (float(model.voltage(q, spike)), model.voltage_scalar(q, spike)):
        assert math.copysign(1.0, u) == sign and u != 0.0
    assert model.voltage_scalar(q, spike) == pytest.approx(float(model.voltage(q, edge)), rel=1e-12)
    # inside the range the guards change nothing
    P = np.linspace(*model.pressure_range, 13)
    np.testing.assert_array_equal(model.voltage(q, P), model.voltage(q, P, guard=False))


def test_valve_imperfections_shape_the_characteristic():
    """Dead band: no opening inside it; null offset: shifts it; asymmetry: inlet and outlet gains differ."""
    valve = PARAMS.replace(valve_dead_band=0.4, valve_null_offset=0.1, valve_gain_asymmetry=0.1)
    a_in, a_out = orifice_openings([0.25, 0.31, -0.09, -0.2, 10.0, -10.0], valve)
    leak = PARAMS.valve_leak
    assert a_in[0] == a_out[0] == leak and a_in[2] == a_out[2] == leak   # inside [0.1 - 0.2, 0.1 + 0.2]
    assert a_in[1] > leak and a_out[3] > leak
    # full opening: travel 10 - 0.1 - 0.2 V, slopes 1.05 and 0.95
    assert a_in[4] == pytest.approx(leak + (1 - leak) * 1.05 * 9.7 / 10)
    assert a_out[5] == pytest.approx(leak + (1 - leak) * 0.95 * 9.9 / 10)


def test_model_fitted_to_bench_measurements_is_not_the_plants_law():
    from pneumatic_case.bench.servovalve import bench_flow_measurements

    real = PARAMS.replace(valve_dead_band=0.2, valve_null_offset=-0.15, valve_gain_asymmetry=0.08)
    P, u, q = bench_flow_measurements(real, seed=4)
    assert np.array_equal(bench_flow_measurements(real, seed=4)[2], q)
    model = fit_polynomial_model(real, measured=(P, u, q))
    ideal = fit_polynomial_model(PARAMS)
    grid_P, grid_u = np.meshgrid(P, u, indexing="ij")
    truth = net_mass_flow(grid_u, grid_P, real)
    error = np.abs(model.flow(grid_u, grid_P) - truth)
    # it follows the real valve better than the ideal valve's fit does, but not exactly
    assert np.sqrt(np.mean(error**2)) < 0.7 * np.sqrt(np.mean((ideal.flow(grid_u, grid_P) - truth) ** 2))
    assert error.max() > 1e-5
    with pytest.raises(ModelError, match="measured flows must be"):
        fit_polynomial_model(real, measured=(P, u, q[:, 1:]))
