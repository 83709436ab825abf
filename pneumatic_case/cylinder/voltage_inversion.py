"""The case study inverted to the valve voltages in one step.

Each servovalve is a modulated resistor (MR) whose law is the fitted static
model (16), ``q = phi_X(P) + psi_X(P, sgn u) u_X`` written in the chamber
pressure (``control_model(servo="valve")``).  The toolkit's inverse then
gives ``u_P`` and ``u_N`` directly from ``y``, ``K`` and their derivatives;
the inverse exists where ``psi_X`` does not vanish.

(16) has one gain polynomial for ``u >= 0`` and one for ``u < 0``.  Both
branches are inverted (the symbolic inverse holds ``psi_X`` as a function)
and, sample by sample, the branch whose voltage has its own sign is kept:
since ``psi > 0``, exactly one of them is consistent, and that is the exact
inverse of the two-branch law.

:func:`compare_routes` checks the one-step inverse against the two-step
route (the inverse to the mass flows, then (16) solved for ``u``) on a
scenario's trajectories.

Examples
--------
>>> inv = voltage_inverse()
>>> inv.orders, sorted(inv.conditions)
({'y': 3, 'K': 1}, ['u_N', 'u_P'])
"""

import functools

import numpy as np
import sympy

import inversion

from ..studies.feasibility import feasibility
from .models import control_model, stiffness_expression
from .parameters import CylinderParameters
from ..bench.servovalve import fit_polynomial_model

__all__ = ["voltage_inverse", "voltage_report", "one_step_voltages", "compare_routes"]

#: the scenario's analytic derivatives, in the inverse's (output, order) keys
_COLUMNS = {("y", 0): "y", ("y", 1): "v", ("y", 2): "a", ("y", 3): "j", ("K", 0): "K", ("K", 1): "dK"}


@functools.lru_cache(maxsize=2)
def voltage_inverse():
    """The toolkit's inverse of the control model to the voltages, outputs (y, K).

    Returns
    -------
    inversion.InverseModel
        Inputs ``u_P``, ``u_N``; ``conditions`` holds ``psi_X(P_X)`` (the
        inverse exists where it is non-zero).
    """
    bg = control_model(servo="valve")
    inv = inversion.invert(bg, ["u_P", "u_N"], ["y", "pressure_N"])
    return inv.with_output("pressure_N", stiffness_expression(), "K")


def voltage_report():
    """Structural report of the control model with the voltages as inputs, outputs (y, K)."""
    return inversion.analyze(control_model(servo="valve"), inputs=["u_P", "u_N"], outputs=["y", "K"],
                             expression_outputs={"K": stiffness_expression()})


def _numeric(params):
    from .models import CONTROL_PARAMETERS

    return {sympy.Symbol(n): v for n, v in params.numeric(CONTROL_PARAMETERS + ("P_S",)).items()}


def _plain_voltages(params):
    """The voltages and the valve-pressure arguments as plain expressions of the outputs' derivatives."""
    inv = voltage_inverse()
    dsyms = inv.derivative_symbols()
    args = [dsyms[key] for key in _COLUMNS]
    values = _numeric(params)
    exprs = {}
    for name in ("u_P", "u_N"):
        exprs[name] = inv.to_plain(inv.inputs[name], dsyms).xreplace(values)
        # psi_X's argument is the chamber pressure the valve sees
        exprs[f"P_{name[-1]}"] = inv.to_plain(inv.conditions[name].args[0], dsyms).xreplace(values)
    return args, exprs


def one_step_voltages(scenario, params=None, valve_model=None, *, step=1e-3):
    """Voltages from the one-step inverse along a scenario.

    Returns
    -------
    t : numpy.ndarray
    voltages : dict
        ``u_P``, ``u_N`` (V, unclipped), ``P_P``, ``P_N`` (the chamber
        pressures the valves see) and ``psi_P``, ``psi_N``: the gain of the
        branch used at each sample (the invertibility coefficient).
    """
    p = params if params is not None else CylinderParameters()
    valve = valve_model if valve_model is not None else fit_polynomial_model(p)
    t = scenario.times(step)
    d = scenario.evaluate(t)
    columns = [np.broadcast_to(np.asarray(d[c], dtype=float), t.shape) for c in _COLUMNS.values()]
    args, exprs = _plain_voltages(p)
    keys = list(exprs)
    # one function for both branches of psi: the common parts are computed once
    branches = (("positive", 1.0), ("negative", -1.0))
    functions = {f"phi_{side}": valve.phi for side in "PN"}
    outputs = []
    for branch, sign in branches:
        rename = {}
        for side in "PN":
            name = f"psi_{side}_{branch}"
            functions[name] = lambda P, s=sign: valve.psi(P, s)
            rename[sympy.Function(f"psi_{side}")] = sympy.Function(name)
        for k in keys:
            outputs.append(exprs[k].replace(
                lambda x: isinstance(x, sympy.core.function.AppliedUndef) and type(x) in rename,
                lambda x: rename[type(x)](*x.args)))
    f = sympy.lambdify(args, outputs, modules=[functions, "numpy"], cse=True)
    with np.errstate(all="ignore"):
        values = f(*columns)
    out = {}
    for i, (branch, _) in enumerate(branches):
        chunk = values[i * len(keys):(i + 1) * len(keys)]
        out[branch] = {k: np.broadcast_to(np.asarray(v, dtype=float), t.shape) for k, v in zip(keys, chunk)}
    result = {}
    for side in ("P", "N"):
        pos, neg = out["positive"][f"u_{side}"], out["negative"][f"u_{side}"]
        use_pos = pos >= 0
        P = out["positive"][f"P_{side}"]
        result[f"u_{side}"] = np.where(use_pos, pos, neg)
        result[f"P_{side}"] = P
        result[f"psi_{side}"] = np.where(use_pos, valve.psi(P, 1.0), valve.psi(P, -1.0))
    return t, result


def compare_routes(scenario, params=None, *, step=1e-3):
    """One-step voltages against the two-step route (flows, then (16) solved for u).

    Returns
    -------
    dict
        ``max_abs_difference`` per voltage (V), the ``max_abs_voltage``, and
        ``min_psi`` / ``t_min_psi`` per side: where on the trajectory the
        invertibility coefficient comes closest to zero.
    """
    p = params if params is not None else CylinderParameters()
    valve = fit_polynomial_model(p)
    t, one = one_step_voltages(scenario, p, valve, step=step)
    two = feasibility(scenario, p, valve, step=step)
    report = {"scenario": scenario.name}
    for side in ("P", "N"):
        u1, u2 = one[f"u_{side}"], two[f"u_{side}"]
        report[f"max_abs_difference_u_{side}"] = float(np.max(np.abs(u1 - u2)))
        report[f"max_abs_u_{side}"] = float(np.max(np.abs(u2)))
        i = int(np.argmin(np.abs(one[f"psi_{side}"])))
        report[f"min_psi_{side}"] = float(one[f"psi_{side}"][i])
        report[f"t_min_psi_{side}"] = float(t[i])
    return report
