"""C code generation: compiled with the system compiler, called through ctypes, compared with numpy.

Every library is built once per session (``c_build``), with the strict
flags the generated code promises (``-std=c99 -Wall -Wextra -Werror
-pedantic``): a warning is a failure.
"""

import pathlib
import re
import shutil

import numpy as np
import pytest
import sympy

import bondgraph
import inversion
from bondgraph import BondGraph, C, De, OneJunction, R, Sf, ZeroJunction, state_equations
from bondgraph.exceptions import CodegenError
from inversion.ccodegen import CompiledModule, build_shared_library, comment_text, inverse_to_c
from inversion.codegen import NonFiniteResult

pytestmark = pytest.mark.skipif(shutil.which("cc") is None,
                                reason="no C compiler 'cc' on the PATH: the generated C cannot be built")

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"

#: Every example that inverts, with the request of the README / CLI tests.
INVERTIBLE = {
    "dc_motor": (["V"], ["omega"]),
    "dc_motor_speed": (["V"], ["w"]),
    "mass_spring_damper": (["F"], ["v"]),
    "msd_collocated": (["F"], ["v"]),
    "two_by_two": (["F1", "F2"], ["v1", "v2"]),
    "two_tanks_h1": (["Q"], ["h1"]),
    "two_tanks_h2": (["Q"], ["h2"]),
    "lever_mass": (["u"], ["v"]),
    "dc_motor_field": (["i_f"], ["w"]),
    "base_motion": (["F"], ["Fs"]),
    "boost_converter": (["d"], ["v"]),
}
#: Examples with nothing to invert (why).
NOT_INVERTED = {"not_invertible": "structurally not invertible", "rc_ladder": "no detector",
                "tanks_valve": "inverse defined only where h1 > h2: random points leave its domain"}


@pytest.fixture(scope="module")
def c_build(tmp_path_factory):
    """Build a module once per (name, options); the same directory caches the libraries."""
    directory = tmp_path_factory.mktemp("c_build")
    cache = {}

    def build(module):
        if module.source not in cache:
            cache[module.source] = build_shared_library(module, directory)
        return cache[module.source]

    build.directory = directory
    return build


@pytest.fixture(scope="module")
def example_builds(c_build):
    """The default C module of every invertible example, all compiled into one library."""
    modules = {name: inverse_to_c(load_inverse(name)) for name in sorted(INVERTIBLE)}
    first, *rest = modules.values()
    for module in rest:
        module.write(c_build.directory)
    built = build_shared_library(first, c_build.directory,
                                 extra_sources=[(f"{m.stem}.c", m.source) for m in rest])
    return {name: CompiledModule(module, built.path) for name, module in modules.items()}


def load_inverse(name):
    inputs, outputs = INVERTIBLE[name]
    return inversion.invert(bondgraph.load(str(EXAMPLES / f"{name}.toml")), inputs, outputs)


def random_arguments(inverse, rng, n):
    """n random points: outputs and derivatives in [-2, 2], zero-dynamics states in [-1, 1]."""
    count = len(inverse.derivative_symbols()) + len(inverse.zero_dynamics)
    return rng.uniform(-2.0, 2.0, size=(n, count))


def assert_close(got, expected, rtol=1e-12):
    """Relative agreement, scaled by the largest magnitude of the result over the samples."""
    for key in expected:
        exp = np.asarray(expected[key], dtype=float)
        val = np.asarray(got[key], dtype=float)
        scale = max(float(np.max(np.abs(exp))), 1e-300)
        np.testing.assert_allclose(val, exp, rtol=rtol, atol=rtol * scale, err_msg=key)


def call_on_points(function, points):
    rows = [function(*row) for row in points]
    return {key: np.array([r[key] for r in rows]) for key in rows[0]}


def test_every_example_is_covered():
    names = {p.stem for p in EXAMPLES.glob("*.toml")}
    assert names == set(INVERTIBLE) | set(NOT_INVERTED)


@pytest.mark.parametrize("name", sorted(INVERTIBLE))
def test_compiled_inverse_equals_numpy(name, example_builds):
    inverse = load_inverse(name)
    compiled = example_builds[name].function("inverse")
    points = random_arguments(inverse, np.random.default_rng(12), 40)
    expected = inverse.to_numpy()(*points.T)
    got = call_on_points(compiled, points)
    assert set(got) == set(expected) == set(inverse.expressions())
    assert_close(got, expected)


@pytest.mark.parametrize("parameters, arguments", [("compiled", "struct"), ("struct", "scalars"),
                                                   ("struct", "struct")])
def test_every_option_gives_the_same_numbers(parameters, arguments, c_build):
    inverse = load_inverse("two_tanks_h1")
    reference = c_build(inverse_to_c(inverse, include_forward=True))
    module = inverse_to_c(inverse, parameters=parameters, arguments=arguments, include_forward=True)
    assert ("static const double" in module.source) == (parameters == "compiled")
    assert ("const struct two_tanks_h1_inverse_arguments *" in module.header) == (arguments == "struct")
    compiled = c_build(module)
    points = random_arguments(inverse, np.random.default_rng(3), 10)
    for role in ("inverse", "zero_dynamics"):
        assert_close(call_on_points(compiled.function(role), points),
                     call_on_points(reference.function(role), points), rtol=0)
    forward = np.random.default_rng(4).uniform(-1, 1, size=(10, 3))
    for role in ("state_rates", "detector_outputs"):
        assert_close(call_on_points(compiled.function(role), forward),
                     call_on_points(reference.function(role), forward), rtol=0)


def test_parameters_struct_takes_values(c_build):
    inverse = load_inverse("two_tanks_h2")
    compiled = c_build(inverse_to_c(inverse, parameters="struct"))
    assert compiled.default_parameters() == {"C1": 1.0, "C2": 0.5, "R12": 2.0, "R2": 1.0}
    values = {"C1": 2.0, "R12": 0.25}
    points = random_arguments(inverse, np.random.default_rng(5), 10)
    assert_close(call_on_points(compiled.function("inverse", parameters=values), points),
                 inverse.to_numpy(parameters=values)(*points.T))
    with pytest.raises(CodegenError, match="unknown parameter 'nope'"):
        compiled.function("inverse", parameters={"nope": 1.0})


def test_compiled_parameter_values_override_the_defaults(c_build):
    inverse = load_inverse("two_tanks_h2")
    compiled = c_build(inverse_to_c(inverse, parameter_values={"C2": 3.0}))
    assert "static const double C2 = 3.0;" in compiled.module.source
    points = random_arguments(inverse, np.random.default_rng(6), 10)
    assert_close(call_on_points(compiled.function("inverse"), points),
                 inverse.to_numpy(parameters={"C2": 3.0})(*points.T))


def polynomial(coefficients):
    """A trajectory ``traj(time, derivative=k)`` of the polynomial with these coefficients."""
    poly = np.polynomial.Polynomial(coefficients)

    def traj(time, derivative=0):
        return poly.deriv(derivative)(time) if derivative else poly(time)

    return traj


@pytest.mark.parametrize("name", ["two_tanks_h1", "msd_collocated"])
def test_compiled_zero_dynamics_integrate_like_evaluate(name, example_builds):
    """Integrating the C rates along a trajectory gives InverseModel.evaluate's zero-dynamics states."""
    from scipy.integrate import solve_ivp

    inverse = load_inverse(name)
    compiled = example_builds[name]
    rates, inverse_c = compiled.function("zero_dynamics"), compiled.function("inverse")
    (output,) = inverse.outputs
    traj = polynomial([0.2, 0.5, -0.3, 0.1])
    order = max(k for (_, k) in inverse.derivative_symbols())
    time = np.linspace(0.0, 2.0, 21)
    z_names = [str(z) for z in inverse.zero_dynamics]
    z0 = {z: 0.1 * (i + 1) for i, z in enumerate(z_names)}
    reference = inverse.evaluate({output: traj}, time, z0=z0, rtol=1e-11, atol=1e-13)

    def flags(tt):
        return [float(traj(tt, derivative=k)) for k in range(order + 1)]

    sol = solve_ivp(lambda tt, z: [rates(*flags(tt), *z)[n] for n in z_names], (0.0, 2.0),
                    [z0[n] for n in z_names], t_eval=time, rtol=1e-11, atol=1e-13, method="LSODA")
    for i, n in enumerate(z_names):
        np.testing.assert_allclose(sol.y[i], reference[n], rtol=1e-7, atol=1e-9)
    inputs = [inverse_c(*flags(tt), *sol.y[:, j]) for j, tt in enumerate(time)]
    for key in inverse.inputs:
        np.testing.assert_allclose([r[key] for r in inputs], reference[key], rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("name", ["dc_motor", "two_by_two", "two_tanks_h1"])
def test_forward_state_equations(name, c_build):
    inverse = load_inverse(name)
    compiled = c_build(inverse_to_c(inverse, include_forward=True, parameters="struct", arguments="struct"))
    eqs = state_equations(inverse.graph)
    pvals = {sympy.Symbol(k): v for k, v in inverse.graph.parameters.items()}
    args = list(eqs.states) + list(eqs.inputs)
    rhs = sympy.lambdify(args, [e.xreplace(pvals) for e in eqs.rhs])
    outs = sympy.lambdify(args, [e.xreplace(pvals) for e in eqs.outputs.values()])
    points = np.random.default_rng(7).uniform(-1, 1, size=(10, len(args)))
    expected_rates = np.array([rhs(*p) for p in points], dtype=float)
    expected_outputs = np.array([outs(*p) for p in points], dtype=float)
    assert_close(call_on_points(compiled.function("state_rates"), points),
                 {str(x): expected_rates[:, i] for i, x in enumerate(eqs.states)})
    assert_close(call_on_points(compiled.function("detector_outputs"), points),
                 {k: expected_outputs[:, i] for i, k in enumerate(eqs.outputs)})


@pytest.mark.parametrize("name", ["two_tanks_h2", "dc_motor_speed"])
def test_round_trip_through_the_compiled_forward_model(name, c_build):
    """The C inverse's input, fed to the C forward equations from the C inverse's states, gives the output back."""
    from scipy.integrate import solve_ivp

    inverse = load_inverse(name)
    compiled = c_build(inverse_to_c(inverse, include_forward=True))
    inv, rates, detect = (compiled.function(r) for r in ("inverse", "state_rates", "detector_outputs"))
    eqs = state_equations(inverse.graph)
    (output,), (source,) = inverse.outputs, inverse.inputs
    order = max(k for (_, k) in inverse.derivative_symbols())
    traj = polynomial([0.3, 0.4, -0.2, 0.05])

    def inverse_at(tt):
        return inv(*[float(traj(tt, derivative=k)) for k in range(order + 1)])

    x0 = [inverse_at(0.0)[str(x)] for x in eqs.states]
    sol = solve_ivp(lambda tt, x: list(rates(*x, inverse_at(tt)[source]).values()), (0.0, 2.0), x0,
                    t_eval=np.linspace(0.0, 2.0, 11), rtol=1e-10, atol=1e-12)
    assert sol.success
    got = [detect(*sol.y[:, j], inverse_at(tt)[source])[output] for j, tt in enumerate(sol.t)]
    np.testing.assert_allclose(got, traj(sol.t), rtol=1e-7, atol=1e-9)


def test_case_study_inverse(c_build):
    from pneumatic_case.cylinder.inversion_study import inverse_model

    inverse = inverse_model()
    compiled = c_build(inverse_to_c(inverse)).function("inverse")
    rng = np.random.default_rng(11)
    n = 40
    # y, v, a, j, K, dK inside the cylinder's working range
    points = np.column_stack([rng.uniform(-0.1, 0.1, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-5, 5, n),
                              rng.uniform(-50, 50, n), rng.uniform(1500, 5000, n), rng.uniform(-500, 500, n)])
    assert points.shape[1] == len(inverse.derivative_symbols()) + len(inverse.zero_dynamics)
    assert_close(call_on_points(compiled, points), inverse.to_numpy()(*points.T))


# ------------------------------------------------------------------ hostile names

PLAIN = dict(C1="C1", C2="C2", R12="R12", R2="R2", Q="Q", J1="J1", eC1="C1", J12="J12", eR12="R12",
             J2="J2", eC2="C2", eR2="R2", h2="h2")
HOSTILE = dict(C1="int", C2="double", R12="return", R2="errno", Q="NAN", J1="main", eC1="exp", J12="static",
               eR12="out", J2="parameters", eC2="INFINITY", eR2="errno", h2="isfinite")


def two_tanks(model_name, n):
    """The two-tank model of examples/two_tanks_h2.toml under the names *n*."""
    bg = BondGraph(model_name, parameters={n["C1"]: 1.0, n["C2"]: 0.5, n["R12"]: 2.0, n["R2"]: 1.0})
    # parameters given as symbols: 'return' is a Python keyword the expression parser refuses
    bg.add(Sf(n["Q"]), ZeroJunction(n["J1"]), C(n["eC1"], parameter=sympy.Symbol(n["C1"])),
           OneJunction(n["J12"]), R(n["eR12"], parameter=sympy.Symbol(n["R12"])), ZeroJunction(n["J2"]),
           C(n["eC2"], parameter=sympy.Symbol(n["C2"])), R(n["eR2"], parameter=sympy.Symbol(n["R2"])),
           De(n["h2"]))
    for a, b in [("Q", "J1"), ("J1", "eC1"), ("J1", "J12"), ("J12", "eR12"), ("J12", "J2"), ("J2", "eC2"),
                 ("J2", "eR2"), ("J2", "h2")]:
        bg.connect(n[a], n[b])
    return inversion.invert(bg, [n["Q"]], [n["h2"]])


def renamed(label, names):
    """The plain model's label for a hostile model's result label."""
    back = {v: PLAIN[k] for k, v in names.items() if k in ("Q", "eC1", "eC2")}
    head, dot, tail = label.partition(".")
    if head.startswith("q_"):
        return "q_" + back[head[2:]]
    return back[head] + dot + tail


HOSTILE_MODEL_NAME = "x */ int main(void) { return 0; } /* ??/\n#include <stdio.h>\r\x00\u2028"


@pytest.mark.parametrize("parameters, arguments", [("compiled", "scalars"), ("struct", "struct")])
def test_hostile_names_compile_and_give_the_plain_numbers(parameters, arguments, c_build):
    plain = two_tanks("tanks", PLAIN)
    hostile = two_tanks(HOSTILE_MODEL_NAME, HOSTILE)
    module = inverse_to_c(hostile, parameters=parameters, arguments=arguments, include_forward=True)
    # user text only in comments: the model's name cannot open code
    code = re.sub(r"/\*.*?\*/", "", module.source + module.header, flags=re.S)
    assert not re.search(r"\bmain\b|\bstdio\b|#include <stdio", code) and "??" not in module.source
    assert all(ch == "\n" or " " <= ch <= "~" for ch in module.source + module.header)
    compiled = c_build(module)  # strict flags: a clash with a keyword or macro would not build
    reference = c_build(inverse_to_c(plain, parameters=parameters, arguments=arguments, include_forward=True))
    points = random_arguments(plain, np.random.default_rng(9), 10)
    got = call_on_points(compiled.function("inverse"), points)
    expected = call_on_points(reference.function("inverse"), points)
    assert {renamed(k, HOSTILE) for k in got} == set(expected)
    assert_close({renamed(k, HOSTILE): v for k, v in got.items()}, expected, rtol=0)
    forward = np.random.default_rng(10).uniform(-1, 1, size=(5, 3))
    got = call_on_points(compiled.function("state_rates"), forward)
    assert_close({renamed(k, HOSTILE): v for k, v in got.items()},
                 call_on_points(reference.function("state_rates"), forward), rtol=0)


@pytest.mark.parametrize("parameters", ["compiled", "struct"])
def test_parameter_named_like_a_derivative_symbol(parameters, c_build):
    """A parameter 'h2_d1' and the derivative symbol of h2 (whose name may read h2_d1) stay apart."""
    inverse = two_tanks("tanks", dict(PLAIN, R12="h2_d1"))
    module = inverse_to_c(inverse, parameters=parameters)
    points = random_arguments(inverse, np.random.default_rng(14), 8)
    reference = c_build(inverse_to_c(two_tanks("tanks", PLAIN), parameters=parameters)).function("inverse")
    assert_close(call_on_points(c_build(module).function("inverse"), points), call_on_points(reference, points),
                 rtol=0)


def test_identifiers_never_collide_with_the_generated_ones(c_build):
    """Parameters named like the generated API and temporaries get other identifiers."""
    names = dict(PLAIN, C1="out", C2="bgi_x0", R12="in_", R2="tanks_inverse")
    inverse = two_tanks("tanks", names)
    module = inverse_to_c(inverse)
    assert "int tanks_inverse(double h2" in module.header
    declared = re.findall(r"static const double (\w+) =", module.source)
    assert len(declared) == 4 and not {"out", "bgi_x0", "tanks_inverse"} & set(declared)
    points = random_arguments(inverse, np.random.default_rng(13), 5)
    reference = c_build(inverse_to_c(two_tanks("tanks", PLAIN))).function("inverse")
    assert_close(call_on_points(c_build(module).function("inverse"), points), call_on_points(reference, points),
                 rtol=0)


# ------------------------------------------------------------------ status and errors


def test_non_finite_result_is_reported_by_status(c_build):
    inverse = load_inverse("two_tanks_h1")
    compiled = c_build(inverse_to_c(inverse, parameters="struct"))
    # C2 = 0: the zero-dynamics state's level q_C2/C2 is infinite
    with pytest.raises(NonFiniteResult, match="result 'Q' is not finite"):
        compiled.function("inverse", parameters={"C2": 0.0})(0.5, 0.1, 0.2)
    # a parameter without a default is NAN in the defaults: a forgotten value shows in the status
    bg = bondgraph.load(str(EXAMPLES / "two_tanks_h1.toml"))
    bg.parameters["R12"] = None
    module = inverse_to_c(inversion.invert(bg, ["Q"], ["h1"]), parameters="struct")
    assert "->R12 = NAN;" in module.source
    with pytest.raises(NonFiniteResult, match="'Q'"):
        c_build(module).function("inverse")(0.5, 0.1, 0.2)
    with pytest.raises(CodegenError, match="parameter R12 has no value: give it with parameter_values="):
        inverse_to_c(inversion.invert(bg, ["Q"], ["h1"]))


def test_user_functions_are_refused():
    bg = bondgraph.BondGraph("valve", parameters={"C1": 1.0}, functions=["phi"])
    bg.add(Sf("Q"), ZeroJunction("J"), C("C1"), R("orifice", law="f = phi(e)"), De("h"))
    for x in ("J", "C1", "orifice", "h"):
        bg.connect("Q" if x == "J" else "J", x)
    with pytest.raises(CodegenError, match="C has no function for phi"):
        inverse_to_c(inversion.invert(bg, ["Q"], ["h"]))


@pytest.mark.parametrize("options, fragment", [
    ({"parameters": "global"}, "parameters must be 'compiled' or 'struct'"),
    ({"arguments": "array"}, "arguments must be 'scalars' or 'struct'"),
    ({"prefix": "2x"}, "prefix must be an ASCII identifier"),
    ({"prefix": "p" * 30}, "longer than 22"),
    ({"parameter_values": {"nope": 1.0}}, "unknown parameter"),
    ({"parameter_values": {"C1": float("inf")}}, "'C1'"),
])
def test_bad_options(options, fragment):
    with pytest.raises(CodegenError, match=re.escape(fragment)) as info:
        inverse_to_c(load_inverse("two_tanks_h2"), **options)
    if "parameter_values" in options and "C1" in options["parameter_values"]:
        assert "finite" in str(info.value)


def test_compiler_errors_are_codegen_errors(tmp_path):
    module = inverse_to_c(load_inverse("two_tanks_h2"))
    with pytest.raises(CodegenError, match="no C compiler 'no-such-cc'"):
        build_shared_library(module, tmp_path, compiler="no-such-cc")
    with pytest.raises(CodegenError, match="C compiler failed"):
        build_shared_library(module, tmp_path, extra_sources=[("broken.c", "int broken(void) { return }\n")])


def test_header_is_usable_from_a_c_program(c_build):
    """A C caller includes the header twice (guard) and calls the inverse with a struct."""
    inverse = load_inverse("two_tanks_h2")
    module = inverse_to_c(inverse, parameters="struct", arguments="struct")
    caller = (f'#include "{module.stem}.h"\n#include "{module.stem}.h"\n'
              "int caller(double h, double dh, double ddh, double *q)\n{\n"
              f"    struct {module.stem}_parameters p;\n"
              f"    struct {module.stem}_inverse_arguments a;\n"
              f"    struct {module.stem}_inverse_results r;\n"
              "    int status;\n"
              f"    {module.defaults_function}(&p);\n"
              "    a.h2 = h; a.h2_d1 = dh; a.h2_d2 = ddh;\n"
              f"    status = {module.functions['inverse'].name}(&a, &p, &r);\n"
              "    *q = r.Q;\n    return status;\n}\n")
    built = build_shared_library(module, c_build.directory, extra_sources=[("caller.c", caller)])
    import ctypes

    fn = built.library.caller
    fn.argtypes = [ctypes.c_double] * 3 + [ctypes.POINTER(ctypes.c_double)]
    q = ctypes.c_double()
    assert fn(0.3, 0.2, 0.1, ctypes.byref(q)) == 0
    assert q.value == pytest.approx(float(inverse.to_numpy()(0.3, 0.2, 0.1)["Q"]), rel=1e-14)


def test_comment_text_cannot_end_a_comment():
    for text in ["*/", "/*/", "**//", "a*/*/b", "??/", "???/", "\\", "x\ny\r\x00\u2028"]:
        cleaned = comment_text(text)
        assert "*/" not in cleaned and "/*" not in cleaned and "??" not in cleaned and "\\" not in cleaned
        assert all(" " <= ch <= "~" for ch in cleaned)
    assert len(comment_text("x" * 10_000)) <= 160


# ------------------------------------------------------------------ command line


def test_codegen_command_writes_c(tmp_path, capsys, c_build):
    from inversion.cli import main

    target = tmp_path / "c_out"
    status = main(["codegen", str(EXAMPLES / "two_tanks_h1.toml"), "--inputs", "Q", "--outputs", "h1",
                   "--lang", "c", "--forward", "--c-arguments", "struct", "--free-parameters", "-o", str(target)])
    out, err = capsys.readouterr()
    assert status == 0 and err == "", err
    assert out.startswith(f"wrote {target / 'two_tanks_h1.h'} and {target / 'two_tanks_h1.c'}")
    header = (target / "two_tanks_h1.h").read_text(encoding="utf-8")
    assert "two_tanks_h1_state_rates(const struct two_tanks_h1_forward_arguments *in" in header
    assert "struct two_tanks_h1_parameters" in header
    expected = inverse_to_c(load_inverse("two_tanks_h1"), parameters="struct", arguments="struct",
                            include_forward=True)
    assert (target / "two_tanks_h1.c").read_text(encoding="utf-8") == expected.source
    c_build(expected)  # the written files build with the strict flags


@pytest.mark.parametrize("argv, fragment", [
    (["-o", "-"], "-o must name a directory"),
    (["-o", "{file}"], "is a file, not a directory"),
    (["-o", "{dir}", "--no-check-finite"], "--no-check-finite applies to --lang python"),
    (["-o", "{dir}", "--c-arguments", "array"], "invalid choice: 'array'"),
])
def test_codegen_command_c_errors(tmp_path, capsys, argv, fragment):
    from inversion.cli import main

    (tmp_path / "file").write_text("x", encoding="utf-8")
    argv = [a.format(file=tmp_path / "file", dir=tmp_path / "d") for a in argv]
    status = main(["codegen", str(EXAMPLES / "two_tanks_h2.toml"), "--inputs", "Q", "--outputs", "h2",
                   "--lang", "c", *argv])
    out, err = capsys.readouterr()
    assert status == 2 and out == ""
    assert err.startswith("error: ") and fragment in err and err.count("\n") == 1


@pytest.mark.skipif(shutil.which("c++") is None, reason="no C++ compiler 'c++' on the PATH")
def test_header_of_hostile_names_is_usable_from_cpp(tmp_path):
    """extern "C" and no identifier that is a C++ keyword (class, new, ...): the header compiles as C++."""
    import subprocess

    names = dict(HOSTILE, C1="class", eC1="new", eR12="template")
    module = inverse_to_c(two_tanks("cpp", names), parameters="struct", arguments="struct", include_forward=True)
    module.write(tmp_path)
    (tmp_path / "use.cpp").write_text(f'#include "{module.stem}.h"\nint main() {{ return 0; }}\n', encoding="utf-8")
    done = subprocess.run(["c++", "-std=c++11", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fsyntax-only",
                           str(tmp_path / "use.cpp")], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr


def test_libraries_are_built_and_loaded_only_from_private_directories(tmp_path):
    module = inverse_to_c(load_inverse("two_tanks_h2"))
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    with pytest.raises(CodegenError, match="writable by other users"):
        build_shared_library(module, shared)
    private = tmp_path / "private"
    private.mkdir(mode=0o700)
    built = build_shared_library(module, private)
    pathlib.Path(built.path).chmod(0o666)  # a library someone else could have replaced
    with pytest.raises(CodegenError, match="shared library .* writable by other users"):
        build_shared_library(module, private)
    with pytest.raises(CodegenError, match="plain file name"):
        build_shared_library(module, private, extra_sources=[("../escape.c", "int x;\n")])
