"""Text and expression helpers shared by the code generators.

The Python generator (:mod:`inversion.codegen`), the C generator
(:mod:`inversion.ccodegen`) and the sampled-law generator
(:mod:`inversion.sampled_law`) put user text into generated sources only
through these helpers (one line, clipped, escaped), check the size of what
they print with one limit, and prepare expressions the same way.

Examples
--------
>>> import sympy
>>> clip_text("two\\nlines")
'two lines'
>>> print(docstring_literal(['say "hi"']))
\"\"\"say \\"hi\\"
\"\"\"
>>> check_expression_size([sympy.Symbol("x") + 1], "demo")
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import sympy

from bondgraph.exceptions import CodegenError

__all__ = ["MAX_EXPRESSION_NODES", "MAX_TEXT", "PRINTER_SETTINGS", "clip_text", "escape_docstring_line",
           "docstring_literal", "text_lines", "check_expression_size", "integral_floats", "c_double_literal"]

#: Largest expression code is generated for: nodes of the expression trees
#: of all results together (sympy ``preorder_traversal`` count, shared
#: subtrees counted each time they appear; the definitions of named
#: intermediates counted once each).
MAX_EXPRESSION_NODES = 100_000

#: User text (names, descriptions, units) quoted in generated sources at most.
MAX_TEXT = 300

#: Settings of the Python printers.  Terms and factors are printed in sympy's own
#: (deterministic) order of the arguments: sorting them for display ("order" left at its
#: default) took most of the printing time of long sums and products, for nothing.
PRINTER_SETTINGS = {"fully_qualified_modules": True, "inline": True, "allow_unknown_functions": False,
                    "order": "none"}


def clip_text(text: object, limit: int = MAX_TEXT) -> str:
    """*text* on one line (every kind of line break becomes a space), at most *limit* characters.

    Examples
    --------
    >>> clip_text("a\\u2028b"), clip_text("x" * 5, limit=3)
    ('a b', 'xxx...')
    """
    text = " ".join(str(text).splitlines())
    return text if len(text) <= limit else text[:limit] + "..."


def escape_docstring_line(line: str) -> str:
    """*line* with quotes, backslashes and non-printable characters escaped (letters kept).

    Examples
    --------
    >>> print(escape_docstring_line('a"b\\\\c\\x00é'))
    a\\"b\\\\c\\x00é
    """
    out = []
    for ch in line:
        if ch in '\\"':
            out.append("\\" + ch)
        elif ch.isprintable() and ch.isascii() or ch.isalnum():
            out.append(ch)
        elif ord(ch) < 0x100:
            out.append(f"\\x{ord(ch):02x}")
        elif ord(ch) < 0x10000:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(f"\\U{ord(ch):08x}")
    return "".join(out)


def docstring_literal(lines: Sequence[str], indent: str = "") -> str:
    """A triple-quoted literal of *lines*: quotes, backslashes and non-printables escaped.

    Examples
    --------
    >>> print(docstring_literal(["First.", "", "More."], "    "))
        \"\"\"First.
    <BLANKLINE>
        More.
        \"\"\"
    """
    escaped = [escape_docstring_line(line) for line in lines] or [""]
    text = "\n".join([escaped[0]] + [indent + line if line else "" for line in escaped[1:]])
    return f'{indent}"""{text}\n{indent}"""'


def text_lines(text: object) -> list[str]:
    """User text as docstring lines, each clipped (every kind of line break splits).

    Examples
    --------
    >>> text_lines("one\\r\\ntwo")
    ['one', 'two']
    """
    return [clip_text(line) for line in str(text).splitlines()] or [""]


def check_expression_size(exprs: Iterable[sympy.Basic], where: str, limit: int = MAX_EXPRESSION_NODES) -> None:
    """Refuse *exprs* with more than *limit* tree nodes together (counting stops at the limit).

    Raises
    ------
    CodegenError
        Naming *where* and the limit; also for an expression nested too
        deeply to traverse.

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> check_expression_size([x + 1], "demo")
    >>> check_expression_size([x + 1], "demo", limit=2)
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.CodegenError: demo: the expressions are too large for code generation (more than 2 \
nodes, inversion.codegen.MAX_EXPRESSION_NODES)
    """
    count = 0
    try:
        for expr in exprs:
            for _ in sympy.preorder_traversal(expr):
                count += 1
                if count > limit:
                    raise CodegenError(
                        f"{where}: the expressions are too large for code generation (more than "
                        f"{limit} nodes, inversion.codegen.MAX_EXPRESSION_NODES)")
    except RecursionError:
        raise CodegenError(f"{where}: an expression is nested too deeply for code generation") from None


def integral_floats(expr: sympy.Expr, keep: Mapping[sympy.Basic, sympy.Basic] | None = None) -> sympy.Expr:
    """Floats with integral values as integers (``1.0*x`` becomes ``x``: one operation less).

    *keep* maps each named intermediate to itself: the rewriting stops at
    them (their definitions are rewritten on their own), so the result
    refers to the same intermediates.

    sympy's ``xreplace`` takes a float for unchanged when it equals its
    integer (``Float(2.0) == 2``), so with the sympy in use the floats stay
    as they are: the generated code (and the bit-identical results of the
    case study's controller) depends on that; changing it changes code.

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> integral_floats(x + 1), integral_floats(2.0 * x)
    (x + 1, 2.0*x)
    """
    rep = {f: sympy.Integer(int(f)) for f in expr.atoms(sympy.Float) if f == int(f) and abs(f) < 2**53}
    return expr.xreplace({**rep, **(keep or {})}) if rep else expr


def c_double_literal(value: float, name: str) -> str:
    """The C literal of a finite parameter value (``repr`` of the double: it reads back exactly).

    Raises
    ------
    CodegenError
        A NaN or infinite value, naming the parameter.

    Examples
    --------
    >>> c_double_literal(0.1, "k"), c_double_literal(2, "k")
    ('0.1', '2.0')
    """
    value = float(value)
    if value != value or value in (float("inf"), float("-inf")):
        raise CodegenError(f"parameter {name!r}: value {value!r} is not finite")
    return repr(value)
