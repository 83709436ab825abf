"""Tests of the command line (inversion.cli, python -m inversion).

Most tests call :func:`inversion.cli.main` in process and read its output
with ``capsys``; one runs ``python -m inversion`` in a subprocess to check
the exit status and the one-line error of a real process.
"""

import argparse
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import bondgraph
from inversion import cli, invert

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples"

K_EXPR = "k*(P_N*S_N**2/(S_N*(l/2 - y) + V_Nd) + P_P*S_P**2/(S_P*(l/2 + y) + V_Pd))"


def example(name):
    return str(EXAMPLES / f"{name}.toml")


def run(capsys, *argv):
    status = cli.main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def assert_one_line_error(status, out, err, *fragments):
    assert status == 2
    assert out == ""
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert err.startswith("error: ")
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, err


def import_file(path, module_name):
    spec = importlib.util.spec_from_file_location(module_name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def cylinder_file(tmp_path_factory):
    """The case-study control model written as a model file."""
    from bondgraph.io import save
    from pneumatic_case.cylinder.models import control_model

    path = tmp_path_factory.mktemp("models") / "cylinder.toml"
    save(control_model(), path)
    return str(path)


# ------------------------------------------------------------------ report


def test_report_text(capsys):
    status, out, err = run(capsys, "report", example("two_tanks_h1"), "--inputs", "Q", "--outputs", "h1")
    assert status == 0 and err == ""
    assert "structurally invertible: yes" in out
    assert "zero dynamics of dimension 1 (carried by C2)" in out
    assert "h1 must be differentiable 1 time" in out


def test_report_json(capsys):
    status, out, err = run(capsys, "report", example("two_by_two"), "--inputs", "F1, F2",
                           "--outputs", "v1,v2", "--json")
    assert status == 0 and err == ""
    d = json.loads(out)
    assert d["invertible"] is True and d["flat"] is True
    assert d["n_states"] == 2 and d["total_order"] == 2 and d["zero_dynamics_dimension"] == 0
    assert d["inputs"] == ["F1", "F2"] and d["outputs"] == ["v1", "v2"]
    assert [(p["input"], p["output"], p["order"]) for p in d["paths"]] == [("F1", "v1", 1), ("F2", "v2", 1)]
    assert set(d["inverse"]) == {"F1", "F2"}


def test_report_not_invertible_is_a_normal_answer(capsys):
    argv = ["report", example("not_invertible"), "--inputs", "F1,F2", "--outputs", "v,w"]
    status, out, err = run(capsys, *argv)
    assert status == 0 and err == ""
    assert "structurally invertible: no" in out and "shares J" in out
    status, out, err = run(capsys, *argv, "--json")
    assert status == 0
    d = json.loads(out)
    assert d["invertible"] is False
    assert "shares J" in d["reason"]


def test_report_with_an_expression_output(capsys, cylinder_file):
    status, out, err = run(capsys, "report", cylinder_file, "--inputs", "q_P,q_N", "--outputs", "y,K",
                           "--output-expr", f"K={K_EXPR}", "--json")
    assert status == 0, err
    d = json.loads(out)
    assert {p["output"]: p["order"] for p in d["paths"]} == {"y": 3, "K": 1}
    assert d["total_order"] == d["n_states"] == 4 and d["flat"] is True
    assert all(p["valid"] for p in d["pairings"]) and len(d["pairings"]) == 2


@pytest.mark.parametrize("expr, fragment", [
    ("K", "expected [DETECTOR:]NAME=EXPR"),
    ("Z=y", "'Z' is not one of --outputs"),
    ("K=y**", "output 'K'"),
    ("K=y + nothing_known", "unknown name(s) nothing_known"),
])
def test_report_rejects_bad_expression_outputs(capsys, cylinder_file, expr, fragment):
    status, out, err = run(capsys, "report", cylinder_file, "--inputs", "q_P,q_N", "--outputs", "y,K",
                           "--output-expr", expr)
    assert_one_line_error(status, out, err, fragment)


# ------------------------------------------------------------------ codegen


def test_codegen_writes_a_module(capsys, tmp_path):
    target = tmp_path / "tank_inverse.py"
    status, out, err = run(capsys, "codegen", example("two_tanks_h1"), "--inputs", "Q", "--outputs", "h1",
                           "-o", str(target))
    assert status == 0 and err == ""
    assert out.startswith(f"wrote {target}") and "Q from h1 (order 1)" in out
    module = import_file(target, "tank_inverse")
    f = invert(bondgraph.load(example("two_tanks_h1")), ["Q"], ["h1"]).to_numpy()
    args = (np.array([0.5, 0.8]), np.array([0.1, -0.2]), np.array([0.05, 0.1]))
    assert module.inverse_two_tanks_h1(*args)["Q"].tolist() == f(*args)["Q"].tolist()


def test_codegen_to_standard_output(capsys):
    status, out, err = run(capsys, "codegen", example("dc_motor_speed"), "--inputs", "V", "--outputs", "w",
                           "-o", "-")
    assert status == 0 and err == ""
    assert out.startswith('"""Inverse model of \'dc_motor_speed\'.')
    assert "def inverse_dc_motor_speed(w, w_d1, w_d2):" in out


def test_codegen_with_output_and_parameters(capsys, tmp_path, cylinder_file):
    from pneumatic_case.cylinder.models import control_model, stiffness_expression

    target = tmp_path / "cylinder_inverse.py"
    status, out, err = run(capsys, "codegen", cylinder_file, "--inputs", "q_P,q_N",
                           "--outputs", "y,pressure_N", "--with-output", f"pressure_N:K={K_EXPR}",
                           "--parameter", "M=20", "-o", str(target))
    assert status == 0, err
    assert "y (order 3), K (order 1)" in out
    module = import_file(target, "cylinder_inverse")
    inv = invert(control_model(), ["q_P", "q_N"], ["y", "pressure_N"]).with_output(
        "pressure_N", stiffness_expression(), "K")
    f = inv.to_numpy(parameters={"M": 20.0})
    args = [np.array([0.05]), np.array([0.2]), np.array([1.0]), np.array([10.0]),
            np.array([3000.0]), np.array([100.0])]
    got, expected = module.inverse_cylinder_control(*args), f(*args)
    for key in ("q_P", "q_N", "P_P", "P_N"):
        np.testing.assert_allclose(got[key], expected[key], rtol=1e-12)


def test_codegen_free_parameters(capsys):
    status, out, _ = run(capsys, "codegen", example("two_tanks_h2"), "--inputs", "Q", "--outputs", "h2",
                         "--free-parameters", "--no-check-finite", "-o", "-")
    assert status == 0
    assert "def inverse_two_tanks_h2(h2, h2_d1, h2_d2, C1, C2, R12, R2):" in out
    assert "isfinite" not in out


def test_codegen_failure_leaves_the_old_file(capsys, tmp_path, monkeypatch):
    target = tmp_path / "inverse.py"
    target.write_text("OLD = 1\n", encoding="utf-8")

    def refuse(src, dst):
        raise PermissionError(13, "Permission denied", dst)

    monkeypatch.setattr(os, "replace", refuse)
    status, out, err = run(capsys, "codegen", example("two_tanks_h2"), "--inputs", "Q", "--outputs", "h2",
                           "-o", str(target))
    assert_one_line_error(status, out, err, str(target), "Permission denied")
    assert target.read_text(encoding="utf-8") == "OLD = 1\n"
    assert [p.name for p in tmp_path.iterdir()] == ["inverse.py"]


def test_codegen_of_a_problem_that_is_not_invertible_is_an_error(capsys, tmp_path):
    status, out, err = run(capsys, "codegen", example("not_invertible"), "--inputs", "F1,F2",
                           "--outputs", "v,w", "-o", str(tmp_path / "x.py"))
    assert_one_line_error(status, out, err, "share")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, fragment", [
    (["--with-output", "pressure_N=K"], "expected OLD:NEW=EXPR"),
    (["--parameter", "M=heavy"], "the value of 'M' must be a number"),
    (["--parameter", "nothing=1"], "unknown parameter(s): nothing"),
    (["--with-output", "y_ref:K=y"], "'y_ref' is not one of --outputs"),
])
def test_codegen_rejects_bad_options(capsys, tmp_path, cylinder_file, argv, fragment):
    status, out, err = run(capsys, "codegen", cylinder_file, "--inputs", "q_P,q_N",
                           "--outputs", "y,pressure_N", "-o", str(tmp_path / "x.py"), *argv)
    assert_one_line_error(status, out, err, fragment)


# ------------------------------------------------------------------ errors


def test_missing_model_file(capsys, tmp_path):
    missing = tmp_path / "missing.toml"
    status, out, err = run(capsys, "report", str(missing), "--inputs", "F", "--outputs", "v")
    assert_one_line_error(status, out, err, str(missing), "No such file")


def test_model_is_a_directory(capsys, tmp_path):
    status, out, err = run(capsys, "report", str(tmp_path), "--inputs", "F", "--outputs", "v")
    assert_one_line_error(status, out, err, str(tmp_path))


def test_invalid_model_file(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[element]]\nname = "R1"\ntype = "R"\nparamter = "r"\n\n[[element\n', encoding="utf-8")
    status, out, err = run(capsys, "report", str(bad), "--inputs", "F", "--outputs", "v")
    assert_one_line_error(status, out, err, "bad.toml", "TOML syntax error")


def test_model_with_several_problems_is_one_line(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[element]]\nname = "R1"\ntype = "R"\nparamter = "r"\n\n'
                   '[[element]]\nname = "X"\ntype = "Q"\n', encoding="utf-8")
    status, out, err = run(capsys, "report", str(bad), "--inputs", "F", "--outputs", "v")
    assert_one_line_error(status, out, err, "paramter", "unknown type")


def test_model_not_utf8(capsys, tmp_path):
    bad = tmp_path / "latin1.toml"
    bad.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    status, out, err = run(capsys, "report", str(bad), "--inputs", "F", "--outputs", "v")
    assert_one_line_error(status, out, err, "not UTF-8")


@pytest.mark.parametrize("argv, fragment", [
    (["--inputs", "F1,X", "--outputs", "v1,v2"], "no source or input signal named 'X'"),
    (["--inputs", "F1,F2", "--outputs", "v1,m2"], "output 'm2' is a I, not a detector"),
    (["--inputs", "F1,,F2", "--outputs", "v1,v2"], "--inputs: empty name"),
    (["--inputs", "F1,F1", "--outputs", "v1,v2"], "F1 given more than once"),
    (["--outputs", "v1,v2"], "the following arguments are required: --inputs"),
    (["--inputs", "F1,F2", "--outputs", "v1,v2", "--bogus"], "unrecognized arguments: --bogus"),
])
def test_request_errors(capsys, argv, fragment):
    status, out, err = run(capsys, "report", example("two_by_two"), *argv)
    assert_one_line_error(status, out, err, fragment)


def test_no_command_is_a_usage_error(capsys):
    status, out, err = run(capsys)
    assert_one_line_error(status, out, err, "COMMAND")


# ------------------------------------------------------------------ help, version


def subcommands():
    parser = cli.build_parser()
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


@pytest.mark.parametrize("command", ["report", "codegen"])
def test_help_documents_every_option(capsys, command):
    status, out, err = run(capsys, command, "--help")
    assert status == 0 and err == ""
    parser = subcommands()[command]
    for action in parser._actions:
        assert action.help, f"{action.dest} has no help"
        for option in action.option_strings:
            assert option in out, f"{option} missing from '{command} --help'"
    assert "MODEL" in out


def test_top_level_help_lists_the_commands(capsys):
    status, out, _ = run(capsys, "--help")
    assert status == 0
    assert "report" in out and "codegen" in out and "Exit status" in out


def test_version(capsys):
    status, out, _ = run(capsys, "--version")
    assert status == 0 and out.startswith("bondgraph-inversion ")


def test_entry_point_is_declared():
    text = (REPO / "pyproject.toml").read_text(encoding="utf-8")
    assert 'bondgraph-inversion = "inversion.cli:main"' in text


def test_subprocess_error_is_one_line_with_status_2(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run(
        [sys.executable, "-m", "inversion", "report", str(tmp_path / "nope.toml"),
         "--inputs", "F", "--outputs", "v"],
        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "nope.toml" in lines[0]
