"""State equations that keep named intermediates print each under a name of its own.

A value substituted again (the expanded derivatives of a chain behind
derivative causality) keeps the name of the one it came from, so two
intermediates of one result can share a name: the "where" lines and the JSON
``intermediates`` must then tell them apart (``_v3``, ``_v3_2``), and what the
JSON lists must parse back, one definition after the other, to the same
equations (compared at random points with the expressions written flat).
"""

import json
import random
import sys
from pathlib import Path

import pytest
import sympy

import bondgraph.derivation
from bondgraph import state_equations
from bondgraph.intermediates import expand

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from derivative_chains import capacitor_chain, inertia_chain  # noqa: E402


@pytest.fixture
def named_chains(monkeypatch):
    monkeypatch.setattr(bondgraph.derivation, "CHAIN_FLAT_LIMIT", 50)  # keep the chain's names at 30 links


def parsed_back(data):
    """Every expression of ``as_dict`` rebuilt from its text, the intermediates parsed first, in order."""
    known = {}
    for name, text in data["intermediates"]:
        assert name not in known, f"{name} is listed twice"
        known[name] = sympy.sympify(text, locals=dict(known))
    rebuild = lambda text: sympy.sympify(text, locals=dict(known))  # noqa: E731
    return ([rebuild(e) for e in data["rhs"]], {k: rebuild(v) for k, v in data["outputs"].items()},
            {k: rebuild(v) for k, v in data["dependent"].items()})


@pytest.mark.parametrize("build", [inertia_chain, capacitor_chain], ids=["inertia", "capacitor"])
def test_intermediates_sharing_a_name_print_apart_and_parse_back(named_chains, build):
    eqs = state_equations(build(30))
    names = [str(w) for w, _ in eqs.intermediates]
    assert len(names) > len(set(names)), "the model no longer makes two intermediates of one name"
    text = str(eqs)
    where = text.split("where (in this order)\n")[1].splitlines()
    defined = [line.split(" = ")[0].strip() for line in where if line.startswith("    _")]
    assert len(defined) == len(set(defined))
    data = json.loads(eqs.to_json())
    listed = [name for name, _ in data["intermediates"]]
    # the JSON lists those of the implicit equations as derived too (the text prints them only when
    # they are left implicit): the text's are among them, in the same order
    assert [name for name in listed if name in defined] == defined
    rhs, outputs, dependent = parsed_back(data)
    rng = random.Random(7)
    point = {s: sympy.Rational(rng.randint(5, 20), 10) for e in eqs.rhs for s in e.free_symbols}
    point.update({s: sympy.Rational(rng.randint(5, 20), 10) for e in eqs.outputs.values() for s in e.free_symbols})
    by_name = {s.name: v for s, v in point.items()}

    def at(expr):
        return expr.xreplace({s: by_name[s.name] for s in expr.free_symbols})

    for mine, theirs in zip(eqs.rhs, rhs):
        assert at(expand(mine)) == at(theirs)
    for k, v in eqs.outputs.items():
        assert at(expand(v)) == at(outputs[k])
    for k, v in eqs.dependent.items():
        assert at(expand(v)) == at(dependent[k.name])
