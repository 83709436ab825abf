"""Names for printing named intermediate values: each one under a name of its own.

An :class:`~bondgraph.intermediates.Intermediate` prints as its name, and a
value substituted again keeps the name of the one it came from, so two
intermediates of one result can print alike.  :class:`IntermediateNames`
gives each a name no other intermediate and no model symbol has: what the
"where" lines of the state equations, of an inverse model and of a report
print, and what their JSON ``intermediates`` lists.

Examples
--------
>>> import sympy
>>> from bondgraph.intermediates import Intermediate
>>> x = sympy.Symbol("x")
>>> w = Intermediate(x**3 + x + 1, "v1")
>>> IntermediateNames([2 * w]).lines
[(_v1, x**3 + x + 1)]
"""

from __future__ import annotations

import sympy

from .intermediates import atoms_within, definitions

__all__ = ["IntermediateNames"]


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
