"""One derivation in causal order, for forward and inverse models alike.

The relations of a causal model (ordinary or bicausal) are resolved by
substitution in topological order; algebraic loops are torn and solved as
the small systems they are.  What remains are the rates of the states that
integrate (the state equations of a forward model, the zero dynamics of an
inverse model), and time derivatives ``Dt(g)`` left by storage elements in
derivative causality.

Every ``Dt(g)`` is expanded through the *true* rates: ``dg/dt = partial
g/partial t + sum_s partial g/partial s * rate_s``, where explicit functions
of ``t`` (imposed outputs ``y(t)``) are differentiated by sympy and inputs
``u`` have the rate ``Derivative(u(t), t)``.  When the rates themselves
contain ``Dt`` of expressions of states (derivative causality coupled with
integral causality), the derivatives form a small system linear in the
unknown derivatives (the size of the number of such terms, not of the
model); it is solved before anything else is expanded, so that nested
derivatives (``d2z/dt2`` and higher) are always taken of the true rates.
When a rate needs such a nested derivative of a state in a loop (nested
derivative causality), the loops are solved innermost first, each once
the loops it needs have explicit rates (see :func:`explicit_rates`).

Examples
--------
>>> import sympy
>>> from bondgraph.relations import Dt, Relation
>>> x, u = sympy.symbols("x u")
>>> d = derive([Relation(x, u - x, "rate", "C1")], inputs=[u])
>>> d.rates
{x: u - x}
>>> d.expand(Dt(Dt(x)))
-u + x + Derivative(u(t), t)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import networkx as nx
import sympy

from .elements import t
from .exceptions import EquationError, LawInversionError
from .expression_walks import distinct_nodes, fold_shared
from .intermediates import (Intermediate, Namer, atoms_within, contains, definitions, flat_size, renamed,
                            partial_derivative, smaller_than, substitute)
from .relations import Dt, solve_linear
from .sparse_linear import Residues, solve_sparse_linear

__all__ = ["Derivation", "derive", "substitute_in_order", "expand_time_derivatives", "input_rates",
           "refuses_deep_nesting", "partial_derivative"]


_Function = TypeVar("_Function", bound=Callable[..., Any])


def refuses_deep_nesting(what: str) -> Callable[[_Function], _Function]:
    """Decorator: a result nested deeper than sympy can traverse is a clear :class:`EquationError`.

    Exact explicit results of long chains of substitutions nest a few levels
    per element (the solutions of long algebraic loops do not: they keep
    named intermediates, :mod:`bondgraph.intermediates`); sympy walks
    expressions recursively and stops with a ``RecursionError`` from deep
    inside.  The decorated entry point reports it once, naming the model
    (its first argument) and the limitation, instead.

    Examples
    --------
    >>> @refuses_deep_nesting("demo")
    ... def deep(model):
    ...     raise RecursionError
    >>> class Model: name = "ladder"
    >>> deep(Model())
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.EquationError: demo of 'ladder': the expressions nest deeper than sympy can traverse ...
    """
    import functools

    def decorate(function):
        @functools.wraps(function)
        def guarded(model, *args, **kwargs):
            try:
                return function(model, *args, **kwargs)
            except RecursionError:
                name = getattr(model, "name", getattr(getattr(model, "graph", None), "name", "?"))
                raise EquationError(
                    f"{what} of {name!r}: the expressions nest deeper than sympy can traverse (Python's "
                    "recursion limit); a limitation of the toolkit on very long chains of substitutions (the "
                    "inverse of a long ladder), not of the model"
                ) from None

        return guarded

    return decorate


def substitute_in_order(rels, *, where="model"):
    """Resolve algebraic relations in causal order.

    Parameters
    ----------
    rels : list of Relation
    where : str
        Used in error messages.

    Returns
    -------
    values : dict symbol -> expression
        Every algebraic target in terms of the remaining (base) symbols.
    loops : list of list of symbol
        The algebraic loops solved (each group of variables solved together).
    implicit_loops : list of list of symbol
        The algebraic loops that could not be solved explicitly (left implicit).
    unresolved : list of sympy.Eq
        The equations of the loops left implicit (algebraic or through a
        time derivative).
    differential : list of list of symbol
        Loops that close through a time derivative (left implicit).

    Examples
    --------
    >>> from bondgraph.relations import Relation
    >>> x, y, u = sympy.symbols("x y u")
    >>> values, loops, implicit, unresolved, differential = substitute_in_order(
    ...     [Relation(x, u - y, "alg", "R1"), Relation(y, x / 2, "alg", "R2")])
    >>> values[x], loops, implicit
    (2*u/3, [[x, y]], [])
    """
    alg = {}
    for rel in rels:
        if rel.kind != "alg":
            continue
        if rel.target in alg:
            raise EquationError(
                f"{where}: {rel.target} is computed twice (by '{alg[rel.target].element}' and '{rel.element}')"
            )
        alg[rel.target] = rel
    graph = nx.DiGraph()
    graph.add_nodes_from(alg)
    for target, rel in alg.items():
        for sym in rel.expr.free_symbols:
            if sym in alg:
                graph.add_edge(sym, target)
    values = {}
    loops = []
    implicit_loops = []
    differential = []
    unresolved = []
    residues = Residues()
    namer = Namer()
    chain = Namer(prefix="v", limit=CHAIN_NAME_FROM)
    cond = nx.condensation(graph)
    for comp_id in nx.topological_sort(cond):
        members = cond.nodes[comp_id]["members"]
        if len(members) == 1:
            (v,) = members
            if not graph.has_edge(v, v):
                values[v] = chain.name(alg[v].expr.xreplace(values))
                continue
        members = sorted(members, key=str)
        exprs = {v: alg[v].expr.xreplace(values) for v in members}
        outcome = _resolve_loop(exprs, where, residues, namer)
        parts = [(members, _flat_if_small(outcome, members), True)] if isinstance(outcome, dict) else None
        if parts is None:
            # the dependencies may cancel once the loop's variables are substituted into each
            # other (a pair of bonds whose contributions cancel): then it falls apart into
            # smaller loops and single values, taken only when every one of them is solved
            parts = _resolve_parts(_split_cancelled(exprs, residues), where, residues, namer)
        if parts is None:
            (differential if outcome == "differential" else implicit_loops).append(members)
            unresolved.extend(sympy.Eq(v, exprs[v], evaluate=False) for v in members)
            values.update({v: v for v in members})
            continue
        for names, solved, is_loop in parts:
            if is_loop:
                loops.append(names)
            values.update(solved)
    if chain.count:
        values, unresolved = _flat_chains(values, unresolved, chain)
    return values, loops, implicit_loops, unresolved, differential


def _flat_if_small(solved, names):
    """A loop's solution written flat when small (the intermediates were only a means), else as it is."""
    solution = [solved[v] for v in names]
    if flat_size(solution, most=FLAT_LIMIT) <= FLAT_LIMIT:
        solution = [tidy(e, rational_only=True, limit=60) for e in substitute(solution, {})]
    return dict(zip(names, solution))


def _resolve_loop(exprs, where, residues, namer):
    """The solution of one loop ``v = exprs[v]``, or why it stays implicit: "differential" or "implicit"."""
    members = set(exprs)
    inside_dt = set()
    for d in atoms_within(list(exprs.values()), Dt):
        inside_dt |= d.args[0].free_symbols
    if inside_dt & members:
        # a loop through a time derivative (derivative causality closing on
        # itself): an implicit DAE, not an algebraic loop to solve
        return "differential"
    solved = _solve_loop(exprs, f"{where}: algebraic loop through {name_variables(sorted(exprs, key=str))}",
                         residues, namer)
    return "implicit" if solved is None else solved


def _depends(expr, v, residues):
    """Whether *expr* depends on *v*: it holds *v* and its derivative in *v* is not identically 0.

    Through a ``Dt(g)`` when ``g`` depends on *v* and the derivative of
    *expr* in that ``Dt(g)`` is not identically 0.  Zero is tested exactly,
    modulo a prime at a random point (:class:`~bondgraph.sparse_linear.Residues`).
    """
    if v not in expr.free_symbols:
        return False
    derivatives = {d: sympy.Dummy() for d in atoms_within([expr], Dt)}
    outside = expr.xreplace(derivatives)
    if v in outside.free_symbols and residues.of(sympy.diff(outside, v)) != 0:
        return True
    return any(_depends(d.args[0], v, residues) and residues.of(sympy.diff(outside, stand_in)) != 0
               for d, stand_in in derivatives.items())


#: loops with more variables than this, or expressions larger than :data:`FLAT_LIMIT`, are not split
_MOST_SPLIT = 200


def _split_cancelled(exprs, residues):
    """The loop ``v = exprs[v]`` as smaller loops and single values, once its variables are substituted.

    Every variable whose expression does not depend on itself is
    substituted into the others (as a loop is torn); dependencies that
    cancel in the sums (two bonds of a pair whose contributions cancel,
    ``f_b3 - f_b2`` with both copies of one flow) drop out, and what is
    left may no longer be one loop.  Returns the groups in causal order,
    each ``(names, expressions)`` in the variables of the groups before it,
    or None when the loop stays whole (or is too large to try).
    """
    if len(exprs) > _MOST_SPLIT:
        return None
    eqs = dict(exprs)
    eliminated = []
    changed = True
    while changed:
        changed = False
        for v in sorted(eqs, key=str):
            e = eqs[v]
            if v in e.free_symbols:
                if _depends(e, v, residues):
                    continue  # a tear
                e = e.xreplace({v: 0})
            del eqs[v]
            for w in eqs:
                if v in eqs[w].free_symbols:
                    eqs[w] = eqs[w].xreplace({v: e})
                    if not smaller_than(eqs[w], FLAT_LIMIT):
                        return None
            eliminated.append((v, e))
            changed = True
    graph = nx.DiGraph()
    graph.add_nodes_from(eqs)
    for r, e in eqs.items():
        for w in e.free_symbols & set(eqs):
            if _depends(e, w, residues):
                graph.add_edge(w, r)
    cond = nx.condensation(graph)
    if len(cond) == 1 and len(eqs) == len(exprs):
        return None
    groups = []
    for comp in nx.topological_sort(cond):
        names = sorted(cond.nodes[comp]["members"], key=str)
        groups.append((names, {r: eqs[r] for r in names}))
    groups.extend(([v], {v: e}) for v, e in reversed(eliminated))
    return groups


def _resolve_parts(groups, where, residues, namer):
    """``[(names, solution, whether a loop)]`` of each group of :func:`_split_cancelled`, or None if one stays implicit."""
    if groups is None:
        return None
    known: dict[sympy.Basic, sympy.Basic] = {}
    parts = []
    for names, group in groups:
        group = {v: e.xreplace(known) for v, e in group.items()}
        is_loop = len(names) > 1 or _depends(group[names[0]], names[0], residues)
        if is_loop:
            solved = _resolve_loop(group, where, residues, namer)
            if not isinstance(solved, dict):
                return None
            solved = _flat_if_small(solved, names)
        else:
            solved = {names[0]: group[names[0]].xreplace({names[0]: 0})}
        known.update(solved)
        parts.append((names, solved, is_loop))
    return parts

#: A value of a chain of substitutions with more tree nodes than this is named
#: (:class:`bondgraph.intermediates.Intermediate`) while the values are derived ...
CHAIN_NAME_FROM = 24

#: ... and the names are written out again when all the values together have at most this many
#: tree nodes flat: only long chains (thousands of transformers) keep them.
CHAIN_FLAT_LIMIT = 100_000


def _flat_chains(values, unresolved, chain):
    """*values* and the *unresolved* equations with the chain's named values written flat, when all
    the values together are small."""
    if flat_size(list(values.values()), most=CHAIN_FLAT_LIMIT) > CHAIN_FLAT_LIMIT:
        return values, unresolved
    flat: dict[sympy.Basic, sympy.Basic] = {}
    for w in chain.named:  # in the order made: each definition uses only those before it
        flat[w] = w.definition.xreplace(flat)
    return ({k: e.xreplace(flat) for k, e in values.items()},
            [sympy.Eq(eq.lhs, eq.rhs.xreplace(flat), evaluate=False) for eq in unresolved])


def name_variables(symbols, most=8):
    """Up to *most* names of *symbols*, then how many more (for messages).

    Examples
    --------
    >>> name_variables(sympy.symbols("a0:12"), most=3)
    'a0, a1, a2 and 9 more'
    """
    symbols = list(symbols)
    text = ", ".join(map(str, symbols[:most]))
    return text if len(symbols) <= most else f"{text} and {len(symbols) - most} more"


#: A loop's solution is written flat when it has at most this many tree nodes
#: flat; a larger one keeps its named intermediates (:mod:`bondgraph.intermediates`).
FLAT_LIMIT = 2000


def _solve_loop(assignments, where, residues=None, namer=None):
    """Solve the equations ``v = expr_v`` of one algebraic loop.

    A loop affine in its variables (any loop of linear laws, whatever its
    coefficients) is the linear system it is: solved by sparse exact
    elimination (:func:`bondgraph.sparse_linear.solve_sparse_linear`), in
    time and size linear in the loop for chains and stars of relations.
    Otherwise it is torn: variables whose expression does not contain
    themselves are substituted into the others; what is left (the tear
    variables, usually one) is solved as a small system; then the
    eliminated variables are recovered in reverse order.  Returns None when
    the system has no unique explicit solution (the loop stays implicit).
    """
    members = list(assignments)
    try:
        solved = solve_sparse_linear([v - e for v, e in assignments.items()], members, where,
                                     residues=residues, namer=namer)
    except LawInversionError:
        return None
    if solved is not None:
        return solved
    eqs = dict(assignments)
    eliminated = []
    changed = True
    while changed:
        changed = False
        for v in list(eqs):
            expr = eqs[v]
            if v in expr.free_symbols:
                continue
            del eqs[v]
            for w in eqs:
                if v in eqs[w].free_symbols:
                    eqs[w] = eqs[w].xreplace({v: expr})
            eliminated.append((v, expr))
            changed = True
    solution = {}
    if eqs:
        tears = list(eqs)
        try:
            solution = solve_linear([w - eqs[w] for w in tears], tears, where)
        except LawInversionError:
            return None
    for v, expr in reversed(eliminated):
        solution[v] = expr.xreplace(solution)
    return solution


#: functions whose derivative sympy takes differently for complex arguments
_COMPLEX_SENSITIVE = (sympy.Abs, sympy.sign, sympy.re, sympy.im, sympy.conjugate, sympy.arg)


def _tree_derivative(arg, rates):
    if contains([arg], *_COMPLEX_SENSITIVE):
        # every model variable is real: differentiate with real stand-ins, so
        # that d|x|/dt is sign(x) x' and not an expression in re(x), im(x)
        real = {s: sympy.Dummy(s.name, real=True) for s in arg.free_symbols if s != t}
        for f in atoms_within([arg], sympy.core.function.AppliedUndef):
            if f.args == (t,):
                real[f] = sympy.Function(type(f).__name__, real=True)(t)
        back = {v: k for k, v in real.items()}
        a = arg.xreplace(real)
        total = sympy.diff(a, t)
        for s in arg.free_symbols:
            rate = rates.get(s)
            if rate is not None and s in real:
                total += sympy.diff(a, real[s]) * rate
        return total.xreplace(back)
    free = arg.free_symbols
    total = sympy.diff(arg, t) if t in free else sympy.S.Zero
    for s in free:
        rate = rates.get(s)
        if rate is not None:
            total += partial_derivative(arg, s) * rate
    return total


def _total_derivative(arg, rates):
    """``d arg/dt`` through *rates*: sympy's on small expressions, the chain rule over shared nodes on large ones.

    sympy differentiates an expression as the tree it prints as; the
    derivatives that nested derivative causality needs are of expressions
    whose subexpressions are shared many times (a solved rate used by every
    derivative after it), where the tree is far larger than the expression.
    Large expressions are differentiated node by node, each distinct node
    once (sums, products and numeric powers by the chain rule, any other
    function by sympy on that node alone).
    """
    if smaller_than(arg, 400):
        return _tree_derivative(arg, rates)
    memo = {}
    stack = [arg]
    while stack:
        node = stack[-1]
        if node in memo:
            stack.pop()
            continue
        if node.is_Add or node.is_Mul or (node.is_Pow and node.exp.is_Number):
            parts = node.args if not node.is_Pow else (node.base,)
            pending = [a for a in parts if a not in memo]
            if pending:
                stack.extend(pending)
                continue
            if node.is_Add:
                memo[node] = sympy.Add(*[memo[a] for a in node.args])
            elif node.is_Mul:
                terms = []
                for k, a in enumerate(node.args):
                    if memo[a] != 0:
                        terms.append(sympy.Mul(memo[a], *node.args[:k], *node.args[k + 1:]))
                memo[node] = sympy.Add(*terms)
            else:
                memo[node] = node.exp * node.base ** (node.exp - 1) * memo[node.base] if memo[node.base] != 0 \
                    else sympy.Integer(0)
        elif node.is_Number:
            memo[node] = sympy.Integer(0)
        elif node.is_Symbol and not isinstance(node, Intermediate):
            memo[node] = sympy.Integer(1) if node == t else rates.get(node, sympy.Integer(0))
        else:  # any other function, and a named intermediate (through its definition)
            memo[node] = _tree_derivative(node, rates)
        stack.pop()
    return memo[arg]


def _through_definitions(node):
    """The children of *node* for the walks that look for ``Dt``: a named intermediate's definition."""
    return (node.definition,) if isinstance(node, Intermediate) else node.args


def _innermost_derivatives(expr):
    """The ``Dt`` nodes of *expr* with no ``Dt`` inside, each distinct node visited once.

    ``expr.atoms`` and ``has`` walk the tree an expression prints as, which
    for the shared subexpressions of nested derivatives is far larger than
    the expression itself, and stop at named intermediates (symbols to
    sympy); this walk looks through them into their definitions.
    """
    found = set()

    def has_dt(node, inside):
        if isinstance(node, Dt):
            if not any(inside):
                found.add(node)
            return True
        return any(inside)

    fold_shared(expr, has_dt, _through_definitions)
    return found


def _derivative_nodes(expr):
    """Every ``Dt`` node of *expr*, through named intermediates (each distinct node visited once)."""
    return atoms_within([expr], Dt)


def _symbols_of(expr):
    """``expr.free_symbols``, each distinct node visited once (a named intermediate through its definition)."""
    found = set()
    for node in distinct_nodes([expr]):
        if isinstance(node, Intermediate):
            found |= node.free_symbols
        elif node.is_Symbol:
            found.add(node)
    return found


def _rebuilt(node, args):
    """*node* with its children replaced by *args* (itself when none changed); a named intermediate
    whose definition changed is named again (see :func:`_replace_shared`)."""
    if isinstance(node, Intermediate):
        (definition,) = args
        return node if definition is node.definition else renamed(definition, node.name)
    return node.func(*args) if any(x is not a for x, a in zip(args, node.args)) else node


def _replace_shared(expr, mapping):
    """``expr.xreplace(mapping)``, each distinct node rebuilt once, named intermediates included.

    The walk looks through every intermediate into its definition (the
    nodes replaced may be inside); an intermediate whose definition changes
    is a new intermediate of the same name (or the new definition itself,
    when small), as :meth:`Intermediate.xreplace <bondgraph.intermediates.Intermediate.xreplace>`
    makes, but each shared one once for the whole expression.
    """

    def children(node):
        return () if node in mapping else _through_definitions(node)

    def replaced(node, args):
        return mapping[node] if node in mapping else _rebuilt(node, args)

    return fold_shared(expr, replaced, children)


def expand_time_derivatives(expr, rates, memo=None):
    """Replace every ``Dt(g)`` by the total time derivative of ``g``.

    ``dg/dt = partial g/partial t + sum over s of partial g/partial s * rates[s]``,
    where explicit functions of ``t`` (desired outputs ``y(t)``) are
    differentiated by sympy and *rates* gives the derivative of every
    time-varying symbol (states, inputs).  Nested derivatives are expanded
    from the inside out, each through the same *rates*, so the rates must
    be explicit (free of ``Dt``) for higher derivatives to be right.
    Named intermediates are looked through: one whose definition holds a
    ``Dt`` becomes a new intermediate of the expanded definition.  *memo*
    (a dict, optional) keeps every subexpression expanded (each derivative
    taken, each intermediate rewritten), for the next expressions expanded
    through the same *rates*: the values of a model share most of their
    derivatives, and a chain of values shares its intermediates, so that
    expanding every value of the chain is linear in its length.

    Examples
    --------
    >>> x, u = sympy.symbols("x u"); dx = sympy.Symbol("dx")
    >>> expand_time_derivatives(Dt(x**2 + u), {x: dx})
    2*dx*x
    """
    memo = {} if memo is None else memo

    def expanded(node, args):
        # children first: the argument of a Dt is already free of Dt (innermost first)
        if isinstance(node, Dt):
            return _total_derivative(args[0], rates)
        return _rebuilt(node, args)

    return fold_shared(expr, expanded, _through_definitions, memo)


def input_rates(inputs):
    """``u -> Derivative(u(t), t)`` for each input symbol.

    Examples
    --------
    >>> input_rates([sympy.Symbol("u")])
    {u: Derivative(u(t), t)}
    """
    return {u: sympy.Derivative(sympy.Function(u.name)(t), t) for u in inputs}


def tidy(expr, *, rational_only=False, limit=400):
    """A cheap tidy-up of a small expression: nested fractions over one denominator, no gcd.

    ``sympy.simplify`` (and even ``cancel``, through multivariate gcds)
    can take minutes on the solution of a coupled derivative system;
    ``together`` only rewrites, in time linear in the expression.  Large
    expressions (the solutions of large linear systems, whose shared
    subexpressions are shared objects) are left as they are: rewriting
    them over one denominator would multiply out what the elimination
    kept factored.  With *rational_only*, only rational functions are
    rewritten; *limit* is the size (tree nodes) from which an expression
    counts as large.

    Examples
    --------
    >>> a, b = sympy.symbols("a b")
    >>> tidy(1/a + 1/b)
    (a + b)/(a*b)
    """
    if smaller_than(expr, limit) and (not rational_only or expr.is_rational_function()):
        return sympy.together(expr)
    return expr


def _expand_known(expr, states, known_states, known):
    """*expr* with the ``Dt`` of expressions whose states all have explicit rates taken (innermost first)."""
    while True:
        ready = [d for d in _innermost_derivatives(expr) if (_symbols_of(d.args[0]) & states) <= known_states]
        if not ready:
            return expr
        expr = _replace_shared(expr, {d: _total_derivative(d.args[0], known) for d in ready})


def _propagate(rates, states, inputs_rates):
    """Expand every derivative that the explicit rates make explicit, until nothing changes."""
    changed = True
    while changed:
        changed = False
        explicit = {s: e for s, e in rates.items() if not _derivative_nodes(e)}
        if len(explicit) == len(rates):
            return rates
        known = dict(inputs_rates)
        known.update(explicit)
        for s, e in rates.items():
            if s in explicit:
                continue
            new = _expand_known(e, states, set(explicit), known)
            if new is not e and new != e:
                rates[s] = new
                changed = True
    return rates


def _is_nested(expr):
    return len(_derivative_nodes(expr)) > len(_innermost_derivatives(expr))


def _opened(exprs, unknowns):
    """*exprs* with the named intermediates that hold one of *unknowns* written flat.

    For the dense solver (:func:`bondgraph.relations.solve_linear`), to
    which an intermediate is a symbol: the unknowns inside must be seen.
    """
    unknowns = set(unknowns)

    def children(node):
        if isinstance(node, Intermediate):
            return () if node._free.isdisjoint(unknowns) else (node.definition,)
        return node.args

    def flat(node, args):
        if isinstance(node, Intermediate):
            return args[0] if args else node
        return _rebuilt(node, args)

    memo: dict[sympy.Basic, sympy.Basic] = {}
    return [fold_shared(e, flat, children, memo) for e in exprs]


def _solve_first_order(rates, inputs_rates, where):
    """Rates whose ``Dt`` terms are all first derivatives: the sparse system they form, solved."""
    atoms = sorted({d for e in rates.values() for d in _derivative_nodes(e)}, key=sympy.default_sort_key)
    unknowns = [sympy.Dummy(f"D{k}") for k in range(len(atoms))]
    as_unknowns = dict(zip(atoms, unknowns))
    rates_d = {s: _replace_shared(e, as_unknowns) for s, e in rates.items()}
    # the rates that need derivatives are unknowns too, so that the system
    # stays as sparse as the model (a rate used by many derivatives is one
    # column, not copied into every equation)
    coupled = [s for s, e in rates_d.items() if e is not rates[s] and e != rates[s]]
    rate_unknowns = {s: sympy.Dummy(f"rate_{s}") for s in coupled}
    known = dict(inputs_rates)
    known.update(rates_d)
    known.update(rate_unknowns)
    equations = [u - _total_derivative(d.args[0], known) for d, u in zip(atoms, unknowns)]
    equations += [rate_unknowns[s] - rates_d[s] for s in coupled]
    solution = solve_sparse_linear(equations, unknowns + list(rate_unknowns.values()), where)
    if solution is None:  # not linear in the derivatives: the general solver, on the dense form
        known.update({s: rates_d[s] for s in coupled})
        equations = [u - _total_derivative(d.args[0], known) for d, u in zip(atoms, unknowns)]
        solution = solve_linear(_opened(equations, unknowns), unknowns, where)
    solution = {u: tidy(v) for u, v in solution.items()}
    return {s: tidy(e.xreplace(solution)) for s, e in rates_d.items()}


def _name_states(states, elements):
    return ", ".join(f"{s} ('{elements[s]}')" if s in elements else str(s)
                     for s in sorted(states, key=str))


def _solve_nested_block(block, explicit, inputs_rates, where, elements):
    """One loop of states whose rates need higher derivatives of each other's (a Pantelides-style step).

    Every state ``s`` of the loop gets jet unknowns ``s', s'', ...``; each
    ``Dt`` is replaced, innermost first, by its total derivative through
    them (so ``Dt(Dt(g))`` is ``g_s s'' + g_ss s'^2 + ...``), and the rates
    give one equation per state, affine in the first derivatives.  Solved
    for those, the higher derivatives must cancel (their coefficients
    vanish identically, tested exactly modulo a prime).  Returns the rates
    free of higher derivatives and, for the other states, their rates in
    the higher derivatives (written back as ``Dt``), which the caller
    expands through the rates just found.  When no rate is free of them the
    loop has dynamics of its own beyond its integral states
    (:class:`LawInversionError`); a loop singular in its first derivatives
    too.
    """
    jets = {}

    def jet(s, k):
        if k == 0:
            return s
        if (s, k) not in jets:
            jets[s, k] = sympy.Dummy(f"{s}_d{k}")
        return jets[s, k]

    order = {}
    for (s, k), symbol in list(jets.items()):
        order[symbol] = (s, k)
    known = dict(inputs_rates)
    known.update(explicit)

    def rates_of(expr):
        out = {}
        for sym in _symbols_of(expr):
            if sym in block:
                out[sym] = jet(sym, 1)
            elif sym in order:
                s, k = order[sym]
                out[sym] = jet(s, k + 1)
                order[out[sym]] = (s, k + 1)
            elif sym in known:
                out[sym] = known[sym]
        for s in block:
            order.setdefault(jet(s, 1), (s, 1))
        return out

    def to_jets(expr):
        while True:
            inner = _innermost_derivatives(expr)
            if not inner:
                return expr
            expr = _replace_shared(expr, {d: _total_derivative(d.args[0], rates_of(d.args[0])) for d in inner})

    states = sorted(block, key=str)
    first = [jet(s, 1) for s in states]
    for f, s in zip(first, states):
        order[f] = (s, 1)
    equations = [jet(s, 1) - to_jets(block[s]) for s in states]
    label = f"{where}: nested derivative causality in a loop through {_name_states(states, elements)}"
    try:
        solution = solve_sparse_linear(equations, first, label)
        if solution is None:
            solution = solve_linear(_opened(equations, first), first, label)
    except LawInversionError:
        raise LawInversionError(f"{label}: singular in their first derivatives") from None
    residues = Residues()
    higher = [sym for sym, (_, k) in order.items() if k >= 2]
    as_dt = {}
    for sym in higher:
        state, k = order[sym]
        expr = state
        for _ in range(k):
            expr = Dt(expr)
        as_dt[sym] = expr
    resolved, kept = {}, {}
    for s, f in zip(states, first):
        value = solution[f]
        for h in higher:
            if h in value.free_symbols and residues.of(sympy.diff(value, h)) == 0:
                value = value.xreplace({h: 0})
        if value.free_symbols & set(higher):
            kept[s] = value.xreplace(as_dt)
        else:
            resolved[s] = tidy(value)
    if not resolved:
        s, value = next(iter(kept.items()))
        s_h, k = order[next(h for h in higher if h in solution[jet(s, 1)].free_symbols)]
        raise LawInversionError(
            f"{label}: the rate of {s} keeps the derivative of order {k} of {s_h}, so the loop "
            "has dynamics beyond its integral states (not an ODE in them)")
    return resolved, kept


def explicit_rates(raw, inputs_rates, where, *, elements=None, notes=None):
    """The state rates free of ``Dt``: the one place derivative causality is resolved.

    Derivatives of expressions whose states have explicit rates are taken
    first (innermost first).  What remains couples derivatives of states
    whose rates need them.  When those are first derivatives only, they
    form one sparse linear system (:func:`_solve_first_order`).  When some
    are nested (the rate of a state needs the second derivative of states
    whose own rates need first derivatives: derivative causality on a path
    downstream of a derivative-causality loop), the states are split into
    loops (strongly connected through their ``Dt`` terms) and solved
    innermost first: each loop's rates once the loops it needs are
    explicit, so that every higher derivative is the derivative of a true,
    solved rate; a loop nested within itself is solved through the jets of
    its states (:func:`_solve_nested_block`).

    Parameters
    ----------
    raw : dict state -> expression
        Rates after substitution, possibly with ``Dt(g)`` terms.
    inputs_rates : dict symbol -> expression
        Rates of the time-varying symbols that are not states (inputs).
    where : str
    elements : dict state -> str, optional
        The element of each state, named in error messages.
    notes : list, optional
        Appended with a sentence when nested derivative causality was solved.

    Returns
    -------
    dict state -> expression

    Raises
    ------
    LawInversionError
        The derivatives cannot be made explicit (a singular system, or a
        loop with dynamics beyond its integral states); names the states.

    Examples
    --------
    ``x`` and ``z`` both need ``z'`` (a derivative-causality loop); ``w``
    needs ``z''``, the derivative of the loop's solved rate:

    >>> x, z, w, u, du = sympy.symbols("x z w u du")
    >>> rates = explicit_rates({z: u - z + Dt(x - z) / 2, x: -x, w: Dt(Dt(z))}, {u: du}, "demo")
    >>> rates[z]
    (2*u - x - 2*z)/3
    >>> sympy.expand(rates[w] - (2*du - 2*rates[z] + x) / 3)
    0
    """
    states = set(raw)
    elements = elements or {}
    rates = {s: _expand_known(e, states, set(), inputs_rates) for s, e in raw.items()}
    rates = _propagate(rates, states, inputs_rates)
    if not any(_is_nested(e) for e in rates.values()):
        if all(not _derivative_nodes(e) for e in rates.values()):
            return rates
        return _solve_first_order(rates, inputs_rates, where)
    # nested derivatives: the loops of states coupled through their Dt terms, innermost first
    solved_loops = []
    while True:
        pending = {s: e for s, e in rates.items() if _derivative_nodes(e)}
        if not pending:
            break
        graph = nx.DiGraph()
        graph.add_nodes_from(pending)
        for s, e in pending.items():
            for d in _derivative_nodes(e):
                for needed in _symbols_of(d) & set(pending):
                    graph.add_edge(needed, s)
        condensed = nx.condensation(graph)
        explicit = {s: e for s, e in rates.items() if s not in pending}
        for component in condensed.nodes:
            if condensed.in_degree(component):
                continue  # needs a loop not solved yet
            block = {s: pending[s] for s in condensed.nodes[component]["members"]}
            if any(_is_nested(e) for e in block.values()):
                # solved as far as the loop closes at first order; the rest (rates that need the
                # higher derivatives of the states just solved) goes round again
                solved, kept = _solve_nested_block(block, explicit, inputs_rates, where, elements)
                rates.update(kept)
            else:
                solved = _solve_first_order({**explicit, **block}, inputs_rates, where)
                solved = {s: solved[s] for s in block}
            solved_loops.append(sorted(block, key=str))
            rates.update(solved)
        rates = _propagate(rates, states, inputs_rates)
    if notes is not None:
        notes.append("nested derivative causality solved innermost first (" + "; ".join(
            _name_states(loop, elements) for loop in solved_loops)
            + "): higher derivatives taken through the solved rates")
    return rates


class Derivation:
    """The result of :func:`derive`: every variable and rate of a causal model.

    Attributes
    ----------
    values : dict symbol -> expression
        Every algebraic variable in terms of states, inputs, parameters and
        imposed outputs (``Dt`` still unexpanded; use :meth:`expand`).
    raw_rates : dict state -> expression
        The rates as substituted (``Dt`` terms kept).
    rates : dict state -> expression or None
        The explicit rates; None when they could not be made explicit.
    loops, implicit_loops, unresolved, differential
        As returned by :func:`substitute_in_order`: the algebraic loops
        solved, those left implicit, their equations, the loops through a
        time derivative.
    notes : list of str
    intermediates : list of (symbol, expression)
        Named intermediate values the results refer to (large loop solutions).
    """

    def __init__(self, *, values, raw_rates, rates, input_rates, loops, unresolved, differential, notes,
                 implicit_loops=()):
        self.values = values
        self.raw_rates = raw_rates
        self.rates = rates
        self.input_rates = input_rates
        self.loops = loops
        self.implicit_loops = list(implicit_loops)
        self.unresolved = unresolved
        self.differential = differential
        self.notes = notes
        self._derivatives = {}  # every subexpression expanded by expand (through the fixed rates)

    @property
    def intermediates(self):
        """``(intermediate, definition)`` pairs the values and rates refer to, in causal order.

        Empty unless an algebraic loop's solution was too large to write flat
        (:data:`FLAT_LIMIT`) or the values of a chain of substitutions were
        (:data:`CHAIN_FLAT_LIMIT`), time derivatives ``Dt`` included; see
        :mod:`bondgraph.intermediates`.
        """
        return definitions(list(self.values.values()) + list((self.rates or {}).values()))

    @property
    def explicit(self):
        """Rates explicit and no loop left implicit."""
        return self.rates is not None and not self.unresolved

    def expand(self, expr):
        """*expr* with every time derivative taken through the true rates."""
        if self.rates is None:
            raise EquationError("the state rates are implicit: time derivatives cannot be expanded")
        known = dict(self.input_rates)
        known.update(self.rates)
        return expand_time_derivatives(expr, known, self._derivatives)

    def value(self, symbol):
        """The expanded value of a variable (the symbol itself when it is a base symbol)."""
        return self.expand(self.values.get(symbol, symbol))


def derive(rels, *, inputs=(), where="model", derivative_elements=()):
    """Resolve *rels* in causal order: values, rates, loops (see the module docstring).

    Parameters
    ----------
    rels : list of Relation
    inputs : iterable of sympy.Symbol
        Time-varying symbols that are neither states nor computed (input
        signals); their rates are ``Derivative(u(t), t)``.
    where : str
        Used in error messages.
    derivative_elements : sequence of str, optional
        The storage elements in derivative causality, named in the notes.

    Returns
    -------
    Derivation
    """
    values, loops, implicit_loops, unresolved, differential = substitute_in_order(rels, where=where)
    raw = {r.target: r.expr.xreplace(values) for r in rels if r.kind == "rate"}
    known_inputs = input_rates(inputs)
    notes = []
    elements = {r.target: r.element for r in rels if r.kind == "rate"}
    try:
        rates = explicit_rates(raw, known_inputs, f"{where}: state derivatives", elements=elements,
                               notes=notes)
    except LawInversionError as exc:
        rates = None
        notes.append(f"left implicit: {exc}")
    if rates is not None and contains(list(raw.values()), Dt):
        if derivative_elements:
            notes.append("derivative causality (" + ", ".join(derivative_elements)
                         + ") solved: the derivatives of the dependent states form a small linear system")
        else:
            notes.append("derivative causality solved: the derivatives it needs form a small linear system")
    for r in rels:  # a law solved by removing a root holds on one branch (relations.solve_with_condition)
        if getattr(r, "condition", None) is not None:
            notes.append(f"the law of '{r.element}' solved for {r.target} holds only where "
                         f"{r.condition.xreplace(values)}")
    for lp in loops:
        notes.append(f"algebraic loop solved ({len(lp)} variables solved together): {name_variables(lp)}")
    for lp in implicit_loops:
        notes.append(f"algebraic loop left implicit (no unique explicit solution for its {len(lp)} "
                     f"variables): {name_variables(lp)}")
    for lp in differential:
        notes.append("loop through a time derivative left implicit (a DAE; fix the causality "
                     "differently to get an ODE): " + name_variables(lp))
    return Derivation(values=values, raw_rates=raw, rates=rates, input_rates=known_inputs, loops=loops,
                      implicit_loops=implicit_loops, unresolved=unresolved, differential=differential,
                      notes=notes)
