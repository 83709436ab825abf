"""Fields on the bicausal path (issue 15, section 3): R fields solved for what the path needs.

An R field between the input and the output (a pipe, a pair of orifices)
must carry bicausality: its laws are solved together for the variables the
inverse needs it to impose.  Each inverse is checked against the hand
derivation and by a round trip through the forward model (output
derivatives by Lie differentiation of the toolkit's state equations at
random states, fed to the inverse, which must give the input back); a law
that cannot be solved is refused with a :class:`LawInversionError` naming
the field and the variable.  C and I fields on the path are checked the
same way.
"""

import numpy as np
import pytest
import sympy

import inversion
from bondgraph import (
    C, CField, De, Df, I, IField, OneJunction, R, RField, Se, Sf, TF, ZeroJunction, BondGraph, state_equations,
    t,
)
from bondgraph.exceptions import LawInversionError, NotInvertibleError

from .. import test_inverse_oracle as routes

LINEAR_PIPE = {"f_a": "g*(e_a - e_b)", "f_b": "g*(e_b - e_a)"}


def pipe_to_tank(laws=LINEAR_PIPE, *, reverse=False, third_port=False):
    """``Se P -> pipe (RField, ports a, b[, c]) -> 0 J (C tank, R drain, De p)``.

    With *third_port*, port ``c`` of the pipe feeds a second tank off the
    path (zero dynamics); with *reverse*, the pipe's bond to J is drawn out
    of the pipe.
    """
    bg = BondGraph("pipe", parameters={"g": 2.0, "h": 0.7, "A": 1.3, "Rd": 0.9, "a": 1.1, "A3": 2.0})
    ports = ["a", "b"] + (["c"] if third_port else [])
    bg.add(Se("P"), RField("pipe", ports=ports, laws=laws), ZeroJunction("J"), C("tank", parameter="A"),
           R("drain", parameter="Rd"), De("p"))
    bg.connect("P", "pipe", head_port="a")
    if reverse:
        bg.connect("pipe", "J", tail_port="b")
    else:
        bg.connect("J", "pipe", head_port="b")
    for x in ("tank", "drain", "p"):
        bg.connect("J", x)
    if third_port:
        bg.add(ZeroJunction("J3"), C("tank3", parameter="A3"))
        bg.connect("pipe", "J3", tail_port="c")
        bg.connect("J3", "tank3")
    return bg


def assert_round_trips(bg, inputs, outputs, *, points=3, seed=0):
    rng = np.random.default_rng(seed)
    inv = None
    for _ in range(points):
        states, values = routes.random_point(bg, rng)
        inv = routes.round_trip(bg, inputs, outputs, states, values)
    return inv


def symbols(names):
    return sympy.symbols(names)


@pytest.mark.parametrize("reverse", [False, True])
def test_linear_pipe_on_the_path_is_inverted(reverse):
    bg = pipe_to_tank(reverse=reverse)
    inv = inversion.invert(bg, ["P"], ["p"])
    g, A, Rd = symbols("g A Rd")
    p = inv.output_functions["p"]
    # the tank takes A p' + p/Rd, which the pipe passes at a pressure drop of that over g
    assert sympy.simplify(inv.inputs["P"] - (p + (A * p.diff(t) + p / Rd) / g)) == 0
    assert inv.is_flat
    assert_round_trips(bg, ["P"], ["p"])
    report = inversion.analyze(bg, ["P"], ["p"])
    assert report.invertible and report.inverse is not None, report.notes


def test_three_port_field_with_a_port_off_the_path_keeps_its_law_there():
    laws = {"f_a": "g*(e_a - e_b) + h*(e_a - e_c)", "f_b": "g*(e_b - e_a)", "f_c": "h*(e_c - e_a)"}
    bg = pipe_to_tank(laws, third_port=True)
    inv = inversion.invert(bg, ["P"], ["p"])
    assert [str(z) for z in inv.zero_dynamics] == ["q_tank3"]
    assert_round_trips(bg, ["P"], ["p"], seed=1)


def test_hybrid_field_between_a_mass_and_a_tank():
    """``Se F -> 1 J1 (I m) -> field (e_a = r f_a + e_b, f_b = -f_a) -> 0 J2 (C c, R d, De p)``."""
    bg = BondGraph("hybrid", parameters={"m": 1.2, "r": 0.4, "c": 0.8, "d": 1.5})
    bg.add(Se("F"), OneJunction("J1"), I("m"), RField("line", ports=["a", "b"],
                                                     laws={"e_a": "r*f_a + e_b", "f_b": "-f_a"}),
           ZeroJunction("J2"), C("c"), R("d"), De("p"))
    for a, b, port in [("F", "J1", None), ("J1", "m", None), ("J1", "line", "a"), ("J2", "c", None),
                       ("J2", "d", None), ("J2", "p", None)]:
        bg.connect(a, b, head_port=port)
    bg.connect("J2", "line", head_port="b")
    inv = inversion.invert(bg, ["F"], ["p"])
    assert max(inv.orders.values()) == 2
    assert_round_trips(bg, ["F"], ["p"], seed=2)


def test_nonlinear_field_solvable_for_the_path_variables():
    laws = {"f_a": "a*(exp(e_a - e_b) - 1)", "f_b": "a*(1 - exp(e_a - e_b))"}
    bg = pipe_to_tank(laws)
    inv = inversion.invert(bg, ["P"], ["p"])
    a, A, Rd = symbols("a A Rd")
    p = inv.output_functions["p"]
    hand = p + sympy.log(1 + (A * p.diff(t) + p / Rd) / a)
    rng = np.random.default_rng(6)
    for _ in range(4):
        point = {p.diff(t): rng.uniform(0.1, 2.0), a: rng.uniform(0.5, 2.0), A: rng.uniform(0.5, 2.0),
                 Rd: rng.uniform(0.5, 2.0)}
        point[p] = rng.uniform(0.1, 2.0)
        got, want = (float(e.xreplace({p.diff(t): point[p.diff(t)]}).xreplace(point)) for e in (inv.inputs["P"], hand))
        assert got == pytest.approx(want, rel=1e-12)
    assert_round_trips(bg, ["P"], ["p"], seed=3)


def test_field_law_that_cannot_be_solved_is_named():
    laws = {"f_a": "a*(e_a - e_b)**2", "f_b": "-a*(e_a - e_b)**2"}
    with pytest.raises(LawInversionError, match=r"element 'pipe' \(RField\).*solved for e_a"):
        inversion.invert(pipe_to_tank(laws), ["P"], ["p"])


def test_field_that_passes_nothing_on_is_structurally_not_invertible():
    # f_b does not depend on e_a: the source never reaches the tank
    bg = pipe_to_tank({"f_a": "g*(e_a - e_b)", "f_b": "g*e_b"})
    assert not any(eq.has(sympy.Symbol("P")) for eq in state_equations(bg).rhs)
    with pytest.raises(NotInvertibleError, match="no complete set of disjoint input-output paths$"):
        inversion.invert(bg, ["P"], ["p"])


def test_c_field_on_the_path():
    """``Sf q -> chamber (CField: mass, vol) -> TF S -> 1 J (I M, R b, Df v)``: a pneumatic cylinder."""
    bg = BondGraph("cylinder", parameters={"k": 2.0, "V": 1.0, "S": 0.5, "M": 3.0, "b": 0.2})
    bg.add(Sf("q"), CField("chamber", ports=["mass", "vol"], states=["P"],
                           rates={"P": "k/V*(f_mass - P*f_vol)"}, outputs={"mass": "P", "vol": "P"}),
           TF("S"), OneJunction("J"), I("M"), R("b"), Df("v"))
    bg.connect("q", "chamber", head_port="mass")
    bg.connect("chamber", "S", tail_port="vol")
    bg.connect("S", "J")
    for x in ("M", "b", "v"):
        bg.connect("J", x)
    inv = inversion.invert(bg, ["q"], ["v"])
    assert inv.orders == {"v": 2} and inv.is_flat
    assert_round_trips(bg, ["q"], ["v"], seed=4)


def test_i_field_on_the_path():
    """Two coupled inertias: the force on port a, the velocity of port b measured (zero dynamics)."""
    bg = BondGraph("coupled", parameters={"m11": 2.0, "m12": 0.5, "m22": 1.0, "b": 0.3})
    det = "m11*m22 - m12**2"
    bg.add(Se("F"), OneJunction("Ja"), OneJunction("Jb"),
           IField("masses", ports=["a", "b"], states=["pa", "pb"], rates={"pa": "e_a", "pb": "e_b"},
                  outputs={"a": f"(m22*pa - m12*pb)/({det})", "b": f"(m11*pb - m12*pa)/({det})"}),
           R("b"), Df("vb"))
    bg.connect("F", "Ja")
    bg.connect("Ja", "masses", head_port="a")
    bg.connect("Jb", "masses", head_port="b")
    bg.connect("Jb", "b")
    bg.connect("Jb", "vb")
    inv = inversion.invert(bg, ["F"], ["vb"])
    assert [str(z) for z in inv.zero_dynamics] == ["pb"]
    assert_round_trips(bg, ["F"], ["vb"], seed=5)
