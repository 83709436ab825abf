"""Walks over sympy expressions that visit each distinct subexpression once.

sympy's own walks (``atoms``, ``has``, ``free_symbols``, ``xreplace``) visit
an expression as the tree it prints as: a subexpression shared by many
parents is visited once per occurrence.  The solutions of linear loops and
the derivatives of nested derivative causality share subexpressions so much
that their trees are exponentially larger than the expressions themselves.
The two walks here visit a directed acyclic graph instead, without
recursion (so depth is bounded only by memory):

* :func:`distinct_nodes`: each distinct node once, for collecting things;
* :func:`fold_shared`: a value for each distinct node from the values of
  its children (post-order), for rebuilding or measuring.

Both take an optional *children* function (default: ``node.args``) so that
a caller can look through a node (a named intermediate into its
definition) or stop at it (return no children).

Examples
--------
>>> import sympy
>>> x, y = sympy.symbols("x y")
>>> shared = x + y
>>> expr = sympy.sin(shared) * sympy.cos(shared)
>>> len(list(distinct_nodes([expr])))        # x, y, x + y, sin, cos, the product
6
>>> fold_shared(expr, lambda node, values: 1 + sum(values))   # the tree's size
9
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

import sympy

__all__ = ["distinct_nodes", "fold_shared"]


def _arguments(node: sympy.Basic) -> Sequence[sympy.Basic]:
    return node.args


def distinct_nodes(exprs: Iterable[sympy.Basic],
                   children: Callable[[sympy.Basic], Iterable[sympy.Basic]] | None = None) -> Iterator[sympy.Basic]:
    """Each distinct subexpression of *exprs* once (in no particular order).

    Parameters
    ----------
    exprs : iterable of sympy.Basic
    children : callable, optional
        ``children(node)``: the nodes to visit below *node* (default its
        ``args``; return ``()`` to stop there).

    Yields
    ------
    sympy.Basic

    Examples
    --------
    >>> import sympy
    >>> x = sympy.Symbol("x")
    >>> len(list(distinct_nodes([(x + 1) ** 2 + (x + 1)])))
    6
    """
    below = _arguments if children is None else children
    seen: set[sympy.Basic] = set()
    stack = list(exprs)
    while stack:
        node = stack.pop()
        if node in seen:
            continue
        seen.add(node)
        yield node
        stack.extend(below(node))


def fold_shared(expr: sympy.Basic, value: Callable[[sympy.Basic, list[Any]], Any],
                children: Callable[[sympy.Basic], Sequence[sympy.Basic]] | None = None,
                memo: dict[sympy.Basic, Any] | None = None) -> Any:
    """``value(node, values of its children)`` for each distinct node of *expr*, children first.

    Parameters
    ----------
    expr : sympy.Basic
    value : callable
        ``value(node, child_values) -> anything``, called once per distinct
        node, after every child's value is known.
    children : callable, optional
        ``children(node)``: a sequence of the nodes whose values *node*'s
        value needs (default its ``args``; ``()`` for a node valued alone).
    memo : dict, optional
        Values already known (and, after the call, every value computed):
        share one dict between calls on expressions that share nodes.

    Returns
    -------
    The value of *expr*.

    Examples
    --------
    >>> import sympy
    >>> x = sympy.Symbol("x")
    >>> fold_shared(sympy.sin(x) + x, lambda node, values: max(values, default=0) + 1)
    3
    """
    below = _arguments if children is None else children
    known: dict[sympy.Basic, Any] = {} if memo is None else memo
    stack = [expr]
    while stack:
        node = stack[-1]
        if node in known:
            stack.pop()
            continue
        parts = below(node)
        pending = [a for a in parts if a not in known]
        if pending:
            stack.extend(pending)
            continue
        stack.pop()
        known[node] = value(node, [known[a] for a in parts])
    return known[expr]
