"""Tests of inversion.paths: causal paths, their orders and disjoint path sets.

Every example model of ``examples/`` is loaded from its file; the path
orders are checked against relative degrees computed by Lie derivatives of
the state equations, once with :func:`inversion.flatness.lie_analysis` and
once with a few lines of sympy written here.
"""

from pathlib import Path

import networkx as nx
import pytest
import sympy

import bondgraph
from bondgraph import state_equations
from bondgraph.exceptions import InversionError
from inversion.flatness import lie_analysis
from inversion.paths import CausalGraph

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

#: model file -> (inputs, outputs, path order of each output, number of states)
INVERTIBLE = {
    "msd_collocated": (["F"], ["v"], {"v": 1}, 2),
    "two_tanks_h1": (["Q"], ["h1"], {"h1": 1}, 2),
    "two_tanks_h2": (["Q"], ["h2"], {"h2": 2}, 2),
    "dc_motor_speed": (["V"], ["w"], {"w": 2}, 2),
    "two_by_two": (["F1", "F2"], ["v1", "v2"], {"v1": 1, "v2": 1}, 2),
}

#: model file -> storage elements integrated along the path of each output
PATH_STORAGE = {
    "msd_collocated": {"v": ["m"]},
    "two_tanks_h1": {"h1": ["C1"]},
    "two_tanks_h2": {"h2": ["C1", "C2"]},
    "dc_motor_speed": {"w": ["La", "Jrot"]},
    "two_by_two": {"v1": ["m1"], "v2": ["m2"]},
}


def load(name):
    return bondgraph.load(EXAMPLES / f"{name}.toml")


def own_relative_degree(states, rhs, inputs, h):
    """Smallest k with d/du (L_f^k h) != 0, by plain sympy (None if never)."""
    for k in range(len(states) + 1):
        if any(sympy.simplify(sympy.diff(h, u)) != 0 for u in inputs):
            return k
        h = sum(sympy.diff(h, x) * f for x, f in zip(states, rhs))
    return None


@pytest.mark.parametrize("name", sorted(INVERTIBLE))
def test_disjoint_paths_orders_and_total(name):
    inputs, outputs, orders, n = INVERTIBLE[name]
    cg = CausalGraph(load(name))
    ps = cg.disjoint_paths(inputs, outputs)
    assert ps.complete
    assert {p.output: p.order for p in ps.paths} == orders
    assert ps.total_order == sum(orders.values())
    assert cg.state_count() == n
    assert [p.output for p in ps.paths] == outputs


@pytest.mark.parametrize("name", sorted(INVERTIBLE))
def test_disjoint_paths_are_disjoint_chains_of_the_causal_graph(name):
    inputs, outputs, _, _ = INVERTIBLE[name]
    cg = CausalGraph(load(name))
    ps = cg.disjoint_paths(inputs, outputs)
    seen = set()
    for p in ps.paths:
        assert p.nodes[0] == cg.input_node(p.input)
        assert p.nodes[-1] == cg.output_node(p.output)
        assert not seen & set(p.nodes), f"paths share {seen & set(p.nodes)}"
        seen |= set(p.nodes)
        edge_orders = [cg.graph.edges[a, b]["order"] for a, b in zip(p.nodes, p.nodes[1:])]
        assert sum(edge_orders) == p.order
    assert {p.input for p in ps.paths} == set(inputs)


@pytest.mark.parametrize("name", sorted(INVERTIBLE))
def test_path_storage_elements(name):
    inputs, outputs, _, _ = INVERTIBLE[name]
    ps = CausalGraph(load(name)).disjoint_paths(inputs, outputs)
    assert {p.output: p.storage for p in ps.paths} == PATH_STORAGE[name]


@pytest.mark.parametrize("name", sorted(INVERTIBLE))
def test_path_orders_equal_lie_relative_degrees(name):
    inputs, outputs, orders, _ = INVERTIBLE[name]
    bg = load(name)
    eqs = state_equations(bg)
    us = [sympy.Symbol(u) for u in inputs]
    hs = [eqs.outputs[o] for o in outputs]
    lie = lie_analysis(eqs.states, eqs.rhs, us, hs)
    assert lie.relative_degrees == [orders[o] for o in outputs]
    own = [own_relative_degree(eqs.states, eqs.rhs, us, h) for h in hs]
    assert own == [orders[o] for o in outputs]


def test_cross_pairs_of_two_by_two_cross_both_carts():
    cg = CausalGraph(load("two_by_two"))
    pairs = cg.all_pairs(["F1", "F2"], ["v1", "v2"])
    assert {k: p.order for k, p in pairs.items()} == {
        ("F1", "v1"): 1, ("F1", "v2"): 2, ("F2", "v1"): 2, ("F2", "v2"): 1,
    }
    assert pairs[("F1", "v2")].storage == ["m1", "m2"]
    assert "c" in pairs[("F1", "v2")].elements


def test_shortest_path_order_through_an_expression_output():
    from pneumatic_case.cylinder.models import control_model, stiffness_expression

    cg = CausalGraph(control_model(), expression_outputs={"K": stiffness_expression()})
    assert cg.shortest_path("q_P", "y").order == 3
    assert cg.shortest_path("q_N", "K").order == 1
    ps = cg.disjoint_paths(["q_P", "q_N"], ["y", "K"])
    assert ps.complete
    assert {p.output: p.order for p in ps.paths} == {"y": 3, "K": 1}
    assert ps.total_order == cg.state_count() == 4


def test_pneumatic_path_orders_equal_lie_relative_degrees():
    from pneumatic_case.cylinder.models import control_model, stiffness_expression

    eqs = state_equations(control_model())
    us = sympy.symbols("q_P q_N")
    hs = [eqs.outputs["y"], stiffness_expression()]
    own = [own_relative_degree(eqs.states, eqs.rhs, us, h) for h in hs]
    assert own == [3, 1]


def test_not_invertible_has_one_disjoint_path_and_a_cut():
    cg = CausalGraph(load("not_invertible"))
    inputs, outputs = ["F1", "F2"], ["v", "w"]
    # every single pair is connected: the failure is not one of reachability
    assert all(p is not None and p.order == 1 for p in cg.all_pairs(inputs, outputs).values())
    ps = cg.disjoint_paths(inputs, outputs)
    assert not ps.complete
    assert ps.total_order is None
    assert len(ps.paths) == 1
    assert ps.bottleneck and ps.bottleneck_elements
    # the reported bottleneck is a vertex cut: without it no input reaches an output
    graph = cg.graph.copy()
    graph.remove_nodes_from(sympy.Symbol(v) for v in ps.bottleneck)
    for i in inputs:
        for o in outputs:
            source, target = cg.input_node(i), cg.output_node(o)
            assert source in graph and target in graph
            assert not nx.has_path(graph, source, target)


def test_not_invertible_bottleneck_is_the_effort_driving_the_single_inertia():
    bg = load("not_invertible")
    ps = CausalGraph(bg).disjoint_paths(["F1", "F2"], ["v", "w"])
    (bond,) = [b for b in bg.bonds.values() if {b.tail, b.head} == {"J", "m"}]
    assert ps.bottleneck == [str(bond.effort)]
    assert ps.bottleneck_elements == ["J"]


def test_input_must_be_a_source():
    cg = CausalGraph(load("msd_collocated"))
    with pytest.raises(InversionError, match="input 'm' is a I, not a source"):
        cg.shortest_path("m", "v")


def test_unknown_output_is_named():
    cg = CausalGraph(load("msd_collocated"))
    with pytest.raises(InversionError, match="no detector or expression output named 'x'"):
        cg.shortest_path("F", "x")


def test_output_must_be_a_detector():
    cg = CausalGraph(load("msd_collocated"))
    with pytest.raises(InversionError, match="output 'b' is a R, not a detector"):
        cg.shortest_path("F", "b")
