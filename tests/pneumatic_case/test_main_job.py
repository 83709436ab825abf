"""The main job ``python -m pneumatic_case`` and the feasibility check."""

import contextlib
import io
import json
from dataclasses import replace

import numpy as np
import pytest

from inversion.trajectories import constant
from pneumatic_case.cli import JOB_CRITERIA, METRIC_KEYS, explanation_lines, main, results_table
from pneumatic_case.studies.feasibility import FeasibilityResult, Violation, feasibility
from pneumatic_case.cylinder.parameters import CylinderParameters
from pneumatic_case.bench.scenarios import figure7

FIGURES = ("fig7_closed_loop.png", "fig8_closed_loop.png", "valve_fit.png", "feasibility.png",
           "open_loop_drift.png")


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    """Run the quick main job once; keep its status, output and files."""
    out = tmp_path_factory.mktemp("main_job")
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        status = main(["--quick", "--out", str(out), "--json", str(out / "m.json")])
    return {"status": status, "out": out, "stdout": stdout.getvalue(), "stderr": stderr.getvalue()}


def test_main_job_exits_zero(job):
    assert job["status"] == 0, job["stderr"]


def test_main_job_json_keys_and_types(job):
    data = json.loads((job["out"] / "m.json").read_text())
    assert {"fig7", "fig8"} <= set(data)
    assert set(data) - {"fig7", "fig8"} <= {"extra"}
    for name in ("fig7", "fig8"):
        metrics = data[name]
        assert set(metrics) == set(METRIC_KEYS)
        for key in ("max_position_error_m", "steady_position_error_m", "max_stiffness_error_N_per_m",
                    "steady_stiffness_error_N_per_m"):
            assert isinstance(metrics[key], float) and metrics[key] >= 0.0
        for key in ("pressure_range_bar", "input_range_V"):
            low, high = metrics[key]
            assert isinstance(low, float) and isinstance(high, float) and low <= high
    assert data["extra"]["fig7"]["real_time_factor"] > 0
    for name in ("fig7", "fig8"):
        extra = data["extra"][name]
        assert extra["controller"] == "improved"
        assert set(METRIC_KEYS) <= set(extra["paper_law"]) and set(METRIC_KEYS) <= set(extra["improved_law"])
        assert extra["improved_law"]["max_position_error_m"] == data[name]["max_position_error_m"]
    gains = data["extra"]["gains"]
    assert gains["paper"]["lambda_K"] == 150.0 and "lambda_i" in gains["improved"]
    assert {e["label"] for e in data["extra"]["explanations"]} >= {"as released", "no pressure quantisation"}


@pytest.mark.parametrize("name", FIGURES)
def test_main_job_writes_figures(job, name):
    path = job["out"] / name
    assert path.is_file() and path.stat().st_size > 1000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_main_job_leaves_no_temporary_files(job):
    assert not [p.name for p in job["out"].iterdir() if p.name.startswith(".tmp-")]


def test_main_job_reports(job):
    text = job["stdout"]
    assert "Structural analysis of 'cylinder_control'" in text
    assert "Structural analysis of 'cylinder_thermal'" in text
    assert "5 + 3 = 8" in text and "total 4 of 6 states" in text
    assert "equal the hand-derived forms" in text
    assert "max position error" in text and "steady-state stiffness error" in text
    assert "real-time factor" in text
    # the gains and every assumption are printed, and both laws are judged
    assert "lambda_K = 150 1/s" in text and "lambda_i = 640000" in text
    assert "plant: friction model: karnopp" in text and "valve transport delay" in text
    assert "fig7 improved" in text and "fig8 paper" in text
    assert "inputs not saturated" in text
    assert "What sets the stiffness error of the paper's law (measured, not guessed)" in text


def test_main_job_prints_no_line_wider_than_100_columns(job):
    """Every printed line (tables, reports of the toolkit, paths) at most 100 columns (issue 18)."""
    lines = job["stdout"].splitlines()
    assert len(lines) > 300  # the whole report, not an early exit
    wide = [(number, len(line), line[:60]) for number, line in enumerate(lines, 1) if len(line) > 100]
    assert not wide, wide[:5]


def test_main_job_shows_progress(job):
    assert "[1/9]" in job["stderr"] and "[9/9]" in job["stderr"] and "100%" in job["stderr"]
    assert "/8]" not in job["stderr"] and "[10/" not in job["stderr"]


def test_main_usage_error_exits_two(capsys):
    assert main(["--no-such-option"]) == 2


def test_main_unwritable_output_exits_two(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    assert main(["--quick", "--out", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error:") and "file" in err[-1]


def test_results_table_marks_unmet_bounds():
    m = {"max_position_error_m": 3e-3, "steady_position_error_m": 1e-3, "max_stiffness_error_N_per_m": 45.0,
         "steady_stiffness_error_N_per_m": 2.0, "pressure_range_bar": [0.9, 5.0], "input_range_V": [-4.0, 3.0]}
    text, met = results_table({"fig7": m})
    assert met["fig7"] == {"max_position_error_m": False, "steady_position_error_m": True,
                           "max_stiffness_error_N_per_m": True, "steady_stiffness_error_N_per_m": False,
                           "pressure_range_bar": False, "input_range_V": True}
    assert "NOT MET" in text


def test_saturated_inputs_fail_the_job_criterion_but_not_the_inclusive_range():
    m = {"input_range_V": [-10.0, 3.0], "tracking_input_range_V": [-10.0, 3.0]}
    _, met = results_table({"run": m}, criteria=JOB_CRITERIA)
    assert met["run"]["input_range_V"] is True and met["run"]["tracking_input_range_V"] is False
    assert met["run"]["max_position_error_m"] is None


def test_explanation_text_follows_the_numbers():
    def m(mx, st):
        return {"max_stiffness_error_N_per_m": mx, "steady_stiffness_error_N_per_m": st}

    thermal = [("as released", 30.0, m(46.0, 7.8)), ("no pressure quantisation", 30.0, m(46.0, 7.1)),
               ("no heat exchange (K_th = 0)", 30.0, m(50.0, 1.5)), ("heat exchange x30", 30.0, m(50.0, 1.5))]
    text = " ".join(explanation_lines(thermal))
    assert "do not set it" in text and "it is thermal" in text and "it is not thermal." in text
    sensor = [("as released", 150.0, m(13.0, 2.0)), ("no pressure quantisation", 150.0, m(13.0, 0.5)),
              ("heat exchange x30", 150.0, m(6.0, 1.9))]
    text = " ".join(explanation_lines(sensor))
    assert "quantisation accounts for about 75 %" in text and "it is not thermal." in text
    assert "partly thermal." in text  # the max error moved by -54 %


def test_feasibility_of_figure7_within_bounds():
    params = CylinderParameters()
    result = feasibility(figure7(), params)
    assert isinstance(result, FeasibilityResult)
    assert result.feasible and result.violations == []
    for side in ("P", "N"):
        P = result[f"P_{side}"]
        assert np.all(P >= params.P_E) and np.all(P <= params.P_S)
        assert result.margins[f"P_{side}"]["margin_low"] > 0 and result.margins[f"P_{side}"]["margin_high"] > 0
    assert np.allclose(np.diff(result.t), 1e-3)


def test_feasibility_huge_stiffness_leaves_pressure_range():
    stiff = replace(figure7(), name="stiff", K=constant(20000.0))
    result = feasibility(stiff)
    assert not result.feasible
    pressure = [v for v in result.violations if v.quantity in ("P_P", "P_N")]
    assert {v.quantity for v in pressure} == {"P_P", "P_N"}
    for v in pressure:
        assert isinstance(v, Violation)
        assert v.bound == "high" and v.limit == 7e5
        assert v.excess == pytest.approx(v.worst - 7e5) and v.excess > 0
        assert 0.0 <= v.t_worst <= 5.0
        i = int(round(v.t_worst / 1e-3))
        assert result[v.quantity][i] == pytest.approx(v.worst)
    assert "above P_S" in str(result)


def test_feasibility_tiny_valve_exceeds_capacity_and_voltage():
    params = CylinderParameters(q_max=1e-3)
    result = feasibility(figure7(), params)
    quantities = {v.quantity for v in result.violations}
    assert {"q_P", "q_N", "u_P", "u_N"} <= quantities
    assert not {"P_P", "P_N"} & quantities
    for v in result.violations:
        assert v.excess > 0 and v.t_first <= v.t_worst <= v.t_last and 0 < v.fraction <= 1
        if v.quantity.startswith("u_"):
            assert abs(v.limit) == params.u_max
            assert abs(v.worst) == pytest.approx(params.u_max + v.excess)
    assert result.margins["u_P"]["margin_high"] < 0


def test_feasibility_plot_returns_figure():
    fig = feasibility(figure7()).plot()
    assert len(fig.axes) == 3


def test_main_help_lists_the_subcommands(capsys):
    from pneumatic_case.__main__ import _dispatch

    assert _dispatch(["--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())  # the help is wrapped to the terminal
    assert "python -m pneumatic_case sizing" in text and "python -m pneumatic_case robustness" in text
