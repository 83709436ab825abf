"""The output policy, as a class: every writer, every hazard planted where it writes.

One policy (:mod:`bondgraph.files`) for every command and API that writes:
inside the folder the user named, a symbolic link is replaced and never
followed (nothing outside the folder is created or overwritten), a
directory, FIFO, socket or device is never written over, no output is an
input of the same command, and every output is checked before any work.

Each writer below is run with each hazard planted at (the last of) the
files it writes; the expensive commands (the case-study job, ``sizing``,
``robustness``, the C controller, ``benchmarks/run_all.py``) are checked to
refuse before any work starts (their work is replaced by a function that
fails the test), and their final writes go through the same writers as the
cheap ones.
"""

import importlib.util
import os
import socket
import stat
from pathlib import Path

import pytest

from bondgraph import cli as bondgraph_cli
from bondgraph.exceptions import BondGraphError
from bondgraph.files import OutputPathError, check_distinct_outputs, check_output_path, write_atomic
from inversion import cli as inversion_cli

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "mass_spring_damper.toml"
STEM = "mass_spring_damper"  # the model's name: the stem of its C files
PRECIOUS = b"precious: must survive\n"


# ------------------------------------------------------------------ hazards


def _can_mknod():
    try:
        probe = Path(os.environ.get("TMPDIR", "/tmp")) / f".mknod-probe-{os.getpid()}"
        os.mknod(probe, stat.S_IFCHR | 0o666, os.makedev(1, 3))
        os.unlink(probe)
        return True
    except (OSError, AttributeError):
        return False


_MKNOD = _can_mknod()


class Hazard:
    """Something planted at an output's name, and how to tell it was left alone."""

    def __init__(self, name, refused):
        self.name = name
        self.refused = refused  # True: the writer must refuse; False: it must replace the link only

    def plant(self, path, outside):
        if self.name == "link to a file outside":
            outside.write_bytes(PRECIOUS)
            path.symlink_to(outside)
        elif self.name == "dangling link":
            path.symlink_to(outside)  # outside does not exist
        elif self.name == "FIFO":
            os.mkfifo(path)
        elif self.name == "device":
            os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, 3))  # a /dev/null of our own
        elif self.name == "socket":
            server = socket.socket(socket.AF_UNIX)
            server.bind(str(path))
            server.close()
        elif self.name == "directory":
            path.mkdir()
            (path / "inside").write_bytes(PRECIOUS)
        self.kind = stat.S_IFMT(os.lstat(path).st_mode)

    def check_left_alone(self, path, outside):
        """The outside stays as it was; a refused hazard is still there, a link was replaced."""
        if self.name == "link to a file outside":
            assert outside.read_bytes() == PRECIOUS
        if self.name == "dangling link":
            assert not os.path.lexists(outside), "a file was created outside the folder"
        if self.refused:
            assert stat.S_IFMT(os.lstat(path).st_mode) == self.kind
            if self.name == "directory":
                assert (path / "inside").read_bytes() == PRECIOUS
        else:
            assert path.is_file() and not path.is_symlink(), "the link was followed, not replaced"


def _param(name, refused):
    marks = [pytest.mark.skipif(not _MKNOD, reason="mknod not permitted")] if name == "device" else []
    marks += [pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs")] if name == "FIFO" else []
    return pytest.param(Hazard(name, refused), id=name, marks=marks)


HAZARDS = [_param("link to a file outside", False), _param("dangling link", False), _param("FIFO", True),
           _param("socket", True), _param("directory", True), _param("device", True)]
REFUSED = [h for h in HAZARDS if h.values[0].refused]


# ------------------------------------------------------------------ writers


def _cli(main, argv, capsys):
    """Run a command; ("ok", None) or ("refused", its one-line error)."""
    status = main([str(a) for a in argv])
    err = capsys.readouterr().err
    if status == 0:
        return "ok", None
    assert status == 2, (status, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return "refused", lines[0]


def _api(function):
    try:
        function()
    except OutputPathError as exc:
        assert isinstance(exc, BondGraphError) and isinstance(exc, ValueError)
        assert "\n" not in str(exc)
        return "refused", str(exc)
    return "ok", None


def _small_model():
    from bondgraph import load

    return load(EXAMPLE)


def _inverse():
    import inversion

    return inversion.invert(_small_model(), ["F"], ["v"])


def _draw(out, model, capsys):
    return _cli(bondgraph_cli.main, ["draw", model, "-o", out / "m.dot"], capsys)


def _codegen_python(out, model, capsys):
    return _cli(inversion_cli.main, ["codegen", model, "--inputs", "F", "--outputs", "v", "-o", out / "inv.py"],
                capsys)


def _codegen_c(out, model, capsys):
    return _cli(inversion_cli.main, ["codegen", model, "--inputs", "F", "--outputs", "v", "--lang", "c",
                                     "-o", out], capsys)


def _save_model(out, model, capsys):
    from bondgraph.io import save

    return _api(lambda: save(_small_model(), out / "m.toml"))


def _inverse_source(out, model, capsys):
    from inversion.codegen import inverse_to_source

    return _api(lambda: inverse_to_source(_inverse(), out / "inv.py"))


def _c_module_write(out, model, capsys):
    from inversion.ccodegen import inverse_to_c

    return _api(lambda: inverse_to_c(_inverse()).write(out))


def _save_figure(out, model, capsys):
    from matplotlib.figure import Figure

    from pneumatic_case.figures import save_figure

    fig = Figure(figsize=(1, 1))
    fig.add_subplot().plot([0, 1])
    return _api(lambda: save_figure(fig, out / "f.png"))


def _write_atomic(out, model, capsys):
    return _api(lambda: write_atomic(out / "x.txt", "data"))


#: writer -> (function, the files it writes in ``out``, takes a model file)
WRITERS = {
    "bondgraph draw -o": (_draw, ["m.dot"], True),
    "inversion codegen -o FILE.py": (_codegen_python, ["inv.py"], True),
    "inversion codegen --lang c -o DIR": (_codegen_c, [f"{STEM}.h", f"{STEM}.c"], True),
    "bondgraph.io.save": (_save_model, ["m.toml"], False),
    "inversion.codegen.inverse_to_source": (_inverse_source, ["inv.py"], False),
    "CModule.write": (_c_module_write, [f"{STEM}.h", f"{STEM}.c"], False),
    "pneumatic_case.figures.save_figure": (_save_figure, ["f.png"], False),
    "bondgraph.files.write_atomic": (_write_atomic, ["x.txt"], False),
}


@pytest.fixture
def folders(tmp_path):
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    model = elsewhere / "model.toml"
    model.write_bytes(EXAMPLE.read_bytes())
    return out, elsewhere, model


@pytest.mark.parametrize("hazard", HAZARDS)
@pytest.mark.parametrize("writer", list(WRITERS))
def test_every_writer_keeps_to_its_folder(writer, hazard, folders, capsys):
    out, elsewhere, model = folders
    run, files, _ = WRITERS[writer]
    target = out / files[-1]
    outside = elsewhere / "outside.txt"
    hazard.plant(target, outside)
    outcome, message = run(out, model, capsys)
    hazard.check_left_alone(target, outside)
    if hazard.refused:
        assert outcome == "refused", f"{writer} wrote over a {hazard.name}"
        assert files[-1] in message and hazard.name.split()[0].lower() in message.lower(), message
        for name in files[:-1]:  # checked before anything was written
            assert not (out / name).exists(), f"{writer} wrote {name} before refusing"
    else:
        assert outcome == "ok", message
        for name in files:
            assert (out / name).is_file() and not (out / name).is_symlink()
    assert not [p for p in os.listdir(out) if p.endswith(".tmp")], "a temporary file was left behind"


def _model_named_like_output(out, files):
    """The model file placed where the command writes its last output."""
    path = out / files[-1]
    path.write_bytes(EXAMPLE.read_bytes())
    return path


@pytest.mark.parametrize("writer", [w for w, (_, _, takes_model) in WRITERS.items() if takes_model])
def test_no_command_writes_over_its_model_file(writer, folders, capsys):
    out, _, _ = folders
    run, files, _ = WRITERS[writer]
    model = _model_named_like_output(out, files)
    before = model.read_bytes()
    outcome, message = run(out, model, capsys)
    assert outcome == "refused" and "input file" in message, message
    assert model.read_bytes() == before
    for name in files[:-1]:
        assert not (out / name).exists()


def test_codegen_c_into_the_model_folder_refuses_before_inverting(folders, capsys, monkeypatch):
    """``codegen -o .`` with a model file named like its output: refused before the inversion."""
    out, _, _ = folders
    model = _model_named_like_output(out, [f"{STEM}.c"])
    import inversion.inverse

    monkeypatch.setattr(inversion.inverse, "invert", _no_work)
    monkeypatch.chdir(out)
    outcome, message = _cli(inversion_cli.main, ["codegen", model.name, "--inputs", "F", "--outputs", "v",
                                                 "--lang", "c", "-o", "."], capsys)
    assert outcome == "refused" and f"{STEM}.c" in message and "input file" in message, message


# ------------------------------------------------------------------ expensive commands: refused before any work


def _no_work(*args, **kwargs):
    raise AssertionError("work started before the outputs were checked")


def _case_main(argv):
    from pneumatic_case import cli

    return cli.main(["--quick", *argv])


def _studies(command):
    def main(argv):
        from pneumatic_case import studies_cli

        return studies_cli.main([command, "--quick", "--workers", "1", *argv])
    return main


def _c_controller(argv):
    from pneumatic_case.control import c_controller

    return c_controller.main(["--duration", "0.01", *argv])


def _run_all_module():
    spec = importlib.util.spec_from_file_location("run_all_under_test", REPO / "benchmarks" / "run_all.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run_all(argv):
    module = _run_all_module()
    module.machine_info = _no_work  # its first work: these tests only ever expect a refusal before it
    return module.main(argv)


def _stop_work(monkeypatch):
    # the modules that bind inverse_model at their import are imported first, so that they keep the
    # real one after this test (imported while it is patched, they would keep _no_work for good)
    import pneumatic_case.bench.simulation  # noqa: F401
    import pneumatic_case.studies.feasibility  # noqa: F401
    import pneumatic_case.control.c_controller as cc
    import pneumatic_case.cylinder.inversion_study as study
    import pneumatic_case.studies.robustness as robustness
    import pneumatic_case.studies.sizing as sizing
    import bondgraph.sweeps as sweeps

    for module, name in [(study, "structural_reports"), (study, "inverse_model"), (sizing, "sizing_study"),
                         (robustness, "robustness_study"), (sweeps, "sweep_executor"), (cc, "compare")]:
        monkeypatch.setattr(module, name, _no_work)


#: command -> (main, [(option, output name)]): each output named by a folder and a file name
COMMANDS = {
    "python -m pneumatic_case": (_case_main, [("--out", "fig7_closed_loop.png"), ("--out", "valve_fit.png"),
                                              ("--json", "metrics.json")]),
    "python -m pneumatic_case sizing": (_studies("sizing"), [("--out", "sizing.png"), ("--json", "sizing.json")]),
    "python -m pneumatic_case robustness": (_studies("robustness"), [("--out", "robustness_monte_carlo.png"),
                                                                     ("--json", "robustness.json")]),
    "python -m pneumatic_case.control.c_controller": (_c_controller, [("--out", "pneumatic_controller.c"),
                                                              ("--out", "pneumatic_controller.h")]),
    "benchmarks/run_all.py": (_run_all, [("--out", "RESULTS.md"), ("--json", "all.json")]),
}
CASES = [(command, option, name) for command, (_, outputs) in COMMANDS.items() for option, name in outputs]


@pytest.mark.parametrize("hazard", REFUSED)
@pytest.mark.parametrize("command, option, name", CASES)
def test_every_command_checks_every_output_before_any_work(command, option, name, hazard, folders, capsys,
                                                           monkeypatch):
    out, elsewhere, _ = folders
    main, _ = COMMANDS[command]
    _stop_work(monkeypatch)
    target = out / name
    hazard.plant(target, elsewhere / "outside.txt")
    argv = [option, out if option == "--out" and not name.endswith(".md") else target]
    if command == "benchmarks/run_all.py":
        argv += ["--only", "ladder"]
    if option == "--json" and command != "benchmarks/run_all.py":
        argv += ["--out", out]
    outcome, message = _cli(main, argv, capsys)
    assert outcome == "refused" and name in message, message
    hazard.check_left_alone(target, elsewhere / "outside.txt")


@pytest.mark.parametrize("command", [c for c in COMMANDS if c != "python -m pneumatic_case.control.c_controller"])
def test_two_outputs_of_one_command_cannot_be_one_file(command, folders, capsys, monkeypatch):
    out, _, _ = folders
    main, outputs = COMMANDS[command]
    _stop_work(monkeypatch)
    if command == "benchmarks/run_all.py":
        argv = ["--out", out / "same", "--json", out / "same", "--only", "ladder"]
    else:
        name = next(n for o, n in outputs if o == "--out")
        argv = ["--out", out, "--json", out / name]
    outcome, message = _cli(main, argv, capsys)
    assert outcome == "refused" and "two outputs cannot be one file" in message, message


def test_c_controller_replaces_a_planted_link_instead_of_following_it(folders, capsys, monkeypatch):
    """The command's final write (its module, generated for real) through a planted link."""
    import pneumatic_case.control.c_controller as cc
    from pneumatic_case.control.controller import FlatnessController
    from pneumatic_case.bench.scenarios import figure7

    out, elsewhere, _ = folders
    exported = cc.controller_to_c(FlatnessController(figure7(), law="paper"))

    class Stand:
        pass

    stand = Stand()
    stand.exported = exported
    metrics = {"max_position_error_m": 0.0}
    monkeypatch.setattr(cc, "compare", lambda *a, **k: {"controller": stand, "python": metrics, "compiled": metrics,
                                                        "max_voltage_difference_V": 0.0,
                                                        "max_position_difference_m": 0.0})
    hazard = Hazard("link to a file outside", False)
    target = out / f"{cc.DEFAULT_PREFIX}.c"
    hazard.plant(target, elsewhere / "outside.c")
    assert _cli(_c_controller, ["--out", out], capsys) == ("ok", None)
    hazard.check_left_alone(target, elsewhere / "outside.c")
    assert "int pneumatic_controller_step" in target.read_text()


# ------------------------------------------------------------------ the policy's own functions


def test_a_replaced_regular_file_keeps_its_permissions(tmp_path):
    path = tmp_path / "kept.txt"
    path.write_text("old")
    path.chmod(0o640)
    write_atomic(path, "new")
    assert path.read_text() == "new" and stat.S_IMODE(path.stat().st_mode) == 0o640


def test_a_link_to_the_input_is_the_input(tmp_path):
    model = tmp_path / "model.toml"
    model.write_text("x")
    link = tmp_path / "link.toml"
    link.symlink_to(model)
    with pytest.raises(OutputPathError, match="input file"):
        check_output_path(link, inputs=[model], what="-o")
    with pytest.raises(OutputPathError, match="input file"):
        check_output_path(tmp_path, directory=True, files=["link.toml"], inputs=[model], what="-o")


@pytest.mark.parametrize("name", ["", ".", "..", "a/b", "../x"])
def test_file_names_in_an_output_folder_are_plain(tmp_path, name):
    with pytest.raises(OutputPathError, match="plain file name"):
        check_output_path(tmp_path, directory=True, files=[name], what="--out")


def test_a_fifo_swapped_in_while_writing_is_not_replaced(tmp_path):
    """The last check happens after the data is written, just before the rename."""
    path = tmp_path / "out.txt"

    def write_then_swap(handle, data):
        handle.write(data)
        os.mkfifo(path)

    with pytest.raises(OutputPathError, match="FIFO"):
        write_atomic(path, "data", write=write_then_swap)
    assert stat.S_ISFIFO(os.lstat(path).st_mode)
    assert os.listdir(tmp_path) == ["out.txt"]


def test_distinct_outputs_are_accepted():
    check_distinct_outputs([("a", "x/one"), ("b", "x/two"), ("c", "y/one")])


# ------------------------------------------------------------------ benchmarks' --json

#: benchmark scripts with a --json option of their own; bondgraphtools_ladder's BondGraphTools
#: side runs under an interpreter without this project, run_all checks --out and --json together
BENCHMARKS_WITH_JSON = sorted(
    path.name for path in (REPO / "benchmarks").glob("*.py")
    if '"--json"' in path.read_text(encoding="utf-8") and path.name not in ("bondgraphtools_ladder.py", "run_all.py"))


def _benchmark_module(name):
    spec = importlib.util.spec_from_file_location(f"bench_{name[:-3]}_under_test", REPO / "benchmarks" / name)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_output_option_check_is_a_usage_error(tmp_path, capsys):
    import argparse

    from bondgraph.files import check_output_option

    parser = argparse.ArgumentParser(prog="bench")
    check_output_option(parser, None)
    check_output_option(parser, tmp_path / "figures.json")
    with pytest.raises(SystemExit) as stop:
        check_output_option(parser, tmp_path)
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("bench: error: --json") and str(tmp_path) in err


@pytest.mark.parametrize("name", BENCHMARKS_WITH_JSON)
def test_every_benchmark_checks_its_json_output_with_the_one_helper(name):
    import ast

    tree = ast.parse((REPO / "benchmarks" / name).read_text(encoding="utf-8"))
    [main] = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "main"]
    calls = {n.func.id for n in ast.walk(main) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}
    assert "check_output_option" in calls, f"{name}: main does not check --json before the work"
    assert "check_output_path" not in calls, f"{name}: a copy of the --json check"


@pytest.mark.parametrize("name, work", [("algebraic_loops.py", "measure"), ("shared_signals.py", "benchmark")])
def test_benchmarks_refuse_a_json_output_before_the_work(name, work, tmp_path, monkeypatch, capsys):
    # these two wrote --json unchecked, after the work (one with open(..., "w"), through symbolic links)
    module = _benchmark_module(name)

    def no_work(*args, **kwargs):
        raise AssertionError("the benchmark started before checking --json")

    monkeypatch.setattr(module, work, no_work)
    with pytest.raises(SystemExit) as stop:
        module.main(["--json", str(tmp_path)])  # a directory is never written over
    assert stop.value.code == 2 and "--json" in capsys.readouterr().err
