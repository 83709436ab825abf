"""Tests of pneumatic_case.cylinder.parameters."""

import dataclasses
import math

import numpy as np
import pytest
import sympy

from bondgraph.exceptions import ModelError, ValidationError
from pneumatic_case.cylinder.parameters import SYMBOL_NAMES, CylinderParameters


@pytest.fixture
def params():
    return CylinderParameters()


def test_values_of_the_paper(params):
    assert (params.l, params.M, params.P_S, params.P_E, params.u_max) == (0.5, 17.0, 7e5, 1e5, 10.0)


def test_assumed_values_of_the_note(params):
    assert params.S_P == pytest.approx(8.042e-4, rel=1e-4)
    assert params.S_N == pytest.approx(6.912e-4, rel=1e-4)
    assert params.V_Pd == params.V_Nd == 1.5e-5
    assert (params.k, params.r, params.gamma, params.T_S, params.T_cyl) == (1.2, 287.0, 1.4, 293.15, 293.15)
    assert (params.b, params.F_coulomb, params.F_static, params.v_stribeck) == (70.0, 10.0, 15.0, 0.01)
    assert (params.K_th, params.P_atm, params.b_cr, params.q_max) == (30.0, 1.013e5, 0.3, 12e-3)
    assert (params.valve_frequency, params.valve_damping, params.Ts) == (80.0, 0.7, 1e-3)
    assert (params.position_quantum, params.pressure_adc_bits) == (5e-6, 12)
    assert (params.pressure_sensor_min, params.pressure_sensor_max) == (0.0, 10e5)
    assert (params.lambda_K, params.lambda_a, params.lambda_v, params.lambda_y) == (150.0, 120.0, 4800.0, 64000.0)


def test_position_gains_are_a_triple_pole_at_minus_40(params):
    roots = np.roots([1.0, params.lambda_a, params.lambda_v, params.lambda_y])
    np.testing.assert_allclose(roots, [-40.0] * 3, atol=1e-3)


def test_assumed_is_everything_but_the_paper_values():
    names = {f.name for f in dataclasses.fields(CylinderParameters)}
    assert CylinderParameters.assumed == names - {"l", "M", "P_S", "P_E", "u_max"}
    assert "assumed" not in names


def test_derived_gas_properties(params):
    assert params.c_v == pytest.approx(717.5)
    assert params.c_p == pytest.approx(1004.5)
    assert params.c_p - params.c_v == pytest.approx(params.r)


def test_external_force(params):
    assert params.F_ext == pytest.approx(1.013e5 * math.pi / 4 * 0.012**2)


def test_volumes_and_their_rates(params):
    y = np.linspace(-0.25, 0.25, 5)
    np.testing.assert_allclose(params.V_P(y), 1.5e-5 + params.S_P * (0.25 + y))
    np.testing.assert_allclose(params.V_N(y), 1.5e-5 + params.S_N * (0.25 - y))
    assert params.V_P(-0.25) == pytest.approx(params.V_Pd)
    assert params.V_N(0.25) == pytest.approx(params.V_Nd)
    assert params.dead_volumes == (params.V_Pd, params.V_Nd)
    np.testing.assert_allclose(params.S_N * params.V_P(y) + params.S_P * params.V_N(y), params.D)


def test_volumes_accept_sympy(params):
    y = sympy.Symbol("y")
    assert sympy.diff(params.V_P(y), y) == pytest.approx(params.S_P)


def test_wetted_areas_grow_with_chamber_length(params):
    assert params.A_P(0.1) > params.A_P(-0.1)
    assert params.A_N(-0.1) > params.A_N(0.1)
    ends = 2 * math.pi / 4 * params.bore**2
    assert params.A_P(-0.25) == pytest.approx(ends)


def test_valve_conductance_is_calibrated_on_q_max(params):
    C = params.valve_conductance
    assert C * params.P_S * 1.185 == pytest.approx(12e-3)


def test_replace_changes_one_field_and_validates(params):
    heavier = params.replace(M=25.0)
    assert heavier.M == 25.0 and params.M == 17.0
    with pytest.raises(ModelError, match=r"CylinderParameters.M must be > 0 \(got -1.0\)"):
        params.replace(M=-1.0)
    with pytest.raises(TypeError):
        params.replace(not_a_field=1.0)


def test_frozen(params):
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.M = 3.0


@pytest.mark.parametrize(
    "change, match",
    [
        ({"P_E": 8e5}, r"P_S must be > P_E=800000.0"),
        ({"k": 1.5}, r"k must be in \[1, gamma=1.4\]"),
        ({"F_static": 5.0}, r"F_static must be >= F_coulomb=10.0"),
        ({"rod_diameter": 0.05}, r"rod_diameter must be < bore"),
        ({"b_cr": 1.2}, r"b_cr must be in \(0, 1\)"),
        ({"valve_leak": -0.1}, r"valve_leak must be in \[0, 1\)"),
        ({"pressure_adc_bits": 12.5}, r"pressure_adc_bits must be an integer"),
        ({"V_Pd": 0.0}, r"V_Pd must be > 0 \(got 0.0\)"),
        ({"T_S": math.nan}, r"T_S must be finite"),
        ({"b": "70"}, r"b must be a real number"),
    ],
)
def test_validation_names_field_value_and_expectation(change, match):
    with pytest.raises(ModelError, match=match):
        CylinderParameters(**change)


def test_validation_reports_every_problem_at_once():
    with pytest.raises(ValidationError) as info:
        CylinderParameters(M=-1.0, l=0.0)
    assert len(info.value.problems) == 2
    assert isinstance(info.value, ValueError)


def test_from_bore_is_consistent():
    p = CylinderParameters.from_bore(0.04, 0.016, M=10.0)
    assert p.S_P == pytest.approx(math.pi / 4 * 0.04**2)
    assert p.S_N == pytest.approx(math.pi / 4 * (0.04**2 - 0.016**2))
    assert p.M == 10.0


def test_as_dict_round_trip(params):
    d = params.as_dict()
    assert CylinderParameters(**d) == params
    assert d["M"] == 17.0


def test_symbols_are_plain_and_named():
    syms = CylinderParameters.symbols()
    assert tuple(syms) == SYMBOL_NAMES
    for name, symbol in syms.items():
        assert symbol == sympy.Symbol(name)
        assert symbol.assumptions0 == sympy.Symbol(name).assumptions0


def test_numeric_substitutions(params):
    subs = params.numeric_substitutions()
    assert subs[sympy.Symbol("F_ext")] == pytest.approx(params.F_ext)
    assert subs[sympy.Symbol("S_P")] == params.S_P
    V_P = sympy.Symbol("V_Pd") + sympy.Symbol("S_P") * (sympy.Symbol("l") / 2 + sympy.Rational(1, 10))
    assert float(V_P.subs(subs)) == pytest.approx(params.V_P(0.1))
