"""Shared textbook models for the tests.

Each model has a plain builder function (call it with options to get a new,
independent :class:`~bondgraph.BondGraph`) and a fixture for its common form.
Tests that need a variant the fixtures do not give use the ``models``
fixture, a namespace of the builders.

Element names follow the textbooks, parameters are named after their
elements (``R1``, ``C1``, ``La``, ...) and carry the numeric defaults of the
``*_VALUES`` tables, so the models can be simulated as built.

Models
------
rc_line
    Two-stage RC line: ``Se u -> 1 J1 (R1) -> 0 J2 (C1) -> 1 J3 (R2) -> 0 J4 (C2)``.
    ``r2=False`` joins J2 to C2 directly (C1 and C2 in parallel: one of them
    ends in derivative causality); ``c1=False`` drops C1 (R1 and R2 in
    series: an algebraic loop).
dc_motor
    ``Se V`` (or ``Sf i_s``) ``-> 1 Je (Ra, La) -> GY K -> 1 Jm (Jr, bm, Df omega)``.
mass_spring_damper
    ``Se F -> 1 J (I m, C k, R b, Df v)``.
"""

from types import SimpleNamespace

import os

from hypothesis import settings as _hypothesis_settings

# CI runs the property tests on a fixed set of examples (derandomised), so a
# submission's result does not depend on the luck of the draw; local runs keep
# exploring new random examples.  No profile has a deadline: tests never
# depend on the clock, their work is bounded by the sizes of what they draw.
_hypothesis_settings.register_profile("ci", derandomize=True, database=None, deadline=None)
_hypothesis_settings.register_profile("dev", deadline=None)
_hypothesis_settings.load_profile("ci" if os.environ.get("CI") else "dev")

import pytest

from bondgraph import (
    C,
    GY,
    BondGraph,
    Df,
    I,
    OneJunction,
    R,
    Se,
    Sf,
    ZeroJunction,
)

RC_VALUES = {"R1": 1.0, "C1": 0.5, "R2": 2.0, "C2": 0.25}
MOTOR_VALUES = {"Ra": 2.0, "La": 0.1, "K": 0.5, "Jr": 0.02, "bm": 0.1}
MSD_VALUES = {"m": 1.5, "k": 0.8, "b": 0.3}


def rc_line(*, c1=True, r2=True, c2_effort_to=None, capacitor_order=("C1", "C2"), name="rc_line"):
    """Two-stage RC line (see the module docstring).

    Parameters
    ----------
    c1, r2 : bool
        Keep the first capacitor / the second resistor (with its junctions).
    c2_effort_to : str, optional
        Causality fixed by hand on the bond to C2 (the element its effort is
        imposed on), passed to :meth:`BondGraph.connect`.
    capacitor_order : tuple of str
        The order the capacitors are added in; SCAP visits storage elements in
        that order, so it decides which of two parallel capacitors stays integral.
    """
    values = {k: v for k, v in RC_VALUES.items() if (c1 or k != "C1") and (r2 or k != "R2")}
    bg = BondGraph(name, parameters=values)
    bg.add(Se("u"), OneJunction("J1"), R("R1"), ZeroJunction("J2"))
    if r2:
        bg.add(OneJunction("J3"), R("R2"), ZeroJunction("J4"))
    for cap in capacitor_order:
        if cap == "C1" and c1:
            bg.add(C("C1"))
        elif cap == "C2":
            bg.add(C("C2"))
    bg.connect("u", "J1")
    bg.connect("J1", "R1")
    bg.connect("J1", "J2")
    if c1:
        bg.connect("J2", "C1")
    last = "J2"
    if r2:
        bg.connect("J2", "J3")
        bg.connect("J3", "R2")
        bg.connect("J3", "J4")
        last = "J4"
    bg.connect(last, "C2", effort_to=c2_effort_to)
    return bg


def dc_motor(drive="voltage", *, name="dc_motor"):
    """DC motor driven by a voltage (``Se V``) or a current (``Sf i_s``) source."""
    if drive not in ("voltage", "current"):
        raise ValueError(f"drive must be 'voltage' or 'current' (got {drive!r})")
    bg = BondGraph(name, parameters=MOTOR_VALUES)
    source = Se("V") if drive == "voltage" else Sf("i_s")
    bg.add(source, OneJunction("Je"), R("Ra"), I("La"), GY("K"),
           OneJunction("Jm"), I("Jr"), R("bm"), Df("omega"))
    bg.connect(source.name, "Je")
    bg.connect("Je", "Ra")
    bg.connect("Je", "La")
    bg.connect("Je", "K")
    bg.connect("K", "Jm")
    bg.connect("Jm", "Jr")
    bg.connect("Jm", "bm")
    bg.connect("Jm", "omega")
    return bg


def mass_spring_damper(*, name="msd"):
    """Mass-spring-damper pushed by a force ``F``; ``v`` detects the velocity."""
    bg = BondGraph(name, parameters=MSD_VALUES)
    bg.add(Se("F"), OneJunction("J"), I("m"), C("k"), R("b"), Df("v"))
    bg.connect("F", "J")
    for element in ("m", "k", "b", "v"):
        bg.connect("J", element)
    return bg


def bond_between(bg, a, b):
    """The bond joining elements *a* and *b* (either direction)."""
    found = [bond for bond in bg.bonds.values() if {bond.tail, bond.head} == {a, b}]
    assert len(found) == 1, f"expected one bond between {a} and {b}, got {found}"
    return found[0]


#: Every textbook model whose causality SCAP assigns without conflict.
TEXTBOOK = {
    "rc_line": lambda: rc_line(),
    "rc_line_without_r2": lambda: rc_line(r2=False),
    "rc_line_without_r2_c2_first": lambda: rc_line(r2=False, capacitor_order=("C2", "C1")),
    "rc_line_without_c1": lambda: rc_line(c1=False),
    "rc_line_c2_forced_derivative": lambda: rc_line(c2_effort_to="C2"),
    "dc_motor_voltage": lambda: dc_motor("voltage"),
    "dc_motor_current": lambda: dc_motor("current"),
    "mass_spring_damper": lambda: mass_spring_damper(),
}


@pytest.fixture(scope="session")
def models():
    """The builders and helpers, for variants the other fixtures do not give."""
    return SimpleNamespace(
        rc_line=rc_line,
        dc_motor=dc_motor,
        mass_spring_damper=mass_spring_damper,
        bond_between=bond_between,
        textbook=dict(TEXTBOOK),
        rc_values=dict(RC_VALUES),
        motor_values=dict(MOTOR_VALUES),
        msd_values=dict(MSD_VALUES),
    )


@pytest.fixture
def rc_two_stage():
    """The two-stage RC line."""
    return rc_line()


@pytest.fixture
def rc_without_r2():
    """RC line without R2: C1 and C2 in parallel on J2."""
    return rc_line(r2=False)


@pytest.fixture
def rc_without_c1():
    """RC line without C1: R1 and R2 in series, an algebraic loop."""
    return rc_line(c1=False)


@pytest.fixture
def motor_voltage():
    """DC motor driven by the voltage source V."""
    return dc_motor("voltage")


@pytest.fixture
def motor_current():
    """DC motor driven by the current source i_s."""
    return dc_motor("current")


@pytest.fixture
def msd():
    """Mass-spring-damper pushed by F."""
    return mass_spring_damper()
