"""Input-output causal paths, their orders and sets of disjoint paths.

The causal graph of a bond graph in integral causality has one node per
variable (bond efforts and flows, states, signals) and an edge from each
variable to every variable computed from it.  An edge into a state of a
storage element in integral causality is an integration (order +1); an edge
through a storage element in derivative causality is a differentiation
(order -1); every other edge has order 0.  The *order* of an input-output
path is the sum of its edge orders: the number of storage elements in
integral causality on it minus those in derivative causality.

A set of disjoint paths (no variable in common) of least total order is
found with a min-cost flow on the node-split graph (polynomial, no
enumeration of path sets).

Examples
--------
>>> from bondgraph import BondGraph, Se, I, R, OneJunction, Df
>>> bg = BondGraph("m"); bg.add(Se("F"), OneJunction("J"), I("m"), R("b"), Df("v"))
>>> for x in ["F"]: _ = bg.connect(x, "J")
>>> for x in ["m", "b", "v"]: _ = bg.connect("J", x)
>>> cg = CausalGraph(bg)
>>> p = cg.shortest_path("F", "v"); p.order, p.storage
(1, ['m'])
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import networkx as nx
import sympy

from bondgraph.arguments import name_list
from bondgraph.causal_model import CausalModel
from bondgraph.elements import MGY, MR, MTF, Detector, Source, Storage, to_expression
from bondgraph.exceptions import InversionError, ModelError


if TYPE_CHECKING:
    from bondgraph.elements import Element
    from bondgraph.graph import BondGraph

__all__ = ["CausalPath", "CausalGraph", "PathSet"]


class CausalPath:
    """One input-output causal path.

    Attributes
    ----------
    input, output : str
    nodes : list of sympy.Symbol
        The variables along the path.
    order : int
    elements : list of str
        Elements crossed, in order (junctions included).
    storage : list of str
        Storage elements whose states lie on the path.
    """

    def __init__(self, input: str, output: str, nodes: list[sympy.Symbol], order: int,
                 elements: list[str], storage: list[str]) -> None:
        self.input = input
        self.output = output
        self.nodes = nodes
        self.order = order
        self.elements = elements
        self.storage = storage

    def as_dict(self) -> dict[str, Any]:
        return {
            "input": self.input,
            "output": self.output,
            "order": self.order,
            "elements": list(self.elements),
            "storage": list(self.storage),
            "variables": [str(n) for n in self.nodes],
        }

    def __repr__(self):
        return f"<CausalPath {self.input} -> {self.output}: order {self.order} via {', '.join(self.elements)}>"


class PathSet:
    """A set of disjoint input-output paths (possibly incomplete).

    Attributes
    ----------
    paths : list of CausalPath
    complete : bool
        One path for every output.
    total_order : int or None
    bottleneck : list of str
        When incomplete: the variables (and their elements) every path set
        must share (a minimum vertex cut).
    """

    def __init__(self, paths: list[CausalPath], complete: bool, bottleneck: Iterable[str] = (),
                 bottleneck_elements: Iterable[str] = ()) -> None:
        self.paths = paths
        self.complete = complete
        self.total_order = sum(p.order for p in paths) if complete else None
        self.bottleneck = list(bottleneck)
        self.bottleneck_elements = list(bottleneck_elements)

    def pairing(self) -> dict[str, str]:
        """Mapping output -> input of the set."""
        return {p.output: p.input for p in self.paths}


class CausalGraph:
    """The causal graph of a model in integral causality (SCAP preferred).

    Parameters
    ----------
    model : BondGraph or CausalModel
        A graph (its causal model is built by SCAP) or a causal model; the
        graph's dependencies are read from the causal model, never rebuilt.
    expression_outputs : mapping name -> expression, optional
        Outputs that are functions of states and signals rather than
        detectors (the stiffness of the case study); they become nodes fed
        by the variables they use.
    """

    def __init__(self, model: BondGraph | CausalModel, *,
                 expression_outputs: Mapping[str, str | sympy.Expr] | None = None) -> None:
        model = model if isinstance(model, CausalModel) else CausalModel.of(model)
        self.model = model.check_fresh()
        self.bg = model.graph
        self.causality = model.causality
        self.relations = model.relations
        self.owner = model.owner
        self.integrators = model.integrators
        self.bond_of = model.bond_of
        graph = model.dependencies
        params = {sympy.Symbol(p) for p in self.bg.parameters} | {sympy.Symbol("t")}
        self.expression_outputs: dict[str, sympy.Expr] = {}
        if expression_outputs:
            graph = graph.copy()  # the causal model's graph is shared: never edited
        for name, expr in dict(expression_outputs or {}).items():
            expr = to_expression(expr, f"output '{name}'")
            node = sympy.Symbol(name)
            if node in graph:
                raise ModelError(f"output name '{name}' is already a variable of the model")
            unknown = [s for s in expr.free_symbols if s not in graph and s not in params]
            if unknown:
                raise ModelError(
                    f"output '{name}': unknown name(s) {', '.join(sorted(map(str, unknown)))}"
                )
            for sym in expr.free_symbols:
                if sym in graph:
                    graph.add_edge(sym, node, order=0, element=name)
            self.expression_outputs[name] = expr
        self.graph = graph

    # ----------------------------------------------------------- endpoints
    def input_node(self, name: str) -> sympy.Symbol:
        """The node where paths from an input start.

        The input signal when the actuator has one (so that every element it
        drives is reached), else the variable the source imposes.
        """
        element = self._input_element(name)
        signal = self.input_signal(name)
        if signal is not None and signal in self.graph:
            return signal
        if not isinstance(element, Source):
            raise InversionError(f"input '{name}': the signal of {element.kind} '{element.name}' is used by no law")
        (bond,) = self.bg.bonds_of(element.name)
        return bond.effort if element.imposes == "effort" else bond.flow

    def input_signal(self, name: str) -> sympy.Symbol | None:
        """The input signal (a symbol) an input name stands for, or None for a source without one.

        The name of a modulated element or source with one input signal
        stands for that signal, whichever other elements it drives.
        """
        if name in self.bg.elements:
            element = self._checked_actuator(self.bg.element(name), name)
            return sympy.Symbol(element.inputs[0]) if len(element.inputs) == 1 else None
        self.input_elements(name)  # checks the name
        return sympy.Symbol(name)

    @staticmethod
    def _checked_actuator(element, name):
        modulated = (MR, MTF, MGY)
        if isinstance(element, Source):
            return element
        if isinstance(element, modulated) and len(element.inputs) == 1:
            return element
        if isinstance(element, modulated):
            raise InversionError(
                f"input '{name}': {element.kind} '{element.name}' has {len(element.inputs)} input signals "
                f"({', '.join(element.inputs) or 'none'}): name the signal instead"
            )
        raise InversionError(
            f"input '{name}' is a {element.kind}, not a source (Se, Sf, MSe, MSf), a modulated "
            "element (MR, MTF, MGY) or an input signal"
        )

    def input_elements(self, name: str) -> list[Element]:
        """Every actuator an input drives: the elements its signal enters (one for most inputs).

        A signal shared by several elements (a valve pair on one spool, a
        ganged potentiometer) is one input whichever of its names is given:
        the signal's or any element's it modulates.

        Returns
        -------
        list of Element
        """
        if name in self.bg.elements:
            element = self._checked_actuator(self.bg.element(name), name)
            if len(element.inputs) != 1:
                return [element]
            name = element.inputs[0]
        owners = [e for e in self.bg if name in e.inputs]
        if not owners:
            raise InversionError(f"no source or input signal named '{name}'")
        for element in owners:
            if not isinstance(element, (Source, MR, MTF, MGY)):
                raise InversionError(
                    f"input signal '{name}' belongs to {element.kind} '{element.name}', which cannot be inverted for it"
                )
        return owners

    def _input_element(self, name):
        return self.input_elements(name)[0]

    def input_element(self, name: str) -> Element:
        """The actuator element behind an input name (the first, when its signal drives several)."""
        return self._input_element(name)

    def actuator(self, name: str) -> str:
        """What kind of actuator an input is, in words (for reports)."""
        elements = self.input_elements(name)
        signal = self.input_signal(name)
        kinds: dict[str | None, str] = {"Se": "effort source", "Sf": "flow source", "MSe": "modulated effort source",
                 "MSf": "modulated flow source", "MR": "modulated resistor",
                 "MTF": "modulated transformer", "MGY": "modulated gyrator"}
        text = " and ".join(f"{kinds.get(e.kind, e.kind)} {e.kind} '{e.name}'" for e in elements)
        if signal is not None:
            text += f", signal '{signal}'"
        return text

    def output_node(self, name: str) -> sympy.Symbol:
        """The node of an output (detector or expression output)."""
        if name in self.expression_outputs:
            return sympy.Symbol(name)
        if name in self.bg.elements:
            element = self.bg.element(name)
            if not isinstance(element, Detector):
                raise InversionError(
                    f"output '{name}' is a {element.kind}, not a detector (De, Df, Dq, Dp) "
                    "nor an expression output"
                )
            return sympy.Symbol(name)
        raise InversionError(f"no detector or expression output named '{name}'")

    # --------------------------------------------------------------- paths
    def _path_from_nodes(self, inp, out, nodes):
        order = 0
        elements = []
        storage = []
        for a, b in zip(nodes, nodes[1:]):
            data = self.graph.edges[a, b]
            order += data["order"]
            el = data["element"]
            if not elements or elements[-1] != el:
                elements.append(el)
            if b in self.integrators and data["order"] > 0:
                owner = self.integrators[b]
                element = self.bg.elements.get(owner)
                if isinstance(element, Storage) and owner not in storage:
                    storage.append(owner)
        for a, b in zip(nodes, nodes[1:]):
            if self.graph.edges[a, b]["order"] < 0 and self.graph.edges[a, b]["element"] not in storage:
                storage.append(self.graph.edges[a, b]["element"])
        return CausalPath(inp, out, list(nodes), order, elements, storage)

    def shortest_path(self, inp: str, out: str) -> CausalPath | None:
        """The path of least order from input *inp* to output *out*, or None."""
        s = self.input_node(inp)
        g = self.output_node(out)
        try:
            nodes = nx.bellman_ford_path(self.graph, s, g, weight="order")
        except nx.NetworkXNoPath:
            return None
        except nx.NetworkXUnbounded:
            nodes = nx.shortest_path(self.graph, s, g)
        return self._path_from_nodes(inp, out, nodes)

    def all_pairs(self, inputs: Sequence[str], outputs: Sequence[str],
                  ) -> dict[tuple[str, str], CausalPath | None]:
        """Least-order path for every (input, output) pair (None where no path)."""
        inputs, outputs = name_list(inputs, "inputs", "all_pairs"), name_list(outputs, "outputs", "all_pairs")
        return {(i, o): self.shortest_path(i, o) for i in inputs for o in outputs}

    def disjoint_paths(self, inputs: Sequence[str], outputs: Sequence[str], *,
                       avoid_bonds: Iterable[str] = ()) -> PathSet:
        """A set of disjoint paths of least total order (min-cost flow).

        Parameters
        ----------
        inputs, outputs : list of str
        avoid_bonds : iterable of str, optional
            Bonds whose variables the paths must not go through (used to
            look for another assignment when one closes a singular loop).

        Returns
        -------
        PathSet
        """
        inputs = name_list(inputs, "inputs", "disjoint_paths")
        outputs = name_list(outputs, "outputs", "disjoint_paths")
        g = self.graph
        avoid_bonds = set(avoid_bonds)
        if avoid_bonds:
            g = nx.restricted_view(g, [v for v, b in self.bond_of.items() if b in avoid_bonds and v in g], [])
        if len(inputs) == 1 and len(outputs) == 1:
            # one path: the least-order path itself (Bellman-Ford, linear in the graph for
            # chains), unless a cycle of negative order makes walks unbounded (then the flow)
            try:
                nodes = nx.bellman_ford_path(g, self.input_node(inputs[0]), self.output_node(outputs[0]),
                                             weight="order")
            except nx.NetworkXNoPath:
                nodes = None
            except nx.NetworkXUnbounded:
                nodes = False
            if nodes is not False:
                paths = [self._path_from_nodes(inputs[0], outputs[0], nodes)] if nodes else []
                if paths:
                    return PathSet(paths, True)
        flow = nx.DiGraph()
        src, snk = ("__S",), ("__T",)
        for v in g.nodes:
            flow.add_edge(("in", v), ("out", v), capacity=1, weight=0)
        for a, b, d in g.edges(data=True):
            flow.add_edge(("out", a), ("in", b), capacity=1, weight=int(d["order"]))
        in_nodes: dict[sympy.Symbol, str] = {}
        for i in inputs:
            node = self.input_node(i)
            if node in in_nodes:
                raise InversionError(f"inputs '{in_nodes[node]}' and '{i}' are the same signal '{node}'")
            in_nodes[node] = i
        out_nodes = {self.output_node(o): o for o in outputs}
        for v in in_nodes:
            flow.add_edge(src, ("in", v), capacity=1, weight=0)
        for v in out_nodes:
            flow.add_edge(("out", v), snk, capacity=1, weight=0)
        # the outputs of one path must not be crossed by another: already
        # ensured by the unit capacity of every variable node
        flow_dict = nx.max_flow_min_cost(flow, src, snk)
        value = sum(flow_dict[src].values())
        paths = []
        for v, inp in in_nodes.items():
            if flow_dict[src].get(("in", v), 0) < 1:
                continue
            nodes = [v]
            cur = v
            while cur not in out_nodes or flow_dict[("out", cur)].get(snk, 0) < 1:
                nxt = [k for k, f in flow_dict[("out", cur)].items() if f > 0 and k != snk]
                if not nxt:
                    break
                cur = nxt[0][1]
                nodes.append(cur)
            paths.append(self._path_from_nodes(inp, out_nodes[cur], nodes))
        complete = value == len(outputs)
        bottleneck, b_elements = [], []
        if not complete:
            residual = nx.DiGraph()
            for a, nbrs in flow_dict.items():
                for b, f in nbrs.items():
                    cap = flow.edges[a, b]["capacity"]
                    if f < cap:
                        residual.add_edge(a, b)
                    if f > 0:
                        residual.add_edge(b, a)
            reach = nx.descendants(residual, src) | {src} if src in residual else {src}
            for v in g.nodes:
                if ("in", v) in reach and ("out", v) not in reach:
                    bottleneck.append(str(v))
                    owner = self.owner.get(v, str(v))
                    if owner not in b_elements:
                        b_elements.append(owner)
        paths.sort(key=lambda p: list(outputs).index(p.output))
        return PathSet(paths, complete, bottleneck, b_elements)

    def state_count(self) -> int:
        """Number of independent states (integral storage and integrated detectors)."""
        return len(self.causality.states)
