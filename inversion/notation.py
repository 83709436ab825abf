"""How derivatives of the outputs are printed: sympy's form, primes or dots.

An inverse model holds its outputs as functions of time and their
derivatives as sympy ``Derivative`` objects; printed as they are they read
``Derivative(y(t), (t, 2))``.  Engineers write ``y''`` or a double dot.
:func:`format_expression` and :func:`latex_expression` print an expression
in the notation asked for, and :func:`set_derivative_notation` chooses the
one that ``str()`` and the notebook display of inverse models and reports
use (``"sympy"``, the default, keeps the text parsable by sympy).

Results of long chains refer to named intermediate values
(:mod:`bondgraph.intermediates`); :class:`IntermediateNames` gives each one
a printable name that nothing else in the text has, and the definitions to
print after the results ("where" lines), in causal order.

Examples
--------
>>> import sympy
>>> from bondgraph import t
>>> y = sympy.Function("y")(t)
>>> format_expression(2 * y.diff(t, 2) + y.diff(t), "prime")
"y' + 2*y''"
>>> format_expression(y.diff(t, 2), "dot") == "y" + chr(0x308)   # y with a combining double dot
True
>>> latex_expression(y.diff(t, 2), "dot")
'\\\\ddot{y}'
"""

from contextlib import contextmanager

import sympy

from bondgraph.elements import t
from bondgraph.exceptions import ModelError
from bondgraph.intermediate_names import IntermediateNames
from bondgraph.intermediates import Intermediate

__all__ = ["NOTATIONS", "set_derivative_notation", "derivative_notation", "get_derivative_notation",
           "format_expression", "latex_expression", "IntermediateNames", "where_lines"]

#: the notations :func:`format_expression` knows
NOTATIONS = ("sympy", "prime", "dot")

_current = {"notation": "sympy"}
_DOTS = {1: "\u0307", 2: "\u0308", 3: "\u20db", 4: "\u20dc"}
_LATEX_DOTS = {1: r"\dot", 2: r"\ddot", 3: r"\dddot", 4: r"\ddddot"}


def _check(notation):
    if notation not in NOTATIONS:
        raise ModelError(f"derivative notation must be one of {', '.join(NOTATIONS)} (got {notation!r})")
    return notation


def set_derivative_notation(notation):
    """Choose how ``str()`` and notebooks print derivatives: ``"sympy"``, ``"prime"`` or ``"dot"``.

    Returns the previous notation.

    Examples
    --------
    >>> previous = set_derivative_notation("prime")
    >>> get_derivative_notation()
    'prime'
    >>> _ = set_derivative_notation(previous)
    """
    previous = _current["notation"]
    _current["notation"] = _check(notation)
    return previous


def get_derivative_notation():
    """The notation in force (see :func:`set_derivative_notation`)."""
    return _current["notation"]


@contextmanager
def derivative_notation(notation):
    """Context manager: print derivatives in *notation* inside the block.

    Examples
    --------
    >>> with derivative_notation("dot"):
    ...     get_derivative_notation()
    'dot'
    """
    previous = set_derivative_notation(notation)
    try:
        yield
    finally:
        set_derivative_notation(previous)


def _order(derivative):
    return int(sum(c for v, c in derivative.variable_count if v == t))


def _derivative_name(base, order, notation):
    if order == 0:
        return base
    if notation == "prime":
        return base + "'" * order if order <= 3 else f"{base}^({order})"
    if order in _DOTS and len(base) == 1:
        return base + _DOTS[order]
    return f"{base}^({order})" if order > 1 else f"{base}_dot"


def _latex_name(base, order, notation):
    from sympy.printing.latex import latex

    core = latex(sympy.Symbol(base))
    if order == 0:
        return core
    if notation == "prime":
        return core + "'" * order if order <= 3 else f"{core}^{{({order})}}"
    if order in _LATEX_DOTS:
        return f"{_LATEX_DOTS[order]}{{{core}}}"
    return f"{core}^{{({order})}}"


def _time_functions(expr):
    return [f for f in expr.atoms(sympy.core.function.AppliedUndef) if f.args == (t,)]


def _opaque(expr):
    """*expr* with each intermediate it refers to replaced by a plain symbol of the same name, and that
    mapping (the replacements below then never look into a definition)."""
    found = expr.atoms(Intermediate)  # the outermost ones: sympy does not look into them
    if not found:
        return expr, {}
    plain = {w: sympy.Symbol(str(w)) for w in found}
    return expr.xreplace(plain), plain


def _named(expr, notation, namer):
    """*expr* with every ``y(t)`` and derivative replaced by a symbol named by *namer*."""
    expr, _ = _opaque(sympy.sympify(expr))
    mapping = {}
    for d in expr.atoms(sympy.Derivative):
        if isinstance(d.expr, sympy.core.function.AppliedUndef) and d.expr.args == (t,):
            mapping[d] = sympy.Symbol(namer(d.expr.func.__name__, _order(d), notation))
    derivatives_done = expr.xreplace(mapping)
    plain = {f: sympy.Symbol(namer(f.func.__name__, 0, notation)) for f in _time_functions(derivatives_done)}
    return derivatives_done.xreplace(plain)


def format_expression(expr, notation=None):
    """Text of *expr* with output derivatives in *notation* (default: the one in force).

    ``"sympy"`` is ``str(expr)``; ``"prime"`` writes ``y``, ``y'``, ``y''``;
    ``"dot"`` writes ``ẏ``, ``ÿ`` (combining dots, for one-letter names;
    ``v_dot``, ``v^(2)`` otherwise).
    """
    notation = _check(notation or get_derivative_notation())
    if notation == "sympy":
        return str(expr)
    return str(_named(expr, notation, _derivative_name))


def latex_expression(expr, notation=None, names=None):
    """LaTeX of *expr* with output derivatives as dots (``\\dot{y}``) or primes (``y'``).

    *names* maps symbols to the LaTeX they print as (see :meth:`IntermediateNames.latex_names`).
    """
    from sympy.printing.latex import latex

    notation = _check(notation or get_derivative_notation())
    if notation == "sympy":
        return latex(sympy.sympify(expr), symbol_names=dict(names or {}))
    expr, plain = _opaque(sympy.sympify(expr))
    names = {plain.get(k, k): v for k, v in (names or {}).items()}
    mapping = {}
    for d in expr.atoms(sympy.Derivative):
        if isinstance(d.expr, sympy.core.function.AppliedUndef) and d.expr.args == (t,):
            mapping[d] = sympy.Symbol(f"_bgi_latex_{len(mapping)}")
    names = {**names,
             **{sym: _latex_name(d.expr.func.__name__, _order(d), notation) for d, sym in mapping.items()}}
    replaced = expr.xreplace(mapping)
    for f in _time_functions(replaced):
        sym = sympy.Symbol(f"_bgi_latex_{len(names)}")
        names[sym] = _latex_name(f.func.__name__, 0, notation)
        replaced = replaced.xreplace({f: sym})
    return latex(replaced, symbol_names=names)


def where_lines(named, exprs, indent="  "):
    """The "where" lines of a text that prints *exprs* through *named* (none when they need no intermediate).

    Parameters
    ----------
    named : IntermediateNames
    exprs : iterable of sympy.Basic
        The expressions printed (their intermediates among those of *named*).
    indent : str

    Examples
    --------
    >>> from bondgraph.intermediates import Intermediate
    >>> x = sympy.Symbol("x")
    >>> e = 2 * Intermediate(x**3 + x + 1, "v1")
    >>> where_lines(IntermediateNames([e]), [e])
    ['  where (in this order)', '    _v1 = x**3 + x + 1']
    """
    lines = named.lines_for(exprs)
    if not lines:
        return []
    if get_derivative_notation() == "sympy":  # str(expr): the text the JSON has too, written once
        def show(symbol, definition):
            return named.sstr(symbol, definition)
    else:
        def show(symbol, definition):
            return format_expression(definition)
    return [f"{indent}where (in this order)"] + [f"{indent}  {symbol} = {show(symbol, definition)}"
                                                 for symbol, definition in lines]
