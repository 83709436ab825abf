"""Singular algebraic loops of a bicausal assignment (issue 15, section 3).

The least-order paths may close a cycle of junctions whose strokes all go
one way round: the loop's Jacobian in its variables vanishes.  When the
inverse exists (det G(s) != 0 by the acausal oracle) another assignment is
found and the inverse matches G(s)^-1; when the loop constrains the outputs
by themselves, the verdict is NotInvertibleError.
"""

import itertools
import random

import numpy as np
import pytest

import inversion
from bondgraph import BondGraph, assign_causality, make_element
from bondgraph.exceptions import BondGraphError, InversionError, NotInvertibleError

from ..oracle import OracleError, linear_formulation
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


def random_model(rng):
    """A random linear bond graph with junction cycles and parallel bonds (the search of issue 15)."""
    bg = random_graph(rng)
    assign_causality(bg)
    return bg


def random_graph(rng):
    """The graph of :func:`random_model`, not validated and with no causality assigned."""
    nj = rng.randint(3, 6)
    junctions = [f"{'Z' if k == '0' else 'J'}{i}" for i, k in enumerate(rng.choice("01") for _ in range(nj))]
    elements = [(("0" if j[0] == "Z" else "1"), j) for j in junctions]
    params, bonds, counter = {}, [], itertools.count(1)
    edges = [(rng.randrange(i), i) for i in range(1, nj)]
    edges += [tuple(rng.sample(range(nj), 2)) for _ in range(rng.randint(0, 2))]
    for a, b in edges:
        bonds.append((junctions[a], junctions[b]) if rng.random() < 0.5 else (junctions[b], junctions[a]))
    for j in junctions:
        for _ in range(rng.choice([0, 1, 1, 2])):
            kind = rng.choice("CCIIR")
            name = f"{kind}{next(counter)}"
            elements.append((kind, name)); params[name] = round(rng.uniform(0.5, 2.0), 3)
            bonds.append((j, name))
    source, detector = rng.choice(["Se", "Sf"]), rng.choice(["De", "Df"])
    elements += [(source, "u"), (detector, "y")]
    bonds += [("u", rng.choice(junctions)), (rng.choice(junctions), "y")]
    return build(elements, bonds, params)


#: seeds of :func:`random_model` checked; they draw singular loops both ways
#: (121 and 137: outputs not independent through a loop)
SEEDS = range(100, 160)


def test_random_singular_loops_get_the_oracles_verdict():
    verdicts = {"inverse": 0, "not invertible": 0, "singular loop": 0, "loops": 0, "loops named": 0}
    for seed in SEEDS:
        try:
            bg = random_model(random.Random(seed))
            G = linear_formulation(bg).transfer(0.7 + 0.4j, ["u"], ["y"])
        except (BondGraphError, OracleError):
            continue
        det = abs(np.linalg.det(G))
        try:
            inv = inversion.invert(bg, ["u"], ["y"])
        except NotInvertibleError as exc:
            assert det < 1e-9, f"seed {seed}: NotInvertibleError where det G = {det:.3g}: {exc}"
            verdicts["not invertible"] += 1
            verdicts["singular loop"] += "not independent" in str(exc)
            continue
        except InversionError as exc:
            assert "loop" not in str(exc), f"seed {seed}: det G = {det:.3g}, refused: {exc}"
            continue
        assert det > 1e-9, f"seed {seed}: an inverse where det G = {det:.3g}"
        assert_inverse_agrees(inv, ["u"])
        verdicts["inverse"] += 1
        for loop in inv.causal_model.derivation.loops:  # the notes name each loop solved (issue 15, section 6)
            size = f"({len(loop)} variables together)" if len(loop) > 1 else "(one variable that depends on itself)"
            verdicts["loops named"] += any(str(loop[0]) in n and size in n for n in inv.notes)
            verdicts["loops"] += 1
    assert verdicts["inverse"] > 10 and verdicts["singular loop"] >= 2, verdicts
    assert verdicts["loops"] >= 1 and verdicts["loops named"] == verdicts["loops"], verdicts
