"""Tests of pneumatic_case.bench.friction."""

import numpy as np
import pytest

from bondgraph.exceptions import ModelError
from pneumatic_case.bench.friction import (
    friction_with_stiction,
    stribeck_curve,
    stribeck_friction,
    stribeck_friction_derivative,
)
from pneumatic_case.cylinder.parameters import CylinderParameters

PARAMS = CylinderParameters()
V = np.linspace(-0.5, 0.5, 201)


@pytest.mark.parametrize("v_eps", [0.0, 1e-4, 1e-3])
def test_friction_is_odd(v_eps):
    np.testing.assert_allclose(stribeck_friction(-V, PARAMS, v_eps), -stribeck_friction(V, PARAMS, v_eps))


def test_curve_is_even_and_bounded():
    np.testing.assert_allclose(stribeck_curve(-V, PARAMS), stribeck_curve(V, PARAMS))
    values = stribeck_curve(V, PARAMS)
    assert np.all((values >= PARAMS.F_coulomb - 1e-12) & (values <= PARAMS.F_static + 1e-12))


def test_static_level_near_zero_speed():
    # well above v_eps, well below v_stribeck
    assert stribeck_friction(1e-3, PARAMS) == pytest.approx(PARAMS.F_static, rel=0.01)
    assert stribeck_friction(-1e-3, PARAMS) == pytest.approx(-PARAMS.F_static, rel=0.01)


def test_coulomb_level_at_high_speed():
    assert stribeck_friction(0.2, PARAMS) == pytest.approx(PARAMS.F_coulomb, rel=1e-9)
    assert stribeck_friction(-0.2, PARAMS) == pytest.approx(-PARAMS.F_coulomb, rel=1e-9)


def test_smooth_version_is_zero_at_rest_and_continuous():
    assert stribeck_friction(0.0, PARAMS) == 0.0
    v = np.linspace(-1e-3, 1e-3, 2001)
    steepest = PARAMS.F_static / 1e-4  # slope at v = 0 for the default v_eps
    assert np.max(np.abs(np.diff(stribeck_friction(v, PARAMS)))) <= 1.0001 * steepest * (v[1] - v[0])


def test_viscous_part_is_not_included():
    assert stribeck_friction(10.0, PARAMS) == pytest.approx(PARAMS.F_coulomb)


def test_derivative_matches_finite_differences():
    v = np.array([-0.05, -0.01, -2e-4, 0.0, 3e-4, 0.005, 0.02])
    h = 1e-8
    numeric = (stribeck_friction(v + h, PARAMS) - stribeck_friction(v - h, PARAMS)) / (2 * h)
    np.testing.assert_allclose(stribeck_friction_derivative(v, PARAMS), numeric, rtol=1e-5, atol=1e-3)


def test_stiction_holds_the_load_below_the_static_limit():
    applied = np.linspace(-14.9, 14.9, 31)
    friction = friction_with_stiction(0.0, applied, PARAMS)
    np.testing.assert_allclose(applied - friction, 0.0)


def test_stiction_breaks_away_above_the_static_limit():
    friction = friction_with_stiction(0.0, [20.0, -30.0], PARAMS)
    assert friction.tolist() == [PARAMS.F_static, -PARAMS.F_static]


def test_sliding_follows_the_stribeck_curve():
    v = np.array([-0.1, 0.002, 0.3])
    np.testing.assert_allclose(friction_with_stiction(v, 1000.0, PARAMS), stribeck_curve(v, PARAMS) * np.sign(v))


def test_stiction_band_uses_v_eps():
    assert friction_with_stiction(5e-5, 3.0, PARAMS, v_eps=1e-4) == 3.0
    assert friction_with_stiction(5e-5, 3.0, PARAMS, v_eps=1e-5) == pytest.approx(PARAMS.F_static, rel=1e-3)


def test_bad_v_eps():
    with pytest.raises(ModelError, match="v_eps must be > 0"):
        friction_with_stiction(0.0, 0.0, PARAMS, v_eps=0.0)
    with pytest.raises(ModelError, match="v_eps must be >= 0"):
        stribeck_friction(0.0, PARAMS, v_eps=-1.0)
