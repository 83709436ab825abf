"""The case study with its external force and supply pressure as known inputs.

``control_model(known_inputs=...)`` makes ``F_ext`` (and, with the valve
model, ``P_S``) signals of the model instead of constants: the inverse then
takes their trajectories.  Held at the constants of today's model, that
inverse must be today's inverse, result by result.
"""

import numpy as np
import pytest
import sympy

import inversion
from bondgraph.elements import t
from pneumatic_case.cylinder.models import control_model, stiffness_expression, thermal_model
from pneumatic_case.cylinder.parameters import CylinderParameters


def case_inverse(servo, known_inputs=()):
    bg = control_model(servo=servo, known_inputs=known_inputs)
    inputs = ["q_P", "q_N"] if servo == "flow" else ["u_P", "u_N"]
    inv = inversion.invert(bg, inputs, ["y", "pressure_N"])
    return inv.with_output("pressure_N", stiffness_expression(), "K")


def held_at(inv, constants):
    """*inv*'s expressions with each known input d(t) the constant and its derivatives 0."""
    def hold(expr):
        derivs = {d: 0 for d in expr.atoms(sympy.Derivative) if d.expr in
                  {inv.known_inputs[n] for n in constants}}
        return expr.xreplace(derivs).xreplace({inv.known_inputs[n]: v for n, v in constants.items()})

    return {label: hold(e) for label, e in inv.expressions().items()}, \
        {str(z): hold(r) for z, r in inv.zero_dynamics.items()}


def numeric(expr, inv, point):
    """*expr* at *point* (output derivatives), parameters at the model's values, servo laws concrete."""
    x = sympy.Symbol("x")
    for side in ("P", "N"):  # any smooth functions: both inverses are compared at the same ones
        expr = expr.replace(sympy.Function(f"phi_{side}"), sympy.Lambda(x, 1e-3 * x / (1 + x * x)))
        expr = expr.replace(sympy.Function(f"psi_{side}"), sympy.Lambda(x, 2e-4 + 1e-5 * x))
    values = {sympy.Symbol(str(k)): v for k, v in inv.parameter_values().items()}
    return float(expr.xreplace(point).xreplace(values).evalf())


@pytest.mark.parametrize("servo, known", [("flow", ("F_ext",)), ("valve", ("F_ext", "P_S"))])
def test_the_inverse_with_known_inputs_is_todays_inverse_at_the_constants(servo, known):
    today = case_inverse(servo)
    with_known = case_inverse(servo, known)
    p = CylinderParameters()
    constants = {name: float(getattr(p, name)) for name in known}
    assert set(with_known.known_inputs) == set(known)
    assert "F_ext" in today.graph.parameters and "F_ext" not in with_known.graph.parameters
    # the force enters through the load's balance: the inverse needs its rate too
    assert with_known.known_input_orders["F_ext"] == 1
    # one representation: no known input is ever a plain symbol
    for expr in list(with_known.expressions().values()) + list(with_known.zero_dynamics.values()):
        assert not expr.free_symbols & {sympy.Symbol(n) for n in known}
    exprs, rates = held_at(with_known, constants)
    assert set(exprs) == set(today.expressions()) and not rates and not today.zero_dynamics
    rng = np.random.default_rng(15)
    for _ in range(3):
        point = {}
        for name, order in today.orders.items():
            f = today.output_functions[name]
            scale = 0.05 if name == "y" else 3e5
            for k in range(order, -1, -1):
                point[f.diff(t, k) if k else f] = float(rng.uniform(-1, 1)) * scale
        for label, expr in today.expressions().items():
            want = numeric(expr, today, point)
            got = numeric(exprs[label], with_known, point)
            assert got == pytest.approx(want, rel=1e-9, abs=1e-12 * max(1.0, abs(want))), label


def test_known_inputs_of_the_case_study_are_checked():
    with pytest.raises(ValueError, match="P_S is a signal of the model only with servo='valve'"):
        control_model(known_inputs=("P_S",))
    with pytest.raises(ValueError, match="known_inputs must be a collection"):
        control_model(known_inputs="F_ext")
    assert control_model(servo="valve", known_inputs=("P_S",)).input_names() == ["P_S", "u_P", "u_N"]


def test_the_thermal_model_takes_the_external_force_as_a_known_input():
    bg = thermal_model(enthalpy="supply", known_inputs=("F_ext",))
    assert "F_ext" in bg.input_names() and "F_ext" not in bg.parameters
    with pytest.raises(ValueError, match="P_S is a signal of the model only with servo='valve'"):
        thermal_model(known_inputs=("P_S",))
    report = inversion.analyze(bg, ["q_P", "q_N"], ["y", "pressure_N"], lie=False, derive_inverse=False)
    assert report.known_inputs == ["F_ext"]
