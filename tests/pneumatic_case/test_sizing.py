"""Sizing by inversion: the required pressures and flows, the frontier, and its closed-loop check."""

import contextlib
import io
import json

import numpy as np
import pytest

from bondgraph.exceptions import ModelError
from inversion.trajectories import rest_to_rest
from pneumatic_case.cylinder.parameters import CylinderParameters
from pneumatic_case.studies.sizing import (check_frontier, fastest_move, move_signals, size_cylinder, sizing_study)
from pneumatic_case.studies_cli import main


def test_move_signals_are_the_scaled_rest_to_rest_move():
    T = 0.8
    d = move_signals([0.5, T], samples=21)
    move = rest_to_rest(0.0, T, -0.15, 0.15, smoothness=3)
    t = np.linspace(0.0, T, 21)
    reference = move.derivatives(t, 3)
    for k, name in enumerate(("y", "v", "a", "j")):
        np.testing.assert_allclose(d[name][1, :21], reference[k], rtol=1e-10, atol=1e-12)
    back = rest_to_rest(0.0, T, 0.15, -0.15, smoothness=3).derivatives(t, 3)
    np.testing.assert_allclose(d["j"][1, 21:], back[3], rtol=1e-10, atol=1e-9)


def _pressures_by_hand(p, y, v, a, K):
    """Equation (7) written out from the reference note (no toolkit code)."""
    V_P, V_N = p.V_P(y), p.V_N(y)
    D = p.S_N * V_P + p.S_P * V_N
    F = p.M * a + p.b * v + p.F_ext
    P_P = V_P / (p.S_P * D) * (K / p.k * V_N + p.S_N * F)
    P_N = V_N / (p.S_N * D) * (K / p.k * V_P - p.S_P * F)
    return P_P, P_N


@pytest.mark.parametrize("bore, rod", [(0.040, 0.016), (0.025, 0.010)])
def test_required_pressures_match_equation_7_by_hand(bore, rod):
    durations = (0.45, 1.3)
    row = size_cylinder(bore, rod, durations, (12e-3,), stiffness=2200.0, samples=101)
    p = CylinderParameters.from_bore(bore, rod)
    d = move_signals(durations, samples=101)
    P_P, P_N = _pressures_by_hand(p, d["y"], d["v"], d["a"], 2200.0)
    both = np.concatenate([P_P, P_N], axis=1)
    np.testing.assert_allclose(row.pressure_range[:, 0], both.min(axis=1), rtol=1e-9)
    np.testing.assert_allclose(row.pressure_range[:, 1], both.max(axis=1), rtol=1e-9)


def test_smallest_valve_agrees_with_the_explicit_valve_grid():
    capacities = tuple(np.geomspace(2e-3, 40e-3, 15))
    durations = tuple(np.geomspace(0.3, 4.0, 30))
    for bore, rod in ((0.032, 0.012), (0.040, 0.016)):
        row = size_cylinder(bore, rod, durations, capacities, samples=201)
        predicted = row.pressure_ok[None, :] & (row.q_max_min[None, :] <= np.asarray(capacities)[:, None])
        assert np.array_equal(predicted, row.feasible)
        assert 0 < row.feasible.sum() < row.feasible.size


def test_fastest_move_is_on_the_frontier():
    T = fastest_move(0.032, 0.012, 8e-3, tolerance=1e-4)
    inside = size_cylinder(0.032, 0.012, (T,), (8e-3,))
    outside = size_cylinder(0.032, 0.012, (T * 0.999,), (8e-3,))
    assert inside.feasible[0, 0] and not outside.feasible[0, 0]
    # a bigger valve cannot be slower
    assert fastest_move(0.032, 0.012, 16e-3) <= T


def test_bores_outside_the_pressure_window_are_infeasible_for_any_valve():
    study = sizing_study(((0.016, 0.006), (0.032, 0.012), (0.063, 0.020)), (0.8, 2.0), (40e-3,), workers=1)
    small, nominal, large = study.rows
    assert not small.pressure_ok.any() and small.pressure_range.max() > 7e5
    assert not large.pressure_ok.any() and large.pressure_range.min() < 1e5
    assert nominal.feasible.all()
    entry = study.smallest_components()[0]
    assert entry["smallest_bore"]["bore"] == 0.032
    json.dumps(study.as_dict(), allow_nan=False)


@pytest.mark.parametrize("call, match", [
    (lambda: size_cylinder(0.032, 0.012, (), (1e-2,)), "durations must be a non-empty"),
    (lambda: size_cylinder(0.032, 0.012, (1.0, -2.0), (1e-2,)), "durations"),
    (lambda: size_cylinder(0.032, 0.012, (1.0,), ("x",)), "capacities"),
    (lambda: move_signals((1.0,), samples=1), "samples must be an integer >= 2"),
    (lambda: check_frontier([(0.032, 0.012, 1e-2)], inside=0.9), "inside must be > 1"),
    (lambda: sizing_study((), (1.0,), (1e-2,), workers=1), "cylinders must list"),
])
def test_bad_sizing_input_is_named(call, match):
    with pytest.raises(ModelError, match=match):
        call()


def test_frontier_point_confirmed_in_closed_loop():
    """Just inside the inverse's frontier the loop meets the bounds; just outside it saturates."""
    (check,) = check_frontier([(0.032, 0.012, 12e-3)], workers=1)
    ins, out = check["inside"], check["outside"]
    assert ins["pressures_ok"] and ins["tracking_ok"]
    assert ins["max_position_error_m"] < 2.5e-3
    assert out["saturated"] and out["saturated_s"] > 5 * ins["saturated_s"]
    assert out["max_position_error_m"] > 2.5e-3
    assert check["confirmed"]


def test_sizing_command_usage_errors_are_one_line():
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["sizing", "--workers", "0"]) == 2
    assert err.getvalue().startswith("error: ") and err.getvalue().count("\n") == 1
    with contextlib.redirect_stderr(io.StringIO()):
        assert main(["sizing", "--stiffness", "nan"]) == 2


def test_module_dispatches_design_studies_and_the_main_job():
    from pneumatic_case.__main__ import _dispatch

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert _dispatch(["sizing", "--help"]) == 0
        assert _dispatch(["robustness", "--help"]) == 0
    assert "usage: python -m pneumatic_case sizing" in out.getvalue()
    assert "--runs" in out.getvalue()
    main_job = io.StringIO()
    with contextlib.redirect_stdout(main_job):
        assert _dispatch(["--help"]) == 0
    assert "--quick" in main_job.getvalue() and "robustness [options]" not in main_job.getvalue()
