"""Tests of the command line (bondgraph.cli, python -m bondgraph).

Two groups: tests that read TOML model files through :mod:`bondgraph.io`
(skipped while that module is missing), and tests of the command logic with
the model loader replaced by ready-built graphs.
"""

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import sympy

from bondgraph import BondGraph, C, OneJunction, R, Se, ZeroJunction, cli

REPO = Path(__file__).resolve().parents[2]

# ------------------------------------------------------------------ models

RC2_TOML = """
[[element]]
name = "u"
type = "Se"

[[element]]
name = "J1"
type = "1"

[[element]]
name = "R1"
type = "R"

[[element]]
name = "J2"
type = "0"

[[element]]
name = "C1"
type = "C"

[[element]]
name = "J3"
type = "1"

[[element]]
name = "R2"
type = "R"

[[element]]
name = "J4"
type = "0"

[[element]]
name = "C2"
type = "C"

[[bond]]
from = "u"
to = "J1"

[[bond]]
from = "J1"
to = "R1"

[[bond]]
from = "J1"
to = "J2"

[[bond]]
from = "J2"
to = "C1"

[[bond]]
from = "J2"
to = "J3"

[[bond]]
from = "J3"
to = "R2"

[[bond]]
from = "J3"
to = "J4"

[[bond]]
from = "J4"
to = "C2"

[parameters]
R1 = 1.0
C1 = 2.0
R2 = 3.0
C2 = 4.0
"""

# C1 and C2 on one 0-junction (no R2 between them)
RC_PARALLEL_TOML = """
[[element]]
name = "u"
type = "Se"

[[element]]
name = "J1"
type = "1"

[[element]]
name = "R1"
type = "R"
parameter = "r"

[[element]]
name = "J2"
type = "0"

[[element]]
name = "C1"
type = "C"

[[element]]
name = "C2"
type = "C"

[[bond]]
from = "u"
to = "J1"

[[bond]]
from = "J1"
to = "R1"

[[bond]]
from = "J1"
to = "J2"

[[bond]]
from = "J2"
to = "C1"

[[bond]]
from = "J2"
to = "C2"
"""

TWO_SOURCES_TOML = """
[[element]]
name = "u1"
type = "Se"

[[element]]
name = "u2"
type = "Se"

[[element]]
name = "J"
type = "0"

[[element]]
name = "C1"
type = "C"

[[bond]]
from = "u1"
to = "J"

[[bond]]
from = "u2"
to = "J"

[[bond]]
from = "J"
to = "C1"
"""

# C1 is not connected to anything
DANGLING_TOML = """
[[element]]
name = "u"
type = "Se"

[[element]]
name = "J"
type = "1"

[[element]]
name = "R1"
type = "R"

[[element]]
name = "C1"
type = "C"

[[bond]]
from = "u"
to = "J"

[[bond]]
from = "J"
to = "R1"
"""

BROKEN_SYNTAX_TOML = """
[[element]
name = "u"
"""


def rc2_graph():
    bg = BondGraph("rc2", parameters={"R1": 1.0, "C1": 2.0, "R2": 3.0, "C2": 4.0})
    bg.add(Se("u"), OneJunction("J1"), R("R1"), ZeroJunction("J2"), C("C1"),
           OneJunction("J3"), R("R2"), ZeroJunction("J4"), C("C2"))
    for tail, head in [("u", "J1"), ("J1", "R1"), ("J1", "J2"), ("J2", "C1"),
                       ("J2", "J3"), ("J3", "R2"), ("J3", "J4"), ("J4", "C2")]:
        bg.connect(tail, head)
    return bg


def two_sources_graph():
    bg = BondGraph("two_sources")
    bg.add(Se("u1"), Se("u2"), ZeroJunction("J"), C("C1"))
    for tail, head in [("u1", "J"), ("u2", "J"), ("J", "C1")]:
        bg.connect(tail, head)
    return bg


def dangling_graph():
    bg = BondGraph("dangling")
    bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
    bg.connect("u", "J")
    bg.connect("J", "R1")
    return bg


def expected_rc2_rhs():
    q1, q2, u, r1, c1, r2, c2 = sympy.symbols("q_C1 q_C2 u R1 C1 R2 C2")
    return [(u - q1 / c1) / r1 - (q1 / c1 - q2 / c2) / r2, (q1 / c1 - q2 / c2) / r2]


def run(capsys, *argv):
    status = cli.main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def assert_one_error_line(err):
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ")
    assert "Traceback" not in err


@pytest.fixture
def write_model(tmp_path):
    """Write a TOML model file (needs bondgraph.io to be read)."""
    pytest.importorskip("bondgraph.io")

    def write(text, name="model.toml"):
        path = tmp_path / name
        path.write_text(textwrap.dedent(text))
        return str(path)

    return write


@pytest.fixture
def built(monkeypatch):
    """Replace the file loader: the MODEL argument names a ready-built graph."""
    graphs = {"rc2": rc2_graph, "two_sources": two_sources_graph, "dangling": dangling_graph}

    def load(path):
        return graphs[path]()

    monkeypatch.setattr(cli, "_load_model", load)


# ------------------------------------------------------- model files (io.py)


def test_check_rc2_file_both_capacitors_integral(capsys, write_model):
    status, out, err = run(capsys, "check", write_model(RC2_TOML), "--json")
    assert status == 0 and err == ""
    data = json.loads(out)
    assert data["states"] == ["C1", "C2"]
    assert data["state_variables"] == ["q_C1", "q_C2"]
    assert data["derivative"] == []
    assert data["algebraic_loops"] == []
    assert data["conflicts"] == []


def test_check_parallel_capacitors_one_is_derivative(capsys, write_model):
    status, out, _ = run(capsys, "check", write_model(RC_PARALLEL_TOML), "--json")
    assert status == 0
    data = json.loads(out)
    assert len(data["derivative"]) == 1
    assert data["derivative"][0] in ("C1", "C2")
    assert len(data["states"]) == 1
    assert set(data["states"]) | set(data["derivative"]) == {"C1", "C2"}
    assert data["state_variables"] == [f"q_{data['states'][0]}"]


def test_check_two_sources_file_reports_a_conflict(capsys, write_model):
    status, out, err = run(capsys, "check", write_model(TWO_SOURCES_TOML), "--json")
    assert status == 1 and err == ""
    assert json.loads(out)["conflicts"]


def test_check_text_report(capsys, write_model):
    status, out, _ = run(capsys, "check", write_model(RC2_TOML))
    assert status == 0
    assert "states (2): q_C1, q_C2" in out
    assert "derivative causality: none" in out
    assert "algebraic loops: none" in out
    assert "conflicts: none" in out


def test_equations_json_of_rc2_file(capsys, write_model):
    status, out, _ = run(capsys, "equations", write_model(RC2_TOML), "--json")
    assert status == 0
    data = json.loads(out)
    assert data["states"] == ["q_C1", "q_C2"]
    assert data["inputs"] == ["u"]
    assert data["outputs"] == {}
    for text, expected in zip(data["rhs"], expected_rc2_rhs(), strict=True):
        assert sympy.simplify(sympy.sympify(text) - expected) == 0


def test_equations_latex_of_rc2_file(capsys, write_model):
    status, out, _ = run(capsys, "equations", write_model(RC2_TOML), "--latex")
    assert status == 0
    assert out.startswith("\\begin{aligned}")
    assert "\\dot{q_{C1}}" in out and "\\dot{q_{C2}}" in out


def test_equations_of_a_model_with_a_conflict_fail(capsys, write_model):
    status, out, err = run(capsys, "equations", write_model(TWO_SOURCES_TOML))
    assert status == 2 and out == ""
    assert_one_error_line(err)
    assert "u2" in err


def test_draw_dot_file_with_strokes(capsys, write_model, tmp_path):
    out_file = tmp_path / "rc2.dot"
    status, out, err = run(capsys, "draw", write_model(RC2_TOML), "-o", str(out_file))
    assert (status, out, err) == (0, "", "")
    text = out_file.read_text()
    assert text.startswith("digraph")
    assert "tee" in text
    for name in ("u", "J1", "R1", "J2", "C1", "J3", "R2", "J4", "C2"):
        assert f'"{name}" [' in text


def test_draw_without_causality(capsys, write_model, tmp_path):
    out_file = tmp_path / "rc2.dot"
    status, _, _ = run(capsys, "draw", write_model(RC2_TOML), "-o", str(out_file), "--no-causality")
    assert status == 0
    assert "tee" not in out_file.read_text()


def test_invalid_model_file_exits_2(capsys, write_model):
    status, out, err = run(capsys, "check", write_model(DANGLING_TOML))
    assert status == 2 and out == ""
    assert_one_error_line(err)
    assert "C1" in err


def test_broken_toml_exits_2(capsys, write_model):
    status, out, err = run(capsys, "check", write_model(BROKEN_SYNTAX_TOML))
    assert status == 2 and out == ""
    assert_one_error_line(err)


@pytest.mark.parametrize("command", ["check", "equations"])
def test_missing_file_exits_2(capsys, write_model, tmp_path, command):
    status, out, err = run(capsys, command, str(tmp_path / "nowhere.toml"))
    assert status == 2 and out == ""
    assert_one_error_line(err)
    assert "nowhere.toml" in err


def test_subprocess_invalid_model_exit_code_and_stderr(write_model):
    path = write_model(DANGLING_TOML)
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    done = subprocess.run(
        [sys.executable, "-m", "bondgraph", "check", path],
        capture_output=True, text=True, env=env, cwd=str(REPO), timeout=120,
    )
    assert done.returncode == 2
    assert done.stdout == ""
    assert_one_error_line(done.stderr)


# ---------------------------------------------- command logic, built graphs


def test_check_json_keys(capsys, built):
    status, out, _ = run(capsys, "check", "rc2", "--json")
    assert status == 0
    data = json.loads(out)
    assert {"states", "derivative", "algebraic_loops", "conflicts"} <= set(data)
    assert data["states"] == ["C1", "C2"]
    assert data["ok"] is True


def test_check_conflict_exit_status_1(capsys, built):
    status, out, err = run(capsys, "check", "two_sources")
    assert status == 1 and err == ""
    assert "conflicts (1):" in out


def test_check_conflict_names_both_sources(capsys, built):
    _, out, _ = run(capsys, "check", "two_sources", "--json")
    conflicts = " ".join(json.loads(out)["conflicts"])
    assert "u1" in conflicts and "u2" in conflicts


def test_check_invalid_model_exits_2(capsys, built):
    status, out, err = run(capsys, "check", "dangling")
    assert status == 2 and out == ""
    assert_one_error_line(err)
    assert "'C1'" in err and "dangling" in err


def test_equations_text(capsys, built):
    status, out, _ = run(capsys, "equations", "rc2")
    assert status == 0
    assert "dq_C1/dt = " in out and "dq_C2/dt = " in out


def test_equations_json_rhs_parses(capsys, built):
    status, out, _ = run(capsys, "equations", "rc2", "--json")
    assert status == 0
    data = json.loads(out)
    assert {"states", "inputs", "rhs", "outputs"} <= set(data)
    for text, expected in zip(data["rhs"], expected_rc2_rhs(), strict=True):
        assert sympy.simplify(sympy.sympify(text) - expected) == 0


def test_equations_latex_and_json_exclude_each_other(capsys, built):
    status, out, err = run(capsys, "equations", "rc2", "--latex", "--json")
    assert status == 2 and out == ""
    assert "not allowed with argument" in err


def test_equations_conflict_exits_2(capsys, built):
    status, _, err = run(capsys, "equations", "two_sources")
    assert status == 2
    assert_one_error_line(err)


def test_draw_svg_without_graphviz_exits_2(capsys, built, tmp_path, monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda *args, **kwargs: None)
    out_file = tmp_path / "rc2.svg"
    status, out, err = run(capsys, "draw", "rc2", "-o", str(out_file))
    assert status == 2 and out == ""
    assert_one_error_line(err)
    assert "'dot'" in err
    assert not out_file.exists()


def test_draw_unknown_suffix_exits_2(capsys, built, tmp_path):
    status, _, err = run(capsys, "draw", "rc2", "-o", str(tmp_path / "rc2.bmp"))
    assert status == 2
    assert_one_error_line(err)
    assert "format" in err


def test_draw_format_option_overrides_suffix(capsys, built, tmp_path):
    out_file = tmp_path / "rc2.txt"
    status, _, _ = run(capsys, "draw", "rc2", "-o", str(out_file), "--format", "dot",
                       "--rankdir", "TB", "--show-variables")
    assert status == 0
    text = out_file.read_text()
    assert 'rankdir="TB";' in text and "e_b1, f_b1" in text


def test_draw_into_missing_directory_exits_2(capsys, built, tmp_path):
    status, _, err = run(capsys, "draw", "rc2", "-o", str(tmp_path / "no" / "rc2.dot"))
    assert status == 2
    assert_one_error_line(err)


def test_draw_invalid_model_with_causality_exits_2(capsys, built, tmp_path):
    status, _, err = run(capsys, "draw", "dangling", "-o", str(tmp_path / "d.dot"))
    assert status == 2
    assert_one_error_line(err)


def test_draw_invalid_model_without_causality(capsys, built, tmp_path):
    out_file = tmp_path / "d.dot"
    status, _, _ = run(capsys, "draw", "dangling", "-o", str(out_file), "--no-causality")
    assert status == 0
    assert '"C1" [' in out_file.read_text()


def test_draw_needs_an_output(capsys, built):
    status, _, err = run(capsys, "draw", "rc2")
    assert status == 2
    assert "-o/--output" in err


def test_no_command_is_a_usage_error(capsys):
    status, _, err = run(capsys)
    assert status == 2
    assert err.startswith("error:") and err.count("\n") == 1 and "--help" in err


@pytest.mark.parametrize(
    "command, options",
    [
        ([], ["--version", "check", "equations", "draw"]),
        (["check"], ["MODEL", "--json"]),
        (["equations"], ["MODEL", "--latex", "--json"]),
        (["draw"], ["MODEL", "--output", "--format", "--no-causality", "--rankdir",
                    "--show-variables"]),
    ],
)
def test_help_documents_every_option(capsys, command, options):
    status, out, _ = run(capsys, *command, "--help")
    assert status == 0
    for option in options:
        assert option in out


def test_main_module_help_in_a_subprocess():
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    done = subprocess.run([sys.executable, "-m", "bondgraph", "--help"],
                          capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0
    assert "usage: python -m bondgraph" in done.stdout


@pytest.mark.parametrize("script, module", [("bondgraph", "bondgraph"), ("bondgraph-inversion", "inversion")])
def test_console_scripts_name_themselves_in_their_usage(script, module):
    """An installed console script prints its own name, not 'python -m ...' (CI installs the project)."""
    import shutil

    path = shutil.which(script)
    if path is None or not os.path.realpath(path).startswith(os.path.realpath(sys.prefix)):
        pytest.skip(f"the console script {script!r} of this environment is not installed")
    done = subprocess.run([path, "--help"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0
    assert done.stdout.startswith(f"usage: {script} ")
    wrong = subprocess.run([path, "report"], capture_output=True, text=True, timeout=120)
    assert wrong.returncode == 2 and f"see '{script}" in wrong.stderr
