"""The inversion report shows units: beside each parameter and signal that has one, text and JSON.

A mass pushed by a force ``F`` against a damper, with a disturbance force
``d`` that is not inverted, its velocity measured; the units are given in the
model file (``m = {value = 2.0, unit = "kg"}``, ``[units]``).
"""

import json

import pytest

import bondgraph.library as library
from bondgraph import C, BondGraph, De, Df, MSf, Se, ZeroJunction
from bondgraph.io import loads
from inversion import analyze, cli

MODEL = """
name = "pushed_mass"

[parameters]
m = {value = 2.0, unit = "kg"}
b = {value = 0.5, unit = "N*s/m"}
g = 3.0

[units]
F = "N"
d = "N"
v = "m/s"
p_mass = "kg*m/s"

[[element]]
name = "F"
type = "Se"

[[element]]
name = "d"
type = "Se"

[[element]]
name = "J"
type = "1"

[[element]]
name = "mass"
type = "I"
parameter = "m"

[[element]]
name = "damper"
type = "R"
parameter = "b*g"

[[element]]
name = "v"
type = "Df"

[[bond]]
from = "F"
to = "J"

[[bond]]
from = "d"
to = "J"

[[bond]]
from = "J"
to = "mass"

[[bond]]
from = "J"
to = "damper"

[[bond]]
from = "J"
to = "v"
"""


@pytest.fixture(scope="module")
def report():
    return analyze(loads(MODEL), ["F"], ["v"], at={"v": 0.1, "d": 0.0})


def line_of(text, start, *, after=None):
    """The first line of *text* (after the line starting with *after*) that starts with *start*."""
    lines = [ln.strip() for ln in text.splitlines()]
    if after is not None:
        lines = lines[next(i for i, ln in enumerate(lines) if ln.startswith(after)):]
    return next(ln for ln in lines if ln.startswith(start))


def test_the_text_report_shows_each_unit_beside_its_name(report):
    text = str(report)
    assert line_of(text, "states") == "states (1): p_mass [kg*m/s]"
    assert line_of(text, "inputs:") == "inputs: F [N];  outputs: v [m/s]"
    assert line_of(text, "parameters:") == "parameters: m [kg], b [N*s/m]"  # g has no unit
    assert line_of(text, "known input d") == ("known input d [N] is used without derivatives "
                                              "(not inverted: its trajectory is given)")


def test_the_operating_point_shows_units(report):
    text = str(report)
    # at rest velocity 0.1 m/s with no disturbance the force balances the damper: b*g*v
    assert line_of(text, "operating point") == "operating point of 'pushed_mass': v = 0.1 m/s"
    assert line_of(text, "known inputs:", after="operating point") == "known inputs: d = 0 N"
    assert line_of(text, "inputs:", after="operating point") == "inputs: F = 0.15 N"
    assert line_of(text, "states:", after="operating point") == "states: p_mass = 0.2 kg*m/s"
    point = report.as_dict()["operating_point"]
    assert point["units"] == {"v": "m/s", "d": "N", "F": "N", "p_mass": "kg*m/s"}
    assert point["inputs"] == {"F": pytest.approx(0.15)}  # the values are unchanged


#: the keys of the JSON report before units were added (none renamed)
KEYS = {"model", "n_states", "states", "inputs", "outputs", "paths", "pair_paths", "total_order",
        "invertible", "flat", "zero_dynamics_dimension", "zero_dynamics_storage", "pairings", "reason",
        "lie", "inverse", "inverse_model", "zero_dynamics", "actuators", "conditions", "orders",
        "known_inputs", "notes", "operating_point", "other_operating_points", "feedforward"}


def test_json_adds_units_and_keeps_every_key(report):
    d = report.as_dict()
    assert set(d) == KEYS | {"units", "intermediates", "least_total_order"}  # added since, none renamed
    assert d["units"] == {"p_mass": "kg*m/s", "F": "N", "v": "m/s", "d": "N", "m": "kg", "b": "N*s/m"}
    assert d["known_inputs"]["d"] == {**report.known_inputs_description()["d"], "unit": "N"}
    assert d["states"] == ["p_mass"] and d["inputs"] == ["F"] and d["outputs"] == ["v"]
    json.dumps(d)


def without_units(text):
    """*text* of MODEL with its units taken out."""
    head, _, tail = text.partition("[units]")
    tail = tail.split('p_mass = "kg*m/s"', 1)[1]
    return (head.replace('{value = 2.0, unit = "kg"}', "2.0")
            .replace('{value = 0.5, unit = "N*s/m"}', "0.5") + tail)


def test_a_model_without_units_reports_as_before():
    rep = analyze(loads(without_units(MODEL)), ["F"], ["v"])
    out = str(rep)
    assert "[" not in out
    assert line_of(out, "inputs:") == "inputs: F;  outputs: v"
    assert not any(ln.strip().startswith("parameters:") for ln in out.splitlines())
    assert rep.as_dict()["units"] == {} and "unit" not in rep.as_dict()["known_inputs"]["d"]


def test_an_input_named_by_its_element_takes_its_signals_unit():
    bg = BondGraph("valve_tank", parameters={"k": 2.0, "c": 1.0})
    bg.add(MSf("servo", value="k*u", inputs=["u"]), ZeroJunction("Z"), C("tank", parameter="c"), De("P"))
    for tail, head in [("servo", "Z"), ("Z", "tank"), ("Z", "P")]:
        bg.connect(tail, head)
    bg.set_unit("u", "V")
    rep = analyze(bg, ["servo"], ["P"])
    assert line_of(str(rep), "inputs:") == "inputs: servo [V];  outputs: P"
    assert rep.as_dict()["units"] == {"servo": "V"}


def test_units_of_library_parts_reach_the_report():
    bg = BondGraph("pushed")
    bg.add(Se("F"))
    bg.add_instance("load", library.load("mechanical/mass"))
    bg.add_instance("friction", library.load("mechanical/damper"))
    bg.add(Df("v"))
    for tail, head in [("F", "load.a"), ("load.a", "friction.a"), ("load.a", "v")]:
        bg.connect(tail, head)
    text = str(analyze(bg, ["F"], ["v"]))
    assert line_of(text, "parameters:") == "parameters: load__m [kg], friction__b [N*s/m]"


def test_the_cli_json_has_the_units(capsys, tmp_path):
    path = tmp_path / "pushed_mass.toml"
    path.write_text(MODEL)
    assert cli.main(["report", str(path), "--inputs", "F", "--outputs", "v", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["units"]["v"] == "m/s" and d["known_inputs"]["d"]["unit"] == "N"
    assert cli.main(["report", str(path), "--inputs", "F", "--outputs", "v"]) == 0
    assert "inputs: F [N];  outputs: v [m/s]" in capsys.readouterr().out
