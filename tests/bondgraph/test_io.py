"""Tests of bondgraph.io: reading, writing and rejecting model files."""

import os
import pathlib
import textwrap

import pytest
import sympy
from hypothesis import given
from hypothesis import strategies as st

import bondgraph.io as bio
from bondgraph import C, BondGraph, Df, I, MSf, MTF, OneJunction, R, Se, ZeroJunction, load
from bondgraph.exceptions import ArgumentTypeError, BondGraphError, ModelError, ModelFileError
from bondgraph.io import dumps, loads, save

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"

RC = """
[parameters]
R1 = 100.0
C1 = 0.001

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

[[bond]]
from = "J"
to = "C1"
"""

GAS_CHAMBER = """
name = "chamber"
functions = ["phi", "psi"]

[parameters]
k = 1.2
r = 287.0
T_S = 293.15
V = 1e-4

[[element]]
name = "servo"
type = "MSf"
value = "phi(e) + psi(e)*u"
inputs = ["u"]

[[element]]
name = "J0"
type = "0"

[[element]]
name = "P_m"
type = "De"

[[element]]
name = "chamber"
type = "CField"
ports = ["mass", "vol"]
states = ["P"]

[element.rates]
P = "k*r*T_S/V*(f_mass - P/(r*T_S)*f_vol)"

[element.outputs]
mass = "P"
vol = "P"

[[element]]
name = "Qv"
type = "Sf"

[[bond]]
from = "servo"
to = "J0"

[[bond]]
from = "J0"
to = "chamber"
to_port = "mass"

[[bond]]
from = "J0"
to = "P_m"

[[bond]]
from = "Qv"
to = "chamber"
to_port = "vol"
"""

VALVE = """
[parameters]
g = 0.01

[[element]]
name = "P1"
type = "Se"

[[element]]
name = "P2"
type = "Se"

[[element]]
name = "valve"
type = "RField"
ports = ["a", "b"]

[element.laws]
f_a = "g*(e_a - e_b)"
f_b = "g*(e_b - e_a)"

[[bond]]
from = "P1"
to = "valve"
to_port = "a"

[[bond]]
from = "P2"
to = "valve"
to_port = "b"
"""


def with_source_value(text):
    """The RC model with its source given the value *text* (a TOML string literal)."""
    return RC.replace('name = "u"\ntype = "Se"', f'name = "u"\ntype = "Se"\nvalue = {text}')


def line_of(text, needle, occurrence=1):
    """1-based line number of the *occurrence*-th line of *text* containing *needle*."""
    hits = [n for n, line in enumerate(text.split("\n"), 1) if needle in line]
    return hits[occurrence - 1]


def assert_same_expression(a, b):
    assert a == b or sympy.simplify(a - b) == 0, (a, b)


def assert_same_attribute(a, b):
    if isinstance(a, sympy.Basic):
        assert_same_expression(a, b)
    elif isinstance(a, dict):
        assert list(a) == list(b)
        for key in a:
            assert_same_attribute(a[key], b[key])
    elif isinstance(a, tuple) and len(a) == 2 and isinstance(a[1], sympy.Basic):
        assert a[0] == b[0]
        assert_same_expression(a[1], b[1])
    else:
        assert tuple(a) == tuple(b) if isinstance(a, (tuple, list)) else a == b


def assert_equivalent(a, b):
    assert a.name == b.name
    assert a.description == b.description
    assert a.parameters == b.parameters
    assert a.functions == b.functions
    assert list(a.elements) == list(b.elements)
    for name, element in a.elements.items():
        other = b.element(name)
        assert type(other) is type(element)
        attrs, other_attrs = element.attributes(), other.attributes()
        assert set(attrs) == set(other_attrs), name
        for key in attrs:
            assert_same_attribute(attrs[key], other_attrs[key])
    assert list(a.bonds) == list(b.bonds)
    for name, bond in a.bonds.items():
        other = b.bond(name)
        assert (bond.tail, bond.head, bond.tail_port, bond.head_port, bond.effort_to) == (
            other.tail, other.head, other.tail_port, other.head_port, other.effort_to)


# ------------------------------------------------------------ example files


@pytest.mark.parametrize("name, n_elements, n_bonds", [
    ("rc_ladder", 9, 8),
    ("dc_motor", 9, 8),
    ("mass_spring_damper", 6, 5),
])
def test_example_file_loads_with_its_elements_and_bonds(name, n_elements, n_bonds):
    bg = load(EXAMPLES / f"{name}.toml")
    assert bg.name == name
    assert (len(bg.elements), len(bg.bonds)) == (n_elements, n_bonds)


@pytest.mark.parametrize("name", ["rc_ladder", "dc_motor", "mass_spring_damper"])
def test_example_file_round_trips(name):
    bg = load(EXAMPLES / f"{name}.toml")
    assert_equivalent(bg, loads(dumps(bg)))


def test_dc_motor_example_has_numeric_parameters_and_gyrator():
    bg = load(EXAMPLES / "dc_motor.toml")
    assert bg.parameters["Ra"] == 1.0 and bg.parameters["La"] == 0.01
    assert bg.element("K").kind == "GY"
    assert bg.element("omega").signals == ("omega",)


def test_mass_spring_damper_spring_parameter_is_a_compliance():
    bg = load(EXAMPLES / "mass_spring_damper.toml")
    k_s, q = sympy.symbols("k_s q")
    assert bg.element("k").outputs[""] == k_s * q
    assert bg.parameters["k_s"] == 100.0


def test_example_models_give_state_equations():
    from bondgraph import state_equations

    eqs = state_equations(load(EXAMPLES / "rc_ladder.toml"))
    assert [s.name for s in eqs.states] == ["q_C1", "q_C2"]


# ------------------------------------------------------------ round trips


def test_round_trip_of_gas_chamber_cfield():
    bg = loads(GAS_CHAMBER)
    again = loads(dumps(bg))
    assert_equivalent(bg, again)
    P, f_mass, f_vol, k, r, T_S, V = sympy.symbols("P f_mass f_vol k r T_S V")
    rate = again.element("chamber").rates["P"]
    assert sympy.simplify(rate - k * r * T_S / V * (f_mass - P / (r * T_S) * f_vol)) == 0
    assert again.bond("b2").head_port == "mass" and again.bond("b4").head_port == "vol"


def test_round_trip_of_rfield():
    bg = loads(VALVE)
    again = loads(dumps(bg))
    assert_equivalent(bg, again)
    e_a, e_b, g = sympy.symbols("e_a e_b g")
    assert again.element("valve").laws == {"f_a": g * (e_a - e_b), "f_b": g * (e_b - e_a)}


def test_msf_value_calls_declared_functions():
    bg = loads(GAS_CHAMBER)
    e, u = sympy.symbols("e u")
    phi, psi = sympy.Function("phi"), sympy.Function("psi")
    assert bg.element("servo").value == phi(e) + psi(e) * u
    assert bg.functions == {"phi", "psi"}


def test_round_trip_of_msf_built_in_python():
    bg = BondGraph("servo", parameters={"c": 2.0}, functions=["phi", "psi"])
    bg.add(MSf("servo", value="phi(e) + psi(e)*u", inputs=["u"]), ZeroJunction("J"),
           C("tank", parameter="c"), Df("q_out"))
    for tail, head in [("servo", "J"), ("J", "tank"), ("J", "q_out")]:
        bg.connect(tail, head)
    assert_equivalent(bg, loads(dumps(bg)))


def test_round_trip_keeps_nonlinear_laws_rate_form_and_effort_to():
    bg = BondGraph("misc", parameters={"a": 0.5, "k": 3.0, "V0": 1.0})
    bg.add(Se("u"), OneJunction("J"), R("orifice", law="f = a*sqrt(e)"),
           C("gas", state="P", rate="k*P/V0*f"), I("L", law="f = p**3"))
    for tail, head in [("u", "J"), ("J", "orifice"), ("J", "gas"), ("J", "L")]:
        bg.connect(tail, head)
    bg.bond("b2").effort_to = "orifice"
    again = loads(dumps(bg))
    assert_equivalent(bg, again)
    assert again.bond("b2").effort_to == "orifice"


def test_writer_output_is_stable():
    text = dumps(loads(GAS_CHAMBER))
    assert dumps(loads(text)) == text


def test_writer_quotes_strings_for_toml():
    bg = loads(RC)
    bg.description = 'a "quoted" \\ path\nsecond line\ttab'
    assert loads(dumps(bg)).description == bg.description


def test_parameter_without_default_is_written_nan_and_read_back_as_none():
    bg = loads(RC)
    bg.add_parameter("spare")
    text = dumps(bg)
    assert "spare = nan" in text
    assert loads(text).parameters["spare"] is None


def test_parameter_value_may_be_a_constant_expression():
    bg = loads(RC.replace("R1 = 100.0", 'R1 = "pi/4*0.032**2"'))
    assert bg.parameters["R1"] == pytest.approx(8.0425e-4, rel=1e-4)


def test_names_in_a_parameter_expression_are_declared_automatically():
    bg = loads(RC.replace('name = "R1"\ntype = "R"', 'name = "R1"\ntype = "R"\nparameter = "r0*(1 + alpha)"'))
    assert bg.parameters["r0"] is None and bg.parameters["alpha"] is None


def test_signal_in_a_modulus_is_not_declared_as_parameter():
    bg = BondGraph("lever", parameters={"L": 0.3, "m": 1.0})
    bg.add(Se("F"), MTF("lever", parameter="L*cos(theta)"), OneJunction("J"), I("mass", parameter="m"),
           Df("theta"))
    for tail, head in [("F", "lever"), ("lever", "J"), ("J", "mass"), ("J", "theta")]:
        bg.connect(tail, head)
    bg.parameters.pop("theta", None)  # BondGraph.add declares it (see report)
    again = loads(dumps(bg))
    assert "theta" not in again.parameters
    assert again.element("lever").parameter == sympy.Symbol("L") * sympy.cos(sympy.Symbol("theta"))


def test_model_without_name_is_named_after_its_file(tmp_path):
    path = tmp_path / "my_circuit.toml"
    path.write_text(RC)
    assert load(path).name == "my_circuit"


def test_save_then_load(tmp_path):
    bg = loads(GAS_CHAMBER)
    path = tmp_path / "chamber.toml"
    bg.save(path)
    assert_equivalent(bg, load(path))


# ------------------------------------------------------------ atomic save


def test_failed_save_leaves_old_file_and_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "model.toml"
    path.write_text("old contents\n")

    def write_half_then_fail(handle, data):
        handle.write(data[: len(data) // 2])
        raise OSError("disk full")

    import bondgraph.writing

    monkeypatch.setattr(bondgraph.writing, "_write", write_half_then_fail)
    with pytest.raises(OSError, match="disk full"):
        save(loads(RC), path)
    assert path.read_text() == "old contents\n"
    assert sorted(os.listdir(tmp_path)) == ["model.toml"]


def test_save_fails_before_writing_when_text_cannot_be_made(tmp_path, monkeypatch):
    path = tmp_path / "model.toml"
    path.write_text("old contents\n")

    def fail(bg):
        raise ModelFileError("cannot write")

    import bondgraph.writing

    monkeypatch.setattr(bondgraph.writing, "dumps", fail)
    with pytest.raises(ModelFileError, match="cannot write"):
        save(loads(RC), path)
    assert path.read_text() == "old contents\n"
    assert sorted(os.listdir(tmp_path)) == ["model.toml"]


def test_save_keeps_permissions_of_existing_file(tmp_path):
    path = tmp_path / "model.toml"
    path.write_text("old\n")
    path.chmod(0o640)
    save(loads(RC), path)
    assert path.stat().st_mode & 0o777 == 0o640


# ------------------------------------------------------------ rejections


def test_model_file_error_is_a_model_error_and_value_error():
    with pytest.raises(ModelFileError) as info:
        loads("a = ", source="model.toml")
    assert isinstance(info.value, ModelError) and isinstance(info.value, ValueError)


def test_malformed_toml_names_line_and_column():
    with pytest.raises(ModelFileError, match=r"^model\.toml: TOML syntax error at line 3, column \d+"):
        loads('[[element]]\nname = "u"\ntype = \n', source="model.toml")


def test_unknown_element_type_lists_known_types():
    with pytest.raises(ModelFileError, match=r"element 'x': unknown type 'Rr' \(known: Se, Sf, .*IField\)"):
        loads('[[element]]\nname = "x"\ntype = "Rr"\n', source="model.toml")


@pytest.mark.parametrize("key", ["name", "type"])
def test_element_missing_key(key):
    table = {"name": 'name = "R1"', "type": 'type = "R"'}
    del table[key]
    with pytest.raises(ModelFileError, match=f"missing key '{key}'"):
        loads("[[element]]\n" + "\n".join(table.values()) + "\n", source="model.toml")


@pytest.mark.parametrize("key", ["from", "to"])
def test_bond_missing_key(key):
    text = RC + "\n[[bond]]\n" + ('to = "J"' if key == "from" else 'from = "J"') + "\n"
    with pytest.raises(ModelFileError, match=rf"bond 4 \(line \d+\): missing key '{key}'"):
        loads(text, source="model.toml")


def test_extra_key_in_element_names_line_and_allowed_keys():
    text = RC.replace('name = "R1"\ntype = "R"', 'name = "R1"\ntype = "R"\nparamter = "r"')
    line = line_of(text, "paramter")
    with pytest.raises(ModelFileError, match=rf"^model\.toml, line {line}, element 'R1': unknown key 'paramter' "
                                             r"\(allowed: name, type, parameter, law\)$"):
        loads(text, source="model.toml")


def test_extra_key_in_bond():
    text = RC.replace('to = "C1"', 'to = "C1"\nweight = 2')
    line = line_of(text, "[[bond]]", 3)
    with pytest.raises(ModelFileError, match=rf"bond 3 \(line {line}\): unknown key 'weight'"):
        loads(text, source="model.toml")


def test_extra_top_level_key():
    with pytest.raises(ModelFileError, match="unknown top-level key 'elements'"):
        loads("elements = []\n" + RC, source="model.toml")


def test_unknown_element_in_bond():
    line = line_of(RC, "[[bond]]", 3)
    with pytest.raises(ModelFileError,
                       match=rf"^model\.toml, bond 3 \(line {line}\): unknown element 'J9' in 'to'$"):
        loads(RC.replace('to = "C1"', 'to = "J9"'), source="model.toml")


def test_duplicate_element_names():
    text = RC + '\n[[element]]\nname = "R1"\ntype = "C"\n'
    first = line_of(text, "[[element]]", 3)
    with pytest.raises(ModelFileError, match=rf"element 'R1': duplicate element name \(first at line {first}\)"):
        loads(text, source="model.toml")


def test_list_where_a_string_is_expected():
    text = RC.replace('name = "R1"\ntype = "R"', 'name = "R1"\ntype = "R"\nparameter = ["r"]')
    with pytest.raises(ModelFileError, match=r"'parameter' must be a string \(an expression\) or a number "
                                             r"\(got an array\)"):
        loads(text, source="model.toml")


def test_string_where_a_list_is_expected():
    with pytest.raises(ModelFileError, match=r"'inputs' must be an array of strings"):
        loads(with_source_value('"2*w"\ninputs = "w"'), source="model.toml")


@pytest.mark.parametrize("value, message", [
    ('"os.system(1)"', "attribute access is not allowed"),
    ("'open(\"x\")'", "call to unknown function 'open'"),
    ('"__import__"', "dunder names are not allowed"),
    ('"lambda: 0"', "lambda is not allowed"),
    ('"' + "u + " * 5000 + '"', "text is too long"),
    ('"' + "(u + " * 100 + "u" + ")" * 100 + '"', "nested too deeply"),
    ('"' + "(" * 300 + "u" + ")" * 300 + '"', "too many nested parentheses"),
], ids=["attribute", "unknown-function", "dunder", "lambda", "too-long", "deep-operators", "deep-parentheses"])
def test_forbidden_expression_is_rejected(value, message):
    text = with_source_value(value)
    line = line_of(text, "value = ")
    with pytest.raises(ModelFileError, match=rf"^model\.toml, line {line}, element 'u' value: .*{message}"):
        loads(text, source="model.toml")


def test_unknown_name_in_expression_is_an_error():
    with pytest.raises(ModelFileError, match=r"element 'u' value: unknown name 'w'"):
        loads(with_source_value('"2*w"'), source="model.toml")


def test_input_declared_by_a_source_may_be_used():
    bg = loads(with_source_value('"2*w"\ninputs = ["w"]'))
    assert bg.input_names() == ["w"]


def test_local_variable_in_a_parameter_is_an_error():
    text = RC.replace('name = "R1"\ntype = "R"', 'name = "R1"\ntype = "R"\nparameter = "2*f"')
    with pytest.raises(ModelFileError, match=r"element 'R1' parameter: 'f' is a variable of the element"):
        loads(text, source="model.toml")


def test_energy_law_may_not_use_the_flow():
    text = RC.replace('name = "C1"\ntype = "C"', 'name = "C1"\ntype = "C"\nlaw = "e = q*f"')
    with pytest.raises(ModelFileError, match=r"element 'C1' law: unknown name 'f'"):
        loads(text, source="model.toml")


def test_parameter_with_the_name_of_a_local_variable_is_an_error():
    with pytest.raises(ModelFileError, match=r"parameter 'q' has the name of a local variable of element 'C1'"):
        loads(RC.replace("C1 = 0.001", "C1 = 0.001\nq = 2.0"), source="model.toml")


def test_marker_file_is_not_created(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "MARKER"
    path = tmp_path / "evil.toml"
    path.write_text(with_source_value(
        '"__import__(\'os\').system(\'touch ' + str(marker) + '\')"'))
    with pytest.raises(ModelFileError, match="element 'u' value"):
        load(path)
    assert not marker.exists()
    assert not (tmp_path / "MARKER").exists()


def test_validation_problems_become_model_file_errors_with_lines():
    text = RC.replace('[[bond]]\nfrom = "J"\nto = "C1"\n', "")
    line = line_of(text, "[[element]]", 4)
    with pytest.raises(ModelFileError, match=rf"^model\.toml, line {line}: element 'C1' of type C is not connected"):
        loads(text, source="model.toml")


def test_every_problem_is_reported_at_once():
    text = RC.replace('type = "R"', 'type = "R"\nlaww = "e = f"').replace('to = "C1"', 'to = "C9"')
    line, bond_line = line_of(text, "laww"), line_of(text, "[[bond]]", 3)
    with pytest.raises(ModelFileError, match=rf"2 problems: line {line}, element 'R1': unknown key 'laww'.*; "
                                             rf"bond 3 \(line {bond_line}\): unknown element 'C9'") as info:
        loads(text, source="model.toml")
    assert len(info.value.problems) == 2


def test_single_brackets_instead_of_array_of_tables():
    with pytest.raises(ModelFileError, match=r"'element' must be an array of tables, written \[\[element\]\]"):
        loads('[element]\nname = "x"\ntype = "R"\n', source="model.toml")


def test_declaring_a_built_in_function_is_an_error():
    with pytest.raises(ModelFileError, match="function name 'sin' is a built-in function"):
        loads('functions = ["sin"]\n' + RC, source="model.toml")


def test_file_over_the_size_limit_is_rejected(tmp_path, monkeypatch):
    import bondgraph.file_limits

    monkeypatch.setattr(bondgraph.file_limits, "MAX_FILE_SIZE", 1000)
    path = tmp_path / "big.toml"
    path.write_text(RC + "#" * 1000 + "\n")
    with pytest.raises(ModelFileError, match=r"big\.toml: the file is too large"):
        load(path)


def test_text_over_the_size_limit_is_rejected():
    with pytest.raises(ModelFileError, match="too large"):
        loads("#" * (bio.MAX_FILE_SIZE + 1))


def test_file_that_is_not_utf8_is_rejected(tmp_path):
    path = tmp_path / "latin.toml"
    path.write_bytes(b'name = "caf\xe9"\n')
    with pytest.raises(ModelFileError, match="not UTF-8"):
        load(path)


def test_loads_takes_text_only():
    for value in (RC.encode(), None, 3):
        with pytest.raises(ArgumentTypeError, match=r"loads: text: expected the model as str") as refused:
            loads(value)
        assert isinstance(refused.value, BondGraphError) and isinstance(refused.value, TypeError)


def test_bond_to_a_missing_field_port():
    text = GAS_CHAMBER.replace('to_port = "vol"', 'to_port = "volume"')
    with pytest.raises(ModelFileError, match=r"bond 4 \(line \d+\): element 'chamber' has no port 'volume'"):
        loads(text, source="model.toml")


def test_rate_for_an_unknown_state_is_an_error():
    text = textwrap.dedent(GAS_CHAMBER).replace('P = "k*r', 'Q = "k*r')
    with pytest.raises(ModelFileError, match="element 'chamber'"):
        loads(text, source="model.toml")


# ------------------------------------------------------------ writer and docs


@given(st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=60))
def test_any_description_survives_the_writer(description):
    bg = loads(RC)
    bg.description = description
    assert loads(dumps(bg)).description == description


def test_documented_example_is_the_dc_motor_example_file():
    docs = (EXAMPLES.parent / "docs" / "model_format.md").read_text()
    example = docs.split("## Complete example", 1)[1].split("```toml", 1)[1].split("```", 1)[0]
    assert_equivalent(loads(example), load(EXAMPLES / "dc_motor.toml"))
