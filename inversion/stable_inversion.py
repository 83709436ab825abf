"""Stable inversion of non-minimum-phase models (Devasia, Chen and Paden, 1996).

When the zero dynamics ``dz/dt = f(z, w(t))`` have unstable modes, integrating
them forward from ``z0`` (the causal inverse) diverges.  The bounded solution
is non-causal: on a time grid whose ends see the outputs at rest, the stable
modes are taken from the initial equilibrium forward and the unstable ones
from the final equilibrium backward.  Here that is one boundary-value
problem (:func:`scipy.integrate.solve_bvp`, which is exact in one Newton step
for linear zero dynamics): at the start, ``z - z_a`` has no component along
the stable modes of the zero dynamics linearised at the initial equilibrium
``z_a`` (it lies on the unstable manifold, leaving ``z_a`` as ``t -> -inf``);
at the end, ``z - z_b`` has none along the unstable modes at the final
equilibrium ``z_b``.  The input then moves before the output does
(pre-actuation) and stays bounded.

Use it through ``InverseModel.evaluate(..., zero_dynamics="stable")``; the grid
should start a few time constants of the fastest-decaying unstable mode
before the outputs move and end a few time constants of the slowest stable
mode after they stop.

Examples
--------
>>> import numpy as np
>>> from bondgraph import BondGraph, Se, I, C, R, OneJunction, ZeroJunction, De, MTF
>>> import inversion
>>> from inversion.trajectories import rest_to_rest
>>> bg = BondGraph("boost", parameters={"Vs": 12.0, "L": 1e-3, "Cap": 1e-4, "Rl": 10.0})
>>> bg.add(Se("source", value="Vs", inputs=[]), OneJunction("J1"), I("coil", parameter="L"),
...        MTF("switch", parameter="1 - d", inputs=["d"]), ZeroJunction("J2"),
...        C("capacitor", parameter="Cap"), R("load", parameter="Rl"), De("v"))
>>> for a, b in [("source", "J1"), ("J1", "coil"), ("J1", "switch"), ("switch", "J2"),
...              ("J2", "capacitor"), ("J2", "load"), ("J2", "v")]:
...     _ = bg.connect(a, b)
>>> inv = inversion.invert(bg, ["d"], ["v"])
>>> time = np.linspace(-3e-3, 8e-3, 1101)
>>> ev = inv.evaluate({"v": rest_to_rest(0.0, 5e-3, 18.0, 24.0, smoothness=3)}, time, zero_dynamics="stable")
>>> before = time < 0.0                              # v is still 18 V there, and d already moves
>>> round(float(ev["d"][0]), 6), bool(ev["d"][before].max() > 1 - 12 / 18 + 1e-3)
(0.333333, True)
>>> round(float(ev["d"][-1]), 6), round(float(ev["p_coil"][-1] / 1e-3), 6)   # the final equilibrium
(0.5, 4.8)
"""

import warnings

import numpy as np
import scipy.linalg

from bondgraph.exceptions import BondGraphError, InversionError

from .signal_values import signal_values
from .zero_dynamics import MARGINAL_TOLERANCE, NumericZeroDynamics

__all__ = ["stable_zero_dynamics", "DivergenceWarning", "warn_if_diverging", "mode_split"]

#: Nodes allowed to the boundary-value solver's adaptive mesh.
MAX_NODES = 200_000
#: Nodes of its first mesh (evenly spaced; the solver refines it where the residuals ask).
INITIAL_NODES = 300


class DivergenceWarning(RuntimeWarning):
    """The causal zero dynamics of a non-minimum-phase inverse diverge."""


def _ends(trajectories, time):
    """The signal mapping frozen at the first and at the last time."""
    out = []
    for at in (time[0], time[-1]):
        out.append({name: (float(traj(at)) if callable(traj) else float(traj)) for name, traj in trajectories.items()})
    return out


def _equilibrium(inverse, values, parameters, near, where, compiled=None):
    from .operating_point import operating_points

    at = {k: v for k, v in values.items() if k in inverse.outputs or k in _known(inverse)}
    try:
        points = operating_points(inverse, at, parameters=parameters, compiled=compiled)
    except InversionError as exc:
        raise InversionError(f"stable inversion, {where}: {exc}") from None
    names = inverse.zero_dynamics_labels
    vectors = [np.array([p.states[n] for n in names]) for p in points]
    if near is None or len(vectors) == 1:
        return vectors[0]
    return min(vectors, key=lambda v: float(np.linalg.norm(v - near)))


def _known(inverse):
    from .signal_values import known_input_names

    return set(known_input_names(inverse))


def _signals_along(inverse, zd, trajectories, x):
    """``(name, k) -> array`` of every signal the zero dynamics use, at the times *x*."""
    values = signal_values(inverse, trajectories, zd.signals, x)
    return {key: values[sym] for key, sym in zd.signals.items()}


def mode_split(matrix, where):
    """Left bases of the stable and unstable invariant subspaces of *matrix*.

    Returns ``(left_stable, left_unstable)``, each of shape (n, k): a vector
    ``x`` lies in the unstable (stable) invariant subspace when
    ``left_stable.T @ x`` (``left_unstable.T @ x``) is zero.

    Raises
    ------
    InversionError
        An eigenvalue with a zero real part: no bounded stable inverse.

    Examples
    --------
    >>> ls, lu = mode_split(np.array([[-1.0, 0.0], [0.0, 2.0]]), "test")
    >>> ls.shape, lu.shape, abs(float(lu[1, 0]))
    ((2, 1), (2, 1), 1.0)
    """
    matrix = np.asarray(matrix, dtype=float)
    if not np.all(np.isfinite(matrix)):
        raise InversionError(f"stable inversion: the zero dynamics are not finite {where}")
    eigenvalues = np.linalg.eigvals(matrix)
    tol = MARGINAL_TOLERANCE * max(1.0, float(np.linalg.norm(matrix)))
    if np.any(np.abs(eigenvalues.real) <= tol):
        raise InversionError(
            f"stable inversion: the zero dynamics have an eigenvalue with zero real part {where} "
            "(an integrator): no bounded non-causal inverse splits it")
    _, left_s, n_s = scipy.linalg.schur(matrix.T, output="real", sort="lhp")
    _, left_u, n_u = scipy.linalg.schur(matrix.T, output="real", sort="rhp")
    return left_s[:, :n_s], left_u[:, :n_u]


def stable_zero_dynamics(inverse, trajectories, time, *, parameters=None, z0=None, tol=1e-8):
    """The bounded non-causal solution of the zero dynamics on the grid *time*.

    Parameters
    ----------
    inverse : InverseModel
    trajectories : mapping name -> number or trajectory
        The outputs (and known inputs), as for ``InverseModel.evaluate``.
    time : numpy.ndarray
        Increasing times; the outputs should be at rest at both ends.
    parameters : mapping, optional
    z0 : mapping, optional
        Picks the initial equilibrium nearest to it when there are several.
    tol : float
        Tolerance of :func:`scipy.integrate.solve_bvp`.

    Returns
    -------
    dict sympy.Symbol -> numpy.ndarray
        Each zero-dynamics state along *time*.

    Raises
    ------
    InversionError
        No equilibrium at an end, a marginal mode, a split that differs
        between the ends, or a solver failure.
    """
    from scipy.integrate import solve_bvp

    zd = NumericZeroDynamics(inverse, parameters)
    names = zd.names()
    if time.size < 2:
        raise InversionError("stable inversion needs a time grid of at least two points")
    first, last = _ends(trajectories, time)
    near = None
    if z0:
        near = np.array([float(z0.get(n, 0.0)) for n in names])
    z_a = _equilibrium(inverse, first, parameters, near, f"at t = {time[0]:g}", zd)
    z_b = _equilibrium(inverse, last, parameters, z_a, f"at t = {time[-1]:g}", zd)

    def signals_at(x):
        return _signals_along(inverse, zd, trajectories, np.atleast_1d(x))

    def jac_at(x, z):
        return zd.jacobian_at(z, {k: float(v[0]) for k, v in signals_at(x).items()}, x)

    left_s, _ = mode_split(jac_at(time[0], z_a), f"at the initial equilibrium (t = {time[0]:g})")
    _, left_u = mode_split(jac_at(time[-1], z_b), f"at the final equilibrium (t = {time[-1]:g})")
    if left_s.shape[1] + left_u.shape[1] != len(names):
        raise InversionError(
            f"stable inversion of {inverse.graph.name!r}: {left_s.shape[1]} stable modes at the start and "
            f"{left_u.shape[1]} unstable at the end for {len(names)} zero-dynamics states (the split changes "
            "along the move)")

    def fun(x, z):
        return zd.rates_along(x, z, signals_at(x))

    def fun_jac(x, z):
        return zd.jacobian_along(x, z, signals_at(x))

    def bc(za, zb):
        return np.concatenate([left_s.T @ (za - z_a), left_u.T @ (zb - z_b)])

    mesh = time if time.size <= INITIAL_NODES else np.linspace(time[0], time[-1], INITIAL_NODES)
    weights = (mesh - mesh[0]) / (mesh[-1] - mesh[0])
    guess = np.outer(z_a, 1.0 - weights) + np.outer(z_b, weights)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        solution = solve_bvp(fun, bc, mesh, guess, fun_jac=fun_jac, tol=tol, max_nodes=MAX_NODES)
    if solution.status != 0:
        raise InversionError(f"stable inversion of {inverse.graph.name!r}: the boundary-value solve failed "
                             f"({solution.message})")
    values = solution.sol(time)
    return {z: values[i] for i, z in enumerate(zd.states)}


def warn_if_diverging(inverse, trajectories, time, parameters, z0):
    """Warn (:class:`DivergenceWarning`) when the causal zero dynamics start on an unstable mode.

    The zero dynamics are linearised at the initial state ``z0`` (at the
    initial equilibrium when *z0* is not given or the rates are not finite
    there); an eigenvalue with a positive real part makes the causal
    integration diverge.  A diagnostic only: when the linearisation cannot
    be computed, nothing is said (the evaluation reports its own errors).
    """
    try:
        _warn_if_diverging(inverse, trajectories, time, parameters, z0)
    except (BondGraphError, ArithmeticError, NameError, TypeError, ValueError):
        return


def _warn_if_diverging(inverse, trajectories, time, parameters, z0):
    zd = NumericZeroDynamics(inverse, parameters)
    names = zd.names()
    first, _ = _ends(trajectories, time)
    signals = {key: float(values[0]) for key, values in _signals_along(inverse, zd, trajectories, time[:1]).items()}
    matrix = None
    if z0:
        matrix = zd.jacobian_at([float(z0.get(n, 0.0)) for n in names], signals, time[0])
    if matrix is None or not np.all(np.isfinite(matrix)):
        try:
            z_a = _equilibrium(inverse, first, parameters, None, "", zd)
        except InversionError:
            return
        matrix = zd.jacobian_at(z_a, signals, time[0])
    if not np.all(np.isfinite(matrix)):
        return
    eigenvalues = np.linalg.eigvals(matrix)
    tol = MARGINAL_TOLERANCE * max(1.0, float(np.linalg.norm(matrix)))
    unstable = eigenvalues[eigenvalues.real > tol]
    if unstable.size:
        worst = max(unstable, key=lambda v: v.real)
        warnings.warn(
            f"inverse of {inverse.graph.name!r}: the zero dynamics are non-minimum phase (eigenvalue "
            f"{worst.real:+.3g} 1/s): integrated causally they diverge; evaluate with zero_dynamics='stable' "
            "for the bounded non-causal inverse", DivergenceWarning, stacklevel=4)
