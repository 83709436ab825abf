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

from sympy.core.function import AppliedUndef

from bondgraph.derivation import partial_derivative
from bondgraph.elements import to_expression
from bondgraph.exceptions import InversionError
from bondgraph.expression_walks import fold_shared
from bondgraph.intermediates import Intermediate, atoms_within, contains, expand, flat_size, has_intermediates
from bondgraph.sparse_linear import PRIME as SPARSE_PRIME, residue_of_node

__all__ = ["LieAnalysis", "lie_derivative", "lie_analysis", "linearising_law", "is_identically_zero"]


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
    taken as generic numbers, the definitions of named intermediates included.

    Every entry counts on its own: a symbol that cancels in a sum of the
    entries still gets a value.  With *exact*, the values are rationals in
    [0.5, 2] (exact arithmetic where the expressions are rational), otherwise floats.
    """
    exprs = [exprs] if isinstance(exprs, sympy.Basic) else [sympy.sympify(e) for e in exprs]

    def draw():
        if exact:
            return sympy.Rational(rng.randint(500, 2000), 1000)
        return sympy.Float(rng.uniform(0.5, 2.0))

    symbols = set()
    for e in exprs:
        symbols |= e.free_symbols
    atoms = atoms_within(exprs, sympy.Derivative, sympy.Subs, AppliedUndef)
    point = {s: draw() for s in sorted(symbols, key=str)}
    for a in sorted(atoms, key=sympy.default_sort_key):
        point[a] = draw()
    return point


#: Expressions other than rational ones, of at most this many tree nodes written flat, are decided by
#: ``sympy.simplify`` after a numeric screen; larger ones at random points only.
SIMPLIFY_UP_TO = 2000

#: The prime of the modular test of :func:`is_identically_zero` (2**61 - 1, a Mersenne prime: the
#: sparse elimination's, whose node residues it shares).
PRIME = SPARSE_PRIME

#: Each answer "identically zero" given at random points is wrong with probability below this.
ZERO_TEST_ERROR = 1e-20


class _NotRational(Exception):
    """An expression with a function other than integer powers: no modular evaluation."""


class _Singular(Exception):
    """A random point where a denominator of the expression vanishes."""


def _inputs_of(node, point):
    if node in point:
        return ()
    return (node.definition,) if isinstance(node, Intermediate) else node.args


def _modular_value(expr, point):
    """*expr* at *point* (residues mod :data:`PRIME`), through the intermediates, each node once."""

    def value(node, parts):
        if node in point:
            return point[node]
        if isinstance(node, Intermediate):
            return parts[0]
        residue = residue_of_node(node, parts)
        if residue is None:
            raise _Singular
        if residue is NotImplemented:
            raise _NotRational
        return residue

    return fold_shared(expr, value, lambda node: _inputs_of(node, point))


def _degree_bound(expr, atoms):
    """Degrees ``(numerator, denominator)`` of *expr* as the quotient of polynomials its tree
    builds (sums over a common denominator, products, integer powers), each node once."""

    def value(node, parts):
        if node in atoms:
            return 1, 0
        if isinstance(node, Intermediate):
            return parts[0]
        if node.is_Number:
            return 0, 0
        if node.is_Add:
            den = sum(d for _, d in parts)
            return max(n + den - d for n, d in parts), den
        if node.is_Mul:
            return sum(n for n, _ in parts), sum(d for _, d in parts)
        if not (node.is_Pow and node.exp.is_Integer):
            raise _NotRational
        k = int(node.exp)
        n, d = parts[0]
        return (k * n, k * d) if k >= 0 else (-k * d, -k * n)

    return fold_shared(expr, value, lambda node: _inputs_of(node, atoms))


def _float_value(expr, point):
    """*expr* at *point* in 50-digit floats, and the largest magnitude of a term summed on the way."""
    scale = [sympy.Float(0, 50)]

    def value(node, parts):
        if node in point:
            return point[node]
        if isinstance(node, Intermediate):
            return parts[0]
        if node.is_Atom and node.is_number:  # numbers, and constants such as pi and I
            return node.evalf(50)
        if node.is_Add:  # magnitudes as sympy floats: their exponents do not overflow
            scale[0] = max([scale[0]] + [abs(p) for p in parts])
        out = node.func(*parts)
        if isinstance(out, sympy.Expr) and not out.is_Number:
            out = out.evalf(50)  # exp(2.0*I) stays unevaluated otherwise
        return out

    result = fold_shared(expr, value, lambda node: _inputs_of(node, point))
    if not (result.is_number and abs(result).is_finite and scale[0].is_finite):
        raise ValueError("not a finite number")
    return abs(result), scale[0]


def is_identically_zero(expr: sympy.Expr, symbols: Sequence[sympy.Symbol] = (), *, trials: int = 4,
                        seed: int = 0) -> bool:
    """Whether *expr* vanishes for every value of its symbols (and of the model functions in it).

    The expression is first evaluated at random points, through named
    intermediate values (:mod:`bondgraph.intermediates`), each distinct
    node once, never written flat; a nonzero value proves it nonzero.

    * Rational expressions (sums, products, integer powers: every linear
      model, ladders, chains of transformers) are evaluated exactly modulo
      the prime ``p =`` :data:`PRIME`, at points drawn uniformly from
      ``F_p``.  The expression is a quotient ``N/D`` of polynomials of
      degrees bounded by the structure (:func:`_degree_bound`); if it is not
      identically zero, ``N`` is a nonzero polynomial of degree at most
      ``d`` and vanishes at a uniform random point with probability at most
      ``d / p`` (Schwartz-Zippel lemma).  Independent points are drawn until
      that bound, to the power of the number of points, is below
      :data:`ZERO_TEST_ERROR`; a point where a denominator vanishes is drawn
      again.  "Not zero" is always right (a nonzero value is a proof).
    * Other expressions (square roots, exponentials, model functions) are
      evaluated in 50-digit floats at *trials* points in [0.5, 2] and
      called zero when every value is below ``1e-30`` times the largest
      term summed on the way (a numeric judgement, not a proof).

    A small expression of the second kind (at most :data:`SIMPLIFY_UP_TO`
    tree nodes written flat) found zero at the points is then decided by
    ``sympy.simplify`` (one simplify cannot reduce to 0 counts as
    nonzero).  A rational one is not: the modular test is cheaper than
    ``sympy.cancel`` (minutes on a sum of 40 fractions) and, unlike
    ``simplify``, never misses a zero.

    *symbols* is accepted for compatibility and not needed (every symbol
    of the expression gets a value).

    Examples
    --------
    >>> from bondgraph.intermediates import Intermediate
    >>> x, y = sympy.symbols("x y")
    >>> w = Intermediate(sum(x**k / (y + k) for k in range(40)), "w")
    >>> is_identically_zero(w * (x + 1) - w * x - w), is_identically_zero(w - x)
    (True, False)
    >>> is_identically_zero(sympy.sin(x)**2 + sympy.cos(x)**2 - 1)
    True
    """
    if expr == 0:
        return True
    rng = random.Random(seed)
    atoms = set(_generic_point(expr, rng))
    rational = True
    try:
        numerator, denominator = _degree_bound(expr, atoms)
        rational = max(numerator, denominator) < PRIME // 4
    except _NotRational:
        rational = False
    if rational:
        return _zero_modulo_prime(expr, atoms, numerator, rng)
    if not _zero_in_floats(expr, rng, trials):
        return False
    if flat_size([expr], most=SIMPLIFY_UP_TO) <= SIMPLIFY_UP_TO:
        return sympy.simplify(expand(expr) if has_intermediates([expr]) else expr) == 0
    return True


def _zero_modulo_prime(expr, atoms, degree, rng):
    """Whether *expr* is 0 at independent uniform points of ``F_p`` (enough of them for
    :data:`ZERO_TEST_ERROR`: see :func:`is_identically_zero`)."""
    per_point = max(degree, 1) / PRIME
    needed = max(1, int(np.ceil(np.log(ZERO_TEST_ERROR) / np.log(per_point))))
    found, singular = 0, 0
    ordered = sorted(atoms, key=sympy.default_sort_key)
    while found < needed:
        point = {a: rng.randrange(PRIME) for a in ordered}
        try:
            if _modular_value(expr, point):
                return False
            found += 1
        except _Singular:
            singular += 1
            if singular > 20 + 4 * needed:
                raise InversionError(f"an expression of {len(atoms)} symbols is singular at every random "
                                     "point tried: it cannot be tested for zero") from None
    return True


def _zero_in_floats(expr, rng, trials):
    """Whether *expr* is 0, to 50-digit rounding, at *trials* random points in [0.5, 2]."""
    evaluated = 0
    for _ in range(trials):
        point = {a: sympy.Float(v, 50) for a, v in _generic_point(expr, rng).items()}
        try:
            magnitude, scale = _float_value(expr, point)
            nonzero = bool(magnitude > sympy.Float("1e-30", 50) * max(scale, magnitude))
        except (TypeError, ValueError, ZeroDivisionError, OverflowError):
            continue  # not a finite number at this point (a singular point, a branch cut)
        evaluated += 1
        if nonzero:
            return False
    if not evaluated:
        raise InversionError(f"an expression of {len(expr.free_symbols)} symbols cannot be evaluated at any "
                             f"of {trials} random points: it cannot be tested for zero")
    return True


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
        if contains([current], *inputs):  # through named intermediates (sympy's has stops at them)
            degree = 0
        k = 0
        while degree is None and k < max_order:
            k += 1
            current = lie_derivative(current, states, rhs)
            seq.append(current)
            if any(not is_identically_zero(partial_derivative(current, u)) for u in inputs
                   if contains([current], u)):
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
            if not is_identically_zero(partial_derivative(partial_derivative(top, u), u)):
                raise InversionError(f"output derivative {top} is not affine in {u}")
        b.append(top.xreplace(zero))
    if new_inputs is None:
        new_inputs = _fresh_new_inputs(analysis, m)
    rhs = sympy.Matrix(new_inputs) - sympy.Matrix(b)
    sol = A.LUsolve(rhs)
    return {u: s for u, s in zip(analysis.inputs, sol)}
