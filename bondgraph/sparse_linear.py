"""Exact sparse elimination of symbolic linear systems.

Algebraic loops of linear relations and the derivatives coupled by
derivative causality are linear systems whose matrices are sparse (each
junction or element touches a few variables).  A dense solve (a symbolic
determinant, a full LU) makes expressions of exponential size on them; here
the system is solved by Gaussian elimination in a sparse pivot order
(fewest entries first, the Markowitz rule restricted to its column), so
that a chain or a star of relations makes a result of linear size, whose
shared subexpressions are shared objects.

Exactness is kept (sympy rationals and symbols, nothing numeric in the
result).  Cancellation is detected without simplifying: every coefficient
carries its value at a random point modulo a 61-bit prime (the
Schwartz-Zippel test); an entry whose value there is zero is zero (with
probability at least 1 - degree / 2**61), and is dropped.  Subexpressions
that are not rational functions (``sqrt``, ``sin``, ...) are taken as
independent unknowns by that test.

Examples
--------
>>> import sympy
>>> x, y, a = sympy.symbols("x y a")
>>> solve_sparse_linear([x + y - a, x - y - 1], [x, y], "example")
{y: a/2 - 1/2, x: a/2 + 1/2}
"""

import hashlib
import heapq
import random

import sympy

from .exceptions import LawInversionError
from .expression_walks import fold_shared
from .intermediates import Intermediate, renamed

__all__ = ["linear_coefficients", "Residues", "solve_sparse_linear", "residue_of_node", "PRIME"]

#: The modulus of the zero test (a Mersenne prime).
PRIME = 2**61 - 1


def _residue_parts(node):
    # the nodes whose residues a node's residue is computed from (Residues._evaluate)
    if isinstance(node, Intermediate):
        return (node.definition,)
    if node.is_Add or node.is_Mul or (node.is_Pow and node.exp.is_Integer):
        return node.args
    return ()


def residue_of_node(node, parts):
    """The residue modulo :data:`PRIME` of an arithmetic *node* from the residues *parts* of its args.

    Numbers (a float as the binary fraction it stands for, exactly), sums,
    products and integer powers; ``None`` where the value does not exist (a
    division by zero, or a part that does not exist); ``NotImplemented`` for
    any other node (a symbol, a function), which the caller values itself.

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> residue_of_node(sympy.Rational(1, 2), []) * 2 % PRIME, residue_of_node(x**-2, [0, -2])
    (1, None)
    """
    if node.is_Rational or node.is_Float:
        q = sympy.Rational(node)
        den = int(q.q) % PRIME
        return None if den == 0 else int(q.p) * pow(den, -1, PRIME) % PRIME
    if not (node.is_Add or node.is_Mul or (node.is_Pow and node.exp.is_Integer)):
        return NotImplemented
    if any(v is None for v in parts):
        return None
    if node.is_Add:
        return sum(parts) % PRIME
    if node.is_Mul:
        product = 1
        for v in parts:
            product = product * v % PRIME
        return product
    base, k = parts[0], int(node.exp)
    if k < 0:
        if base == 0:
            return None
        base, k = pow(base, -1, PRIME), -k
    return pow(base, k, PRIME)


class Residues:
    """Values of expressions at one random point modulo :data:`PRIME`, memoized per subexpression.

    A symbol's value is derived from its name (stable across runs); every
    other atom that is not a rational function of its arguments gets a
    fresh random value.  ``None`` stands for a value that does not exist
    there (a division by zero).

    Examples
    --------
    >>> a, b = sympy.symbols("a b")
    >>> Residues().of((a + b)**2 - a**2 - 2*a*b - b**2)
    0
    """

    def __init__(self, seed=20261221):
        self._memo = {}
        self._random = random.Random(seed)

    @staticmethod
    def _symbol(sym):
        key = f"{sym.name}#{getattr(sym, 'dummy_index', '')}".encode()
        return int.from_bytes(hashlib.sha256(key).digest()[:8], "big") % PRIME

    def of(self, expr):
        """The residue of *expr* (an int in [0, PRIME), or None)."""
        return fold_shared(expr, lambda node, _: self._evaluate(node), _residue_parts, self._memo)

    def _evaluate(self, node):
        memo = self._memo
        if isinstance(node, Intermediate):
            return memo[node.definition]
        if node.is_Symbol:
            return self._symbol(node)
        value = residue_of_node(node, [memo[a] for a in _residue_parts(node)])
        if value is not NotImplemented:
            return value
        return self._random.randrange(1, PRIME)  # not a rational function: an independent unknown


def linear_coefficients(exprs, unknowns):
    """Coefficients and constants of expressions affine in *unknowns*, or None if one is not.

    Parameters
    ----------
    exprs : sequence of sympy.Expr
    unknowns : iterable of sympy.Symbol

    Returns
    -------
    list of (dict unknown -> coefficient, constant), or None

    A named intermediate (:class:`bondgraph.intermediates.Intermediate`)
    whose definition mentions an unknown is split through its definition
    (each once; its large coefficients named again), so that an unknown
    inside a chain of intermediates is found.

    Examples
    --------
    >>> x, y, a = sympy.symbols("x y a")
    >>> linear_coefficients([a*(x + 2*y) + 3], [x, y])
    [({x: a, y: 2*a}, 3)]
    >>> linear_coefficients([x*y], [x, y]) is None
    True
    >>> linear_coefficients([a * Intermediate(x + 2, "w")], [x])
    [({x: a}, 2*a)]
    """
    unknowns = set(unknowns)
    mentions = {}

    def below(n):
        if n in unknowns:
            return ()
        if isinstance(n, Intermediate):  # through its definition only when it mentions an unknown
            return () if n._free.isdisjoint(unknowns) else (n.definition,)
        return n.args

    def mentions_unknown(node):
        return fold_shared(node, lambda n, inside: n in unknowns or any(inside), below, mentions)

    parts = {}

    def split(node):
        # post-order over the nodes that mention an unknown
        stack = [node]
        while stack:
            n = stack[-1]
            if n in parts:
                stack.pop()
                continue
            if not mentions_unknown(n):
                parts[n] = ({}, n)
                stack.pop()
                continue
            if n in unknowns:
                parts[n] = ({n: sympy.S.One}, sympy.S.Zero)
                stack.pop()
                continue
            if isinstance(n, Intermediate):
                if n.definition not in parts:
                    stack.append(n.definition)
                    continue
                stack.pop()
                coefficients, c = parts[n.definition]
                parts[n] = ({u: renamed(k, n.name) for u, k in coefficients.items()}, renamed(c, n.name))
                continue
            if not (n.is_Add or n.is_Mul):
                return None
            pending = [a for a in n.args if a not in parts and mentions_unknown(a)]
            if pending:
                stack.extend(pending)
                continue
            stack.pop()
            if n.is_Add:
                terms, constant = {}, []
                for a in n.args:
                    if not mentions_unknown(a):
                        constant.append(a)
                        continue
                    coefficients, c = parts[a]
                    constant.append(c)
                    for u, k in coefficients.items():
                        terms.setdefault(u, []).append(k)
                parts[n] = ({u: sympy.Add(*ks) for u, ks in terms.items()}, sympy.Add(*constant))
            else:
                inner = [a for a in n.args if mentions_unknown(a)]
                if len(inner) != 1:
                    return None
                factor = sympy.Mul(*[a for a in n.args if a is not inner[0]])
                coefficients, c = parts[inner[0]]
                parts[n] = ({u: factor * k for u, k in coefficients.items()}, factor * c)
        return parts[node]

    out = []
    for expr in exprs:
        if split(expr) is None:
            return None
        out.append(parts[expr])
    return out


def _reciprocal(expr):
    """``1/expr``; a sum is not expanded over (sympy's evaluation asks every term whether it is
    infinite, which walks the whole depth of a nested expression)."""
    if expr.is_Add:
        return sympy.Pow(expr, -1, evaluate=False)
    return 1 / expr


def solve_sparse_linear(equations, unknowns, where, *, residues=None, namer=None):
    """Solve ``equations = 0``, affine in *unknowns*, by sparse exact elimination.

    Updates of an entry are kept as a list of terms and summed once, when
    the entry is used (a row that many eliminations update, the hub of a
    star, is not rebuilt at each of them).  With a *namer*, every
    coefficient and value larger than a few nodes is named as it is made
    (:class:`bondgraph.intermediates.Namer`), so that nothing nests: the
    solution of a chain is a sequence of small definitions.

    Parameters
    ----------
    equations : sequence of sympy.Expr
    unknowns : sequence of sympy.Symbol
    where : str
        Names the system in error messages.
    residues : Residues, optional
        A shared zero test (its memo saves work across calls).
    namer : bondgraph.intermediates.Namer, optional
        Names large coefficients and values (default: nothing is named).

    Returns
    -------
    dict unknown -> expression, or None when an equation is not affine in the unknowns

    Raises
    ------
    LawInversionError
        The system is singular (no unique solution).

    Examples
    --------
    >>> x, y, z = sympy.symbols("x y z")
    >>> solve_sparse_linear([x - y, y - z, z - 2], [x, y, z], "chain")
    {z: 2, y: 2, x: 2}
    >>> solve_sparse_linear([x - y, 2*y - 2*x], [x, y], "singular")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.LawInversionError: singular: the equations are singular in x, y
    """
    unknowns = list(unknowns)
    split = linear_coefficients(equations, unknowns)
    if split is None:
        return None
    residues = residues or Residues()
    name = namer.name if namer is not None else (lambda expr: expr)

    def singular():
        return LawInversionError(f"{where}: the equations are singular in {', '.join(map(str, unknowns))}")

    def value(entry):
        # an entry is [terms, residue]: its terms summed (and named) once, when used
        terms = entry[0]
        if len(terms) != 1 or not terms[0].is_Atom:
            entry[0] = [name(sympy.Add(*terms))]
        return entry[0][0]

    if len(equations) != len(unknowns):
        raise singular()
    rows, constants = [], []
    columns = {u: set() for u in unknowns}
    for i, (coefficients, constant) in enumerate(split):
        row = {}
        for u, k in coefficients.items():
            r = residues.of(k)
            if r == 0:
                continue  # cancels
            if r is None:
                raise singular()
            row[u] = [[k], r]
            columns[u].add(i)
        rows.append(row)
        c = residues.of(constant)
        constants.append([[constant], c] if c != 0 else [[sympy.S.Zero], 0])
    order = {u: k for k, u in enumerate(unknowns)}
    heap = [(len(rows_of), order[u], u) for u, rows_of in columns.items()]
    heapq.heapify(heap)
    done = set()
    pivots = []
    while heap:
        # the sparsest column left, its shortest row (a numeric coefficient preferred: no division)
        count, _, u = heapq.heappop(heap)
        if u in done or count != len(columns[u]):
            continue  # a stale entry of the heap
        if count == 0:
            raise singular()
        r = min(columns[u], key=lambda i: (len(rows[i]), not value(rows[i][u]).is_Number, i))
        pivot_row = rows[r]
        a_entry = pivot_row.pop(u)
        a, a_res = value(a_entry), a_entry[1]
        inverse = pow(a_res, -1, PRIME)
        reciprocal = _reciprocal(a)
        others = [(j, (value(entry), entry[1])) for j, entry in pivot_row.items()]
        c_expr, c_res = value(constants[r]), constants[r][1]
        touched = {j for j, _ in others}
        for j in touched:
            columns[j].discard(r)
        columns[u].discard(r)
        for i in list(columns[u]):
            row = rows[i]
            b_entry = row.pop(u)
            b, b_res = value(b_entry), b_entry[1]
            factor = b if a == 1 else -b if a == -1 else b * reciprocal
            f_res = b_res * inverse % PRIME
            for j, (k, k_res) in others:
                entry = row.get(j)
                new_res = ((entry[1] if entry is not None else 0) - f_res * k_res) % PRIME
                if new_res == 0:
                    if entry is not None:
                        del row[j]
                        columns[j].discard(i)
                    continue
                if entry is None:
                    row[j] = [[-factor * k], new_res]
                else:
                    entry[0].append(-factor * k)
                    entry[1] = new_res
                columns[j].add(i)
            if c_res:
                d_entry = constants[i]
                new_res = (d_entry[1] - f_res * c_res) % PRIME
                if new_res:
                    d_entry[0].append(-factor * c_expr)
                    d_entry[1] = new_res
                else:
                    constants[i] = [[sympy.S.Zero], 0]
        columns[u] = set()
        done.add(u)
        pivots.append((u, a, others, c_expr))
        for j in touched:
            heapq.heappush(heap, (len(columns[j]), order[j], j))
    if len(pivots) != len(unknowns):
        raise singular()
    solution = {}
    for u, a, others, c_expr in reversed(pivots):
        total = sympy.Add(c_expr, *[k * solution[j] for j, (k, _) in others])
        solution[u] = name(-total if a == 1 else total if a == -1 else -total * _reciprocal(a))
    return solution
