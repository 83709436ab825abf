"""The whole controller generated from one description: Python step = C step, closed loop C = Python.

Every part of the step (filter, estimates, friction feedforward, feedback (23), integrators with
conditional integration, valve inversion or the law in the voltages, clipping) comes from
``pneumatic_case.control.law_description.controller_law``; here the two generated programs are
compared with each other at random states and inputs, and the generated Python with a hand-written
step (the glue the controller had before it was generated: an independent route).
"""

import math
import shutil

import numpy as np
import pytest

from bondgraph.exceptions import CodegenError
from pneumatic_case.bench.scenarios import figure7
from pneumatic_case.bench.simulation import simulate
from pneumatic_case.control.c_controller import CompiledController, controller_to_c
from pneumatic_case.control.controller import FlatnessController
from pneumatic_case.cylinder.parameters import CylinderParameters

from .test_c_controller import random_samples

pytestmark = pytest.mark.skipif(shutil.which("cc") is None,
                                reason="no C compiler 'cc' on the PATH: the generated C cannot be built")

SEAL = CylinderParameters(F_coulomb=25.0, F_static=40.0)
#: Both laws on both routes, each friction compensation with both laws.
CASES = [("paper", "flows", False), ("paper", "voltages", "smooth"), ("paper", "flows", True),
         ("improved", "flows", "smooth"), ("improved", "voltages", True), ("improved", "voltages", False)]


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("generated_controller")


def _random_state(rng, ctrl, y):
    """Filter states off rest, integrals of either sign, the saturation flag set or not."""
    rest = {sym.name: value for sym, value in ctrl.step_law.parameters.items()}
    values = []
    for label, _, _ in ctrl.step_law.states:
        if label.startswith("filter_"):  # the rest state at y, off by up to a few cm/s of velocity
            values.append(rest[f"filter_rest{label[7:]}"] * y + float(rng.normal(0.0, 0.02)))
        elif label == "integral_y":
            values.append(float(rng.normal(0.0, 1e-4)))
        elif label == "integral_K":
            values.append(float(rng.normal(0.0, 20.0)))
        else:
            values.append(float(rng.integers(0, 2)))
    return tuple(values)


@pytest.mark.parametrize("law, route, friction", CASES)
def test_generated_python_step_equals_generated_c_step(law, route, friction, build_dir):
    params = SEAL if friction == "smooth" else None
    compiled = CompiledController(figure7(), params, law=law, route=route, friction_compensation=friction,
                                  directory=build_dir)
    python = compiled.python_controller.generated
    rng = np.random.default_rng(3)
    saturated = 0
    worst = 0.0
    for d, y, P_P, P_N in random_samples(rng, 60):
        state = _random_state(rng, compiled.python_controller, y)
        python.state = state
        compiled.step.state = state
        inputs = (d["y"], d["v"], d["a"], d["j"], d["K"], d["dK"], y, P_P, P_N)
        out_py, out_c = python.step(*inputs), compiled.step.step(*inputs)
        saturated += max(abs(out_py[0]), abs(out_py[1])) >= 10.0
        # the same statements printed twice: the same doubles, up to the C library's last bit
        for a, b in zip(out_py + python.state, out_c + compiled.step.state):
            assert a == pytest.approx(b, rel=1e-13, abs=1e-15)
            worst = max(worst, abs(a - b) / max(abs(a), 1e-300))
    assert 0 < saturated < 60  # both the clipped and the unclipped commands
    assert worst < 1e-13


@pytest.mark.parametrize("route, friction", [("flows", "smooth"), ("voltages", "smooth"), ("voltages", True)])
def test_closed_loop_c_equals_python_on_both_routes(route, friction, build_dir):
    scenario = figure7()
    params = SEAL if friction == "smooth" else None
    options = {"law": "improved", "route": route, "friction_compensation": friction}
    compiled = CompiledController(scenario, params, directory=build_dir, **options)
    run_c = simulate(scenario, params=params, controller=compiled, duration=0.2)
    run_py = simulate(scenario, params=params, controller=FlatnessController(scenario, params, **options),
                      duration=0.2)
    assert np.max(np.abs(run_py["u_P"])) > 0.5
    for key in ("u_P", "u_N"):
        np.testing.assert_allclose(run_c[key], run_py[key], rtol=0, atol=1e-9, err_msg=key)


def test_smooth_friction_is_exported():
    """The old refusal is gone: the smooth feedforward's tanh terms are in the C."""
    controller = FlatnessController(figure7(), SEAL, law="improved", friction_compensation="smooth")
    source = controller_to_c(controller).module.source
    assert "tanh(" in source and "F_hat" in source


def _hand_written_step(ctrl, y0):
    """The controller's step written out by hand (as it was before it was generated), flows route.

    Shares no code with the generators: the law's pieces compiled by inversion.codegen, the filter,
    the feedback, the integrators, the friction feedforward and the valve inversion in plain Python.
    """
    import scipy.signal

    from inversion.codegen import compile_scalar_function
    from pneumatic_case.control.c_controller import _law_expressions
    from pneumatic_case.control.controller import W_K, W_Y, _smooth_friction_function

    p, g, valve = ctrl.params, ctrl.gains, ctrl.valve
    exprs, states = _law_expressions(p)
    law = compile_scalar_function(exprs, states + [W_Y, W_K])
    smooth = _smooth_friction_function(p, ctrl.friction_smoothing) if ctrl.friction_compensation == "smooth" else None
    b, a = list(ctrl.velocity.b), list(ctrl.velocity.a)
    memory = {"z": list(scipy.signal.lfilter_zi(b, a) * y0), "iy": 0.0, "iK": 0.0, "sat": False}

    def step(d, y, P_P, P_N):
        z = memory["z"]
        v = b[0] * y + z[0]
        memory["z"] = [b[i + 1] * y - a[i + 1] * v + (z[i + 1] if i + 1 < len(z) else 0.0) for i in range(len(z))]
        x = {"p_M": p.M * v, "y": y, "P_P": P_P, "P_N": P_N}
        args = [x[s.name] for s in states]
        _, _, K, acc = law(*args, 0.0, 0.0)
        if smooth is not None:
            F, dF = smooth(d["v"], d["a"])
        elif ctrl.friction_compensation:
            th = math.tanh(d["v"] / p.v_stribeck)
            F, dF = p.F_coulomb * th, p.F_coulomb * (1 - th * th) / p.v_stribeck * d["a"]
        else:
            F = dF = 0.0
        acc -= F / p.M
        w_K = d["dK"] - g["lambda_K"] * (K - d["K"])
        w_y = (d["j"] + dF / p.M - g["lambda_y"] * (y - d["y"]) - g["lambda_v"] * (v - d["v"])
               - g["lambda_a"] * (acc - d["a"]))
        if ctrl.law == "improved":
            if not memory["sat"]:
                memory["iy"] += p.Ts * (y - d["y"])
                memory["iK"] += p.Ts * (K - d["K"])
            w_y -= g["lambda_i"] * memory["iy"]
            w_K -= g["lambda_Ki"] * memory["iK"]
        q_P, q_N, _, _ = law(*args, w_y, w_K)
        u = [float(valve.voltage(q, P)) for q, P in ((q_P, P_P), (q_N, P_N))]  # numpy inverse of (16)
        memory["sat"] = max(abs(u[0]), abs(u[1])) >= valve.u_max
        return u[0], u[1], {"q_P": q_P, "q_N": q_N, "K_hat": K, "v_hat": v, "a_hat": acc}

    return step


@pytest.mark.parametrize("law, friction", [("improved", True), ("improved", "smooth"), ("paper", False)])
def test_generated_step_equals_a_hand_written_step(law, friction):
    params = SEAL if friction == "smooth" else CylinderParameters()
    ctrl = FlatnessController(figure7(), params, law=law, friction_compensation=friction)
    hand = _hand_written_step(ctrl, -0.05)
    ctrl.reset(-0.05)
    saturated = 0
    for d, y, P_P, P_N in random_samples(np.random.default_rng(5), 120):
        u, n, info = ctrl(d, y, P_P, P_N)
        u_h, n_h, info_h = hand(d, y, P_P, P_N)
        saturated += max(abs(u), abs(n)) >= 10.0
        assert (u, n) == pytest.approx((u_h, n_h), rel=1e-12, abs=1e-12)
        for key, value in info_h.items():
            assert info[key] == pytest.approx(value, rel=1e-10, abs=1e-13), key
    assert 0 < saturated < 120


@pytest.fixture(scope="module")
def paper_controller():
    return FlatnessController(figure7(), law="paper")


@pytest.mark.parametrize("prefix", ["math", "not valid", "x" * 40, "bgi_\u00e9", "stdio"])
def test_bad_prefixes_are_refused(prefix, paper_controller):
    with pytest.raises(CodegenError, match="prefix"):
        controller_to_c(paper_controller, prefix=prefix)


def test_a_c_keyword_as_prefix_builds_and_steps_as_the_python(build_dir):
    from inversion.sampled_law import CompiledStep

    ctrl = FlatnessController(figure7(), law="improved", route="voltages")
    module = controller_to_c(ctrl, prefix="int")
    assert module.names["step"] != "int" and module.module.stem.startswith("int")
    compiled = CompiledStep(module.generated, build_dir)
    compiled.reset(-0.05)
    ctrl.reset(-0.05)
    for d, y, P_P, P_N in random_samples(np.random.default_rng(8), 20):
        u, n, _ = ctrl(d, y, P_P, P_N)
        out = compiled.step(d["y"], d["v"], d["a"], d["j"], d["K"], d["dK"], y, P_P, P_N)
        assert out[:2] == pytest.approx((u, n), rel=1e-13, abs=1e-15)
