"""simulate() with a plant separate from the controller, and metrics()."""

import dataclasses

import numpy as np
import pytest

from bondgraph.exceptions import ModelError
from inversion.trajectories import constant
from pneumatic_case.control.controller import FlatnessController
from pneumatic_case.cylinder.parameters import CylinderParameters
from pneumatic_case.bench.plant import PlantParameters
from pneumatic_case.bench.scenarios import Scenario, figure7
from pneumatic_case.bench.simulation import INITIAL_OFFSET, initial_pressures, metrics, plant_for, simulate

PARAMS = CylinderParameters()
HOLD = Scenario("hold", 1.0, constant(-0.15), constant(2500.0), "rest")
SHORT = 0.2


@pytest.fixture(scope="module")
def hold_runs():
    """One second of holding still, from the default offset start, for both laws."""
    return {law: simulate(HOLD, controller=law) for law in ("paper", "improved")}


def test_default_start_is_off_the_desired_state(hold_runs):
    run = hold_runs["paper"]
    assert not run.start_on_desired
    assert run["y"][0] - run["y_d"][0] == pytest.approx(INITIAL_OFFSET["y"])
    assert run["K"][0] / run["K_d"][0] - 1.0 == pytest.approx(INITIAL_OFFSET["K"], abs=1e-9)


def test_start_on_desired_starts_on_it():
    run = simulate(HOLD, start_on_desired=True, duration=0.01)
    assert run["e_y"][0] == 0.0 and abs(run["e_K"][0]) < 1e-6
    assert run["T_P"][0] == pytest.approx(PARAMS.T_cyl)


def test_stiction_holds_the_paper_offset_and_integral_action_removes_it(hold_runs):
    paper, improved = hold_runs["paper"], hold_runs["improved"]
    late = paper.t >= 0.8
    # the paper's law cannot move the load off a 0.5 mm offset against stiction ...
    assert np.all(np.abs(paper["e_y"][late]) > 0.3e-3)
    assert np.all(paper["stuck"][late] == 1.0)
    # ... the integral breaks it free and brings it back
    assert np.max(np.abs(improved["e_y"][late])) < 0.1e-3


def test_controller_reads_quantised_noisy_sensors(hold_runs):
    run = hold_runs["improved"]
    q = PARAMS.position_quantum
    assert np.allclose(run["y_meas"] / q, np.round(run["y_meas"] / q), atol=1e-6)
    lsb = PARAMS.pressure_lsb
    assert np.allclose(run["P_P_meas"] / lsb, np.round(run["P_P_meas"] / lsb), atol=1e-6)
    # the noise is zero-mean and small: readings stay within a few steps of the truth
    assert np.max(np.abs(run["P_P_meas"] - run["P_P"])) < 6 * lsb
    assert np.std(run["P_P_meas"] - run["P_P"]) > 0.5 * PlantParameters().pressure_noise_std


def test_runs_are_reproducible_by_seed():
    a = simulate(figure7(), duration=SHORT, seed=1)
    b = simulate(figure7(), duration=SHORT, seed=1)
    c = simulate(figure7(), duration=SHORT, seed=2)
    assert np.array_equal(a["u_P"], b["u_P"]) and np.array_equal(a["y"], b["y"])
    assert not np.array_equal(a["u_P"], c["u_P"])


def test_noise_free_runs_do_not_depend_on_the_seed():
    quiet = PlantParameters(position_noise_std=0.0, pressure_noise_std=0.0)
    a = simulate(figure7(), plant_params=quiet, duration=SHORT, seed=1)
    b = simulate(figure7(), plant_params=quiet, duration=SHORT, seed=2)
    assert np.array_equal(a["u_P"], b["u_P"])


def test_plant_parameters_reach_the_plant_only():
    roomy = PlantParameters().perturbed(dead_volume=2.0)
    run = simulate(figure7(), plant_params=roomy, duration=SHORT, controller="paper")
    assert run.plant_params.cylinder.V_Pd == 2 * PARAMS.V_Pd
    nominal = simulate(figure7(), duration=SHORT, controller="paper")
    assert not np.array_equal(run["P_P"], nominal["P_P"])
    # the controller was built from the nominal parameters in both runs
    ctrl = FlatnessController(figure7(), PARAMS, law="paper")
    assert ctrl.params.V_Pd == PARAMS.V_Pd


def test_default_plant_is_the_controllers_bench():
    small = PARAMS.replace(q_max=8e-3)
    run = simulate(HOLD, params=small, duration=0.01)
    assert run.plant_params.cylinder == small


def test_a_controller_object_gives_the_same_run_as_its_name():
    quiet = PlantParameters(position_noise_std=0.0, pressure_noise_std=0.0)
    by_name = simulate(figure7(), plant_params=quiet, controller="paper", duration=SHORT)

    class Recording:
        def __init__(self):
            self.inner = FlatnessController(figure7(), PARAMS, law="paper")
            self.calls = 0

        def reset(self, y0):
            self.inner.reset(y0)

        def __call__(self, d, y, P_P, P_N):
            self.calls += 1
            return self.inner(d, y, P_P, P_N)

    obj = Recording()
    by_object = simulate(figure7(), plant_params=quiet, controller=obj, duration=SHORT)
    assert obj.calls == by_object.t.size and by_object.controller == "Recording"
    assert np.array_equal(by_name["u_P"], by_object["u_P"]) and np.array_equal(by_name["y"], by_object["y"])


class _Constant:
    """A controller object that always commands the same voltages."""

    def __init__(self, u):
        self.u = u

    def reset(self, y0):
        pass

    def __call__(self, d, y, P_P, P_N):
        return self.u, self.u, {"q_P": 0.0, "q_N": 0.0, "K_hat": 0.0, "v_hat": 0.0}


def test_valve_delay_delays_the_response():
    def run(u, delay):
        pp = PlantParameters(valve_delay=delay, position_noise_std=0.0, pressure_noise_std=0.0)
        return simulate(HOLD, plant_params=pp, controller=_Constant(u), duration=0.01)["P_P"]

    idle = run(0.0, 0.0)
    delayed = run(5.0, 2e-3)
    # nothing of the 5 V command reaches the chamber before 2 ms, then it fills faster
    assert np.array_equal(delayed[:3], idle[:3])
    assert delayed[5] > idle[5]
    assert run(5.0, 0.0)[1] > idle[1]


@pytest.mark.parametrize("kwargs, match", [
    ({"controller": "pid"}, "controller must be one of paper, improved"),
    ({"controller": object()}, "must be callable"),
    ({"plant": plant_for(PlantParameters()), "plant_params": PlantParameters(friction_model="tanh")}, "disagree"),
    ({"plant_params": PlantParameters(valve_delay=0.3e-3)}, "valve_delay=0.0003 s must be a multiple"),
    ({"initial_offset": {"z": 1.0}}, "initial_offset takes keys y, K"),
    ({"substeps": 0}, "substeps must be an integer >= 1"),
    ({"plant_params": PARAMS}, "plant_params must be a PlantParameters"),
])
def test_bad_arguments_are_named(kwargs, match):
    with pytest.raises(ModelError, match=match):
        simulate(HOLD, duration=0.01, **kwargs)


def test_metrics_window_and_new_keys(hold_runs):
    m = metrics(hold_runs["paper"])
    assert m["tracking_from_s"] == 0.3
    assert m["initial_max_position_error_m"] == pytest.approx(INITIAL_OFFSET["y"], rel=1e-6)
    assert m["initial_max_stiffness_error_N_per_m"] == pytest.approx(2500.0 * abs(INITIAL_OFFSET["K"]), rel=1e-3)
    run = hold_runs["paper"]
    late = run.t >= 0.3 - 1e-12
    assert m["max_position_error_m"] == np.max(np.abs(run["e_y"][late]))
    assert 0.0 <= m["tracking_saturation_fraction"] <= m["input_saturation_fraction"] * run.t.size / late.sum()
    whole = metrics(run, transient=0.0)
    assert whole["initial_max_position_error_m"] is None
    assert whole["max_position_error_m"] >= m["max_position_error_m"]


def test_metrics_of_a_run_started_on_the_desired_state_cover_the_whole_run():
    run = simulate(HOLD, start_on_desired=True, duration=0.4)
    assert metrics(run)["tracking_from_s"] == 0.0


def test_initial_pressures_give_the_stiffness_and_balance_the_load():
    P_P, P_N = initial_pressures(0.1, 3000.0, PARAMS)
    p = PARAMS
    K = p.k * (p.S_P**2 * P_P / p.V_P(0.1) + p.S_N**2 * P_N / p.V_N(0.1))
    assert K == pytest.approx(3000.0, rel=1e-9)
    assert p.S_P * P_P - p.S_N * P_N - p.F_ext == pytest.approx(0.0, abs=1e-6)


def test_scenario_shortened_by_duration_keeps_the_sampling():
    sc = dataclasses.replace(figure7(), duration=0.1)
    run = simulate(sc, duration=0.05)
    assert run.t.size == 51 and np.allclose(np.diff(run.t), PARAMS.Ts)


def test_metrics_of_a_run_shorter_than_the_transient_window_say_so():
    from bondgraph.exceptions import ModelError
    from pneumatic_case.bench.scenarios import figure7
    from pneumatic_case.bench.simulation import metrics, simulate

    run = simulate(figure7(), duration=0.1)
    with pytest.raises(ModelError, match="before the tracking window"):
        metrics(run)
    assert metrics(run, transient=0.0)["max_position_error_m"] >= 0.0


def test_a_controller_object_is_labelled_by_its_law():
    """Figures and tables name the law, not the class (two laws were both 'CalibratedController')."""
    scenario = figure7()
    params = CylinderParameters()
    run = simulate(scenario, params=params, controller=FlatnessController(scenario, params, law="paper"),
                   duration=0.02)
    assert run.controller == "paper"

    class Anonymous:
        def __init__(self):
            self.inner = FlatnessController(scenario, params, law="improved")

        def __call__(self, *args):
            return self.inner(*args)

        def reset(self, y0):
            self.inner.reset(y0)

    assert simulate(scenario, params=params, controller=Anonymous(), duration=0.02).controller == "Anonymous"
