"""Closed-loop (and open-loop) simulation of the cylinder against the plant.

The controller runs every ``Ts`` (1 ms) with a zero-order hold on the
voltages; between samples the plant (:class:`pneumatic_case.bench.plant.Plant`) is
integrated by fixed-step RK4. The controller and the plant have separate
parameters: the controller is built from ``params`` (the nominal bench), the
plant from ``plant_params`` (:class:`~pneumatic_case.bench.plant.PlantParameters`:
the bench as it is, with stick-slip friction, sensor noise and quantisation,
valve dynamics and delay). The controller sees the plant only through its
sensors (:class:`~pneumatic_case.bench.sensors.MeasurementChain`), and the run
starts from the bench at rest, not on the desired state, unless
``start_on_desired=True``.

Examples
--------
>>> from pneumatic_case.bench.scenarios import figure7
>>> res = simulate(figure7(), duration=0.05)
>>> res.t.size, res.controller
(51, 'improved')
"""

import collections
import functools
import time as _time

import numpy as np

from bondgraph.exceptions import ModelError
from bondgraph.resources import check_memory, check_real, check_seed

from ..control.controller import LAWS, FlatnessController
from ..cylinder.inversion_study import inverse_model
from ..cylinder.parameters import CylinderParameters
from .plant import Plant, PlantParameters
from .sensors import MeasurementChain

__all__ = ["SimulationRun", "simulate", "check_duration", "initial_pressures", "metrics", "plant_for", "INITIAL_OFFSET"]

#: Default initial offset from the desired state (``start_on_desired=False``): position (m) and
#: relative stiffness; the load starts at rest, the gas at the wall temperature ``T_cyl``.
INITIAL_OFFSET = {"y": 0.5e-3, "K": -0.1}


class SimulationRun:
    """Sampled signals of one run (arrays at the controller's sampling instants).

    Attributes
    ----------
    t : array
    signals : dict name -> array
        ``y, v, P_P, P_N, T_P, T_N, K`` (true plant values), ``F_f`` (dry
        friction), ``stuck`` (1 while the load sticks, Karnopp), ``u_P, u_N``
        (commands), ``q_P, q_N`` (plant flows), ``q_P_cmd, q_N_cmd``
        (controller), ``y_meas, P_P_meas, P_N_meas`` (sensor readings),
        ``K_hat, v_hat`` (controller estimates), ``y_d, K_d`` and the errors
        ``e_y = y - y_d``, ``e_K = K - K_d``.
    wall_time : float
        Seconds of computation for the sampling loop.
    controller : str
        ``"paper"``, ``"improved"``, ``"open loop"`` or the class name of a
        controller object.
    gains : dict or None
    plant_params : PlantParameters
    start_on_desired : bool
    seed : int
    """

    def __init__(self, scenario, t, signals, wall_time, feedback, *, controller=None, gains=None,
                 plant_params=None, start_on_desired=True, seed=0):
        self.scenario = scenario
        self.t = t
        self.signals = signals
        self.wall_time = wall_time
        self.feedback = feedback
        self.controller = controller
        self.gains = gains
        self.plant_params = plant_params
        self.start_on_desired = start_on_desired
        self.seed = seed

    def __getitem__(self, name):
        return self.signals[name]

    @property
    def real_time_factor(self):
        """Simulated seconds per second of computation."""
        return (self.t[-1] - self.t[0]) / self.wall_time if self.wall_time > 0 else float("inf")


def initial_pressures(y0, K0, params):
    """Rest pressures giving stiffness *K0* at *y0* (equation (7) at rest).

    Examples
    --------
    >>> P_P, P_N = initial_pressures(-0.15, 2500.0, CylinderParameters())
    >>> round(P_P / 1e5, 2), round(P_N / 1e5, 2)
    (2.43, 2.66)
    """
    f = _rest_inverse(tuple(sorted(_numeric(params).items())))
    out = f(y0, 0.0, 0.0, 0.0, K0, 0.0)
    return float(out["P_P"]), float(out["P_N"])


@functools.lru_cache(maxsize=16)
def _rest_inverse(numeric_items):
    """The vectorised inverse with these parameters bound, compiled once per process and parameter set."""
    return inverse_model().to_numpy(parameters=dict(numeric_items))


def _numeric(params):
    from ..cylinder.models import CONTROL_PARAMETERS

    return params.numeric(CONTROL_PARAMETERS)


def _stiffness(y, P_P, P_N, p):
    return p.k * (p.S_P**2 * P_P / p.V_P(y) + p.S_N**2 * P_N / p.V_N(y))


@functools.lru_cache(maxsize=8)
def plant_for(plant_params):
    """A :class:`Plant` for *plant_params*, cached (building one takes a fraction of a second).

    Examples
    --------
    >>> plant_for(PlantParameters()) is plant_for(PlantParameters())
    True
    """
    return Plant(plant_params)


def _controller(controller, scenario, params, gains, feedback, valve_model=None):
    if not feedback:
        return FlatnessController(scenario, params, gains=gains, feedback=False, valve_model=valve_model), "open loop"
    if isinstance(controller, str):
        if controller not in LAWS:
            raise ModelError(f"simulate: controller must be one of {', '.join(LAWS)} or a controller object "
                             f"(got {controller!r})")
        return FlatnessController(scenario, params, law=controller, gains=gains, valve_model=valve_model), controller
    if not (callable(controller) and callable(getattr(controller, "reset", None))):
        raise ModelError(f"simulate: controller object {type(controller).__name__} must be callable as "
                         "controller(d, y, P_P, P_N) and have reset(y0)")
    if gains is not None or valve_model is not None:
        raise ModelError("simulate: gains= and valve_model= apply to a controller built by simulate, not to a "
                         "controller object")
    # a controller object is labelled by its law where it has one (a FlatnessController, or the
    # CalibratedController wrapping one), so figures and tables say "improved" / "paper"
    law = getattr(controller, "law", None)
    return controller, law if isinstance(law, str) and law else type(controller).__name__


def _check_run_arguments(scenario, params, feedback, progress, initial_offset):
    """The kinds of :func:`simulate`'s arguments, checked before anything is built."""
    from bondgraph.arguments import require_flag, require_instance, require_mapping

    from .scenarios import Scenario

    require_instance(scenario, Scenario, "simulate: scenario", expected="a Scenario (e.g. scenarios.figure7())")
    if params is not None:
        require_instance(params, CylinderParameters, "simulate: params", expected="a CylinderParameters")
    require_flag(feedback, "simulate: feedback")
    if progress is not None and not callable(progress):
        raise ModelError(f"simulate: progress must be a callable f(fraction) (got {type(progress).__name__})")
    if initial_offset is not None:
        require_mapping(initial_offset, "simulate: initial_offset")


#: Arrays of one value per controller sample a run holds (its record, the desired trajectory, the
#: time): the memory estimate made before a run allocates anything.
ARRAYS_PER_SAMPLE = 40


def check_duration(duration, params=None, *, what="duration"):
    """A simulated duration (s): a finite number > 0 whose run fits in memory (estimated first).

    Examples
    --------
    >>> check_duration(2.0)
    2.0
    >>> check_duration(1e12)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: duration = 1e+12 s (1e+15 samples of 0.001 s) would need about ... of memory; ...
    """
    T = check_real(duration, what, positive=True)
    Ts = (params if params is not None else CylinderParameters()).Ts
    n = T / Ts + 1
    check_memory(n * 8 * ARRAYS_PER_SAMPLE, f"{what} = {T:g} s ({n:.3g} samples of {Ts:g} s)")
    return T


def simulate(scenario, *, params=None, plant_params=None, plant=None, controller="improved", start_on_desired=False,
             initial_offset=None, seed=0, duration=None, feedback=True, substeps=2, gains=None, progress=None,
             valve_model=None, external_force=None):
    """Run a scenario against the plant.

    Parameters
    ----------
    scenario : Scenario
    params : CylinderParameters, optional
        The controller's (nominal) parameters.
    plant_params : PlantParameters, optional
        The plant's; default ``PlantParameters(cylinder=params)``: the same
        bench, with the plant's nominal assumptions (Karnopp friction, sensor
        noise, valve delay).
    plant : Plant, optional
        Reuse a built plant (its parameters are then *plant_params*, which
        must not also be given, unless equal).
    controller : {"improved", "paper"} or controller object
        The law of :class:`~pneumatic_case.control.controller.FlatnessController`,
        or an object called as ``controller(d, y, P_P, P_N) -> (u_P, u_N,
        info)`` with a ``reset(y0)`` method (``info`` with ``q_P, q_N,
        K_hat, v_hat``).
    start_on_desired : bool
        True starts at rest on the desired position with the pressures that
        give the desired stiffness (equation (7) with the plant's parameters),
        gas at ``T_cyl``. False (default) starts off it, by *initial_offset*.
    initial_offset : mapping, optional
        ``{"y": metres, "K": relative}`` (default :data:`INITIAL_OFFSET`: the
        load at rest 0.5 mm above ``y_d(0)``, pressures balancing it with a
        stiffness 10 % below ``K_d(0)``); ignored with ``start_on_desired``.
    seed : int
        Seed of the sensor noise.
    duration : float, optional
        Shorter than the scenario's, for tests.
    feedback : bool
        False runs the open-loop inverse (feedforward only).
    substeps : int
        RK4 steps per controller sample.
    gains : mapping, optional
        Gain overrides for the controller built here.
    valve_model : PolynomialValveModel, optional
        The valve model (16) of the controller built here (default: the
        controller's default fit).
    external_force : callable(t) -> float, optional
        An external force (N) on the load besides ``F_ext`` (same sign:
        pushing towards ``-y``), held over each sample: a disturbance the
        controller does not know.
    progress : callable(fraction), optional

    Returns
    -------
    SimulationRun

    Raises
    ------
    ModelError
        For an unknown controller, conflicting ``plant``/``plant_params``,
        or a valve delay that is not a multiple of the integration step.
    """
    _check_run_arguments(scenario, params, feedback, progress, initial_offset)
    p = params if params is not None else CylinderParameters()
    if plant is not None:
        if plant_params is not None and plant_params != plant.params:
            raise ModelError("simulate: plant= and plant_params= disagree (give one of them)")
        plant_params = plant.params
    else:
        plant_params = plant_params if plant_params is not None else PlantParameters(cylinder=p)
        if not isinstance(plant_params, PlantParameters):
            raise ModelError(f"simulate: plant_params must be a PlantParameters (got {type(plant_params).__name__})")
        plant = plant_for(plant_params)
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ModelError(f"simulate: substeps must be an integer >= 1 (got {substeps!r})")
    T = check_duration(scenario.duration if duration is None else duration, p, what="simulate: duration")
    seed = check_seed(seed, "simulate: seed")
    n = int(round(T / p.Ts)) + 1
    t = np.arange(n) * p.Ts
    h = p.Ts / substeps
    delay_steps = int(round(plant_params.valve_delay / h))
    if abs(delay_steps * h - plant_params.valve_delay) > 1e-9 * h + 1e-15:
        raise ModelError(f"simulate: PlantParameters.valve_delay={plant_params.valve_delay!r} s must be a multiple "
                         f"of the integration step Ts/substeps = {h!r} s")
    desired = scenario.evaluate(t)
    ctrl, label = _controller(controller, scenario, p, gains, feedback, valve_model)
    y0, K0 = float(desired["y"][0]), float(desired["K"][0])
    offset = {"y": 0.0, "K": 0.0}
    if not start_on_desired:
        given = dict(INITIAL_OFFSET if initial_offset is None else initial_offset)
        unknown = sorted(set(given) - set(offset))
        if unknown:
            raise ModelError(f"simulate: initial_offset takes keys y, K (got {', '.join(map(str, unknown))})")
        offset.update({k: float(v) for k, v in given.items()})
    y_start, K_start = y0 + offset["y"], K0 * (1.0 + offset["K"])
    P_P0, P_N0 = initial_pressures(y_start, K_start, plant.cylinder)
    x = plant.initial_state(y_start, P_P0, P_N0)
    sensors = MeasurementChain.from_plant_parameters(plant_params, seed=seed)
    ctrl.reset(y0)
    names = ["y", "v", "P_P", "P_N", "T_P", "T_N", "q_P", "q_N", "F_f", "stuck", "u_P", "u_N", "q_P_cmd",
             "q_N_cmd", "K_hat", "v_hat", "y_meas", "P_P_meas", "P_N_meas"]
    rec = {k: np.zeros(n) for k in names}
    keys = ("y", "v", "a", "j", "K", "dK")
    cols = [desired[k] for k in keys]
    pending = collections.deque([(0.0, 0.0)] * delay_steps)
    hysteresis = None
    if plant_params.valve_hysteresis > 0:
        from .servovalve import CommandHysteresis

        hysteresis = (CommandHysteresis(plant_params.valve_hysteresis), CommandHysteresis(plant_params.valve_hysteresis))
    i_friction = plant.state_names.index("friction_state")
    karnopp = plant_params.friction_model == "karnopp"
    start = _time.perf_counter()
    for i in range(n):
        m = plant.measure(x)
        y_m, PP_m, PN_m = sensors.read(m["y"], m["P_P"], m["P_N"])
        d = {k: float(c[i]) for k, c in zip(keys, cols)}
        uP, uN, info = ctrl(d, y_m, PP_m, PN_m)
        for k in ("y", "v", "P_P", "P_N", "T_P", "T_N", "q_P", "q_N", "F_f"):
            rec[k][i] = m[k]
        rec["stuck"][i] = x[i_friction] if karnopp else 0.0
        rec["y_meas"][i], rec["P_P_meas"][i], rec["P_N_meas"][i] = y_m, PP_m, PN_m
        rec["u_P"][i], rec["u_N"][i] = uP, uN
        rec["q_P_cmd"][i], rec["q_N_cmd"][i] = info["q_P"], info["q_N"]
        rec["K_hat"][i], rec["v_hat"][i] = info["K_hat"], info["v_hat"]
        if hysteresis is not None:  # the spools see the commands through the valves' play
            uP, uN = hysteresis[0](uP), hysteresis[1](uN)
        if i < n - 1:
            force = 0.0 if external_force is None else float(external_force(t[i]))
            if delay_steps:
                for _ in range(substeps):
                    pending.append((uP, uN))
                    aP, aN = pending.popleft()
                    x = plant.step(x, aP, aN, h, 1, force)
            else:
                x = plant.step(x, uP, uN, p.Ts, substeps, force)
        if progress is not None and i % 250 == 0:
            progress(i / (n - 1) if n > 1 else 1.0)
    wall = _time.perf_counter() - start
    rec["K"] = _stiffness(rec["y"], rec["P_P"], rec["P_N"], plant.cylinder)
    rec["y_d"] = desired["y"]
    rec["K_d"] = desired["K"]
    rec["e_y"] = rec["y"] - rec["y_d"]
    rec["e_K"] = rec["K"] - rec["K_d"]
    if progress is not None:
        progress(1.0)
    return SimulationRun(scenario, t, rec, wall, feedback, controller=label,
                         gains=dict(getattr(ctrl, "gains", {}) or {}) or None, plant_params=plant_params,
                         start_on_desired=bool(start_on_desired), seed=seed)


def metrics(run, *, settle=0.3, transient=None, u_max=10.0):
    """The figures of merit of a run.

    Steady state: samples where the desired position and stiffness are
    constant, at least *settle* seconds after the last change (and after
    *settle* from the start).

    Parameters
    ----------
    run : SimulationRun
    settle : float, optional
        Settling time before a sample counts as steady (s).
    transient : float, optional
        Start of the window of the maximum errors (s): the first
        *transient* seconds, the convergence from the initial state, are
        left out of ``max_*`` and reported as ``initial_max_*``. Default:
        0 when the run started on the desired state, else *settle* (the
        scenarios hold still for 0.5 s before the first move).
    u_max : float, optional
        Valve input limit (V), for the saturation fraction.

    Returns
    -------
    dict
        ``max_position_error_m``, ``steady_position_error_m``,
        ``max_stiffness_error_N_per_m``, ``steady_stiffness_error_N_per_m``,
        ``pressure_range_bar`` ([min, max] over both chambers, whole run),
        ``input_range_V`` ([min, max] over both inputs, whole run; the
        controller clips at +-u_max, so a value at the limit is a saturation),
        ``input_saturation_fraction`` (fraction of samples with an input at
        the limit), ``tracking_input_range_V`` and
        ``tracking_saturation_fraction`` (the same from ``tracking_from_s``
        on), ``tracking_from_s`` (start of the max-error window),
        ``initial_max_position_error_m``, ``initial_max_stiffness_error_N_per_m``
        (over the first ``tracking_from_s``; None when it is 0),
        ``full_run_max_position_error_m``, ``full_run_max_stiffness_error_N_per_m``
        (over the whole run, ``t >= 0``).
    """
    t = run.t
    s = run.signals
    desired = run.scenario.evaluate(t)
    moving = (np.abs(desired["v"]) > 1e-9) | (np.abs(desired["dK"]) > 1e-9)
    last_change = np.full(t.size, -np.inf)
    latest = -np.inf
    for i in range(t.size):
        if moving[i]:
            latest = t[i]
        last_change[i] = latest
    steady = (~moving) & (t - last_change >= settle) & (t >= settle)
    if transient is None:
        transient = 0.0 if getattr(run, "start_on_desired", True) else settle
    tracking = t >= transient - 1e-12
    if not tracking.any():
        from bondgraph.exceptions import ModelError

        raise ModelError(
            f"metrics: the run ends at t = {t[-1]:g} s, before the tracking window starts at {transient:g} s "
            "(run longer, or pass transient=0)"
        )
    early = ~tracking
    P = np.concatenate([s["P_P"], s["P_N"]]) / 1e5
    u = np.concatenate([s["u_P"], s["u_N"]])
    saturated = (np.abs(s["u_P"]) >= u_max - 1e-9) | (np.abs(s["u_N"]) >= u_max - 1e-9)
    return {
        "max_position_error_m": float(np.max(np.abs(s["e_y"][tracking]))),
        "steady_position_error_m": float(np.max(np.abs(s["e_y"][steady]))) if steady.any() else None,
        "max_stiffness_error_N_per_m": float(np.max(np.abs(s["e_K"][tracking]))),
        "steady_stiffness_error_N_per_m": float(np.max(np.abs(s["e_K"][steady]))) if steady.any() else None,
        "pressure_range_bar": [float(P.min()), float(P.max())],
        "input_range_V": [float(u.min()), float(u.max())],
        "input_saturation_fraction": float(np.mean(saturated)),
        "tracking_input_range_V": [float(min(s["u_P"][tracking].min(), s["u_N"][tracking].min())),
                                   float(max(s["u_P"][tracking].max(), s["u_N"][tracking].max()))],
        "tracking_saturation_fraction": float(np.mean(saturated[tracking])),
        "tracking_from_s": float(transient),
        "initial_max_position_error_m": float(np.max(np.abs(s["e_y"][early]))) if early.any() else None,
        "initial_max_stiffness_error_N_per_m": float(np.max(np.abs(s["e_K"][early]))) if early.any() else None,
        "full_run_max_position_error_m": float(np.max(np.abs(s["e_y"]))),
        "full_run_max_stiffness_error_N_per_m": float(np.max(np.abs(s["e_K"]))),
    }
