"""Property tests: random bond graphs, valid and invalid, and random linear models.

Two families of random models are drawn by hypothesis:

* *any* graph: random element types and names (duplicates on purpose),
  random bonds (self-connections, unknown ends, wrong bond counts, dangling
  elements, strokes fixed by hand).  Every call of ``BondGraph.add``,
  ``BondGraph.connect``, ``BondGraph.validate``, ``assign_causality`` and
  ``state_equations`` must either succeed, with the invariants of a causal
  assignment checked, or raise a :class:`~bondgraph.exceptions.BondGraphError`
  whose message names an element or bond of the model; nothing may hang.
* *linear* tree-shaped graphs with numeric parameters: the toolkit's state
  equations are compared with the independent formulation of
  :mod:`tests.oracle`, in which every effort and flow is an unknown of one
  linear system.

No test here watches the clock: the work is bounded by the model sizes.
"""

import collections
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bondgraph import BondGraph, assign_causality, make_element, state_equations
from bondgraph.exceptions import BondGraphError, CausalConflict, ValidationError

from .oracle import linear_formulation

KINDS = ("Se", "Sf", "R", "C", "I", "TF", "GY", "0", "1", "De", "Df", "Dq", "Dp")
ELEMENT_NAMES = ("A", "B", "C1", "J", "K2", "M", "R1", "S", "T", "u", "w", "x", "f")
BOND_NAMES = ("b1", "b2", "k", "w")


def names_in(bg):
    """Element and bond names of *bg* and the symbols made from them."""
    names = set(bg.elements) | set(bg.bonds)
    names |= {f"{v}_{b}" for b in bg.bonds for v in "ef"}
    names |= set(bg.state_names())
    return names


def mentions(message, names):
    return any(re.search(rf"(?<![A-Za-z0-9_]){re.escape(n)}(?![A-Za-z0-9_])", message) for n in names)


def call(what, func, names, *args, **kwargs):
    """Run func; return (result, None) or (None, error) for a BondGraphError naming a name."""
    try:
        return func(*args, **kwargs), None
    except BondGraphError as error:
        message = str(error)
        assert message.strip(), f"{what}: {type(error).__name__} with an empty message"
        assert mentions(message, names), (
            f"{what}: {type(error).__name__} names no element or bond of the model "
            f"({sorted(names)}): {message}"
        )
        return None, error


# ------------------------------------------------------------------ invariants


def check_assignment(bg, ca):
    """The invariants of a complete causal assignment."""
    elements = bg.elements
    for name, bond in bg.bonds.items():
        eto, fto = ca.effort_to(name), ca.flow_to(name)
        assert eto is not None and fto is not None, f"bond {name} lacks a stroke"
        assert {eto, fto} <= {bond.tail, bond.head}
        assert eto != fto, f"ordinary bond {name} has both variables imposed on {eto}"
        if bond.effort_to is not None:
            assert eto == bond.effort_to, f"bond {name}: the stroke fixed by hand was not kept"
    for name, element in elements.items():
        bonds = bg.bonds_of(name)
        efforts_in = [b for b in bonds if ca.effort_to(b.name) == name]
        flows_in = [b for b in bonds if ca.flow_to(b.name) == name]
        kind = element.kind
        if kind == "0":
            assert len(efforts_in) == 1, f"0-junction {name} receives {len(efforts_in)} efforts"
        elif kind == "1":
            assert len(flows_in) == 1, f"1-junction {name} receives {len(flows_in)} flows"
        elif kind == "TF":
            assert len(efforts_in) == 1 and len(flows_in) == 1, f"TF {name}: one effort in, one out"
        elif kind == "GY":
            assert len(efforts_in) in (0, 2), f"GY {name}: both efforts in or both out"
        elif kind == "Se":
            assert not efforts_in, f"Se {name} receives its effort"
        elif kind == "Sf":
            assert not flows_in, f"Sf {name} receives its flow"
        elif kind in ("De", "Dp"):
            assert efforts_in, f"{kind} {name} does not receive the effort"
        elif kind in ("Df", "Dq"):
            assert flows_in, f"{kind} {name} does not receive the flow"
        elif kind == "C":
            assert (name in ca.integral) == (not efforts_in)
        elif kind == "I":
            assert (name in ca.integral) == (not flows_in)
    storage = [n for n, e in elements.items() if e.kind in ("C", "I")]
    assert sorted(ca.integral + ca.derivative) == sorted(storage)
    integrated = [n for n, e in elements.items() if e.kind in ("Dq", "Dp")]
    assert len(ca.states) == len(ca.integral) + len(integrated)


# ------------------------------------------------------------------ a. any graph


@st.composite
def chaotic_recipes(draw):
    """Random elements and random bonds: nearly always an invalid model."""
    elements = draw(st.lists(st.tuples(st.sampled_from(KINDS), st.sampled_from(ELEMENT_NAMES)),
                             min_size=1, max_size=10))
    ops = [("add", kind, name) for kind, name in elements]
    pool = [name for _, name in elements] + ["ghost"]
    for _ in range(draw(st.integers(0, 14))):
        ops.append(("connect", draw(st.sampled_from(pool)), draw(st.sampled_from(pool)),
                    draw(st.sampled_from((None, None, None, "tail", "head", "elsewhere"))),
                    draw(st.one_of(st.none(), st.none(), st.sampled_from(BOND_NAMES)))))
    return ops


@st.composite
def structured_recipes(draw):
    """A junction tree with leaves of every kind, then a few random mutations.

    Without mutations the model is valid; it may still have causal conflicts
    (two sources on one junction), derivative causality or algebraic loops.
    """
    n_junctions = draw(st.integers(1, 4))
    junctions = [f"J{k}" for k in range(n_junctions)]
    ops = [("add", draw(st.sampled_from(("0", "1"))), j) for j in junctions]
    degree = collections.Counter()
    count = collections.Counter()

    def connect(tail, head, stroke=None):
        ops.append(("connect", tail, head, stroke, None))
        degree[tail] += 1
        degree[head] += 1

    def fresh(kind):
        count[kind] += 1
        return f"{'Z' if kind == '0' else 'O' if kind == '1' else kind}{count[kind]}"

    stroke = st.sampled_from((None, None, None, None, "tail", "head"))
    for k in range(1, n_junctions):
        parent, child = junctions[draw(st.integers(0, k - 1))], junctions[k]
        a, b = (parent, child) if draw(st.booleans()) else (child, parent)
        link = draw(st.sampled_from(("bond", "bond", "TF", "GY")))
        if link == "bond":
            connect(a, b, draw(stroke))
        else:
            name = fresh(link)
            ops.append(("add", link, name))
            connect(a, name, draw(stroke))
            connect(name, b, draw(stroke))
    leaves = ("Se", "Sf", "R", "C", "I", "R", "C", "I", "De", "Df", "Dq", "Dp")
    for j in junctions:
        for _ in range(draw(st.integers(0, 3))):
            kind = draw(st.sampled_from(leaves))
            name = fresh(kind)
            ops.append(("add", kind, name))
            if kind in ("Se", "Sf"):
                connect(name, j, draw(stroke))
            else:
                connect(j, name, draw(stroke))
        while degree[j] < 2:
            name = fresh("C")
            ops.append(("add", "C", name))
            connect(j, name)
    names = [op[2] for op in ops if op[0] == "add"]
    for _ in range(draw(st.integers(0, 2))):
        mutation = draw(st.sampled_from(("bond", "self", "dangling", "duplicate", "remove", "ghost")))
        if mutation == "bond":
            ops.append(("connect", draw(st.sampled_from(names)), draw(st.sampled_from(names)), None, None))
        elif mutation == "self":
            name = draw(st.sampled_from(names))
            ops.append(("connect", name, name, None, None))
        elif mutation == "dangling":
            ops.append(("add", draw(st.sampled_from(KINDS)), "loose"))
        elif mutation == "duplicate":
            ops.append(("add", draw(st.sampled_from(KINDS)), draw(st.sampled_from(names))))
        elif mutation == "remove":
            ops.append(("remove", draw(st.sampled_from(names + ["b1", "b2"]))))
        else:
            ops.append(("connect", draw(st.sampled_from(names)), "ghost", None, "b1"))
    return ops


def graph_recipes():
    return st.one_of(structured_recipes(), chaotic_recipes())


def build_graph(ops):
    """Build a graph call by call; every refused call must name what it is about."""
    bg = BondGraph("random")
    for op in ops:
        if op[0] == "add":
            _, kind, name = op
            call(f"add {kind} {name}", bg.add, names_in(bg) | {name}, make_element(kind, name))
        elif op[0] == "remove":
            call(f"remove {op[1]}", bg.remove, names_in(bg) | {op[1]}, op[1])
        else:
            _, tail, head, stroke, bond_name = op
            effort_to = {"tail": tail, "head": head, "elsewhere": "nowhere", None: None}[stroke]
            involved = {tail, head} | ({bond_name} if bond_name else set())
            call(f"connect {tail} -> {head}", bg.connect, names_in(bg) | involved, tail, head,
                 name=bond_name, effort_to=effort_to)
    return bg


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(recipe=graph_recipes())
def test_any_graph_either_works_or_fails_with_a_named_bond_graph_error(recipe):
    bg = build_graph(recipe)
    names = names_in(bg)
    _, error = call("validate", bg.validate, names)
    if error is not None:
        assert isinstance(error, ValidationError)
        return
    ca, error = call("assign_causality", assign_causality, names, bg)
    if error is None:
        check_assignment(bg, ca)
    reported, _ = call("assign_causality(on_conflict='report')", assign_causality, names, bg,
                       on_conflict="report")
    if reported is not None:
        for conflict in reported.conflicts:
            assert isinstance(conflict, CausalConflict)
            assert mentions(str(conflict), names), str(conflict)
        if not reported.conflicts:
            check_assignment(bg, reported)
    if error is None:
        eqs, _ = call("state_equations", state_equations, names, ca)
        if eqs is not None:
            assert [s.name for s in eqs.states] == ca.states
            assert len(eqs.rhs) == len(eqs.states)


def test_random_graphs_cover_valid_and_invalid_models():
    """The recipe strategy reaches every outcome (else the property above proves little)."""
    outcomes = collections.Counter()

    @settings(max_examples=200, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(recipe=graph_recipes())
    def sample(recipe):
        bg = build_graph(recipe)
        try:
            bg.validate()
        except ValidationError:
            outcomes["invalid"] += 1
            return
        try:
            assign_causality(bg)
            outcomes["causal"] += 1
        except CausalConflict:
            outcomes["conflict"] += 1

    sample()
    assert outcomes["invalid"] and outcomes["causal"] and outcomes["conflict"], outcomes


# ------------------------------------------------------------------ b. linear models


@st.composite
def linear_models(draw):
    """A tree of junctions with linear leaves, sources and numeric parameters (a BondGraph)."""
    value = st.floats(0.5, 2.0, allow_nan=False, allow_infinity=False)
    n_junctions = draw(st.integers(1, 5))
    junctions = [f"J{k}" for k in range(n_junctions)]
    kinds = {j: draw(st.sampled_from(("0", "1"))) for j in junctions}
    elements = [(kinds[j], j, None) for j in junctions]
    bonds = []
    degree = collections.Counter()

    def bond(tail, head):
        bonds.append((f"b{len(bonds) + 1}", tail, head))
        degree[tail] += 1
        degree[head] += 1

    for k in range(1, n_junctions):
        parent = junctions[draw(st.integers(0, k - 1))]
        child = junctions[k]
        link = draw(st.sampled_from(("bond", "bond", "TF", "GY")))
        a, b = (parent, child) if draw(st.booleans()) else (child, parent)
        if link == "bond":
            bond(a, b)
        else:
            name = f"{link}{k}"
            elements.append((link, name, draw(value)))
            bond(a, name)
            bond(name, b)
    counter = collections.Counter()

    def leaf(kind, junction):
        counter[kind] += 1
        name = f"{kind}{counter[kind]}"
        elements.append((kind, name, draw(value) if kind in ("R", "C", "I") else None))
        if kind in ("Se", "Sf"):
            bond(name, junction)
        else:
            bond(junction, name)

    for _ in range(draw(st.integers(1, 2))):
        leaf(draw(st.sampled_from(("Se", "Sf"))), junctions[draw(st.integers(0, n_junctions - 1))])
    j = junctions[draw(st.integers(0, n_junctions - 1))]
    leaf("I" if kinds[j] == "0" else "C", j)
    # mostly the storage kind a junction leaves in integral causality (I on a
    # 0-junction, C on a 1-junction), so that many models are explicit ODEs
    for j in junctions:
        friendly = ("I", "R", "R", "I", "C") if kinds[j] == "0" else ("C", "R", "R", "C", "I")
        for _ in range(draw(st.integers(0, 2))):
            leaf(draw(st.sampled_from(friendly)), j)
        while degree[j] < 2:
            leaf(draw(st.sampled_from(friendly)), j)

    bg = BondGraph("linear", parameters={name: v for _, name, v in elements if v is not None})
    for kind, name, _ in elements:
        bg.add(make_element(kind, name))
    for name, tail, head in bonds:
        bg.connect(tail, head, name=name)
    return bg


def compare_linear_model(model):
    """'compared', or why the model was skipped; assert agreement when compared."""
    bg = model
    oracle = linear_formulation(bg)
    storage = sorted(oracle.states)
    probe_states = dict.fromkeys(oracle.states, 1.0)
    probe_inputs = dict.fromkeys(oracle.inputs, 1.0)
    singular = oracle.rates(probe_states, probe_inputs) is None
    try:
        ca = assign_causality(bg)
    except CausalConflict:
        assert singular, "SCAP found a conflict where the linear system has a unique solution"
        return "conflict"
    eqs = state_equations(ca)
    toolkit_ode = (eqs.explicit and not eqs.input_derivatives
                   and sorted(s.name for s in eqs.states) == storage)
    if not toolkit_ode:
        return "derivative causality" if singular else "toolkit not explicit"
    assert not singular, (
        "every storage element is integral and the equations are explicit, but the "
        "independent linear system is singular"
    )
    f = eqs.rhs_function()
    rng = np.random.default_rng(len(bg.bonds))
    for _ in range(3):
        x = rng.uniform(-2.0, 2.0, len(eqs.states))
        u = rng.uniform(-2.0, 2.0, len(eqs.inputs))
        states = {s.name: x[i] for i, s in enumerate(eqs.states)}
        inputs = {s.name: u[i] for i, s in enumerate(eqs.inputs)}
        expected = oracle.rates(states, inputs)
        got = f(0.0, x, u if len(u) else None)
        want = np.array([expected[s.name] for s in eqs.states])
        np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-10 * max(1.0, np.abs(want).max()))
    return "compared"


def test_linear_models_simulate_like_an_independent_formulation():
    outcomes = collections.Counter()

    @settings(max_examples=80, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(model=linear_models())
    def run(model):
        outcomes[compare_linear_model(model)] += 1

    run()
    total = sum(outcomes.values())
    assert outcomes["compared"] >= 0.3 * total, outcomes


@pytest.mark.parametrize("kind", ["TF", "GY"])
def test_independent_formulation_on_a_hand_checked_model(kind):
    """Se u -> 1 J0 (R) -> two-port -> 1 J1 (I): checked against the closed form."""
    bg = BondGraph("hand_checked", parameters={"X": 2.0, "R1": 0.5, "I1": 4.0})
    for element_kind, name in [("1", "J0"), ("1", "J1"), (kind, "X"), ("Se", "u"), ("R", "R1"), ("I", "I1")]:
        bg.add(make_element(element_kind, name))
    for name, tail, head in [("b1", "u", "J0"), ("b2", "J0", "R1"), ("b3", "J0", "X"), ("b4", "X", "J1"),
                             ("b5", "J1", "I1")]:
        bg.connect(tail, head, name=name)
    p, u, m, r, i = 0.8, 1.5, 2.0, 0.5, 4.0
    rates = linear_formulation(bg).rates({"p_I1": p}, {"u": u})
    if kind == "TF":
        # f1 = f2/m = p/(i m); e2 = e1/m = (u - r f1)/m
        expected = (u - r * p / (i * m)) / m
    else:
        # e1 = m f2 = m p/i, f1 = (u - e1)/r, e2 = m f1
        expected = m * (u - m * p / i) / r
    assert rates["p_I1"] == pytest.approx(expected, rel=1e-12)


def slow_derivative_causality_model():
    """Found by the linear-model property: 4 states, C5 in derivative causality, parameters 1.

    ``Se1 -> 1 J1 (C1, C2)``, ``J1 -> 0 J0 <- 1 J2 (C3, C4)``, ``1 J3 (C5) -> J1``.
    """
    bg = BondGraph("slow", parameters={f"C{k}": 1.0 for k in range(1, 6)})
    for kind, name in [("0", "J0"), ("1", "J1"), ("1", "J2"), ("1", "J3"), ("Se", "Se1")]:
        bg.add(make_element(kind, name))
    for k in range(1, 6):
        bg.add(make_element("C", f"C{k}"))
    for name, tail, head in [("b1", "J1", "J0"), ("b2", "J2", "J0"), ("b3", "J3", "J1"),
                             ("b4", "Se1", "J1"), ("b5", "J1", "C1"), ("b6", "J1", "C2"),
                             ("b7", "J2", "C3"), ("b8", "J2", "C4"), ("b9", "J3", "C5")]:
        bg.connect(tail, head, name=name)
    return bg


def test_state_equations_with_derivative_causality():
    """A regression: sympy.simplify on the coupled derivatives once took minutes here.

    Only the result is checked (no clock): a relapse shows as a slow suite.
    """
    bg = slow_derivative_causality_model()
    assert assign_causality(bg).derivative == ["C5"]
    eqs = state_equations(bg)
    assert len(eqs.states) == 4


def three_derivative_inertias_model():
    """Found by the linear-model property: one state, I2, I3 and I4 in derivative causality.

    ``Sf1 -> 0 J1``, ``J1 -> GY1 -> 0 J0 (I1)``, ``1 J2 (I2) -> GY2 -> J1``,
    ``1 J3 (I3, I4) -> TF3 -> J2``, ``0 J4 (R1) -> J2``.
    """
    values = {"GY1": 1.533203158266991, "GY2": 1.294173689136754, "TF3": 1.5756799207543655,
              "I1": 1.0, "I2": 1.0, "I3": 1.0, "I4": 1.0, "R1": 1.0}
    bg = BondGraph("slow", parameters=values)
    for kind, name in [("0", "J0"), ("0", "J1"), ("1", "J2"), ("1", "J3"), ("0", "J4"),
                       ("GY", "GY1"), ("GY", "GY2"), ("TF", "TF3"), ("Sf", "Sf1"),
                       ("I", "I1"), ("I", "I2"), ("I", "I3"), ("I", "I4"), ("R", "R1")]:
        bg.add(make_element(kind, name))
    for name, tail, head in [("b1", "J1", "GY1"), ("b2", "GY1", "J0"), ("b3", "J2", "GY2"),
                             ("b4", "GY2", "J1"), ("b5", "J3", "TF3"), ("b6", "TF3", "J2"),
                             ("b7", "J4", "J2"), ("b8", "Sf1", "J1"), ("b9", "J0", "I1"),
                             ("b10", "J2", "I2"), ("b11", "J3", "I3"), ("b12", "J3", "I4"),
                             ("b13", "J4", "R1")]:
        bg.connect(tail, head, name=name)
    return bg


def test_state_equations_with_three_derivative_inertias():
    bg = three_derivative_inertias_model()
    assert sorted(assign_causality(bg).derivative) == ["I2", "I3", "I4"]
    eqs = state_equations(bg)
    assert [s.name for s in eqs.states] == ["p_I1"]
