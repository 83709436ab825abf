"""Sensitivities of inverse inputs to parameters against central finite differences of evaluate.

Non-flat models (the sensitivity flows through the zero dynamics): the
collocated two tanks, the three tanks (MIMO), the valve-drained tanks of the
examples (a square root in the law) and the buckling spring (a cubic law).
"""

import pathlib

import numpy as np
import pytest
import sympy

import inversion
from bondgraph import load
from bondgraph.exceptions import InversionError
from inversion.sensitivity import describe_ranking, partial_derivatives, rank_parameters
from inversion.trajectories import rest_to_rest

from .test_operating_point import buckling, tanks, three_tanks

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"


def finite_difference(inv, trajectories, time, z0, name, *, step=1e-4):
    value = inv.graph.parameters[name]
    h = step * abs(value)
    up = inv.evaluate(trajectories, time, z0=z0, parameters={name: value + h})
    down = inv.evaluate(trajectories, time, z0=z0, parameters={name: value - h})
    return {u: (up[u] - down[u]) / (2 * h) for u in inv.inputs}


CASES = {
    "tanks": (lambda: inversion.invert(tanks(), ["Q"], ["h1"]),
              {"h1": rest_to_rest(0.5, 2.5, 0.6, 1.1, smoothness=2)}, {"q_tank2": 0.1}, ["A2", "R12", "R2"]),
    "three_tanks": (lambda: inversion.invert(three_tanks()[0], ["Q1", "Q3"], ["h1", "h3"]),
                    {"h1": rest_to_rest(0.0, 2.0, 1.0, 1.4, smoothness=2), "h3": 0.5}, {"q_tank2": 0.3},
                    ["A2", "Ra", "Rb", "R1"]),
    "tanks_valve": (lambda: inversion.invert(load(EXAMPLES / "tanks_valve.toml"), ["u"], ["h2"]),
                    {"h2": rest_to_rest(0.0, 3.0, 0.2, 0.3, smoothness=2)}, {"q_tank1": 1.0},
                    ["A1", "A2", "a", "Q0"]),
    "buckling": (lambda: inversion.invert(buckling(), ["F"], ["v"]),
                 {"v": rest_to_rest(0.0, 1.0, 0.0, 0.4, smoothness=2)}, {"q_spring": 0.8}, ["a", "r", "m"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_sensitivities_agree_with_central_differences(case):
    build, trajectories, z0, names = CASES[case]
    inv = build()
    assert not inv.is_flat
    time = np.linspace(0.0, 4.0, 81)
    ev = inv.evaluate(trajectories, time, z0=z0, sensitivities=names)
    for name in names:
        fd = finite_difference(inv, trajectories, time, z0, name)
        for u in inv.inputs:
            ours = ev.sensitivities[u][name]
            scale = max(np.abs(fd[u]).max(), 1e-12)
            assert np.abs(ours - fd[u]).max() <= 1e-3 * scale, (case, u, name, np.abs(ours - fd[u]).max(), scale)


def test_the_zero_dynamics_carry_part_of_the_sensitivity():
    # Q = A1 h1' + (h1 - q2/A2)/R12 has no explicit dependence on R2: all of dQ/dR2 is through q2
    build, trajectories, z0, _ = CASES["tanks"]
    inv = build()
    assert partial_derivatives(inv, ["R2"])["Q"]["R2"] == 0
    assert partial_derivatives(inv, ["R12"])["Q"]["R12"] == sympy.diff(inv.inputs["Q"], sympy.Symbol("R12"))
    time = np.linspace(0.0, 4.0, 41)
    ev = inv.evaluate(trajectories, time, z0=z0, sensitivities=["R2"])
    assert np.abs(ev.sensitivities["Q"]["R2"]).max() > 1e-3


def test_ranking_and_refusals():
    build, trajectories, z0, names = CASES["tanks_valve"]
    inv = build()
    time = np.linspace(0.0, 4.0, 41)
    ev = inv.evaluate(trajectories, time, z0=z0, sensitivities=names)
    ranking = rank_parameters(ev, inv.graph.parameters)
    assert [r[1] for r in ranking][0] == "a"      # u = (A2 h2' + h2/R2)/(a sqrt(...)): exactly -1 in a
    assert ranking[0][2] == pytest.approx(1.0, rel=1e-9)
    assert describe_ranking(ranking).splitlines()[1].startswith("  u: a 1 (1 % error in a moves u by 1 %)")
    with pytest.raises(InversionError, match="'nope'|nope is not a parameter"):
        inv.evaluate(trajectories, time, z0=z0, sensitivities=["nope"])
    with pytest.raises(InversionError, match="list of parameter names"):
        inv.evaluate(trajectories, time, z0=z0, sensitivities="a")
    with pytest.raises(InversionError, match="causal"):
        inv.evaluate(trajectories, time, zero_dynamics="stable", sensitivities=["a"])
