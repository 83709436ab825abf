"""One reserved time (issue 20, section 4): ``t`` names nothing a user names.

``t`` is the time of every model.  A signal, state, port, element (whose
default parameter is its own name), function or parameter named ``t``
would be read as the time: an input that becomes time in python-control,
a resistance that becomes ``t``.  Each kind of name is refused, with the
kind and the name in the message, through the Python API and through model
files (where the message carries the line).  Function names also may not be
the built-in functions of expressions or the toolkit's derivative operator.
"""

import pytest
import sympy

from bondgraph import (
    C, CField, De, Df, I, MR, MSe, MTF, OneJunction, R, RField, Se, Sf, TF, ZeroJunction, BondGraph, load,
    state_equations,
)
from bondgraph.exceptions import ModelError, ModelFileError
from bondgraph.expressions import RESERVED_FUNCTION_NAMES, RESERVED_NAMES, reserved_name_problem

TIME = "the time symbol of every model"

#: Every way the Python API names something, with the name 't' in that place.
PYTHON_NAMES = {
    "element (Se)": ("element", lambda: Se("t")),
    "element (R, default parameter)": ("element", lambda: R("t")),
    "element (C, default parameter)": ("element", lambda: C("t")),
    "element (detector, an output)": ("element", lambda: Df("t")),
    "element (junction)": ("element", lambda: OneJunction("t")),
    "signal of MSe": ("input", lambda: MSe("F", "2*u", inputs=["t"])),
    "signal of a modulated source": ("input", lambda: Sf("Q", "u", inputs=["t"])),
    "signal of MR": ("input", lambda: MR("valve", law="f = u*sqrt(e)", inputs=["t"])),
    "signal of MTF": ("input", lambda: MTF("lever", parameter="u", inputs=["t"])),
    "state of C": ("state", lambda: C("tank", state="t", rate="f")),
    "state of a field": ("state", lambda: CField("cf", ports=["a"], states=["t"], rates={"t": "f_a"},
                                                  outputs={"e_a": "t"})),
    "port of RField": ("port", lambda: RField("v", ports=["t", "b"], laws={"f_t": "e_t", "f_b": "e_b"})),
    "port of CField": ("port", lambda: CField("cf", ports=["t"], states=["q"], rates={"q": "f_t"},
                                               outputs={"e_t": "q"})),
    "parameter": ("parameter", lambda: BondGraph("m").add_parameter("t", 1.0)),
    "function": ("function", lambda: BondGraph("m").add_function("t")),
}


@pytest.mark.parametrize("case", sorted(PYTHON_NAMES))
def test_t_is_refused_for_every_name_through_python(case):
    what, build = PYTHON_NAMES[case]
    with pytest.raises(ModelError, match=rf"^{what} name 't' is {TIME}: choose another name$"):
        build()


@pytest.mark.parametrize("name, meaning", [("sqrt", "a built-in function"), ("abs", "a built-in function"),
                                           ("Dt", "time-derivative operator"),
                                           ("Derivative", "time-derivative operator")])
def test_a_function_may_not_take_a_built_in_or_derivative_name(name, meaning):
    with pytest.raises(ModelError, match=rf"function name '{name}' is .*{meaning}"):
        BondGraph("m").add_function(name)
    BondGraph("m").add_parameter(name, 1.0)  # as a parameter, sqrt is only a name


def test_the_reserved_tables_are_what_the_rule_checks():
    assert set(RESERVED_NAMES) == {"t"}
    for name in RESERVED_FUNCTION_NAMES:
        assert reserved_name_problem(name, "function") and reserved_name_problem(name, "element") is None
    assert all(reserved_name_problem(n, w) for n in RESERVED_NAMES for w in ("element", "port", "state"))


def test_t_stays_the_time_in_laws():
    # the time may be used, only not named: a time-varying resistance e = (1 + t) f
    bg = BondGraph("rt", parameters={"m": 1.0})
    bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), R("r", law="e = (1 + t)*f"), Df("v"))
    for a, b in [("F", "J"), ("J", "mass"), ("J", "r"), ("J", "v")]:
        bg.connect(a, b)
    (rate,) = state_equations(bg).rhs
    assert rate.has(sympy.Symbol("t"))


# ------------------------------------------------------------------ through model files

HEAD = 'name = "m"\n\n[parameters]\nm = 1.0\n\n'
TAIL = """
[[element]]
name = "J"
type = "1"

[[element]]
name = "mass"
type = "I"
parameter = "m"

[[bond]]
from = "F"
to = "J"

[[bond]]
from = "J"
to = "mass"
"""

FILE_NAMES = {
    "element": ('[[element]]\nname = "F"\ntype = "Se"\n\n[[element]]\nname = "t"\ntype = "R"\n', "element"),
    "signal": ('[[element]]\nname = "F"\ntype = "MSe"\nvalue = "2*u"\ninputs = ["t"]\n', "input"),
    "state": ('[[element]]\nname = "F"\ntype = "Se"\n\n[[element]]\nname = "c"\ntype = "C"\nstate = "t"\n'
              'rate = "f"\n', "state"),
    "port": ('[[element]]\nname = "F"\ntype = "Se"\n\n[[element]]\nname = "v"\ntype = "RField"\n'
             'ports = ["t", "b"]\n\n[element.laws]\nf_t = "e_t"\nf_b = "e_b"\n', "port"),
}


@pytest.mark.parametrize("case", sorted(FILE_NAMES))
def test_t_is_refused_for_every_name_through_files(case, tmp_path):
    body, what = FILE_NAMES[case]
    path = tmp_path / "m.toml"
    path.write_text(HEAD + body + TAIL)
    with pytest.raises(ModelFileError, match=rf"line \d+.*{what} name 't' is {TIME}"):
        load(str(path))


@pytest.mark.parametrize("header, what", [('functions = ["t"]\n', "function"), ('functions = ["Dt"]\n', "function"),
                                          ("", "parameter")])
def test_t_is_refused_as_a_function_or_parameter_in_files(header, what, tmp_path):
    text = 'name = "m"\n' + header + "\n[parameters]\nm = 1.0\n" + ("t = 2.0\n" if what == "parameter" and not header
                                                                    else "")
    text += '\n[[element]]\nname = "F"\ntype = "Se"\n' + TAIL
    path = tmp_path / "m.toml"
    path.write_text(text)
    with pytest.raises(ModelFileError, match=rf"line \d+.*{what} name '(t|Dt)' is"):
        load(str(path))
