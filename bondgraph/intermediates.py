"""Named intermediate values: results of linear size that do not nest without bound.

The exact solution of a long algebraic chain (a resistive ladder of hundreds
of cells) is a continued fraction: written flat it nests a few levels per
cell, past what sympy can traverse, and every sympy operation on it (the
assumption queries made by each ``Mul`` and ``Pow``) walks its whole depth.
The sparse elimination (:mod:`bondgraph.sparse_linear`) therefore names the
large coefficients and values it makes: an :class:`Intermediate` is a sympy
symbol standing for its *definition*, an expression of the model's symbols
and of earlier intermediates.  A result then refers to a few intermediates,
and :func:`definitions` lists those it needs, in causal order (each
definition uses only intermediates listed before it): the local assignments
of generated code, the "where" lines of a report.

An intermediate behaves as its definition wherever the value matters:
``free_symbols`` are its definition's (so the parameters and states an
expression uses are found), ``diff`` differentiates through it, ``xreplace``
and ``subs`` of a symbol it depends on substitute into it (naming the
substituted definition again when it stays large, so that the result keeps
linear size), and numeric evaluation evaluates it.  Each of these walks the
intermediates in causal order, never recursively through the chain, so a
chain of thousands of intermediates is fine.  :func:`expand` writes an
expression flat, for consumers that want flat expressions when they are
small (:func:`flat_size` says how large they would be).

Examples
--------
>>> import sympy
>>> a, b, x = sympy.symbols("a b x")
>>> w = Intermediate(a*x + b, "w1")
>>> expr = 2*w + 1
>>> expr.free_symbols == {a, b, x}
True
>>> sympy.diff(expr, x)
2*a
>>> expr.xreplace({a: 3, b: 0, x: 2})
13
>>> expand(expr)
2*a*x + 2*b + 1
>>> [(str(v), d) for v, d in definitions([expr])]
[('_w1', a*x + b)]
"""

from __future__ import annotations

import threading
from collections.abc import Iterable

import sympy

from .expression_walks import distinct_nodes, fold_shared

__all__ = ["Intermediate", "Namer", "definitions", "has_intermediates", "local_assignments", "xreplace_all",
           "expand", "flat_size", "partial_derivative", "substitute", "atoms_within", "contains", "smaller_than", "renamed", "renamed_arguments",
           "name_shared"]

#: Expressions with more tree nodes than this are named by :class:`Namer`.
NAME_FROM = 12

_active = threading.local()


def _unknown_facts():
    from sympy.core.assumptions import _assume_defined

    symbol = sympy.Dummy("template")
    for fact in sorted(_assume_defined):
        getattr(symbol, "is_" + fact)
    return symbol._assumptions


_UNKNOWN_FACTS = _unknown_facts()


def smaller_than(expr, limit):
    """Whether the tree of *expr* has fewer than *limit* nodes (counting stops at the limit).

    An intermediate counts as one node (its definition is not walked).

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> smaller_than(x + 1, 4), smaller_than(x**2 + x + 1, 4)
    (True, False)
    """
    for count, _ in enumerate(sympy.preorder_traversal(expr)):
        if count >= limit:
            return False
    return True


class Intermediate(sympy.Dummy):
    """A symbol standing for its *definition* (see the module docstring).

    Parameters
    ----------
    definition : sympy.Expr
        An expression of model symbols and of earlier intermediates.
    name : str
        What it prints as (with sympy's leading underscore of dummies).

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> w = Intermediate(x**2 + 1, "w")
    >>> w.definition, (3*w).free_symbols, (3*w).diff(x)
    (x**2 + 1, {x}, 6*x)
    """

    def __new__(cls, definition, name="w"):
        obj = super().__new__(cls, name)
        # nothing is assumed of an intermediate: every fact is unknown (None); copied from one
        # symbol that sympy asked them all once, instead of deduced again for each new symbol
        obj._assumptions = _UNKNOWN_FACTS.copy()
        obj.definition = sympy.sympify(definition)
        obj._free = frozenset(obj.definition.free_symbols)
        obj._uses = tuple(obj.definition.atoms(Intermediate))
        obj._derivatives = {}
        obj._numeric = {}
        return obj

    def __reduce__(self):
        return (type(self), (self.definition, self.name))

    @property
    def free_symbols(self):
        return set(self._free)

    def closure(self):
        """This intermediate and every one its definition uses, in causal order."""
        seen = {self}
        stack = [self]
        while stack:
            for w in stack.pop()._uses:
                if w not in seen:
                    seen.add(w)
                    stack.append(w)
        return sorted(seen, key=lambda w: w.dummy_index)

    # ------------------------------------------------------------ substitution
    def xreplace(self, rule, hack2=False):
        return self._xreplace(rule)[0]

    def _xreplace(self, rule):
        if self in rule:
            return rule[self], True
        if not rule or not isinstance(rule, dict):
            # an empty rule; or a rule that cannot list its keys (sympy's Transform, a filter
            # that simplify uses on whole expressions): the intermediate is left as a symbol
            return self, False
        memos = getattr(_active, "memos", None)
        if memos is None:
            memos = _active.memos = {}
        memo = memos.get(id(rule))
        if memo is not None and self in memo:
            return memo[self]
        symbols_only = all(type(k) is sympy.Symbol for k in rule)
        if memo is None and not _may_change(self, rule, symbols_only):
            return self, False
        outermost = memo is None
        if outermost:
            memo = memos[id(rule)] = {}
        try:
            for w in self.closure():
                if w in memo:
                    continue
                if w in rule:
                    memo[w] = (rule[w], True)
                elif not _may_change(w, rule, symbols_only):
                    memo[w] = (w, False)
                else:
                    value, changed = w.definition._xreplace(rule)
                    memo[w] = (renamed(value, w.name), True) if changed else (w, False)
            return memo[self]
        finally:
            if outermost:
                del memos[id(rule)]

    def _eval_subs(self, old, new):
        if old in self._free or isinstance(old, Intermediate):
            return self._xreplace({old: new})[0]
        return None

    # ------------------------------------------------------------ calculus
    def _eval_derivative(self, s):
        if s not in self._free:
            return sympy.S.Zero
        if s in self._derivatives:  # the inner intermediates' derivatives, met while taking an outer one
            return self._derivatives[s]
        for w in self.closure():
            if s not in w._derivatives:
                d = partial_derivative(w.definition, s) if s in w._free else sympy.S.Zero
                w._derivatives[s] = renamed(d, f"{w.name}_d{s.name}")  # _v3_dt, _v3_dp_m0: by what
        return self._derivatives[s]

    def _eval_derivative_n_times(self, s, n):
        # the default loop over _eval_derivative (a symbol's own shortcut says 0)
        return sympy.Basic._eval_derivative_n_times(self, s, n)

    def _eval_evalf(self, prec):
        if self._free:
            return None
        if prec in self._numeric:
            return self._numeric[prec]
        for w in self.closure():
            if prec not in w._numeric:
                w._numeric[prec] = w.definition.evalf(prec)
        return self._numeric[prec]


def _may_change(w, rule, symbols_only):
    """Whether replacing by *rule* may change the value of *w* (a necessary condition)."""
    free = w._free
    if symbols_only:
        if len(free) < len(rule):
            return any(s in rule for s in free)
        return any(k in free for k in rule)
    for k in rule:
        if isinstance(k, Intermediate) or not isinstance(k, sympy.Basic):
            return True
        needs = k.free_symbols
        if not needs or needs <= free:
            return True
    return False


def renamed(expr, name):
    """*expr* itself when small (or already an intermediate), else a new intermediate *name* for it.

    What a substitution into a definition gives back: the result keeps the
    name of the intermediate it came from.

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> renamed(x + 1, "w"), str(renamed(sum(sympy.symbols("a0:12")) * x, "w"))
    (x + 1, '_w')
    """
    if isinstance(expr, Intermediate) or smaller_than(expr, NAME_FROM):
        return expr
    return Intermediate(expr, name)


class Namer:
    """Names large expressions ``w1, w2, ...`` as they are made (see :func:`Namer.name`).

    Parameters
    ----------
    prefix : str
    limit : int
        Expressions of at most this many tree nodes are left as they are.
    visible : tuple of types
        Expressions containing one of these stay unnamed (what later steps
        look for, such as the toolkit's time derivatives ``Dt``).

    Examples
    --------
    >>> x, y = sympy.symbols("x y")
    >>> namer = Namer()
    >>> namer.name(x + 1)
    x + 1
    >>> w = namer.name(sum(sympy.symbols("a0:9")) * x + y)
    >>> isinstance(w, Intermediate), str(w)
    (True, '_w1')
    """

    def __init__(self, prefix="w", limit=NAME_FROM, visible=()):
        self.prefix = prefix
        self.limit = limit
        self.visible = tuple(visible)
        self.count = 0
        self.named: list[Intermediate] = []  # every intermediate made, in order

    def name(self, expr):
        """*expr* itself when it has at most ``limit`` tree nodes, else a new :class:`Intermediate`."""
        if expr.is_Atom or smaller_than(expr, self.limit) or (self.visible and expr.has(*self.visible)):
            return expr
        self.count += 1
        named = Intermediate(expr, f"{self.prefix}{self.count}")
        self.named.append(named)
        return named


def definitions(exprs: Iterable[sympy.Basic]):
    """``(intermediate, definition)`` of every intermediate *exprs* need, in causal order.

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> w1 = Intermediate(x + 1, "w1"); w2 = Intermediate(w1**2 + w1, "w2")
    >>> [str(w) for w, _ in definitions([w2 - x])]
    ['_w1', '_w2']
    """
    found = set()
    for w in _outermost(exprs):
        if w not in found:
            found.update(w.closure())
    return [(w, w.definition) for w in sorted(found, key=lambda w: w.dummy_index)]


def _outermost(exprs):
    """The intermediates *exprs* refer to directly, each shared subexpression visited once
    (sympy's ``atoms`` visits a subexpression once per occurrence)."""
    return [node for node in distinct_nodes(exprs, _stop_at_intermediates) if isinstance(node, Intermediate)]


def _stop_at_intermediates(node):
    return () if isinstance(node, Intermediate) else node.args


def _through_definitions(node):
    return (node.definition,) if isinstance(node, Intermediate) else node.args


def has_intermediates(exprs: Iterable[sympy.Basic]) -> bool:
    """Whether any of *exprs* refers to an intermediate.

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> has_intermediates([x + 1]), has_intermediates([Intermediate(x + 1, "w")])
    (False, True)
    """
    return bool(_outermost(exprs))


def atoms_within(exprs: Iterable[sympy.Basic], *types: type) -> set[sympy.Basic]:
    """The subexpressions of *exprs* of the given *types*, the definitions of intermediates included.

    ``expr.atoms(sympy.Derivative)`` stops at a named intermediate (a symbol
    to sympy) and walks a shared subexpression once per occurrence; this
    looks through every intermediate into its definition and visits each
    distinct node once.  Without *types*, the atoms (symbols, numbers) are
    returned, intermediates excepted.

    Examples
    --------
    >>> x = sympy.Symbol("x"); f = sympy.Function("f")(x)
    >>> w = Intermediate(f.diff(x) + x**2 + 1, "w")
    >>> (2 * w).atoms(sympy.Derivative), atoms_within([2 * w], sympy.Derivative)
    (set(), {Derivative(f(x), x)})
    """
    found = set()
    for node in distinct_nodes(exprs, _through_definitions):
        if types:
            if isinstance(node, types):
                found.add(node)
        elif node.is_Atom and not isinstance(node, Intermediate):
            found.add(node)
    return found


def contains(exprs: Iterable[sympy.Basic], *patterns: sympy.Basic | type) -> bool:
    """Whether any of *exprs* contains one of *patterns* (subexpressions or types), through intermediates.

    ``expr.has`` for expressions that may refer to named intermediates: it
    looks into their definitions, each distinct node once.

    Examples
    --------
    >>> x, u = sympy.symbols("x u")
    >>> w = Intermediate(u * x**2 + x + 1, "w")
    >>> (w + 1).has(u), contains([w + 1], u), contains([w], sympy.Pow)
    (False, True, True)
    """
    types = tuple(p for p in patterns if isinstance(p, type))
    wanted = {p for p in patterns if not isinstance(p, type)}
    for node in distinct_nodes(exprs, _through_definitions):
        if node in wanted or (types and isinstance(node, types)):
            return True
    return False


def xreplace_all(exprs, rule):
    """``[e.xreplace(rule) for e in exprs]`` with the intermediates they share substituted once, so
    that the results share them too (separate calls would make a copy of each per expression).

    Examples
    --------
    >>> x, y = sympy.symbols("x y")
    >>> w = Intermediate(x**2 + x + 1, "w")
    >>> a, b = xreplace_all([w + 1, 2 * w], {x: y})
    >>> a.atoms(Intermediate) == b.atoms(Intermediate) != {w}
    True
    """
    memos = getattr(_active, "memos", None)
    if memos is None:
        memos = _active.memos = {}
    memos[id(rule)] = {}
    try:
        return [e.xreplace(rule) for e in exprs]
    finally:
        del memos[id(rule)]


def renamed_arguments(args, exprs, prefix="_a"):
    """*args* and *exprs* with every argument replaced by a plain symbol ``_a0, _a1, ...``, in one pass.

    What ``sympy.lambdify`` needs before it is given intermediates as local
    assignments: with a :class:`sympy.Dummy` argument it renames the
    arguments itself, one expression at a time, which gives each expression
    its own copy of the intermediates (no longer the ones assigned), and
    names them after sympy's global dummy counter (so the printed order of a
    sum's terms, hence the rounding, would depend on what ran before).  The
    new names avoid every symbol name of *exprs*; *args* may nest lists.

    Returns
    -------
    (list, list)
        The renamed arguments (nested as given) and expressions.

    Examples
    --------
    >>> x, y = sympy.Dummy("x"), sympy.Symbol("y")
    >>> renamed_arguments([x, [y]], [x + y])
    ([_a0, [_a1]], [_a0 + _a1])
    """
    exprs = list(exprs)
    taken = {s.name for e in exprs for s in e.free_symbols}
    rule = {}

    def rename(arg):
        if isinstance(arg, (list, tuple)):
            return [rename(a) for a in arg]
        name = f"{prefix}{len(rule)}"
        while name in taken:
            name = "_" + name
        rule[arg] = sympy.Symbol(name)
        return rule[arg]

    args = [rename(a) for a in args]
    return args, xreplace_all(exprs, rule)


def local_assignments(exprs, default=False):
    """The ``cse`` argument of ``sympy.lambdify`` for *exprs*: their intermediates as the
    generated function's local assignments, in causal order; *default* when they have none.

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> w = Intermediate(x**2 + x + 1, "w")
    >>> sympy.lambdify([x], [w + 1, w * x], cse=local_assignments([w + 1, w * x]))(2.0)
    [8.0, 14.0]
    """
    if not has_intermediates(exprs):
        return default
    return lambda given: (definitions(given), list(given))


def name_shared(exprs, *, prefix="s", limit=NAME_FROM):
    """*exprs* with every large subexpression they share named (an :class:`Intermediate`).

    A chain of substitutions that uses each value more than once (the inverse
    of a resistive ladder: each cell's current uses the next cell's voltage
    twice) builds expressions whose shared structure is linear in the chain
    but whose trees, as sympy walks and prints them, double at each step.
    Each distinct subexpression that more than one parent (or expression)
    refers to and that has more than *limit* tree nodes (its named parts
    counted as one) becomes an intermediate, children first, so that the
    result written with its intermediates (:func:`definitions`) is linear in
    the shared structure.  Existing intermediates, applied functions of time
    (``y(t)``) and their derivatives are kept as they are.  Each distinct
    node is visited once.

    Parameters
    ----------
    exprs : iterable of sympy.Basic
    prefix : str
        The intermediates print as ``_<prefix>1``, ``_<prefix>2``, ...
    limit : int

    Returns
    -------
    list of sympy.Basic

    Examples
    --------
    >>> x, y = sympy.symbols("x y")
    >>> e = x
    >>> for k in range(30):
    ...     e = (e + k) * (e - y)
    >>> (named,) = name_shared([e])
    >>> flat_size([e], most=10**6) > 10**6, len(definitions([named])) < 30
    (True, True)
    >>> expand(named) == e
    True
    """
    exprs = list(exprs)
    stop = (Intermediate, sympy.Derivative, sympy.core.function.AppliedUndef)

    def below(node):
        return () if isinstance(node, stop) else node.args

    parents: dict[sympy.Basic, int] = {}
    for node in distinct_nodes(exprs, below):
        for arg in set(below(node)):
            parents[arg] = parents.get(arg, 0) + 1
    for expr in exprs:
        parents[expr] = parents.get(expr, 0) + 1
    count = 0
    memo: dict[sympy.Basic, tuple[sympy.Basic, int]] = {}

    def rebuilt(node, parts):
        nonlocal count
        if isinstance(node, stop) or not parts:
            return node, (0 if isinstance(node, Intermediate) else 1)
        args = [p for p, _ in parts]
        new = node.func(*args) if any(a is not b for a, b in zip(args, node.args)) else node
        size = 1 + sum(s for _, s in parts)
        if size > limit and parents.get(node, 0) > 1 and not new.is_Atom:
            count += 1
            return Intermediate(new, f"{prefix}{count}"), 1
        return new, size

    return [fold_shared(expr, rebuilt, below, memo)[0] for expr in exprs]


def expand(expr):
    """*expr* written flat (every intermediate replaced by its expanded definition).

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> expand(Intermediate(x + 1, "w") * x)
    x*(x + 1)
    """
    return substitute([expr], {})[0]


def substitute(exprs, rule):
    """``expr.xreplace(rule)`` of each of *exprs*, with every intermediate written flat.

    Examples
    --------
    >>> x, y = sympy.symbols("x y")
    >>> substitute([Intermediate(x + y, "w") + 1], {y: 2})
    [x + 3]
    """
    exprs = list(exprs)
    flat = dict(rule)
    for w, definition in definitions(exprs):
        flat[w] = definition.xreplace(flat)
    return [e.xreplace(flat) for e in exprs]


def flat_size(exprs, *, most=None):
    """The number of tree nodes of *exprs* written flat (counting stops past *most*).

    Computed on the shared structure, each subexpression once, without
    writing anything flat.

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> w = Intermediate(x + 1, "w")
    >>> flat_size([w * w]), flat_size([(x + 1) * (x + 1)])
    (5, 5)
    """
    sizes: dict[sympy.Basic, int] = {}
    total = 0

    def size(node, parts):
        return (0 if isinstance(node, Intermediate) else 1) + sum(parts)

    for expr in exprs:
        fold_shared(expr, size, _through_definitions, sizes)
        total += sizes[expr]
        if most is not None and total > most:
            return total
    return total


def partial_derivative(expr, s):
    """``d expr / d s``, differentiating only the parts of *expr* that contain *s*.

    Sums term by term, products by the product rule over the factors that
    contain *s* (each other factor is left as it is), integer powers by the
    power rule; anything else by ``sympy.diff``.  sympy's own product rule
    differentiates every factor of a product: the product of the ratios of
    a chain of thousands of transformers is quadratic to differentiate that
    way, linear here.

    Examples
    --------
    >>> x, y = sympy.symbols("x y")
    >>> partial_derivative(3*x**2*y + y - 2/x, x)
    6*x*y + 2/x**2
    >>> partial_derivative(y*(x + 1)**3*sympy.sin(x*y), x)
    y**2*(x + 1)**3*cos(x*y) + 3*y*(x + 1)**2*sin(x*y)
    """
    if s not in expr.free_symbols:
        return sympy.S.Zero
    if expr == s:
        return sympy.S.One
    if expr.is_Add:
        return sympy.Add(*[partial_derivative(term, s) for term in expr.args])
    if expr.is_Mul:
        args = expr.args
        return sympy.Add(*[sympy.Mul(*args[:i], *args[i + 1:]) * partial_derivative(f, s)
                           for i, f in enumerate(args) if s in f.free_symbols])
    if expr.is_Pow and expr.exp.is_Integer:
        return expr.exp * expr.base ** (expr.exp - 1) * partial_derivative(expr.base, s)
    return sympy.diff(expr, s)
