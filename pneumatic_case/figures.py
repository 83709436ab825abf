"""Figures of the case study, drawn with matplotlib (no display) and saved as PNG.

Each ``*_figure`` function returns a :class:`matplotlib.figure.Figure` that is
not attached to pyplot (so nothing is ever shown and no global state is
touched); :func:`save_figure` writes one atomically and
:func:`write_figures` writes the whole set:

* ``valve_fit.png`` -- the servovalve's static characteristic against the
  polynomial model (16), and the fit error;
* ``feasibility.png`` -- what both scenarios require (pressures, flows,
  voltages) against the bench's limits;
* ``fig7_closed_loop.png``, ``fig8_closed_loop.png`` -- the paper's panels
  for each closed-loop run: position and stiffness tracking and errors,
  pressures and inputs;
* ``open_loop_drift.png`` -- the open-loop inverse (feedforward only)
  against the closed loop.

Examples
--------
>>> fig = valve_fit_figure()
>>> [ax.get_xlabel() for ax in fig.axes]
['chamber pressure P (bar, abs.)', 'chamber pressure P (bar, abs.)']
"""

import io
import os

import numpy as np

from bondgraph.files import write_atomic

from .studies.feasibility import plot_feasibility
from .cylinder.parameters import CylinderParameters
from .bench.servovalve import fit_polynomial_model, net_mass_flow

__all__ = [
    "PAPER_BOUNDS",
    "save_figure",
    "figure_files",
    "valve_fit_figure",
    "feasibility_figure",
    "closed_loop_figure",
    "open_loop_drift_figure",
    "write_figures",
]

#: The paper's published error bounds (section 7): position (m), stiffness (N/m).
PAPER_BOUNDS = {"position_m": 2.5e-3, "stiffness_N_per_m": 45.0}


def _figure(width, height):
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def save_figure(fig, path, *, dpi=110):
    """Write *fig* as a PNG to *path* atomically (temporary file, then ``os.replace``).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or os.PathLike
        Destination; its directory must exist.
    dpi : int, optional

    Returns
    -------
    str
        The path written.
    """
    from matplotlib.figure import Figure

    from bondgraph.arguments import require_instance, require_path
    from bondgraph.files import OutputPathError

    require_instance(fig, Figure, "save_figure: fig", expected="a matplotlib Figure")
    path = require_path(path, "save_figure: path", error=OutputPathError)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    write_atomic(path, buffer.getvalue())  # the project's output policy (bondgraph.files)
    return path


def figure_files(scenario_names=("fig7", "fig8")):
    """The file names :func:`write_figures` may write for runs of *scenario_names* (checked before a job).

    Examples
    --------
    >>> figure_files(["fig7"])
    ['valve_fit.png', 'feasibility.png', 'fig7_closed_loop.png', 'open_loop_drift.png']
    """
    return (["valve_fit.png", "feasibility.png"] + [f"{name}_closed_loop.png" for name in scenario_names]
            + ["open_loop_drift.png"])


def valve_fit_figure(params=None, valve_model=None, *, voltages=(-10.0, -5.0, -2.0, 0.0, 2.0, 5.0, 10.0)):
    """The static characteristic against the polynomial model (16), and the fit error.

    Parameters
    ----------
    params : CylinderParameters, optional
    valve_model : PolynomialValveModel, optional
        Default: :func:`fit_polynomial_model` of *params*.
    voltages : sequence of float, optional
        Input voltages of the curves (V).

    Returns
    -------
    matplotlib.figure.Figure
        Left: net mass flow into the chamber (g/s) over the chamber pressure
        (bar), characteristic solid, model dashed; right: model minus
        characteristic (g/s).
    """
    from matplotlib import colormaps

    p = params if params is not None else CylinderParameters()
    model = valve_model if valve_model is not None else fit_polynomial_model(p)
    P = np.linspace(p.P_E, p.P_S, 241)
    fig = _figure(12.0, 4.8)
    ax_q, ax_e = fig.subplots(1, 2)
    cmap = colormaps["coolwarm"]
    for u in voltages:
        colour = cmap(0.5 + 0.5 * u / p.u_max)
        true = np.asarray(net_mass_flow(u, P, p)) * 1e3
        fitted = np.asarray(model.flow(np.full_like(P, u), P)) * 1e3
        ax_q.plot(P / 1e5, true, color=colour, lw=1.8, label=f"u = {u:+g} V")
        ax_q.plot(P / 1e5, fitted, color=colour, lw=1.2, ls="--")
        ax_e.plot(P / 1e5, fitted - true, color=colour, lw=1.4, label=f"u = {u:+g} V")
    ax_q.plot([], [], color="k", lw=1.8, label="characteristic (ISO 6358 orifices)")
    ax_q.plot([], [], color="k", lw=1.2, ls="--", label="polynomial model (16)")
    ax_q.set_title("Servovalve static characteristic vs polynomial model (16)")
    ax_q.set_ylabel("net mass flow into the chamber q (g/s)")
    ax_e.set_title("Fit error of model (16): model - characteristic")
    ax_e.set_ylabel("flow error (g/s)")
    stats = model.statistics
    ax_e.text(0.02, 0.03,
              f"max |error| {stats.max_abs_error * 1e3:.2f} g/s ({100 * stats.max_relative_error:.1f} % of "
              f"{stats.max_flow * 1e3:.1f} g/s)\nRMS {stats.rms_error * 1e3:.3f} g/s "
              f"({100 * stats.rms_relative_error:.2f} %), {stats.n_points} grid points",
              transform=ax_e.transAxes, fontsize=8.5, va="bottom",
              bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.85})
    for ax in (ax_q, ax_e):
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xlabel("chamber pressure P (bar, abs.)")
        ax.grid(True, alpha=0.3)
    # the legends below the panels, off the curves
    ax_q.legend(fontsize=8, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.14))
    ax_e.legend(fontsize=8, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.14))
    return fig


def feasibility_figure(results):
    """Required pressures, flows and voltages of several scenarios (see :func:`plot_feasibility`).

    Parameters
    ----------
    results : sequence of FeasibilityResult

    Returns
    -------
    matplotlib.figure.Figure
    """
    results = list(results)
    fig = _figure(6.0 * len(results) + 1.0, 9.5)
    plot_feasibility(results, fig=fig)
    fig.suptitle("Feasibility of the desired trajectories (toolkit inverse, before any control)")
    return fig


def _last_hold_start(run):
    """Start of the last hold of the desired trajectory, plus the 0.3 s settling of the metrics."""
    desired = run.scenario.evaluate(run.t)
    moving = (np.abs(desired["v"]) > 1e-9) | (np.abs(desired["dK"]) > 1e-9)
    index = np.flatnonzero(moving)
    return (float(run.t[index[-1]]) if index.size else 0.0) + 0.3


def closed_loop_figure(run, *, params=None, bounds=None, reference=None):
    """The paper's panels for one run: tracking, errors, pressures and inputs.

    Parameters
    ----------
    run : SimulationRun
    params : CylinderParameters, optional
        For the bounds drawn (``P_E``, ``P_S``, ``u_max``).
    bounds : mapping, optional
        Error bounds drawn on the error panels (default :data:`PAPER_BOUNDS`).
    reference : SimulationRun, optional
        A second run (e.g. the paper's law) whose errors are drawn in grey on
        the error panels.

    Returns
    -------
    matplotlib.figure.Figure
        3 x 2 panels: ``y`` and ``y_d`` (m) | position error (mm);
        ``K`` and ``K_d`` (N/m) | stiffness error (N/m); ``P_P, P_N`` (bar) |
        ``u_P, u_N`` (V).
    """
    b = dict(PAPER_BOUNDS, **(bounds or {}))
    t, s = run.t, run.signals
    p = params if params is not None else CylinderParameters()
    mode = (f"closed loop, {run.controller} law" if getattr(run, "controller", None) else "closed loop") \
        if run.feedback else "open loop (feedforward only)"
    fig = _figure(13.0, 10.0)
    axes = fig.subplots(3, 2, sharex=True)
    (ax_y, ax_ey), (ax_k, ax_ek), (ax_p, ax_u) = axes
    ax_y.plot(t, s["y_d"] * 1e3, "k--", lw=1.2, label="desired $y_d$")
    ax_y.plot(t, s["y"] * 1e3, color="tab:blue", lw=1.4, label="plant $y$")
    ax_y.set_ylabel("position (mm)")
    ax_y.set_title("Position tracking")
    law = f" ({run.controller} law)" if getattr(run, "controller", None) and run.feedback else ""
    ax_ey.plot(t, s["e_y"] * 1e3, color="tab:blue", lw=1.2, zorder=2, label=f"$y - y_d${law}")
    ax_ey.set_ylabel("position error (mm)")
    ax_ey.set_title("Position error")
    ax_k.plot(t, s["K_d"], "k--", lw=1.2, label="desired $K_d$")
    ax_k.plot(t, s["K"], color="tab:green", lw=1.4, label="plant $K$ (true pressures)")
    ax_k.set_ylabel("stiffness (N/m)")
    ax_k.set_title("Stiffness tracking")
    ax_ek.plot(t, s["e_K"], color="tab:green", lw=1.2, zorder=2, label=f"$K - K_d${law}")
    ax_ek.set_ylabel("stiffness error (N/m)")
    ax_ek.set_title("Stiffness error")
    if reference is not None:
        label = f"{reference.controller or 'reference'} law"
        ax_ey.plot(reference.t, reference.signals["e_y"] * 1e3, color="0.55", lw=1.0, zorder=1, label=label)
        ax_ek.plot(reference.t, reference.signals["e_K"], color="0.55", lw=1.0, zorder=1, label=label)
    for ax, bound, unit_scale in ((ax_ey, b["position_m"], 1e3), (ax_ek, b["stiffness_N_per_m"], 1.0)):
        error = np.abs(s["e_y"] * 1e3 if ax is ax_ey else s["e_K"])
        if error.max() < 4 * bound * unit_scale:
            for sign in (-1, 1):
                ax.axhline(sign * bound * unit_scale, color="r", ls=":", lw=1.0,
                           label="paper's bound" if sign > 0 else None)
    # the scale of the error panels from t0 on (the first 0.3 s, the convergence from the initial offset,
    # is clipped) and an inset on the last hold, the steady error against its bound
    window = t >= 0.3 - 1e-12 if t[-1] > 0.6 else np.ones(t.size, bool)
    last_change = _last_hold_start(run)
    for ax, key, scale, steady_bound, unit in ((ax_ey, "e_y", 1e3, 1.2, "mm"), (ax_ek, "e_K", 1.0, 2.0, "N/m")):
        shown = [np.abs(s[key][window]) * scale]
        if reference is not None:
            shown.append(np.abs(reference.signals[key][window[:reference.t.size]]) * scale)
        top = max(float(np.max(v)) for v in shown) * 1.15 or 1.0
        ax.set_ylim(-top, top)
        hold = t >= last_change
        if hold.sum() > 10:
            inset = ax.inset_axes([0.62, 0.06, 0.36, 0.34])
            inset.plot(t[hold], s[key][hold] * scale, color=ax.lines[0].get_color(), lw=0.9)
            for sign in (-1, 1):
                inset.axhline(sign * steady_bound, color="r", ls=":", lw=0.9)
            inset.set_ylim(-1.6 * steady_bound, 1.6 * steady_bound)
            inset.set_title(f"last hold: steady error vs +-{steady_bound:g} {unit}", fontsize=7)
            inset.tick_params(labelsize=6)
            inset.grid(True, alpha=0.3)
        ax.text(0.01, 0.02, "t < 0.3 s clipped" if window.sum() < t.size else "", transform=ax.transAxes,
                fontsize=7, va="bottom")
    ax_p.plot(t, s["P_P"] / 1e5, color="tab:blue", lw=1.3, label="$P_P$")
    ax_p.plot(t, s["P_N"] / 1e5, color="tab:orange", lw=1.3, label="$P_N$")
    for value, label in ((p.P_E, "$P_E$"), (p.P_S, "$P_S$")):
        ax_p.axhline(value / 1e5, color="k", ls=":", lw=1.0)
    ax_p.set_ylim(p.P_E / 1e5 - 0.3, p.P_S / 1e5 + 0.3)
    ax_p.set_ylabel("pressure (bar, abs.)")
    ax_p.set_title("Chamber pressures (dotted: $P_E$, $P_S$)")
    ax_u.plot(t, s["u_P"], color="tab:blue", lw=1.0, label="$u_P$")
    ax_u.plot(t, s["u_N"], color="tab:orange", lw=1.0, label="$u_N$")
    for value in (-p.u_max, p.u_max):
        ax_u.axhline(value, color="k", ls=":", lw=1.0)
    ax_u.set_ylim(-p.u_max - 1.0, p.u_max + 1.0)
    ax_u.set_ylabel("servovalve input (V)")
    ax_u.set_title(f"Inputs (dotted: $\\pm${p.u_max:g} V)")
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", fontsize=8, ncol=3, framealpha=0.9)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    scenario = run.scenario
    fig.suptitle(f"{scenario.name}, {mode}: {scenario.description}", fontsize=10.5)
    return fig


def open_loop_drift_figure(pairs):
    """Open-loop inverse (feedforward only) against the closed loop, per scenario.

    Parameters
    ----------
    pairs : mapping of str to (SimulationRun, SimulationRun)
        Scenario name to ``(closed_loop_run, open_loop_run)``.

    Returns
    -------
    matplotlib.figure.Figure
        One column per scenario; position error (mm) on top, stiffness
        error (N/m) below.
    """
    pairs = dict(pairs)
    fig = _figure(6.5 * len(pairs) + 0.5, 7.5)
    axes = fig.subplots(2, len(pairs), sharex="col", squeeze=False)
    for col, (name, (closed, opened)) in enumerate(pairs.items()):
        ax_y, ax_k = axes[:, col]
        ax_y.plot(opened.t, opened.signals["e_y"] * 1e3, color="tab:red", lw=1.3, label="open loop (inverse only)")
        ax_y.plot(closed.t, closed.signals["e_y"] * 1e3, color="tab:blue", lw=1.3, label="closed loop")
        ax_k.plot(opened.t, opened.signals["e_K"], color="tab:red", lw=1.3, label="open loop (inverse only)")
        ax_k.plot(closed.t, closed.signals["e_K"], color="tab:blue", lw=1.3, label="closed loop")
        ax_y.set_title(f"{name}: position error $y - y_d$")
        ax_k.set_title(f"{name}: stiffness error $K - K_d$")
        ax_y.set_ylabel("position error (mm)")
        ax_k.set_ylabel("stiffness error (N/m)")
        ax_k.set_xlabel("time (s)")
        for ax in (ax_y, ax_k):
            ax.axhline(0.0, color="k", lw=0.6)
            ax.grid(True, alpha=0.3)
            ax.legend(loc="best", fontsize=8)
    fig.suptitle("Open-loop inverse vs closed loop: the feedforward alone drifts (model mismatch, friction, heat)",
                 fontsize=10.5)
    return fig


def write_figures(out_dir, *, params=None, valve_model=None, feasibility_results=(), closed_runs=None,
                  open_runs=None, reference_runs=None, dpi=110):
    """Draw and save every figure that the given results allow.

    Parameters
    ----------
    out_dir : str or os.PathLike
        Directory (created if needed).
    params : CylinderParameters, optional
    valve_model : PolynomialValveModel, optional
    feasibility_results : sequence of FeasibilityResult, optional
    closed_runs, open_runs : mapping of str to SimulationRun, optional
        By scenario name (``'fig7'``, ``'fig8'``).
    reference_runs : mapping of str to SimulationRun, optional
        Runs of another law, drawn in grey on the closed-loop error panels.
    dpi : int, optional

    Returns
    -------
    dict of str to str
        Figure key to the path written.
    """
    from bondgraph.arguments import require_path
    from bondgraph.files import OutputPathError, check_output_path

    out_dir = require_path(out_dir, "write_figures: out_dir", error=OutputPathError)
    check_output_path(out_dir, directory=True, files=figure_files(closed_runs or {}), what="write_figures: out_dir")
    os.makedirs(out_dir, exist_ok=True)
    closed_runs = dict(closed_runs or {})
    open_runs = dict(open_runs or {})
    written = {}

    def emit(key, fig):
        written[key] = save_figure(fig, os.path.join(out_dir, f"{key}.png"), dpi=dpi)

    emit("valve_fit", valve_fit_figure(params, valve_model))
    if feasibility_results:
        emit("feasibility", feasibility_figure(feasibility_results))
    for name, run in closed_runs.items():
        emit(f"{name}_closed_loop", closed_loop_figure(run, params=params,
                                                       reference=(reference_runs or {}).get(name)))
    pairs = {name: (closed_runs[name], open_runs[name]) for name in closed_runs if name in open_runs}
    if pairs:
        emit("open_loop_drift", open_loop_drift_figure(pairs))
    return written
