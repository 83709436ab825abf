"""The realistic plant: thermal bond graph, servovalves, stick-slip friction, sensors.

The plant is an independent model of the bench: the state equations of the
thermal model (1)-(4) come from the toolkit (:func:`bondgraph.state_equations`
on :func:`pneumatic_case.cylinder.models.thermal_model`), never from the controller's
polytropic model; around them, in plain Python/sympy:

* each servovalve's static characteristic, two ISO 6358 orifices (the same
  law as :func:`pneumatic_case.bench.servovalve.static_flows`, written here as a
  sympy expression so that it joins the generated code; a test checks the
  two agree), with the enthalpy carried in (``c_p T_S``) and out
  (``c_p T_X``);
* each servovalve's dynamics, a second-order lag (bandwidth and damping of
  the plant's own parameters) on the spool position, saturated at +-u_max;
* dry friction, by default the **Karnopp stick-slip model** (the load
  sticks, with the friction balancing the applied force up to the static
  level ``F_static``, until the applied force exceeds it); the LuGre model
  and the old smooth ``tanh`` form are options.

Its parameters, :class:`PlantParameters`, are separate from the
controller's: the controller is built from a nominal
:class:`~pneumatic_case.cylinder.parameters.CylinderParameters`, the plant from a
possibly perturbed copy (:meth:`PlantParameters.perturbed`) plus what the
controller never knows exactly: the friction model, sensor noise and
quantisation, the valve transport delay.

The bond-graph part is generated into one scalar function (``math`` module)
of the 10 continuous states and the two voltages, with the friction force
left out; friction enters only the load's momentum equation, ``dp/dt =
F_app - F_f`` (checked when the plant is built), and is added by a small
hybrid integrator (:meth:`Plant.step`, fixed-step RK4) that handles the
stick/slip switching between steps.

Examples
--------
>>> plant = Plant()
>>> plant.state_names[:6]
['p_M', 'y', 'm_P', 'U_P', 'm_N', 'U_N']
>>> plant.state_names[-1], plant.params.friction_model
('friction_state', 'karnopp')
"""

import dataclasses
import functools
import math
from dataclasses import dataclass, field

import sympy

from bondgraph import state_equations
from bondgraph.exceptions import ModelError, ValidationError
from inversion.codegen import compile_scalar_function

from .friction import lugre_friction, stribeck_curve_scalar
from ..cylinder.models import thermal_model
from ..cylinder.parameters import ISO_RHO_REF, ISO_T_REF, CylinderParameters, _iso_factor

__all__ = ["Plant", "PlantParameters", "FRICTION_MODELS", "PERTURBATIONS", "ERRORS", "orifice_flow_expression",
           "friction_expression", "default_plant"]

#: Friction models of the plant.
FRICTION_MODELS = ("karnopp", "lugre", "tanh")

#: Names accepted by :meth:`PlantParameters.perturbed` and the cylinder fields each one scales.
PERTURBATIONS = {
    "M": ("M",),
    "b": ("b",),
    "dry_friction": ("F_coulomb", "F_static"),
    "dead_volume": ("V_Pd", "V_Nd"),
    "valve_capacity": ("q_max",),
    "valve_bandwidth": ("valve_frequency",),
    "P_S": ("P_S",),
    "T_S": ("T_S",),
}


#: Names accepted by :meth:`PlantParameters.with_errors`: the field each sets and whether it is a pair (P, N).
ERRORS = {
    "pressure_offset": ("pressure_offsets", True),
    "pressure_gain": ("pressure_gain_errors", True),
    "position_offset": ("position_offset", False),
    "valve_dead_band": ("valve_dead_band", False),
    "valve_null_offset": ("valve_null_offset", False),
    "valve_hysteresis": ("valve_hysteresis", False),
    "valve_gain_asymmetry": ("valve_gain_asymmetry", False),
}


def _clip(x, low, high):
    return sympy.Min(sympy.Max(x, low), high)


def orifice_flow_expression(p_up, p_down, T_up, conductance, b_cr):
    """ISO 6358 mass flow through an orifice, as a sympy expression.

    Examples
    --------
    >>> q = orifice_flow_expression(7e5, 1e5, 293.15, 1e-8, 0.3)
    >>> round(float(q) * 1e3, 3)
    8.295
    """
    ratio = _clip(p_down / p_up, 0, 1)
    s = _clip((ratio - b_cr) / (1 - b_cr), 0, 1)
    return conductance * sympy.Max(p_up, 0) * ISO_RHO_REF * sympy.sqrt(ISO_T_REF / T_up) * sympy.sqrt(1 - s**2)


def friction_expression(v, params, v_eps):
    """Stribeck dry friction regularised by ``tanh(v/v_eps)`` (N), sympy.

    The plant's ``"tanh"`` friction model (the smooth form, which vanishes at
    rest, so the load creeps under any force).

    Examples
    --------
    >>> round(float(friction_expression(1.0, CylinderParameters(), 1e-3)), 6)
    10.0
    """
    F_c, F_s, v_s = params.F_coulomb, params.F_static, params.v_stribeck
    return (F_c + (F_s - F_c) * sympy.exp(-(v / v_s) ** 2)) * sympy.tanh(v / v_eps)


@dataclass(frozen=True)
class PlantParameters:
    """Everything the plant needs, including what the controller does not know exactly.

    Parameters
    ----------
    cylinder : CylinderParameters
        The bench's physical parameters as the plant sees them (default:
        nominal, the controller's values). Valve bandwidth and damping are
        ``cylinder.valve_frequency`` and ``cylinder.valve_damping``; the
        sensor resolutions ``cylinder.position_quantum`` and
        ``cylinder.pressure_adc_bits`` over the sensor range.
    friction_model : {"karnopp", "lugre", "tanh"}
        ``"karnopp"`` (default): stick-slip, the load stuck while
        ``|F_app| <= F_static``; ``"lugre"``: the LuGre bristle model with
        the same Stribeck curve; ``"tanh"``: the smooth Stribeck form with
        regularisation ``tanh_velocity`` (the plant before issue 11).
    stick_velocity : float
        Karnopp stick band (m/s): sliding below it under a force within the
        static level sticks (assumed 0.1 mm/s).
    tanh_velocity : float
        Regularisation velocity of the ``"tanh"`` model (m/s).
    lugre_stiffness, lugre_damping : float
        LuGre bristle stiffness ``sigma_0`` (N/m) and damping ``sigma_1``
        (N s/m); assumed 1e5 N/m (0.15 mm presliding range at ``F_static``)
        and 1300 N s/m (``sqrt(sigma_0 M)``, damping ratio 0.5).
    position_noise_std : float
        Standard deviation of the white noise on the position reading (m),
        added before quantisation (assumed 1 micrometre, a fifth of the
        resolution).
    pressure_noise_std : float
        Standard deviation of the noise on each pressure reading (Pa), added
        before the ADC (assumed 100 Pa, 0.01 % of the 10 bar range, 0.4 LSB).
    quantise : bool
        Quantise the readings (False gives ideal resolution, noise kept).
    valve_delay : float
        Transport delay between the controller's command and the spool (s),
        a multiple of the integration step (assumed 0.5 ms).
    pressure_offsets, pressure_gain_errors : (float, float)
        Pressure sensors' offset (Pa) and relative gain error, chambers P
        and N: the sensor reads ``(1 + gain) P + offset`` before noise and
        the ADC (0 for an ideal sensor; industrial: +-0.25-0.5 % of the
        10 bar full scale, i.e. 2.5-5 kPa, and 0.25-0.5 %).
    position_offset : float
        Position sensor zero offset (m): it reads ``y + offset``.
    valve_hysteresis : float
        Width (V) of the servovalves' input hysteresis (a play between the
        command and the spool, :class:`~pneumatic_case.bench.servovalve.CommandHysteresis`).
        The static imperfections (dead band, null offset, flow-gain
        asymmetry) are fields of ``cylinder``.

    Examples
    --------
    >>> pp = PlantParameters().perturbed(M=1.5, dry_friction=2.0)
    >>> pp.cylinder.M, pp.cylinder.F_static
    (25.5, 30.0)
    >>> PlantParameters(friction_model="coulomb")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ValidationError: PlantParameters.friction_model must be one of karnopp, lugre, tanh (got 'coulomb')
    """

    cylinder: CylinderParameters = field(default_factory=CylinderParameters)
    friction_model: str = "karnopp"
    stick_velocity: float = 1e-4
    tanh_velocity: float = 1e-3
    lugre_stiffness: float = 1e5
    lugre_damping: float = 1300.0
    position_noise_std: float = 1e-6
    pressure_noise_std: float = 100.0
    quantise: bool = True
    valve_delay: float = 0.5e-3
    pressure_offsets: tuple = (0.0, 0.0)
    pressure_gain_errors: tuple = (0.0, 0.0)
    position_offset: float = 0.0
    valve_hysteresis: float = 0.0

    def __post_init__(self):
        problems = []
        if not isinstance(self.cylinder, CylinderParameters):
            problems.append(f"PlantParameters.cylinder must be a CylinderParameters (got {type(self.cylinder).__name__})")
        if self.friction_model not in FRICTION_MODELS:
            problems.append(f"PlantParameters.friction_model must be one of {', '.join(FRICTION_MODELS)} "
                            f"(got {self.friction_model!r})")
        for name, low in (("stick_velocity", "> 0"), ("tanh_velocity", "> 0"), ("lugre_stiffness", "> 0"),
                          ("lugre_damping", ">= 0"), ("position_noise_std", ">= 0"),
                          ("pressure_noise_std", ">= 0"), ("valve_delay", ">= 0")):
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            ok = ok and (value > 0 if low == "> 0" else value >= 0)
            if not ok:
                problems.append(f"PlantParameters.{name} must be a finite number {low} (got {value!r})")
        for name in ("pressure_offsets", "pressure_gain_errors"):
            value = getattr(self, name)
            if not (isinstance(value, tuple) and len(value) == 2 and all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
                problems.append(f"PlantParameters.{name} must be a tuple of two finite numbers (P, N) (got {value!r})")
        for name in ("position_offset", "valve_hysteresis"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)):
                problems.append(f"PlantParameters.{name} must be a finite number (got {value!r})")
        if isinstance(self.valve_hysteresis, (int, float)) and self.valve_hysteresis < 0:
            problems.append(f"PlantParameters.valve_hysteresis must be >= 0 (got {self.valve_hysteresis!r})")
        if not isinstance(self.quantise, bool):
            problems.append(f"PlantParameters.quantise must be True or False (got {self.quantise!r})")
        if problems:
            raise ValidationError(problems)

    def replace(self, **changes):
        """A copy with some fields changed (``dataclasses.replace``).

        Examples
        --------
        >>> PlantParameters().replace(friction_model="tanh").friction_model
        'tanh'
        """
        return dataclasses.replace(self, **changes)

    def perturbed(self, **factors):
        """A copy whose cylinder has some parameters multiplied by factors.

        Parameters
        ----------
        **factors : float
            Multiplicative factors (``> 0``) on ``M``, ``b``,
            ``dry_friction`` (Coulomb and static levels), ``dead_volume``
            (both chambers), ``valve_capacity`` (``q_max``),
            ``valve_bandwidth`` (``valve_frequency``), ``P_S`` (supply
            pressure), ``T_S`` (supply temperature).

        Returns
        -------
        PlantParameters

        Raises
        ------
        ValidationError
            For an unknown name or a factor that is not a finite positive
            number (every problem listed).

        Notes
        -----
        The valves keep their sonic conductance when ``P_S`` or ``T_S``
        change: ``q_max`` (defined as the flow from ``P_S`` at ``T_S``) is
        recomputed so that :attr:`CylinderParameters.valve_conductance` is
        the same (times ``valve_capacity`` when given): a lower supply
        pressure gives less flow through the same valve.

        Examples
        --------
        >>> nominal = PlantParameters()
        >>> low = nominal.perturbed(P_S=0.9)
        >>> round(low.cylinder.P_S), round(low.cylinder.valve_conductance / nominal.cylinder.valve_conductance, 12)
        (630000, 1.0)
        >>> nominal.perturbed(mass=2.0)
        Traceback (most recent call last):
        ...
        bondgraph.exceptions.ValidationError: PlantParameters.perturbed: unknown factor 'mass' (expected one of M, b, dry_friction, dead_volume, valve_capacity, valve_bandwidth, P_S, T_S)
        """
        problems = []
        for name, value in factors.items():
            if name not in PERTURBATIONS:
                problems.append(f"PlantParameters.perturbed: unknown factor {name!r} "
                                f"(expected one of {', '.join(PERTURBATIONS)})")
            elif (isinstance(value, bool) or not isinstance(value, (int, float))
                  or not math.isfinite(value) or value <= 0):
                problems.append(f"PlantParameters.perturbed: factor {name} must be a finite number > 0 (got {value!r})")
        if problems:
            raise ValidationError(problems)
        c = self.cylinder
        conductance = c.valve_conductance * factors.get("valve_capacity", 1.0)
        changes = {}
        for name, value in factors.items():
            for fieldname in PERTURBATIONS[name]:
                changes[fieldname] = getattr(c, fieldname) * float(value)
        P_S, T_S = changes.get("P_S", c.P_S), changes.get("T_S", c.T_S)
        factor = _iso_factor(c.P_atm / P_S, c.b_cr)
        changes["q_max"] = conductance * P_S * ISO_RHO_REF * math.sqrt(ISO_T_REF / T_S) * factor
        return dataclasses.replace(self, cylinder=c.replace(**changes))

    def with_errors(self, **errors):
        """A copy with sensor and valve errors (additive values, not factors).

        Parameters
        ----------
        **errors
            Keys of :data:`ERRORS`: ``pressure_offset`` (Pa) and
            ``pressure_gain`` (relative), each a number (both sensors) or a
            pair (P, N); ``position_offset`` (m); ``valve_dead_band``,
            ``valve_null_offset``, ``valve_hysteresis`` (V);
            ``valve_gain_asymmetry`` (relative). Both valves get the same
            valve errors.

        Returns
        -------
        PlantParameters

        Examples
        --------
        >>> pp = PlantParameters().with_errors(pressure_offset=(2e3, -1e3), valve_dead_band=0.2)
        >>> pp.pressure_offsets, pp.cylinder.valve_dead_band
        ((2000.0, -1000.0), 0.2)
        >>> PlantParameters().with_errors(offset=1.0)
        Traceback (most recent call last):
        ...
        bondgraph.exceptions.ValidationError: PlantParameters.with_errors: unknown error 'offset' (expected one of pressure_offset, pressure_gain, position_offset, valve_dead_band, valve_null_offset, valve_hysteresis, valve_gain_asymmetry)
        """
        unknown = [name for name in errors if name not in ERRORS]
        if unknown:
            raise ValidationError([f"PlantParameters.with_errors: unknown error {name!r} (expected one of "
                                   f"{', '.join(ERRORS)})" for name in unknown])
        mine, cylinder = {}, {}
        for name, value in errors.items():
            target, pair = ERRORS[name]
            if pair:
                value = tuple(float(v) for v in value) if isinstance(value, (tuple, list)) else (float(value),) * 2
            else:
                value = float(value)
            (cylinder if target.startswith("valve_") and name != "valve_hysteresis" else mine)[target] = value
        out = dataclasses.replace(self, **mine)
        return dataclasses.replace(out, cylinder=out.cylinder.replace(**cylinder)) if cylinder else out

    def describe(self):
        """The plant's assumptions as (name, value, why) lines for reports.

        Examples
        --------
        >>> [name for name, _, _ in PlantParameters().describe()][:2]
        ['friction model', 'Karnopp stick band']
        >>> PlantParameters(friction_model="lugre").describe()[1][0]
        'LuGre bristles'
        """
        c = self.cylinder
        model = {
            "karnopp": ("Karnopp stick band", f"{self.stick_velocity * 1e3:g} mm/s",
                        "stick-slip: the load sticks until the applied force exceeds F_static (band assumed)"),
            "lugre": ("LuGre bristles", f"sigma_0 = {self.lugre_stiffness:g} N/m, sigma_1 = {self.lugre_damping:g} N s/m",
                      "assumed"),
            "tanh": ("tanh regularisation", f"{self.tanh_velocity * 1e3:g} mm/s",
                     "smooth form of the first release: no true stiction, the load creeps"),
        }[self.friction_model]
        return [
            ("friction model", self.friction_model, "the plant's dry friction law"),
            model,
            ("dry friction", f"Coulomb {c.F_coulomb:g} N, static {c.F_static:g} N, v_s {c.v_stribeck:g} m/s",
             "assumed (reference note)"),
            ("viscous friction b", f"{c.b:g} N s/m", "assumed (reference note)"),
            ("valve dynamics", f"{c.valve_frequency:g} Hz, damping {c.valve_damping:g}", "assumed (reference note)"),
            ("valve transport delay", f"{self.valve_delay * 1e3:g} ms", "assumed"),
            ("position sensor", f"{c.position_quantum * 1e6:g} um steps, noise {self.position_noise_std * 1e6:g} um rms"
             + ("" if self.quantise else " (quantisation off)"), "assumed"),
            ("pressure sensors", f"{c.pressure_adc_bits}-bit ADC over [{c.pressure_sensor_min / 1e5:g}, "
             f"{c.pressure_sensor_max / 1e5:g}] bar, noise {self.pressure_noise_std:g} Pa rms"
             + ("" if self.quantise else " (quantisation off)"), "assumed"),
            ("heat exchange K_th", f"{c.K_th:g} W/(m^2 K)", "assumed (reference note)"),
            ("sensor errors", f"pressure offsets {self.pressure_offsets[0] / 1e3:+.2f} / "
             f"{self.pressure_offsets[1] / 1e3:+.2f} kPa, gain errors {100 * self.pressure_gain_errors[0]:+.2f} / "
             f"{100 * self.pressure_gain_errors[1]:+.2f} %, position zero {self.position_offset * 1e3:+.3f} mm",
             "unknown to the controller unless calibrated"),
            ("valve imperfections", f"dead band {c.valve_dead_band:.3f} V, null offset {c.valve_null_offset:+.3f} V, "
             f"hysteresis {self.valve_hysteresis:.3f} V, flow-gain asymmetry {100 * c.valve_gain_asymmetry:+.1f} %",
             "the controller's model (16) is fitted to measured flows"),
        ]


class _CompiledCore:
    """The generated functions of the bond-graph part, which depend on the cylinder only."""

    def __init__(self, p):
        bg = thermal_model(p, enthalpy="inputs")
        self.equations = eqs = state_equations(bg)
        pvals = eqs.parameter_values()
        states = list(eqs.states)
        sP, wP, sN, wN, uP, uN = sympy.symbols("s_P w_P s_N w_N u_P u_N")
        outputs = {k: v.xreplace(pvals) for k, v in eqs.outputs.items()}
        C = p.valve_conductance
        leak = p.valve_leak
        subs = {}
        flows = {}
        for side, spool in (("P", sP), ("N", sN)):
            P = outputs[f"pressure_{side}"]
            T = outputs[f"temperature_{side}"]
            # the same opening law as servovalve.orifice_openings (null offset, dead band, asymmetry)
            centred = _clip(spool, -p.u_max, p.u_max) - p.valve_null_offset
            half = p.valve_dead_band / 2
            opening = (centred - _clip(centred, -half, half)) / p.u_max if half else centred / p.u_max
            asym = p.valve_gain_asymmetry
            a_in = leak + (1 - leak) * (1 + asym / 2) * sympy.Max(opening, 0)
            a_out = leak + (1 - leak) * (1 - asym / 2) * sympy.Max(-opening, 0)
            q_in = orifice_flow_expression(p.P_S, P, p.T_S, C * a_in, p.b_cr)
            q_out = orifice_flow_expression(P, p.P_E, T, C * a_out, p.b_cr)
            subs[sympy.Symbol(f"q_{side}")] = q_in - q_out
            subs[sympy.Symbol(f"H_{side}")] = p.c_p * (p.T_S * q_in - T * q_out)
            flows[side] = (q_in, q_out)
        F_f = sympy.Symbol("F_f")
        names = [s.name for s in states]
        self.ip = names.index("p_M")
        raw = [e.xreplace(pvals).xreplace(subs) for e in eqs.rhs]
        slopes = [sympy.diff(e, F_f) for e in raw]
        if slopes[self.ip] != -1 or any(s != 0 for i, s in enumerate(slopes) if i != self.ip):
            raise ModelError("the thermal model's friction input F_f must enter only dp_M/dt, with slope -1")
        rhs = [e.xreplace({F_f: 0}) for e in raw]
        w = 2 * sympy.pi * p.valve_frequency
        z = p.valve_damping
        rhs += [wP, w**2 * (uP - sP) - 2 * z * w * wP, wN, w**2 * (uN - sN) - 2 * z * w * wN]
        self.state_names = tuple(names + ["s_P", "w_P", "s_N", "w_N", "friction_state"])
        self.n = len(names) + 4
        args = states + [sP, wP, sN, wN, uP, uN]
        self.rhs = compile_scalar_function(rhs, args, function_name="plant_rhs")
        v = sympy.Symbol("p_M") / p.M
        measured = [outputs["y"], v, outputs["pressure_P"], outputs["pressure_N"],
                    outputs["temperature_P"], outputs["temperature_N"],
                    flows["P"][0] - flows["P"][1], flows["N"][0] - flows["N"][1], rhs[self.ip]]
        self.measurement_names = ("y", "v", "P_P", "P_N", "T_P", "T_N", "q_P", "q_N", "F_f")
        self.measure = compile_scalar_function(measured, states + [sP, wP, sN, wN], function_name="plant_outputs")


@functools.lru_cache(maxsize=16)
def _compiled_core(cylinder):
    return _CompiledCore(cylinder)


class Plant:
    """The thermal plant with servovalves and friction, ready to integrate.

    Parameters
    ----------
    params : PlantParameters or CylinderParameters, optional
        A bare :class:`CylinderParameters` is taken as
        ``PlantParameters(cylinder=params)`` (the other plant assumptions
        nominal).

    Attributes
    ----------
    params : PlantParameters
    cylinder : CylinderParameters
        ``params.cylinder``.
    equations : StateEquations
        The toolkit's state equations of the thermal bond graph.
    state_names : list of str
        Bond-graph states, then ``s_P, w_P, s_N, w_N`` (spool positions in V
        and their rates), then ``friction_state``: 1.0 while the load is
        stuck (Karnopp), the bristle deflection in m (LuGre), unused (tanh).
    """

    def __init__(self, params=None):
        if params is None:
            params = PlantParameters()
        elif isinstance(params, CylinderParameters):
            params = PlantParameters(cylinder=params)
        elif not isinstance(params, PlantParameters):
            raise ModelError(f"Plant takes PlantParameters or CylinderParameters (got {type(params).__name__})")
        self.params = params
        self.cylinder = params.cylinder
        core = _compiled_core(params.cylinder)
        self.equations = core.equations
        self.state_names = list(core.state_names)
        self.measurement_names = list(core.measurement_names)
        self._ip, self._n, self._rhs, self._measure = core.ip, core.n, core.rhs, core.measure
        self._substep = {"karnopp": self._substep_karnopp, "lugre": self._substep_lugre,
                         "tanh": self._substep_tanh}[params.friction_model]

    # -- friction laws ------------------------------------------------------------------
    def _curve(self, v):
        return stribeck_curve_scalar(v, self.cylinder)

    def _lugre_force(self, v, z):
        """LuGre force and bristle rate for velocity *v* and deflection *z*."""
        pp = self.params
        return lugre_friction(v, z, self.cylinder, pp.lugre_stiffness, pp.lugre_damping)

    def friction_force(self, x, applied_force=None):
        """Dry friction force ``F_f`` (N) at state *x* (sign convention of (1)).

        Parameters
        ----------
        x : sequence of float
            Plant state (:attr:`state_names`).
        applied_force : float, optional
            Every other force on the load (computed from *x* when omitted);
            needed by the Karnopp model while stuck.
        """
        v = x[self._ip] / self.cylinder.M
        model = self.params.friction_model
        if model == "tanh":
            return self._curve(v) * math.tanh(v / self.params.tanh_velocity)
        if model == "lugre":
            return self._lugre_force(v, x[self._n] if len(x) > self._n else 0.0)[0]
        if v != 0.0:
            return math.copysign(self._curve(v), v)
        # at rest: the friction balances the applied force up to the static level, then breaks away
        if applied_force is None:
            applied_force = self._measure(*x[:self._n])[-1]
        F_s = self.cylinder.F_static
        return max(-F_s, min(F_s, applied_force))

    # -- public evaluation --------------------------------------------------------------
    def derivative(self, x, u_P, u_N):
        """Time derivative of the plant's continuous states for voltages u_P, u_N.

        *x* may omit the trailing ``friction_state`` (a LuGre deflection of
        0). Returns the 10 continuous rates (and the bristle rate for LuGre);
        with Karnopp friction a load at rest (``p_M = 0``) has the friction
        that balances the applied force up to ``F_static``.
        """
        d = list(self._rhs(*x[:self._n], u_P, u_N))
        v = x[self._ip] / self.cylinder.M
        model = self.params.friction_model
        if model == "lugre":
            z = x[self._n] if len(x) > self._n else 0.0
            F, dz = self._lugre_force(v, z)
            d[self._ip] -= F
            d.append(dz)
            return d
        d[self._ip] -= self.friction_force(x, d[self._ip])
        return d

    def measure(self, x):
        """Physical quantities of a state: dict y, v, P_P, P_N, T_P, T_N, q_P, q_N, F_f, F_app."""
        values = self._measure(*x[:self._n])
        out = dict(zip(self.measurement_names[:-1], values[:-1]))
        out["F_app"] = values[-1]
        out["F_f"] = self.friction_force(x, values[-1])
        return out

    def initial_state(self, y0, P_P0, P_N0, T0=None):
        """Rest state at position *y0* with the given chamber pressures, gas at *T0*.

        *T0* defaults to the wall temperature ``T_cyl``; the load starts stuck
        (Karnopp) or with relaxed bristles (LuGre).
        """
        p = self.cylinder
        T0 = p.T_cyl if T0 is None else T0
        V_P, V_N = p.V_P(y0), p.V_N(y0)
        m_P = P_P0 * V_P / (p.r * T0)
        m_N = P_N0 * V_N / (p.r * T0)
        values = {"p_M": 0.0, "y": y0, "m_P": m_P, "U_P": m_P * p.c_v * T0,
                  "m_N": m_N, "U_N": m_N * p.c_v * T0, "s_P": 0.0, "w_P": 0.0, "s_N": 0.0, "w_N": 0.0,
                  "friction_state": 1.0 if self.params.friction_model == "karnopp" else 0.0}
        return [values[n] for n in self.state_names]

    # -- integration --------------------------------------------------------------------
    def step(self, x, u_P, u_N, dt, substeps, force=0.0):
        """Advance *x* by ``dt`` with constant voltages (*substeps* RK4 steps).

        *force* (N) is an external force on the load besides ``F_ext``, with
        its sign convention (it pushes towards ``-y``), held over the step.
        """
        h = dt / substeps
        if force:
            plain, ip = self._rhs, self._ip

            def loaded(*args):
                d = list(plain(*args))
                d[ip] -= force
                return d

            self._rhs = loaded
            try:
                for _ in range(substeps):
                    x = self._substep(x, u_P, u_N, h)
            finally:
                self._rhs = plain
            return x
        for _ in range(substeps):
            x = self._substep(x, u_P, u_N, h)
        return x

    def _rk4(self, x, u_P, u_N, h, rate, k1=None):
        n = len(x)
        if k1 is None:
            k1 = rate(x, u_P, u_N)
        x2 = [x[i] + 0.5 * h * k1[i] for i in range(n)]
        k2 = rate(x2, u_P, u_N)
        x3 = [x[i] + 0.5 * h * k2[i] for i in range(n)]
        k3 = rate(x3, u_P, u_N)
        x4 = [x[i] + h * k3[i] for i in range(n)]
        k4 = rate(x4, u_P, u_N)
        return [x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(n)]

    def _substep_tanh(self, x, u_P, u_N, h):
        f, ip, M = self._rhs, self._ip, self.cylinder.M
        curve, eps = self._curve, self.params.tanh_velocity

        def rate(s, a, b):
            d = list(f(*s, a, b))
            v = s[ip] / M
            d[ip] -= curve(v) * math.tanh(v / eps)
            return d

        return self._rk4(x[:self._n], u_P, u_N, h, rate) + [0.0]

    def _substep_lugre(self, x, u_P, u_N, h):
        f, ip, M, n = self._rhs, self._ip, self.cylinder.M, self._n
        force = self._lugre_force

        def rate(s, a, b):
            d = list(f(*s[:n], a, b))
            F, dz = force(s[ip] / M, s[n])
            d[ip] -= F
            d.append(dz)
            return d

        # the bristle equation has the rate sigma_0 |v| / g(v): sub-step to keep RK4 stable
        v = abs(x[ip] / M)
        stiff = self.params.lugre_stiffness * v / max(self.cylinder.F_coulomb, 1e-9)
        pieces = max(1, math.ceil(h * stiff / 2.0))
        hs = h / pieces
        x = list(x)
        for _ in range(pieces):
            x = self._rk4(x, u_P, u_N, hs, rate)
        return x

    def _substep_karnopp(self, x, u_P, u_N, h):
        f, ip, n, M = self._rhs, self._ip, self._n, self.cylinder.M
        F_s = self.cylinder.F_static
        xs = x[:n]
        if xs[ip] == 0.0:  # stuck (the integrator zeroes the momentum when the load sticks)
            k1 = list(f(*xs, u_P, u_N))
            applied = k1[ip]
            if abs(applied) <= F_s:
                def held(s, a, b):
                    d = list(f(*s, a, b))
                    d[ip] = 0.0
                    return d

                k1[ip] = 0.0
                out = self._rk4(xs, u_P, u_N, h, held, k1)
                out[ip] = 0.0
                return out + [1.0]
            direction = math.copysign(1.0, applied)
        else:
            direction = math.copysign(1.0, xs[ip]) if xs[ip] != 0.0 else 1.0
        curve = self._curve

        def sliding(s, a, b):
            d = list(f(*s, a, b))
            p_M = s[ip]
            sign = direction if p_M == 0.0 else math.copysign(1.0, p_M)
            d[ip] -= sign * curve(p_M / M)
            return d

        out = self._rk4(xs, u_P, u_N, h, sliding)
        p_new = out[ip]
        crossed = p_new == 0.0 or math.copysign(1.0, p_new) != direction
        if crossed or abs(p_new / M) < self.params.stick_velocity:
            applied = f(*out, u_P, u_N)[ip]
            if abs(applied) <= F_s:
                out[ip] = 0.0
                return out + [1.0]
        return out + [0.0]


@functools.lru_cache(maxsize=2)
def default_plant():
    """A cached :class:`Plant` with the default parameters."""
    return Plant()
