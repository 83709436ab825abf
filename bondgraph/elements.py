"""Bond-graph elements and their constitutive laws.

Each element owns its *local* names: ``e`` and ``f`` for the effort and flow
of a one-port, ``e1, f1, e2, f2`` for the two ports of a TF or GY (port 1 is
the bond pointing into the element, port 2 the bond pointing out),
``e_<port>, f_<port>`` for a named port of a field, the energy variable ``q``
(C) or ``p`` (I) of a linear or energy-form storage element, or the state
names a user chose for a storage field in rate form.  Laws are sympy
expressions of these local names, of parameters, of signals (detector
outputs and external inputs) and of the shared time symbol ``t``.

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

import keyword
import re

import sympy

from .exceptions import ExpressionError, ModelError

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
    "Junction",
    "ZeroJunction",
    "OneJunction",
    "TwoPort",
    "TF",
    "MTF",
    "GY",
    "MGY",
    "R",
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
        from .expressions import quote

        if not isinstance(name, str):
            raise ModelError(f"{what} name must be a string (got {type(name).__name__})")
        shown = quote(name)
        raise ModelError(
            f"{what} name {shown} is not valid: use ASCII letters, digits and '_', "
            "starting with a letter"
        )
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
        from .expressions import KNOWN_CONSTANTS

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
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        return {}
    from .expressions import KNOWN_FUNCTIONS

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
        from .expressions import parse_expression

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


class Element:
    """Base class of every element.

    Subclasses set ``kind`` (the type name used in model files), ``n_bonds``
    (``None`` for any number) and implement :meth:`expressions` and
    :meth:`local_names`.
    """

    kind = None
    n_bonds = 1
    #: ``"effort"``/``"flow"``: the variable the element imposes on its bond,
    #: ``"both"``, ``"none"`` (receives both), or ``None`` when it depends.
    fixed_output = None

    def __init__(self, name):
        self.name = _check_name(name)

    # -- introspection -------------------------------------------------
    @property
    def ports(self):
        """Names of the element's ports (``("",)`` for a one-port)."""
        return ("",)

    def local_names(self):
        """Names an element's laws may use besides parameters and signals."""
        names = set()
        for port in self.ports:
            e, f = local_symbols(port, two_port=isinstance(self, TwoPort))
            names.update((e.name, f.name))
        return names

    def expressions(self):
        """Mapping of a label to each expression the element holds."""
        return {}

    @property
    def inputs(self):
        """Names of the external input signals this element introduces."""
        return ()

    @property
    def signals(self):
        """Names of the signals (outputs) this element produces."""
        return ()

    @property
    def states(self):
        """Names of the state variables this element owns when integral."""
        return ()

    def attributes(self):
        """Keyword arguments that rebuild the element (used by model files)."""
        return {}

    def copy(self):
        """A new element with the same name and attributes."""
        return type(self)(self.name, **self.attributes())

    def __repr__(self):
        args = "".join(f", {k}={v!r}" for k, v in self.attributes().items())
        return f"{type(self).__name__}({self.name!r}{args})"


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

    imposes = None  # "effort" or "flow"

    def __init__(self, name, value=None, *, inputs=None):
        super().__init__(name)
        where = f"element '{name}' value"
        if inputs is None:
            inputs = (name,) if value is None else ()
        self._inputs = tuple(_check_name(s, "input") for s in _name_list(inputs, "inputs", name))
        self.value = _symbol_or_expr(value, name, where)

    @property
    def fixed_output(self):
        return self.imposes

    @property
    def inputs(self):
        return self._inputs

    def local_names(self):
        return {"f"} if self.imposes == "effort" else {"e"}

    def expressions(self):
        return {"value": self.value}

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
    fixed_output = "both"

    def __init__(self, name, effort=0, flow=0, *, inputs=(), signal=None):
        super().__init__(name)
        self.effort = to_expression(effort, f"element '{name}' effort")
        self.flow = to_expression(flow, f"element '{name}' flow")
        self._inputs = tuple(_check_name(s, "input") for s in _name_list(inputs, "inputs", name))
        #: value of the signal named after the element (the imposed output,
        #: e.g. ``y(t)`` where laws use the position ``y``), or None
        self.signal = None if signal is None else to_expression(signal, f"element '{name}' signal")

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
        return attrs


# -------------------------------------------------------------- detectors


class Detector(Element):
    """A detector: produces a signal named after itself, carries no power."""

    detects = None  # "effort" or "flow"
    integrated = False

    @property
    def fixed_output(self):
        # a detector imposes the conjugate (zero) of what it detects
        return "flow" if self.detects == "effort" else "effort"

    @property
    def signals(self):
        return (self.name,)

    @property
    def states(self):
        return (self.name,) if self.integrated else ()

    def local_names(self):
        return set()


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

    Examples
    --------
    >>> DeDf("servo").signals
    ('e_servo', 'f_servo')
    """

    kind = "DeDf"
    fixed_output = "none"

    def __init__(self, name, *, original=None):
        super().__init__(name)
        self.original = original

    @property
    def signals(self):
        return (f"e_{self.name}", f"f_{self.name}")

    def local_names(self):
        return set()


# -------------------------------------------------------------- junctions


class Junction(Element):
    """Base of the 0 and 1 junctions (any number of bonds, at least two)."""

    n_bonds = None

    def local_names(self):
        return set()

    @property
    def ports(self):
        return ()


class ZeroJunction(Junction):
    """0-junction: common effort, flows sum to zero.

    Examples
    --------
    >>> ZeroJunction("J0").kind
    '0'
    """

    kind = "0"


class OneJunction(Junction):
    """1-junction: common flow, efforts sum to zero.

    Examples
    --------
    >>> OneJunction("J1").kind
    '1'
    """

    kind = "1"


# --------------------------------------------------------------- two-ports


class TwoPort(Element):
    """Base of TF and GY: port 1 is the bond into the element, port 2 out."""

    n_bonds = 2
    default_prefix = ""

    def __init__(self, name, parameter=None):
        super().__init__(name)
        self.parameter = _symbol_or_expr(parameter, name, f"element '{name}' parameter")

    @property
    def ports(self):
        return ("1", "2")

    def expressions(self):
        return {"parameter": self.parameter}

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


class MTF(TF):
    """Modulated transformer (its modulus may use signals).

    Examples
    --------
    >>> MTF("lever", parameter="L*cos(theta)").parameter
    L*cos(theta)
    """

    kind = "MTF"


class GY(TwoPort):
    """Gyrator: ``e1 = r f2`` and ``e2 = r f1``.

    Examples
    --------
    >>> GY("motor", parameter="k_m").parameter
    k_m
    """

    kind = "GY"


class MGY(GY):
    """Modulated gyrator.

    Examples
    --------
    >>> MGY("g", parameter="k*i_f").kind
    'MGY'
    """

    kind = "MGY"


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

    def __init__(self, name, parameter=None, *, law=None):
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

    Examples
    --------
    >>> RField("valve", ports=["a", "b"], laws={"f_a": "g*(e_a - e_b)", "f_b": "g*(e_b - e_a)"}).ports
    ('a', 'b')
    """

    kind = "RField"

    def __init__(self, name, *, ports, laws):
        super().__init__(name)
        self._ports = tuple(_check_name(p, "port") for p in _name_list(ports, "ports", name))
        where = f"element '{name}' law"
        self.laws = {}
        allowed = set()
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

    @property
    def n_bonds(self):
        return len(self._ports)

    @property
    def ports(self):
        return self._ports

    def output_of(self, port):
        """``"effort"`` or ``"flow"``: what the field imposes on *port*."""
        return "effort" if f"e_{port}" in self.laws else "flow"

    def expressions(self):
        return {f"law {k}": v for k, v in self.laws.items()}

    def attributes(self):
        return {"ports": self._ports, "laws": dict(self.laws)}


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

    input_variable = None  # "f" for C, "e" for I
    output_variable = None
    energy_name = None

    def __init__(self, name, *, ports, states, rates, outputs):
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


class _OnePortStorage(Storage):
    """Shared constructor of C and I."""

    def __init__(self, name, parameter=None, *, law=None, state=None, rate=None, output=None):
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
    def __init__(self, name, *, ports, states, rates, outputs):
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
        Se, Sf, MSe, MSf, SeSf, De, Df, Dq, Dp, DeDf, ZeroJunction, OneJunction,
        TF, MTF, GY, MGY, R, RField, C, I, CField, IField,
    )
}


def make_element(kind, name, **attributes):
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
