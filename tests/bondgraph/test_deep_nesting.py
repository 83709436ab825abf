"""A result nested deeper than sympy can traverse is a clear EquationError, not a RecursionError.

A long chain of substitutions (the inverse of a long ladder) makes an
exact explicit result that nests a few levels per element, past Python's
recursion limit in sympy's own traversals (the solutions of long algebraic
loops keep named intermediates instead, tests/bondgraph/test_algebraic_loops.py).
Building one takes minutes, so the entry points are shown to turn the
RecursionError into the toolkit's error by making the first step of each
raise it.
"""

import pytest

import bondgraph.causal_model
import bondgraph.equations
import inversion
from bondgraph import BondGraph, Df, EquationError, I, OneJunction, R, Se, state_equations


def _mass():
    bg = BondGraph("deep")
    bg.add(Se("F"), OneJunction("J"), I("m"), R("b"), Df("v"))
    for a, b in [("F", "J"), ("J", "m"), ("J", "b"), ("J", "v")]:
        bg.connect(a, b)
    return bg


def _too_deep(*args, **kwargs):
    raise RecursionError("maximum recursion depth exceeded")


@pytest.mark.parametrize("entry, target", [
    (lambda bg: state_equations(bg), (bondgraph.causal_model.CausalModel, "regular", classmethod(_too_deep))),
    (lambda bg: inversion.invert(bg, ["F"], ["v"]),
     (bondgraph.causal_model.CausalModel, "of", classmethod(_too_deep))),
    (lambda bg: inversion.analyze(bg, ["F"], ["v"]),
     (bondgraph.causal_model.CausalModel, "of", classmethod(_too_deep))),
], ids=["state_equations", "invert", "analyze"])
def test_recursion_in_sympy_becomes_a_named_equation_error(entry, target, monkeypatch):
    monkeypatch.setattr(*target)
    with pytest.raises(EquationError, match="of 'deep': the expressions nest deeper than sympy can traverse"):
        entry(_mass())


def test_ordinary_models_are_untouched():
    assert state_equations(_mass()).rhs
