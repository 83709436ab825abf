"""No refusal where the answer exists (issue 15: the last refusals of the random-model search).

Each reproducer is a model the toolkit refused although the acausal oracle
(``tests/oracle.py``) says the answer exists; it is built here element by
element and checked against the oracle's G(s) (forward) and G(s)^-1
(inverse) at random complex frequencies.  The class test runs the search's
generator over a fixed range of seeds: no refusal where det G(s) != 0.
"""

import random

import numpy as np
import pytest

import inversion
from bondgraph import assign_causality, state_equations
from bondgraph.exceptions import CausalConflict, NotInvertibleError, ValidationError
from bondgraph.elements import Junction

from ..oracle import OracleError, linear_formulation
from ..test_inverse_oracle import assert_forward_agrees, assert_inverse_agrees
from .test_singular_loops import build, random_graph


def check_causality(bg, ca):
    """Every junction has exactly one strong and one weak bond; every bond both strokes."""
    for element in bg:
        if not isinstance(element, Junction):
            continue
        bonds = bg.bonds_of(element.name)
        common, summed = element.common, element.summed
        strong = [b for b in bonds if ca.receives(element.name, b.name, common)]
        weak = [b for b in bonds if not ca.receives(element.name, b.name, summed)]
        assert len(strong) == 1 and len(weak) == 1, (element.name, strong, weak)
    assert ca.is_complete


def same_effort_junction_pair():
    """Four 0-junctions joined directly (one effort) and two 1-junctions each joined to two of them.

    SCAP's first free choices leave no stroke for junction Z4; an earlier
    choice taken the other way gives a causality (a regular loop through
    J3, Z1 and Z4).  Before, a stroke tried and undone left Z4 marked as
    conflicting, so the second, real conflict there went unseen and the
    assignment came out with two strokes imposing Z4's effort.
    """
    elements = [("0", "Z0"), ("0", "Z1"), ("0", "Z2"), ("1", "J3"), ("0", "Z4"), ("1", "J5"),
                ("R", "R1"), ("C", "C2"), ("R", "R3"), ("C", "C4"), ("Sf", "u"), ("De", "y")]
    bonds = [("Z1", "Z0"), ("Z1", "Z2"), ("J3", "Z1"), ("Z1", "Z4"), ("J5", "Z0"), ("J3", "Z4"),
             ("Z1", "J5"), ("Z2", "R1"), ("J3", "C2"), ("J5", "R3"), ("J5", "C4"), ("u", "Z4"),
             ("Z4", "y")]
    return build(elements, bonds, {"R1": 0.8, "C2": 1.3, "R3": 1.7, "C4": 0.6})


def test_scap_goes_back_on_a_free_choice_that_leaves_a_junction_without_causality():
    bg = same_effort_junction_pair()
    ca = assign_causality(bg)
    check_causality(bg, ca)
    assert sorted(ca.integral) == ["C2", "C4"]
    assert state_equations(bg).explicit
    assert_forward_agrees(bg, ["u"], ["y"])
    assert_inverse_agrees(inversion.invert(bg, ["u"], ["y"]), ["u"])


@pytest.mark.parametrize("kind, common, circulating", [("0", "effort", "flow"), ("1", "flow", "effort")])
def test_a_loop_of_like_junctions_is_refused_naming_the_loop(kind, common, circulating):
    """Two 0-junctions (1-junctions) joined by two bonds: the flow (effort) round them is free."""
    source, storage = ("Se", "C") if kind == "0" else ("Sf", "I")
    elements = [(kind, "A"), (kind, "B"), (source, "u"), (storage, "S1"), ("R", "R1")]
    bonds = [("A", "B"), ("B", "A"), ("u", "A"), ("A", "S1"), ("B", "R1")]
    bg = build(elements, bonds, {"S1": 1.2, "R1": 0.7})
    # the oracle's verdict: the model's equations are singular (no unique response to u)
    pencil = linear_formulation(bg).pencil(0.7 + 0.4j)
    assert np.linalg.svd(pencil, compute_uv=False).min() < 1e-12
    with pytest.raises(CausalConflict, match=(
            f"{kind}-junctions [AB], [AB] form a loop of bonds \\(b[12], b[12]\\) with no element on it: "
            f"they share one {common}, so the {circulating} circulating round the loop is not determined")):
        assign_causality(bg)
    report = assign_causality(bg, on_conflict="report")
    assert any("form a loop of bonds" in str(c) for c in report.conflicts)


def pair_on_a_sourced_junction():
    """Z2 and J0 joined by two bonds pointing opposite ways: their contributions cancel exactly.

    SCAP keeps I3 (on Z2, beside the flow source) integral and closes a loop
    of gain 1 through the pair; the model's answer has I3 dependent (its
    flow is the source's), and R1 takes effort from J0 (zero: the detector's).
    """
    elements = [("1", "J0"), ("0", "Z1"), ("0", "Z2"), ("R", "R1"), ("I", "I2"), ("I", "I3"),
                ("Sf", "u"), ("Df", "y")]
    bonds = [("Z1", "J0"), ("Z2", "J0"), ("J0", "Z2"), ("Z1", "R1"), ("Z1", "I2"), ("Z2", "I3"),
             ("u", "Z2"), ("J0", "y")]
    return build(elements, bonds, {"R1": 1.3, "I2": 0.7, "I3": 1.9})


def test_a_cancelling_pair_gets_explicit_state_equations_and_the_oracles_verdict():
    bg = pair_on_a_sourced_junction()
    eqs = state_equations(bg)
    assert eqs.explicit, eqs.notes
    assert [str(s) for s in eqs.states] == ["p_I2"]
    assert_forward_agrees(bg, ["u"], ["y"])
    # y does not depend on u (the oracle: det G = 0): a verdict, not a limitation
    G = linear_formulation(bg).transfer(0.7 + 0.4j, ["u"], ["y"])
    assert abs(np.linalg.det(G)) < 1e-12
    with pytest.raises(NotInvertibleError, match="not independent"):
        inversion.invert(bg, ["u"], ["y"])


def pair_in_a_chain():
    """A chain of junctions with a cancelling pair J2 = Z3, a capacitor in derivative causality at the source."""
    elements = [("0", "Z0"), ("0", "Z1"), ("1", "J2"), ("0", "Z3"), ("0", "Z4"), ("1", "J5"),
                ("I", "I1"), ("I", "I2"), ("R", "R3"), ("I", "I4"), ("I", "I5"), ("C", "C6"),
                ("C", "C7"), ("C", "C8"), ("Se", "u"), ("De", "y")]
    bonds = [("Z0", "Z1"), ("J2", "Z1"), ("J2", "Z3"), ("Z0", "Z4"), ("Z4", "J5"), ("Z3", "J2"),
             ("Z0", "I1"), ("Z1", "I2"), ("J2", "R3"), ("Z3", "I4"), ("Z4", "I5"), ("Z4", "C6"),
             ("J5", "C7"), ("J5", "C8"), ("u", "J5"), ("Z1", "y")]
    params = {"I1": 0.9, "I2": 1.4, "R3": 0.6, "I4": 1.1, "I5": 1.7, "C6": 0.8, "C7": 1.2, "C8": 0.5}
    return build(elements, bonds, params)


def test_a_cancelling_pair_in_a_chain_is_derived_forward_and_inverted():
    bg = pair_in_a_chain()
    eqs = state_equations(bg)
    assert eqs.explicit, eqs.notes
    assert "q_C8" not in map(str, eqs.states) and "p_I4" not in map(str, eqs.states)
    assert_forward_agrees(bg, ["u"], ["y"])
    assert_inverse_agrees(inversion.invert(bg, ["u"], ["y"]), ["u"])


#: seeds of the search's generator checked (they hold the reproducers 195 and 237 and 60 others)
SEEDS = range(180, 245)


def test_no_refusal_where_the_oracle_has_the_answer():
    """Random junction structures (cycles, parallel pairs): forward and inverse wherever they exist."""
    counts = {"ill-posed": 0, "forward": 0, "inverse": 0, "not invertible": 0}
    for seed in SEEDS:
        bg = random_graph(random.Random(seed))
        try:
            bg.validate()
        except ValidationError:
            continue  # not a bond graph (a junction with one bond)
        try:
            G = linear_formulation(bg).transfer(0.7 + 0.4j, ["u"], ["y"])
        except OracleError:  # no unique response: no causality may claim one
            counts["ill-posed"] += 1
            try:
                assert not state_equations(bg).explicit, f"seed {seed}: explicit equations of an ill-posed model"
            except CausalConflict:
                pass
            continue
        eqs = state_equations(bg)
        assert eqs.explicit, f"seed {seed}: forward equations left implicit: {eqs.notes}"
        assert_forward_agrees(bg, ["u"], ["y"])
        counts["forward"] += 1
        if abs(np.linalg.det(G)) > 1e-9:
            assert_inverse_agrees(inversion.invert(bg, ["u"], ["y"]), ["u"])
            counts["inverse"] += 1
        else:
            with pytest.raises(NotInvertibleError):
                inversion.invert(bg, ["u"], ["y"])
            counts["not invertible"] += 1
    assert counts["forward"] >= 20 and counts["inverse"] >= 10 and counts["ill-posed"] >= 5, counts


def cycle_closing_on_two_capacitors():
    """A cycle Z0-J1-J4-Z3-J2 whose least-order path from u to y closes a loop of gain 1.

    The loop constrains C4's and C7's charges with y: the only regular
    assignment has C4 in derivative causality, which puts I2 there too, and
    their derivatives form a loop that cancels once its variables are
    substituted into each other (left implicit before).
    """
    elements = [("0", "Z0"), ("1", "J1"), ("1", "J2"), ("0", "Z3"), ("1", "J4"), ("I", "I1"),
                ("I", "I2"), ("R", "R3"), ("C", "C4"), ("C", "C5"), ("I", "I6"), ("C", "C7"),
                ("Sf", "u"), ("Df", "y")]
    bonds = [("Z0", "J1"), ("Z0", "J2"), ("Z3", "J2"), ("J1", "J4"), ("Z3", "J4"), ("Z0", "I1"),
             ("Z0", "I2"), ("J1", "R3"), ("J2", "C4"), ("Z3", "C5"), ("Z3", "I6"), ("J4", "C7"),
             ("u", "Z3"), ("J1", "y")]
    params = {"I1": 1.6, "I2": 0.7, "R3": 1.2, "C4": 0.9, "C5": 1.4, "I6": 0.8, "C7": 1.9}
    return build(elements, bonds, params)


def capacitor_between_copies_of_one_effort():
    """J2 joins Z0 and Z1 (one effort: they are bonded) so that C4's effort is zero; J3 and J5 a pair on Z0."""
    elements = [("0", "Z0"), ("0", "Z1"), ("1", "J2"), ("1", "J3"), ("1", "J4"), ("1", "J5"),
                ("R", "R1"), ("R", "R2"), ("R", "R3"), ("C", "C4"), ("I", "I5"), ("I", "I6"),
                ("I", "I7"), ("C", "C8"), ("I", "I9"), ("Se", "u"), ("De", "y")]
    bonds = [("Z0", "Z1"), ("J2", "Z1"), ("Z0", "J3"), ("J4", "Z0"), ("Z0", "J5"), ("J3", "J5"),
             ("Z0", "J2"), ("Z0", "R1"), ("Z0", "R2"), ("Z1", "R3"), ("J2", "C4"), ("J3", "I5"),
             ("J3", "I6"), ("J4", "I7"), ("J4", "C8"), ("J5", "I9"), ("u", "J3"), ("J3", "y")]
    params = {"R1": 0.7, "R2": 1.5, "R3": 1.1, "C4": 0.6, "I5": 1.3, "I6": 0.9, "I7": 1.8, "C8": 1.2,
              "I9": 0.5}
    return build(elements, bonds, params)


@pytest.mark.parametrize("model", [cycle_closing_on_two_capacitors, capacitor_between_copies_of_one_effort])
def test_inverses_through_a_singular_loop_and_storage_in_derivative_causality(model):
    bg = model()
    G = linear_formulation(bg).transfer(0.7 + 0.4j, ["u"], ["y"])
    assert abs(np.linalg.det(G)) > 1e-3  # the oracle: the inverse exists
    assert state_equations(bg).explicit
    assert_forward_agrees(bg, ["u"], ["y"])
    assert_inverse_agrees(inversion.invert(bg, ["u"], ["y"]), ["u"])


def test_a_singular_loop_beside_a_nonlinear_looking_one_is_still_a_verdict():
    """Two pairs on Z0 (J1's cancels, J2's doubles): the flow loop alone says y = 0 whatever u.

    The effort loop takes the derivative of a flow of the other loop, so the
    two together are not linear in their variables; each loop is judged by
    itself (before: 'a limitation of the toolkit' where the oracle's det G = 0).
    """
    elements = [("0", "Z0"), ("1", "J1"), ("1", "J2"), ("I", "I1"), ("I", "I2"), ("Se", "u"), ("Df", "y")]
    bonds = [("J1", "Z0"), ("J2", "Z0"), ("Z0", "J1"), ("J2", "Z0"), ("J1", "I1"), ("J2", "I2"),
             ("u", "J2"), ("J2", "y")]
    bg = build(elements, bonds, {"I1": 1.3, "I2": 0.8})
    assert abs(np.linalg.det(linear_formulation(bg).transfer(0.7 + 0.4j, ["u"], ["y"]))) < 1e-12
    assert_forward_agrees(bg, ["u"], ["y"])
    with pytest.raises(NotInvertibleError, match=r"not independent: the algebraic loop in f_b1, f_b3 .* 2\*y\(t\) = 0"):
        inversion.invert(bg, ["u"], ["y"])


def pair_beside_a_derivative_inertia():
    """A cancelling pair J2 = Z0: SCAP puts I2 (on J2) in derivative causality, I1 (behind Z0) integral.

    The answer is the other way round: I2 integral (its effort is the
    source's), I1 dependent (its flow is zero).
    """
    elements = [("0", "Z0"), ("0", "Z1"), ("1", "J2"), ("I", "I1"), ("I", "I2"), ("Se", "u"), ("Df", "y")]
    bonds = [("Z1", "Z0"), ("J2", "Z0"), ("Z0", "J2"), ("Z1", "I1"), ("J2", "I2"), ("u", "J2"), ("J2", "y")]
    return build(elements, bonds, {"I1": 0.9, "I2": 1.6})


def gyrator_loop_with_a_derivative_inertia():
    """A loop J0-GY1-Z1-Z5-Z4-J0 whose flows cancel through the gyrator: I7 on Z4 in derivative causality."""
    elements = [("1", "J0"), ("0", "Z1"), ("0", "Z2"), ("1", "J3"), ("0", "Z4"), ("0", "Z5"), ("GY", "GY1"),
                ("GY", "GY2"), ("C", "C3"), ("I", "I4"), ("C", "C5"), ("I", "I6"), ("I", "I7"), ("Sf", "u"),
                ("De", "y")]
    bonds = [("J0", "GY1"), ("GY1", "Z1"), ("J0", "Z2"), ("Z2", "GY2"), ("GY2", "J3"), ("Z4", "J0"),
             ("Z1", "Z5"), ("Z5", "Z4"), ("J0", "C3"), ("Z2", "I4"), ("J3", "C5"), ("Z4", "I6"), ("Z4", "I7"),
             ("u", "J3"), ("Z2", "y")]
    params = {"GY1": 1.3, "GY2": 0.7, "C3": 1.1, "I4": 0.6, "C5": 1.8, "I6": 1.2, "I7": 0.9}
    return build(elements, bonds, params)


@pytest.mark.parametrize("model", [pair_beside_a_derivative_inertia, gyrator_loop_with_a_derivative_inertia])
def test_forward_and_inverse_where_scap_puts_the_wrong_inertia_in_derivative_causality(model):
    bg = model()
    assert state_equations(bg).explicit
    assert_forward_agrees(bg, ["u"], ["y"])
    assert abs(np.linalg.det(linear_formulation(bg).transfer(0.7 + 0.4j, ["u"], ["y"]))) > 1e-3
    assert_inverse_agrees(inversion.invert(bg, ["u"], ["y"]), ["u"])
