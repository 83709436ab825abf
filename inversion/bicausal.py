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

from __future__ import annotations

from typing import TYPE_CHECKING

import sympy

from bondgraph.causality import assign_causality, loop_stroke_flips
from bondgraph.elements import MGY, MR, MTF, DeDf, Detector, RField, SeSf, SignalDetector, Source, t
from bondgraph.exceptions import CausalConflict, InversionError, LawInversionError, NotInvertibleError
from bondgraph.relations import Dt

if TYPE_CHECKING:
    from bondgraph.causality import CausalAssignment
    from bondgraph.elements import Element
    from bondgraph.graph import BondGraph

    from .paths import CausalGraph, PathSet

__all__ = ["BicausalModel", "output_function", "bicausal_assignment", "regular_assignment", "signal_slopes"]


def output_function(name: str) -> sympy.Expr:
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
    sources : dict input name -> Element
        The actuator each path leaves its input by (the element whose law
        is solved for the signal; one of several when a signal is shared).
    signals : dict element name -> sympy.Symbol or None
        The signal each of those actuators determines.
    """

    def __init__(self, graph: BondGraph, causality: CausalAssignment, pairing: dict[str, str],
                 bicausal_bonds: dict[str, tuple[str, str]], sources: dict[str, Element],
                 signals: dict[str, sympy.Symbol | None] | None = None) -> None:
        self.graph = graph
        self.causality = causality
        self.pairing = pairing
        self.bicausal_bonds = bicausal_bonds
        self.sources = sources
        self.signals = dict(signals or {})


def _sesf_for(detector):
    # the double source keeps the detector's sign convention (power in), so
    # a detector whose bond points away from it imposes -f on the bond
    y = output_function(detector.name)
    value = sympy.diff(y, t) if detector.integrated else y
    if detector.detects == "effort":
        return SeSf(detector.name, effort=value, flow=0, signal=y, power_in=True)
    return SeSf(detector.name, effort=0, flow=value, signal=y, power_in=True)


def _actuator_on(causal_graph, path):
    """The element a path leaves its input by, and the input's signal.

    A signal shared by several elements is solved from the law of the one
    the path goes through, whichever name the input was given by; the others
    keep their laws and use the value found.
    """
    signal = causal_graph.input_signal(path.input)
    start = path.nodes[1] if signal is not None and path.nodes[0] == signal and len(path.nodes) > 1 else path.nodes[0]
    element = causal_graph.bg.element(causal_graph.owner[start])
    if not isinstance(element, (Source, MR, MTF, MGY)):
        raise InversionError(
            f"input '{path.input}': its path leaves by {element.kind} '{element.name}', "
            "whose law cannot be solved for the signal"
        )
    return element, signal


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


def bicausal_assignment(causal_graph: CausalGraph, path_set: PathSet, *,
                        fixed: dict[str, str] | None = None) -> BicausalModel:
    """Build the bicausal graph along *path_set* and complete it by MSCAPI.

    Parameters
    ----------
    causal_graph : CausalGraph
        The model's causal graph in integral causality.
    path_set : PathSet
        A complete set of disjoint paths whose outputs are detectors.
    fixed : mapping bond name -> element name, optional
        Ordinary strokes to impose in the completion (the element each
        bond's effort goes to), in place of SCAP's free choices.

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
    sources, signals = {}, {}
    for path in path_set.paths:
        element, signal = _actuator_on(causal_graph, path)
        sources[path.input] = element
        signals[element.name] = signal
        if isinstance(element, Source):
            bg.replace(element.name, DeDf(element.name, original=element,
                                          signal=None if signal is None else signal.name))
        else:  # a modulated element: its signal becomes the unknown
            bg.replace(element.name, SignalDetector(element.name, original=element, signal=signal.name))
        det = bg.element(path.output) if path.output in bg.graph else None
        if not isinstance(det, Detector):
            raise NotInvertibleError(
                f"output '{path.output}' is not a detector: the bicausal graph needs a power-variable "
                "output (impose a detector and change outputs afterwards with InverseModel.with_output)"
            )
        bg.replace(det.name, _sesf_for(det))
    bicausal = {}
    for path in path_set.paths:
        seen: dict[str, list[sympy.Symbol]] = {}
        for node in path.nodes:
            bond = causal_graph.bond_of.get(node)
            if bond is not None:
                seen.setdefault(bond, []).append(node)
        for bond, nodes in seen.items():
            if len(nodes) > 1:
                continue  # the path enters and leaves a one-port here: not bicausal
            owner = causal_graph.owner[nodes[0]]
            if owner not in bg.graph:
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
        ca = assign_causality(bg, bicausal=bicausal, fixed=fixed, validate=False)
    except CausalConflict as exc:
        raise NotInvertibleError(f"the bicausal assignment is ill-posed: {exc}") from None
    pairing = {p.output: p.input for p in path_set.paths}
    return BicausalModel(bg, ca, pairing, bicausal, sources, signals)


#: most alternative path sets tried when an assignment closes a singular loop
_MOST_ALTERNATIVES = 12


def regular_assignment(causal_graph: CausalGraph, inputs, outputs, path_set: PathSet | None = None,
                       *, where: str = "inverse"):
    """A bicausal assignment whose algebraic loops are all regular.

    The least-order paths may close a loop of the junction structure whose
    Jacobian in its variables is singular (a cycle of junctions whose
    strokes all go one way round, so the loop's gain is exactly 1): that
    loop cannot be solved although another assignment may give the
    inverse.  The paths are then drawn again avoiding, in turn, the path
    bonds of the loop (alone, then together, cumulatively), until an
    assignment leaves no loop implicit.  A *path_set* given by the caller is
    kept as it is.

    Parameters
    ----------
    causal_graph : CausalGraph
    inputs, outputs : list of str
    path_set : PathSet, optional
        Use these paths and no others.
    where : str
        Used in error messages.

    Returns
    -------
    tuple (BicausalModel, CausalModel, PathSet)

    Raises
    ------
    NotInvertibleError
        No complete set of paths, an ill-posed assignment, or a singular loop
        that constrains the outputs by themselves (and the known inputs):
        they are not independent.
    InversionError
        Every assignment tried leaves a singular loop that is no verdict on
        invertibility (a limitation of the toolkit).

    Examples
    --------
    >>> from bondgraph import BondGraph, Se, I, R, OneJunction, Df
    >>> from inversion.paths import CausalGraph
    >>> bg = BondGraph("m"); bg.add(Se("F"), OneJunction("J"), I("m"), R("b"), Df("v"))
    >>> _ = bg.connect("F", "J")
    >>> for x in ["m", "b", "v"]: _ = bg.connect("J", x)
    >>> bi, model, ps = regular_assignment(CausalGraph(bg), ["F"], ["v"])
    >>> model.derivation.unresolved, [p.output for p in ps.paths]
    ([], ['v'])
    """
    from bondgraph.causal_model import CausalModel

    first_ps = path_set if path_set is not None else causal_graph.disjoint_paths(inputs, outputs)
    bi = bicausal_assignment(causal_graph, first_ps)
    model = CausalModel(bi.causality)
    if not model.derivation.unresolved or path_set is not None:
        return bi, model, first_ps
    signal_slopes(bi, model)  # a signal that cancels, or a loop through a signal, is its own verdict
    first = (bi, model, first_ps)
    # a candidate: bonds the paths avoid, strokes fixed in the completion
    start: tuple[frozenset, frozenset] = (frozenset(), frozenset())
    tried, queue, found = {start}, [start], {start: first}
    while queue and len(tried) < _MOST_ALTERNATIVES:
        state = queue.pop(0)
        for candidate in _alternatives(state, *found[state]):
            if candidate in tried or len(tried) >= _MOST_ALTERNATIVES:
                continue
            tried.add(candidate)
            avoid, strokes = candidate
            alt_ps = causal_graph.disjoint_paths(inputs, outputs, avoid_bonds=avoid) if avoid else first_ps
            if not alt_ps.complete:
                continue
            try:
                alt_bi = bicausal_assignment(causal_graph, alt_ps, fixed=dict(strokes))
            except (NotInvertibleError, CausalConflict):
                continue
            alt_model = CausalModel(alt_bi.causality)
            if not alt_model.derivation.unresolved:
                return alt_bi, alt_model, alt_ps
            found[candidate] = (alt_bi, alt_model, alt_ps)
            queue.append(candidate)
    _refuse_singular_loop(first[1], where, causal_graph, inputs, outputs)
    return first  # not reached


def _alternatives(state, bi, model, path_set):
    """The assignments to try next from one that leaves a loop implicit.

    Paths that avoid each path bond of the loop (then all of them), and,
    for each free choice of the completion on the loop (a bond of the loop,
    or an R element on one of its junctions) and each storage element in
    integral causality on its junctions (a singular loop of efforts or flows
    is often a constraint among those states: one of them is dependent),
    the other stroke.
    """
    avoid, strokes = state
    loop_bonds = {model.bond_of[eq.lhs] for eq in model.derivation.unresolved if eq.lhs in model.bond_of}
    path_bonds = {model.bond_of[n] for p in path_set.paths for n in p.nodes if n in model.bond_of}
    on_paths = sorted(loop_bonds & path_bonds)
    out = [(avoid | {b}, frozenset()) for b in on_paths]
    if len(on_paths) > 1:
        out.append((avoid | set(on_paths), frozenset()))
    fixed_bonds = {b for b, _ in strokes}
    for bond, effort_to in loop_stroke_flips(bi.causality, loop_bonds):
        if bond in fixed_bonds or bond in bi.bicausal_bonds:
            continue
        out.append((avoid, strokes | {(bond, effort_to)}))
    return out


def _forward_rank_deficient(causal_graph, inputs, outputs, *, seed=15, trials=2):
    """Whether the forward transfer matrix from *inputs* to *outputs* is singular at random points.

    The forward state equations are linearised at a random point (random
    parameter values, states and other inputs), input derivatives taken as
    powers of ``s``, and ``G(s) = C (sI - A)^-1 B(s) + D(s)`` is evaluated at
    random complex ``s``.  None when the forward equations are not explicit.
    """
    import random

    import numpy as np

    from bondgraph.equations import state_equations

    eqs = state_equations(causal_graph.bg)
    if not eqs.explicit or any(o not in eqs.outputs for o in outputs):
        return None
    rng = random.Random(seed)
    by_name = {u.name: u for u in eqs.inputs}
    signals = [by_name.get(str(causal_graph.input_node(name))) for name in inputs]
    if any(u is None for u in signals):
        return None
    states = list(eqs.states)
    rows = list(eqs.rhs) + [eqs.outputs[o] for o in outputs]
    columns, orders = list(states) + list(signals), [0] * len(signals)
    for row in rows:
        for d in row.atoms(sympy.Derivative):
            if d.expr.func.__name__ in by_name and by_name[d.expr.func.__name__] in signals and d not in columns:
                columns.append(d)
                orders.append(d.derivative_count)
    jac = sympy.Matrix(rows).jacobian(columns)
    free = set().union(*(e.free_symbols for e in rows)) | {d for e in rows for d in e.atoms(sympy.Derivative)}
    point = {x: sympy.Rational(rng.randint(5, 20), 10) for x in free if x not in columns}
    point.update({x: sympy.Rational(rng.randint(5, 20), 10) for x in columns})
    try:
        numeric = np.array(jac.xreplace(point).evalf(), dtype=complex)
    except (TypeError, ValueError):
        return None
    n, m = len(states), len(signals)
    A, C = numeric[:n, :n], numeric[n:, :n]
    for _ in range(trials):
        s = complex(rng.uniform(0.3, 1.5), rng.uniform(-1.5, 1.5))
        B = numeric[:n, n:n + m].copy()
        D = numeric[n:, n:n + m].copy()
        for j, (d, k) in enumerate(zip(columns[n + m:], orders)):
            col = signals.index(by_name[d.expr.func.__name__])
            B[:, col] += s**k * numeric[:n, n + m + j]
            D[:, col] += s**k * numeric[n:, n + m + j]
        G = D + (C @ np.linalg.solve(s * np.eye(n) - A, B) if n else 0)
        sv = np.linalg.svd(G, compute_uv=False)
        if sv.min() > 1e-9 * max(1.0, sv.max()):
            return False
    return True


def _refuse_singular_loop(model, where, causal_graph, inputs, outputs):
    """Raise the error an unsolvable loop of *model* calls for: a verdict only when it is one.

    Each loop left implicit is looked at by itself: one singular linear loop
    that constrains the outputs is a verdict whatever the other loops are.
    """
    derivation = model.derivation
    unresolved = list(derivation.unresolved)
    listed = ", ".join(str(eq.lhs) for eq in unresolved)
    limitation = (f"{where}: algebraic loop in {listed} left implicit by every bicausal assignment tried; "
                  "this is a limitation of the toolkit, not a verdict on invertibility")
    groups = [set(g) for g in list(derivation.implicit_loops) + list(derivation.differential)]
    loops = [[eq for eq in unresolved if eq.lhs in group] for group in groups]
    loops = [loop for loop in loops if loop] or [unresolved]
    reasons = [_singular_loop_verdict(loop, model, where, causal_graph, inputs, outputs) for loop in loops]
    raise InversionError(limitation + reasons[0])


def _singular_loop_verdict(loop, model, where, causal_graph, inputs, outputs):
    """NotInvertibleError when the loop constrains the outputs by themselves, else why it is no verdict."""
    variables = [eq.lhs for eq in loop]
    residues = sympy.Matrix([eq.lhs - eq.rhs for eq in loop])
    jacobian = residues.jacobian(variables)
    listed = ", ".join(map(str, variables))
    if any(entry.has(*variables) for entry in jacobian) or any(
            d.has(*variables) for d in residues.atoms(Dt)):
        return " (the loop is not linear in its variables)"
    left_null = jacobian.T.nullspace()
    if not left_null:
        return ""
    signals = set(model.inputs) | {sympy.Symbol(p) for p in model.graph.parameters} | {t}
    for w in left_null:
        constraint = (w.T * residues)[0]
        constraint = sympy.expand(constraint.xreplace({d: 0 for d in constraint.atoms(Dt) if not d.free_symbols}))
        if constraint == 0:
            continue
        varying = {s for s in constraint.free_symbols if s not in signals}
        if not varying:  # only the outputs, known inputs and parameters: a relation among the outputs
            raise NotInvertibleError(
                f"{where}: the outputs are not independent: the algebraic loop in {listed} is singular "
                f"and constrains them, whatever the inputs, by {constraint} = 0"
            )
        if _forward_rank_deficient(causal_graph, inputs, outputs):
            raise NotInvertibleError(
                f"{where}: the outputs are not independent: the algebraic loop in {listed} is singular and "
                f"constrains them by {constraint} = 0, and the forward transfer matrix from "
                f"{', '.join(inputs)} to {', '.join(outputs)} is singular at random points"
            )
        break
    return " (the loop is singular: its Jacobian in its variables vanishes)"


def signal_slopes(bicausal_model, causal_model):
    """The derivative, in each determined signal, of the whole relation it is solved from.

    A signal is solved from the law of the actuator its path leaves by.
    When the variables of that law depend on the signal again (the signal
    drives other elements: two valves on one spool, a ganged potentiometer,
    through an algebraic loop or through the rates of states whose
    derivatives the law needs), the relation is the law with all of that put
    in, the signal kept as an unknown: its derivative in the signal is what
    must not vanish for the inverse to exist, not the slope of one law.

    Parameters
    ----------
    bicausal_model : BicausalModel
    causal_model : CausalModel
        The causal model of its assignment.

    Returns
    -------
    dict signal name -> sympy.Expr
        The slope (in the graph's element order): in terms of the actuator's
        port variables when nothing feeds back, else of the states, outputs
        and their derivatives.

    Raises
    ------
    NotInvertibleError
        The signal cancels from the relation: its slope is identically 0.
    LawInversionError
        An algebraic loop through the signal cannot be solved for it uniquely.
    InversionError
        The relation with the signal kept unknown cannot be derived.

    Examples
    --------
    >>> from bondgraph import BondGraph, Se, I, MR, OneJunction, Df
    >>> from bondgraph.causal_model import CausalModel
    >>> from inversion.paths import CausalGraph
    >>> bg = BondGraph("brakes"); bg.add(Se("F", value="1", inputs=[]), OneJunction("J"), I("m"),
    ...     MR("b1", parameter="r*u", inputs=["u"]), MR("b2", parameter="r*u", inputs=["u"]), Df("v"))
    >>> for x, y in [("F", "J"), ("J", "m"), ("J", "b1"), ("J", "b2"), ("J", "v")]: _ = bg.connect(x, y)
    >>> cg = CausalGraph(bg); bi = bicausal_assignment(cg, cg.disjoint_paths(["u"], ["v"]))
    >>> signal_slopes(bi, CausalModel(bi.causality))     # both brakes: 2 r v, not one brake's r v
    {'u': 2*r*v(t)}
    """
    import networkx as nx
    from bondgraph.relations import ports_of

    from .flatness import is_identically_zero

    derivation = causal_model.derivation
    unresolved = {eq.lhs for eq in derivation.unresolved}
    out = {}
    for element in bicausal_model.graph:
        if not isinstance(element, (DeDf, SignalDetector)) or element.signal is None:
            continue
        u = sympy.Symbol(element.signal)
        residual, _ = element.signal_equation(ports_of(bicausal_model.causality, element.name))
        deps = causal_model.dependencies
        feeds_back = u in deps and bool(nx.descendants(deps, u) & residual.free_symbols)
        laws = [element.name]
        if feeds_back:
            laws += [r.element for r in causal_model.relations
                     if r.target != u and u in r.expr.free_symbols and r.element not in laws]
            slope = _whole_relation_slope(u, residual, causal_model, element.name)
        else:
            slope = sympy.diff(residual, u)
        probe = slope.xreplace({d: sympy.Dummy() for d in slope.atoms(Dt)})
        if is_identically_zero(probe):
            raise NotInvertibleError(
                f"signal '{u}' cancels from the relation it is solved from (the laws of {', '.join(laws)}): "
                f"its coefficient there is identically 0"
            )
        if u in unresolved:
            raise LawInversionError(
                f"signal '{u}': the relation it is solved from (the laws of {', '.join(laws)}) "
                "cannot be solved for it uniquely"
            )
        out[element.signal] = slope
    return out


def _whole_relation_slope(u, residual, causal_model, actuator):
    """d/du of the actuator's law with every variable derived in causal order, *u* kept unknown."""
    from bondgraph.derivation import derive

    rels = [r for r in causal_model.relations if r.target != u]
    inputs = list(causal_model.inputs) + ([u] if u not in causal_model.inputs else [])
    where = f"the relation of signal '{u}' (element '{actuator}')"
    free = derive(rels, inputs=inputs, where=where)
    if free.rates is None or free.unresolved:
        raise InversionError(f"{where} cannot be derived with the signal unknown: " + "; ".join(free.notes))
    whole = free.expand(residual.xreplace(free.values))
    return sympy.diff(whole, u)
