"""Command line: the whole case study, from the bond graphs to the closed loop.

::

    python -m pneumatic_case [--out DIR] [--json FILE] [--quick]

Stages, each announced on standard error (with a percentage for the
simulations); the results go to standard output:

1. the structural reports of the control and thermal models, and how the
   thermal model's structure relates to the paper's counting;
2. the toolkit's inverse model, and a numeric check of its mass flows
   against the hand-derived (14)-(15) (with the erratum of the paper's (15));
3. the fit of the servovalve model (16);
4. the feasibility of both scenarios (required pressures, flows, voltages);
5. the plant (:class:`~pneumatic_case.bench.plant.PlantParameters`: Karnopp
   stick-slip friction, sensor noise and quantisation, valve dynamics and
   delay), built once, and every assumed value the closed loop uses: the
   gains of both laws and the rule that chose them, the plant's
   assumptions, the initial offset and the metrics' windows;
6. the closed-loop runs of figures 7 and 8 on that plant with the improved
   law and the paper's law (23), then the open-loop inverse (feedforward
   only), with the results table against the paper's published bounds
   (which are met, which are NOT MET, for each law);
7. the measured explanations of the paper's law's stiffness error: reruns
   on the first release's plant with the pressure quantisation removed and
   the heat exchange changed, and conclusions worded from the numbers;
8. the figures (PNG, in ``--out``, default ``out/``) and, with ``--json``,
   the metrics ``{"fig7": {...}, "fig8": {...}, "extra": {...}}`` (the
   top-level metrics are the improved law's; ``extra`` holds both laws',
   the gains and the explanation runs).

``--quick`` runs the first second of each scenario (for tests). Files are
written atomically (temporary file, then ``os.replace``).

Exit status: 0 on success; 2 when the command line is wrong, an error of the
toolkit occurs or a file cannot be written, reported as one line on standard
error prefixed ``error:``.

Examples
--------
>>> main(["--help"])  # doctest: +ELLIPSIS
usage: python -m pneumatic_case ...
0
"""

import dataclasses
import json
import os
import sys
import time

import numpy as np

from bondgraph.commands import CommandParser, run_command
from bondgraph.files import check_distinct_outputs, check_output_path, write_atomic

__all__ = ["main", "build_parser", "hand_derivation_check", "thermal_comparison", "results_table",
           "assumption_lines", "explanation_runs", "explanation_lines", "first_release_plant",
           "fit_lines", "LINE_WIDTH", "METRIC_KEYS", "PAPER_OUTCOME", "SATURATION_CRITERION", "JOB_CRITERIA",
           "QUICK_DURATION", "CONTROLLERS", "EXPLANATION_VARIANTS"]

_STATUS_OK = 0
_STATUS_ERROR = 2

#: Keys of :func:`pneumatic_case.bench.simulation.metrics` written to the JSON file.
METRIC_KEYS = ("max_position_error_m", "steady_position_error_m", "max_stiffness_error_N_per_m",
               "steady_stiffness_error_N_per_m", "pressure_range_bar", "input_range_V")

#: The paper's published outcome (section 7): metric key, label, kind, bound(s), display scale and unit.
PAPER_OUTCOME = (
    ("max_position_error_m", "max position error", "<", 2.5e-3, 1e3, "mm"),
    ("steady_position_error_m", "steady-state position error", "<", 1.2e-3, 1e3, "mm"),
    ("max_stiffness_error_N_per_m", "max stiffness error", "<=", 45.0, 1.0, "N/m"),
    ("steady_stiffness_error_N_per_m", "steady-state stiffness error", "<", 2.0, 1.0, "N/m"),
    ("pressure_range_bar", "pressures", "within", (1.0, 7.0), 1.0, "bar"),
    ("input_range_V", "inputs", "within", (-10.0, 10.0), 1.0, "V"),
)

#: The job's extra criterion: the controller clips its commands at +-10 V, so "inputs within +-10 V"
#: is met by construction; the paper's bound means no saturation, judged after the initial convergence.
SATURATION_CRITERION = ("tracking_input_range_V", "inputs not saturated (t > t0)", "inside", (-10.0, 10.0),
                        1.0, "V")

#: The criteria of the job's results table.
JOB_CRITERIA = PAPER_OUTCOME + (SATURATION_CRITERION,)

#: The paper's path lengths in the thermal model (u_P -> y, u_N -> K) and its system dimension.
PAPER_THERMAL = {"orders": {"y": 5, "K": 3}, "dimension": 8}

#: Horizon of ``--quick`` runs (s).
QUICK_DURATION = 1.0


# -- progress --------------------------------------------------------------------------


class _Progress:
    """Stage lines and simulation percentages on a text stream."""

    def __init__(self, stream, total):
        self.stream = stream
        self.total = total
        self.index = 0
        self.tty = bool(getattr(stream, "isatty", lambda: False)())

    def stage(self, label):
        self.index += 1
        self.stream.write(f"[{self.index}/{self.total}] {label}\n")
        self.stream.flush()

    def percent(self, label):
        """A callback ``f(fraction)`` that shows the percentage done, then ``done()``."""
        step = 10 if self.tty else 25
        state = {"next": 0, "start": time.perf_counter()}
        stream = self.stream
        if not self.tty:
            stream.write(f"      {label}:")

        def update(fraction):
            pct = int(100 * min(max(fraction, 0.0), 1.0))
            if pct < state["next"]:
                return
            state["next"] = (pct // step + 1) * step
            if self.tty:
                stream.write(f"\r      {label}: {pct:3d}%")
            else:
                stream.write(f" {pct}%")
            stream.flush()

        def done():
            stream.write(f"  ({time.perf_counter() - state['start']:.1f} s)\n")
            stream.flush()

        update.done = done
        return update


# -- checks and text --------------------------------------------------------------------


def _numeric(params):
    from .cylinder.models import CONTROL_PARAMETERS

    return params.numeric(CONTROL_PARAMETERS)


def hand_derivation_check(params, *, n_points=8, seed=0):
    """Compare the toolkit's inverse mass flows with the hand-derived (14)-(15).

    Both are evaluated at *n_points* random points ``(y, y', y'', y''', K, K')``
    with the numeric parameters of *params*; so is ``q_P`` as printed in the
    paper (:func:`pneumatic_case.cylinder.reference_model.printed_q_P_paper`).

    Parameters
    ----------
    params : CylinderParameters
    n_points : int, optional
    seed : int, optional
        Seed of the random points (reproducible).

    Returns
    -------
    dict
        ``max_rel_diff`` (per flow, toolkit vs hand), ``printed_max_rel_diff``
        (toolkit ``q_P`` vs the printed (15)), ``n_points``.

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> check = hand_derivation_check(CylinderParameters(), n_points=3)
    >>> max(check["max_rel_diff"].values()) < 1e-9, check["printed_max_rel_diff"] > 1e-3
    (True, True)
    """
    import sympy

    from .cylinder.inversion_study import inverse_model
    from .cylinder.reference_model import hand_mass_flows, printed_q_P_paper, reference_signals

    t, y_f, K_f = reference_signals()
    names = ("y", "y_d1", "y_d2", "y_d3", "K", "K_d1")
    y, y1, y2, y3, K, K1 = sympy.symbols(names)
    plain = {sympy.Derivative(y_f, (t, 3)): y3, sympy.Derivative(y_f, (t, 2)): y2,
             sympy.Derivative(y_f, t): y1, sympy.Derivative(K_f, t): K1}
    numeric = {sympy.Symbol(k): v for k, v in _numeric(params).items()}

    def compiled(expr):
        e = expr.doit().xreplace(plain).xreplace({y_f: y, K_f: K}).xreplace(numeric)
        return sympy.lambdify((y, y1, y2, y3, K, K1), e, "numpy")

    q_P_hand, q_N_hand = hand_mass_flows(y_f, K_f, t)
    hand = {"q_P": compiled(q_P_hand), "q_N": compiled(q_N_hand)}
    printed = compiled(printed_q_P_paper(y_f, K_f, t))
    rng = np.random.default_rng(seed)
    half = params.l / 2
    point = (rng.uniform(-0.8 * half, 0.8 * half, n_points), rng.uniform(-0.6, 0.6, n_points),
             rng.uniform(-3.0, 3.0, n_points), rng.uniform(-40.0, 40.0, n_points),
             rng.uniform(1000.0, 5000.0, n_points), rng.uniform(-5000.0, 5000.0, n_points))
    toolkit = inverse_model().to_numpy(parameters=_numeric(params))(*point)

    def rel(a, b):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        scale = np.maximum(np.maximum(np.abs(a), np.abs(b)), 1e-300)
        return float(np.max(np.abs(a - b) / scale))

    return {
        "max_rel_diff": {name: rel(toolkit[name], fn(*point)) for name, fn in hand.items()},
        "printed_max_rel_diff": rel(toolkit["q_P"], printed(*point)),
        "n_points": int(n_points),
    }


def _off_path_states(report):
    on_paths = {str(node) for path in report.path_set.paths for node in path.nodes}
    return [state for state in report.states if state not in on_paths]


def _times(n):
    return {1: "once", 2: "twice"}.get(n, f"{n} times")


def thermal_comparison(report):
    """A paragraph relating the toolkit's analysis of the thermal model to the paper's counting.

    Every number of the toolkit's side is read from *report* (a
    :class:`~inversion.analysis.StructuralReport` of the thermal model for
    outputs ``y, K``); the paper's are :data:`PAPER_THERMAL`.

    Returns
    -------
    str
    """
    orders = report.orders
    degrees = dict(zip(report.outputs, report.lie.relative_degrees)) if report.lie is not None else {}
    order_text = " and ".join(f"{orders[o]} ({o})" for o in report.outputs if o in orders)
    degree_text = ", ".join(f"{o}: {d}" for o, d in degrees.items()) or "not computed"
    off = _off_path_states(report)
    carriers = ", ".join(report.zero_dynamics_storage) or "?"
    paper = PAPER_THERMAL
    paper_sum = sum(paper["orders"].values())
    if report.invertible and report.zero_dynamics_dimension:
        zd = (f"zero dynamics of dimension {report.zero_dynamics_dimension}, carried by {carriers}"
              + (f" (the states off the paths: {', '.join(off)}"
                 + (", the chamber gas masses)" if all(st.startswith("m_") for st in off) else ")") if off else ""))
    elif report.invertible:
        zd = "no zero dynamics"
    else:
        zd = f"not invertible ({report.reason})"
    text = (
        f"Thermal model: the toolkit finds path orders {order_text} (Lie relative degrees {degree_text}), "
        f"total {report.total_order} of {report.n_states} states ({', '.join(report.states)}): {zd}. "
        f"The paper counts path lengths {paper['orders']['y']} (u_P to y) and {paper['orders']['K']} "
        f"(u_N to K), {paper['orders']['y']} + {paper['orders']['K']} = {paper_sum}, equal to its system "
        f"dimension {paper['dimension']}, and so asks y to be {_times(paper['orders']['y'])} and K "
        f"{_times(paper['orders']['K'])} differentiable (its (11)). The paper seems to count more states than "
        f"the bench has: besides the mass and energy of each chamber, the chamber volumes V_P and V_N "
        f"(the volume ports of its 3-port C fields) and storage along the paths; but V_X = V_Xd + S_X (l/2 +- y) "
        f"is an algebraic function of y, not an independent storage, so there are {report.n_states} states. "
        f"With y and K imposed, (7) gives P_P and P_N algebraically, hence U_X = c_v P_X V_X / r; the mass and "
        f"energy balances still leave one differential equation per chamber, the gas mass m_X (equivalently the "
        f"temperature T_X = P_X V_X / (r m_X)): those are the {report.zero_dynamics_dimension} zero-dynamics "
        f"states. They are stable as long as the wall exchange (K_th > 0) pulls T_X towards T_cyl, so the "
        f"inverse needs y only {_times(orders.get('y'))} and K {_times(orders.get('K'))} differentiable, as the "
        f"control model does."
    )
    return text


#: Width of every line the job prints (tables included).
LINE_WIDTH = 100


def _wrap(text, width=LINE_WIDTH, indent="  ", subsequent_indent=None):
    import textwrap

    return textwrap.fill(text, width=width, initial_indent=indent,
                         subsequent_indent=indent if subsequent_indent is None else subsequent_indent,
                         break_long_words=False, break_on_hyphens=False)


def fit_lines(text, width=LINE_WIDTH):
    """*text* with every line wider than *width* wrapped, its indentation kept (plus four on continuations).

    The main job passes everything it prints through it, the reports of the toolkit included, so no
    printed line exceeds :data:`LINE_WIDTH` columns; a single word (a long path) is never broken.

    Examples
    --------
    >>> print(fit_lines("  short\\n  " + "word " * 5, width=16))
      short
      word word word
          word word
    """
    import re

    out = []
    for line in text.split("\n"):
        if len(line) <= width:
            out.append(line)
            continue
        indent = re.match(r"\s*", line).group(0)
        out.append(_wrap(line.strip(), width, indent, indent + "    "))
    return "\n".join(out)


def _criterion_met(kind, bound, value):
    if value is None:
        return None
    if kind == "<":
        return value < bound
    if kind == "<=":
        return value <= bound
    low, high = bound
    if kind == "inside":  # strictly: an input clipped at the limit is saturated
        return low < value[0] and value[1] < high
    return low <= value[0] and value[1] <= high


def _format_value(kind, value, scale, unit):
    if value is None:
        return "n/a"
    if kind in ("within", "inside"):
        return f"[{value[0] * scale:.2f}, {value[1] * scale:.2f}] {unit}"
    return f"{value * scale:.2f} {unit}"


def _format_bound(kind, bound, scale, unit):
    if kind == "within":
        return f"in [{bound[0] * scale:g}, {bound[1] * scale:g}] {unit}"
    if kind == "inside":
        return f"in ({bound[0] * scale:g}, {bound[1] * scale:g}) {unit}"
    word = "below" if kind == "<" else "at most"
    return f"{word} {bound * scale:g} {unit}"


def results_table(metrics_by_scenario, *, criteria=PAPER_OUTCOME):
    """The closed-loop results side by side with the paper's published outcome.

    Parameters
    ----------
    metrics_by_scenario : mapping of str to dict
        Column name (scenario, law) to :func:`pneumatic_case.bench.simulation.metrics`.
    criteria : sequence, optional
        Rows ``(metric key, label, kind, bound, scale, unit)``, kind one of
        ``"<"``, ``"<="``, ``"within"`` (inclusive range) and ``"inside"``
        (strict range); default :data:`PAPER_OUTCOME`.

    Returns
    -------
    (str, dict)
        The table, and per scenario the criterion key to True/False (None
        when the metric is not available).

    Examples
    --------
    >>> m = {"max_position_error_m": 1e-3, "steady_position_error_m": 2e-3,
    ...      "max_stiffness_error_N_per_m": 10.0, "steady_stiffness_error_N_per_m": 1.0,
    ...      "pressure_range_bar": [2.0, 5.0], "input_range_V": [-4.0, 3.0]}
    >>> text, met = results_table({"fig7": m})
    >>> met["fig7"]["steady_position_error_m"], met["fig7"]["input_range_V"]
    (False, True)
    """
    names = list(metrics_by_scenario)
    header = ["criterion", "paper (section 7)", *names]
    rows = []
    verdicts = {name: {} for name in names}
    for key, label, kind, bound, scale, unit in criteria:
        row = [label, _format_bound(kind, bound, scale, unit)]
        for name in names:
            value = metrics_by_scenario[name].get(key)
            met = _criterion_met(kind, bound, value)
            verdicts[name][key] = met
            row.append(f"{_format_value(kind, value, scale, unit)} {({True: 'met', False: 'NOT MET', None: 'n/a'}[met])}")
        rows.append(row)
    widths = [max(len(str(r[i])) for r in [header] + rows) for i in range(len(header))]
    lines = ["  " + "  ".join(str(c).ljust(w) for c, w in zip(header, widths)).rstrip(),
             "  " + "  ".join("-" * w for w in widths)]
    for r in rows:
        lines.append("  " + "  ".join(str(c).ljust(w) for c, w in zip(r, widths)).rstrip())
    return "\n".join(lines), verdicts


# -- assumptions and measured explanations ------------------------------------------------

#: The two closed-loop laws compared by the job, the deployable one first.
CONTROLLERS = ("improved", "paper")

#: Variants of the first-release plant in which the stiffness-error explanations are measured:
#: label, changes to PlantParameters, factors on its cylinder's fields, and the lambda_K values run.
EXPLANATION_VARIANTS: tuple[tuple[str, dict[str, object], dict[str, float], tuple[float, ...]], ...] = (
    ("as released", {}, {}, (30.0, 150.0)),
    ("no pressure quantisation", {"quantise": False}, {}, (30.0, 150.0)),
    ("no heat exchange (K_th = 0)", {}, {"K_th": 0.0}, (30.0,)),
    ("heat exchange x30", {}, {"K_th": 30.0}, (30.0, 150.0)),
)


def first_release_plant(params):
    """The plant of the first release: tanh friction, no noise, no valve delay (quantisation kept).

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> first_release_plant(CylinderParameters()).friction_model
    'tanh'
    """
    from .bench.plant import PlantParameters

    return PlantParameters(cylinder=params, friction_model="tanh", position_noise_std=0.0, pressure_noise_std=0.0,
                           valve_delay=0.0)


def assumption_lines(params, plant_params):
    """Lines listing every value the closed loop uses, where it comes from and why.

    Parameters
    ----------
    params : CylinderParameters
        The controller's (nominal) parameters.
    plant_params : PlantParameters
        The plant's.

    Returns
    -------
    list of str

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.bench.plant import PlantParameters
    >>> lines = assumption_lines(CylinderParameters(), PlantParameters())
    >>> any("lambda_K = 150" in line for line in lines)
    True
    """
    from .control.controller import improved_gains, paper_gains
    from .bench.simulation import INITIAL_OFFSET

    p = params
    paper = paper_gains(p)
    improved = improved_gains(p)
    rows = [
        ("bench (paper)", f"l = {p.l:g} m, M = {p.M:g} kg, P_S = {p.P_S / 1e5:g} bar, P_E = {p.P_E / 1e5:g} bar, "
                          f"u in +-{p.u_max:g} V", "from the paper"),
        ("cylinder", f"bore {p.bore * 1e3:g} mm, rod {p.rod_diameter * 1e3:g} mm, dead volumes "
                     f"{p.V_Pd * 1e6:g} / {p.V_Nd * 1e6:g} cm^3", "assumed: a 32 mm ISO bench"),
        ("gas", f"k = {p.k:g} (control model), gamma = {p.gamma:g}, T_S = T_cyl = {p.T_S:g} K", "assumed"),
        ("servovalves", f"q_max = {p.q_max * 1e3:g} g/s, b_cr = {p.b_cr:g}, null leak {100 * p.valve_leak:g} %",
         "assumed (ISO 6358 orifices); the controller uses the polynomial fit (16)"),
        ("sampling", f"Ts = {p.Ts * 1e3:g} ms, zero-order hold; velocity by a 60 Hz 2nd-order filtered derivative",
         "assumed"),
        ("paper's law (23)", f"lambda_K = {paper['lambda_K']:g} 1/s, lambda_a = {paper['lambda_a']:g}, "
                             f"lambda_v = {paper['lambda_v']:g}, lambda_y = {paper['lambda_y']:g}",
         "position: the note's triple pole at -40 rad/s; lambda_K raised from the note's 30 to 150 after seeing "
         "results (section 7 measures why)"),
        ("improved law", f"lambda_a = {improved['lambda_a']:g}, lambda_v = {improved['lambda_v']:g}, "
                         f"lambda_y = {improved['lambda_y']:g}, lambda_i = {improved['lambda_i']:g}; "
                         f"lambda_K = {improved['lambda_K']:g}, lambda_Ki = {improved['lambda_Ki']:g}",
         f"pole placement: position (s + {p.position_pole:g})^3 (s + {p.integral_pole:g}), stiffness "
         f"(s + {p.stiffness_pole:g})(s + {p.stiffness_integral_pole:g}); rule: the note's position pole, "
         "stiffness pole a fifth of the valve's 2 pi 80 Hz, integral poles a quarter of their loop's"),
        ("improved law, extras", f"anti-windup (integrators frozen while a valve saturates), Coulomb friction "
                                 f"feedforward {p.F_coulomb:g} N along the desired velocity",
         "set before the results; the friction feedforward is kept because it measurably helps (see the "
         "controller's docstring)"),
    ]
    for name, value, why in plant_params.describe():
        rows.append((f"plant: {name}", value, why))
    rows.append(("initial state", f"at rest {INITIAL_OFFSET['y'] * 1e3:g} mm off y_d(0), stiffness "
                                  f"{100 * INITIAL_OFFSET['K']:+g} % off K_d(0), gas at T_cyl",
                 "not on the desired state (simulate(start_on_desired=True) for that)"))
    rows.append(("metrics", "steady = 0.3 s after the last change of y_d or K_d; max errors from t = 0.3 s",
                 "the first 0.3 s is the convergence from the initial offset, listed apart"))
    lines = []
    for name, value, why in rows:
        lines.append(_wrap(f"{name}: {value}", subsequent_indent="      "))
        lines.append(_wrap(f"({why})", indent="      "))
    return lines


def explanation_runs(scenarios, params, *, scenario="fig8", duration=None):
    """Rerun the paper's law on the first-release plant with quantisation or heat exchange changed.

    Parameters
    ----------
    scenarios : mapping of str to Scenario
    params : CylinderParameters
    scenario : str, optional
    duration : float, optional
        Shorter runs (the ``--quick`` job's smoke test).

    Returns
    -------
    list of (str, float, dict)
        ``(variant label, lambda_K, metrics)`` for :data:`EXPLANATION_VARIANTS`.
    """
    from .bench.simulation import metrics, simulate

    sc = scenarios[scenario]
    base = first_release_plant(params)
    out = []
    for label, plant_changes, cylinder_factors, gains in EXPLANATION_VARIANTS:
        cyl = params.replace(**{k: getattr(params, k) * f for k, f in cylinder_factors.items()})
        pp = base.replace(cylinder=cyl, **plant_changes)
        for lk in gains:
            run = simulate(sc, params=params, plant_params=pp, controller="paper", start_on_desired=True,
                           gains={"lambda_K": lk}, duration=duration)
            out.append((label, lk, metrics(run)))
    return out


def _relative_change(new, old):
    return (new - old) / old if old else 0.0


def explanation_lines(explanations):
    """The measured explanations as a table and conclusions drawn from the numbers.

    The wording depends on the measurements (a change under 25 % counts as
    "does not set it"), so the text cannot contradict the table.

    Examples
    --------
    >>> m = lambda mx, st: {"max_stiffness_error_N_per_m": mx, "steady_stiffness_error_N_per_m": st}
    >>> runs = [("as released", 30.0, m(46.0, 7.8)), ("no pressure quantisation", 30.0, m(46.0, 7.1)),
    ...         ("no heat exchange (K_th = 0)", 30.0, m(50.0, 1.5)), ("heat exchange x30", 30.0, m(50.0, 1.5))]
    >>> print(explanation_lines(runs)[-1])  # doctest: +NORMALIZE_WHITESPACE
      lambda_K = 30: without pressure quantisation the steady error goes from 7.80 to 7.10 N/m (-9 %):
      the 12-bit sensors do not set it. Changing the heat exchange (K_th = 0: 1.50, x30: 1.50 N/m) moves
      it by -81 %: it is thermal. The max error (46.0 N/m) moves by at most +9 % with the heat exchange
      changed: it is not thermal.
    """
    lines = ["  Paper's law on the first-release plant (tanh friction, no noise, no valve delay, start on the",
             "  desired state), as in the first release's measurements:",
             f"  {'lambda_K':>8}  {'variant':30}  {'max |e_K|':>10}  {'steady |e_K|':>12}"]
    table = {}
    for label, lk, m in explanations:
        table[(label, lk)] = m
        steady = m["steady_stiffness_error_N_per_m"]
        lines.append(f"  {lk:8g}  {label:30}  {m['max_stiffness_error_N_per_m']:8.1f} N/m  "
                     + (f"{steady:8.2f} N/m" if steady is not None else "n/a"))
    for lk in sorted({lk for _, lk, _ in explanations}):
        base = table.get(("as released", lk))
        if base is None or base["steady_stiffness_error_N_per_m"] is None:
            continue
        s0, m0 = base["steady_stiffness_error_N_per_m"], base["max_stiffness_error_N_per_m"]
        sentences = []
        quant = table.get(("no pressure quantisation", lk))
        if quant is not None:
            change = _relative_change(quant["steady_stiffness_error_N_per_m"], s0)
            verdict = ("the 12-bit sensors do not set it" if abs(change) < 0.25
                       else f"quantisation accounts for about {100 * -change:.0f} % of it")
            sentences.append(f"without pressure quantisation the steady error goes from {s0:.2f} to "
                             f"{quant['steady_stiffness_error_N_per_m']:.2f} N/m ({100 * change:+.0f} %): {verdict}.")
        thermal = [(label, table[(label, lk)]) for label in ("no heat exchange (K_th = 0)", "heat exchange x30")
                   if (label, lk) in table]
        if thermal:
            changes = [_relative_change(m["steady_stiffness_error_N_per_m"], s0) for _, m in thermal]
            strongest = min(changes)
            verdict = ("it is thermal" if strongest <= -0.5 else
                       ("it is partly thermal" if strongest <= -0.25 else "it is not thermal"))
            values = ", ".join(f"{'K_th = 0' if 'K_th = 0' in label else 'x30'}: "
                               f"{m['steady_stiffness_error_N_per_m']:.2f}" for label, m in thermal)
            sentences.append(f"Changing the heat exchange ({values} N/m) moves it by {100 * strongest:+.0f} %: "
                             f"{verdict}.")
            max_changes = [_relative_change(m["max_stiffness_error_N_per_m"], m0) for _, m in thermal]
            worst = min(max_changes)
            sentences.append(f"The max error ({m0:.1f} N/m) moves by at most {100 * max(max_changes, key=abs):+.0f} % "
                             f"with the heat exchange changed: "
                             + ("it is not thermal." if worst > -0.25 else "it is partly thermal."))
        lines.append(_wrap(f"lambda_K = {lk:g}: " + " ".join(sentences)))
    return lines


# -- files ------------------------------------------------------------------------------


def _write_json_atomic(path, data):
    path = os.fspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    write_atomic(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


def _finite(value):
    """JSON-safe copy: non-finite floats become None."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


# -- the job ----------------------------------------------------------------------------


def build_parser():
    """The argument parser of ``python -m pneumatic_case``."""
    import argparse
    import textwrap

    from .studies_cli import COMMAND_HELP

    prog = "python -m pneumatic_case"
    width = max(map(len, COMMAND_HELP)) + 2
    commands = "\n".join(textwrap.fill(text, 79, initial_indent=f"  {name:<{width}}",
                                        subsequent_indent=" " * (width + 2))
                          for name, text in {"(none)": "the whole case study (the options above)",
                                             **COMMAND_HELP}.items())
    parser = CommandParser(
        prog=prog,
        usage=f"{prog} [-h] [--out DIR] [--json FILE] [--quick]\n"
              f"       {prog} {{{','.join(COMMAND_HELP)}}} [options]",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=textwrap.fill("Electropneumatic cylinder case study: structure, inversion, feasibility, "
                                  "closed-loop simulation of the paper's figures 7 and 8, figures and "
                                  "metrics.", 79),
        epilog=f"commands:\n{commands}\n\n" + textwrap.fill(
            "Each command has its own --help ("
            + ", ".join(f"'{prog} {name} --help'" for name in COMMAND_HELP) + "); 'python -m "
            "pneumatic_case.control.c_controller' writes the controller as C.", 79),
    )
    parser.add_argument("--out", default="out", metavar="DIR",
                        help="directory for the figures (default: out/, created if needed)")
    parser.add_argument("--json", metavar="FILE", default=None,
                        help="write the closed-loop metrics as JSON to FILE")
    parser.add_argument("--quick", action="store_true",
                        help=f"run the first {QUICK_DURATION:g} s of each scenario only (for tests)")
    return parser


def _scenarios(quick):
    from .bench.scenarios import figure7, figure8

    out = {}
    for scenario in (figure7(), figure8()):
        if quick:
            scenario = dataclasses.replace(scenario, duration=QUICK_DURATION,
                                           description=f"{scenario.description} [first {QUICK_DURATION:g} s]")
        out[scenario.name] = scenario
    return out


def _run(args, out, err):
    from .studies.feasibility import feasibility
    from .figures import write_figures
    from .cylinder.inversion_study import inverse_model, structural_reports
    from .cylinder.parameters import CylinderParameters
    from .bench.plant import PlantParameters
    from .bench.servovalve import fit_polynomial_model
    from .bench.simulation import metrics, plant_for, simulate

    from .figures import figure_files

    started = time.perf_counter()
    params = CylinderParameters()
    scenarios = _scenarios(args.quick)
    # every output checked before the run (not after it, naming a temporary file): the folder, each
    # figure in it and the JSON file, none of them a link followed, a device, FIFO or directory replaced
    names = figure_files(scenarios)
    check_output_path(args.out, directory=True, files=names, what="--out")
    outputs = [(f"figure {name}", os.path.join(args.out, name)) for name in names]
    if args.json:
        check_output_path(args.json, what="--json")
        outputs.append(("--json", args.json))
    check_distinct_outputs(outputs)
    os.makedirs(args.out, exist_ok=True)  # fail early if the figures cannot be written
    progress = _Progress(err, 9)

    def emit(text=""):
        out.write(fit_lines(text) + "\n")

    def heading(text):
        emit()
        emit(text)
        emit("=" * len(text))

    horizon = next(iter(scenarios.values())).duration

    progress.stage("structural analysis of the control and thermal models")
    reports = structural_reports()
    heading("1. Structure (toolkit)")
    for key in ("control", "thermal"):
        emit(str(reports[key]))
        emit()
    emit(_wrap(thermal_comparison(reports["thermal"])))

    progress.stage("inverse model and check against the hand-derived (14)-(15)")
    inv = inverse_model()
    check = hand_derivation_check(params)
    heading("2. Inverse model (toolkit)")
    emit(f"  outputs {', '.join(inv.outputs)}; inputs {', '.join(inv.inputs)}; flat: {'yes' if inv.is_flat else 'no'}")
    for name, order in inv.orders.items():
        emit(f"  {name} enters with its derivatives up to order {order}")
    diffs = check["max_rel_diff"]
    emit(_wrap(f"toolkit vs hand-derived (14)/(15) at {check['n_points']} random points (y, y', y'', y''', K, "
               "K'): " + ", ".join(f"{k} max relative difference {v:.1e}" for k, v in diffs.items()),
               subsequent_indent="    "))
    same = all(v < 1e-9 for v in diffs.values())
    emit("  => the toolkit's q_P and q_N " + ("equal the hand-derived forms." if same else
                                              "DIFFER from the hand-derived forms."))
    emit(_wrap(f"Erratum: the paper prints the last term of (15) (q_P) with a minus sign; with it q_P differs "
               f"from the toolkit's by up to {100 * check['printed_max_rel_diff']:.0f} % at the same points. "
               f"Differentiating (7) gives the plus sign, as does the P/N symmetry (swap P and N, y -> -y): "
               f"the printed minus is a misprint.", indent="  "))

    progress.stage("servovalve polynomial model (16)")
    valve = fit_polynomial_model(params)
    heading("3. Servovalve model (16)")
    emit(f"  {valve.statistics}")
    emit(f"  fitted over [{valve.pressure_range[0] / 1e5:g}, {valve.pressure_range[1] / 1e5:g}] bar, "
         f"u in [-{valve.u_max:g}, {valve.u_max:g}] V; phi of degree {valve.phi_polynomial.degree()}, "
         f"psi of degree {valve.psi_positive.degree()} (one per sign of u)")

    progress.stage("feasibility of the desired trajectories")
    feasible = {name: feasibility(sc, params, valve) for name, sc in scenarios.items()}
    heading("4. Feasibility (toolkit inverse along the desired trajectories, 1 ms grid)")
    for res in feasible.values():
        emit(str(res))

    progress.stage("inversion to the valve voltages in one step")
    from .cylinder.voltage_inversion import compare_routes, voltage_report

    t0 = time.perf_counter()
    voltage_structure = voltage_report()
    voltage_time = time.perf_counter() - t0
    heading("4b. Inversion to the valve voltages (servovalves as modulated resistors with law (16))")
    emit(str(voltage_structure))
    routes = {name: compare_routes(sc, params) for name, sc in scenarios.items()}
    for name, r in routes.items():
        emit(_wrap(f"{name}: one-step u_P, u_N vs two-step (flows, then (16) solved for u): max |difference| "
                   f"{r['max_abs_difference_u_P']:.1e} / {r['max_abs_difference_u_N']:.1e} V "
                   f"(voltages up to {r['max_abs_u_P']:.2f} / {r['max_abs_u_N']:.2f} V)", subsequent_indent="    "))
        emit(_wrap(f"psi comes closest to 0 at {1e3 * r['min_psi_P']:.3f} g/(s V) (t = {r['t_min_psi_P']:.3f} s, "
                   f"servo P) and {1e3 * r['min_psi_N']:.3f} g/(s V) (t = {r['t_min_psi_N']:.3f} s, servo N): "
                   "the inverse exists all along", indent="    "))
    emit(f"  (structure, Lie degrees with the voltages as inputs: {voltage_time:.2f} s)")

    progress.stage("the plants and the controllers: every assumed value, the drawn plant")
    from .studies.robustness import HEADLINE_SEED, draw_lines, draw_plant, measured_valve_model, perturbed_plant

    t0 = time.perf_counter()
    plant_params = PlantParameters(cylinder=params)
    plant = plant_for(plant_params)
    plant_time = time.perf_counter() - t0
    draw = dict(draw_plant(np.random.default_rng(HEADLINE_SEED)))
    drawn_params = perturbed_plant(draw, params)
    plants = {"nominal": (plant, plant_params), "drawn": (plant_for(drawn_params), drawn_params)}
    # the controller's valve model (16): fitted to bench flow measurements of each plant's own valve
    valve_models = {key: measured_valve_model(pp, 0) for key, (_, pp) in plants.items()}
    heading("5. Assumptions: plant, controllers, initial state, metrics")
    for line in assumption_lines(params, plant_params):
        emit(line)
    emit(_wrap(f"The headline plant ('drawn') departs from the nominal one by a draw (seed {HEADLINE_SEED}) from "
               "the stated tolerances (pneumatic_case.studies.robustness.FACTOR_RANGES, ERROR_RANGES: the Monte Carlo's); "
               "the controller keeps the nominal model except what the bench's calibration identifies "
               "(pneumatic_case.bench.calibration: sensor offsets and gains, position zero, dead volumes) and its valve "
               "model, fitted to bench flow measurements (1 % + 0.02 g/s noise) of the plant's valve:"))
    for line in draw_lines(draw):
        emit("    " + line)
    from .bench.calibration import calibrate

    identified = calibrate(drawn_params, seed=0, params=params)
    emit(_wrap("Identified on the drawn plant (true in brackets): pressure offsets " + ", ".join(
        f"{o / 1e3:+.3f} ({t / 1e3:+.3f}) kPa" for o, t in zip(identified.pressure_offsets,
                                                            drawn_params.pressure_offsets))
        + "; gain errors " + ", ".join(f"{100 * g:+.3f} ({100 * t:+.3f}) %" for g, t in zip(
            identified.pressure_gains, drawn_params.pressure_gain_errors))
        + f"; position zero {identified.position_offset * 1e3:+.4f} ({drawn_params.position_offset * 1e3:+.4f}) mm"
        + "; dead volumes " + ", ".join(f"{v * 1e6:.3f} ({t * 1e6:.3f}) cm^3" for v, t in zip(
            identified.dead_volumes, drawn_params.cylinder.dead_volumes))))

    progress.stage("simulations (nominal and drawn plants: improved law, the paper's law; open loop)")
    from .bench.calibration import deployed_controller

    # (plant, calibrated): the deployed controller is built from the bench's calibration of its plant
    setups = {"nominal": ("nominal", True), "drawn": ("drawn", True), "drawn, uncalibrated": ("drawn", False)}
    every = {key: {law: {} for law in CONTROLLERS} for key in setups}
    calibrations = {}
    one_step = {}
    opened = {}
    for name, sc in scenarios.items():
        for key, (plant_key, calibrated) in setups.items():
            bench, bench_params = plants[plant_key]
            for law in CONTROLLERS:
                ctrl, calibrations[key] = deployed_controller(sc, law, bench_params, 0, calibrated=calibrated,
                                                              nominal=params)
                callback = progress.percent(f"{name} {law}, {key} plant")
                every[key][law][name] = simulate(sc, params=ctrl.params, plant=bench, controller=ctrl,
                                                 progress=callback)
                callback.done()
        callback = progress.percent(f"{name} open loop, drawn plant")
        opened[name] = simulate(sc, params=params, plant=plants["drawn"][0], feedback=False, progress=callback,
                                valve_model=valve_models["drawn"])
        callback.done()
        # the improved law again, decoupled in the voltages directly (the one-step inverse)
        callback = progress.percent(f"{name} improved, one-step route, nominal plant")
        ctrl, _ = deployed_controller(sc, "improved", plant_params, 0, nominal=params, route="voltages")
        one_step[name] = simulate(sc, params=ctrl.params, plant=plant, progress=callback, controller=ctrl)
        callback.done()
    runs = every["drawn"]
    closed = runs["improved"]
    every_metrics = {key: {law: {name: metrics(run) for name, run in by.items()} for law, by in laws.items()}
                     for key, laws in every.items()}
    run_metrics = every_metrics["drawn"]
    closed_metrics = run_metrics["improved"]
    open_metrics = {name: metrics(run) for name, run in opened.items()}

    heading(f"6. Closed loop vs the paper's published outcome ({horizon:g} s scenarios)")
    if args.quick:
        emit(f"  (--quick: only the first {horizon:g} s of each scenario; steady state is the rest before the move)")
    t_window = next(iter(closed_metrics.values()))["tracking_from_s"]
    emit(_wrap("Both plants: Karnopp stick-slip friction, sensor noise and quantisation, valve dynamics and delay, "
               f"start off the desired state (see 5); the drawn plant adds the draw above. Max errors over "
               f"t >= t0 = {t_window:g} s (the first {t_window:g} s are the convergence from the initial offset; "
               "the full-run maxima are listed below each table). The controller clips its commands at +-10 V, so "
               "the paper's 'inputs within +-10 V' holds by construction; the last row asks for no saturation "
               "after t0. The same criteria judge the robustness study's runs."))
    verdicts = {}
    for key, label in (("nominal", "nominal plant, calibrated controller"),
                       ("drawn", f"drawn plant (seed {HEADLINE_SEED}), calibrated controller: the headline"),
                       ("drawn, uncalibrated", f"drawn plant (seed {HEADLINE_SEED}), controller uncalibrated "
                                               "(nominal model)")):
        for name in scenarios:
            emit(f"  {name}, {label}:")
            table, verdict = results_table({f"{law} law": every_metrics[key][law][name] for law in CONTROLLERS},
                                           criteria=JOB_CRITERIA)
            emit(table)
            for law in CONTROLLERS:
                verdicts[(key, name, law)] = v = verdict[f"{law} law"]
                m = every_metrics[key][law][name]
                missed = [crit for k, crit, *_ in JOB_CRITERIA if v[k] is False]
                emit(_wrap(f"{law}: " + ("every published bound met" if not missed else "NOT MET: " + ", ".join(missed))
                           + f"; saturated {100 * m['input_saturation_fraction']:.1f} % of the samples; full run "
                             f"(t >= 0) max |e_y| {1e3 * m['full_run_max_position_error_m']:.2f} mm, max |e_K| "
                             f"{m['full_run_max_stiffness_error_N_per_m']:.1f} N/m", indent="    "))

    for name in scenarios:
        a, b = every["nominal"]["improved"][name].signals, one_step[name].signals
        du = max(float(np.max(np.abs(a["u_P"] - b["u_P"]))), float(np.max(np.abs(a["u_N"] - b["u_N"]))))
        mb = metrics(one_step[name])
        emit(_wrap(f"{name} improved, nominal plant, one-step route (law decoupled in the voltages, servovalves "
                   f"as MR): max |u difference| {du:.1e} V against the two-step route; max |e_y| "
                   f"{1e3 * mb['max_position_error_m']:.2f} mm, max |e_K| {mb['max_stiffness_error_N_per_m']:.1f} N/m"))

    from .studies.tolerances import tolerance_lines

    heading("6b. Tolerances: how precisely each error must be known for the stiffness bounds")
    emit(_wrap("At rest the improved law puts its estimates on the set-points; an error alone then leaves this "
               "steady stiffness error (pneumatic_case.studies.tolerances, exact at the holds y = +-0.15 m, K_d 2000 / "
               "2500 N/m, worst). Columns: the error that spends the 2 N/m (steady) or the 45 N/m (max) bound "
               "alone; the stated raw tolerance and the stiffness error it leaves; the residue after the bench's "
               "calibration and its stiffness error."))
    for line in tolerance_lines():
        emit(line)

    progress.stage("measured explanations (first-release plant, fig8)")
    explanations = explanation_runs(scenarios, params, duration=0.4 if args.quick else None)
    heading("7. What sets the stiffness error of the paper's law (measured, not guessed)")
    if args.quick:
        emit("  (--quick: 0.4 s runs, the rest before the first move; run the full job for the measurements)")
    for line in explanation_lines(explanations):
        emit(line)

    heading("8. Open-loop inverse (feedforward only) vs closed loop (improved law), drawn plant")
    for name in scenarios:
        o, c = opened[name].signals, closed[name].signals
        emit(_wrap(f"{name}: open loop max |e_y| {1e3 * open_metrics[name]['max_position_error_m']:.2f} mm "
             f"(final {1e3 * o['e_y'][-1]:+.2f} mm), max |e_K| {open_metrics[name]['max_stiffness_error_N_per_m']:.1f} N/m "
             f"(final {o['e_K'][-1]:+.1f} N/m); closed loop max |e_y| "
             f"{1e3 * closed_metrics[name]['max_position_error_m']:.2f} mm (final {1e3 * c['e_y'][-1]:+.2f} mm), "
             f"max |e_K| {closed_metrics[name]['max_stiffness_error_N_per_m']:.1f} N/m "
             f"(final {c['e_K'][-1]:+.1f} N/m)"))
    emit(_wrap("Without feedback the inverse alone drifts: the control model omits dry friction and the heat "
               "exchange, and model (16) differs from the valve's characteristic; the feedback rejects these."))

    heading("9. Timings")
    emit(f"  plant built in {plant_time:.2f} s (once, shared by every run)")
    for law in CONTROLLERS:
        for name, run in runs[law].items():
            emit(f"  {name} {law} (drawn plant): {run.t[-1] - run.t[0]:.2f} s simulated in {run.wall_time:.2f} s, "
                 f"real-time factor {run.real_time_factor:.2f}")
    for name, run in opened.items():
        emit(f"  {name} open loop: {run.t[-1] - run.t[0]:.2f} s simulated in {run.wall_time:.2f} s, "
             f"real-time factor {run.real_time_factor:.2f}")

    progress.stage(f"figures to {args.out}" + (f" and metrics to {args.json}" if args.json else ""))
    written = write_figures(args.out, params=params, valve_model=valve_models["nominal"],
                            feasibility_results=list(feasible.values()),
                            closed_runs=closed, open_runs=opened, reference_runs=runs["paper"])
    emit()
    emit("Figures:")
    for path in written.values():
        emit(f"  {path}")
    if args.json:
        data = {name: {key: closed_metrics[name][key] for key in METRIC_KEYS} for name in scenarios}
        data["extra"] = {
            name: {
                "controller": "improved",
                "plant": f"drawn (seed {HEADLINE_SEED})",
                "real_time_factor": closed[name].real_time_factor,
                "wall_time_s": closed[name].wall_time,
                "open_loop_real_time_factor": opened[name].real_time_factor,
                "open_loop": {key: open_metrics[name][key] for key in METRIC_KEYS},
                "paper_law": dict(run_metrics["paper"][name]),
                "improved_law": dict(closed_metrics[name]),
                "paper_outcome_met": verdicts[("drawn", name, "improved")],
                "paper_law_outcome_met": verdicts[("drawn", name, "paper")],
                "nominal_plant": {law: dict(every_metrics["nominal"][law][name]) for law in CONTROLLERS},
                "nominal_plant_outcome_met": {law: verdicts[("nominal", name, law)] for law in CONTROLLERS},
                "feasible": feasible[name].feasible,
            }
            for name in scenarios
        }
        data["extra"]["drawn_plant"] = {"seed": HEADLINE_SEED, "draw": draw,
                                        "calibration": identified.as_dict()}
        for name in scenarios:
            data["extra"][name]["drawn_plant_uncalibrated"] = {
                law: dict(every_metrics["drawn, uncalibrated"][law][name]) for law in CONTROLLERS}
        data["extra"]["gains"] = {law: runs[law][next(iter(scenarios))].gains for law in CONTROLLERS}
        data["extra"]["explanations"] = [{"label": label, "lambda_K": lk, **m} for label, lk, m in explanations]
        data["extra"]["plant_build_s"] = plant_time
        data["extra"]["voltage_inversion"] = {"orders": voltage_structure.orders, "routes": routes}
        data["extra"]["duration_s"] = horizon
        data["extra"]["quick"] = bool(args.quick)
        _write_json_atomic(args.json, _finite(data))
        emit(f"Metrics: {args.json}")
    emit(f"Total time {time.perf_counter() - started:.1f} s")
    return _STATUS_OK


def main(argv=None):
    """Run the case study; return the exit status.

    Parameters
    ----------
    argv : list of str, optional
        Arguments after the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 2 on any error (one line on standard error).
    """
    return run_command(build_parser(), argv, lambda args: _run(args, sys.stdout, sys.stderr))
