"""The causal model: everything one causal assignment implies, built once.

A :class:`CausalModel` is made from a bond graph and a causal assignment,
ordinary (SCAP) or bicausal (an inversion problem).  It holds the
relations of every element, the dependency graph with edge orders (+1
through an integration, -1 through a derivative, 0 otherwise), the
algebraic loops, the independent and dependent states, and, computed on
first use, the derivation in causal order (:mod:`bondgraph.derivation`).
The state equations, the causal paths, the structural analysis and the
inverse model are all read from it: there is one derivation in the toolkit.

A causal model belongs to the version of the graph it was built from; once
the graph is edited, using the model raises
:class:`~bondgraph.exceptions.StaleResultError`.

Examples
--------
>>> from bondgraph import BondGraph, Se, R, C, OneJunction
>>> bg = BondGraph("rc"); bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
>>> for a, b in [("u", "J"), ("J", "R1"), ("J", "C1")]: _ = bg.connect(a, b)
>>> model = CausalModel.of(bg)
>>> model.state_labels, model.input_labels
(('q_C1',), ('u',))
>>> model.derivation.rates
{q_C1: (u - q_C1/C1)/R1}
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import sympy

from .causal_graph import algebraic_loops, dependency_graph, relations
from .causality import CausalAssignment, assign_causality
from .derivation import derive
from .elements import t
from .exceptions import ModelError

if TYPE_CHECKING:
    import networkx as nx

    from .derivation import Derivation
    from .graph import BondGraph
    from .relations import Relation

__all__ = ["CausalModel"]


class CausalModel:
    """Relations, dependencies, loops and states of one causal assignment.

    Parameters
    ----------
    causality : CausalAssignment

    Attributes
    ----------
    graph : BondGraph
    causality : CausalAssignment
    relations : tuple of Relation
    dependencies : networkx.DiGraph
        Variable -> variable computed from it; edge attributes ``order`` and
        ``element``; parameters and ``t`` have no node.
    owner : dict symbol -> str
        The element computing each variable.
    integrators : dict symbol -> str
        The element integrating each state.
    bond_of : dict symbol -> str
        The bond of each effort and flow symbol.
    states, inputs : tuple of sympy.Symbol
        Independent states (in relation order) and input signals.
    dependent_states : tuple of sympy.Symbol
        States fixed algebraically by derivative causality.
    """

    __slots__ = ("graph", "causality", "relations", "dependencies", "owner", "integrators", "bond_of",
                 "states", "inputs", "dependent_states", "version", "_derivation", "_loops", "_frozen")
    graph: BondGraph
    causality: CausalAssignment
    version: int
    relations: tuple[Relation, ...]
    dependencies: nx.DiGraph
    owner: dict[sympy.Symbol, str]
    integrators: dict[sympy.Symbol, str]
    bond_of: dict[sympy.Symbol, str]
    states: tuple[sympy.Symbol, ...]
    inputs: tuple[sympy.Symbol, ...]
    dependent_states: tuple[sympy.Symbol, ...]
    _derivation: Derivation | None
    _loops: list[list[str]] | None

    def __init__(self, causality: CausalAssignment) -> None:
        if not isinstance(causality, CausalAssignment):
            raise ModelError(f"a causal model is built from a CausalAssignment (got {type(causality).__name__})")
        causality.check_fresh()
        bg = causality.graph
        rels = tuple(relations(causality))
        set_ = object.__setattr__
        set_(self, "graph", bg)
        set_(self, "causality", causality)
        set_(self, "version", causality.version)
        set_(self, "relations", rels)
        exclude = {sympy.Symbol(p) for p in bg.parameters} | {t}
        set_(self, "dependencies", dependency_graph(rels, exclude=exclude))
        set_(self, "owner", {r.target: r.element for r in rels})
        set_(self, "integrators", {r.target: r.element for r in rels if r.kind == "rate"})
        bond_of = {}
        for bond in bg.bonds.values():
            bond_of[bond.effort] = bond.name
            bond_of[bond.flow] = bond.name
        set_(self, "bond_of", bond_of)
        set_(self, "states", tuple(r.target for r in rels if r.kind == "rate"))
        set_(self, "inputs", tuple(sympy.Symbol(n) for n in bg.input_names()))
        set_(self, "dependent_states", tuple(sympy.Symbol(n) for n in causality.dependent_states))
        set_(self, "_derivation", None)
        set_(self, "_loops", None)
        set_(self, "_frozen", True)

    def __setattr__(self, attr, value):
        raise AttributeError(f"a CausalModel is immutable (cannot set {attr!r})")

    @classmethod
    def of(cls, bg: BondGraph, **options: Any) -> CausalModel:
        """The causal model of *bg* under SCAP (options go to :func:`assign_causality`)."""
        return cls(assign_causality(bg, **options))

    @classmethod
    def regular(cls, bg: BondGraph, *, most: int = 12) -> CausalModel:
        """The causal model of *bg* under SCAP, or one whose algebraic loops are all solved.

        SCAP's integral preference can close a loop of the junction structure
        whose gain is exactly 1 (a pair of bonds between two junctions whose
        contributions cancel): the derivation leaves it implicit although
        another causality (a storage element on the loop in derivative
        causality, a free stroke on it turned round) gives explicit
        equations.  The assignments are tried breadth first, each adding one
        stroke of :func:`~bondgraph.causality.loop_stroke_flips` to those
        before it, up to *most* in all; the first with no loop left implicit
        is returned, else SCAP's own.

        Examples
        --------
        >>> from bondgraph import BondGraph, Se, R, C, OneJunction
        >>> bg = BondGraph("rc"); bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
        >>> for a, b in [("u", "J"), ("J", "R1"), ("J", "C1")]: _ = bg.connect(a, b)
        >>> CausalModel.regular(bg).derivation.explicit
        True
        """
        from .causality import loop_stroke_flips
        from .exceptions import BondGraphError

        first = cls(assign_causality(bg))
        if not first.derivation.unresolved or not _linear_in_its_variables(first.derivation.unresolved):
            return first  # a nonlinear loop left implicit is no singular junction structure
        tried: set[frozenset] = {frozenset()}
        queue: list[tuple[frozenset, CausalModel]] = [(frozenset(), first)]
        while queue and len(tried) < most:
            strokes, model = queue.pop(0)
            loop_bonds = {model.bond_of[eq.lhs] for eq in model.derivation.unresolved if eq.lhs in model.bond_of}
            fixed_bonds = {b for b, _ in strokes}
            for bond, effort_to in loop_stroke_flips(model.causality, loop_bonds):
                candidate = strokes | {(bond, effort_to)}
                if bond in fixed_bonds or candidate in tried or len(tried) >= most:
                    continue
                tried.add(candidate)
                try:
                    alternative = cls(assign_causality(bg, fixed=dict(candidate), validate=False))
                    if not alternative.derivation.unresolved:
                        return alternative
                except BondGraphError:  # a conflict, a law that cannot be solved that way round
                    continue
                queue.append((candidate, alternative))
        return first

    # ----------------------------------------------------------- freshness
    def check_fresh(self) -> CausalModel:
        """Raise :class:`StaleResultError` if the graph changed since the model was built."""
        self.graph.check_version(self.version, "its causal model was built")
        return self

    # ----------------------------------------------------------- labels
    @property
    def state_labels(self) -> tuple[str, ...]:
        """Names of the independent states."""
        return tuple(s.name for s in self.states)

    @property
    def input_labels(self) -> tuple[str, ...]:
        """Names of the input signals."""
        return tuple(u.name for u in self.inputs)

    def find_state(self, name: str) -> int:
        """Index of the state called *name*."""
        try:
            return self.state_labels.index(name)
        except ValueError:
            raise ModelError(f"no state named '{name}' (states: {', '.join(self.state_labels) or 'none'})") from None

    def find_input(self, name: str) -> int:
        """Index of the input signal called *name*."""
        try:
            return self.input_labels.index(name)
        except ValueError:
            raise ModelError(f"no input named '{name}' (inputs: {', '.join(self.input_labels) or 'none'})") from None

    # ----------------------------------------------------------- results
    @property
    def algebraic_loops(self) -> list[list[str]]:
        """Zero-order causal loops (sorted element names of each), from these relations."""
        if self._loops is None:
            ca = self.causality
            if ca.conflicts or not ca.free_choices:
                loops = []  # no arbitrary stroke: no zero-order loop can exist
            else:
                loops = algebraic_loops(ca, list(self.relations))
            object.__setattr__(self, "_loops", loops)
            if ca._loops is None:
                ca._loops = loops
        assert self._loops is not None  # set above (object.__setattr__ hides it from mypy)
        return self._loops

    @property
    def derivation(self) -> Derivation:
        """The derivation in causal order (:class:`bondgraph.derivation.Derivation`), computed once."""
        self.check_fresh()
        if self._derivation is None:
            object.__setattr__(self, "_derivation", derive(
                list(self.relations), inputs=self.inputs, where=f"model {self.graph.name!r}",
                derivative_elements=tuple(self.causality.derivative)))
        assert self._derivation is not None  # set above (object.__setattr__ hides it from mypy)
        return self._derivation

    def __repr__(self):
        return (f"<CausalModel {self.graph.name!r}: {len(self.relations)} relations, "
                f"{len(self.states)} states, {len(self.dependent_states)} dependent>")


def _linear_in_its_variables(equations) -> bool:
    """Whether the equations ``v = expr`` of the loops left implicit are affine in their variables."""
    from .relations import Dt

    variables = [eq.lhs for eq in equations]
    for eq in equations:
        residue = eq.lhs - eq.rhs
        residue = residue.xreplace({d: sympy.Dummy() for d in residue.atoms(Dt)})
        if any(sympy.diff(residue, v).has(*variables) for v in variables if v in residue.free_symbols):
            return False
    return True
