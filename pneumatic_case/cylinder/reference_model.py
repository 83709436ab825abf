"""Hand-written reference equations of the electropneumatic cylinder.

These are typed in by hand from the reference note (equations (1)-(7),
(12)-(15) of Bideaux et al., 2003), without using the bond-graph toolkit, so
that tests can check what the toolkit derives against an independent source:

* numeric right-hand sides: the thermal plant (6 states) and the polytropic
  control model (4 states);
* sympy expressions: the stiffness (5), the pressures that realise a
  position and a stiffness (7), and the closed forms of the servo mass flows
  (14)-(15), the latter with the sign erratum of the paper's (15) corrected
  (:func:`printed_q_P_paper` keeps the printed sign for documentation).

Sympy symbols are plain ``sympy.Symbol(name)`` (no assumptions) named
``S_P, S_N, V_Pd, V_Nd, l, k, r, T_S, M, b, F_ext``, time is
``sympy.Symbol('t')`` and the outputs are ``sympy.Function('y')(t)`` and
``sympy.Function('K')(t)``. Dry friction is omitted from the symbolic forms.

Examples
--------
>>> import sympy
>>> from pneumatic_case.cylinder.reference_model import hand_pressures, hand_stiffness, reference_signals
>>> t, y, K = reference_signals()
>>> P_P, P_N = hand_pressures(y, K, t)
>>> sympy.simplify(hand_stiffness(y, P_P, P_N) - K)
0
"""

import numpy as np
import sympy

from bondgraph.exceptions import ModelError

__all__ = [
    "SYMBOL_NAMES",
    "THERMAL_INPUTS",
    "reference_symbols",
    "reference_signals",
    "thermal_plant_rhs",
    "thermal_initial_state",
    "thermal_chamber_states",
    "control_model_rhs",
    "hand_volumes",
    "hand_stiffness",
    "hand_force",
    "hand_pressures",
    "hand_mass_flows",
    "printed_q_P_paper",
]

#: Parameter symbol names used by the symbolic forms.
SYMBOL_NAMES = ("S_P", "S_N", "V_Pd", "V_Nd", "l", "k", "r", "T_S", "M", "b", "F_ext")

#: Order of the thermal plant inputs when given as an array.
THERMAL_INPUTS = ("q_in_P", "q_out_P", "q_in_N", "q_out_N", "F_f")


# -- numeric models ---------------------------------------------------------------


def _thermal_inputs(inputs):
    if isinstance(inputs, dict):
        missing = [name for name in THERMAL_INPUTS if name not in inputs]
        if missing:
            raise ModelError(f"thermal plant inputs miss {', '.join(missing)} (need {', '.join(THERMAL_INPUTS)})")
        return [np.asarray(inputs[name], dtype=float) for name in THERMAL_INPUTS]
    values = np.asarray(inputs, dtype=float)
    if values.shape[:1] != (len(THERMAL_INPUTS),):
        raise ModelError(
            f"thermal plant inputs must be a dict or an array of {len(THERMAL_INPUTS)} "
            f"({', '.join(THERMAL_INPUTS)}) (got shape {values.shape})"
        )
    return list(values)


def thermal_chamber_states(x, params):
    """Pressures and temperatures of the chambers from the thermal state.

    ``P_X = r U_X / (c_v V_X)`` and ``T_X = U_X / (c_v m_X)``.

    Parameters
    ----------
    x : array_like
        ``(y, v, m_P, U_P, m_N, U_N)``, shape ``(6,)`` or ``(6, n)``.
    params : CylinderParameters

    Returns
    -------
    (P_P, T_P, P_N, T_N)

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.cylinder.reference_model import thermal_chamber_states, thermal_initial_state
    >>> p = CylinderParameters()
    >>> x0 = thermal_initial_state(0.0, 3e5, 2e5, 293.15, p)
    >>> [round(float(z), 6) for z in thermal_chamber_states(x0, p)]
    [300000.0, 293.15, 200000.0, 293.15]
    """
    y, _, m_P, U_P, m_N, U_N = np.asarray(x, dtype=float)
    c_v = params.r / (params.gamma - 1.0)
    V_P = params.V_Pd + params.S_P * (params.l / 2 + y)
    V_N = params.V_Nd + params.S_N * (params.l / 2 - y)
    return params.r * U_P / (c_v * V_P), U_P / (c_v * m_P), params.r * U_N / (c_v * V_N), U_N / (c_v * m_N)


def thermal_plant_rhs(t, x, inputs, params):
    """Right-hand side of the thermal plant model, equations (1)-(4).

    State ``x = (y, v, m_P, U_P, m_N, U_N)``:

    * ``dy/dt = v``,
      ``M dv/dt = S_P P_P - S_N P_N - b v - F_f - F_ext``;
    * ``dm_X/dt = q_in,X - q_out,X``;
    * ``dU_X/dt = q_in,X c_p T_S - q_out,X c_p T_X - P_X dV_X/dt
      + K_th A_X(y) (T_cyl - T_X)``;

    with ``P_X = r U_X / (c_v V_X)``, ``T_X = U_X / (c_v m_X)``,
    ``dV_P/dt = S_P v`` and ``dV_N/dt = -S_N v``.

    Parameters
    ----------
    t : float
        Time (s), unused (the model is autonomous given its inputs).
    x : array_like
        State, shape ``(6,)`` or ``(6, n)``.
    inputs : dict or array_like
        ``q_in_P, q_out_P, q_in_N, q_out_N`` (kg/s, ``>= 0``) and ``F_f`` (N),
        as a dict or an array in :data:`THERMAL_INPUTS` order.
    params : CylinderParameters

    Returns
    -------
    numpy.ndarray
        ``dx/dt``, same shape as ``x``.

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.cylinder.reference_model import thermal_initial_state, thermal_plant_rhs
    >>> p = CylinderParameters()
    >>> x0 = thermal_initial_state(0.0, 3e5, 3e5, p.T_cyl, p)
    >>> dx = thermal_plant_rhs(0.0, x0, [0.0, 0.0, 0.0, 0.0, 0.0], p)
    >>> dx[2:].tolist()
    [0.0, 0.0, 0.0, 0.0]
    """
    y, v, m_P, U_P, m_N, U_N = np.asarray(x, dtype=float)
    q_in_P, q_out_P, q_in_N, q_out_N, F_f = _thermal_inputs(inputs)
    c_v = params.r / (params.gamma - 1.0)
    c_p = params.gamma * c_v
    # Chambers: geometry, then state of the gas.
    V_P = params.V_Pd + params.S_P * (params.l / 2 + y)
    V_N = params.V_Nd + params.S_N * (params.l / 2 - y)
    dV_P = params.S_P * v
    dV_N = -params.S_N * v
    P_P = params.r * U_P / (c_v * V_P)
    P_N = params.r * U_N / (c_v * V_N)
    T_P = U_P / (c_v * m_P)
    T_N = U_N / (c_v * m_N)
    # Heat exchange with the wall.
    Q_P = params.K_th * params.A_P(y) * (params.T_cyl - T_P)
    Q_N = params.K_th * params.A_N(y) * (params.T_cyl - T_N)
    # Balances.
    F_ext = params.P_atm * (params.S_P - params.S_N)
    dv = (params.S_P * P_P - params.S_N * P_N - params.b * v - F_f - F_ext) / params.M
    dm_P = q_in_P - q_out_P
    dm_N = q_in_N - q_out_N
    dU_P = q_in_P * c_p * params.T_S - q_out_P * c_p * T_P - P_P * dV_P + Q_P
    dU_N = q_in_N * c_p * params.T_S - q_out_N * c_p * T_N - P_N * dV_N + Q_N
    shape = np.broadcast(y, v, dv, dm_P, dU_P, dm_N, dU_N).shape
    return np.stack([np.broadcast_to(z, shape) for z in (v, dv, dm_P, dU_P, dm_N, dU_N)]).astype(float)


def thermal_initial_state(y0, P_P0, P_N0, T0, params):
    """Thermal state at rest with given position, pressures and gas temperature.

    ``m_X = P_X V_X / (r T0)`` and ``U_X = c_v m_X T0 = c_v P_X V_X / r``.

    Parameters
    ----------
    y0 : float
        Position (m).
    P_P0, P_N0 : float
        Chamber pressures (Pa).
    T0 : float
        Gas temperature in both chambers (K).
    params : CylinderParameters

    Returns
    -------
    numpy.ndarray
        ``(y0, 0, m_P, U_P, m_N, U_N)``.

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.cylinder.reference_model import thermal_initial_state
    >>> x0 = thermal_initial_state(0.0, 3e5, 3e5, 293.15, CylinderParameters())
    >>> round(float(x0[2]) * 1e3, 4)
    0.7704
    """
    if not T0 > 0:
        raise ModelError(f"initial gas temperature T0 must be > 0 (got {T0!r})")
    c_v = params.r / (params.gamma - 1.0)
    V_P = params.V_Pd + params.S_P * (params.l / 2 + y0)
    V_N = params.V_Nd + params.S_N * (params.l / 2 - y0)
    m_P = P_P0 * V_P / (params.r * T0)
    m_N = P_N0 * V_N / (params.r * T0)
    return np.array([y0, 0.0, m_P, c_v * m_P * T0, m_N, c_v * m_N * T0], dtype=float)


def control_model_rhs(t, x, q, params, *, F_f=0.0):
    """Right-hand side of the polytropic control model, (1) and (12)-(13).

    State ``x = (y, v, P_P, P_N)``, inputs the net mass flows
    ``q = (q_P, q_N)``:

    * ``dy/dt = v``, ``M dv/dt = S_P P_P - S_N P_N - b v - F_ext`` (dry
      friction omitted unless ``F_f`` is given);
    * ``dP_X/dt = k r T_S / V_X (q_X - P_X / (r T_S) dV_X/dt)``.

    Parameters
    ----------
    t : float
        Time (s), unused.
    x : array_like
        State, shape ``(4,)`` or ``(4, n)``.
    q : array_like
        ``(q_P, q_N)`` (kg/s), net flows into the chambers.
    params : CylinderParameters
    F_f : float or array_like, optional
        Friction force estimate (N), 0 by default.

    Returns
    -------
    numpy.ndarray
        ``dx/dt``.

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.cylinder.reference_model import control_model_rhs
    >>> p = CylinderParameters()
    >>> dx = control_model_rhs(0.0, [0.0, 0.0, 3e5, 3e5], [1e-3, 0.0], p)
    >>> round(float(dx[2]) / 1e5, 3)
    4.673
    """
    y, v, P_P, P_N = np.asarray(x, dtype=float)
    q_P, q_N = np.asarray(q, dtype=float)
    V_P = params.V_Pd + params.S_P * (params.l / 2 + y)
    V_N = params.V_Nd + params.S_N * (params.l / 2 - y)
    rT = params.r * params.T_S
    F_ext = params.P_atm * (params.S_P - params.S_N)
    dv = (params.S_P * P_P - params.S_N * P_N - params.b * v - F_f - F_ext) / params.M
    dP_P = params.k * rT / V_P * (q_P - P_P / rT * (params.S_P * v))
    dP_N = params.k * rT / V_N * (q_N - P_N / rT * (-params.S_N * v))
    shape = np.broadcast(y, v, dv, dP_P, dP_N).shape
    return np.stack([np.broadcast_to(z, shape) for z in (v, dv, dP_P, dP_N)]).astype(float)


# -- symbolic forms ------------------------------------------------------------------


def reference_symbols():
    """Plain sympy symbols of the parameters, by name.

    Returns
    -------
    dict of str to sympy.Symbol

    Examples
    --------
    >>> import sympy
    >>> from pneumatic_case.cylinder.reference_model import reference_symbols
    >>> reference_symbols()['T_S'] == sympy.Symbol('T_S')
    True
    """
    return {name: sympy.Symbol(name) for name in SYMBOL_NAMES}


def reference_signals():
    """The time symbol and the two outputs ``y(t)``, ``K(t)``.

    Returns
    -------
    (sympy.Symbol, sympy.Function, sympy.Function)
        ``t``, ``y(t)``, ``K(t)``.

    Examples
    --------
    >>> from pneumatic_case.cylinder.reference_model import reference_signals
    >>> reference_signals()
    (t, y(t), K(t))
    """
    t = sympy.Symbol("t")
    return t, sympy.Function("y")(t), sympy.Function("K")(t)


def _symbols(syms):
    if syms is None:
        return reference_symbols()
    missing = [name for name in SYMBOL_NAMES if name not in syms]
    if missing:
        raise ModelError(f"symbol table misses {', '.join(missing)}")
    return syms


def hand_volumes(y, syms=None):
    """Chamber volumes ``V_P = V_Pd + S_P (l/2 + y)``, ``V_N = V_Nd + S_N (l/2 - y)``.

    Parameters
    ----------
    y : sympy.Expr
        Position.
    syms : dict, optional
        Symbols by name (default :func:`reference_symbols`).

    Returns
    -------
    (sympy.Expr, sympy.Expr)

    Examples
    --------
    >>> import sympy
    >>> from pneumatic_case.cylinder.reference_model import hand_volumes
    >>> hand_volumes(sympy.Symbol('y'))[0]
    S_P*(l/2 + y) + V_Pd
    """
    s = _symbols(syms)
    V_P = s["V_Pd"] + s["S_P"] * (s["l"] / 2 + y)
    V_N = s["V_Nd"] + s["S_N"] * (s["l"] / 2 - y)
    return V_P, V_N


def hand_stiffness(y, P_P, P_N, syms=None):
    """Pneumatic stiffness (5): ``K = k (S_P**2 P_P / V_P + S_N**2 P_N / V_N)``.

    Parameters
    ----------
    y, P_P, P_N : sympy.Expr
        Position and chamber pressures.
    syms : dict, optional
        Symbols by name.

    Returns
    -------
    sympy.Expr

    Examples
    --------
    >>> import sympy
    >>> from pneumatic_case.cylinder.reference_model import hand_stiffness
    >>> y, P_P, P_N = sympy.symbols('y P_P P_N')
    >>> hand_stiffness(y, P_P, P_N).has(sympy.Symbol('k'))
    True
    """
    s = _symbols(syms)
    V_P, V_N = hand_volumes(y, s)
    return s["k"] * (s["S_P"] ** 2 * P_P / V_P + s["S_N"] ** 2 * P_N / V_N)


def hand_force(y, t, syms=None, dry_friction=None):
    """Force the pressures must provide: ``F = M y'' + b y' + F_ext`` (``+ F_f`` given *dry_friction*).

    *dry_friction*, optional, is a pair ``(F_f, dF_f/dt)`` of expressions of
    ``t`` typed by the caller (only ``F_f`` is used here).

    Examples
    --------
    >>> from pneumatic_case.cylinder.reference_model import hand_force, reference_signals
    >>> t, y, K = reference_signals()
    >>> hand_force(y, t)
    F_ext + M*Derivative(y(t), (t, 2)) + b*Derivative(y(t), t)
    """
    s = _symbols(syms)
    F = s["M"] * sympy.diff(y, t, 2) + s["b"] * sympy.diff(y, t) + s["F_ext"]
    return F if dry_friction is None else F + dry_friction[0]


def hand_pressures(y_func, K_func, t, syms=None, dry_friction=None):
    """Pressures that realise the position ``y`` and the stiffness ``K``, (7).

    With ``F = M y'' + b y' + F_ext`` and ``D = S_N V_P + S_P V_N``:
    ``P_P = V_P / (S_P D) ((K/k) V_N + S_N F)`` and
    ``P_N = V_N / (S_N D) ((K/k) V_P - S_P F)``.

    Parameters
    ----------
    y_func, K_func : sympy.Expr
        Desired position and stiffness as expressions of ``t``.
    t : sympy.Symbol
        Time.
    syms : dict, optional
        Symbols by name.
    dry_friction : (sympy.Expr, sympy.Expr), optional
        ``(F_f, dF_f/dt)`` along the trajectory, written by the caller:
        ``F_f`` joins ``F``.

    Returns
    -------
    (sympy.Expr, sympy.Expr)
        ``(P_P, P_N)``.

    Examples
    --------
    >>> import sympy
    >>> from pneumatic_case.cylinder.reference_model import hand_pressures, reference_signals, reference_symbols
    >>> t, y, K = reference_signals()
    >>> s = reference_symbols()
    >>> P_P, P_N = hand_pressures(y, K, t)
    >>> sympy.simplify(s['S_P'] * P_P - s['S_N'] * P_N - (s['M'] * y.diff(t, 2) + s['b'] * y.diff(t) + s['F_ext']))
    0
    """
    s = _symbols(syms)
    V_P, V_N = hand_volumes(y_func, s)
    F = hand_force(y_func, t, s, dry_friction)
    D = s["S_N"] * V_P + s["S_P"] * V_N
    ratio = K_func / s["k"]
    P_P = V_P / (s["S_P"] * D) * (ratio * V_N + s["S_N"] * F)
    P_N = V_N / (s["S_N"] * D) * (ratio * V_P - s["S_P"] * F)
    return P_P, P_N


def _flow_terms(y_func, K_func, t, s, dry_friction=None):
    V_P, V_N = hand_volumes(y_func, s)
    F = hand_force(y_func, t, s, dry_friction)
    D = s["S_N"] * V_P + s["S_P"] * V_N
    v = sympy.diff(y_func, t)
    a = sympy.diff(y_func, t, 2)
    j = sympy.diff(y_func, t, 3)
    dK = sympy.diff(K_func, t)
    k, S_P, S_N = s["k"], s["S_P"], s["S_N"]
    common = V_P * V_N * dK / k + (k + 1) * S_N * S_P * v * F
    load_rate = s["M"] * j + s["b"] * a  # d/dt of F without dry friction
    if dry_friction is not None:
        load_rate = load_rate + dry_friction[1]
    scale = k * s["r"] * s["T_S"] * D
    return V_P, V_N, k, S_P, S_N, v, common, load_rate, scale


def hand_mass_flows(y_func, K_func, t, syms=None, dry_friction=None):
    """Closed forms of the servo mass flows (14)-(15), erratum corrected.

    ``q_N = V_N / (k r T_S S_N D) [ (K/k) v (S_P V_N - (k+1) S_N V_P)
    + V_P V_N K'/k + (k+1) S_N S_P v F - S_P V_N (M j + b a) ]``

    ``q_P = V_P / (k r T_S S_P D) [ -(K/k) v (S_N V_P - (k+1) S_P V_N)
    + V_P V_N K'/k + (k+1) S_N S_P v F + S_N V_P (M j + b a) ]``

    with ``v, a, j`` the derivatives of ``y``. The last term of ``q_P`` has
    a plus sign: the paper prints a minus (see :func:`printed_q_P_paper`),
    but differentiating (7) gives the plus, as does the P/N symmetry.
    Dry friction is omitted unless *dry_friction* gives ``(F_f, dF_f/dt)``:
    ``F_f`` then joins ``F`` and ``dF_f/dt`` joins ``M j + b a``.

    Parameters
    ----------
    y_func, K_func : sympy.Expr
        Desired position and stiffness as expressions of ``t``.
    t : sympy.Symbol
        Time.
    syms : dict, optional
        Symbols by name.
    dry_friction : (sympy.Expr, sympy.Expr), optional
        The friction force and its time derivative along the trajectory,
        both written by the caller (this module differentiates nothing).

    Returns
    -------
    (sympy.Expr, sympy.Expr)
        ``(q_P, q_N)``, net mass flows into the chambers (kg/s).

    Examples
    --------
    At rest with a constant stiffness the servos deliver nothing:

    >>> import sympy
    >>> from pneumatic_case.cylinder.reference_model import hand_mass_flows
    >>> t = sympy.Symbol('t')
    >>> hand_mass_flows(sympy.Rational(1, 10), 2500 + 0 * t, t)
    (0, 0)
    """
    s = _symbols(syms)
    V_P, V_N, k, S_P, S_N, v, common, load_rate, scale = _flow_terms(y_func, K_func, t, s, dry_friction)
    ratio = K_func / k
    q_N = V_N / (scale * S_N) * (ratio * v * (S_P * V_N - (k + 1) * S_N * V_P) + common - S_P * V_N * load_rate)
    q_P = V_P / (scale * S_P) * (-ratio * v * (S_N * V_P - (k + 1) * S_P * V_N) + common + S_N * V_P * load_rate)
    return q_P, q_N


def printed_q_P_paper(y_func, K_func, t, syms=None):
    """``q_P`` as printed in the paper's (15), with the erroneous minus sign.

    Kept to document the erratum: it differs from the derivative of (7) by
    ``2 V_P S_N V_P (M j + b a) / (k r T_S S_P D)``.

    Parameters
    ----------
    y_func, K_func : sympy.Expr
        Desired position and stiffness as expressions of ``t``.
    t : sympy.Symbol
        Time.
    syms : dict, optional
        Symbols by name.

    Returns
    -------
    sympy.Expr

    Examples
    --------
    >>> import sympy
    >>> from pneumatic_case.cylinder.reference_model import hand_mass_flows, printed_q_P_paper, reference_signals
    >>> t, y, K = reference_signals()
    >>> sympy.simplify(printed_q_P_paper(y, K, t) - hand_mass_flows(y, K, t)[0]) == 0
    False
    """
    s = _symbols(syms)
    V_P, V_N, k, S_P, S_N, v, common, load_rate, scale = _flow_terms(y_func, K_func, t, s)
    ratio = K_func / k
    return V_P / (scale * S_P) * (-ratio * v * (S_N * V_P - (k + 1) * S_P * V_N) + common - S_N * V_P * load_rate)
