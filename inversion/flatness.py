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

import random

import sympy

from bondgraph.elements import to_expression
from bondgraph.exceptions import InversionError

__all__ = ["LieAnalysis", "lie_derivative", "lie_analysis", "linearising_law"]


def lie_derivative(expr, states, rhs):
    """``L_f h = sum_i dh/dx_i f_i``.

    Examples
    --------
    >>> x, v = sympy.symbols("x v")
    >>> lie_derivative(x**2, [x, v], [v, 0])
    2*v*x
    """
    return sympy.Add(*[sympy.diff(expr, s) * f for s, f in zip(states, rhs)])


def _generic_point(expr, rng):
    """Random values for the symbols of *expr*, and for the values and derivatives of its
    undefined functions (``phi(P)``, ``Derivative(phi(P), P)``) taken as generic numbers."""
    point = {s: sympy.Float(rng.uniform(0.5, 2.0)) for s in sorted(expr.free_symbols, key=str)}
    atoms = expr.atoms(sympy.Derivative, sympy.Subs) | expr.atoms(sympy.core.function.AppliedUndef)
    for a in sorted(atoms, key=sympy.default_sort_key):
        point[a] = sympy.Float(rng.uniform(0.5, 2.0))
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

    def __init__(self, states, rhs, inputs, outputs, relative_degrees, derivatives, matrix, rank):
        self.states = list(states)
        self.rhs = list(rhs)
        self.inputs = list(inputs)
        self.outputs = list(outputs)
        self.relative_degrees = relative_degrees
        self.derivatives = derivatives
        self.decoupling_matrix = matrix
        self.decoupling_rank = rank
        ok = all(r is not None for r in relative_degrees)
        self.total_degree = sum(relative_degrees) if ok else None
        full = ok and rank == len(self.outputs) == len(self.inputs)
        self.zero_dynamics_dimension = len(self.states) - self.total_degree if full else None

    @property
    def flat(self):
        """True when the outputs linearise the whole state (no zero dynamics)."""
        return self.zero_dynamics_dimension == 0

    def as_dict(self):
        return {
            "relative_degrees": self.relative_degrees,
            "total_degree": self.total_degree,
            "decoupling_rank": self.decoupling_rank,
            "zero_dynamics_dimension": self.zero_dynamics_dimension,
            "flat": self.flat,
        }


def lie_analysis(states, rhs, inputs, outputs, *, max_order=None):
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
            if any(not _is_zero(sympy.diff(current, u), states + inputs) for u in inputs if current.has(u)):
                degree = k
        degrees.append(degree)
        derivs.append(seq)
        rows.append([sympy.diff(seq[-1], u) for u in inputs] if degree is not None else [0] * len(inputs))
    matrix = sympy.Matrix(rows) if rows else sympy.zeros(0, len(inputs))
    rank = _generic_rank(matrix)
    return LieAnalysis(states, rhs, inputs, outputs, degrees, derivs, matrix, rank)


def _generic_rank(matrix, *, seed=1):
    if matrix.shape[0] == 0 or matrix.shape[1] == 0:
        return 0
    rng = random.Random(seed)
    best = 0
    for _ in range(3):
        point = _generic_point(sympy.Add(*matrix), rng)
        try:
            num = matrix.xreplace(point).evalf()
            best = max(best, num.rank(iszerofunc=lambda x: abs(complex(x)) < 1e-9))
        except (TypeError, ValueError):
            continue
    return best


def linearising_law(analysis, new_inputs=None):
    """The input law that makes ``d^r_i y_i/dt^r_i = w_i`` (input-output linearisation).

    Requires outputs whose top derivatives are affine in the inputs and a
    square, invertible decoupling matrix.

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
        new_inputs = [sympy.Symbol(f"w{i + 1}") for i in range(m)]
    rhs = sympy.Matrix(new_inputs) - sympy.Matrix(b)
    sol = A.LUsolve(rhs)
    return {u: s for u, s in zip(analysis.inputs, sol)}
