"""Code generation: sympy expressions to fast, vectorised numpy code.

The expressions are reduced to common subexpressions (``sympy.cse``) and
printed as plain numpy statements: small integer powers become products,
long sums and products are split into partial results, and the result is
either compiled in memory (:func:`compile_function`) or written as a
standalone module that needs only numpy (:func:`write_module`, atomic).

Generated code is safe whatever the names and texts of the model:

* every identifier comes from one :class:`~inversion.naming.NameTable`
  per generated unit, keyed on the symbol itself, so two symbols that
  print alike (a derivative ``h2_d1`` and a parameter ``h2_d1``) never
  share a name, and no name is a keyword or builtin;
* the code refers to numpy, ``math`` and the builtins it needs only
  through private names bound at the top of the module (``_np``,
  ``_zip``, ...), which no user-derived name can take, so a model or an
  output called ``float``, ``zip`` or ``np`` changes nothing;
* user text (model name, description, notes, units, result names) enters
  the source only as escaped literals: ``repr`` of a string, or docstring
  lines whose quotes, backslashes and non-printable characters (line
  separators included) are escaped;
* every generated module is checked before it is returned: it must parse,
  and its functions may refer only to names it defines.

Limits: an expression of more than :data:`MAX_EXPRESSION_NODES` nodes
(counted cheaply, up to the limit) is refused with :class:`CodegenError`
before any costly work.

Generated functions check their results: by default a non-finite value
(a chamber volume reaching zero, a pressure ratio outside the model's
domain) raises :class:`NonFiniteResult` naming the result and the first
sample, instead of returning a silent NaN.

Examples
--------
>>> import numpy as np, sympy
>>> x, y = sympy.symbols("x y")
>>> f = compile_function({"s": x**2 + y, "p": (x**2 + y)*x}, [x, y])
>>> {k: v.tolist() for k, v in f(np.array([1.0, 2.0]), np.array([0.0, 1.0])).items()}
{'s': [1.0, 5.0], 'p': [1.0, 10.0]}
"""

from __future__ import annotations

import ast
import builtins
import itertools
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import sympy
from sympy.core.function import AppliedUndef
from sympy.printing.codeprinter import PrintMethodNotImplementedError
from sympy.printing.numpy import NumPyPrinter
from sympy.printing.pycode import PythonCodePrinter

from bondgraph.elements import t as _TIME
from bondgraph.elements import to_expression
from bondgraph.exceptions import CodegenError
from bondgraph.expressions import PYTHON_COMPILER_LOCK
from bondgraph.files import write_atomic
from bondgraph.intermediates import definitions

from .code_printing import MAX_EXPRESSION_NODES, PRINTER_SETTINGS
from .code_printing import check_expression_size as _check_size
from .code_printing import clip_text as _clip
from .code_printing import docstring_literal as _docstring
from .code_printing import integral_floats as _integral_floats
from .code_printing import text_lines as _text_lines
from .constants import check_constant, double_parts
from .naming import NameTable, NameTablePrinter

if TYPE_CHECKING:
    import os

    from .inverse import InverseFunction, InverseModel

__all__ = [
    "NonFiniteResult",
    "MAX_EXPRESSION_NODES",
    "sanitize_identifier",
    "generate_source",
    "compile_function",
    "compile_scalar_function",
    "write_module",
    "inverse_to_numpy",
    "inverse_to_source",
]
# ModuleWriter and ScalarPrinter are public to the other generators (inversion.sampled_law), not
# part of the user API (__all__)


class NonFiniteResult(CodegenError, FloatingPointError):
    """A generated function produced NaN or infinity."""


#: Samples per block in generated vectorised code.
_BLOCK = 16384
#: Terms of one sum (factors of one product) printed on one line; longer
#: ones are split into partial results.
_TERMS_PER_LINE = 64
#: Deepest nesting printed in one expression; deeper subexpressions become
#: temporaries (Python's parser and compiler have nesting limits).
_MAX_NESTING = 40

#: Local names of the generated wrapper functions (private by construction).
_WRAPPER_LOCALS = ("args", "shape", "flat", "n", "suspect", "res", "s", "part", "r", "p", "k", "v",
                   "i", "out", "a")
#: Names of module-level constants of generated inverse modules.
_MODULE_CONSTANTS = ("ARGUMENTS", "ZERO_DYNAMICS_STATES")


def sanitize_identifier(name: str, taken: Iterable[str] = ()) -> str:
    """A valid Python identifier derived from *name*, avoiding *taken*.

    One-off use of :class:`~inversion.naming.NameTable` (the generators
    use one table per generated unit).

    Examples
    --------
    >>> sanitize_identifier("q_P.flow"), sanitize_identifier("lambda"), sanitize_identifier("2x")
    ('q_P_flow', 'lambda_', 'v2x')
    """
    return NameTable(reserved=set(taken)).name(str(name))


# ---------------------------------------------------------------- printers


class _ProductPowers:
    """Printer mixin: small integer powers become products, modules and builtins go private."""

    _math_module = "numpy"

    def _capture(self, kind, name):
        ident = self._name_table.private("np" if name == "numpy" else name)
        self._captures[ident] = (kind, name)
        return ident

    def _module_format(self, fqn, register=True):
        head, dot, rest = fqn.partition(".")
        if dot and head in ("numpy", "math"):
            return f"{self._capture('module', head)}.{rest}"
        if not dot and isinstance(getattr(builtins, fqn, None), type(abs)):
            return self._capture("builtin", fqn)
        raise CodegenError(f"generated code: {fqn!r} is not supported")

    def _print_Pow(self, expr, rational=False):
        base, exp = expr.as_base_exp()
        mul = sympy.printing.precedence.PRECEDENCE["Mul"]
        if exp.is_Integer and 1 < abs(int(exp)) <= 4 and base.is_Atom:
            b = self.parenthesize(base, mul)
            prod = "*".join([b] * abs(int(exp)))
            # parenthesised: the Mul printer writes x/y**2 as "x/" + this
            return f"({prod})" if exp > 0 else f"1.0/({prod})"
        if exp == -1:
            return f"1.0/{self.parenthesize(base, mul)}"
        if exp == sympy.S.Half:
            return f"{self._module_format(self._math_module + '.sqrt')}({self._print(base)})"
        return super()._print_Pow(expr, rational=rational)

    def _print_Integer(self, expr):
        return f"{int(expr)}.0" if abs(int(expr)) < 10**15 else self._print_Number(expr)

    def _print_Number(self, expr):
        # a constant beyond the doubles: refused alone, scaled by ldexp in a product (inversion.constants)
        parts = check_constant(expr, getattr(self, "_where", "generated code"))
        if parts is None:
            return repr(float(expr))
        return f"{self._module_format(self._math_module + '.ldexp')}({parts[0]!r}, {parts[1]})"

    _print_Rational = _print_Float = _print_Number

    def _print_Mul(self, expr):
        coeff, rest = expr.as_coeff_Mul()
        parts = double_parts(coeff) if coeff.is_Number and rest is not sympy.S.One else None
        if parts is None:
            return super()._print_Mul(expr)
        ldexp = self._module_format(self._math_module + ".ldexp")
        return f"{ldexp}({parts[0]!r}*({self._print(rest)}), {parts[1]})"

    def _print_ComplexInfinity(self, expr):
        raise CodegenError("generated code: a result is infinite (complex infinity: a division by zero, "
                           "e.g. a parameter equal to 0 in a law that divides by it)")

    def _print_AppliedUndef(self, expr):
        ident = self._name_table.get(expr.func)
        if ident is None:
            raise CodegenError(f"generated code: no callable for the function {str(expr.func)[:80]!r}")
        return f"{ident}({', '.join(self._print(a) for a in expr.args)})"


class _VectorPrinter(NameTablePrinter, _ProductPowers, NumPyPrinter):
    """numpy printer for vectorised code."""

    def __init__(self, table, captures):
        super().__init__(PRINTER_SETTINGS)
        self._name_table = table
        self._captures = captures

    def _fold(self, ufunc, args):
        func = self._module_format(f"numpy.{ufunc}")
        text = self._print(args[0])
        for arg in args[1:]:
            text = f"{func}({text}, {self._print(arg)})"
        return text

    def _print_Min(self, expr):
        return self._fold("minimum", expr.args)

    def _print_Max(self, expr):
        return self._fold("maximum", expr.args)


class ScalarPrinter(NameTablePrinter, _ProductPowers, PythonCodePrinter):
    """``math`` printer for fast scalar code (inner loops of simulations).

    Every symbol is printed through *table*; modules and builtins only
    through the private names recorded in *captures* (``_math``, ...), which
    :meth:`ModuleWriter.source` binds at the top of the module.

    Parameters
    ----------
    table : NameTable
    captures : dict
        Private identifier -> ``(kind, name)``, shared with the writer.

    Examples
    --------
    >>> writer = ModuleWriter(); x = sympy.Symbol("x"); _ = writer.table.name(x)
    >>> writer.print_expression(ScalarPrinter(writer.table, writer.captures), sympy.sqrt(x) + x**2, "demo")
    '_math.sqrt(x) + (x*x)'
    """

    _math_module = "math"

    def __init__(self, table, captures):
        super().__init__(PRINTER_SETTINGS)
        self._name_table = table
        self._captures = captures

    def _print_Min(self, expr):
        return f"{self._capture('builtin', 'min')}({', '.join(self._print(a) for a in expr.args)})"

    def _print_Max(self, expr):
        return f"{self._capture('builtin', 'max')}({', '.join(self._print(a) for a in expr.args)})"


# ---------------------------------------------------------------- expression preparation


def _user_calls(exprs, where, keep=None):
    """Calls of undefined functions and of their derivatives, as calls of callables.

    Returns the rewritten expressions and a list of ``(function class,
    hint, description)``: each becomes a keyword argument of the generated
    function.  ``Derivative(phi(x), (x, k))`` and the ``Subs`` form sympy
    uses for ``phi'(g(x))`` become calls of a derivative callable
    ``phi_dk``; derivatives of functions of several arguments are refused.
    *keep* is as for :func:`_integral_floats`.
    """
    derived = {}  # (name, order) -> function class

    def derivative_call(func, order, point):
        key = (func.__name__, order)
        if key not in derived:
            derived[key] = sympy.Function(f"_bgi_{func.__name__}_d{order}_{len(derived)}")
        return derived[key](point)

    def rewrite(expr):
        rep = {}
        for sub in expr.atoms(sympy.Subs):
            inner = sub.expr
            if (isinstance(inner, sympy.Derivative) and isinstance(inner.expr, AppliedUndef)
                    and len(inner.expr.args) == 1 and len(sub.variables) == 1
                    and inner.expr.args[0] == sub.variables[0] and len(inner.variables) >= 1
                    and set(inner.variables) == {sub.variables[0]}):
                rep[sub] = derivative_call(inner.expr.func, len(inner.variables), sub.point[0])
        for der in expr.atoms(sympy.Derivative):
            if der in rep or any(der.has(s) for s in rep):
                continue
            f = der.expr
            if (isinstance(f, AppliedUndef) and len(f.args) == 1 and isinstance(f.args[0], sympy.Symbol)
                    and set(der.variables) == {f.args[0]}):
                rep[der] = derivative_call(f.func, len(der.variables), f.args[0])
            elif f.atoms(AppliedUndef):
                name = sorted(str(g.func) for g in f.atoms(AppliedUndef))[0]
                raise CodegenError(f"{where}: needs a derivative of the function {_clip(name, 80)!r} that "
                                   "code generation cannot express (only derivatives of functions of one "
                                   "argument are supported)")
            else:
                raise CodegenError(f"{where}: an unevaluated derivative is left ({_clip(der, 80)})")
        return expr.xreplace({**rep, **(keep or {})}) if rep else expr

    out = []
    for expr in exprs:
        for _ in range(8):
            new = rewrite(expr)
            if new == expr:
                break
            expr = new
        out.append(expr)
    calls = []
    for func in {g.func for e in out for g in e.atoms(AppliedUndef)}:
        for (name, order), cls in derived.items():
            if cls == func:
                calls.append((func, f"{name}_d{order}", f"the derivative of order {order} of {name}"))
                break
        else:
            calls.append((func, func.__name__, f"the model function {func.__name__}"))
    return out, sorted(calls, key=lambda call: call[1])


class _ShapeLimiter:
    """Split long sums and products and deep nestings into temporaries."""

    _RESTRUCTURE = (sympy.Add, sympy.Mul)
    _HOISTABLE_PARENTS = (sympy.Add, sympy.Mul, sympy.Pow, sympy.Function)

    def __init__(self, table):
        self.table = table
        self.statements = []
        self._memo = {}

    def hoist(self, expr):
        if expr in self._memo:
            return self._memo[expr]
        tmp = sympy.Dummy("t")
        self.table.fresh("t", obj=tmp)
        self.statements.append((tmp, expr))
        self._memo[expr] = tmp
        return tmp

    def visit(self, expr):
        """(expression with bounded shape, its printed nesting depth)."""
        if not expr.args or not isinstance(expr, sympy.Expr):
            return expr, 0
        kids = [self.visit(a) for a in expr.args]
        flat = isinstance(expr, self._RESTRUCTURE)
        while flat and len(kids) > _TERMS_PER_LINE:
            kids = [(self.hoist(expr.func(*[k for k, _ in kids[i:i + _TERMS_PER_LINE]], evaluate=False)), 0)
                    for i in range(0, len(kids), _TERMS_PER_LINE)]
        cost = len(kids) if flat else 1
        if cost + max(d for _, d in kids) > _MAX_NESTING and isinstance(expr, self._HOISTABLE_PARENTS):
            kids = [(self.hoist(k), 0) if d and isinstance(k, sympy.Expr) else (k, d) for k, d in kids]
        depth = cost + max(d for _, d in kids)
        if all(k is a for (k, _), a in zip(kids, expr.args)):
            return expr, depth
        args = [k for k, _ in kids]
        if isinstance(expr, (sympy.Add, sympy.Mul, sympy.Pow, sympy.Function)):
            # unevaluated: the parts were only renamed, and evaluating a function again
            # (sin's search for multiples of pi, say) asks assumptions of its whole argument
            return expr.func(*args, evaluate=False), depth
        return expr.func(*args), depth

    def bound(self, expr):
        return self.visit(expr)[0]


# ---------------------------------------------------------------- module writer


class ModuleWriter:
    """One generated Python module: one name table, private captures, functions.

    The generators add functions (:meth:`vector_function`,
    :meth:`scalar_function`, or blocks of their own printed with
    :meth:`print_expression`), then take the checked text
    (:meth:`source`) or compile it (:meth:`compile`).

    Parameters
    ----------
    reserved : iterable of str
        Identifiers no symbol may take.

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> writer = ModuleWriter()
    >>> name = writer.scalar_function([2 * x], [x], function_name="double")
    >>> _, namespace = writer.compile()
    >>> namespace[name](1.5)
    (3.0,)
    """

    def __init__(self, *, reserved=()):
        self.table = NameTable(reserved=set(reserved) | set(_MODULE_CONSTANTS))
        for hint in _WRAPPER_LOCALS:
            assert self.table.private(hint) == "_" + hint
        self.captures = {}
        self.blocks = []
        self.constants = []
        self.np = self.capture("module", "numpy")

    def capture(self, kind, name):
        ident = self.table.private("np" if name == "numpy" else name)
        self.captures[ident] = (kind, name)
        return ident

    def _prepare(self, exprs, args, where):
        """Names of the arguments, the callables and the CSE'd, shape-bounded statements."""
        try:
            return self._prepare_unguarded(exprs, args, where)
        except RecursionError:
            raise CodegenError(f"{where}: an expression is nested too deeply for code generation") from None

    def _prepare_unguarded(self, exprs, args, where):
        args = list(args)
        for a in args:
            if not isinstance(a, sympy.Symbol):
                raise CodegenError(f"{where}: arguments must be sympy symbols (got {_clip(a, 80)!r})")
        if len(set(args)) != len(args):
            raise CodegenError(f"{where}: an argument is given twice")
        # named intermediate values (long algebraic loops, chains): local assignments first, in causal
        # order; every rewriting below stops at them (*keep*), so all refer to the same ones
        named = definitions(exprs)
        keep = {w: w for w, _ in named}
        _check_size(exprs + [d for _, d in named], where)
        exprs = [_integral_floats(e, keep) for e in exprs]
        extra = set().union(*[e.free_symbols for e in exprs]) - set(args) if exprs else set()
        if extra:
            raise CodegenError(f"{where}: no argument for {', '.join(sorted(_clip(s, 80) for s in extra))}")
        arg_names = [self.table.name(a) for a in args]
        values, calls = _user_calls([_integral_floats(d, keep) for _, d in named] + exprs, where, keep)
        named = list(zip([w for w, _ in named], values[:len(named)]))
        exprs = values[len(named):]
        call_names = [self.table.name(func, hint) for func, hint, _ in calls]
        dummies = (sympy.Dummy(f"_cse{i}") for i in itertools.count())  # cse skips names in use
        subs, reduced = sympy.cse(exprs, symbols=dummies, order="none")
        limiter = _ShapeLimiter(self.table)
        statements = []
        for w, definition in named:
            definition = limiter.bound(definition)
            statements += limiter.statements
            limiter.statements = []
            self.table.fresh("w", obj=w)
            statements.append((w, definition))
        for sym, rhs in subs:
            rhs = limiter.bound(rhs)
            statements += limiter.statements
            limiter.statements = []
            self.table.fresh("x", obj=sym)
            statements.append((sym, rhs))
        reduced = [limiter.bound(e) for e in reduced]
        statements += limiter.statements
        return arg_names, calls, call_names, statements, reduced

    def print_expression(self, printer, expr, where):
        """*expr* printed by *printer* (one of this writer's); errors name *where*."""
        printer._where = where
        try:
            return printer.doprint(expr)
        except PrintMethodNotImplementedError as exc:
            raise CodegenError(f"{where}: cannot generate code for {_clip(str(exc).splitlines()[0], 120)}") from None
        except RecursionError:
            raise CodegenError(f"{where}: an expression is nested too deeply for code generation") from None

    def vector_function(self, exprs, args, *, function_name="evaluate", doc="", units=None, check_finite=True):
        """Add a blocked, vectorised numpy function; return its identifier."""
        where = f"generated function {_clip(function_name, 80)!r}"
        keys = [str(k) for k in exprs]
        if len(set(keys)) != len(keys):
            raise CodegenError(f"{where}: two results have the same name")
        values = [to_expression(v, f"result {_clip(k, 80)!r}") for k, v in exprs.items()]
        units = {str(k): v for k, v in (units or {}).items()}
        func = self.table.name(("function", function_name), str(function_name))
        arg_names, calls, call_names, statements, reduced = self._prepare(values, args, where)
        kernel = self.table.private(f"{func}_block")
        printer = _VectorPrinter(self.table, self.captures)
        texts = [self.print_expression(printer, e, where) for e in reduced]
        first_of, alias = {}, {}
        for k, text in zip(keys, texts):
            if text in first_of:
                alias[k] = first_of[text]
            else:
                first_of[text] = k
        distinct = [k for k in keys if k not in alias]
        np_ = self.np
        zip_, range_, dict_, all_, int_ = (self.capture("builtin", b) for b in ("zip", "range", "dict", "all", "int"))
        fpe = self.capture("builtin", "FloatingPointError")
        kernel_args = ", ".join(arg_names + call_names)
        lines = [f"def {kernel}({kernel_args}):"]
        for sym, rhs in statements:
            lines.append(f"    {self.table[sym]} = {self.print_expression(printer, rhs, where)}")
        lines.append("    return (")
        for k, text in zip(keys, texts):
            if k not in alias:
                lines.append(f"        {text},")
        lines += ["    )", "", ""]
        arglist = ", ".join(arg_names)
        kw = (", *, " if arg_names else "*, ") + ", ".join(call_names) if call_names else ""
        calls_tail = "".join(f", {c}" for c in call_names)
        lines.append(f"def {func}({arglist}{kw}):")
        doc_lines = [f"Evaluate {_clip(', '.join(keys))} (generated code, numpy only).", ""]
        if doc:
            doc_lines += [line for part in doc.strip().splitlines() for line in _text_lines(part)] + [""]
        doc_lines += ["Parameters", "----------"]
        for a, name in zip(args, arg_names):
            hint = getattr(a, "name", "")
            unit = f" [{_clip(units[hint])}]" if hint in units else ""
            doc_lines.append(f"{name} : float or numpy array{unit}")
        for (_, _, what), name in zip(calls, call_names):
            doc_lines.append(f"{name} : callable, {what}, called with numpy arrays")
        doc_lines += ["", "Returns", "-------", "dict of numpy arrays (broadcast shape of the arguments):"]
        for k in keys:
            unit = f" [{_clip(units[k])}]" if k in units else ""
            doc_lines.append(f"    {_clip(repr(k))}{unit}")
        doc_lines += ["", f"Large arrays are evaluated in blocks of {_BLOCK} samples so that the",
                      "temporaries stay in cache."]
        lines.append(_docstring(doc_lines, "    "))
        lines.append(f"    _args = {np_}.broadcast_arrays({arglist}{',' if len(arg_names) == 1 else ''})")
        lines.append("    _shape = _args[0].shape if _args else ()")
        lines.append(f"    _flat = [{np_}.ascontiguousarray(_a, dtype={np_}.float64).reshape(-1) for _a in _args]")
        lines.append("    _n = _flat[0].size if _flat else 1")
        lines.append("    _suspect = False")
        lines.append(f"    if _n <= {_BLOCK}:")
        lines.append(f"        _res = [{np_}.broadcast_to({np_}.asarray(_r, dtype={np_}.float64), (_n,)) "
                     f"for _r in {kernel}(*_flat{calls_tail})]")
        if check_finite:
            lines.append(f"        _suspect = not {all_}({np_}.isfinite({np_}.add.reduce(_r)) for _r in _res)")
        lines.append("    else:")
        lines.append(f"        _res = [{np_}.empty(_n) for _ in {range_}({len(distinct)})]")
        lines.append(f"        for _s in {range_}(0, _n, {_BLOCK}):")
        lines.append(f"            _part = {kernel}(*[_a[_s:_s + {_BLOCK}] for _a in _flat]{calls_tail})")
        lines.append(f"            for _r, _p in {zip_}(_res, _part):")
        lines.append(f"                _r[_s:_s + {_BLOCK}] = _p")
        if check_finite:
            # the sum of a block is finite when every value is (an overflowing
            # sum only sends us to the exact check below)
            lines.append(f"                if not {np_}.isfinite({np_}.add.reduce(_p, axis=None)):")
            lines.append("                    _suspect = True")
            lines.append("    if _suspect:")
            lines.append(f"        for _k, _v in {zip_}({distinct!r}, _res):")
            lines.append(f"            if not {np_}.isfinite(_v).all():")
            lines.append(f"                _i = {int_}({np_}.flatnonzero(~{np_}.isfinite(_v))[0])")
            lines.append(f"                raise {fpe}(")
            lines.append(f"                    f\"{func}: result {{_k!r}} is not finite at sample {{_i}} \"")
            lines.append("                    \"(outside the model's domain, e.g. a zero volume)\")")
        lines.append(f"    _out = {dict_}({zip_}({distinct!r}, (_r.reshape(_shape) for _r in _res)))")
        for k, target in alias.items():
            lines.append(f"    _out[{k!r}] = _out[{target!r}]")
        lines.append(f"    return {{_k: _out[_k] for _k in {keys!r}}}")
        self.blocks.append("\n".join(lines) + "\n")
        return func

    def scalar_function(self, exprs, args, *, function_name):
        """Add a scalar ``math`` function returning a tuple of floats; return its identifier."""
        where = f"scalar function {_clip(function_name, 80)!r}"
        values = [to_expression(e, where) for e in exprs]
        func = self.table.name(("function", function_name), str(function_name))
        arg_names, _, call_names, statements, reduced = self._prepare(values, args, where)
        printer = ScalarPrinter(self.table, self.captures)
        kw = (", *, " if arg_names else "*, ") + ", ".join(call_names) if call_names else ""
        lines = [f"def {func}({', '.join(arg_names)}{kw}):"]
        for sym, rhs in statements:
            lines.append(f"    {self.table[sym]} = {self.print_expression(printer, rhs, where)}")
        lines.append("    return (" + "".join(f"{self.print_expression(printer, e, where)}, " for e in reduced) + ")")
        self.blocks.append("\n".join(lines) + "\n")
        return func

    def constant(self, name, value):
        """A module-level constant (*name* from :data:`_MODULE_CONSTANTS`, *value* a literal)."""
        assert name in _MODULE_CONSTANTS
        self.constants.append(f"{name} = {value!r}")

    def source(self, title_lines=()):
        head = []
        if title_lines:
            head += [_docstring(list(title_lines)), ""]
        for ident, (kind, name) in self.captures.items():
            if kind == "module":
                head.append(f"import {name} as {ident}")
        bound = [(ident, name) for ident, (kind, name) in self.captures.items() if kind == "builtin"]
        if bound:
            comma = "," if len(bound) == 1 else ""  # one name: a one-element tuple on both sides
            head.append(", ".join(i for i, _ in bound) + comma + " = " + ", ".join(n for _, n in bound) + comma)
        head += self.constants
        text = "\n".join(head) + "\n\n\n" + "\n\n".join(self.blocks)
        _check_generated(text)
        return text

    def compile(self, title_lines=()):
        text = self.source(title_lines)
        namespace = {"__name__": "bondgraph_inversion_generated"}
        try:
            with PYTHON_COMPILER_LOCK:
                code = compile(text, "<bondgraph-inversion generated>", "exec")
        except (SyntaxError, RecursionError, MemoryError, ValueError) as exc:
            raise CodegenError(f"generated code does not compile ({type(exc).__name__}: {_clip(exc, 120)})") from None
        exec(code, namespace)  # noqa: S102 - checked generated text: escaped literals, table identifiers
        return text, namespace


def _check_generated(text):
    """The generated module parses and its functions refer only to names it defines."""
    try:
        with PYTHON_COMPILER_LOCK:
            tree = ast.parse(text)
    except (SyntaxError, RecursionError, MemoryError, ValueError) as exc:
        raise CodegenError(f"generated code does not parse ({type(exc).__name__}: {_clip(exc, 120)})") from None
    defined = set()
    for node in tree.body:
        if isinstance(node, ast.Import):
            if any(alias.name not in ("numpy", "math") for alias in node.names):
                raise CodegenError("generated code: imports something other than numpy and math")
            defined |= {alias.asname or alias.name for alias in node.names}
        elif isinstance(node, ast.FunctionDef):
            defined.add(node.name)
        elif isinstance(node, ast.Assign):
            for target in node.targets:
                defined |= {n.id for n in ast.walk(target) if isinstance(n, ast.Name)}
            for n in ast.walk(node.value):
                if isinstance(n, ast.Name) and not hasattr(builtins, n.id):
                    raise CodegenError(f"generated code: module level refers to {n.id!r}")
        elif not (isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)):
            raise CodegenError(f"generated code: unexpected module-level statement ({type(node).__name__})")
    for node in tree.body:
        if not isinstance(node, ast.FunctionDef):
            continue
        local = {a.arg for a in node.args.args + node.args.kwonlyargs}
        local |= {n.id for n in ast.walk(node) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
        known = local | defined
        for n in ast.walk(node):
            if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load) and n.id not in known:
                raise CodegenError(f"generated code: function {node.name!r} refers to {n.id!r}, "
                                   "which the module does not define")


# ---------------------------------------------------------------- public functions


def compile_scalar_function(exprs: Sequence[sympy.Expr], args: Sequence[sympy.Symbol], *,
                            function_name: str = "evaluate") -> Callable[..., tuple[float, ...]]:
    """Fast scalar function (``math`` module) returning a tuple of floats.

    For the inner loop of a simulation, where numpy's per-call overhead
    dominates.  *exprs* is a sequence; no finiteness check is made.  Model
    functions (``phi(x)``) become keyword-only callable arguments.

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> compile_scalar_function([x**2, sympy.sqrt(x)], [x])(4.0)
    (16.0, 2.0)
    """
    writer = ModuleWriter()
    func = writer.scalar_function(list(exprs), args, function_name=function_name)
    source, namespace = writer.compile()
    function = namespace[func]
    function.source = source
    return function


def generate_source(exprs: Mapping[str, sympy.Expr], args: Sequence[sympy.Symbol], *,
                    function_name: str = "evaluate", doc: str = "",
                    units: Mapping[str, str] | None = None, check_finite: bool = True) -> str:
    """Python source of a numpy function computing *exprs* from *args*.

    The source is complete (it imports numpy under a private name); model
    functions (undefined sympy functions such as ``phi(x)``) and their
    derivatives become keyword-only arguments of the function, callables
    applied to numpy arrays (``phi``, ``phi_d1`` for its first derivative).

    Parameters
    ----------
    exprs : mapping name -> sympy.Expr
        Results; keys become the keys of the returned dictionary.
    args : sequence of sympy.Symbol
        Positional arguments (arrays or scalars).
    function_name : str
    doc : str
        Extra docstring text.
    units : mapping name -> str, optional
        Units of arguments and results, listed in the docstring.
    check_finite : bool
        Raise on NaN or infinite results.

    Returns
    -------
    str

    Raises
    ------
    CodegenError
        An expression larger than :data:`MAX_EXPRESSION_NODES`, a symbol
        that is not an argument, an expression code cannot be generated for.

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> "def evaluate(x):" in generate_source({"y": 2*x}, [x])
    True
    """
    writer = ModuleWriter()
    writer.vector_function(exprs, args, function_name=function_name, doc=doc, units=units,
                           check_finite=check_finite)
    return writer.source()


def compile_function(exprs: Mapping[str, sympy.Expr], args: Sequence[sympy.Symbol],
                     **options: Any) -> Callable[..., dict[str, Any]]:
    """Compile the generated source in memory and return the function.

    Takes the arguments of :func:`generate_source`.  Raises
    :class:`NonFiniteResult` on non-finite results (unless
    ``check_finite=False``).

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> float(compile_function({"y": x**2}, [x])(3.0)["y"])
    9.0
    """
    writer = ModuleWriter()
    func = writer.vector_function(exprs, args, **options)
    source, namespace = writer.compile()
    return _guarded(namespace[func], source)


def _guarded(func, source):
    def wrapped(*a, **kw):
        try:
            return func(*a, **kw)
        except FloatingPointError as exc:
            raise NonFiniteResult(str(exc)) from None

    wrapped.__doc__ = func.__doc__
    wrapped.__name__ = func.__name__
    wrapped.source = source
    return wrapped


def write_module(path: os.PathLike[str] | str, text: str) -> None:
    """Write *text* to *path* atomically (temporary file, then rename)."""
    write_atomic(path, text)


# ---------------------------------------------------------------- inverse models


def _inverse_parts(inverse, parameters, bind_parameters):
    """Plain expressions of the inverse and of its zero dynamics, and their arguments.

    The derivatives of the outputs and of the known inputs are new
    ``Dummy`` symbols (keyed by ``(signal, order)``), so no parameter or
    state can be mistaken for one.
    """
    keys = [key for key, _ in inverse.ordered_derivative_symbols()]
    dsyms = {(name, k): sympy.Dummy(name if k == 0 else f"{name}_d{k}") for name, k in keys}
    results = inverse.expressions()
    everything = inverse.to_plain_all(list(results.values()) + list(inverse.zero_dynamics.values()), dsyms)
    args = [dsyms[k] for k in keys] + list(inverse.zero_dynamics)
    if bind_parameters:
        from bondgraph.intermediates import contains, xreplace_all
        from bondgraph.numeric_checks import check_parameters_bound, substitute_parameters

        pvals = inverse.parameter_values(parameters)
        where = f"inverse of {inverse.graph.name!r}"
        # substituted in one pass, so that the results keep sharing their named intermediates; on an
        # infinite value, substitute_parameters names the parameter equal to 0 that a law divides by
        bound = xreplace_all(everything, pvals)
        if contains(bound, sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
            substitute_parameters(everything, pvals, inverse.graph, where)
        everything = bound
    exprs = dict(zip(results, everything))
    rates = dict(zip(map(str, inverse.zero_dynamics), everything[len(results):]))
    if bind_parameters:
        check_parameters_bound(list(exprs.values()) + list(rates.values()), inverse.graph, where,
                               error=CodegenError,
                               alternative="bind_parameters=False to take them as arguments of the function")
    else:
        taken = set(args) | {_TIME}
        args += sorted({s for e in everything for s in e.free_symbols} - taken, key=str)
    if any(_TIME in e.free_symbols for e in list(exprs.values()) + list(rates.values())):
        args = [_TIME] + args
    return exprs, rates, args


def _inverse_doc(inverse):
    lines = [f"Inverse model of {_clip(repr(inverse.graph.name))}: outputs {_clip(', '.join(inverse.outputs))}."]
    for name, order in inverse.orders.items():
        lines.append(f"Output {_clip(name)} enters with derivatives up to order {order} ({_clip(name)}_d1, ...).")
    for name, order in inverse.known_input_orders.items():
        if order >= 0:
            lines.append(f"Known input {_clip(name)} (not inverted: its trajectory is an argument) enters with "
                         f"derivatives up to order {order}"
                         + (f" ({_clip(name)}_d1, ...)." if order else "."))
    if inverse.zero_dynamics:
        lines.append(f"Zero dynamics: {_clip(', '.join(map(str, inverse.zero_dynamics)))} (their values are "
                     "arguments; their rates come from the zero-dynamics function).")
    for note in inverse.notes:
        lines += _text_lines(f"Note: {note}")
    return "\n".join(lines)


def checked_inverse(inverse, where):
    """*inverse* if it is an inverse model of its graph as it is now (every generator checks first).

    Raises
    ------
    CodegenError
        Not an inverse model.
    StaleResultError
        The model changed after it was inverted.
    """
    if not callable(getattr(inverse, "check_fresh", None)) or not hasattr(inverse, "derivative_symbols"):
        raise CodegenError(f"{where}: expected an InverseModel (got {type(inverse).__name__})")
    inverse.check_fresh()
    return inverse


def _inverse_module(inverse, parameters, bind_parameters, units, check_finite):
    checked_inverse(inverse, "inverse code generation")
    exprs, rates, args = _inverse_parts(inverse, parameters, bind_parameters)
    writer = ModuleWriter()
    name = str(inverse.graph.name)
    func = writer.vector_function(exprs, args, function_name="inverse_" + name, doc=_inverse_doc(inverse),
                                  units=units, check_finite=check_finite)
    zd = None
    if rates:
        zd = writer.vector_function(
            rates, args, function_name="zero_dynamics_" + name, units=units, check_finite=check_finite,
            doc=f"Rates dz/dt of the zero dynamics of {_clip(repr(name))} (same arguments as {func}).")
    writer.constant("ARGUMENTS", tuple(writer.table[a] for a in args))
    writer.constant("ZERO_DYNAMICS_STATES", tuple(rates))
    title = [f"Inverse model of {_clip(repr(name))}.", "", "Generated by bondgraph-inversion; needs only numpy."]
    description = getattr(inverse.graph, "description", "")
    if description:
        title += [""] + _text_lines(description)
    title += ["", f"{func}: inputs from the outputs and their derivatives."]
    known = [name for name, order in inverse.known_input_orders.items() if order >= 0]
    if known:
        title.append(f"Known inputs (arguments after the outputs): {_clip(', '.join(known))}.")
    if zd:
        title.append(f"{zd}: rates of the zero-dynamics states {_clip(', '.join(rates))}.")
    return writer, func, zd, [writer.table[a] for a in args], title


def inverse_to_numpy(inverse: InverseModel, *, parameters: Mapping[str, float] | None = None,
                     bind_parameters: bool = True, check_finite: bool = True) -> InverseFunction:
    """Vectorised callable of an inverse model.

    Its arguments are each output and its derivatives (``y, y_d1, y_d2, ...``
    in output order), each known input the inverse depends on and the
    derivatives of it it needs (``d, d_d1, ...``: the signals of
    :attr:`InverseModel.known_inputs`, up to
    :attr:`InverseModel.known_input_orders`), the zero-dynamics states, and
    the parameters when not bound (led by ``t`` when the model depends on
    time explicitly); it
    returns a dictionary with every input, port variable and state of
    :meth:`InverseModel.expressions`.  ``f.arguments`` lists the argument
    names; ``f.zero_dynamics`` is the function (same arguments) of the rates
    of the zero-dynamics states, keyed by state name, or None when the
    inverse is flat.

    Examples
    --------
    >>> from bondgraph import BondGraph, Se, I, R, OneJunction, Df
    >>> import inversion
    >>> bg = BondGraph("m", parameters={"m": 2.0, "b": 0.5})
    >>> bg.add(Se("F"), OneJunction("J"), I("m", parameter="m"), R("b", parameter="b"), Df("v"))
    >>> for a, b in [("F", "J"), ("J", "m"), ("J", "b"), ("J", "v")]: _ = bg.connect(a, b)
    >>> f = inverse_to_numpy(inversion.invert(bg, ["F"], ["v"]))
    >>> f.arguments, float(f(1.0, 3.0)["F"]), f.zero_dynamics
    (['v', 'v_d1'], 6.5, None)
    """
    from bondgraph.arguments import require_flag

    for flag, value in (("bind_parameters", bind_parameters), ("check_finite", check_finite)):
        require_flag(value, f"inverse_to_numpy: {flag}", error=CodegenError)
    writer, func, zd, arguments, title = _inverse_module(inverse, parameters, bind_parameters, None, check_finite)
    source, namespace = writer.compile(title)
    f = _guarded(namespace[func], source)
    f.arguments = list(arguments)
    f.zero_dynamics = None
    if zd:
        f.zero_dynamics = _guarded(namespace[zd], source)
        f.zero_dynamics.arguments = list(arguments)
        f.zero_dynamics.states = [str(z) for z in inverse.zero_dynamics]
    return f


def inverse_to_source(inverse: InverseModel, path: os.PathLike[str] | str | None = None, *,
                      parameters: Mapping[str, float] | None = None, bind_parameters: bool = True,
                      units: Mapping[str, str] | None = None, check_finite: bool = True) -> str:
    """A standalone module computing the inverse model (written atomically to *path*).

    The module defines ``inverse_<model>`` (see :func:`inverse_to_numpy`),
    ``zero_dynamics_<model>`` for a model with zero dynamics, and the
    tuples ``ARGUMENTS`` (the outputs and their derivatives, the known
    inputs and theirs, the zero-dynamics states: the docstring says which
    is which) and ``ZERO_DYNAMICS_STATES``.

    Examples
    --------
    >>> from bondgraph import BondGraph, Se, I, R, OneJunction, Df
    >>> import inversion
    >>> bg = BondGraph('x\"\"\"', parameters={"m": 2.0, "b": 0.5})
    >>> bg.add(Se("F"), OneJunction("J"), I("m", parameter="m"), R("b", parameter="b"), Df("v"))
    >>> for a, b in [("F", "J"), ("J", "m"), ("J", "b"), ("J", "v")]: _ = bg.connect(a, b)
    >>> print(inverse_to_source(inversion.invert(bg, ["F"], ["v"])).splitlines()[0])
    \"\"\"Inverse model of 'x\\"\\"\\"'.
    """
    from bondgraph.arguments import require_flag, require_instance

    from .inverse import InverseModel

    require_instance(inverse, InverseModel, "inverse_to_source: inverse", expected="an InverseModel (from inversion.invert)",
                     error=CodegenError)
    for flag, value in (("bind_parameters", bind_parameters), ("check_finite", check_finite)):
        require_flag(value, f"inverse_to_source: {flag}", error=CodegenError)
    from bondgraph.arguments import name_mapping

    units = name_mapping(units, "units", "inverse_to_source", error=CodegenError) or None
    writer, _, _, _, title = _inverse_module(inverse, parameters, bind_parameters, units, check_finite)
    text = writer.source(title)
    if path is not None:
        write_module(path, text)
    return text
