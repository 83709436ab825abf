"""Structural analysis of an inversion problem: the report object.

:func:`analyze` gathers, for chosen inputs and outputs: the least-order
causal path of every input-output pair, a set of disjoint paths of least
total order, the verdict on structural invertibility and flatness, the zero
dynamics, the relative degrees by Lie derivatives (an independent check),
the alternative pairings, and the inverse model when it can be derived.

Examples
--------
>>> from bondgraph import BondGraph, Se, I, R, C, OneJunction, Df
>>> bg = BondGraph("msd"); bg.add(Se("F"), OneJunction("J"), I("m"), R("b"), C("k"), Df("v"))
>>> _ = bg.connect("F", "J")
>>> for x in ["m", "b", "k", "v"]: _ = bg.connect("J", x)
>>> rep = analyze(bg, inputs=["F"], outputs=["v"])
>>> rep.invertible, rep.total_order, rep.zero_dynamics_dimension
(True, 1, 1)
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import networkx as nx
import sympy

from bondgraph.arguments import name_list, name_mapping
from bondgraph.causal_model import CausalModel
from bondgraph.derivation import refuses_deep_nesting
from bondgraph.equations import state_equations
from bondgraph.exceptions import BondGraphError, InversionError, NotInvertibleError

from .flatness import lie_analysis
from .inverse import condition_text, differentiability
from .notation import IntermediateNames, format_expression, where_lines
from .paths import CausalGraph

if TYPE_CHECKING:
    from bondgraph.graph import BondGraph

    from .flatness import LieAnalysis
    from .inverse import InverseModel
    from .operating_point import OperatingPoint
    from .paths import CausalPath, PathSet

__all__ = ["StructuralReport", "analyze"]


class StructuralReport:
    """Result of :func:`analyze` (printable; :meth:`as_dict` for JSON).

    Attributes
    ----------
    n_states : int
    inputs, outputs : list of str
    pair_paths : dict (input, output) -> CausalPath or None
    path_set : PathSet
    invertible : bool
    total_order : int or None
        Of :attr:`path_set`: the paths the inverse model uses when it was
        derived (when the least-order paths close a singular algebraic loop,
        :func:`inversion.bicausal.regular_assignment` takes others), the
        least-order paths otherwise.
    least_total_order : int or None
        The least total order of a complete set of disjoint paths.
    flat : bool
    zero_dynamics_dimension : int or None
    zero_dynamics_storage : list of str
        Storage elements carrying the zero dynamics.
    orders : dict str -> int
        How many times each output must be differentiable: what the inverse
        model really needs (its inputs, states and zero dynamics) when it
        was derived, the path orders otherwise.
    known_inputs : list of str
        The signals of the model that are not inverted (loads,
        disturbances): their trajectories are given to the inverse.
    pairings : list of dict
        Every one-to-one pairing of inputs with outputs, with whether a
        disjoint path set realises it and its total order.
    lie : LieAnalysis or None
    inverse : InverseModel or None
    reason : str
        Why the problem is not invertible (empty otherwise).
    notes : list of str
    units : dict str -> str
        The unit of each parameter, state, input, output and known input of
        the model that has one (``M = {value = 2.3, unit = "kg"}``, ``[units]``).
    """

    model: str
    n_states: int
    states: list[str]
    inputs: list[str]
    outputs: list[str]
    actuators: dict[str, str]
    pair_paths: dict[tuple[str, str], CausalPath | None]
    path_set: PathSet
    invertible: bool
    total_order: int | None
    least_total_order: int | None
    flat: bool
    zero_dynamics_dimension: int | None
    zero_dynamics_storage: list[str]
    orders: dict[str, int]
    known_inputs: list[str]
    pairings: list[dict[str, Any]]
    lie: LieAnalysis | None
    inverse: InverseModel | None
    operating_point: OperatingPoint | None
    other_operating_points: list[OperatingPoint]
    reason: str
    notes: list[str]
    units: dict[str, str]

    def __init__(self, **fields: Any) -> None:
        self.units = {}
        self.__dict__.update(fields)

    def _named(self, name: str) -> str:
        """*name* with its unit, ``M [kg]``, or *name* alone."""
        unit = self.units.get(name)
        return f"{name} [{unit}]" if unit else name

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary.

        The expressions are sympy-parsable strings; ``intermediates`` lists
        the named intermediate values they refer to, as
        :meth:`InverseModel.as_dict <inversion.inverse.InverseModel.as_dict>`
        does (empty for ordinary models).
        """
        named = self.inverse.intermediate_names() if self.inverse is not None else IntermediateNames([])
        inverse_model = self.inverse.as_dict() if self.inverse is not None else None

        def text(e):
            return sympy.sstr(named.show(e))

        d = {
            "model": self.model,
            "n_states": self.n_states,
            "states": self.states,
            "inputs": self.inputs,
            "outputs": self.outputs,
            "paths": [p.as_dict() for p in self.path_set.paths] if self.invertible else [],
            "pair_paths": [
                {"input": i, "output": o, "order": p.order if p else None,
                 "elements": p.elements if p else []}
                for (i, o), p in self.pair_paths.items()
            ],
            "total_order": self.total_order,
            "least_total_order": getattr(self, "least_total_order", self.total_order),
            "invertible": self.invertible,
            "flat": self.flat,
            "zero_dynamics_dimension": self.zero_dynamics_dimension,
            "zero_dynamics_storage": self.zero_dynamics_storage,
            "pairings": self.pairings,
            "reason": self.reason,
            "lie": self.lie.as_dict() if self.lie is not None else None,
            "inverse": {k: text(v) for k, v in self.inverse.inputs.items()} if self.inverse else None,
            "inverse_model": inverse_model,
            "zero_dynamics": ({str(z): text(r) for z, r in self.inverse.zero_dynamics.items()}
                              if self.inverse else None),
            "actuators": dict(self.actuators),
            "conditions": ({k: condition_text(named.show(v)) for k, v in self.inverse.conditions.items()}
                           if self.inverse else {}),
            "orders": dict(self.orders),
            "known_inputs": {name: {**entry, "unit": self.units[name]} if name in self.units else entry
                             for name, entry in self.known_inputs_description().items()},
            "notes": self.notes,
            "units": dict(self.units),
            # the named intermediate values "inverse", "zero_dynamics" and "conditions" refer to
            # (those of "inverse_model"), [name, definition] in causal order
            "intermediates": inverse_model["intermediates"] if inverse_model else [],
        }
        point = getattr(self, "operating_point", None)
        d["operating_point"] = point.as_dict() if point is not None else None
        d["other_operating_points"] = [p.as_dict() for p in getattr(self, "other_operating_points", [])]
        d["feedforward"] = self.feedforward
        return d

    @property
    def feedforward(self) -> str:
        """What the inverse is good for, one line (see :func:`inversion.zero_dynamics.feedforward_verdict`)."""
        from .zero_dynamics import feedforward_verdict

        if not self.invertible:
            return "usable as a feedforward: no (not invertible)"
        point = getattr(self, "operating_point", None)
        return feedforward_verdict(self.flat, point.verdict if point is not None else None)

    def known_inputs_description(self) -> dict[str, dict[str, Any]]:
        """Each known input (a signal of the model not inverted) and the derivatives of it needed.

        From the inverse model when it was derived
        (:meth:`InverseModel.known_inputs_description`: ``order``,
        ``derivatives``, ``arguments``); otherwise the known inputs with
        ``order`` None (not known without the inverse).
        """
        if self.inverse is not None:
            return self.inverse.known_inputs_description()
        return {name: {"order": None, "derivatives": None, "arguments": None} for name in self.known_inputs}

    def to_json(self, **kwargs: Any) -> str:
        return json.dumps(self.as_dict(), **kwargs)

    def __str__(self):
        named = self._named
        lines = [f"Structural analysis of {self.model!r}",
                 f"  states ({self.n_states}): {', '.join(map(named, self.states))}",
                 f"  inputs: {', '.join(map(named, self.inputs))};  "
                 f"outputs: {', '.join(map(named, self.outputs))}"]
        shown = set(self.states) | set(self.inputs) | set(self.outputs) | set(self.known_inputs)
        parameters = [name for name in self.units if name not in shown]
        if parameters:
            lines.append(f"  parameters: {', '.join(map(named, parameters))}")
        for name, kind in self.actuators.items():
            lines.append(f"    input {name}: {kind}")
        lines.append("  least-order causal paths:")
        for (i, o), p in self.pair_paths.items():
            lines.append(f"    {i} -> {o}: " + (f"order {p.order} via {' - '.join(p.elements)}" if p else "no path"))
        if self.invertible:
            least = getattr(self, "least_total_order", self.total_order)
            lines.append(f"  disjoint paths of least total order ({self.total_order}):" if least == self.total_order
                         else f"  disjoint paths the inverse uses (total order {self.total_order}; the least is "
                              f"{least}):")
            for p in self.path_set.paths:
                lines.append(f"    {p.input} -> {p.output}: order {p.order}")
            lines.append("  structurally invertible: yes")
            if self.flat:
                lines.append(f"  total order {self.total_order} = {self.n_states} states: flat outputs, no zero dynamics")
            else:
                carriers = ", ".join(self.zero_dynamics_storage) or "?"
                lines.append(f"  total order {self.total_order} < {self.n_states} states: "
                             f"zero dynamics of dimension {self.zero_dynamics_dimension} (carried by {carriers})")
            for name, k in zip(self.outputs, [self.orders.get(o) for o in self.outputs]):
                if k is not None:
                    lines.append(f"  {differentiability(name, k)}")
        if self.inverse is not None:
            for name, k in self.inverse.known_input_orders.items():
                lines.append(f"  {differentiability(named(name), k, known=True)} (not inverted: its "
                             "trajectory is given)")
        elif self.known_inputs:
            lines.append(f"  known inputs (not inverted): {', '.join(map(named, self.known_inputs))}")
        if not self.invertible:
            lines.append(f"  structurally invertible: no — {self.reason}")
        if len(self.pairings) > 1:
            lines.append("  pairings:")
            for pr in self.pairings:
                pairs = ", ".join(f"{i}->{o}" for o, i in pr["pairing"].items())
                lines.append(f"    {pairs}: " + (f"valid, total order {pr['total_order']}" if pr["valid"] else "no disjoint paths"))
        if self.lie is not None:
            lines.append(f"  relative degrees (Lie derivatives): {dict(zip(self.outputs, self.lie.relative_degrees))}, "
                         f"decoupling rank {self.lie.decoupling_rank}")
        if self.inverse is not None:
            inverse = self.inverse
            named = inverse.intermediate_names()

            def show(e):
                return format_expression(named.show(e))

            lines.append("  inverse model:")
            for k, v in inverse.inputs.items():
                lines.append(f"    {k} = {show(v)}")
                if k in inverse.conditions:
                    lines.append(f"      (exists where {condition_text(named.show(inverse.conditions[k]), show)})")
            for k, v in inverse.conditions.items():
                if k not in inverse.inputs:
                    lines.append(f"    (the {k} holds where {condition_text(named.show(v), show)})")
            if inverse.zero_dynamics:
                lines.append("  zero dynamics:")
                for z, rate in inverse.zero_dynamics.items():
                    lines.append(f"    d{z}/dt = {show(rate)}")
            lines += where_lines(named, [*inverse.inputs.values(), *inverse.conditions.values(),
                                         *inverse.zero_dynamics.values()])
        for n in self.notes:
            lines.append(f"  note: {n}")
        for point in [p for p in [getattr(self, "operating_point", None)] if p is not None] + list(
                getattr(self, "other_operating_points", [])):
            lines.extend("  " + line for line in str(point).splitlines())
        lines.append(self.feedforward)
        return "\n".join(lines)


    def _repr_html_(self):
        """Notebook display: a summary table, then the full text (see :func:`__str__`)."""
        import html

        rows = [("model", self.model), ("inputs", ", ".join(self.inputs)), ("outputs", ", ".join(self.outputs)),
                ("states", self.n_states), ("structurally invertible", "yes" if self.invertible else "no")]
        if self.invertible:
            rows += [("orders", ", ".join(f"{k}: {v}" for k, v in (self.orders or {}).items())),
                     ("total order", self.total_order), ("flat", "yes" if self.flat else "no"),
                     ("zero dynamics dimension", self.zero_dynamics_dimension)]
        else:
            rows.append(("reason", self.reason))
        body = "".join(f"<tr><th style='text-align:left'>{html.escape(str(k))}</th>"
                       f"<td style='text-align:left'>{html.escape(str(v))}</td></tr>" for k, v in rows)
        return (f"<table>{body}</table><details><summary>full report</summary>"
                f"<pre>{html.escape(str(self))}</pre></details>")

    def _repr_latex_(self):
        """The inverse model's equations in LaTeX (the text report when there is none)."""
        if self.inverse is None:
            return None
        return self.inverse._repr_latex_()


def _path_signature(path_set):
    """What identifies a path set: each path's input, output, order and nodes."""
    return [(p.input, p.output, p.order, [str(n) for n in p.nodes]) for p in path_set.paths]


def _paired_paths(cg, pairing):
    """Disjoint paths realising a given output->input pairing (greedy, both orders)."""
    best = None
    items = list(pairing.items())
    for perm in itertools.permutations(items):
        graph = cg.graph.copy()
        paths = []
        for out, inp in perm:
            s, g = cg.input_node(inp), cg.output_node(out)
            if s not in graph or g not in graph:
                break
            try:
                nodes = nx.bellman_ford_path(graph, s, g, weight="order")
            except (nx.NetworkXNoPath, nx.NodeNotFound):
                break
            path = cg._path_from_nodes(inp, out, nodes)
            paths.append(path)
            graph.remove_nodes_from(nodes)
        else:
            total = sum(p.order for p in paths)
            if best is None or total < best[0]:
                best = (total, paths)
    return best


def _listed_units(bg, cg, listed, inputs):
    """The units of the *listed* names and of the model's parameters, for those that have one.

    An input given by its element's name takes the unit of its input signal.
    """
    units = {}
    for name in listed:
        unit = bg.units.get(name)
        if unit is None and name in inputs and name in bg.graph:
            try:
                signal = cg.input_signal(name)
            except BondGraphError:
                signal = None
            unit = bg.units.get(signal.name) if signal is not None else None
        if unit:
            units[name] = unit
    units.update({name: bg.units[name] for name in bg.parameters if bg.units.get(name)})
    return units


@refuses_deep_nesting("structural analysis")
def analyze(bg: BondGraph, inputs: Sequence[str], outputs: Sequence[str], *,
            expression_outputs: Mapping[str, str | sympy.Expr] | None = None, lie: bool = True,
            derive_inverse: bool = True, at: Mapping[str, float] | None = None,
            start: Mapping[str, float] | None = None) -> StructuralReport:
    """Analyse whether *outputs* can be tracked with *inputs*.

    Parameters
    ----------
    bg : BondGraph
    inputs : list of str
        Sources (element or input-signal names).
    outputs : list of str
        Detectors, or names of *expression_outputs*.
    expression_outputs : mapping name -> expression, optional
        Outputs that are functions of the states (not power variables).
    lie : bool
        Also compute relative degrees by Lie derivatives.
    derive_inverse : bool
        Derive the inverse model when possible (outputs all detectors).
    at : mapping name -> number, optional
        Constant outputs (known inputs, parameter overrides): the report then
        holds the operating point there and its minimum-phase verdict (see
        :mod:`inversion.operating_point`; the first equilibrium in
        ``operating_point``, the others in ``other_operating_points``).
    start : mapping, optional
        A start for the numeric search of the operating point.

    Returns
    -------
    StructuralReport
    """
    from bondgraph.arguments import require_flag, require_graph

    require_graph(bg, "analyze: bg", error=InversionError)
    for flag, value in (("lie", lie), ("derive_inverse", derive_inverse)):
        require_flag(value, f"analyze: {flag}", error=InversionError)
    inputs, outputs = name_list(inputs, "inputs", "analyze"), name_list(outputs, "outputs", "analyze")
    expression_outputs = name_mapping(expression_outputs, "expression_outputs", "analyze") or None
    if at is not None:
        at = name_mapping(at, "at", "analyze")
    if start is not None:
        start = name_mapping(start, "start", "analyze")
    model = CausalModel.of(bg)  # the one forward causality of this analysis
    cg = CausalGraph(model, expression_outputs=expression_outputs)
    actuators = {}
    for name in inputs:
        try:
            actuators[name] = cg.actuator(name)
        except InversionError as exc:
            actuators[name] = f"not an input: {exc}"
    pair_paths = cg.all_pairs(inputs, outputs)
    ps = cg.disjoint_paths(inputs, outputs)
    n = cg.state_count()
    states = list(cg.causality.states)
    notes = []
    invertible = ps.complete and len(inputs) == len(outputs)
    reason = ""
    if not invertible:
        if len(inputs) != len(outputs):
            reason = f"{len(inputs)} inputs for {len(outputs)} outputs"
        else:
            unreached = [o for o in outputs if all(pair_paths[(i, o)] is None for i in inputs)]
            if unreached:
                reason = f"no causal path reaches {', '.join(unreached)}"
            else:
                described = []
                for var in ps.bottleneck:
                    bond = cg.bond_of.get(sympy.Symbol(var))
                    if bond is not None:
                        b = bg.bond(bond)
                        kind = "effort" if var.startswith("e_") else "flow"
                        described.append(f"{var}, the {kind} of bond {bond} {b.tail} -> {b.head}")
                    else:
                        described.append(var)
                reason = (f"at most {len(ps.paths)} disjoint path(s) for {len(outputs)} outputs: every path set "
                          f"shares {', '.join(ps.bottleneck_elements) or 'a variable'}"
                          + (f" (variables {'; '.join(described)})" if described else ""))
    total = ps.total_order if invertible else None
    least_total = total
    zdim = n - total if invertible else None  # type: ignore[operator]  # invertible: a complete path set, an int order
    flat = invertible and zdim == 0
    pairings = []
    if len(inputs) == len(outputs) and len(inputs) <= 4:
        for perm in itertools.permutations(inputs):
            pairing = dict(zip(outputs, perm))
            res = _paired_paths(cg, pairing)
            pairings.append({"pairing": pairing, "valid": res is not None,
                             "total_order": res[0] if res else None,
                             "orders": {p.output: p.order for p in res[1]} if res else None})
    lie_result = None
    orders = {p.output: p.order for p in ps.paths} if invertible else {}
    if lie:
        try:
            eqs = state_equations(model)
            if eqs.explicit and not eqs.input_derivatives:
                hs = []
                for o in outputs:
                    if o in cg.expression_outputs:
                        hs.append(cg.expression_outputs[o])
                    else:
                        hs.append(eqs.outputs[o])
                us = [cg.input_signal(i) for i in inputs]
                if all(u is not None for u in us):
                    lie_result = lie_analysis(eqs.states, eqs.rhs, us, hs)
        except BondGraphError as exc:
            notes.append(f"Lie analysis skipped: {exc}")
    lie_note_at, structurally_invertible = len(notes), invertible
    inverse = None
    carriers = []
    if invertible:
        if all(o not in cg.expression_outputs for o in outputs) and derive_inverse:
            from .inverse import invert

            try:
                # the paths are chosen again by invert: when the least-order ones close a singular
                # loop it takes another set (inversion.bicausal.regular_assignment)
                inverse = invert(bg, inputs, outputs, causal_graph=cg)
                if _path_signature(inverse.path_set) != _path_signature(ps):
                    notes.append("the inverse uses other disjoint paths than the least-order ones (which "
                                 "close a singular algebraic loop): the paths, orders and zero dynamics "
                                 "quoted are those of the inverse")
                    ps = inverse.path_set
                    total = ps.total_order
                    zdim = n - total
                    flat = zdim == 0
                carriers = [name for name in inverse.bicausal.causality.integral]
                carriers += [name for name in inverse.bicausal.causality.derivative
                             if name not in carriers and any(
                                 s in [str(z) for z in inverse.zero_dynamics]
                                 for s in bg.element(name).states)]
                orders = inverse.orders
            except NotInvertibleError as exc:
                # not invertible beyond the structure (a signal cancelling from its relation)
                invertible, flat, total, zdim, orders, reason = False, False, None, None, {}, str(exc)
            except (InversionError, BondGraphError) as exc:
                notes.append(f"inverse model not derived: {exc}")
        if not carriers and zdim:
            on_paths = {str(n) for p in ps.paths for n in p.nodes}
            off = [st for st in states if st not in on_paths]
            owners = {st: e.name for e in bg for st in e.states}
            for st in off:
                if owners.get(st) not in carriers:
                    carriers.append(owners.get(st, st))
            if off:
                notes.append("zero dynamics estimated as the states off the chosen paths: " + ", ".join(off))
    if lie_result is not None and structurally_invertible:
        path_orders = {p.output: p.order for p in ps.paths}
        if lie_result.relative_degrees != [path_orders.get(o) for o in outputs]:
            notes.insert(lie_note_at, "path orders and Lie relative degrees differ: "
                         f"{[path_orders.get(o) for o in outputs]} vs {lie_result.relative_degrees}")
    inverted = set(inputs)
    for name in inputs:
        try:
            signal = cg.input_signal(name)
        except BondGraphError:  # not an input: already said in the actuators
            continue
        if signal is not None:
            inverted.add(signal.name)
    known_inputs = [name for name in bg.input_names() if name not in inverted]
    points = []
    if at is not None and inverse is not None:
        points = inverse.operating_points(at, start=start)
    elif at is not None:
        notes.append("no operating point: the inverse model was not derived")
    units = _listed_units(bg, cg, [*states, *inputs, *outputs, *known_inputs], inputs)
    return StructuralReport(
        known_inputs=known_inputs, units=units,
        operating_point=points[0] if points else None, other_operating_points=points[1:],
        model=bg.name, n_states=n, states=states, inputs=inputs, outputs=outputs,
        pair_paths=pair_paths, path_set=ps, invertible=invertible, total_order=total,
        flat=flat, zero_dynamics_dimension=zdim, zero_dynamics_storage=carriers,
        pairings=pairings, lie=lie_result, inverse=inverse, reason=reason, notes=notes,
        orders=orders, actuators=actuators, least_total_order=least_total if invertible else None,
    )
