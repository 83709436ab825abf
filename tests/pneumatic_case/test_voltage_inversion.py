"""The case study inverted to the valve voltages by the toolkit (servovalves as MR)."""

import numpy as np
import pytest
import sympy

from pneumatic_case.cylinder.models import control_model
from pneumatic_case.bench.scenarios import figure7, figure8
from pneumatic_case.bench.servovalve import fit_polynomial_model
from pneumatic_case.cylinder.parameters import CylinderParameters
from pneumatic_case.cylinder.voltage_inversion import compare_routes, one_step_voltages, voltage_inverse, voltage_report


def test_orders_and_conditions_with_the_voltages_as_inputs():
    report = voltage_report()
    assert report.invertible
    assert report.orders == {"y": 3, "K": 1}
    assert report.lie is not None and report.lie.relative_degrees == [3, 1]
    inv = voltage_inverse()
    for side in "PN":
        cond = inv.conditions[f"u_{side}"]
        assert type(cond).__name__ == f"psi_{side}"


def test_the_valve_law_is_the_chamber_pressure_form_of_16():
    bg = control_model(servo="valve")
    law = bg.element("servo_P").law
    P_S, e, u = sympy.symbols("P_S e u_P")
    phi, psi = sympy.Function("phi_P"), sympy.Function("psi_P")
    assert law[0] == "f" and sympy.simplify(law[1] - (phi(P_S - e) + psi(P_S - e) * u)) == 0


@pytest.mark.parametrize("scenario", [figure7(), figure8()], ids=["fig7", "fig8"])
def test_one_step_equals_the_two_step_route(scenario):
    r = compare_routes(scenario, step=5e-3)
    assert r["max_abs_u_P"] > 0.5 and r["max_abs_u_N"] > 0.5   # the valves do work
    assert r["max_abs_difference_u_P"] <= 1e-9 * r["max_abs_u_P"]
    assert r["max_abs_difference_u_N"] <= 1e-9 * r["max_abs_u_N"]
    assert r["min_psi_P"] > 0 and r["min_psi_N"] > 0


def test_one_step_voltages_reproduce_the_flows_through_16():
    # the voltages, put back into (16), give the flows the flow inverse asks for
    from pneumatic_case.studies.feasibility import feasibility

    p = CylinderParameters()
    valve = fit_polynomial_model(p)
    t, one = one_step_voltages(figure7(), p, valve, step=5e-3)
    two = feasibility(figure7(), p, valve, step=5e-3)
    for side in "PN":
        q = valve.flow(one[f"u_{side}"], one[f"P_{side}"])
        assert np.allclose(q, two[f"q_{side}"], rtol=1e-9, atol=1e-12)
