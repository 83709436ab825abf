"""Inversion to the actuator's own signal: modulated resistors, transformers, gyrators.

Each example of ``examples/`` with a modulated element is inverted to its
signal and checked three ways: against the inverse derived by hand (written
here, not by the toolkit), by a round trip through the forward state
equations (output derivatives by Lie differentiation at random states and
signals, fed back to the inverse), and by the Lie relative degree.
"""

import pathlib

import numpy as np
import pytest
import sympy

import inversion
from bondgraph import BondGraph, Df, I, MR, OneJunction, R, Se, state_equations, t
from bondgraph.exceptions import InversionError, LawInversionError
from bondgraph.io import load, loads, save

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"


def symbols(names):
    return {n: sympy.Symbol(n) for n in names.split()}


def hand_tanks(inv):
    s = symbols("A1 A2 a R2 q_tank1")
    h2 = inv.output_functions["h2"]
    h1 = s["q_tank1"] / s["A1"]
    return (s["A2"] * h2.diff(t) + h2 / s["R2"]) / (s["a"] * sympy.sqrt(h1 - h2))


def hand_lever(inv):
    s = symbols("F0 L m b")
    v = inv.output_functions["v"]
    return s["F0"] / (s["L"] * (s["m"] * v.diff(t) + s["b"] * v))


def hand_motor(inv):
    s = symbols("Jr br k La p_La")
    w = inv.output_functions["w"]
    i_a = s["p_La"] / s["La"]
    return (s["Jr"] * w.diff(t) + s["br"] * w) / (s["k"] * i_a)


CASES = [
    ("tanks_valve", "u", "h2", hand_tanks, 1),
    ("lever_mass", "u", "v", hand_lever, 1),
    ("dc_motor_field", "i_f", "w", hand_motor, 1),
]


@pytest.mark.parametrize("name, signal, output, hand, order", CASES)
def test_inverse_to_the_signal_equals_the_hand_derivation(name, signal, output, hand, order):
    bg = load(EXAMPLES / f"{name}.toml")
    inv = inversion.invert(bg, inputs=[signal], outputs=[output])
    assert sympy.simplify(inv.inputs[signal] - hand(inv)) == 0
    assert inv.orders[output] == order


@pytest.mark.parametrize("name, signal, output, hand, order", CASES)
def test_path_order_equals_the_lie_relative_degree(name, signal, output, hand, order):
    bg = load(EXAMPLES / f"{name}.toml")
    report = inversion.analyze(bg, inputs=[signal], outputs=[output])
    assert report.invertible
    assert report.lie is not None
    assert report.lie.relative_degrees == [report.orders[output]] == [order]
    assert signal in report.inverse.conditions
    assert "modulated" in report.actuators[signal]


@pytest.mark.parametrize("name, signal, output, hand, order", CASES)
def test_round_trip_through_the_forward_model(name, signal, output, hand, order):
    bg = load(EXAMPLES / f"{name}.toml")
    inv = inversion.invert(bg, inputs=[signal], outputs=[output])
    eqs = state_equations(bg)
    params = bg.numeric_parameters()
    rhs = [e.xreplace(params) for e in eqs.rhs]
    h = eqs.outputs[output].xreplace(params)
    u = sympy.Symbol(signal)
    rng = np.random.default_rng(7)
    y = inv.output_functions[output]
    for _ in range(5):
        point = {x: sympy.Float(rng.uniform(0.5, 2.0)) for x in eqs.states}
        point[u] = sympy.Float(rng.uniform(0.5, 2.0))
        # output and its derivatives by Lie differentiation of the forward model
        derivs, expr = [], h
        for k in range(order + 1):
            derivs.append(expr.xreplace(point))
            expr = sum(sympy.diff(expr, x) * f for x, f in zip(eqs.states, rhs))
        values = {y.diff(t, k) if k else y: v for k, v in enumerate(derivs)}
        recovered = inv.inputs[signal].xreplace(params)
        for k in sorted(range(order + 1), reverse=True):
            recovered = recovered.xreplace({y.diff(t, k) if k else y: values[y.diff(t, k) if k else y]})
        recovered = recovered.xreplace({x: point[x] for x in eqs.states})
        assert float(recovered) == pytest.approx(float(point[u]), rel=1e-9)


def test_modulated_resistor_file_round_trip(tmp_path):
    bg = load(EXAMPLES / "tanks_valve.toml")
    path = tmp_path / "again.toml"
    save(bg, path)
    again = load(path)
    valve = again.element("valve")
    assert valve.kind == "MR" and valve.inputs == ("u",)
    assert sympy.simplify(valve.law[1] - bg.element("valve").law[1]) == 0
    assert again.input_names() == bg.input_names() == ["u"]


def test_a_law_with_two_roots_in_the_signal_is_refused_naming_the_element():
    bg = BondGraph("sq", parameters={"m": 1.0, "r": 1.0})
    bg.add(Se("F", value="1", inputs=[]), OneJunction("J"), I("m", parameter="m"),
           MR("brake", law="e = r*u**2*f", inputs=["u"]), Df("v"))
    for other in ("m", "brake", "v"):
        bg.connect("J" if other != "F" else "F", other)
    bg.connect("F", "J")
    with pytest.raises(LawInversionError, match="brake"):
        inversion.invert(bg, inputs=["u"], outputs=["v"])


def test_reading_an_mr_without_inputs_reports_the_unknown_signal():
    text = (EXAMPLES / "tanks_valve.toml").read_text().replace('inputs = ["u"]', "inputs = []")
    with pytest.raises(Exception, match="u"):
        loads(text, source="bad.toml")
