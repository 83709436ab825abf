"""Calibration and identification of the bench, as a test bench does them, from simulated noisy logs.

Before the controller runs, four bench procedures identify what the plant's
sensors and parts really are; the controller is then built from the
identified values (the Monte Carlo of :mod:`pneumatic_case.studies.robustness`
evaluates that controller):

1. **pressure sensors against vent and supply** (:func:`pressure_sensor_log`,
   :func:`identify_pressure_sensor`): each chamber's sensor is logged while
   the chamber is vented (``P_atm``, read on a barometer) and while it is
   connected to the supply (``P_S``, read on a reference gauge); the offset
   and gain follow by least squares on ``reading = (1 + g) P_ref + o``;
2. **position zero against an end stop** (:func:`end_stop_log`,
   :func:`identify_position_zero`): the piston held on the cap-end stop
   (``y = -l/2``) while the position sensor is logged;
3. **dead volumes from a closed-chamber compression test**
   (:func:`compression_log`, :func:`identify_dead_volume`): a chamber vented
   then plugged, the piston moved in steps to compress it to about 6 bar;
   the pressure and position logged at the end of each hold (the gas back
   at the wall temperature), corrected, are fitted by
   ``P = C / (V_Xd + S_X (l/2 +- y))``;
4. **the valve map from flow measurements**: (16) fitted to bench flows of
   the plant's own valve (:func:`pneumatic_case.studies.robustness.measured_valve_model`).

The logs are simulated from the **plant** (its true parameters and its
sensors' errors, noise and quantisation through
:class:`~pneumatic_case.bench.sensors.MeasurementChain`); the compression test
integrates the chamber's mass and energy balance with the wall heat exchange
(so it is not exactly isothermal); the references have their own errors
(:class:`BenchReferences`, assumed: a 50 Pa barometer and a 0.02 % of 10 bar
reference gauge).  The identification sees only the logs and the references'
readings; its model of the compression is the toolkit's generated code
(:func:`inversion.codegen.compile_scalar_function` of the chamber volume of
the control model).  Every fit is :func:`scipy.optimize.least_squares`.

Examples
--------
>>> from pneumatic_case.bench.plant import PlantParameters
>>> plant = PlantParameters().with_errors(pressure_offset=(3e3, -2e3), position_offset=1e-3)
>>> cal = calibrate(plant, seed=1)
>>> [abs(o - t) < 150.0 for o, t in zip(cal.pressure_offsets, (3e3, -2e3))], round(cal.position_offset * 1e3, 2)
([True, True], 1.0)
"""

import dataclasses
import functools
import math

import numpy as np
import scipy.integrate
import scipy.optimize
import sympy

from bondgraph.exceptions import ModelError
from inversion.codegen import compile_scalar_function

from ..cylinder.parameters import CylinderParameters
from .sensors import MeasurementChain

__all__ = ["BenchReferences", "Calibration", "CalibratedController", "measured_valve_model", "deployed_controller", "pressure_sensor_log",
           "identify_pressure_sensor", "end_stop_log", "identify_position_zero", "compression_log",
           "identify_dead_volume", "calibrate"]

#: Samples of each static log (1 kHz, half a second).
SAMPLES = 500


@dataclasses.dataclass(frozen=True)
class BenchReferences:
    """The bench's reference instruments and their (unknown) errors.

    Attributes
    ----------
    barometer_error : float
        Error of the barometer reading of ``P_atm`` (Pa).
    gauge_error : float
        Error of the reference gauge reading of the supply (Pa).
    tolerance : (float, float)
        The instruments' stated accuracy (Pa): :meth:`draw` draws the errors
        uniformly within it (assumed 50 Pa and 0.02 % of a 10 bar gauge).
    """

    barometer_error: float = 0.0
    gauge_error: float = 0.0
    tolerance: tuple = (50.0, 200.0)

    @classmethod
    def draw(cls, rng, tolerance=(50.0, 200.0)):
        """References whose errors are drawn uniformly within *tolerance*.

        Examples
        --------
        >>> refs = BenchReferences.draw(np.random.default_rng(0))
        >>> abs(refs.barometer_error) <= 50.0 and abs(refs.gauge_error) <= 200.0
        True
        """
        return cls(float(rng.uniform(-tolerance[0], tolerance[0])), float(rng.uniform(-tolerance[1], tolerance[1])),
                   tuple(tolerance))


def _chain(plant_params, seed):
    return MeasurementChain.from_plant_parameters(plant_params, seed=seed)


def pressure_sensor_log(plant_params, *, seed=0, samples=SAMPLES, references=None):
    """Both pressure sensors logged at vent and at supply, with the references' readings.

    Returns
    -------
    dict
        ``reference`` (2: the barometer's and the gauge's readings, Pa) and
        ``P``, ``N``: the readings (2 x samples) of each sensor at vent
        (row 0) and at supply (row 1).
    """
    references = BenchReferences() if references is None else references
    c = plant_params.cylinder
    chain = _chain(plant_params, seed)
    log = {"reference": np.array([c.P_atm + references.barometer_error, c.P_S + references.gauge_error]),
           "P": np.zeros((2, samples)), "N": np.zeros((2, samples))}
    for row, true in enumerate((c.P_atm, c.P_S)):
        for i in range(samples):
            _, P_P, P_N = chain.read(0.0, true, true)
            log["P"][row, i], log["N"][row, i] = P_P, P_N
    return log


def identify_pressure_sensor(readings, reference):
    """Offset (Pa) and gain error of one sensor: least squares on ``reading = (1 + g) P_ref + o``.

    Parameters
    ----------
    readings : array_like, shape (n_levels, samples)
    reference : array_like, shape (n_levels,)
        The references' readings of each level (Pa).

    Returns
    -------
    (float, float)
        ``(offset, gain_error)``.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> ref = np.array([1.013e5, 7e5])
    >>> r = 1.004 * ref[:, None] + 2500.0 + rng.normal(0, 100.0, (2, 400))
    >>> o, g = identify_pressure_sensor(r, ref)
    >>> round(o, -1), round(g, 4)
    (2500.0, 0.004)
    """
    readings = np.asarray(readings, dtype=float)
    reference = np.asarray(reference, dtype=float)
    if readings.ndim != 2 or readings.shape[0] != reference.size or reference.size < 2:
        raise ModelError(f"identify_pressure_sensor: readings must be (levels, samples) with at least two levels "
                         f"matching the {reference.size} references (got shape {readings.shape})")
    scale = float(np.max(np.abs(reference)))

    def residual(theta):
        offset, gain = theta
        return ((readings - ((1.0 + gain) * reference[:, None] + offset * scale)) / scale).ravel()

    fit = scipy.optimize.least_squares(residual, [0.0, 0.0], method="lm")
    return float(fit.x[0] * scale), float(fit.x[1])


def end_stop_log(plant_params, *, seed=0, samples=SAMPLES):
    """Position readings with the piston held on the cap-end stop (``y = -l/2``)."""
    c = plant_params.cylinder
    chain = _chain(plant_params, seed)
    return np.array([chain.read(-c.l / 2, c.P_atm, c.P_atm)[0] for _ in range(samples)])


def identify_position_zero(readings, l):
    """Zero offset of the position sensor (m) from its readings on the cap-end stop, ``y = -l/2``.

    A least-squares location with a robust loss (a reading disturbed by a
    knock on the rod weighs little).

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> round(identify_position_zero(-0.25 + 1.2e-3 + rng.normal(0, 1e-6, 300), 0.5) * 1e3, 3)
    1.2
    """
    readings = np.asarray(readings, dtype=float)
    if readings.ndim != 1 or readings.size < 1:
        raise ModelError("identify_position_zero: readings must be a non-empty 1-D array")
    start = float(np.median(readings)) + l / 2
    fit = scipy.optimize.least_squares(lambda theta: (readings - (-l / 2 + theta[0])) / 1e-6, [start],
                                       loss="soft_l1")
    return float(fit.x[0])


@functools.lru_cache(maxsize=2)
def _chamber_volume(side):
    """The control model's volume of chamber *side* as generated code ``V(y, V_d, S, l)``."""
    y, V_d, S, l = sympy.symbols("y V_d S l")
    expr = V_d + S * (l / 2 + y) if side == "P" else V_d + S * (l / 2 - y)
    return compile_scalar_function([expr], [y, V_d, S, l], function_name=f"volume_{side}")


def compression_log(plant_params, side, *, seed=0, steps=8, move=1.0, hold=12.0, logged=1.0, rate=100.0,
                    final_pressure=6e5):
    """A closed-chamber compression test of chamber *side* (``"P"`` or ``"N"``), logged by the plant's sensors.

    The chamber's port is plugged with the piston 20 mm from the far stop
    at atmospheric pressure, then the piston is moved in *steps* equal
    steps (each in *move* seconds, then held *hold* seconds) to where an
    isothermal compression would reach *final_pressure*; the last *logged*
    seconds of each hold are logged, when the gas is back at the wall
    temperature (its time constant, 1.4 s at the end, is a tenth of the hold).  The gas follows its
    mass and energy balance with the wall heat exchange (``K_th``, the
    chamber's wetted area), integrated by :func:`scipy.integrate.solve_ivp`.

    Returns
    -------
    dict
        ``y`` and ``P`` (the sensors' readings at ``rate`` Hz during the
        logged windows), ``side``.
    """
    if side not in ("P", "N"):
        raise ModelError(f"compression_log: side must be 'P' or 'N' (got {side!r})")
    c = plant_params.cylinder
    S, V_d = (c.S_P, c.V_Pd) if side == "P" else (c.S_N, c.V_Nd)
    sign = 1.0 if side == "P" else -1.0  # V = V_d + S (l/2 + sign y)
    y_start = sign * (c.l / 2 - 0.02)
    V_start = V_d + S * (c.l / 2 + sign * y_start)
    V_end = V_start * c.P_atm / final_pressure
    y_end = sign * ((V_end - V_d) / S - c.l / 2)
    levels = y_start + (y_end - y_start) * np.arange(1, steps + 1) / steps
    period = move + hold
    m = c.P_atm * V_start / (c.r * c.T_cyl)
    area = c.A_P if side == "P" else c.A_N

    def position(t):
        k = min(int(t // period), steps - 1)
        start = y_start if k == 0 else levels[k - 1]
        fraction = min((t - k * period) / move, 1.0)
        return start + (levels[k] - start) * (3 * fraction**2 - 2 * fraction**3), (
            (levels[k] - start) * 6 * fraction * (1 - fraction) / move if fraction < 1.0 else 0.0)

    def rhs(t, U):
        y, v = position(t)
        V = V_d + S * (c.l / 2 + sign * y)
        T = U[0] / (c.c_v * m)
        P = c.r * U[0] / (c.c_v * V)
        return [-P * S * sign * v + c.K_th * area(y) * (c.T_cyl - T)]

    per_hold = int(round(logged * rate))
    t = np.concatenate([(k + 1) * period - logged + np.arange(per_hold) / rate for k in range(steps)])
    sol = scipy.integrate.solve_ivp(rhs, (0.0, steps * period), [m * c.c_v * c.T_cyl], t_eval=t, rtol=1e-9,
                                    atol=1e-12, max_step=move / 10)
    y_true = np.array([position(ti)[0] for ti in t])
    P_true = c.r * sol.y[0] / (c.c_v * (V_d + S * (c.l / 2 + sign * y_true)))
    chain = _chain(plant_params, seed)
    y_read, P_read = np.zeros(t.size), np.zeros(t.size)
    for i in range(t.size):
        y_m, P_P, P_N = chain.read(y_true[i], P_true[i], P_true[i])
        y_read[i], P_read[i] = y_m, (P_P if side == "P" else P_N)
    return {"side": side, "y": y_read, "P": P_read}


def identify_dead_volume(log, params, *, pressure_offset=0.0, pressure_gain=0.0, position_offset=0.0):
    """Dead volume (m^3) of the logged chamber: least squares on ``P = C / V(y; V_d)``.

    The readings are first corrected with the sensors' identified errors;
    ``V`` is the control model's chamber volume (generated code) with the
    nominal areas and stroke of *params*.

    Returns
    -------
    float
    """
    side = log["side"]
    S = params.S_P if side == "P" else params.S_N
    nominal = params.V_Pd if side == "P" else params.V_Nd
    y = np.asarray(log["y"], dtype=float) - position_offset
    P = (np.asarray(log["P"], dtype=float) - pressure_offset) / (1.0 + pressure_gain)
    volume = _chamber_volume(side)
    V0 = np.array([volume(yi, 0.0, S, params.l)[0] for yi in y])  # V(y) - V_d

    def residual(theta):
        V_d, C = theta[0] * nominal, theta[1] * params.P_atm * (nominal + V0[0])
        return (P - C / (V_d + V0)) / 1e3

    fit = scipy.optimize.least_squares(residual, [1.0, 1.0], x_scale=[1.0, 1.0], method="lm")
    return float(fit.x[0] * nominal)


@dataclasses.dataclass(frozen=True)
class Calibration:
    """What the bench procedures identified.

    Attributes
    ----------
    pressure_offsets, pressure_gains : (float, float)
        Offsets (Pa) and relative gain errors of the sensors P and N.
    position_offset : float
        Zero offset of the position sensor (m).
    dead_volumes : (float, float)
        ``V_Pd``, ``V_Nd`` (m^3).
    """

    pressure_offsets: tuple = (0.0, 0.0)
    pressure_gains: tuple = (0.0, 0.0)
    position_offset: float = 0.0
    dead_volumes: tuple = (None, None)

    def corrected(self, y, P_P, P_N):
        """Readings corrected for the identified sensor errors.

        Examples
        --------
        >>> [round(v, 9) for v in Calibration((1e3, 0.0), (0.01, 0.0), 2e-3).corrected(0.102, 4.05e5, 3e5)]
        [0.1, 400000.0, 300000.0]
        """
        return (y - self.position_offset, (P_P - self.pressure_offsets[0]) / (1.0 + self.pressure_gains[0]),
                (P_N - self.pressure_offsets[1]) / (1.0 + self.pressure_gains[1]))

    def controller_parameters(self, nominal):
        """*nominal* with the identified dead volumes."""
        changes = {k: v for k, v in zip(("V_Pd", "V_Nd"), self.dead_volumes) if v is not None}
        return nominal.replace(**changes)

    def as_dict(self):
        """JSON-ready."""
        return {"pressure_offsets_Pa": list(self.pressure_offsets), "pressure_gains": list(self.pressure_gains),
                "position_offset_m": self.position_offset, "dead_volumes_m3": list(self.dead_volumes)}


def calibrate(plant_params, *, seed=0, params=None, references=None):
    """Run the bench procedures on the plant: sensors, position zero, dead volumes.

    Parameters
    ----------
    plant_params : PlantParameters
        The bench as it is (the logs are simulated from it).
    seed : int, optional
        Seed of the logs' noise (and of the references' errors, when
        *references* is not given).
    params : CylinderParameters, optional
        The nominal data sheet (areas, stroke) the identification uses.
    references : BenchReferences, optional
        Default: errors drawn within the references' tolerance.

    Returns
    -------
    Calibration
        Frozen; the same object for the same arguments within a process (the procedures are
        deterministic given the seed, and the main job calibrates each plant once per run).
    """
    params = CylinderParameters() if params is None else params
    if references is None:
        references = BenchReferences.draw(np.random.default_rng([seed, 18]))
    return _calibrate(plant_params, int(seed), params, references)


@functools.lru_cache(maxsize=16)
def _calibrate(plant_params, seed, params, references):
    log = pressure_sensor_log(plant_params, seed=seed, references=references)
    (oP, gP), (oN, gN) = (identify_pressure_sensor(log[s], log["reference"]) for s in ("P", "N"))
    zero = identify_position_zero(end_stop_log(plant_params, seed=seed + 1), params.l)
    volumes = []
    for index, (side, offset, gain) in enumerate((("P", oP, gP), ("N", oN, gN))):
        test = compression_log(plant_params, side, seed=seed + 2 + index)
        volumes.append(identify_dead_volume(test, params, pressure_offset=offset, pressure_gain=gain,
                                            position_offset=zero))
    return Calibration((oP, oN), (gP, gN), zero, tuple(volumes))


class CalibratedController:
    """A controller that reads through the identified sensor corrections.

    Parameters
    ----------
    controller : FlatnessController or CompiledController
        Built from :meth:`Calibration.controller_parameters` (and a measured
        valve model).
    calibration : Calibration

    Examples
    --------
    >>> from pneumatic_case.control.controller import FlatnessController
    >>> from pneumatic_case.bench.scenarios import figure7
    >>> ctrl = CalibratedController(FlatnessController(figure7()), Calibration(position_offset=1e-3))
    >>> ctrl.reset(-0.15)
    >>> d = {"y": -0.15, "v": 0.0, "a": 0.0, "j": 0.0, "K": 2500.0, "dK": 0.0}
    >>> len(ctrl(d, -0.149, 2.43e5, 2.66e5))
    3
    """

    def __init__(self, controller, calibration):
        self.controller = controller
        self.calibration = calibration
        self.gains = getattr(controller, "gains", None)
        self.law = getattr(controller, "law", None)
        self.params = getattr(controller, "params", None)

    def reset(self, y0):
        """Reset the wrapped controller."""
        self.controller.reset(y0)

    def __call__(self, d, y, P_P, P_N):
        """The wrapped controller's voltages from the corrected readings."""
        return self.controller(d, *self.calibration.corrected(y, P_P, P_N))



def measured_valve_model(plant_params, seed):
    """The valve map: model (16) fitted to bench flow measurements of the plant's own valve.

    The flows come from the plant's valve (its dead band, null offset,
    asymmetry) with the flow meter's noise
    (:func:`~pneumatic_case.bench.servovalve.bench_flow_measurements`, seeded):
    the model is not the plant's law.

    Examples
    --------
    >>> from pneumatic_case.bench.plant import PlantParameters
    >>> measured_valve_model(PlantParameters(), 0).pressure_range
    (100000.0, 700000.0)
    """
    from .servovalve import bench_flow_measurements, fit_polynomial_model

    cylinder = plant_params.cylinder
    return fit_polynomial_model(cylinder, measured=bench_flow_measurements(cylinder, seed=seed))


def deployed_controller(scenario, law, plant_params, seed, *, calibrated=True, nominal=None, **options):
    """The controller a designer deploys on the bench *plant_params*.

    With *calibrated*: the bench procedures (:func:`calibrate`, seeded)
    identify the sensors' errors, the position zero and the dead volumes;
    the controller is built from the nominal data sheet with the identified
    dead volumes and reads through the sensor corrections
    (:class:`CalibratedController`).  Without: the nominal model, raw
    readings.  Either way its valve model (16) is the measured valve map
    (:func:`measured_valve_model`).  Nothing else of the plant is known to it.

    Parameters
    ----------
    scenario : Scenario
    law : {"paper", "improved"}
    plant_params : PlantParameters
    seed : int
    calibrated : bool, optional
    nominal : CylinderParameters, optional
    **options
        Passed to :class:`~pneumatic_case.control.controller.FlatnessController`.

    Returns
    -------
    (controller, Calibration or None)
        The controller has ``params`` (its model's parameters).

    Examples
    --------
    >>> from pneumatic_case.bench.plant import PlantParameters
    >>> from pneumatic_case.bench.scenarios import figure7
    >>> ctrl, cal = deployed_controller(figure7(), "improved", PlantParameters(), 0)
    >>> type(ctrl).__name__, abs(cal.dead_volumes[0] / 1.5e-5 - 1) < 0.01
    ('CalibratedController', True)
    """
    from ..control.controller import FlatnessController

    nominal = CylinderParameters() if nominal is None else nominal
    valve = measured_valve_model(plant_params, seed)
    if not calibrated:
        return FlatnessController(scenario, nominal, law=law, valve_model=valve, **options), None
    calibration = calibrate(plant_params, seed=seed, params=nominal)
    params = calibration.controller_parameters(nominal)
    inner = FlatnessController(scenario, params, law=law, valve_model=valve, **options)
    return CalibratedController(inner, calibration), calibration
