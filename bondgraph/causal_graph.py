"""The causal graph: one relation per computed variable, given a causality.

Each element, once its bonds have strokes, says how it computes the
variables it imposes from the variables it receives
(:meth:`bondgraph.elements.base.Element.relations`).  A :class:`Relation` holds
the computed variable (a global symbol: ``e_b3``, ``f_b3``, a state, a
signal), the expression and its kind (algebraic, or the rate of a state).
Derivatives needed by derivative causality appear as ``Dt(expression)``.

The dependency digraph of the relations gives the causal order for the
equations, the zero-order (algebraic) loops, and the causal paths of the
structural analysis.  :class:`bondgraph.causal_model.CausalModel` holds all
of them for one assignment, built once.

Examples
--------
>>> from bondgraph import BondGraph, Se, R, C, OneJunction, assign_causality
>>> bg = BondGraph("rc"); bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
>>> for a, b in [("u", "J"), ("J", "R1"), ("J", "C1")]: _ = bg.connect(a, b)
>>> for rel in relations(assign_causality(bg))[:3]: print(rel)
e_b1 = u
f_b1 = f_b2
f_b3 = f_b2
"""

import networkx as nx

from .exceptions import CausalityError, LawInversionError
from .relations import Dt, Relation, ports_of

__all__ = ["Dt", "Relation", "relations", "element_relations", "dependency_graph", "algebraic_loops"]


def element_relations(ca, element):
    """Relations of one element under the assignment *ca*."""
    ports = ports_of(ca, element.name)
    if not ports:
        return []
    return element.relations(ports)


def relations(ca):
    """All relations of the assignment, element by element.

    Parameters
    ----------
    ca : CausalAssignment

    Returns
    -------
    list of Relation
    """
    out = []
    for element in ca.graph:
        out.extend(element_relations(ca, element))
    return out


def dependency_graph(rels, *, exclude=()):
    """Digraph source -> target for every dependency, edge attributes ``order`` and ``element``.

    Nodes are sympy symbols; targets have the node attribute ``relation``.
    Symbols in *exclude* (parameters, time) get no node.  Where a variable
    is used at several orders, the edge keeps the least.

    Examples
    --------
    >>> import sympy
    >>> x, u = sympy.symbols("x u")
    >>> g = dependency_graph([Relation(x, u - x, "rate", "C1")])
    >>> g.edges[u, x]["order"], g.edges[x, x]["order"]
    (1, 1)
    """
    exclude = set(exclude)
    graph = nx.DiGraph()
    for rel in rels:
        graph.add_node(rel.target, relation=rel)
    for rel in rels:
        for sym, order in rel.dependencies().items():
            if sym in exclude:
                continue
            if graph.has_edge(sym, rel.target):
                order = min(order, graph.edges[sym, rel.target]["order"])
            graph.add_edge(sym, rel.target, order=order, element=rel.element)
    return graph


def algebraic_loops(ca, rels=None):
    """Zero-order causal loops of an assignment.

    Returns
    -------
    list of list of str
        For each loop, the sorted names of the non-junction elements on it
        (the junctions when the loop has no other element).
    """
    try:
        rels = relations(ca) if rels is None else rels
    except (CausalityError, LawInversionError):
        return []
    graph = nx.DiGraph()
    for rel in rels:
        if rel.kind != "alg":
            continue
        for sym, order in rel.dependencies().items():
            if order == 0:
                graph.add_edge(sym, rel.target, element=rel.element)
    loops = []
    elements = ca.graph.elements
    for comp in nx.strongly_connected_components(graph):
        if len(comp) == 1:
            node = next(iter(comp))
            if not graph.has_edge(node, node):
                continue
        sub = graph.subgraph(comp)
        names = {d["element"] for _, _, d in sub.edges(data=True)}
        main = sorted(n for n in names if n in elements and elements[n].kind not in ("0", "1"))
        loops.append(main or sorted(names))
    loops.sort()
    return loops
