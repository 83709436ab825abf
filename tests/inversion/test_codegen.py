"""Tests of inversion.codegen: generated numpy code, names, modules, finiteness."""

import ast
import importlib.util
import keyword
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy

import bondgraph
from bondgraph.exceptions import CodegenError
from inversion import invert
from inversion.codegen import (
    NonFiniteResult,
    compile_function,
    generate_source,
    inverse_to_numpy,
    inverse_to_source,
    sanitize_identifier,
)
from inversion.trajectories import rest_to_rest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

x, y, z = sympy.symbols("x y z")

#: Algebraic expressions: what the inverse models of the examples contain.
EXPRESSIONS = {
    "poly": 3 * x**4 - 2 * x**3 * y + y**2 / 7 - 5,
    "rational": (x**2 + 1) / (y**2 + 2) - 1 / (x + 3),
    "negative_powers": x**-3 + y**-2 * z**-4,
    "roots": sympy.sqrt(x**2 + y**2) + (z + 2) ** sympy.Rational(3, 2) + x ** sympy.Rational(1, 3),
    "high_power": (x + 2) ** 7 - y**13,
    "shared": (x * y + z**2) ** 2 + (x * y + z**2) ** 3 - 1 / (x * y + z**2),
    "big_integer": 12345678901234567890 * x / 10**18 + sympy.Rational(22, 7) * y,
    "constant": sympy.Rational(1, 3),
}

#: Elementary functions and constants (model laws may use them).
FUNCTIONS = {
    "exp_sin": sympy.exp(-x) * sympy.sin(y),
    "log_atan": sympy.log(z + 3) - sympy.atan(x * y),
    "cos_shared": (x * y + sympy.cos(z)) ** 2 + (x * y + sympy.cos(z)) ** 3,
    "pi": sympy.pi * y + sympy.E,
    "abs": sympy.Abs(y) * x,
}


def load(name):
    return bondgraph.load(EXAMPLES / f"{name}.toml")


def random_arguments(rng, n=500):
    return rng.uniform(0.1, 2.0, n), rng.uniform(-2.0, 2.0, n), rng.uniform(0.1, 3.0, n)


def import_file(path, module_name):
    spec = importlib.util.spec_from_file_location(module_name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# ------------------------------------------------------------------ numbers


@pytest.mark.parametrize("label", sorted(EXPRESSIONS))
def test_compiled_function_matches_lambdify(label):
    check_against_lambdify(label, EXPRESSIONS[label])


@pytest.mark.parametrize("label", sorted(FUNCTIONS))
def test_compiled_elementary_functions_match_lambdify(label):
    check_against_lambdify(label, FUNCTIONS[label])


@pytest.mark.parametrize("label", sorted(set(FUNCTIONS) - {"abs"}))  # abs is a builtin there
def test_written_module_with_elementary_functions_runs(tmp_path, label):
    from inversion.codegen import write_module

    path = tmp_path / f"mod_{label}.py"
    write_module(path, "import numpy\n\n\n" + generate_source({label: FUNCTIONS[label]}, [x, y, z]))
    module = import_file(path, f"mod_{label}")
    args = random_arguments(np.random.default_rng(2))
    expected = sympy.lambdify([x, y, z], FUNCTIONS[label], modules="numpy")(*args)
    np.testing.assert_allclose(module.evaluate(*args)[label], expected, rtol=1e-10)


def check_against_lambdify(label, expr):
    f = compile_function({label: expr}, [x, y, z])
    reference = sympy.lambdify([x, y, z], expr, modules="numpy")
    args = random_arguments(np.random.default_rng(7))
    got = f(*args)[label]
    expected = np.broadcast_to(reference(*args), got.shape)
    np.testing.assert_allclose(got, expected, rtol=1e-10, atol=0)


def test_many_results_in_one_function_match_lambdify():
    f = compile_function(EXPRESSIONS, [x, y, z])
    args = random_arguments(np.random.default_rng(11))
    out = f(*args)
    assert list(out) == list(EXPRESSIONS)
    for label, expr in EXPRESSIONS.items():
        expected = sympy.lambdify([x, y, z], expr, modules="numpy")(*args)
        np.testing.assert_allclose(out[label], np.broadcast_to(expected, out[label].shape), rtol=1e-10)


def test_scalars_give_zero_dimensional_results():
    out = compile_function({"s": x * y}, [x, y])(2.0, 3.0)
    assert out["s"].shape == () and float(out["s"]) == 6.0


def test_missing_argument_is_named():
    with pytest.raises(CodegenError, match="no argument for z"):
        compile_function({"s": x + z}, [x, y])


# ------------------------------------------------------------------ names


@pytest.mark.parametrize("name", ["lambda", "q_P.flow", "2x", "def", "np", "numpy", "__x", "a b", ""])
def test_sanitised_identifier_is_a_valid_name(name):
    ident = sanitize_identifier(name)
    assert ident.isidentifier()
    assert not keyword.iskeyword(ident)
    assert ident not in {"np", "numpy"} and not ident.startswith("__")


def test_sanitised_identifiers_of_the_brief():
    assert sanitize_identifier("lambda") == "lambda_"
    assert sanitize_identifier("q_P.flow") == "q_P_flow"
    # user-derived names never start with "_": that namespace is the generated code's
    assert sanitize_identifier("2x") == "v2x"
    assert sanitize_identifier("_d_x") == "d_x"


def test_sanitised_identifiers_avoid_names_taken():
    assert sanitize_identifier("a.b", taken={"a_b"}) == "a_b_"
    assert sanitize_identifier("a.b", taken={"a_b", "a_b_"}) == "v_a_b_"


def test_awkward_argument_and_result_names_work():
    lam, flow, two_x, numpy_sym = sympy.symbols("lambda q_P.flow 2x numpy")
    clash = sympy.Symbol("q_P_flow")  # sanitises to the same text as q_P.flow
    exprs = {"q_P.flow": lam * flow + two_x, "lambda": clash - flow, "2x": numpy_sym**2}
    f = compile_function(exprs, [lam, flow, two_x, clash, numpy_sym], function_name="in.verse")
    assert f.__name__ == "in_verse"
    out = f(2.0, 3.0, 4.0, 10.0, 5.0)
    assert {k: float(v) for k, v in out.items()} == {"q_P.flow": 10.0, "lambda": 7.0, "2x": 25.0}
    ast.parse(f.source)


def test_result_keys_with_quotes_are_kept_exactly():
    f = compile_function({"it's \"odd\"": x + 1}, [x])
    assert float(f(1.0)["it's \"odd\""]) == 2.0


# ------------------------------------------------------------------ finiteness


def test_non_finite_result_raises_naming_result_and_sample():
    f = compile_function({"ratio": 1 / (x - 1), "fine": x}, [x])
    assert issubclass(NonFiniteResult, CodegenError)
    assert issubclass(NonFiniteResult, bondgraph.BondGraphError)
    with np.errstate(divide="ignore"):
        with pytest.raises(NonFiniteResult, match=r"'ratio' is not finite at sample 2"):
            f(np.array([0.0, 0.5, 1.0, 2.0]))


def test_nan_raises_too():
    f = compile_function({"root": sympy.sqrt(x)}, [x])
    with np.errstate(invalid="ignore"):
        with pytest.raises(NonFiniteResult, match="'root'"):
            f(np.array([1.0, -1.0]))


def test_check_finite_can_be_disabled():
    f = compile_function({"ratio": 1 / x}, [x], check_finite=False)
    with np.errstate(divide="ignore"):
        assert np.isinf(f(np.array([0.0]))["ratio"][0])


def test_inverse_reports_a_result_outside_the_domain():
    # impose g = 1/q_C2 instead of h2: the inverse divides by g, which is 0 at sample 1
    inv = invert(load("two_tanks_h2"), ["Q"], ["h2"]).with_output("h2", "1/q_C2", "g")
    f = inv.to_numpy()
    assert f.arguments == ["g", "g_d1", "g_d2"]
    ok = f(np.array([2.0, 4.0]), np.zeros(2), np.zeros(2))
    assert np.all(np.isfinite(ok["Q"]))
    with np.errstate(divide="ignore", invalid="ignore"):
        with pytest.raises(NonFiniteResult, match="not finite at sample 1"):
            f(np.array([2.0, 0.0, 4.0]), np.zeros(3), np.zeros(3))


# ------------------------------------------------------------------ inverse models


@pytest.fixture(scope="module")
def tank_inverse():
    return invert(load("two_tanks_h1"), ["Q"], ["h1"])


def test_inverse_to_numpy_matches_evaluate(tank_inverse):
    inv = tank_inverse
    f = inverse_to_numpy(inv)
    assert f.arguments == ["h1", "h1_d1", "q_C2"]
    traj = rest_to_rest(0.0, 2.0, 0.5, 1.0, smoothness=2)
    time = np.linspace(0.0, 3.0, 31)
    z0 = {"q_C2": 0.1}
    ev = inv.evaluate({"h1": traj}, time, z0=z0)
    out = f(traj(time), traj(time, derivative=1), ev["q_C2"])
    assert set(out) == set(inv.expressions())
    for key in out:
        np.testing.assert_allclose(out[key], ev[key], rtol=1e-12, atol=1e-15)


def test_inverse_to_numpy_with_free_parameters(tank_inverse):
    f = inverse_to_numpy(tank_inverse, bind_parameters=False)
    # one argument list for the inverse and its zero dynamics (which need R2)
    assert f.arguments == ["h1", "h1_d1", "q_C2", "C1", "C2", "R12", "R2"]
    assert f.zero_dynamics.arguments == f.arguments
    bound = inverse_to_numpy(tank_inverse, parameters={"R12": 4.0, "R2": 3.0})
    a = (np.array([0.7]), np.array([0.2]), np.array([0.1]))
    assert np.allclose(f(*a, 1.0, 0.5, 4.0, 3.0)["Q"], bound(*a)["Q"], rtol=1e-14)
    assert np.allclose(f.zero_dynamics(*a, 1.0, 0.5, 4.0, 3.0)["q_C2"], bound.zero_dynamics(*a)["q_C2"],
                       rtol=1e-14)
    assert not np.allclose(f.zero_dynamics(*a, 1.0, 0.5, 4.0, 1.0)["q_C2"], bound.zero_dynamics(*a)["q_C2"])


def test_inverse_source_module_needs_only_numpy(tmp_path, tank_inverse):
    path = tmp_path / "tank_inverse.py"
    text = inverse_to_source(tank_inverse, path)
    assert path.read_text(encoding="utf-8") == text
    imported = set()
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Import):
            imported |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add(node.module)
    assert imported == {"numpy"}
    # a fresh interpreter imports it without loading sympy or the toolkit
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import tank_inverse as m; "
            "print(float(m.inverse_two_tanks_h1(0.7, 0.2, 0.1)['Q'])); "
            "print(sorted(k for k in ('sympy', 'bondgraph', 'inversion', 'scipy') if k in sys.modules))")
    run = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True,
                         timeout=60, cwd=tmp_path, env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"})
    assert run.returncode == 0, run.stderr
    value, modules = run.stdout.splitlines()
    assert modules == "[]"
    expected = float(inverse_to_numpy(tank_inverse)(0.7, 0.2, 0.1)["Q"])
    assert float(value) == pytest.approx(expected, rel=1e-14)


def test_inverse_source_module_gives_the_numbers_of_to_numpy(tmp_path):
    from pneumatic_case.cylinder.models import control_model, stiffness_expression

    inv = invert(control_model(), ["q_P", "q_N"], ["y", "pressure_N"]).with_output(
        "pressure_N", stiffness_expression(), "K")
    path = tmp_path / "cylinder_inverse.py"
    inv.to_source(path)
    module = import_file(path, "cylinder_inverse")
    f = inv.to_numpy()
    rng = np.random.default_rng(5)
    n = 1000
    args = [rng.uniform(-0.2, 0.2, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-5, 5, n),
            rng.uniform(-50, 50, n), rng.uniform(2000, 4000, n), rng.uniform(-1e4, 1e4, n)]
    assert f.arguments == ["y", "y_d1", "y_d2", "y_d3", "K", "K_d1"]
    a, b = module.inverse_cylinder_control(*args), f(*args)
    assert set(a) == set(b) >= {"q_P", "q_N", "P_P", "P_N"}
    for key in b:
        np.testing.assert_array_equal(a[key], b[key])


def test_write_is_atomic(tmp_path, monkeypatch, tank_inverse):
    path = tmp_path / "inverse.py"
    path.write_text("OLD = True\n", encoding="utf-8")

    def refuse(src, dst):
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(OSError, match="simulated"):
        inverse_to_source(tank_inverse, path)
    assert path.read_text(encoding="utf-8") == "OLD = True\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["inverse.py"]


def test_write_to_a_new_file_leaves_nothing_on_failure(tmp_path, monkeypatch, tank_inverse):
    monkeypatch.setattr(os, "replace", lambda src, dst: (_ for _ in ()).throw(OSError("no")))
    with pytest.raises(OSError):
        inverse_to_source(tank_inverse, tmp_path / "inverse.py")
    assert list(tmp_path.iterdir()) == []


def test_source_documents_arguments_and_units(tank_inverse):
    text = inverse_to_source(tank_inverse, units={"h1": "m", "Q": "m^3/s"})
    assert "h1 : float or numpy array [m]" in text
    assert "'Q' [m^3/s]" in text
    assert "Output h1 enters with derivatives up to order 1" in text


def test_generate_source_is_deterministic():
    a = generate_source(EXPRESSIONS, [x, y, z])
    b = generate_source(EXPRESSIONS, [x, y, z])
    assert a == b
