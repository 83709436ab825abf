"""Compliance under an external force step: the position loop ignores K_d; the compliance law follows 1/K_d."""

import pytest

from bondgraph.exceptions import ModelError
from pneumatic_case.studies.compliance import ComplianceController, compliance_lines, force_step_run
from pneumatic_case.control.controller import FlatnessController
from pneumatic_case.studies.compliance import rest_scenario

RUN = {"duration": 2.2, "step_time": 0.8}


@pytest.fixture(scope="module")
def runs():
    return {(K, c): force_step_run(K, "improved", compliance=c, **RUN)
            for K, c in ((1500.0, False), (4000.0, False), (1500.0, True))}


def test_the_position_loop_alone_does_not_depend_on_the_stiffness_set_point(runs):
    soft, stiff = runs[(1500.0, False)], runs[(4000.0, False)]
    assert soft["displacement_m"] == pytest.approx(stiff["displacement_m"], rel=0.2, abs=2e-5)
    # and it is far stiffer than K_d: integral action brings the load back
    assert soft["compliance_m_per_N"] < 0.1 * soft["expected_m_per_N"]


def test_the_compliance_law_gives_way_as_the_stiffness_set_point(runs):
    shaped, plain = runs[(1500.0, True)], runs[(1500.0, False)]
    assert shaped["displacement_m"] > 20 * plain["displacement_m"]
    assert shaped["compliance_m_per_N"] == pytest.approx(shaped["expected_m_per_N"], rel=0.2)
    assert all(len(line) <= 100 for line in compliance_lines(list(runs.values())))


def test_bad_compliance_input_is_named():
    with pytest.raises(ModelError, match="bandwidth"):
        ComplianceController(FlatnessController(rest_scenario(2000.0)), bandwidth=0.0)
    with pytest.raises(ModelError, match="step_time"):
        force_step_run(2000.0, "paper", step_time=5.0, duration=1.0)
