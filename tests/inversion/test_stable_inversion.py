"""Stable (non-causal) inversion of non-minimum-phase models, replayed through hand-written ODEs.

* A bridge (lattice) network: ``vout = vA - vB`` across two RC arms, one
  R-then-C and one C-then-R.  By hand ``G(s) = 1/(1 + t1 s) - t2 s/(1 + t2 s)``
  with ``t1 = R1 C1``, ``t2 = R2 C2``: the zeros ``1 - t1 t2 s**2 = 0``, at
  ``+-1/sqrt(t1 t2)``, one stable and one unstable (linear zero dynamics, both
  kinds of mode in the split).
* The boost converter of ``test_operating_point`` (nonlinear zero dynamics:
  the boundary-value solve).

The forward simulations here are written from the circuit laws, not from the
toolkit's state equations.
"""

import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import inversion
from bondgraph import C, BondGraph, De, OneJunction, R, Se, ZeroJunction
from bondgraph.exceptions import InversionError
from inversion.stable_inversion import DivergenceWarning
from inversion.trajectories import rest_to_rest

from .test_operating_point import boost, msd, tanks

BRIDGE = {"R1": 1.0, "C1": 0.5, "R2": 2.0, "C2": 2.0}


def bridge():
    bg = BondGraph("bridge", parameters=BRIDGE)
    bg.add(Se("V"), ZeroJunction("top"), OneJunction("arm_a"), R("R1", parameter="R1"), ZeroJunction("A"),
           C("C1", parameter="C1"), OneJunction("arm_b"), C("C2", parameter="C2"), ZeroJunction("B"),
           R("R2", parameter="R2"), OneJunction("meter"), De("vout"))
    for a, b in [("V", "top"), ("top", "arm_a"), ("arm_a", "R1"), ("arm_a", "A"), ("A", "C1"),
                 ("top", "arm_b"), ("arm_b", "C2"), ("arm_b", "B"), ("B", "R2"), ("A", "meter"),
                 ("meter", "B"), ("meter", "vout")]:
        bg.connect(a, b)
    return bg


def replay_bridge(time, V):
    """The bridge from its circuit laws: C1 vA' = (V - vA)/R1; C2 (V - vB)' = vB/R2; vout = vA - vB."""
    p = BRIDGE

    def rhs(t, x):
        qa, qb = x   # charge of C1 (vA = qa/C1); of C2 (V - vB = qb/C2)
        v = np.interp(t, time, V)
        return [(v - qa / p["C1"]) / p["R1"], (v - qb / p["C2"]) / p["R2"]]

    v0 = V[0]
    sol = solve_ivp(rhs, (time[0], time[-1]), [p["C1"] * v0, p["C2"] * v0], t_eval=time, rtol=1e-10,
                    atol=1e-12, max_step=float(np.diff(time).max()))
    qa, qb = sol.y
    return qa / p["C1"] - (V - qb / p["C2"])


def test_bridge_zeros_by_hand():
    inv = inversion.invert(bridge(), ["V"], ["vout"])
    point = inv.operating_point({"vout": 0.0})
    zero = 1 / np.sqrt(BRIDGE["R1"] * BRIDGE["C1"] * BRIDGE["R2"] * BRIDGE["C2"])
    assert sorted(point.eigenvalues.real) == pytest.approx([-zero, zero])
    assert point.minimum_phase is False


def test_bridge_stable_inverse_replays_within_one_percent_and_the_causal_one_diverges():
    inv = inversion.invert(bridge(), ["V"], ["vout"])
    move = rest_to_rest(0.0, 3.0, 0.0, 1.0, smoothness=3)
    time = np.linspace(-12.0, 15.0, 5401)
    ev = inv.evaluate({"vout": move}, time, zero_dynamics="stable")
    V = ev["V"]
    assert np.all(np.isfinite(V)) and np.abs(V).max() < 5.0          # bounded
    assert abs(V[np.searchsorted(time, -0.5)]) > 1e-2                  # pre-actuation
    error = np.abs(replay_bridge(time, V) - move(time)).max()
    assert error < 0.01 * 1.0, error
    with pytest.warns(DivergenceWarning, match="non-minimum phase"):
        causal = inv.evaluate({"vout": move}, time[time >= -1.0], z0={"q_C1": 0.0, "q_C2": 0.0})
    assert np.abs(causal["V"]).max() > 100.0                           # e^t from the unstable zero


def test_boost_stable_inverse_replays_within_one_percent():
    inv = inversion.invert(boost(), ["d"], ["v"])
    move = rest_to_rest(0.0, 5e-3, 18.0, 24.0, smoothness=3)
    time = np.linspace(-3e-3, 8e-3, 1101)
    ev = inv.evaluate({"v": move}, time, zero_dynamics="stable")
    d = ev["d"]
    assert 0.0 < d.min() and d.max() < 1.0
    assert d[time < 0].max() > 1 - 12 / 18 + 1e-3                      # pre-actuation
    Vs, L, Cap, Rl = 12.0, 1e-3, 1e-4, 10.0

    def rhs(t, x):   # the converter averaged over a switching period: L i' = Vs - (1 - d) v, C v' = (1 - d) i - v/R
        i, v = x
        duty = np.interp(t, time, d)
        return [(Vs - (1 - duty) * v) / L, ((1 - duty) * i - v / Rl) / Cap]

    sol = solve_ivp(rhs, (time[0], time[-1]), [18.0**2 / (Rl * Vs), 18.0], t_eval=time, rtol=1e-10,
                    atol=1e-12, max_step=1e-5)
    error = np.abs(sol.y[1] - move(time)).max()
    assert error < 0.01 * 6.0, error
    with pytest.warns(DivergenceWarning, match=r"\+4\.44e\+03 1/s"):   # Rl Vs^2/(L V^2) at 18 V
        inv.evaluate({"v": move}, np.linspace(-1e-3, 0.0, 11), z0={"p_coil": L * 18.0**2 / (Rl * Vs)})


def test_minimum_phase_stable_equals_causal_from_the_equilibrium():
    inv = inversion.invert(tanks(), ["Q"], ["h1"])
    move = rest_to_rest(0.0, 2.0, 0.6, 0.9, smoothness=2)
    time = np.linspace(0.0, 12.0, 601)
    stable = inv.evaluate({"h1": move}, time, zero_dynamics="stable")
    with warnings.catch_warnings():
        warnings.simplefilter("error", DivergenceWarning)   # minimum phase: no warning
        causal = inv.evaluate({"h1": move}, time, z0={"q_tank2": 0.5 * 0.6 / 3.0})
    assert np.abs(stable["Q"] - causal["Q"]).max() < 1e-6


def test_stable_inversion_refusals():
    inv = inversion.invert(msd(), ["F"], ["v"])
    move = rest_to_rest(0.0, 1.0, 0.0, 0.0, smoothness=2)
    with pytest.raises(InversionError, match="integrator"):
        inv.evaluate({"v": move}, np.linspace(0.0, 2.0, 21), zero_dynamics="stable")
    with pytest.raises(InversionError, match="zero_dynamics must be"):
        inv.evaluate({"v": move}, np.linspace(0.0, 2.0, 21), zero_dynamics="backward")


def test_stable_inversion_with_a_known_supply():
    inv = inversion.invert(boost(known_supply=True), ["d"], ["v"])
    move = rest_to_rest(0.0, 1e-3, 20.0, 30.0, smoothness=3)
    time = np.linspace(-2.5e-3, 3e-3, 551)
    ev = inv.evaluate({"v": move, "Vin": 15.0}, time, zero_dynamics="stable")
    assert ev["d"][0] == pytest.approx(1 - 15.0 / 20.0, rel=1e-4)   # the two equilibria, by hand
    assert ev["d"][-1] == pytest.approx(1 - 15.0 / 30.0, rel=1e-6)
    assert ev["p_coil"][-1] == pytest.approx(1e-3 * 30.0**2 / (10.0 * 15.0), rel=1e-6)
