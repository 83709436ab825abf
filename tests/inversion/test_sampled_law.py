"""inversion.sampled_law: one description, generated Python = generated C = exact substitution."""

import math
import shutil

import numpy as np
import pytest
import sympy

from bondgraph.exceptions import CodegenError, ModelError
from inversion.codegen import NonFiniteResult
from inversion.sampled_law import CompiledStep, InputStruct, SampledLaw, sampled_law_to_c, sampled_law_to_python

needs_cc = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler 'cc' on the PATH")

#: Names that are C keywords, math.h functions and macros, generated names and Python builtins.
HOSTILE = ["int", "double", "fabs", "y0", "NAN", "state", "out", "bgi_t0", "_t0", "step", "abs", "init", "errno",
           "return", "min", "x */ y"]


def hostile_law():
    """A PI controller with anti-windup, a filter state, a clamp and a branch: every symbol named badly."""
    s = {name: sympy.Symbol(name) for name in HOSTILE}
    ref, meas, y_init = sympy.Symbol("double"), s["int"], s["y0"]
    gain, integral_gain, limit, ts = s["fabs"], s["NAN"], s["state"], s["errno"]
    integral, previous, saturated = s["out"], s["bgi_t0"], s["_t0"]
    error, raw, u = s["step"], s["abs"], s["init"]
    return SampledLaw("pi */ controller \u00e9", inputs=[InputStruct("return", [("int", ref)]), meas],
                      parameters={gain: 2.0, integral_gain: -0.5, limit: 1.5, ts: 0.01},
                      states=[("*/ integral", integral, 0), ("previous", previous, y_init), ("int", saturated, 0)],
                      init_inputs=[y_init],
                      assignments=[(error, ref - meas),
                                   (s["min"], sympy.Piecewise((integral + ts * error, sympy.Eq(saturated, 0)),
                                                              (integral, True))),
                                   (raw, gain * error + integral_gain * s["min"] + sympy.tanh(meas - previous)),
                                   (u, sympy.Piecewise((-limit, raw < -limit), (limit, raw > limit), (raw, True)))],
                      updates={integral: s["min"], previous: meas,
                               saturated: sympy.Piecewise((1, abs(u) >= limit), (0, True))},
                      outputs=[("u", u), ("u */ raw", raw), ("int", sympy.Max(raw, 0) + sympy.sqrt(meas * meas + 1))])


def _inputs(rng):
    return float(rng.normal(0, 1.5)), float(rng.normal(0, 0.5))


def test_python_step_equals_exact_substitution():
    law = hostile_law()
    step = sampled_law_to_python(law)
    step.reset(0.25)
    state = law.initial_state({sympy.Symbol("y0"): 0.25})
    assert step.state == tuple(state.values())
    rng = np.random.default_rng(0)
    clipped = 0
    for _ in range(40):
        inputs = _inputs(rng)
        out = step.step(*inputs)
        state, expected = law.reference_step(state, dict(zip(law.input_symbols, inputs)))
        assert out == pytest.approx(tuple(expected.values()), rel=1e-14, abs=1e-15)
        assert step.state == pytest.approx(tuple(state.values()), rel=1e-14, abs=1e-15)
        clipped += abs(out[0]) == 1.5
    assert 0 < clipped < 40  # both branches of the clamp and of the anti-windup


@needs_cc
def test_c_step_equals_python_step_with_hostile_names(tmp_path):
    law = hostile_law()
    module = sampled_law_to_c(law)
    for text in (module.module.header, module.module.source):
        assert "\u00e9" not in text and "x */ y" not in text
    compiled = CompiledStep(module, tmp_path)  # strict flags: -std=c99 -Wall -Wextra -Werror -pedantic
    python = sampled_law_to_python(law)
    compiled.reset(0.25)
    python.reset(0.25)
    rng = np.random.default_rng(1)
    for _ in range(60):
        inputs = _inputs(rng)
        assert compiled.step(*inputs) == python.step(*inputs)  # the same statements: the same doubles
        assert compiled.state == python.state


@needs_cc
def test_non_finite_outputs_are_reported_by_both(tmp_path):
    x, r = sympy.symbols("x r")
    law = SampledLaw("log", inputs=[x], parameters={}, states=[], assignments=[(r, sympy.log(x))], updates={},
                     outputs=[("ok", x), ("log", r)])
    c, py = CompiledStep(sampled_law_to_c(law), tmp_path), sampled_law_to_python(law)
    c.reset(), py.reset()
    assert c.step(math.e) == py.step(math.e) == pytest.approx((math.e, 1.0))
    for step in (c, py):
        with pytest.raises(NonFiniteResult, match="log|not finite"):
            step.step(-1.0)


def test_bad_descriptions_are_named():
    x, y, z = sympy.symbols("x y z")
    with pytest.raises(ModelError, match="uses y"):
        SampledLaw("a", inputs=[x], parameters={}, states=[], assignments=[(z, x + y)], updates={},
                   outputs=[("z", z)])
    with pytest.raises(ModelError, match="not a state"):
        SampledLaw("b", inputs=[x], parameters={}, states=[], assignments=[], updates={y: x}, outputs=[])
    with pytest.raises(ModelError, match="both an input and a parameter"):
        SampledLaw("c", inputs=[x], parameters={x: 1.0}, states=[], assignments=[], updates={}, outputs=[])
    with pytest.raises(ModelError, match="finite"):
        SampledLaw("d", inputs=[x], parameters={y: float("nan")}, states=[], assignments=[], updates={},
                   outputs=[])
    with pytest.raises(ModelError, match="two different symbols"):
        SampledLaw("e", inputs=[x, sympy.Symbol("x", positive=True)], parameters={}, states=[], assignments=[],
                   updates={}, outputs=[])
    with pytest.raises(ModelError, match="undefined function"):
        SampledLaw("f", inputs=[x], parameters={}, states=[], assignments=[(y, sympy.Function("phi")(x))],
                   updates={}, outputs=[("y", y)])
    with pytest.raises(ModelError, match="same label"):
        SampledLaw("g", inputs=[x], parameters={}, states=[], assignments=[], updates={},
                   outputs=[("o", x), ("o", x)])
    with pytest.raises(CodegenError, match="prefix"):
        sampled_law_to_c(SampledLaw("h", inputs=[x], parameters={}, states=[], assignments=[], updates={},
                                    outputs=[("x", x)]), prefix="math")
    step = sampled_law_to_python(SampledLaw("i", inputs=[x], parameters={}, states=[], assignments=[],
                                            updates={}, outputs=[("x", x)]))
    with pytest.raises(ModelError, match="reset"):
        step.step(1.0)
