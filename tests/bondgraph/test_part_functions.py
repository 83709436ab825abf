"""A part's functions bound per instance: two different servovalves from the one library part.

The library servovalve ``q_m = phi(P) + psi(P) u`` calls the model functions
``phi`` and ``psi``; an instance binds them to functions of its own, like a
parameter override (``parameters={"phi": "phi_P"}`` in Python, ``phi =
"phi_P"`` in ``[component.parameters]``).  The equations are compared with
a hand derivation: each chamber ``C`` (compliance ``c``) takes the valve's
mass flow, ``dq/dt = phi_X(q/c) + psi_X(q/c) u_X``.
"""

import pytest
import sympy

import bondgraph.library as library
import inversion
from bondgraph import C, BondGraph, De, ZeroJunction, state_equations
from bondgraph.components import ComponentError
from bondgraph.exceptions import ModelFileError
from bondgraph.io import dumps, load, loads, save

SERVOVALVE = "pneumatic/servovalve"


def two_valves(bindings):
    """Valves P and N on their own chambers; *bindings*: instance -> overrides."""
    bg = BondGraph("two_valves", parameters={"cP": 1.0, "cN": 2.0})
    for side in ("P", "N"):
        bg.add_instance(f"v{side}", library.load(SERVOVALVE), parameters=bindings.get(side))
        bg.add(ZeroJunction(f"J{side}"), C(f"ch{side}", parameter=f"c{side}"), De(f"pressure{side}"))
        bg.connect(f"v{side}.p", f"J{side}")
        bg.connect(f"J{side}", f"ch{side}")
        bg.connect(f"J{side}", f"pressure{side}")
    return bg


def hand_rates(phi_P, psi_P, phi_N, psi_N):
    """The chambers' rates, derived by hand from the part's law (16)."""
    q = {s: sympy.Symbol(f"q_ch{s}") for s in "PN"}
    c = {s: sympy.Symbol(f"c{s}") for s in "PN"}
    u = {s: sympy.Symbol(f"v{s}__u") for s in "PN"}
    funcs = {"P": (phi_P, psi_P), "N": (phi_N, psi_N)}
    return {f"q_ch{s}": sympy.Function(funcs[s][0])(q[s] / c[s])
            + sympy.Function(funcs[s][1])(q[s] / c[s]) * u[s] for s in "PN"}


def rates(bg):
    eqs = state_equations(bg)
    return dict(zip((s.name for s in eqs.states), eqs.rhs))


BOUND = {"P": {"phi": "phi_P", "psi": "psi_P"}, "N": {"phi": sympy.Function("phi_N"), "psi": "psi_N"}}


def test_two_instances_with_their_own_valve_maps_have_different_equations():
    bg = two_valves(BOUND)
    got = rates(bg)
    expected = hand_rates("phi_P", "psi_P", "phi_N", "psi_N")
    assert set(got) == set(expected)
    for state, value in expected.items():
        assert sympy.expand(got[state] - value) == 0, (state, got[state], value)
    # the two valves differ: valve N's law is not valve P's with the names of side N
    swap = {sympy.Symbol("q_chP"): sympy.Symbol("q_chN"), sympy.Symbol("cP"): sympy.Symbol("cN"),
            sympy.Symbol("vP__u"): sympy.Symbol("vN__u")}
    assert sympy.expand(got["q_chP"].xreplace(swap) - got["q_chN"]) != 0
    assert {"phi_P", "psi_P", "phi_N", "psi_N"} <= bg.functions
    assert bg.instances["vN"].parameters == {"phi": "phi_N", "psi": "psi_N"}


def test_unbound_instances_share_the_models_functions():
    got = rates(two_valves({}))
    expected = hand_rates("phi", "psi", "phi", "psi")
    assert all(sympy.expand(got[k] - v) == 0 for k, v in expected.items())


def test_a_partly_bound_instance_keeps_the_other_function():
    got = rates(two_valves({"P": {"psi": "psi_P"}}))
    expected = hand_rates("phi", "psi_P", "phi", "psi")
    assert all(sympy.expand(got[k] - v) == 0 for k, v in expected.items())


FILE = """
name = "two_valves"

[parameters]
cP = 1.0
cN = 2.0

[[component]]
name = "vP"
library = "pneumatic/servovalve"

[component.parameters]
phi = "phi_P"
psi = "psi_P"

[[element]]
name = "JP"
type = "0"

[[element]]
name = "chP"
type = "C"
parameter = "cP"

[[element]]
name = "pressureP"
type = "De"

[[component]]
name = "vN"
library = "pneumatic/servovalve"

[component.parameters]
phi = "phi_N"
psi = "psi_N"

[[element]]
name = "JN"
type = "0"

[[element]]
name = "chN"
type = "C"
parameter = "cN"

[[element]]
name = "pressureN"
type = "De"

[[bond]]
from = "vP.p"
to = "JP"

[[bond]]
from = "JP"
to = "chP"

[[bond]]
from = "JP"
to = "pressureP"

[[bond]]
from = "vN.p"
to = "JN"

[[bond]]
from = "JN"
to = "chN"

[[bond]]
from = "JN"
to = "pressureN"
"""


def test_the_file_form_gives_the_same_equations_and_survives_save_and_load(tmp_path):
    from_file = loads(FILE)
    assert rates(from_file) == rates(two_valves(BOUND))
    again = loads(dumps(from_file))
    assert rates(again) == rates(from_file) and again.functions == from_file.functions
    assert again.instances["vP"].parameters == {"phi": "phi_P", "psi": "psi_P"}
    save(from_file, tmp_path / "two.toml")
    assert rates(load(tmp_path / "two.toml")) == rates(from_file)
    flat = loads(dumps(from_file, flat=True))
    assert rates(flat) == rates(from_file)


def test_each_valve_is_inverted_with_its_own_map():
    """The inverse gives u_X = (c_X dP_X/dt - phi_X(P_X)) / psi_X(P_X), and reproduces the flow."""
    bg = two_valves(BOUND)
    inv = inversion.invert(bg, ["vP__u", "vN__u"], ["pressureP", "pressureN"])
    t = sympy.Symbol("t")
    for side in ("P", "N"):
        P, c = inv.output_functions[f"pressure{side}"], sympy.Symbol(f"c{side}")  # P_X(t)
        phi, psi = sympy.Function(f"phi_{side}"), sympy.Function(f"psi_{side}")
        u = inv.inputs[f"v{side}__u"]
        assert sympy.simplify(u - (c * sympy.diff(P, t) - phi(P)) / psi(P)) == 0
        # forward: the valve's law at this command gives the chamber the flow c dP/dt
        assert sympy.simplify(phi(P) + psi(P) * u - c * sympy.diff(P, t)) == 0


@pytest.mark.parametrize("value, message", [
    (2.0, r"^instance 'vP' function 'phi': the value must be the name of a function of the outer "
          r"model, e\.g\. 'phi_2' \(got float\)$"),
    ("phi P", r"^instance 'vP' function 'phi': the value must be the name of a function .*\(got 'phi P'\)$"),
    ("cN", r"^instance 'vP': function name 'cN' is already a name \(parameter, element or signal\) "
           r"of model 'two_valves'$"),
    ("sqrt", r"^instance 'vP': function name 'sqrt' is a built-in function of expressions"),
])
def test_a_bad_function_binding_is_refused_naming_the_instance_and_function(value, message):
    with pytest.raises(ComponentError, match=message):
        two_valves({"P": {"phi": value}})


def test_an_unknown_name_lists_the_parts_functions():
    with pytest.raises(ComponentError, match=r"^instance 'vP': component 'servovalve' has no parameter "
                                             r"'chi' \(parameters: none; functions: phi, psi\)$"):
        two_valves({"P": {"chi": "chi_P"}})


def test_a_bad_binding_in_a_file_names_the_line_and_instance():
    text = FILE.replace('phi = "phi_N"', 'phi = "cP"')
    with pytest.raises(ModelFileError, match=r"line \d+: instance 'vN': function name 'cP' is already a name"):
        loads(text)


def test_the_library_listing_names_the_functions():
    assert library.describe(SERVOVALVE)["functions"] == ["phi", "psi"]
    assert "functions: phi, psi" in library.listing()
