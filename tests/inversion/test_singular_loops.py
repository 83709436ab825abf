"""Singular algebraic loops of a bicausal assignment (issue 15, section 3).

The least-order paths may close a cycle of junctions whose strokes all go
one way round: the loop's Jacobian in its variables vanishes.  When the
inverse exists (det G(s) != 0 by the acausal oracle) another assignment is
found and the inverse matches G(s)^-1; when the loop constrains the outputs
by themselves, the verdict is NotInvertibleError.
"""

import numpy as np
import pytest

import inversion
from bondgraph import BondGraph, make_element
from bondgraph.exceptions import NotInvertibleError

from ..oracle import linear_formulation
from ..test_inverse_oracle import assert_inverse_agrees


def build(elements, bonds, parameters):
    bg = BondGraph("loop", parameters=parameters)
    for kind, name in elements:
        bg.add(make_element(kind, name))
    for tail, head in bonds:
        bg.connect(tail, head)
    return bg


def junction_cycle():
    """Z1-J1-Z2-J3 cycle; the least-order path from Sf to De closes it singularly."""
    elements = [("0", "Z1"), ("1", "J1"), ("0", "Z2"), ("1", "J3"), ("C", "C1"), ("C", "C3"),
                ("I", "I3"), ("R", "R3"), ("C", "C5"), ("Sf", "Sf"), ("De", "De")]
    bonds = [("Z1", "J1"), ("Z1", "J3"), ("Z2", "J1"), ("Z2", "J3"), ("Z1", "C1"), ("J3", "C3"),
             ("Z2", "I3"), ("Z2", "R3"), ("Z2", "C5"), ("Sf", "J1"), ("Z2", "De")]
    params = {"C1": 1.2, "C3": 2.0, "I3": 0.6, "R3": 1.4, "C5": 0.8}
    return build(elements, bonds, params)


def test_junction_cycle_inverse_matches_the_oracle():
    bg = junction_cycle()
    inv = inversion.invert(bg, ["Sf"], ["De"])
    assert_inverse_agrees(inv, ["Sf"])


def parallel_pair():
    """Z1 and J1 joined by two bonds that cancel: the flow detector on Z1 reads the known source."""
    elements = [("0", "Z1"), ("1", "J1"), ("R", "R1"), ("C", "C1"), ("Sf", "Sf1"), ("Se", "Se1"),
                ("Df", "Df1")]
    bonds = [("Z1", "J1"), ("J1", "Z1"), ("Z1", "R1"), ("J1", "C1"), ("Sf1", "Z1"), ("Se1", "J1"),
             ("Z1", "Df1")]
    return build(elements, bonds, {"R1": 0.8, "C1": 0.8})


def test_outputs_fixed_by_a_singular_loop_are_not_invertible():
    bg = parallel_pair()
    G = linear_formulation(bg).transfer(0.7 + 0.4j, ["Se1"], ["Df1"])
    assert abs(np.linalg.det(G)) < 1e-12  # the oracle's verdict: Df1 does not depend on Se1
    with pytest.raises(NotInvertibleError, match="not independent.*Df1"):
        inversion.invert(bg, ["Se1"], ["Df1"])
