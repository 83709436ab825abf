"""Robustness of the closed loop to a plant that is not the controller's model.

Only the plant is perturbed, by multiplicative factors on the load mass ``M``, the viscous
friction ``b``, the dry friction (Coulomb and static levels together), the
dead volumes, the valve capacity (its sonic conductance), the valve
bandwidth, and the supply pressure and temperature (the valves' orifices
stay the same: changing ``P_S`` or ``T_S`` does not rescale them), through
:meth:`pneumatic_case.bench.plant.PlantParameters.perturbed`, and by the sensor and valve errors
of :data:`ERROR_RANGES`.  The controller keeps the nominal model except what the bench's
calibration identifies on each plant (:func:`pneumatic_case.bench.calibration.deployed_controller`;
``calibrated=False``: the nominal model, raw readings).  The plant keeps its
own nominal departures from the control model (stick-slip friction, sensor
noise and quantisation, valve delay, a start off the desired state; see
:func:`pneumatic_case.bench.simulation.simulate`).  Two studies, both sweeps of independent closed-loop runs
(:func:`bondgraph.sweeps.run_sweep`):

* **one at a time** (:func:`one_at_a_time`): each factor over a few values,
  the others nominal, both scenarios (figures 7 and 8);
* **Monte Carlo** (:func:`monte_carlo`): every factor drawn at once,
  log-uniformly within :data:`FACTOR_RANGES`' ranges, seeded, on figure 8
  (the harder scenario: the stiffness changes during the moves).

Each run, of either study, is judged on the main job's criteria
(:data:`pneumatic_case.cli.JOB_CRITERIA`): the paper's published bounds
(max position error < 2.5 mm, steady < 1.2 mm, max stiffness error
<= 45 N/m, steady < 2 N/m, pressures in [1, 7] bar, inputs within +-10 V,
met by construction since the controller clips its commands) and no
saturation after the initial convergence (``tracking_input_range_V``); the
fraction of samples at the limit is reported beside them.

Examples
--------
>>> run = robustness_run("fig7", "paper", (("M", 1.0),), 0, 0.5)
>>> run["law"], sorted(run["met"])[:2]
('paper', ['input_range_V', 'max_position_error_m'])
"""

import math

import numpy as np

from bondgraph.exceptions import ModelError
from bondgraph.resources import MAX_SEED, check_count, check_memory, check_seed

from ..cylinder.parameters import CylinderParameters
from ..bench.calibration import measured_valve_model  # noqa: F401  (re-exported: the Monte Carlo's valve map)
from bondgraph.sweeps import run_sweep

__all__ = [
    "FACTOR_RANGES",
    "ERROR_RANGES",
    "LAWS",
    "perturbed_plant",
    "measured_valve_model",
    "draw_plant",
    "draw_lines",
    "HEADLINE_SEED",
    "robustness_run",
    "check_study_arguments",
    "one_at_a_time",
    "monte_carlo",
    "RobustnessStudy",
    "robustness_study",
]

#: Perturbation name -> (description, one-at-a-time factors, Monte Carlo range of the factor).
#: The ranges are assumptions about how well a bench is known (the dead volumes from the
#: drawings within 20-25 %).  The controller identifies the dead volumes on each plant (stepped
#: compression test): one at a time, x0.5 and x2 are identified within 0.3 % and the improved law
#: meets every bound; at x4 the identification is 1.5-2 % low (a thermal bias) and the steady
#: stiffness error 16-19 N/m (README, "Sizing by inversion, robustness").
FACTOR_RANGES = {
    "M": ("load mass", (0.5, 0.75, 1.5, 2.0), (0.8, 1.25)),
    "b": ("viscous friction", (0.5, 1.5, 2.0, 3.0), (0.5, 2.0)),
    "dry_friction": ("dry friction (Coulomb and static)", (0.5, 2.0, 3.0), (0.5, 2.0)),
    "dead_volume": ("dead volumes", (0.5, 2.0, 4.0), (0.8, 1.25)),
    "valve_capacity": ("valve capacity", (0.6, 0.8, 1.25), (0.8, 1.2)),
    "valve_bandwidth": ("valve bandwidth", (0.375, 0.625, 1.5), (0.5, 1.25)),
    "P_S": ("supply pressure", (0.9, 0.95, 1.05), (0.95, 1.05)),
    "T_S": ("supply temperature", (0.95, 1.05), (0.966, 1.034)),
}

#: Sensor and valve error name -> (description, one-at-a-time values, Monte Carlo range, unit, per chamber).
#: Additive errors (zero on the nominal plant), drawn uniformly; the pressure sensors' are drawn for each
#: chamber (a pair P, N), the valve errors are the same on both valves.  Industrial tolerances: pressure
#: transmitters +-0.25-0.5 % of the 10 bar full scale in offset (2.5-5 kPa) and in gain; a position sensor
#: mounted without a reference: a zero within +-2 mm; proportional valves: a dead band of a few percent
#: of the input range, a null offset of the same size, hysteresis below 1 %, flow gains within +-10 %.
ERROR_RANGES = {
    "pressure_offset": ("pressure sensor offset", (2.5e3, 5e3), (-5e3, 5e3), "Pa", True),
    "pressure_gain": ("pressure sensor gain error", (0.0025, 0.005), (-0.005, 0.005), "", True),
    "position_offset": ("position sensor zero offset", (0.5e-3, 2e-3), (-2e-3, 2e-3), "m", False),
    "valve_dead_band": ("valve dead band (width)", (0.1, 0.3), (0.0, 0.3), "V", False),
    "valve_null_offset": ("valve null offset", (0.1, 0.3), (-0.3, 0.3), "V", False),
    "valve_hysteresis": ("valve hysteresis (width)", (0.05, 0.1), (0.0, 0.1), "V", False),
    "valve_gain_asymmetry": ("valve flow-gain asymmetry", (0.05, 0.1), (-0.1, 0.1), "", False),
}

#: Control laws compared: the paper's (23) and the improved one (integral action, anti-windup).
LAWS = ("paper", "improved")

#: The scenarios' metrics judged against the bounds (the job's criteria, saturation included).
METRICS = ("max_position_error_m", "steady_position_error_m", "max_stiffness_error_N_per_m",
           "steady_stiffness_error_N_per_m", "pressure_range_bar", "input_range_V", "tracking_input_range_V")


def _check_factors(factors):
    factors = dict(factors)
    for name in factors:
        if name not in FACTOR_RANGES and name not in ERROR_RANGES:
            raise ModelError(f"unknown perturbation {name!r} (known: {', '.join([*FACTOR_RANGES, *ERROR_RANGES])})")
    return factors


#: Memory a Monte Carlo run holds per law until the study ends (its draw, task and result row), bytes:
#: the estimate that bounds ``runs`` before anything is drawn.
BYTES_PER_RUN = 16_000


def _laws(laws):
    """The laws of a study: a sequence of names among :data:`LAWS` (default both); never a bare string."""
    if laws is None:
        return LAWS
    if isinstance(laws, str) or not hasattr(laws, "__iter__"):
        raise ModelError(f"laws must be a sequence of law names among {', '.join(LAWS)} (got {laws!r:.60})")
    laws = tuple(laws)
    unknown = [law for law in laws if law not in LAWS]
    if unknown or not laws:
        raise ModelError(f"laws: unknown law {unknown[0]!r} (known: {', '.join(LAWS)})" if unknown
                         else "laws: give at least one law")
    return laws


def _check_perturbations(perturbations):
    """A mapping of perturbation names to sequences of values (``{"M": (0.5, 2.0)}``)."""
    from bondgraph.arguments import require_mapping

    for name, values in require_mapping(perturbations, "perturbations", allow_none=False).items():
        if isinstance(values, str) or not hasattr(values, "__iter__"):
            raise ModelError(f"perturbations[{name!r}] must be a sequence of values, e.g. (0.5, 2.0) "
                             f"(got {values!r:.60})")


def check_study_arguments(runs=None, seed=0, duration=None, laws=()):
    """The counts of a study, checked before any run: ``runs``, ``seed`` (and every plant seed), ``duration``.

    ``runs`` is bounded by memory (:data:`BYTES_PER_RUN` per run and law, at most half the memory
    available), ``seed`` and the last plant's seed ``seed + runs - 1`` by numpy's ``0 <= seed < 2**64``,
    ``duration`` by :func:`pneumatic_case.bench.simulation.check_duration`.

    Returns
    -------
    tuple
        ``(runs, seed, duration)``, checked.

    Examples
    --------
    >>> check_study_arguments(runs=10**12, laws=LAWS)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: runs = 1000000000000 would need about ... of memory; ...
    """
    seed = check_seed(seed)
    if runs is not None:
        runs = check_count(runs, "runs", minimum=0)
        check_memory(runs * max(1, len(laws)) * BYTES_PER_RUN, f"runs = {runs}")
        if runs and seed + runs - 1 > MAX_SEED:
            raise ModelError(f"seed + runs - 1 (the last plant's seed) must be at most 2**64 - 1 (got {seed + runs - 1})")
    if duration is not None:
        from ..bench.simulation import check_duration

        duration = check_duration(duration)
    return runs, seed, duration


def perturbed_plant(factors, nominal=None):
    """The plant of a run: *nominal* with multiplicative factors and sensor and valve errors.

    Parameters
    ----------
    factors : mapping
        Keys of :data:`FACTOR_RANGES` (factors) and :data:`ERROR_RANGES`
        (additive errors).
    nominal : CylinderParameters, optional

    Returns
    -------
    PlantParameters

    Examples
    --------
    >>> pp = perturbed_plant({"M": 1.5, "pressure_offset": (1e3, -2e3)})
    >>> pp.cylinder.M, pp.pressure_offsets
    (25.5, (1000.0, -2000.0))
    """
    from ..bench.plant import PlantParameters

    factors = _check_factors(factors)
    nominal = CylinderParameters() if nominal is None else nominal
    plant = PlantParameters(cylinder=nominal).perturbed(**{k: v for k, v in factors.items() if k in FACTOR_RANGES})
    return plant.with_errors(**{k: v for k, v in factors.items() if k in ERROR_RANGES})


def _simulate(scenario, law, factors, seed, duration, calibrated=True):
    from ..bench.calibration import deployed_controller
    from ..bench.simulation import simulate

    nominal = CylinderParameters()
    plant_params = perturbed_plant(factors, nominal)
    controller, calibration = deployed_controller(scenario, law, plant_params, seed, calibrated=calibrated,
                                                  nominal=nominal)
    run = simulate(scenario, params=controller.params, plant_params=plant_params, controller=controller, seed=seed,
                   duration=duration)
    return run, calibration


def robustness_run(scenario_name, law, factors, seed, duration=None, calibrated=True):
    """One closed-loop run against a perturbed plant, judged against the paper's bounds (a sweep task).

    Parameters
    ----------
    scenario_name : {"fig7", "fig8"}
    law : {"paper", "improved"}
    factors : tuple of (str, float)
        Multiplicative factors on the plant (keys of :data:`FACTOR_RANGES`).
    seed : int
        Seed of the plant's random parts (sensor noise), when it has any.
    duration : float, optional
        Shorter horizon than the scenario's (tests, quick runs).
    calibrated : bool, optional
        True (default): the deployed controller, built from the bench's
        calibration and identification of this plant
        (:func:`pneumatic_case.bench.calibration.deployed_controller`); False: the
        nominal model (the valve map still measured).

    Returns
    -------
    dict
        ``scenario, law, factors, seed, calibrated, calibration`` (the
        identified values, or None), the :func:`~pneumatic_case.bench.simulation.metrics`
        under ``metrics``, ``met`` (criterion -> True/False/None),
        ``all_met``, ``saturated_fraction`` (samples with an input at the
        limit), the errors of the initial convergence left out of the
        maxima (``initial_max_*``, see :func:`~pneumatic_case.bench.simulation.metrics`)
        and ``worst_ratio`` (largest error / bound over the four
        error bounds).
    """
    from ..cli import JOB_CRITERIA, PAPER_OUTCOME, results_table
    from ..bench.scenarios import scenarios
    from ..bench.simulation import metrics

    known = scenarios()
    if scenario_name not in known:
        raise ModelError(f"unknown scenario {scenario_name!r} (known: {', '.join(known)})")
    factor_map = _check_factors(factors)
    run, calibration = _simulate(known[scenario_name], law, factor_map, int(seed), duration, bool(calibrated))
    m = metrics(run)
    _, verdicts = results_table({scenario_name: m}, criteria=JOB_CRITERIA)
    met = verdicts[scenario_name]
    ratios = [m[key] / bound for key, _, kind, bound, _, _ in PAPER_OUTCOME
              if kind in ("<", "<=") and m.get(key) is not None]
    return {"scenario": scenario_name, "law": law, "factors": dict(factor_map), "seed": int(seed),
            "calibrated": bool(calibrated), "calibration": None if calibration is None else calibration.as_dict(),
            "metrics": {k: m[k] for k in METRICS}, "met": met,
            "all_met": all(v is not False for v in met.values()),
            "saturated_fraction": m["input_saturation_fraction"],
            "initial_max_position_error_m": m.get("initial_max_position_error_m"),
            "initial_max_stiffness_error_N_per_m": m.get("initial_max_stiffness_error_N_per_m"),
            "worst_ratio": float(max(ratios)) if ratios else None}


def one_at_a_time(*, perturbations=None, laws=None, scenario_names=("fig7", "fig8"), duration=None, seed=0,
                  executor=None, workers=None, progress=None, calibrated=True):
    """Each factor changed alone on the plant: one row per (factor, value, law, scenario).

    Parameters
    ----------
    perturbations : mapping of str to sequence of float, optional
        Factors to try per perturbation (default: those of :data:`FACTOR_RANGES`);
        the nominal plant (all factors 1) is always run once.
    laws : sequence of str, optional
        Default :data:`LAWS`, both.
    scenario_names : sequence of str, optional
    duration : float, optional
    seed : int, optional
    executor, workers, progress
        As for :func:`bondgraph.sweeps.run_sweep`.

    Returns
    -------
    list of dict
        :func:`robustness_run` results, with ``parameter`` (None for the
        nominal plant) and ``factor`` added.

    Examples
    --------
    >>> rows = one_at_a_time(perturbations={"M": (2.0,)}, laws=("improved",), scenario_names=("fig7",),
    ...                      duration=0.6, workers=1)
    >>> [(r["parameter"], r["factor"], r["law"]) for r in rows]
    [(None, 1.0, 'improved'), ('M', 2.0, 'improved')]
    """
    _, seed, duration = check_study_arguments(seed=seed, duration=duration)
    if perturbations is None:
        perturbations = {name: spec[1] for name, spec in [*FACTOR_RANGES.items(), *ERROR_RANGES.items()]}
    laws = _laws(laws)
    _check_perturbations(perturbations)
    if isinstance(scenario_names, str) or not hasattr(scenario_names, "__iter__"):
        raise ModelError(f"scenario_names must be a sequence of scenario names such as ('fig7', 'fig8') "
                         f"(got {scenario_names!r:.60})")
    points = [(None, 1.0)] + [(name, float(f)) for name, values in perturbations.items() for f in values]
    for name, _ in points[1:]:
        _check_factors({name: 1.0})
    tasks, labels = [], []
    for name, factor in points:
        factors = () if name is None else ((name, factor),)
        for law in laws:
            for scenario_name in scenario_names:
                tasks.append((scenario_name, law, factors, int(seed), duration, bool(calibrated)))
                labels.append((name, factor))
    rows = run_sweep(robustness_run, tasks, executor=executor, workers=workers, progress=progress)
    return [dict(row, parameter=name, factor=factor) for row, (name, factor) in zip(rows, labels)]


def draw_plant(rng):
    """One random plant: every factor (log-uniform) and every error (uniform) of the stated tolerances.

    Parameters
    ----------
    rng : numpy.random.Generator

    Returns
    -------
    tuple of (str, value)
        Names of :data:`FACTOR_RANGES`, then of :data:`ERROR_RANGES`; the
        pressure sensors' errors are pairs (P, N).

    Examples
    --------
    >>> draw = dict(draw_plant(np.random.default_rng(0)))
    >>> len(draw["pressure_offset"]), 0.8 <= draw["M"] <= 1.25
    (2, True)
    """
    draw = [(name, float(np.exp(rng.uniform(math.log(lo), math.log(hi)))))
            for name, (_, _, (lo, hi)) in FACTOR_RANGES.items()]
    for name, (_, _, (lo, hi), _, pair) in ERROR_RANGES.items():
        draw.append((name, (float(rng.uniform(lo, hi)), float(rng.uniform(lo, hi))) if pair
                     else float(rng.uniform(lo, hi))))
    return tuple(draw)


#: Seed of the main job's headline plant (one draw of :func:`draw_plant`).
HEADLINE_SEED = 2003


def _error_text(name, value):
    unit = ERROR_RANGES[name][3]
    scale, shown = {"Pa": (1e-3, "kPa"), "m": (1e3, "mm"), "V": (1.0, "V"), "": (100.0, "%")}[unit]
    values = value if isinstance(value, (tuple, list)) else (value,)
    text = " / ".join(f"{v * scale:+.3g}" for v in values)
    return f"{text} {shown}" + (" (P / N)" if len(values) == 2 else "")


def draw_lines(draw):
    """The draw of a plant as short lines, ``name: value (description)``, at most 100 columns.

    Examples
    --------
    >>> draw_lines({"M": 1.25, "position_offset": 1e-3})
    ['M x1.25 (load mass)', 'position_offset +1 mm (position sensor zero offset)']
    """
    lines = []
    for name, value in dict(draw).items():
        if name in FACTOR_RANGES:
            lines.append(f"{name} x{value:.3g} ({FACTOR_RANGES[name][0]})")
        else:
            lines.append(f"{name} {_error_text(name, value)} ({ERROR_RANGES[name][0]})")
    return lines


def _draws(runs, seed):
    rng = np.random.default_rng(seed)
    return [draw_plant(rng) for _ in range(runs)]


def monte_carlo(runs=50, *, laws=None, scenario_name="fig8", duration=None, seed=0, executor=None, workers=None,
                progress=None, calibrated=True):
    """Every factor drawn at once (log-uniform in :data:`FACTOR_RANGES`' ranges), seeded.

    The same draws are used for every law, so the laws are compared on the
    same plants.

    Parameters
    ----------
    runs : int, optional
        Random plants (each simulated once per law).
    laws, scenario_name, duration, executor, workers, progress
        As for :func:`one_at_a_time`.
    seed : int, optional
        Seed of the draws; run ``i`` gets plant seed ``seed + i``.

    Returns
    -------
    list of dict
        :func:`robustness_run` results with ``draw`` (the plant's index).

    Examples
    --------
    >>> rows = monte_carlo(1, laws=("paper",), duration=0.6, seed=7, workers=1)
    >>> rows[0]["draw"], sorted(rows[0]["factors"]) == sorted([*FACTOR_RANGES, *ERROR_RANGES])
    (0, True)
    """
    laws = _laws(laws)
    runs = check_count(runs, "runs", minimum=1)
    runs, seed, duration = check_study_arguments(runs, seed, duration, laws)
    draws = _draws(runs, seed)
    tasks, index = [], []
    for i, factors in enumerate(draws):
        for law in laws:
            tasks.append((scenario_name, law, factors, int(seed) + i, duration, bool(calibrated)))
            index.append(i)
    rows = run_sweep(robustness_run, tasks, executor=executor, workers=workers, progress=progress)
    return [dict(row, draw=i) for row, i in zip(rows, index)]


_LABELS = {"max_position_error_m": ("max position error", 1e3, "mm"),
           "steady_position_error_m": ("steady position error", 1e3, "mm"),
           "max_stiffness_error_N_per_m": ("max stiffness error", 1.0, "N/m"),
           "steady_stiffness_error_N_per_m": ("steady stiffness error", 1.0, "N/m"),
           "pressure_range_bar": ("pressures", 1.0, "bar"),
           "input_range_V": ("inputs", 1.0, "V"),
           "tracking_input_range_V": ("inputs not saturated", 1.0, "V")}


def _value_text(key, value):
    _, scale, unit = _LABELS[key]
    return f"[{value[0]:.2f}, {value[1]:.2f}] {unit}" if isinstance(value, list) else f"{value * scale:.2f} {unit}"


def _factor_text(name, value):
    """``x1.5`` for a factor, ``2500 Pa`` for an error."""
    if name in ERROR_RANGES:
        unit = ERROR_RANGES[name][3]
        if isinstance(value, (list, tuple)):
            return "(" + ", ".join(f"{v:g}" for v in value) + f") {unit}".rstrip()
        return f"{value:g} {unit}".rstrip()
    return f"x{value:g}"


def _failures(row):
    """The bounds a run misses, as short phrases with the value."""
    return [f"{_LABELS[key][0]} {_value_text(key, row['metrics'][key])}"
            for key, verdict in row["met"].items() if verdict is False]


class RobustnessStudy:
    """Both robustness studies and their summaries.

    Built by :func:`robustness_study`.

    Attributes
    ----------
    one_at_a_time : list of dict
    monte_carlo : list of dict
    laws : tuple of str
    """

    def __init__(self, one_at_a_time_rows, monte_carlo_rows, laws):
        self.one_at_a_time = list(one_at_a_time_rows)
        self.monte_carlo = list(monte_carlo_rows)
        self.laws = tuple(laws)

    def bounds_table(self):
        """Per (parameter, factor, law, scenario): which bounds are met.

        Returns
        -------
        list of dict
            ``parameter, factor, law, scenario, met, all_met, failures``.
        """
        return [{"parameter": r["parameter"] or "nominal", "factor": r["factor"], "law": r["law"],
                 "scenario": r["scenario"], "met": r["met"], "all_met": r["all_met"], "failures": _failures(r)}
                for r in self.one_at_a_time]

    def worst_case(self):
        """The run with the largest error relative to its bound, per law and study.

        Returns
        -------
        dict
            ``{"one_at_a_time": {law: row}, "monte_carlo": {law: row}}``.
        """
        out = {}
        for study, rows in (("one_at_a_time", self.one_at_a_time), ("monte_carlo", self.monte_carlo)):
            out[study] = {}
            for law in self.laws:
                mine = [r for r in rows if r["law"] == law and r["worst_ratio"] is not None]
                if mine:
                    out[study][law] = max(mine, key=lambda r: r["worst_ratio"])
        return out

    def monte_carlo_summary(self):
        """Per law: runs, fraction meeting each bound and all of them.

        Returns
        -------
        dict law -> dict
        """
        out = {}
        for law in self.laws:
            mine = [r for r in self.monte_carlo if r["law"] == law]
            if not mine:
                continue
            met = {key: float(np.mean([r["met"][key] is not False for r in mine])) for key in mine[0]["met"]}
            out[law] = {"runs": len(mine), "fraction_met": met,
                        "fraction_all_met": float(np.mean([r["all_met"] for r in mine]))}
        return out

    def statements(self):
        """Plain sentences: where the paper's bounds hold and where they do not, per law.

        A perturbation "holds" when every bound is met at every factor tried
        (both scenarios); otherwise the sentence lists the factors where all
        bounds are met, and the bounds missed at the others that the nominal
        plant does not miss already (with the worst value).
        """
        lines = []
        for law in self.laws:
            rows = [r for r in self.one_at_a_time if r["law"] == law]
            nominal = {r["scenario"]: r for r in rows if r["parameter"] is None}
            nominal_misses = {name: {k for k, v in r["met"].items() if v is False} for name, r in nominal.items()}
            if all(r["all_met"] for r in nominal.values()):
                lines.append(f"{law} law, nominal plant: every bound met")
            else:
                lines.append(f"{law} law, nominal plant: bounds NOT met: " + "; ".join(
                    f"{name}: {', '.join(_failures(r))}" for name, r in nominal.items() if not r["all_met"]))
            held, broke, same = [], [], []
            for name in [*FACTOR_RANGES, *ERROR_RANGES]:
                mine = [r for r in rows if r["parameter"] == name]
                if not mine:
                    continue
                factors = sorted({r["factor"] for r in mine})
                ok = [f for f in factors if all(r["all_met"] for r in mine if r["factor"] == f)]
                if len(ok) == len(factors):
                    held.append(f"{name} {_factor_text(name, factors[0])}..{_factor_text(name, factors[-1])}")
                    continue
                new = {}
                for r in mine:
                    for key, verdict in r["met"].items():
                        if verdict is False and key not in nominal_misses.get(r["scenario"], set()):
                            value = r["metrics"][key]
                            size = max(abs(v) for v in value) if isinstance(value, list) else value
                            if key not in new or size > new[key][0]:
                                new[key] = (size, r)
                if not new:
                    same.append(name)
                    continue
                worst = "; ".join(
                    f"{_LABELS[key][0]} {_value_text(key, r['metrics'][key])} at {_factor_text(name, r['factor'])} "
                    f"({r['scenario']})"
                    for key, (_, r) in new.items())
                met_at = (f"all met at {', '.join(_factor_text(name, f) for f in ok)}" if ok
                          else "met at no factor tried")
                broke.append(f"{name} ({met_at}; {worst})")
            if held:
                lines.append(f"{law} law, every bound holds one at a time for: " + ", ".join(held))
            if broke:
                lines.append(f"{law} law, bounds lost (beyond the nominal's) for: " + "; ".join(broke))
            if same:
                lines.append(f"{law} law, no bound lost beyond the nominal's for: " + ", ".join(same))
        for law, summary in self.monte_carlo_summary().items():
            lines.append(f"{law} law, Monte Carlo ({summary['runs']} random plants): all bounds met in "
                         f"{100 * summary['fraction_all_met']:.0f} % of the runs; " + ", ".join(
                             f"{_LABELS[k][0]} {100 * v:.0f} %" for k, v in summary["fraction_met"].items()))
        return lines

    def as_dict(self):
        """Everything, JSON-ready."""
        return {"laws": list(self.laws), "bounds_table": self.bounds_table(),
                "one_at_a_time": self.one_at_a_time, "monte_carlo": self.monte_carlo,
                "monte_carlo_summary": self.monte_carlo_summary(), "worst_case": self.worst_case(),
                "statements": self.statements()}

    def __str__(self):
        import textwrap

        calibrated = any(r.get("calibrated") for r in self.one_at_a_time + self.monte_carlo)
        lines = ["Robustness (plant perturbed; controller: the nominal model, " +
                 ("calibrated on each plant):" if calibrated else "uncalibrated):")]
        lines.append(f"  {'perturbation':<21}{'value':>10}  {'law':<9}{'scenario':<9}bounds")
        indent = " " * 53
        for r in self.bounds_table():
            verdict = "all met" if r["all_met"] else "NOT MET: " + ", ".join(r["failures"])
            value = _factor_text(r["parameter"], r["factor"])
            text = f"  {r['parameter']:<21}{value:>10}  {r['law']:<9}{r['scenario']:<9}{verdict}"
            lines += textwrap.wrap(text, width=100, subsequent_indent=indent) or [text]
        for statement in self.statements():
            lines += textwrap.wrap(statement, width=100, initial_indent="  ", subsequent_indent="    ")
        return "\n".join(lines)


def robustness_study(*, runs=50, perturbations=None, laws=None, duration=None, seed=0, executor=None,
                     workers=None, one_at_a_time_scenarios=("fig7", "fig8"), progress=None, calibrated=True):
    """Both studies, one after the other, through the same executor.

    Parameters
    ----------
    runs : int, optional
        Monte Carlo plants (0: none).
    perturbations, laws, duration, seed, executor, workers
        As for :func:`one_at_a_time` and :func:`monte_carlo`.
    one_at_a_time_scenarios : sequence of str, optional
    progress : callable(study, done, total), optional
        ``study`` is ``"one at a time"`` or ``"Monte Carlo"``.

    Returns
    -------
    RobustnessStudy

    Examples
    --------
    >>> study = robustness_study(runs=0, perturbations={"b": (2.0,)}, laws=("paper",), duration=0.6,
    ...                          workers=1, one_at_a_time_scenarios=("fig7",))
    >>> [r["parameter"] for r in study.bounds_table()], study.monte_carlo
    (['nominal', 'b'], [])
    """
    def report(label):
        return None if progress is None else (lambda done, total: progress(label, done, total))

    laws = _laws(laws)
    runs, seed, duration = check_study_arguments(runs, seed, duration, laws)  # all of it before the first study runs
    oat = one_at_a_time(perturbations=perturbations, laws=laws, scenario_names=one_at_a_time_scenarios,
                        duration=duration, seed=seed, executor=executor, workers=workers,
                        progress=report("one at a time"), calibrated=calibrated)
    mc = (monte_carlo(runs, laws=laws, duration=duration, seed=seed, executor=executor, workers=workers,
                      progress=report("Monte Carlo"), calibrated=calibrated) if runs else [])
    return RobustnessStudy(oat, mc, laws)
