"""Detectors: the elements that measure an effort or a flow and carry no power.

A detector produces a signal named after itself and imposes a zero
conjugate on its bond (power in, ``power_in = True``): :class:`De` measures
the effort, :class:`Df` the flow; :class:`Dp` and :class:`Dq` their
integrals (a momentum, a displacement), which are states of the model.

The inversion uses two more: :class:`DeDf`, the bicausal detector that stands
where an input source was (it receives both effort and flow, and the
source's law inverted gives the input signal), and :class:`SignalDetector`,
a modulated element (MR, MTF, MGY) whose input signal is the unknown to
determine.

Examples
--------
>>> De("P_N").signals, Dq("y").states
(('P_N',), ('y',))
"""

from __future__ import annotations

import sympy

from ..exceptions import ModelError
from .base import Element

__all__ = ["Detector", "De", "Df", "Dq", "Dp", "DeDf", "SignalDetector"]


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
    >>> from bondgraph.elements import MSf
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
    >>> from bondgraph.elements import MR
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
