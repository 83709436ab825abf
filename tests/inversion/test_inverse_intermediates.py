"""The inverse model and the report of a chain whose values keep named intermediates (issue 20).

Above ``bondgraph.derivation.CHAIN_FLAT_LIMIT`` (a chain of some 300+
transformers) the inverse's expressions refer to named intermediate values;
here the limit is lowered so that chains of a few tens of links keep them.
Every consumer must see through them: the orders (``v`` needs ``dv/dt``), the
known inputs, the "where" lines of the text, the JSON (which must parse back),
``with_output``, ``simplified``, ``to_plain``.

Three routes that share no code with what is checked: the closed form of a
pure chain (derived by hand below), the acausal linear oracle's G(s)^-1, and
the same model derived flat (the default limit).

The pure chain ``Se u -> 1 J0 (I m0) -> TF T1 -> 1 J1 -> ... -> TF Tn -> 1 Jn
(R Rl, Df v)``, with TF ``e1 = T e2, f2 = T f1`` (port 1 towards u): the flow
grows by each ratio towards v, so the mass's flow is ``v/P`` with ``P = T1
... Tn``, ``p_m0 = m0 v / P``; the effort at Jn is ``Rl v`` and grows by each
ratio towards u, so ``u = m0 d(v/P)/dt + P Rl v = m0 v'/P + P Rl v``.
"""

import random
import sys
import types
from pathlib import Path

import pytest
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

import bondgraph.derivation
import inversion
from bondgraph import MTF, C, BondGraph, Df, I, OneJunction, R, Se, Sf, TF, ZeroJunction, t
from bondgraph.intermediates import Intermediate, atoms_within, expand, has_intermediates
from inversion.notation import derivative_notation

from ..test_inverse_oracle import assert_inverse_agrees

REPO = Path(__file__).resolve().parents[2]

#: a limit that makes a chain of a few tens of links keep its named values
KEEP = 10


def _benchmark_builders():
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        import algebraic_loops
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    return algebraic_loops


transformer_chain = _benchmark_builders().transformer_chain

v = sympy.Function("v")(t)
Rl, m0 = sympy.symbols("Rl m0")


def ratio_product(n):
    return sympy.Mul(*sympy.symbols(f"T1:{n + 1}"))


def closed_form(n):
    """u, p_m0 and the flow of u of the pure chain, by hand (module docstring)."""
    P = ratio_product(n)
    return {"u": m0 * v.diff(t) / P + P * Rl * v, "p_m0": m0 * v / P, "u.flow": v / P}


def same(a, b):
    return sympy.cancel(sympy.expand(a - b)) == 0


def keeping(n=30, build=transformer_chain):
    """*build(n)* inverted with the chain's values kept named, and the same model inverted flat."""
    flat = inversion.invert(build(n), ["u"], ["v"])
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(bondgraph.derivation, "CHAIN_FLAT_LIMIT", KEEP)
        kept = inversion.invert(build(n), ["u"], ["v"])
    return kept, flat


def parse_back(d, texts):
    """*texts* of the JSON *d* parsed as a program would: names, then the intermediates in order."""
    names = {n: sympy.Symbol(n) for n in d["names"]["symbols"]}
    names |= {f: sympy.Function(f) for f in d["names"]["functions"]}
    for name, text in d["intermediates"]:
        assert name not in names, f"{name} shadows a name of the model"
        names[name] = sympy.parse_expr(text, names)
    return [sympy.parse_expr(text, names) for text in texts]


def json_expressions(d):
    """(key, text) of every expression string of an inverse model's JSON."""
    out = [(("inputs", k), x) for k, x in d["inputs"].items()]
    out += [(("port", s, k), x) for s, pv in d["port_variables"].items() for k, x in pv.items()]
    out += [(("states", k), x) for k, x in d["states"].items()]
    out += [(("zero_dynamics", k), x) for k, x in d["zero_dynamics"].items()]
    return out


def model_expressions(inv):
    out = {("inputs", k): e for k, e in inv.inputs.items()}
    out |= {("port", s, k): e for s, pv in inv.port_variables.items() for k, e in pv.items()}
    out |= {("states", k): e for k, e in inv.states.items()}
    out |= {("zero_dynamics", str(z)): e for z, e in inv.zero_dynamics.items()}
    return out


# ------------------------------------------------------------------ the pure chain


@pytest.fixture(scope="module")
def chain30():
    return keeping(30)


def test_kept_chain_is_the_closed_form(chain30):
    kept, _ = chain30
    assert has_intermediates(list(kept.inputs.values()))  # what this file is about
    want = closed_form(30)
    assert same(expand(kept.inputs["u"]), want["u"])
    assert same(expand(kept.states["p_m0"]), want["p_m0"])
    assert same(expand(kept.port_variables["u"]["flow"]), want["u.flow"])


def test_orders_see_through_intermediates(chain30):
    kept, flat = chain30
    assert kept.orders == flat.orders == {"v": 1}
    assert kept.signal_orders() == [("v", 1)]
    assert [k for k, _ in kept.ordered_derivative_symbols()] == [("v", 0), ("v", 1)]
    assert inversion.inverse.derivative_order(kept.inputs["u"], v) == 1
    text = str(kept)
    assert "v must be differentiable 1 time" in text and "without derivatives" not in text


def test_text_lists_each_intermediate_it_uses_before_use(chain30):
    kept, _ = chain30
    lines = str(kept).splitlines()
    at = lines.index("  where (in this order)")
    defined = {}
    names = {str(s): s for s in kept.inputs["u"].free_symbols} | {"v": sympy.Function("v")}
    for line in lines[at + 1:]:
        name, text = line.strip().split(" = ", 1)
        defined[name] = names[name] = sympy.parse_expr(text, names)  # uses only names before it
    u_text = next(line for line in lines if line.startswith("  u = ")).split(" = ", 1)[1]
    assert same(sympy.parse_expr(u_text, names), closed_form(30)["u"])
    p_text = next(line for line in lines if line.startswith("  (state) p_m0 = ")).split(" = ", 1)[1]
    assert same(sympy.parse_expr(p_text, names), closed_form(30)["p_m0"])


def test_flat_models_print_as_before(chain30):
    _, flat = chain30
    assert "where" not in str(flat)
    d = flat.as_dict()
    assert d["intermediates"] == [] and d["inputs"]["u"] == sympy.sstr(flat.inputs["u"])


def test_json_parses_back_to_the_values(chain30):
    kept, flat = chain30
    d = kept.as_dict()
    assert d["intermediates"] and d["names"]["functions"] == ["v"]
    keys, texts = zip(*json_expressions(d))
    for key, parsed in zip(keys, parse_back(d, texts)):
        assert same(parsed, model_expressions(flat)[key]), key


def test_report_is_right_through_intermediates(chain30):
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(bondgraph.derivation, "CHAIN_FLAT_LIMIT", KEEP)
        report = inversion.analyze(transformer_chain(30), inputs=["u"], outputs=["v"])
    assert has_intermediates([report.inverse.inputs["u"]])
    text = str(report)
    assert "v must be differentiable 1 time" in text and "where (in this order)" in text
    assert report.orders == {"v": 1} and report.lie.relative_degrees == [1]
    d = report.as_dict()
    assert d["intermediates"] == d["inverse_model"]["intermediates"] != []
    (u,) = parse_back(d["inverse_model"] | {"intermediates": d["intermediates"]}, [d["inverse"]["u"]])
    assert same(u, closed_form(30)["u"])


def test_latex_and_html_define_the_intermediates(chain30):
    kept, _ = chain30
    latex = kept._repr_latex_()
    named = kept.intermediate_names()
    used = named.lines_for([kept.inputs["u"], kept.states["p_m0"]])
    assert used and all(named.latex_names()[symbol] + " &=" in latex for symbol, _ in used)
    assert "named intermediate values" in kept._repr_html_()


def test_prime_notation_reaches_the_definitions(chain30):
    kept, _ = chain30
    with derivative_notation("prime"):
        text = str(kept)
    assert "Derivative" not in text and "v'" in text


def test_to_plain_replaces_derivatives_inside_intermediates(chain30):
    kept, _ = chain30
    symbols = kept.derivative_symbols()
    plain = expand(kept.to_plain(kept.inputs["u"]))
    assert not atoms_within([plain], sympy.Derivative, sympy.core.function.AppliedUndef)
    want = closed_form(30)["u"].xreplace({v.diff(t): symbols[("v", 1)]}).xreplace({v: symbols[("v", 0)]})
    assert same(plain, want)


def test_with_output_through_intermediates(chain30):
    kept, flat = chain30
    changed = kept.with_output("v", "p_m0/m0", "w")  # w = v/P: then u = m0 w' + P^2 Rl w
    w = sympy.Function("w")(t)
    P = ratio_product(30)
    assert changed.orders == {"w": 1}
    assert same(expand(changed.inputs["u"]), m0 * w.diff(t) + P**2 * Rl * w)
    reference = flat.with_output("v", "p_m0/m0", "w")
    for key, e in model_expressions(changed).items():
        assert same(expand(e), model_expressions(reference)[key]), key


def test_simplified_keeps_intermediates_and_values(chain30):
    kept, _ = chain30
    simpler = kept.simplified()
    assert has_intermediates([simpler.inputs["u"]])
    assert same(expand(simpler.inputs["u"]), closed_form(30)["u"])
    assert simpler.orders == {"v": 1}


# ------------------------------------------------------------------ known inputs inside intermediates


def chain_with_load_at_the_end(n):
    bg = transformer_chain(n)
    bg.add(Se("d"))
    bg.connect("d", f"J{n}")
    return bg


def test_known_input_inside_intermediates_is_needed():
    kept, flat = keeping(30, chain_with_load_at_the_end)
    assert not any(e.has(sympy.Function("d")(t)) for e in kept.inputs.values())  # only inside one
    assert kept.known_input_orders == flat.known_input_orders == {"d": 0}
    assert kept.known_inputs_description() == flat.known_inputs_description()
    assert "known input d is used without derivatives" in str(kept)
    assert kept.signal_orders() == [("v", 1), ("d", 0)]
    P = ratio_product(30)
    assert same(expand(kept.inputs["u"]), closed_form(30)["u"] - P * sympy.Function("d")(t))


def lever_chain(n):
    """``Se E -> MTF M (ratio r, the input) -> 1 J0 (I m0) -> TF T1 -> ... -> 1 Jn (R Rl, Df v)``."""
    bg = BondGraph(f"lever_chain_{n}", parameters={"m0": 1.0, "Rl": 1.0})
    bg.add(Se("E"), MTF("M", parameter="r", inputs=["r"]), OneJunction("J0"), I("m0"))
    for a, b in [("E", "M"), ("M", "J0"), ("J0", "m0")]:
        bg.connect(a, b)
    previous = "J0"
    for k in range(1, n + 1):
        bg.add(TF(f"T{k}"), OneJunction(f"J{k}"))
        bg.add_parameter(f"T{k}", 1.1)
        bg.connect(previous, f"T{k}")
        bg.connect(f"T{k}", f"J{k}")
        previous = f"J{k}"
    bg.add(R("Rl"), Df("v"))
    bg.connect(previous, "Rl")
    bg.connect(previous, "v")
    return bg


def test_conditions_through_intermediates():
    # E = r e_J0 with e_J0 the chain's u (module docstring): r = E/u, where u != 0
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(bondgraph.derivation, "CHAIN_FLAT_LIMIT", KEEP)
        report = inversion.analyze(lever_chain(30), ["r"], ["v"])
    inverse, u, E = report.inverse, closed_form(30)["u"], sympy.Function("E")(t)
    assert has_intermediates([inverse.conditions["r"]])
    assert same(expand(inverse.inputs["r"]), E / u) and same(expand(inverse.conditions["r"]), -u)
    text = str(report)
    condition_line = next(line for line in text.splitlines() if "(exists where" in line)
    where = text.splitlines().index("  where (in this order)")
    defined = [line.split(" = ")[0].strip() for line in text.splitlines()[where + 1:] if line.startswith("    _")]
    assert {str(s) for s in sympy.sympify(condition_line.split("where ")[1].split(" != 0")[0]).free_symbols
            if str(s).startswith("_")} <= set(defined)
    d = report.as_dict()
    (slope,) = parse_back(d["inverse_model"], [d["conditions"]["r"].removesuffix(" != 0")])
    assert same(slope, -u)


# ------------------------------------------------------------------ random chains: JSON round trip, oracle


def random_chain(n, seed):
    """A chain of *n* transformers with, at random junctions, a damper, a load (known effort) or an
    inertia on a 0-junction fed by a known flow (its derivative then enters the inverse)."""
    rng = random.Random(seed)
    bg = BondGraph(f"chain_{n}_{seed}", parameters={"m0": 1.0, "Rl": 1.5})
    bg.add(Se("u"), OneJunction("J0"), I("m0"))
    bg.connect("u", "J0")
    bg.connect("J0", "m0")
    previous = "J0"
    for k in range(1, n + 1):
        bg.add(TF(f"T{k}"), OneJunction(f"J{k}"))
        bg.add_parameter(f"T{k}", round(rng.uniform(0.5, 2.0), 3))
        bg.connect(previous, f"T{k}")
        bg.connect(f"T{k}", f"J{k}")
        previous = f"J{k}"
        kind = rng.choice(["", "", "R", "Se", "I", "C"])
        if kind == "R":
            bg.add(R(f"R{k}"))
            bg.add_parameter(f"R{k}", round(rng.uniform(0.5, 2.0), 3))
            bg.connect(f"J{k}", f"R{k}")
        elif kind == "Se":
            bg.add(Se(f"d{k}"))
            bg.connect(f"d{k}", f"J{k}")
        elif kind == "I":
            bg.add(ZeroJunction(f"Z{k}"), I(f"L{k}"), Sf(f"s{k}"))
            bg.add_parameter(f"L{k}", round(rng.uniform(0.5, 2.0), 3))
            for a, b in [(f"J{k}", f"Z{k}"), (f"Z{k}", f"L{k}"), (f"s{k}", f"Z{k}")]:
                bg.connect(a, b)
        elif kind == "C":  # a spring in series: zero dynamics
            bg.add(C(f"K{k}"))
            bg.add_parameter(f"K{k}", round(rng.uniform(0.5, 2.0), 3))
            bg.connect(f"J{k}", f"K{k}")
    bg.add(R("Rl"), Df("v"))
    bg.connect(previous, "Rl")
    bg.connect(previous, "v")
    return bg


@settings(max_examples=6, deadline=None)
@given(n=st.integers(2, 28), seed=st.integers(0, 10**6), keep=st.booleans())
def test_random_chains_round_trip_and_agree(n, seed, keep):
    flat = inversion.invert(random_chain(n, seed), ["u"], ["v"])
    if keep:
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(bondgraph.derivation, "CHAIN_FLAT_LIMIT", KEEP)
            inv = inversion.invert(random_chain(n, seed), ["u"], ["v"])
    else:
        inv = flat
    # the same facts as the flat derivation
    assert inv.orders == flat.orders
    assert inv.known_input_orders == flat.known_input_orders
    assert inv.known_inputs_description() == flat.known_inputs_description()
    # the JSON parses back to the values (each intermediate in order, then the expressions)
    d = inv.as_dict()
    assert bool(d["intermediates"]) == has_intermediates(list(model_expressions(inv).values()))
    keys, texts = zip(*json_expressions(d))
    reference = model_expressions(flat)
    for key, parsed in zip(keys, parse_back(d, texts)):
        assert same(parsed, reference[key]), key
    # the acausal oracle: the expanded inverse is G(s)^-1, known inputs held at zero
    expanded = types.SimpleNamespace(graph=inv.graph, outputs=inv.outputs, output_functions=inv.output_functions,
                                     inputs={k: expand(e) for k, e in inv.inputs.items()},
                                     zero_dynamics={z: expand(e) for z, e in inv.zero_dynamics.items()})
    assert_inverse_agrees(expanded, ["u"], others=list(inv.known_inputs), seed=seed % 97)


# ------------------------------------------------------------------ names of their own


def test_intermediates_sharing_a_name_print_under_names_of_their_own():
    from inversion.notation import IntermediateNames

    x, y = sympy.symbols("x y")
    clash = sympy.Symbol("_v1")  # a model may name a parameter so
    inner = Intermediate(x**3 + x + clash, "v1")
    outer = Intermediate(inner**2 + inner + y, "v1")
    e = 2 * outer + clash
    named = IntermediateNames([e])
    assert [str(s) for s, _ in named.lines] == ["_v1_2", "_v1_3"]
    names = {"x": x, "y": y, "_v1": clash}
    for symbol, definition in named.lines:
        names[str(symbol)] = sympy.parse_expr(sympy.sstr(definition), names)
    assert same(sympy.parse_expr(sympy.sstr(named.show(e)), names), expand(e))


# ------------------------------------------------------------------ the report quotes the paths the inverse uses


def test_report_quotes_the_path_set_the_inverse_used():
    from .test_singular_loops import junction_cycle

    bg = junction_cycle()  # the least-order path closes a singular loop: invert takes another
    report = inversion.analyze(bg, ["Sf"], ["De"])
    inverse = inversion.invert(bg, ["Sf"], ["De"])
    assert report.inverse is not None
    assert [p.elements for p in report.path_set.paths] == [p.elements for p in inverse.path_set.paths]
    assert report.as_dict()["paths"][0]["elements"] == inverse.path_set.paths[0].elements
    assert report.zero_dynamics_dimension == len(report.inverse.zero_dynamics) == 2
    assert report.orders == inverse.orders
    assert any("other disjoint paths" in note for note in report.notes)
    assert "inverse model:" in str(report)


# ------------------------------------------------------------------ one long chain, default limits


def test_chain_of_400_reports_through_its_intermediates():
    report = inversion.analyze(transformer_chain(400), inputs=["u"], outputs=["v"])
    inverse = report.inverse
    assert inverse is not None and has_intermediates([inverse.inputs["u"]])
    text = str(report)
    assert "v must be differentiable 1 time" in text and "where (in this order)" in text
    d = report.as_dict()
    (u,) = parse_back(d["inverse_model"], [d["inverse"]["u"]])
    assert same(u, closed_form(400)["u"])


# ------------------------------------------------------------------ the command line


def test_report_command_text_and_json(tmp_path, monkeypatch, capsys):
    import json

    from inversion.cli import main

    path = tmp_path / "chain.toml"
    transformer_chain(30).save(path)
    monkeypatch.setattr(bondgraph.derivation, "CHAIN_FLAT_LIMIT", KEEP)
    assert main(["report", str(path), "--inputs", "u", "--outputs", "v"]) == 0
    text = capsys.readouterr().out
    assert "v must be differentiable 1 time" in text and "where (in this order)" in text
    assert main(["report", str(path), "--inputs", "u", "--outputs", "v", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["orders"] == {"v": 1} and d["intermediates"]
    (u,) = parse_back(d["inverse_model"], [d["inverse"]["u"]])
    assert same(u, closed_form(30)["u"])
