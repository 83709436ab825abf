"""Dry friction of the load: Stribeck curve, smooth and stick-slip versions.

The dry part of the friction force is

    F_f(v) = (F_c + (F_s - F_c) exp(-(v / v_s)**2)) sgn(v)

with the Coulomb level ``F_c = params.F_coulomb``, the static (breakaway)
level ``F_s = params.F_static`` and the Stribeck velocity
``v_s = params.v_stribeck``. The viscous part ``b v`` is **not** included
here: the mechanics (1) carry it as their own term, ``M dv/dt = S_P P_P -
S_N P_N - b v - F_f - F_ext``. Sign convention: ``F_f`` has the sign of the
motion it opposes and enters the mechanics with a minus sign.

Two forms are provided:

* :func:`stribeck_friction` replaces ``sgn(v)`` by ``tanh(v / v_eps)``: smooth,
  odd, and differentiable (:func:`stribeck_friction_derivative`), so it suits
  the control model and the inverse model (which needs ``dF_f/dt``);
* :func:`friction_with_stiction` is a Karnopp stick-slip model for the
  plant: within ``|v| < v_eps`` the friction balances the applied force up to
  ``F_s`` (the load sticks), outside it is the Stribeck curve. The plant
  (:class:`pneumatic_case.bench.plant.Plant`, ``friction_model="karnopp"``)
  integrates this law with the stick/slip switching done between steps: a
  load that sticks gets exactly zero velocity (no residual creep inside the
  band) and stays at rest while the applied force is within ``F_s``;
* :func:`lugre_friction` is the LuGre bristle model (the plant's
  ``friction_model="lugre"``), and :func:`stribeck_curve_scalar` the curve
  for one float, the plant's hot path.

Examples
--------
>>> from pneumatic_case.cylinder.parameters import CylinderParameters
>>> from pneumatic_case.bench.friction import stribeck_friction
>>> p = CylinderParameters()
>>> [round(float(f), 3) for f in stribeck_friction([-1.0, 0.0, 1.0], p)]
[-10.0, 0.0, 10.0]
"""

import math

import numpy as np

from bondgraph.exceptions import ModelError

__all__ = [
    "DEFAULT_V_EPS",
    "stribeck_curve",
    "stribeck_friction",
    "stribeck_friction_derivative",
    "friction_with_stiction",
    "stribeck_curve_scalar",
    "lugre_friction",
]

#: Default regularisation / stick velocity (m/s): 1 % of the default Stribeck velocity.
DEFAULT_V_EPS = 1e-4


def _check_v_eps(v_eps, allow_zero):
    if not (v_eps > 0 or (allow_zero and v_eps == 0)):
        expected = ">= 0" if allow_zero else "> 0"
        raise ModelError(f"v_eps must be {expected} (got {v_eps!r})")


def stribeck_curve(v, params):
    """Magnitude of the dry friction, ``F_c + (F_s - F_c) exp(-(v/v_s)**2)`` (N).

    Parameters
    ----------
    v : float or array_like
        Velocity (m/s).
    params : CylinderParameters

    Returns
    -------
    numpy.ndarray
        Even in ``v``; ``F_s`` at rest, ``F_c`` at high speed.

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.bench.friction import stribeck_curve
    >>> stribeck_curve([0.0, 1.0], CylinderParameters()).round(6).tolist()
    [15.0, 10.0]
    """
    v = np.asarray(v, dtype=float)
    F_c, F_s = params.F_coulomb, params.F_static
    if params.v_stribeck == 0:
        return np.where(v == 0, F_s, F_c) * np.ones_like(v)
    return F_c + (F_s - F_c) * np.exp(-((v / params.v_stribeck) ** 2))


def stribeck_friction(v, params, v_eps=DEFAULT_V_EPS):
    """Smooth Stribeck dry friction, ``stribeck_curve(v) tanh(v / v_eps)`` (N).

    Parameters
    ----------
    v : float or array_like
        Velocity (m/s).
    params : CylinderParameters
    v_eps : float, optional
        Regularisation velocity (m/s); ``0`` gives the discontinuous
        ``sgn(v)`` form (with ``F_f(0) = 0``).

    Returns
    -------
    numpy.ndarray
        Odd in ``v``. Viscous friction ``b v`` is not included.

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.bench.friction import stribeck_friction
    >>> p = CylinderParameters()
    >>> round(float(stribeck_friction(1e-3, p)), 2), round(float(stribeck_friction(-1e-3, p, v_eps=0)), 2)
    (14.95, -14.95)
    """
    _check_v_eps(v_eps, allow_zero=True)
    v = np.asarray(v, dtype=float)
    direction = np.sign(v) if v_eps == 0 else np.tanh(v / v_eps)
    return stribeck_curve(v, params) * direction


def stribeck_friction_derivative(v, params, v_eps=DEFAULT_V_EPS):
    """Derivative ``dF_f/dv`` of :func:`stribeck_friction` (N s/m).

    Along a trajectory ``dF_f/dt = dF_f/dv * a``, the term the inverse model
    (14)-(15) needs when friction is not omitted.

    Parameters
    ----------
    v : float or array_like
        Velocity (m/s).
    params : CylinderParameters
    v_eps : float, optional
        Regularisation velocity (m/s), ``> 0``.

    Returns
    -------
    numpy.ndarray

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.bench.friction import stribeck_friction_derivative
    >>> round(float(stribeck_friction_derivative(0.0, CylinderParameters())))
    150000
    """
    _check_v_eps(v_eps, allow_zero=False)
    v = np.asarray(v, dtype=float)
    F_c, F_s, v_s = params.F_coulomb, params.F_static, params.v_stribeck
    magnitude = stribeck_curve(v, params)
    if v_s > 0:
        magnitude_slope = -2.0 * v / v_s**2 * (F_s - F_c) * np.exp(-((v / v_s) ** 2))
    else:
        magnitude_slope = np.zeros_like(v)
    tanh = np.tanh(v / v_eps)
    return magnitude_slope * tanh + magnitude * (1.0 - tanh**2) / v_eps


def friction_with_stiction(v, applied_force, params, v_eps=DEFAULT_V_EPS):
    """Karnopp stick-slip friction for the plant (N).

    When the load is (nearly) at rest, ``|v| < v_eps``, the friction balances
    the applied force up to the static limit:
    ``F_f = clip(applied_force, -F_s, F_s)``, so the net force is zero while
    ``|applied_force| <= F_s`` and the load stays stuck; beyond that the load
    breaks away with ``F_f = F_s sgn(applied_force)``. When moving,
    ``F_f = stribeck_curve(v) sgn(v)``.

    Parameters
    ----------
    v : float or array_like
        Velocity (m/s).
    applied_force : float or array_like
        Sum of every other force on the load, in the direction of ``y``
        (``S_P P_P - S_N P_N - F_ext - b v``) (N).
    params : CylinderParameters
    v_eps : float, optional
        Half-width of the stick band (m/s), ``> 0``.

    Returns
    -------
    numpy.ndarray
        ``F_f``, to be subtracted in the mechanics (1).

    Notes
    -----
    The stick band makes the force discontinuous at ``|v| = v_eps``; with a
    variable-step integrator, step on sampling instants or use
    :func:`stribeck_friction` instead. Inside the band the acceleration is
    zero, not the velocity: a residual velocity below ``v_eps`` persists
    until the applied force breaks the load away (keep ``v_eps`` small).

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.bench.friction import friction_with_stiction
    >>> p = CylinderParameters()
    >>> friction_with_stiction(0.0, [5.0, -12.0, 40.0], p).tolist()
    [5.0, -12.0, 15.0]
    """
    _check_v_eps(v_eps, allow_zero=False)
    v = np.asarray(v, dtype=float)
    applied_force = np.asarray(applied_force, dtype=float)
    stuck = np.abs(v) < v_eps
    sticking = np.clip(applied_force, -params.F_static, params.F_static)
    sliding = stribeck_curve(v, params) * np.sign(v)
    return np.where(stuck, sticking, sliding)


def stribeck_curve_scalar(v, params):
    """:func:`stribeck_curve` for one float, without numpy (the plant's hot path).

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.bench.friction import stribeck_curve_scalar
    >>> stribeck_curve_scalar(0.0, CylinderParameters()), round(stribeck_curve_scalar(1.0, CylinderParameters()), 9)
    (15.0, 10.0)
    """
    F_c, F_s, v_s = params.F_coulomb, params.F_static, params.v_stribeck
    if v_s == 0:
        return F_s if v == 0 else F_c
    return F_c + (F_s - F_c) * math.exp(-((v / v_s) ** 2))


def lugre_friction(v, z, params, stiffness, damping):
    """LuGre friction force and bristle rate (N, m/s), for one float.

    ``dz/dt = v - stiffness |v| z / g(v)`` and ``F_f = stiffness z +
    damping dz/dt``, with ``g`` the Stribeck curve (:func:`stribeck_curve`):
    in steady sliding ``F_f = g(v) sgn(v)``, at rest the bristles deflect
    like a spring of *stiffness* (presliding) until the force reaches
    about ``F_s``. Viscous friction ``b v`` is not included.

    Parameters
    ----------
    v : float
        Velocity (m/s).
    z : float
        Bristle deflection (m).
    params : CylinderParameters
    stiffness, damping : float
        ``sigma_0`` (N/m) and ``sigma_1`` (N s/m).

    Returns
    -------
    (float, float)
        ``(F_f, dz/dt)``.

    References
    ----------
    C. Canudas de Wit, H. Olsson, K. J. Astrom, P. Lischinsky, "A new model
    for control of systems with friction", IEEE TAC 40(3), 1995.

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.bench.friction import lugre_friction
    >>> p = CylinderParameters()
    >>> F, dz = lugre_friction(0.5, 10.0 / 1e5, p, 1e5, 1300.0)  # steady sliding: z = g(v) / sigma_0
    >>> round(F, 6), abs(dz) < 1e-12
    (10.0, True)
    """
    g = stribeck_curve_scalar(v, params)
    dz = v - stiffness * abs(v) * z / g if g > 0 else v
    return stiffness * z + damping * dz, dz
