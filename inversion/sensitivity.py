"""Sensitivity of an inverse model's inputs to its parameters, along trajectories.

An input of the inverse is ``u = U(w, z, p)``: the signals ``w`` (outputs,
known inputs and derivatives), the zero-dynamics states ``z`` and the
parameters ``p``.  With ``z`` from ``dz/dt = f(z, w, p)`` and ``z(t0) = z0``
held fixed, its sensitivity to a parameter is::

    du/dp = dU/dp + dU/dz S,      dS/dt = df/dz S + df/dp,   S(t0) = 0

(forward sensitivity equations, integrated with ``z``).  The explicit partial
derivatives are available symbolically (:func:`partial_derivatives`);
:func:`rank_parameters` says which parameter must be known best for the
feedforward to be right (relative sensitivity ``p du/dp / u`` along the run).

Examples
--------
>>> import numpy as np
>>> from bondgraph import BondGraph, Sf, C, R, ZeroJunction, OneJunction, De
>>> import inversion
>>> from inversion.trajectories import rest_to_rest
>>> bg = BondGraph("tanks", parameters={"A1": 1.0, "A2": 0.5, "R12": 2.0, "R2": 1.0})
>>> bg.add(Sf("Q"), ZeroJunction("J1"), C("tank1", parameter="A1"), OneJunction("pipe"),
...        R("R12", parameter="R12"), ZeroJunction("J2"), C("tank2", parameter="A2"),
...        R("outlet", parameter="R2"), De("h1"))
>>> for a, b in [("Q", "J1"), ("J1", "tank1"), ("J1", "pipe"), ("pipe", "R12"), ("pipe", "J2"),
...              ("J2", "tank2"), ("J2", "outlet"), ("J1", "h1")]:
...     _ = bg.connect(a, b)
>>> inv = inversion.invert(bg, ["Q"], ["h1"])
>>> partial_derivatives(inv, ["A1"])["Q"]["A1"]
Derivative(h1(t), t)
>>> ev = inv.evaluate({"h1": 1.0}, np.linspace(0.0, 5.0, 6), z0={"q_tank2": 0.0}, sensitivities=["R2"])
>>> bool(np.all(ev.sensitivities["Q"]["R2"][1:] < 0))   # tank 2 fills more: less flows into it
True
"""

import numpy as np
import sympy

from bondgraph.elements import t
from bondgraph.exceptions import EquationError, InversionError, ModelError
from bondgraph.numeric_checks import BoundedRhs, check_parameters_bound, finite_vector, missing_parameters_error

from .signal_values import bind_parameters, compile_numeric, plain_all, signal_symbols, signal_values
from .zero_dynamics import SparseJacobian

__all__ = ["partial_derivatives", "input_sensitivities", "rank_parameters", "describe_ranking"]


def _parameter_symbols(inverse, names):
    if isinstance(names, str):
        raise InversionError(f"sensitivities: expected a list of parameter names, got the string {names!r:.60}")
    names = list(names)
    unknown = [n for n in names if n not in inverse.graph.parameters]
    if unknown:
        raise InversionError(f"sensitivities: {', '.join(map(str, unknown))} is not a parameter of "
                             f"{inverse.graph.name!r} (parameters: {', '.join(inverse.graph.parameters)})")
    return [sympy.Symbol(n) for n in names]


def partial_derivatives(inverse, parameters):
    """The explicit partial derivatives ``dU/dp`` of every input (z and the signals held fixed).

    Parameters
    ----------
    inverse : InverseModel
    parameters : list of str

    Returns
    -------
    dict input -> dict parameter -> sympy.Expr
        In the inverse's own terms (outputs as functions of ``t``).
    """
    symbols = _parameter_symbols(inverse, parameters)
    return {u: {p.name: sympy.diff(expr, p) for p in symbols} for u, expr in inverse.inputs.items()}


def _lambdify(args, exprs):
    f = compile_numeric(args, exprs)

    def call(*values):
        with np.errstate(all="ignore"):
            return f(*values)

    return call


def input_sensitivities(inverse, trajectories, time, names, *, parameters=None, z0=None, rtol=1e-9,
                        atol=1e-12):
    """``d input / d parameter`` along *time*, through the zero dynamics (z0 held fixed).

    Parameters
    ----------
    inverse : InverseModel
    trajectories : mapping name -> number or trajectory
        Outputs (and known inputs), as for ``InverseModel.evaluate``.
    time : numpy.ndarray
    names : list of str
        The parameters.
    parameters : mapping, optional
        Parameter overrides (the point at which the derivatives are taken).
    z0 : mapping, optional
        Initial zero-dynamics states (default 0).

    Returns
    -------
    dict input -> dict parameter -> numpy.ndarray
    """
    psyms = _parameter_symbols(inverse, names)
    values = inverse.parameter_values(parameters)
    missing = [p.name for p in psyms if p not in values]
    if missing:
        raise missing_parameters_error("sensitivities", missing)
    others = {k: v for k, v in values.items() if k not in psyms}
    where = f"sensitivities of the inverse of {inverse.graph.name!r}"
    symbols = signal_symbols(inverse)
    keys = list(symbols)
    zsyms = list(inverse.zero_dynamics)
    at = [values[p] for p in psyms]

    def numeric(exprs):
        return bind_parameters(inverse, plain_all(inverse, exprs, symbols), others, where)

    inputs = numeric(inverse.inputs.values())
    rates = numeric(inverse.zero_dynamics.values())
    args = [t, zsyms, psyms] + [symbols[k] for k in keys]
    allowed = set(args[3:]) | set(zsyms) | set(psyms) | {t}
    check_parameters_bound(inputs + rates, inverse.graph, where, allowed=psyms)
    leftover = set().union(set(), *(e.free_symbols for e in inputs + rates)) - allowed
    if leftover:
        raise ModelError(f"{where}: no numeric value for {', '.join(sorted(map(str, leftover)))}")
    explicit = SparseJacobian(inputs, psyms, args)
    through_z = SparseJacobian(inputs, zsyms, args)
    grid = signal_values(inverse, trajectories, symbols, time)
    columns = [grid[symbols[k]] for k in keys]
    n, m = len(zsyms), len(psyms)
    z_path, S = [], None
    if n:
        z_path, S = _integrate(inverse, trajectories, time, symbols, keys, zsyms, psyms, rates, at, z0, rtol, atol)
        z_path = list(z_path)
    elif z0:
        raise InversionError(f"z0 given but the inverse model has no zero dynamics ({', '.join(z0)})")
    out = {}
    U_p = explicit(time, z_path, at, *columns, points=time.size)
    U_z = through_z(time, z_path, at, *columns, points=time.size)
    for i, u in enumerate(inverse.inputs):
        out[u] = {}
        for j, p in enumerate(psyms):
            value = U_p[i, j].copy()
            for k in range(n):
                value += U_z[i, k] * S[k, j]
            if not np.all(np.isfinite(value)):
                raise InversionError(f"{where}: d{u}/d{p} is not finite along the trajectory")
            out[u][p.name] = value
    return out


def _integrate(inverse, trajectories, time, symbols, keys, zsyms, psyms, rates, at, z0, rtol, atol):
    """z and S = dz/dp along *time*: the zero dynamics and their sensitivity equations together."""
    from scipy.integrate import solve_ivp

    n, m = len(zsyms), len(psyms)
    args = [t, zsyms, psyms] + [symbols[k] for k in keys]
    f = _lambdify(args, list(rates))
    f_z = SparseJacobian(rates, zsyms, args)
    f_p = SparseJacobian(rates, psyms, args)
    given = dict(z0 or {})
    unknown = set(given) - {z.name for z in zsyms}
    if unknown:
        raise InversionError(f"z0 names unknown zero-dynamics state(s) {', '.join(sorted(unknown))}")
    x0 = finite_vector([given.get(z.name, 0.0) for z in zsyms], "z0", n)

    def signals_at(tt):
        values = signal_values(inverse, trajectories, symbols, np.array([tt]))
        return [float(values[symbols[k]][0]) for k in keys]

    def rhs(tt, x):
        z, S = x[:n], x[n:].reshape(n, m)
        w = signals_at(tt)
        rate = np.array(f(tt, list(z), at, *w), dtype=float)
        A = f_z(tt, list(z), at, *w)[..., 0]
        B = f_p(tt, list(z), at, *w)[..., 0]
        return np.concatenate([rate, (A @ S + B).ravel()])

    start = np.concatenate([x0, np.zeros(n * m)])
    if time.size == 1:
        return x0.reshape(n, 1), np.zeros((n, m, 1))
    bounded = BoundedRhs(rhs, "zero dynamics and their sensitivity equations")
    try:
        sol = solve_ivp(bounded, (time[0], time[-1]), start, t_eval=time, rtol=rtol, atol=atol, method="LSODA")
    except EquationError as exc:
        raise InversionError(str(exc)) from None
    if not sol.success:
        raise InversionError(f"sensitivity integration failed: {sol.message}")
    return sol.y[:n], sol.y[n:].reshape(n, m, time.size)


def rank_parameters(evaluation, parameters):
    """Parameters ranked by relative sensitivity along the evaluated run, largest first.

    The relative sensitivity of input ``u`` to ``p`` is
    ``rms(p du/dp) / rms(u)`` over the samples: the fraction by which ``u``
    moves per fraction of error in ``p``.

    Parameters
    ----------
    evaluation : InverseEvaluation
        With sensitivities (``evaluate(..., sensitivities=[...])``).
    parameters : mapping name -> float
        The parameter values the sensitivities were taken at.

    Returns
    -------
    list of (input, parameter, float)

    Examples
    --------
    >>> from inversion.inverse import InverseEvaluation
    >>> ev = InverseEvaluation(np.array([0.0, 1.0]), {"u": np.array([2.0, 2.0])})
    >>> ev.sensitivities = {"u": {"a": np.array([1.0, 1.0]), "b": np.array([0.1, -0.1])}}
    >>> rank_parameters(ev, {"a": 1.0, "b": 2.0})
    [('u', 'a', 0.5), ('u', 'b', 0.1)]
    """
    ranking = []
    for u, by_parameter in (evaluation.sensitivities or {}).items():
        scale = float(np.sqrt(np.mean(np.square(evaluation[u]))))
        for p, values in by_parameter.items():
            relative = float(np.sqrt(np.mean(np.square(float(parameters[p]) * values))))
            ranking.append((u, p, relative / scale if scale > 0 else float("inf")))
    return sorted(ranking, key=lambda item: -item[2])


def describe_ranking(ranking, *, top=5):
    """The ranking of :func:`rank_parameters` as lines for people.

    Examples
    --------
    >>> print(describe_ranking([("u", "a", 0.5), ("u", "b", 0.1)]))
    parameters the feedforward depends on most (relative sensitivity along the run):
      u: a 0.5 (1 % error in a moves u by 0.5 %), b 0.1
    """
    lines = ["parameters the feedforward depends on most (relative sensitivity along the run):"]
    by_input = {}
    for u, p, value in ranking:
        by_input.setdefault(u, []).append((p, value))
    for u, items in by_input.items():
        items = items[:top]
        first, value = items[0]
        parts = [f"{first} {value:.3g} (1 % error in {first} moves {u} by {value:.3g} %)"]
        parts += [f"{p} {v:.3g}" for p, v in items[1:]]
        lines.append(f"  {u}: " + ", ".join(parts))
    return "\n".join(lines)
