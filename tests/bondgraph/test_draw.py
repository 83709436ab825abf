"""Tests of bondgraph.draw: DOT text, causal strokes, rendering through Graphviz."""

import os
import re
import shutil
import stat
import sys

import pytest

from bondgraph import (
    BondGraph,
    C,
    DeDf,
    I,
    OneJunction,
    R,
    Se,
    SeSf,
    ZeroJunction,
    assign_causality,
)
from bondgraph.draw import DrawingError, render, render_svg, to_dot
from bondgraph.exceptions import BondGraphError, CausalityError

_ATTR = re.compile(r'(\w+)="((?:[^"\\]|\\.)*)"')
_EDGE = re.compile(r'^\s*"((?:[^"\\]|\\.)*)" -> "((?:[^"\\]|\\.)*)" \[(.*)\];$')
_NODE = re.compile(r'^\s*"((?:[^"\\]|\\.)*)" \[(.*)\];$')


def edges(text):
    """Mapping bond label -> (tail, head, attributes) of a DOT text."""
    out = {}
    for line in text.splitlines():
        m = _EDGE.match(line)
        if m:
            attrs = dict(_ATTR.findall(m.group(3)))
            out[attrs["label"].split("\\n")[0]] = (m.group(1), m.group(2), attrs)
    return out


def nodes(text):
    """Mapping node id -> attributes of a DOT text."""
    out = {}
    for line in text.splitlines():
        if " -> " in line:
            continue
        m = _NODE.match(line)
        if m:
            out[m.group(1)] = dict(_ATTR.findall(m.group(2)))
    return out


def connect_all(bg, pairs):
    for tail, head in pairs:
        bg.connect(tail, head)
    return bg


@pytest.fixture
def rc():
    bg = BondGraph("rc")
    bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
    return connect_all(bg, [("u", "J"), ("J", "R1"), ("J", "C1")])


@pytest.fixture
def rc2():
    bg = BondGraph("rc2")
    bg.add(Se("u"), OneJunction("J1"), R("R1"), ZeroJunction("J2"), C("C1"),
           OneJunction("J3"), R("R2"), ZeroJunction("J4"), C("C2"))
    return connect_all(bg, [("u", "J1"), ("J1", "R1"), ("J1", "J2"), ("J2", "C1"),
                            ("J2", "J3"), ("J3", "R2"), ("J3", "J4"), ("J4", "C2")])


@pytest.fixture
def bicausal():
    """SeSf -> 1 -> I and 1 -> DeDf: an inverse mass model."""
    bg = BondGraph("inverse_mass")
    bg.add(SeSf("y", effort=0, flow="v_d", inputs=["v_d"]), OneJunction("J"), I("M"), DeDf("F"))
    return connect_all(bg, [("y", "J"), ("J", "M"), ("J", "F")])


@pytest.fixture
def fake_dot(tmp_path, monkeypatch):
    """Put a stand-in ``dot`` on PATH; it echoes its input inside an <svg>."""

    def make(body):
        bindir = tmp_path / "bin"
        bindir.mkdir(exist_ok=True)
        script = bindir / "dot"
        script.write_text(f"#!{sys.executable}\nimport sys\n{body}\n")
        script.chmod(script.stat().st_mode | stat.S_IXUSR)
        monkeypatch.setenv("PATH", str(bindir))
        assert shutil.which("dot") == str(script)
        return script

    return make


_ECHO_SVG = (
    "data = sys.stdin.read()\n"
    "sys.stdout.write('<svg format=\"' + sys.argv[1] + '\">' + str(len(data)) + '</svg>')"
)


# ------------------------------------------------------------------ DOT text


def test_dot_has_every_element_and_bond(rc2):
    text = to_dot(rc2)
    assert text.startswith('digraph "rc2" {')
    assert text.rstrip().endswith("}")
    found = nodes(text)
    assert set(found) == set(rc2.elements)
    found_edges = edges(text)
    assert set(found_edges) == set(rc2.bonds)
    for name, bond in rc2.bonds.items():
        assert found_edges[name][:2] == (bond.tail, bond.head)


def test_nodes_are_labelled_type_and_name(rc2):
    found = nodes(to_dot(rc2))
    assert found["C1"]["label"] == "C:C1"
    assert found["u"]["label"] == "Se:u"
    assert found["R2"]["label"] == "R:R2"


def test_junctions_show_their_kind_and_name_as_xlabel(rc2):
    found = nodes(to_dot(rc2))
    assert found["J1"]["label"] == "1"
    assert found["J2"]["label"] == "0"
    assert found["J2"]["xlabel"] == "J2"
    assert "J2" in found["J2"]["tooltip"]


def test_acausal_drawing_has_half_arrows_and_no_strokes(rc):
    found = edges(to_dot(rc))
    for _, _, attrs in found.values():
        assert attrs["arrowhead"] == "lvee"
        assert attrs["arrowtail"] == "none"
    assert "tee" not in to_dot(rc)


def test_full_stroke_is_at_the_end_the_effort_is_imposed_on(rc):
    ca = assign_causality(rc)
    found = edges(to_dot(rc, ca))
    # Se u imposes its effort on the junction: the stroke is at the head J
    assert ca.effort_to("b1") == "J"
    assert found["b1"][2]["arrowhead"] == "teelvee"
    assert found["b1"][2]["arrowtail"] == "none"
    # C1 in integral causality imposes its effort on J, the tail of b3
    assert ca.effort_to("b3") == "J"
    assert found["b3"][2]["arrowhead"] == "lvee"
    assert found["b3"][2]["arrowtail"] == "tee"


@pytest.mark.parametrize("bond", ["b1", "b2", "b3"])
def test_every_ordinary_bond_has_exactly_one_full_stroke(rc, bond):
    ca = assign_causality(rc)
    tail, head, attrs = edges(to_dot(rc, ca))[bond]
    at_head = attrs["arrowhead"].startswith("tee")
    at_tail = attrs["arrowtail"] == "tee"
    assert at_head != at_tail
    assert (head if at_head else tail) == ca.effort_to(bond)


def test_bicausal_bonds_use_half_strokes(bicausal):
    ca = assign_causality(bicausal)
    assert ca.is_bicausal("b1") and ca.is_bicausal("b3")
    assert ca.bond_causality["b1"] == ("J", "J")
    assert ca.bond_causality["b3"] == ("F", "F")
    found = edges(to_dot(bicausal, ca))
    # SeSf y imposes effort and flow on J (the head): effort half-stroke at J,
    # flow half-stroke at the end opposite J, i.e. at y (the tail)
    assert found["b1"][2]["arrowhead"] == "lteelvee"
    assert found["b1"][2]["arrowtail"] == "ltee"
    # DeDf F receives both: effort half-stroke at F (head), flow half at J (tail)
    assert found["b3"][2]["arrowhead"] == "lteelvee"
    assert found["b3"][2]["arrowtail"] == "ltee"
    # the I between them is an ordinary bond: one full stroke
    assert not ca.is_bicausal("b2")
    assert ca.bond_causality["b2"] == ("J", "M")
    assert found["b2"][2]["arrowtail"] == "tee"
    assert found["b2"][2]["arrowhead"] == "lvee"


def test_bicausal_half_strokes_flip_sides_with_the_bond_direction():
    # the same SeSf with its bond pointing the other way (J -> y)
    bg = BondGraph("reversed")
    bg.add(SeSf("y", effort=0, flow="v_d", inputs=["v_d"]), OneJunction("J"), I("M"), DeDf("F"))
    connect_all(bg, [("J", "y"), ("J", "M"), ("J", "F")])
    ca = assign_causality(bg)
    assert ca.bond_causality["b1"] == ("J", "J")
    tail, head, attrs = edges(to_dot(bg, ca))["b1"]
    assert (tail, head) == ("J", "y")
    # effort half at the tail J, on the barb side ("r" seen towards the tail);
    # flow half at the head y, off the barb side
    assert attrs["arrowtail"] == "rtee"
    assert attrs["arrowhead"] == "rteelvee"


def test_conflicting_elements_are_highlighted():
    bg = BondGraph("two_sources")
    bg.add(Se("u1"), Se("u2"), ZeroJunction("J"))
    connect_all(bg, [("u1", "J"), ("u2", "J")])
    ca = assign_causality(bg, on_conflict="report")
    assert ca.conflicts
    found = nodes(to_dot(bg, ca))
    culprits = {n for c in ca.conflicts for n in c.elements}
    for name in culprits:
        assert found[name].get("fontcolor") == "red"


def test_show_variables_labels_bonds_and_states(rc):
    text = to_dot(rc, show_variables=True)
    found = edges(text)
    assert found["b3"][2]["label"] == "b3\\ne_b3, f_b3"
    assert nodes(text)["C1"]["label"] == "C:C1\\nq_C1"


def test_rankdir_is_written(rc):
    assert 'rankdir="TB";' in to_dot(rc, rankdir="TB")


def test_unknown_rankdir_is_rejected(rc):
    with pytest.raises(DrawingError, match="rankdir must be one of"):
        to_dot(rc, rankdir="sideways")


def test_names_are_quoted_and_escaped():
    bg = BondGraph('my "model" \\ v2\nnext')
    bg.add(Se("u"), C("C1"))
    bg.connect("u", "C1")
    text = to_dot(bg)
    assert text.splitlines()[0] == 'digraph "my \\"model\\" \\\\ v2\\nnext" {'
    # every line but the header and the closing brace is one statement
    assert all(line.rstrip().endswith(";") for line in text.splitlines()[1:-1])


def test_causality_of_another_model_is_rejected(rc, rc2):
    with pytest.raises(CausalityError, match="assigned to model 'rc'.* does not fit model 'rc2'"):
        to_dot(rc2, assign_causality(rc))


def test_causality_must_be_an_assignment(rc):
    with pytest.raises(CausalityError, match="must be a CausalAssignment"):
        to_dot(rc, {"b1": ("J", "u")})


def test_invalid_model_can_still_be_drawn():
    bg = BondGraph("broken")
    bg.add(C("C1"), R("R1"), OneJunction("J"))
    bg.connect("J", "R1")
    found = nodes(to_dot(bg))
    assert set(found) == {"C1", "R1", "J"}


def test_to_dot_method_of_the_graph(rc):
    assert rc.to_dot(rankdir="TB") == to_dot(rc, rankdir="TB")


# ---------------------------------------------------------------- rendering


def test_drawing_error_is_a_project_and_runtime_error():
    assert issubclass(DrawingError, BondGraphError)
    assert issubclass(DrawingError, RuntimeError)


def test_render_raises_when_dot_is_missing(rc, tmp_path, monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda *args, **kwargs: None)
    out = tmp_path / "rc.svg"
    with pytest.raises(DrawingError, match="Graphviz 'dot' program was not found"):
        render(rc, out)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_render_svg_is_none_when_dot_is_missing(rc, monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda *args, **kwargs: None)
    assert render_svg(rc) is None
    assert rc._repr_svg_() is None


def test_render_dot_needs_no_graphviz(rc, tmp_path, monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda *args, **kwargs: None)
    out = tmp_path / "rc.dot"
    ca = assign_causality(rc)
    assert render(rc, out, ca) == "dot"
    assert out.read_text() == to_dot(rc, ca)
    assert [p.name for p in tmp_path.iterdir()] == ["rc.dot"]


def test_render_format_overrides_the_suffix(rc, tmp_path):
    out = tmp_path / "rc.txt"
    assert render(rc, out, format="dot") == "dot"
    assert out.read_text().startswith('digraph "rc"')


@pytest.mark.parametrize("name", ["rc", "rc.jpeg"])
def test_render_rejects_unknown_formats(rc, tmp_path, name):
    with pytest.raises(DrawingError, match="format"):
        render(rc, tmp_path / name)


def test_render_calls_dot_and_writes_its_output(rc, tmp_path, fake_dot):
    fake_dot(_ECHO_SVG)
    out = tmp_path / "rc.svg"
    assert render(rc, out) == "svg"  # with its causal strokes by default
    assert out.read_text() == f'<svg format="-Tsvg">{len(to_dot(rc, assign_causality(rc)))}</svg>'


def test_render_png_passes_the_format(rc, tmp_path, fake_dot):
    fake_dot(_ECHO_SVG)
    out = tmp_path / "rc.png"
    render(rc, out)
    assert out.read_text().startswith('<svg format="-Tpng">')


def test_render_svg_returns_the_text(rc, fake_dot):
    fake_dot(_ECHO_SVG)
    assert render_svg(rc).startswith('<svg format="-Tsvg">')


def test_failing_dot_leaves_the_old_file(rc, tmp_path, fake_dot):
    fake_dot("sys.stderr.write('Error: syntax error in line 1\\n'); sys.exit(1)")
    out = tmp_path / "rc.svg"
    out.write_text("old drawing")
    with pytest.raises(DrawingError, match="failed: Error: syntax error in line 1"):
        render(rc, out)
    assert out.read_text() == "old drawing"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bin", "rc.svg"]


def test_slow_dot_times_out(rc, tmp_path, fake_dot):
    fake_dot("import time; time.sleep(10)")
    with pytest.raises(DrawingError, match="did not finish"):
        render(rc, tmp_path / "rc.svg", timeout=0.5)
    assert not (tmp_path / "rc.svg").exists()


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz is not installed")
def test_real_graphviz_accepts_the_arrow_names(rc, bicausal, tmp_path):
    for bg in (rc, bicausal):
        out = tmp_path / f"{bg.name}.svg"
        render(bg, out, assign_causality(bg))
        assert "<svg" in out.read_text()
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz is not installed")
def test_real_graphviz_draws_png_and_pdf(rc, bicausal, tmp_path):
    signatures = {"png": b"\x89PNG\r\n\x1a\n", "pdf": b"%PDF-"}
    for bg in (rc, bicausal):
        for fmt, magic in signatures.items():
            out = tmp_path / f"{bg.name}.{fmt}"
            assert render(bg, out, assign_causality(bg)) == fmt
            assert out.read_bytes().startswith(magic)
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz is not installed")
def test_real_graphviz_svg_names_every_element(rc2):
    text = render_svg(rc2, assign_causality(rc2))
    for element in rc2:
        assert f">{element.name}<" in text
