"""The bond graph: elements joined by bonds, networkx underneath.

Examples
--------
>>> from bondgraph import BondGraph, Se, R, C, OneJunction
>>> bg = BondGraph("rc")
>>> bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
>>> _ = bg.connect("u", "J"); _ = bg.connect("J", "R1"); _ = bg.connect("J", "C1")
>>> len(bg.bonds), sorted(bg.elements)
(3, ['C1', 'J', 'R1', 'u'])
"""

from __future__ import annotations

import copy as _copy
import math
from collections.abc import Iterable, Iterator, Mapping
from os import PathLike
from typing import TYPE_CHECKING, Any, ClassVar

import networkx as nx
import sympy

from .elements import (
    CField,
    Element,
    IField,
    Junction,
    RField,
    Storage,
    TwoPort,
    t,
    to_expression,
)
from .exceptions import ModelError, ValidationError

if TYPE_CHECKING:
    from .components import Instance

__all__ = ["Bond", "BondGraph"]


def _check_reserved(name, what):
    """Refuse a reserved name (:func:`bondgraph.expressions.reserved_name_problem`: one rule for every name)."""
    from .expressions import reserved_name_problem

    problem = reserved_name_problem(name, what)
    if problem is not None:
        raise ModelError(problem)


def _check_name_argument(argument, value):
    """Refuse a connect() argument that is not a name (ports may be integers, ends are required)."""
    if isinstance(value, str) or (value is None and argument not in ("tail", "head")):
        return
    if argument.endswith("_port") and isinstance(value, int) and not isinstance(value, bool):
        return
    raise ModelError(f"connect(): {argument} must be a name (a str), "
                     f"got {type(value).__name__} {value!r:.100}")


class Bond:
    """A bond: power flows from ``tail`` to ``head`` (the half-arrow end).

    Attributes
    ----------
    name : str
    tail, head : str
        Element names.
    tail_port, head_port : str
        Port names on field elements (``""`` otherwise; ``"1"``/``"2"`` on
        TF and GY, set from the direction).
    effort_to : str or None
        Causality fixed by hand: the element the effort is imposed on.
    flow_to : str or None
        Causality fixed by hand: the element the flow is imposed on.  On an
        ordinary bond it is the other end than ``effort_to``; both on the
        same end make the bond bicausal (as drawn in the literature).
    """

    __slots__ = ("name", "tail", "head", "tail_port", "head_port", "effort_to", "flow_to", "order", "_symbols")

    def __init__(self, name: str, tail: str, head: str, tail_port: str = "", head_port: str = "",
                 effort_to: str | None = None, order: int = 0,
                 flow_to: str | None = None) -> None:
        self.name = name
        self.order = order
        self.tail = tail
        self.head = head
        self.tail_port = tail_port
        self.head_port = head_port
        self.effort_to = effort_to
        self.flow_to = flow_to

    @property
    def is_bicausal(self) -> bool:
        """True when both strokes were fixed by hand on the same end."""
        return self.effort_to is not None and self.effort_to == self.flow_to

    def _pair(self):
        pair = getattr(self, "_symbols", None)
        if pair is None or pair[0] != self.name:
            pair = (self.name, sympy.Symbol(f"e_{self.name}"), sympy.Symbol(f"f_{self.name}"))
            self._symbols = pair
        return pair

    @property
    def effort(self) -> sympy.Symbol:
        """The effort symbol ``e_<bond>``."""
        return self._pair()[1]

    @property
    def flow(self) -> sympy.Symbol:
        """The flow symbol ``f_<bond>``."""
        return self._pair()[2]

    def other(self, element: str) -> str:
        """The element at the other end."""
        return self.head if element == self.tail else self.tail

    def port_at(self, element: str) -> str:
        """The port name of this bond at *element*."""
        return self.head_port if element == self.head else self.tail_port

    def points_into(self, element: str) -> bool:
        """True when the bond's half-arrow is at *element* (power flows into it)."""
        return element == self.head

    def __repr__(self):
        return f"Bond({self.name!r}: {self.tail} -> {self.head})"


class BondGraph:
    """A bond graph model.

    Parameters
    ----------
    name : str
    parameters : mapping name -> number or None, optional
        Declared parameters with numeric defaults (``None``: no default).
    functions : iterable of str, optional
        Names of undefined functions the laws may call (``phi_P(P)``).

    Notes
    -----
    ``graph`` is a :class:`networkx.MultiDiGraph` whose nodes are element
    names (attribute ``element``) and whose edges, keyed by bond name, point
    in the power direction (attribute ``bond``).  Use it for graph algorithms;
    change the model through the methods of this class.

    Examples
    --------
    >>> from bondgraph import Se, OneJunction, I
    >>> bg = BondGraph("msd", parameters={"m": 1.0})
    >>> bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"))
    >>> bond = bg.connect("F", "J"); bond.name
    'b1'
    """

    #: the time symbol ``t`` (set below the class)
    t: ClassVar[sympy.Symbol]

    def __init__(self, name: str = "model", *, parameters: Mapping[str, Any] | None = None,
                 functions: Iterable[str] = ()) -> None:
        from .arguments import require_instance, require_mapping

        self.name = require_instance(name, str, "BondGraph: name", expected="a string")
        parameters = require_mapping(parameters, "BondGraph: parameters")
        self.graph = nx.MultiDiGraph()
        self._bonds: dict[str, Bond] = {}
        self._adjacent: dict[str, list[Bond]] = {}
        self._counter = 0
        self._made = 0
        self.parameters: dict[str, float | None] = {}
        self.functions: set[str] = set()
        self.description = ""
        self._version = 0
        #: port name -> inner element name (see :meth:`add_port`)
        self.ports: dict[str, str] = {}
        #: port name -> domain name (``"electrical"``, ...: see :data:`bondgraph.units.DOMAINS`)
        self.port_domains: dict[str, str] = {}
        #: instance name -> :class:`~bondgraph.components.Instance` (see :meth:`add_instance`)
        self.instances: dict[str, Instance] = {}
        #: parameter (or signal) name -> unit text, e.g. ``{"M": "kg"}`` (see :meth:`set_unit`)
        self.units: dict[str, str] = {}
        for key, value in parameters.items():
            if isinstance(value, dict):  # {"value": 2.3, "unit": "kg"}, as in model files
                self._add_parameter_table(key, value)
            else:
                self.add_parameter(key, value)
        for fname in functions:
            self.add_function(fname)

    # ------------------------------------------------------------ building
    @property
    def version(self) -> int:
        """A counter increased by every change of the model.

        Results computed from the model (causal assignments, causal models,
        equations, inverses) remember the version they were computed at and
        refuse to be used once the model has changed.

        Examples
        --------
        >>> bg = BondGraph(); v = bg.version; bg.add_parameter("k", 1.0)
        >>> bg.version > v
        True
        """
        return self._version

    def _changed(self):
        self._version += 1

    def check_version(self, version: int, what: str) -> None:
        """Raise :class:`StaleResultError` unless the model is still at *version*.

        *what* says what was computed, e.g. ``"its causality was assigned"``.

        Examples
        --------
        >>> bg = BondGraph("m"); v = bg.version; bg.add_parameter("k", 1.0)
        >>> bg.check_version(v, "its equations were derived")
        Traceback (most recent call last):
        ...
        bondgraph.exceptions.StaleResultError: model 'm' changed after its equations were derived: compute them again
        """
        if self._version != version:
            from .exceptions import StaleResultError

            raise StaleResultError(f"model {self.name!r} changed after {what}: compute them again")

    def add_parameter(self, name: str, value: float | None = None, *, unit: str | None = None) -> None:
        """Declare a parameter with an optional numeric default and unit.

        ``BondGraph(parameters={"M": {"value": 2.3, "unit": "kg"}})`` does
        the same, as the model file's ``M = {value = 2.3, unit = "kg"}``.

        Examples
        --------
        >>> bg = BondGraph(); bg.add_parameter("k", 1.2); bg.parameters
        {'k': 1.2}
        >>> bg.add_parameter("M", 2.3, unit="kg"); bg.units
        {'M': 'kg'}
        """
        if (not isinstance(name, str) or not name.isascii() or not name.isidentifier()
                or name.startswith("__")):
            raise ModelError(f"parameter name {name!r:.100} is not valid (an ASCII identifier)")
        _check_reserved(name, "parameter")
        if value is not None:
            if isinstance(value, (bool, str, bytes)):
                raise ModelError(f"parameter '{name}': value must be a number or None "
                                 f"(got {type(value).__name__} {value!r:.100})")
            try:
                value = float(value)
            except (TypeError, ValueError, OverflowError):
                shown = (f"an integer of {value.bit_length()} bits" if isinstance(value, int)
                         else f"{value!r:.100}")
                raise ModelError(f"parameter '{name}': value must be a number "
                                 f"(got {shown})") from None
            if not math.isfinite(value):
                raise ModelError(f"parameter '{name}': value must be finite (got {value!r}; "
                                 "None means no default value)")
        self.parameters[name] = value
        self._changed()
        if unit is not None:
            self.set_unit(name, unit)

    def _add_parameter_table(self, name, table):
        wrong = sorted(set(table) - {"value", "unit"})
        if wrong:
            raise ModelError(f"parameter '{name}': unknown key(s) {', '.join(map(repr, wrong))} "
                             "(a parameter table has 'value' and 'unit')")
        self.add_parameter(name, table.get("value"), unit=table.get("unit"))

    def add_function(self, name: str) -> None:
        """Declare an undefined function that laws may call.

        Examples
        --------
        >>> bg = BondGraph(); bg.add_function("phi"); bg.functions
        {'phi'}
        """
        if (not isinstance(name, str) or not name.isascii() or not name.isidentifier()
                or name.startswith("__")):
            raise ModelError(f"function name {name!r:.100} is not valid (an ASCII identifier)")
        _check_reserved(name, "function")
        self.functions.add(name)
        self._changed()

    def add(self, *elements: Element) -> Element | None:
        """Add elements; their single-parameter symbols are declared.

        Raises
        ------
        ModelError
            If a name is already used or an object is not an element.
        """
        if not elements:
            raise ModelError("add() needs at least one element, e.g. bg.add(R('R1'))")
        for element in elements:
            if not isinstance(element, Element):
                raise ModelError(f"cannot add {element!r:.100}: not a bond-graph element")
            if element.name in self.graph:
                raise ModelError(f"duplicate element name '{element.name}'")
            self.graph.add_node(element.name, element=element)
            self._adjacent[element.name] = []
            self._changed()
            param = getattr(element, "parameter", None)
            # a modulated element's parameter may use signals: declare nothing
            if isinstance(param, sympy.Basic) and element.kind not in ("MTF", "MGY"):
                for sym in param.free_symbols:
                    if sym.name not in self.parameters and sym.name != "t" and sym.name not in element.inputs:
                        self.parameters[sym.name] = None
        return elements[0] if len(elements) == 1 else None

    def connect(self, tail: str, head: str, *, name: str | None = None,
                tail_port: str | int | None = None, head_port: str | int | None = None,
                effort_to: str | None = None, flow_to: str | None = None) -> Bond:
        """Join two elements with a bond pointing (power direction) tail -> head.

        Parameters
        ----------
        tail, head : str
            Element names.
        name : str, optional
            Bond name (default ``b1``, ``b2``, ...).
        tail_port, head_port : str, optional
            Ports of field elements (default: the next free port).
        effort_to : str, optional
            Fix the causality by hand: the element the effort is imposed on.
        flow_to : str, optional
            Fix the flow stroke by hand: the element the flow is imposed on
            (the same end as *effort_to* makes the bond bicausal).

        Returns
        -------
        Bond

        Examples
        --------
        >>> from bondgraph import Se, R
        >>> bg = BondGraph(); bg.add(Se("u"), R("R1"))
        >>> bg.connect("u", "R1", effort_to="R1", flow_to="R1").is_bicausal
        True
        """
        for argument, value in (("tail", tail), ("head", head), ("name", name),
                                ("effort_to", effort_to), ("flow_to", flow_to),
                                ("tail_port", tail_port), ("head_port", head_port)):
            _check_name_argument(argument, value)
        if "." in f"{tail}{head}{effort_to}{flow_to}":  # "instance.port" ends
            tail, head, effort_to, flow_to = self._resolve_ports(tail, head, effort_to, flow_to)
        for end in (tail, head):
            if end not in self.graph:
                raise ModelError(f"cannot connect {tail!r:.100} -> {head!r:.100}: no element named {end!r:.100}")
        if tail == head:
            raise ModelError(f"cannot connect element '{tail}' to itself")
        if name is None:
            self._counter += 1
            name = f"b{self._counter}"
            while name in self._bonds:
                self._counter += 1
                name = f"b{self._counter}"
        elif name in self._bonds:
            raise ModelError(f"duplicate bond name '{name}'")
        elif not name.isascii() or not name.isidentifier():
            raise ModelError(f"bond name {name!r:.100} is not valid (an ASCII identifier)")
        for key, value in (("effort_to", effort_to), ("flow_to", flow_to)):
            if value is not None and value not in (tail, head):
                raise ModelError(f"bond '{name}': {key} must be '{tail}' or '{head}' (got {value!r})")
        tport = self._port_for(tail, tail_port, name, outgoing=True)
        hport = self._port_for(head, head_port, name, outgoing=False)
        self._made += 1
        bond = Bond(name, tail, head, tport, hport, effort_to, self._made, flow_to)
        self._bonds[name] = bond
        self._adjacent[tail].append(bond)
        self._adjacent[head].append(bond)
        self.graph.add_edge(tail, head, key=name, bond=bond)
        self._changed()
        return bond

    def _port_for(self, element_name, port, bond_name, *, outgoing):
        element = self.graph.nodes[element_name]["element"]
        if isinstance(element, TwoPort):
            # port 1 is the power-in port, port 2 the power-out port of the
            # element's laws; by default a bond takes the port its direction
            # suggests, and a bond pointing the other way is sign-corrected
            used = {b.port_at(element_name) for b in self.bonds_of(element_name)}
            if port is not None:
                port = str(port)
                if port not in ("1", "2"):
                    raise ModelError(
                        f"bond '{bond_name}': {element.kind} '{element_name}' has ports '1' and '2' (got {port!r})"
                    )
                if port in used:
                    raise ModelError(f"bond '{bond_name}': port '{port}' of '{element_name}' is already used")
                return port
            wanted = "2" if outgoing else "1"
            if wanted in used:
                wanted = "1" if wanted == "2" else "2"
            if wanted in used:
                raise ModelError(f"bond '{bond_name}': {element.kind} '{element_name}' has no free port")
            return wanted
        if isinstance(element, (Storage, RField)) and element.ports != ("",):
            used = {b.port_at(element_name) for b in self.bonds_of(element_name)}
            if port is None:
                free = [p for p in element.ports if p not in used]
                if not free:
                    raise ModelError(f"bond '{bond_name}': element '{element_name}' has no free port")
                return free[0]
            if port not in element.ports:
                raise ModelError(
                    f"bond '{bond_name}': element '{element_name}' has no port '{port}' "
                    f"(ports: {', '.join(element.ports)})"
                )
            if port in used:
                raise ModelError(f"bond '{bond_name}': port '{port}' of '{element_name}' is already used")
            return port
        if port not in (None, ""):
            raise ModelError(f"bond '{bond_name}': element '{element_name}' has no named ports (got {port!r})")
        return ""

    def remove(self, name: str) -> None:
        """Remove an element (with its bonds) or a bond, by name."""
        if name in self._bonds:
            bond = self._bonds.pop(name)
            self._adjacent[bond.tail].remove(bond)
            self._adjacent[bond.head].remove(bond)
            self.graph.remove_edge(bond.tail, bond.head, key=name)
            self._changed()
        elif name in self.graph:
            for bond in self.bonds_of(name):
                self.remove(bond.name)
            self.graph.remove_node(name)
            del self._adjacent[name]
            self._changed()
        else:
            raise ModelError(f"nothing named '{name}' to remove")

    def replace(self, name: str, element: Element) -> Element:
        """Put *element* in place of element *name*, keeping the bonds.

        The new element may have a different name; bonds follow it.
        """
        old = self.element(name)
        if element.name != name and element.name in self.graph:
            raise ModelError(f"duplicate element name '{element.name}'")
        if not isinstance(element, Element):
            raise ModelError(f"cannot put {element!r} in place of '{name}': not a bond-graph element")
        bonds = self.bonds_of(name)
        self._changed()
        if element.name == name:
            self.graph.nodes[name]["element"] = element
            return element
        self.graph.add_node(element.name, element=element)
        self._adjacent[element.name] = self._adjacent.pop(name)
        for bond in bonds:
            self.graph.remove_edge(bond.tail, bond.head, key=bond.name)
            if bond.tail == old.name:
                bond.tail = element.name
            if bond.head == old.name:
                bond.head = element.name
            if bond.effort_to == old.name:
                bond.effort_to = element.name
            if bond.flow_to == old.name:
                bond.flow_to = element.name
            self.graph.add_edge(bond.tail, bond.head, key=bond.name, bond=bond)
        self.graph.remove_node(name)
        return element

    def copy(self) -> BondGraph:
        """An independent copy (elements are shared: they are immutable in use)."""
        new = BondGraph(self.name, parameters=dict(self.parameters), functions=set(self.functions))
        new.description = self.description
        new.ports = dict(self.ports)
        new.port_domains = dict(self.port_domains)
        new.instances = dict(self.instances)
        new.units = dict(self.units)
        new._counter = self._counter
        new._made = self._made
        for name in self.graph.nodes:
            new.graph.add_node(name, element=self.graph.nodes[name]["element"])
            new._adjacent[name] = []
        for bond in self._bonds.values():
            b = _copy.copy(bond)
            new._bonds[b.name] = b
            new._adjacent[b.tail].append(b)
            new._adjacent[b.head].append(b)
            new.graph.add_edge(b.tail, b.head, key=b.name, bond=b)
        # an instance's record follows the copied bonds it still owns (so that
        # the copy of a part with inner instances can be written as components)
        for name, instance in self.instances.items():
            record = _copy.copy(instance)
            record.bonds = {n: new._bonds[n] if self._bonds.get(n) is b else b
                            for n, b in instance.bonds.items()}
            new.instances[name] = record
        return new

    # --------------------------------------------------------- components
    def add_port(self, name: str, element: str, *, domain: str | None = None) -> None:
        """Declare a port: outer bonds attach to *element* when this model is a component.

        Parameters
        ----------
        name : str
            The port name (``"a"``), used as ``"<instance>.<name>"`` by the
            model that uses this one.
        element : str
            The inner element it names (usually a junction), or
            ``"<instance>.<port>"`` to pass on a port of an inner instance.
            Several ports may name one element.
        domain : str, optional
            The energy domain of the bonds at the port (a key of
            :data:`bondgraph.units.DOMAINS`: ``"electrical"``,
            ``"translation"``, ``"rotation"``, ``"hydraulic"``,
            ``"pneumatic"``, ``"thermal"``): their efforts and flows then have
            the domain's units in ``check --units``.

        Examples
        --------
        >>> from bondgraph import OneJunction, R
        >>> part = BondGraph("damper"); part.add(OneJunction("J"), R("b"))
        >>> _ = part.connect("J", "b"); part.add_port("a", "J"); part.ports
        {'a': 'J'}
        """
        from .components import ComponentError, resolve_end

        if not isinstance(name, str) or not name.isascii() or not name.isidentifier() \
                or name.startswith("_"):
            raise ComponentError(f"model '{self.name}': port name {name!r:.100} is not valid "
                                 "(an ASCII identifier)")
        if name in self.ports:
            raise ComponentError(f"model '{self.name}': duplicate port name '{name}'")
        target = resolve_end(self, element, what=f"port '{name}'")
        if not isinstance(target, str) or target not in self.graph:
            raise ComponentError(f"model '{self.name}': port '{name}' names no element "
                                 f"{element!r:.100}")
        if domain is not None:
            from .units import DOMAINS

            if domain not in DOMAINS:
                raise ComponentError(f"model '{self.name}': port '{name}': unknown domain "
                                     f"{domain!r:.60} (domains: {', '.join(DOMAINS)})")
            self.port_domains[name] = domain
        self.ports[name] = target
        self._changed()

    def add_instance(self, name: str, component: BondGraph, *,
                     parameters: Mapping[str, Any] | None = None) -> Instance:
        """Add an instance of the bond graph *component*, flattened into this model.

        Parameters
        ----------
        name : str
            The instance name; its elements, states and parameters are named
            ``<name>__<inner name>`` in this model (``sd1__spring``), and its
            ports are connected as ``"<name>.<port>"``.
        component : BondGraph
            A model with ports (:meth:`add_port`); it is copied, so later
            changes of it do not reach this model.
        parameters : mapping, optional
            Overrides of the component's parameters: a number, or an
            expression (text or sympy) of this model's parameters.  The others
            keep the component's defaults, per instance.  A function of the
            component (``phi``) may be bound to a function of this model by
            its name (``{"phi": "phi_P"}``); unbound, it is this model's
            function of the same name.

        Returns
        -------
        Instance

        Raises
        ------
        ComponentError
            Naming the instance: an unknown parameter, a bad override, a name
            in use, a model used inside itself, nesting or size limits.

        Examples
        --------
        >>> from bondgraph import OneJunction, R, Se
        >>> damper = BondGraph("damper", parameters={"b": 1.0})
        >>> damper.add(OneJunction("J"), R("r", parameter="b")); _ = damper.connect("J", "r")
        >>> damper.add_port("a", "J")
        >>> bg = BondGraph("m", parameters={"b0": 3.0}); _ = bg.add(Se("F"))
        >>> inst = bg.add_instance("d1", damper, parameters={"b": "2*b0"})
        >>> _ = bg.connect("F", "d1.a"); bg.element("d1__r").parameter
        2*b0
        >>> bg.add_instance("d2", damper, parameters={"c": 1.0})
        Traceback (most recent call last):
        ...
        bondgraph.components.ComponentError: instance 'd2': component 'damper' has no parameter 'c' (parameters: b)
        """
        from .components import add_instance

        return add_instance(self, name, component, parameters)

    def set_unit(self, name: str, unit: str | None) -> None:
        """Give the parameter (or signal) *name* a unit, e.g. ``"kg"`` or ``"N*m/rad"``.

        Units are kept by save/load and shown by reports; ``python -m
        bondgraph check --units`` checks the laws with them (needs pint).

        Examples
        --------
        >>> bg = BondGraph(parameters={"M": 2.3}); bg.set_unit("M", "kg"); bg.units
        {'M': 'kg'}
        """
        from .units import check_unit_text

        self.units[name] = check_unit_text(unit, f"model '{self.name}': unit of '{name}'")
        self._changed()

    def _resolve_ports(self, *ends):
        from .components import resolve_end

        return tuple(resolve_end(self, end) for end in ends)

    # ------------------------------------------------------------- lookup
    @property
    def elements(self) -> dict[str, Element]:
        """Mapping element name -> element (insertion order)."""
        return {n: d["element"] for n, d in self.graph.nodes(data=True)}

    @property
    def bonds(self) -> dict[str, Bond]:
        """Mapping bond name -> bond (creation order)."""
        return dict(self._bonds)

    def element(self, name: str) -> Element:
        """The element called *name*."""
        try:
            return self.graph.nodes[name]["element"]
        except KeyError:
            raise ModelError(f"no element named '{name}'") from None

    def bond(self, name: str) -> Bond:
        """The bond called *name*."""
        try:
            return self._bonds[name]
        except KeyError:
            raise ModelError(f"no bond named '{name}'") from None

    def __getitem__(self, name):
        if name in self._bonds:
            return self._bonds[name]
        return self.element(name)

    def __contains__(self, name):
        return name in self.graph or name in self._bonds

    def __iter__(self) -> Iterator[Element]:
        return iter(self.elements.values())

    def __len__(self):
        return self.graph.number_of_nodes()

    def bonds_of(self, name: str) -> list[Bond]:
        """Bonds attached to element *name*, in the order they were made."""
        try:
            return list(self._adjacent[name])
        except KeyError:
            raise ModelError(f"no element named '{name}'") from None

    def bond_at_port(self, name: str, port: str) -> Bond:
        """The bond attached to *port* of element *name*."""
        for bond in self.bonds_of(name):
            if bond.port_at(name) == port:
                return bond
        raise ModelError(f"port '{port}' of element '{name}' is not connected")

    def elements_of_type(self, *classes: type) -> list[Element]:
        """Elements that are instances of any of *classes*."""
        return [e for e in self if isinstance(e, classes)]

    # ---------------------------------------------------------- signals
    def input_names(self) -> list[str]:
        """External input signal names, in element order."""
        names: list[str] = []
        for element in self:
            for name in element.inputs:
                if name not in names:
                    names.append(name)
        return names

    def signal_sources(self) -> dict[str, Element]:
        """Mapping signal name -> element producing it (detectors)."""
        out: dict[str, Element] = {}
        for element in self:
            for name in element.signals:
                out[name] = element
        return out

    def state_names(self) -> list[str]:
        """Names of all potential states (storage and integrated detectors)."""
        return [s for element in self for s in element.states]

    # -------------------------------------------------------- validation
    def problems(self) -> list[str]:
        """Every problem of the model, as a list of one-line messages."""
        out = []
        known = {"t"} | set(self.parameters)
        owners: dict[str, str] = {}

        def claim(name, what):
            if name in owners and owners[name].startswith("input of") and what.startswith("input of"):
                return  # several sources may share one input signal
            if name in owners and owners[name] != what:
                out.append(f"name '{name}' is used twice ({owners[name]} and {what})")
            owners.setdefault(name, what)

        for element in self:
            for s in element.inputs:
                claim(s, f"input of '{element.name}'")
            for s in element.signals:
                if s != element.name or not element.states:
                    claim(s, f"signal of '{element.name}'")
            for s in element.states:
                claim(s, f"state of '{element.name}'")
        for p in self.parameters:
            if p in owners:
                out.append(f"parameter '{p}' has the name of the {owners[p]}")
        # the variables of the bonds and the constants are names too: a
        # parameter, signal or state with such a name would be the same symbol
        from .expressions import KNOWN_CONSTANTS

        bond_variables = {}
        for bond in self._bonds.values():
            bond_variables[f"e_{bond.name}"] = f"the effort of bond '{bond.name}'"
            bond_variables[f"f_{bond.name}"] = f"the flow of bond '{bond.name}'"
        constants_used: set[str] = set()
        for element in self:
            for expr in element.expressions().values():
                if isinstance(expr, sympy.Basic):
                    constants_used.update(n for n, c in KNOWN_CONSTANTS.items() if expr.has(c))
        for name, what in list(owners.items()) + [(p, "parameter") for p in self.parameters]:
            label = what if what != "parameter" else f"parameter '{name}'"
            if name in bond_variables:
                out.append(f"{label} is named '{name}', {bond_variables[name]}: rename one of them")
            elif name in constants_used:
                # typed in Python, 'pi' and 'E' in a law are the constants, not this name
                out.append(f"{label} is named '{name}', and a law uses the constant {name}: write the law "
                           f"with sympy.Symbol({name!r}) or choose another name")
        globals_ = known | set(owners)
        for element in self:
            bonds = self.bonds_of(element.name)
            n = len(bonds)
            listing = ", ".join(b.name for b in bonds) or "none"
            if isinstance(element, Junction):
                if n < 2:
                    out.append(
                        f"junction '{element.name}' of type {element.kind} needs at least 2 bonds (got {n}: {listing})"
                    )
            elif element.n_bonds is not None and n != element.n_bonds:
                if n == 0:
                    out.append(f"element '{element.name}' of type {element.kind} is not connected (dangling)")
                else:
                    out.append(
                        f"element '{element.name}' of type {element.kind} takes {element.n_bonds} "
                        f"bond{'s' if element.n_bonds != 1 else ''} (got {n}: {listing})"
                    )
            if isinstance(element, (CField, IField, RField)) and n == element.n_bonds:
                used = [b.port_at(element.name) for b in bonds]
                missing = [p for p in element.ports if p not in used]
                if missing:
                    out.append(f"element '{element.name}': port(s) {', '.join(missing)} not connected")
            local = element.local_names()
            clash = sorted(n for n in local if n in self.parameters)
            if clash:
                out.append(
                    f"element '{element.name}': parameter(s) {', '.join(clash)} have the name of "
                    "the element's own variables"
                )
            for label, expr in element.expressions().items():
                if not isinstance(expr, sympy.Basic):
                    continue
                unknown = sorted(s.name for s in expr.free_symbols
                                 if s.name not in globals_ and s.name not in local)
                if unknown:
                    out.append(f"element '{element.name}' {label}: unknown name(s) {', '.join(unknown)}")
                for func in expr.atoms(sympy.core.function.AppliedUndef):
                    fname = type(func).__name__
                    if fname not in self.functions:
                        out.append(
                            f"element '{element.name}' {label}: unknown function '{fname}' "
                            "(declare it in the model's functions)"
                        )
        return out

    def validate(self) -> BondGraph:
        """Check the model; raise :class:`ValidationError` listing every problem.

        Examples
        --------
        >>> from bondgraph import C
        >>> bg = BondGraph(); _ = bg.add(C("C1"))
        >>> bg.validate()
        Traceback (most recent call last):
        ...
        bondgraph.exceptions.ValidationError: element 'C1' of type C is not connected (dangling)
        """
        problems = self.problems()
        if problems:
            raise ValidationError(problems)
        return self

    # ------------------------------------------------------------ symbols
    def parameter_symbols(self) -> dict[str, sympy.Symbol]:
        """Mapping parameter name -> sympy symbol."""
        return {name: sympy.Symbol(name) for name in self.parameters}

    def numeric_parameters(self, overrides: Mapping[str | sympy.Symbol, float] | None = None, *,
                           needed: Iterable[str | sympy.Symbol] | None = None,
                           ) -> dict[sympy.Symbol, float]:
        """Numeric parameter values: defaults overridden by *overrides*.

        Parameters
        ----------
        overrides : mapping name -> number, optional
        needed : iterable of str or sympy.Symbol, optional
            Parameters that must have a value (an error names the missing
            ones); by default every parameter with a value is returned and
            the others are left out.

        Returns
        -------
        dict sympy.Symbol -> float

        Examples
        --------
        >>> bg = BondGraph(parameters={"m": 2.0, "k": None})
        >>> bg.numeric_parameters({"k": 3})
        {m: 2.0, k: 3.0}
        >>> bg.numeric_parameters(needed=["k"])
        Traceback (most recent call last):
        ...
        bondgraph.exceptions.ModelError: model 'model': parameter k has no value: give it with parameters={'k': ...}, or a default in the model (add_parameter('k', VALUE), or a number under [parameters] in its file)
        """
        import math

        from .arguments import require_mapping

        given = require_mapping(overrides, "parameters")
        unknown = sorted(set(given) - set(self.parameters))
        if unknown:
            raise ModelError(f"unknown parameter(s): {', '.join(unknown)}")
        values = {}
        for name, default in self.parameters.items():
            v = given.get(name, default)
            if v is None:
                continue
            if isinstance(v, bool):
                raise ModelError(f"parameter '{name}': value must be a number (got {v!r})")
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise ModelError(f"parameter '{name}': value must be a number (got {v!r})") from None
            if not math.isfinite(v):
                raise ModelError(f"parameter '{name}': value must be finite (got {v!r})")
            values[sympy.Symbol(name)] = v
        if needed is not None:
            missing = [str(p) for p in needed if sympy.Symbol(str(p)) not in values]
            if missing:
                from .numeric_checks import missing_parameters_error

                raise missing_parameters_error(f"model {self.name!r}", missing)
            keep = {sympy.Symbol(str(p)) for p in needed}
            values = {k: v for k, v in values.items() if k in keep}
        return values

    def expression(self, text: str | sympy.Expr | float, where: str = "expression") -> sympy.Expr:
        """Parse *text* in this model's names (for users and model files)."""
        return to_expression(text, where)

    # ------------------------------------------------------------ files, drawing
    def save(self, path: PathLike[str] | str) -> None:
        """Write the model as a TOML model file (atomically)."""
        from .io import save

        save(self, path)

    def to_dot(self, **options: Any) -> str:
        """Graphviz DOT text of the graph (see :func:`bondgraph.draw.to_dot`)."""
        from .draw import to_dot

        return to_dot(self, **options)

    def _repr_svg_(self):
        from .draw import render_svg

        return render_svg(self)

    def __repr__(self):
        return f"<BondGraph {self.name!r}: {len(self)} elements, {len(self._bonds)} bonds>"

    def __str__(self):
        lines = [repr(self)]
        for element in self:
            lines.append(f"  {element.kind:6} {element.name}")
        for bond in self._bonds.values():
            lines.append(f"  {bond.name}: {bond.tail} -> {bond.head}")
        return "\n".join(lines)


# time symbol re-exported for convenience
BondGraph.t = t
