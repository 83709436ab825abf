"""Generated code against hostile text and names (issue 9, code-generation side).

* Text: model names, descriptions, notes, units, output and result names
  full of quotes, backslashes, ``\\N{...}``, line breaks of every kind,
  NUL and other control characters each carry a payload that creates a
  marker file; the generated modules are imported in a fresh interpreter,
  must compile, give the numbers of the in-memory function, and the
  marker must never appear.
* Names: models whose parameters, elements and outputs are named like
  Python builtins, keywords, numpy and sympy names or the toolkit's own
  derived names give the same numbers as the same model with plain names.
* Work: long sums, long products and deep nestings compile; expressions
  past :data:`inversion.codegen.MAX_EXPRESSION_NODES` are refused at once.
* Model functions become keyword callables; zero dynamics come with the
  inverse and integrate to the values :meth:`InverseModel.evaluate` finds.
"""

import builtins
import importlib.util
import json
import keyword
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from bondgraph import C, De, Df, I, OneJunction, R, Se, Sf, ZeroJunction, BondGraph
from bondgraph.exceptions import BondGraphError, CodegenError, ModelError
from inversion import invert
from inversion.codegen import (
    MAX_EXPRESSION_NODES,
    NonFiniteResult,
    compile_function,
    compile_scalar_function,
    generate_source,
    write_module,
)
from inversion.naming import C_RESERVED, PYTHON_RESERVED, NameTable
from inversion.trajectories import rest_to_rest

ROOT = Path(__file__).resolve().parents[2]


def import_file(path, module_name):
    spec = importlib.util.spec_from_file_location(module_name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def msd(name="msd", description=""):
    """Mass-spring-damper, force F from velocity v: order 1, zero dynamics q_spring."""
    bg = BondGraph(name, parameters={"m": 1.0, "b": 0.5, "k": 0.1})
    bg.description = description
    bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), R("damper", parameter="b"),
           C("spring", parameter="k"), Df("v"))
    bg.connect("F", "J")
    for element in ("mass", "damper", "spring", "v"):
        bg.connect("J", element)
    return bg


def payloads(marker):
    """Hostile texts, each trying to run ``open(marker, "w")`` when the module is imported."""
    code = f"open({str(marker)!r}, 'w').close()"
    return [
        f'x""";{code};"""',
        f"x''';{code};'''",
        f'"""\n{code}\n"""',
        '"""',
        "'''",
        '"',
        "\\",
        "ends with a backslash \\",
        "\\N",
        "\\N{BULLET} and \\u2028 and \\x00",
        f'\\""";{code};#',
        f"line\n{code}\n",
        f"carriage\r{code}\r",
        f"crlf\r\n{code}\r\n",
        f"nul\x00{code}",
        f"separators\u2028{code}\u2029{code}",
        f"next line\x85{code}",
        f"form feed\x0c{code}\x0b{code}\x1c{code}",
        f"# {code}",
        f"{{{code}}}",
        f'f"{{{code}}}"',
        f"\t{code}",
        "\ufeff" + code,
        "escape \x1b[2J",
        "accents e\u0301 \U0001F600 \u00e9",
        "x" * 20000 + f'""";{code};"""',
    ]


# ------------------------------------------------------------------ hostile text


DRIVER = """
import importlib.util, json, sys
out = {}
for path in sys.argv[1:]:
    try:
        spec = importlib.util.spec_from_file_location("m" + str(len(out)), path)
        m = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(m)
        f = getattr(m, sys.stdin.readline().strip())
        out[path] = {k: float(v) for k, v in f(0.7, 0.2, 0.1).items()}
    except BaseException as exc:
        out[path] = "%s: %s" % (type(exc).__name__, exc)
print(json.dumps(out))
"""


def run_modules(paths, function_names, cwd):
    """Import each module in one fresh interpreter, call its function; marker files stay absent."""
    run = subprocess.run([sys.executable, "-c", DRIVER, *map(str, paths)], input="\n".join(function_names) + "\n",
                         capture_output=True, text=True, timeout=120, cwd=cwd)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


def test_hostile_texts_never_run_and_always_compile(tmp_path):
    marker = tmp_path / "PWNED"
    texts = payloads(marker)
    paths, names, expected = [], [], []
    for i, text in enumerate(texts):
        inverse = invert(msd(name=text, description=text), ["F"], ["v"])
        try:  # the output renamed to the text (the new name also goes into the notes)
            inverse = inverse.with_output("v", "p_mass/m", text)
        except ValueError:  # BondGraphError; NUL: sympy's own ValueError (the core does not check the name)
            pass  # the toolkit may refuse such an output name: the other texts still reach the module
        if isinstance(inverse.notes, list):
            inverse.notes.append(text)
        units = {"v": text, "v_d1": text, "F": text, "q_spring": text, text: text}
        path = tmp_path / f"hostile_{i}.py"
        source = inverse.to_source(path, units=units)
        compile(source, str(path), "exec")
        assert str(marker) not in source.split('"""')[0]  # nothing before the docstring
        f = inverse.to_numpy()
        paths.append(path)
        names.append(f.__name__)
        expected.append({k: float(v) for k, v in f(0.7, 0.2, 0.1).items()})
    got = run_modules(paths, names, tmp_path)
    assert not marker.exists()
    for path, want in zip(paths, expected):
        assert got[str(path)] == want, (path, got[str(path)])
    assert want["F"] == pytest.approx(1.0 * 0.2 + 0.5 * 0.7 + 0.1 / 0.1)


def test_hostile_text_round_trips_through_the_docstring(tmp_path):
    # the escaped docstring says exactly what the model says (one line per line)
    text = 'it\'s "quoted" \\N{BULLET} a\\b """ end'
    source = invert(msd(name="plain", description=text), ["F"], ["v"]).to_source()
    assert text in compile_docstring(source).splitlines()


def compile_docstring(source):
    namespace = {}
    exec(compile(source, "<test>", "exec"), namespace)  # noqa: S102 - our generated module
    return namespace["__doc__"]


def test_hostile_keys_function_names_docs_and_units_in_memory(tmp_path):
    marker = tmp_path / "PWNED"
    x = sympy.Symbol("x")
    for i, text in enumerate(payloads(marker)):
        f = compile_function({text: x + 1, "plain": 2 * x}, [x], function_name=text, doc=text,
                             units={text: text, "x": text})
        assert f.__name__.isidentifier() and not f.__name__.startswith("_")
        out = f(np.array([1.0, 2.0]))
        assert list(out) == [text, "plain"]
        assert out[text].tolist() == [2.0, 3.0]
        assert not marker.exists()


def test_hostile_model_file_stem_through_the_command_line(tmp_path):
    stem = 'x""";open("PWNED", "w").close();"""'
    model = tmp_path / f"{stem}.toml"
    model.write_text((ROOT / "examples" / "two_tanks_h2.toml").read_text(encoding="utf-8")
                     .replace('name = "two_tanks_h2"\n', ""), encoding="utf-8")
    target = tmp_path / "inverse.py"
    run = subprocess.run([sys.executable, "-m", "inversion", "codegen", str(model), "--inputs", "Q",
                          "--outputs", "h2", "-o", str(target)], capture_output=True, text=True,
                         timeout=120, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    source = target.read_text(encoding="utf-8")
    function = [line for line in source.splitlines() if line.startswith("def inverse_")][0]
    got = run_modules([target], [function[4:function.index("(")]], tmp_path)[str(target)]
    assert not (tmp_path / "PWNED").exists()
    # Q = C1 (R12 (C2 h'' + h'/R2) + h') + C2 h' + h/R2 at h = 0.7, h' = 0.2, h'' = 0.1
    assert got["Q"] == pytest.approx(1.0 * (2.0 * (0.5 * 0.1 + 0.2 / 1.0) + 0.2) + 0.5 * 0.2 + 0.7 / 1.0)


def test_generated_modules_refer_only_to_private_names():
    source = invert(msd(), ["F"], ["v"]).to_source()
    import ast

    tree = ast.parse(source)
    imports = [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert [(a.name, a.asname) for n in imports for a in n.names] == [("numpy", "_np")]
    functions = [n for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert len(functions) == 4  # inverse and zero dynamics, each with its block kernel
    # builtins are read once, at module level, into private names; functions never name one
    for node in ast.walk(ast.Module(body=functions, type_ignores=[])):
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load):
            assert node.id not in dir(builtins), node.id
            assert node.id.startswith("_") or node.id in {"v", "v_d1", "q_spring"}, node.id


# ------------------------------------------------------------------ names that collide


ROLES = ("model", "pC1", "pC2", "pR12", "pR2", "Q", "J1", "C1", "J12", "R12", "J2", "C2", "R2", "h")
PLAIN = {role: role for role in ROLES}


def two_tanks(names, *, sensor_at="J2"):
    """The two-tank model of ``examples/two_tanks_h2.toml`` with every name given by *names*."""
    n = names
    bg = BondGraph(n["model"], parameters={n["pC1"]: 1.0, n["pC2"]: 0.5, n["pR12"]: 2.0, n["pR2"]: 1.0})
    bg.add(Sf(n["Q"]), ZeroJunction(n["J1"]), C(n["C1"], parameter=n["pC1"]), OneJunction(n["J12"]),
           R(n["R12"], parameter=n["pR12"]), ZeroJunction(n["J2"]), C(n["C2"], parameter=n["pC2"]),
           R(n["R2"], parameter=n["pR2"]), De(n["h"]))
    for a, b in [("Q", "J1"), ("J1", "C1"), ("J1", "J12"), ("J12", "R12"), ("J12", "J2"), ("J2", "C2"),
                 ("J2", "R2"), (sensor_at, "h")]:
        bg.connect(n[a], n[b])
    return bg


def tank_numbers(names, sensor_at, args):
    """Input and zero-dynamics rates by the generated function and by the generated module."""
    inverse = invert(two_tanks(names, sensor_at=sensor_at), [names["Q"]], [names["h"]])
    f = inverse.to_numpy()
    assert len(set(f.arguments)) == len(f.arguments)
    for a in f.arguments:
        assert a.isidentifier() and not keyword.iskeyword(a) and a not in PYTHON_RESERVED
    out = f(*args)
    numbers = {"Q": out[names["Q"]].tolist()}
    if f.zero_dynamics is not None:
        numbers["rates"] = [v.tolist() for v in f.zero_dynamics(*args).values()]
    namespace = {}
    exec(compile(inverse.to_source(), "<generated>", "exec"), namespace)  # noqa: S102
    module_out = namespace[f.__name__](*args)
    assert module_out[names["Q"]].tolist() == numbers["Q"]
    return numbers, f.arguments


TANK_ARGS = {"J2": (np.array([0.7, 1.3]), np.array([0.2, -0.1]), np.array([0.1, 0.3])),
             "J1": (np.array([0.7, 1.3]), np.array([0.2, -0.1]), np.array([0.05, 0.4]))}
PLAIN_NUMBERS = {}


def plain_numbers(sensor_at):
    if sensor_at not in PLAIN_NUMBERS:
        PLAIN_NUMBERS[sensor_at] = tank_numbers(PLAIN, sensor_at, TANK_ARGS[sensor_at])[0]
    return PLAIN_NUMBERS[sensor_at]


def test_parameter_named_like_a_derivative_of_the_output():
    # issue 9: a parameter h2_d1 made the generated inverse ignore dh2/dt (Q = 352 instead of 6.05)
    names = dict(PLAIN, h="h2", pR12="h2_d1")
    numbers, arguments = tank_numbers(names, "J2", TANK_ARGS["J2"])
    assert arguments[:3] == ["h2", "h2_d1", "h2_d2"]
    assert numbers == plain_numbers("J2")


def test_outputs_y_and_y_d1_in_one_module():
    # two outputs whose derivative names collide with each other's names
    bg = BondGraph("two", parameters={"m1": 1.0, "m2": 2.0, "b1": 0.5, "b2": 0.25})
    bg.add(Se("F1"), OneJunction("J1"), I("M1", parameter="m1"), R("B1", parameter="b1"), Df("y"),
           Se("F2"), OneJunction("J2"), I("M2", parameter="m2"), R("B2", parameter="b2"), Df("y_d1"))
    for a, b in [("F1", "J1"), ("J1", "M1"), ("J1", "B1"), ("J1", "y"),
                 ("F2", "J2"), ("J2", "M2"), ("J2", "B2"), ("J2", "y_d1")]:
        bg.connect(a, b)
    inverse = invert(bg, ["F1", "F2"], ["y", "y_d1"])
    f = inverse.to_numpy()
    assert len(set(f.arguments)) == 4 and f.arguments[0] == "y"
    values = dict(zip([("y", 0), ("y", 1), ("y_d1", 0), ("y_d1", 1)], (0.5, 2.0, 3.0, 7.0)))
    keys = sorted(values, key=lambda kv: (inverse.outputs.index(kv[0]), kv[1]))
    out = f(*[values[k] for k in keys])
    assert float(out["F1"]) == pytest.approx(1.0 * 2.0 + 0.5 * 0.5)
    assert float(out["F2"]) == pytest.approx(2.0 * 7.0 + 0.25 * 3.0)
    namespace = {}
    exec(compile(inverse.to_source(), "<generated>", "exec"), namespace)  # noqa: S102
    assert float(namespace[f.__name__](*[values[k] for k in keys])["F2"]) == float(out["F2"])


@pytest.mark.parametrize("model_name", ["float", "zip", "all", "dict", "range", "int", "FloatingPointError",
                                        "np", "numpy", "math", "_np", "lambda"])
def test_model_named_like_what_generated_code_uses(model_name):
    numbers, _ = tank_numbers(dict(PLAIN, model=model_name), "J1", TANK_ARGS["J1"])
    assert numbers == plain_numbers("J1")


def test_finiteness_guard_works_in_a_model_named_float():
    bg = two_tanks(dict(PLAIN, model="FloatingPointError"))
    f = invert(bg, ["Q"], ["h"]).with_output("h", "1/q_C2", "g").to_numpy()
    with np.errstate(divide="ignore", invalid="ignore"):
        with pytest.raises(NonFiniteResult, match="not finite at sample 1"):
            f(np.array([2.0, 0.0]), np.zeros(2), np.zeros(2))


BUILTIN_NAMES = ["float", "zip", "all", "dict", "range", "int", "abs", "min", "max", "len", "sum", "print",
                 "object", "type", "id", "FloatingPointError", "ValueError", "open", "exec", "eval"]
MODULE_NAMES = ["np", "numpy", "math", "sympy", "sqrt", "exp", "log", "sin", "pi", "E", "I", "S", "N", "Q",
                "oo", "nan", "inf", "Symbol", "Function", "Derivative", "array", "float64", "select"]
DERIVED_NAMES = ["y_d1", "h_d1", "h_d2", "e_b1", "f_b2", "e_J1", "f_R12", "q_C2", "p_I1", "x0", "x1",
                 "cse0", "t0", "v2x", "h_", "h_2", "evaluate", "inverse_model", "zero_dynamics_model",
                 "ARGUMENTS", "ZERO_DYNAMICS_STATES", "args", "res", "out", "shape"]
PARAMETER_ONLY = ["lambda", "def", "class", "_d_x", "_D0", "_cse0", "_x0", "_np", "_float", "__init__"]
#: Names that would be the same sympy objects as the core's own (refused by the model, tested below).
CORE_CONFLATED = ["pi", "E", "e_b1", "f_b2"]
ELEMENT_NAMES = [n for n in BUILTIN_NAMES + MODULE_NAMES + DERIVED_NAMES if n not in CORE_CONFLATED]
PARAMETER_NAMES = [n for n in ELEMENT_NAMES + PARAMETER_ONLY if n not in CORE_CONFLATED]


@st.composite
def hostile_names(draw):
    elements = draw(st.lists(st.sampled_from(ELEMENT_NAMES), min_size=10, max_size=10, unique=True))
    parameters = draw(st.lists(st.sampled_from(PARAMETER_NAMES), min_size=4, max_size=4, unique=True))
    names = dict(zip(("Q", "J1", "C1", "J12", "R12", "J2", "C2", "R2", "h"), elements))
    names.update(zip(("pC1", "pC2", "pR12", "pR2"), parameters))
    names["model"] = draw(st.sampled_from(PARAMETER_NAMES + ["x\"\"\"", "a b"]))
    return names


@settings(max_examples=int(os.environ.get("H2_EXAMPLES", 15)), deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(names=hostile_names(), sensor_at=st.sampled_from(["J1", "J2"]))
def test_any_names_give_the_numbers_of_plain_names(names, sensor_at):
    try:
        two_tanks(names, sensor_at=sensor_at).validate()
    except ModelError:
        assume(False)  # the model refuses the name (e.g. a parameter named after a state): fine
    numbers, _ = tank_numbers(names, sensor_at, TANK_ARGS[sensor_at])
    assert numbers == plain_numbers(sensor_at)


def test_hostile_name_draws_are_mostly_accepted_models():
    # the property test above must not be vacuous: most drawn models are valid
    rng = np.random.default_rng(3)
    accepted = 0
    for _ in range(40):
        elements = rng.choice(ELEMENT_NAMES, 10, replace=False)
        parameters = rng.choice(PARAMETER_NAMES, 4, replace=False)
        names = dict(zip(("Q", "J1", "C1", "J12", "R12", "J2", "C2", "R2", "h"), elements))
        names.update(zip(("pC1", "pC2", "pR12", "pR2"), parameters), model="m")
        try:
            two_tanks(names).validate()
            accepted += 1
        except ModelError:
            pass
    assert accepted >= 20


def test_evaluate_with_a_parameter_named_like_a_derivative():
    names = dict(PLAIN, h="h2", pR12="h2_d1")
    inverse = invert(two_tanks(names), ["Q"], ["h2"])
    traj = rest_to_rest(0.0, 1.0, 0.0, 2.0, smoothness=3)
    time = np.linspace(0.2, 1.8, 5)
    got = inverse.evaluate({"h2": traj}, time)["Q"]
    plain = invert(two_tanks(PLAIN), ["Q"], ["h"]).evaluate({"h": traj}, time)["Q"]
    np.testing.assert_allclose(got, plain, rtol=1e-12)


@pytest.mark.parametrize("parameter", CORE_CONFLATED)
def test_parameter_named_like_a_bond_variable_or_constant_is_refused_by_name(parameter):
    # a parameter named like a bond variable (e_b1, f_b2) or a constant a law uses (pi, E) would be
    # the same sympy object as that variable or constant: the model refuses the name
    for sensor_at in ("J1", "J2"):
        try:
            numbers, _ = tank_numbers(dict(PLAIN, pR2=parameter), sensor_at, TANK_ARGS[sensor_at])
        except BondGraphError as exc:
            assert parameter in str(exc)
            continue
        assert numbers == plain_numbers(sensor_at)


@pytest.mark.parametrize("element", ["e_b1", "f_b2"])
def test_element_named_like_a_bond_variable_is_refused_by_validation(element):
    checked = 0
    for sensor_at in ("J1", "J2"):
        bg = two_tanks(dict(PLAIN, h=element), sensor_at=sensor_at)
        names = {f"{v}_{b}" for b in bg.bonds for v in "ef"}
        if element not in names:
            continue  # this model has no bond of that name: nothing to clash with
        checked += 1
        with pytest.raises(ModelError, match=element):
            bg.validate()
    assert checked


def test_parameter_named_t_is_refused():
    with pytest.raises(BondGraphError, match="'t' is the time symbol"):
        tank_numbers(dict(PLAIN, pR12="t"), "J2", TANK_ARGS["J2"])


def test_name_table_keys_on_objects_not_names():
    table = NameTable()
    a, b, c = sympy.Dummy("h2_d1"), sympy.Dummy("h2_d1"), sympy.Symbol("h2_d1")
    names = [table.name(s) for s in (a, b, c)]
    assert len(set(names)) == 3 and table.name(a) == names[0]
    assert all(not n.startswith("_") for n in names)
    assert table.private("np") == "_np" and table.fresh("x") != table.fresh("x")


@pytest.mark.parametrize("style, reserved", [("python", PYTHON_RESERVED), ("c", C_RESERVED)])
def test_name_table_never_gives_a_reserved_or_private_name(style, reserved):
    table = NameTable(style=style)
    hints = sorted(reserved | {"bgi_x", "_x", "__x", "E2BIG", "int8_t", "Py_None", "x" * 200, "", "2x",
                                "a.b", "a b", "\u00e9", "M_PI", "DBL_MAX", "size_t", "my_t"})
    names = [table.name(("hint", h), h) for h in hints]
    assert len(set(names)) == len(names)
    privates = {table.private(h) for h in ("np", "zip", "tmp")}
    for name in names:
        assert name not in reserved and name not in privates
        assert name.isascii() and name.isidentifier() and not name.startswith("_")
        assert len(name) <= 64
        if style == "c":
            assert not name.startswith("bgi_") and not name.endswith("_t") and "__" not in name
    # equal hints for distinct objects: distinct names
    assert len({table.name(("again", h), h) for h in hints} | set(names)) == 2 * len(hints)


# ------------------------------------------------------------------ work bounds


def test_a_3000_term_sum_and_product_compile_and_are_right(tmp_path):
    # 3000 terms (factors) printed as one chain of binary operators exceed the depth
    # Python's compiler recurses to; the terms are roots x**(1/k), cheap for sympy to print
    # (a sum of sqrt(x + k) spent most of its time ordering the 3000 inner sums), the
    # factors 1 + x/k, which sympy cannot merge (powers of x would become one power)
    x = sympy.Symbol("x")
    roots = np.arange(2, 3002)
    total = sympy.Add(*[x ** sympy.Rational(1, k) for k in roots])
    product = sympy.Mul(*[1 + x / (i + 1) for i in range(3000)], evaluate=False)
    xs = np.array([0.5, 2.0])
    f = compile_function({"sum": total, "product": product}, [x])
    out = f(xs)
    np.testing.assert_allclose(out["sum"], (xs[:, None] ** (1.0 / roots)).sum(axis=1), rtol=1e-12)
    expected = np.prod(1 + xs[:, None] / np.arange(1, 3001), axis=1)
    np.testing.assert_allclose(out["product"], expected, rtol=1e-12)
    # the same text, written as a standalone module, imports and gives the same numbers
    path = tmp_path / "long_sum.py"
    write_module(path, f.source)
    got = import_file(path, "long_sum").evaluate(xs)
    np.testing.assert_allclose([got["sum"], got["product"]], [out["sum"], out["product"]], rtol=1e-15)


def nested(depth):
    """sin(x + sin(x + ... sin(x + x))): *depth* nested calls, one parenthesis each.

    x comes first in every sum, so sympy's test of whether an argument is a number
    stops at once instead of walking the whole tree below (quadratic in the depth).
    """
    x = sympy.Symbol("x")
    e = x
    for _ in range(depth):
        e = sympy.sin(sympy.Add(x, e, evaluate=False), evaluate=False)
    return x, e


def test_deep_nesting_compiles():
    # 210 nested calls: past the 200 nested parentheses Python's parser accepts, unless split
    x, e = nested(210)
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 6000))  # sympy itself recurses on the tree
    try:
        f = compile_function({"deep": e}, [x])
        g = compile_scalar_function([e], [x])
    finally:
        sys.setrecursionlimit(limit)
    v = np.array([0.3, -1.0])
    ref = v.copy()
    for _ in range(210):
        ref = np.sin(v + ref)
    np.testing.assert_allclose(f(v)["deep"], ref, rtol=1e-12)
    assert g(0.3)[0] == pytest.approx(ref[0], rel=1e-12)


def test_nesting_deeper_than_sympy_handles_is_a_clear_error():
    x, e = nested(3000)
    with pytest.raises(CodegenError, match="nested too deeply"):
        compile_function({"deep": e}, [x])


def test_an_expression_past_the_limit_is_refused_at_once():
    x = sympy.Symbol("x")
    symbols = sympy.symbols(f"a0:{MAX_EXPRESSION_NODES // 2}")
    # unevaluated products: building 50,000 evaluated ones took most of the test's time
    huge = sympy.Add(*[sympy.Mul(s, x, evaluate=False) for s in symbols], evaluate=False)
    with pytest.raises(CodegenError, match=r"too large .*MAX_EXPRESSION_NODES"):
        compile_function({"huge": huge}, [x, *symbols])
    with pytest.raises(CodegenError, match=r"too large"):
        compile_scalar_function([huge], [x, *symbols])


def test_complex_infinity_is_a_clear_error():
    x = sympy.Symbol("x")
    with pytest.raises(CodegenError, match="complex infinity"):
        compile_function({"r": x + sympy.zoo}, [x])


# ------------------------------------------------------------------ model functions


def tanks_with_function():
    """The two tanks with the outlet R2 given by a model function: f = phi(e)."""
    text = (ROOT / "examples" / "two_tanks_h2.toml").read_text(encoding="utf-8")
    text = text.replace('name = "two_tanks_h2"', 'name = "phi_tanks"\nfunctions = ["phi"]')
    text = text.replace('name = "R2"\ntype = "R"\nparameter = "R2"', 'name = "R2"\ntype = "R"\nlaw = "f = phi(e)"')
    from bondgraph.io import loads

    return loads(text)


def test_model_function_becomes_a_keyword_callable(tmp_path):
    inverse = invert(tanks_with_function(), ["Q"], ["h2"])
    f = inverse.to_numpy()
    h, h1, h2 = np.array([0.7, 1.1]), np.array([0.2, -0.3]), np.array([0.1, 0.05])
    got = f(h, h1, h2, phi=lambda e: e**1.5, phi_d1=lambda e: 1.5 * e**0.5)["Q"]
    # independent route: substitute phi by a concrete law in the inverse, then differentiate by sympy
    e = sympy.Symbol("e")
    law = sympy.Lambda(e, e ** sympy.Rational(3, 2))
    concrete = inverse.inputs["Q"].replace(sympy.Function("phi"), law).doit()
    hs = inverse.output_functions["h2"]
    t = list(hs.free_symbols)[0]
    plain = concrete.subs({hs.diff(t, 2): sympy.Symbol("H2")}).subs({hs.diff(t): sympy.Symbol("H1")})
    plain = plain.subs(hs, sympy.Symbol("H0")).subs(inverse.parameter_values())
    ref = sympy.lambdify(sympy.symbols("H0 H1 H2"), plain, "numpy")(h, h1, h2)
    np.testing.assert_allclose(got, ref, rtol=1e-12)
    source = inverse.to_source()
    assert "def inverse_phi_tanks(h2, h2_d1, h2_d2, *, phi, phi_d1):" in source
    with pytest.raises(TypeError, match="phi"):
        f(h, h1, h2)


def test_derivative_of_a_function_of_several_arguments_is_refused_by_name():
    x, y = sympy.symbols("x y")
    psi = sympy.Function("psi")
    with pytest.raises(CodegenError, match="'psi'"):
        compile_function({"r": sympy.Derivative(psi(x, y), x)}, [x, y])


# ------------------------------------------------------------------ zero dynamics


def test_generated_zero_dynamics_integrate_to_what_evaluate_finds(tmp_path):
    from scipy.integrate import solve_ivp

    inverse = invert(two_tanks(PLAIN, sensor_at="J1"), ["Q"], ["h"])
    assert inverse.zero_dynamics
    traj = rest_to_rest(0.0, 1.0, 0.2, 1.5, smoothness=2)
    time = np.linspace(0.0, 3.0, 61)
    z0 = {"q_C2": 0.3}
    ev = inverse.evaluate({"h": traj}, time, z0=z0)
    path = tmp_path / "tanks_h1.py"
    inverse.to_source(path)
    module = import_file(path, "tanks_h1")
    assert module.ARGUMENTS == ("h", "h_d1", "q_C2") and module.ZERO_DYNAMICS_STATES == ("q_C2",)
    rates = module.zero_dynamics_model

    def rhs(tt, z):
        return [float(rates(traj(tt), traj(tt, derivative=1), z[0])["q_C2"])]

    sol = solve_ivp(rhs, (time[0], time[-1]), [0.3], t_eval=time, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(sol.y[0], ev["q_C2"], rtol=1e-6, atol=1e-9)
    q = module.inverse_model(traj(time), traj(time, derivative=1), sol.y[0])["Q"]
    np.testing.assert_allclose(q, ev["Q"], rtol=1e-6, atol=1e-9)
    f = inverse.to_numpy()
    np.testing.assert_array_equal(f.zero_dynamics(0.5, 0.1, 0.2)["q_C2"], rates(0.5, 0.1, 0.2)["q_C2"])
    assert f.zero_dynamics.states == ["q_C2"]
