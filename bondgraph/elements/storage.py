"""Storage elements: capacitors and inertias, one-ports and fields (C, I, CField, IField).

A storage element receives its *input variable* on every port (the flow for
a C, the effort for an I) and, in integral causality, integrates the rates
of its states and returns its *output variable* (the effort for a C, the flow
for an I); in derivative causality its laws are solved the other way.  Power
flows in (``power_in = True``).  The linear one-port laws, one parameter
each, are written on the energy variables ``q`` and ``p``:

==========  ==========================================
C           ``e = q / c``  (``dq/dt = f``)
I           ``f = p / i``  (``dp/dt = e``)
==========  ==========================================

A one-port may also take a nonlinear law of its energy variable
(``law="e = ..."``) or a rate form with a state of the user's choosing
(``state``, ``rate``, ``output``).  A field (:class:`CField`, :class:`IField`)
has named ports (local names ``e_<port>``, ``f_<port>``), states named by
the user (global symbols as written), a rate law for each state and an
output law for each port.  The global state of a one-port in energy form is
named after the element (``q`` of ``C1`` is ``q_C1``).

Examples
--------
>>> C("C1", parameter="c1").outputs, I("M").rates
({'': q/c1}, {'p': e})
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import sympy

from ..exceptions import ModelError
from .base import (
    Element,
    ExpressionLike,
    LawLike,
    _check_name,
    _law_pair,
    _name_list,
    _symbol_or_expr,
    local_symbols,
    to_expression,
)

__all__ = ["Storage", "C", "I", "CField", "IField"]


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
