"""No stale answers: a result never silently disagrees with a model that changed."""

import numpy as np
import pytest
import sympy

import inversion
from bondgraph import BondGraph, C, Df, I, OneJunction, R, Se, assign_causality, state_equations
from bondgraph.causal_model import CausalModel
from bondgraph.exceptions import ModelError, StaleResultError


def msd():
    bg = BondGraph("msd", parameters={"m": 1.0, "b": 0.5, "k": 2.0})
    bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), R("damper", parameter="b"),
           C("spring", parameter="k"), Df("v"))
    bg.connect("F", "J")
    for name in ("mass", "damper", "spring", "v"):
        bg.connect("J", name)
    return bg


def test_elements_are_immutable():
    r = R("R1", law="e = r*f")
    with pytest.raises(ModelError, match="immutable"):
        r.law = ("e", sympy.Symbol("f"))
    with pytest.raises(ModelError, match="immutable"):
        del r.law


def test_a_replaced_law_gives_new_equations_not_a_cached_inverse():
    # the law-inversion cache is keyed on the law's content, not the element object
    bg = BondGraph("rr", parameters={"r": 2.0})
    bg.add(Se("u"), OneJunction("J"), R("R1", law="f = e/r"), C("C1"))
    for a, b in (("u", "J"), ("J", "R1"), ("J", "C1")):
        bg.connect(a, b)
    first = state_equations(bg).rhs[0]
    bg.replace("R1", bg.element("R1").replace(law="f = e/(3*r)"))
    second = state_equations(bg).rhs[0]
    u, q, C1, r = sympy.symbols("u q_C1 C1 r")
    assert sympy.simplify(first - (u - q / C1) / r) == 0
    assert sympy.simplify(second - (u - q / C1) / (3 * r)) == 0


def test_state_equations_refuse_to_run_after_the_model_changed():
    bg = msd()
    eqs = state_equations(bg)
    f = eqs.rhs_function()
    bg.add_parameter("extra", 1.0)
    assert np.all(np.isfinite(f(0.0, np.zeros(2), np.ones(1))))   # a function already made stays as it was
    with pytest.raises(StaleResultError, match="msd"):
        eqs.rhs_function()
    with pytest.raises(StaleResultError):
        eqs.simulate((0.0, 1.0), [0.0, 0.0])


def test_a_causal_assignment_refuses_a_changed_graph():
    bg = msd()
    ca = assign_causality(bg)
    bg.remove("v")
    with pytest.raises(StaleResultError, match="causality was assigned"):
        CausalModel(ca)
    with pytest.raises(StaleResultError):
        state_equations(ca)


def test_a_causal_model_refuses_a_changed_graph():
    bg = msd()
    model = CausalModel.of(bg)
    bg.replace("damper", R("damper", parameter="b"))
    with pytest.raises(StaleResultError, match="causal model was built"):
        model.derivation


def test_an_inverse_refuses_a_changed_graph():
    from inversion.trajectories import constant

    bg = msd()
    inv = inversion.invert(bg, inputs=["F"], outputs=["v"])
    inv.evaluate({"v": constant(0.1)}, np.linspace(0.0, 1.0, 5))
    bg.add_parameter("other", 2.0)
    with pytest.raises(StaleResultError, match="inverted"):
        inv.evaluate({"v": constant(0.1)}, np.linspace(0.0, 1.0, 5))
    with pytest.raises(StaleResultError):
        inv.to_numpy()


def test_labels_are_consistent_across_results():
    bg = msd()
    eqs = state_equations(bg)
    model = CausalModel.of(bg)
    assert eqs.state_labels == list(model.state_labels) == ["p_mass", "q_spring"]
    assert eqs.input_labels == list(model.input_labels) == ["F"]
    assert eqs.output_labels == ["v"]
    assert eqs.find_state("q_spring") == model.find_state("q_spring") == 1
    assert eqs.find_input("F") == 0 and eqs.find_output("v") == 0
    ca = assign_causality(bg)
    assert ca.integral_storage == ["mass", "spring"] and ca.state_labels == ["p_mass", "q_spring"]
    inv = inversion.invert(bg, inputs=["F"], outputs=["v"])
    assert inv.input_labels == ["F"] and inv.output_labels == ["v"]
    assert inv.zero_dynamics_labels == ["q_spring"]
    with pytest.raises(ModelError, match="no state named 'x'"):
        eqs.find_state("x")


# ------------------------------------------------------------------ every consumer of a result (issue 20, s5)


def _consumers():
    import bondgraph
    from inversion.ccodegen import inverse_to_c
    from inversion.codegen import inverse_to_numpy, inverse_to_source

    def flat():
        return inversion.to_flatsys

    return {
        "linearize(eqs)": ("eqs", lambda eqs, inv: bondgraph.linearize(eqs)),
        "to_control(eqs)": ("eqs", lambda eqs, inv: bondgraph.to_control(eqs)),
        "to_flatsys(inv)": ("inv", lambda eqs, inv: flat()(inv)),
        "inverse_to_numpy(inv)": ("inv", lambda eqs, inv: inverse_to_numpy(inv)),
        "inverse_to_source(inv)": ("inv", lambda eqs, inv: inverse_to_source(inv)),
        "inverse_to_c(inv)": ("inv", lambda eqs, inv: inverse_to_c(inv)),
    }


def flat_msd():
    """The mass-damper without the spring: flat for output v (order 1, no zero dynamics)."""
    bg = BondGraph("md", parameters={"m": 1.0, "b": 0.5})
    bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), R("damper", parameter="b"), Df("v"))
    bg.connect("F", "J")
    for name in ("mass", "damper", "v"):
        bg.connect("J", name)
    return bg


@pytest.mark.parametrize("consumer", sorted(_consumers()))
def test_every_consumer_refuses_a_result_of_a_changed_model(consumer):
    pytest.importorskip("control")
    kind, use = _consumers()[consumer]
    bg = flat_msd()
    eqs, inv = state_equations(bg), inversion.invert(bg, inputs=["F"], outputs=["v"])
    use(eqs, inv)  # fresh: accepted
    bg.replace("damper", R("damper", parameter="k_new"))
    with pytest.raises(StaleResultError, match="state equations were derived" if kind == "eqs" else "inverted"):
        use(eqs, inv)
