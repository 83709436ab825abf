"""Unique, valid identifiers for generated code: one name table per generated unit.

Every code generator of the toolkit (numpy modules, scalar functions, C)
names what it prints through a :class:`NameTable`:

* :meth:`NameTable.name` gives each *object* (a sympy ``Symbol`` or
  ``Dummy``, or a string key) one identifier derived from a hint (its
  user-facing name), sanitised to ASCII letters, digits and underscores,
  never a keyword, builtin or reserved word of the target language, and
  never equal to the identifier of another object.  The key is the object
  itself, not its ``.name``: two distinct ``Dummy`` symbols that both read
  ``h2_d1`` get two identifiers.
* :meth:`NameTable.private` and :meth:`NameTable.fresh` give internal
  names (``_np``, captured builtins, temporaries) in a namespace no
  user-derived name can enter: in Python they start with ``_`` and
  user-derived names never do (leading underscores are stripped from
  hints); in C they start with ``bgi_``, which user-derived names never
  keep unchanged.

Examples
--------
>>> import sympy
>>> table = NameTable()
>>> y, d1, d1_param = sympy.Symbol("y"), sympy.Dummy("y_d1"), sympy.Symbol("y_d1")
>>> table.name(y), table.name(d1, "y_d1"), table.name(d1_param), table.name(sympy.Symbol("lambda"))
('y', 'y_d1', 'y_d1_2', 'lambda_')
>>> table.private("float"), table[d1]
('_float', 'y_d1')
>>> NameTable(style="c").name("x", "double"), NameTable(style="c").private("tmp")
('double_', 'bgi_tmp')
"""

import builtins
import keyword
import re

import sympy

from bondgraph.exceptions import CodegenError

__all__ = ["NameTable", "NameTablePrinter", "PYTHON_RESERVED", "C_RESERVED", "C_MATH_FUNCTIONS", "C_HEADER_STEMS",
           "MAX_IDENTIFIER_LENGTH", "is_c_reserved"]

#: Longest identifier derived from a hint (C99 guarantees 63 significant
#: characters for internal identifiers); a uniqueness suffix may follow.
MAX_IDENTIFIER_LENGTH = 48

#: Python names a user-derived identifier never takes: keywords (hard and
#: soft), builtins, the module names generated code may import, and the
#: names of the module-level dunders.
PYTHON_RESERVED = frozenset(
    set(keyword.kwlist)
    | set(getattr(keyword, "softkwlist", ()))
    | set(dir(builtins))
    | {"np", "numpy", "math", "sympy", "scipy", "cmath", "os", "sys", "self", "cls"}
)

_C_KEYWORDS = """
auto break case char const continue default do double else enum extern float for goto if inline
int long register restrict return short signed sizeof static struct switch typedef union unsigned
void volatile while bool true false alignas alignof asm catch class constexpr const_cast decltype
delete dynamic_cast explicit export friend mutable namespace new noexcept nullptr operator private
protected public reinterpret_cast static_assert static_cast template this thread_local throw try
typeid typename using virtual wchar_t char16_t char32_t and and_eq bitand bitor compl not not_eq
or or_eq xor xor_eq complex imaginary noreturn main typeof typeof_unqual char8_t concept requires
co_await co_return co_yield consteval constinit import module elifdef elifndef embed pragma
"""
#: Functions of <math.h> (C99, C11, C23 and the POSIX / GNU extensions of
#: common C libraries), without their type suffixes: each is reserved with
#: every suffix a C library declares (``sinf``, ``sinl``, ``sinf128``,
#: ``sinf32x``, ``sind64``...), see :func:`is_c_reserved`.
C_MATH_FUNCTIONS = frozenset("""
acos asin atan atan2 cos sin tan acosh asinh atanh cosh sinh tanh exp exp2 expm1 exp10 pow10 frexp
ilogb llogb ldexp log log10 log1p log2 logb logp1 log2p1 log10p1 exp2m1 exp10m1 modf scalbn scalbln
cbrt fabs hypot pow sqrt rsqrt compoundn pown powr rootn erf erfc lgamma lgamma_r tgamma gamma gamma_r
ceil floor nearbyint rint lrint llrint round lround llround trunc roundeven fromfp ufromfp fromfpx
ufromfpx fmod remainder remquo copysign nan nextafter nexttoward nextup nextdown fdim fmax fmin
fmaximum fminimum fmaximum_mag fminimum_mag fmaximum_num fminimum_num fmaximum_mag_num
fminimum_mag_num fmaxmag fminmag fma canonicalize totalorder totalordermag getpayload setpayload
setpayloadsig quantize samequantum quantum llquantexp encodedec decodedec encodebin decodebin
acospi asinpi atanpi atan2pi cospi sinpi tanpi sincos drem finite significand scalb isinf isnan
j0 j1 jn y0 y1 yn signgam matherr fpclassify isfinite isnormal signbit iscanonical issignaling
issubnormal iszero isgreater isgreaterequal isless islessequal islessgreater isunordered iseqsig
""".split())
_C_MATH_MACROS = """
HUGE_VAL HUGE_VALF HUGE_VALL INFINITY NAN SNAN SNANF SNANL math_errhandling MATH_ERRNO MATH_ERREXCEPT
float_t double_t _Float32 _Float64 _Float128 _Float32x _Float64x DEC_INFINITY DEC_NAN MAXFLOAT
X_TLOSS DOMAIN SING OVERFLOW UNDERFLOW TLOSS PLOSS HUGE exception
"""
_C_LIBRARY = """
size_t ptrdiff_t NULL offsetof max_align_t nullptr_t unreachable errno assert static_assert
int8_t int16_t int32_t int64_t uint8_t uint16_t uint32_t uint64_t intptr_t uintptr_t intmax_t
uintmax_t SIZE_MAX PTRDIFF_MAX PTRDIFF_MIN SIG_ATOMIC_MAX SIG_ATOMIC_MIN WCHAR_MAX WCHAR_MIN
WINT_MAX WINT_MIN CHAR_BIT CHAR_MAX CHAR_MIN SCHAR_MAX SCHAR_MIN UCHAR_MAX SHRT_MAX SHRT_MIN
USHRT_MAX INT_MAX INT_MIN UINT_MAX LONG_MAX LONG_MIN ULONG_MAX LLONG_MAX LLONG_MIN ULLONG_MAX
MB_LEN_MAX EOF FILE fpos_t stdin stdout stderr printf fprintf sprintf snprintf puts fputs
malloc calloc realloc free abort exit atexit abs labs llabs div ldiv lldiv qsort bsearch rand srand
setjmp longjmp jmp_buf va_list va_start va_end va_arg va_copy signal raise sig_atomic_t time clock
clock_t time_t CLOCKS_PER_SEC BUFSIZ FILENAME_MAX RAND_MAX EXIT_SUCCESS EXIT_FAILURE I complex_I
_Complex_I imaginary_I DECIMAL_DIG alignas alignof noreturn bool true false __bool_true_false_are_defined
"""
#: C names a user-derived identifier never takes: C99/C11/C23 and C++
#: keywords, every function of <math.h> with its type suffixes, the macros
#: of <math.h>, <stddef.h> and <float.h>, and the common names of
#: <stdint.h>, <stdlib.h>, <stdio.h>, <limits.h> and friends.  The names the
#: C standard reserves by pattern (``is[a-z]``, ``to[a-z]``, ``str[a-z]``,
#: ``mem[a-z]``, ``wcs[a-z]``, ``E[0-9A-Z]``, ``FE_``, ``FP_``, ``DBL_``,
#: ``..._t``, ``__``...) are refused too, by :func:`is_c_reserved`.
C_RESERVED = frozenset((_C_KEYWORDS + _C_MATH_MACROS + _C_LIBRARY).split()) | C_MATH_FUNCTIONS

#: Standard C headers (C89 to C23) and the common POSIX ones: no generated
#: file is named like one (``math.h`` would shadow ``<math.h>``), compared
#: without case (case-insensitive file systems).
C_HEADER_STEMS = frozenset("""
assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal stdalign
stdarg stdatomic stdbit stdbool stdckdint stddef stdint stdio stdlib stdnoreturn string tgmath
threads time uchar wchar wctype unistd fcntl pthread dirent dlfcn strings syslog termios poll sched
semaphore spawn regex glob fnmatch libgen netdb pwd grp utime utmp wordexp iconv langinfo monetary
nl_types search aio cpio tar mqueue ndbm ftw fmtmsg ulimit alloca malloc memory features endian
""".split())

_C_RESERVED_PATTERN = re.compile(
    r"(E[0-9A-Z]|PRI[a-zX]|SCN[a-zX]|SIG[A-Z_]|LC_[A-Z]|FLT_|DBL_|LDBL_|DEC\d|FP_|FE_|M_|MATH_|"
    r"HUGE_VAL|SNAN|TIME_|ATOMIC_|atomic_|memory_order|cnd_|mtx_|thrd_|tss_|once_flag|cr_|Py|PY|"
    r"(is|to|str|mem|wcs|wmem)[a-z]|U?INT\w*_(MAX|MIN|C|WIDTH)$|bgi_|_)"
    r"|.*(_t$|__)"
)
#: A type suffix of a <math.h> function: float, long double, the _FloatN,
#: _FloatNx and _DecimalN types.
_C_MATH_SUFFIX = re.compile(r"(f|l|f\d+x?|d\d+)$")
#: C23's narrowing operations (``fadd``, ``daddl``, ``f32mulf64``...).
_C_NARROWING = re.compile(r"(f|d|f\d+x?|d\d+)(add|sub|mul|div|fma|sqrt)(f\d+x?|d\d+|l)?$")


def is_c_reserved(ident):
    """Whether *ident* may not be a user-derived C identifier (see :data:`C_RESERVED`).

    Examples
    --------
    >>> [is_c_reserved(n) for n in ("sinf", "fabsl", "nanf128", "isalpha", "strtod", "EDOM", "speed")]
    [True, True, True, True, True, True, False]
    """
    if ident in C_RESERVED or _C_RESERVED_PATTERN.match(ident) or _C_NARROWING.match(ident):
        return True
    if ident.casefold() in C_HEADER_STEMS:
        return True
    base = _C_MATH_SUFFIX.sub("", ident[:-2] if ident.endswith("_r") else ident)
    return base in C_MATH_FUNCTIONS


_NOT_IDENT = re.compile(r"[^0-9A-Za-z_]")
_STYLES = {"python": ("_", PYTHON_RESERVED), "c": ("bgi_", C_RESERVED)}


class NameTable:
    """Unique, valid identifiers for symbols and internal helpers of one generated unit.

    Parameters
    ----------
    reserved : iterable of str
        Extra identifiers user-derived names must avoid (beside the
        language's :data:`PYTHON_RESERVED` or :data:`C_RESERVED`).
    style : {"python", "c"}
        Target language.

    Examples
    --------
    >>> table = NameTable(reserved={"evaluate"})
    >>> table.name("f", "evaluate"), table.name("g", "2 x"), table.name("h", "_d_x")
    ('evaluate_', 'v2_x', 'd_x')
    """

    def __init__(self, *, reserved=(), style="python"):
        if style not in _STYLES:
            raise CodegenError(f"NameTable: style must be 'python' or 'c' (got {style!r})")
        self.style = style
        self._prefix, base = _STYLES[style]
        if isinstance(reserved, str):
            raise CodegenError("NameTable: reserved must be a collection of names, not a string")
        self._reserved = frozenset(base) | frozenset(str(r) for r in reserved)
        self._names = {}  # key -> identifier
        self._taken = set()
        self._fresh_count = {}

    # -- user-derived names -------------------------------------------------
    def name(self, obj, hint=None):
        """The identifier of *obj*, created from *hint* on first use.

        Parameters
        ----------
        obj : sympy.Symbol, sympy.Dummy, str or other hashable
            What the identifier stands for; keyed on the object itself.
        hint : str, optional
            The user-facing name to derive the identifier from (default:
            ``obj.name`` or ``str(obj)``).  Ignored once *obj* is named.

        Returns
        -------
        str
        """
        key = _key(obj)
        if key in self._names:
            return self._names[key]
        if hint is None:
            hint = getattr(obj, "name", obj)
        ident = self._unique(self._sanitise(str(hint)))
        self._names[key] = ident
        return ident

    def __getitem__(self, obj):
        """The identifier already given to *obj* (``KeyError`` if none)."""
        return self._names[_key(obj)]

    def __contains__(self, obj):
        return _key(obj) in self._names

    def get(self, obj, default=None):
        """The identifier of *obj*, or *default* when it has none."""
        return self._names.get(_key(obj), default)

    # -- internal names -----------------------------------------------------
    def private(self, hint):
        """A stable internal identifier for *hint* (the same for the same hint).

        No user-derived name can ever equal it.

        Examples
        --------
        >>> t = NameTable(); t.private("np"), t.private("np"), t.name("x", "_np")
        ('_np', '_np', 'np_')
        """
        key = ("private", str(hint))
        if key not in self._names:
            self._names[key] = self._unique(self._prefix + self._core(str(hint)), private=True)
        return self._names[key]

    def fresh(self, hint="tmp", obj=None):
        """A new internal identifier on every call (temporaries).

        Parameters
        ----------
        hint : str
        obj : hashable, optional
            An object (a sympy ``Dummy`` standing for a temporary) the new
            identifier is given to: ``table[obj]`` and printing find it.

        Examples
        --------
        >>> t = NameTable(); t.fresh("s"), t.fresh("s")
        ('_s0', '_s1')
        """
        if obj is not None and _key(obj) in self._names:
            raise CodegenError(f"NameTable: {str(obj)[:80]!r} is already named {self._names[_key(obj)]!r}")
        core = self._prefix + self._core(str(hint))
        while True:
            k = self._fresh_count.get(core, 0)
            self._fresh_count[core] = k + 1
            ident = f"{core}{k}"
            if ident not in self._taken:
                self._taken.add(ident)
                if obj is not None:
                    self._names[_key(obj)] = ident
                return ident

    # -- helpers --------------------------------------------------------------
    def _core(self, text):
        ident = _NOT_IDENT.sub("_", text).lstrip("_")[:MAX_IDENTIFIER_LENGTH].rstrip("_")
        ident = re.sub("__+", "_", ident)
        return ident or "v"

    def _sanitise(self, hint):
        ident = self._core(hint)
        if ident[0].isdigit():
            ident = "v" + ident
        if self._is_reserved(ident):
            ident += "_"
        if self._is_reserved(ident):
            ident = "v_" + ident
        return ident

    def _is_reserved(self, ident):
        if ident in self._reserved or ident.startswith(self._prefix):
            return True
        return self.style == "c" and is_c_reserved(ident)

    def _unique(self, ident, private=False):
        # the suffix never doubles an underscore (C reserves names with "__")
        base, k = ident.rstrip("_") or "v", 1
        while ident in self._taken or (not private and self._is_reserved(ident)):
            k += 1
            ident = f"{base}_{k}"
            if k > 1000 and not private and self._is_reserved(ident):
                base, k = "v_" + base, 1  # every suffix of base is reserved: leave its namespace
        self._taken.add(ident)
        return ident


def _key(obj):
    # strings and sympy objects never share a key, whatever their equality rules
    return ("str", obj) if isinstance(obj, str) else ("obj", obj)


class NameTablePrinter:
    """Printer mixin: every symbol is printed through the printer's name table.

    The printer sets ``self._name_table`` (a :class:`NameTable`) before
    printing.  A symbol the table does not know raises
    :class:`~bondgraph.exceptions.CodegenError` instead of being printed
    under its own (possibly colliding) name.

    Examples
    --------
    >>> from sympy.printing.pycode import PythonCodePrinter
    >>> class P(NameTablePrinter, PythonCodePrinter): pass
    >>> p = P(); p._name_table = NameTable()
    >>> a, b = sympy.Dummy("x"), sympy.Symbol("x")
    >>> _ = p._name_table.name(a), p._name_table.name(b)
    >>> p.doprint(a + 2*b)
    'x + 2*x_2'
    """

    def _print_Symbol(self, expr):
        ident = self._name_table.get(expr)
        if ident is None:
            raise CodegenError(f"generated code: no name for symbol {str(expr)[:80]!r} (not an argument)")
        return ident

    _print_Dummy = _print_Symbol
