"""Resistors: the elements that dissipate power (R, MR, RField).

:class:`R` is a one-port with the linear law ``e = r f`` (power in) or a
nonlinear law written ``"e = ..."`` (an expression of ``f``) or
``"f = ..."`` (of ``e``); either form serves in either causality when it
can be solved for the other variable (the relation then says on which branch
the solution holds).  :class:`MR`, the modulated resistor, has a law that
uses signals declared in ``inputs`` (a valve opening, a commanded friction).
:class:`RField` is a multiport resistor whose laws, one per port, fix its
causality; the local names of port ``a`` are ``e_a`` and ``f_a``.

Examples
--------
>>> R("R1").law, R("orifice", law="f = a*sqrt(e)").law
(('e', R1*f), ('f', a*sqrt(e)))
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import sympy

from ..exceptions import ModelError
from .base import (
    Element,
    ExpressionLike,
    LawLike,
    _check_name,
    _law_pair,
    _Modulated,
    _name_list,
    _symbol_or_expr,
    local_symbols,
)

__all__ = ["R", "MR", "RField"]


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
