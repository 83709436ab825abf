"""Drawing bond graphs with Graphviz: DOT text, SVG and PNG files.

:func:`to_dot` needs nothing but this package; :func:`render` and
:func:`render_svg` call the Graphviz ``dot`` program when it is on ``PATH``.

Notation
--------
Every element is a node labelled ``TYPE:name`` (``C:C1``, ``Se:u``); a
junction is labelled ``0`` or ``1`` and carries its name as an external
label and a tooltip.  Every bond is an edge in the power direction, from
its tail to its head, ending in a half arrow (Graphviz ``lvee``) and
labelled with the bond's name.

Causal strokes are drawn with Graphviz ``tee`` arrows, placed at the end of
the edge nearest to the node, the half arrow (at the head) just behind:

* on an ordinary bond, a full stroke (``tee``) at the end the effort is
  imposed on, that is at ``effort_to``;
* on a bicausal bond each variable has its half-stroke (``ltee``/``rtee``):
  the *effort* half-stroke at the end the effort is imposed on
  (``effort_to``), the *flow* half-stroke at the end opposite to the one
  the flow is imposed on (``flow_to``).

The effort half-stroke is drawn on the side of the bond that carries the
barb of the half arrow, the flow half-stroke on the other side.  An
ordinary bond is the case where both half-strokes fall on the same end and
make one full stroke.  Graphviz reads ``l`` and ``r`` looking along the edge
towards the node an arrow touches, so the barb side is ``l`` at the head
and ``r`` at the tail:

=============  =========  =========
half-stroke    at head    at tail
=============  =========  =========
effort         ``ltee``   ``rtee``
flow           ``rtee``   ``ltee``
both (full)    ``tee``    ``tee``
=============  =========  =========

A stroke that is missing (a bond left open by a causal conflict reported
with ``on_conflict="report"``) is simply not drawn; such a bond is drawn in
red, dashed, and the elements named by the conflicts are drawn in red.

Examples
--------
>>> from bondgraph import BondGraph, Se, R, C, OneJunction, assign_causality
>>> bg = BondGraph("rc"); bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
>>> for a, b in [("u", "J"), ("J", "R1"), ("J", "C1")]: _ = bg.connect(a, b)
>>> text = to_dot(bg, assign_causality(bg))
>>> print(text.splitlines()[0])
digraph "rc" {
>>> [line.strip() for line in text.splitlines() if '"u" -> "J"' in line]
['"u" -> "J" [label="b1", arrowhead="teelvee", arrowtail="none", tooltip="b1: u -> J; effort to J, flow to u"];']
"""

import os
import shutil
import subprocess

from .causality import CausalAssignment
from .elements import Junction, RField, Storage, TwoPort
from .files import write_atomic
from .exceptions import BondGraphError, CausalityError

__all__ = ["DrawingError", "to_dot", "render", "render_svg", "FORMATS"]

#: Output formats :func:`render` knows, by file suffix.
FORMATS = ("dot", "svg", "png", "pdf")

_HALF_ARROW = "lvee"
#: stroke arrow names by (variable, end); "both" is a full stroke
_STROKES = {
    ("effort", "head"): "ltee",
    ("effort", "tail"): "rtee",
    ("flow", "head"): "rtee",
    ("flow", "tail"): "ltee",
    ("both", "head"): "tee",
    ("both", "tail"): "tee",
}
_RANKDIRS = ("LR", "RL", "TB", "BT")
_CONFLICT_COLOUR = "red"


class DrawingError(BondGraphError, RuntimeError):
    """A drawing cannot be made: Graphviz is missing or fails, or a bad format."""


def _quote(text):
    r"""A DOT double-quoted string holding *text* literally.

    Backslashes and double quotes are escaped and line breaks become the
    ``\n`` escape of Graphviz labels, so no name can end the string early
    or be read as a Graphviz escape sequence.

    Examples
    --------
    >>> print(_quote('say "hi"'))
    "say \"hi\""
    >>> print(_quote("a\\b\nc"))
    "a\\b\nc"
    """
    text = str(text).replace("\\", "\\\\").replace('"', '\\"')
    text = text.replace("\r\n", "\n").replace("\r", "\n").replace("\n", "\\n")
    return f'"{text}"'


def _attributes(attrs):
    return ", ".join(f"{key}={_quote(value)}" for key, value in attrs.items())


def _check_causality(bg, causality):
    if causality is None:
        return None
    if not isinstance(causality, CausalAssignment):
        raise CausalityError(
            "causality must be a CausalAssignment from assign_causality "
            f"(got {type(causality).__name__})"
        )
    where = f"the causality (assigned to model {causality.graph.name!r}) does not fit model {bg.name!r}"
    for bond in bg.bonds.values():
        if bond.name not in causality.bond_causality:
            raise CausalityError(f"{where}: it has no strokes for bond '{bond.name}'")
        for who in causality.bond_causality[bond.name]:
            if who is not None and who not in (bond.tail, bond.head):
                raise CausalityError(
                    f"{where}: bond '{bond.name}' joins {bond.tail} and {bond.head}, "
                    f"its strokes name '{who}'"
                )
    return causality


def _stroke_ends(bond, effort_to, flow_to):
    """Arrow names of the strokes at the (head, tail) ends of *bond*."""
    marks = {"head": [], "tail": []}

    def end(element):
        return "head" if element == bond.head else "tail"

    if effort_to is not None:
        marks[end(effort_to)].append("effort")
    if flow_to is not None:
        opposite = bond.tail if flow_to == bond.head else bond.head
        marks[end(opposite)].append("flow")
    names = {}
    for side, variables in marks.items():
        if len(variables) == 2:
            names[side] = _STROKES[("both", side)]
        elif variables:
            names[side] = _STROKES[(variables[0], side)]
        else:
            names[side] = ""
    return names["head"], names["tail"]


def _modulus_text(element):
    """The modulus of a TF/GY (MTF/MGY) as written in laws, with path names dotted; else None."""
    if not isinstance(element, TwoPort) or element.parameter is None:
        return None
    from .components import path_of
    from .expressions import expression_to_text

    try:
        return path_of(expression_to_text(element.parameter))
    except BondGraphError:
        return None


def _shown_name(element, owner):
    """The element's name inside its instance (the cluster says which instance)."""
    return element.name[len(owner):] if owner and element.name.startswith(owner) else element.name


def _node_label(element, show_variables, owner=""):
    if isinstance(element, Junction):
        return element.kind
    modulus = _modulus_text(element)
    label = f"{element.kind}:{modulus if modulus is not None else _shown_name(element, owner)}"
    if show_variables and element.states:
        label += "\n" + ", ".join(element.states)
    return label


def _named_port(bg, element_name, port):
    element = bg.element(element_name)
    if isinstance(element, (Storage, RField)) and element.ports != ("",):
        return port
    return ""


def to_dot(bg, causality=None, *, rankdir="LR", show_variables=False):
    """Graphviz DOT text of a bond graph, with its causal strokes.

    Parameters
    ----------
    bg : BondGraph
        The model; it need not be valid (a dangling element is drawn too).
    causality : CausalAssignment, optional
        Strokes to draw (see the module notes for the convention).  Without
        it the graph is drawn acausal.
    rankdir : {"LR", "RL", "TB", "BT"}
        Graphviz layout direction.
    show_variables : bool
        Add the effort and flow symbols to each bond's label and the state
        names to each storage element's label.

    Returns
    -------
    str
        DOT text, elements in insertion order and bonds in creation order.

    Raises
    ------
    CausalityError
        If *causality* is not an assignment of this model's bonds.
    DrawingError
        If *rankdir* is not a Graphviz direction.

    Examples
    --------
    >>> from bondgraph import BondGraph, Se, C, ZeroJunction
    >>> bg = BondGraph("tank"); bg.add(Se("p0"), ZeroJunction("J"), C("C1"))
    >>> _ = bg.connect("p0", "J"); _ = bg.connect("J", "C1")
    >>> print(to_dot(bg))
    digraph "tank" {
      rankdir="LR";
      node [shape="plaintext", fontname="Helvetica"];
      edge [dir="both", arrowhead="lvee", arrowtail="none", fontname="Helvetica", fontsize="10"];
      "p0" [label="Se:p0", tooltip="Se p0"];
      "J" [label="0", xlabel="J", tooltip="0-junction J"];
      "C1" [label="C:C1", tooltip="C C1"];
      "p0" -> "J" [label="b1", arrowhead="lvee", arrowtail="none", tooltip="b1: p0 -> J"];
      "J" -> "C1" [label="b2", arrowhead="lvee", arrowtail="none", tooltip="b2: J -> C1"];
    }
    """
    from .arguments import require_graph

    require_graph(bg, "to_dot: bg")
    if rankdir not in _RANKDIRS:
        raise DrawingError(f"rankdir must be one of {', '.join(_RANKDIRS)} (got {rankdir!r})")
    causality = _check_causality(bg, causality)
    in_conflict = set()
    if causality is not None:
        for conflict in causality.conflicts:
            in_conflict.update(getattr(conflict, "elements", ()))

    lines = [f"digraph {_quote(bg.name)} {{", f"  rankdir={_quote(rankdir)};"]
    lines.append(f"  node [{_attributes({'shape': 'plaintext', 'fontname': 'Helvetica'})}];")
    edge_defaults = {
        "dir": "both", "arrowhead": _HALF_ARROW, "arrowtail": "none",
        "fontname": "Helvetica", "fontsize": "10",
    }
    lines.append(f"  edge [{_attributes(edge_defaults)}];")

    owners, clusters = _clusters(bg)
    ports = {}
    for instance in bg.instances.values():
        for port, element in instance.ports.items():
            ports.setdefault(element, []).append(f"{instance.name}.{port}")
    nodes = {}
    for element in bg:
        owner = owners.get(element.name, "")
        attrs = {"label": _node_label(element, show_variables, owner)}
        if isinstance(element, Junction):
            attrs["xlabel"] = _shown_name(element, owner)
            attrs["tooltip"] = f"{element.kind}-junction {element.name}"
        else:
            attrs["tooltip"] = f"{element.kind} {element.name}"
            modulus = _modulus_text(element)
            if modulus is not None and modulus != element.name:
                attrs["xlabel"] = _shown_name(element, owner)
        if element.name in ports:
            attrs["xlabel"] = f"{attrs.get('xlabel', _shown_name(element, owner))} ({', '.join(ports[element.name])})"
            attrs["tooltip"] += f"; port {', '.join(ports[element.name])}"
        if element.name in in_conflict:
            attrs["fontcolor"] = _CONFLICT_COLOUR
        nodes[element.name] = f"{_quote(element.name)} [{_attributes(attrs)}];"
    lines += _cluster_lines(nodes, clusters, owners, "", "  ")
    # modulating signals: a detector's signal into the element it modulates
    sources = bg.signal_sources()
    for element in bg:
        for signal in element.inputs:
            detector = sources.get(signal)
            if detector is not None and detector.name != element.name:
                attrs = {"dir": "forward", "arrowhead": "normal", "arrowtail": "none",
                         "style": "dashed", "tooltip": f"signal {signal}"}
                lines.append(f"  {_quote(detector.name)} -> {_quote(element.name)} [{_attributes(attrs)}];")

    for bond in bg.bonds.values():
        label = bond.name
        if show_variables:
            label += f"\n{bond.effort.name}, {bond.flow.name}"
        attrs = {"label": label}
        tooltip = f"{bond.name}: {bond.tail} -> {bond.head}"
        head_mark, tail_mark = "", ""
        if causality is not None:
            effort_to, flow_to = causality.bond_causality[bond.name]
            head_mark, tail_mark = _stroke_ends(bond, effort_to, flow_to)
            tooltip += f"; effort to {effort_to or '?'}, flow to {flow_to or '?'}"
            if effort_to is None or flow_to is None:
                attrs["color"] = _CONFLICT_COLOUR
                attrs["style"] = "dashed"
        attrs["arrowhead"] = head_mark + _HALF_ARROW
        attrs["arrowtail"] = tail_mark or "none"
        attrs["tooltip"] = tooltip
        tail_port = _named_port(bg, bond.tail, bond.tail_port)
        head_port = _named_port(bg, bond.head, bond.head_port)
        if tail_port:
            attrs["taillabel"] = tail_port
        if head_port:
            attrs["headlabel"] = head_port
        lines.append(f"  {_quote(bond.tail)} -> {_quote(bond.head)} [{_attributes(attrs)}];")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _clusters(bg):
    """Flat element -> prefix of its innermost instance, and the tree of instances.

    The tree maps a prefix (``""`` for the model) to the instances directly
    inside it: ``(prefix of the instance, label)``.
    """
    from .components import SEPARATOR

    owners, tree = {}, {"": []}

    def visit(graph, prefix):
        for instance in graph.instances.values():
            inner = f"{prefix}{instance.name}{SEPARATOR}"
            tree.setdefault(prefix, []).append((inner, f"{instance.name}: {instance.part.name}"))
            tree.setdefault(inner, [])
            for name in instance.part.graph:
                owners[f"{inner}{name}"] = inner
            visit(instance.part, inner)

    visit(bg, "")
    return owners, tree


def _cluster_lines(nodes, tree, owners, prefix, indent):
    """Node lines of the elements owned by *prefix*, with a cluster per instance inside it."""
    lines = [indent + line for name, line in nodes.items() if owners.get(name, "") == prefix]
    for inner, label in tree.get(prefix, []):
        lines.append(f"{indent}subgraph {_quote('cluster_' + inner.rstrip('_'))} {{")
        lines.append(f"{indent}  label={_quote(label)}; style=\"rounded\"; fontname=\"Helvetica\";")
        lines += _cluster_lines(nodes, tree, owners, inner, indent + "  ")
        lines.append(f"{indent}}}")
    return lines


def _dot_program():
    return shutil.which("dot")


def _run_dot(text, fmt, timeout, options=()):
    program = _dot_program()
    if program is None:
        raise DrawingError(
            f"cannot draw {fmt.upper()}: the Graphviz 'dot' program was not found on PATH "
            "(install Graphviz, or write DOT text with to_dot / a '.dot' file)"
        )
    try:
        done = subprocess.run(
            [program, f"-T{fmt}", *options],
            input=text.encode("utf-8"),
            capture_output=True,
            timeout=timeout,
            check=False,
        )
    except subprocess.TimeoutExpired:
        raise DrawingError(f"Graphviz 'dot' did not finish within {timeout} s") from None
    except OSError as exc:
        raise DrawingError(f"cannot run Graphviz 'dot' ({program}): {exc}") from None
    if done.returncode != 0:
        message = done.stderr.decode("utf-8", "replace").strip().splitlines()
        detail = message[0] if message else f"exit status {done.returncode}"
        raise DrawingError(f"Graphviz 'dot -T{fmt}' failed: {detail}")
    return done.stdout


def _write_atomic(path, data):
    """Write bytes to *path* atomically (see :func:`bondgraph.files.write_atomic`)."""
    write_atomic(path, data)


def _format_of(path, format):
    if format is None:
        suffix = os.path.splitext(os.fspath(path))[1].lower().lstrip(".")
        format = {"gv": "dot"}.get(suffix, suffix)
        if not format:
            raise DrawingError(
                f"cannot tell the format of {os.fspath(path)!r}: give a suffix "
                f"({', '.join('.' + f for f in FORMATS)}) or a format"
            )
    format = str(format).lower()
    if format not in FORMATS:
        raise DrawingError(f"unknown drawing format {format!r} (known: {', '.join(FORMATS)})")
    return format


def render(bg, path, causality=True, format=None, *, rankdir="LR", show_variables=False,
           timeout=60, dpi=None):
    """Draw a bond graph to a file (atomically), with its causal strokes by default.

    Parameters
    ----------
    bg : BondGraph
    path : str or path-like
        The output file; it is replaced only once the drawing succeeded.
    causality : CausalAssignment or bool, optional
        Strokes to draw (see :func:`to_dot`).  ``True`` (default) or
        ``None``: causality is assigned here as ``python -m bondgraph draw``
        does (``assign_causality(bg, on_conflict="report")``: conflicts
        drawn, not raised); ``False``: the acausal drawing (``--no-causality``).
    format : {"dot", "svg", "png", "pdf"}, optional
        Default: from the suffix of *path* (``.gv`` is DOT).  DOT text is
        written without Graphviz; the other formats call ``dot``.
    rankdir, show_variables
        As for :func:`to_dot`.
    timeout : float
        Seconds to wait for Graphviz.
    dpi : float, optional
        Resolution of a PNG in dots per inch (Graphviz's default: 96);
        refused for the other formats, which are not bitmaps.

    Returns
    -------
    str
        The format written.

    Raises
    ------
    DrawingError
        If the format is unknown, Graphviz is not on ``PATH``, fails or
        times out.
    OSError
        If the file cannot be written.

    Examples
    --------
    >>> import os, tempfile
    >>> from bondgraph import BondGraph, Se, C
    >>> bg = BondGraph("src"); bg.add(Se("u"), C("C1")); _ = bg.connect("u", "C1")
    >>> out = os.path.join(tempfile.mkdtemp(), "src.dot")
    >>> render(bg, out)
    'dot'
    >>> text = open(out).read(); text.startswith('digraph "src"'), "effort to C1" in text
    (True, True)
    >>> _ = render(bg, out, causality=False); "effort to C1" in open(out).read()
    False
    """
    from .arguments import require_graph, require_path

    require_graph(bg, "render: bg")
    from .files import OutputPathError
    from .resources import check_real

    path = require_path(path, "render: path", error=OutputPathError)
    timeout = check_real(timeout, "render: timeout", positive=True, error=DrawingError)
    fmt = _format_of(path, format)
    options = ()
    if dpi is not None:
        if fmt != "png":
            raise DrawingError(f"render: dpi applies to PNG drawings only (the format is {fmt})")
        dpi = check_real(dpi, "render: dpi", minimum=1.0, maximum=2400.0, error=DrawingError)
        options = (f"-Gdpi={dpi:g}",)
    if causality is True or causality is None:
        from .causality import assign_causality

        causality = assign_causality(bg, on_conflict="report")
    elif causality is False:
        causality = None
    text = to_dot(bg, causality, rankdir=rankdir, show_variables=show_variables)
    data = text.encode("utf-8") if fmt == "dot" else _run_dot(text, fmt, timeout, options)
    _write_atomic(path, data)
    return fmt


def render_svg(bg, causality=None, *, timeout=60):
    """SVG text of the drawing, or None when Graphviz is not installed.

    Used by ``BondGraph._repr_svg_``: a notebook shows the drawing when
    ``dot`` is on ``PATH`` and falls back to the text repr otherwise.

    Raises
    ------
    DrawingError
        If ``dot`` is found but fails or times out.

    Examples
    --------
    >>> import shutil
    >>> from bondgraph import BondGraph, Se, C
    >>> bg = BondGraph(); bg.add(Se("u"), C("C1")); _ = bg.connect("u", "C1")
    >>> svg = render_svg(bg)
    >>> svg is None if shutil.which("dot") is None else "<svg" in svg
    True
    """
    if _dot_program() is None:
        return None
    return _run_dot(to_dot(bg, causality), "svg", timeout).decode("utf-8")
