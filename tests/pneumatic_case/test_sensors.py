"""Tests of pneumatic_case.bench.sensors."""

import numpy as np
import pytest

from bondgraph.exceptions import ModelError
from pneumatic_case.cylinder.parameters import CylinderParameters
from pneumatic_case.bench.sensors import (
    DerivativeFilter,
    PositionSensor,
    PressureSensor,
    ZeroOrderHold,
    quantize,
    sample_times,
)

PARAMS = CylinderParameters()


def test_quantize_to_the_step():
    x = np.linspace(-1.0, 1.0, 1001)
    q = quantize(x, 0.03)
    np.testing.assert_allclose(q / 0.03, np.round(q / 0.03), atol=1e-9)
    assert np.max(np.abs(q - x)) <= 0.015 + 1e-12


def test_quantize_zero_step_is_identity_and_negative_rejected():
    assert quantize(0.123, 0.0) == 0.123
    with pytest.raises(ModelError, match="step must be finite and >= 0"):
        quantize(1.0, -0.1)


def test_position_sensor_resolution():
    sensor = PositionSensor.from_parameters(PARAMS)
    assert sensor.quantum == 5e-6
    y = np.linspace(-0.25, 0.25, 10001)
    error = sensor.measure(y) - y
    assert np.max(np.abs(error)) <= 2.5e-6 + 1e-15
    assert len(np.unique(np.round(sensor.measure(np.linspace(0, 1e-4, 1000)) / 5e-6))) == 21


def test_pressure_adc_step_and_saturation():
    sensor = PressureSensor.from_parameters(PARAMS)
    assert sensor.lsb == pytest.approx(10e5 / 4096)
    assert sensor.code(-5e5) == 0 and sensor.code(50e5) == 4095
    assert sensor.measure(50e5) == pytest.approx(10e5 - sensor.lsb)
    p = np.linspace(1e5, 7e5, 777)
    assert np.max(np.abs(sensor.measure(p) - p)) <= sensor.lsb / 2 + 1e-9
    assert sensor.code(p).dtype.kind == "i"


def test_pressure_sensor_rejects_bad_setup():
    with pytest.raises(ModelError, match="bits must be an integer"):
        PressureSensor(0, 0.0, 1e6)
    with pytest.raises(ModelError, match="p_min < p_max"):
        PressureSensor(12, 1e6, 0.0)


def test_sample_times():
    t = sample_times(5.0, 1e-3)
    assert len(t) == 5001 and t[0] == 0.0 and t[-1] == pytest.approx(5.0)
    np.testing.assert_allclose(np.diff(t), 1e-3)
    assert sample_times(0.0025, 1e-3).tolist() == [0.0, 0.001, 0.002]
    with pytest.raises(ModelError, match="Ts must be > 0"):
        sample_times(1.0, 0.0)


def test_zero_order_hold():
    hold = ZeroOrderHold(0.5, [[1.0, 10.0], [2.0, 20.0]], t0=1.0)
    assert hold(0.0).tolist() == [1.0, 10.0]
    assert hold(1.49).tolist() == [1.0, 10.0]
    assert hold(1.5).tolist() == [2.0, 20.0]
    assert hold(100.0).tolist() == [2.0, 20.0]
    # sample instants computed as k * Ts fall on their own sample
    hold = ZeroOrderHold(1e-3, np.arange(10.0))
    assert hold(sample_times(0.009, 1e-3)).tolist() == list(np.arange(10.0))


@pytest.mark.parametrize("order", [1, 2])
def test_derivative_filter_recovers_ramp_slope(order):
    Ts = 1e-3
    f = DerivativeFilter(Ts, 40.0, order=order)
    slope = 0.3
    estimates = np.array([f.update(slope * k * Ts) for k in range(400)])
    assert estimates[0] == 0.0  # starts at rest: no kick
    np.testing.assert_allclose(estimates[200:], slope, rtol=1e-6)
    np.testing.assert_allclose(f.filter(slope * Ts * np.arange(400)), estimates, atol=1e-12)


def test_derivative_filter_on_quantised_ramp():
    Ts = 1e-3
    f = DerivativeFilter(Ts, 30.0)
    t = np.arange(2000) * Ts
    measured = quantize(0.05 * t, 5e-6)
    v = f.filter(measured)
    assert abs(np.mean(v[500:]) - 0.05) < 1e-3
    assert np.max(np.abs(v[500:] - 0.05)) < 0.01


def test_derivative_filter_reset_and_validation():
    f = DerivativeFilter(1e-3, 50.0)
    f.update(0.0)
    f.update(1.0)
    f.reset()
    assert abs(f.update(5.0)) < 1e-9
    with pytest.raises(ModelError, match="below Nyquist"):
        DerivativeFilter(1e-3, 600.0)
    with pytest.raises(ModelError, match="order must be 1 or 2"):
        DerivativeFilter(1e-3, 50.0, order=3)


def test_measurement_chain_quantises_like_the_sensors():
    from pneumatic_case.bench.sensors import MeasurementChain

    position, pressure = PositionSensor(5e-6), PressureSensor(12, 0.0, 10e5)
    chain = MeasurementChain(position, pressure)
    for y, P_P, P_N in [(1.2e-5, 2.1e5, 3.3e5), (-0.1500026, 6.9e5, 1.01e5), (0.2, 11e5, -1e5)]:
        got = chain.read(y, P_P, P_N)
        assert got == (float(position.measure(y)), float(pressure.measure(P_P)), float(pressure.measure(P_N)))


def test_measurement_chain_noise_has_the_given_spread_and_is_seeded():
    from pneumatic_case.bench.sensors import MeasurementChain

    def readings(seed):
        chain = MeasurementChain(None, None, position_noise_std=2e-6, pressure_noise_std=300.0, seed=seed)
        return np.array([chain.read(0.0, 3e5, 4e5) for _ in range(5000)])

    a = readings(4)
    assert np.std(a[:, 0]) == pytest.approx(2e-6, rel=0.05)
    assert np.std(a[:, 1] - 3e5) == pytest.approx(300.0, rel=0.05)
    assert abs(np.mean(a[:, 2] - 4e5)) < 4 * 300.0 / np.sqrt(5000)
    assert np.corrcoef(a[:, 1], a[:, 2])[0, 1] == pytest.approx(0.0, abs=0.05)
    assert np.array_equal(a, readings(4)) and not np.array_equal(a, readings(5))


def test_measurement_chain_rejects_negative_noise():
    from pneumatic_case.bench.sensors import MeasurementChain

    with pytest.raises(ModelError, match="pressure_noise_std must be finite and >= 0"):
        MeasurementChain(None, None, pressure_noise_std=-1.0)


def test_sensor_offsets_and_gain_errors_are_applied_before_the_adc():
    from pneumatic_case.bench.plant import PlantParameters
    from pneumatic_case.bench.sensors import MeasurementChain

    plant = PlantParameters(quantise=False, position_noise_std=0.0, pressure_noise_std=0.0).with_errors(
        pressure_offset=(3e3, -2e3), pressure_gain=(0.004, -0.005), position_offset=1e-3)
    chain = MeasurementChain.from_plant_parameters(plant)
    y, P_P, P_N = chain.read(0.1, 4e5, 5e5)
    assert y == pytest.approx(0.101, abs=1e-15)
    assert P_P == pytest.approx(1.004 * 4e5 + 3e3, rel=1e-15)
    assert P_N == pytest.approx(0.995 * 5e5 - 2e3, rel=1e-15)
