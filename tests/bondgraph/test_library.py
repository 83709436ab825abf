"""The component library: every part loads, is documented, and has the equations of a hand derivation.

Each part is used as instance ``x`` in a small harness (sources and
detectors on its ports), and the state equations and detector outputs of the
flattened model are compared, by exact symbolic identity, with equations
derived by hand from the part's documented laws and sign conventions (written
below, not computed by the toolkit).
"""

import re

import pytest
import sympy

import bondgraph.library as library
from bondgraph import BondGraph, make_element, state_equations
from bondgraph.cli import main

# part -> (harness: outer elements and bonds, hand-derived equations: state or output -> expression)
# outer elements: "kind name" (parameters named after them); bonds: "tail -> head"
CASES = {
    "electrical/resistor": (["Sf i", "0 N", "De v"], ["i -> N", "N -> x.p", "N -> v"], {"v": "x__R*i"}),
    "electrical/capacitor": (["Sf i", "0 N", "De v"], ["i -> N", "N -> x.p", "N -> v"],
                             {"q_x__C": "i", "v": "q_x__C/x__C"}),
    "electrical/inductor": (["Se v", "Df i"], ["v -> x.p", "x.p -> i"],
                            {"p_x__L": "v", "i": "p_x__L/x__L"}),
    "electrical/voltage_source": (["1 J", "R R1", "Df i"], ["x.p -> J", "J -> R1", "J -> i"],
                                  {"i": "x__V/R1"}),
    "electrical/current_source": (["0 Z", "R R1", "De v"], ["x.p -> Z", "Z -> R1", "Z -> v"],
                                  {"v": "R1*x__I_s"}),
    "electrical/dc_motor": (["Se V", "I Jr", "Df w"], ["V -> x.elec", "x.shaft -> Jr", "x.shaft -> w"],
                            {"p_x__La": "V - x__Ra*p_x__La/x__La - x__K*p_Jr/Jr",
                             "p_Jr": "x__K*p_x__La/x__La", "w": "p_Jr/Jr"}),
    "mechanical/mass": (["Se F", "Df v"], ["F -> x.a", "x.a -> v"],
                        {"p_x__mass": "F", "v": "p_x__mass/x__m"}),
    "mechanical/spring": (["Sf v", "De F"], ["v -> x.a", "x.a -> F"],
                          {"q_x__spring": "v", "F": "x__k*q_x__spring"}),
    "mechanical/damper": (["Sf v", "De F"], ["v -> x.a", "x.a -> F"], {"F": "x__b*v"}),
    "mechanical/spring_damper": (["Sf v", "De F"], ["v -> x.a", "x.a -> F"],
                                 {"q_x__spring": "v", "F": "x__k*q_x__spring + x__b*v"}),
    "mechanical/flexible_shaft": (["Sf w", "De T"], ["w -> x.a", "x.a -> T"],
                                  {"q_x__torsion": "w", "T": "x__k*q_x__torsion + x__c*w"}),
    "mechanical/gear": (["Se T", "I Jl", "Df w"], ["T -> x.in", "x.out -> Jl", "x.out -> w"],
                        {"p_Jl": "T/x__n", "w": "p_Jl/Jl"}),
    "mechanical/lever": (["Se F", "I M", "Df v"], ["F -> x.in", "x.out -> M", "x.out -> v"],
                         {"p_M": "F*x__L_in/x__L_out", "v": "p_M/M"}),
    "mechanical/rack_pinion": (["Se T", "I M", "Df v"], ["T -> x.pinion", "x.rack -> M", "x.rack -> v"],
                               {"p_M": "T/x__r", "v": "p_M/M"}),
    "hydraulic/tank": (["Sf Q", "De P"], ["Q -> x.a", "x.a -> P"],
                       {"q_x__tank": "Q", "P": "q_x__tank*x__rho*x__g/x__A"}),
    "hydraulic/orifice": (["Se Pa", "Se Pb", "Df Q"], ["Pa -> x.a", "x.b -> Pb", "x.a -> Q"],
                          {"Q": "x__Cd*x__A0*sqrt(2*(Pa - Pb)/x__rho)"}),
    "hydraulic/valve": (["Se Pa", "Se Pb", "Df Q"], ["Pa -> x.a", "x.b -> Pb", "x.a -> Q"],
                        {"Q": "x__u*x__Kv*sqrt(Pa - Pb)"}),
    "hydraulic/pipe": (["Se Pa", "Se Pb", "Df Q"], ["Pa -> x.a", "x.b -> Pb", "x.a -> Q"],
                       {"p_x__inertance": "Pa - Pb - x__Rf*x__A*p_x__inertance/(x__rho*x__L)",
                        "Q": "x__A*p_x__inertance/(x__rho*x__L)"}),
    "hydraulic/pump": (["R Rl", "De P"], ["x.p -> Rl", "x.p -> P"], {"P": "Rl*x__D*x__w"}),
    "pneumatic/chamber": (["Sf qm", "Sf Qv", "De P"], ["qm -> x.mass", "Qv -> x.vol", "x.mass -> P"],
                          {"x__P": "x__k*x__r*x__T_S/x__V*(qm - x__P/(x__r*x__T_S)*Qv)", "P": "x__P"}),
    "pneumatic/servovalve": (["C ch", "De P"], ["x.p -> ch", "x.p -> P"],
                             {"q_ch": "phi(q_ch/ch) + psi(q_ch/ch)*x__u", "P": "q_ch/ch"}),
    "pneumatic/piston": (["Se P", "I M", "Df v"], ["P -> x.gas", "x.rod -> M", "x.rod -> v"],
                         {"p_M": "x__S*P", "v": "p_M/M"}),
    "thermal/capacity": (["Sf q", "De T"], ["q -> x.a", "x.a -> T"],
                         {"q_x__capacity": "q", "T": "q_x__capacity/x__Cth"}),
    "thermal/conduction": (["Se Ta", "Se Tb", "Df q"], ["Ta -> x.a", "x.b -> Tb", "x.a -> q"],
                           {"q": "x__G*(Ta - Tb)"}),
}


def hand(text):
    """The hand-derived expression *text*, every name a plain symbol (phi, psi functions)."""
    names = {n: sympy.Symbol(n) for n in re.findall(r"[A-Za-z_]\w*", text)}
    names.update(phi=sympy.Function("phi"), psi=sympy.Function("psi"), sqrt=sympy.sqrt)
    return sympy.sympify(text, locals=names)


def harness(name):
    elements, bonds, _ = CASES[name]
    bg = BondGraph(f"harness_{name.replace('/', '_')}")
    bg.add_instance("x", library.load(name))
    for spec in elements:
        kind, element = spec.split()
        bg.add(make_element(kind, element))
    for spec in bonds:
        tail, head = spec.split(" -> ")
        bg.connect(tail, head)
    return bg


def test_the_library_has_at_least_15_parts_over_5_domains():
    names = library.names()
    assert len(names) >= 15
    assert {n.split("/")[0] for n in names} == {"electrical", "mechanical", "hydraulic", "pneumatic",
                                                "thermal"}
    assert set(CASES) == set(names)  # every part has its hand derivation below


@pytest.mark.parametrize("name", sorted(CASES))
def test_part_is_documented_with_ports_and_units(name):
    part = library.load(name)
    described = library.describe(name)
    assert described["description"] and part.ports
    assert "port" in part.description.lower()  # the sign convention at the ports is stated
    assert set(part.parameters) <= set(part.units)  # every parameter has a unit


@pytest.mark.parametrize("name", sorted(CASES))
def test_part_equations_match_the_hand_derivation(name):
    eqs = state_equations(harness(name))
    got = dict(zip((s.name for s in eqs.states), eqs.rhs))
    got.update(eqs.outputs)
    expected = {key: hand(text) for key, text in CASES[name][2].items()}
    assert set(got) == set(expected), (sorted(got), sorted(expected))
    for key, value in expected.items():
        assert sympy.simplify(got[key] - value) == 0, (key, got[key], value)


def test_library_command_lists_every_part(capsys):
    assert main(["library"]) == 0
    out = capsys.readouterr().out
    for name in library.names():
        assert f"{name}:" in out
    assert "k = 1000 N/m" in out and "ports: a, b" in out


@pytest.mark.parametrize("name", sorted(CASES))
def test_part_laws_are_dimensionally_consistent(name):
    pytest.importorskip("pint")
    from bondgraph.units import check_units

    assert check_units(harness(name)) == []


def test_a_wrong_unit_is_named_by_the_check(tmp_path, capsys):
    pytest.importorskip("pint")
    from bondgraph.io import save

    bg = harness("mechanical/spring_damper")
    bg.units["x__b"] = "N/m"  # a stiffness's unit on the damping
    save(bg, tmp_path / "m.toml", flat=True)
    assert main(["check", "--units", str(tmp_path / "m.toml")]) == 1
    assert "element 'x__damper' (R) law e = f*x__b is not dimensionally consistent" in capsys.readouterr().out


@pytest.mark.parametrize("name", sorted(n for n in CASES if library.load(n).parameters))
def test_the_dimensional_check_sees_a_wrong_unit_of_every_parameter(name):
    # every parameter's unit is fixed by the domains of the ports and the units of the inputs:
    # a unit off by a second makes some law inconsistent, and the check names one using it
    pytest.importorskip("pint")
    from bondgraph.units import check_units

    for parameter, unit in library.load(name).units.items():
        bg = harness(name)
        bg.units[f"x__{parameter}"] = f"({unit})*s"
        problems = check_units(bg)
        assert problems, (name, parameter)
        assert all("is not dimensionally consistent" in p for p in problems)


@pytest.mark.parametrize("name", sorted(CASES))
def test_part_round_trips_with_ports_domains_and_units(name):
    from bondgraph.io import dumps, loads

    part = library.load(name)
    again = loads(dumps(part))
    assert (again.ports, again.port_domains, again.units) == (part.ports, part.port_domains, part.units)
    assert dumps(again) == dumps(part)
