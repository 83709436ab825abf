"""Bad numeric arguments get the project's errors naming the argument; integrations are bounded."""

import numpy as np
import pytest

import bondgraph.numeric_checks as checks
import inversion
from bondgraph import state_equations
from bondgraph.exceptions import BondGraphError, ModelError, TrajectoryError
from bondgraph.io import load
from inversion.trajectories import rest_to_rest

import pathlib

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def tanks():
    return load(EXAMPLES / "two_tanks_h1.toml")


@pytest.mark.parametrize("grid, message", [
    ([0.0, float("nan")], "finite"),
    ([0.0, float("inf")], "finite"),
    ([], "empty"),
    ([1.0, 0.5], "strictly increasing"),
    ([0.0, 0.0], "strictly increasing"),
    ([[0.0, 1.0]], "1-d"),
])
def test_evaluate_refuses_a_bad_time_grid(tanks, grid, message):
    inv = inversion.invert(tanks, ["Q"], ["h1"])
    with pytest.raises(TrajectoryError, match=message):
        inv.evaluate({"h1": rest_to_rest(0.0, 1.0, 0.1, 0.5, smoothness=2)}, np.array(grid, dtype=float))


def test_evaluate_refuses_a_non_finite_initial_zero_dynamics_state(tanks):
    inv = inversion.invert(tanks, ["Q"], ["h1"])
    with pytest.raises(ModelError, match="z0"):
        inv.evaluate({"h1": rest_to_rest(0.0, 1.0, 0.1, 0.5, smoothness=2)}, np.linspace(0, 1, 5),
                     z0={"q_C2": float("nan")})


def test_a_single_time_is_a_valid_grid(tanks):
    inv = inversion.invert(tanks, ["Q"], ["h1"])
    ev = inv.evaluate({"h1": rest_to_rest(0.0, 1.0, 0.1, 0.5, smoothness=2)}, [0.0], z0={"q_C2": 0.2})
    assert ev["q_C2"].tolist() == [0.2]


@pytest.mark.parametrize("kwargs, message", [
    (dict(t_span=(0.0, float("nan")), x0=[0.0, 0.0]), "t_span"),
    (dict(t_span=(1.0, 0.0), x0=[0.0, 0.0]), "t_span"),
    (dict(t_span=(0.0, 1.0), x0=[0.0, float("nan")]), "x0"),
    (dict(t_span=(0.0, 1.0), x0=[0.0]), "x0"),
    (dict(t_span=(0.0, 1.0), x0=[0.0, 0.0], t_eval=[0.5, 0.2]), "t_eval"),
    (dict(t_span=(0.0, 1.0), x0=[0.0, 0.0], t_eval=[]), "t_eval"),
    (dict(t_span=(0.0, 1.0), x0=[0.0, 0.0], t_eval=[0.0, 2.0]), "t_eval"),
])
def test_simulate_refuses_bad_arguments_naming_them(tanks, kwargs, message):
    eqs = state_equations(tanks)
    t_span = kwargs.pop("t_span")
    x0 = kwargs.pop("x0")
    with pytest.raises(BondGraphError, match=message):
        eqs.simulate(t_span, x0, inputs={"Q": 1.0}, **kwargs)


def test_integrations_are_bounded_in_work_not_time(tanks, monkeypatch):
    monkeypatch.setattr(checks, "MAX_RHS_EVALUATIONS", 50)
    eqs = state_equations(tanks)
    with pytest.raises(BondGraphError, match="stopped after 50 evaluations"):
        eqs.simulate((0.0, 1e6), [0.0, 0.0], inputs={"Q": lambda t: np.sin(t)})
    inv = inversion.invert(tanks, ["Q"], ["h1"])
    with pytest.raises(BondGraphError, match="stopped after 50 evaluations"):
        inv.evaluate({"h1": rest_to_rest(0.0, 1e5, 0.1, 0.5, smoothness=2)}, np.linspace(0.0, 1e5, 200))


def test_a_zero_parameter_a_law_divides_by_is_named_with_its_element(tanks, tmp_path):
    from inversion.codegen import inverse_to_numpy

    eqs = state_equations(tanks)
    with pytest.raises(ModelError, match="parameter 'R2' = 0 .* element\\(s\\) R2"):
        eqs.simulate((0.0, 1.0), [0.0, 0.0], parameters={"R2": 0.0}, inputs={"Q": 1.0})
    inv = inversion.invert(tanks, ["Q"], ["h1"])
    with pytest.raises(ModelError, match="parameter 'R2' = 0"):
        inverse_to_numpy(inv, parameters={"R2": 0.0})
    with pytest.raises(ModelError, match="parameter 'R2' = 0"):
        inv.evaluate({"h1": rest_to_rest(0.0, 1.0, 0.1, 0.5, smoothness=2)}, np.linspace(0, 1, 5),
                     parameters={"R2": 0.0})
    # a zero parameter that no law divides by is fine
    assert np.all(np.isfinite(eqs.simulate((0.0, 1.0), [0.0, 0.0], parameters={"R12": 1.0},
                                           inputs={"Q": 0.0}).x))
