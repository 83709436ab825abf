"""Robustness study: the plant is perturbed, the controller is not; deterministic, judged on the bounds."""

import json
import math

import pytest

from bondgraph.commands import UsageError
from bondgraph.exceptions import ModelError
from pneumatic_case.cli import JOB_CRITERIA
from pneumatic_case.studies.robustness import ERROR_RANGES, FACTOR_RANGES, _draws, monte_carlo, robustness_run, robustness_study

#: Long enough for the first move (0.5 to 1.5 s) and a little hold.
DURATION = 1.7


@pytest.mark.parametrize("factors, match", [((("mass", 2.0),), "unknown perturbation 'mass'"),
                                            ((("b", 0.0),), "factor b must be a finite number > 0"),
                                            ((("b", math.nan),), "factor b")])
def test_bad_perturbations_are_named(factors, match):
    with pytest.raises(ModelError, match=match):
        robustness_run("fig7", "paper", factors, 0, 0.5)


def test_monte_carlo_draws_are_seeded_and_in_range():
    draws = _draws(20, 3)
    assert draws == _draws(20, 3) and draws != _draws(20, 4)
    for draw in draws:
        assert [name for name, _ in draw] == list(FACTOR_RANGES) + list(ERROR_RANGES)
        for name, factor in draw:
            if name in FACTOR_RANGES:
                lo, hi = FACTOR_RANGES[name][2]
                assert lo <= factor <= hi
            else:
                lo, hi = ERROR_RANGES[name][2]
                values = factor if ERROR_RANGES[name][4] else (factor,)
                assert len(values) == (2 if ERROR_RANGES[name][4] else 1)
                assert all(lo <= v <= hi for v in values)
    # the Monte Carlo factors the JSON reports (issue 18)
    for name in ("pressure_offset", "pressure_gain", "position_offset", "valve_dead_band", "valve_null_offset"):
        assert name in dict(draws[0])


@pytest.fixture(scope="module")
def viscous_runs():
    nominal = robustness_run("fig7", "paper", (), 0, DURATION)
    doubled = robustness_run("fig7", "paper", (("b", 2.0),), 0, DURATION)
    return nominal, doubled


def test_runs_are_deterministic(viscous_runs):
    nominal, _ = viscous_runs
    assert robustness_run("fig7", "paper", (), 0, DURATION) == nominal


def test_doubled_viscous_friction_on_the_plant_breaks_the_position_bound(viscous_runs):
    """The controller keeps b = 70 N s/m: the unmodelled 70 N s/m more loads the move."""
    nominal, doubled = viscous_runs
    assert nominal["met"]["max_position_error_m"] is True
    assert doubled["met"]["max_position_error_m"] is False
    assert doubled["metrics"]["max_position_error_m"] > 2 * nominal["metrics"]["max_position_error_m"]
    assert doubled["worst_ratio"] > 1.0


def test_study_tables_and_statements():
    study = robustness_study(runs=2, perturbations={"b": (2.0,)}, laws=("paper",), duration=DURATION,
                             workers=1, one_at_a_time_scenarios=("fig7",))
    table = study.bounds_table()
    assert [(r["parameter"], r["factor"]) for r in table] == [("nominal", 1.0), ("b", 2.0)]
    assert table[1]["failures"] and table[1]["failures"][0].startswith("max position error")
    text = "\n".join(study.statements())
    assert "bounds lost (beyond the nominal's) for: b (met at no factor tried; max position error" in text
    assert "Monte Carlo (2 random plants)" in text
    assert {r["draw"] for r in study.monte_carlo} == {0, 1}
    worst = study.worst_case()["one_at_a_time"]["paper"]
    assert worst["factors"] == {"b": 2.0}
    data = json.loads(json.dumps(study.as_dict(), allow_nan=False))
    # both studies' rows, in the JSON too, carry the main job's criteria, saturation included
    criteria = {key for key, *_ in JOB_CRITERIA}
    assert "tracking_input_range_V" in criteria
    for row in data["one_at_a_time"] + data["monte_carlo"]:
        assert set(row["met"]) == criteria and criteria <= set(row["metrics"])
        assert row["all_met"] == all(v is not False for v in row["met"].values())
    assert [set(r["met"]) for r in data["bounds_table"]] == [criteria, criteria]


def test_runs_zero_runs_the_one_at_a_time_study_alone():
    from pneumatic_case.studies_cli import build_parser

    assert build_parser().parse_args(["robustness", "--runs", "0"]).runs == 0
    with pytest.raises(UsageError, match="--runs"):
        build_parser().parse_args(["robustness", "--runs", "-1"])


def test_monte_carlo_uses_the_same_plants_for_every_law():
    rows = monte_carlo(2, laws=("paper", "paper"), duration=0.5, workers=1)
    assert [r["draw"] for r in rows] == [0, 0, 1, 1]
    assert rows[0]["factors"] == rows[1]["factors"] != rows[2]["factors"]
    assert rows[0] == rows[1]


@pytest.mark.parametrize("call, match", [
    (lambda: robustness_run("fig9", "paper", (), 0, 0.1), "unknown scenario 'fig9'"),
    (lambda: monte_carlo(0), "runs must be a positive integer"),
])
def test_bad_study_input_is_named(call, match):
    with pytest.raises(ModelError, match=match):
        call()
