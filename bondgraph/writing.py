"""Writing model files: a bond graph to TOML text, and atomic saving.

Every expression is written with
:func:`~bondgraph.expressions.expression_to_text`; nothing whose reading
depends on order is left to a default (the ports of fields and two-ports are
always written), so that reading the text back gives the same model.  A
model with instances is written as a composite model (``[[component]]``
tables, bonds to ``INSTANCE.PORT``) unless ``flat=True``.  The public entry
points are :func:`bondgraph.io.dumps` and :func:`bondgraph.io.save`.

Examples
--------
>>> from bondgraph import BondGraph, Se, R
>>> bg = BondGraph("r"); bg.add(Se("u"), R("R1")); _ = bg.connect("u", "R1")
>>> print(dumps(bg).splitlines()[-3:])
['from = "u"', 'to = "R1"', 'name = "b1"']
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import TYPE_CHECKING
import re

import sympy

from .arguments import require_graph, require_path
from .elements import ELEMENT_TYPES, RField, Storage, TwoPort
from .exceptions import ExpressionError, ModelFileError
from .expressions import expression_to_text
from .file_limits import MAX_FILE_SIZE
from .files import OutputPathError, read_regular_file, write_atomic
from .reading import _ELEMENT_KEYS, _LIST_KEYS, _TABLE_KEYS

if TYPE_CHECKING:
    from .graph import BondGraph

__all__ = ["dumps", "save"]

_BARE_KEY_RE = re.compile(r"^[A-Za-z0-9_-]+$")



def dumps(bg: BondGraph, *, flat: bool = False,
          _sources: dict[str, tuple[str, str]] | None = None) -> str:
    """The TOML text of a model.

    Every expression is written with
    :func:`~bondgraph.expressions.expression_to_text`, so that
    ``loads(dumps(bg))`` gives back an equivalent graph: same elements with
    the same attributes, bonds, ports, parameters and functions.  Parameters
    without a default are written ``nan``.

    Parameters
    ----------
    bg : BondGraph

    Returns
    -------
    str

    Raises
    ------
    ModelFileError
        If an element has no model-file form (a subclass unknown to the
        format) or holds an expression that cannot be written as text.

    Examples
    --------
    >>> from bondgraph import BondGraph, Sf, C
    >>> bg = BondGraph("tank", parameters={"A": 2.0}); bg.add(Sf("Q"), C("T", parameter="A"))
    >>> _ = bg.connect("Q", "T")
    >>> print(dumps(bg))
    name = "tank"
    <BLANKLINE>
    [parameters]
    A = 2.0
    <BLANKLINE>
    [[element]]
    name = "Q"
    type = "Sf"
    <BLANKLINE>
    [[element]]
    name = "T"
    type = "C"
    parameter = "A"
    <BLANKLINE>
    [[bond]]
    from = "Q"
    to = "T"
    name = "b1"
    <BLANKLINE>
    """
    require_graph(bg, "dumps: bg")
    from .components import composite_layout

    layout = None if flat or not bg.instances else composite_layout(bg, _sources)
    out = [f"name = {_toml_string(str(bg.name))}"]
    if bg.description:
        out.append(f"description = {_toml_string(str(bg.description))}")
    if bg.functions:
        out.append(f"functions = {_toml_array(sorted(bg.functions))}")
    parameters = {name: value for name, value in bg.parameters.items()
                  if layout is None or name not in layout.inner_parameters}
    if parameters:
        out += ["", "[parameters]"]
        for name, value in parameters.items():
            number = _toml_number(value, name)
            unit = bg.units.get(name)
            if unit is not None:
                number = f"{{value = {number}, unit = {_toml_string(unit)}}}"
            out.append(f"{_toml_key(name)} = {number}")
    inner = set() if layout is None else layout.inner_names
    signal_units = {name: unit for name, unit in bg.units.items()
                    if name not in bg.parameters and name not in inner}
    if signal_units:
        out += ["", "[units]"] + [f"{_toml_key(n)} = {_toml_string(u)}" for n, u in signal_units.items()]
    for element in bg:
        if layout is None or element.name not in layout.owner:
            out += [""] + _element_lines(element)
        elif element.name in layout.first:
            out += [""] + _component_lines(layout.first[element.name])
    for instance in ([] if layout is None else layout.without_elements):
        out += [""] + _component_lines(instance)
    for port, inner in bg.ports.items():
        target = inner if layout is None else layout.end(inner, f"port '{port}'")
        out += ["", "[[port]]", f"name = {_toml_string(port)}", f"element = {_toml_string(target)}"]
        if port in bg.port_domains:
            out.append(f"domain = {_toml_string(bg.port_domains[port])}")
    for bond in bg.bonds.values():
        if layout is not None and bond.name in layout.inner_bonds:
            continue
        end: Callable[[str], str] = (lambda name: name) if layout is None else (
            lambda name, bond=bond: layout.end(name, f"bond '{bond.name}'"))  # type: ignore[misc]  # mypy cannot infer a lambda with a default in a conditional
        out += ["", "[[bond]]", f"from = {_toml_string(end(bond.tail))}",
                f"to = {_toml_string(end(bond.head))}", f"name = {_toml_string(bond.name)}"]
        for key, end_name, port in (("from_port", bond.tail, bond.tail_port),
                                    ("to_port", bond.head, bond.head_port)):
            if _has_named_ports(bg.element(end_name)):
                out.append(f"{key} = {_toml_string(port)}")
        for key in ("effort_to", "flow_to"):
            if getattr(bond, key, None) is not None:
                out.append(f"{key} = {_toml_string(end(getattr(bond, key)))}")
    return "\n".join(out) + "\n"


def _component_lines(entry):
    """The ``[[component]]`` table of one instance (``entry``: a components.LayoutEntry)."""
    lines = ["[[component]]", f"name = {_toml_string(entry.name)}",
             f"{entry.kind} = {_toml_string(entry.where)}"]
    if entry.overrides:
        lines += ["", "[component.parameters]"]
        for key, value in entry.overrides.items():
            if isinstance(value, str):  # the outer function a part's function is bound to
                text = _toml_string(value)
            elif isinstance(value, sympy.Basic):
                text = _toml_string(_text(value, f"instance '{entry.name}' parameter '{key}'"))
            else:
                text = _toml_number(value, f"{entry.name}.{key}")
            lines.append(f"{_toml_key(key)} = {text}")
    return lines


def _has_named_ports(element):
    """True for elements whose bonds' ports are written: fields, and TF/GY (ports 1 and 2).

    A TF or GY's ports set the sign of its laws, and a bond may sit on a port
    against its direction (``connect(..., head_port="2")``): its ports are
    always written, so that ``load`` never has to guess them from the order
    of the bonds.
    """
    return isinstance(element, TwoPort) or (isinstance(element, (Storage, RField)) and element.ports != ("",))


def _element_lines(element):
    kind = element.kind
    cls = ELEMENT_TYPES.get(kind)
    if cls is None or kind not in _ELEMENT_KEYS or not isinstance(element, cls):
        raise ModelFileError(
            f"cannot write element '{element.name}': {type(element).__name__} has no model-file form"
        )
    attributes = element.attributes()
    extra = [key for key in attributes if key not in _ELEMENT_KEYS[kind]]
    if extra:
        raise ModelFileError(
            f"cannot write element '{element.name}': attribute(s) {', '.join(extra)} of "
            f"{kind} have no model-file key"
        )
    lines = ["[[element]]", f"name = {_toml_string(element.name)}", f"type = {_toml_string(kind)}"]
    tables = []
    for key in _ELEMENT_KEYS[kind]:
        if key not in attributes:
            continue
        value = attributes[key]
        where = f"element '{element.name}' {key}"
        if key == "law":
            lhs, rhs = value
            lines.append(f"law = {_toml_string(f'{lhs} = {_text(rhs, where)}')}")
        elif key in _TABLE_KEYS:
            tables += ["", f"[element.{key}]"]
            tables += [f"{_toml_key(str(sub))} = {_toml_string(_text(item, f'{where}.{sub}'))}"
                       for sub, item in value.items()]
        elif key in _LIST_KEYS:
            if value or key != "inputs":
                lines.append(f"{key} = {_toml_array(list(value))}")
        elif key == "state":
            lines.append(f"state = {_toml_string(value)}")
        else:
            lines.append(f"{key} = {_toml_string(_text(value, where))}")
    return lines + tables


def _text(expr, where):
    try:
        return expression_to_text(expr)
    except ExpressionError as error:
        raise ModelFileError(f"cannot write {where}: {error}") from None


def _toml_string(text):
    """A TOML basic string: quotes, backslashes and control characters escaped.

    Examples
    --------
    >>> print(_toml_string('a "b" \\\\ c\\n'))
    "a \\"b\\" \\\\ c\\n"
    """
    out = ['"']
    for char in text:
        if char == '"':
            out.append('\\"')
        elif char == "\\":
            out.append("\\\\")
        elif char in _ESCAPES:
            out.append(_ESCAPES[char])
        elif ord(char) < 0x20 or ord(char) == 0x7F:
            out.append(f"\\u{ord(char):04X}")
        else:
            out.append(char)
    out.append('"')
    return "".join(out)


_ESCAPES = {"\n": "\\n", "\t": "\\t", "\r": "\\r", "\b": "\\b", "\f": "\\f"}


def _toml_key(key):
    return key if _BARE_KEY_RE.match(key) else _toml_string(key)


def _toml_array(items):
    return "[" + ", ".join(_toml_string(str(item)) for item in items) + "]"


def _toml_number(value, name):
    if value is None:
        return "nan"
    if isinstance(value, bool) or not isinstance(value, (int, float, sympy.Number)):
        raise ModelFileError(f"cannot write parameter '{name}': its value {value!r} is not a number")
    value = float(value)
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return repr(value)


def save(bg: BondGraph, path: os.PathLike[str] | str, *, flat: bool = False) -> None:
    """Write a model file, atomically.

    The text is written to a temporary file in the same directory, flushed
    to disk, then moved over *path* with :func:`os.replace`: a reader sees
    the old file or the new one, never half a file, and a failure leaves the
    old file untouched and no temporary file behind.  An existing file keeps
    its permissions; a symbolic link is followed.

    Parameters
    ----------
    bg : BondGraph
    path : str or os.PathLike

    Raises
    ------
    ModelFileError
        If the model cannot be written as text (see :func:`dumps`).
    OSError
        If the file cannot be written.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from bondgraph import BondGraph, Se, R
    >>> from bondgraph.io import load
    >>> bg = BondGraph("r"); bg.add(Se("u"), R("R1")); _ = bg.connect("u", "R1")
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = pathlib.Path(folder) / "r.toml"
    ...     save(bg, path)
    ...     print(sorted(load(path).elements))
    ['R1', 'u']
    """
    require_graph(bg, "save: bg")
    path = require_path(path, "save: path", error=OutputPathError)
    folder = os.path.dirname(os.path.abspath(os.fspath(path)))
    text = dumps(bg, flat=True) if flat else _composite_text(bg, folder, {}, os.fspath(path))
    write_atomic(path, text, write=lambda handle, data: _write(handle, data))


def _composite_text(bg, folder, written, target):
    """The text of *bg* saved in *folder*, writing the parts its instances need beside it.

    An instance of a library part names it; one read from a file inside
    *folder* names that file; any other part (built in Python, or from a
    file elsewhere) is written to ``<part name>.toml`` in *folder* (a free
    name: ``_2``, ``_3``, ... when taken by another file).  *written* maps
    the files written by this save to their text.
    """
    if not bg.instances:
        return dumps(bg)
    root = os.path.realpath(folder)
    sources = {}
    for instance in bg.instances.values():
        source = instance.source
        if source is not None and source[0] == "library":
            continue
        if source is not None and source[0] == "file":
            relative = os.path.relpath(os.path.realpath(source[2]), root)
            if not relative.startswith(os.pardir) and os.path.isfile(source[2]):
                sources[instance.name] = ("file", relative.replace(os.sep, "/"))
                continue
        text = _composite_text(instance.part, folder, written, target)
        stem = re.sub(r"[^A-Za-z0-9_-]", "_", str(instance.part.name))[:60] or "part"
        for serial in range(1, 1000):
            name = f"{stem}.toml" if serial == 1 else f"{stem}_{serial}.toml"
            path = os.path.join(folder, name)
            if os.path.abspath(path) == os.path.abspath(target):
                continue
            if written.get(path) == text:
                break
            if path in written:
                continue
            if not os.path.exists(path):
                write_atomic(path, text)
                written[path] = text
                break
            try:
                same = read_regular_file(path, max_size=MAX_FILE_SIZE + 1, error=OSError) == text.encode()
            except OSError:
                same = False
            if same:
                written[path] = text
                break
        else:
            raise ModelFileError(f"cannot write the part of instance '{instance.name}': no free file "
                                 f"name {stem}_N.toml in {folder!r}")
        sources[instance.name] = ("file", name)
    return dumps(bg, _sources=sources)


def _write(handle, data):
    """Write *data* to an open binary file (a seam for tests)."""
    handle.write(data)
