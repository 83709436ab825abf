"""Generated C always compiles, or is refused clearly (issue 20, section 2).

* Names: every identifier the system's ``<math.h>``, ``<stddef.h>`` and
  ``<float.h>`` declare (read from the preprocessor, an independent list)
  is reserved; models whose names are drawn from the reserved lists build
  with the strict flags and give the numbers of the same model under plain
  names.
* File names: a model named like a standard header never writes that
  header's name.
* Constants: exact numbers beyond the range of a double (chains of
  transformers of large moduli) are printed in scaled form, and give the
  exact value (computed with Python's exact fractions) wherever the result
  is representable; a constant standing alone that no double holds is
  refused by name; tiny ones are not truncated to zero.  The same for the
  numpy and scalar Python generators.
"""

import fractions
import re
import shutil
import subprocess

import numpy as np
import pytest
import sympy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bondgraph
import inversion
from bondgraph import BondGraph, C, De, Df, I, OneJunction, R, Se, Sf, TF, ZeroJunction
from bondgraph.exceptions import BondGraphError, CodegenError
from inversion.ccodegen import STRICT_FLAGS, CompiledModule, build_shared_library, inverse_to_c
from inversion.codegen import compile_function, compile_scalar_function
from inversion.naming import C_HEADER_STEMS, C_MATH_FUNCTIONS, C_RESERVED, NameTable, is_c_reserved

CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler 'cc' on the PATH")

HEADERS = ("math.h", "stddef.h", "float.h")


def declared_identifiers(defines=()):
    """Identifiers (not starting with '_') the system headers define as macros or declare."""
    text = "".join(f"#include <{h}>\n" for h in HEADERS)
    flags = [f"-D{d}" for d in defines]
    macros = subprocess.run([CC, "-std=c99", *flags, "-E", "-dM", "-x", "c", "-"], input=text,
                            capture_output=True, text=True, check=True).stdout
    names = set(re.findall(r"^#define ([A-Za-z]\w*)", macros, flags=re.M))
    code = subprocess.run([CC, "-std=c99", *flags, "-E", "-P", "-x", "c", "-"], input=text,
                          capture_output=True, text=True, check=True).stdout
    names |= set(re.findall(r"\b([A-Za-z]\w*)\s*\(", code))  # functions (and their parameters' types)
    names |= set(re.findall(r"\b([A-Za-z]\w*)\s*;", code))  # typedef names, the last word of a declaration
    keywords = {"int", "long", "double", "float", "char", "void", "const", "extern", "unsigned", "signed",
                "short", "typedef", "struct", "union", "enum", "return", "sizeof", "restrict", "inline"}
    return names - keywords


@needs_cc
@pytest.mark.parametrize("defines", [(), ("_GNU_SOURCE",), ("_DEFAULT_SOURCE", "_XOPEN_SOURCE=700")])
def test_every_identifier_the_system_headers_declare_is_reserved(defines):
    declared = declared_identifiers(defines)
    assert {"sin", "sinf", "fabsl", "nanf", "HUGE_VAL", "INFINITY", "isnan"} <= declared | {"isnan"}
    missing = sorted(name for name in declared if not is_c_reserved(name))
    assert not missing, f"declared by {HEADERS} with {defines} but not reserved: {missing[:30]}"


def test_the_name_table_never_gives_a_declared_or_reserved_form():
    forms = ["sinf", "cosl", "fabsl", "nanf", "sqrtf128", "expf32x", "HUGE_VALF", "FP_NAN", "FP_INFINITE",
             "M_PI", "M_E", "FLT_EPSILON", "DBL_MAX", "LDBL_DIG", "DECIMAL_DIG", "isalpha", "isx", "tolower",
             "tox", "strtod", "strx", "memchr", "memx", "wcslen", "EDOM", "E2", "FE_ALL_EXCEPT",
             "size_t", "my_t", "a__b", "_Bool", "_X", "__x", "daddl", "fsqrt", "f32mulf64", "signgam",
             "math_errhandling", "offsetof", "NULL", "max_align_t", "typeof", "_Generic", "Math", "STDIO",
             "int32_t", "INT32_MAX", "UINT64_C"]
    table = NameTable(style="c")
    for form in forms:
        ident = table.name(("hint", form), form)
        assert not is_c_reserved(ident) and ident not in C_RESERVED, (form, ident)
        assert re.fullmatch(r"[A-Za-z]\w*", ident) and "__" not in ident
    assert is_c_reserved("sinf") and not is_c_reserved("speed") and not is_c_reserved("sinus")


# ------------------------------------------------------------------ hostile names, compiled in batches

PLAIN = dict(C1="C1", C2="C2", R12="R12", R2="R2", Q="Q", eC1="tank1", eR12="pipe", eC2="tank2",
             eR2="outlet", h2="h2")
ROLES = sorted(PLAIN)


def two_tanks(model_name, n):
    """The two tanks of examples/two_tanks_h2.toml (flow Q in, level h2 out) under the names *n*."""
    bg = BondGraph(model_name, parameters={n["C1"]: 1.0, n["C2"]: 0.5, n["R12"]: 2.0, n["R2"]: 1.0})
    bg.add(Sf(n["Q"]), ZeroJunction("J1"), C(n["eC1"], parameter=sympy.Symbol(n["C1"])),
           OneJunction("J12"), R(n["eR12"], parameter=sympy.Symbol(n["R12"])), ZeroJunction("J2"),
           C(n["eC2"], parameter=sympy.Symbol(n["C2"])), R(n["eR2"], parameter=sympy.Symbol(n["R2"])),
           De(n["h2"]))
    for a, b in [(n["Q"], "J1"), ("J1", n["eC1"]), ("J1", "J12"), ("J12", n["eR12"]), ("J12", "J2"),
                 ("J2", n["eC2"]), ("J2", n["eR2"]), ("J2", n["h2"])]:
        bg.connect(a, b)
    return inversion.invert(bg, [n["Q"]], [n["h2"]])


def _reserved_pool():
    suffixed = {f"{base}{suffix}" for base in C_MATH_FUNCTIONS for suffix in ("f", "l", "f128", "f32x", "d64")}
    pool = set(C_RESERVED) | suffixed | set(C_HEADER_STEMS)
    if CC is not None:
        pool |= declared_identifiers(("_GNU_SOURCE",))
    # names the model itself refuses (the time, sympy's constants) are another test's business
    return sorted(name for name in pool if name.isidentifier() and not name.startswith("_")
                  and name not in ("t", "E", "I", "S", "N", "O", "Q", "pi", "oo", "nan", "zoo"))


RESERVED_POOL = _reserved_pool()


POINTS = np.random.default_rng(5).uniform(0.2, 2.0, size=(6, 3))
_PLAIN_NUMBERS = {}


def plain_numbers(parameters, arguments, build_dir):
    """The plain model's results at POINTS (built once per option pair)."""
    if (parameters, arguments) not in _PLAIN_NUMBERS:
        module = inverse_to_c(two_tanks("tanks", PLAIN), parameters=parameters, arguments=arguments)
        compiled = build_shared_library(module, build_dir)
        _PLAIN_NUMBERS[parameters, arguments] = [compiled.function("inverse")(*row) for row in POINTS]
    return _PLAIN_NUMBERS[parameters, arguments]


@needs_cc
@settings(max_examples=4, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow,
                                                                               HealthCheck.function_scoped_fixture])
@given(drawn=st.lists(st.sampled_from(RESERVED_POOL), min_size=2 * len(ROLES), max_size=2 * len(ROLES),
                      unique=True),
       model_name=st.sampled_from(RESERVED_POOL), modes=st.sampled_from([("compiled", "scalars"),
                                                                         ("struct", "struct")]))
def test_names_drawn_from_the_reserved_lists_compile_and_give_the_plain_numbers(drawn, model_name, modes,
                                                                                 tmp_path_factory):
    """Two models per example, every name reserved, compiled with the strict flags in one library."""
    parameters, arguments = modes
    build_dir = tmp_path_factory.mktemp("reserved")
    points = POINTS
    expected = plain_numbers(parameters, arguments, build_dir)
    modules = []
    for k in range(2):
        names = dict(zip(ROLES, drawn[k * len(ROLES):(k + 1) * len(ROLES)]))
        try:
            inverse = two_tanks(f"{model_name}{'' if k == 0 else '2'}", names)
        except BondGraphError as exc:  # a name the toolkit refuses: refused by name, not by a crash
            assert any(n in str(exc) for n in names.values()), exc
            continue
        modules.append((names, inverse_to_c(inverse, parameters=parameters, arguments=arguments,
                                            include_forward=True)))
    if not modules:
        return
    for _, module in modules:
        assert module.stem.casefold() not in C_HEADER_STEMS
    first, *rest = [m for _, m in modules]
    for module in rest:
        module.write(build_dir)
    built = build_shared_library(first, build_dir, extra_sources=[(f"{m.stem}.c", m.source) for m in rest])
    back = {v: k for k, v in PLAIN.items()}
    for names, module in modules:
        inverse_fn = CompiledModule(module, built.path).function("inverse")
        to_plain = {v: PLAIN[k] for k, v in names.items()}
        for row, plain in zip(points, expected):
            got = inverse_fn(*row)
            # result labels are the user's names (Q, Q.effort, q_<tank>): map them back
            mapped = {}
            for label, value in got.items():
                head, dot, tail = label.partition(".")
                if head.startswith("q_") and head not in names.values():
                    head = "q_" + to_plain[head[2:]]
                else:
                    head = to_plain[head]
                mapped[head + dot + tail] = value
            assert set(mapped) == set(plain) and back
            for key in plain:
                assert mapped[key] == pytest.approx(plain[key], rel=1e-14, abs=0), key


# ------------------------------------------------------------------ file names


@needs_cc
@pytest.mark.parametrize("model_name", ["math", "Math", "stdio", "float", "string", "stddef"])
def test_a_model_named_like_a_standard_header_never_writes_it(model_name, tmp_path):
    inverse = two_tanks(model_name, PLAIN)
    module = inverse_to_c(inverse)
    assert module.stem.casefold() not in C_HEADER_STEMS
    header, source = module.write(tmp_path)
    assert {p.name for p in tmp_path.iterdir()} == {f"{module.stem}.h", f"{module.stem}.c"}
    # the output folder on the include path: <math.h> is still the system's
    caller = (f'#include <math.h>\n#include "{module.stem}.h"\n'
              "double caller(double x) { return sqrt(x) + HUGE_VAL * 0.0; }\n")
    (tmp_path / "caller.c").write_text(caller)
    subprocess.run([CC, *STRICT_FLAGS, "-I", str(tmp_path), "-c", str(tmp_path / "caller.c"), "-o",
                    str(tmp_path / "caller.o")], check=True, capture_output=True)
    subprocess.run([CC, *STRICT_FLAGS, "-I", str(tmp_path), "-c", source, "-o", str(tmp_path / "m.o")],
                   check=True, capture_output=True)


@pytest.mark.parametrize("prefix", ["math", "Stdlib", "time"])
def test_an_explicit_prefix_naming_a_standard_header_is_refused(prefix):
    with pytest.raises(CodegenError, match=rf"prefix '{prefix}'.*standard C header"):
        inverse_to_c(two_tanks("tanks", PLAIN), prefix=prefix)


# ------------------------------------------------------------------ constants beyond a double


def transformer_chain(count, modulus, *, as_float=False):
    """Force F through *count* transformers of modulus *modulus* onto a mass m with damper b: v out."""
    bg = BondGraph("chain", parameters={"m": 1.0, "b": 0.5})
    bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), R("damper", parameter="b"), Df("v"))
    previous = "F"
    for k in range(count):
        exact = sympy.Rational(modulus.numerator, modulus.denominator)
        bg.add(TF(f"T{k}", parameter=sympy.Float(float(modulus)) if as_float else exact))
        bg.connect(previous, f"T{k}")
        previous = f"T{k}"
    bg.connect(previous, "J")
    for name in ("mass", "damper", "v"):
        bg.connect("J", name)
    return inversion.invert(bg, ["F"], ["v"])


def exact_force(count, modulus, v, dv):
    """F = M**count * (m dv + b v) exactly: the chain's effort gain (an independent route)."""
    M = fractions.Fraction(modulus) ** count
    return M * (fractions.Fraction(1) * fractions.Fraction(dv) + fractions.Fraction(1, 2) * fractions.Fraction(v))


def exact_flow(count, modulus, v):
    return fractions.Fraction(v) / fractions.Fraction(modulus) ** count


def representable(x):
    """Whether the exact fraction *x* is a normal double (or zero)."""
    return x == 0 or fractions.Fraction(2) ** -1022 <= abs(x) <= fractions.Fraction(17, 10) * 10**308


F = fractions.Fraction
CHAINS = [(6, F(10**60), False), (4, F(10**90), False), (6, F(10**60), True), (3, F(1, 10**120), False)]


def chain_points(count, modulus):
    """Points (v, dv) from 1e-300 to 1e300 where F and its flow are finite and one is a normal double.

    The other underflows (to a subnormal or zero) wherever the chain's gain is beyond a double:
    the exact value rounded is still the reference.
    """
    rng = np.random.default_rng(count)
    pts = []
    for exponent in rng.uniform(-300, 300, size=600):
        v = float(10.0**exponent) * rng.choice([-1.0, 1.0])
        dv = v * rng.uniform(-3, 3)
        force, flow = exact_force(count, modulus, v, dv), exact_flow(count, modulus, v)
        if max(abs(force), abs(flow)) < 10**308 and (representable(force) or representable(flow)):
            pts.append((v, dv))
    assert len(pts) >= 20
    return np.array(pts[:40])


def rate_points(count, modulus):
    """Force values F from 1e-300 to 1e300 where the force on the mass, F / modulus**count, is a normal double."""
    rng = np.random.default_rng(count + 1)
    forces = [float(10.0**e) for e in rng.uniform(-300, 300, size=600)]
    kept = [f for f in forces if representable(F(f) / modulus**count)]
    assert len(kept) >= 20
    return kept[:40]


def assert_exact(got, exact, what):
    """*got* is *exact* rounded: to 1e-13 relative for normal doubles, within subnormal rounding below."""
    assert got == pytest.approx(float(exact), rel=1e-13, abs=1e-321), (what, got, float(exact))


def chain_cases():
    for count, modulus, as_float in CHAINS:
        yield pytest.param(count, modulus, as_float, id=f"{count}x{float(modulus):.0e}{'-float' if as_float else ''}")


@pytest.mark.parametrize("count, modulus, as_float", chain_cases())
def test_huge_and_tiny_constants_give_the_exact_numbers_in_python(count, modulus, as_float):
    inverse = transformer_chain(count, modulus, as_float=as_float)
    exact = F(float(modulus)) if as_float else modulus
    points = chain_points(count, exact)
    got = inverse.to_numpy()(points[:, 0], points[:, 1])
    for k, (v, dv) in enumerate(points):
        assert_exact(got["F"][k], exact_force(count, exact, v, dv), "F")
        assert_exact(got["F.flow"][k], exact_flow(count, exact, v), "F.flow")
    eqs = bondgraph.state_equations(inverse.graph)
    (p,), (force,) = eqs.states, eqs.inputs
    rates = compile_scalar_function([eqs.rhs[0].subs({sympy.Symbol("m"): 1, sympy.Symbol("b"): 0.5})], [p, force])
    for f in rate_points(count, exact):
        assert_exact(rates(0.0, f)[0], F(f) / exact**count, "dp/dt")  # tiny gains are not truncated to 0


@needs_cc
@pytest.mark.parametrize("count, modulus, as_float", chain_cases())
def test_huge_and_tiny_constants_compile_and_give_the_exact_numbers_in_c(count, modulus, as_float, tmp_path):
    inverse = transformer_chain(count, modulus, as_float=as_float)
    exact = F(float(modulus)) if as_float else modulus
    points, forces = chain_points(count, exact), rate_points(count, exact)
    for parameters in ("compiled", "struct"):
        compiled = build_shared_library(inverse_to_c(inverse, parameters=parameters, include_forward=True),
                                        tmp_path)
        inverse_fn, rates = compiled.function("inverse"), compiled.function("state_rates")
        for v, dv in points:
            got = inverse_fn(v, dv)
            assert_exact(got["F"], exact_force(count, exact, v, dv), "F")
            assert_exact(got["F.flow"], exact_flow(count, exact, v), "F.flow")
        for f in forces:
            (rate,) = rates(0.0, f).values()
            assert_exact(rate, F(f) / exact**count, "dp/dt")


@pytest.mark.parametrize("constant", [sympy.Integer(10)**400, -sympy.Rational(10**500, 3), sympy.Float("1e400")])
def test_a_constant_no_double_holds_is_refused_by_name(constant):
    x = sympy.Symbol("x")
    for generate in (lambda: compile_function({"y": x + constant}, [x]),
                     lambda: compile_scalar_function([x + constant], [x])):
        with pytest.raises(CodegenError, match="beyond the range of a double"):
            generate()
    # in C, through a model: the result that holds it is named
    bg = BondGraph("offset", parameters={"m": 1.0})
    bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), Se("load", value=constant), Df("v"))
    for a, b in [("F", "J"), ("J", "mass"), ("J", "load"), ("J", "v")]:
        bg.connect(a, b)
    with pytest.raises(CodegenError, match=r"inverse function of inverse model of 'offset'.*out->F.*beyond the range of a double"):
        inverse_to_c(inversion.invert(bg, ["F"], ["v"]))


def test_tiny_constant_alone_is_the_nearest_double_not_zero():
    x = sympy.Symbol("x")
    tiny = sympy.Rational(3, 10**315)  # a subnormal double, 3e-315
    got = compile_function({"y": tiny + 0 * x, "z": tiny * x}, [x])(np.array([1.0, 1e10]))
    assert got["y"][0] == float(fractions.Fraction(3, 10**315)) != 0
    np.testing.assert_allclose(got["z"], [3e-315, 3e-305], rtol=1e-8)
