"""C99 code generation of inverse models (and of the forward state equations).

:func:`inverse_to_c` turns an :class:`~inversion.inverse.InverseModel` into a
C99 header and source (a :class:`CModule`): one function computing every
result of the inverse (the inputs, the port variables of the input sources
and the states fixed by the outputs) from the outputs, their derivatives, the
known inputs (the model's signals that are not inverted, with the
derivatives of them the inverse needs: ``d``, ``d_d1``, ..., listed in the
header) and the zero-dynamics states; one computing the zero-dynamics rates when there
are any; optionally the forward state equations (state rates and detector
outputs).  The expressions are reduced by ``sympy.cse`` and printed by
sympy's C99 printer; this module writes only the glue:

* plain ``double`` arguments (``arguments="scalars"``) or a ``const
  struct`` with named fields (``arguments="struct"``); results through a
  struct out-parameter;
* parameters compiled in as ``static const double`` (``parameters=
  "compiled"``) or passed as a ``const struct`` filled by a generated
  ``<prefix>_default_parameters`` (``parameters="struct"``);
* no allocation, no global mutable state; every function returns an ``int``
  status: 0 when every result is finite, ``k`` (1-based, in the order of the
  result struct's fields) when result ``k`` is the first that is not (the
  equivalent of the numpy generator's
  :class:`~inversion.codegen.NonFiniteResult`).

Every identifier goes through one :class:`~inversion.naming.NameTable`
(style ``"c"``): a parameter, element or output named ``int``, ``errno``,
``NAN`` or ``exp`` gets a different identifier, and user names can never
collide with generated ones.  User text (the model's name, element and
output names) reaches the files only inside comments, stripped of comment
delimiters, trigraph marks, backslashes and every non-printable character
(:func:`comment_text`).

The code builds with ``cc -std=c99 -Wall -Wextra -Werror -pedantic``
(:data:`STRICT_FLAGS`).  :func:`build_shared_library` compiles a module with
the system compiler and loads it with :mod:`ctypes`, for tests and for
calling the C code from Python.

Examples
--------
>>> from bondgraph import BondGraph, Se, I, R, OneJunction, Df
>>> import inversion
>>> bg = BondGraph("msd", parameters={"m": 2.0, "b": 0.5})
>>> bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), R("damper", parameter="b"), Df("v"))
>>> for a, b in [("F", "J"), ("J", "mass"), ("J", "damper"), ("J", "v")]: _ = bg.connect(a, b)
>>> module = inverse_to_c(inversion.invert(bg, inputs=["F"], outputs=["v"]))
>>> print(module.prototypes["inverse"])
int msd_inverse(double v, double v_d1, struct msd_inverse_results *out);
"""

from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import os
import shutil
import subprocess
from collections.abc import Mapping
from typing import TYPE_CHECKING

import sympy
from sympy.printing.c import C99CodePrinter
from sympy.printing.codeprinter import PrintMethodNotImplementedError

from bondgraph.elements import t as _time_symbol
from bondgraph.exceptions import CodegenError, InversionError, ModelError
from bondgraph.files import check_output_path, write_atomic

from .code_printing import c_double_literal
from .constants import check_constant, double_parts
from .naming import C_HEADER_STEMS, NameTable, NameTablePrinter

if TYPE_CHECKING:
    from .inverse import InverseModel

__all__ = [
    "STRICT_FLAGS",
    "CStruct",
    "CFunction",
    "CModule",
    "CPrinter",
    "CompiledModule",
    "comment_text",
    "c_statements",
    "inverse_to_c",
    "c_file_names",
    "find_compiler",
    "build_shared_library",
]

#: Flags the generated code is checked with (and built with by default).
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")

#: Longest piece of user text kept in a comment.
_COMMENT_LIMIT = 160


def comment_text(text, limit=_COMMENT_LIMIT):
    """*text* made safe inside a C block comment (``/*`` to ``*/``).

    Only printable ASCII is kept (anything else becomes ``_``), backslashes
    become ``/`` (no line splices), ``*/`` and ``/*`` are broken apart (the
    comment cannot end early, ``-Wcomment`` stays quiet) and ``??`` too (no
    trigraphs); the result is cut to *limit* characters.

    Examples
    --------
    >>> comment_text("x */ int main(void) { /* \\\\n ??/ \\u00e9")
    'x *_/ int main(void) { /_* /n ?_?/ _'
    """
    kept = "".join(c if " " <= c <= "~" else "_" for c in str(text)[: 4 * limit])
    kept = kept.replace("\\", "/")
    while "*/" in kept or "/*" in kept or "??" in kept:
        kept = kept.replace("*/", "*_/").replace("/*", "/_*").replace("??", "?_?")
    if len(kept) > limit:
        kept = kept[: limit - 3] + "..."
    return kept


class CPrinter(NameTablePrinter, C99CodePrinter):
    """sympy's C99 printer, every symbol printed through a name table.

    Small integer powers become products (``x*x*x``: no ``pow`` call, the
    same rounding as the numpy generator), number symbols are printed as
    literals (``M_PI`` is not C99), large integers as doubles, and a function
    C has no name for raises :class:`CodegenError` naming it.  A constant
    beyond the range of a double multiplying something is printed in scaled
    form, ``ldexp(m*(rest), k)`` (:mod:`inversion.constants`); one standing
    alone is refused.

    Parameters
    ----------
    table : NameTable
        Identifiers of the symbols (style ``"c"``).
    texts : mapping sympy.Symbol -> str, optional
        C text printed for a symbol instead of its identifier in *table*
        (a struct field ``in->x``, a temporary).

    Examples
    --------
    >>> x = sympy.Symbol("x"); table = NameTable(style="c"); _ = table.name(x, "double")
    >>> CPrinter(table).code(x**3 + sympy.pi / x**2)
    '(double_*double_*double_) + 3.141592653589793/(double_*double_)'
    """

    _product_powers = 4

    def __init__(self, table, texts=None):
        super().__init__({"math_macros": {}, "strict": True})
        self._name_table = table
        self.texts = dict(texts or {})

    def code(self, expr, what="expression"):
        """C text of *expr*; *what* names it in errors."""
        expr = sympy.sympify(expr)
        self._what = what
        try:
            return self._print(expr)
        except PrintMethodNotImplementedError as exc:
            names = sorted({type(f).__name__ for f in expr.atoms(sympy.Function)
                            if not hasattr(self, f"_print_{type(f).__name__}")
                            and type(f).__name__ not in self.known_functions})
            which = ", ".join(names) or str(exc).splitlines()[0]
            raise CodegenError(f"{what}: C has no function for {which} (a user function of the model "
                               "cannot be compiled to C)") from None

    def _print_Symbol(self, expr):
        if expr in self.texts:
            return self.texts[expr]
        return NameTablePrinter._print_Symbol(self, expr)

    _print_Dummy = _print_Symbol

    def _print_Pow(self, expr):
        base, exp = expr.as_base_exp()
        if exp.is_Integer and 2 <= abs(int(exp)) <= self._product_powers:
            b = self._print(base) if base.is_Atom else f"({self._print(base)})"
            product = "*".join([b] * abs(int(exp)))
            # parenthesised: the Mul printer puts a Pow after '/' as it is
            return f"({product})" if exp > 0 else f"(1.0/({product}))"
        if exp == -sympy.S.Half:
            return f"(1.0/sqrt({self._print(base)}))"
        return super()._print_Pow(expr)

    def _print_Integer(self, expr):
        value = int(expr)
        return str(value) if abs(value) < 2**31 else self._print_Number(expr)

    def _print_Number(self, expr):
        parts = check_constant(expr, getattr(self, "_what", "expression"))
        return repr(float(expr)) if parts is None else f"ldexp({parts[0]!r}, {parts[1]})"

    _print_Rational = _print_Float = _print_Number

    def _print_Mul(self, expr):
        coeff, rest = expr.as_coeff_Mul()
        parts = double_parts(coeff) if coeff.is_Number and rest is not sympy.S.One else None
        if parts is None:
            return super()._print_Mul(expr)
        return f"ldexp({parts[0]!r}*({self._print(rest)}), {parts[1]})"

    def _print_NumberSymbol(self, expr):
        return repr(float(expr))

    _print_Pi = _print_Exp1 = _print_GoldenRatio = _print_EulerGamma = _print_Catalan = _print_NumberSymbol


def c_statements(targets, exprs, printer, table, *, indent="    ", what="result"):
    """C statements assigning *exprs* to the texts *targets*, common subexpressions first.

    Parameters
    ----------
    targets : sequence of str
        Left-hand sides (``out->Q``).
    exprs : sequence of sympy.Expr
    printer : CPrinter
    table : NameTable
        Gives the temporaries fresh internal names.
    indent : str
    what : str
        Names the results in errors.

    Returns
    -------
    list of str

    Examples
    --------
    >>> x = sympy.Symbol("x"); table = NameTable(style="c"); _ = table.name(x)
    >>> print("\\n".join(c_statements(["a", "b"], [sympy.exp(x) + 1, 2*sympy.exp(x)], CPrinter(table), table)))
        const double bgi_x0 = exp(x);
        a = bgi_x0 + 1;
        b = 2*bgi_x0;
    """
    from bondgraph.intermediates import definitions

    lines = []
    for sym, expr in definitions(exprs):  # named intermediate values (long algebraic loops), in causal order
        text = printer.code(expr, f"{what} ({', '.join(targets)})")
        printer.texts[sym] = table.fresh("w")
        lines.append(f"{indent}const double {printer.texts[sym]} = {text};")
    subs, reduced = sympy.cse(list(exprs), symbols=sympy.numbered_symbols("x", cls=sympy.Dummy),
                              order="none")
    for sym, expr in subs:
        text = printer.code(expr, f"{what} ({', '.join(targets)})")
        printer.texts[sym] = table.fresh("x")
        lines.append(f"{indent}const double {printer.texts[sym]} = {text};")
    for target, expr in zip(targets, reduced):
        lines.append(f"{indent}{target} = {printer.code(expr, f'{what}, {target}')};")
    return lines


@dataclasses.dataclass(frozen=True)
class CStruct:
    """A struct of ``double`` fields.

    Attributes
    ----------
    tag : str
        The struct tag (``struct <tag>``).
    fields : tuple of (str, str)
        ``(label, identifier)`` per field; the label is what the field is
        (a result's name, an output's derivative), for people and wrappers.
    """

    tag: str
    fields: tuple

    @property
    def labels(self):
        """The labels of the fields, in order."""
        return [label for label, _ in self.fields]

    def declaration(self):
        """The C declaration, each field commented with its label."""
        lines = [f"struct {self.tag} {{"]
        lines += [f"    double {ident}; /* {comment_text(label)} */" for label, ident in self.fields]
        if not self.fields:
            lines.append("    double unused; /* (no fields: C needs one) */")
        return "\n".join(lines + ["};"])


@dataclasses.dataclass(frozen=True)
class CFunction:
    """One generated function: ``int name(arguments..., [parameters,] results *out)``.

    Attributes
    ----------
    role : str
        ``"inverse"``, ``"zero_dynamics"``, ``"state_rates"`` or ``"detector_outputs"``.
    name : str
        C identifier.
    arguments : tuple of (str, str)
        ``(label, identifier)`` of the ``double`` arguments, in order.
    argument_struct : CStruct or None
        The ``const struct`` holding the arguments (``arguments="struct"``).
    results : CStruct
    prototype : str
    """

    role: str
    name: str
    arguments: tuple
    argument_struct: object
    results: CStruct
    prototype: str


@dataclasses.dataclass(frozen=True)
class CModule:
    """A generated C99 module: header and source texts, and what they declare.

    Attributes
    ----------
    stem : str
        File names ``<stem>.h`` and ``<stem>.c`` (the prefix of every name).
    header, source : str
    functions : dict str -> CFunction
        By role.
    parameters : tuple of (str, str, float or None)
        ``(parameter name, identifier, value)`` of the parameters the code
        uses (the compiled-in values, or the defaults of the struct).
    parameter_struct : CStruct or None
        With ``parameters="struct"``.
    defaults_function : str or None
        ``void <stem>_default_parameters(struct ... *)`` with ``parameters="struct"``.
    """

    stem: str
    header: str
    source: str
    functions: dict[str, CFunction]
    parameters: tuple[tuple[str, str, float | None], ...]
    parameter_struct: CStruct | None = None
    defaults_function: str | None = None

    @property
    def prototypes(self) -> dict[str, str]:
        """The prototype of each function, by role."""
        return {role: f.prototype for role, f in self.functions.items()}

    def write(self, directory: os.PathLike[str] | str) -> tuple[str, str]:
        """Write ``<stem>.h`` and ``<stem>.c`` into *directory* (atomically); return both paths.

        *directory* is created with its missing parents when it does not
        exist (as ``codegen --lang c -o DIR`` does), under the project's
        output policy (:mod:`bondgraph.files`): nothing is written through a
        link at either file's name, and a file, FIFO or device where the
        directory or a file should be is refused.
        """
        from bondgraph.arguments import require_path

        directory = require_path(directory, "CModule.write: directory", error=CodegenError)
        _check_stem(self.stem)
        files = [f"{self.stem}.h", f"{self.stem}.c"]
        header, source = (os.path.join(directory, name) for name in files)
        # both checked before either is written (no link followed, no device, FIFO or directory replaced)
        check_output_path(directory, directory=True, files=files, what="C output directory")
        if not os.path.isdir(directory):
            try:
                os.makedirs(directory, exist_ok=True)
            except OSError as exc:
                raise CodegenError(f"C output directory {directory!r}: {exc.strerror or exc}") from None
            check_output_path(directory, directory=True, files=files, what="C output directory")
        write_atomic(header, self.header)
        write_atomic(source, self.source)
        return header, source


# ---------------------------------------------------------------- the inverse model


def _plain(inverse, exprs, dsyms):
    """*exprs* (label -> expression) with each output, known input and their derivatives replaced by
    its symbol, the named intermediates they share substituted once (so the results share them)."""
    plain = inverse.to_plain_all([sympy.sympify(e) for e in exprs.values()], dsyms)
    return dict(zip(exprs, plain))


def _ordered_derivative_symbols(inverse):
    ordered = inverse.ordered_derivative_symbols()
    return dict(ordered), ordered


def _derivative_label(inverse, name, k):
    what = f"output {name}" if name in inverse.output_functions else f"known input {name}"
    return what if k == 0 else f"derivative {k} of {what}"


class _Generator:
    """Collects the functions of one C module and prints the header and source.

    File- and function-scope identifiers (functions, struct tags, compiled
    parameters, scalar arguments, temporaries) come from one name table;
    the fields of each struct from a table of their own (members live in
    the struct's namespace; only macros could reach them, and the tables
    refuse every standard macro name and the ``bgi_`` namespace of the
    header guard).
    """

    def __init__(self, stem, title, *, parameters_mode, arguments_mode, parameter_values):
        if parameters_mode not in ("compiled", "struct"):
            raise CodegenError(f"parameters must be 'compiled' or 'struct' (got {parameters_mode!r})")
        if arguments_mode not in ("scalars", "struct"):
            raise CodegenError(f"arguments must be 'scalars' or 'struct' (got {arguments_mode!r})")
        self.stem = stem
        self.title = title
        self.parameters_mode = parameters_mode
        self.arguments_mode = arguments_mode
        self.values = parameter_values  # Symbol -> float or None, every model parameter
        self.table = NameTable(style="c")
        # the generated API is named first: a user name equal to one of these is renamed
        self.api = {key: self.table.name(("api", key), hint) for key, hint in (
            ("in", "in"), ("out", "out"), ("parameters", "parameters"),
            ("parameter_struct", f"{stem}_parameters"), ("defaults", f"{stem}_default_parameters"),
        )}
        self.guard = self.table.private(f"{stem}_h")
        self.structs = {}
        self.parameter_fields = NameTable(style="c")
        self.functions = {}
        self.bodies = []
        self.used_parameters = {}  # an ordered set: parameter -> None (a list's membership test is linear)

    def struct(self, key, hint, members):
        """The struct *key* (created once) of *members*: (label, field key, field hint)."""
        if key not in self.structs:
            fields = NameTable(style="c")
            self.structs[key] = CStruct(self.table.name(("struct", key), f"{self.stem}_{hint}"),
                                        tuple((label, fields.name(fkey, fhint)) for label, fkey, fhint in members))
        return self.structs[key]

    def add(self, role, arguments, exprs, *, result_hint=None, argument_key=None):
        """The function *role* of *arguments* ((label, symbol) list) computing *exprs* (label -> expr).

        *result_hint* derives a result's field name from its label; with
        ``arguments="struct"``, the arguments are the fields of the struct
        *argument_key* (shared by the functions of the same arguments).
        """
        name = self.table.name(("function", role), f"{self.stem}_{role}")
        arg_symbols = [sym for _, sym in arguments]
        exprs = {label: sympy.sympify(e) for label, e in exprs.items()}
        used = set().union(*[e.free_symbols for e in exprs.values()]) if exprs else set()
        clash = sorted(str(s) for s in set(arg_symbols) & set(self.values))
        if clash:
            raise CodegenError(f"{role} function of {self.title}: argument(s) {', '.join(clash)} are also "
                               "parameters of the model (the same symbol cannot be both)")
        stray = used - set(arg_symbols) - set(self.values)
        if stray:
            raise CodegenError(f"{role} function of {self.title}: no argument or parameter for "
                               f"{', '.join(sorted(map(str, stray)))[:200]}")
        for sym in sorted(used & set(self.values), key=str):
            self.used_parameters.setdefault(sym, None)
        hint = result_hint or (lambda label: label)
        results = self.struct(role + "_results", role + "_results",
                              [(label, label, hint(label)) for label in exprs])
        texts, params = {}, []
        if self.arguments_mode == "struct":
            args = self.struct(argument_key, argument_key, [(label, sym, sym.name) for label, sym in arguments])
            texts.update({sym: f"{self.api['in']}->{ident}" for sym, (_, ident) in zip(arg_symbols, args.fields)})
            params.append(f"const struct {args.tag} *{self.api['in']}")
            arg_fields = args.fields
        else:
            args = None
            arg_fields = tuple((label, self.table.name(sym)) for label, sym in arguments)
            params += [f"double {ident}" for _, ident in arg_fields]
        if self.parameters_mode == "struct":
            texts.update({sym: f"{self.api['parameters']}->{self.parameter_field(sym)}" for sym in self.values})
            params.append(f"const struct {self.api['parameter_struct']} *{self.api['parameters']}")
        else:
            texts.update({sym: self.table.name(sym) for sym in used & set(self.values)})
        out = self.api["out"]
        params.append(f"struct {results.tag} *{out}")
        prototype = f"int {name}({', '.join(params)})"
        lines = [f"/* {role.replace('_', ' ')}: {comment_text(self.title)} */", prototype, "{"]
        if args is None:
            lines += [f"    (void){ident};" for (_, ident), sym in zip(arg_fields, arg_symbols) if sym not in used]
        elif not used & set(arg_symbols):
            lines.append(f"    (void){self.api['in']};")
        if self.parameters_mode == "struct" and not used & set(self.values):
            lines.append(f"    (void){self.api['parameters']};")
        targets = [f"{out}->{ident}" for _, ident in results.fields]
        lines += c_statements(targets, list(exprs.values()), CPrinter(self.table, texts), self.table,
                              what=f"{role} function of {self.title}")
        lines += [f"    if (!isfinite({target})) return {k};" for k, target in enumerate(targets, start=1)]
        lines += ["    return 0;", "}"]
        self.bodies.append("\n".join(lines))
        self.functions[role] = CFunction(role, name, tuple(arg_fields), args, results, prototype + ";")

    def parameter_field(self, sym):
        """The field of parameter *sym* in the parameter struct."""
        return self.parameter_fields.name(sym)

    def module(self, description):
        params = []
        for sym in self.used_parameters:
            ident = self.parameter_field(sym) if self.parameters_mode == "struct" else self.table.name(sym)
            params.append((sym.name, ident, self.values[sym]))
        if self.parameters_mode == "compiled":
            missing = [name for name, _, value in params if value is None]
            if missing:
                from bondgraph.numeric_checks import missing_parameters_error

                raise missing_parameters_error(
                    "inverse_to_c", missing, argument="parameter_values", error=CodegenError,
                    alternative="parameters='struct' to pass them at run time")
        structs = list(self.structs.values())
        pstruct = None
        if self.parameters_mode == "struct":
            pstruct = CStruct(self.api["parameter_struct"], tuple((name, ident) for name, ident, _ in params))
            structs.insert(0, pstruct)
        header = [f"/* {comment_text(self.title)}",
                  " * Generated by bondgraph-inversion (C99, no allocation, no global state).",
                  " * Every function returns 0 when all its results are finite, else k: the first",
                  " * non-finite result is field k (1-based) of its result struct.",
                  *[f" * {comment_text(line)}" for line in description], " */",
                  f"#ifndef {self.guard}", f"#define {self.guard}", "",
                  "#ifdef __cplusplus", 'extern "C" {', "#endif", ""]
        for s in structs:
            header += [s.declaration(), ""]
        if pstruct is not None:
            header += ["/* the model's parameter values (NAN where the model gives none) */",
                       f"void {self.api['defaults']}(struct {pstruct.tag} *{self.api['parameters']});", ""]
        header += [f.prototype for f in self.functions.values()]
        header += ["", "#ifdef __cplusplus", "}", "#endif", "", f"#endif /* {self.guard} */", ""]
        source = [f"/* {comment_text(self.title)}: generated by bondgraph-inversion. */",
                  "#include <math.h>", f'#include "{self.stem}.h"', ""]
        if self.parameters_mode == "compiled":
            source += [f"static const double {ident} = {c_double_literal(value, name)}; /* {comment_text(name)} */"
                       for name, ident, value in params]
        else:
            arg = self.api["parameters"]
            source += [f"void {self.api['defaults']}(struct {pstruct.tag} *{arg})", "{"]
            source += [f"    {arg}->{ident} = {'NAN' if value is None else c_double_literal(value, name)};"
                       for name, ident, value in params]
            if not params:
                source.append(f"    {arg}->unused = 0.0;")
            source.append("}")
        source += ["", "\n\n".join(self.bodies), ""]
        return CModule(self.stem, "\n".join(header), "\n".join(source), dict(self.functions), tuple(params),
                       pstruct, self.api["defaults"] if pstruct is not None else None)


#: Longest prefix: the longest generated name (``<prefix>_detector_outputs_results``)
#: must fit in the name table's identifier length.
MAX_PREFIX_LENGTH = 22


def _check_stem(stem):
    if stem.casefold() in C_HEADER_STEMS:
        raise CodegenError(f"prefix {stem!r} would write {stem}.h, the name of a standard C header "
                           f"(it would shadow <{stem.casefold()}.h>): choose another prefix")


def c_stem(prefix: str | None, default: str) -> str:
    """The stem of generated C file and function names: *prefix* checked, else *default* sanitised.

    Raises
    ------
    CodegenError
        A prefix that is not an ASCII identifier, is longer than
        :data:`MAX_PREFIX_LENGTH`, or would name a standard C header.

    Examples
    --------
    >>> c_stem(None, "two tanks"), c_stem("ctl", "ignored")
    ('two_tanks', 'ctl')
    """
    if prefix is not None:
        if not (isinstance(prefix, str) and prefix.isidentifier() and prefix.isascii()):
            raise CodegenError(f"prefix must be an ASCII identifier (got {prefix!r})")
        _check_stem(prefix)
        if len(prefix) > MAX_PREFIX_LENGTH:
            raise CodegenError(f"prefix {prefix!r} is longer than {MAX_PREFIX_LENGTH} characters")
        hint = prefix
    else:
        hint = NameTable(style="c").name("prefix", default)[:MAX_PREFIX_LENGTH - 3].rstrip("_")
    return NameTable(style="c").name("prefix", hint)


def c_file_names(model_name, prefix=None):
    """The files :meth:`CModule.write` writes for a model: ``(<stem>.h, <stem>.c)``.

    Known before any work, so that a command can check its outputs first.

    Examples
    --------
    >>> c_file_names("two tanks")
    ('two_tanks.h', 'two_tanks.c')
    """
    stem = c_stem(prefix, model_name)
    return f"{stem}.h", f"{stem}.c"


def _parameter_values(inverse, overrides):
    try:
        given = inverse.parameter_values(overrides)
    except (ModelError, InversionError) as exc:
        raise CodegenError(f"parameter_values: {exc}") from None
    return {sympy.Symbol(name): given.get(sympy.Symbol(name)) for name in inverse.graph.parameters}


def inverse_to_c(inverse: InverseModel, *, prefix: str | None = None, parameters: str = "compiled",
                 arguments: str = "scalars", include_forward: bool = False,
                 parameter_values: Mapping[str, float] | None = None) -> CModule:
    """C99 header and source of an inverse model.

    Parameters
    ----------
    inverse : InverseModel
    prefix : str, optional
        Prefix of every generated name and stem of the file names (default:
        the model's name, sanitised).
    parameters : {"compiled", "struct"}
        Parameter values compiled in as ``static const double``, or passed
        in a ``struct <prefix>_parameters`` (``<prefix>_default_parameters``
        fills it with the model's values).
    arguments : {"scalars", "struct"}
        ``double`` arguments (each output and its derivatives in output
        order, each known input and the derivatives of it the inverse needs,
        then the zero-dynamics states: the order of
        :meth:`InverseModel.to_numpy`), or one ``const struct
        <prefix>_inverse_arguments *`` with those fields.
    include_forward : bool
        Also generate ``<prefix>_state_rates`` (``dx/dt``) and
        ``<prefix>_detector_outputs`` from :func:`bondgraph.state_equations`
        of the model, of the states then the inputs.
    parameter_values : mapping str -> float, optional
        Values overriding the model's defaults.

    Returns
    -------
    CModule
        ``functions["inverse"]`` computes every result of
        :meth:`InverseModel.expressions` (``functions["inverse"].results``
        names them); ``functions["zero_dynamics"]`` the rates of the
        zero-dynamics states, when there are any.

    Raises
    ------
    CodegenError
        A parameter without a value (compiled mode), a user function, a
        symbol that is neither an argument nor a parameter, a bad option.

    Examples
    --------
    >>> from bondgraph import BondGraph, Sf, C, R, ZeroJunction, De
    >>> import inversion
    >>> bg = BondGraph("tank", parameters={"A": 2.0, "Rout": 0.5})
    >>> bg.add(Sf("Q"), ZeroJunction("J"), C("tank", parameter="A"), R("out", parameter="Rout"), De("h"))
    >>> for a, b in [("Q", "J"), ("J", "tank"), ("J", "out"), ("J", "h")]: _ = bg.connect(a, b)
    >>> module = inverse_to_c(inversion.invert(bg, ["Q"], ["h"]), parameters="struct", arguments="struct")
    >>> print(module.prototypes["inverse"])  # doctest: +NORMALIZE_WHITESPACE
    int tank_inverse(const struct tank_inverse_arguments *in,
        const struct tank_parameters *parameters, struct tank_inverse_results *out);
    >>> [label for label, _ in module.functions["inverse"].results.fields]
    ['Q', 'Q.effort', 'Q.flow', 'q_tank']
    """
    from bondgraph.arguments import require_flag

    from .codegen import checked_inverse

    checked_inverse(inverse, "inverse_to_c")
    include_forward = require_flag(include_forward, "inverse_to_c: include_forward", error=CodegenError)
    stem = c_stem(prefix, inverse.graph.name)
    values = _parameter_values(inverse, parameter_values)
    gen = _Generator(stem, f"inverse model of {inverse.graph.name!r}", parameters_mode=parameters,
                     arguments_mode=arguments, parameter_values=values)
    dsyms, ordered = _ordered_derivative_symbols(inverse)
    args = [(_derivative_label(inverse, name, k), sym) for (name, k), sym in ordered]
    args += [(f"zero-dynamics state {z}", z) for z in inverse.zero_dynamics]
    exprs = _plain(inverse, inverse.expressions(), dsyms)
    gen.add("inverse", args, exprs, argument_key="inverse_arguments")
    if inverse.zero_dynamics:
        rates = _plain(inverse, {str(z): e for z, e in inverse.zero_dynamics.items()}, dsyms)
        gen.add("zero_dynamics", args, rates, result_hint=lambda label: f"d_{label}",
                argument_key="inverse_arguments")
    if include_forward:
        _add_forward(gen, inverse.graph)
    description = [f"outputs {', '.join(inverse.outputs)}; orders "
                   f"{', '.join(f'{k} {v}' for k, v in inverse.orders.items())}"]
    known = {name: k for name, k in inverse.known_input_orders.items() if k >= 0}
    if known:
        description.append("known inputs (not inverted; arguments after the outputs, with the derivatives "
                           "needed): " + ", ".join(
                               f"{name} ({', '.join([name] + [f'{name}_d{j}' for j in range(1, k + 1)])})"
                               for name, k in known.items()))
    if inverse.zero_dynamics:
        description.append(f"zero dynamics of dimension {len(inverse.zero_dynamics)}: "
                           f"{', '.join(map(str, inverse.zero_dynamics))}")
    return gen.module(description)


def _add_forward(gen, graph):
    from bondgraph import state_equations

    eqs = state_equations(graph)
    if eqs.is_dae and not eqs.explicit:
        raise CodegenError(f"forward model of {graph.name!r}: the state equations are implicit (a DAE); "
                           "no C function for them")
    if eqs.input_derivatives:
        raise CodegenError(f"forward model of {graph.name!r}: the state equations need input derivatives "
                           f"({', '.join(map(str, eqs.input_derivatives))}); no C function for them")
    args = [(f"state {x}", x) for x in eqs.states] + [(f"input {u}", u) for u in eqs.inputs]
    rates = {str(x): rhs for x, rhs in zip(eqs.states, eqs.rhs)}
    gen.add("state_rates", args, rates, result_hint=lambda label: f"d_{label}", argument_key="forward_arguments")
    if eqs.outputs:
        gen.add("detector_outputs", args, dict(eqs.outputs), argument_key="forward_arguments")


# ---------------------------------------------------------------- building and calling


def find_compiler(compiler=None):
    """Path of the C compiler: *compiler*, else ``cc`` on the ``PATH``.

    Raises
    ------
    CodegenError
        When there is none.

    Examples
    --------
    >>> find_compiler("definitely-not-a-compiler")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.CodegenError: no C compiler 'definitely-not-a-compiler' on the PATH
    """
    name = compiler or "cc"
    path = shutil.which(name)
    if path is None:
        raise CodegenError(f"no C compiler {name!r} on the PATH")
    return path


def build_shared_library(module, directory, *, compiler=None, flags=STRICT_FLAGS + ("-O2",), extra_sources=()):
    """Compile *module* into a shared library in *directory* and load it.

    The library's file name carries a hash of the sources and flags: a
    module already built there is loaded again without compiling.  A
    shared library is code this process runs, so *directory* must be one
    only its owner can write to (not ``/tmp`` itself: a private
    subdirectory), and a library found there must be the owner's too.

    Parameters
    ----------
    module : CModule
    directory : path
        Receives ``<stem>.h``, ``<stem>.c`` and the library.
    compiler : str, optional
        Default ``cc``.
    flags : sequence of str
        Default :data:`STRICT_FLAGS` and ``-O2``.
    extra_sources : sequence of (file name, text)
        More C files compiled into the same library.

    Returns
    -------
    CompiledModule

    Raises
    ------
    CodegenError
        No compiler, the compiler failed (its first lines of output in the
        message), a directory or library that others can write to, an extra
        source name that is not a plain ``.c`` file name.
    """
    cc = find_compiler(compiler)
    _check_private(directory, "build directory")
    _, source = module.write(directory)
    sources = [source]
    for name, text in extra_sources:
        if os.path.basename(name) != name or not name.endswith(".c") or name.startswith("."):
            raise CodegenError(f"extra source name {name!r} must be a plain file name ending in .c")
        path = os.path.join(os.fspath(directory), name)
        write_atomic(path, text)
        sources.append(path)
    digest = hashlib.sha256("\0".join([module.header, module.source, *flags,
                                       *(t for _, t in extra_sources)]).encode()).hexdigest()[:16]
    library = os.path.join(os.fspath(directory), f"{module.stem}-{digest}.so")
    if os.path.exists(library):
        _check_private(library, "shared library")
    else:
        temporary = library + f".{os.getpid()}.tmp"
        command = [cc, *flags, "-shared", "-fPIC", "-o", temporary, *sources, "-lm"]
        done = subprocess.run(command, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            text = (done.stderr or done.stdout).strip().splitlines()
            raise CodegenError(f"C compiler failed on {module.stem}.c (status {done.returncode}): "
                               + " | ".join(text[:6]))
        os.replace(temporary, library)
    return CompiledModule(module, library)


def _check_private(path, what):
    """Refuse *path* when another user owns it or may write to it (POSIX; nothing to check elsewhere)."""
    if not hasattr(os, "getuid"):
        return
    try:
        info = os.stat(path)
    except OSError as exc:
        raise CodegenError(f"{what} {os.fspath(path)!r}: {exc.strerror}") from None
    if info.st_uid != os.getuid() or info.st_mode & 0o022:
        raise CodegenError(f"{what} {os.fspath(path)!r} is writable by other users or not owned by this user: "
                           "a library built or found there could be replaced; use a private directory")


def _ctypes_struct(struct):
    fields = [(ident, ctypes.c_double) for _, ident in struct.fields] or [("unused", ctypes.c_double)]
    return type(f"C_{struct.tag}", (ctypes.Structure,), {"_fields_": fields})


class CompiledModule:
    """A built :class:`CModule`, its functions callable from Python through :mod:`ctypes`.

    Parameters
    ----------
    module : CModule
    library : path
        The shared library built from it.

    Attributes
    ----------
    library : ctypes.CDLL
    """

    def __init__(self, module, library):
        self.module = module
        self.path = os.fspath(library)
        self.library = ctypes.CDLL(self.path)
        self._types = {}
        self._parameters = None
        if module.parameter_struct is not None:
            ptype = self._type(module.parameter_struct)
            defaults = getattr(self.library, module.defaults_function)
            defaults.argtypes = [ctypes.POINTER(ptype)]
            defaults.restype = None
            self._parameters = ptype()
            defaults(ctypes.byref(self._parameters))

    def _type(self, struct):
        if struct.tag not in self._types:
            self._types[struct.tag] = _ctypes_struct(struct)
        return self._types[struct.tag]

    def default_parameters(self):
        """The values ``<stem>_default_parameters`` fills in (struct mode), by parameter name."""
        if self._parameters is None:
            raise CodegenError(f"{self.module.stem}: parameters are compiled in (no parameter struct)")
        return {name: getattr(self._parameters, ident) for name, ident in self.module.parameter_struct.fields}

    def function(self, role, parameters=None):
        """A Python callable ``f(*arguments) -> dict label -> float`` for the C function *role*.

        Parameters
        ----------
        role : str
            A key of ``module.functions``.
        parameters : mapping name -> float, optional
            Values overriding the defaults (struct mode only).

        Raises
        ------
        CodegenError
            Unknown role or parameter; :class:`~inversion.codegen.NonFiniteResult`
            from the callable when the C function reports a non-finite result.
        """
        from .codegen import NonFiniteResult

        spec = self.module.functions.get(role)
        if spec is None:
            raise CodegenError(f"{self.module.stem}: no C function {role!r} "
                               f"(there are {', '.join(self.module.functions)})")
        cfunc = getattr(self.library, spec.name)
        rtype = self._type(spec.results)
        argtypes, fixed = [], []
        atype = self._type(spec.argument_struct) if spec.argument_struct is not None else None
        argtypes += [ctypes.POINTER(atype)] if atype is not None else [ctypes.c_double] * len(spec.arguments)
        if self.module.parameter_struct is not None:
            pvals = type(self._parameters).from_buffer_copy(self._parameters)
            known = dict(self.module.parameter_struct.fields)
            for name, value in (parameters or {}).items():
                if name not in known:
                    raise CodegenError(f"{self.module.stem}: unknown parameter {name!r}")
                setattr(pvals, known[name], float(value))
            argtypes.append(ctypes.POINTER(type(pvals)))
            fixed.append(ctypes.byref(pvals))
        elif parameters:
            raise CodegenError(f"{self.module.stem}: parameters are compiled in; regenerate with "
                               "parameters='struct' to pass values")
        argtypes.append(ctypes.POINTER(rtype))
        cfunc.argtypes = argtypes
        cfunc.restype = ctypes.c_int
        labels = spec.results.labels
        idents = [ident for _, ident in spec.results.fields]
        n = len(spec.arguments)

        def call(*args):
            if len(args) != n:
                raise CodegenError(f"{spec.name} takes {n} arguments ({len(args)} given)")
            out = rtype()
            if atype is not None:
                status = cfunc(ctypes.byref(atype(*map(float, args))), *fixed, ctypes.byref(out))
            else:
                status = cfunc(*map(float, args), *fixed, ctypes.byref(out))
            if status:
                raise NonFiniteResult(f"{spec.name}: result {labels[status - 1]!r} is not finite "
                                      "(outside the model's domain, e.g. a zero volume)")
            return {label: getattr(out, ident) for label, ident in zip(labels, idents)}

        call.__name__ = spec.name
        call.keepalive = fixed
        return call
