"""Hostile input to the reader, the parser and the API (issue 9, reading side).

Each class of the issue is tried with several inputs, not only its example:

* expression bombs (huge exponents, nested powers, multinomial blow-ups)
  are refused by the parser, and :func:`check_expression_size` gives law
  inversion a budget; the estimates it uses are checked against real
  expansions;
* a model path that is not a regular file (FIFO, directory, device,
  socket, a link to one) is refused without blocking;
* the structure of a file is bounded before tomllib sees it (lines, tokens,
  dotted key parts, nesting, tables, elements, bonds, digits), each
  refusal one ModelFileError naming the file and the line;
* huge integers and non-finite values are one clear error naming the
  parameter;
* bad API arguments raise the project's errors naming the argument;
* no command writes an output onto one of its inputs, and outputs are
  checked before the work;
* non-ASCII names and expression text are refused; messages quote at most
  a few hundred characters of the text at fault;
* hand-fixed effort and flow strokes (``flow_to``) survive save and load.

No test depends on the clock: work is bounded by sizes, and "tomllib never
saw the text" is checked by replacing tomllib's entry point.
"""

import os
import random
import socket
import sys
import tempfile
import threading
from pathlib import Path

import pytest
import sympy

import bondgraph.io as bio
from bondgraph import BondGraph, C, CField, OneJunction, R, Se, SeSf, Sf, load
from bondgraph import cli as bondgraph_cli
from bondgraph.exceptions import BondGraphError, ExpressionError, LawInversionError, ModelError, ModelFileError
from bondgraph.expressions import (
    MAX_DEGREE,
    MAX_EXPANDED_TERMS,
    MAX_EXPONENT,
    MAX_QUOTED,
    _expansion,
    check_expression_size,
    parse_equation,
    parse_expression,
    quote,
)
from bondgraph.files import OutputPathError, check_output_path, read_regular_file
from bondgraph.graph import Bond
from bondgraph.io import dumps, loads, save
from inversion import cli as inversion_cli
from pneumatic_case import cli as case_cli

from .test_hostile_input import line_of, model_text

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"

#: hand-fixed flow strokes (Bond.flow_to) are being added to the core
needs_flow_to = pytest.mark.skipif("flow_to" not in Bond.__slots__,
                                   reason="Bond has no independent flow stroke yet")




def refused(text, source="m.toml"):
    with pytest.raises(ModelFileError) as info:
        loads(text, source=source)
    message = str(info.value)
    assert message.startswith(source), message
    assert "\n" not in message and len(message) < 3000, message
    return message


@pytest.fixture
def no_tomllib(monkeypatch):
    """Fail if tomllib is asked to read: the scan must refuse the text first."""

    def must_not_run(text):
        raise AssertionError("tomllib saw a text the scan should have refused")

    monkeypatch.setattr(bio.tomllib, "loads", must_not_run)


# ------------------------------------------------------------------ 1. expression bombs

NESTED_SQUARES = "(f+1)"
for _ in range(20):
    NESTED_SQUARES = f"({NESTED_SQUARES}**2 + 1)"

LAW_BOMBS = {
    "exponent 10**9": "e = (f+1)**(10**9)",
    "exponent 100000": "e = (f+1)**100000",
    "negative exponent": "e = (f+1)**(-100000)",
    "float exponent": "e = r*f**1e9",
    "exponent fraction": "e = f**(1000001/1000000)",
    "twenty nested squares": f"e = {NESTED_SQUARES}",
    "pure nested powers": "e = (((((((f+1)**9)**9)**9)**9)**9)**9)",
    "product of powers": "e = " + "*".join(["(f+1)**90"] * 20),
    "multinomial": "e = (f + r + 1 + f*r + f**2 + r**2)**40",
    "inside a function": "e = sin((f+1)**100000)",
    "exponent through a sum": "e = (f+1)**(10**9 + pi)",
}


@pytest.mark.parametrize("case", list(LAW_BOMBS))
def test_expression_bombs_in_a_law_are_refused_naming_the_element(case):
    text = model_text(f"law = '{LAW_BOMBS[case]}'\n")
    message = refused(text)
    assert "element 'R1'" in message and "law" in message, message
    assert f"line {line_of(text, 'law =')}" in message, message
    assert any(word in message for word in ("exponent", "degree", "terms")), message


@pytest.mark.parametrize("text", ["(x+1)**(10**9)", f"x*{NESTED_SQUARES.replace('f', 'x')}",
                                  "exp((x+y)**1000)", "(x + y + z + 1)**100 * (x - y)**100"])
def test_expression_bombs_are_refused_by_the_python_api_too(text):
    with pytest.raises(ExpressionError):
        parse_expression(text, names=["x", "y", "z"])
    with pytest.raises(ExpressionError):
        R("R1", law=f"e = {text.replace('x', 'f')}")


@pytest.mark.parametrize("text", ["e = r*f**2", "e = r*f*abs(f)", "e = (f+1)**100", "e = f**(1/3)",
                                  "e = f**1.5", "e = r*(f + 1)**7 - (f - 1)**7", "e = f**(-2)",
                                  "e = ((f+1)**2 + 1)**2", "e = f**r"])
def test_ordinary_laws_are_accepted(text):
    lhs, rhs = parse_equation(text, lhs={"e"}, names=["f", "r"])
    assert lhs == "e" and rhs.has(sympy.Symbol("f"))


def _random_polynomial(rng, symbols, depth):
    if depth == 0 or rng.random() < 0.25:
        return rng.choice(symbols + [sympy.Integer(rng.randint(1, 3))])
    kind = rng.choice(["add", "mul", "pow"])
    if kind == "pow":
        return _random_polynomial(rng, symbols, depth - 1) ** rng.randint(2, 3)
    parts = [_random_polynomial(rng, symbols, depth - 1) for _ in range(rng.randint(2, 3))]
    return sympy.Add(*parts) if kind == "add" else sympy.Mul(*parts)


def test_expansion_estimates_bound_the_real_expansion():
    """Independent route: expand for real and compare with the estimates."""
    rng = random.Random(9)
    symbols = list(sympy.symbols("a b c"))
    checked = 0
    for _ in range(150):
        expr = _random_polynomial(rng, symbols, 3)
        degree, terms = _expansion(expr)
        if terms > 3000:
            continue  # keep the real expansion cheap
        expanded = sympy.expand(expr)
        real_terms = len(sympy.Add.make_args(expanded))
        real_degree = sympy.Poly(expanded, *symbols).total_degree() if expanded.free_symbols else 0
        assert real_terms <= terms, (expr, real_terms, terms)
        assert real_degree <= degree, (expr, real_degree, degree)
        checked += 1
    assert checked > 100


def test_check_expression_size_raises_the_error_class_asked_for():
    e, f, r = sympy.symbols("e f r")
    for bomb in [(f + 1) ** (10**9), f ** sympy.Float(1.852), (e + f + r + 1 + f * r) ** 60,
                 sympy.Add(*sympy.symbols("x0:2500"))]:
        with pytest.raises(LawInversionError, match="element 'R1' law"):
            check_expression_size(e - bomb, "element 'R1' law", error=LawInversionError)
        with pytest.raises(ExpressionError):
            check_expression_size(e - bomb, "element 'R1' law")
    for fine in [e - r * f**2, e - f ** sympy.Float(1.4), e - (f + 1) ** 5, sympy.Eq(e, f * sympy.sin(f))]:
        assert check_expression_size(fine, "element 'R1' law") is None
    with pytest.raises(ExpressionError, match="more than 10 operations"):
        check_expression_size(e - (f + 1) ** 5 * r + sympy.sin(f) * e, "x", max_ops=10)
    with pytest.raises(ExpressionError, match="expected a sympy expression"):
        check_expression_size("e - f", "x")


def test_the_limits_are_the_documented_constants():
    security = (REPO / "docs" / "security.md").read_text(encoding="utf-8")
    for value in (MAX_EXPONENT, MAX_DEGREE, MAX_EXPANDED_TERMS, bio.MAX_FILE_SIZE, bio.MAX_LINES,
                  bio.MAX_TOKENS, bio.MAX_KEY_PARTS, bio.MAX_NESTING, bio.MAX_TABLES,
                  bio.MAX_ELEMENTS, bio.MAX_BONDS, bio.MAX_NUMBER_DIGITS):
        assert f"{value:,}" in security, value


# ------------------------------------------------------------------ 2. what a path may be


def _load_in_thread(path):
    """load(path) in a thread; if it blocks, unblock it and fail."""
    outcome = {}

    def run():
        try:
            load(path)
            outcome["result"] = "loaded"
        except BaseException as exc:  # noqa: BLE001 - reported to the test
            outcome["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(60)
    if thread.is_alive():  # blocked in open() or read(): give it a writer, then fail
        with open(path, "wb"):
            pass
        thread.join(10)
        pytest.fail(f"load({path}) blocked")
    return outcome


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
@pytest.mark.parametrize("how", ["fifo", "link to a fifo"])
def test_a_fifo_is_refused_without_blocking(tmp_path, how):
    fifo = tmp_path / "model.toml"
    os.mkfifo(fifo)
    path = fifo
    if how == "link to a fifo":
        path = tmp_path / "link.toml"
        path.symlink_to(fifo)
    outcome = _load_in_thread(path)
    error = outcome.get("error")
    assert isinstance(error, ModelFileError), outcome
    assert "FIFO" in str(error) and str(path) in str(error)


def test_a_directory_a_device_and_a_socket_are_refused(tmp_path):
    paths = {"directory": tmp_path}
    if os.path.exists("/dev/null"):
        paths["character device"] = Path("/dev/null")
    short = tempfile.mkdtemp(prefix="h")  # socket paths are limited to about 100 bytes
    if hasattr(socket, "AF_UNIX"):
        server = socket.socket(socket.AF_UNIX)
        server.bind(os.path.join(short, "s.toml"))
        paths["socket"] = Path(short) / "s.toml"
    try:
        for what, path in paths.items():
            with pytest.raises(ModelFileError, match=what) as info:
                load(path)
            assert str(path) in str(info.value)
    finally:
        if "socket" in paths:
            server.close()
            os.unlink(paths["socket"])
        os.rmdir(short)


def test_read_regular_file_reads_at_most_the_size_asked(tmp_path):
    path = tmp_path / "big.toml"
    path.write_bytes(b"x" * 1000)
    assert read_regular_file(path, max_size=10) == b"x" * 10
    with pytest.raises(FileNotFoundError):
        read_regular_file(tmp_path / "missing", max_size=10)


# ------------------------------------------------------------------ 2. structure limits

STRUCTURE_BOMBS = {
    # id: (text, fragment of the message)
    "dotted key, 300000 parts": ("a" + ".a" * 300_000 + " = 1\n", "dotted key"),
    "dotted key with spaces": ("a" + " . a" * 100_000 + " = 1\n", "dotted key"),
    "quoted dotted key": ("'a'" + ".'a'" * 100_000 + " = 1\n", "dotted key"),
    "dotted header": ("[a" + ".a" * 100_000 + "]\n", "dotted key"),
    "dotted array header": ("[[a" + ".a" * 100_000 + "]]\n", "dotted key"),
    "dotted key in an inline table": ("x = {a" + ".a" * 100_000 + " = 1}\n", "dotted key"),
    "dotted key after a header": (model_text() + "[element.rates]\n" + "a" + ".a" * 50_000 + " = 1\n",
                                  "dotted key"),
    "nested arrays": ("x = " + "[" * 100_000 + "]" * 100_000 + "\n", "nested"),
    "nested inline tables": ("x = " + "{a = " * 50_000 + "1" + "}" * 50_000 + "\n", "nested"),
    "nested in a multi-line array": ("x = [\n" + "[\n" * 1000 + "]\n" * 1001, "nested"),
    "lines": ("\n" * (bio.MAX_LINES + 1), "lines"),
    "tokens": ("x = [" + "1," * (bio.MAX_TOKENS // 2 + 10) + "]\n", "tokens"),
    "unterminated escapes": ('x = "' + "\\\"" * 300_000 + "\n", "unterminated string"),
}


@pytest.mark.parametrize("case", list(STRUCTURE_BOMBS))
def test_structure_bombs_are_refused_before_tomllib(no_tomllib, case):
    text, fragment = STRUCTURE_BOMBS[case]
    message = refused(text)
    assert fragment in message, message
    assert "line " in message or "lines" in message, message


@pytest.mark.parametrize("text", [
    "[" + " " * 20_000 + "\n",
    ("[" + " " * 20_000 + "\n") * 20,
    "[" + " " * 20_000 + "a\n",
    "[[" + " " * 20_000 + "\n",
    "a" + " " * 20_000 + "\n",
    "x = " + "'" * 20_001 + "\n",
    "x = [" + " " * 20_000 + "\n",
    '"' + "\\" * 20_000 + "\n",
    "[a." + ". " * 10_000 + "\n",
])
def test_lines_that_made_the_old_scanner_backtrack_are_a_syntax_error(text):
    assert "syntax error" in refused(text) or "dotted key" in refused(text)


@pytest.mark.parametrize("limit, make, fragment", [
    ("MAX_TABLES", lambda n: "[t%d]\n", "tables"),
    ("MAX_ELEMENTS", lambda n: "[[element]]\n", "[[element]] tables"),
    ("MAX_BONDS", lambda n: "[[bond]]\n", "[[bond]] tables"),
    ("MAX_LINES", lambda n: "\n", "lines"),
])
def test_table_and_line_limits_hold_exactly_at_the_limit(monkeypatch, limit, make, fragment):
    import bondgraph.file_limits

    monkeypatch.setattr(bondgraph.file_limits, limit, 5)
    pieces = [make(k).replace("%d", str(k)) for k in range(6)]
    refused_message = refused("".join(pieces))
    assert fragment in refused_message and "5" in refused_message
    try:  # at the limit the scan lets the text through
        loads("".join(pieces[:4]), source="m.toml")
    except ModelFileError as error:
        assert fragment not in str(error)


def test_key_parts_and_nesting_limits_hold_exactly_at_the_limit(no_tomllib):
    parts = ".".join(["a"] * bio.MAX_KEY_PARTS)
    nested = "[" * bio.MAX_NESTING + "]" * bio.MAX_NESTING
    with pytest.raises(AssertionError, match="tomllib saw"):
        loads(f"{parts} = 1\nx = {nested}\n")
    refused(f"{parts}.a = 1\n")
    refused(f"x = [{nested}]\n")


def test_a_large_valid_model_is_within_every_limit():
    """The limits leave room for the benchmark's thousand-cell ladder (scaled from 100 cells)."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        from ladder import ladder_toml
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    text = ladder_toml(100)
    bg = loads(text, source="ladder.toml")
    assert len(bg.elements) == 5 * 100 + 2 and len(bg.bonds) == 5 * 100 + 1
    tokens = sum(1 for _ in bio._LineMap._TOKEN.finditer(text))
    scale = 1000 / 100 * 2  # a thousand cells, with room to spare
    assert len(text.encode()) * scale <= bio.MAX_FILE_SIZE
    assert text.count("\n") * scale <= bio.MAX_LINES
    assert tokens * scale <= bio.MAX_TOKENS
    assert text.count("[[") * scale <= bio.MAX_TABLES
    assert len(bg.elements) * scale <= bio.MAX_ELEMENTS and len(bg.bonds) * scale <= bio.MAX_BONDS


def test_the_scan_still_finds_the_lines_of_keys_after_strings_and_arrays():
    text = model_text('law = """e = r*f"""\n', extra_u='inputs = [\n  "u",\n]\n') + '# comment "\n'
    text = text.replace('type = "R"', "type = 'R' # the ''' is not a string here")
    scan = bio._LineMap(text, "m.toml")
    assert scan.table("element", 1, "law") == line_of(text, "law =")
    assert scan.table("element", 0, "inputs") == line_of(text, "inputs =")
    assert scan.table("bond", 0) == line_of(text, "[[bond]]")
    assert loads(text).element("R1").law[0] == "e"


# ------------------------------------------------------------------ 3. numbers

BIG = {"400 digits": "9" * 400, "4300 digits": "9" * 4300, "5000 digits": "9" * 5000,
       "negative": "-" + "9" * 500, "underscores": "1_" * 300 + "1", "float": "1" * 500 + ".5",
       "exponent": "1e" + "9" * 400, "fraction digits": "0." + "0" * 400 + "1"}


@pytest.mark.parametrize("case", list(BIG))
def test_huge_numbers_in_parameters_name_the_parameter_and_line(no_tomllib, case):
    text = model_text(parameters=f"r = 1.0\nk = {BIG[case]}\n")
    message = refused(text)
    assert "parameter 'k'" in message and f"line {line_of(text, 'k = ')}" in message, message
    assert "digits" in message and len(message) < 400


@pytest.mark.parametrize("key", ["parameter", "law", "value"])
def test_huge_numbers_in_element_keys_name_the_element_and_line(key):
    value = {"parameter": "9" * 5000, "law": "'e = " + "9" * 5000 + "*f'",
             "value": "'" + "9" * 4400 + "'"}[key]
    if key == "value":
        text, who = model_text(extra_u=f"{key} = {value}\n"), "element 'u'"
    else:
        text, who = model_text(f"{key} = {value}\n"), "element 'R1'"
    message = refused(text)
    assert who in message and "digits" in message, message
    assert f"line {line_of(text, key + ' =')}" in message, message
    assert "set_int_max_str_digits" not in message and len(message) < 400, message


@pytest.mark.parametrize("value", ['"' + "9" * 5000 + '"', '"' + "9" * 400 + '"', '"exp(1000)"',
                                   '"2.0**2000"', '"10**400/10**399"', "inf", "-inf", '"1/0"'])
def test_bad_parameter_values_are_one_clear_error(value):
    text = model_text(parameters=f"r = {value}\n")
    message = refused(text)
    assert "parameter 'r'" in message and f"line {line_of(text, 'r = ')}" in message, message
    assert "Traceback" not in message and "set_int_max_str_digits" not in message


def test_nan_in_a_file_means_no_default_value():
    """The documented spelling of 'declared without a default' (dumps writes it)."""
    bg = loads(model_text(parameters="r = nan\n"))
    assert bg.parameters["r"] is None
    assert loads(dumps(bg)).parameters["r"] is None


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf"), 10**400, 10**5000,
                                   True, False, "1.0", b"1"],
                         ids=["nan", "inf", "-inf", "10**400", "10**5000", "True", "False", "str", "bytes"])
def test_add_parameter_refuses_non_finite_and_non_numbers(value):
    with pytest.raises(ModelError, match="parameter 'k': value must be"):
        BondGraph().add_parameter("k", value)
    with pytest.raises(ModelError, match="parameter 'k'"):
        BondGraph(parameters={"k": value})


# ------------------------------------------------------------------ 4. API arguments


def two_elements():
    bg = BondGraph()
    bg.add(Se("u"), R("R1"))
    return bg


@pytest.mark.parametrize("kwargs, argument", [
    ({"name": ["b"]}, "name"), ({"name": 3}, "name"), ({"effort_to": ["R1"]}, "effort_to"),
    pytest.param({"flow_to": {"R1"}}, "flow_to", marks=needs_flow_to),
    ({"tail_port": [1]}, "tail_port"), ({"head_port": 1.5}, "head_port"),
])
def test_connect_refuses_arguments_that_are_not_names(kwargs, argument):
    with pytest.raises(ModelError, match=f"connect\\(\\): {argument} must be a name"):
        two_elements().connect("u", "R1", **kwargs)


@pytest.mark.parametrize("tail, head", [(["u"], "R1"), ("u", {"R1": 1}), (None, "R1")])
def test_connect_refuses_ends_that_are_not_names(tail, head):
    with pytest.raises(ModelError, match="must be a name"):
        two_elements().connect(tail, head)


def test_add_with_nothing_is_an_error():
    with pytest.raises(ModelError, match="at least one element"):
        BondGraph().add()


@pytest.mark.parametrize("make", [
    lambda: Se("u", inputs="u"), lambda: Sf("Q", value="k*q", inputs="q"),
    lambda: Se("u", value="a*b", inputs="a,b"), lambda: SeSf("y", inputs="yd"),
    lambda: CField("ch", ports="ab", states=["P"], rates={"P": "f_a"}, outputs={"a": "P"}),
    lambda: CField("ch", ports=["a"], states="P", rates={"P": "f_a"}, outputs={"a": "P"}),
    lambda: Se("u", inputs=3),
])
def test_list_arguments_refuse_a_string(make):
    with pytest.raises(ModelError, match="must be a list of names"):
        make()


@pytest.mark.parametrize("name", ["\uff52", "r\u0301", "\u0440", "R1\n", "R 1", "R1\x00"])
def test_names_must_be_ascii_identifiers(name):
    with pytest.raises(ModelError):
        R(name)
    with pytest.raises(ModelError):
        BondGraph().add_parameter(name, 1.0)
    with pytest.raises(ModelError):
        two_elements().connect("u", "R1", name=name)
    with pytest.raises(ModelError):
        Se("u", value="1", inputs=[name])


# ------------------------------------------------------------------ 5. outputs


@pytest.fixture
def model_copy(tmp_path):
    path = tmp_path / "msd.toml"
    path.write_text((EXAMPLES / "mass_spring_damper.toml").read_text(encoding="utf-8"), encoding="utf-8")
    return path


def _aliases(model, tmp_path):
    link = tmp_path / "link.toml"
    link.symlink_to(model)
    hard = tmp_path / "hard.toml"
    os.link(model, hard)
    return {"same path": str(model), "symbolic link": str(link), "hard link": str(hard),
            "relative path": os.path.relpath(model), "dotted path": str(model.parent / "." / model.name)}


def test_codegen_and_draw_never_write_onto_the_model(tmp_path, model_copy, capsys):
    before = model_copy.read_bytes()
    for how, target in _aliases(model_copy, tmp_path).items():
        for argv in (["codegen", str(model_copy), "--inputs", "F", "--outputs", "v", "-o", target],
                     ["codegen", str(model_copy), "--inputs", "F", "--outputs", "v", "--lang", "c",
                      "-o", target]):
            assert inversion_cli.main(argv) == 2, how
            err = capsys.readouterr().err
            assert err.startswith("error: -o") and err.count("\n") == 1, err
        assert bondgraph_cli.main(["draw", str(model_copy), "-o", target]) == 2, how
        err = capsys.readouterr().err
        assert "input file" in err and err.count("\n") == 1, err
        assert model_copy.read_bytes() == before, how


def test_codegen_to_another_file_still_works(tmp_path, model_copy, capsys):
    target = tmp_path / "inverse.py"
    assert inversion_cli.main(["codegen", str(model_copy), "--inputs", "F", "--outputs", "v",
                               "-o", str(target)]) == 0
    assert "def " in target.read_text(encoding="utf-8")


def test_check_output_path_refuses_what_cannot_be_written(tmp_path):
    (tmp_path / "file").write_text("x")
    cases = {
        "empty": ("", {}),
        "a directory": (str(tmp_path), {}),
        "missing directory": (str(tmp_path / "missing" / "x.py"), {}),
        "under a file": (str(tmp_path / "file" / "x.py"), {}),
        "file for a directory": (str(tmp_path / "file"), {"directory": True}),
        "input": (str(tmp_path / "file"), {"inputs": [tmp_path / "file"]}),
    }
    if os.path.exists("/dev/null"):
        cases["device"] = ("/dev/null", {})
    for what, (path, options) in cases.items():
        with pytest.raises(OutputPathError, match="--thing") as info:
            check_output_path(path, what="--thing", **options)
        assert isinstance(info.value, BondGraphError) and isinstance(info.value, ValueError), what
    check_output_path(tmp_path / "new.py", inputs=[tmp_path / "file", tmp_path / "absent"])
    check_output_path(tmp_path / "a" / "b", directory=True)
    check_output_path(tmp_path / "file")  # an existing regular file may be replaced


@pytest.mark.parametrize("argv, fragment", [
    (["--json", "{tmp}"], "--json"),
    (["--json", "{tmp}/missing/m.json"], "--json"),
    (["--out", "{tmp}/file"], "--out"),
    (["--out", "{tmp}/file/sub"], "--out"),
])
def test_case_study_checks_its_outputs_before_the_run(tmp_path, monkeypatch, capsys, argv, fragment):
    (tmp_path / "file").write_text("x")

    def no_run(*args, **kwargs):
        raise AssertionError("the case study started before its outputs were checked")

    import pneumatic_case.cylinder.inversion_study as study

    monkeypatch.setattr(study, "structural_reports", no_run)
    monkeypatch.setattr(study, "inverse_model", no_run)
    status = case_cli.main(["--quick", *[a.format(tmp=tmp_path) for a in argv]])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and err[-1].startswith("error: ") and fragment in err[-1], err
    assert ".tmp" not in err[-1]


# ------------------------------------------------------------------ 6. non-ASCII text, long quotes

FULLWIDTH = {
    "law": ("law = 'e = \uff52*f'\n", "element 'R1'"),
    "parameter": ("parameter = '\uff52'\n", "element 'R1'"),
    "combining accent": ("law = 'e = r\u0301*f'\n", "element 'R1'"),
    "cyrillic": ("law = 'e = \u0440*f'\n", "element 'R1'"),
    "mathematical italic": ("law = 'e = \U0001d45f*f'\n", "element 'R1'"),
    "non-breaking space": ("law = 'e = r\u00a0*f'\n", "element 'R1'"),
}


@pytest.mark.parametrize("case", list(FULLWIDTH))
def test_non_ascii_expression_text_is_refused(case):
    extra, who = FULLWIDTH[case]
    text = model_text(extra)
    message = refused(text)
    assert who in message and "non-ASCII" in message, message
    assert f"line {line_of(text, extra.split(chr(39))[0])}" in message, message


@pytest.mark.parametrize("text", [
    model_text().replace('name = "R1"', 'name = "\uff32\uff11"'),
    model_text(parameters="r = 1.0\n\uff4b = 2.0\n"),
    "functions = ['\u03c6']\n" + model_text(),
    model_text(extra_u="inputs = ['\uff55']\n"),
    model_text(tail='name = "b\u00e9"\n'),
])
def test_non_ascii_names_in_a_file_are_refused(text):
    refused(text)


def test_expressions_name_the_first_non_ascii_character():
    with pytest.raises(ExpressionError, match=r"U\+FF52.*column 5"):
        parse_expression("2 + \uff52", names=["r"])
    assert parse_expression("x + 1", names=["x"]) == sympy.Symbol("x") + 1


LONG = "x" * 100_000

LONG_ECHOES = {
    "unknown name": model_text(f"parameter = '{LONG}'\n"),
    "dunder name": model_text(f"parameter = '__{LONG}'\n"),
    "unknown function": model_text(f"law = 'e = {LONG}(f)'\n"),
    "left-hand side": model_text(f"law = '{LONG} = f'\n"),
    "unknown top-level key": f'"{LONG}" = 1\n' + model_text(),
    "unknown element key": model_text(f'"{LONG}" = 1\n'),
    "unknown bond key": model_text(tail=f'"{LONG}" = 1\n'),
    "element name": model_text().replace('name = "R1"', f'name = "{LONG}!"'),
    "valid but long element name": model_text("bogus = 1\n").replace('"R1"', f'"R{LONG}"'),
    "element type": model_text().replace('type = "R"', f'type = "{LONG}"'),
    "parameter name": model_text(parameters=f'"{LONG}!" = 1.0\n'),
    "parameter value": model_text(parameters=f"r = '{LONG}'\n"),
    "function name": f"functions = ['{LONG}!']\n" + model_text(),
    "bond end": model_text(tail=f'[[bond]]\nfrom = "u"\nto = "{LONG}"\n'),
    "bond name": model_text(tail=f'name = "{LONG}!"\n'),
    "input name": model_text(extra_u=f"inputs = ['{LONG}!']\n"),
    "rates key": model_text().replace('type = "R"\n', 'type = "CField"\nports = ["a"]\nstates = ["P"]\n'
                                      f'[element.rates]\n"{LONG}" = 1\n'),
}


@pytest.mark.parametrize("case", list(LONG_ECHOES))
def test_messages_quote_at_most_a_few_hundred_characters(case):
    message = refused(LONG_ECHOES[case])
    assert len(message) < 2000, (case, len(message))
    assert "x" * (MAX_QUOTED + 1) not in message, case


def test_quote_cuts_and_escapes():
    assert quote("abc") == "'abc'"
    cut = quote("y" * 1000)
    assert len(cut) == MAX_QUOTED + 2 and cut.endswith("...'")
    assert "\n" not in quote("a\nb\r\x00")


# ------------------------------------------------------------------ 7. hand-fixed strokes


def stroke_model():
    bg = BondGraph("strokes", parameters={"r": 2.0, "c": 0.5})
    bg.add(Se("u"), OneJunction("J"), R("R1", parameter="r"), C("C1", parameter="c"), SeSf("y", flow="r"))
    bg.connect("u", "J", effort_to="J", flow_to="u")
    bg.connect("J", "R1", flow_to="R1")
    bg.connect("J", "C1", effort_to="J")
    bg.connect("y", "J", effort_to="J", flow_to="J")  # bicausal, fixed by hand
    return bg


@needs_flow_to
def test_save_writes_the_strokes_load_reads(tmp_path):
    bg = stroke_model()
    path = tmp_path / "strokes.toml"
    save(bg, path)
    back = load(path)
    strokes = {name: (b.effort_to, b.flow_to) for name, b in bg.bonds.items()}
    assert {name: (b.effort_to, b.flow_to) for name, b in back.bonds.items()} == strokes
    assert back.bonds["b4"].is_bicausal and not back.bonds["b1"].is_bicausal
    assert dumps(back) == dumps(bg)
    assert 'flow_to = "J"' in path.read_text(encoding="utf-8")


@needs_flow_to
@pytest.mark.parametrize("value, fragment", [('"ghost"', "flow_to must be"), ("1", "'flow_to' must be a string")])
def test_a_bad_flow_to_names_the_bond(value, fragment):
    text = model_text(tail=f"flow_to = {value}\n")
    message = refused(text)
    assert "bond 1" in message and fragment in message, message
