"""The bicausal bond graph of an inversion problem (MSCAPI).

Inputs (sources) become DeDf double detectors, outputs (detectors) become
SeSf double sources that impose the desired output and a zero conjugate;
bicausality is propagated from each SeSf to its DeDf along the chosen
disjoint input-output paths, and the rest of the graph is completed by the
standard SCAP with storage elements preferring integral causality.

Examples
--------
>>> from bondgraph import BondGraph, Se, I, R, OneJunction, Df
>>> from inversion.paths import CausalGraph
>>> bg = BondGraph("m"); bg.add(Se("F"), OneJunction("J"), I("m"), R("b"), Df("v"))
>>> _ = bg.connect("F", "J")
>>> for x in ["m", "b", "v"]: _ = bg.connect("J", x)
>>> cg = CausalGraph(bg)
>>> bi = bicausal_assignment(cg, cg.disjoint_paths(["F"], ["v"]))
>>> bi.causality.derivative, bi.causality.states
(['m'], [])
"""

import sympy

from bondgraph.causality import assign_causality
from bondgraph.elements import DeDf, Detector, RField, SeSf, SignalDetector, Source, t
from bondgraph.exceptions import CausalConflict, NotInvertibleError

__all__ = ["BicausalModel", "output_function", "bicausal_assignment"]


def output_function(name):
    """The desired trajectory of output *name* as a sympy function of ``t``.

    Examples
    --------
    >>> output_function("y")
    y(t)
    """
    return sympy.Function(name)(t)


class BicausalModel:
    """A bicausal graph and its assignment.

    Attributes
    ----------
    graph : BondGraph
        Copy of the model with DeDf and SeSf in place of inputs and outputs.
    causality : CausalAssignment
    pairing : dict output -> input
    bicausal_bonds : dict bond -> (effort_to, flow_to)
        The strokes propagated along the paths.
    """

    def __init__(self, graph, causality, pairing, bicausal_bonds, sources):
        self.graph = graph
        self.causality = causality
        self.pairing = pairing
        self.bicausal_bonds = bicausal_bonds
        self.sources = sources


def _sesf_for(detector):
    # the double source keeps the detector's sign convention (power in), so
    # a detector whose bond points away from it imposes -f on the bond
    y = output_function(detector.name)
    value = sympy.diff(y, t) if detector.integrated else y
    if detector.detects == "effort":
        return SeSf(detector.name, effort=value, flow=0, signal=y, power_in=True)
    return SeSf(detector.name, effort=0, flow=value, signal=y, power_in=True)


def _free_fields_on_paths(bg, bicausal):
    """Let the paths set the strokes of the R fields they cross (their laws are then solved together)."""
    crossed = {}
    for bond in bicausal:
        b = bg.bond(bond)
        for end in (b.tail, b.head):
            if isinstance(bg.element(end), RField):
                crossed.setdefault(end, []).append(b.port_at(end))
    for name, ports in crossed.items():
        field = bg.element(name)
        bg.replace(name, field.replace(bicausal_ports=tuple(sorted(set(ports) | set(field.bicausal_ports)))))


def bicausal_assignment(causal_graph, path_set):
    """Build the bicausal graph along *path_set* and complete it by MSCAPI.

    Parameters
    ----------
    causal_graph : CausalGraph
        The model's causal graph in integral causality.
    path_set : PathSet
        A complete set of disjoint paths whose outputs are detectors.

    Returns
    -------
    BicausalModel

    Raises
    ------
    NotInvertibleError
        If the path set is incomplete, or the bicausal assignment meets a
        conflict (the problem is ill-posed).
    """
    if not path_set.complete:
        raise NotInvertibleError(
            "no complete set of disjoint input-output paths"
            + (f": all paths share {', '.join(path_set.bottleneck_elements)}" if path_set.bottleneck_elements else "")
        )
    bg = causal_graph.bg.copy()
    sources = {}
    for path in path_set.paths:
        element = causal_graph.input_element(path.input)
        sources[path.input] = element
        if isinstance(element, Source):
            bg.replace(element.name, DeDf(element.name, original=element))
        else:  # a modulated element: its signal becomes the unknown
            signal = causal_graph.input_signal(path.input).name
            bg.replace(element.name, SignalDetector(element.name, original=element, signal=signal))
        det = bg.element(path.output) if path.output in bg.elements else None
        if not isinstance(det, Detector):
            raise NotInvertibleError(
                f"output '{path.output}' is not a detector: the bicausal graph needs a power-variable "
                "output (impose a detector and change outputs afterwards with InverseModel.with_output)"
            )
        bg.replace(det.name, _sesf_for(det))
    bicausal = {}
    for path in path_set.paths:
        seen = {}
        for node in path.nodes:
            bond = causal_graph.bond_of.get(node)
            if bond is not None:
                seen.setdefault(bond, []).append(node)
        for bond, nodes in seen.items():
            if len(nodes) > 1:
                continue  # the path enters and leaves a one-port here: not bicausal
            owner = causal_graph.owner[nodes[0]]
            if owner not in bg.elements:
                continue
            bicausal[bond] = (owner, owner)
    # bonds at SeSf and DeDf are bicausal by nature, oriented by the elements
    for bond in list(bicausal):
        b = bg.bond(bond)
        for end in (b.tail, b.head):
            if isinstance(bg.element(end), (SeSf, DeDf)):
                other = b.other(end)
                bicausal[bond] = (end, end) if isinstance(bg.element(end), DeDf) else (other, other)
    _free_fields_on_paths(bg, bicausal)
    try:
        ca = assign_causality(bg, bicausal=bicausal, validate=False)
    except CausalConflict as exc:
        raise NotInvertibleError(f"the bicausal assignment is ill-posed: {exc}") from None
    pairing = {p.output: p.input for p in path_set.paths}
    return BicausalModel(bg, ca, pairing, bicausal, sources)
