"""Two-ports: transformers and gyrators, which pass power on without storing it.

Ports are numbered: port 1 takes power in, port 2 gives it out (by default
the bond pointing into the element is port 1; ``BondGraph.connect(...,
head_port="2")`` puts a bond pointing in on port 2, and its flow is then
sign-corrected).  The local names are ``e1, f1, e2, f2``, and the linear
laws with one modulus each are:

==========  ==========================================
TF          ``e1 = m e2``, ``f2 = m f1``
GY          ``e1 = r f2``, ``e2 = r f1``
==========  ==========================================

:class:`MTF` and :class:`MGY` are the modulated forms: their modulus may use
signals declared in ``inputs`` (a lever ratio, a field current).

Examples
--------
>>> TF("piston", parameter="S_P").parameter, GY("motor").parameter
(S_P, motor)
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy

from .base import Element, ExpressionLike, _Modulated, _symbol_or_expr

__all__ = ["TwoPort", "TF", "MTF", "GY", "MGY"]


class TwoPort(Element):
    """Base of TF and GY: port 1 takes power in, port 2 gives it out.

    A bond drawn against its port's convention has its flow sign-corrected
    (``BondGraph.connect(..., head_port="2")`` puts a bond pointing in on port 2).
    """

    n_bonds = 2
    default_prefix = ""
    _numbered_ports = True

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
