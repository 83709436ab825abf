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
from bondgraph.intermediates import Intermediate, atoms_within, definitions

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


class IntermediateNames:
    """The named intermediate values *exprs* refer to, each under a name of its own, for printing.

    An :class:`~bondgraph.intermediates.Intermediate` prints as its name
    (``_v12``), and two of them may share one (a value substituted again
    keeps its name), or share it with a model symbol.  When none does, each
    prints as itself; otherwise each is given a plain symbol whose name no
    other intermediate and no symbol or function of *exprs* has (``_v12``,
    else ``_v12_2``, ...).  :meth:`show` writes an expression that way, and
    :attr:`lines` are the definitions written the same way, in causal order
    (each uses only names listed before it): the "where" lines of a report,
    or what a program parses back one by one before the expressions.  Empty
    (and false) for expressions without intermediates; :meth:`show` then
    returns each one unchanged.

    Parameters
    ----------
    exprs : iterable of sympy.Basic
    taken : iterable of str
        Further names the printed text uses (zero-dynamics states...).

    Examples
    --------
    >>> from bondgraph.intermediates import Intermediate
    >>> x, y = sympy.symbols("x y")
    >>> w = Intermediate(x**2 + y, "v1")
    >>> e = 2 * Intermediate(w + x, "v1") + 1
    >>> named = IntermediateNames([e])
    >>> [(str(name), definition) for name, definition in named.lines]
    [('_v1', x**2 + y), ('_v1_2', _v1 + x)]
    >>> named.show(e), named.text()
    (2*_v1_2 + 1, [['_v1', 'x**2 + y'], ['_v1_2', '_v1 + x']])
    >>> bool(IntermediateNames([x + 1])), IntermediateNames([x + 1]).show(x + 1)
    (False, x + 1)
    """

    def __init__(self, exprs, taken=()):
        exprs = list(exprs)
        pairs = definitions(exprs)
        #: intermediate -> what it prints as (itself, or a plain symbol when names clash)
        self.symbols: dict[sympy.Basic, sympy.Symbol] = {}
        #: ``(what it prints as, definition written so)``, in causal order
        self.lines: list[tuple[sympy.Symbol, sympy.Basic]] = []
        self._order = [w for w, _ in pairs]
        self._replace: dict[sympy.Basic, sympy.Symbol] = {}
        if not pairs:
            return
        used = set(taken)
        for e in exprs:
            used |= {s.name for s in e.free_symbols}
        used |= {type(f).__name__ for f in atoms_within(exprs, sympy.core.function.AppliedUndef)}
        names = []
        for w, _ in pairs:
            base = str(w)
            name, k = base, 1
            while name in used:
                k += 1
                name = f"{base}_{k}"
            used.add(name)
            names.append(name)
        if all(name == str(w) for name, (w, _) in zip(names, pairs)):
            self.symbols = {w: w for w, _ in pairs}  # each prints as itself: nothing to replace
            self.lines = list(pairs)
            return
        # a clash: every intermediate replaced by a plain symbol (all of them, so that replacing
        # never looks into a definition)
        self._replace = {w: sympy.Symbol(name) for name, (w, _) in zip(names, pairs)}
        self.symbols = dict(self._replace)
        self.lines = [(self._replace[w], definition.xreplace(self._replace)) for w, definition in pairs]

    def __bool__(self):
        return bool(self.symbols)

    def show(self, expr):
        """*expr* with each intermediate written as it prints here."""
        return expr.xreplace(self._replace) if self._replace else expr

    def lines_for(self, exprs):
        """The :attr:`lines` of the intermediates *exprs* (some of those named here) refer to."""
        if not self.symbols:
            return []
        needed = {w for w, _ in definitions(exprs)}
        return [line for w, line in zip(self._order, self.lines) if w in needed]

    def text(self, show=sympy.sstr):
        """``[[name, definition text], ...]`` in causal order (the JSON form; *show* writes the text)."""
        if show is sympy.sstr:
            return [[str(symbol), self.sstr(symbol, definition)] for symbol, definition in self.lines]
        return [[str(symbol), show(definition)] for symbol, definition in self.lines]

    def sstr(self, symbol, definition):
        """``sympy.sstr(definition)`` of one of :attr:`lines`, written once (the text and the JSON share it)."""
        texts = self.__dict__.setdefault("_texts", {})
        text = texts.get(symbol)
        if text is None:
            text = texts[symbol] = sympy.sstr(definition)
        return text

    def latex_names(self):
        """What each intermediate prints as -> its LaTeX (``\\mathtt{\\_v12}``), for :func:`latex_expression`."""
        return {symbol: r"\mathtt{" + str(symbol).replace("_", r"\_") + "}" for symbol, _ in self.lines}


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
