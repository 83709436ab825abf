"""Figure for the docs: stable inversion of a boost converter (docs/images/stable_inversion.png).

The output voltage of a boost converter, commanded through the duty cycle,
is non-minimum phase: the coil current is an unstable zero dynamics (a zero
at ``+Rl Vs**2 / (L V**2)``, 4.4e3 1/s at 18 V).  The figure shows, for a
move 18 V -> 24 V in 1 ms:

* the duty cycle of the stable (non-causal) inverse, which starts before the
  output moves, and of the causal inverse, integrated forward from the
  initial equilibrium, which leaves [0, 1] within half a millisecond;
* the output voltage when each duty cycle is fed open loop to the converter
  (its averaged circuit laws, written here), against the desired one.

Usage::

    PYTHONPATH=. python examples/stable_inversion.py [-o docs/images/stable_inversion.png]
"""

import argparse
import warnings

import numpy as np
from scipy.integrate import solve_ivp

import inversion
from bondgraph import C, MTF, BondGraph, De, I, OneJunction, R, Se, ZeroJunction
from bondgraph.files import check_output_path
from inversion.stable_inversion import DivergenceWarning
from inversion.trajectories import rest_to_rest

VALUES = {"Vs": 12.0, "L": 1e-3, "Cap": 1e-4, "Rl": 10.0}


def boost():
    bg = BondGraph("boost", parameters=VALUES)
    bg.add(Se("source", value="Vs", inputs=[]), OneJunction("J1"), I("coil", parameter="L"),
           MTF("switch", parameter="1 - d", inputs=["d"]), ZeroJunction("J2"),
           C("capacitor", parameter="Cap"), R("load", parameter="Rl"), De("v"))
    for a, b in [("source", "J1"), ("J1", "coil"), ("J1", "switch"), ("switch", "J2"),
                 ("J2", "capacitor"), ("J2", "load"), ("J2", "v")]:
        bg.connect(a, b)
    return bg


def replay(time, duty, v0):
    """Open loop through the averaged converter: L i' = Vs - (1 - d) v, C v' = (1 - d) i - v/R."""
    Vs, L, Cap, Rl = (VALUES[k] for k in ("Vs", "L", "Cap", "Rl"))

    def rhs(t, x):
        d = np.interp(t, time, duty)
        return [(Vs - (1 - d) * x[1]) / L, ((1 - d) * x[0] - x[1] / Rl) / Cap]

    sol = solve_ivp(rhs, (time[0], time[-1]), [v0**2 / (Rl * Vs), v0], t_eval=time, rtol=1e-9,
                    atol=1e-12, max_step=float(np.diff(time).max()))
    return sol.y[1]


def causal_breakdown(inv, move, time, p0):
    """When the causal zero dynamics, from the initial equilibrium, have lost 80 % of the coil current."""
    from inversion.zero_dynamics import NumericZeroDynamics

    zd = NumericZeroDynamics(inv)

    def rate(t, z):
        return [float(r) for r in zd.rate_at(z, {(n, k): move(t, derivative=k) for n, k in zd.signals}, t)]

    def collapsed(t, z):
        return z[0] - 0.2 * p0

    collapsed.terminal = True
    sol = solve_ivp(rate, (time[0], time[-1]), [p0], events=collapsed, rtol=1e-9, atol=1e-12)
    return sol.t_events[0][0] if sol.t_events[0].size else time[-1]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", default="docs/images/stable_inversion.png")
    args = parser.parse_args(argv)
    check_output_path(args.output, what="-o")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pneumatic_case.figures import save_figure

    inv = inversion.invert(boost(), ["d"], ["v"])
    move = rest_to_rest(0.0, 1e-3, 18.0, 24.0, smoothness=3)
    time = np.linspace(-2.5e-3, 3e-3, 2201)
    stable = inv.evaluate({"v": move}, time, zero_dynamics="stable")
    v_stable = replay(time, stable["d"], 18.0)
    p0 = VALUES["L"] * 18.0**2 / (VALUES["Rl"] * 12.0)   # the coil's momentum at the initial equilibrium
    window = time[time <= causal_breakdown(inv, move, time, p0)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DivergenceWarning)
        causal = inv.evaluate({"v": move}, window, z0={"p_coil": p0})
    v_causal = replay(window, np.clip(causal["d"], 0.0, 1.0), 18.0)
    error = np.abs(v_stable - move(time)).max()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7.5, 6.0), sharex=True)
    ms = 1e3
    top.plot(time * ms, stable["d"], label="stable inverse (non-causal)")
    top.plot(window * ms, causal["d"], "--", label="causal inverse (diverges)")
    top.axvspan(0.0, 1.0, color="0.92", zorder=0)
    top.set_ylim(0.0, 1.0)
    top.set_ylabel("duty cycle d")
    top.legend(loc="upper left")
    top.set_title("Boost converter 18 V -> 24 V: zero at +4.4e3 1/s (the coil)")
    bottom.plot(time * ms, move(time), "k", lw=3, alpha=0.3, label="desired v")
    bottom.plot(time * ms, v_stable, label=f"replay of the stable inverse (max error {error:.1e} V)")
    bottom.plot(window * ms, v_causal, "--", label="replay of the causal inverse (d clipped to [0, 1])")
    bottom.axvspan(0.0, 1.0, color="0.92", zorder=0)
    bottom.set_xlabel("time (ms)")
    bottom.set_ylabel("output voltage v (V)")
    bottom.legend(loc="center right")
    fig.tight_layout()
    save_figure(fig, args.output)
    print(f"wrote {args.output}: replay error of the stable inverse {error:.2e} V (step 6 V)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
