"""Components: bond graphs with named ports, used inside other bond graphs.

A *component* is an ordinary :class:`~bondgraph.BondGraph` with named
*ports*; a port names an inner element (usually a junction) that outer bonds
attach to, and several ports may name one element.  A model uses a component
under an *instance* name, and the instance is **flattened** at once: its
elements, bonds and parameters are copied into the model under path names,
``<instance>__<name>`` (the spring ``spring`` of instance ``sd1`` is the
element ``sd1__spring``, its state ``q_sd1__spring``, its parameter ``k`` the
parameter ``sd1__k``).  A double underscore is valid in every name the
toolkit writes (laws, generated Python and C) and :func:`path_of` reads it
back as ``sd1.spring``.  Every analysis sees an ordinary flat model.

Parameters of an instance keep the component's defaults unless overridden:
by a number (the flat parameter ``sd1__k`` takes it as its default) or by an
expression of the outer model's parameters (substituted into the copied
laws: no flat parameter then).  Two instances of one part are independent.
A part's functions (``phi(P)`` of the servovalve) are the model's functions
of the same name unless an instance binds them to other ones, by the same
overrides: ``parameters={"phi": "phi_P"}`` makes the instance's laws call the
outer model's function ``phi_P`` (declared there if new), so two instances
of one part may have different functions.

Limits (the same spirit as the model-file limits of :mod:`bondgraph.io`):
components nest at most :data:`MAX_COMPONENT_DEPTH` levels, and a flattened
model holds at most ``MAX_ELEMENTS`` elements, ``MAX_BONDS`` bonds and
:data:`MAX_INSTANCES` instances in all.

Examples
--------
>>> from bondgraph import BondGraph, ZeroJunction, OneJunction, C, R, Se, I, state_equations
>>> part = BondGraph("spring_damper", parameters={"k": 100.0, "b": 1.0})
>>> part.add(OneJunction("J"), C("spring", parameter="1/k"), R("damper", parameter="b"))
>>> _ = part.connect("J", "spring"); _ = part.connect("J", "damper")
>>> part.add_port("a", "J")
>>> bg = BondGraph("msd", parameters={"m": 2.0, "b0": 0.5})
>>> bg.add(Se("F"), OneJunction("v"), I("mass", parameter="m"))
>>> sd = bg.add_instance("sd1", part, parameters={"k": 400.0, "b": "2*b0"})
>>> _ = bg.connect("F", "v"); _ = bg.connect("v", "mass"); _ = bg.connect("v", "sd1.a")
>>> sorted(bg.elements)
['F', 'mass', 'sd1__J', 'sd1__damper', 'sd1__spring', 'v']
>>> bg.parameters
{'m': 2.0, 'b0': 0.5, 'sd1__k': 400.0}
>>> state_equations(bg).rhs
[F - 2*b0*p_mass/m - q_sd1__spring*sd1__k, p_mass/m]
>>> path_of("q_sd1__spring")
'q_sd1.spring'
"""

from __future__ import annotations

import keyword
import re
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import sympy
from sympy.core.function import UndefinedFunction

from .elements import ELEMENT_TYPES
from .exceptions import ExpressionError, ModelError

if TYPE_CHECKING:
    from .elements import Element
    from .graph import Bond, BondGraph

__all__ = [
    "SEPARATOR", "MAX_COMPONENT_DEPTH", "MAX_INSTANCES", "MAX_COMPONENT_BYTES",
    "MAX_COMPONENT_ELEMENTS", "ComponentError", "Instance",
    "add_instance", "flat_name", "path_of", "part_problems",
]

#: Joins an instance name and an inner name in the flat model (``sd1__spring``).
SEPARATOR = "__"
#: Deepest nesting of components (a part using a part ... ), as files or in Python.
MAX_COMPONENT_DEPTH = 8
#: Most instances in one flattened model, counting nested ones.
MAX_INSTANCES = 20_000
#: Most elements made by flattening while one model file is read, counting
#: the instances inside parts (each part file is read and flattened once).
MAX_COMPONENT_ELEMENTS = 40_000
#: Most bytes of component files read for one model (each file is read once,
#: and each is also bounded like any model file).
MAX_COMPONENT_BYTES = 8_000_000

_INSTANCE_RE = re.compile(r"^[A-Za-z](?:[A-Za-z0-9]|_(?!_))*$")


class ComponentError(ModelError):
    """A bad composite model: the message names the instance (and the port, parameter or file)."""


class Instance:
    """One use of a component inside a model (already flattened into it).

    Attributes
    ----------
    name : str
        The instance name (``sd1``).
    part : BondGraph
        The component, as given (a copy).
    parameters : dict
        The overrides as given: parameter name -> float or sympy expression
        of the outer model's parameters; function name -> the name (str) of
        the outer model's function the instance calls instead.
    source : tuple or None
        Where the part came from: ``("file", path)``, ``("library", name)``
        (read from a file, or given unchanged by :func:`bondgraph.library.load`)
        or None (built in Python).
    elements, bonds : dict flat name -> object
        What the instance put in the model (to detect later changes).
    parameter_names : dict flat name -> float or None
        The flat parameters it declared, with the default it gave them.
    ports : dict port name -> flat element name
    """

    def __init__(self, name: str, part: BondGraph, parameters: dict[str, Any],
                 source: tuple[str, str] | None) -> None:
        self.name = name
        self.part = part
        self.parameters = parameters
        self.source = source
        self.elements: dict[str, Element] = {}
        self.bonds: dict[str, Bond] = {}
        self.parameter_names: dict[str, float | None] = {}
        self.ports: dict[str, str] = {}
        self.port_domains: dict[str, str] = {}

    def __repr__(self):
        return f"<Instance {self.name!r} of {self.part.name!r}: ports {', '.join(self.ports) or 'none'}>"


def flat_name(instance: str, name: str) -> str:
    """The flat model's name of *name* inside *instance*.

    Examples
    --------
    >>> flat_name("sd1", "spring")
    'sd1__spring'
    """
    return f"{instance}{SEPARATOR}{name}"


def path_of(name: str) -> str:
    """*name* with its instance path written with dots, for people.

    Examples
    --------
    >>> path_of("car__sd1__spring"), path_of("mass")
    ('car.sd1.spring', 'mass')
    """
    return name.replace(SEPARATOR, ".")


def check_instance_name(name):
    """Refuse an instance name that is not a name, or would make path names ambiguous."""
    if not isinstance(name, str) or not _INSTANCE_RE.fullmatch(name) or keyword.iskeyword(name) \
            or name.endswith("_"):
        shown = repr(name) if isinstance(name, str) else f"{type(name).__name__} {name!r:.60}"
        raise ComponentError(f"instance name {shown:.100} is not valid: ASCII letters, digits and "
                             "single '_' inside, starting with a letter (a double '_' separates "
                             "path names)")
    return name


def depth_of(bg):
    """Levels of components in *bg* (0 for a model without instances)."""
    return max((1 + depth_of(inst.part) for inst in getattr(bg, "instances", {}).values()), default=0)


def _count_instances(bg):
    return sum(1 + _count_instances(inst.part) for inst in getattr(bg, "instances", {}).values())


def part_problems(bg: BondGraph) -> list[str]:
    """Validation problems of a component on its own, leaving out the bonds its ports still need.

    A port's element gets its outer bonds from the model that uses the part:
    a junction with one inner bond, an element not yet connected, are not
    problems of the part.

    Examples
    --------
    >>> from bondgraph import BondGraph, OneJunction, R
    >>> part = BondGraph("r"); part.add(OneJunction("J"), R("r1")); _ = part.connect("J", "r1")
    >>> part.add_port("a", "J")
    >>> part.problems(), part_problems(part)
    (["junction 'J' of type 1 needs at least 2 bonds (got 1: b1)"], [])
    """
    ported = set(bg.ports.values())
    out = []
    for text in bg.problems():
        match = re.match(r"^(?:junction|element) '([^']*)'(?: of type \S+)? "
                         r"(?:needs at least|takes|is not connected)", text)
        if match and match.group(1) in ported:
            continue
        out.append(text)
    return out


def _function_override(name, key, value):
    """The outer function name a part's function *key* is bound to (a str)."""
    where = f"instance '{name}' function '{key}'"
    if isinstance(value, UndefinedFunction):  # sympy.Function("phi_2")
        value = str(value)
    if not isinstance(value, str) or not value.isascii() or not value.isidentifier() \
            or value.startswith("__") or keyword.iskeyword(value):
        shown = repr(value) if isinstance(value, str) else type(value).__name__
        raise ComponentError(f"{where}: the value must be the name of a function of the outer "
                             f"model, e.g. '{key}_2' (got {shown:.100})")
    return value


def _override(name, key, value, outer):
    """An override as a float or a sympy expression of the outer parameters."""
    where = f"instance '{name}' parameter '{key}'"
    if isinstance(value, bool) or value is None:
        raise ComponentError(f"{where}: the value must be a number or an expression of the outer "
                             f"model's parameters (got {value!r})")
    if isinstance(value, (int, float)):
        value = float(value)
        if value != value or value in (float("inf"), float("-inf")):
            raise ComponentError(f"{where}: the value must be finite (got {value!r})")
        return value
    if isinstance(value, str):
        from .expressions import parse_expression

        try:
            expr = parse_expression(value, names={p: sympy.Symbol(p) for p in outer.parameters},
                                    where=where)
        except ExpressionError as error:
            text = str(error)
            if "unknown name" in text:
                text += " (an override may use the outer model's parameters)"
            raise ComponentError(text) from None
    elif isinstance(value, sympy.Basic):
        expr = value
    else:
        raise ComponentError(f"{where}: the value must be a number or an expression "
                             f"(got {type(value).__name__})")
    unknown = sorted(s.name for s in expr.free_symbols if s.name not in outer.parameters)
    if unknown:
        raise ComponentError(f"{where}: unknown name(s) {', '.join(unknown)} (an override may use "
                             "the outer model's parameters)")
    if expr.is_number:
        try:
            number = float(expr)
        except (TypeError, ValueError):
            raise ComponentError(f"{where}: the value {expr} is not a real number") from None
        return _override(name, key, number, outer)
    return expr


_FILE_KEYS: dict[type, tuple[str, ...]] = {}


def _copy_element(element, new_name, prefix, mapping, names, functions=None):
    """*element* under *new_name* with every global name of its laws renamed.

    *mapping* maps global symbols to their flat symbol or override
    expression, *names* global names to flat names (one table per instance),
    *functions* the part's functions to the outer ones its laws call instead.
    """
    def rename_name(text):
        return names.get(text, prefix + text)

    def rename(value):
        if isinstance(value, sympy.Basic):
            value = value.xreplace(mapping)
            for old, new in (functions or {}).items():
                if value.has(old):
                    value = value.replace(old, new)
        return value

    attributes = dict(element.attributes())
    cls = type(element)
    if cls not in _FILE_KEYS:
        _FILE_KEYS[cls] = cls.file_keys() or ()
    keys = _FILE_KEYS[cls]
    if ("parameter" in keys and "law" not in attributes
            and isinstance(getattr(element, "parameter", None), sympy.Basic)):
        attributes["parameter"] = element.parameter
    out = {}
    for key, value in attributes.items():
        if key in ("inputs", "states"):
            out[key] = tuple(rename_name(v) for v in value)
        elif key == "state":
            out[key] = rename_name(value)
        elif key == "rates":
            out[key] = {rename_name(k): rename(v) for k, v in value.items()}
        elif key in ("outputs", "laws"):
            out[key] = {k: rename(v) for k, v in value.items()}
        elif key == "law":
            out[key] = (value[0], rename(value[1]))
        else:
            out[key] = rename(value)
    return type(element)(new_name, **out)


def add_instance(bg: BondGraph, name: str, part: BondGraph,
                 parameters: Mapping[str, Any] | None = None, *,
                 source: tuple[str, str] | None = None) -> Instance:
    """Flatten an instance of the component *part* into *bg*; see :meth:`BondGraph.add_instance`.

    Raises
    ------
    ComponentError
        Naming the instance: a bad or used name, an unknown parameter, a bad
        override, a part used inside itself, the depth or size limits, a
        name of the part that clashes with one of the model.
    """
    from .file_limits import MAX_BONDS, MAX_ELEMENTS

    check_instance_name(name)
    from .graph import BondGraph

    if not isinstance(part, BondGraph):
        raise ComponentError(f"instance '{name}': the component must be a BondGraph "
                             f"(got {type(part).__name__})")
    if part is bg:
        raise ComponentError(f"instance '{name}': model '{bg.name}' cannot be used inside itself")
    taken = set(bg.graph) | set(bg.instances) | set(bg.parameters)
    if name in taken:
        raise ComponentError(f"instance '{name}': the name is already used in model '{bg.name}'")
    if 1 + depth_of(part) + getattr(bg, "_depth_in_parent", 0) > MAX_COMPONENT_DEPTH:
        raise ComponentError(f"instance '{name}': components are nested more than "
                             f"{MAX_COMPONENT_DEPTH} levels deep")
    if _count_instances(bg) + 1 + _count_instances(part) > MAX_INSTANCES:
        raise ComponentError(f"instance '{name}': the model would hold more than {MAX_INSTANCES} "
                             "instances")
    if len(bg.graph) + len(part.graph) > MAX_ELEMENTS or len(bg.bonds) + len(part.bonds) > MAX_BONDS:
        raise ComponentError(f"instance '{name}': the flattened model would hold more than "
                             f"{MAX_ELEMENTS} elements or {MAX_BONDS} bonds")
    given = dict(parameters or {})
    unknown = [key for key in given if key not in part.parameters and key not in part.functions]
    if unknown:
        known = ", ".join(part.parameters) or "none"
        listed = f"; functions: {', '.join(sorted(part.functions))}" if part.functions else ""
        raise ComponentError(f"instance '{name}': component '{part.name}' has no parameter "
                             f"{', '.join(repr(k) for k in unknown)} (parameters: {known}{listed})")
    functions = {key: _function_override(name, key, given[key]) for key in given if key in part.functions}
    overrides = {key: _override(name, key, value, bg) for key, value in given.items()
                 if key not in functions}
    prefix = name + SEPARATOR
    mapping, flat_parameters = {}, {}
    for key, default in part.parameters.items():
        value = overrides.get(key, default)
        if isinstance(value, sympy.Basic):
            mapping[sympy.Symbol(key)] = value
        else:
            mapping[sympy.Symbol(key)] = sympy.Symbol(prefix + key)
            flat_parameters[prefix + key] = value
    for element in part:
        for signal in (*element.inputs, *element.signals, *element.states):
            mapping.setdefault(sympy.Symbol(signal), sympy.Symbol(_flat_global(element, signal, prefix)))
    # every name the instance brings must be new to the model
    new_names = set(flat_parameters) | {prefix + e for e in part.graph}
    # (an override that is one outer parameter, ``S = "S_P"``, brings no new name)
    new_names |= {s.name for k, s in mapping.items()
                  if isinstance(s, sympy.Symbol) and not isinstance(overrides.get(k.name), sympy.Basic)}
    existing = set(bg.parameters) | set(bg.graph) | set(bg.bonds)
    for element in bg:
        existing.update(element.inputs, element.signals, element.states)
    clash = sorted(new_names & existing)
    if clash:
        raise ComponentError(f"instance '{name}': name(s) {', '.join(clash[:5])} already used in "
                             f"model '{bg.name}'")
    names = {str(k): v.name for k, v in mapping.items() if isinstance(v, sympy.Symbol)}
    from .expressions import reserved_name_problem

    called = {key: target for key, target in functions.items() if key != target}
    for target in sorted(set(called.values()) - bg.functions):
        if target in existing or target in new_names:
            raise ComponentError(f"instance '{name}': function name '{target}' is already a name "
                                 f"(parameter, element or signal) of model '{bg.name}'")
        problem = reserved_name_problem(target, "function")
        if problem is not None:
            raise ComponentError(f"instance '{name}': {problem}")
    renamed = {sympy.Function(key): sympy.Function(target) for key, target in called.items()}
    copies = [_copy_element(e, prefix + e.name, prefix, mapping, names, renamed) for e in part]
    if source is None:  # a part bondgraph.library.load gave, unchanged: saved by its name
        from .library import name_of

        library_name = name_of(part)
        source = None if library_name is None else ("library", library_name)
    instance = Instance(name, part.copy(), {k: functions[k] if k in functions
                                            else given[k] if isinstance(given[k], sympy.Basic)
                                            else overrides[k] for k in given}, source)
    for fname in sorted({functions.get(f, f) for f in part.functions} - bg.functions):
        bg.add_function(fname)
    for flat, value in flat_parameters.items():
        bg.add_parameter(flat, value)
        instance.parameter_names[flat] = value
    for element in copies:
        bg.add(element)
        instance.elements[element.name] = element
    for bond in part.bonds.values():
        new = bg.connect(prefix + bond.tail, prefix + bond.head, name=prefix + bond.name,
                         tail_port=bond.tail_port or None, head_port=bond.head_port or None,
                         effort_to=prefix + bond.effort_to if bond.effort_to else None,
                         flow_to=prefix + bond.flow_to if bond.flow_to else None)
        instance.bonds[new.name] = new
    instance.ports = {port: prefix + inner for port, inner in part.ports.items()}
    instance.port_domains = dict(part.port_domains)
    for key, unit in part.units.items():
        target = mapping.get(sympy.Symbol(key))
        if isinstance(target, sympy.Symbol):
            bg.units[target.name] = unit
    bg.instances[name] = instance
    return instance


def flat_names(instance, part):
    """The global names an instance of *part* brings into a model (parameters, signals, states).

    Examples
    --------
    >>> from bondgraph import BondGraph, C
    >>> part = BondGraph("p", parameters={"k": 1.0}); _ = part.add(C("s", parameter="1/k"))
    >>> sorted(flat_names("x", part))
    ['q_x__s', 'x__k']
    """
    prefix = instance + SEPARATOR
    names = {prefix + p for p in part.parameters}
    for element in part:
        names.update(_flat_global(element, s, prefix)
                     for s in (*element.inputs, *element.signals, *element.states))
    return names


def _flat_global(element, name, prefix):
    """The flat name of a global name of *element*: the state ``q_C1`` of ``C1`` follows its element."""
    if name[:2] in ("q_", "p_") and name[2:] == element.name and name in element.states:
        return name[:2] + prefix + element.name
    return prefix + name


class LayoutEntry:
    """One ``[[component]]`` table to write: name, ``file`` or ``library``, overrides."""

    def __init__(self, name, kind, where, overrides):
        self.name, self.kind, self.where, self.overrides = name, kind, where, overrides


class _Layout:
    """How a flat model with instances is written back as a composite model."""

    def __init__(self):
        self.owner = {}             # flat element -> instance
        self.first = {}             # first flat element of an instance -> LayoutEntry
        self.without_elements = []  # LayoutEntry of instances without elements
        self.inner_parameters = set()
        self.inner_names = set()     # every global name an instance brought (units stay with it)
        self.inner_bonds = set()
        self.ports = {}             # flat element -> "instance.port"

    def end(self, name, what):
        if name not in self.owner:
            return name
        if name not in self.ports:
            from .exceptions import ModelFileError

            raise ModelFileError(
                f"cannot write {what} as a composite model: it ends at '{name}' inside instance "
                f"'{self.owner[name]}', which no port of the instance names (save it flat: "
                "dumps(bg, flat=True))")
        return self.ports[name]


def composite_layout(bg, sources=None):
    """What :func:`bondgraph.io.dumps` needs to write *bg* with its instances as components.

    *sources* maps instance names to ``("file", path)`` or ``("library",
    name)``, overriding where each instance's part is said to come from.

    Raises
    ------
    ModelFileError
        An instance changed since it was added (an element or bond of it
        replaced or removed), or an instance whose part has no file.
    """
    from .exceptions import ModelFileError

    layout = _Layout()
    sources = dict(sources or {})
    order = {name: index for index, name in enumerate(bg.graph)}
    for instance in bg.instances.values():
        changed = [n for n, e in instance.elements.items()
                   if n not in bg.graph or bg.graph.nodes[n]["element"] is not e]
        changed += [n for n, b in instance.bonds.items() if bg.bonds.get(n) is not b]
        changed += [n for n in instance.parameter_names if n not in bg.parameters]
        if changed:
            raise ModelFileError(
                f"cannot write instance '{instance.name}' as a component: '{changed[0]}' was "
                "changed or removed after the instance was added (save the model flat: "
                "dumps(bg, flat=True))")
        source = sources.get(instance.name, instance.source)
        if source is None:
            raise ModelFileError(
                f"cannot write instance '{instance.name}' as a component: its part "
                f"'{instance.part.name}' was built in Python and has no file (save(bg, path) writes "
                "it beside the model; or dumps(bg, flat=True))")
        overrides = dict(instance.parameters)
        prefix = instance.name + SEPARATOR
        for flat, default in instance.parameter_names.items():
            value = bg.parameters[flat]
            key = flat[len(prefix):]
            if value != default or key in overrides:
                overrides[key] = value
        entry = LayoutEntry(instance.name, source[0], source[1], overrides)
        layout.inner_parameters.update(instance.parameter_names)
        layout.inner_names |= flat_names(instance.name, instance.part)
        layout.inner_bonds.update(instance.bonds)
        for name in instance.elements:
            layout.owner[name] = instance.name
        for port, element in instance.ports.items():
            layout.ports.setdefault(element, f"{instance.name}.{port}")
        if instance.elements:
            layout.first[min(instance.elements, key=order.__getitem__)] = entry
        else:
            layout.without_elements.append(entry)
    return layout


def resolve_end(bg, text, what="end"):
    """The flat element an ``"instance.port"`` name stands for (other names unchanged)."""
    if not isinstance(text, str) or "." not in text or text in bg.graph:
        return text
    instance, _, port = text.partition(".")
    if instance not in bg.instances:
        raise ComponentError(f"{what} {text!r:.100}: no instance named {instance!r:.100} in model "
                             f"'{bg.name}' (instances: {', '.join(bg.instances) or 'none'})")
    ports = bg.instances[instance].ports
    if port not in ports:
        raise ComponentError(f"instance '{instance}' has no port {port!r:.100} "
                             f"(ports: {', '.join(ports) or 'none'})")
    return ports[port]
