"""Numerical guards: no silent NaN from generated code, no under-differentiable trajectory.

See ``docs/numerical_guards.md``.  The case study's inverse model (inputs
``q_P``, ``q_N`` from the position ``y`` and the stiffness ``K``) divides by
the chamber volumes ``V_P = V_Pd + S_P (l/2 + y)`` and
``V_N = V_Nd + S_N (l/2 - y)``; at a position where one is zero the inverse
has no value.  The parameters are overridden with binary-exact values
(``S_P = 0.5``, ``V_Pd = 0.125``, ``l = 0.5``: ``V_P = 0`` at ``y = -0.5``
exactly) so that the volume is exactly zero whatever order the generated
code adds its terms in.
"""

import importlib.util
import warnings

import numpy as np
import pytest
import sympy

from bondgraph.exceptions import BondGraphError, CodegenError, TrajectoryError
from inversion.codegen import NonFiniteResult, compile_function
from inversion.trajectories import constant, piecewise, polynomial_segment, rest_to_rest
from pneumatic_case.cylinder.inversion_study import inverse_model

#: Binary-exact parameters: V_P = 0.125 + 0.5 (0.25 + y) is zero at y = -0.5.
EXACT = {"S_P": 0.5, "V_Pd": 0.125, "l": 0.5, "S_N": 0.25, "V_Nd": 0.0625}
Y_VP_ZERO = -0.5      # V_Pd + S_P (l/2 + y) = 0
Y_VN_ZERO = 0.5       # V_Nd + S_N (l/2 - y) = 0.0625 + 0.25 (0.25 - 0.5) = 0
#: A regular sample: (y, y', y'', y''', K, K').
REGULAR = (0.0, 0.1, 0.0, 0.0, 1000.0, 0.0)


@pytest.fixture(scope="module")
def inverse():
    return inverse_model()


@pytest.fixture(scope="module")
def generated(inverse):
    return inverse.to_numpy(parameters=EXACT)


def quiet(func, *args, **kwargs):
    """Call func with numpy's divide/invalid warnings silenced."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return func(*args, **kwargs)


def test_exact_parameters_put_a_chamber_volume_at_zero():
    y = Y_VP_ZERO
    assert EXACT["V_Pd"] + EXACT["S_P"] * (EXACT["l"] / 2 + y) == 0.0
    assert EXACT["V_Nd"] + EXACT["S_N"] * (EXACT["l"] / 2 - Y_VN_ZERO) == 0.0


def test_generated_inverse_is_finite_inside_the_domain(generated):
    assert generated.arguments == ["y", "y_d1", "y_d2", "y_d3", "K", "K_d1"]
    values = generated(*REGULAR)
    assert all(np.isfinite(v).all() for v in values.values())


@pytest.mark.parametrize("y", [Y_VP_ZERO, Y_VN_ZERO], ids=["V_P = 0", "V_N = 0"])
def test_generated_inverse_raises_at_a_zero_chamber_volume(generated, y):
    with pytest.raises(NonFiniteResult, match="not finite at sample 0"):
        quiet(generated, y, *REGULAR[1:])


def test_nonfinite_result_is_a_codegen_error_and_a_floating_point_error():
    assert issubclass(NonFiniteResult, CodegenError)
    assert issubclass(NonFiniteResult, BondGraphError)
    assert issubclass(NonFiniteResult, FloatingPointError)


def test_the_first_bad_sample_of_an_array_is_named(generated):
    y = np.array([0.0, 0.05, Y_VP_ZERO, Y_VP_ZERO, 0.1])
    with pytest.raises(NonFiniteResult, match=r"result 'q_P' is not finite at sample 2"):
        quiet(generated, y, *REGULAR[1:])


def test_a_bad_sample_in_a_large_blocked_batch_is_caught(generated):
    y = np.zeros(40_000)
    y[33_333] = Y_VP_ZERO  # in the third block of 16384 samples
    with pytest.raises(NonFiniteResult, match="sample 33333"):
        quiet(generated, y, *REGULAR[1:])


def test_check_finite_false_returns_the_nan(inverse):
    unchecked = inverse.to_numpy(parameters=EXACT, check_finite=False)
    values = quiet(unchecked, Y_VP_ZERO, *REGULAR[1:])
    assert not np.isfinite(values["q_P"]).all()


def test_free_parameters_are_checked_too(inverse):
    free = inverse.to_numpy(bind_parameters=False)
    names = free.arguments[6:]
    defaults = {**inverse.graph.parameters, **EXACT}
    params = [defaults[n] for n in names]
    assert np.isfinite(free(*REGULAR, *params)["q_P"]).all()
    with pytest.raises(NonFiniteResult):
        quiet(free, Y_VP_ZERO, *REGULAR[1:], *params)


def test_standalone_module_raises_floating_point_error(inverse, tmp_path):
    path = tmp_path / "cylinder_inverse.py"
    inverse.to_source(path, parameters=EXACT)
    spec = importlib.util.spec_from_file_location("cylinder_inverse", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    func = getattr(module, f"inverse_{inverse.graph.name}")
    assert np.isfinite(func(*REGULAR)["q_N"]).all()
    with pytest.raises(FloatingPointError, match="not finite"):
        quiet(func, Y_VP_ZERO, *REGULAR[1:])


@pytest.mark.parametrize("expr, value", [
    ("1/x", 0.0), ("log(x)", 0.0), ("sqrt(x)", -1.0), ("x*log(x)", 0.0), ("exp(x)", 1e4),
])
def test_compile_function_guards_every_kind_of_non_finite(expr, value):
    x = sympy.Symbol("x")
    f = compile_function({"r": sympy.sympify(expr, locals={"x": x})}, [x])
    assert np.isfinite(f(np.array([0.5]))["r"]).all()
    with pytest.raises(NonFiniteResult, match="'r'"):
        quiet(f, np.array([0.5, value]))


# ------------------------------------------------------------------ trajectories


def test_a_c1_move_is_rejected_by_the_case_study_inverse(inverse):
    assert inverse.orders["y"] == 3
    time = np.linspace(0.0, 1.0, 11)
    move = rest_to_rest(0.0, 1.0, -0.1, 0.1, smoothness=1)
    with pytest.raises(TrajectoryError, match="only C\\^1"):
        inverse.evaluate({"y": move, "K": constant(1000.0)}, time)


def test_a_c2_move_is_rejected_and_c3_is_named(inverse):
    time = np.linspace(0.0, 1.0, 11)
    move = rest_to_rest(0.0, 1.0, -0.1, 0.1, smoothness=2)
    with pytest.raises(TrajectoryError, match="C\\^3 is required"):
        inverse.evaluate({"y": move, "K": constant(1000.0)}, time)


def test_the_rejection_names_the_order_the_model_needs(inverse):
    time = np.linspace(0.0, 1.0, 11)
    move = rest_to_rest(0.0, 1.0, -0.1, 0.1, smoothness=1)
    with pytest.raises(TrajectoryError, match="C\\^3 is required"):
        inverse.evaluate({"y": move, "K": constant(1000.0)}, time)


def test_a_kinked_stiffness_is_rejected(inverse):
    time = np.linspace(0.0, 2.0, 21)
    ramp_up = polynomial_segment(0.0, 1.0, [800.0, 200.0])      # K' = 200 on (0, 1)
    hold = constant(1000.0)
    kinked = piecewise([(0.0, 1.0, ramp_up), (1.0, 2.0, hold)])  # K' jumps at t = 1
    with pytest.raises(TrajectoryError):
        inverse.evaluate({"y": rest_to_rest(0.0, 2.0, -0.1, 0.1, smoothness=3), "K": kinked}, time)


def test_smooth_enough_trajectories_evaluate_to_finite_values(inverse):
    time = np.linspace(0.0, 1.0, 51)
    ev = inverse.evaluate({"y": rest_to_rest(0.0, 1.0, -0.1, 0.1, smoothness=3),
                           "K": constant(1000.0)}, time)
    for name in ("q_P", "q_N", "P_P", "P_N"):
        assert np.isfinite(ev[name]).all()


def test_a_missing_trajectory_is_a_trajectory_error(inverse):
    with pytest.raises(TrajectoryError, match="K"):
        inverse.evaluate({"y": constant(0.0)}, np.linspace(0.0, 1.0, 3))


def test_evaluate_outside_the_domain_does_not_return_nan(inverse):
    time = np.linspace(0.0, 1.0, 5)
    with pytest.raises(BondGraphError):
        quiet(inverse.evaluate, {"y": constant(Y_VP_ZERO), "K": constant(1000.0)}, time, parameters=EXACT)
