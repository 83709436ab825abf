"""The case study's controller compiled from generated C: the same numbers as the Python controller."""

import math
import shutil

import numpy as np
import pytest

from bondgraph.exceptions import CodegenError, ModelError
from inversion.codegen import NonFiniteResult
from pneumatic_case.control.c_controller import CompiledController, controller_to_c, main
from pneumatic_case.control.controller import FlatnessController
from pneumatic_case.bench.scenarios import figure7
from pneumatic_case.cylinder.inversion_study import inverse_model
from pneumatic_case.bench.simulation import metrics, simulate

pytestmark = pytest.mark.skipif(shutil.which("cc") is None,
                                reason="no C compiler 'cc' on the PATH: the generated C cannot be built")


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("c_controller")


@pytest.fixture(scope="module")
def scenario():
    return figure7()


@pytest.fixture(scope="module", params=["paper", "improved"])
def compiled(request, scenario, build_dir):
    return CompiledController(scenario, law=request.param, directory=build_dir)


def random_samples(rng, n, y0=-0.05):
    """A slowly wandering position, desired values near it, pressures near those of the desired stiffness.

    About a fifth of the samples saturate a valve (the velocity estimate sees the wandering).
    """
    y = y0 + np.cumsum(rng.normal(0, 2e-5, n))
    d = {"y": y + rng.normal(0, 1e-4, n), "v": rng.uniform(-0.05, 0.05, n), "a": rng.uniform(-1, 1, n),
         "j": rng.uniform(-20, 20, n), "K": rng.uniform(2000, 3000, n), "dK": rng.uniform(-100, 100, n)}
    zero = np.zeros(n)
    rest = inverse_model().to_numpy()(y, zero, zero, zero, d["K"], zero)  # pressures at rest (7)
    P_P = rest["P_P"] * (1 + rng.normal(0, 0.01, n))
    P_N = rest["P_N"] * (1 + rng.normal(0, 0.01, n))
    for i in range(n):
        yield {k: float(v[i]) for k, v in d.items()}, float(y[i]), float(P_P[i]), float(P_N[i])


def test_step_by_step_equals_the_python_controller(compiled, scenario):
    python = FlatnessController(scenario, law=compiled.law)
    python.reset(-0.05)
    compiled.reset(-0.05)
    saturated = 0
    for d, y, P_P, P_N in random_samples(np.random.default_rng(1), 200):
        u_py, n_py, info_py = python(d, y, P_P, P_N)
        u_c, n_c, info_c = compiled(d, y, P_P, P_N)
        saturated += abs(u_py) >= 10.0 or abs(n_py) >= 10.0
        # both generated from one description, the same statements: measured equal to the last bit
        assert u_c == pytest.approx(u_py, rel=1e-13, abs=1e-15)
        assert n_c == pytest.approx(n_py, rel=1e-13, abs=1e-15)
        assert set(info_c) == set(info_py)
        for key in info_py:
            assert info_c[key] == pytest.approx(info_py[key], rel=1e-13, abs=1e-16), key
    # the samples exercise both the clipped and the unclipped valve inversion (and the anti-windup)
    assert 0 < saturated < 200


def test_compiled_law_equals_the_symbolic_law(scenario, build_dir):
    """An independent route: the C step's flows against the sympy law, evaluated in 40 digits.

    From the C step's own estimates (v_hat, K_hat, a_hat) and the readings, (23) gives w_y, w_K,
    the law (19)-(22) the flows, and (16) inverted by numpy the voltages.
    """
    import mpmath
    import sympy

    from pneumatic_case.control.c_controller import _law_expressions
    from pneumatic_case.control.controller import W_K, W_Y

    ctrl = CompiledController(scenario, law="paper", directory=build_dir)
    g, p, valve = ctrl.gains, ctrl.params, ctrl.python_controller.valve
    exprs, states = _law_expressions(p)
    law = sympy.lambdify(states + [W_Y, W_K], exprs[:2], modules="mpmath")
    ctrl.reset(-0.05)
    with mpmath.workdps(40):
        for d, y, P_P, P_N in random_samples(np.random.default_rng(2), 50):
            u_P, u_N, info = ctrl(d, y, P_P, P_N)
            v, K, a = info["v_hat"], info["K_hat"], info["a_hat"]
            w_K = d["dK"] - g["lambda_K"] * (K - d["K"])
            w_y = d["j"] - g["lambda_y"] * (y - d["y"]) - g["lambda_v"] * (v - d["v"]) - g["lambda_a"] * (a - d["a"])
            q_P, q_N = (float(q) for q in law(*map(mpmath.mpf, (p.M * v, y, P_P, P_N, w_y, w_K))))
            assert info["q_P"] == pytest.approx(q_P, rel=1e-11, abs=1e-15)
            assert info["q_N"] == pytest.approx(q_N, rel=1e-11, abs=1e-15)
            assert u_P == pytest.approx(float(valve.voltage(info["q_P"], P_P)), rel=1e-12, abs=1e-12)
            assert u_N == pytest.approx(float(valve.voltage(info["q_N"], P_N)), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("law, duration", [("paper", 0.5), ("improved", 0.3)])
def test_closed_loop_with_the_compiled_controller(law, duration, scenario, build_dir):
    compiled = CompiledController(scenario, law=law, directory=build_dir)
    run_c = simulate(scenario, controller=compiled, duration=duration)
    run_py = simulate(scenario, controller=law, duration=duration)
    for key in ("u_P", "u_N"):
        np.testing.assert_allclose(run_c[key], run_py[key], rtol=0, atol=1e-9, err_msg=key)
    np.testing.assert_allclose(run_c["y"], run_py["y"], rtol=0, atol=1e-12)
    m_c, m_py = metrics(run_c), metrics(run_py)
    assert set(m_c) == set(m_py)
    for key, value in m_py.items():
        if isinstance(value, list):
            np.testing.assert_allclose(m_c[key], value, rtol=1e-9)
        elif value is not None:
            assert m_c[key] == pytest.approx(value, rel=1e-8), key
        else:
            assert m_c[key] is None


def test_generated_code_uses_the_controllers_constants(scenario):
    python = FlatnessController(scenario, law="improved", gains={"lambda_i": 12345.0})
    module = controller_to_c(python)
    assert "bgi_lambda_i = 12345.0;" in module.module.source
    assert repr(python.valve.u_max) in module.module.source
    paper = controller_to_c(FlatnessController(scenario, law="paper")).module.source
    assert "integral" not in paper and "lambda_i" not in paper


def test_non_finite_output_is_an_error(scenario, build_dir):
    ctrl = CompiledController(scenario, law="paper", directory=build_dir)
    d = {"y": 0.0, "v": 0.0, "a": 0.0, "j": 0.0, "K": 2500.0, "dK": 0.0}
    with pytest.raises(ModelError, match="reset"):
        ctrl(d, 0.0, 3e5, 3e5)
    ctrl.reset(0.0)
    p = ctrl.params
    y_empty = p.l / 2 + p.V_Nd / p.S_N  # chamber N's volume is zero there
    with pytest.raises(NonFiniteResult, match="not finite"):
        ctrl(d, y_empty, 3e5, 3e5)
    assert math.isfinite(ctrl(d, 0.0, 3e5, 3e5)[0])


def test_open_loop_controller_is_refused(scenario):
    with pytest.raises(CodegenError, match="open-loop"):
        controller_to_c(FlatnessController(scenario, feedback=False))
    with pytest.raises(CodegenError, match="prefix"):
        controller_to_c(FlatnessController(scenario), prefix="not valid")


def test_command_writes_the_files_and_compares(tmp_path, capsys):
    status = main(["--out", str(tmp_path / "c"), "--duration", "0.1"])
    out = capsys.readouterr().out
    assert status == 0, out
    assert (tmp_path / "c" / "pneumatic_controller.h").is_file()
    assert (tmp_path / "c" / "pneumatic_controller.c").is_file()
    assert "max |u_C - u_Python|" in out and "| max_position_error_m |" in out
    assert main(["--out", str(tmp_path / "c"), "--duration", "-1"]) == 2


@pytest.mark.parametrize("spike", [9.5e5, 0.3e5])
def test_a_pressure_spike_does_not_flip_the_compiled_command(spike, compiled, scenario):
    """A reading far outside the fitted range: C and Python (both routes) keep the sign of q - phi at the range's edge."""
    python = FlatnessController(scenario, law=compiled.law)
    one_step = FlatnessController(scenario, law=compiled.law, route="voltages")
    valve = python.valve
    d = {"y": -0.05, "v": 0.02, "a": 0.0, "j": 0.0, "K": 2500.0, "dK": 0.0}
    for ctrl in (compiled, python, one_step):
        ctrl.reset(-0.05)
    for _ in range(3):  # a spike on chamber P, then on chamber N
        for readings in ((spike, 2.7e5), (2.4e5, spike)):
            outputs = [ctrl(d, -0.05, *readings) for ctrl in (compiled, python, one_step)]
            (u_c, n_c, info), (u_py, n_py, _), (u_1, n_1, _) = outputs
            assert (u_c, n_c) == pytest.approx((u_py, n_py), rel=1e-10, abs=1e-12)
            for u, q, P in ((u_c, info["q_P"], readings[0]), (n_c, info["q_N"], readings[1])):
                edge = valve.clamped_pressure(P)
                excess = q - float(valve.phi(edge))
                assert u == 0.0 or math.copysign(1.0, u) == math.copysign(1.0, excess)
                assert u == pytest.approx(float(valve.voltage(q, edge)), rel=1e-12, abs=1e-12)
            # the one-step route decouples in the voltages with the same guarded phi, psi
            assert (u_1, n_1) == pytest.approx((u_py, n_py), rel=1e-7, abs=1e-9)
