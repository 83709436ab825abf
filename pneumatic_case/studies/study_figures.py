"""Figures of the sizing and robustness studies (matplotlib, no pyplot state).

Examples
--------
>>> from pneumatic_case.studies.sizing import sizing_study
>>> study = sizing_study([(0.032, 0.012)], (0.5, 1.0, 2.0), (6e-3, 12e-3), workers=1)
>>> fig = sizing_figure(study)
>>> len(fig.axes)
2
>>> from pneumatic_case.studies.robustness import robustness_study
>>> robust = robustness_study(runs=1, perturbations={"M": (2.0,)}, laws=("paper",), duration=0.6, workers=1,
...                           one_at_a_time_scenarios=("fig7",))
>>> len(robustness_figure(robust).axes), len(monte_carlo_figure(robust).axes)
(4, 4)
"""

import numpy as np

from .robustness import ERROR_RANGES, FACTOR_RANGES

__all__ = ["sizing_figure", "robustness_figure", "monte_carlo_figure"]

_ERRORS = (("max_position_error_m", "max position error (mm)", 1e3, 2.5),
           ("steady_position_error_m", "steady position error (mm)", 1e3, 1.2),
           ("max_stiffness_error_N_per_m", "max stiffness error (N/m)", 1.0, 45.0),
           ("steady_stiffness_error_N_per_m", "steady stiffness error (N/m)", 1.0, 2.0))

_LAW_STYLE = {"paper": {"color": "tab:red"}, "improved": {"color": "tab:blue"}}
_SCENARIO_STYLE = {"fig7": {"marker": "o", "ls": "-"}, "fig8": {"marker": "s", "ls": "--"}}


def _new_figure(width, height):
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def sizing_figure(study, *, nominal_bore=0.032):
    """The designer's chart: feasible region of (move duration, valve size) per bore, and the pressure window.

    Parameters
    ----------
    study : SizingStudy
        With ``study.checks`` filled by :func:`pneumatic_case.studies.sizing.check_frontier`
        to mark the checked points.
    nominal_bore : float, optional
        The bore whose feasible region is shaded (m).

    Returns
    -------
    matplotlib.figure.Figure
        Left: for each bore the smallest valve against the move duration
        (the frontier; feasible above it), the region of the nominal bore
        shaded, closed-loop checks marked.  Right: the pressures each bore
        needs for the move nearest 1 s, against ``[P_E, P_S]``.
    """
    from matplotlib.ticker import FuncFormatter

    fig = _new_figure(13.0, 5.6)
    ax, ax_p = fig.subplots(1, 2, width_ratios=[1.7, 1.0])
    feasible_rows = [row for row in study.rows if np.isfinite(row.q_max_min).any()]
    colours = dict(zip([row.bore for row in feasible_rows], ["tab:blue", "tab:purple", "tab:olive", "tab:cyan",
                                                             "tab:brown", "tab:pink", "tab:grey"]))
    q_top = 1e3 * max(float(row.capacities.max()) for row in study.rows)
    finite_q = [float(q) for row in feasible_rows for q in row.q_max_min if np.isfinite(q)]
    q_bottom = 1e3 * min([float(row.capacities.min()) for row in study.rows] + finite_q) * 0.9
    for row in feasible_rows:
        T = row.durations
        q = row.q_max_min * 1e3
        finite = np.isfinite(q)
        label = f"{row.bore * 1e3:g}/{row.rod * 1e3:g} mm"
        colour = colours[row.bore]
        ax.plot(T[finite], q[finite], color=colour, lw=2.0, label=f"{label}: smallest valve (frontier)")
        if not finite.all():
            ax.axvline(T[~finite].max(), color=colour, ls=":", lw=1.2)
        if abs(row.bore - nominal_bore) < 1e-9:
            ax.fill_between(T[finite], np.minimum(q[finite], q_top), q_top, color=colour, alpha=0.12,
                            label=f"{label}: feasible region")
            i, k = np.nonzero(row.feasible)
            ax.plot(T[k], row.capacities[i] * 1e3, ".", color=colour, ms=2.5, alpha=0.6,
                    label=f"{label}: feasible grid points (each valve's own model (16))")
    infeasible = [f"{row.bore * 1e3:g}" for row in study.rows if not np.isfinite(row.q_max_min).any()]
    if infeasible:
        ax.plot([], [], " ", label=f"{', '.join(infeasible)} mm: no move at all (pressures out of [1, 7] bar)")
    first = True
    for check in study.checks:
        q = check["q_max"] * 1e3
        ins, out = check["inside"], check["outside"]
        ax.plot([out["duration"], ins["duration"]], [q, q], color="k", lw=0.8)
        ax.plot(check["fastest_move_s"], q, "|", ms=14, color=colours.get(check["bore"], "k"), mew=2.5,
                label="frontier point checked, $T^*$ (colour of its bore)" if first else None)
        ax.annotate(f"{check['bore'] * 1e3:g} mm", (check["fastest_move_s"], q), xytext=(0, 9),
                    textcoords="offset points", ha="center", fontsize=7, color=colours.get(check["bore"], "k"))
        ax.plot(ins["duration"], q, "o", ms=9, mfc="limegreen" if ins["bounds_met"] else "none", mec="k",
                label="closed loop just inside: bounds met" if first else None)
        ax.plot(out["duration"], q, "X", ms=10, color="red" if out["saturated"] else "grey", mec="k",
                label="closed loop just outside: saturates" if first else None)
        if check.get("saturation_free_move_s"):
            ax.plot(check["saturation_free_move_s"], q, "*", ms=13, color="gold", mec="k",
                    label="closed loop: shortest move without saturation" if first else None)
        first = False
    ax.set_xscale("log")
    ax.set_yscale("log")
    plain = FuncFormatter(lambda value, _: f"{value:g}")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(plain)
        axis.set_minor_formatter(plain)
    ax.tick_params(which="minor", labelsize=7)
    ax.set_ylim(q_bottom, q_top)
    ax.set_xlabel("move duration T, each way over 0.3 m (s)")
    ax.set_ylabel("valve capacity $q_{max}$ (g/s)")
    ax.set_title(f"Sizing by inversion, no simulation ($K_d$ = {study.stiffness:g} N/m): feasible above a curve\n"
                 "pressures in [1, 7] bar, flows within the valve, |u| <= 10 V through (16); "
                 "dotted: pressure limit", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7.5, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # off the curves

    k = int(np.argmin(np.abs(study.rows[0].durations - 1.0)))
    T_show = float(study.rows[0].durations[k])
    for i, row in enumerate(study.rows):
        lo, hi = row.pressure_range[k] / 1e5
        ok = bool(row.pressure_ok[k])
        ax_p.plot([i, i], [lo, hi], color="tab:green" if ok else "tab:red", lw=8, solid_capstyle="butt")
        ax_p.annotate(f"{lo:.2f}-{hi:.2f}", (i, hi), xytext=(0, 4), textcoords="offset points", ha="center",
                      fontsize=7)
    ax_p.axhspan(1.0, 7.0, color="k", alpha=0.06, label="[P_E, P_S] = [1, 7] bar")
    for level in (1.0, 7.0):
        ax_p.axhline(level, color="k", ls=":", lw=1.0)
    ax_p.set_xticks(range(len(study.rows)), [f"{row.bore * 1e3:g}" for row in study.rows])
    ax_p.set_xlabel("bore (mm)")
    ax_p.set_ylabel("required pressure range (bar, abs.)")
    ax_p.set_yscale("log")
    ax_p.set_title(f"Pressures the move needs (T = {T_show:.2f} s)\ngreen: within [1, 7] bar", fontsize=10)
    ax_p.grid(True, which="both", alpha=0.3)
    return fig


def robustness_figure(study):
    """Errors against each plant perturbation (one at a time), the paper's bounds drawn.

    Parameters
    ----------
    study : RobustnessStudy

    Returns
    -------
    matplotlib.figure.Figure
        Rows: the four errors; columns: the perturbations; one line per law
        (colour) and scenario (marker); red dashed: the bound.
    """
    from matplotlib.ticker import NullLocator

    names = [n for n in [*FACTOR_RANGES, *ERROR_RANGES] if any(r["parameter"] == n for r in study.one_at_a_time)]
    fig = _new_figure(2.4 * max(len(names), 1) + 1.0, 10.0)
    axes = fig.subplots(len(_ERRORS), max(len(names), 1), squeeze=False)
    nominal = [r for r in study.one_at_a_time if r["parameter"] is None]
    for col, name in enumerate(names):
        for row_index, (key, label, scale, bound) in enumerate(_ERRORS):
            ax = axes[row_index, col]
            for law in study.laws:
                for scenario in sorted({r["scenario"] for r in study.one_at_a_time}):
                    rows = [r for r in study.one_at_a_time + nominal
                            if r["law"] == law and r["scenario"] == scenario and r["parameter"] in (name, None)]
                    rows = [r for r in rows if r["metrics"][key] is not None]
                    rows.sort(key=lambda r: r["factor"])
                    if not rows:
                        continue
                    x = [(0.0 if r["parameter"] is None else r["factor"]) if name in ERROR_RANGES else r["factor"]
                         for r in rows]
                    y = [r["metrics"][key] * scale for r in rows]
                    ax.plot(x, y, ms=4, lw=1.2, label=f"{law}, {scenario}", **_LAW_STYLE.get(law, {}),
                            **_SCENARIO_STYLE.get(scenario, {}))
            ax.axhline(bound, color="red", ls="--", lw=1.0)
            if name in ERROR_RANGES:  # an additive error: linear axis, the nominal plant at 0
                ax.axvline(0.0, color="grey", ls=":", lw=0.8)
                ticks = sorted({0.0} | {r["factor"] for r in study.one_at_a_time if r["parameter"] == name})
                unit = ERROR_RANGES[name][3]
                ax.set_xticks(ticks, [f"{f:g}" for f in ticks])
                xlabel = f"{name} ({unit})" if unit else f"{name} (relative)"
            else:
                ax.axvline(1.0, color="grey", ls=":", lw=0.8)
                ax.set_xscale("log")
                ticks = sorted({1.0} | {r["factor"] for r in study.one_at_a_time if r["parameter"] == name})
                ax.xaxis.set_minor_locator(NullLocator())
                ax.set_xticks(ticks, [f"x{f:g}" for f in ticks])
                xlabel = f"factor on {name}"
            ax.set_ylim(bottom=0.0)
            ax.grid(True, alpha=0.3)
            if row_index == 0:
                ax.set_title({**FACTOR_RANGES, **ERROR_RANGES}[name][0], fontsize=9)
            ax.set_xlabel(xlabel, fontsize=7)
            ax.set_ylabel(label, fontsize=7)  # every panel labelled
            ax.tick_params(labelsize=7)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=8)
    fig.suptitle("Plant perturbed one parameter at a time, controller nominal; red dashed: the paper's bounds",
                 fontsize=10)
    return fig


def monte_carlo_figure(study):
    """Histograms of the Monte Carlo errors per law, the paper's bounds drawn.

    Parameters
    ----------
    study : RobustnessStudy

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = _new_figure(13.0, 3.6)
    axes = fig.subplots(1, len(_ERRORS))
    for ax, (key, label, scale, bound) in zip(axes, _ERRORS):
        values = {law: np.array([r["metrics"][key] * scale for r in study.monte_carlo
                                 if r["law"] == law and r["metrics"][key] is not None]) for law in study.laws}
        everything = np.concatenate([v for v in values.values() if v.size] + [np.array([bound])])
        bins = np.linspace(0.0, float(everything.max()) * 1.05, 25)
        for law, v in values.items():
            if v.size:
                share = 100.0 * np.mean(v < bound if "max_stiffness" not in key else v <= bound)
                ax.hist(v, bins=bins, alpha=0.5, label=f"{law}: {share:.0f} % within",
                        color=_LAW_STYLE.get(law, {}).get("color"))
        ax.axvline(bound, color="red", ls="--", lw=1.2)
        ax.set_xlabel(label, fontsize=9)
        ax.set_ylabel("runs", fontsize=9)
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
    runs = len({r["draw"] for r in study.monte_carlo}) if study.monte_carlo else 0
    fig.suptitle(f"Monte Carlo: {runs} random plants (every factor and error at once), controller calibrated on each; "
                 "red dashed: the paper's bounds", fontsize=10)
    return fig
