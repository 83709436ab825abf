"""Bond-graph elements and their constitutive laws.

Each element owns its *local* names: ``e`` and ``f`` for the effort and flow
of a one-port, ``e1, f1, e2, f2`` for the two ports of a TF or GY (port 1
takes power in, port 2 gives it out; by default the bond pointing into the
element is port 1),
``e_<port>, f_<port>`` for a named port of a field, the energy variable ``q``
(C) or ``p`` (I) of a linear or energy-form storage element, or the state
names a user chose for a storage field in rate form.  Laws are sympy
expressions of these local names, of parameters, of signals (detector
outputs and external inputs) and of the shared time symbol ``t``.

Each element type is the one home of its behaviour: its sign convention
(:attr:`Element.power_in`, :meth:`Element.port_sign`), what SCAP does at it
(:attr:`Element.causal_rule`, :meth:`Element.fixed_strokes`), its relations
given the strokes (:meth:`Element.relations`), its laws in acausal form
(``residuals``) and its model-file keys (:meth:`Element.file_keys`).

Conventions of the linear laws (one parameter each):

==========  ==========================================
C           ``e = q / c``  (``dq/dt = f``)
I           ``f = p / i``  (``dp/dt = e``)
R           ``e = r f``
TF          ``e1 = m e2``, ``f2 = m f1``
GY          ``e1 = r f2``, ``e2 = r f1``
==========  ==========================================

Examples
--------
>>> from bondgraph.elements import C, Se
>>> C("C1", parameter="c1").outputs
{'': q/c1}
>>> Se("u").inputs
('u',)
"""

from __future__ import annotations

import keyword
import re
from collections.abc import Iterable, Mapping, Sequence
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

__all__ = [
    "t",
    "Element",
    "Source",
    "Se",
    "Sf",
    "MSe",
    "MSf",
    "SeSf",
    "Detector",
    "De",
    "Df",
    "Dq",
    "Dp",
    "DeDf",
    "SignalDetector",
    "Junction",
    "ZeroJunction",
    "OneJunction",
    "TwoPort",
    "TF",
    "MTF",
    "GY",
    "MGY",
    "R",
    "MR",
    "RField",
    "Storage",
    "C",
    "I",
    "CField",
    "IField",
    "ELEMENT_TYPES",
    "make_element",
    "to_expression",
]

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
            e, f = local_symbols(port, two_port=isinstance(self, TwoPort))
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
        two_port = isinstance(self, TwoPort)
        for p in ports:
            e, f = local_symbols(p.port, two_port=two_port)
            mapping[e] = p.effort
            mapping[f] = p.flow
        return mapping


# ---------------------------------------------------------------- sources


class Source(Element):
    """An effort or flow source (base of Se, Sf, MSe, MSf).

    Parameters
    ----------
    name : str
    value : expression, optional
        The imposed variable.  It may use parameters, input signals, other
        signals and the element's own conjugate variable (``f`` for an effort
        source, ``e`` for a flow source), as a servovalve's flow depends on
        the chamber pressure.  Default: an external input named after the
        element.
    inputs : sequence of str, optional
        The external input signals used by *value*.  Default: the element's
        name if *value* is omitted, none otherwise.
    """

    imposes: str | None = None  # "effort" or "flow"

    def __init__(self, name: str, value: ExpressionLike | None = None, *,
                 inputs: Sequence[str] | None = None) -> None:
        super().__init__(name)
        where = f"element '{name}' value"
        if inputs is None:
            inputs = (name,) if value is None else ()
        self._inputs = tuple(_check_name(s, "input") for s in _name_list(inputs, "inputs", name))
        self.value = _symbol_or_expr(value, name, where)

    def fixed_strokes(self, bonds):
        return [("e" if self.imposes == "effort" else "f", bonds[0], False)]

    @property
    def inputs(self):
        return self._inputs

    def local_names(self):
        return {"f"} if self.imposes == "effort" else {"e"}

    def expressions(self):
        return {"value": self.value}

    power_in = False

    def relations(self, ports):
        (p,) = ports
        return [p.set(self.imposes, self.value.xreplace(self._local_map(ports)))]

    def attributes(self):
        attrs = {}
        if self.value != sympy.Symbol(self.name) or self._inputs != (self.name,):
            attrs["value"] = self.value
            attrs["inputs"] = self._inputs
        return attrs


class Se(Source):
    """Effort source.

    Examples
    --------
    >>> Se("V0").value
    V0
    """

    kind = "Se"
    imposes = "effort"


class Sf(Source):
    """Flow source.

    Examples
    --------
    >>> Sf("Q", value="q0").inputs
    ()
    """

    kind = "Sf"
    imposes = "flow"


class MSe(Se):
    """Modulated effort source (its value is a law of signals).

    Examples
    --------
    >>> MSe("F", value="k_F*u", inputs=["u"]).inputs
    ('u',)
    """

    kind = "MSe"


class MSf(Sf):
    """Modulated flow source, e.g. a servovalve ``q = phi(e) + psi(e) u``.

    Examples
    --------
    >>> MSf("servo", value="phi(e) + psi(e)*u", inputs=["u"]).inputs
    ('u',)
    """

    kind = "MSf"


class SeSf(Element):
    """Bicausal source: imposes both effort and flow on its bond.

    Used to impose a desired output in an inverse model: the output variable
    is set to the desired trajectory, its conjugate to zero.

    Examples
    --------
    >>> SeSf("y", effort=0, flow="v_d").flow
    v_d
    """

    kind = "SeSf"
    _internal_arguments = ("power_in",)

    def fixed_strokes(self, bonds):
        return [("e", bonds[0], False), ("f", bonds[0], False)]

    def __init__(self, name: str, effort: ExpressionLike = 0, flow: ExpressionLike = 0, *,
                 inputs: Sequence[str] = (), signal: ExpressionLike | None = None,
                 power_in: bool = False) -> None:
        super().__init__(name)
        self.effort = to_expression(effort, f"element '{name}' effort")
        self.flow = to_expression(flow, f"element '{name}' flow")
        self._inputs = tuple(_check_name(s, "input") for s in _name_list(inputs, "inputs", name))
        #: value of the signal named after the element (the imposed output,
        #: e.g. ``y(t)`` where laws use the position ``y``), or None
        self.signal = None if signal is None else to_expression(signal, f"element '{name}' signal")
        #: the sign convention of *flow*: out of the element (a source's,
        #: the default) or into it (where it replaces a detector)
        self.power_in = bool(power_in)

    def relations(self, ports):
        (p,) = ports
        from ..relations import Relation

        out = [p.set_effort(self.effort), p.set_flow(self.flow)]
        if self.signal is not None:
            out.append(Relation(sympy.Symbol(self.name), self.signal, "alg", self.name))
        return out

    @property
    def inputs(self):
        return self._inputs

    def local_names(self):
        return set()

    def expressions(self):
        return {"effort": self.effort, "flow": self.flow}

    @property
    def signals(self):
        return (self.name,) if self.signal is not None else ()

    def attributes(self):
        attrs = {"effort": self.effort, "flow": self.flow}
        if self._inputs:
            attrs["inputs"] = self._inputs
        if self.signal is not None:
            attrs["signal"] = self.signal
        if self.power_in:
            attrs["power_in"] = True
        return attrs


# -------------------------------------------------------------- detectors


class Detector(Element):
    """A detector: produces a signal named after itself, carries no power."""

    detects: str | None = None  # "effort" or "flow"
    integrated = False

    def fixed_strokes(self, bonds):
        # a detector receives what it detects (and imposes a zero conjugate)
        return [("e" if self.detects == "effort" else "f", bonds[0], True)]

    @property
    def signals(self):
        return (self.name,)

    @property
    def states(self):
        return (self.name,) if self.integrated else ()

    def local_names(self):
        return set()

    def relations(self, ports):
        from ..relations import Relation

        (p,) = ports
        conjugate = "flow" if self.detects == "effort" else "effort"
        measured = p.variable(self.detects)
        return [p.set(conjugate, sympy.S.Zero),
                Relation(sympy.Symbol(self.name), measured, "rate" if self.integrated else "alg", self.name)]


class De(Detector):
    """Effort detector.

    Examples
    --------
    >>> De("P_N").signals
    ('P_N',)
    """

    kind = "De"
    detects = "effort"


class Df(Detector):
    """Flow detector.

    Examples
    --------
    >>> Df("v").signals
    ('v',)
    """

    kind = "Df"
    detects = "flow"


class Dq(Df):
    """Displacement detector: the integral of the flow on its bond.

    Its signal is a state of the model (a position ``y = integral of v``).

    Examples
    --------
    >>> Dq("y").states
    ('y',)
    """

    kind = "Dq"
    integrated = True


class Dp(De):
    """Momentum detector: the integral of the effort on its bond.

    Examples
    --------
    >>> Dp("p_tot").states
    ('p_tot',)
    """

    kind = "Dp"
    integrated = True


class DeDf(Element):
    """Bicausal detector: receives both effort and flow.

    In an inverse model it stands where an input source was; ``original`` is
    that source, whose law is inverted to recover the input signal.

    Parameters
    ----------
    name : str
    original : Source, optional
    signal : str, optional
        The input signal of *original* to determine: the source's law, at
        the port values the inversion imposes, is solved for it in the
        derivation (so that every other element the signal drives uses the
        value found).

    Examples
    --------
    >>> DeDf("servo").signals
    ('e_servo', 'f_servo')
    >>> valve = MSf("servo", value="k*u", inputs=["u"])
    >>> DeDf("servo", original=valve, signal="u").signals
    ('e_servo', 'f_servo', 'u')
    """

    kind = "DeDf"
    _internal_arguments = ("original", "signal")

    def fixed_strokes(self, bonds):
        return [("e", bonds[0], True), ("f", bonds[0], True)]

    def __init__(self, name: str, *, original: Element | None = None, signal: str | None = None) -> None:
        super().__init__(name)
        self.original = original
        if signal is not None and (original is None or signal not in original.inputs):
            raise ModelError(f"element '{name}': {signal!r} is not an input signal of the source it stands for")
        self.signal = signal
        # the convention of the element it stands for (a source's: power out)
        self.power_in = original.power_in if original is not None else True

    def signal_equation(self, ports):
        """The source's law at the port as an expression that vanishes, and None (no port variable left)."""
        (p,) = ports
        source = self.original
        return source.value.xreplace(source._local_map(ports)) - p.variable(source.imposes), None

    def relations(self, ports):
        from ..relations import Relation, solve_with_condition

        (p,) = ports
        out = [Relation(sympy.Symbol(f"e_{self.name}"), p.effort, "alg", self.name),
               Relation(sympy.Symbol(f"f_{self.name}"), p.flow, "alg", self.name)]
        if self.signal is not None:
            u = sympy.Symbol(self.signal)
            condition = None
            if self.original.value == u:
                value = p.variable(self.original.imposes)
            else:
                residual, _ = self.signal_equation(ports)
                value, condition = solve_with_condition(
                    residual, u, f"element '{self.name}' ({self.original.kind}) law inverted for {u}")
            out.append(Relation(u, value, "alg", self.name, condition))
        return out

    @property
    def signals(self):
        return (f"e_{self.name}", f"f_{self.name}") + ((self.signal,) if self.signal is not None else ())

    def local_names(self):
        return set()


class SignalDetector(Element):
    """A modulated element whose signal is to be determined (inversion to the actuator).

    In the bicausal graph of an inversion whose input is the signal ``u`` of
    an MR, MTF or MGY, the element stays in place with its laws, but ``u``
    becomes an unknown: the bond on the inversion path brings both its
    effort and flow (it is bicausal), and the element's laws, solved for
    ``u`` and for the one port variable it still imposes, give the signal
    the actuator must receive.

    Parameters
    ----------
    name : str
    original : MR, MTF or MGY
    signal : str
        The input signal of *original* to determine.

    Examples
    --------
    >>> valve = MR("valve", law="f = u*a*sqrt(e)", inputs=["u"])
    >>> SignalDetector("valve", original=valve, signal="u").signals
    ('u',)
    """

    kind = "SignalDetector"
    _in_files = False

    def __init__(self, name, *, original, signal):
        super().__init__(name)
        if signal not in original.inputs:
            raise ModelError(f"element '{name}': {signal!r} is not an input of {original.kind} '{original.name}'")
        self.original = original
        self.signal = signal
        self.power_in = original.power_in

    @property
    def n_bonds(self):
        return self.original.n_bonds

    @property
    def ports(self):
        return self.original.ports

    @property
    def signals(self):
        return (self.signal,)

    @property
    def inputs(self):
        return tuple(n for n in self.original.inputs if n != self.signal)

    def local_names(self):
        return self.original.local_names()

    def expressions(self):
        return self.original.expressions()

    def port_sign(self, bond):
        return self.original.port_sign(bond)

    def signal_equation(self, ports):
        """The law that fixes the signal (an expression that vanishes) and the port variable left.

        Returns ``(residual, other)``: *other* is the port variable the
        element still imposes (None on a one-port), absent from *residual*.
        """
        from ..exceptions import CausalityError, LawInversionError

        unknown = [(p, var) for p in ports for var in ("effort", "flow") if not p.receives(var)]
        if len(unknown) > 1:
            raise CausalityError(
                f"element '{self.name}' ({self.original.kind}, signal '{self.signal}' to determine) "
                f"imposes {len(unknown)} port variables; one at most can be computed with the signal"
            )
        other = None
        if unknown:
            p, var = unknown[0]
            other = p.bond.effort if var == "effort" else p.bond.flow
        u = sympy.Symbol(self.signal)
        residuals = self.original.residuals(ports)
        free = [r for r in residuals if other is None or not r.has(other)]
        if not free or not free[0].has(u):
            raise LawInversionError(
                f"element '{self.name}' ({self.original.kind}): no law fixes the signal '{self.signal}' "
                "from the port variables the inversion imposes"
            )
        return free[0], other

    def relations(self, ports):
        from ..relations import Relation, solve_with_condition

        u = sympy.Symbol(self.signal)
        residual, other = self.signal_equation(ports)
        where = f"element '{self.name}' ({self.original.kind}) law inverted for {self.signal}"
        value, condition = solve_with_condition(residual, u, where)  # the condition: where it holds
        out = [Relation(u, value, "alg", self.name, condition)]
        if other is not None:
            rest = [r for r in self.original.residuals(ports) if r.has(other)]
            value, condition = solve_with_condition(rest[0], other, f"element '{self.name}' ({self.original.kind})")
            out.append(Relation(other, value, "alg", self.name, condition))
        return out


# -------------------------------------------------------------- junctions


class Junction(Element):
    """Base of the 0 and 1 junctions (any number of bonds, at least two)."""

    n_bonds = None

    def local_names(self):
        return set()

    @property
    def ports(self):
        return ()

    #: the variable common to every bond and the one that sums to zero
    common: str | None = None
    summed: str | None = None

    def relations(self, ports):
        # bond signs: +1 for a bond into the junction
        strong = [p for p in ports if p.receives(self.common)]
        weak = [p for p in ports if not p.receives(self.summed)]
        if len(strong) != 1 or len(weak) != 1:
            from ..exceptions import CausalityError

            raise CausalityError(f"junction '{self.name}' has no valid causality (assignment incomplete)")
        s, w = strong[0], weak[0]

        def common(p):
            return p.bond.effort if self.common == "effort" else p.bond.flow

        def summed(p):
            return p.bond.flow if self.common == "effort" else p.bond.effort

        def sign(p):
            return 1 if p.bond.head == self.name else -1

        from ..relations import Relation

        out = [Relation(common(p), common(s), "alg", self.name) for p in ports if p is not s]
        # sum of the signed variables is zero: the weak bond's is minus the others' (one Add, no Mul)
        sw = sign(w)
        terms = [summed(p) if sign(p) != sw else -summed(p) for p in ports if p is not w]
        out.append(Relation(summed(w), sympy.Add(*terms), "alg", self.name))
        return out


class ZeroJunction(Junction):
    """0-junction: common effort, flows sum to zero.

    Examples
    --------
    >>> ZeroJunction("J0").kind
    '0'
    """

    kind = "0"
    causal_rule = "0"
    common, summed = "effort", "flow"


class OneJunction(Junction):
    """1-junction: common flow, efforts sum to zero.

    Examples
    --------
    >>> OneJunction("J1").kind
    '1'
    """

    kind = "1"
    causal_rule = "1"
    common, summed = "flow", "effort"


# --------------------------------------------------------------- two-ports


class TwoPort(Element):
    """Base of TF and GY: port 1 takes power in, port 2 gives it out.

    A bond drawn against its port's convention has its flow sign-corrected
    (``BondGraph.connect(..., head_port="2")`` puts a bond pointing in on port 2).
    """

    n_bonds = 2
    default_prefix = ""

    def __init__(self, name: str, parameter: ExpressionLike | None = None) -> None:
        super().__init__(name)
        self.parameter = _symbol_or_expr(parameter, name, f"element '{name}' parameter")

    @property
    def ports(self):
        return ("1", "2")

    def expressions(self):
        return {"parameter": self.parameter}

    def port_sign(self, bond):
        # port 1 takes power in, port 2 gives it out
        inward = bond.head == self.name
        return 1 if inward == (bond.port_at(self.name) == "1") else -1

    def _by_port(self, ports):
        by = {p.port: p for p in ports}
        return by["1"], by["2"]

    def attributes(self):
        return {} if self.parameter == sympy.Symbol(self.name) else {"parameter": self.parameter}


class TF(TwoPort):
    """Transformer: ``e1 = m e2`` and ``f2 = m f1``.

    Examples
    --------
    >>> TF("piston", parameter="S_P").parameter
    S_P
    """

    kind = "TF"
    causal_rule = "TF"

    def residuals(self, ports):
        """The laws as expressions that vanish: ``e1 - m e2`` and ``f2 - m f1``."""
        p1, p2 = self._by_port(ports)
        return [p1.effort - self.parameter * p2.effort, p2.flow - self.parameter * p1.flow]

    def relations(self, ports):
        p1, p2 = self._by_port(ports)
        m = self.parameter
        out = []
        if p2.receives("effort"):
            out.append(p1.set_effort(m * p2.effort))
        else:
            out.append(p2.set_effort(p1.effort / m))
        if p1.receives("flow"):
            out.append(p2.set_flow(m * p1.flow))
        else:
            out.append(p1.set_flow(p2.flow / m))
        return out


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


class MTF(_Modulated, TF):
    """Modulated transformer (its modulus may use signals declared in ``inputs``).

    Examples
    --------
    >>> MTF("lever", parameter="L*cos(theta)", inputs=["theta"]).inputs
    ('theta',)
    """

    kind = "MTF"

    def __init__(self, name: str, parameter: ExpressionLike | None = None, *,
                 inputs: Sequence[str] = ()) -> None:
        super().__init__(name, parameter)
        self._set_inputs(inputs)


class GY(TwoPort):
    """Gyrator: ``e1 = r f2`` and ``e2 = r f1``.

    Examples
    --------
    >>> GY("motor", parameter="k_m").parameter
    k_m
    """

    kind = "GY"
    causal_rule = "GY"

    def residuals(self, ports):
        """The laws as expressions that vanish: ``e1 - r f2`` and ``e2 - r f1``."""
        p1, p2 = self._by_port(ports)
        return [p1.effort - self.parameter * p2.flow, p2.effort - self.parameter * p1.flow]

    def relations(self, ports):
        p1, p2 = self._by_port(ports)
        r = self.parameter
        out = []
        if p2.receives("flow"):
            out.append(p1.set_effort(r * p2.flow))
        else:
            out.append(p2.set_flow(p1.effort / r))
        if p1.receives("flow"):
            out.append(p2.set_effort(r * p1.flow))
        else:
            out.append(p1.set_flow(p2.effort / r))
        return out


class MGY(_Modulated, GY):
    """Modulated gyrator (its modulus may use signals declared in ``inputs``).

    Examples
    --------
    >>> MGY("g", parameter="k*i_f", inputs=["i_f"]).kind
    'MGY'
    """

    kind = "MGY"

    def __init__(self, name: str, parameter: ExpressionLike | None = None, *,
                 inputs: Sequence[str] = ()) -> None:
        super().__init__(name, parameter)
        self._set_inputs(inputs)


# ------------------------------------------------------------- dissipation


class R(Element):
    """Resistor, linear ``e = r f`` or a nonlinear law.

    Parameters
    ----------
    name : str
    parameter : expression, optional
        The resistance ``r`` of the linear law (default: a symbol named after
        the element).
    law : str or (str, expression), optional
        ``"e = ..."`` (an expression of ``f``) or ``"f = ..."`` (of ``e``).
        Either form can be used in either causality when it can be solved
        for the other variable.

    Examples
    --------
    >>> R("R1").law
    ('e', R1*f)
    >>> R("orifice", law="f = a*sqrt(e)").law
    ('f', a*sqrt(e))
    """

    kind = "R"
    causal_rule = "R"

    def __init__(self, name: str, parameter: ExpressionLike | None = None, *,
                 law: LawLike | None = None) -> None:
        super().__init__(name)
        where = f"element '{name}' law"
        if law is None:
            self.parameter = _symbol_or_expr(parameter, name, f"element '{name}' parameter")
            self.law = ("e", self.parameter * sympy.Symbol("f"))
            self._linear = True
        else:
            if parameter is not None:
                raise ModelError(f"element '{name}': give either a parameter or a law, not both")
            self.parameter = None
            self.law = _law_pair(law, {"e", "f"}, where)
            self._linear = False

    def expressions(self):
        return {"law": self.law[1]}

    def attributes(self):
        if self._linear:
            return {} if self.parameter == sympy.Symbol(self.name) else {"parameter": self.parameter}
        return {"law": self.law}

    def residuals(self, ports):
        """The law as an expression that vanishes (``rhs - lhs`` at the port)."""
        lhs, rhs = self.law
        m = self._local_map(ports)
        return [rhs.xreplace(m) - m[sympy.Symbol(lhs)]]

    def relations(self, ports):
        from ..relations import inverted_law, solve_with_condition

        (p,) = ports
        lhs, rhs = self.law
        m = self._local_map(ports)
        result = "effort" if lhs == "e" else "flow"
        argument = "flow" if lhs == "e" else "effort"
        if p.receives(argument):
            return [p.set(result, rhs.xreplace(m))]
        lhs_sym = sympy.Symbol(lhs)
        other = sympy.Symbol("f" if lhs == "e" else "e")
        where = f"element '{self.name}' ({self.kind}) in {argument[0]}-out causality"
        solved, condition = inverted_law(("R", lhs, rhs),
                                         lambda: solve_with_condition(lhs_sym - rhs, other, where))
        relation = p.set(argument, solved.xreplace(m))
        # a law solved by removing a root holds on one branch only: the relation says where
        relation.condition = None if condition is None else condition.xreplace(m)
        return [relation]


class MR(_Modulated, R):
    """Modulated resistor: an R whose law uses signals declared in ``inputs``.

    A valve or an orifice with its opening ``u`` (``f = u*a*sqrt(e)``), a
    servovalve ``q = phi(P) + psi(P)*u``, a brake with a commanded friction
    coefficient (``e = r(u)*f``).  The signal may be taken as the input of
    an inversion: the inverse then gives the actuator's own command.

    Examples
    --------
    >>> MR("valve", law="f = u*a*sqrt(e)", inputs=["u"]).inputs
    ('u',)
    >>> MR("brake", parameter="r0*u", inputs=["u"]).law
    ('e', f*r0*u)
    """

    kind = "MR"

    def __init__(self, name: str, parameter: ExpressionLike | None = None, *,
                 law: LawLike | None = None, inputs: Sequence[str] = ()) -> None:
        super().__init__(name, parameter, law=law)
        self._set_inputs(inputs)


class RField(Element):
    """Multiport resistor with a fixed causality given by its laws.

    Parameters
    ----------
    name : str
    ports : sequence of str
        Port names; local variables are ``e_<port>`` and ``f_<port>``.
    laws : mapping
        For each port, one law giving either ``f_<port>`` or ``e_<port>``
        as an expression of the other ports' received variables.
    bicausal_ports : sequence of str, optional
        Set by the inversion only: ports on a bicausal path, whose strokes
        the path sets instead of the laws.  The laws are then solved
        together for whatever the field must impose (both variables of the
        port the path leaves by, none of the port it arrives at).

    Examples
    --------
    >>> RField("valve", ports=["a", "b"], laws={"f_a": "g*(e_a - e_b)", "f_b": "g*(e_b - e_a)"}).ports
    ('a', 'b')
    """

    kind = "RField"
    _internal_arguments = ("bicausal_ports",)

    def __init__(self, name: str, *, ports: Sequence[str],
                 laws: Mapping[str, ExpressionLike] | Iterable[tuple[str, ExpressionLike]],
                 bicausal_ports: Sequence[str] = ()) -> None:
        super().__init__(name)
        self._ports = tuple(_check_name(p, "port") for p in _name_list(ports, "ports", name))
        where = f"element '{name}' law"
        self.laws = {}
        allowed: set[str] = set()
        for port in self._ports:
            allowed.update((f"e_{port}", f"f_{port}"))
        for lhs, rhs in dict(laws).items():
            lhs, expr = _law_pair((lhs, rhs), allowed, where)
            self.laws[lhs] = expr
        for port in self._ports:
            given = [v for v in (f"e_{port}", f"f_{port}") if v in self.laws]
            if len(given) != 1:
                raise ModelError(
                    f"element '{name}': port '{port}' needs exactly one law, for "
                    f"e_{port} or f_{port} (got {len(given)})"
                )
        self.bicausal_ports = tuple(_name_list(bicausal_ports, "bicausal_ports", name))
        unknown = [p for p in self.bicausal_ports if p not in self._ports]
        if unknown:
            raise ModelError(f"element '{name}': bicausal port(s) {', '.join(unknown)} are not ports of the field")

    @property
    def n_bonds(self):
        return len(self._ports)

    @property
    def ports(self):
        return self._ports

    def output_of(self, port):
        """``"effort"`` or ``"flow"``: what the field imposes on *port*."""
        return "effort" if f"e_{port}" in self.laws else "flow"

    def fixed_strokes(self, bonds):
        return [("e" if self.output_of(b.port_at(self.name)) == "effort" else "f", b, False)
                for b in bonds if b.port_at(self.name) not in self.bicausal_ports]

    def expressions(self):
        return {f"law {k}": v for k, v in self.laws.items()}

    def attributes(self):
        attrs = {"ports": self._ports, "laws": dict(self.laws)}
        if self.bicausal_ports:
            attrs["bicausal_ports"] = self.bicausal_ports
        return attrs

    def relations(self, ports):
        from ..exceptions import CausalityError

        m = self._local_map(ports)
        if all(p.receives("flow" if self.output_of(p.port) == "effort" else "effort") for p in ports):
            # every port in the causality its law is written for
            return [p.set(self.output_of(p.port), self.laws[f"{self.output_of(p.port)[0]}_{p.port}"].xreplace(m))
                    for p in ports]
        if not self.bicausal_ports:
            wrong = next(p for p in ports if not p.receives("flow" if self.output_of(p.port) == "effort" else "effort"))
            imposed = self.output_of(wrong.port)
            raise CausalityError(
                f"element '{self.name}' (RField) port '{wrong.port}' must receive its "
                f"{'flow' if imposed == 'effort' else 'effort'}; its law gives {imposed[0]}_{wrong.port}"
            )
        return self._solved_relations(ports, m)

    def _solved_relations(self, ports, m):
        """The laws solved for the variables the field imposes (a bicausal path crosses it).

        A law with one unknown left is solved for it and put into the others
        (so that an orifice law ``f = a*sqrt(e_a - e_b)`` needs only be solved
        for the pressure); what is left is solved as one system.
        """
        from ..exceptions import CausalityError, LawInversionError
        from ..relations import solve_linear, solve_with_condition

        unknown = {}  # local symbol -> (port view, "effort"/"flow")
        for p in ports:
            e, f = local_symbols(p.port)
            for var, sym in (("effort", e), ("flow", f)):
                if not p.receives(var):
                    unknown[sym] = (p, var)
        where = f"element '{self.name}' (RField) on the inversion path"
        if len(unknown) != len(self.laws):
            raise CausalityError(f"{where}: {len(self.laws)} laws for {len(unknown)} variables to impose")
        known = {k: v for k, v in m.items() if k not in unknown}
        laws = {lhs: rhs.xreplace(known) - sympy.Symbol(lhs).xreplace(known) for lhs, rhs in self.laws.items()}
        solved, branches = {}, {}
        while laws:
            single = next(((lhs, r) for lhs, r in laws.items()
                           if len(r.free_symbols & (set(unknown) - set(solved))) == 1), None)
            if single is None:
                break
            lhs, residual = single
            (sym,) = residual.free_symbols & (set(unknown) - set(solved))
            solved[sym], branch = solve_with_condition(residual, sym, f"{where}: its law for {lhs} solved for {sym}")
            if branch is not None:  # an orifice law solved for a pressure: one branch (issue 20)
                branches[sym] = branch
            del laws[lhs]
            laws = {k: r.xreplace({sym: solved[sym]}) for k, r in laws.items()}
        left = [sym for sym in unknown if sym not in solved]
        if laws and left:
            names = ", ".join(map(str, left))
            joint = solve_linear(list(laws.values()), left, f"{where}: its laws for "
                                 f"{', '.join(laws)} solved for {names}")
            missing = [str(sym) for sym in left if sym not in joint or joint[sym].has(*left)]
            if missing:
                raise LawInversionError(f"{where}: its laws do not fix {', '.join(missing)}")
            solved.update(joint)
        elif left:
            raise LawInversionError(f"{where}: its laws do not fix {', '.join(map(str, left))}")
        out = []
        for sym, (p, var) in unknown.items():
            relation = p.set(var, solved[sym])
            if sym in branches:
                relation.condition = branches[sym].xreplace(solved)
            out.append(relation)
        return out


# ---------------------------------------------------------------- storage


class Storage(Element):
    """Storage element or field (base of C, I, CField, IField).

    A storage element has ports, states, a rate law for each state and an
    output law for each port.  In integral causality it receives its
    *input variable* on every port (flow for C, effort for I), integrates the
    rates and returns its *output variable* (effort for C, flow for I).

    Parameters
    ----------
    name : str
    ports : sequence of str
        ``("",)`` for a one-port.
    states : sequence of str
        Local state names; ``q``/``p`` for one-port energy form, otherwise
        names chosen by the user (they become global symbols as written).
    rates : mapping state -> expression
        ``d state / dt`` as an expression of input variables, states,
        parameters and signals.
    outputs : mapping port -> expression
        The output variable of each port as an expression of the states.
    """

    input_variable: str | None = None  # "f" for C, "e" for I
    output_variable: str | None = None
    energy_name: str | None = None

    def __init__(self, name: str, *, ports: Sequence[str], states: Sequence[str],
                 rates: Mapping[str, ExpressionLike],
                 outputs: Mapping[str, ExpressionLike]) -> None:
        super().__init__(name)
        self._ports = _name_list(ports, "ports", name)
        self._states = _name_list(states, "states", name)
        where = f"element '{name}'"
        self.rates = {str(s): to_expression(v, f"{where} rate of {s}") for s, v in dict(rates).items()}
        self.outputs = {str(p): to_expression(v, f"{where} law of port '{p}'") for p, v in dict(outputs).items()}
        for s in self._states:
            if s not in self.rates:
                raise ModelError(f"{where}: state '{s}' has no rate law")
        for s in self.rates:
            if s not in self._states:
                raise ModelError(f"{where}: rate given for unknown state '{s}'")
        for p in self._ports:
            if p not in self.outputs:
                raise ModelError(f"{where}: port '{p or 'the port'}' has no law for its {self.output_variable}")
        if not self._states:
            raise ModelError(f"{where}: a storage element needs at least one state")

    @property
    def n_bonds(self):
        return len(self._ports)

    @property
    def causal_rule(self):
        return "field" if len(self._ports) > 1 else ""

    @property
    def ports(self):
        return self._ports

    def port_variables(self, port):
        """(input symbol, output symbol) of a port, local names."""
        e, f = local_symbols(port)
        return (f, e) if self.input_variable == "f" else (e, f)

    def state_symbol(self, local):
        """Global symbol of a local state name (``q`` of C1 is ``q_C1``)."""
        if local in ("q", "p") and len(self._states) == 1 and self._ports == ("",):
            return sympy.Symbol(f"{local}_{self.name}")
        return sympy.Symbol(local)

    @property
    def states(self):
        return tuple(self.state_symbol(s).name for s in self._states)

    @property
    def local_states(self):
        return self._states

    def local_names(self):
        names = super().local_names()
        names.update(self._states)
        return names

    def expressions(self):
        out = {f"rate of {s}": v for s, v in self.rates.items()}
        out.update({f"law of port '{p}'": v for p, v in self.outputs.items()})
        return out

    def relations(self, ports):
        from ..relations import Dt, Relation, inverted_law

        out_var = "effort" if self.input_variable == "f" else "flow"
        in_var = "flow" if out_var == "effort" else "effort"
        m = self._local_map(ports)
        m.update({sympy.Symbol(s): self.state_symbol(s) for s in self._states})
        by_port = {p.port: p for p in ports}

        def glob(expr):
            return expr.xreplace(m)

        derivative = tuple(port for port in self._ports if by_port[port].receives(out_var))
        out = []
        if not derivative:
            for s in self._states:
                out.append(Relation(self.state_symbol(s), glob(self.rates[s]), "rate", self.name))
            for port in self._ports:
                out.append(by_port[port].set(out_var, glob(self.outputs[port])))
            return out
        receiving = tuple(port for port in self._ports if by_port[port].receives(in_var))
        key = ("storage", self.input_variable, self._ports, self._states,
               tuple(sorted(self.rates.items(), key=lambda kv: kv[0])),
               tuple(sorted(self.outputs.items(), key=lambda kv: kv[0])), derivative, receiving)
        fixed, inputs, integral, placeholders = inverted_law(
            key, lambda: self._derivative_inversion(derivative, receiving))
        for s, expr in fixed.items():
            out.append(Relation(self.state_symbol(s), glob(expr), "alg", self.name))
        dmap = {placeholders[s]: Dt(self.state_symbol(s)) for s in fixed}
        for port, expr in inputs.items():
            out.append(by_port[port].set(in_var, glob(expr).xreplace(dmap)))
        for s in integral:
            out.append(Relation(self.state_symbol(s), glob(self.rates[s]), "rate", self.name))
        for port in self._ports:
            if port not in derivative:
                out.append(by_port[port].set(out_var, glob(self.outputs[port])))
        return out

    def _derivative_inversion(self, derivative, receiving):
        """Local solution of the laws when *derivative* ports impose the output variable.

        Returns the fixed states (local name -> expression of the imposed
        outputs), the input variables of the other ports (port -> expression
        with a placeholder for each fixed state's derivative), the states
        left integral and the placeholders.
        """
        from ..exceptions import CausalityError, LawInversionError
        from ..relations import solve_linear

        where = f"element '{self.name}' ({self.kind}) in derivative causality"
        states = [sympy.Symbol(s) for s in self._states]
        chosen, equations = [], []
        for port in derivative:
            lin, lout = self.port_variables(port)
            law = self.outputs[port]
            candidates = [s for s in states if s in law.free_symbols and s not in chosen]
            if not candidates:
                raise LawInversionError(
                    f"{where}: port '{port or 'the port'}' imposes its {self.output_variable} but its law "
                    f"{lout} = {law} fixes no free state"
                )
            chosen.append(candidates[0])
            equations.append(law - lout)
        fixed = solve_linear(equations, chosen, where)
        unknown_ports = [port for port in self._ports if port not in receiving]
        if len(unknown_ports) != len(chosen):
            raise CausalityError(
                f"{where}: {len(chosen)} state(s) fixed by imposed {self.output_variable}s but "
                f"{len(unknown_ports)} port {self.input_variable}(s) to compute"
            )
        placeholders = {s.name: sympy.Dummy(f"D_{s.name}") for s in chosen}
        rate_equations = [placeholders[s.name] - self.rates[s.name] for s in chosen]
        unknown_inputs = [self.port_variables(port)[0] for port in unknown_ports]
        solved = solve_linear(rate_equations, unknown_inputs, where) if unknown_inputs else {}
        inputs = {port: solved[u] for port, u in zip(unknown_ports, unknown_inputs)}
        integral = [s.name for s in states if s not in chosen]
        return {s.name: fixed[s] for s in chosen}, inputs, integral, placeholders


class _OnePortStorage(Storage):
    """Shared constructor of C and I."""

    energy_name: str  # C and I name their energy variable (q, p)

    def __init__(self, name: str, parameter: ExpressionLike | None = None, *,
                 law: LawLike | None = None, state: str | None = None,
                 rate: ExpressionLike | None = None, output: ExpressionLike | None = None) -> None:
        inp, out = ("f", "e") if self.input_variable == "f" else ("e", "f")
        self.parameter = None
        self._form = "linear"
        if state is None and rate is None and output is None:
            q = self.energy_name
            if law is None:
                self.parameter = _symbol_or_expr(parameter, name, f"element '{name}' parameter")
                out_expr = sympy.Symbol(q) / self.parameter
            else:
                if parameter is not None:
                    raise ModelError(f"element '{name}': give either a parameter or a law, not both")
                lhs, out_expr = _law_pair(law, {out}, f"element '{name}' law")
                self._form = "energy"
            super().__init__(name, ports=("",), states=(q,), rates={q: inp}, outputs={"": out_expr})
        else:
            if parameter is not None or law is not None:
                raise ModelError(
                    f"element '{name}': rate form (state, rate, {out}) excludes parameter and law"
                )
            if state is None or rate is None:
                raise ModelError(f"element '{name}': rate form needs both 'state' and 'rate'")
            _check_name(state, "state")
            self._form = "rate"
            super().__init__(
                name,
                ports=("",),
                states=(state,),
                rates={state: rate},
                outputs={"": state if output is None else output},
            )

    def attributes(self):
        if self._form == "linear":
            return {} if self.parameter == sympy.Symbol(self.name) else {"parameter": self.parameter}
        out = "e" if self.input_variable == "f" else "f"
        if self._form == "energy":
            return {"law": (out, self.outputs[""])}
        s = self._states[0]
        return {"state": s, "rate": self.rates[s], "output": self.outputs[""]}


class C(_OnePortStorage):
    """Capacitor (one-port C): linear ``e = q/c`` or a nonlinear law.

    Parameters
    ----------
    name : str
    parameter : expression, optional
        Capacitance ``c`` (default: a symbol named after the element).
    law : str, optional
        Energy-variable form ``"e = expression of q"``.
    state, rate, output : optional
        Rate form with a state of the user's choosing: ``d state/dt = rate``
        (an expression of ``f``, the state, parameters, signals) and
        ``e = output`` (default: the state itself).

    Examples
    --------
    >>> C("tank", parameter="A/(rho*g)").outputs
    {'': g*q*rho/A}
    >>> C("gas", state="P", rate="k*P/V*f").rates
    {'P': P*f*k/V}
    """

    kind = "C"
    input_variable = "f"
    output_variable = "effort"
    energy_name = "q"


class I(_OnePortStorage):  # noqa: E742 - the bond-graph name of the element
    """Inertia (one-port I): linear ``f = p/i`` or a nonlinear law.

    Examples
    --------
    >>> I("M").outputs
    {'': p/M}
    """

    kind = "I"
    input_variable = "e"
    output_variable = "flow"
    energy_name = "p"


class _StorageField(Storage):
    def __init__(self, name: str, *, ports: Sequence[str], states: Sequence[str],
                 rates: Mapping[str, ExpressionLike],
                 outputs: Mapping[str, ExpressionLike]) -> None:
        for p in ports:
            _check_name(p, "port")
        for s in states:
            _check_name(s, "state")
        super().__init__(name, ports=ports, states=states, rates=rates, outputs=outputs)

    def attributes(self):
        return {
            "ports": self._ports,
            "states": self._states,
            "rates": dict(self.rates),
            "outputs": dict(self.outputs),
        }


class CField(_StorageField):
    """Multiport C field, e.g. a gas chamber with a mass port and a volume port.

    Local variables of port ``mass`` are ``e_mass`` and ``f_mass``.

    Examples
    --------
    >>> ch = CField("chamber", ports=["mass", "vol"], states=["P"],
    ...             rates={"P": "k*r*T/V*(f_mass - P/(r*T)*f_vol)"},
    ...             outputs={"mass": "P", "vol": "P"})
    >>> ch.states
    ('P',)
    """

    kind = "CField"
    input_variable = "f"
    output_variable = "effort"


class IField(_StorageField):
    """Multiport I field (coupled inertias).

    Examples
    --------
    >>> IField("m2", ports=["a"], states=["p_a"], rates={"p_a": "e_a"}, outputs={"a": "p_a/m"}).ports
    ('a',)
    """

    kind = "IField"
    input_variable = "e"
    output_variable = "flow"


ELEMENT_TYPES = {
    cls.kind: cls
    for cls in (
        Se, Sf, MSe, MSf, SeSf, De, Df, Dq, Dp, DeDf, SignalDetector, ZeroJunction, OneJunction,
        TF, MTF, GY, MGY, R, MR, RField, C, I, CField, IField,
    )
}


def make_element(kind: str, name: str, **attributes: Any) -> Element:
    """Build an element from its type name (as used in model files).

    Examples
    --------
    >>> make_element("R", "R1", parameter="r1")
    R('R1', parameter=r1)
    """
    try:
        cls = ELEMENT_TYPES[str(kind)]
    except KeyError:
        raise ModelError(
            f"element '{name}': unknown type {kind!r} (known: {', '.join(ELEMENT_TYPES)})"
        ) from None
    try:
        return cls(name, **attributes)
    except TypeError as exc:
        raise ModelError(f"element '{name}' of type {kind}: {exc}") from None
