"""The tolerance table's steady stiffness bias against closed-loop runs (an independent route)."""

import numpy as np
import pytest

from pneumatic_case.bench.plant import PlantParameters
from pneumatic_case.bench.scenarios import figure7
from pneumatic_case.bench.simulation import simulate
from pneumatic_case.studies.tolerances import ERRORS, stiffness_bias, tolerance_lines, tolerance_table


@pytest.mark.parametrize("errors, plant_errors", [
    ({"pressure_offset_P": 3e3}, {"pressure_offset": (3e3, 0.0)}),
    ({"pressure_gain_N": -5e-3}, {"pressure_gain": (0.0, -5e-3)}),
])
def test_bias_is_what_the_closed_loop_settles_to(errors, plant_errors):
    """The improved law at rest on a plant with that sensor error: its steady stiffness error is the bias."""
    plant = PlantParameters(friction_model="tanh", quantise=False, position_noise_std=0.0, pressure_noise_std=0.0,
                            valve_delay=0.0).with_errors(**plant_errors)
    run = simulate(figure7(), plant_params=plant, controller="improved", start_on_desired=True, duration=0.45)
    settled = float(np.mean(run["e_K"][-50:]))
    predicted = stiffness_bias(errors, -0.15, 2500.0)
    assert abs(predicted) > 2.0
    assert settled == pytest.approx(predicted, rel=0.1)


def test_bias_is_zero_without_errors_and_odd_for_small_ones():
    assert abs(stiffness_bias({}, 0.15, 2000.0)) < 1e-9
    for name in ERRORS:
        up, down = stiffness_bias({name: 1e-6}, -0.15, 2500.0), stiffness_bias({name: -1e-6}, -0.15, 2500.0)
        assert up == pytest.approx(-down, rel=1e-3, abs=1e-9)


def test_table_rows_and_width():
    rows = tolerance_table()
    assert [r["name"] for r in rows] == list(ERRORS)
    for r in rows:
        assert r["tolerance_steady"] * 2.0 / 45.0 == pytest.approx(r["tolerance_steady"] * r["tolerance_steady"]
                                                                  / r["tolerance_max"], rel=1e-12)
        assert r["bias_calibrated"] < 2.0 < r["bias_stated"]
    assert all(len(line) <= 100 for line in tolerance_lines(rows))
