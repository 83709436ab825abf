"""Sources: the elements that impose an effort, a flow or both on their bond.

:class:`Se` imposes an effort, :class:`Sf` a flow; :class:`MSe` and
:class:`MSf` are the modulated forms (their value is a law of signals, e.g.
a servovalve ``q = phi(P) + psi(P) u``).  A source's value may use its own
conjugate variable (``f`` for an effort source, ``e`` for a flow source).
The sign convention of a source is power *out* of the element
(``power_in = False``): the bond pointing away from it carries positive power.
By default a source's value is an external input named after the element.

:class:`SeSf`, the bicausal source, imposes both the effort and the flow of
its bond: an inverse model uses it to impose a desired output (the output
variable set to the desired trajectory, its conjugate to zero).

Examples
--------
>>> Se("u").inputs, Sf("Q", value="q0").value
(('u',), q0)
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy

from .base import Element, ExpressionLike, _check_name, _name_list, _symbol_or_expr, to_expression

__all__ = ["Source", "Se", "Sf", "MSe", "MSf", "SeSf"]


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
