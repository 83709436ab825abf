"""Relative degrees by Lie derivatives, decoupling matrix, linearising law.

This is the analytic route to the structure of a model: it works for any
output ``h(x)`` (not only power variables) and checks the path orders of
:mod:`inversion.paths` independently.

Examples
--------
>>> import sympy
>>> x1, x2, u = sympy.symbols("x1 x2 u")
>>> ld = lie_analysis([x1, x2], [x2, -x1 + u], [u], [x1])
>>> ld.relative_degrees, ld.decoupling_rank
([2], 1)
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from typing import Any

import numpy as np
import sympy

from bondgraph.derivation import partial_derivative
from bondgraph.elements import to_expression
from bondgraph.exceptions import InversionError

__all__ = ["LieAnalysis", "lie_derivative", "lie_analysis", "linearising_law"]


def lie_derivative(expr: sympy.Expr, states: Sequence[sympy.Symbol],
                   rhs: Sequence[sympy.Expr]) -> sympy.Expr:
    """``L_f h = sum_i dh/dx_i f_i``.

    Examples
    --------
    >>> x, v = sympy.symbols("x v")
    >>> lie_derivative(x**2, [x, v], [v, 0])
    2*v*x
    """
    return sympy.Add(*[partial_derivative(expr, s) * f for s, f in zip(states, rhs)])


def _generic_point(exprs, rng, *, exact=False):
    """Random values for every symbol of *exprs* (an expression or a sequence of them), and for
    the values and derivatives of their undefined functions (``phi(P)``, ``Derivative(phi(P), P)``)
    taken as generic numbers.

    Every entry counts on its own: a symbol that cancels in a sum of the
    entries still gets a value.  With *exact*, the values are rationals in
    [0.5, 2] (exact arithmetic where the expressions are rational), otherwise floats.
    """
    exprs = [exprs] if isinstance(exprs, sympy.Basic) else [sympy.sympify(e) for e in exprs]

    def draw():
        if exact:
            return sympy.Rational(rng.randint(500, 2000), 1000)
        return sympy.Float(rng.uniform(0.5, 2.0))

    symbols, atoms = set(), set()
    for e in exprs:
        symbols |= e.free_symbols
        atoms |= e.atoms(sympy.Derivative, sympy.Subs) | e.atoms(sympy.core.function.AppliedUndef)
    point = {s: draw() for s in sorted(symbols, key=str)}
    for a in sorted(atoms, key=sympy.default_sort_key):
        point[a] = draw()
    return point


def _is_zero(expr, symbols, *, trials=4, seed=0):
    """Numeric-then-exact test that an expression vanishes identically."""
    if expr == 0:
        return True
    rng = random.Random(seed)
    for _ in range(trials):
        point = _generic_point(expr, rng)
        try:
            val = complex(expr.xreplace(point).evalf())
        except (TypeError, ValueError):
            continue
        if abs(val) > 1e-9 * (1 + abs(val)):
            return False
    return sympy.simplify(expr) == 0


class LieAnalysis:
    """Relative degrees and decoupling of outputs ``y = h(x)`` of ``dx/dt = f(x, u)``.

    Attributes
    ----------
    relative_degrees : list of int or None
        None when no derivative of the output ever depends on an input.
    derivatives : list of list of sympy.Expr
        ``h, L_f h, ..., L_f^r h`` for each output (the last depends on u).
    decoupling_matrix : sympy.Matrix
        ``d(L_f^r_i h_i)/du_j``.
    decoupling_rank : int
        Generic rank (numeric at random points, exact when small).
    total_degree : int or None
    zero_dynamics_dimension : int or None
        ``n - sum r_i`` when the decoupling matrix has full rank.
    """

    def __init__(self, states: Sequence[sympy.Symbol], rhs: Sequence[sympy.Expr],
                 inputs: Sequence[sympy.Symbol], outputs: Sequence[sympy.Expr],
                 relative_degrees: list[int | None], derivatives: list[list[sympy.Expr]],
                 matrix: sympy.Matrix, rank: int) -> None:
        self.states = list(states)
        self.rhs = list(rhs)
        self.inputs = list(inputs)
        self.outputs = list(outputs)
        self.relative_degrees = relative_degrees
        self.derivatives = derivatives
        self.decoupling_matrix = matrix
        self.decoupling_rank = rank
        ok = all(r is not None for r in relative_degrees)
        self.total_degree = sum(relative_degrees) if ok else None  # type: ignore[arg-type]  # ok: no None in it
        full = ok and rank == len(self.outputs) == len(self.inputs)
        self.zero_dynamics_dimension = len(self.states) - self.total_degree if full else None  # type: ignore[operator]  # full implies ok: an int

    @property
    def flat(self) -> bool:
        """True when the outputs linearise the whole state (no zero dynamics)."""
        return self.zero_dynamics_dimension == 0

    def as_dict(self) -> dict[str, Any]:
        return {
            "relative_degrees": self.relative_degrees,
            "total_degree": self.total_degree,
            "decoupling_rank": self.decoupling_rank,
            "zero_dynamics_dimension": self.zero_dynamics_dimension,
            "flat": self.flat,
        }


def lie_analysis(states: Sequence[sympy.Symbol], rhs: Sequence[sympy.Expr],
                 inputs: Sequence[sympy.Symbol], outputs: Sequence[sympy.Expr | str], *,
                 max_order: int | None = None) -> LieAnalysis:
    """Relative degrees of *outputs* by repeated Lie derivatives.

    Parameters
    ----------
    states : list of sympy.Symbol
    rhs : list of sympy.Expr
        ``dx/dt`` (may depend on the inputs in any way).
    inputs : list of sympy.Symbol
    outputs : list of sympy.Expr
        Functions of the states.

    Returns
    -------
    LieAnalysis
    """
    states = list(states)
    n = len(states)
    max_order = n if max_order is None else max_order
    inputs = list(inputs)
    degrees, derivs, rows = [], [], []
    for h in outputs:
        h = to_expression(h, "output")
        seq = [h]
        degree = None
        current = h
        if any(current.has(u) for u in inputs):
            degree = 0
        k = 0
        while degree is None and k < max_order:
            k += 1
            current = lie_derivative(current, states, rhs)
            seq.append(current)
            if any(not _is_zero(partial_derivative(current, u), states + inputs) for u in inputs if current.has(u)):
                degree = k
        degrees.append(degree)
        derivs.append(seq)
        rows.append([partial_derivative(seq[-1], u) for u in inputs] if degree is not None else [0] * len(inputs))
    matrix = sympy.Matrix(rows) if rows else sympy.zeros(0, len(inputs))
    rank = _generic_rank(matrix)
    return LieAnalysis(states, rhs, inputs, outputs, degrees, derivs, matrix, rank)


def _rank_at(matrix):
    """Rank of a matrix of numbers: exact when every entry is rational, else by SVD.

    Returns None when an entry is not a finite number (the point is singular).
    """
    entries = list(matrix)
    if all(e.is_Rational for e in entries):
        return matrix.rank()
    values = np.empty(matrix.shape, dtype=complex)
    for k, e in enumerate(entries):
        if not e.is_number:
            raise InversionError(f"decoupling matrix entry {e} is not a number at a random point")
        try:
            values.flat[k] = complex(e.evalf(30))
        except (TypeError, ValueError):
            return None  # zoo, nan: a singular point
    if not np.all(np.isfinite(values)):
        return None
    singular = np.linalg.svd(values, compute_uv=False)
    return int(np.sum(singular > 1e-10 * max(singular.max(initial=0.0), 1e-300)))


def _generic_rank(matrix, *, seed=1, trials=3):
    """Generic rank of a symbolic matrix: the largest rank at a few random points.

    Every free symbol and undefined function of every entry gets a random
    rational value (seeded); the rank at each point is exact for rational
    entries and by singular values otherwise.  A point where an entry is
    not finite is skipped; if every point is, :class:`InversionError`.

    Examples
    --------
    >>> a = sympy.Symbol("a")
    >>> _generic_rank(sympy.Matrix([[a, 0], [0, -a]]))   # the entries cancel in their sum
    2
    """
    if matrix.shape[0] == 0 or matrix.shape[1] == 0:
        return 0
    rng = random.Random(seed)
    full = min(matrix.shape)
    best, evaluated = 0, 0
    for _ in range(trials):
        point = _generic_point(list(matrix), rng, exact=True)
        rank = _rank_at(matrix.xreplace(point))
        if rank is None:
            continue
        evaluated += 1
        best = max(best, rank)
        if best == full:
            break
    if not evaluated:
        raise InversionError(
            f"the decoupling matrix {matrix.tolist()} is not finite at any of {trials} random points: "
            "its rank cannot be found"
        )
    return best


def _fresh_new_inputs(analysis, count):
    """Symbols ``w1, w2, ...`` for the new inputs, each renamed ``w1_``, ``w1__``, ... while a
    symbol of the model (a state, an input, a parameter) has its name: a user's ``w1`` must stay
    the user's, not become the new input."""
    taken = {str(s) for s in [*analysis.states, *analysis.inputs, *analysis.decoupling_matrix.free_symbols]}
    taken |= {str(s) for seq in analysis.derivatives for e in seq for s in e.free_symbols}
    names = []
    for i in range(count):
        name = f"w{i + 1}"
        while name in taken:
            name += "_"
        taken.add(name)
        names.append(sympy.Symbol(name))
    return names


def linearising_law(analysis: LieAnalysis, new_inputs: Sequence[sympy.Symbol] | None = None,
                    ) -> dict[sympy.Symbol, sympy.Expr]:
    """The input law that makes ``d^r_i y_i/dt^r_i = w_i`` (input-output linearisation).

    Requires outputs whose top derivatives are affine in the inputs and a
    square, invertible decoupling matrix.  The new inputs are *new_inputs*,
    or by default the symbols ``w1, w2, ...`` (one per output), each named
    ``w1_`` (``w1__``, ...) instead when the model has a symbol of that name.

    Returns
    -------
    dict input symbol -> expression of states and the new inputs ``w``.

    Examples
    --------
    >>> x1, x2, u = sympy.symbols("x1 x2 u")
    >>> law = linearising_law(lie_analysis([x1, x2], [x2, -x1 + u], [u], [x1]))
    >>> law[u]
    w1 + x1
    """
    A = analysis.decoupling_matrix
    m = len(analysis.inputs)
    if A.shape != (m, m) or analysis.decoupling_rank < m:
        raise InversionError(
            f"the decoupling matrix has rank {analysis.decoupling_rank} for {m} inputs: "
            "no linearising law"
        )
    zero = {u: 0 for u in analysis.inputs}
    b = []
    for seq in analysis.derivatives:
        top = seq[-1]
        for u in analysis.inputs:
            if not _is_zero(sympy.diff(top, u, 2), analysis.states + analysis.inputs):
                raise InversionError(f"output derivative {top} is not affine in {u}")
        b.append(top.xreplace(zero))
    if new_inputs is None:
        new_inputs = _fresh_new_inputs(analysis, m)
    rhs = sympy.Matrix(new_inputs) - sympy.Matrix(b)
    sol = A.LUsolve(rhs)
    return {u: s for u, s in zip(analysis.inputs, sol)}
