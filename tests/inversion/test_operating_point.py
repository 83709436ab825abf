"""Operating points by inversion and the minimum-phase verdict, against hand derivations.

Models (each derived by hand in its test):

* two tanks, level of the fed tank imposed (collocated): minimum phase;
* a boost converter, output voltage through the duty cycle: non-minimum
  phase, the zero ``+Rl Vs**2 / (L V**2)`` carried by the coil;
* a mass-spring-damper, velocity imposed: the spring deflection is a pure
  integrator of the zero dynamics (marginal);
* three tanks, the outer levels imposed by the outer pumps (MIMO): minimum phase;
* a mass on a buckling spring-damper pair: three equilibria, one unstable.
"""

import json

import numpy as np
import pytest

import inversion
from bondgraph import (C, MTF, BondGraph, De, Df, I, OneJunction, R, Se, Sf, ZeroJunction)
from bondgraph.exceptions import InversionError
from inversion.cli import main


def tanks(output="h1"):
    bg = BondGraph("tanks", parameters={"A1": 1.0, "A2": 0.5, "R12": 2.0, "R2": 1.0})
    bg.add(Sf("Q"), ZeroJunction("J1"), C("tank1", parameter="A1"), OneJunction("pipe"),
           R("R12", parameter="R12"), ZeroJunction("J2"), C("tank2", parameter="A2"),
           R("outlet", parameter="R2"), De(output))
    for a, b in [("Q", "J1"), ("J1", "tank1"), ("J1", "pipe"), ("pipe", "R12"), ("pipe", "J2"),
                 ("J2", "tank2"), ("J2", "outlet"), ("J1" if output == "h1" else "J2", output)]:
        bg.connect(a, b)
    return bg


def boost(*, known_supply=False):
    bg = BondGraph("boost", parameters={"Vs": 12.0, "L": 1e-3, "Cap": 1e-4, "Rl": 10.0})
    source = Se("source", value="Vin", inputs=["Vin"]) if known_supply else Se("source", value="Vs", inputs=[])
    bg.add(source, OneJunction("J1"), I("coil", parameter="L"),
           MTF("switch", parameter="1 - d", inputs=["d"]), ZeroJunction("J2"),
           C("capacitor", parameter="Cap"), R("load", parameter="Rl"), De("v"))
    for a, b in [("source", "J1"), ("J1", "coil"), ("J1", "switch"), ("switch", "J2"),
                 ("J2", "capacitor"), ("J2", "load"), ("J2", "v")]:
        bg.connect(a, b)
    return bg


def msd():
    bg = BondGraph("msd", parameters={"m": 2.0, "k": 0.02, "b": 3.0})
    bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), C("spring", parameter="k"),
           R("damper", parameter="b"), Df("v"))
    for x in ("mass", "spring", "damper", "v"):
        bg.connect("J", x)
    bg.connect("F", "J")
    return bg


def three_tanks():
    values = {"A1": 1.0, "A2": 0.4, "A3": 2.0, "Ra": 2.0, "Rb": 0.5, "R1": 3.0, "R3": 1.5, "R2": 4.0}
    bg = BondGraph("three_tanks", parameters=values)
    bg.add(Sf("Q1"), Sf("Q3"), ZeroJunction("J1"), ZeroJunction("J2"), ZeroJunction("J3"),
           C("tank1", parameter="A1"), C("tank2", parameter="A2"), C("tank3", parameter="A3"),
           OneJunction("pa"), OneJunction("pb"), R("Ra", parameter="Ra"), R("Rb", parameter="Rb"),
           R("out1", parameter="R1"), R("out2", parameter="R2"), R("out3", parameter="R3"),
           De("h1"), De("h3"))
    for a, b in [("Q1", "J1"), ("Q3", "J3"), ("J1", "tank1"), ("J2", "tank2"), ("J3", "tank3"),
                 ("J1", "pa"), ("pa", "Ra"), ("pa", "J2"), ("J2", "pb"), ("pb", "Rb"), ("pb", "J3"),
                 ("J1", "out1"), ("J2", "out2"), ("J3", "out3"), ("J1", "h1"), ("J3", "h3")]:
        bg.connect(a, b)
    return bg, values


def buckling():
    """Force on a mass (velocity v imposed); a spring e = (q**3 - q)/a in parallel with a damper r."""
    bg = BondGraph("buckling", parameters={"m": 1.0, "a": 0.5, "r": 2.0})
    bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), ZeroJunction("K"),
           C("spring", law="e = (q**3 - q)/a"), R("damper", parameter="r"), Df("v"))
    for a, b in [("F", "J"), ("J", "mass"), ("J", "v"), ("J", "K"), ("K", "spring"), ("K", "damper")]:
        bg.connect(a, b)
    return bg


def test_collocated_tanks_minimum_phase():
    inv = inversion.invert(tanks(), ["Q"], ["h1"])
    H = 0.9
    point = inv.operating_point({"h1": H})
    # by hand: h2 = H R2/(R12 + R2), Q = H/(R12 + R2), zero -(1/R12 + 1/R2)/A2
    h2 = H * 1.0 / 3.0
    assert point.states["q_tank2"] == pytest.approx(0.5 * h2, rel=1e-12)
    assert point.states["q_tank1"] == pytest.approx(1.0 * H, rel=1e-12)
    assert point.inputs["Q"] == pytest.approx(H / 3.0, rel=1e-12)
    assert point.eigenvalues == pytest.approx([-(1 / 2.0 + 1 / 1.0) / 0.5])
    assert point.minimum_phase is True and point.method == "symbolic"
    assert point.as_dict()["zero_dynamics_eigenvalues"] == [[-3.0, 0.0]]


def test_flat_level_has_no_zero_dynamics():
    point = inversion.invert(tanks("h2"), ["Q"], ["h2"]).operating_point({"h2": 0.3})
    assert point.as_dict()["zero_dynamics_eigenvalues"] == [] and point.minimum_phase is True
    assert point.inputs["Q"] == pytest.approx(0.3)   # all the inflow leaves through R2 = 1
    assert point.states["q_tank1"] == pytest.approx(1.0 * (0.3 + 2.0 * 0.3))


@pytest.mark.parametrize("V", [18.0, 24.0, 36.0])
def test_boost_converter_is_non_minimum_phase(V):
    inv = inversion.invert(boost(), ["d"], ["v"])
    point = inv.operating_point({"v": V})
    Vs, L, Rl = 12.0, 1e-3, 10.0
    # by hand: d = 1 - Vs/V, i = V**2/(Rl Vs); the zero +Rl Vs**2/(L V**2)
    assert point.inputs["d"] == pytest.approx(1 - Vs / V, rel=1e-12)
    assert point.states["p_coil"] == pytest.approx(L * V**2 / (Rl * Vs), rel=1e-12)
    assert point.states["q_capacitor"] == pytest.approx(1e-4 * V, rel=1e-12)
    [zero] = point.eigenvalues
    assert zero.real == pytest.approx(Rl * Vs**2 / (L * V**2), rel=1e-10) and zero.imag == 0
    assert point.minimum_phase is False
    assert "carried by the coil" in point.verdict.describe()


def test_boost_with_a_known_supply_and_a_parameter_override():
    inv = inversion.invert(boost(known_supply=True), ["d"], ["v"])
    point = inv.operating_point({"v": 30.0, "Vin": 15.0, "Rl": 20.0})
    assert point.known_inputs == {"Vin": 15.0} and point.parameters == {"Rl": 20.0}
    assert point.inputs["d"] == pytest.approx(0.5, rel=1e-12)
    assert point.eigenvalues[0].real == pytest.approx(20.0 * 15.0**2 / (1e-3 * 30.0**2), rel=1e-10)
    with pytest.raises(InversionError, match="known input.*Vin"):
        inv.operating_point({"v": 30.0})


def test_integrator_in_the_zero_dynamics():
    inv = inversion.invert(msd(), ["F"], ["v"])
    point = inv.operating_point({"v": 0.0, "q_spring": 0.1})
    # by hand: dq/dt = v: any deflection is at rest when v = 0; F = q/k
    assert point.free_states == ["q_spring"]
    assert point.inputs["F"] == pytest.approx(0.1 / 0.02)
    assert point.as_dict()["zero_dynamics_eigenvalues"] == [[0.0, 0.0]]
    assert point.minimum_phase is None
    assert "q_spring (spring) is an integrator" in point.verdict.describe()
    with pytest.raises(InversionError, match=r"'msd' at v = 0.5: no equilibrium"):
        inv.operating_point({"v": 0.5})


def test_mimo_three_tanks():
    bg, p = three_tanks()
    inv = inversion.invert(bg, ["Q1", "Q3"], ["h1", "h3"])
    H1, H3 = 1.2, 0.4
    point = inv.operating_point({"h1": H1, "h3": H3})
    g = 1 / p["Ra"] + 1 / p["Rb"] + 1 / p["R2"]
    h2 = (H1 / p["Ra"] + H3 / p["Rb"]) / g
    assert point.states["q_tank2"] == pytest.approx(p["A2"] * h2, rel=1e-12)
    assert point.inputs["Q1"] == pytest.approx((H1 - h2) / p["Ra"] + H1 / p["R1"], rel=1e-12)
    assert point.inputs["Q3"] == pytest.approx((H3 - h2) / p["Rb"] + H3 / p["R3"], rel=1e-12)
    assert point.eigenvalues == pytest.approx([-g / p["A2"]])
    assert point.minimum_phase is True


def test_several_equilibria_are_all_reported():
    inv = inversion.invert(buckling(), ["F"], ["v"])
    points = inv.operating_points({"v": 0.0})
    # by hand: dq/dt = v - e(q)/r, e = (q**3 - q)/a: rest at q = -1, 0, 1;
    # zero -(3 q**2 - 1)/(a r): +1 at q = 0, -2 at q = +-1
    assert [p.states["q_spring"] for p in points] == pytest.approx([-1.0, 0.0, 1.0], abs=1e-12)
    assert [p.eigenvalues[0].real for p in points] == pytest.approx([-2.0, 1.0, -2.0])
    assert [p.minimum_phase for p in points] == [True, False, True]
    assert all(p.inputs["F"] == pytest.approx(0.0, abs=1e-12) for p in points)


def test_numeric_route_when_sympy_cannot(monkeypatch):
    import inversion.operating_point as op

    monkeypatch.setattr(op, "_symbolic_solutions", lambda *args: None)
    inv = inversion.invert(buckling(), ["F"], ["v"])
    points = inv.operating_points({"v": 0.0}, start={"q_spring": 0.8})
    assert points[0].method == "numeric"
    assert sorted(round(p.states["q_spring"], 9) for p in points) == [-1.0, 0.0, 1.0]
    V = 24.0
    point = inversion.invert(boost(), ["d"], ["v"]).operating_point({"v": V}, start={"p_coil": 0.01})
    assert point.states["p_coil"] == pytest.approx(1e-3 * V**2 / 120.0, rel=1e-9)


def test_bad_requests_are_named():
    inv = inversion.invert(tanks(), ["Q"], ["h1"])
    with pytest.raises(InversionError, match="'h9' is not an output"):
        inv.operating_point({"h1": 1.0, "h9": 2.0})
    with pytest.raises(InversionError, match="give a value for output"):
        inv.operating_point({})
    with pytest.raises(InversionError, match="finite number"):
        inv.operating_point({"h1": float("nan")})


def test_report_at_json(tmp_path, capsys):
    path = tmp_path / "boost.toml"
    boost().save(path)
    status = main(["report", str(path), "--inputs", "d", "--outputs", "v", "--at", "v=24", "--json"])
    assert status == 0
    data = json.loads(capsys.readouterr().out)
    op = data["operating_point"]
    assert set(op) == {"outputs", "known_inputs", "inputs", "states", "zero_dynamics_eigenvalues",
                       "minimum_phase", "units"}
    assert op["outputs"] == {"v": 24.0} and op["known_inputs"] == {}
    assert op["inputs"]["d"] == pytest.approx(0.5)
    assert op["zero_dynamics_eigenvalues"][0][0] == pytest.approx(2500.0)
    assert op["minimum_phase"] is False
    assert data["feedforward"].startswith("usable as a feedforward: only as a stable non-causal inverse")
    status = main(["report", str(path), "--inputs", "d", "--outputs", "v", "--at", "v=24", "--at", "Rl=20"])
    text = capsys.readouterr().out
    assert "operating point of 'boost'" in text and "non-minimum phase: zero at +5e+03 1/s" in text
    assert text.rstrip().splitlines()[-1].startswith("usable as a feedforward: only as a stable")


def test_report_without_at_says_flat_or_unknown(tmp_path, capsys):
    path = tmp_path / "tanks.toml"
    tanks("h2").save(path)
    assert main(["report", str(path), "--inputs", "Q", "--outputs", "h2", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["feedforward"] == "usable as a feedforward: yes (flat)"
    assert data["operating_point"] is None   # no --at: no operating point
    assert main(["report", str(path), "--inputs", "Q", "--outputs", "h2", "--at", "h2=0.3", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["operating_point"]["zero_dynamics_eigenvalues"] == [] and data["operating_point"]["minimum_phase"]


def test_report_at_errors(tmp_path, capsys):
    path = tmp_path / "tanks.toml"
    tanks().save(path)
    assert main(["report", str(path), "--inputs", "Q", "--outputs", "h1", "--at", "h1"]) == 2
    assert "--at: expected NAME=VALUE" in capsys.readouterr().err
    assert main(["report", str(path), "--inputs", "Q", "--outputs", "h1", "--at", "h1=x"]) == 2
    assert "--at" in capsys.readouterr().err
