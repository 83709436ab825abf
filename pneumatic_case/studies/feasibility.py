"""Feasibility of a desired (y, K) trajectory, checked before any control.

The toolkit's inverse of the control model (:func:`pneumatic_case.cylinder.inversion_study.inverse_model`)
turns the desired position and stiffness, with their analytic derivatives,
into the chamber pressures (7) and the servo mass flows (14)-(15); the
controller's servovalve model (16) turns the flows into voltages.  The
trajectory is feasible when, all along it,

* the pressures stay within ``[P_E, P_S]`` (the valves can neither push a
  chamber above the supply nor pull it below the exhaust);
* each flow stays within the valve's capacity at that pressure: between the
  static characteristic's net flows at ``u = -u_max`` and ``u = +u_max``
  (:func:`pneumatic_case.bench.servovalve.static_flows`, gas at ``T_S``);
* the voltages of (16), unsaturated, stay within ``[-u_max, u_max]``;
* the position stays within the stroke ``[-l/2, l/2]``.

The control model omits dry friction, so the required pressures are those
of a frictionless load (friction shifts them by about ``F_f / S_X``, some
0.2 bar at the 15 N static level); the flows use the polytropic model at
``T_S``.  Both are what the controller itself assumes.

Examples
--------
>>> from pneumatic_case.bench.scenarios import figure7
>>> result = feasibility(figure7())
>>> result.feasible, result.t.size
(True, 5001)
>>> 2.0 < result.margins["P_P"]["min"] / 1e5 < result.margins["P_P"]["max"] / 1e5 < 7.0
True
"""

from dataclasses import dataclass

import numpy as np

from inversion.inverse import InverseEvaluation

from ..cylinder.inversion_study import inverse_model
from ..cylinder.parameters import CylinderParameters
from ..bench.servovalve import fit_polynomial_model, static_flows

__all__ = ["Violation", "FeasibilityResult", "feasibility", "plot_feasibility"]

#: Quantities checked, in report order, with their unit.
QUANTITIES = (("y", "m"), ("P_P", "Pa"), ("P_N", "Pa"), ("q_P", "kg/s"), ("q_N", "kg/s"),
              ("u_P", "V"), ("u_N", "V"))

# display unit: (scale from SI, label, format)
_DISPLAY = {"m": (1e3, "mm", ".2f"), "Pa": (1e-5, "bar", ".3f"), "kg/s": (1e3, "g/s", ".3f"), "V": (1.0, "V", ".2f")}

_NAMES = {"low": {"y": "-l/2", "P_P": "P_E", "P_N": "P_E", "q_P": "the outflow capacity",
                  "q_N": "the outflow capacity", "u_P": "-u_max", "u_N": "-u_max"},
          "high": {"y": "l/2", "P_P": "P_S", "P_N": "P_S", "q_P": "the inflow capacity",
                   "q_N": "the inflow capacity", "u_P": "u_max", "u_N": "u_max"}}


def _show(value, unit):
    scale, label, fmt = _DISPLAY[unit]
    return f"{value * scale:{fmt}} {label}"


@dataclass(frozen=True)
class Violation:
    """One bound left by a required quantity.

    Attributes
    ----------
    quantity : str
        ``'y'``, ``'P_P'``, ``'P_N'``, ``'q_P'``, ``'q_N'``, ``'u_P'`` or ``'u_N'``.
    bound : str
        ``'low'`` or ``'high'``.
    limit : float
        The bound (SI); for flows the capacity at the worst instant.
    worst : float
        The required value at the worst instant (SI).
    excess : float
        How far beyond the bound (SI, > 0).
    unit : str
        SI unit of the quantity.
    t_worst, t_first, t_last : float
        Worst instant, first and last instants out of bounds (s).
    fraction : float
        Fraction of the samples out of bounds.

    Examples
    --------
    >>> v = Violation("P_P", "high", 7e5, 7.5e5, 0.5e5, "Pa", 1.2, 1.0, 1.4, 0.08)
    >>> print(v)
    P_P above P_S (7.000 bar) by 0.500 bar: 7.500 bar at t = 1.200 s (out of bounds from 1.000 to 1.400 s, 8.0 % of samples)
    """

    quantity: str
    bound: str
    limit: float
    worst: float
    excess: float
    unit: str
    t_worst: float
    t_first: float
    t_last: float
    fraction: float

    def __str__(self):
        side = "below" if self.bound == "low" else "above"
        name = _NAMES[self.bound].get(self.quantity, self.bound)
        return (f"{self.quantity} {side} {name} ({_show(self.limit, self.unit)}) by {_show(self.excess, self.unit)}: "
                f"{_show(self.worst, self.unit)} at t = {self.t_worst:.3f} s (out of bounds from "
                f"{self.t_first:.3f} to {self.t_last:.3f} s, {100 * self.fraction:.1f} % of samples)")

    def as_dict(self):
        """JSON-ready dictionary (SI values)."""
        return {"quantity": self.quantity, "bound": self.bound, "limit": self.limit, "worst": self.worst,
                "excess": self.excess, "unit": self.unit, "t_worst": self.t_worst, "t_first": self.t_first,
                "t_last": self.t_last, "fraction": self.fraction}


class FeasibilityResult:
    """What a desired trajectory requires of the bench, and whether it can.

    Built by :func:`feasibility`.

    Attributes
    ----------
    scenario : Scenario
    params : CylinderParameters
    t : numpy.ndarray
        The time grid (s).
    signals : dict of str to numpy.ndarray
        Desired ``y, v, a, j, K, dK``; required ``P_P, P_N`` (Pa), ``q_P, q_N``
        (kg/s), ``u_P, u_N`` (V, unsaturated); the valve capacities
        ``q_P_max, q_P_min, q_N_max, q_N_min`` (kg/s, net flows at
        ``u = +u_max`` and ``u = -u_max`` at the required pressure).
    limits : dict of str to (low, high)
        Bounds of each quantity (floats, or arrays for the flows).
    margins : dict of str to dict
        Per quantity: ``min``, ``max`` of the required values and
        ``margin_low``, ``margin_high``, the smallest distance to each bound
        (SI; negative when the bound is violated); flows also have
        ``utilisation``, the largest fraction of the capacity in use.
    violations : list of Violation
        Empty when the trajectory is feasible.
    """

    def __init__(self, scenario, params, t, signals, limits, margins, violations):
        self.scenario = scenario
        self.params = params
        self.t = t
        self.signals = signals
        self.limits = limits
        self.margins = margins
        self.violations = violations

    def __getitem__(self, name):
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"{name!r} (known: {', '.join(self.signals)})") from None

    @property
    def feasible(self):
        """True when no bound is violated."""
        return not self.violations

    def as_dict(self):
        """Margins and violations, JSON-ready (no arrays)."""
        return {"scenario": self.scenario.name, "feasible": self.feasible, "n_samples": int(self.t.size),
                "margins": {k: dict(v) for k, v in self.margins.items()},
                "violations": [v.as_dict() for v in self.violations]}

    def __str__(self):
        lines = [f"Feasibility of {self.scenario.name!r} ({self.t.size} samples, "
                 f"{self.t[0]:.3f} to {self.t[-1]:.3f} s): "
                 + ("feasible" if self.feasible else f"NOT feasible, {len(self.violations)} violation(s)")]
        for name, unit in QUANTITIES:
            m = self.margins[name]
            text = (f"  {name:<4} required in [{_show(m['min'], unit)}, {_show(m['max'], unit)}]; "
                    f"margins {_show(m['margin_low'], unit)} (low), {_show(m['margin_high'], unit)} (high)")
            if "utilisation" in m:
                use = m["utilisation"]
                text += (f"; up to {100 * use:.0f} % of the valve capacity" if np.isfinite(use)
                         else "; beyond the valve capacity (none left in that direction)")
            lines.append(text)
        for v in self.violations:
            lines.append(f"  violation: {v}")
        return "\n".join(lines)

    def __repr__(self):
        return (f"<FeasibilityResult {self.scenario.name!r}: "
                + ("feasible>" if self.feasible else f"{len(self.violations)} violation(s)>"))

    def plot(self, fig=None):
        """Plot the required pressures, flows and voltages with their bounds (see :func:`plot_feasibility`)."""
        return plot_feasibility([self], fig=fig)


def _numeric_parameters(params):
    from ..cylinder.models import CONTROL_PARAMETERS

    return params.numeric(CONTROL_PARAMETERS)


def _violation(name, unit, record, limit):
    return Violation(quantity=name, bound=record["bound"], limit=float(limit), worst=record["worst"],
                     excess=record["excess"], unit=unit, t_worst=record["t_worst"], t_first=record["t_first"],
                     t_last=record["t_last"], fraction=record["fraction"])


def feasibility(scenario, params=None, valve_model=None, *, step=1e-3):
    """Check what a desired trajectory requires against the bench's limits.

    Parameters
    ----------
    scenario : Scenario
        Desired position (C^3) and stiffness (C^0 with a piecewise derivative);
        its ``evaluate`` gives the analytic derivatives.
    params : CylinderParameters, optional
    valve_model : PolynomialValveModel, optional
        Model (16) for the voltages (default: :func:`fit_polynomial_model` of *params*).
    step : float, optional
        Time step of the grid (s), 1 ms by default.

    Returns
    -------
    FeasibilityResult

    Raises
    ------
    TrajectoryError
        If *step* is not positive.

    Examples
    --------
    A stiffness beyond what 7 bar can give is infeasible, and the result
    says where and by how much:

    >>> from dataclasses import replace
    >>> from inversion.trajectories import constant
    >>> from pneumatic_case.bench.scenarios import figure7
    >>> stiff = replace(figure7(), name="stiff", K=constant(20000.0))
    >>> result = feasibility(stiff)
    >>> result.feasible, {"P_P", "P_N"} <= {v.quantity for v in result.violations}
    (False, True)
    >>> worst = next(v for v in result.violations if v.quantity == "P_P")
    >>> worst.bound, round(worst.limit / 1e5, 1), worst.excess > 1e6
    ('high', 7.0, True)
    """
    from bondgraph.arguments import require_instance

    from ..bench.scenarios import Scenario

    require_instance(scenario, Scenario, "feasibility: scenario", expected="a Scenario")
    p = params if params is not None else CylinderParameters()
    valve = valve_model if valve_model is not None else fit_polynomial_model(p)
    t = scenario.times(step)
    d = scenario.evaluate(t)
    f = inverse_model().to_numpy(parameters=_numeric_parameters(p))
    out = f(d["y"], d["v"], d["a"], d["j"], d["K"], d["dK"])
    n = t.size
    signals = {k: np.broadcast_to(np.asarray(d[k], dtype=float), (n,)).copy()
               for k in ("y", "v", "a", "j", "K", "dK")}
    for side in ("P", "N"):
        P = np.broadcast_to(np.asarray(out[f"P_{side}"], dtype=float), (n,)).copy()
        q = np.broadcast_to(np.asarray(out[f"q_{side}"], dtype=float), (n,)).copy()
        q_in, q_out = static_flows(p.u_max, P, p.T_S, p)
        q_hi = np.asarray(q_in - q_out, dtype=float)
        q_in, q_out = static_flows(-p.u_max, P, p.T_S, p)
        q_lo = np.asarray(q_in - q_out, dtype=float)
        signals[f"P_{side}"] = P
        signals[f"q_{side}"] = q
        signals[f"q_{side}_max"] = q_hi
        signals[f"q_{side}_min"] = q_lo
        signals[f"u_{side}"] = np.asarray(valve.voltage(q, P, clip=False, guard=False), dtype=float)

    scalar_limits = {"y": (-p.l / 2, p.l / 2), "P_P": (p.P_E, p.P_S), "P_N": (p.P_E, p.P_S),
                     "u_P": (-p.u_max, p.u_max), "u_N": (-p.u_max, p.u_max)}
    limits = dict(scalar_limits)
    units = dict(QUANTITIES)
    evaluation = InverseEvaluation(t, signals)
    found = {}
    for record in evaluation.check_limits(scalar_limits):
        found.setdefault(record["name"], []).append(_violation(record["name"], units[record["name"]], record,
                                                               record["limit"]))
    # Flows: pressure-dependent capacity, checked as the excess over it.
    excess = {}
    for side in ("P", "N"):
        name = f"q_{side}"
        q, q_hi, q_lo = signals[name], signals[f"{name}_max"], signals[f"{name}_min"]
        limits[name] = (q_lo, q_hi)
        excess[f"{name}:low"] = q_lo - q
        excess[f"{name}:high"] = q - q_hi
    overflow = InverseEvaluation(t, excess)
    for record in overflow.check_limits({key: (None, 0.0) for key in excess}):
        name, bound = record["name"].split(":")
        i = int(np.argmin(np.abs(t - record["t_worst"])))
        q_lo, q_hi = limits[name]
        limit = q_lo[i] if bound == "low" else q_hi[i]
        record = dict(record, bound=bound, worst=float(signals[name][i]))
        found.setdefault(name, []).append(_violation(name, units[name], record, limit))

    margins = {}
    for name, _ in QUANTITIES:
        values = signals[name]
        low, high = limits[name]
        entry = {"min": float(values.min()), "max": float(values.max()),
                 "margin_low": float(np.min(values - low)), "margin_high": float(np.min(high - values))}
        if name.startswith("q_"):
            use = np.where(values >= 0, values / np.where(high > 0, high, np.inf),
                           values / np.where(low < 0, low, -np.inf))
            # a bound of the wrong sign (no capacity at all) counts as full use when the flow is nonzero
            use = np.where((values > 0) & (high <= 0) | (values < 0) & (low >= 0), np.inf, use)
            entry["utilisation"] = float(np.max(use))
        margins[name] = entry
    violations = [v for name, _ in QUANTITIES for v in found.get(name, [])]
    return FeasibilityResult(scenario, p, t, signals, limits, margins, violations)


def plot_feasibility(results, *, fig=None):
    """Required pressures, flows and voltages with their bounds, one column per result.

    Parameters
    ----------
    results : FeasibilityResult or sequence of FeasibilityResult
    fig : matplotlib.figure.Figure, optional
        Figure to draw into (default: a new one, not attached to pyplot).

    Returns
    -------
    matplotlib.figure.Figure
        Rows: pressures (bar) with ``[P_E, P_S]``, flows (g/s) with the
        valve capacities, voltages (V) with ``+-u_max``; the worst instant of
        each violation is marked with a red cross.
    """
    from matplotlib.figure import Figure

    if isinstance(results, FeasibilityResult):
        results = [results]
    results = list(results)
    ncol = len(results)
    if fig is None:
        fig = Figure(figsize=(6.0 * ncol + 1.0, 9.0), layout="constrained")
    axes = fig.subplots(3, ncol, sharex="col", squeeze=False)
    colours = {"P": "tab:blue", "N": "tab:orange"}
    for col, res in enumerate(results):
        p, t, s = res.params, res.t, res.signals
        ax_p, ax_q, ax_u = axes[:, col]
        for side in ("P", "N"):
            c = colours[side]
            ax_p.plot(t, s[f"P_{side}"] / 1e5, color=c, label=f"$P_{side}$ required")
            ax_q.plot(t, s[f"q_{side}"] * 1e3, color=c, label=f"$q_{side}$ required")
            ax_q.plot(t, s[f"q_{side}_max"] * 1e3, color=c, ls="--", lw=1.0,
                      label=f"capacity at $P_{side}$ ($u=\\pm u_{{max}}$)")
            ax_q.plot(t, s[f"q_{side}_min"] * 1e3, color=c, ls="--", lw=1.0)
            ax_u.plot(t, s[f"u_{side}"], color=c, label=f"$u_{side}$ from (16)")
        for value, label in ((p.P_E, "$P_E$"), (p.P_S, "$P_S$")):
            ax_p.axhline(value / 1e5, color="k", ls=":", lw=1.2)
            ax_p.annotate(label, (t[-1], value / 1e5), xytext=(-18, 3), textcoords="offset points", fontsize=9)
        for value in (-p.u_max, p.u_max):
            ax_u.axhline(value, color="k", ls=":", lw=1.2)
        ax_u.annotate(f"$\\pm u_{{max}}$ = {p.u_max:g} V", (t[-1], -p.u_max), xytext=(-90, 4),
                      textcoords="offset points", fontsize=9)
        scale = {"P_P": (ax_p, 1e-5), "P_N": (ax_p, 1e-5), "q_P": (ax_q, 1e3), "q_N": (ax_q, 1e3),
                 "u_P": (ax_u, 1.0), "u_N": (ax_u, 1.0)}
        marked = False
        for v in res.violations:
            if v.quantity in scale:
                ax, k = scale[v.quantity]
                ax.plot([v.t_worst], [v.worst * k], "rx", ms=9, mew=2,
                        label=None if marked else "worst violation")
                marked = True
        status = "feasible" if res.feasible else f"{len(res.violations)} violation(s)"
        ax_p.set_title(f"{res.scenario.name}: required pressures ({status})")
        ax_q.set_title(f"{res.scenario.name}: required mass flows and valve capacity")
        ax_u.set_title(f"{res.scenario.name}: required voltages (unsaturated)")
        ax_p.set_ylabel("pressure (bar, abs.)")
        ax_q.set_ylabel("mass flow (g/s)")
        ax_u.set_ylabel("voltage (V)")
        ax_u.set_xlabel("time (s)")
        lo = min(p.P_E, res.margins["P_P"]["min"], res.margins["P_N"]["min"]) / 1e5
        hi = max(p.P_S, res.margins["P_P"]["max"], res.margins["P_N"]["max"]) / 1e5
        ax_p.set_ylim(lo - 0.4, hi + 0.25 * (hi - lo))
        flows = np.concatenate([s[k] for k in ("q_P", "q_N", "q_P_max", "q_P_min", "q_N_max", "q_N_min")]) * 1e3
        q_lo, q_hi = float(flows.min()), float(flows.max())
        ax_q.set_ylim(q_lo - 0.05 * (q_hi - q_lo), q_hi + 0.35 * (q_hi - q_lo))
        volts = np.concatenate([s["u_P"], s["u_N"], [-p.u_max, p.u_max]])
        u_lo, u_hi = float(volts.min()), float(volts.max())
        ax_u.set_ylim(u_lo - 0.07 * (u_hi - u_lo), u_hi + 0.22 * (u_hi - u_lo))
        for ax in (ax_p, ax_q, ax_u):
            ax.grid(True, alpha=0.3)
            ax.legend(loc="upper left", fontsize=8, ncol=2 if ax is ax_q else 3)
    return fig
