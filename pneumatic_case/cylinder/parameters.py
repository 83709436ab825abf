"""Parameters of the electropneumatic cylinder of the case study.

One frozen object holds every number of the bench: cylinder geometry, load,
gas, friction, heat exchange, servovalves, sensors, sampling and controller
gains. Only ``l``, ``M``, ``P_S``, ``P_E`` and ``u_max`` come from the paper
(Bideaux et al., 2003); every other value is an **assumption** chosen as
plausible for a 32 mm ISO bench (listed in :attr:`CylinderParameters.assumed`).
Override them with :meth:`CylinderParameters.replace`.

Examples
--------
>>> from pneumatic_case.cylinder.parameters import CylinderParameters
>>> params = CylinderParameters()
>>> round(params.S_P * 1e4, 3), round(params.F_ext, 2)
(8.042, 11.46)
>>> params.replace(M=20.0).M
20.0
"""

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import sympy

from bondgraph.exceptions import ValidationError

__all__ = ["CylinderParameters", "SYMBOL_NAMES", "ISO_RHO_REF", "ISO_T_REF"]

#: Names of the model parameters that appear as sympy symbols in the equations.
SYMBOL_NAMES = ("S_P", "S_N", "V_Pd", "V_Nd", "l", "k", "r", "T_S", "M", "b", "F_ext")

#: ISO 8778 reference atmosphere used by ISO 6358 sonic conductances.
ISO_RHO_REF = 1.185  # kg/m^3
ISO_T_REF = 293.15  # K

_BORE = 0.032
_ROD = 0.012


def _iso_factor(ratio, b_cr):
    """ISO 6358 flow factor: 1 when choked, elliptic when subsonic."""
    if ratio <= b_cr:
        return 1.0
    if ratio >= 1.0:
        return 0.0
    return math.sqrt(1.0 - ((ratio - b_cr) / (1.0 - b_cr)) ** 2)


@dataclass(frozen=True)
class CylinderParameters:
    """Every parameter of the bench, in SI units, immutable.

    Field names follow the reference note. Pressures are absolute (Pa),
    temperatures in K, volumes in m^3, areas in m^2, position ``y`` in m
    with ``y = 0`` at mid-stroke and ``y`` in ``[-l/2, l/2]``.

    Parameters
    ----------
    l : float
        Stroke (m). From the paper.
    M : float
        Moving load (kg). From the paper.
    P_S, P_E : float
        Supply and exhaust pressures (Pa, absolute). From the paper.
    u_max : float
        Servovalve input saturation (V), inputs in ``[-u_max, u_max]``. From
        the paper.
    S_P, S_N : float
        Piston areas of chambers P (piston side) and N (rod side) (m^2);
        the effective areas used by the mechanics and the chamber volumes.
    V_Pd, V_Nd : float
        Dead volumes (m^3).
    bore, rod_diameter : float
        Bore and rod diameters (m); used only for the wetted areas of the
        heat exchange (``S_P`` and ``S_N`` are kept as given; use
        :meth:`from_bore` for a consistent set).
    P_atm : float
        Atmospheric pressure (Pa) acting on the rod section.
    k : float
        Polytropic index of the control model, ``1 <= k <= gamma``.
    r : float
        Gas constant of air (J/(kg K)).
    gamma : float
        Ratio of specific heats.
    T_S, T_cyl : float
        Supply and cylinder wall temperatures (K).
    b : float
        Viscous friction coefficient (N s/m).
    F_coulomb, F_static, v_stribeck : float
        Dry friction: Coulomb level (N), static (Stribeck peak) level (N) and
        Stribeck velocity (m/s).
    K_th : float
        Convection coefficient gas/wall (W/(m^2 K)).
    q_max : float
        Full-opening mass flow (kg/s) of one servovalve from ``P_S`` into a
        chamber at ``P_atm`` (calibrates :attr:`valve_conductance`).
    b_cr : float
        Critical pressure ratio of the servovalve orifices (ISO 6358).
    valve_leak : float
        Null leak: opening fraction of each orifice at zero input.
    valve_dead_band : float
        Total width (V) of the servovalves' dead band (overlapped spool):
        no opening while ``|u - valve_null_offset| < valve_dead_band / 2``;
        0 for the ideal valve (the controller's nominal knowledge).
    valve_null_offset : float
        Null offset (V): the input that centres the spool.
    valve_gain_asymmetry : float
        Flow-gain asymmetry ``a``: the inlet orifice's opening slope is
        ``1 + a/2`` times, the outlet's ``1 - a/2`` times the nominal one.
    valve_frequency, valve_damping : float
        Natural frequency (Hz) and damping ratio of the servovalve dynamics.
    Ts : float
        Controller sampling period (s).
    position_quantum : float
        Position sensor resolution (m); 0 for an ideal sensor.
    pressure_adc_bits : int
        Resolution of the pressure ADC.
    pressure_sensor_min, pressure_sensor_max : float
        Range of the pressure sensors (Pa, absolute).
    lambda_K, lambda_a, lambda_v, lambda_y : float
        Feedback gains of the paper's law (23): stiffness (1/s) and position
        (a triple pole at -40 rad/s gives 120, 4800, 64000, the reference
        note's assumption). ``lambda_K`` was raised from the note's 30 to 150
        **after seeing results** (the paper gives no numbers). Measured on the
        plant of the first release (tanh friction, no noise, no valve delay,
        start on the desired state), fig7 / fig8:

        * lambda_K = 30: steady stiffness error 3.7 / 7.8 N/m, max 27 / 46
          N/m. Without pressure quantisation the steady error is 3.4 / 7.1
          (so it is not a sensor floor); without heat exchange (K_th = 0) it
          is 1.8 / 1.5, with a 30 times faster exchange 1.1 / 1.5: it is the
          gas relaxing towards the wall temperature after each move, a slow
          disturbance a proportional loop leaves as e = d / lambda_K. The max
          error (46 N/m in fig8, over the paper's 45) is not the heat
          exchange (50 N/m with K_th = 0 or x30), nor the valve lag (46 N/m
          with a 400 Hz valve), nor the valve model (49 N/m with a degree-6
          fit of (16)); it comes late in the first move (t = 1.2 s, v = 0.39
          m/s). Matching the control model's polytropic index to an
          adiabatic plant (k = 1.4 in both, K_th = 0) brings it to 28 N/m:
          most of it is the compression being nearly adiabatic while the
          control model assumes k = 1.2.
        * lambda_K = 150: steady 1.4 / 1.9 N/m, max 5.8 / 13 N/m. The
          residue is part quantisation (0.7 / 1.4 N/m without it) and part
          thermal (1.0 / 1.1 with K_th x30).

        ``pneumatic_case.cli`` reprints these measurements; the improved law
        rejects the slow thermal disturbance by integral action instead.
    position_pole, integral_pole : float
        Improved law, position (rad/s): characteristic polynomial ``(s +
        position_pole)^3 (s + integral_pole)``; rule: the note's triple pole
        at 40 (so the two laws differ only by the integral) and the integral
        pole a quarter of it, 10.
    stiffness_pole, stiffness_integral_pole : float
        Improved law, stiffness (rad/s): ``(s + stiffness_pole)(s +
        stiffness_integral_pole)``; rule: a fifth of the valve's natural
        frequency (2 pi 80 Hz / 5 = 100 rad/s, so the valve lag stays
        negligible in the loop) and the integral pole a quarter of it, 25.

    Raises
    ------
    ValidationError
        A :class:`~bondgraph.exceptions.ModelError` listing every field that is
        out of range, with its value and what was expected.

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> p = CylinderParameters()
    >>> p.l, p.M, p.P_S, p.P_E, p.u_max
    (0.5, 17.0, 700000.0, 100000.0, 10.0)
    >>> 'S_P' in CylinderParameters.assumed, 'M' in CylinderParameters.assumed
    (True, False)
    """

    # From the paper.
    l: float = 0.5
    M: float = 17.0
    P_S: float = 7e5
    P_E: float = 1e5
    u_max: float = 10.0
    # Cylinder geometry (assumed: 32 mm bore, 12 mm rod).
    S_P: float = math.pi / 4 * _BORE**2
    S_N: float = math.pi / 4 * (_BORE**2 - _ROD**2)
    V_Pd: float = 1.5e-5
    V_Nd: float = 1.5e-5
    bore: float = _BORE
    rod_diameter: float = _ROD
    P_atm: float = 1.013e5
    # Gas.
    k: float = 1.2
    r: float = 287.0
    gamma: float = 1.4
    T_S: float = 293.15
    T_cyl: float = 293.15
    # Friction and heat exchange.
    b: float = 70.0
    F_coulomb: float = 10.0
    F_static: float = 15.0
    v_stribeck: float = 0.01
    K_th: float = 30.0
    # Servovalves.
    q_max: float = 12e-3
    b_cr: float = 0.3
    valve_leak: float = 0.01
    valve_dead_band: float = 0.0
    valve_null_offset: float = 0.0
    valve_gain_asymmetry: float = 0.0
    valve_frequency: float = 80.0
    valve_damping: float = 0.7
    # Sampling and sensors.
    Ts: float = 1e-3
    position_quantum: float = 5e-6
    pressure_adc_bits: int = 12
    pressure_sensor_min: float = 0.0
    pressure_sensor_max: float = 10e5
    # Controller gains: the paper's law (23).
    lambda_K: float = 150.0  # raised from the note's 30 after seeing results (see the docstring)
    lambda_a: float = 120.0
    lambda_v: float = 4800.0
    lambda_y: float = 64000.0
    # Controller poles of the improved law (pole placement, see controller.improved_gains).
    position_pole: float = 40.0
    integral_pole: float = 10.0
    stiffness_pole: float = 100.0
    stiffness_integral_pole: float = 25.0

    #: Field names whose values are assumptions (not from the paper).
    assumed: ClassVar[frozenset] = frozenset()
    #: Field names whose values come from the paper.
    from_paper: ClassVar[frozenset] = frozenset({"l", "M", "P_S", "P_E", "u_max"})

    def __post_init__(self):
        problems = []

        def expect(name, ok, expected):
            if not ok:
                problems.append(
                    f"CylinderParameters.{name} must be {expected} (got {getattr(self, name)!r})"
                )

        for item in dataclasses.fields(self):
            value = getattr(self, item.name)
            if item.name == "pressure_adc_bits":
                if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                    problems.append(
                        f"CylinderParameters.pressure_adc_bits must be an integer (got {value!r})"
                    )
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                problems.append(f"CylinderParameters.{item.name} must be a real number (got {value!r})")
            elif not math.isfinite(value):
                problems.append(f"CylinderParameters.{item.name} must be finite (got {value!r})")
        if problems:
            raise ValidationError(problems)

        positive = (
            "l M P_S P_E u_max S_P S_N V_Pd V_Nd bore rod_diameter P_atm r T_S T_cyl "
            "q_max valve_frequency valve_damping Ts lambda_K lambda_a lambda_v lambda_y "
            "position_pole integral_pole stiffness_pole stiffness_integral_pole"
        ).split()
        for name in positive:
            expect(name, getattr(self, name) > 0, "> 0")
        for name in ("b", "F_coulomb", "F_static", "v_stribeck", "K_th", "position_quantum"):
            expect(name, getattr(self, name) >= 0, ">= 0")
        expect("gamma", self.gamma > 1, "> 1")
        expect("k", 1 <= self.k <= self.gamma, f"in [1, gamma={self.gamma!r}]")
        expect("P_S", self.P_S > self.P_E, f"> P_E={self.P_E!r}")
        expect("F_static", self.F_static >= self.F_coulomb, f">= F_coulomb={self.F_coulomb!r}")
        expect("rod_diameter", self.rod_diameter < self.bore, f"< bore={self.bore!r}")
        expect("b_cr", 0 < self.b_cr < 1, "in (0, 1)")
        expect("valve_leak", 0 <= self.valve_leak < 1, "in [0, 1)")
        expect("valve_dead_band", 0 <= self.valve_dead_band < self.u_max, f"in [0, u_max={self.u_max!r})")
        expect("valve_null_offset", abs(self.valve_null_offset) < self.u_max / 2, f"within +-u_max/2")
        expect("valve_gain_asymmetry", abs(self.valve_gain_asymmetry) < 1, "in (-1, 1)")
        expect("pressure_adc_bits", 1 <= self.pressure_adc_bits <= 32, "in [1, 32]")
        expect(
            "pressure_sensor_max",
            self.pressure_sensor_max > self.pressure_sensor_min,
            f"> pressure_sensor_min={self.pressure_sensor_min!r}",
        )
        expect("P_atm", self.P_atm < self.P_S, f"< P_S={self.P_S!r} (q_max is defined into P_atm)")
        if problems:
            raise ValidationError(problems)

    # -- construction -------------------------------------------------------------
    @classmethod
    def from_bore(cls, bore, rod_diameter, **others):
        """Parameters with ``S_P`` and ``S_N`` computed from the diameters.

        Parameters
        ----------
        bore, rod_diameter : float
            Diameters (m).
        **others
            Any other field.

        Returns
        -------
        CylinderParameters

        Examples
        --------
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> p = CylinderParameters.from_bore(0.040, 0.016)
        >>> round(p.S_P * 1e4, 4), round(p.S_N * 1e4, 4)
        (12.5664, 10.5558)
        """
        area = math.pi / 4 * bore**2
        annulus = math.pi / 4 * (bore**2 - rod_diameter**2)
        return cls(bore=bore, rod_diameter=rod_diameter, S_P=area, S_N=annulus, **others)

    def replace(self, **changes):
        """A copy with some fields changed (``dataclasses.replace``).

        Parameters
        ----------
        **changes
            New field values.

        Returns
        -------
        CylinderParameters

        Raises
        ------
        TypeError
            If a name is not a field.
        ValidationError
            If a new value is out of range.

        Examples
        --------
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> CylinderParameters().replace(k=1.4, K_th=0.0).k
        1.4
        """
        return dataclasses.replace(self, **changes)

    def as_dict(self):
        """Field values as a plain dict.

        Examples
        --------
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> d = CylinderParameters().as_dict()
        >>> d['M'], len(d) == len(CylinderParameters.assumed | CylinderParameters.from_paper)
        (17.0, True)
        """
        return dataclasses.asdict(self)

    def numeric(self, names):
        """Values of the named fields and derived quantities as floats (name -> float).

        The one place a model's parameter values are read from this object
        (``models.CONTROL_PARAMETERS`` for the control model).

        Examples
        --------
        >>> CylinderParameters().numeric(["M", "l"])
        {'M': 17.0, 'l': 0.5}
        """
        return {name: float(getattr(self, name)) for name in names}

    # -- derived quantities -----------------------------------------------------------
    @property
    def c_v(self):
        """Specific heat at constant volume, ``r / (gamma - 1)`` (J/(kg K))."""
        return self.r / (self.gamma - 1.0)

    @property
    def c_p(self):
        """Specific heat at constant pressure, ``gamma r / (gamma - 1)`` (J/(kg K))."""
        return self.gamma * self.r / (self.gamma - 1.0)

    @property
    def F_ext(self):
        """Atmospheric force on the rod section, ``P_atm (S_P - S_N)`` (N)."""
        return self.P_atm * (self.S_P - self.S_N)

    @property
    def dead_volumes(self):
        """``(V_Pd, V_Nd)`` (m^3)."""
        return (self.V_Pd, self.V_Nd)

    @property
    def D(self):
        """``S_N V_P(y) + S_P V_N(y)`` (m^5), the same at every position.

        Examples
        --------
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> p = CylinderParameters()
        >>> abs(p.S_N * p.V_P(0.1) + p.S_P * p.V_N(0.1) - p.D) < 1e-20
        True
        """
        return self.S_N * self.V_Pd + self.S_P * self.V_Nd + self.S_P * self.S_N * self.l

    @property
    def omega_valve(self):
        """Servovalve natural angular frequency ``2 pi valve_frequency`` (rad/s)."""
        return 2.0 * math.pi * self.valve_frequency

    @property
    def valve_conductance(self):
        """ISO 6358 sonic conductance of a fully open orifice (m^3/(s Pa)).

        Calibrated so that the full-opening flow from ``P_S`` (at ``T_S``)
        into a chamber at ``P_atm`` equals ``q_max``; the ISO reference
        density and temperature are :data:`ISO_RHO_REF` and :data:`ISO_T_REF`.

        Examples
        --------
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> round(CylinderParameters().valve_conductance * 1e9, 3)
        14.467
        """
        factor = _iso_factor(self.P_atm / self.P_S, self.b_cr)
        return self.q_max / (self.P_S * ISO_RHO_REF * math.sqrt(ISO_T_REF / self.T_S) * factor)

    @property
    def pressure_lsb(self):
        """Pressure ADC quantum, range / 2**bits (Pa)."""
        return (self.pressure_sensor_max - self.pressure_sensor_min) / 2**self.pressure_adc_bits

    def V_P(self, y):
        """Volume of chamber P, ``V_Pd + S_P (l/2 + y)`` (m^3).

        Works on floats, numpy arrays and sympy expressions.

        Examples
        --------
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> p = CylinderParameters()
        >>> bool(abs(p.V_P(-0.25) - p.V_Pd) < 1e-20)
        True
        """
        return self.V_Pd + self.S_P * (self.l / 2 + y)

    def V_N(self, y):
        """Volume of chamber N, ``V_Nd + S_N (l/2 - y)`` (m^3).

        Examples
        --------
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> p = CylinderParameters()
        >>> bool(abs(p.V_N(0.25) - p.V_Nd) < 1e-20)
        True
        """
        return self.V_Nd + self.S_N * (self.l / 2 - y)

    def A_P(self, y):
        """Wetted area of chamber P (m^2), an assumed geometry.

        Bore circumference times chamber length ``l/2 + y`` plus two discs
        of the bore (end cap and piston face); dead volumes add no area.

        Examples
        --------
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> p = CylinderParameters()
        >>> round(p.A_P(0.0) * 1e4, 2)
        267.41
        """
        disc = math.pi / 4 * self.bore**2
        return math.pi * self.bore * (self.l / 2 + y) + 2.0 * disc

    def A_N(self, y):
        """Wetted area of chamber N (m^2), an assumed geometry.

        Bore circumference plus rod circumference, times chamber length
        ``l/2 - y``, plus two annuli (end cap and piston, rod side).

        Examples
        --------
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> p = CylinderParameters()
        >>> round(p.A_N(0.0) * 1e4, 2)
        359.4
        """
        annulus = math.pi / 4 * (self.bore**2 - self.rod_diameter**2)
        return math.pi * (self.bore + self.rod_diameter) * (self.l / 2 - y) + 2.0 * annulus

    # -- symbols --------------------------------------------------------------------
    @classmethod
    def symbols(cls):
        """Plain sympy symbols of the model parameters, by name.

        The symbols are ``sympy.Symbol(name)`` without assumptions, so they are
        equal to symbols created elsewhere by the same name.

        Returns
        -------
        dict of str to sympy.Symbol
            Keys are :data:`SYMBOL_NAMES`.

        Examples
        --------
        >>> import sympy
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> CylinderParameters.symbols()['S_P'] == sympy.Symbol('S_P')
        True
        """
        return {name: sympy.Symbol(name) for name in SYMBOL_NAMES}

    def numeric_substitutions(self):
        """Map each symbol of :meth:`symbols` to its value.

        Returns
        -------
        dict of sympy.Symbol to float

        Examples
        --------
        >>> import sympy
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> subs = CylinderParameters().numeric_substitutions()
        >>> (sympy.Symbol('M') * sympy.Symbol('b')).subs(subs)
        1190.00000000000
        """
        return {symbol: float(getattr(self, name)) for name, symbol in self.symbols().items()}


CylinderParameters.assumed = frozenset(
    item.name for item in dataclasses.fields(CylinderParameters)
) - CylinderParameters.from_paper
