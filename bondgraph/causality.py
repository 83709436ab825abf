"""Causality assignment: SCAP, with bicausal bonds and hand-fixed strokes.

The causality of a bond is stored as two independent strokes: the element
its effort is imposed on (``effort_to``) and the element its flow is imposed
on (``flow_to``).  On an ordinary bond they are the two different ends; on a
bicausal bond (at an SeSf or DeDf, or on an inversion path) both variables
are imposed on the same end.

The procedure (SCAP, Karnopp and Rosenberg) assigns, each step followed by
propagation through junctions, TF and GY:

1. sources, detectors, bicausal elements, R fields and strokes fixed by hand;
2. storage elements, preferring integral causality (derivative causality
   where propagation already forced the stroke);
3. R elements, in their law's natural form where free;
4. any bond still open (a free choice inside the junction structure).

Propagation is driven by per-element counters, so the whole procedure is
linear in the number of bonds.  A choice of steps 2-4 whose both strokes
conflict does not make the model ill-posed by itself: an earlier choice
may have been the wrong one, so the latest choice before it takes its
other stroke (chronological backtracking, bounded), and a conflict is
reported only when no choice avoids it.  A loop of bonds joining 0-junctions
only (1-junctions only) is refused first, naming the loop: the flow (effort)
circulating round it is not determined by any causality.

Examples
--------
>>> from bondgraph import BondGraph, Se, R, C, OneJunction, assign_causality
>>> bg = BondGraph("rc"); bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
>>> for a, b in [("u", "J"), ("J", "R1"), ("J", "C1")]: _ = bg.connect(a, b)
>>> ca = assign_causality(bg)
>>> ca.integral, ca.derivative
(['C1'], [])
>>> ca.effort_to("b3")   # C1 imposes its effort on the junction
'J'
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from .elements import Detector, Junction, R, Storage
from .exceptions import CausalConflict, CausalityError, ModelError
from .freshness import FreshAttribute

if TYPE_CHECKING:
    from .graph import BondGraph

__all__ = ["CausalAssignment", "assign_causality", "loop_stroke_flips"]

_UNKNOWN = -1
_TAIL = 0
_HEAD = 1


class _Conflict(Exception):
    def __init__(self, message, elements, poison=None):
        super().__init__(message)
        self.message = message
        self.elements = elements
        #: the (element, variable) marked as conflicting by this conflict, if any
        self.poison = poison


class _Engine:
    """Constraint propagation on effort and flow strokes."""

    def __init__(self, bg, bicausal_bonds=()):
        self.bg = bg
        self.names = list(bg.graph.nodes)
        self.index = {n: i for i, n in enumerate(self.names)}
        self.elements = [bg.graph.nodes[n]["element"] for n in self.names]
        self.bond_names = list(bg._bonds)
        bonds = [bg._bonds[n] for n in self.bond_names]
        self.bond_index = {n: i for i, n in enumerate(self.bond_names)}
        self.ends = [(self.index[b.tail], self.index[b.head]) for b in bonds]
        nb = len(bonds)
        ne = len(self.names)
        self.e_to = [_UNKNOWN] * nb
        self.f_to = [_UNKNOWN] * nb
        self.bic = [False] * nb
        for name in bicausal_bonds:
            self.bic[self.bond_index[name]] = True
        self.incident = [[] for _ in range(ne)]
        for b, (tl, hd) in enumerate(self.ends):
            self.incident[tl].append(b)
            self.incident[hd].append(b)
        # counters: [e_in, e_out, f_in, f_out]
        self.count = [[0, 0, 0, 0] for _ in range(ne)]
        # the propagation rule of each element comes from the element itself
        self.kind = [el.causal_rule for el in self.elements]
        self.queue = deque()
        self.queued = [False] * ne
        self.poisoned = set()
        self.log = []

    # -- basic operations ------------------------------------------------
    def receiver(self, b, end):
        return self.ends[b][end]

    def end_of(self, b, el):
        return _TAIL if self.ends[b][0] == el else _HEAD

    def set(self, var, b, receiver_el):
        """Impose variable *var* ('e' or 'f') of bond *b* on element *receiver_el*."""
        end = self.end_of(b, receiver_el)
        arr = self.e_to if var == "e" else self.f_to
        cur = arr[b]
        if cur == end:
            return
        if cur != _UNKNOWN:
            tl, hd = self.ends[b]
            raise _Conflict(
                f"bond '{self.bond_names[b]}' ({self.names[tl]} -> {self.names[hd]}): "
                f"its {'effort' if var == 'e' else 'flow'} is imposed from both ends",
                (self.names[tl], self.names[hd]),
            )
        arr[b] = end
        self.log.append((var, b))
        rec = self.ends[b][end]
        oth = self.ends[b][1 - end]
        k = 0 if var == "e" else 2
        self.count[rec][k] += 1
        self.count[oth][k + 1] += 1
        for el in (rec, oth):
            if not self.queued[el] and self.kind[el]:
                self.queued[el] = True
                self.queue.append(el)
        if not self.bic[b]:
            self.set("f" if var == "e" else "e", b, oth)

    def undo_to(self, mark):
        while len(self.log) > mark:
            var, b = self.log.pop()
            arr = self.e_to if var == "e" else self.f_to
            end = arr[b]
            arr[b] = _UNKNOWN
            rec = self.ends[b][end]
            oth = self.ends[b][1 - end]
            k = 0 if var == "e" else 2
            self.count[rec][k] -= 1
            self.count[oth][k + 1] -= 1
        for el in self.queue:
            self.queued[el] = False
        self.queue.clear()

    def receives(self, var, b, el):
        arr = self.e_to if var == "e" else self.f_to
        v = arr[b]
        if v == _UNKNOWN:
            return None
        return self.ends[b][v] == el

    # -- propagation -------------------------------------------------------
    def propagate(self):
        while self.queue:
            el = self.queue.popleft()
            self.queued[el] = False
            kind = self.kind[el]
            if kind == "0":
                self._exactly_one(el, "e", True)
                self._exactly_one(el, "f", False)
            elif kind == "1":
                self._exactly_one(el, "f", True)
                self._exactly_one(el, "e", False)
            elif kind == "TF":
                self._exactly_one(el, "e", True)
                self._exactly_one(el, "f", True)
            elif kind == "GY":
                self._gyrator(el)
            elif kind == "R":
                self._resistor(el)
            elif kind == "field":
                self._field(el)

    def _exactly_one(self, el, var, inward):
        """Exactly one bond of *el* has *var* imposed on el (inward) or by el."""
        bonds = self.incident[el]
        deg = len(bonds)
        k = 0 if var == "e" else 2
        n_in, n_out = self.count[el][k], self.count[el][k + 1]
        special, other = (n_in, n_out) if inward else (n_out, n_in)
        what = "effort" if var == "e" else "flow"
        element = self.elements[el]
        label = f"{'junction' if isinstance(element, Junction) else element.kind} '{self.names[el]}'"
        if special > 1 and (el, var) in self.poisoned:
            special = 1  # conflict already reported: propagate what the first imposer forces
        if special > 1:
            self.poisoned.add((el, var))
            culprits = []
            for b in bonds:
                r = self.receives(var, b, el)
                if r is not None and r == inward:
                    culprits.append(self.names[self.ends[b][0] if self.ends[b][1] == el else self.ends[b][1]])
            verb = "impose" if inward else "receive"
            raise _Conflict(
                f"causal conflict at {label}: {', '.join(sorted(culprits))} all {verb} its {what}"
                f" (only one may)",
                tuple(sorted(culprits)) + (self.names[el],), poison=(el, var),
            )
        if special == 1 and special + other < deg:
            for b in bonds:
                if (self.e_to if var == "e" else self.f_to)[b] == _UNKNOWN:
                    target = el if not inward else self.ends[b][1 - self.end_of(b, el)]
                    self.set(var, b, target)
        elif special == 0 and other == deg - 1:
            for b in bonds:
                if (self.e_to if var == "e" else self.f_to)[b] == _UNKNOWN:
                    target = el if inward else self.ends[b][1 - self.end_of(b, el)]
                    self.set(var, b, target)
        elif special == 0 and other == deg:
            neighbours = sorted(self.names[self.ends[b][1 - self.end_of(b, el)]] for b in bonds)
            verb = "imposes" if inward else "receives"
            raise _Conflict(
                f"causal conflict at {label}: no bond {verb} its {what} "
                f"(neighbours: {', '.join(neighbours)})",
                tuple(neighbours) + (self.names[el],),
            )

    def _gyrator(self, el):
        # e2 = r f1 and e1 = r f2: a port's flow is received exactly when the
        # other port's effort is imposed by the gyrator
        b1, b2 = self._two_port_bonds(el)
        for ba, va, bb, vb in ((b1, "f", b2, "e"), (b2, "e", b1, "f"),
                               (b2, "f", b1, "e"), (b1, "e", b2, "f")):
            r = self.receives(va, ba, el)
            if r is not None:
                target = self.ends[bb][1 - self.end_of(bb, el)] if r else el
                self.set(vb, bb, target)

    def _two_port_bonds(self, el):
        name = self.names[el]
        by_port = {self.bg._bonds[self.bond_names[b]].port_at(name): b for b in self.incident[el]}
        return by_port["1"], by_port["2"]

    def _resistor(self, el):
        b = self.incident[el][0]
        if not self.bic[b]:
            return
        for va, vb in (("e", "f"), ("f", "e")):
            r = self.receives(va, b, el)
            if r is not None:
                self.set(vb, b, self.ends[b][1 - self.end_of(b, el)] if r else el)

    def _field(self, el):
        element = self.elements[el]
        out_var = "e" if element.input_variable == "f" else "f"
        bonds = self.incident[el]
        n_derivative = sum(1 for b in bonds if self.receives(out_var, b, el))
        if n_derivative >= len(element.local_states):
            for b in bonds:
                if (self.e_to if out_var == "e" else self.f_to)[b] == _UNKNOWN:
                    self.set(out_var, b, self.ends[b][1 - self.end_of(b, el)])

    # -- guarded steps -----------------------------------------------------
    def attempt(self, assignments, *, keep_poison=False):
        """Apply assignments [(var, bond, receiver)] and propagate; undo on conflict.

        The conflict is undone with its strokes, so the variable it was at is
        not left marked as conflicting (a later conflict there is a new one),
        unless *keep_poison* (the greedy pass of ``on_conflict="report"``,
        which goes on past conflicts).
        """
        mark = len(self.log)
        poisoned = len(self.poisoned)
        try:
            for var, b, receiver in assignments:
                self.set(var, b, receiver)
            self.propagate()
        except _Conflict as exc:
            self.undo_to(mark)
            if not keep_poison and len(self.poisoned) != poisoned:
                self.poisoned.discard(exc.poison)
            return exc
        return None


#: most strokes tried by the backtracking of SCAP's free choices beyond the first pass
_MOST_TRIALS = 2_000


def _same_kind_junction_cycle(bg):
    """A loop of bonds joining 0-junctions only (or 1-junctions only), if any: ``(kind, junctions, bonds)``.

    Such a loop shares one effort (one flow) and leaves the flow (effort)
    circulating round it free: no causal assignment is both complete and
    regular.  Found by union-find over those bonds, linear in the bonds.
    """
    parent: dict[str, str] = {}

    def root(name):
        while parent.setdefault(name, name) != name:
            parent[name] = parent[parent[name]]
            name = parent[name]
        return name

    tree: dict[str, list[tuple[str, str]]] = {}
    for bond in bg._bonds.values():
        tail, head = bg.element(bond.tail), bg.element(bond.head)
        if not (isinstance(tail, Junction) and isinstance(head, Junction) and tail.kind == head.kind):
            continue
        a, b = root(bond.tail), root(bond.head)
        if a != b:
            parent[a] = b
            tree.setdefault(bond.tail, []).append((bond.head, bond.name))
            tree.setdefault(bond.head, []).append((bond.tail, bond.name))
            continue
        # the path between the bond's ends in the spanning forest closes the loop
        back = {bond.tail: None}
        queue = deque([bond.tail])
        while queue:
            node = queue.popleft()
            for nxt, via in tree.get(node, ()):
                if nxt not in back:
                    back[nxt] = (node, via)
                    queue.append(nxt)
        junctions, bonds, node = [bond.head], [bond.name], bond.head
        while back[node] is not None:
            node, via = back[node]
            junctions.append(node)
            bonds.append(via)
        return tail.kind, junctions, bonds
    return None


def _choice_points(eng):
    """SCAP's choices in order: storage bonds, R elements, then every bond (effort, flow)."""
    points = []
    for i, element in enumerate(eng.elements):
        if isinstance(element, Storage):
            points.extend(("storage", i, b) for b in eng.incident[i])
    for i, element in enumerate(eng.elements):
        if isinstance(element, R):
            points.append(("R", i, eng.incident[i][0]))
    for b in range(len(eng.bond_names)):
        points.append(("e", None, b))
        points.append(("f", None, b))
    return points


def _options(eng, point):
    """``(free choice name or None, what is assigned, [preferred strokes, other strokes])``, None if decided."""
    kind, i, b = point

    def other(el):
        return eng.ends[b][1 - eng.end_of(b, el)]

    if kind == "storage":
        element = eng.elements[i]
        in_var = element.input_variable
        out_var = "e" if in_var == "f" else "f"
        if (eng.e_to if in_var == "e" else eng.f_to)[b] != _UNKNOWN:
            return None
        first = [(in_var, b, i)] + ([(out_var, b, other(i))] if eng.bic[b] else [])
        second = [(out_var, b, i)] + ([(in_var, b, other(i))] if eng.bic[b] else [])
        return None, f"{element.kind} '{element.name}'", [first, second]
    if kind == "R":
        element = eng.elements[i]
        if eng.e_to[b] != _UNKNOWN and eng.f_to[b] != _UNKNOWN:
            return None
        arg = "f" if element.law[0] == "e" else "e"
        res = "e" if arg == "f" else "f"
        first = [(arg, b, i)] + ([(res, b, other(i))] if eng.bic[b] else [])
        second = [(res, b, i)] + ([(arg, b, other(i))] if eng.bic[b] else [])
        return element.name, f"R '{element.name}'", [first, second]
    if (eng.e_to if kind == "e" else eng.f_to)[b] != _UNKNOWN:
        return None
    tl, hd = eng.ends[b]
    name = eng.bond_names[b]
    ends = (hd, tl) if kind == "e" else (tl, hd)
    return name, f"bond '{name}'", [[(kind, b, ends[0])], [(kind, b, ends[1])]]


def _complete(eng, points, free_choices, *, backtrack, record=None):
    """Make SCAP's choices at *points*, each the preferred stroke unless it conflicts.

    With *backtrack*, a choice whose both strokes conflict sends the search
    back to the latest choice made before it, which takes its other stroke
    (and the choices after it are made again); returns None when every
    point is decided, else ``(first conflict, what was assigned, whether
    every choice was tried)``.  Without, a choice whose both strokes
    conflict is passed to *record* and left open (``on_conflict="report"``).
    Propagation is undone step by step (:meth:`_Engine.undo_to`), so a model
    that needs no backtracking costs one pass, linear in the bonds.
    """
    decisions = []  # (point index, option taken, log mark before it, free choices before it)
    named = set(free_choices)
    first_failure = None
    trials = 0
    k, option = 0, 0
    while k < len(points):
        got = _options(eng, points[k])
        if got is None:
            k, option = k + 1, 0
            continue
        name, what, strokes = got
        mark = len(eng.log)
        exc = None
        for j in range(option, len(strokes)):
            trials += 1
            exc = eng.attempt(strokes[j], keep_poison=not backtrack)
            if exc is None:
                break
        if exc is None:
            decisions.append((k, j, mark, len(free_choices)))
            if name is not None and name not in named:
                named.add(name)
                free_choices.append(name)
            k, option = k + 1, 0
            continue
        if not backtrack:
            record(exc, what)
            k, option = k + 1, 0
            continue
        if first_failure is None:
            first_failure = (exc, what)
        if not decisions or trials > _MOST_TRIALS:
            return first_failure + (not decisions,)
        k, j, mark, n_free = decisions.pop()
        eng.undo_to(mark)
        for gone in free_choices[n_free:]:
            named.discard(gone)
        del free_choices[n_free:]
        option = j + 1
    return None


class CausalAssignment:
    """The result of :func:`assign_causality`.

    Attributes
    ----------
    graph : BondGraph
        The model the assignment belongs to.
    integral : list of str
        Storage elements with every port in integral causality.
    derivative : list of str
        Storage elements with at least one port in derivative causality.
    states : list of str
        Names of the independent states: those of integral storage elements
        and integrated detectors.
    dependent_states : list of str
        States fixed algebraically by derivative causality.
    conflicts : list of CausalConflict
        Causal conflicts found (empty unless ``on_conflict="report"``).
    free_choices : list of str
        Elements or bonds whose causality was an arbitrary choice (step 3-4
        of SCAP); a sign of algebraic loops.
    algebraic_loops : list of list of str
        Zero-order causal loops, each as the sorted names of the non-junction
        elements on it (found from the causal graph on first access).
    """

    # every data attribute refuses to be read once the model changed (graph, version excepted)
    bond_causality, conflicts, free_choices = FreshAttribute(), FreshAttribute(), FreshAttribute()
    integral, derivative, states = FreshAttribute(), FreshAttribute(), FreshAttribute()
    dependent_states, derivative_ports = FreshAttribute(), FreshAttribute()

    def __init__(self, graph: BondGraph, bond_causality: dict[str, tuple[str | None, str | None]],
                 conflicts: list[CausalConflict], free_choices: list[str]) -> None:
        self.graph = graph
        #: the graph's version the assignment was computed for
        self.version = graph.version
        self.bond_causality = bond_causality
        self.conflicts = conflicts
        self.free_choices = free_choices
        self.integral = []
        self.derivative = []
        self.states = []
        self.dependent_states = []
        self.derivative_ports = {}
        for element in graph:
            if isinstance(element, Storage):
                out_var = "effort" if element.input_variable == "f" else "flow"
                dports = [
                    b.port_at(element.name)
                    for b in graph.bonds_of(element.name)
                    if self._receives(b.name, element.name, out_var)
                ]
                self.derivative_ports[element.name] = dports
                if dports:
                    self.derivative.append(element.name)
                    n_dep = min(len(dports), len(element.states))
                    self.dependent_states.extend(element.states[:n_dep])
                    self.states.extend(element.states[n_dep:])
                else:
                    self.integral.append(element.name)
                    self.states.extend(element.states)
            elif isinstance(element, Detector) and element.integrated:
                self.states.extend(element.states)
        self._loops: list[list[str]] | None = None

    def check_fresh(self) -> CausalAssignment:
        """Raise :class:`StaleResultError` if the graph changed after the assignment."""
        self.graph.check_version(self.version, "its causality was assigned")
        return self

    @property
    def integral_storage(self) -> list[str]:
        """Storage elements in integral causality (alias of :attr:`integral`)."""
        return list(self.integral)

    @property
    def state_labels(self) -> list[str]:
        """Names of the independent states (the same list as :attr:`states`)."""
        return list(self.states)

    @property
    def algebraic_loops(self) -> list[list[str]]:
        """Zero-order causal loops (computed on first access, then kept)."""
        if self._loops is None:
            from .causal_graph import algebraic_loops

            # a zero-order loop needs an arbitrary stroke (SCAP steps 3-4):
            # when propagation fixed every bond there is none to look for
            if self.conflicts or not self.free_choices:
                self._loops = []
            else:
                self._loops = algebraic_loops(self)
        return self._loops

    def _receives(self, bond, element, var):
        eto, fto = self.bond_causality.get(bond, (None, None))
        return (eto if var == "effort" else fto) == element

    def effort_to(self, bond: str) -> str | None:
        """The element the effort of *bond* is imposed on."""
        return self.bond_causality[bond][0]

    def flow_to(self, bond: str) -> str | None:
        """The element the flow of *bond* is imposed on."""
        return self.bond_causality[bond][1]

    def is_bicausal(self, bond: str) -> bool:
        """True when both variables of *bond* are imposed on the same end."""
        eto, fto = self.bond_causality[bond]
        return eto is not None and eto == fto

    def receives(self, element: str, bond: str, var: str) -> bool:
        """Whether *element* receives variable *var* ('effort'/'flow') on *bond*."""
        return self._receives(bond, element, var)

    @property
    def is_complete(self) -> bool:
        """Every bond has both strokes and no conflict was found."""
        return not self.conflicts and all(
            e is not None and f is not None for e, f in self.bond_causality.values()
        )

    def summary(self) -> dict[str, Any]:
        """A dictionary for reports and JSON output."""
        return {
            "states": list(self.states),
            "integral": list(self.integral),
            "derivative": list(self.derivative),
            "dependent_states": list(self.dependent_states),
            "algebraic_loops": [list(loop) for loop in self.algebraic_loops],
            "conflicts": [str(c) for c in self.conflicts],
            "free_choices": list(self.free_choices),
            "bicausal_bonds": [b for b in self.bond_causality if self.is_bicausal(b)],
        }

    def __str__(self):
        s = self.summary()
        lines = [f"Causality of {self.graph.name!r}:"]
        lines.append(f"  states ({len(s['states'])}): {', '.join(s['states']) or 'none'}")
        lines.append(f"  integral causality: {', '.join(s['integral']) or 'none'}")
        lines.append(f"  derivative causality: {', '.join(s['derivative']) or 'none'}")
        if s["algebraic_loops"]:
            for loop in s["algebraic_loops"]:
                lines.append(f"  algebraic loop: {', '.join(loop)}")
        for c in s["conflicts"]:
            lines.append(f"  conflict: {c}")
        return "\n".join(lines)

    def __repr__(self):
        return (
            f"<CausalAssignment {self.graph.name!r}: {len(self.states)} states, "
            f"{len(self.derivative)} derivative, {len(self.algebraic_loops)} loops, "
            f"{len(self.conflicts)} conflicts>"
        )


def assign_causality(bg: BondGraph, *, fixed: Mapping[str, str] | None = None,
                     bicausal: Mapping[str, tuple[str, str]] | None = None,
                     on_conflict: str = "raise", validate: bool = True) -> CausalAssignment:
    """Assign causality to every bond by SCAP.

    Parameters
    ----------
    bg : BondGraph
    fixed : mapping bond name -> element name, optional
        Ordinary strokes fixed by hand: the element the effort is imposed on.
        Bonds may also carry ``effort_to`` from :meth:`BondGraph.connect`.
    bicausal : mapping bond name -> (effort_to, flow_to), optional
        Bicausal strokes to impose (used by the inversion); bonds at SeSf and
        DeDf elements are bicausal without being listed.
    on_conflict : {"raise", "report"}
        Raise :class:`CausalConflict` at the first conflict, or record every
        conflict in the result and go on with the rest of the graph.
    validate : bool
        Validate the model first (raises :class:`ValidationError`).

    Returns
    -------
    CausalAssignment

    Raises
    ------
    CausalConflict
        Two elements impose the same variable (``on_conflict="raise"``).

    Examples
    --------
    >>> from bondgraph import BondGraph, Se, ZeroJunction
    >>> bg = BondGraph(); bg.add(Se("u1"), Se("u2"), ZeroJunction("J"))
    >>> _ = bg.connect("u1", "J"); _ = bg.connect("u2", "J")
    >>> assign_causality(bg)
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.CausalConflict: causal conflict at junction 'J': u1, u2 all impose its effort (only one may) [while assigning the fixed causalities]
    """
    from .arguments import require_graph

    require_graph(bg, "assign_causality: bg")
    if on_conflict not in ("raise", "report"):
        raise CausalityError(f"on_conflict must be 'raise' or 'report' (got {on_conflict!r})")
    if validate:
        bg.validate()
    fixed = dict(fixed or {})
    bicausal = dict(bicausal or {})
    bic_names = set(bicausal)
    for element in bg:
        # an element that fixes both strokes of a bond (SeSf, DeDf) makes it bicausal
        bonds = bg._adjacent[element.name]
        if not bonds:
            continue
        by_bond: dict[str, set[str]] = {}
        for var, bond, _ in element.fixed_strokes(bonds):
            by_bond.setdefault(bond.name, set()).add(var)
        bic_names.update(name for name, vs in by_bond.items() if vs == {"e", "f"})
    for bond in bg._bonds.values():
        if bond.is_bicausal:
            bic_names.add(bond.name)
    for name in list(fixed) + list(bicausal):
        if name not in bg._bonds:
            raise ModelError(f"causality given for unknown bond '{name}'")
    eng = _Engine(bg, bic_names)
    idx = eng.index
    conflicts = []
    free_choices: list[str] = []

    def record(exc, what):
        conflict = CausalConflict(f"{exc.message} [while assigning {what}]", exc.elements)
        if on_conflict == "raise":
            raise conflict
        conflicts.append(conflict)

    def run(assignments, what):
        exc = eng.attempt(assignments)
        if exc is not None:
            record(exc, what)
        return exc

    def other(b, el):
        return eng.ends[b][1 - eng.end_of(b, el)]

    cycle = _same_kind_junction_cycle(bg)
    if cycle is not None:
        kind, junctions, bonds = cycle
        common, other_variable = ("effort", "flow") if kind == "0" else ("flow", "effort")
        record(_Conflict(
            f"causal conflict: {kind}-junctions {', '.join(junctions)} form a loop of bonds "
            f"({', '.join(bonds)}) with no element on it: they share one {common}, so the {other_variable} "
            f"circulating round the loop is not determined by the model", tuple(junctions)),
            "the junction structure")

    # 1. fixed causalities
    for b, bond in enumerate(bg._bonds.values()):
        if bond.name in bicausal:
            eto, fto = bicausal[bond.name]
            for who in (eto, fto):
                if who not in (bond.tail, bond.head):
                    raise ModelError(f"bond '{bond.name}': '{who}' is not one of its ends")
            run([("e", b, idx[eto]), ("f", b, idx[fto])], f"bicausal bond '{bond.name}'")
        effort_to = fixed.get(bond.name, bond.effort_to)
        strokes = []
        if effort_to is not None:
            if effort_to not in (bond.tail, bond.head):
                raise ModelError(f"bond '{bond.name}': '{effort_to}' is not one of its ends")
            strokes.append(("e", b, idx[effort_to]))
        if bond.flow_to is not None and bond.name not in fixed:
            if bond.flow_to not in (bond.tail, bond.head):
                raise ModelError(f"bond '{bond.name}': '{bond.flow_to}' is not one of its ends")
            strokes.append(("f", b, idx[bond.flow_to]))
        if strokes:
            run(strokes, f"the stroke fixed on bond '{bond.name}'")
    for i, element in enumerate(eng.elements):
        bonds = eng.incident[i]
        if not bonds:
            continue
        local = {bg._bonds[eng.bond_names[b]].name: b for b in bonds}
        out = []
        for var, bond, received in element.fixed_strokes([bg._bonds[eng.bond_names[b]] for b in bonds]):
            b = local[bond.name]
            out.append((var, b, i if received else other(b, i)))
        for var, b, receiver in out:
            # set every fixed stroke before propagating, so that a junction
            # sees all the sources that compete for it and names them all
            try:
                eng.set(var, b, receiver)
            except _Conflict as exc:
                record(exc, f"{element.kind} '{element.name}'")
    while eng.queue:
        try:
            eng.propagate()
        except _Conflict as exc:
            record(exc, "the fixed causalities")

    # 2-4. storage (integral preferred), R elements (their law's natural form), any bond left
    # open: each a choice between two strokes, the preferred first; a choice whose both strokes
    # conflict undoes the latest choice before it and takes its other stroke (chronological
    # backtracking), so a causality is found whenever one exists
    points = _choice_points(eng)
    start = len(eng.log)
    failure = _complete(eng, points, free_choices, backtrack=True)
    if failure is not None and on_conflict == "report":
        # no assignment without conflict: every conflict of the preferred strokes, recorded
        eng.undo_to(start)
        free_choices.clear()
        _complete(eng, points, free_choices, backtrack=False, record=record)
    elif failure is not None:
        first_conflict, what, exhausted = failure
        why = ("no causality of the storage elements, R elements and free bonds avoids a conflict"
               if exhausted else f"no causality without a conflict found in {_MOST_TRIALS} trials of its free strokes")
        raise CausalConflict(f"{first_conflict.message} [while assigning {what}; {why}]", first_conflict.elements)

    bond_causality = {}
    for b, name in enumerate(eng.bond_names):
        eto = eng.e_to[b]
        fto = eng.f_to[b]
        bond_causality[name] = (
            eng.names[eng.ends[b][eto]] if eto != _UNKNOWN else None,
            eng.names[eng.ends[b][fto]] if fto != _UNKNOWN else None,
        )
    return CausalAssignment(bg, bond_causality, conflicts, free_choices)


def loop_stroke_flips(causality: CausalAssignment, loop_bonds) -> list[tuple[str, str]]:
    """The strokes to try in place of SCAP's at a singular algebraic loop: ``(bond, effort_to)`` pairs.

    A loop of the junction structure whose gain is exactly 1 (a pair of
    bonds whose contributions cancel, a cycle of junctions whose strokes
    all go one way round) has no solution in its variables, although
    another causality may have one.  The candidates are the free choices on
    the loop's bonds, the R elements on its junctions whose causality was
    free, and the storage elements on its junctions (a singular loop of
    efforts or flows is often a constraint among those states: one in
    integral causality is dependent, or one SCAP put in derivative causality
    is free), each with its effort stroke turned round.  Bicausal bonds and
    strokes fixed by hand are never flipped.

    Parameters
    ----------
    causality : CausalAssignment
    loop_bonds : iterable of str
        The bonds whose variables the loop left implicit.

    Returns
    -------
    list of (str, str)
        Each bond and the element its effort would be imposed on, in the
        order to try them.

    Examples
    --------
    ``L1`` (integral) on ``J`` and the free choice ``R1`` on ``Z``, at a loop through bond b3:

    >>> from bondgraph import BondGraph, Se, I, R, OneJunction, ZeroJunction
    >>> bg = BondGraph("rl"); bg.add(Se("u"), OneJunction("J"), I("L1"), ZeroJunction("Z"), R("R1"), R("R2"))
    >>> for a, b in [("u", "J"), ("J", "L1"), ("J", "Z"), ("Z", "R1"), ("Z", "R2")]: _ = bg.connect(a, b)
    >>> loop_stroke_flips(assign_causality(bg), ["b3"])   # L1 in derivative causality; R1 takes Z's effort
    [('b2', 'J'), ('b4', 'R1')]
    """
    graph = causality.graph
    loop_bonds = set(loop_bonds)
    junctions = {end for b in sorted(loop_bonds) for end in (graph.bond(b).tail, graph.bond(b).head)
                 if isinstance(graph.element(end), Junction)}
    free = set(causality.free_choices)
    flips = [b for b in causality.free_choices if b in loop_bonds]
    for junction in sorted(junctions):
        for bond in graph.bonds_of(junction):
            element = graph.element(bond.other(junction))
            if isinstance(element, R) and element.name in free or isinstance(element, Storage):
                flips.append(bond.name)
    out = []
    for bond in dict.fromkeys(flips):
        b = graph.bond(bond)
        if causality.is_bicausal(bond) or b.is_bicausal or b.effort_to is not None or b.flow_to is not None:
            continue  # bicausal, or a stroke fixed by hand: kept
        effort_to = causality.effort_to(bond)
        if effort_to is not None:
            out.append((bond, graph.bond(bond).other(effort_to)))
    return out
