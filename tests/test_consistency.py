"""Consistency found by a new user (issue 19, section 7): one behaviour where two differed.

Each test here failed on the code before the change it checks.
"""

import re

import pytest

#: command -> (its main, the sub-commands its --help must list)
HELP_COMMANDS = {
    "python -m bondgraph": ("bondgraph.cli", ["check", "library", "equations", "draw"]),
    "python -m inversion": ("inversion.cli", ["report", "codegen"]),
    "python -m pneumatic_case": ("pneumatic_case.__main__", ["sizing", "robustness"]),
}


def _help_text(module_name, capsys):
    import importlib

    module = importlib.import_module(module_name)
    run = getattr(module, "main", None) or module._dispatch
    assert run(["--help"]) == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("command", sorted(HELP_COMMANDS))
def test_help_lists_every_subcommand_in_a_commands_section(command, capsys):
    module_name, names = HELP_COMMANDS[command]
    text = _help_text(module_name, capsys)
    section = text[text.index("\ncommands:\n"):]
    for name in names:
        assert re.search(rf"^ +{name}(  |$)", section, re.M), (command, name, section)
        # and each sub-command answers --help itself
        import importlib

        module = importlib.import_module(module_name)
        run = getattr(module, "main", None) or module._dispatch
        assert run([name, "--help"]) == 0
        assert f" {name}" in capsys.readouterr().out.splitlines()[0]


# ---------------------------------------------------------------- CModule.write creates its directory


def _c_module():
    from bondgraph import C, OneJunction, R, Se, BondGraph, Df
    from inversion import invert, inverse_to_c

    bg = BondGraph("rc", parameters={"r": 2.0, "c": 0.5})
    bg.add(Se("u"), OneJunction("J"), R("res", parameter="r"), C("cap", parameter="c"), Df("i"))
    for name in ("res", "cap", "i"):
        bg.connect("J", name)
    bg.connect("u", "J")
    return inverse_to_c(invert(bg, inputs=["u"], outputs=["i"]))


def test_c_module_write_creates_missing_directories(tmp_path):
    module = _c_module()
    target = tmp_path / "build" / "c"
    header, source = module.write(target)
    assert (target / "rc.h").read_text() == module.header and header == str(target / "rc.h")
    assert (target / "rc.c").read_text() == module.source and source == str(target / "rc.c")
    module.write(target)  # and again into the existing one


def test_c_module_write_keeps_the_output_policy(tmp_path):
    from bondgraph.exceptions import BondGraphError

    module = _c_module()
    (tmp_path / "plain").write_text("x")
    with pytest.raises(BondGraphError, match="is a file, not a directory"):
        module.write(tmp_path / "plain")
    with pytest.raises(BondGraphError, match="plain"):  # under a file: nothing created
        module.write(tmp_path / "plain" / "sub")
    outside = tmp_path / "outside"
    (tmp_path / "dangling").symlink_to(outside)  # a link to a missing folder is not followed
    with pytest.raises(BondGraphError, match="dangling"):
        module.write(tmp_path / "dangling")
    assert not outside.exists()
    folder = tmp_path / "made"
    folder.mkdir()
    victim = tmp_path / "victim.h"
    victim.write_text("keep")
    (folder / "rc.h").symlink_to(victim)  # replaced by the file, never followed
    module.write(folder)
    assert victim.read_text() == "keep" and not (folder / "rc.h").is_symlink()


# ---------------------------------------------------------------- run_all --quick keeps RESULTS.md


def test_quick_benchmark_run_leaves_the_tracked_results_alone(tmp_path, monkeypatch, capsys):
    import importlib.util
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "run_all.py"
    spec = importlib.util.spec_from_file_location("run_all_quick_under_test", script)
    run_all = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run_all)
    monkeypatch.setattr(run_all, "HERE", str(tmp_path))  # its folder: where RESULTS.md lives
    machine = run_all.machine_info()
    monkeypatch.setattr(run_all, "machine_info", lambda: dict(machine))
    monkeypatch.setattr(run_all, "run_script", lambda *a, **k: {"status": 1, "log": "not run by this test"})
    (tmp_path / "RESULTS.md").write_text("published figures\n")
    assert run_all.main(["--quick", "--only", "ladder"]) == 1  # the stub benchmark did not run
    assert (tmp_path / "RESULTS.md").read_text() == "published figures\n"
    quick = tmp_path / "_work" / "RESULTS-quick.md"
    assert "not run by this test" in quick.read_text()
    assert f"wrote {quick}" in capsys.readouterr().out
    assert "RESULTS-quick.md" in run_all.build_parser().format_help()


# ---------------------------------------------------------------- a parameter without a value

MSD_FILE = """
name = "msd"
[parameters]
m = 1.0
b = 0.5
c = nan
[[element]]
name = "F"
type = "Se"
[[element]]
name = "J"
type = "1"
[[element]]
name = "mass"
type = "I"
parameter = "m"
[[element]]
name = "damper"
type = "R"
parameter = "b"
[[element]]
name = "spring"
type = "C"
parameter = "c"
[[element]]
name = "v"
type = "Df"
[[bond]]
from = "F"
to = "J"
[[bond]]
from = "J"
to = "mass"
[[bond]]
from = "J"
to = "damper"
[[bond]]
from = "J"
to = "spring"
[[bond]]
from = "J"
to = "v"
"""


def _msd_without_compliance(how, tmp_path):
    import bondgraph
    from bondgraph import BondGraph, C, Df, I, OneJunction, R, Se

    if how == "file":
        path = tmp_path / "msd.toml"
        path.write_text(MSD_FILE)
        return bondgraph.load(str(path))
    bg = BondGraph("msd", parameters={"m": 1.0, "b": 0.5})
    bg.add_parameter("c")
    bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), R("damper", parameter="b"),
           C("spring", parameter="c"), Df("v"))
    bg.connect("F", "J")
    for name in ("mass", "damper", "spring", "v"):
        bg.connect("J", name)
    return bg


def _generators():
    import numpy as np

    import bondgraph
    import inversion

    def inverse(bg):
        return inversion.invert(bg, inputs=["F"], outputs=["v"])

    zero = {"p_mass": 0.0, "q_spring": 0.0}
    return {
        "to_numpy": (lambda bg: inverse(bg).to_numpy(), "parameters"),
        "to_source": (lambda bg: inverse(bg).to_source(), "parameters"),
        "inverse_to_c": (lambda bg: inversion.inverse_to_c(inverse(bg)), "parameter_values"),
        "to_control": (lambda bg: bondgraph.to_control(bg), "parameters"),
        "linearize": (lambda bg: bondgraph.linearize(bg, x0=zero, u0={"F": 0.0}), "parameters"),
        "simulate": (lambda bg: bondgraph.state_equations(bg).simulate((0.0, 1.0), zero, inputs={"F": 1.0}),
                     "parameters"),
        "evaluate": (lambda bg: inverse(bg).evaluate({"v": 1.0}, np.linspace(0.0, 1.0, 3), z0={"q_spring": 0.0}),
                     "parameters"),
    }


GENERATORS = ["to_numpy", "to_source", "inverse_to_c", "to_control", "linearize", "simulate", "evaluate"]


@pytest.mark.parametrize("how", ["file", "add_parameter"])
@pytest.mark.parametrize("generator", GENERATORS)
def test_a_parameter_without_a_value_gets_one_actionable_message(generator, how, tmp_path):
    from bondgraph.exceptions import BondGraphError

    if generator in ("to_control", "linearize"):
        pytest.importorskip("control")
    bg = _msd_without_compliance(how, tmp_path)
    make, argument = _generators()[generator]
    with pytest.raises(BondGraphError) as refused:
        make(bg)
    message = str(refused.value)
    assert "\n" not in message
    assert "parameter c has no value" in message, message
    assert f"give it with {argument}={{'c': ...}}" in message, message
    assert "a default in the model" in message, message
    # and the advice works: the same call with the value given succeeds
    bg.parameters["c"] = 0.1
    make(bg)


def test_several_parameters_without_values_are_all_named():
    from bondgraph.numeric_checks import missing_parameters_error

    text = str(missing_parameters_error("to_control", ["k", "a"]))
    assert text.startswith("to_control: parameters a, k have no value: give them with parameters={'a': ..., 'k': ...}")


# ---------------------------------------------------------------- linearize with a partial point


def _tank():
    from bondgraph import BondGraph, C, De, R, Sf, ZeroJunction

    bg = BondGraph("tank", parameters={"A": 2.0, "a": 0.5})
    bg.add(Sf("Q"), ZeroJunction("J"), C("tank", parameter="A"), R("out", law="f = a*sqrt(e)"), De("h"))
    for x, y in [("Q", "J"), ("J", "tank"), ("J", "out"), ("J", "h")]:
        bg.connect(x, y)
    return bg


def test_linearize_says_what_it_assumed_for_a_partial_point():
    import warnings

    pytest.importorskip("control")
    from bondgraph import linearize
    from bondgraph.control_export import AssumedOperatingPointWarning

    bg = _tank()
    with pytest.warns(AssumedOperatingPointWarning, match=r"linearize: u0 leaves out Q: taken as 0") as caught:
        lin = linearize(bg, x0={"q_tank": 2.0}, u0={})
    assert len(caught) == 1 and caught[0].filename == __file__  # points at the caller's line
    # the point taken is the one announced: h = q/A = 1, Q = 0; A = -a/(2 A sqrt(h)) by hand
    assert float(lin.A[0, 0]) == pytest.approx(-0.5 / (2 * 2.0 * 1.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a complete point, or none at all (the documented origin): silent
        linearize(bg, x0={"q_tank": 2.0}, u0={"Q": 0.5})
        linearize(bg, x0=[2.0], u0=[0.5])


# ---------------------------------------------------------------- render() draws like the CLI


def test_render_draws_causal_strokes_by_default_as_the_cli_does(tmp_path):
    from pathlib import Path

    import bondgraph
    from bondgraph import assign_causality
    from bondgraph.cli import main as bondgraph_main
    from bondgraph.draw import render, to_dot

    model = Path(__file__).resolve().parents[1] / "examples" / "dc_motor.toml"
    bg = bondgraph.load(str(model))
    assert bondgraph_main(["draw", str(model), "-o", str(tmp_path / "cli.dot")]) == 0
    render(bg, tmp_path / "python.dot")
    text = (tmp_path / "python.dot").read_text()
    assert text == (tmp_path / "cli.dot").read_text() == to_dot(bg, assign_causality(bg))
    assert text != to_dot(bg)  # the strokes are there
    assert bondgraph_main(["draw", str(model), "-o", str(tmp_path / "cli0.dot"), "--no-causality"]) == 0
    render(bg, tmp_path / "python0.dot", causality=False)
    assert (tmp_path / "python0.dot").read_text() == (tmp_path / "cli0.dot").read_text() == to_dot(bg)


def test_render_draws_a_causal_conflict_instead_of_raising(tmp_path):
    from bondgraph import BondGraph, Se, assign_causality
    from bondgraph.draw import render, to_dot

    bg = BondGraph("clash")
    bg.add(Se("a"), Se("b"))
    bg.connect("a", "b")
    render(bg, tmp_path / "clash.dot")
    assert (tmp_path / "clash.dot").read_text() == to_dot(bg, assign_causality(bg, on_conflict="report"))


def _echo_dot(tmp_path, monkeypatch):
    import shutil
    import stat
    import sys

    bindir = tmp_path / "bin"
    bindir.mkdir()
    script = bindir / "dot"
    script.write_text(f"#!{sys.executable}\nimport sys\nsys.stdin.read()\nsys.stdout.write(' '.join(sys.argv[1:]))\n")
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv("PATH", str(bindir))
    assert shutil.which("dot") == str(script)


def test_render_passes_a_png_resolution_to_graphviz(tmp_path, monkeypatch):
    from bondgraph import BondGraph, C, Se
    from bondgraph.cli import main as bondgraph_main
    from bondgraph.draw import DrawingError, render

    _echo_dot(tmp_path, monkeypatch)
    bg = BondGraph("src")
    bg.add(Se("u"), C("C1"))
    bg.connect("u", "C1")
    render(bg, tmp_path / "a.png", dpi=300)
    assert (tmp_path / "a.png").read_text() == "-Tpng -Gdpi=300"
    render(bg, tmp_path / "b.png")
    assert (tmp_path / "b.png").read_text() == "-Tpng"
    for bad, match in [(("c.svg", 300), "PNG drawings only"), (("c.png", 0), "dpi"), (("c.png", "x"), "dpi")]:
        with pytest.raises(DrawingError, match=match):
            render(bg, tmp_path / bad[0], dpi=bad[1])
    assert not (tmp_path / "c.png").exists() and not (tmp_path / "c.svg").exists()
    model = tmp_path / "src.toml"
    bg.save(str(model))
    assert bondgraph_main(["draw", str(model), "-o", str(tmp_path / "d.png"), "--dpi", "150"]) == 0
    assert (tmp_path / "d.png").read_text() == "-Tpng -Gdpi=150"


# ---------------------------------------------------------------- one output-expression syntax


def _msd_example():
    from pathlib import Path

    return str(Path(__file__).resolve().parents[1] / "examples" / "mass_spring_damper.toml")


def _cli(capsys, *argv):
    from inversion.cli import main

    status = main(list(argv))
    out, err = capsys.readouterr()
    assert status == 0, err
    return out


def test_report_takes_the_codegen_form_of_an_output_expression(capsys):
    import json

    request = [_msd_example(), "--inputs", "F", "--json"]
    replaced = json.loads(_cli(capsys, "report", *request, "--outputs", "v", "--output-expr", "v:P=p_m"))
    named = json.loads(_cli(capsys, "report", *request, "--outputs", "P", "--output-expr", "P=p_m"))
    assert replaced == named
    assert replaced["outputs"] == ["P"] and replaced["total_order"] == 1  # the momentum: order 1, as v


def test_codegen_takes_output_expr_with_the_report_syntax(capsys, tmp_path):
    import importlib.util
    import random

    base = ["codegen", _msd_example(), "--inputs", "F", "--outputs", "v"]
    new, old = tmp_path / "new.py", tmp_path / "old.py"
    _cli(capsys, *base, "--output-expr", "v:P=p_m", "-o", str(new))
    _cli(capsys, *base, "--with-output", "v:P=p_m", "-o", str(old))  # the older spelling keeps working
    assert new.read_text() == old.read_text()
    spec = importlib.util.spec_from_file_location("msd_momentum_inverse", new)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert list(module.ARGUMENTS) == ["P", "P_d1", "q_k"]
    rng = random.Random(19)
    for _ in range(5):  # by hand: F = dP/dt + b P/m + k_s q (m = 1, b = 0.5, k_s = 100)
        p, dp, q = (rng.uniform(-3.0, 3.0) for _ in range(3))
        assert float(module.inverse_mass_spring_damper(p, dp, q)["F"]) == pytest.approx(dp + 0.5 * p + 100.0 * q)


@pytest.mark.parametrize("command", ["report", "codegen"])
@pytest.mark.parametrize("text, fragment", [
    ("P", "expected [DETECTOR:]NAME=EXPR"),
    (":P=p_m", "expected [DETECTOR:]NAME=EXPR"),
    ("w:P=p_m", "'w' is not one of --outputs (v)"),
    ("v:1P=p_m", "'1P' is not a valid name"),
])
def test_both_commands_refuse_a_bad_output_expression_alike(command, text, fragment, capsys, tmp_path):
    from inversion.cli import main

    extra = ["-o", str(tmp_path / "x.py")] if command == "codegen" else []
    status = main([command, _msd_example(), "--inputs", "F", "--outputs", "v", "--output-expr", text, *extra])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and fragment in err, err
    assert not (tmp_path / "x.py").exists()


# ---------------------------------------------------------------- stale results refused on attribute access

EQUATIONS_ATTRIBUTES = ["states", "inputs", "parameters", "rhs", "outputs", "dependent", "is_dae", "implicit",
                        "explicit", "notes", "input_derivatives", "causality", "causal_model", "state_labels"]
INVERSE_ATTRIBUTES = ["inputs", "outputs", "output_functions", "port_variables", "states", "zero_dynamics",
                      "variables", "known_inputs", "known_input_orders", "orders", "conditions", "notes",
                      "bicausal", "causal_model", "path_set", "input_labels"]
CAUSALITY_ATTRIBUTES = ["bond_causality", "conflicts", "free_choices", "integral", "derivative", "states",
                        "dependent_states", "derivative_ports", "integral_storage", "state_labels"]


def _fresh_results():
    import inversion
    from bondgraph import BondGraph, C, Df, I, OneJunction, R, Se, assign_causality, state_equations

    bg = BondGraph("msd", parameters={"m": 1.0, "b": 0.5, "c": 0.1})
    bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), R("damper", parameter="b"),
           C("spring", parameter="c"), Df("v"))
    bg.connect("F", "J")
    for name in ("mass", "damper", "spring", "v"):
        bg.connect("J", name)
    results = {"equations": state_equations(bg), "inverse": inversion.invert(bg, inputs=["F"], outputs=["v"]),
               "causality": assign_causality(bg)}
    return bg, results


@pytest.mark.parametrize("change", ["add_parameter", "replace"])
def test_stale_results_refuse_their_documented_attributes(change):
    from bondgraph import R
    from bondgraph.exceptions import StaleResultError

    bg, results = _fresh_results()
    table = {"equations": EQUATIONS_ATTRIBUTES, "inverse": INVERSE_ATTRIBUTES, "causality": CAUSALITY_ATTRIBUTES}
    before = {(kind, name): getattr(results[kind], name) for kind, names in table.items() for name in names}
    if change == "add_parameter":
        bg.add_parameter("k", 2.0)
    else:
        bg.replace("damper", R("damper", parameter="2*b"))
    for (kind, name) in before:
        with pytest.raises(StaleResultError, match="msd' changed after"):
            getattr(results[kind], name)
        # what the result was computed from stays readable
        assert results[kind].graph is bg and isinstance(results[kind].version, int)
    assert "F" in before[("inverse", "inputs")]  # read while fresh, they were the results
