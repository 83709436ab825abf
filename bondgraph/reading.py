"""Reading model files: TOML text to a validated bond graph, without executing anything.

TOML is read by :mod:`tomllib` once :mod:`bondgraph.file_limits` has bounded
the text, and every expression is parsed by
:func:`~bondgraph.expressions.parse_expression` against a table of exactly
the names that element may use.  Every problem found is reported at once in
a :class:`~bondgraph.exceptions.ModelFileError` whose message names the
file, the element, bond or instance, and the line.  ``[[component]]`` tables
read their part files (once each) and flatten them
(:mod:`bondgraph.components`).  The public entry points are
:func:`bondgraph.io.load` and :func:`bondgraph.io.loads`.

Examples
--------
>>> bg = loads('[[element]]\\nname = "u"\\ntype = "Se"\\n[[element]]\\nname = "R1"\\ntype = "R"\\n'
...            '[[bond]]\\nfrom = "u"\\nto = "R1"\\n')
>>> sorted(bg.elements)
['R1', 'u']
"""

from __future__ import annotations

import collections
import keyword
import math
import os
import re
import tomllib

import sympy

from .arguments import describe, require_path
from .elements import ELEMENT_TYPES
from .exceptions import ArgumentTypeError, ExpressionError, ModelError, ModelFileError
from .expressions import (
    KNOWN_CONSTANTS,
    KNOWN_FUNCTIONS,
    free_names,
    parse_equation,
    parse_expression,
    quote,
    reserved_name_problem,
)
from . import file_limits
from .file_limits import _LineMap
from .files import read_regular_file
from .graph import BondGraph

__all__ = ["load", "loads"]

#: At most this many problems are spelled out in an error message (all of
#: them are kept in the error's ``problems`` attribute).
_MAX_SHOWN = 20

_TOP_KEYS = ("name", "description", "functions", "parameters", "units", "element", "component", "port",
             "bond")
_COMPONENT_KEYS = ("name", "file", "library", "parameters")
_PORT_KEYS = ("name", "element", "domain")
_BOND_KEYS = ("from", "to", "name", "from_port", "to_port", "effort_to", "flow_to")

#: Keys an element table may hold besides ``name`` and ``type``, by type: the
#: keyword arguments of the element's constructor (``Element.file_keys``), so
#: that a new element type needs nothing here.
_ELEMENT_KEYS = {kind: cls.file_keys() for kind, cls in ELEMENT_TYPES.items() if cls.file_keys() is not None}
_EXPRESSION_KEYS = {"value", "parameter", "rate", "output", "effort", "flow", "signal"}
_TABLE_KEYS = {"rates", "outputs", "laws"}
_LIST_KEYS = {"inputs", "ports", "states"}
#: Left-hand sides of a one-port ``law``; the first is used as placeholder.
_LAW_LHS = {"R": ("e", "f"), "MR": ("e", "f"), "C": ("e",), "I": ("f",)}
#: Variables the right-hand side of a ``law`` may use, by left-hand side.
_LAW_RHS = {("R", "e"): {"f"}, ("R", "f"): {"e"}, ("MR", "e"): {"f"}, ("MR", "f"): {"e"},
            ("C", "e"): {"q"}, ("I", "f"): {"p"}}

_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_ONE = sympy.Integer(1)


def load(path: os.PathLike[str] | str, *, _context: _Context | None = None) -> BondGraph:
    """Read a model file.

    Parameters
    ----------
    path : str or os.PathLike
        A TOML model file (UTF-8, at most :data:`MAX_FILE_SIZE` bytes).
        Without a ``name`` key the model is named after the file.

    Returns
    -------
    BondGraph
        The model, validated.

    Raises
    ------
    ModelFileError
        For a path that is not a regular file (a directory, FIFO, socket or
        device: refused before it is opened, so reading never blocks), a
        file too large or beyond the other limits (``MAX_*``), not UTF-8, not
        TOML, or any problem with its keys, expressions, bonds or the
        model's validation; the message names the file, the element or bond
        and, where known, the line.
    OSError
        If the file cannot be opened.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = pathlib.Path(folder) / "tank.toml"
    ...     _ = path.write_text('[[element]]\\nname = "Q"\\ntype = "Sf"\\n'
    ...                         '[[element]]\\nname = "tank"\\ntype = "C"\\n'
    ...                         '[[bond]]\\nfrom = "Q"\\nto = "tank"\\n')
    ...     bg = load(path)
    >>> bg.name, bg.state_names()
    ('tank', ['q_tank'])
    """
    path = os.fspath(require_path(path, "load: path", error=ModelFileError))
    source = os.fsdecode(path)
    size = os.stat(path).st_size
    if size > file_limits.MAX_FILE_SIZE:
        raise ModelFileError(_too_large(source, size))
    raw = read_regular_file(path, max_size=file_limits.MAX_FILE_SIZE + 1, error=ModelFileError)
    if len(raw) > file_limits.MAX_FILE_SIZE:
        raise ModelFileError(_too_large(source, len(raw)))
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ModelFileError(
            f"{source}: the file is not UTF-8 text (byte {raw[error.start]:#04x} at offset {error.start})"
        ) from None
    stem = os.path.splitext(os.path.basename(source))[0]
    context = _context if _context is not None else _Context(os.path.dirname(os.path.abspath(path)))
    context = context.entering(os.path.realpath(path))
    return _Reader(source, context).read(text.removeprefix("\ufeff"), default_name=stem or "model")


def loads(text: str, *, source: str = "<string>",
          folder: os.PathLike[str] | str | None = None) -> BondGraph:
    """Read a model from TOML text.

    Parameters
    ----------
    text : str
        The model, in the format of ``docs/model_format.md``.
    source : str
        Name of the text in error messages (a file name).
    folder : str or os.PathLike, optional
        The folder that ``file`` components are read from (they must stay
        inside it); without it only ``library`` components can be used.

    Returns
    -------
    BondGraph
        The model, validated.

    Raises
    ------
    ModelFileError
        For any problem of the text; every problem found is listed.
    ArgumentTypeError
        If *text* is not a str (a ``TypeError``: decode bytes first, or use :func:`load`).

    Examples
    --------
    >>> loads('[[element]]\\nname = "R1"\\ntype = "R"\\nparamter = "r"', source="m.toml")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelFileError: m.toml, line 4, element 'R1': unknown key 'paramter' (allowed: name, type, parameter, law)
    """
    if not isinstance(text, str):
        raise ArgumentTypeError(f"loads: text: expected the model as str (got {describe(text)}; decode bytes "
                                f"first, or read the file with load)")
    limit = file_limits.MAX_FILE_SIZE
    if len(text) > limit or len(text.encode("utf-8", "surrogatepass")) > limit:
        raise ModelFileError(_too_large(source, len(text.encode("utf-8", "surrogatepass"))))
    context = _Context(None if folder is None else os.path.abspath(os.fspath(folder)))
    return _Reader(source, context).read(text, default_name="model")


def _too_large(source, size):
    return (f"{source}: the file is too large ({size} bytes; model files are limited to "
            f"{file_limits.MAX_FILE_SIZE} bytes)")


def _toml_type(value):
    """The TOML name of a value's type, with an article, for messages."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a float"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    return "a date/time"


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _valid_name(name):
    return isinstance(name, str) and bool(_NAME_RE.fullmatch(name)) and not keyword.iskeyword(name)


def _strip_prefix(message, prefix):
    return message[len(prefix) + 2:] if message.startswith(prefix + ": ") else message


class _Instance:
    """A ``[[component]]`` table being read."""

    def __init__(self, index, name, kind, where, overrides):
        self.index, self.name, self.kind, self.where, self.overrides = index, name, kind, where, overrides
        self.part = None
        self.path = None


class _Entry:
    """An element table being read."""

    def __init__(self, index, name, kind, table):
        self.index, self.name, self.kind, self.table = index, name, kind, table
        self.provisional = None
        self.failed = False


class _Context:
    """What the readings of one model and its component files share.

    ``folder`` is the folder of the file being read (None for text without
    one), ``stack`` the component files being read (to find cycles),
    ``cache`` the parts already read (each file is read once), ``counts``
    the instances and elements made so far in the whole model.
    """

    def __init__(self, folder, stack=(), cache=None, budget=None):
        self.folder = folder
        self.stack = tuple(stack)
        self.cache = {} if cache is None else cache
        self.budget = {"bytes": 0} if budget is None else budget
        self.failures = self.budget.setdefault("failures", {})

    def entering(self, path):
        return _Context(os.path.dirname(path), self.stack + (path,), self.cache, self.budget)


class _Reader:
    """One reading of one model text; collects problems and raises once."""

    def __init__(self, source, context=None):
        self.source = source
        self.context = context if context is not None else _Context(None)
        self.problems = []  # (place, text)
        self.units = {}
        self.failed_instances = set()
        self.reported = set()  # component files whose refusal this reading has reported
        self._functions_cache = None

    # -- problems ---------------------------------------------------------
    def problem(self, place, text):
        self.problems.append((place, text))

    def raise_problems(self):
        if not self.problems:
            return
        full = [f"{self.source}, {p}: {t}" if p else f"{self.source}: {t}" for p, t in self.problems]
        if len(full) == 1:
            message = full[0]
        else:
            short = [f"{p}: {t}" if p else t for p, t in self.problems[:_MAX_SHOWN]]
            more = len(full) - len(short)
            message = (f"{self.source}: {len(full)} problems: " + "; ".join(short)
                       + (f"; and {more} more" if more else ""))
        error = ModelFileError(message)
        error.problems = full
        error.source = self.source
        raise error

    def element_place(self, entry_or_index, key="", name=None):
        if isinstance(entry_or_index, _Entry):
            index, name = entry_or_index.index, entry_or_index.name
        else:
            index = entry_or_index
        line = self.lines.table("element", index - 1, key)
        who = f"element {quote(name)}" if name else f"element {index}"
        return f"line {line}, {who}" if line else who

    # -- the whole file ---------------------------------------------------
    def read(self, text, *, default_name):
        self.lines = _LineMap(text, self.source)
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as error:
            message = str(error)
            found = re.match(r"^(.*) \(at line (\d+), column (\d+)\)$", message, re.S)
            if found:
                what, line, column = found.groups()
                raise ModelFileError(
                    f"{self.source}: TOML syntax error at line {line}, column {column}: {what}"
                ) from None
            raise ModelFileError(f"{self.source}: TOML syntax error: {message}") from None
        except RecursionError:
            raise ModelFileError(f"{self.source}: TOML values are nested too deeply") from None

        for key in data:
            if key not in _TOP_KEYS:
                line = self.lines.top.get(key) or self.lines.section(key)
                self.problem(f"line {line}" if line else "",
                             f"unknown top-level key {quote(key)} (allowed: {', '.join(_TOP_KEYS)})")
        bg = BondGraph(self._string(data, "name", default_name))
        bg.description = self._string(data, "description", "")
        self.functions = self._functions(data.get("functions", []))
        for name in self.functions:
            bg.add_function(name)
        self.declared = self._parameters(data.get("parameters", {}))

        elements = self._array(data, "element")
        bonds = self._array(data, "bond")
        self.lines.check("element", len(elements))
        self.lines.check("bond", len(bonds))

        components = self._array(data, "component")
        ports = self._array(data, "port")
        self.lines.check("component", len(components))
        self.lines.check("port", len(ports))

        entries, seen = self._first_pass(elements)
        self.element_index = seen
        instances = self._read_components(components, seen)
        self._collect_names(entries, instances)
        for name, value in self.parameters.items():
            bg.add_parameter(name, value)
        for name, unit in self.units.items():
            if name in bg.parameters:
                bg.units[name] = unit
        # elements and instances in the order of the file, so that the flat
        # model has the order of the model that was written
        steps = [(self.lines.table("element", e.index - 1) or 0, 0, e.index, e) for e in entries]
        steps += [(self.lines.table("component", i.index - 1) or 0, 1, i.index, i) for i in instances]
        if not (self.lines.usable["element"] and self.lines.usable["component"]):
            steps = [(0, kind, index, item) for _, kind, index, item in steps]
        for *_, item in sorted(steps, key=lambda step: step[:3]):
            if isinstance(item, _Entry):
                if not item.failed:
                    self._build(bg, item)
            elif item.part is not None:
                self._instantiate(bg, item)
        self._ports(bg, ports)
        self._signal_units(bg, data.get("units", {}))
        self._bonds(bg, bonds, seen)
        self.raise_problems()
        from .components import part_problems

        problems = part_problems(bg) if bg.ports else bg.problems()
        for text in problems:
            self.problem(self._line_of_problem(text, bg), text)
        self.raise_problems()
        return bg

    # -- components and ports -------------------------------------------------
    def _component_place(self, index, key="", name=None):
        line = self.lines.table("component", index - 1, key)
        who = f"instance {quote(name)}" if isinstance(name, str) else f"component {index}"
        return f"line {line}, {who}" if line else who

    def _read_components(self, components, seen):
        """Check the ``[[component]]`` tables and read their parts (each file once)."""
        from .components import ComponentError, check_instance_name

        out, names = [], set()
        for index, table in enumerate(components, 1):
            name = table.get("name") if isinstance(table, dict) else None
            if isinstance(name, str):
                self.failed_instances.add(name)
            place = self._component_place(index, name=name)
            if not isinstance(table, dict):
                self.problem(place, f"must be a table, written [[component]] (got {_toml_type(table)})")
                continue
            bad = [key for key in table if key not in _COMPONENT_KEYS]
            for key in bad:
                self.problem(self._component_place(index, key, name),
                             f"unknown key {quote(key)} (allowed: {', '.join(_COMPONENT_KEYS)})")
            if "name" not in table:
                self.problem(place, "missing key 'name'")
                continue
            try:
                check_instance_name(name)
            except ComponentError as error:
                self.problem(self._component_place(index, "name"), str(error))
                continue
            if name in names or name in seen:
                self.problem(self._component_place(index, "name", name),
                             "the name is already used by an element or another instance")
                continue
            names.add(name)
            where = [key for key in ("file", "library") if key in table]
            if len(where) != 1:
                self.problem(place, "give exactly one of 'file' (a model file beside this one) and "
                                    "'library' (a part of bondgraph.library)")
                continue
            key = where[0]
            if not isinstance(table[key], str):
                self.problem(self._component_place(index, key, name),
                             f"'{key}' must be a string (got {_toml_type(table[key])})")
                continue
            overrides = table.get("parameters", {})
            if not isinstance(overrides, dict):
                self.problem(self._component_place(index, "parameters", name),
                             "'parameters' must be a table, written [component.parameters] "
                             f"(got {_toml_type(overrides)})")
                continue
            for sub, value in overrides.items():
                if not (_is_number(value) or isinstance(value, str)):
                    self.problem(self._component_place(index, f"parameters.{sub}", name),
                                 f"parameter '{sub}': the value must be a number or an expression "
                                 f"of the outer parameters (got {_toml_type(value)})")
            if bad or any(not (_is_number(v) or isinstance(v, str)) for v in overrides.values()):
                continue
            entry = _Instance(index, name, key, table[key], overrides)
            entry.part = self._read_part(entry, self._component_place(index, key, name))
            out.append(entry)
            if entry.part is not None:
                self.failed_instances.discard(name)
        return out

    def _read_part(self, entry, place):
        """The component of a ``[[component]]`` table, or None (a problem is recorded)."""
        from .components import MAX_COMPONENT_DEPTH

        if entry.kind == "library":
            from . import library

            try:
                path = library.path_of(entry.where)
            except ModelError as error:
                self.problem(place, str(error))
                return None
            shown = f"library part '{entry.where}'"
        else:
            shown = f"component file {quote(entry.where)}"
            folder = self.context.folder
            if folder is None:
                self.problem(place, f"{shown}: a model read from text has no folder to read "
                                    "component files from (pass loads(..., folder=...))")
                return None
            if os.path.isabs(entry.where) or "\0" in entry.where:
                self.problem(place, f"{shown} must be a path relative to the model's folder")
                return None
            root = os.path.realpath(folder)
            path = os.path.realpath(os.path.join(root, entry.where))
            if os.path.commonpath([root, path]) != root:
                self.problem(place, f"{shown} is outside the model's folder {root!r}")
                return None
            if not os.path.exists(path):
                self.problem(place, f"{shown} does not exist (looked for {path!r})")
                return None
        if path in self.context.stack:
            chain = " -> ".join(os.path.basename(p) for p in self.context.stack + (path,))
            self.problem(place, f"components include each other: {chain}")
            return None
        if len(self.context.stack) > MAX_COMPONENT_DEPTH:
            self.problem(place, f"components are nested more than {MAX_COMPONENT_DEPTH} levels deep")
            return None
        entry.path = path
        if path in self.context.cache:
            part = self.context.cache[path]
            if part is None and path not in self.reported:  # refused already: say so once
                self.reported.add(path)
                self.problem(place, f"{shown} cannot be used: {self.context.failures[path]}")
            return part
        self.context.cache[path] = None  # until it is read successfully
        self.context.failures[path] = "it was refused (see the first problem)"
        from .components import MAX_COMPONENT_BYTES

        try:
            self.context.budget["bytes"] += os.stat(path).st_size
        except OSError as error:
            self.problem(place, f"{shown}: {error.strerror or error}")
            return None
        if self.context.budget["bytes"] > MAX_COMPONENT_BYTES:
            self.problem(place, f"{shown}: the component files of this model hold more than "
                                f"{MAX_COMPONENT_BYTES} bytes in all")
            return None
        try:
            part = load(path, _context=self.context)
        except ModelFileError as error:
            problems = getattr(error, "problems", None) or [str(error)]
            more = f" (and {len(problems) - 1} more problem(s))" if len(problems) > 1 else ""
            self.context.failures[path] = problems[0] + more
            self.reported.add(path)
            self.problem(place, f"in {shown}: {problems[0]}{more}")
            return None
        except OSError as error:
            self.problem(place, f"{shown}: {error.strerror or error}")
            return None
        if not part.ports:
            self.problem(place, f"{shown} declares no [[port]]: nothing could connect to it")
            return None
        self.context.cache[path] = part
        return part

    def _instantiate(self, bg, entry):
        from . import components
        from .components import ComponentError

        made = self.context.budget.get("made", 0) + len(entry.part.graph)
        self.context.budget["made"] = made
        if made > components.MAX_COMPONENT_ELEMENTS:
            line = self.lines.table("component", entry.index - 1)
            self.failed_instances.add(entry.name)
            self.problem(f"line {line}" if line else "",
                         f"instance '{entry.name}': the components of this model make more than "
                         f"{components.MAX_COMPONENT_ELEMENTS} elements in all")
            return
        source = (("library", entry.where) if entry.kind == "library"
                  else ("file", entry.where, entry.path))
        try:
            instance = bg.add_instance(entry.name, entry.part, parameters=entry.overrides)
        except ModelError as error:
            self.failed_instances.add(entry.name)
            message = str(error)
            if not isinstance(error, ComponentError):
                message = f"instance '{entry.name}': {message}"
            self.problem(f"line {self.lines.table('component', entry.index - 1)}"
                         if self.lines.table("component", entry.index - 1) else "", message)
            return
        instance.source = source

    def _signal_units(self, bg, table):
        """The ``[units]`` table: units of signals, inputs and states (parameters have theirs inline)."""
        from .units import check_unit_text

        line = self.lines.top.get("units") or self.lines.section("units")
        if not isinstance(table, dict):
            self.problem(f"line {line}" if line else "",
                         f"'units' must be a table, written [units] (got {_toml_type(table)})")
            return
        names = set()
        for element in bg:
            names.update(element.inputs, element.signals, element.states)
        for name, unit in table.items():
            line = self.lines.section("units", name)
            place = f"line {line}, unit of {quote(name)}" if line else f"unit of {quote(name)}"
            if name in bg.parameters:
                self.problem(place, f"'{name}' is a parameter: give its unit in [parameters] "
                                    f"({name} = {{value = ..., unit = ...}})")
            elif name not in names:
                self.problem(place, "no signal, input or state of the model has this name")
            else:
                try:
                    bg.units[name] = check_unit_text(unit, "unit")
                except ModelError as error:
                    self.problem(place, str(error))

    def _string_keys(self, place, table, allowed):
        """Report each key of *table* not in *allowed* and each value that is not a string; True if none."""
        ok = True
        for key, value in table.items():
            if key not in allowed:
                self.problem(place, f"unknown key {quote(key)} (allowed: {', '.join(allowed)})")
                ok = False
            elif not isinstance(value, str):
                self.problem(place, f"'{key}' must be a string (got {_toml_type(value)})")
                ok = False
        return ok

    def _ports(self, bg, ports):
        for index, table in enumerate(ports, 1):
            line = self.lines.table("port", index - 1)
            place = f"port {index} (line {line})" if line else f"port {index}"
            if not isinstance(table, dict):
                self.problem(place, f"must be a table, written [[port]] (got {_toml_type(table)})")
                continue
            bad = not self._string_keys(place, table, _PORT_KEYS)
            missing = [key for key in ("name", "element") if key not in table]
            for key in missing:
                self.problem(place, f"missing key '{key}'")
            if bad or missing:
                continue
            try:
                bg.add_port(table["name"], table["element"], domain=table.get("domain"))
            except ModelError as error:
                self.problem(place, re.sub(r"^model '[^']*': ", "", str(error)))

    def _string(self, data, key, default):
        value = data.get(key, default)
        if not isinstance(value, str):
            line = self.lines.top.get(key)
            self.problem(f"line {line}" if line else "",
                         f"'{key}' must be a string (got {_toml_type(value)})")
            return default
        return value

    def _array(self, data, key):
        value = data.get(key, [])
        if not isinstance(value, list):
            line = self.lines.top.get(key) or self.lines.section(key)
            self.problem(f"line {line}" if line else "",
                         f"'{key}' must be an array of tables, written [[{key}]] (got {_toml_type(value)})")
            return []
        return value

    def _functions(self, value):
        line = self.lines.top.get("functions")
        place = f"line {line}" if line else ""
        if not isinstance(value, list):
            self.problem(place, f"'functions' must be an array of strings (got {_toml_type(value)})")
            return []
        names = []
        for item in value:
            if not _valid_name(item):
                self.problem(place, f"function name {quote(item)} is not valid: use letters, digits "
                                    "and '_', starting with a letter")
            elif reserved_name_problem(item, "function"):
                self.problem(place, reserved_name_problem(item, "function"))
            elif item not in names:
                names.append(item)
        return names

    def _parameters(self, table):
        line = self.lines.top.get("parameters") or self.lines.section("parameters")
        if not isinstance(table, dict):
            self.problem(f"line {line}" if line else "",
                         f"'parameters' must be a table, written [parameters] (got {_toml_type(table)})")
            return {}
        declared = {}
        for name, value in table.items():
            line = self.lines.section("parameters", name)
            place = f"line {line}, parameter {quote(name)}" if line else f"parameter {quote(name)}"
            if not _valid_name(name):
                self.problem(place, "not a valid name: use letters, digits and '_', starting with a letter")
                continue
            if reserved_name_problem(name, "parameter"):
                self.problem(place, reserved_name_problem(name, "parameter"))
                continue
            if name in KNOWN_FUNCTIONS or name in self.functions:
                self.problem(place, f"'{name}' is the name of a function")
                continue
            if isinstance(value, dict):
                value = self._parameter_with_unit(place, name, value)
                if value is False:
                    continue
            number = self._parameter_value(place, name, value)
            if number is not False:
                declared[name] = number
        return declared

    def _parameter_with_unit(self, place, name, table):
        """The value of ``{value = ..., unit = "..."}``, its unit noted; False if rejected."""
        from .units import check_unit_text

        wrong = [key for key in table if key not in ("value", "unit")]
        if wrong:
            self.problem(place, f"unknown key {quote(wrong[0])} (a parameter table has 'value' "
                                "and 'unit')")
            return False
        if "unit" in table:
            try:
                self.units[name] = check_unit_text(table["unit"], "unit")
            except ModelError as error:
                self.problem(place, str(error))
                return False
        return table.get("value", math.nan)

    def _parameter_value(self, place, name, value):
        """The default of a parameter (None for ``nan``), or False if rejected."""
        if isinstance(value, str):
            try:
                expr = parse_expression(value, names={}, where=f"parameter '{name}'")
            except ExpressionError as error:
                self.problem(place, _strip_prefix(str(error), f"parameter '{name}'"))
                return False
            if not expr.is_number or not expr.is_real:
                self.problem(place, f"the value must be a number or an expression of numbers "
                                    f"(got {quote(value)})")
                return False
            try:
                value = float(expr)
            except (ArithmeticError, TypeError, ValueError):
                value = math.inf  # e.g. exp(1000): refused below as not finite
        if not _is_number(value):
            self.problem(place, f"the value must be a number (got {_toml_type(value)})")
            return False
        value = float(value)
        if math.isnan(value):
            return None
        if not math.isfinite(value):
            self.problem(place, "the value must be finite (write nan for 'no default value')")
            return False
        return value

    # -- elements, first pass: keys, types and the names they introduce -----
    def _first_pass(self, elements):
        entries, seen = [], {}
        for index, table in enumerate(elements, 1):
            if not isinstance(table, dict):
                self.problem(self.element_place(index),
                             f"must be a table, written [[element]] (got {_toml_type(table)})")
                continue
            entry = self._check_element(index, table, seen)
            if entry is not None:
                entries.append(entry)
        return entries, seen

    def _check_element(self, index, table, seen):
        name, kind = table.get("name"), table.get("type")
        ok = True
        for key in ("name", "type"):
            if key not in table:
                self.problem(self.element_place(index, name=name if isinstance(name, str) else None),
                             f"missing key '{key}'")
                ok = False
        if "name" in table:
            if not isinstance(name, str):
                self.problem(self.element_place(index, "name"),
                             f"'name' must be a string (got {_toml_type(name)})")
                name, ok = None, False
            elif not _valid_name(name):
                self.problem(self.element_place(index, "name"),
                             f"element name {quote(name)} is not valid: use letters, digits and '_', "
                             "starting with a letter")
                ok = False
            elif name in seen:
                first = self.lines.table("element", seen[name] - 1)
                at = f" (first at line {first})" if first else f" (element {seen[name]})"
                self.problem(self.element_place(index, "name", name), f"duplicate element name{at}")
                return None
            else:
                seen[name] = index
        if isinstance(kind, int) and not isinstance(kind, bool) and kind in (0, 1):
            kind = str(kind)
        if "type" in table:
            if not isinstance(kind, str):
                self.problem(self.element_place(index, "type", name),
                             f"'type' must be a string (got {_toml_type(kind)})")
                ok = False
            elif kind not in ELEMENT_TYPES or kind not in _ELEMENT_KEYS:
                self.problem(self.element_place(index, "type", name),
                             f"unknown type {quote(kind)} (known: {', '.join(ELEMENT_TYPES)})")
                ok = False
        if not ok:
            return None
        entry = _Entry(index, name, kind, table)
        allowed = ("name", "type") + _ELEMENT_KEYS[kind]
        for key, value in table.items():
            if key not in allowed:
                self.problem(self.element_place(entry, key),
                             f"unknown key {quote(key)} (allowed: {', '.join(allowed)})")
                entry.failed = True
            elif key not in ("name", "type") and not self._check_value(entry, key, value):
                entry.failed = True
        if not entry.failed:
            entry.provisional = self._construct(entry, self._placeholders(entry))
            entry.failed = entry.provisional is None
        return entry

    def _check_value(self, entry, key, value):
        place = self.element_place(entry, key)
        got = _toml_type(value)
        if key in _EXPRESSION_KEYS:
            if isinstance(value, str) or _is_number(value):
                return self._finite(entry, key, value)
            self.problem(place, f"'{key}' must be a string (an expression) or a number (got {got})")
        elif key == "law":
            if isinstance(value, str):
                return True
            self.problem(place, f"'law' must be a string such as \"e = ...\" (got {got})")
        elif key == "state":
            if isinstance(value, str):
                return True
            self.problem(place, f"'state' must be a string, the name of the state (got {got})")
        elif key in _LIST_KEYS:
            if isinstance(value, list) and all(isinstance(v, str) for v in value):
                return True
            if isinstance(value, list):
                bad = next(v for v in value if not isinstance(v, str))
                got = f"an array holding {_toml_type(bad)}"
            self.problem(place, f"'{key}' must be an array of strings, e.g. [\"x\"] (got {got})")
        elif key in _TABLE_KEYS:
            if not isinstance(value, dict):
                self.problem(place, f"'{key}' must be a table of expressions, written "
                                    f"[element.{key}] (got {got})")
                return False
            ok = True
            for sub, item in value.items():
                if isinstance(item, str) or _is_number(item):
                    ok = self._finite(entry, f"{key}.{sub}", item) and ok
                else:
                    self.problem(self.element_place(entry, f"{key}.{sub}"),
                                 f"{quote(f'{key}.{sub}')} must be a string (an expression) or a number "
                                 f"(got {_toml_type(item)})")
                    ok = False
            return ok
        return False

    def _finite(self, entry, key, value):
        if isinstance(value, float) and not math.isfinite(value):
            self.problem(self.element_place(entry, key), f"{quote(key)} must be a finite number")
            return False
        return True

    def _placeholders(self, entry):
        """Constructor arguments with a placeholder for every expression."""
        args = {}
        for key, value in entry.table.items():
            if key in ("name", "type"):
                continue
            if key in _EXPRESSION_KEYS:
                args[key] = _ONE
            elif key == "law":
                args[key] = (_LAW_LHS[entry.kind][0], _ONE)
            elif key in _TABLE_KEYS:
                args[key] = {sub: _ONE for sub in value}
            elif key in _LIST_KEYS:
                args[key] = tuple(value)
            else:
                args[key] = value
        return args

    def _construct(self, entry, args):
        try:
            return ELEMENT_TYPES[entry.kind](entry.name, **args)
        except (ModelError, TypeError) as error:
            message = " ".join(str(error).split())
            message = _strip_prefix(message, f"element '{entry.name}'")
            self.problem(self.element_place(entry), message)
            return None

    def _collect_names(self, entries, instances=()):
        """Global names: parameters (declared and automatic), signals, states, instances' names."""
        self.owners = {}
        from .components import flat_names

        for instance in instances:
            if instance.part is not None:
                for name in flat_names(instance.name, instance.part):
                    self.owners.setdefault(name, instance)
        for entry in entries:
            if entry.failed:
                continue
            element = entry.provisional
            for name in (*element.inputs, *element.signals, *element.states):
                self.owners.setdefault(name, entry)
        self.parameters = dict(self.declared)
        self.introduced = {}
        for entry in entries:
            if entry.failed or not hasattr(entry.provisional, "parameter"):
                continue
            text = entry.table.get("parameter")
            if text is None:
                default = entry.provisional.parameter
                used = [default.name] if isinstance(default, sympy.Symbol) else []
            elif isinstance(text, str):
                try:
                    used = sorted(free_names(text, where=f"element '{entry.name}' parameter"))
                except ExpressionError as error:
                    self.problem(self.element_place(entry, "parameter") + " parameter",
                                 _strip_prefix(str(error), f"element '{entry.name}' parameter"))
                    entry.failed = True
                    continue
            else:
                used = []
            local = entry.provisional.local_names()
            for name in used:
                if name in local:
                    self.problem(self.element_place(entry, "parameter") + " parameter",
                                 f"'{name}' is a variable of the element; a parameter expression "
                                 "may use parameters, signals and t only")
                    entry.failed = True
                elif name in self.functions:
                    self.problem(self.element_place(entry, "parameter") + " parameter",
                                 f"'{name}' is a function; call it as {name}(...)")
                    entry.failed = True
                elif (name not in self.parameters and name not in self.owners and name != "t"
                        and name not in KNOWN_CONSTANTS):
                    self.parameters[name] = None
                    self.introduced[name] = entry
        self.globals = {name: sympy.Symbol(name)
                        for name in ({"t"} | set(self.parameters) | set(self.owners))}
        self._check_shadowing(entries)

    def _check_shadowing(self, entries):
        """A parameter or signal must not have the name of a local variable."""
        clashes = {}
        global_names = set(self.parameters) | set(self.owners)
        for entry in entries:
            if entry.failed:
                continue
            element = entry.provisional
            local = element.local_names() - set(element.states)
            for name in sorted(local & global_names):
                clashes.setdefault(name, []).append(entry)
        for name, where in clashes.items():
            if name in self.parameters:
                line = self.lines.section("parameters", name) if name in self.declared else None
                what = f"parameter '{name}'"
            else:
                line, what = None, f"signal '{name}' of element '{self.owners[name].name}'"
            listing = ", ".join(f"'{entry.name}'" for entry in where)
            self.problem(f"line {line}" if line else "",
                         f"{what} has the name of a local variable of element{'s' if len(where) > 1 else ''} "
                         f"{listing}; rename it")
            for entry in where:
                entry.failed = True

    # -- elements, second pass: expressions and the final element ------------
    def _build(self, bg, entry):
        args = {}
        for key, value in entry.table.items():
            if key in ("name", "type"):
                continue
            if key in _EXPRESSION_KEYS:
                args[key] = self._expression(entry, key, value, self._allowed(entry, key))
            elif key == "law":
                args[key] = self._law(entry, value)
            elif key in _TABLE_KEYS:
                args[key] = {sub: self._expression(entry, f"{key}.{sub}", item,
                                                   self._allowed(entry, key))
                             for sub, item in value.items()}
                if any(v is None for v in args[key].values()):
                    args[key] = None
            elif key in _LIST_KEYS:
                args[key] = tuple(value)
            else:
                args[key] = value
        if any(v is None for v in args.values()):
            return
        element = self._construct(entry, args)
        if element is None:
            return
        bg.add(element)
        # BondGraph.add declares every free symbol of a ``parameter`` as a
        # parameter, signals and states included; keep only real parameters.
        parameter = getattr(element, "parameter", None)
        if isinstance(parameter, sympy.Basic):
            for symbol in parameter.free_symbols:
                if symbol.name not in self.parameters:
                    bg.parameters.pop(symbol.name, None)

    def _allowed(self, entry, key):
        """Local names an expression under *key* may use."""
        element = entry.provisional
        if key == "value":
            return element.local_names()
        if key in ("rate", "output"):
            state = element.local_states[0]
            return {state, element.port_variables("")[0].name} if key == "rate" else {state}
        if key == "rates":
            inputs = {element.port_variables(port)[0].name for port in element.ports}
            return inputs | set(element.local_states)
        if key == "outputs":
            return set(element.local_states)
        if key == "laws":
            given = set(entry.table["laws"])
            return {f"f_{p}" if f"e_{p}" in given else f"e_{p}" for p in element.ports}
        return set()  # parameter, effort, flow, signal

    def _names(self, local):
        return collections.ChainMap({name: sympy.Symbol(name) for name in local}, self.globals)

    def _function_table(self):
        if self._functions_cache is None:
            self._functions_cache = {name: sympy.Function(name) for name in self.functions}
        return self._functions_cache

    def _expression(self, entry, key, value, local):
        if _is_number(value):
            return sympy.Integer(value) if isinstance(value, int) else sympy.Float(value)
        label = f"element '{entry.name}' {key}"
        try:
            return parse_expression(value, names=self._names(local),
                                    functions=self._function_table(), where=label)
        except ExpressionError as error:
            self._expression_problem(entry, key, label, error)
            return None

    def _law(self, entry, text):
        label = f"element '{entry.name}' law"
        lhs_names = _LAW_LHS[entry.kind]
        local = set().union(*(_LAW_RHS[(entry.kind, lhs)] for lhs in lhs_names)) | set(lhs_names)
        try:
            lhs, rhs = parse_equation(text, lhs=set(lhs_names), names=self._names(local),
                                      functions=self._function_table(), where=label)
        except ExpressionError as error:
            self._expression_problem(entry, "law", label, error)
            return None
        allowed = _LAW_RHS[(entry.kind, lhs)]
        wrong = sorted(s.name for s in rhs.free_symbols if s.name in local and s.name not in allowed)
        if wrong:
            self.problem(self.element_place(entry, "law") + " law",
                         f"the right-hand side of '{lhs} = ...' may not use {', '.join(wrong)} "
                         f"(it may use {', '.join(sorted(allowed))}, parameters, signals and t)")
            return None
        return (lhs, rhs)

    def _expression_problem(self, entry, key, label, error):
        text = _strip_prefix(str(error), label)
        if "unknown name" in text:
            text += (" - declare parameters under [parameters] and input signals in a "
                     "source's 'inputs'")
        self.problem(self.element_place(entry, key) + f" {key}", text)

    # -- bonds --------------------------------------------------------------
    def _bonds(self, bg, bonds, seen):
        from .components import resolve_end

        explicit = {t.get("name") for t in bonds if isinstance(t, dict)}
        used = set()
        counter = 0
        self.bond_lines = {}
        for index, table in enumerate(bonds, 1):
            line = self.lines.table("bond", index - 1)
            name = table.get("name") if isinstance(table, dict) else None
            who = f"bond {index}" + (f" {quote(name)}" if isinstance(name, str) else "")
            place = f"{who} (line {line})" if line else who
            if not isinstance(table, dict):
                self.problem(place, f"must be a table, written [[bond]] (got {_toml_type(table)})")
                continue
            ok = self._string_keys(place, table, _BOND_KEYS)
            for key in ("from", "to"):
                if key not in table:
                    self.problem(place, f"missing key '{key}'")
                    ok = False
                elif isinstance(table[key], str) and table[key] not in seen and "." not in table[key]:
                    self.problem(place, f"unknown element {quote(table[key])} in '{key}'")
                    ok = False
            if not ok:
                continue
            if any(table[key].partition(".")[0] in self.failed_instances for key in ("from", "to")):
                continue  # an instance that failed to build was reported already
            try:
                ends = [resolve_end(bg, table[key], what=f"'{key}'") for key in ("from", "to")]
            except ModelError as error:
                self.problem(place, str(error))
                continue
            if ends[0] not in bg.graph or ends[1] not in bg.graph:
                continue  # an end that failed to build was reported already
            if name is None:
                counter += 1
                while f"b{counter}" in explicit or f"b{counter}" in used:
                    counter += 1
                name = f"b{counter}"
            strokes = {key: table[key] for key in ("effort_to", "flow_to") if key in table}
            try:
                bg.connect(table["from"], table["to"], name=name, tail_port=table.get("from_port"),
                           head_port=table.get("to_port"), **strokes)
            except ModelError as error:
                self.problem(place, re.sub(r"^bond '[^']*': ", "", str(error)))
                continue
            used.add(name)
            self.bond_lines[name] = line

    def _line_of_problem(self, text, bg):
        """``line N`` of the first element or bond a validation message names."""
        for quoted in re.findall(r"'([^']*)'", text):
            if quoted in self.element_index:
                line = self.lines.table("element", self.element_index[quoted] - 1)
                if line:
                    return f"line {line}"
            if self.bond_lines.get(quoted):
                return f"line {self.bond_lines[quoted]}"
        return ""
