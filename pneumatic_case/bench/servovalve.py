"""Three-way servovalves: the plant's static characteristic, dynamics and the polynomial model.

Each three-way servovalve feeds one chamber through two compressible
orifices in ISO 6358 form (sonic conductance ``C``, critical pressure ratio
``b_cr``): supply -> chamber opens for ``u > 0`` and chamber -> exhaust for
``u < 0``, each opening proportional to ``|u| / u_max``, plus a small null
leak on both orifices. This is the plant's "measured" characteristic
(an assumption standing in for the bench's measured one).

The controller uses the polynomial model (16) of Belgharbi et al. (1999),
``q = phi(P) + psi(P, sgn u) u``, fitted here to that characteristic by
least squares (:func:`fit_polynomial_model`).

Examples
--------
>>> from pneumatic_case.cylinder.parameters import CylinderParameters
>>> from pneumatic_case.bench.servovalve import static_flows
>>> params = CylinderParameters()
>>> q_in, q_out = static_flows(10.0, params.P_atm, None, params)
>>> round(float(q_in) * 1e3, 3)
12.0
"""

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.polynomial import Polynomial
from scipy.optimize import lsq_linear

from bondgraph.exceptions import ModelError
from pneumatic_case.cylinder.parameters import ISO_RHO_REF, ISO_T_REF

__all__ = [
    "orifice_mass_flow",
    "orifice_openings",
    "static_flows",
    "enthalpy_flows",
    "net_mass_flow",
    "ValveDynamics",
    "CommandHysteresis",
    "bench_flow_measurements",
    "FitStatistics",
    "PolynomialValveModel",
    "fit_polynomial_model",
]


def orifice_mass_flow(p_up, p_down, T_up, conductance, b_cr, *, rho_ref=ISO_RHO_REF, T_ref=ISO_T_REF):
    """Mass flow through a compressible orifice, ISO 6358 form.

    ``q = C p_up rho_ref sqrt(T_ref / T_up) f(p_down / p_up)`` with ``f = 1``
    when choked (ratio ``<= b_cr``) and
    ``f = sqrt(1 - ((ratio - b_cr) / (1 - b_cr))**2)`` when subsonic.

    Parameters
    ----------
    p_up, p_down : float or array_like
        Upstream and downstream absolute pressures (Pa).
    T_up : float or array_like
        Upstream temperature (K).
    conductance : float or array_like
        Sonic conductance ``C`` (m^3/(s Pa)), possibly scaled by an opening.
    b_cr : float
        Critical pressure ratio, in ``(0, 1)``.
    rho_ref, T_ref : float, optional
        Reference density and temperature of ``C`` (ISO 8778 atmosphere).

    Returns
    -------
    numpy.ndarray or float
        Mass flow (kg/s) from up to down, ``>= 0``; zero when
        ``p_down >= p_up`` (reverse flow is not modelled by this function).

    Examples
    --------
    >>> from pneumatic_case.bench.servovalve import orifice_mass_flow
    >>> C = 1.4467e-8
    >>> choked = orifice_mass_flow(7e5, [0.5e5, 2e5], 293.15, C, 0.3)
    >>> bool(choked[0] == choked[1]), float(orifice_mass_flow(7e5, 7e5, 293.15, C, 0.3))
    (True, 0.0)
    """
    p_up = np.asarray(p_up, dtype=float)
    p_down = np.asarray(p_down, dtype=float)
    safe_up = np.where(p_up > 0.0, p_up, 1.0)
    ratio = np.where(p_up > 0.0, np.clip(p_down / safe_up, 0.0, 1.0), 1.0)
    subsonic = np.clip((ratio - b_cr) / (1.0 - b_cr), 0.0, 1.0)
    factor = np.sqrt(1.0 - subsonic**2)
    flow = np.asarray(conductance, dtype=float) * np.maximum(p_up, 0.0) * rho_ref
    flow = flow * np.sqrt(T_ref / np.asarray(T_up, dtype=float)) * factor
    return flow[()] if flow.ndim == 0 else flow


def orifice_openings(u, params):
    """Opening fractions of the inlet and outlet orifices for an input ``u``.

    ``a_in = leak + (1 - leak) (1 + a/2) max(e, 0) / u_max`` and
    ``a_out = leak + (1 - leak) (1 - a/2) max(-e, 0) / u_max``, with ``u``
    saturated to ``[-u_max, u_max]``, ``leak = params.valve_leak``, the
    flow-gain asymmetry ``a = params.valve_gain_asymmetry``, and the spool
    travel ``e`` past the dead band: ``c = u - valve_null_offset``, ``e = c -
    clip(c, -w/2, w/2)`` with ``w = params.valve_dead_band`` (``e = u`` for
    the ideal valve).

    Parameters
    ----------
    u : float or array_like
        Servovalve input (V).
    params : CylinderParameters

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        ``(a_in, a_out)`` in ``[leak, 1]``.

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.bench.servovalve import orifice_openings
    >>> a_in, a_out = orifice_openings([-20.0, 0.0, 5.0], CylinderParameters())
    >>> a_in.tolist(), a_out.tolist()
    ([0.01, 0.01, 0.505], [1.0, 0.01, 0.01])
    """
    centred = np.clip(np.asarray(u, dtype=float), -params.u_max, params.u_max) - params.valve_null_offset
    half = 0.5 * params.valve_dead_band
    travel = (centred - np.clip(centred, -half, half)) / params.u_max
    leak, asym = params.valve_leak, params.valve_gain_asymmetry
    a_in = leak + (1.0 - leak) * (1.0 + 0.5 * asym) * np.maximum(travel, 0.0)
    a_out = leak + (1.0 - leak) * (1.0 - 0.5 * asym) * np.maximum(-travel, 0.0)
    return a_in, a_out


def static_flows(u, P, T_chamber, params):
    """Static inlet and outlet mass flows of one three-way servovalve.

    Parameters
    ----------
    u : float or array_like
        Input voltage (V), saturated to ``[-u_max, u_max]``.
    P : float or array_like
        Chamber pressure (Pa, absolute).
    T_chamber : float, array_like or None
        Chamber temperature (K), the upstream temperature of the outlet
        orifice; None for ``params.T_S``.
    params : CylinderParameters

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        ``(q_in, q_out)`` (kg/s), both ``>= 0``: supply -> chamber and
        chamber -> exhaust; the net flow into the chamber is ``q_in - q_out``.
        A chamber above ``P_S`` (or below ``P_E``) gets no reverse flow.

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.bench.servovalve import static_flows
    >>> p = CylinderParameters()
    >>> q_in, q_out = static_flows(0.0, p.P_S, None, p)
    >>> float(q_in), float(q_out) > 0.0
    (0.0, True)
    """
    if T_chamber is None:
        T_chamber = params.T_S
    a_in, a_out = orifice_openings(u, params)
    C = params.valve_conductance
    q_in = orifice_mass_flow(params.P_S, P, params.T_S, C * a_in, params.b_cr)
    q_out = orifice_mass_flow(P, params.P_E, T_chamber, C * a_out, params.b_cr)
    return np.asarray(q_in), np.asarray(q_out)


def enthalpy_flows(q_in, q_out, T_chamber, params):
    """Enthalpy flows carried by the inlet and outlet mass flows (W).

    The inflow carries the supply enthalpy ``c_p T_S``, the outflow the
    chamber's ``c_p T_chamber``; the energy balance of the chamber then gets
    ``H_in - H_out``.

    Parameters
    ----------
    q_in, q_out : float or array_like
        Mass flows (kg/s) from :func:`static_flows`.
    T_chamber : float or array_like
        Chamber temperature (K).
    params : CylinderParameters

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        ``(H_in, H_out) = (q_in c_p T_S, q_out c_p T_chamber)``.

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.bench.servovalve import enthalpy_flows
    >>> p = CylinderParameters()
    >>> H_in, H_out = enthalpy_flows(1e-3, 1e-3, 250.0, p)
    >>> round(float(H_in - H_out), 2)
    43.34
    """
    H_in = np.asarray(q_in, dtype=float) * params.c_p * params.T_S
    H_out = np.asarray(q_out, dtype=float) * params.c_p * np.asarray(T_chamber, dtype=float)
    return H_in, H_out


def net_mass_flow(u, P, params, *, T_chamber=None):
    """Net static mass flow into the chamber, ``q_in - q_out`` (kg/s).

    Parameters
    ----------
    u : float or array_like
        Input voltage (V).
    P : float or array_like
        Chamber pressure (Pa).
    params : CylinderParameters
    T_chamber : float or array_like, optional
        Chamber temperature (K), default ``params.T_S``.

    Returns
    -------
    numpy.ndarray

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.bench.servovalve import net_mass_flow
    >>> p = CylinderParameters()
    >>> q = net_mass_flow([-10.0, 0.0, 10.0], 4e5, p)
    >>> bool(q[0] < 0 < q[2])
    True
    """
    q_in, q_out = static_flows(u, P, T_chamber, params)
    return q_in - q_out


class CommandHysteresis:
    """Input hysteresis of a servovalve: a play of width *width* (V) between command and spool.

    The output follows the input only once the input has moved more than
    ``width / 2`` away from it (a backlash), so the spool lags a reversal
    of the command by ``width``; ``width = 0`` passes the input through.
    Applied at each controller sample to the (held) command.

    Examples
    --------
    >>> play = CommandHysteresis(0.2)
    >>> [round(play(u), 3) for u in (1.0, 0.95, 0.85, 1.0)]
    [0.9, 0.9, 0.9, 0.9]
    >>> round(play(0.5), 3)
    0.6
    """

    def __init__(self, width, start=0.0):
        if not (math.isfinite(width) and width >= 0):
            raise ModelError(f"CommandHysteresis width must be finite and >= 0 (got {width!r})")
        self.half = 0.5 * float(width)
        self.output = float(start)

    def __call__(self, u):
        if u > self.output + self.half:
            self.output = u - self.half
        elif u < self.output - self.half:
            self.output = u + self.half
        return self.output


def bench_flow_measurements(params, *, seed=0, pressures=None, voltages=None, relative_noise=0.01,
                            absolute_noise=2e-5):
    """Simulated bench measurements of one servovalve's static characteristic.

    What a flow bench gives: at each chamber pressure held by a regulator
    (a grid over ``[P_E, P_S]``) and each input voltage, the net mass flow
    read by a flow meter, with a Gaussian error of ``relative_noise`` of the
    reading plus ``absolute_noise`` (kg/s).  The valve is the one of
    *params* (``valve_*`` fields: its leak, dead band, null offset,
    flow-gain asymmetry), so fitting these data gives a model (16) that is
    **not** the plant's own law.

    Parameters
    ----------
    params : CylinderParameters
        The valve measured (typically a plant's cylinder).
    seed : int, optional
    pressures, voltages : array_like, optional
        Grids (default 31 pressures over ``[P_E, P_S]``, 41 voltages over
        ``+-u_max``, 0 included).
    relative_noise, absolute_noise : float, optional

    Returns
    -------
    (numpy.ndarray, numpy.ndarray, numpy.ndarray)
        ``pressures`` (n), ``voltages`` (m) and the measured flows (n x m).

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> P, u, q = bench_flow_measurements(CylinderParameters(), seed=1)
    >>> q.shape, bool(abs(q[0, -1] - 12e-3) < 1e-3)
    ((31, 41), True)
    """
    if pressures is None:
        pressures = np.linspace(params.P_E, params.P_S, 31)
    if voltages is None:
        voltages = np.linspace(-params.u_max, params.u_max, 41)
    pressures = np.unique(np.asarray(pressures, dtype=float))
    voltages = np.unique(np.append(np.asarray(voltages, dtype=float), 0.0))
    P_grid, u_grid = np.meshgrid(pressures, voltages, indexing="ij")
    q = np.asarray(net_mass_flow(u_grid, P_grid, params), dtype=float)
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal(q.shape) * (relative_noise * np.abs(q) + absolute_noise)
    return pressures, voltages, q + noise


class ValveDynamics:
    """Second-order lag of the servovalve spool, output saturated.

    The equivalent spool position ``z`` (in volts) follows the input ``u``:
    ``z'' = omega**2 (u - z) - 2 zeta omega z'``, state ``(z, z')``. The
    voltage seen by the static characteristic is ``clip(z, -u_max, u_max)``
    (the lag overshoots by about 5 % at ``zeta = 0.7``). The input is taken as
    given; the controller is expected to saturate it.

    Parameters
    ----------
    frequency : float
        Natural frequency (Hz).
    damping : float
        Damping ratio.
    u_max : float
        Output saturation (V).

    Examples
    --------
    >>> from pneumatic_case.bench.servovalve import ValveDynamics
    >>> lag = ValveDynamics(80.0, 0.7, 10.0)
    >>> lag.derivative([0.0, 0.0], 1.0).round(1).tolist()
    [0.0, 252661.9]
    >>> float(lag.output([12.0, 0.0]))
    10.0
    """

    n_states = 2

    def __init__(self, frequency, damping, u_max):
        for name, value in (("frequency", frequency), ("damping", damping), ("u_max", u_max)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ModelError(f"ValveDynamics.{name} must be a positive number (got {value!r})")
        self.frequency = float(frequency)
        self.damping = float(damping)
        self.u_max = float(u_max)
        self.omega = 2.0 * math.pi * self.frequency

    @classmethod
    def from_parameters(cls, params):
        """The lag of ``params`` (``valve_frequency``, ``valve_damping``, ``u_max``).

        Examples
        --------
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> from pneumatic_case.bench.servovalve import ValveDynamics
        >>> ValveDynamics.from_parameters(CylinderParameters()).frequency
        80.0
        """
        return cls(params.valve_frequency, params.valve_damping, params.u_max)

    @property
    def A(self):
        """State matrix (2x2)."""
        w, z = self.omega, self.damping
        return np.array([[0.0, 1.0], [-(w**2), -2.0 * z * w]])

    @property
    def B(self):
        """Input matrix (2x1)."""
        return np.array([[0.0], [self.omega**2]])

    @property
    def C(self):
        """Output matrix (1x2), before saturation."""
        return np.array([[1.0, 0.0]])

    def derivative(self, state, u):
        """Time derivative of the state for input ``u``.

        Parameters
        ----------
        state : array_like
            ``(z, z')``, shape ``(2,)`` or ``(2, n)``.
        u : float or array_like
            Input (V), broadcast against ``state[0]``.

        Returns
        -------
        numpy.ndarray
            Same shape as ``state``.

        Examples
        --------
        >>> from pneumatic_case.bench.servovalve import ValveDynamics
        >>> ValveDynamics(80.0, 0.7, 10.0).derivative([2.0, 0.0], 2.0).tolist()
        [0.0, 0.0]
        """
        state = np.asarray(state, dtype=float)
        z, rate = state[0], state[1]
        w = self.omega
        acceleration = w**2 * (np.asarray(u, dtype=float) - z) - 2.0 * self.damping * w * rate
        return np.stack([rate * np.ones_like(acceleration), acceleration])

    def output(self, state):
        """Saturated spool voltage ``clip(z, -u_max, u_max)``.

        Examples
        --------
        >>> from pneumatic_case.bench.servovalve import ValveDynamics
        >>> float(ValveDynamics(80.0, 0.7, 10.0).output([-3.0, 1.0]))
        -3.0
        """
        state = np.asarray(state, dtype=float)
        return np.clip(state[0], -self.u_max, self.u_max)

    def steady_state(self, u):
        """The equilibrium state for a constant input ``u``: ``(u, 0)``.

        Examples
        --------
        >>> from pneumatic_case.bench.servovalve import ValveDynamics
        >>> ValveDynamics(80.0, 0.7, 10.0).steady_state(4.0).tolist()
        [4.0, 0.0]
        """
        return np.array([float(u), 0.0])

    def discretise(self, Ts):
        """Exact zero-order-hold discretisation ``x[k+1] = Ad x[k] + Bd u[k]``.

        Parameters
        ----------
        Ts : float
            Sampling period (s).

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
            ``Ad`` (2x2) and ``Bd`` (2x1).

        Examples
        --------
        >>> from pneumatic_case.bench.servovalve import ValveDynamics
        >>> Ad, Bd = ValveDynamics(80.0, 0.7, 10.0).discretise(1.0)
        >>> Bd.ravel().round(6).tolist()
        [1.0, 0.0]
        """
        if not Ts > 0:
            raise ModelError(f"sampling period Ts must be > 0 (got {Ts!r})")
        augmented = np.zeros((3, 3))
        augmented[:2, :2] = self.A
        augmented[:2, 2:] = self.B
        exponential = scipy.linalg.expm(augmented * Ts)
        return exponential[:2, :2], exponential[:2, 2:]

    def __repr__(self):
        return f"ValveDynamics(frequency={self.frequency!r}, damping={self.damping!r}, u_max={self.u_max!r})"


@dataclass(frozen=True)
class FitStatistics:
    """Mismatch between the polynomial model and the static characteristic.

    Attributes
    ----------
    max_abs_error, rms_error : float
        Over the fitting grid (kg/s).
    max_flow : float
        Largest ``|q|`` of the characteristic on the grid (kg/s).
    n_points : int
        Grid size.
    """

    max_abs_error: float
    rms_error: float
    max_flow: float
    n_points: int

    @property
    def max_relative_error(self):
        """``max_abs_error / max_flow``."""
        return self.max_abs_error / self.max_flow

    @property
    def rms_relative_error(self):
        """``rms_error / max_flow``."""
        return self.rms_error / self.max_flow

    def __str__(self):
        return (
            f"valve polynomial fit over {self.n_points} points: max |error| "
            f"{self.max_abs_error * 1e3:.3f} g/s ({100 * self.max_relative_error:.2f} % of "
            f"{self.max_flow * 1e3:.2f} g/s), RMS {self.rms_error * 1e3:.3f} g/s "
            f"({100 * self.rms_relative_error:.2f} %)"
        )


@dataclass(frozen=True)
class PolynomialValveModel:
    """The controller's servovalve model (16): ``q = phi(P) + psi(P, sgn u) u``.

    Built by :func:`fit_polynomial_model`. ``phi`` is the zero-input (leak)
    flow, ``psi`` a positive gain with one polynomial for ``u >= 0``
    (``psi_positive``) and one for ``u < 0`` (``psi_negative``).

    Attributes
    ----------
    phi_polynomial, psi_positive, psi_negative : numpy.polynomial.Polynomial
        The polynomials of ``P`` (Pa), mapped from the fitting range.
    pressure_range : (float, float)
        Pressure range of the fit (Pa); ``psi > 0`` is guaranteed there.
    u_max : float
        Input saturation (V) used by :meth:`voltage`.
    statistics : FitStatistics
        Fit error against the characteristic.
    psi_minimum : float
        Smallest gain the inversion divides by (kg/(s V)), the fit's lower
        bound of ``psi`` on the pressure range (0: no guard).

    Notes
    -----
    **Safe commands.** Outside the fitted pressure range the polynomials
    are extrapolations: ``psi`` of the default fit changes sign above about
    7.3 bar and below about 0.8 bar, so a pressure-sensor spike would flip
    the sign of the command. :meth:`voltage` and :meth:`voltage_scalar`
    (what a controller calls) therefore evaluate ``phi`` and ``psi`` at the
    measured pressure clamped to :attr:`pressure_range`
    (:meth:`clamped_pressure`) and divide by ``max(psi, psi_minimum)``;
    inside the range neither guard changes anything (the fit bounds ``psi``
    below by ``psi_minimum`` there). The C export applies the same guards.
    """

    phi_polynomial: Polynomial
    psi_positive: Polynomial
    psi_negative: Polynomial
    pressure_range: tuple
    u_max: float
    statistics: FitStatistics
    psi_minimum: float = 0.0

    def clamped_pressure(self, P):
        """*P* clamped to the fitted :attr:`pressure_range` (Pa); floats stay floats.

        Examples
        --------
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> from pneumatic_case.bench.servovalve import fit_polynomial_model
        >>> model = fit_polynomial_model(CylinderParameters())
        >>> model.clamped_pressure(12e5), model.clamped_pressure(3e5)
        (700000.0, 300000.0)
        """
        low, high = self.pressure_range
        if isinstance(P, float):
            return low if P < low else (high if P > high else P)
        return np.clip(np.asarray(P, dtype=float), low, high)

    def phi(self, P):
        """Zero-input flow ``phi(P)`` (kg/s).

        Examples
        --------
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> from pneumatic_case.bench.servovalve import fit_polynomial_model
        >>> model = fit_polynomial_model(CylinderParameters())
        >>> bool(model.phi(1e5) > 0 > model.phi(7e5))
        True
        """
        return self.phi_polynomial(np.asarray(P, dtype=float))

    def psi(self, P, sign):
        """Gain ``psi(P, sign)`` (kg/(s V)); ``sign >= 0`` selects the ``u >= 0`` branch.

        Examples
        --------
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> from pneumatic_case.bench.servovalve import fit_polynomial_model
        >>> model = fit_polynomial_model(CylinderParameters())
        >>> bool(model.psi(4e5, 1) > 0 and model.psi(4e5, -1) > 0)
        True
        """
        P = np.asarray(P, dtype=float)
        sign = np.asarray(sign, dtype=float)
        return np.where(sign >= 0, self.psi_positive(P), self.psi_negative(P))

    def flow(self, u, P):
        """Model mass flow ``phi(P) + psi(P, sgn u) u`` (kg/s), no saturation of ``u``.

        Examples
        --------
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> from pneumatic_case.bench.servovalve import fit_polynomial_model
        >>> model = fit_polynomial_model(CylinderParameters())
        >>> bool(model.flow(0.0, 3e5) == model.phi(3e5))
        True
        """
        u = np.asarray(u, dtype=float)
        return self.phi(P) + self.psi(P, u) * u

    def voltage(self, q, P, *, clip=True, guard=True):
        """Input that delivers the flow ``q`` at pressure ``P``: the inverse of (16).

        ``u = (q - phi(P)) / psi(P, s)`` with ``s = sgn(q - phi(P))``.

        Parameters
        ----------
        q : float or array_like
            Desired net mass flow (kg/s).
        P : float or array_like
            Chamber pressure (Pa).
        clip : bool, optional
            Saturate the result to ``[-u_max, u_max]`` (default True).
        guard : bool, optional
            Evaluate the model at ``P`` clamped to the fitted range and divide
            by ``max(psi, psi_minimum)`` (default True: a command); False
            evaluates the bare polynomials (a model study outside the range).

        Returns
        -------
        numpy.ndarray
            Input voltage (V).

        Examples
        --------
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> from pneumatic_case.bench.servovalve import fit_polynomial_model
        >>> model = fit_polynomial_model(CylinderParameters())
        >>> u = model.voltage(model.flow([-4.0, 2.5], 3e5), 3e5)
        >>> u.round(12).tolist()
        [-4.0, 2.5]
        """
        if guard:
            P = self.clamped_pressure(np.asarray(P, dtype=float))
        excess = np.asarray(q, dtype=float) - self.phi(P)
        psi = self.psi(P, excess)
        u = excess / (np.maximum(psi, self.psi_minimum) if guard else psi)
        if clip:
            u = np.clip(u, -self.u_max, self.u_max)
        return u

    @functools.cached_property
    def _scalar_polynomials(self):
        def horner(poly):
            off, scl = (float(v) for v in poly.mapparms())
            coef = tuple(float(c) for c in reversed(poly.coef))
            return off, scl, coef

        return horner(self.phi_polynomial), horner(self.psi_positive), horner(self.psi_negative)

    def voltage_scalar(self, q, P):
        """:meth:`voltage` (clipped) for one float ``q`` and ``P``, without numpy.

        The controller calls it every sample, where numpy's per-call cost
        would dominate.

        Examples
        --------
        >>> from pneumatic_case.cylinder.parameters import CylinderParameters
        >>> from pneumatic_case.bench.servovalve import fit_polynomial_model
        >>> model = fit_polynomial_model(CylinderParameters())
        >>> abs(model.voltage_scalar(2e-3, 3e5) - float(model.voltage(2e-3, 3e5))) < 1e-12
        True
        """
        def value(parts, x):
            off, scl, coef = parts
            z = off + scl * x
            acc = 0.0
            for c in coef:
                acc = acc * z + c
            return acc

        phi, psi_pos, psi_neg = self._scalar_polynomials
        P = self.clamped_pressure(float(P))
        excess = q - value(phi, P)
        psi = value(psi_pos if excess >= 0 else psi_neg, P)
        u = excess / (psi if psi > self.psi_minimum else self.psi_minimum)
        return -self.u_max if u < -self.u_max else (self.u_max if u > self.u_max else u)

    @property
    def coefficients(self):
        """Coefficients in ascending powers of ``P`` in Pa.

        Returns
        -------
        dict of str to numpy.ndarray
            Keys ``'phi'``, ``'psi_positive'``, ``'psi_negative'``.
        """
        return {
            "phi": self.phi_polynomial.convert().coef,
            "psi_positive": self.psi_positive.convert().coef,
            "psi_negative": self.psi_negative.convert().coef,
        }


def _bernstein_matrix(x, degree):
    """Bernstein basis of ``degree`` on [0, 1] evaluated at ``x``, shape (len(x), degree + 1)."""
    x = np.asarray(x, dtype=float)[:, None]
    i = np.arange(degree + 1)[None, :]
    binomial = np.array([math.comb(degree, j) for j in range(degree + 1)])[None, :]
    return binomial * x**i * (1.0 - x) ** (degree - i)


def _bernstein_to_polynomial(coefficients, domain):
    """numpy Polynomial on ``domain`` equal to the Bernstein combination on [0, 1]."""
    degree = len(coefficients) - 1
    total = Polynomial([0.0], domain=domain, window=[0.0, 1.0])
    x = Polynomial([0.0, 1.0], domain=domain, window=[0.0, 1.0])
    for j, c in enumerate(coefficients):
        total = total + c * math.comb(degree, j) * x**j * (1 - x) ** (degree - j)
    return total


def fit_polynomial_model(
    params,
    degree_phi=3,
    degree_psi=3,
    pressures=None,
    voltages=None,
    *,
    psi_floor=1e-3,
    measured=None,
):
    """Fit the polynomial servovalve model (16) to the static characteristic.

    Two least-squares stages on a grid of (pressure, voltage):

    1. ``phi`` fits the zero-input flow ``q(0, P)`` (the null leak);
    2. ``psi_positive`` and ``psi_negative`` fit ``(q(u, P) - phi(P)) / u`` on
       ``u > 0`` and ``u < 0`` (regression of ``q - phi`` on ``psi(P) u``), with
       ``psi`` written in the Bernstein basis of the pressure range and its
       coefficients bounded below by ``psi_floor * q_ref / u_max``
       (``q_ref`` the largest grid flow): this guarantees ``psi > 0`` on the
       whole range, so the model can always be inverted.

    The characteristic is evaluated at ``T_S``. With openings proportional
    to ``|u|`` it is affine in ``u`` on each side at a given pressure; its
    dependence on ``P`` is not polynomial (the subsonic factor has a square
    root singularity as the pressure ratio tends to 1, i.e. the inflow gain
    near ``P_S`` and the outflow gain near ``P_E``), and that is where the
    residual of the fit comes from.

    Parameters
    ----------
    params : CylinderParameters
    degree_phi, degree_psi : int, optional
        Polynomial degrees.
    pressures : array_like, optional
        Pressure grid (Pa); default 61 points over ``[P_E, P_S]``.
    voltages : array_like, optional
        Voltage grid (V); default 81 points over ``[-u_max, u_max]``.
        ``u = 0`` is added if missing.
    psi_floor : float, optional
        Lower bound of ``psi`` relative to ``q_ref / u_max``.
    measured : (array_like, array_like, array_like), optional
        Fit these measurements instead of the law of *params*: pressures
        (n), voltages (m, 0 included) and flows (n x m), as
        :func:`bench_flow_measurements` returns them (then *pressures* and
        *voltages* must not be given).

    Returns
    -------
    PolynomialValveModel

    Raises
    ------
    ModelError
        If a degree is negative or a grid is too small for the degree.

    Notes
    -----
    With the default parameters and grid (cubic ``phi`` and ``psi``), the fit
    error is 2.0 g/s at most (16.8 % of the 12 g/s maximum flow) and
    0.15 g/s RMS (1.2 %). The maximum sits at the ends of the pressure range
    (``u = +u_max`` at ``P = P_S``, where the true inflow vanishes); keeping
    0.3 bar away from ``P_E`` and ``P_S`` it is about 4 %. Degree 5 brings the
    maximum down to 8.5 %.

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.bench.servovalve import fit_polynomial_model
    >>> model = fit_polynomial_model(CylinderParameters())
    >>> stats = model.statistics
    >>> round(stats.max_relative_error, 2), round(stats.rms_relative_error, 3)
    (0.17, 0.012)
    """
    for name, value in (("degree_phi", degree_phi), ("degree_psi", degree_psi)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ModelError(f"{name} must be a non-negative integer (got {value!r})")
    if measured is not None:
        if pressures is not None or voltages is not None:
            raise ModelError("fit_polynomial_model: give measured= or the grids pressures=, voltages=, not both")
        pressures, voltages, q_measured = (np.asarray(a, dtype=float) for a in measured)
        if q_measured.shape != (len(pressures), len(voltages)) or not np.any(voltages == 0.0):
            raise ModelError(f"fit_polynomial_model: measured flows must be {len(pressures)} x {len(voltages)} "
                             f"(pressures x voltages, u = 0 included; got {q_measured.shape})")
    if pressures is None:
        pressures = np.linspace(params.P_E, params.P_S, 61)
    if voltages is None:
        voltages = np.linspace(-params.u_max, params.u_max, 81)
    if measured is None:
        pressures = np.unique(np.asarray(pressures, dtype=float))
        voltages = np.unique(np.append(np.asarray(voltages, dtype=float), 0.0))
    if len(pressures) <= max(degree_phi, degree_psi):
        raise ModelError(
            f"pressure grid has {len(pressures)} points; more than "
            f"{max(degree_phi, degree_psi)} are needed for the requested degrees"
        )
    if not (np.any(voltages > 0) and np.any(voltages < 0)):
        raise ModelError("voltage grid must contain positive and negative voltages")
    domain = [float(pressures[0]), float(pressures[-1])]

    P_grid, u_grid = np.meshgrid(pressures, voltages, indexing="ij")
    q_grid = np.asarray(net_mass_flow(u_grid, P_grid, params)) if measured is None else q_measured
    q_ref = float(np.max(np.abs(q_grid)))

    # Stage 1: phi on the zero-input column.
    zero = voltages == 0.0
    q_zero = q_grid[:, zero][:, 0]
    phi = Polynomial.fit(pressures, q_zero, degree_phi, domain=domain)

    # Stage 2: psi on each side, Bernstein coefficients bounded below.
    x = (P_grid - domain[0]) / (domain[1] - domain[0])
    residual = q_grid - phi(P_grid)
    floor = psi_floor
    psis = []
    for side in (voltages > 0, voltages < 0):
        u_side = u_grid[:, side].ravel() / params.u_max
        basis = _bernstein_matrix(x[:, side].ravel(), degree_psi) * u_side[:, None]
        target = residual[:, side].ravel() / q_ref
        solution = lsq_linear(basis, target, bounds=(floor, np.inf), method="bvls")
        psis.append(_bernstein_to_polynomial(solution.x * q_ref / params.u_max, domain))
    psi_positive, psi_negative = psis

    model_grid = phi(P_grid) + np.where(u_grid >= 0, psi_positive(P_grid), psi_negative(P_grid)) * u_grid
    error = model_grid - q_grid
    statistics = FitStatistics(
        max_abs_error=float(np.max(np.abs(error))),
        rms_error=float(np.sqrt(np.mean(error**2))),
        max_flow=q_ref,
        n_points=int(error.size),
    )
    return PolynomialValveModel(
        phi_polynomial=phi,
        psi_positive=psi_positive,
        psi_negative=psi_negative,
        pressure_range=(domain[0], domain[1]),
        u_max=float(params.u_max),
        statistics=statistics,
        psi_minimum=float(psi_floor * q_ref / params.u_max),
    )
