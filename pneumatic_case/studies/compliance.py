"""Compliance under an external force step: what the closed loop gives, and a compliance law.

The stiffness the controller imposes is the *pneumatic* stiffness (5) of the
chambers; the position loop around it decides how far the load gives way
under a force.  :func:`force_step_run` holds the load still at ``y = 0``
with a constant ``K_d``, applies an unknown external force step on the
plant, and measures the displacement; :func:`compliance_study` does it for
several ``K_d``.

:class:`ComplianceController` is the compliance law: an outer loop that
shapes the position reference from the force estimate,
``y_ref = y_d - F_hat / K_d``, so that the load gives way as a spring of
stiffness ``K_d`` would.  ``F_hat`` is the model's net force on the load,
``M a_hat`` (``a_hat`` the controller's acceleration from the measured
pressures), filtered by ``1 / (1 + s / omega)^3``, whose state gives the
reference's velocity, acceleration and jerk exactly (the law needs ``y_ref``
three times differentiable).  At rest the estimate also holds the dry
friction that the stuck load bears, so the displacement is ``(F + F_f) /
K_d``, not ``F / K_d``: stiction sets how closely the compliance can follow
``1 / K_d`` (up to ``F_static / K_d``).

Examples
--------
>>> run = force_step_run(2500.0, "improved", duration=0.3, step_time=0.1)
>>> sorted(run)[:3]
['K_d', 'compliance_law', 'compliance_m_per_N']
"""

import math

import numpy as np

from bondgraph.exceptions import ModelError
from inversion.trajectories import constant

from ..control.controller import FlatnessController
from ..cylinder.parameters import CylinderParameters
from ..bench.scenarios import Scenario

__all__ = ["ComplianceController", "force_step_run", "compliance_study", "compliance_lines", "rest_scenario"]


def rest_scenario(K_d, duration=3.0, y=0.0):
    """Hold still at *y* with the constant stiffness *K_d*.

    Examples
    --------
    >>> rest_scenario(2000.0).evaluate(np.array([0.0]))["K"].tolist()
    [2000.0]
    """
    return Scenario("rest", float(duration), constant(float(y)), constant(float(K_d)),
                    f"hold y = {y:g} m, K_d = {K_d:g} N/m")


class ComplianceController:
    """The compliance law around a controller: ``y_ref = y_d - F_hat / K_d`` (see the module).

    Parameters
    ----------
    controller : FlatnessController
    params : CylinderParameters, optional
        The model's mass.
    bandwidth : float, optional
        The force filter's pole (rad/s), default 10.

    Examples
    --------
    >>> ctrl = ComplianceController(FlatnessController(rest_scenario(2500.0), law="improved"))
    >>> ctrl.reset(0.0)
    >>> d = {"y": 0.0, "v": 0.0, "a": 0.0, "j": 0.0, "K": 2500.0, "dK": 0.0}
    >>> len(ctrl(d, 0.0, 3e5, 3.3e5))
    3
    """

    def __init__(self, controller, params=None, *, bandwidth=10.0):
        if not (math.isfinite(bandwidth) and bandwidth > 0):
            raise ModelError(f"ComplianceController bandwidth must be > 0 (got {bandwidth!r})")
        self.controller = controller
        self.params = getattr(controller, "params", None) or (params or CylinderParameters())
        self.gains = getattr(controller, "gains", None)
        self.law = getattr(controller, "law", None)
        self.omega = float(bandwidth)
        self.Ts = float(self.params.Ts)
        self.reset(0.0)

    def reset(self, y0):
        """Reset the inner controller and the force filter."""
        self.controller.reset(y0)
        self._state = [0.0, 0.0, 0.0]  # filtered force and its first two derivatives
        self._force = 0.0

    def __call__(self, d, y, P_P, P_N):
        w = self.omega
        f, df, ddf = self._state
        dddf = w**3 * (self._force - f) - 3 * w**2 * df - 3 * w * ddf
        K = d["K"]
        shaped = dict(d, y=d["y"] - f / K, v=d["v"] - df / K, a=d["a"] - ddf / K, j=d["j"] - dddf / K)
        u_P, u_N, info = self.controller(shaped, y, P_P, P_N)
        self._force = self.params.M * info["a_hat"]
        self._state = [f + self.Ts * df, df + self.Ts * ddf, ddf + self.Ts * dddf]
        return u_P, u_N, info


def force_step_run(K_d, law, *, compliance=False, force=20.0, step_time=1.0, duration=3.0, plant_params=None,
                   seed=0):
    """The load held at ``y = 0``; an unknown force step of *force* N (towards ``-y``) at *step_time*.

    Returns
    -------
    dict
        ``displacement_m`` (the mean of the last 0.3 s minus the mean of
        the 0.3 s before the step), ``peak_m`` (the largest displacement),
        ``compliance_m_per_N`` (displacement / force, towards ``-y``
        positive), ``expected_m_per_N`` (``1 / K_d``), ``K_d``, ``law``,
        ``compliance_law``.
    """
    from ..bench.simulation import simulate

    if not 0 < step_time < duration:
        raise ModelError(f"force_step_run: step_time must be inside (0, duration) (got {step_time!r})")
    scenario = rest_scenario(K_d, duration)
    inner = FlatnessController(scenario, law=law)
    ctrl = ComplianceController(inner) if compliance else inner
    run = simulate(scenario, controller=ctrl, plant_params=plant_params, seed=seed, start_on_desired=True,
                   external_force=lambda t: force if t >= step_time else 0.0)
    t, y = run.t, run["y"]
    window = min(0.3, step_time / 2, (duration - step_time) / 2)
    before = float(np.mean(y[(t < step_time) & (t >= step_time - window)]))
    after = float(np.mean(y[t >= duration - window]))
    moved = before - y[t >= step_time]
    return {"K_d": float(K_d), "law": law, "compliance_law": bool(compliance), "displacement_m": before - after,
            "peak_m": float(moved[np.argmax(np.abs(moved))]), "compliance_m_per_N": (before - after) / force,
            "expected_m_per_N": 1.0 / K_d}


def compliance_study(stiffnesses=(1500.0, 2500.0, 4000.0), *, laws=("paper", "improved"), **options):
    """:func:`force_step_run` for every ``K_d``, law, and the improved law with the compliance law.

    Returns
    -------
    list of dict
    """
    rows = [force_step_run(K, law, **options) for K in stiffnesses for law in laws]
    rows += [force_step_run(K, "improved", compliance=True, **options) for K in stiffnesses]
    return rows


def compliance_lines(rows):
    """The study as text (at most 100 columns)."""
    lines = [f"  {'K_d (N/m)':>9}  {'controller':34} {'displacement':>12} {'compliance':>12} {'1/K_d':>10}"]
    for r in rows:
        name = f"{r['law']} law" + (" + compliance law" if r["compliance_law"] else "")
        lines.append(f"  {r['K_d']:9g}  {name:34} {r['displacement_m'] * 1e3:9.3f} mm {r['compliance_m_per_N'] * 1e3:7.3f} mm/N"
                     f" {r['expected_m_per_N'] * 1e3:6.3f} mm/N")
    return lines

