"""Signals shared by several elements (issue 15, section 2).

One command may drive several modulated elements: two brakes on one
lever, a valve pair on one spool, two flow sources on one pump.  The signal
is the inversion input whatever name it is given (the signal's or any
element's it modulates), and the condition for the inverse to exist is the
derivative, in the signal, of the whole relation it is solved from (every
law it enters), not of one element's law.  Each inverse is checked by an
independent route: the hand derivation, the Lie decoupling coefficient of
the forward state equations, a round trip of output derivatives through
the forward model, and a simulation of the forward model driven by the
inverse's command.
"""

import numpy as np
import pytest
import sympy
from scipy.interpolate import CubicSpline

import inversion
from bondgraph import (
    C, MR, MSf, TF, BondGraph, Df, De, I, OneJunction, R, Se, ZeroJunction, state_equations, t,
)
from bondgraph.exceptions import InversionError, NotInvertibleError
from inversion.trajectories import rest_to_rest

from .. import test_inverse_oracle as routes


def two_brakes(second="r*u"):
    """``Se F (= 1) -> 1 J (I m, MR b1 = r u, MR b2 = second, Df v)``: both brakes on one command ``u``."""
    bg = BondGraph("two_brakes", parameters={"m": 1.3, "r": 0.7, "r0": 2.0})
    bg.add(Se("F", value="1", inputs=[]), OneJunction("J"), I("m", parameter="m"),
           MR("b1", parameter="r*u", inputs=["u"]), MR("b2", parameter=second, inputs=["u"]), Df("v"))
    bg.connect("F", "J")
    for other in ("m", "b1", "b2", "v"):
        bg.connect("J", other)
    return bg


def spool(exhaust="f = k*u*e"):
    """A valve pair on one spool driving a double-acting cylinder.

    ``Se Ps -> 1 Jva (MR va: f = k u e) -> 0 Za (C ca) -> TF pa -> 1 Jm (I M, R b, Df v) -> TF pb
    -> 0 Zb (C cb, MR vb: exhaust)``: the command ``u`` opens the supply valve of chamber A and the
    exhaust valve of chamber B together.
    """
    bg = BondGraph("spool", parameters={"Ps0": 5.0, "k": 0.8, "ca": 1.2, "cb": 0.7, "A": 0.5, "M": 2.0,
                                        "b": 0.3})
    bg.add(Se("Ps", value="Ps0", inputs=[]), OneJunction("Jva"), MR("va", law="f = k*u*e", inputs=["u"]),
           ZeroJunction("Za"), C("ca"), TF("pa", parameter="A"), OneJunction("Jm"), I("M"), R("b"), Df("v"),
           TF("pb", parameter="A"), ZeroJunction("Zb"), C("cb"), MR("vb", law=exhaust, inputs=["u"]))
    for a, b in [("Ps", "Jva"), ("Jva", "va"), ("Jva", "Za"), ("Za", "ca"), ("Za", "pa"), ("pa", "Jm"),
                 ("Jm", "M"), ("Jm", "b"), ("Jm", "v"), ("Jm", "pb"), ("pb", "Zb"), ("Zb", "cb"), ("Zb", "vb")]:
        bg.connect(a, b)
    return bg


def two_pumps():
    """``MSf q1 = a u -> C t1`` and ``MSf q2 = b u -> 0 J2 (C t2, R R2, De h2)``: one pump command."""
    bg = BondGraph("two_pumps", parameters={"a": 1.4, "b": 2.1, "A1": 1.1, "A2": 0.9, "R2": 1.7})
    bg.add(MSf("q1", value="a*u", inputs=["u"]), MSf("q2", value="b*u", inputs=["u"]), C("t1", parameter="A1"),
           ZeroJunction("J2"), C("t2", parameter="A2"), R("R2", parameter="R2"), De("h2"))
    bg.connect("q1", "t1")
    bg.connect("q2", "J2")
    for x in ("t2", "R2", "h2"):
        bg.connect("J2", x)
    return bg


def inverses_by_every_name(bg, names, output):
    """The inverse for the signal given by each of *names*: all must be the same model."""
    inverses = [inversion.invert(bg, [name], [output]) for name in names]
    first = inverses[0]
    for other in inverses[1:]:
        assert list(other.inputs) == ["u"]
        assert other.inputs["u"] == first.inputs["u"]  # the same derivation, whichever name
        assert {str(z): e for z, e in other.zero_dynamics.items()} == {str(z): e for z, e in first.zero_dynamics.items()}
    return first


def assert_round_trips(bg, inv, *, points=3, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(points):
        states, values = routes.random_point(bg, rng)
        routes.round_trip(bg, ["u"], inv.outputs, states, values, inverse=inv)


def test_a_shared_signal_is_one_input_whatever_name_is_given():
    bg = two_brakes()
    inv = inverses_by_every_name(bg, ["u", "b1", "b2"], "v")
    m, r = sympy.symbols("m r")
    v = inv.output_functions["v"]
    # 1 = m v' + (r u) v + (r u) v: both brakes take the command
    assert sympy.simplify(inv.inputs["u"] - (1 - m * v.diff(t)) / (2 * r * v)) == 0
    # the condition is the slope of the whole relation (2 r v), not of one brake's law (r v)
    assert sympy.simplify(inv.conditions["u"] / (2 * r * v)) in (1, -1)
    assert_round_trips(bg, inv)
    for name in ("u", "b1", "b2"):
        report = inversion.analyze(bg, [name], ["v"])
        assert report.invertible and report.inverse is not None, report.notes
        assert "b1" in report.actuators[name] and "b2" in report.actuators[name]


def test_a_signal_that_cancels_from_its_whole_relation_is_not_invertible():
    """``b2 = r0 - r u``: each law's coefficient in u is r v, not 0, but the whole relation's is 0."""
    bg = two_brakes("r0 - r*u")
    u, r = sympy.symbols("u r")
    for name in ("b1", "b2"):
        assert sympy.diff(bg.element(name).parameter, u) in (r, -r)
    # the independent route: no derivative of v ever depends on u
    eqs = state_equations(bg)
    lie = inversion.flatness.lie_analysis(eqs.states, eqs.rhs, [u], [eqs.outputs["v"]])
    assert lie.relative_degrees == [None]
    for name in ("u", "b1", "b2"):
        with pytest.raises(NotInvertibleError, match=r"signal 'u' cancels .*b1, b2"):
            inversion.invert(bg, [name], ["v"])
        report = inversion.analyze(bg, [name], ["v"])
        assert not report.invertible and "cancels" in report.reason


def test_valve_pair_on_one_spool():
    bg = spool()
    inv = inverses_by_every_name(bg, ["u", "va", "vb"], "v")
    assert inv.orders == {"v": 2} and [str(z) for z in inv.zero_dynamics] == ["q_ca"]
    # the condition against the Lie decoupling coefficient of the forward model (an independent
    # route), at the states the inverse fixes: equal up to a constant factor
    eqs = state_equations(bg)
    lie = inversion.flatness.lie_analysis(eqs.states, eqs.rhs, [sympy.Symbol("u")], [eqs.outputs["v"]])
    assert lie.relative_degrees == [2]
    fixed = {sympy.Symbol(k): e for k, e in inv.states.items()}
    ratio = sympy.cancel(lie.decoupling_matrix[0, 0].xreplace(fixed) / inv.conditions["u"])
    assert ratio.free_symbols <= {sympy.Symbol(p) for p in bg.parameters} and ratio != 0
    # one valve's slope alone (what the exhaust valve's law gives) is not the condition
    k, cb = sympy.symbols("k cb")
    one_valve = k * fixed[sympy.Symbol("q_cb")] / cb
    assert sympy.cancel(one_valve / inv.conditions["u"]).free_symbols - {sympy.Symbol(p) for p in bg.parameters}
    assert_round_trips(bg, inv, seed=1)


def test_valve_pair_command_drives_the_forward_model_along_the_trajectory():
    """Simulation round trip: the command the inverse gives, fed to the forward model, tracks v."""
    bg = spool()
    inv = inversion.invert(bg, ["va"], ["v"])  # the supply valve's name: the path leaves by the exhaust valve
    move = rest_to_rest(0.0, 1.0, 0.0, 0.2, smoothness=3)
    time = np.linspace(0.0, 1.5, 3001)
    z0 = {"q_ca": 3.6}
    ev = inv.evaluate({"v": move}, time, z0=z0)
    command = CubicSpline(time, ev["u"])
    x0 = {"q_ca": z0["q_ca"], "p_M": 2.0 * float(move(0.0)), "q_cb": float(ev["q_cb"][0])}
    run = state_equations(bg).simulate((0.0, 1.5), x0, inputs={"u": lambda tt: float(command(tt))}, t_eval=time)
    assert np.abs(run["p_M"] / 2.0 - move(time)).max() < 1e-5
    assert np.abs(run["q_ca"] - ev["q_ca"]).max() < 1e-5


def test_modulated_sources_sharing_a_signal_use_the_value_found():
    """The other pump's flow in the zero dynamics is that of the command found, not a free ``u``."""
    bg = two_pumps()
    inv = inverses_by_every_name(bg, ["u", "q1", "q2"], "h2")
    (rate,) = inv.zero_dynamics.values()
    assert not rate.has(sympy.Symbol("u"))
    a, b = sympy.symbols("a b")
    assert sympy.simplify(rate - a * inv.inputs["u"]) == 0
    assert sympy.simplify(inv.inputs["u"] * b - inv.port_variables[inv.bicausal.sources["u"].name]["flow"]) == 0
    assert_round_trips(bg, inv, seed=2)


def test_two_names_of_one_signal_are_one_input():
    bg = spool()
    with pytest.raises(InversionError, match="same signal 'u'"):
        inversion.invert(bg, ["va", "vb"], ["v", "v"])
