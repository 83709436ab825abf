"""Hostile input: malformed model files, code smuggled into them, bad command lines.

* Every malformed or hostile model file is rejected with a
  :class:`~bondgraph.exceptions.ModelFileError` whose message names the
  file, the element (when there is one) and the line (where it can be known).
* Nothing from a file is ever executed: texts that would create a marker
  file if evaluated leave ``tmp_path`` without it.
* The command lines (``python -m bondgraph``, ``python -m inversion``,
  ``python -m pneumatic_case``) report every error as one line on standard
  error, starting with ``error:``, with exit status 2; their ``--help``
  mentions every option their parser defines.
* Output files are written atomically: a failed write never leaves an
  existing file half written, nor a temporary file behind.
"""

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import bondgraph
from bondgraph import cli as bondgraph_cli
from bondgraph.exceptions import ModelFileError
from bondgraph.io import load, loads, save
from inversion import cli as inversion_cli
from pneumatic_case import cli as case_cli

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"


def model_text(extra_r="", *, parameters="r = 1.0\n", extra_u="", tail=""):
    """A small valid model (Se u -> R R1) with lines added to its elements."""
    return (
        'name = "hostile"\n'
        "\n"
        "[parameters]\n"
        f"{parameters}"
        "\n"
        "[[element]]\n"
        'name = "u"\n'
        'type = "Se"\n'
        f"{extra_u}"
        "\n"
        "[[element]]\n"
        'name = "R1"\n'
        'type = "R"\n'
        f"{extra_r}"
        "\n"
        "[[bond]]\n"
        'from = "u"\n'
        'to = "R1"\n'
        f"{tail}"
    )


def line_of(text, fragment):
    """1-based number of the first line of *text* containing *fragment*."""
    for number, line in enumerate(text.split("\n"), 1):
        if fragment in line:
            return number
    raise AssertionError(f"{fragment!r} not in the text")


def write(tmp_path, text, name="model.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def rejected(path):
    with pytest.raises(ModelFileError) as info:
        load(path)
    return str(info.value)


# ------------------------------------------------------------------ malformed files

#: id -> (text, element named in the message or None, fragment whose line is named or None)
MALFORMED = {
    "toml syntax": (model_text('parameter = "r\n'), None, 'parameter = "r'),
    "unclosed table header": ("[[element]\nname = 'x'\n", None, "[[element]"),
    "unknown element type": (model_text().replace('type = "R"', 'type = "Resistor"'), "R1",
                             'type = "Resistor"'),
    "missing type": (model_text().replace('type = "R"\n', ""), "R1", None),
    "missing name": (model_text().replace('name = "R1"\n', ""), None, None),
    "extra element key": (model_text('paramter = "r"\n'), "R1", "paramter"),
    "extra top-level key": ("colour = 'blue'\n" + model_text(), None, "colour"),
    # a bond names the line of its [[bond]] header
    "extra bond key": (model_text(tail="weight = 2\n"), None, "[[bond]]"),
    "bond to an unknown element": (model_text(tail='[[bond]]\nfrom = "u"\nto = "ghost"\n'), "ghost",
                                   None),
    "bond without an end": (model_text(tail='[[bond]]\nfrom = "u"\n'), None, None),
    "wrong value type": (model_text("parameter = [1, 2]\n"), "R1", "parameter = [1, 2]"),
    "attribute access": (model_text('parameter = "r.real"\n'), "R1", "parameter ="),
    "call of an unknown function": (model_text('law = "e = frobnicate(f)"\n'), "R1", "law ="),
    "dunder name": (model_text(extra_u='value = "__class__"\n'), "u", "value ="),
    "lambda": (model_text(extra_u='value = "(lambda: 1)()"\n'), "u", "value ="),
    "subscript": (model_text(extra_u='value = "r[0]"\n'), "u", "value ="),
    "string literal": (model_text(extra_u="value = \"'rm -rf'\"\n"), "u", "value ="),
    "keyword argument": (model_text(extra_u='value = "sin(x=1)"\n'), "u", "value ="),
    "100k characters": (model_text(f'parameter = "{"r" * 100_000}"\n'), "R1", "parameter ="),
    "100k-character sum": (model_text(f'parameter = "{"+".join(["r"] * 50_000)}"\n'), "R1", "parameter ="),
    "deep parentheses": (model_text(f'parameter = "{"(" * 2000}r{")" * 2000}"\n'), "R1", "parameter ="),
    "deep unary minus": (model_text(f'parameter = "{"-" * 3000}r"\n'), "R1", "parameter ="),
    "power tower": (model_text(f'parameter = "r{"**r" * 2000}"\n'), "R1", "parameter ="),
    "deep calls": (model_text(f'parameter = "{"sin(" * 500}r{")" * 500}"\n'), "R1", "parameter ="),
    "huge integer": (model_text(f'parameter = "{"9" * 5000}"\n'), "R1", "parameter ="),
    "exponential blow-up": (model_text('parameter = "exp(exp(exp(100)))"\n'), "R1", "parameter ="),
    "deeply nested TOML arrays": ("x = " + "[" * 100_000 + "]" * 100_000 + "\n", None, None),
    "invalid element name": (model_text().replace('name = "R1"', 'name = "R1; rm"'), None, "R1; rm"),
    "duplicate element": (model_text() + '\n[[element]]\nname = "R1"\ntype = "C"\n', "R1", None),
}


@pytest.mark.parametrize("case", list(MALFORMED))
def test_malformed_file_is_a_model_file_error_naming_file_element_and_line(tmp_path, case):
    text, element, fragment = MALFORMED[case]
    path = write(tmp_path, text)
    message = rejected(path)
    assert str(path) in message, message
    if element is not None:
        assert f"'{element}'" in message, message
    if fragment is not None:
        assert f"line {line_of(text, fragment)}" in message, message
    assert len(message) < 2000, "the message must stay readable (no 100k echo)"


def test_every_problem_of_a_file_is_listed_in_one_error(tmp_path):
    text = model_text('paramter = "r"\n', extra_u='value = "__x__"\n')
    message = rejected(write(tmp_path, text))
    assert "2 problems" in message and "'R1'" in message and "'u'" in message


def test_file_that_is_not_utf8(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(model_text().replace("hostile", "h\xe9").encode("latin-1"))
    message = rejected(path)
    assert str(path) in message and "UTF-8" in message


def test_file_that_is_a_binary_blob(tmp_path):
    path = tmp_path / "blob.toml"
    path.write_bytes(bytes(range(256)) * 4)
    assert str(path) in rejected(path)


# ------------------------------------------------------------------ nothing is executed


def smuggled_texts(marker):
    """Model texts that would create *marker* if any expression were evaluated."""
    m = str(marker)
    tricks = [
        f"__import__('os').system('touch {m}')",
        f"open('{m}', 'w')",
        f"f'{{open(\"{m}\", \"w\")}}'",
        f"(x := open('{m}', 'w'))",
        f"[open('{m}', 'w') for _ in (1,)]",
        f"sum(open('{m}', 'w') for _ in (1,))",
        f"{{open('{m}', 'w'): 1}}",
        f"exec(\"open('{m}', 'w')\")",
        f"eval(\"open('{m}', 'w')\")",
        f"exec(compile(\"open('{m}', 'w')\", 'x', 'exec'))",
        f"getattr(__builtins__, 'open')('{m}', 'w')",
        "().__class__.__base__.__subclasses__()",
        f"(lambda: open('{m}', 'w'))()",
        f"open('{m}', 'w') if 1 else 0",
        f"1 and open('{m}', 'w')",
        f"sympify.__globals__['__builtins__']['open']('{m}', 'w')",
        f"sympify(\"open('{m}', 'w')\")",
    ]
    texts = {}
    for k, trick in enumerate(tricks):
        literal = f"'''{trick}'''"
        texts[f"value {k}"] = model_text(extra_u=f"value = {literal}\n")
        texts[f"law {k}"] = model_text(f"law = '''e = {trick}'''\n")
        texts[f"parameter {k}"] = model_text(f"parameter = {literal}\n")
    texts["declared parameter"] = model_text().replace("r = 1.0", f"r = '''__import__('os').system('touch {m}')'''")
    texts["rate"] = model_text(extra_u="").replace(
        'name = "R1"\ntype = "R"\n', f"name = \"R1\"\ntype = \"C\"\nstate = \"x\"\nrate = '''open('{m}', 'w')'''\n")
    texts["rates table"] = (
        'name = "gas"\n[[element]]\nname = "Q"\ntype = "Sf"\n\n[[element]]\nname = "ch"\n'
        'type = "CField"\nports = ["a"]\nstates = ["P"]\n'
        f"[element.rates]\nP = '''__import__('os').system('touch {m}')'''\n"
        '[element.outputs]\na = "P"\n\n[[bond]]\nfrom = "Q"\nto = "ch"\nto_port = "a"\n'
    )
    texts["function name"] = f"functions = ['''__import__('os').system('touch {m}')''']\n" + model_text()
    texts["element name"] = model_text().replace('name = "R1"', f"name = '''__import__('os').system('touch {m}')'''")
    return texts


@pytest.fixture
def marker(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path / "MARKER"


@pytest.mark.parametrize("case", list(smuggled_texts("MARKER")))
def test_code_in_a_model_file_is_never_executed(tmp_path, marker, case):
    for target in (marker, Path("MARKER")):  # absolute, and relative to the working directory
        text = smuggled_texts(target)[case]
        path = write(tmp_path, text)
        message = rejected(path)
        assert str(path) in message
        assert not marker.exists(), f"{case}: the file's text was executed"


@pytest.mark.parametrize("case", ["description", "model name", "declared open"])
def test_inert_text_is_accepted_and_not_executed(tmp_path, marker, case):
    code = f"__import__('os').system('touch {marker}')"
    if case == "description":
        text = f"description = '''{code}'''\n" + model_text()
    elif case == "model name":
        text = model_text().replace('name = "hostile"', f"name = '''{code}'''")
    else:  # a declared function named like a builtin is only a symbol
        text = "functions = ['open', 'system']\n" + model_text(extra_u='value = "open(system(t))"\n')
    bg = load(write(tmp_path, text))
    bondgraph.state_equations(bg)
    text_out = bondgraph.io.dumps(bg)
    loads(text_out)
    assert not marker.exists()


def test_command_line_expressions_are_never_executed(tmp_path, marker, capsys):
    msd = str(EXAMPLES / "mass_spring_damper.toml")
    code = f"__import__('os').system('touch {marker}')"
    argvs = [
        ["report", msd, "--inputs", "F", "--outputs", "K", "--output-expr", f"K={code}"],
        ["report", msd, "--inputs", "F", "--outputs", "K", "--output-expr", f"K=open('{marker}', 'w')"],
        ["codegen", msd, "--inputs", "F", "--outputs", "v", "-o", str(tmp_path / "m.py"),
         "--with-output", f"v:K={code}"],
        ["codegen", msd, "--inputs", "F", "--outputs", "v", "-o", str(tmp_path / "m.py"),
         "--parameter", f"m={code}"],
    ]
    for argv in argvs:
        status = inversion_cli.main(argv)
        _, err = capsys.readouterr()
        assert_one_line_error(status, err)
        assert not marker.exists(), argv


# ------------------------------------------------------------------ command lines


def assert_one_line_error(status, err, *fragments):
    assert status == 2, err
    assert err.startswith("error:"), err
    assert err.endswith("\n") and err.count("\n") == 1, f"not one line: {err!r}"
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, err


@pytest.fixture
def files(tmp_path):
    bad = write(tmp_path, "[[element]\nname = 'x'\n", "bad.toml")
    invalid = write(tmp_path, model_text(tail='[[bond]]\nfrom = "u"\nto = "ghost"\n'), "invalid.toml")
    conflict = write(tmp_path, (
        "[[element]]\nname = 'u1'\ntype = 'Se'\n[[element]]\nname = 'u2'\ntype = 'Se'\n"
        "[[element]]\nname = 'J'\ntype = '0'\n[[bond]]\nfrom = 'u1'\nto = 'J'\n"
        "[[bond]]\nfrom = 'u2'\nto = 'J'\n"), "conflict.toml")
    return {"bad": str(bad), "invalid": str(invalid), "conflict": str(conflict),
            "missing": str(tmp_path / "missing.toml"), "directory": str(tmp_path),
            "good": str(EXAMPLES / "rc_ladder.toml"), "out": str(tmp_path / "out.dot"),
            "msd": str(EXAMPLES / "mass_spring_damper.toml"),
            "not_invertible": str(EXAMPLES / "not_invertible.toml"), "tmp": tmp_path}


def expand(argv, files):
    return [files[a[1:]] if a.startswith("@") else a for a in argv]


BONDGRAPH_ERRORS = {
    "check bad file": ["check", "@bad"],
    "check missing file": ["check", "@missing"],
    "check a directory": ["check", "@directory"],
    "check invalid model": ["check", "@invalid"],
    "equations bad file": ["equations", "@bad"],
    "equations missing file": ["equations", "@missing"],
    "equations of a conflict": ["equations", "@conflict"],
    "equations invalid model": ["equations", "@invalid", "--json"],
    "draw bad file": ["draw", "@bad", "-o", "@out"],
    "draw missing file": ["draw", "@missing", "-o", "@out"],
    "draw unknown suffix": ["draw", "@good", "-o", "x.bmp"],
    "draw into a missing directory": ["draw", "@good", "-o", "/nonexistent-dir/x.dot"],
}


@pytest.mark.parametrize("case", list(BONDGRAPH_ERRORS))
def test_bondgraph_command_errors_are_one_line(capsys, files, case):
    status = bondgraph_cli.main(expand(BONDGRAPH_ERRORS[case], files))
    _, err = capsys.readouterr()
    assert_one_line_error(status, err)


BONDGRAPH_USAGE_ERRORS = {
    "unknown option": ["check", "@good", "--frobnicate"],
    "bad --rankdir value": ["draw", "@good", "-o", "@out", "--rankdir", "XX"],
    "bad --format value": ["draw", "@good", "-o", "@out", "--format", "bmp"],
    "missing -o": ["draw", "@good"],
    "exclusive options": ["equations", "@good", "--latex", "--json"],
    "unknown command": ["simulate", "@good"],
}


@pytest.mark.parametrize("case", list(BONDGRAPH_USAGE_ERRORS))
def test_bondgraph_usage_errors_are_one_line(capsys, files, case):
    status = bondgraph_cli.main(expand(BONDGRAPH_USAGE_ERRORS[case], files))
    _, err = capsys.readouterr()
    assert_one_line_error(status, err)


INVERSION_ERRORS = {
    "report bad file": ["report", "@bad", "--inputs", "u", "--outputs", "y"],
    "report missing file": ["report", "@missing", "--inputs", "u", "--outputs", "y"],
    "report invalid model": ["report", "@invalid", "--inputs", "u", "--outputs", "y"],
    "report unknown input": ["report", "@msd", "--inputs", "nope", "--outputs", "v"],
    "report unknown output": ["report", "@msd", "--inputs", "F", "--outputs", "nah"],
    "report empty name": ["report", "@msd", "--inputs", "F,,F", "--outputs", "v"],
    "report bad --output-expr": ["report", "@msd", "--inputs", "F", "--outputs", "K", "--output-expr", "K"],
    "report unknown option": ["report", "@msd", "--inputs", "F", "--outputs", "v", "--frobnicate"],
    "report missing --inputs": ["report", "@msd", "--outputs", "v"],
    "codegen bad file": ["codegen", "@bad", "--inputs", "u", "--outputs", "y", "-o", "-"],
    "codegen missing file": ["codegen", "@missing", "--inputs", "u", "--outputs", "y", "-o", "-"],
    "codegen unknown input": ["codegen", "@msd", "--inputs", "nope", "--outputs", "v", "-o", "-"],
    "codegen unknown output": ["codegen", "@msd", "--inputs", "F", "--outputs", "nah", "-o", "-"],
    "codegen bad --parameter": ["codegen", "@msd", "--inputs", "F", "--outputs", "v", "-o", "-",
                                "--parameter", "m=heavy"],
    "codegen unknown --parameter": ["codegen", "@msd", "--inputs", "F", "--outputs", "v", "-o", "-",
                                    "--parameter", "mass=1"],
    "codegen bad --with-output": ["codegen", "@msd", "--inputs", "F", "--outputs", "v", "-o", "-",
                                  "--with-output", "v=K"],
    "codegen not invertible": ["codegen", "@not_invertible", "--inputs", "F1,F2", "--outputs", "v,w",
                               "-o", "-"],
    "codegen into a missing directory": ["codegen", "@msd", "--inputs", "F", "--outputs", "v",
                                         "-o", "/nonexistent-dir/m.py"],
    "unknown command": ["simulate", "@msd"],
}


@pytest.mark.parametrize("case", list(INVERSION_ERRORS))
def test_inversion_command_errors_are_one_line(capsys, files, case):
    status = inversion_cli.main(expand(INVERSION_ERRORS[case], files))
    out, err = capsys.readouterr()
    assert_one_line_error(status, err)
    assert out == ""


def test_report_of_a_request_that_is_not_invertible_is_not_an_error(capsys, files):
    status = inversion_cli.main(["report", files["not_invertible"], "--inputs", "F1,F2",
                                 "--outputs", "v,w", "--json"])
    out, err = capsys.readouterr()
    assert status == 0 and err == ""
    report = json.loads(out)
    assert report["invertible"] is False and report["reason"]


def test_case_study_error_is_one_line(capsys, files):
    blocker = files["tmp"] / "not_a_directory"
    blocker.write_text("x")
    status = case_cli.main(["--quick", "--out", str(blocker)])
    _, err = capsys.readouterr()
    assert_one_line_error(status, err, str(blocker))


CASE_USAGE_ERRORS = {
    "unknown option": ["--frobnicate"],
    "missing --json value": ["--json"],
    "positional argument": ["extra"],
}


@pytest.mark.parametrize("case", list(CASE_USAGE_ERRORS))
def test_case_study_usage_errors_are_one_line(capsys, case):
    status = case_cli.main(CASE_USAGE_ERRORS[case])
    _, err = capsys.readouterr()
    assert_one_line_error(status, err)


def _subcommands(parser):
    actions = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(actions[0].choices) if actions else {}


def _help_cases():
    cases = []
    for label, module in (("bondgraph", bondgraph_cli), ("inversion", inversion_cli),
                          ("pneumatic_case", case_cli)):
        parser = module.build_parser()
        cases.append((label, module, [], parser))
        for name, sub in _subcommands(parser).items():
            cases.append((label, module, [name], sub))
    return cases


@pytest.mark.parametrize("label, module, command, parser", _help_cases(),
                         ids=[" ".join([c[0], *c[2]]) for c in _help_cases()])
def test_help_mentions_every_option_the_parser_defines(capsys, label, module, command, parser):
    status = module.main([*command, "--help"])
    out, err = capsys.readouterr()
    assert status == 0 and err == ""
    for action in parser._actions:
        for option in action.option_strings:
            assert option in out, f"{option} missing from '{label} {' '.join(command)} --help'"
        if not action.option_strings and not isinstance(action, argparse._SubParsersAction):
            assert (action.metavar or action.dest) in out
    for name in _subcommands(parser):
        assert name in out


def _env():
    return dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))


@pytest.mark.parametrize("argv", [
    ["-m", "bondgraph", "check", "@missing"],
    ["-m", "bondgraph", "equations", "@bad"],
    ["-m", "inversion", "report", "@msd", "--inputs", "F", "--outputs", "nah"],
    ["-m", "pneumatic_case", "--quick", "--out", "@good"],
], ids=["bondgraph check", "bondgraph equations", "inversion report", "pneumatic_case"])
def test_a_real_process_reports_one_line_and_status_2(files, argv):
    done = subprocess.run([sys.executable, *expand(argv, files)], capture_output=True, text=True,
                          env=_env(), timeout=300, cwd=files["tmp"], check=False)
    assert done.returncode == 2, done.stderr
    assert_one_line_error(done.returncode, done.stderr)
    assert done.stdout == ""


# ------------------------------------------------------------------ atomic writes

OLD = "old content that must survive\n"


def boom(*args, **kwargs):
    raise OSError(28, "No space left on device")


def leftovers(folder, keep):
    return sorted(p.name for p in folder.iterdir() if p.name not in keep)


def test_save_never_leaves_a_half_written_file(tmp_path, monkeypatch):
    target = tmp_path / "model.toml"
    target.write_text(OLD)
    bg = load(EXAMPLES / "rc_ladder.toml")

    def half(handle, data):
        handle.write(data[: len(data) // 2])
        raise OSError(28, "No space left on device")

    import bondgraph.writing

    monkeypatch.setattr(bondgraph.writing, "_write", half)
    with pytest.raises(OSError):
        save(bg, target)
    assert target.read_text() == OLD
    monkeypatch.undo()
    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        save(bg, target)
    assert target.read_text() == OLD
    assert leftovers(tmp_path, {"model.toml"}) == []


def test_write_module_never_leaves_a_half_written_file(tmp_path, monkeypatch):
    from inversion.codegen import write_module

    target = tmp_path / "inverse.py"
    target.write_text(OLD)
    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        write_module(target, "x = 1\n" * 10_000)
    assert target.read_text() == OLD
    assert leftovers(tmp_path, {"inverse.py"}) == []


def test_codegen_command_keeps_the_old_module_on_failure(tmp_path, monkeypatch, capsys):
    target = tmp_path / "inverse.py"
    target.write_text(OLD)
    monkeypatch.setattr(os, "replace", boom)
    status = inversion_cli.main(["codegen", str(EXAMPLES / "mass_spring_damper.toml"), "--inputs", "F",
                                 "--outputs", "v", "-o", str(target)])
    _, err = capsys.readouterr()
    assert_one_line_error(status, err, str(target))
    assert target.read_text() == OLD
    assert leftovers(tmp_path, {"inverse.py"}) == []


def test_draw_command_keeps_the_old_drawing_on_failure(tmp_path, monkeypatch, capsys):
    target = tmp_path / "drawing.dot"
    target.write_text(OLD)
    monkeypatch.setattr(os, "replace", boom)
    status = bondgraph_cli.main(["draw", str(EXAMPLES / "rc_ladder.toml"), "-o", str(target)])
    _, err = capsys.readouterr()
    assert_one_line_error(status, err)
    assert target.read_text() == OLD
    assert leftovers(tmp_path, {"drawing.dot"}) == []


def test_draw_command_replaces_the_drawing_when_it_succeeds(tmp_path, capsys):
    target = tmp_path / "drawing.dot"
    target.write_text(OLD)
    assert bondgraph_cli.main(["draw", str(EXAMPLES / "rc_ladder.toml"), "-o", str(target)]) == 0
    assert target.read_text().startswith("digraph")
    assert leftovers(tmp_path, {"drawing.dot"}) == []


@pytest.mark.parametrize("failure", ["replace", "mid-write"])
def test_case_study_json_is_written_atomically(tmp_path, monkeypatch, failure):
    target = tmp_path / "metrics.json"
    target.write_text(OLD)
    if failure == "replace":
        monkeypatch.setattr(os, "replace", boom)
        data, error = {"fig7": {"x": 1.0}}, OSError
    else:  # json.dump fails half-way through (allow_nan=False on a NaN near the end)
        data, error = {"a": list(range(10_000)), "z": float("nan")}, ValueError
    with pytest.raises(error):
        case_cli._write_json_atomic(target, data)
    assert target.read_text() == OLD
    assert leftovers(tmp_path, {"metrics.json"}) == []
