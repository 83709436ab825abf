"""Hostile arguments, as a table: every public entry point refuses early, with the project's errors.

Each row is a call with an argument of the wrong kind (a string where a
model, a mapping or a flag is expected, ``None`` for a path), a count beyond
what the machine can do (``workers=100000``, ``runs=10**9``,
``samples=10**9``, ``duration=1e9``), a negative seed, or an option
silently ignored.  Each must raise one of the project's exceptions
(:class:`~bondgraph.exceptions.BondGraphError`, which also subclasses a
builtin) naming the argument, before any work: the expensive entry points
run with their work replaced by a function that fails the test.

String-as-list-of-names in the inversion entry points is tested with the
inversion itself (``tests/inversion``).
"""

import os
from pathlib import Path

import numpy as np
import pytest

import inversion
from bondgraph import BondGraph, assign_causality, state_equations
from bondgraph.exceptions import BondGraphError
from bondgraph.draw import render, to_dot
from bondgraph.io import dumps, load, save
from inversion.codegen import inverse_to_source

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "mass_spring_damper.toml"
HUGE_MEMORY = "of memory"  # every memory refusal says how much it would need and what is available


@pytest.fixture(scope="module")
def msd():
    bg = load(EXAMPLE)
    return {"bg": bg, "inverse": inversion.invert(bg, ["F"], ["v"]), "eqs": state_equations(bg)}


def _no_work(*args, **kwargs):
    raise AssertionError("work started before the arguments were checked")


@pytest.fixture
def no_work(monkeypatch):
    """The sweeps never start: a refusal must come before them."""
    import pneumatic_case.studies.robustness as robustness
    import pneumatic_case.studies.sizing as sizing

    monkeypatch.setattr(robustness, "run_sweep", _no_work)
    monkeypatch.setattr(sizing, "run_sweep", _no_work)


def _figure7():
    from pneumatic_case.bench.scenarios import figure7

    return figure7()


def _simulate(**options):
    from pneumatic_case.bench.simulation import simulate

    return lambda m: simulate(options.pop("scenario", None) or _figure7(), **{"duration": 0.01, **options})


def _lazy(module, name):
    """``module.name``, imported when the row runs."""
    def get(*args, **kwargs):
        import importlib

        return getattr(importlib.import_module(module), name)(*args, **kwargs)
    return get


sizing_study = _lazy("pneumatic_case.studies.sizing", "sizing_study")
size_cylinder = _lazy("pneumatic_case.studies.sizing", "size_cylinder")
move_signals = _lazy("pneumatic_case.studies.sizing", "move_signals")
run_sweep = _lazy("bondgraph.sweeps", "run_sweep")
robustness_study = _lazy("pneumatic_case.studies.robustness", "robustness_study")
monte_carlo = _lazy("pneumatic_case.studies.robustness", "monte_carlo")
one_at_a_time = _lazy("pneumatic_case.studies.robustness", "one_at_a_time")
save_figure = _lazy("pneumatic_case.figures", "save_figure")
write_figures = _lazy("pneumatic_case.figures", "write_figures")
feasibility = _lazy("pneumatic_case.studies.feasibility", "feasibility")
FlatnessController = _lazy("pneumatic_case.control.controller", "FlatnessController")


def _sweep_executor(**options):
    from bondgraph.sweeps import sweep_executor

    with sweep_executor(**options):
        pass


def _figure():
    from matplotlib.figure import Figure

    return Figure(figsize=(1, 1))


ONE_CYLINDER = ([(0.032, 0.012)], (1.0,), (12e-3,))

#: (label, call(m) with m the fixture's model/inverse/equations, fragments the message must contain)
ROWS = [
    # -- models of the wrong kind
    ("BondGraph(name=123)", lambda m: BondGraph(123), ["BondGraph: name", "string"]),
    ("BondGraph(parameters=[...])", lambda m: BondGraph("x", parameters=[1, 2]), ["parameters", "mapping"]),
    ("assign_causality('model.toml')", lambda m: assign_causality("model.toml"), ["assign_causality", "BondGraph"]),
    ("state_equations(None)", lambda m: state_equations(None), ["state_equations", "BondGraph"]),
    ("state_equations(parameters=...) ignored", lambda m: state_equations(m["bg"], parameters={"m": 2.0}),
     ["parameters=", "not used"]),
    ("invert('model.toml', ...)", lambda m: inversion.invert("model.toml", ["F"], ["v"]), ["invert", "BondGraph"]),
    ("invert(None, ...)", lambda m: inversion.invert(None, ["F"], ["v"]), ["invert", "BondGraph"]),
    ("analyze('model.toml', ...)", lambda m: inversion.analyze("model.toml", ["F"], ["v"]), ["analyze", "BondGraph"]),
    ("dumps('x')", lambda m: dumps("x"), ["dumps", "BondGraph"]),
    ("save('x', path)", lambda m: save("x", "never-written.toml"), ["save", "BondGraph"]),
    ("to_dot(None)", lambda m: to_dot(None), ["to_dot", "BondGraph"]),
    ("inverse_to_c('x')", lambda m: inversion.inverse_to_c("x"), ["inverse_to_c", "InverseModel"]),
    ("inverse_to_source('x')", lambda m: inverse_to_source("x"), ["inverse_to_source", "InverseModel"]),
    # -- paths of the wrong kind
    ("load(123)", lambda m: load(123), ["load", "file path"]),
    ("load(None)", lambda m: load(None), ["load", "file path"]),
    ("save(bg, None)", lambda m: save(m["bg"], None), ["save", "file path"]),
    ("render(bg, 123)", lambda m: render(m["bg"], 123), ["render", "file path"]),
    ("render(timeout='x')", lambda m: render(m["bg"], "x.dot", timeout="x"), ["timeout", "number"]),
    ("inverse.to_source(123)", lambda m: m["inverse"].to_source(123), ["file path"]),
    ("CModule.write(None)", lambda m: inversion.inverse_to_c(m["inverse"]).write(None), ["CModule.write", "file path"]),
    ("save_figure(fig, None)", lambda m: save_figure(_figure(), None), ["save_figure", "file path"]),
    ("save_figure('fig', path)", lambda m: save_figure("fig", "never.png"), ["save_figure", "Figure"]),
    ("write_figures(123)", lambda m: write_figures(123), ["write_figures", "file path"]),
    # -- mappings and flags of the wrong kind
    ("to_numpy(parameters='m=2')", lambda m: m["inverse"].to_numpy(parameters="m=2"), ["parameters", "mapping"]),
    ("inverse_to_c(parameter_values='m=2')", lambda m: inversion.inverse_to_c(m["inverse"], parameter_values="m=2"),
     ["parameters", "mapping"]),
    ("inverse_to_source(parameters='m=2')",
     lambda m: inverse_to_source(m["inverse"], parameters="m=2"), ["parameters", "mapping"]),
    ("inverse_to_c(include_forward='yes')", lambda m: inversion.inverse_to_c(m["inverse"], include_forward="yes"),
     ["include_forward", "True or False"]),
    ("to_numpy(check_finite='no')", lambda m: m["inverse"].to_numpy(check_finite="no"),
     ["check_finite", "True or False"]),
    ("to_numpy(bind_parameters='no')", lambda m: m["inverse"].to_numpy(bind_parameters="no"),
     ["bind_parameters", "True or False"]),
    ("analyze(bg, None, None)", lambda m: inversion.analyze(m["bg"], None, None),
     ["analyze", "inputs", "list of names"]),
    ("analyze(at='v=1')", lambda m: inversion.analyze(m["bg"], ["F"], ["v"], at="v=1"), ["analyze", "at", "mapping"]),
    ("analyze(start=[1.0])", lambda m: inversion.analyze(m["bg"], ["F"], ["v"], start=[1.0]),
     ["analyze", "start", "mapping"]),
    ("analyze(lie='no')", lambda m: inversion.analyze(m["bg"], ["F"], ["v"], lie="no"), ["lie", "True or False"]),
    ("analyze(expression_outputs='v=x')", lambda m: inversion.analyze(m["bg"], ["F"], ["v"], expression_outputs="v=x"),
     ["expression_outputs", "mapping"]),
    ("simulate(inputs='F')", lambda m: m["eqs"].simulate((0, 1), [0, 0], inputs="F"), ["inputs", "mapping"]),
    ("evaluate({'v': 'fast'})", lambda m: m["inverse"].evaluate({"v": "fast"}, np.linspace(0, 1, 3)),
     ["'v'", "Trajectory"]),
    # -- the case study's entry points
    ("simulate('fig7')", lambda m: _simulate(scenario="fig7")(m), ["scenario", "Scenario"]),
    ("simulate(params='x')", _simulate(params="x"), ["params", "CylinderParameters"]),
    ("simulate(feedback='no')", _simulate(feedback="no"), ["feedback", "True or False"]),
    ("simulate(progress=5)", _simulate(progress=5), ["progress", "callable"]),
    ("simulate(initial_offset='y')", _simulate(initial_offset="y"), ["initial_offset", "mapping"]),
    ("simulate(seed=-1)", _simulate(seed=-1), ["seed", "non-negative"]),
    ("simulate(seed=1.5)", _simulate(seed=1.5), ["seed", "integer"]),
    ("simulate(duration='1')", _simulate(duration="1"), ["duration", "number"]),
    ("simulate(duration=1e9)", _simulate(duration=1e9), ["duration", HUGE_MEMORY]),
    ("FlatnessController('fig7')", lambda m: FlatnessController("fig7"), ["scenario", "Scenario"]),
    ("FlatnessController(params='x')", lambda m: FlatnessController(_figure7(), params="x"),
     ["params", "CylinderParameters"]),
    ("feasibility('fig7')", lambda m: feasibility("fig7"), ["feasibility", "Scenario"]),
    ("Scenario.evaluate('abc')", lambda m: _figure7().evaluate("abc"), ["evaluate", "times"]),
    ("sizing_study(cylinders='abc')", lambda m: sizing_study("abc"), ["cylinders", "pairs"]),
    ("sizing_study(cylinders=[(0.03,)])", lambda m: sizing_study([(0.03,)]), ["cylinders[0]", "pair"]),
    ("sizing_study(durations='x')", lambda m: sizing_study(durations="x"), ["durations"]),
    ("sizing_study(stiffness='x')", lambda m: sizing_study(*ONE_CYLINDER, stiffness="x"), ["stiffness", "number"]),
    ("sizing_study(stiffness=-1)", lambda m: sizing_study(*ONE_CYLINDER, stiffness=-1.0), ["stiffness", "> 0"]),
    ("sizing_study(samples=10**9)", lambda m: sizing_study(samples=10**9), ["samples", HUGE_MEMORY]),
    ("sizing_study(samples=2.5)", lambda m: sizing_study(samples=2.5), ["samples", "integer"]),
    ("size_cylinder('a', 'b')", lambda m: size_cylinder("a", "b", (1.0,)), ["bore", "number"]),
    ("size_cylinder(base='x')", lambda m: size_cylinder(0.032, 0.012, (1.0,), base="x"),
     ["base", "CylinderParameters"]),
    ("move_signals(samples=10**9)", lambda m: move_signals([1.0], samples=10**9), ["samples", HUGE_MEMORY]),
    ("run_sweep(arguments=5)", lambda m: run_sweep(abs, 5, workers=1), ["arguments", "iterable"]),
    ("run_sweep(progress=5)", lambda m: run_sweep(abs, [(1,)], workers=1, progress=5), ["progress", "callable"]),
    ("robustness_study(perturbations='M')", lambda m: robustness_study(runs=0, perturbations="M"),
     ["perturbations", "mapping"]),
    ("robustness_study(perturbations={'M': 2.0})", lambda m: robustness_study(runs=0, perturbations={"M": 2.0}),
     ["perturbations['M']", "sequence"]),
    ("robustness_study(laws='paper')", lambda m: robustness_study(laws="paper"), ["laws", "sequence"]),
    ("robustness_study(laws=('bogus',))", lambda m: robustness_study(laws=("bogus",)), ["laws", "bogus"]),
    ("one_at_a_time(scenario_names='fig7')", lambda m: one_at_a_time(scenario_names="fig7", perturbations={}),
     ["scenario_names", "sequence"]),
    # -- bounded work: counts beyond the machine, seeds numpy refuses
    ("run_sweep(workers=100000)", lambda m: run_sweep(abs, [(1,), (2,)], workers=100000),
     ["workers", "at most", "per core"]),
    ("sweep_executor(workers=100000)", lambda m: _sweep_executor(workers=100000), ["workers", "at most", "per core"]),
    ("sweep_executor(workers='2')", lambda m: _sweep_executor(workers="2"), ["workers", "integer"]),
    ("sizing_study(workers=100000)", lambda m: sizing_study(*ONE_CYLINDER, workers=100000), ["workers", "at most"]),
    ("robustness_study(runs=10**9)", lambda m: robustness_study(runs=10**9), ["runs", HUGE_MEMORY]),
    ("robustness_study(runs=-1)", lambda m: robustness_study(runs=-1), ["runs", "non-negative"]),
    ("robustness_study(runs=2.0)", lambda m: robustness_study(runs=2.0), ["runs", "integer"]),
    ("robustness_study(seed=-1)", lambda m: robustness_study(seed=-1), ["seed", "non-negative"]),
    ("robustness_study(seed=2**64)", lambda m: robustness_study(seed=2**64), ["seed", "at most"]),
    ("robustness_study(duration=1e9)", lambda m: robustness_study(duration=1e9), ["duration", HUGE_MEMORY]),
    ("robustness_study(duration=nan)", lambda m: robustness_study(duration=float("nan")), ["duration", "finite"]),
    ("monte_carlo(seed=2**64 - 1, runs=2)", lambda m: monte_carlo(2, seed=2**64 - 1), ["seed + runs - 1"]),
]


@pytest.mark.parametrize("label, call, fragments", ROWS, ids=[row[0] for row in ROWS])
def test_refused_early_naming_the_argument(label, call, fragments, msd, no_work, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing may be written; if something were, it would land here
    with pytest.raises(BondGraphError) as info:
        call(msd)
    message = str(info.value)
    assert isinstance(info.value, (ValueError, TypeError, RuntimeError))
    assert "\n" not in message and len(message) < 400, message
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    assert os.listdir(tmp_path) == [], "a refused call wrote a file"


# ------------------------------------------------------------------ command lines: one line, status 2, before any work


def _studies(*argv):
    from pneumatic_case import studies_cli

    return studies_cli.main(list(argv))


def _c_controller(*argv):
    from pneumatic_case.control import c_controller

    return c_controller.main(list(argv))


def _inversion(*argv):
    from inversion import cli

    return cli.main(list(argv))


CLI_ROWS = [
    ("sizing --workers 100000", lambda d: _studies("sizing", "--workers", "100000", "--out", d), ["--workers", "at most"]),
    ("sizing --workers 0", lambda d: _studies("sizing", "--workers", "0", "--out", d), ["--workers", "positive"]),
    ("sizing --workers 2.5", lambda d: _studies("sizing", "--workers", "2.5", "--out", d), ["--workers", "integer"]),
    ("robustness --workers 100000", lambda d: _studies("robustness", "--workers", "100000", "--out", d),
     ["--workers", "at most"]),
    ("robustness --seed -1", lambda d: _studies("robustness", "--seed", "-1", "--out", d), ["--seed", "non-negative"]),
    ("robustness --runs 1e9", lambda d: _studies("robustness", "--runs", "1e9", "--out", d), ["--runs", "integer"]),
    ("robustness --runs 1000000000", lambda d: _studies("robustness", "--runs", "1000000000", "--out", d),
     ["runs", HUGE_MEMORY]),
    ("sizing --stiffness inf", lambda d: _studies("sizing", "--stiffness", "inf", "--out", d), ["--stiffness", "finite"]),
    ("c_controller --duration 1e9", lambda d: _c_controller("--out", d, "--duration", "1e9"), ["--duration", HUGE_MEMORY]),
    ("c_controller --duration nan", lambda d: _c_controller("--out", d, "--duration", "nan"), ["--duration", "finite"]),
    ("codegen --lang c --no-check-finite", lambda d: _inversion("codegen", str(EXAMPLE), "--inputs", "F", "--outputs", "v",
                                                               "--lang", "c", "--no-check-finite", "-o", d),
     ["--no-check-finite"]),
    ("codegen --forward (python)", lambda d: _inversion("codegen", str(EXAMPLE), "--inputs", "F", "--outputs", "v",
                                                        "--forward", "-o", os.path.join(d, "x.py")),
     ["--forward", "--lang c"]),
    ("codegen --c-arguments struct (python)",
     lambda d: _inversion("codegen", str(EXAMPLE), "--inputs", "F", "--outputs", "v", "--c-arguments", "struct",
                          "-o", os.path.join(d, "x.py")), ["--c-arguments", "--lang c"]),
]


@pytest.mark.parametrize("label, run, fragments", CLI_ROWS, ids=[row[0] for row in CLI_ROWS])
def test_command_lines_refuse_on_one_line_before_any_work(label, run, fragments, tmp_path, capsys, monkeypatch):
    import inversion.inverse
    import pneumatic_case.control.c_controller as cc
    import pneumatic_case.studies.robustness as robustness
    import pneumatic_case.studies.sizing as sizing
    import bondgraph.sweeps as sweeps

    for module, name in [(sweeps, "sweep_executor"), (sizing, "sizing_study"), (robustness, "robustness_study"),
                         (cc, "compare"), (inversion.inverse, "invert")]:
        monkeypatch.setattr(module, name, _no_work)
    out = tmp_path / "out"
    assert run(str(out)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    for fragment in fragments:
        assert fragment in err[0], (fragment, err[0])
    assert not out.exists() or os.listdir(out) == []


def test_the_limits_are_the_machines():
    """The worker limit follows the cores; the memory limit follows what is available."""
    from bondgraph import resources

    assert resources.max_workers() == resources.WORKERS_PER_CORE * resources.cores()
    resources.check_workers(resources.max_workers())
    with pytest.raises(BondGraphError, match=f"at most {resources.max_workers()}"):
        resources.check_workers(resources.max_workers() + 1)
    available = resources.available_memory()
    if available is not None:
        resources.check_memory(available * resources.MEMORY_FRACTION * 0.9, "just inside")
        with pytest.raises(BondGraphError, match="just outside"):
            resources.check_memory(available * resources.MEMORY_FRACTION * 1.1 + 1e6, "just outside")
