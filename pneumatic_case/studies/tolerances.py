"""How precisely each parameter and sensor error must be known for the stiffness bounds: a tolerance table.

At rest the improved law (integral action) drives what it *estimates* to
the set-points: the measured position to ``y_d`` and the stiffness computed
from the measured pressures through its model (5) to ``K_d``.  The load is
in force balance, ``S_P P_P - S_N P_N = F_ext``.  Both conditions are linear
in the true pressures, so an error in the model (a dead volume) or in a
sensor (an offset, a gain, the position zero) gives the true pressures
exactly, and with them the true stiffness: its departure from ``K_d`` is
the steady stiffness error that error alone leaves (dry friction within its
static band, the noise and the transients are left out).

:func:`stiffness_bias` computes it with the toolkit's generated code of (5)
(:func:`~pneumatic_case.cylinder.models.stiffness_expression` compiled by
:func:`inversion.codegen.compile_scalar_function`); :func:`tolerance_table`
turns it into a sensitivity by a central finite difference and the
tolerance that spends the whole bound on that one error, at the scenarios'
holds (``y = -0.15`` and ``+0.15`` m, ``K_d`` 2000 and 2500 N/m, the worst).

Examples
--------
>>> round(stiffness_bias({"pressure_offset_P": 1e3}, -0.15, 2500.0), 2)
-8.13
"""

import functools

import numpy as np

from inversion.codegen import compile_scalar_function

from ..cylinder.models import stiffness_expression
from ..cylinder.parameters import CylinderParameters

__all__ = ["ERRORS", "stiffness_bias", "tolerance_table", "tolerance_lines"]

#: Error name -> (description, unit shown, scale to it, stated raw tolerance, residue after calibration).
#: The residues are the calibration's (pneumatic_case.bench.calibration): references 50 Pa and 200 Pa (gain
#: 0.04 %), the end stop read to 5 um, the dead volumes to 0.2 % (tests/pneumatic_case/test_calibration.py).
ERRORS = {
    "pressure_offset_P": ("pressure sensor P offset", "kPa", 1e-3, 5e3, 100.0),
    "pressure_offset_N": ("pressure sensor N offset", "kPa", 1e-3, 5e3, 100.0),
    "pressure_gain_P": ("pressure sensor P gain error", "%", 100.0, 5e-3, 4e-4),
    "pressure_gain_N": ("pressure sensor N gain error", "%", 100.0, 5e-3, 4e-4),
    "position_offset": ("position sensor zero", "mm", 1e3, 2e-3, 5e-6),
    "V_Pd": ("dead volume P (relative)", "%", 100.0, 0.25, 2e-3),
    "V_Nd": ("dead volume N (relative)", "%", 100.0, 0.25, 2e-3),
}

#: The holds of the scenarios: (y, K_d).
HOLDS = ((-0.15, 2000.0), (-0.15, 2500.0), (0.15, 2000.0), (0.15, 2500.0))


@functools.lru_cache(maxsize=1)
def _stiffness():
    import sympy

    expr = stiffness_expression()
    names = ("y", "P_P", "P_N", "k", "S_P", "S_N", "V_Pd", "V_Nd", "l")
    return compile_scalar_function([expr], [sympy.Symbol(n) for n in names], function_name="stiffness")


def _K(y, P_P, P_N, p, V_Pd=None, V_Nd=None):
    return _stiffness()(y, P_P, P_N, p.k, p.S_P, p.S_N, p.V_Pd if V_Pd is None else V_Pd,
                        p.V_Nd if V_Nd is None else V_Nd, p.l)[0]


def stiffness_bias(errors, y_d, K_d, params=None):
    """True stiffness minus ``K_d`` at rest when the controller's estimates sit on the set-points.

    Parameters
    ----------
    errors : mapping
        Keys of :data:`ERRORS` (Pa, relative, m, relative); the sensors read
        ``(1 + gain) P + offset`` and ``y + zero``; the model's dead volumes
        are ``(1 + error)`` times the true ones.
    y_d, K_d : float
    params : CylinderParameters, optional
        The true bench.

    Returns
    -------
    float
        N/m.
    """
    p = CylinderParameters() if params is None else params
    e = {name: float(errors.get(name, 0.0)) for name in ERRORS}
    y = y_d - e["position_offset"]
    V_Pd, V_Nd = p.V_Pd * (1 + e["V_Pd"]), p.V_Nd * (1 + e["V_Nd"])
    # the estimate is linear in the measured pressures: K_hat = a P_P_meas + b P_N_meas (+ 0)
    a = _K(y_d, 1.0, 0.0, p, V_Pd, V_Nd)
    b = _K(y_d, 0.0, 1.0, p, V_Pd, V_Nd)
    gP, gN = 1 + e["pressure_gain_P"], 1 + e["pressure_gain_N"]
    # a (gP P_P + oP) + b (gN P_N + oN) = K_d and S_P P_P - S_N P_N = F_ext
    A = np.array([[a * gP, b * gN], [p.S_P, -p.S_N]])
    rhs = np.array([K_d - a * e["pressure_offset_P"] - b * e["pressure_offset_N"], p.F_ext])
    P_P, P_N = np.linalg.solve(A, rhs)
    return float(_K(y, P_P, P_N, p) - K_d)


def tolerance_table(params=None, *, steady_bound=2.0, max_bound=45.0):
    """For each error: the sensitivity of the steady stiffness, and the tolerance each bound allows.

    Returns
    -------
    list of dict
        ``name, description, sensitivity`` (N/m per unit of the error, the
        worst hold), ``tolerance_steady`` and ``tolerance_max`` (the error
        that alone spends the 2 N/m or the 45 N/m bound), ``stated`` (the raw
        tolerance of the Monte Carlo), ``calibrated`` (the residue after the
        bench's calibration), ``bias_stated`` and ``bias_calibrated`` (N/m, worst hold).
    """
    rows = []
    for name, (description, unit, scale, stated, residue) in ERRORS.items():
        h = stated * 1e-3
        slopes = [abs(stiffness_bias({name: h}, y, K, params) - stiffness_bias({name: -h}, y, K, params)) / (2 * h)
                  for y, K in HOLDS]
        slope = max(slopes)
        rows.append({"name": name, "description": description, "unit": unit, "scale": scale,
                     "sensitivity": slope, "tolerance_steady": steady_bound / slope,
                     "tolerance_max": max_bound / slope, "stated": stated, "calibrated": residue,
                     "bias_stated": max(abs(stiffness_bias({name: s}, y, K, params)) for y, K in HOLDS
                                        for s in (stated, -stated)),
                     "bias_calibrated": max(abs(stiffness_bias({name: s}, y, K, params)) for y, K in HOLDS
                                            for s in (residue, -residue))})
    return rows


def tolerance_lines(rows=None):
    """The table as text, at most 100 columns.

    Examples
    --------
    >>> print(tolerance_lines()[0])
      error                          for 2 N/m   for 45 N/m   stated  -> N/m   calibrated -> N/m
    """
    rows = tolerance_table() if rows is None else rows
    lines = [f"  {'error':30} {'for 2 N/m':>10} {'for 45 N/m':>12} {'stated':>8} {'-> N/m':>7} "
             f"{'calibrated':>12} {'-> N/m':>5}"]
    for r in rows:
        s, u = r["scale"], r["unit"]
        lines.append(f"  {r['description']:30} {r['tolerance_steady'] * s:>6.3g} {u:<3} {r['tolerance_max'] * s:>8.3g} "
                     f"{u:<3} {r['stated'] * s:>5.3g} {u:<3}{r['bias_stated']:>6.1f} {r['calibrated'] * s:>7.3g} "
                     f"{u:<3}{r['bias_calibrated']:>6.2f}")
    return lines
