"""Relations, the ports an element sees, and the solving of constitutive laws.

A :class:`Relation` is one computed variable of a causal model: ``target =
expr`` (kind ``"alg"``) or ``d target/dt = expr`` (kind ``"rate"``).  Each
element builds its own relations (see ``Element.relations``) from the
:class:`Port` views of its bonds: a port gives the element its effort and
its flow *in the element's own sign convention*, so that the constitutive
laws never see the direction the user drew the bond in:

* passive elements (R, C, I, fields), detectors and junction-less ports use
  the power-in convention: the flow into the element is ``+f`` when the bond
  points at the element and ``-f`` when it points away;
* sources use the power-out convention (``+f`` when the bond leaves them);
* a TF or GY has a power-in port ``1`` and a power-out port ``2``.

Efforts are never sign-corrected (the convention is on flows only).

Examples
--------
>>> from bondgraph import BondGraph, Se, R, C, OneJunction, assign_causality
>>> bg = BondGraph("rc"); bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
>>> _ = bg.connect("u", "J"); _ = bg.connect("J", "R1")
>>> _ = bg.connect("C1", "J")      # C1 at the tail: it delivers power
>>> ca = assign_causality(bg)
>>> for rel in bg.element("C1").relations(ports_of(ca, "C1")): print(rel)
dq_C1/dt = -f_b3
e_b3 = q_C1/C1
"""

from collections import OrderedDict

import sympy

from .exceptions import LawInversionError
from .expressions import check_expression_size

__all__ = ["Dt", "Relation", "Port", "ports_of", "solve_one", "solve_with_condition", "solve_linear",
           "inverted_law"]


class Dt(sympy.Function):
    """Placeholder for the time derivative of its argument (expanded later)."""

    nargs = 1


class Relation:
    """``target = expr`` (kind ``"alg"``) or ``d target/dt = expr`` (``"rate"``).

    Attributes
    ----------
    target : sympy.Symbol
    expr : sympy.Expr
    kind : {"alg", "rate"}
    element : str
        The element that owns the relation.
    condition : sympy.Boolean or None
        Where *expr* satisfies the law it was solved from (None: everywhere).

    Examples
    --------
    >>> x, u = sympy.symbols("x u")
    >>> Relation(x, Dt(u) + x, "rate", "C1").dependencies() == {u: 0, x: 1}
    True
    """

    __slots__ = ("target", "expr", "kind", "element", "condition")

    def __init__(self, target, expr, kind, element, condition=None):
        self.target = target
        self.expr = expr if isinstance(expr, sympy.Basic) else sympy.Integer(expr)
        self.kind = kind
        self.element = element
        #: where ``expr`` is the solution of the element's law (a sympy
        #: Boolean, or None where it is everywhere): see :func:`solve_with_condition`
        self.condition = condition

    def dependencies(self):
        """Mapping symbol -> order (0, +1 for a rate, -1 inside ``Dt``)."""
        base = 1 if self.kind == "rate" else 0
        deps = {s: base for s in self.expr.free_symbols}
        for d in self.expr.atoms(Dt):
            for s in d.args[0].free_symbols:
                deps[s] = base - 1
        return deps

    def __str__(self):
        lhs = f"d{self.target}/dt" if self.kind == "rate" else str(self.target)
        return f"{lhs} = {self.expr}"

    __repr__ = __str__


class Port:
    """One bond as an element sees it, in the element's sign convention.

    Attributes
    ----------
    element : str
    port : str
        The port name (``""`` on a one-port, ``"1"``/``"2"`` on TF and GY).
    bond : Bond
    sign : int
        ``+1`` when the bond points the way of the element's convention at
        this port, ``-1`` otherwise.
    effort, flow : sympy.Expr
        The port's effort (``e_<bond>``) and flow (``sign * f_<bond>``).
    """

    __slots__ = ("element", "port", "bond", "sign", "effort", "_flow", "_causality")

    def __init__(self, element, bond, sign, causality):
        self.element = element
        self.port = bond.port_at(element)
        self.bond = bond
        self.sign = sign
        self.effort = bond.effort
        self._flow = None
        self._causality = causality

    @property
    def flow(self):
        if self._flow is None:
            self._flow = self.bond.flow if self.sign > 0 else -self.bond.flow
        return self._flow

    def receives(self, var):
        """Whether the element receives ``"effort"`` or ``"flow"`` on this port."""
        return self._causality.receives(self.element, self.bond.name, var)

    def set_effort(self, expr):
        """The relation computing this port's effort."""
        return Relation(self.bond.effort, expr, "alg", self.element)

    def set_flow(self, expr):
        """The relation computing this port's flow (the bond's flow, sign-corrected)."""
        return Relation(self.bond.flow, expr if self.sign > 0 else -expr, "alg", self.element)

    def set(self, var, expr):
        """:meth:`set_effort` or :meth:`set_flow` by name."""
        return self.set_effort(expr) if var == "effort" else self.set_flow(expr)

    def variable(self, var):
        """The port's ``"effort"`` or ``"flow"`` (sign-corrected)."""
        return self.effort if var == "effort" else self.flow


def ports_of(causality, name):
    """The :class:`Port` views of element *name*'s bonds under *causality*."""
    bg = causality.graph
    element = bg.element(name)
    return [Port(name, bond, element.port_sign(bond), causality) for bond in bg.bonds_of(name)]


# ------------------------------------------------------------- law solving


def solve_one(equation, unknown, where):
    """Solve ``equation = 0`` for one unknown; a unique solution valid everywhere is required.

    A solution that satisfies the law only on part of its domain (a square
    root solved by squaring) is refused here: callers that can carry the
    condition use :func:`solve_with_condition`.

    Examples
    --------
    >>> e, f, r, u = sympy.symbols("e f r u")
    >>> solve_one(e - r*f, f, "element 'R1'")
    e/r
    >>> solve_one(e - f**2, f, "element 'R2'")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.LawInversionError: element 'R2': the law cannot be inverted uniquely for f (2 solutions: -sqrt(e), sqrt(e))
    >>> solve_one(f - sympy.sqrt(u), u, "element 'V'")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.LawInversionError: element 'V': u = f**2 satisfies the law only where f >= 0
    """
    solution, condition = solve_with_condition(equation, unknown, where)
    if condition is not None:
        raise LawInversionError(f"{where}: {unknown} = {solution} satisfies the law only where {condition}")
    return solution


def solve_with_condition(equation, unknown, where):
    """Solve ``equation = 0`` for one unknown: the solution and where it satisfies the law.

    Returns ``(solution, condition)``: *condition* is None when the solution
    satisfies the law wherever both are defined (a law linear in the
    unknown, or one whose solution is checked at sample points), else a
    sympy Boolean.  A law that holds the unknown inside a root (a square
    root, ``x**(3/2)``...) is solved by isolating the root: ``c0 + c1*T =
    0`` with ``T = g**(p/q)``, ``q`` even, gives ``T = -c0/c1``, right only
    where ``c1 != 0`` and ``-c0/c1 >= 0`` (a root is never negative), then
    ``g = (-c0/c1)**(q/p)`` is solved the same way.  So the orifice law
    ``f = sqrt(u)*a*sqrt(e)`` gives ``u = f**2/(a**2*e)`` where
    ``f/(a*sqrt(e)) >= 0``.

    Raises
    ------
    LawInversionError
        No unique solution (``abs`` or an even power of the unknown: two
        branches), the unknown inside several roots, or a solution that
        does not satisfy the law.

    Examples
    --------
    >>> e, f, a, u = sympy.symbols("e f a u")
    >>> solve_with_condition(f - sympy.sqrt(u)*a*sympy.sqrt(e), u, "element 'valve'")
    (f**2/(a**2*e), Ne(a*sqrt(e), 0) & (f/(a*sqrt(e)) >= 0))
    >>> solve_with_condition(e - a*f, f, "element 'R1'")
    (e/a, None)
    >>> solve_with_condition(f - u**sympy.Rational(3, 2), u, "element 'V'")
    (f**(2/3), f >= 0)
    """
    if not equation.has(unknown):
        raise LawInversionError(f"{where}: the law does not involve {unknown}, it cannot be solved for it")
    a = sympy.diff(equation, unknown)
    if a != 0 and unknown not in a.free_symbols:
        # linear in the unknown: no need for the general solver
        return -equation.xreplace({unknown: 0}) / a, None
    root = _isolated_root(equation, unknown, where)
    if root is not None:
        term, slope, value = root
        inner, inner_condition = solve_with_condition(term.base - value ** (1 / term.exp), unknown, where)
        parts = [sympy.Ge(value, 0)]
        if not (slope.is_number and slope != 0):
            parts.append(sympy.Ne(-slope if slope.could_extract_minus_sign() else slope, 0))
        if inner_condition is not None:
            parts.append(inner_condition)
        return inner, sympy.And(*parts)
    # a budget before the general solver: it hangs on bombs and odd powers
    check_expression_size(equation, where, max_exponent=5, error=LawInversionError)
    try:
        sols = sympy.solve(equation, unknown, dict=False)
    except (NotImplementedError, ValueError, TypeError) as exc:
        raise LawInversionError(f"{where}: cannot solve the law for {unknown} ({exc})") from None
    if len(sols) != 1:
        raise LawInversionError(
            f"{where}: the law cannot be inverted uniquely for {unknown} "
            f"({len(sols)} solutions: {', '.join(map(str, sols)) or 'none'})"
        )
    (solution,) = sols
    if not _satisfies(equation, unknown, solution):
        raise LawInversionError(
            f"{where}: {unknown} = {solution} does not satisfy the law everywhere, and where it does "
            f"cannot be stated: write the law solved for {unknown}")
    return solution, None


def _satisfies(equation, unknown, solution):
    """Whether *solution* substituted back makes *equation* vanish at sample points.

    The points give every other symbol a value in [0.5, 2] (where roots and
    logarithms are real); a point where either side is not a finite number
    says nothing.
    """
    residual = equation.xreplace({unknown: solution})
    symbols = sorted(residual.free_symbols, key=sympy.default_sort_key)
    for k in range(3):
        point = {s: sympy.Rational(1, 2) + sympy.Rational(3 * ((7 * j + 3 * k) % 11), 22)
                 for j, s in enumerate(symbols)}
        try:
            value = complex(residual.xreplace(point).evalf(30))
            scale = abs(complex(solution.xreplace(point).evalf(30))) + 1.0
        except (TypeError, ValueError, ArithmeticError):
            continue
        if value != value or abs(value) == float("inf") or scale != scale:
            continue
        if abs(value) > 1e-12 * scale:
            return False
    return True


def _isolated_root(equation, unknown, where):
    """``(T, c1, -c0/c1)`` when *equation* is ``c0 + c1*T`` with the unknown only in the root ``T``.

    ``T`` is the one outermost power of exponent ``p/q`` (``q`` even)
    holding the unknown; None when there is none.  The unknown inside
    several roots, or not only inside the root, is refused: solving could
    give a solution of another branch.
    """
    roots = [p for p in equation.atoms(sympy.Pow) if p.has(unknown) and p.exp.is_Rational
             and not p.exp.is_Integer and p.exp.q % 2 == 0]
    outer = [x for x in roots if not any(o != x and o.has(x) for o in roots)]
    if not outer:
        return None
    r = sympy.Dummy("r")
    reduced = equation.xreplace({outer[0]: r}) if len(outer) == 1 else equation
    slope = sympy.diff(reduced, r)
    if len(outer) != 1 or reduced.has(unknown) or slope.has(r) or slope == 0:
        shown = ", ".join(map(str, sorted(outer, key=sympy.default_sort_key)))
        raise LawInversionError(f"{where}: the law holds {unknown} inside {shown} (not as c0 + c1*root): "
                                f"solving it for {unknown} could give a solution of another branch; "
                                f"write the law solved for {unknown}")
    return outer[0], slope, -reduced.xreplace({r: 0}) / slope


def solve_linear(equations, unknowns, where):
    """Solve a small system linear in *unknowns* (falls back to sympy.solve).

    Examples
    --------
    >>> x, y = sympy.symbols("x y")
    >>> solve_linear([x + y - 3, x - y - 1], [x, y], "test")
    {x: 2, y: 1}
    """
    if len(equations) == 1 and len(unknowns) == 1:
        return {unknowns[0]: solve_one(equations[0], unknowns[0], where)}
    try:
        A, b = sympy.linear_eq_to_matrix(equations, unknowns)
    except (ValueError, TypeError, sympy.PolynomialError, NotImplementedError):
        A = None  # not linear in the unknowns: the general solver below
    if A is not None:
        if A.shape[0] != A.shape[1] or A.det() == 0:
            raise LawInversionError(
                f"{where}: the equations are singular in {', '.join(map(str, unknowns))}"
            )
        sol = A.LUsolve(b)
        return {u: s for u, s in zip(unknowns, sol)}
    for equation in equations:
        check_expression_size(equation, where, max_exponent=5, error=LawInversionError)
    try:
        sols = sympy.solve(equations, unknowns, dict=True)
    except (NotImplementedError, ValueError, TypeError) as exc:
        raise LawInversionError(f"{where}: cannot solve for {', '.join(map(str, unknowns))} ({exc})") from None
    if len(sols) != 1:
        raise LawInversionError(
            f"{where}: no unique solution for {', '.join(map(str, unknowns))} ({len(sols)} found)"
        )
    return sols[0]


#: Inverted laws, keyed on the law's content (never on an element object,
#: so a changed law can never get an old inverse back).
_INVERTED: OrderedDict[object, object] = OrderedDict()
_INVERTED_MAX = 4096


def inverted_law(key, compute):
    """``compute()`` once per content *key* (a hashable tuple of sympy objects)."""
    try:
        value = _INVERTED[key]
    except KeyError:
        value = compute()
        _INVERTED[key] = value
        if len(_INVERTED) > _INVERTED_MAX:
            _INVERTED.popitem(last=False)
        return value
    _INVERTED.move_to_end(key)
    return value
