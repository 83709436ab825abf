"""What every element shares: the :class:`Element` protocol, names and laws.

:class:`Element` is the base of every family (:mod:`~bondgraph.elements.sources`,
:mod:`~bondgraph.elements.detectors`, :mod:`~bondgraph.elements.junctions`,
:mod:`~bondgraph.elements.two_ports`, :mod:`~bondgraph.elements.resistors`,
:mod:`~bondgraph.elements.storage`).  Each element type is the one home of its
behaviour: its sign convention (:attr:`Element.power_in`,
:meth:`Element.port_sign`), what SCAP does at it (:attr:`Element.causal_rule`,
:meth:`Element.fixed_strokes`), its relations given the strokes
(:meth:`Element.relations`), its laws in acausal form (``residuals``) and its
model-file keys (:meth:`Element.file_keys`).  Elements are immutable once built.

This module also holds what the families share to read their arguments: the
time symbol :data:`t`, the check of a name, :func:`to_expression` (an argument
typed in Python, read by the restricted parser), the reading of a law
``"lhs = rhs"``, :func:`local_symbols` (the local effort and flow names of a
port: ``e``, ``f`` for a one-port, ``e1``, ``f2`` for a two-port's numbered
ports, ``e_<port>``, ``f_<port>`` for a field's named port) and the mixin of
the modulated elements (MTF, MGY, MR), whose laws use declared input signals.

Examples
--------
>>> to_expression("k*x**2", "element 'K' law")
k*x**2
>>> local_symbols("1", two_port=True)
(e1, f1)
"""

from __future__ import annotations

import keyword
import re
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, TypeAlias, Union

import sympy

from ..exceptions import ExpressionError, ModelError

if TYPE_CHECKING:
    from ..graph import Bond
    from ..relations import Port, Relation

#: What an expression argument may be: text in the model's names, a number or a sympy expression.
ExpressionLike: TypeAlias = Union[str, int, float, sympy.Basic]
#: A law: ``"lhs = rhs"`` text, a ``(lhs, rhs)`` pair, ``{lhs: rhs}`` or ``sympy.Eq``.
LawLike: TypeAlias = Union[str, tuple[str, ExpressionLike], Mapping[str, ExpressionLike], sympy.Eq]

__all__ = ["t", "Element", "to_expression", "local_symbols", "ExpressionLike", "LawLike"]

#: The shared time symbol.
t = sympy.Symbol("t")

_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def _check_name(name, what="element"):
    if not isinstance(name, str) or not _NAME_RE.fullmatch(name) or keyword.iskeyword(name):
        from ..expressions import quote

        if not isinstance(name, str):
            raise ModelError(f"{what} name must be a string (got {type(name).__name__})")
        shown = quote(name)
        raise ModelError(
            f"{what} name {shown} is not valid: use ASCII letters, digits and '_', "
            "starting with a letter"
        )
    from ..expressions import reserved_name_problem

    problem = reserved_name_problem(name, what)
    if problem is not None:
        raise ModelError(problem)
    return name


def _name_list(values, argument, element):
    """The names of a list argument as a tuple; a bare string is refused, not split."""
    if isinstance(values, (str, bytes)):
        raise ModelError(f"element {element!r:.100}: {argument} must be a list of names, "
                         f"e.g. [{values!r:.100}], not a string")
    try:
        return tuple(values)
    except TypeError:
        raise ModelError(f"element {element!r:.100}: {argument} must be a list of names "
                         f"(got {type(values).__name__})") from None


class _AnyName(dict):
    """Name table for expressions typed in Python: any identifier is a symbol."""

    def __contains__(self, name):
        from ..expressions import KNOWN_CONSTANTS

        return isinstance(name, str) and not name.startswith("__") and name not in KNOWN_CONSTANTS

    def __getitem__(self, name):
        return sympy.Symbol(name)

    def get(self, name, default=None):
        return self[name] if name in self else default


def _called_names(text):
    """Names called as functions in *text* (for expressions typed in Python)."""
    import ast

    if len(text) > 10_000:
        return {}
    try:
        from ..expressions import PYTHON_COMPILER_LOCK

        with PYTHON_COMPILER_LOCK:
            tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        return {}
    from ..expressions import KNOWN_FUNCTIONS

    return {
        node.func.id: sympy.Function(node.func.id)
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
        and node.func.id not in KNOWN_FUNCTIONS and not node.func.id.startswith("__")
    }


def to_expression(value, where):
    """Turn a number, a string or a sympy object into a sympy expression.

    Strings are read by the restricted parser of :mod:`bondgraph.expressions`
    (nothing is evaluated); any identifier becomes a symbol, and validation
    of the graph later checks that every name is known.

    Examples
    --------
    >>> to_expression("r*f**2", "element 'R1' law")
    f**2*r
    >>> to_expression(2, "parameter")
    2
    """
    if isinstance(value, sympy.Basic):
        return value
    if isinstance(value, bool):
        raise ExpressionError(f"{where}: expected a number or an expression, got {value!r}")
    if isinstance(value, int):
        return sympy.Integer(value)
    if isinstance(value, float):
        return sympy.Float(value)
    if isinstance(value, str):
        from ..expressions import parse_expression

        return parse_expression(value, names=_AnyName(), functions=_called_names(value), where=where)
    raise ExpressionError(
        f"{where}: expected a number, a string or a sympy expression, got {type(value).__name__}"
    )


def _symbol_or_expr(value, default_name, where):
    if value is None:
        return sympy.Symbol(default_name)
    return to_expression(value, where)


def _law_pair(law, allowed, where):
    """Normalise a law to (lhs_name, rhs_expr); lhs must be one of *allowed*."""
    if isinstance(law, str):
        if "=" not in law:
            raise ExpressionError(
                f"{where}: a law is written 'lhs = expression' with lhs one of "
                f"{', '.join(sorted(allowed))} (got {law!r})"
            )
        lhs, _, rhs = law.partition("=")
        lhs = lhs.strip()
        if rhs.startswith("="):
            raise ExpressionError(f"{where}: write the law with a single '=' (got {law!r})")
        law = (lhs, rhs)
    elif isinstance(law, sympy.Eq):
        law = (str(law.lhs), law.rhs)
    elif isinstance(law, dict) and len(law) == 1:
        law = next(iter(law.items()))
    if not (isinstance(law, tuple) and len(law) == 2):
        raise ExpressionError(f"{where}: cannot read law {law!r}")
    lhs, rhs = law
    lhs = str(lhs)
    if lhs not in allowed:
        raise ExpressionError(
            f"{where}: left-hand side must be one of {', '.join(sorted(allowed))} (got {lhs!r})"
        )
    return lhs, to_expression(rhs, where)


def local_symbols(port, *, two_port=False):
    """Local effort and flow symbols of a port.

    Examples
    --------
    >>> local_symbols("")
    (e, f)
    >>> local_symbols("mass")
    (e_mass, f_mass)
    """
    if port == "":
        return sympy.Symbol("e"), sympy.Symbol("f")
    if two_port:
        return sympy.Symbol(f"e{port}"), sympy.Symbol(f"f{port}")
    return sympy.Symbol(f"e_{port}"), sympy.Symbol(f"f_{port}")


class _FrozenAfterInit(type):
    """Elements are immutable once built: change one with :meth:`Element.replace`."""

    def __call__(cls, *args, **kwargs):
        obj = super().__call__(*args, **kwargs)
        object.__setattr__(obj, "_frozen", True)
        return obj


class Element(metaclass=_FrozenAfterInit):
    """Base class of every element.

    Subclasses set ``kind`` (the type name used in model files), ``n_bonds``
    (``None`` for any number) and implement :meth:`expressions` and
    :meth:`local_names`.

    Elements are immutable: results derived from a model (inverted laws,
    equations) can never silently disagree with an element that was changed
    afterwards.  Build a changed copy with :meth:`replace` and put it in the
    graph with :meth:`BondGraph.replace`.

    Examples
    --------
    >>> from bondgraph.elements import R
    >>> r = R("R1", parameter="r")
    >>> r.law = ("e", 0)
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: element 'R1' is immutable: build a changed copy with .replace(...) and put it in the graph with BondGraph.replace
    >>> r.replace(parameter="r2").law
    ('e', f*r2)
    """

    _frozen = False

    def __setattr__(self, attr, value):
        if self._frozen:
            raise ModelError(
                f"element '{self.name}' is immutable: build a changed copy with .replace(...) "
                "and put it in the graph with BondGraph.replace"
            )
        object.__setattr__(self, attr, value)

    def __delattr__(self, attr):
        if self._frozen:
            raise ModelError(f"element '{self.name}' is immutable")
        object.__delattr__(self, attr)

    kind: str | None = None
    n_bonds: int | None = 1
    #: How SCAP propagates strokes through the element: ``"0"``, ``"1"``
    #: (junctions), ``"TF"``, ``"GY"``, ``"R"`` (a bicausal R), ``"field"``
    #: (a multiport storage element) or ``""`` (nothing to propagate).
    causal_rule = ""
    #: Local names of the ports: ``e1, f1, e2, f2`` (a two-port's numbered
    #: ports) rather than ``e_<port>, f_<port>``.
    _numbered_ports = False

    def fixed_strokes(self, bonds: Sequence[Bond]) -> list[tuple[str, Bond, bool]]:
        """Strokes the element fixes whatever the rest of the graph (SCAP step 1).

        Parameters
        ----------
        bonds : list of Bond
            The element's bonds.

        Returns
        -------
        list of (str, Bond, bool)
            ``("e" or "f", bond, received)``: the variable is imposed on
            this element (``received``) or by it on the other end.

        Examples
        --------
        >>> from bondgraph.elements import Se
        >>> from bondgraph.graph import Bond
        >>> Se("u").fixed_strokes([Bond("b1", "u", "J")])
        [('e', Bond('b1': u -> J), False)]
        """
        return []

    def __init__(self, name: str) -> None:
        self.name = _check_name(name)

    # -- introspection -------------------------------------------------
    @property
    def ports(self) -> Sequence[str]:
        """Names of the element's ports (``("",)`` for a one-port)."""
        return ("",)

    def local_names(self) -> set[str]:
        """Names an element's laws may use besides parameters and signals."""
        names: set[str] = set()
        for port in self.ports:
            e, f = local_symbols(port, two_port=self._numbered_ports)
            names.update((e.name, f.name))
        return names

    def expressions(self) -> dict[str, sympy.Expr]:
        """Mapping of a label to each expression the element holds."""
        return {}

    @property
    def inputs(self) -> Sequence[str]:
        """Names of the external input signals this element introduces."""
        return ()

    @property
    def signals(self) -> Sequence[str]:
        """Names of the signals (outputs) this element produces."""
        return ()

    @property
    def states(self) -> Sequence[str]:
        """Names of the state variables this element owns when integral."""
        return ()

    def attributes(self) -> dict[str, Any]:
        """Keyword arguments that rebuild the element (used by model files)."""
        return {}

    def copy(self) -> Element:
        """A new element with the same name and attributes."""
        return type(self)(self.name, **self.attributes())

    #: constructor arguments a model file cannot hold (objects made by the toolkit)
    _internal_arguments: tuple[str, ...] = ()
    #: False for elements only the toolkit builds (they have no file form)
    _in_files = True

    @classmethod
    def file_keys(cls) -> tuple[str, ...] | None:
        """Keys of the element's table in a model file: its constructor's keyword arguments.

        None for an element type that only the toolkit builds.

        Examples
        --------
        >>> from bondgraph.elements import MR, R
        >>> R.file_keys(), MR.file_keys()
        (('parameter', 'law'), ('parameter', 'law', 'inputs'))
        """
        if not cls._in_files:
            return None
        import inspect

        params = inspect.signature(cls.__init__).parameters
        return tuple(p for p in params if p not in ("self", "name") and p not in cls._internal_arguments)

    def replace(self, **changes: Any) -> Element:
        """A new element with some constructor arguments changed (``name`` too).

        A law given replaces a ``parameter`` and the other way round.
        """
        attributes = self.attributes()
        if "law" in changes or "laws" in changes:
            attributes.pop("parameter", None)
        if "parameter" in changes:
            attributes.pop("law", None)
        attributes.update(changes)
        name = attributes.pop("name", self.name)
        return type(self)(name, **attributes)

    def __repr__(self):
        args = "".join(f", {k}={v!r}" for k, v in self.attributes().items())
        return f"{type(self).__name__}({self.name!r}{args})"

    # -- the causal protocol -----------------------------------------------
    #: Sign convention of the element's laws: power into the element
    #: (passive elements, detectors) or out of it (sources).
    power_in = True

    def port_sign(self, bond: Bond) -> int:
        """``+1`` if *bond* points the way of this element's convention, else ``-1``.

        Examples
        --------
        >>> from bondgraph.elements import C, Se
        >>> from bondgraph.graph import Bond
        >>> C("C1").port_sign(Bond("b1", "J", "C1")), C("C1").port_sign(Bond("b1", "C1", "J"))
        (1, -1)
        >>> Se("u").port_sign(Bond("b1", "u", "J"))
        1
        """
        inward = bond.head == self.name
        return 1 if inward == self.power_in else -1

    def relations(self, ports: Sequence[Port]) -> list[Relation]:
        """The relations computing what this element imposes, given its ports.

        Parameters
        ----------
        ports : list of bondgraph.relations.Port
            One view per bond, in the element's sign convention, telling what
            the element receives.

        Returns
        -------
        list of bondgraph.relations.Relation
        """
        return []

    def _local_map(self, ports):
        """Local symbols -> port variables (sign-corrected flows)."""
        mapping = {}
        two_port = self._numbered_ports
        for p in ports:
            e, f = local_symbols(p.port, two_port=two_port)
            mapping[e] = p.effort
            mapping[f] = p.flow
        return mapping


class _Modulated:
    """Elements whose law uses input signals declared in ``inputs``.

    A declared signal is an input of the model, like a source's: an
    inversion may take it as the unknown to determine (the valve opening,
    the lever ratio, the field current).
    """

    def _set_inputs(self, inputs):
        names = _name_list(inputs, "inputs", self.name)
        object.__setattr__(self, "_inputs", tuple(_check_name(n, "input") for n in names))

    @property
    def inputs(self):
        return self._inputs

    def attributes(self):
        attrs = super().attributes()
        if self._inputs:
            attrs["inputs"] = self._inputs
        return attrs
