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

__all__ = ["Dt", "Relation", "Port", "ports_of", "solve_one", "solve_linear", "inverted_law"]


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

    Examples
    --------
    >>> x, u = sympy.symbols("x u")
    >>> Relation(x, Dt(u) + x, "rate", "C1").dependencies() == {u: 0, x: 1}
    True
    """

    __slots__ = ("target", "expr", "kind", "element")

    def __init__(self, target, expr, kind, element):
        self.target = target
        self.expr = expr if isinstance(expr, sympy.Basic) else sympy.Integer(expr)
        self.kind = kind
        self.element = element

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
    """Solve ``equation = 0`` for one unknown; a unique explicit solution is required.

    Examples
    --------
    >>> e, f, r = sympy.symbols("e f r")
    >>> solve_one(e - r*f, f, "element 'R1'")
    e/r
    >>> solve_one(e - f**2, f, "element 'R2'")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.LawInversionError: element 'R2': the law cannot be inverted uniquely for f (2 solutions: -sqrt(e), sqrt(e))
    """
    if not equation.has(unknown):
        raise LawInversionError(f"{where}: the law does not involve {unknown}, it cannot be solved for it")
    a = sympy.diff(equation, unknown)
    if a != 0 and unknown not in a.free_symbols:
        # linear in the unknown: no need for the general solver
        return -equation.xreplace({unknown: 0}) / a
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
    return sols[0]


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
_INVERTED = OrderedDict()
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
