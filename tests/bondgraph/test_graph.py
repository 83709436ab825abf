"""Tests of bondgraph.graph: building, editing, lookup and validation of a BondGraph."""

import re

import pytest
import sympy

import bondgraph.exceptions as exc
from bondgraph import (
    C,
    GY,
    TF,
    Bond,
    BondGraph,
    I,
    MSe,
    ModelError,
    OneJunction,
    R,
    Se,
    Sf,
    ValidationError,
    ZeroJunction,
)


def simple_rc():
    bg = BondGraph("rc")
    bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
    bg.connect("u", "J")
    bg.connect("J", "R1")
    bg.connect("J", "C1")
    return bg


# ------------------------------------------------------------------ adding


def test_add_one_element_returns_it():
    bg = BondGraph()
    r = R("R1")
    assert bg.add(r) is r


def test_add_several_elements_keeps_insertion_order():
    bg = BondGraph()
    bg.add(Se("u"), OneJunction("J"), R("R1"))
    assert list(bg.elements) == ["u", "J", "R1"]


def test_add_declares_parameter_symbols_without_value():
    bg = BondGraph()
    bg.add(C("tank", parameter="A/(rho*g)"))
    assert bg.parameters == {"A": None, "rho": None, "g": None}


def test_add_keeps_declared_parameter_value():
    bg = BondGraph(parameters={"R1": 4.7})
    bg.add(R("R1"))
    assert bg.parameters == {"R1": 4.7}


def test_add_rejects_non_element():
    with pytest.raises(ModelError, match="not a bond-graph element"):
        BondGraph().add("R1")


def test_add_rejects_duplicate_element_name():
    bg = BondGraph()
    bg.add(R("R1"))
    with pytest.raises(ModelError, match="duplicate element name 'R1'"):
        bg.add(C("R1"))


@pytest.mark.parametrize("value", ["abc", [1.0]])
def test_add_parameter_rejects_non_numeric_value(value):
    with pytest.raises(ModelError, match="parameter 'k': value must be a number"):
        BondGraph().add_parameter("k", value)


@pytest.mark.parametrize("name", ["1k", "a b", "__x", 3])
def test_add_parameter_rejects_bad_name(name):
    with pytest.raises(ModelError, match="is not valid"):
        BondGraph().add_parameter(name, 1.0)


# -------------------------------------------------------------- connecting


def test_connect_names_bonds_in_sequence():
    bg = simple_rc()
    assert list(bg.bonds) == ["b1", "b2", "b3"]


def test_connect_returns_bond_pointing_tail_to_head():
    bg = BondGraph()
    bg.add(Se("u"), OneJunction("J"))
    bond = bg.connect("u", "J")
    assert isinstance(bond, Bond)
    assert (bond.tail, bond.head) == ("u", "J")


def test_connect_adds_networkx_edge_in_power_direction():
    bg = simple_rc()
    assert bg.graph.has_edge("J", "C1", key="b3")
    assert not bg.graph.has_edge("C1", "J")


def test_bond_symbols_are_named_after_the_bond():
    bond = simple_rc().bond("b2")
    assert (bond.effort, bond.flow) == (sympy.Symbol("e_b2"), sympy.Symbol("f_b2"))


def test_connect_with_explicit_name():
    bg = BondGraph()
    bg.add(Se("u"), OneJunction("J"))
    assert bg.connect("u", "J", name="drive").name == "drive"
    assert "drive" in bg.bonds


def test_automatic_name_skips_names_taken_by_hand():
    bg = BondGraph()
    bg.add(Se("u"), OneJunction("J"), R("R1"))
    bg.connect("u", "J", name="b1")
    assert bg.connect("J", "R1").name == "b2"


def test_connect_rejects_duplicate_bond_name():
    bg = simple_rc()
    bg.add(R("R2"))
    with pytest.raises(ModelError, match="duplicate bond name 'b1'"):
        bg.connect("J", "R2", name="b1")


def test_connect_rejects_unknown_element():
    bg = simple_rc()
    with pytest.raises(ModelError, match="no element named 'nowhere'"):
        bg.connect("J", "nowhere")


def test_connect_rejects_self_loop():
    bg = simple_rc()
    with pytest.raises(ModelError, match="cannot connect element 'J' to itself"):
        bg.connect("J", "J")


def test_connect_rejects_effort_to_not_at_an_end():
    bg = simple_rc()
    bg.add(R("R2"))
    with pytest.raises(ModelError, match="effort_to must be 'J' or 'R2' \\(got 'u'\\)"):
        bg.connect("J", "R2", effort_to="u")


def test_connect_stores_hand_fixed_causality():
    bg = BondGraph()
    bg.add(ZeroJunction("J"), C("C1"))
    assert bg.connect("J", "C1", effort_to="C1").effort_to == "C1"


@pytest.mark.parametrize("two_port", [TF, GY])
def test_two_port_ports_follow_the_direction(two_port):
    bg = BondGraph()
    bg.add(OneJunction("A"), two_port("T"), OneJunction("B"))
    into = bg.connect("A", "T")
    out = bg.connect("T", "B")
    assert (into.head_port, out.tail_port) == ("1", "2")


def test_two_port_rejects_wrong_port_name():
    bg = BondGraph()
    bg.add(OneJunction("A"), TF("T"))
    with pytest.raises(ModelError, match="TF 'T' has ports '1' and '2' \\(got '3'\\)"):
        bg.connect("A", "T", head_port="3")


def test_two_port_port_may_be_chosen_against_the_direction():
    bg = BondGraph()
    bg.add(OneJunction("A"), TF("T"), OneJunction("B"))
    into = bg.connect("A", "T", head_port="2")
    other = bg.connect("B", "T")          # the free port: 1
    assert (into.head_port, other.head_port) == ("2", "1")
    bg.add(OneJunction("C"))
    with pytest.raises(ModelError, match="port '1' of 'T' is already used"):
        bg.connect("C", "T", head_port="1")


def test_plain_element_rejects_named_port():
    bg = BondGraph()
    bg.add(ZeroJunction("J"), C("C1"))
    with pytest.raises(ModelError, match="element 'C1' has no named ports"):
        bg.connect("J", "C1", head_port="a")


# ---------------------------------------------------------------- removing


def test_remove_bond_keeps_elements():
    bg = simple_rc()
    bg.remove("b2")
    assert list(bg.bonds) == ["b1", "b3"]
    assert "R1" in bg.elements
    assert not bg.graph.has_edge("J", "R1")


def test_remove_element_removes_its_bonds():
    bg = simple_rc()
    bg.remove("J")
    assert bg.bonds == {}
    assert list(bg.elements) == ["u", "R1", "C1"]


def test_remove_unknown_name_raises():
    with pytest.raises(ModelError, match="nothing named 'zz' to remove"):
        simple_rc().remove("zz")


# --------------------------------------------------------------- replacing


def test_replace_same_name_keeps_bonds():
    bg = simple_rc()
    new = R("R1", parameter="r_new")
    bg.replace("R1", new)
    assert bg.element("R1") is new
    assert [b.name for b in bg.bonds_of("R1")] == ["b2"]


def test_replace_with_new_name_moves_bonds():
    bg = simple_rc()
    bg.replace("C1", I("L1"))
    assert "C1" not in bg
    bond = bg.bond("b3")
    assert (bond.tail, bond.head) == ("J", "L1")
    assert bg.graph.has_edge("J", "L1", key="b3")


def test_replace_with_new_name_moves_hand_fixed_causality():
    bg = BondGraph()
    bg.add(ZeroJunction("J"), C("C1"))
    bg.connect("J", "C1", effort_to="C1")
    bg.replace("C1", C("C9"))
    assert bg.bond("b1").effort_to == "C9"


def test_replace_rejects_name_of_other_element():
    bg = simple_rc()
    with pytest.raises(ModelError, match="duplicate element name 'R1'"):
        bg.replace("C1", C("R1"))


def test_replace_unknown_element_raises():
    with pytest.raises(ModelError, match="no element named 'zz'"):
        simple_rc().replace("zz", R("zz"))


# ------------------------------------------------------------------ copying


def test_copy_has_same_elements_and_bonds():
    bg = simple_rc()
    new = bg.copy()
    assert list(new.elements) == list(bg.elements)
    assert {n: (b.tail, b.head) for n, b in new.bonds.items()} == {
        n: (b.tail, b.head) for n, b in bg.bonds.items()
    }


def test_copy_is_independent_of_structure_changes():
    bg = simple_rc()
    new = bg.copy()
    new.remove("R1")
    new.add(R("R2"))
    assert "R1" in bg and "R2" not in bg
    assert len(bg.bonds) == 3


def test_copy_bonds_are_independent_objects():
    bg = simple_rc()
    new = bg.copy()
    new.bond("b3").effort_to = "C1"
    assert bg.bond("b3").effort_to is None


def test_copy_continues_bond_numbering():
    new = simple_rc().copy()
    new.add(R("R2"))
    assert new.connect("J", "R2").name == "b4"


def test_copy_keeps_parameters_and_functions():
    bg = BondGraph(parameters={"k": 2.0}, functions=["phi"])
    new = bg.copy()
    new.add_parameter("m", 1.0)
    assert new.parameters == {"k": 2.0, "m": 1.0}
    assert bg.parameters == {"k": 2.0}
    assert new.functions == {"phi"}


# ------------------------------------------------------------------- lookup


def test_getitem_finds_elements_and_bonds():
    bg = simple_rc()
    assert bg["R1"].name == "R1"
    assert bg["b2"].name == "b2"


@pytest.mark.parametrize("name, expected", [("R1", True), ("b1", True), ("zz", False)])
def test_contains_elements_and_bonds(name, expected):
    assert (name in simple_rc()) is expected


def test_element_lookup_unknown_raises():
    with pytest.raises(ModelError, match="no element named 'zz'"):
        simple_rc().element("zz")


def test_bond_lookup_unknown_raises():
    with pytest.raises(ModelError, match="no bond named 'b9'"):
        simple_rc().bond("b9")


def test_iteration_yields_elements_in_order():
    assert [e.name for e in simple_rc()] == ["u", "J", "R1", "C1"]


def test_len_counts_elements():
    assert len(simple_rc()) == 4


def test_bonds_of_in_creation_order():
    bg = BondGraph()
    bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
    bg.connect("J", "R1")
    bg.connect("u", "J")
    bg.connect("J", "C1")
    assert [b.name for b in bg.bonds_of("J")] == ["b1", "b2", "b3"]


def test_bonds_mapping_is_a_copy():
    bg = simple_rc()
    bg.bonds.clear()
    assert len(bg.bonds) == 3


def test_bond_other_end():
    bond = simple_rc().bond("b3")
    assert (bond.other("J"), bond.other("C1")) == ("C1", "J")


def test_elements_of_type():
    assert [e.name for e in simple_rc().elements_of_type(R, C)] == ["R1", "C1"]


def test_input_and_state_names(msd):
    assert msd.input_names() == ["F"]
    assert msd.state_names() == ["p_m", "q_k"]


def test_input_names_are_listed_once():
    bg = BondGraph()
    bg.add(MSe("F1", value="u", inputs=["u"]), MSe("F2", value="2*u", inputs=["u"]))
    assert bg.input_names() == ["u"]


# --------------------------------------------------------------- validation


def test_valid_model_validates_and_returns_itself(rc_two_stage):
    assert rc_two_stage.validate() is rc_two_stage
    assert rc_two_stage.problems() == []


def test_wrong_number_of_bonds_lists_them():
    bg = BondGraph()
    bg.add(C("C1"), ZeroJunction("J0"), ZeroJunction("J1"), ZeroJunction("J2"))
    bg.connect("J0", "C1", name="b2")
    bg.connect("J1", "C1", name="b5")
    bg.connect("J2", "C1", name="b7")
    with pytest.raises(ValidationError, match=r"element 'C1' of type C takes 1 bond \(got 3: b2, b5, b7\)"):
        bg.validate()


def test_two_port_with_one_bond_is_reported():
    bg = BondGraph()
    bg.add(OneJunction("A"), TF("T"))
    bg.connect("A", "T", name="b4")
    assert "element 'T' of type TF takes 2 bonds (got 1: b4)" in bg.problems()


def test_dangling_element_is_reported():
    bg = simple_rc()
    bg.add(Sf("s"))
    with pytest.raises(ValidationError, match="element 's' of type Sf is not connected \\(dangling\\)"):
        bg.validate()


@pytest.mark.parametrize("junction", [ZeroJunction, OneJunction])
def test_junction_with_one_bond_is_reported(junction):
    bg = BondGraph()
    bg.add(Se("u"), junction("J"))
    bg.connect("u", "J", name="b1")
    kind = junction("x").kind
    with pytest.raises(ValidationError, match=f"junction 'J' of type {kind} needs at least 2 bonds \\(got 1: b1\\)"):
        bg.validate()


def test_isolated_junction_is_reported():
    bg = simple_rc()
    bg.add(ZeroJunction("Jx"))
    assert bg.problems() == ["junction 'Jx' of type 0 needs at least 2 bonds (got 0: none)"]


def test_transformer_with_two_bonds_in_is_valid():
    # both bonds point into the TF: the second takes port 2, and the
    # relations correct its sign (power-out convention of port 2)
    bg = BondGraph()
    bg.add(OneJunction("A"), OneJunction("B"), TF("T"))
    bg.connect("A", "T", name="b1")
    bg.connect("B", "T", name="b2")
    assert (bg.bond("b1").head_port, bg.bond("b2").head_port) == ("1", "2")
    assert "TF 'T'" not in " ".join(bg.problems())


def test_unknown_symbol_in_law_is_reported():
    bg = BondGraph(parameters={"r": 1.0})
    bg.add(Se("u"), OneJunction("J"), R("R1", law="e = r*f + zz"))
    bg.connect("u", "J")
    bg.connect("J", "R1")
    with pytest.raises(ValidationError, match=r"^element 'R1' law: unknown name\(s\) zz$"):
        bg.validate()


def test_undeclared_parameter_in_law_is_reported():
    bg = BondGraph()
    bg.add(Se("u"), OneJunction("J"), R("R1", law="e = r*f"))
    bg.connect("u", "J")
    bg.connect("J", "R1")
    assert bg.problems() == ["element 'R1' law: unknown name(s) r"]


def _rc_with_law(law, functions=()):
    bg = BondGraph(parameters={"r": 1.0}, functions=functions)
    bg.add(Se("u"), OneJunction("J"), R("R1", law=law))
    bg.connect("u", "J")
    bg.connect("J", "R1")
    return bg


def test_undeclared_function_in_law_is_reported():
    law = ("e", sympy.Function("g")(sympy.Symbol("f")))
    with pytest.raises(ValidationError, match=r"element 'R1' law: unknown function 'g' \(declare it"):
        _rc_with_law(law).validate()


def test_declared_function_in_law_is_accepted():
    law = ("e", sympy.Function("g")(sympy.Symbol("f")))
    assert _rc_with_law(law, functions=["g"]).problems() == []


def test_declared_function_in_law_string_is_accepted():
    assert _rc_with_law("e = r*g(f)", functions=["g"]).problems() == []


def test_declared_function_in_law_string_without_spaces_is_accepted():
    assert _rc_with_law("e=r*g(f)", functions=["g"]).problems() == []


def test_undeclared_function_in_law_string_is_reported():
    assert _rc_with_law("e=r*g(f)").problems() == [
        "element 'R1' law: unknown function 'g' (declare it in the model's functions)"
    ]


def test_parameter_with_name_of_input_is_reported():
    bg = BondGraph(parameters={"u": 1.0})
    bg.add(Se("u"), ZeroJunction("J"), C("C1"))
    bg.connect("u", "J")
    bg.connect("J", "C1")
    (problem,) = bg.problems()
    assert re.match(r"parameter 'u' has the name of (the|an) input", problem)


def test_input_with_name_of_state_is_reported():
    bg = BondGraph()
    bg.add(Se("q_C1"), ZeroJunction("J"), C("C1"))
    bg.connect("q_C1", "J")
    bg.connect("J", "C1")
    (problem,) = bg.problems()
    assert re.match(r"name 'q_C1' is used twice \(.*input.* and state of 'C1'\)", problem)


def test_two_storage_elements_with_same_state_are_reported():
    bg = BondGraph()
    bg.add(Sf("s"), ZeroJunction("J"), C("C1", state="x", rate="f"), C("C2", state="x", rate="f"))
    for a, b in [("s", "J"), ("J", "C1"), ("J", "C2")]:
        bg.connect(a, b)
    assert bg.problems() == ["name 'x' is used twice (state of 'C1' and state of 'C2')"]


def test_two_sources_may_share_an_input_signal():
    bg = BondGraph(parameters={"k1": 1.0, "k2": 2.0})
    bg.add(MSe("F1", value="k1*u", inputs=["u"]), MSe("F2", value="k2*u", inputs=["u"]),
           OneJunction("J1"), OneJunction("J2"), I("m1"), I("m2"))
    for a, b in [("F1", "J1"), ("J1", "m1"), ("F2", "J2"), ("J2", "m2")]:
        bg.connect(a, b)
    assert bg.problems() == []


def test_validation_collects_every_problem_once():
    bg = BondGraph(parameters={"r": 1.0})
    bg.add(C("C1"), ZeroJunction("J0"), ZeroJunction("J1"), ZeroJunction("J2"),
           OneJunction("Jd"), R("R1", law="e = r*f + zz"), TF("T"), Se("u"), Sf("s"))
    bg.connect("J0", "C1", name="b2")
    bg.connect("J1", "C1", name="b5")
    bg.connect("J2", "C1", name="b7")
    bg.connect("J0", "T", name="b8")
    bg.connect("J1", "T", name="b9")
    bg.connect("u", "J0", name="b10")
    bg.connect("J2", "R1", name="b11")
    with pytest.raises(ValidationError) as info:
        bg.validate()
    problems = info.value.problems
    assert sorted(problems) == sorted([
        "element 'C1' of type C takes 1 bond (got 3: b2, b5, b7)",
        "junction 'Jd' of type 1 needs at least 2 bonds (got 0: none)",
        "element 'R1' law: unknown name(s) zz",
        "element 's' of type Sf is not connected (dangling)",
    ])
    assert str(info.value).startswith("4 problems: ")


def test_validation_error_is_a_value_error():
    bg = BondGraph()
    bg.add(C("C1"))
    with pytest.raises(ValueError, match="dangling"):
        bg.validate()


@pytest.mark.parametrize(
    "cls",
    [exc.ModelError, exc.ValidationError, exc.ExpressionError, exc.ModelFileError,
     exc.CausalityError, exc.CausalConflict, exc.AlgebraicLoopError, exc.LawInversionError,
     exc.EquationError, exc.InversionError, exc.NotInvertibleError],
)
def test_exceptions_subclass_value_error_and_root(cls):
    assert issubclass(cls, ValueError)
    assert issubclass(cls, exc.BondGraphError)


# ------------------------------------------------------------------- display


def test_repr_counts_elements_and_bonds():
    assert repr(simple_rc()) == "<BondGraph 'rc': 4 elements, 3 bonds>"


def test_str_lists_elements_and_bonds():
    text = str(simple_rc())
    assert "R      R1" in text
    assert "b3: J -> C1" in text
