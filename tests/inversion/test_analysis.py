"""Tests of inversion.analysis: the structural report of an inversion problem."""

import json
from pathlib import Path

import pytest

import bondgraph
from inversion import analyze

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

#: model file -> (inputs, outputs, orders, total order, flat, zero-dynamics carriers)
EXAMPLES_EXPECTED = {
    "msd_collocated": (["F"], ["v"], {"v": 1}, 1, False, ["k"]),
    "two_tanks_h1": (["Q"], ["h1"], {"h1": 1}, 1, False, ["C2"]),
    "two_tanks_h2": (["Q"], ["h2"], {"h2": 2}, 2, True, []),
    "dc_motor_speed": (["V"], ["w"], {"w": 2}, 2, True, []),
    "two_by_two": (["F1", "F2"], ["v1", "v2"], {"v1": 1, "v2": 1}, 2, True, []),
}

REQUIRED_KEYS = {"n_states", "inputs", "outputs", "paths", "total_order", "invertible", "flat",
                 "zero_dynamics_dimension", "inverse"}


def load(name):
    return bondgraph.load(EXAMPLES / f"{name}.toml")


@pytest.fixture(scope="module")
def reports():
    return {name: analyze(load(name), inputs, outputs)
            for name, (inputs, outputs, *_) in EXAMPLES_EXPECTED.items()}


@pytest.fixture(scope="module")
def bottleneck_report():
    return analyze(load("not_invertible"), inputs=["F1", "F2"], outputs=["v", "w"])


@pytest.mark.parametrize("name", sorted(EXAMPLES_EXPECTED))
def test_example_structure(reports, name):
    inputs, outputs, orders, total, flat, carriers = EXAMPLES_EXPECTED[name]
    rep = reports[name]
    assert rep.invertible
    assert rep.n_states == 2
    assert rep.total_order == total
    assert {p.output: p.order for p in rep.path_set.paths} == orders
    assert rep.orders == orders
    assert rep.flat is flat
    assert rep.zero_dynamics_dimension == rep.n_states - total
    assert rep.zero_dynamics_storage == carriers
    assert rep.lie.relative_degrees == [orders[o] for o in outputs]
    assert rep.reason == ""
    assert not [n for n in rep.notes if "differ" in n]


@pytest.mark.parametrize("name", sorted(EXAMPLES_EXPECTED))
def test_report_carries_the_inverse(reports, name):
    inputs, *_ = EXAMPLES_EXPECTED[name]
    rep = reports[name]
    assert rep.inverse is not None
    assert sorted(rep.inverse.inputs) == sorted(inputs)
    assert rep.inverse.is_flat == rep.flat
    assert len(rep.inverse.zero_dynamics) == rep.zero_dynamics_dimension


@pytest.mark.parametrize("name", sorted(EXAMPLES_EXPECTED))
def test_as_dict_is_json_with_the_documented_keys(reports, name):
    inputs, outputs, orders, total, flat, _ = EXAMPLES_EXPECTED[name]
    d = reports[name].as_dict()
    back = json.loads(json.dumps(d))
    assert back == d
    assert REQUIRED_KEYS <= set(d)
    assert (d["n_states"], d["inputs"], d["outputs"], d["total_order"]) == (2, inputs, outputs, total)
    assert d["invertible"] is True and d["flat"] is flat
    assert d["zero_dynamics_dimension"] == 2 - total
    for path in d["paths"]:
        assert {"input", "output", "order", "elements"} <= set(path)
        assert path["order"] == orders[path["output"]]
        assert all(isinstance(e, str) for e in path["elements"])
    assert sorted(d["inverse"]) == sorted(inputs)
    assert all(isinstance(v, str) for v in d["inverse"].values())


def test_str_summarises_the_zero_dynamics(reports):
    text = str(reports["two_tanks_h1"])
    assert "structurally invertible: yes" in text
    assert "zero dynamics of dimension 1 (carried by C2)" in text
    assert "h1 must be differentiable 1 time" in text


def test_str_summarises_flatness(reports):
    text = str(reports["dc_motor_speed"])
    assert "total order 2 = 2 states: flat outputs, no zero dynamics" in text
    assert "V = " in text


def test_two_by_two_has_one_valid_pairing(reports):
    pairings = {tuple(sorted(p["pairing"].items())): p for p in reports["two_by_two"].pairings}
    straight = pairings[(("v1", "F1"), ("v2", "F2"))]
    crossed = pairings[(("v1", "F2"), ("v2", "F1"))]
    assert straight["valid"] and straight["total_order"] == 2
    assert not crossed["valid"] and crossed["total_order"] is None


# ------------------------------------------------------------------ not invertible


def test_not_invertible_verdict(bottleneck_report):
    rep = bottleneck_report
    assert rep.invertible is False
    assert rep.flat is False
    assert rep.total_order is None and rep.zero_dynamics_dimension is None
    assert rep.inverse is None
    assert all(not p["valid"] for p in rep.pairings)


def test_not_invertible_reason_names_the_bottleneck(bottleneck_report):
    rep = bottleneck_report
    bg = load("not_invertible")
    (bond,) = [b for b in bg.bonds.values() if {b.tail, b.head} == {"J", "m"}]
    assert rep.path_set.bottleneck == [str(bond.effort)]
    assert "at most 1 disjoint path(s) for 2 outputs" in rep.reason
    assert "shares J" in rep.reason and str(bond.effort) in rep.reason
    assert rep.reason in str(rep)


def test_not_invertible_as_dict(bottleneck_report):
    d = json.loads(bottleneck_report.to_json())
    assert REQUIRED_KEYS <= set(d)
    assert d["invertible"] is False and d["flat"] is False
    assert d["paths"] == [] and d["total_order"] is None and d["inverse"] is None
    assert d["zero_dynamics_dimension"] is None
    assert d["n_states"] == 1
    assert "J" in d["reason"]


def test_more_inputs_than_outputs_is_not_invertible():
    rep = analyze(load("two_by_two"), inputs=["F1", "F2"], outputs=["v1"])
    assert not rep.invertible
    assert rep.reason == "2 inputs for 1 outputs"


def test_unreachable_output_is_named():
    from bondgraph import BondGraph, Df, I, OneJunction, Se

    bg = BondGraph("two_carts_apart", parameters={"m": 1.0, "n": 2.0})
    bg.add(Se("F"), OneJunction("J"), I("m"), Df("v"), Se("G"), OneJunction("K"), I("n"), Df("w"))
    for a, b in [("F", "J"), ("J", "m"), ("J", "v"), ("G", "K"), ("K", "n"), ("K", "w")]:
        bg.connect(a, b)
    rep = analyze(bg, inputs=["F"], outputs=["w"])
    assert not rep.invertible
    assert rep.reason == "no causal path reaches w"
    assert rep.pair_paths[("F", "w")] is None


def test_analyze_without_lie_and_inverse():
    rep = analyze(load("two_tanks_h2"), ["Q"], ["h2"], lie=False, derive_inverse=False)
    assert rep.lie is None and rep.inverse is None
    assert rep.invertible and rep.flat
    d = rep.as_dict()
    assert d["lie"] is None and d["inverse"] is None


# ------------------------------------------------------------------ the case study


@pytest.fixture(scope="module")
def cylinder_report():
    from pneumatic_case.cylinder.models import control_model, stiffness_expression

    return analyze(control_model(), inputs=["q_P", "q_N"], outputs=["y", "K"],
                   expression_outputs={"K": stiffness_expression()})


def test_cylinder_structure(cylinder_report):
    rep = cylinder_report
    assert rep.invertible and rep.flat
    assert {p.output: p.order for p in rep.path_set.paths} == {"y": 3, "K": 1}
    assert rep.total_order == rep.n_states == 4
    assert rep.zero_dynamics_dimension == 0
    assert rep.lie.relative_degrees == [3, 1] and rep.lie.decoupling_rank == 2


def test_cylinder_both_pairings_are_valid(cylinder_report):
    pairings = {tuple(sorted(p["pairing"].items())): p for p in cylinder_report.pairings}
    assert set(pairings) == {(("K", "q_N"), ("y", "q_P")), (("K", "q_P"), ("y", "q_N"))}
    for p in pairings.values():
        assert p["valid"] and p["total_order"] == 4 and p["orders"] == {"y": 3, "K": 1}


def test_cylinder_report_is_json(cylinder_report):
    d = json.loads(json.dumps(cylinder_report.as_dict()))
    assert d["n_states"] == 4 and d["total_order"] == 4 and d["flat"] is True
    assert [(p["input"], p["output"], p["order"]) for p in d["paths"]] == [("q_P", "y", 3), ("q_N", "K", 1)]
