"""Bench calibration and identification: known sensor errors and dead volumes recovered from noisy logs."""

import numpy as np
import pytest

from bondgraph.exceptions import ModelError
from pneumatic_case.bench.calibration import (
    BenchReferences,
    CalibratedController,
    Calibration,
    calibrate,
    compression_log,
    deployed_controller,
    end_stop_log,
    identify_dead_volume,
    identify_position_zero,
    identify_pressure_sensor,
    measured_valve_model,
    pressure_sensor_log,
)
from pneumatic_case.cylinder.parameters import CylinderParameters
from pneumatic_case.bench.plant import PlantParameters
from pneumatic_case.bench.servovalve import net_mass_flow

NOMINAL = CylinderParameters()
#: A bench with every error at the edge of its tolerance and dead volumes 20 % / 15 % off the data sheet.
BENCH = PlantParameters(cylinder=NOMINAL.replace(V_Pd=1.8e-5, V_Nd=1.275e-5, valve_dead_band=0.25,
                                                 valve_null_offset=-0.2, valve_gain_asymmetry=0.08)).with_errors(
    pressure_offset=(4.5e3, -3.8e3), pressure_gain=(0.0045, -0.004), position_offset=-1.7e-3)


@pytest.mark.parametrize("seed", [0, 1])
def test_pressure_sensors_against_vent_and_supply(seed):
    refs = BenchReferences(barometer_error=30.0, gauge_error=-150.0)
    log = pressure_sensor_log(BENCH, seed=seed, references=refs)
    for index, side in enumerate("PN"):
        offset, gain = identify_pressure_sensor(log[side], log["reference"])
        # what the references' errors leave: the two-point line through (ref + error, reading)
        P_atm, P_S = NOMINAL.P_atm, NOMINAL.P_S
        true_gain = 1.0 + BENCH.pressure_gain_errors[index]
        expected_gain = true_gain * (P_S - P_atm) / (P_S - P_atm + refs.gauge_error - refs.barometer_error) - 1.0
        expected_offset = (true_gain * P_atm + BENCH.pressure_offsets[index]) - (1 + expected_gain) * (P_atm + 30.0)
        # noise (100 Pa, 500 samples) and the 244 Pa ADC steps leave about 10 Pa at each level
        assert gain == pytest.approx(expected_gain, abs=5e-5)
        assert offset == pytest.approx(expected_offset, abs=30.0)
        assert abs(offset - BENCH.pressure_offsets[index]) < 200.0  # the references' tolerance sets the residue


def test_perfect_references_recover_the_sensor_errors():
    log = pressure_sensor_log(BENCH, seed=3, samples=2000)
    for index, side in enumerate("PN"):
        offset, gain = identify_pressure_sensor(log[side], log["reference"])
        assert offset == pytest.approx(BENCH.pressure_offsets[index], abs=30.0)
        assert gain == pytest.approx(BENCH.pressure_gain_errors[index], abs=5e-5)


def test_position_zero_against_the_end_stop():
    readings = end_stop_log(BENCH, seed=2)
    assert identify_position_zero(readings, NOMINAL.l) == pytest.approx(BENCH.position_offset, abs=3e-6)
    knocked = readings.copy()
    knocked[::50] += 2e-3  # a few readings disturbed: the robust loss keeps the estimate
    assert identify_position_zero(knocked, NOMINAL.l) == pytest.approx(BENCH.position_offset, abs=5e-6)


@pytest.mark.parametrize("side, true", [("P", 1.8e-5), ("N", 1.275e-5)])
def test_dead_volume_from_the_compression_test(side, true):
    log = compression_log(BENCH, side, seed=5)
    assert log["P"].max() == pytest.approx(6e5, rel=0.08)
    # with the sensors' true errors (the calibration's part is tested above)
    index = "PN".index(side)
    identified = identify_dead_volume(log, NOMINAL, pressure_offset=BENCH.pressure_offsets[index],
                                      pressure_gain=BENCH.pressure_gain_errors[index],
                                      position_offset=BENCH.position_offset)
    assert identified == pytest.approx(true, rel=5e-3)
    # uncorrected readings give a wrong volume: the corrections matter
    raw = identify_dead_volume(log, NOMINAL)
    assert abs(raw / true - 1) > 0.02


def test_holds_are_needed_for_an_isothermal_fit():
    """Logging during a fast continuous stroke heats the gas: the same fit is then far off."""
    hurried = compression_log(BENCH, "P", seed=5, hold=1.0, logged=0.5)
    identified = identify_dead_volume(hurried, NOMINAL, pressure_offset=BENCH.pressure_offsets[0],
                                      pressure_gain=BENCH.pressure_gain_errors[0],
                                      position_offset=BENCH.position_offset)
    assert abs(identified / 1.8e-5 - 1) > 0.02


def test_calibrate_and_the_deployed_controller():
    cal = calibrate(BENCH, seed=4)
    assert all(abs(o - t) < 200.0 for o, t in zip(cal.pressure_offsets, BENCH.pressure_offsets))
    assert all(abs(g - t) < 5e-4 for g, t in zip(cal.pressure_gains, BENCH.pressure_gain_errors))
    assert cal.position_offset == pytest.approx(BENCH.position_offset, abs=5e-6)
    assert cal.dead_volumes == pytest.approx((1.8e-5, 1.275e-5), rel=5e-3)
    params = cal.controller_parameters(NOMINAL)
    assert (params.V_Pd, params.V_Nd) == cal.dead_volumes and params.M == NOMINAL.M
    from pneumatic_case.bench.scenarios import figure7

    ctrl, again = deployed_controller(figure7(), "improved", BENCH, 4)
    assert isinstance(ctrl, CalibratedController) and again == cal
    assert ctrl.params.V_Pd == cal.dead_volumes[0]
    plain, none = deployed_controller(figure7(), "paper", BENCH, 4, calibrated=False)
    assert none is None and plain.params == NOMINAL


def test_the_valve_map_follows_the_benchs_valve():
    model = measured_valve_model(BENCH, 0)
    P, u = np.meshgrid(np.linspace(1.5e5, 6.5e5, 11), np.linspace(-10, 10, 21), indexing="ij")
    true = net_mass_flow(u, P, BENCH.cylinder)
    ideal = net_mass_flow(u, P, NOMINAL)
    err = np.sqrt(np.mean((model.flow(u, P) - true) ** 2))
    assert err < 0.5 * np.sqrt(np.mean((ideal - true) ** 2))


def test_calibrated_controller_reads_corrected_values():
    cal = Calibration((1e3, -2e3), (0.01, -0.02), 1e-3, (None, None))
    seen = []

    class Probe:
        gains = law = params = None

        def reset(self, y0):
            seen.append(("reset", y0))

        def __call__(self, d, y, P_P, P_N):
            seen.append((y, P_P, P_N))
            return 0.0, 0.0, {}

    wrapped = CalibratedController(Probe(), cal)
    wrapped.reset(0.1)
    wrapped({}, 0.101, 1.01 * 3e5 + 1e3, 0.98 * 4e5 - 2e3)
    assert seen[0] == ("reset", 0.1)
    assert seen[1] == pytest.approx((0.1, 3e5, 4e5), rel=1e-12)


@pytest.mark.parametrize("call, match", [
    (lambda: identify_pressure_sensor(np.zeros((1, 4)), [1e5]), "at least two levels"),
    (lambda: identify_position_zero([], 0.5), "non-empty"),
    (lambda: compression_log(BENCH, "Q"), "side must be 'P' or 'N'"),
])
def test_bad_calibration_input_is_named(call, match):
    with pytest.raises(ModelError, match=match):
        call()
