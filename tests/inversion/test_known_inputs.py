"""Known inputs: the signals of a model that are not inverted (loads, disturbances, base motions).

The example ``examples/base_motion.toml``: a mass m on a spring k_s and a
damper b whose base moves with a known velocity v_b, pushed by a force F.
By hand (the derivation is in the file's comments), with Fs = k_s q_k the
spring force and v the mass velocity:

* output Fs: F = m v_b' - (m/k_s) Fs'' - (b/k_s) Fs' - Fs, q_k = Fs/k_s,
  p_m = m (v_b - Fs'/k_s): flat, and the force needs the base acceleration;
* output v: F = m v' - k_s q_k - b (v_b - v), zero dynamics dq_k/dt = v_b - v.

Every route (the symbolic inverse, numpy, standalone Python, C, evaluate
along trajectories, to_flatsys, the report) is compared with these.
"""

import importlib.util
import json
import pathlib
import shutil

import numpy as np
import pytest
import sympy

import bondgraph
import inversion
from bondgraph import BondGraph, C, De, Df, I, OneJunction, R, Se, Sf, ZeroJunction
from bondgraph.elements import t
from bondgraph.exceptions import CodegenError, InversionError, TrajectoryError
from inversion.trajectories import rest_to_rest

EXAMPLE = pathlib.Path(__file__).resolve().parents[2] / "examples" / "base_motion.toml"
m, k_s, b = 2.0, 50.0, 3.0
Fs, v, v_b = (sympy.Function(n)(t) for n in ("Fs", "v", "v_b"))
ms, ks, bs = sympy.symbols("m k_s b")


def base_motion():
    return bondgraph.load(str(EXAMPLE))


def hand_force_from_spring_force(Fs0, Fs1, Fs2, vb0, vb1):
    return m * vb1 - m / k_s * Fs2 - b / k_s * Fs1 - Fs0


def every_expression(inv):
    return list(inv.expressions().values()) + list(inv.zero_dynamics.values()) + list(inv.conditions.values())


# ------------------------------------------------------------------ the symbolic inverse


def test_the_inverse_for_the_spring_force_is_the_hand_derivation():
    inv = inversion.invert(base_motion(), ["F"], ["Fs"])
    hand = ms * v_b.diff(t) - ms / ks * Fs.diff(t, 2) - bs / ks * Fs.diff(t) - Fs
    assert sympy.expand(inv.inputs["F"] - hand) == 0
    assert sympy.expand(inv.states["q_k"] - Fs / ks) == 0
    assert sympy.expand(inv.states["p_m"] - ms * (v_b - Fs.diff(t) / ks)) == 0
    assert sympy.expand(inv.port_variables["F"]["flow"] - (v_b - Fs.diff(t) / ks)) == 0
    assert inv.is_flat
    assert inv.known_inputs == {"v_b": v_b}
    assert inv.known_input_orders == {"v_b": 1} and inv.orders == {"Fs": 2}


def test_the_inverse_for_the_mass_velocity_has_the_base_in_its_zero_dynamics():
    inv = inversion.invert(base_motion(), ["F"], ["v"])
    q = sympy.Symbol("q_k")
    assert sympy.expand(inv.inputs["F"] - (ms * v.diff(t) - ks * q - bs * (v_b - v))) == 0
    assert inv.zero_dynamics == {q: v_b - v}
    assert inv.known_input_orders == {"v_b": 0}


@pytest.mark.parametrize("output", ["Fs", "v"])
def test_a_known_input_has_one_representation_everywhere(output):
    """d(t) in every expression, never the plain symbol d next to Derivative(d(t), t)."""
    inv = inversion.invert(base_motion(), ["F"], [output])
    plain = sympy.Symbol("v_b")
    for expr in every_expression(inv) + list(inv.variables.values()):
        assert plain not in expr.free_symbols, expr
    assert any(e.has(v_b) for e in every_expression(inv))
    # a sympy user's substitution reaches every occurrence
    for expr in every_expression(inv):
        assert not expr.subs(v_b, 0).doit().has(v_b)


def test_with_output_keeps_the_known_inputs_one_function_of_t():
    inv = inversion.invert(base_motion(), ["F"], ["Fs"])
    # the new output mixes a state and the known input (text: the plain name v_b)
    new = inv.with_output("Fs", "k_s*q_k + v_b", "w")
    w = sympy.Function("w")(t)
    assert new.known_inputs == {"v_b": v_b}
    hand = hand_force = ms * v_b.diff(t) - ms / ks * (w - v_b).diff(t, 2) - bs / ks * (w - v_b).diff(t) - (w - v_b)
    assert sympy.expand(new.inputs["F"] - hand_force) == 0 and hand is hand_force
    assert new.known_input_orders == {"v_b": 2}
    for expr in every_expression(new):
        assert sympy.Symbol("v_b") not in expr.free_symbols


# ------------------------------------------------------------------ generated code


def random_points(inv, n=20, seed=4):
    return np.random.default_rng(seed).uniform(-2.0, 2.0, size=(n, len(inv.derivative_symbols())))


def test_numpy_takes_the_base_acceleration_as_an_argument():
    inv = inversion.invert(base_motion(), ["F"], ["Fs"])
    f = inv.to_numpy()
    assert f.arguments == ["Fs", "Fs_d1", "Fs_d2", "v_b", "v_b_d1"]
    points = random_points(inv)
    got = f(*points.T)
    np.testing.assert_allclose(got["F"], hand_force_from_spring_force(*points.T), rtol=1e-12)
    np.testing.assert_allclose(got["p_m"], m * (points[:, 3] - points[:, 1] / k_s), rtol=1e-12)


def test_numpy_zero_dynamics_take_the_known_input():
    inv = inversion.invert(base_motion(), ["F"], ["v"])
    f = inv.to_numpy()
    assert f.arguments == f.zero_dynamics.arguments == ["v", "v_d1", "v_b", "q_k"]
    assert float(f.zero_dynamics(0.5, 9.0, 2.0, 1.0)["q_k"]) == pytest.approx(1.5)
    assert float(f(0.5, 1.0, 2.0, 0.1)["F"]) == pytest.approx(m * 1.0 - k_s * 0.1 - b * (2.0 - 0.5))


def test_standalone_python_takes_and_documents_the_known_input(tmp_path):
    inv = inversion.invert(base_motion(), ["F"], ["Fs"])
    path = tmp_path / "base_motion_inverse.py"
    text = inv.to_source(path)
    assert "Known input v_b" in text and "Known inputs (arguments after the outputs): v_b." in text
    spec = importlib.util.spec_from_file_location("base_motion_inverse", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.ARGUMENTS == ("Fs", "Fs_d1", "Fs_d2", "v_b", "v_b_d1")
    points = random_points(inv, seed=5)
    np.testing.assert_allclose(module.inverse_base_motion(*points.T)["F"],
                               hand_force_from_spring_force(*points.T), rtol=1e-12)


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler 'cc' on the PATH")
@pytest.mark.parametrize("arguments", ["scalars", "struct"])
def test_c_takes_the_base_acceleration_and_agrees_with_the_hand_derivation(arguments, tmp_path):
    from inversion.ccodegen import STRICT_FLAGS, build_shared_library

    inv = inversion.invert(base_motion(), ["F"], ["Fs"])
    module = inversion.inverse_to_c(inv, arguments=arguments)
    if arguments == "scalars":
        assert ("int base_motion_inverse(double Fs, double Fs_d1, double Fs_d2, double v_b, double v_b_d1, "
                in module.header)
    else:
        assert "double v_b_d1; /* derivative 1 of known input v_b */" in module.header
    assert "known inputs (not inverted; arguments after the outputs" in module.header
    assert "v_b (v_b, v_b_d1)" in module.header
    built = build_shared_library(module, tmp_path, flags=STRICT_FLAGS)  # -Werror: a warning fails
    function = built.function("inverse")
    for row in random_points(inv, n=8, seed=6):
        assert function(*row)["F"] == pytest.approx(hand_force_from_spring_force(*row), rel=1e-12)


def built_base_motion(base="v_b", damping="b"):
    """base_motion.toml built in code, with the base velocity and the damping parameter renamed."""
    bg = BondGraph("base", parameters={"m": m, "k_s": k_s, damping: b})
    bg.add(Sf(base), Se("F"), ZeroJunction("J0"), OneJunction("Jrel"), ZeroJunction("Js"),
           C("k", parameter="1/k_s"), De("Fs"), R("b", parameter=damping), OneJunction("Jm"),
           I("m", parameter="m"), Df("v"))
    for a, c in [(base, "J0"), ("J0", "Jrel"), ("Jrel", "Js"), ("Js", "k"), ("Js", "Fs"), ("Jrel", "b"),
                 ("J0", "Jm"), ("F", "Jm"), ("Jm", "m"), ("Jm", "v")]:
        bg.connect(a, c)
    return bg


def test_a_parameter_named_like_a_known_input_derivative_gets_another_name():
    inv = inversion.invert(built_base_motion(damping="v_b_d1"), ["F"], ["Fs"])
    f = inv.to_numpy(bind_parameters=False)
    assert f.arguments == ["Fs", "Fs_d1", "Fs_d2", "v_b", "v_b_d1", "k_s", "m", "v_b_d1_2"]
    row = random_points(inv, n=1, seed=7)[0]
    assert float(f(*row, k_s, m, b)["F"]) == pytest.approx(hand_force_from_spring_force(*row))


@pytest.mark.parametrize("base, arguments", [
    ("Fs_d1", ["Fs", "Fs_d1", "Fs_d2", "Fs_d1_2", "Fs_d1_d1"]),   # named like an output derivative
    ("float", ["Fs", "Fs_d1", "Fs_d2", "float_", "float_d1"]),    # a builtin
])
def test_a_known_input_named_like_something_else_gets_its_own_argument(base, arguments):
    inv = inversion.invert(built_base_motion(base=base), ["F"], ["Fs"])
    f = inv.to_numpy()
    assert f.arguments == arguments
    row = random_points(inv, n=1, seed=8)[0]
    assert float(f(*row)["F"]) == pytest.approx(hand_force_from_spring_force(*row))
    assert inversion.inverse_to_c(inv).functions["inverse"].arguments[3][1] != "Fs_d1"


# ------------------------------------------------------------------ along trajectories


def trajectory_values(traj, time, order):
    """Values and derivatives from the trajectory's exact sympy expression (not its evaluator)."""
    ts = sympy.Symbol("ts")
    expr = traj.sympy_expression(ts)
    return [np.array([float(sympy.diff(expr, ts, k).subs(ts, x)) for x in time]) for k in range(order + 1)]


def test_evaluate_takes_the_known_input_trajectory_in_the_same_mapping():
    inv = inversion.invert(base_motion(), ["F"], ["Fs"])
    force = rest_to_rest(0.0, 1.0, 0.0, 2.0, smoothness=2)
    base = rest_to_rest(0.2, 0.9, 0.3, -0.4, smoothness=1)
    time = np.linspace(0.0, 1.2, 13)
    ev = inv.evaluate({"Fs": force, "v_b": base}, time)
    Fs0, Fs1, Fs2 = trajectory_values(force, time, 2)
    vb0, vb1 = trajectory_values(base, time, 1)
    np.testing.assert_allclose(ev["F"], hand_force_from_spring_force(Fs0, Fs1, Fs2, vb0, vb1),
                               rtol=1e-9, atol=1e-9)
    # a number is a constant known input: its derivatives are 0
    ev = inv.evaluate({"Fs": force, "v_b": 0.7}, time)
    np.testing.assert_allclose(ev["F"], hand_force_from_spring_force(Fs0, Fs1, Fs2, 0.7, 0.0),
                               rtol=1e-9, atol=1e-9)


def test_evaluate_integrates_zero_dynamics_driven_by_the_known_input():
    inv = inversion.invert(base_motion(), ["F"], ["v"])
    speed = rest_to_rest(0.0, 1.0, 0.0, 1.0, smoothness=1)
    base = rest_to_rest(0.0, 1.5, 0.5, 0.0, smoothness=1)
    time = np.linspace(0.0, 2.0, 9)
    ev = inv.evaluate({"v": speed, "v_b": base}, time, z0={"q_k": 0.1})
    # by hand: q_k(t) = 0.1 + integral of (v_b - v), by quadrature of the exact trajectories
    from scipy.integrate import quad

    ts = sympy.Symbol("ts", real=True)
    rate = sympy.lambdify(ts, base.sympy_expression(ts) - speed.sympy_expression(ts))
    q = [0.1 + quad(rate, 0.0, x, points=[p for p in (1.0, 1.5) if p < x] or None, epsabs=1e-13)[0]
         for x in time]
    np.testing.assert_allclose(ev["q_k"], q, rtol=1e-7, atol=1e-9)
    v0, v1 = trajectory_values(speed, time, 1)
    (vb0,) = trajectory_values(base, time, 0)
    np.testing.assert_allclose(ev["F"], m * v1 - k_s * np.array(q) - b * (vb0 - v0), rtol=1e-6, atol=1e-7)


def test_a_missing_known_input_trajectory_is_named():
    inv = inversion.invert(base_motion(), ["F"], ["Fs"])
    with pytest.raises(TrajectoryError, match="no trajectory given for known input.*v_b"):
        inv.evaluate({"Fs": 1.0}, np.linspace(0.0, 1.0, 3))
    with pytest.raises(TrajectoryError, match="trajectory of 'v_b': expected a Trajectory, a callable"):
        inv.evaluate({"Fs": 1.0, "v_b": "fast"}, np.linspace(0.0, 1.0, 3))


# ------------------------------------------------------------------ python-control


def test_to_flatsys_holds_a_constant_known_input_given_as_a_parameter():
    pytest.importorskip("control")
    inv = inversion.invert(base_motion(), ["F"], ["Fs"])
    with pytest.raises(InversionError, match="known input.*v_b.*constant value in parameters"):
        inversion.to_flatsys(inv)
    fs = inversion.to_flatsys(inv, parameters={"v_b": 0.5})
    assert fs.input_labels == ["F"] and fs.params["v_b"] == 0.5
    x, u = fs.reverse([[1.0, 2.0, 3.0]])
    assert u.tolist() == pytest.approx([hand_force_from_spring_force(1.0, 2.0, 3.0, 0.5, 0.0)])
    assert x.tolist() == pytest.approx([1.0 / k_s, m * (0.5 - 2.0 / k_s)])
    assert np.concatenate(fs.forward(x, u)).tolist() == pytest.approx([1.0, 2.0, 3.0])
    # the forward model runs with the base held at its value (and params may change it)
    assert fs.updfcn(0.0, x, u, {})[0] == pytest.approx(2.0 / k_s)
    assert fs.updfcn(0.0, x, u, {"v_b": 1.5})[0] == pytest.approx(1.0 + 2.0 / k_s)


# ------------------------------------------------------------------ reports


def test_report_lists_the_known_inputs_and_the_derivatives_needed():
    rep = inversion.analyze(base_motion(), ["F"], ["Fs"])
    text = str(rep)
    assert "Fs must be differentiable 2 times" in text
    assert "known input v_b must be differentiable 1 time (not inverted" in text
    d = json.loads(rep.to_json())
    assert d["known_inputs"] == {"v_b": {"order": 1, "derivatives": [0, 1], "arguments": ["v_b", "v_b_d1"]}}
    assert d["orders"] == {"Fs": 2}
    assert d["inverse_model"]["known_inputs"] == d["known_inputs"]
    assert "v_b" in d["inverse_model"]["names"]["functions"]


def test_cli_json_has_the_known_inputs(capsys):
    from inversion.cli import main

    assert main(["report", str(EXAMPLE), "--inputs", "F", "--outputs", "v", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["known_inputs"] == {"v_b": {"order": 0, "derivatives": [0], "arguments": ["v_b"]}}


def test_orders_are_written_for_people():
    text = str(inversion.invert(base_motion(), ["F"], ["v"]))
    assert "v must be differentiable 1 time\n" in text and "time(s)" not in text
    assert "known input v_b is used without derivatives" in text


# ------------------------------------------------------------------ names, not strings


@pytest.mark.parametrize("call, message", [
    (lambda bg, inv: inversion.invert(bg, "F", ["Fs"]), "invert: inputs must be a list of names, not the string 'F'"),
    (lambda bg, inv: inversion.invert(bg, ["F"], "Fs"), "invert: outputs must be a list of names"),
    (lambda bg, inv: inversion.analyze(bg, "F", ["Fs"]), "analyze: inputs must be a list of names"),
    (lambda bg, inv: inversion.analyze(bg, ["F"], ["Fs"], expression_outputs="Fs"),
     "analyze: expression_outputs must be a mapping"),
    (lambda bg, inv: inv.to_numpy(parameters="m"), "parameters must be a mapping name -> value"),
    (lambda bg, inv: inv.to_source(units="N"), "units must be a mapping"),
    (lambda bg, inv: inversion.inverse_to_c(inv, parameter_values="m"), "parameters must be a mapping"),
    (lambda bg, inv: inv.evaluate("Fs", [0.0, 1.0]), "trajectories must be a mapping"),
    (lambda bg, inv: inv.evaluate({"Fs": 1.0, "v_b": 0.0}, [0.0, 1.0], parameters="m"),
     "parameters must be a mapping"),
    (lambda bg, inv: inv.evaluate({"Fs": 1.0, "v_b": 0.0}, [0.0, 1.0], z0="q_k"), "z0 must be a mapping"),
])
def test_a_string_where_names_are_expected_is_refused(call, message):
    bg = base_motion()
    inv = inversion.invert(bg, ["F"], ["Fs"])
    with pytest.raises((InversionError, CodegenError, TrajectoryError), match=message):
        call(bg, inv)


def test_cli_codegen_says_which_known_inputs_the_code_takes(tmp_path, capsys):
    from inversion.cli import main

    target = tmp_path / "inverse.py"
    assert main(["codegen", str(EXAMPLE), "--inputs", "F", "--outputs", "Fs", "-o", str(target)]) == 0
    assert "F from Fs (order 2), known input v_b (order 1)" in capsys.readouterr().out
    assert "ARGUMENTS = ('Fs', 'Fs_d1', 'Fs_d2', 'v_b', 'v_b_d1')" in target.read_text()


def test_the_readme_worked_example_is_what_the_code_prints(capsys):
    from inversion.cli import main

    readme = (EXAMPLE.parents[1] / "README.md").read_text()
    section = readme.split("## Known inputs and disturbances", 1)[1].split("\n## ", 1)[0]
    flat = " ".join(section.split())
    inv = inversion.invert(base_motion(), inputs=["F"], outputs=["Fs"])
    assert f"#   {inv.inputs['F']}" in section
    assert f"{inv.known_inputs}, {inv.known_input_orders}" in section
    f = inv.to_numpy()
    assert f"# {f.arguments}" in section
    assert f"# {float(f(1.0, 2.0, 3.0, 0.5, 4.0)['F']):g} =" in section
    ev = inv.evaluate({"Fs": rest_to_rest(0, 1, 0, 2, smoothness=2), "v_b": 0.5}, np.linspace(0.0, 1.0, 5))
    assert "# [" + ", ".join(f"{x:.3f}".rstrip("0").rstrip(".") if x else "0" for x in ev["F"]) + "]" in section
    prototype = inversion.inverse_to_c(inv).prototypes["inverse"]
    assert f"`{prototype[:-1]}" in flat
    assert main(["report", str(EXAMPLE), "--inputs", "F", "--outputs", "Fs"]) == 0
    for line in capsys.readouterr().out.splitlines():
        if "differentiable" in line:
            assert f"#   {line.strip()}" in section
    assert main(["report", str(EXAMPLE), "--inputs", "F", "--outputs", "Fs", "--json"]) == 0
    known = json.loads(capsys.readouterr().out)["known_inputs"]
    assert f'"known_inputs": {json.dumps(known)}' in section


def test_the_forward_model_driven_by_the_inverse_and_the_base_tracks_the_spring_force():
    """Round trip through simulation: F from the generated inverse, v_b the same trajectory."""
    bg = base_motion()
    inv = inversion.invert(bg, ["F"], ["Fs"])
    f = inv.to_numpy()
    force = rest_to_rest(0.0, 1.0, 0.0, 2.0, smoothness=3)
    base = rest_to_rest(0.2, 0.9, 0.3, -0.4, smoothness=2)

    def F(time):
        return float(f(*[force(time, derivative=k) for k in range(3)],
                       *[base(time, derivative=k) for k in range(2)])["F"])

    x0 = {"q_k": 0.0, "p_m": m * (0.3 - 0.0 / k_s)}   # the states the inverse fixes at t = 0
    time = np.linspace(0.0, 1.2, 25)
    run = bondgraph.state_equations(bg).simulate((0.0, 1.2), x0, inputs={"F": F, "v_b": lambda tt: base(tt)},
                                                 t_eval=time, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(k_s * run["q_k"], force(time), atol=1e-6)
