"""Save and load keep the physics: ``loads(dumps(bg))`` on random models.

The models are drawn at random and decorated with what a file must carry:
bonds pointing every way, TF and GY ports against their bonds, fields with
their ports either way, strokes fixed by hand (bicausal ones too), modulated
resistors with their input signals, rate-form storage, parameters without a
default.  What is read back must have the same state equations, the same
causality and the same inverses; for linear models the independent acausal
formulation of ``tests/oracle.py`` (which reads the ports and directions
itself) must also give the same transfer matrix.
"""

import collections

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, note, settings
from hypothesis import strategies as st

import bondgraph.io
import bondgraph.library
import inversion
from bondgraph import BondGraph, RField, assign_causality, make_element, state_equations
from bondgraph.elements import MR, R
from bondgraph.exceptions import BondGraphError
from bondgraph.io import dumps, loads
from tests.oracle import OracleError, linear_formulation, linear_models, nonlinear_models

SETTINGS = settings(max_examples=30, deadline=None, database=None, derandomize=True, report_multiple_bugs=False,
                    phases=[Phase.explicit, Phase.reuse, Phase.generate],
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def rebuild(bg, *, elements=None, strokes=None, parameters=None, extra=()):
    """A copy of *bg* with some elements, strokes or parameter values replaced.

    *extra* lists ``(element, [(tail, head, tail_port, head_port), ...])``
    added at the end.
    """
    elements = dict(elements or {})
    strokes = dict(strokes or {})
    new = BondGraph(bg.name, parameters=dict(parameters if parameters is not None else bg.parameters),
                    functions=bg.functions)
    for element in bg:
        new.add(elements.get(element.name, element))
    for bond in bg.bonds.values():
        effort_to, flow_to = strokes.get(bond.name, (bond.effort_to, bond.flow_to))
        new.connect(bond.tail, bond.head, name=bond.name, tail_port=bond.tail_port or None,
                    head_port=bond.head_port or None, effort_to=effort_to, flow_to=flow_to)
    for element, bonds in extra:
        new.add(element)
        for tail, head, tail_port, head_port in bonds:
            new.connect(tail, head, tail_port=tail_port, head_port=head_port)
    return new


@st.composite
def decorated_models(draw):
    """A random model with everything a model file must carry, and its sources and detectors."""
    drawn = draw(st.one_of(linear_models(max_storage=6), nonlinear_models()))
    bg = drawn.bg
    elements, extra = {}, []
    parameters = dict(bg.parameters)
    # modulated resistors: a linear R becomes a valve-like MR with its own signal
    for element in bg:
        if type(element) is R and element.parameter is not None and draw(st.integers(0, 3)) == 0:
            signal = f"u_{element.name}"
            elements[element.name] = MR(element.name, parameter=f"{element.parameter}*{signal}",
                                        inputs=[signal])
    # a resistive field between a 0-junction and a new capacitor, its ports drawn either way
    zeros = [e.name for e in bg if e.kind == "0"]
    if zeros and draw(st.booleans()):
        at = draw(st.sampled_from(zeros))
        ports = draw(st.permutations(["a", "b"]))
        parameters["g_RF"] = draw(st.sampled_from([0.5, 1.5, 2.0]))
        field = RField("RF", ports=["a", "b"], laws={"f_a": "g_RF*(e_a - e_b)",
                                                     "f_b": "g_RF*(e_b - e_a)"})
        node = make_element("0", "Z_RF")
        store = make_element("C", "C_RF")
        parameters["C_RF"] = 1.25
        outward = draw(st.booleans())
        first = ("RF", at, ports[0], None) if outward else (at, "RF", None, ports[0])
        extra = [(field, []), (node, []),
                 (store, [first, ("Z_RF", "RF", None, ports[1]), ("Z_RF", "C_RF", None, None)])]
    # a parameter without a default
    if draw(st.integers(0, 2)) == 0:
        parameters[draw(st.sampled_from(sorted(parameters)))] = None
    model = rebuild(bg, elements=elements, parameters=parameters, extra=extra)
    # strokes fixed by hand: some as the assignment has them, one maybe bicausal
    causality = assign_causality(model, on_conflict="report")
    strokes = {}
    for bond in model.bonds.values() if draw(st.booleans()) else ():
        choice = draw(st.integers(0, 5))
        if choice == 0:
            effort_to = causality.effort_to(bond.name)
            strokes[bond.name] = (effort_to, None)
        elif choice == 1:
            strokes[bond.name] = (None, causality.flow_to(bond.name))
    if draw(st.integers(0, 4)) == 0:
        bond = draw(st.sampled_from(sorted(model.bonds)))
        end = draw(st.sampled_from([model.bond(bond).tail, model.bond(bond).head]))
        strokes[bond] = (end, end)
    return rebuild(model, strokes=strokes), drawn.sources, drawn.detectors


def outcome(function, *args):
    """What *function* gives: its result's JSON form, or the error it raises."""
    try:
        return "ok", function(*args).as_dict()
    except BondGraphError as error:
        return type(error).__name__, str(error)


def structure(bg):
    """Everything a model file must keep, element by element and bond by bond."""
    return (bg.name, dict(bg.parameters), sorted(bg.functions),
            [(e.kind, e.name, e.attributes()) for e in bg],
            [(b.name, b.tail, b.head, b.tail_port, b.head_port, b.effort_to, b.flow_to)
             for b in bg.bonds.values()])


def assert_same_physics(bg, again, sources, detectors, counts):
    assert structure(again) == structure(bg)
    assert (assign_causality(again, on_conflict="report").summary()
            == assign_causality(bg, on_conflict="report").summary())
    forward = outcome(state_equations, bg)
    assert outcome(state_equations, again) == forward
    counts["equations"] += forward[0] == "ok"
    if not any(b.effort_to or b.flow_to for b in bg.bonds.values()):
        inverse = outcome(inversion.invert, bg, sources[:1], detectors[:1])
        assert outcome(inversion.invert, again, sources[:1], detectors[:1]) == inverse
        counts["inverses"] += inverse[0] == "ok"
    try:
        oracle = linear_formulation(bg)
    except (OracleError, BondGraphError, TypeError):
        return
    s = 0.37 + 1.3j
    np.testing.assert_allclose(linear_formulation(again).transfer(s), oracle.transfer(s), rtol=1e-12)
    counts["oracle"] += 1


def test_loads_of_dumps_keeps_the_physics_of_random_models():
    counts = collections.Counter()

    @settings(SETTINGS, max_examples=15)
    @given(case=decorated_models())
    def run(case):
        bg, sources, detectors = case
        text = dumps(bg)
        note(text)
        again = loads(text)
        assert_same_physics(bg, again, sources, detectors, counts)
        assert dumps(again) == text
        counts["models"] += 1
        counts["two-port against its bond"] += any(
            e.kind in ("TF", "GY") and any(e.port_sign(b) < 0 for b in bg.bonds_of(e.name)) for e in bg)
        counts["fields"] += "RF" in bg
        counts["modulated"] += any(e.kind == "MR" for e in bg)
        counts["fixed strokes"] += any(b.effort_to or b.flow_to for b in bg.bonds.values())
        counts["no default"] += any(v is None for v in bg.parameters.values())

    run()
    # the draws reach every feature the file must carry
    for feature in ("two-port against its bond", "fields", "modulated", "fixed strokes", "no default",
                    "equations", "inverses", "oracle"):
        assert counts[feature] >= 1, counts


@pytest.mark.parametrize("port_of_inward_bond", ["1", "2"])
@pytest.mark.parametrize("kind", ["TF", "GY"])
def test_two_port_ports_are_written_and_read_back(kind, port_of_inward_bond):
    # both bonds point into the two-port: which one is port 1 is the user's choice
    bg = BondGraph("m", parameters={"n": 3.0, "L": 0.5})
    bg.add(make_element("Se", "u"), make_element("1", "J1"), make_element(kind, "n"),
           make_element("1", "J2"), make_element("I", "L"), make_element("Df", "v"))
    bg.connect("u", "J1")
    bg.connect("J1", "n", head_port=port_of_inward_bond)
    bg.connect("J2", "n", head_port="2" if port_of_inward_bond == "1" else "1")
    bg.connect("J2", "L")
    bg.connect("J2", "v")
    text = dumps(bg)
    assert f'to_port = "{port_of_inward_bond}"' in text
    again = loads(text)
    assert [b.head_port for b in again.bonds.values()] == [b.head_port for b in bg.bonds.values()]
    assert state_equations(again).as_dict() == state_equations(bg).as_dict()


#: library parts an outer model may also use, added in Python: (name, port, overrides)
LIBRARY_PARTS = [
    ("mechanical/spring_damper", "a", {"k": 0.5}),
    ("electrical/resistor", "p", {}),
    ("pneumatic/servovalve", "p", {"phi": "phi_z"}),  # a function bound per instance
]


@st.composite
def composite_models(draw):
    """A decorated random model used as a component, once or twice, inside an outer model.

    The outer model may also hold an instance ``z`` of a library part, made
    in Python from :func:`bondgraph.library.load`: it is saved by its name.
    """
    part, sources, detectors = draw(decorated_models())
    junction = draw(st.sampled_from([e.name for e in part if e.kind in ("0", "1")]))
    part.add_port("a", junction)
    bg = BondGraph("outer", parameters={"g_out": 1.75, "R_out": 0.8})
    bg.add(make_element("R", "R_out"))
    names = ["x"] + (["y"] if draw(st.booleans()) else [])
    for instance in names:
        overrides = {}
        numeric = [p for p, v in part.parameters.items() if v is not None]
        if numeric and draw(st.booleans()):
            key = draw(st.sampled_from(numeric))
            overrides[key] = draw(st.sampled_from([0.75, 1.25, "2*g_out", "g_out + R_out"]))
        bg.add_instance(instance, part, parameters=overrides)
    library_part = draw(st.sampled_from([None, *LIBRARY_PARTS]))
    if library_part is not None:
        name, port, overrides = library_part
        bg.add_instance("z", bondgraph.library.load(name), parameters=overrides)
    bg.connect("x.a", "R_out")
    if "y" in names:
        bg.connect("y.a", "x.a") if draw(st.booleans()) else bg.connect("x.a", "y.a")
    if library_part is not None:
        bg.connect("x.a", f"z.{port}")
    return bg, [f"x__{s}" for s in sources], [f"x__{d}" for d in detectors]


def test_save_and_load_keep_the_physics_of_random_composite_models(tmp_path):
    counts = collections.Counter()

    @settings(SETTINGS, max_examples=15)
    @given(case=composite_models())
    def run(case):
        bg, sources, detectors = case
        counts["calls"] += 1  # a folder for each call (hypothesis replays a failing case)
        folder = tmp_path / f"case{counts['calls']}"
        folder.mkdir()
        bondgraph.io.save(bg, folder / "outer.toml")
        text = (folder / "outer.toml").read_text()
        note(text)
        # the random part is written beside the model once; a library part is named, not copied
        assert sorted(f.name for f in folder.iterdir()) == sorted({"outer.toml", f"{bg.instances['x'].part.name}.toml"})
        again = bondgraph.io.load(folder / "outer.toml")
        assert sorted(again.instances) == sorted(bg.instances)
        if "z" in bg.instances:
            name = bg.instances["z"].source[1]
            assert f'library = "{name}"' in text
            assert again.instances["z"].source == ("library", name)
            assert again.instances["z"].parameters == bg.instances["z"].parameters
            counts["library"] += 1
        assert dumps(again, flat=True) == dumps(bg, flat=True)
        assert_same_physics(bg, again, sources, detectors, counts)
        counts["models"] += 1

    run()
    assert counts["models"] >= 10 and counts["equations"] >= 1 and counts["library"] >= 3, counts


def test_a_library_part_is_saved_by_name_only_while_unchanged(tmp_path):
    """Loaded and used as is: ``library = "..."``; changed after loading: its file is written beside."""
    bg = BondGraph("outer")
    bg.add(make_element("Se", "F"), make_element("1", "J"))
    kept, changed = (bondgraph.library.load("mechanical/spring_damper") for _ in range(2))
    changed.add_parameter("k2", 2.0)
    bg.add_instance("kept", kept)
    bg.add_instance("changed", changed)
    for tail, head in [("F", "J"), ("J", "kept.a"), ("J", "changed.a")]:
        bg.connect(tail, head)
    assert bg.instances["kept"].source == ("library", "mechanical/spring_damper")
    assert bg.instances["changed"].source is None
    bondgraph.io.save(bg, tmp_path / "outer.toml")
    text = (tmp_path / "outer.toml").read_text()
    assert 'name = "kept"\nlibrary = "mechanical/spring_damper"' in text
    assert 'name = "changed"\nfile = "spring_damper.toml"' in text
    assert sorted(f.name for f in tmp_path.iterdir()) == ["outer.toml", "spring_damper.toml"]
    again = bondgraph.io.load(tmp_path / "outer.toml")
    assert state_equations(again).as_dict() == state_equations(bg).as_dict()
    # a parameter table changed in place is a change too
    mutated = bondgraph.library.load("mechanical/spring_damper")
    mutated.parameters["k"] = 5.0
    assert bondgraph.library.name_of(mutated) is None
