"""Checks of numeric arguments: time grids, initial states, bounded integration.

One home for the checks every simulation or evaluation makes of what it is
given, so that bad values get the project's errors naming the argument
(never a raw ``IndexError`` from numpy or a solver that never returns).

Examples
--------
>>> time_grid([0.0, 0.5, 1.0], "time").tolist()
[0.0, 0.5, 1.0]
>>> time_grid([0.0, float("nan")], "time")
Traceback (most recent call last):
...
bondgraph.exceptions.TrajectoryError: time: every value must be finite (got nan at index 1)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .exceptions import EquationError, ModelError, TrajectoryError

__all__ = ["time_grid", "time_span", "finite_vector", "BoundedRhs", "MAX_RHS_EVALUATIONS", "substitute_parameters",
           "missing_parameters_error", "check_parameters_bound"]

#: An integration is stopped after this many right-hand-side evaluations (a
#: huge time span or a stiff blow-up would otherwise run for ever).
MAX_RHS_EVALUATIONS = 500_000

#: With a time span given, an integration whose rates are evaluated this many
#: times in a row within STALL_WINDOW (a fraction of the span) of one time is
#: stuck at a singularity (a state reaching a value a law divides by: the
#: step size shrinks to nothing) and is stopped there, instead of burning the
#: whole MAX_RHS_EVALUATIONS bound without moving.
STALL_EVALUATIONS = 2_000
STALL_WINDOW = 1e-9


def _finite(values, what):
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = int(bad[0])
        raise TrajectoryError(f"{what}: every value must be finite (got {float(values.flat[i])!r} at index {i})")


def time_grid(values: Any, what: str = "time") -> np.ndarray:
    """A non-empty, finite, strictly increasing 1-d array of times."""
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise TrajectoryError(f"{what}: expected an array of times (got {type(values).__name__})") from None
    arr = arr.reshape(-1) if arr.ndim == 0 else arr
    if arr.ndim != 1:
        raise TrajectoryError(f"{what}: expected a 1-d array of times (got shape {arr.shape})")
    if arr.size == 0:
        raise TrajectoryError(f"{what}: the time grid is empty")
    _finite(arr, what)
    steps = np.diff(arr)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0])
        raise TrajectoryError(f"{what}: times must be strictly increasing (t[{i}] = {arr[i]:g}, "
                              f"t[{i + 1}] = {arr[i + 1]:g})")
    return arr


def time_span(span, what="t_span"):
    """``(t0, t1)`` with finite ``t0 < t1``."""
    try:
        t0, t1 = (float(v) for v in span)
    except (TypeError, ValueError):
        raise TrajectoryError(f"{what}: expected two times (t0, t1) (got {span!r:.100})") from None
    _finite(np.array([t0, t1]), what)
    if not t1 > t0:
        raise TrajectoryError(f"{what}: the end must be after the start (got {t0:g}, {t1:g})")
    return t0, t1


def finite_vector(values, what, size):
    """A finite float vector of *size* values."""
    try:
        arr = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ModelError(f"{what}: expected {size} numbers (got {values!r:.100})") from None
    if arr.size != size:
        raise ModelError(f"{what}: expected {size} values (got {arr.size})")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ModelError(f"{what}: value {int(bad[0])} is not finite ({float(arr[int(bad[0])])!r})")
    return arr


class BoundedRhs:
    """A right-hand side that refuses to be evaluated more than *limit* times.

    With *span* (the integration's ``(t0, t1)``) it also stops at a
    singularity, naming the time: rates that are not finite, or
    :data:`STALL_EVALUATIONS` evaluations in a row within
    :data:`STALL_WINDOW` of the span around one time (the solver's step
    shrinking to nothing as a rate grows without bound).  *names* name the
    states in these messages.

    Examples
    --------
    >>> f = BoundedRhs(lambda t, x: -x, "test", limit=2)
    >>> float(f(0.0, 1.0)), float(f(0.0, 2.0))
    (-1.0, -2.0)
    >>> f(0.0, 3.0)
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.EquationError: test: integration stopped after 2 evaluations of the rates (time span too long, or the solution blows up)
    >>> g = BoundedRhs(lambda t, x: 1 / x, "test", span=(0.0, 1.0), names=["z"])
    >>> g(0.25, np.array([0.0]))
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.EquationError: test: the rates are not finite at t = 0.25 (z = 0): a singularity of the model
    """

    def __init__(self, function, what, *, limit=None, span=None, names=None):
        self.function = function
        self.what = what
        self.limit = MAX_RHS_EVALUATIONS if limit is None else int(limit)
        self.count = 0
        self.span = span
        self.names = names
        self._anchor = None
        self._stalled = 0

    def __call__(self, t, x):
        self.count += 1
        if self.count > self.limit:
            raise EquationError(f"{self.what}: integration stopped after {self.limit} evaluations of the rates "
                                "(time span too long, or the solution blows up)")
        if self.span is None:
            return self.function(t, x)
        with np.errstate(all="ignore"):
            rates = self.function(t, x)
        self._check_singularity(t, x, np.asarray(rates, dtype=float))
        return rates

    def _states(self, x):
        values = np.atleast_1d(np.asarray(x, dtype=float))
        names = self.names or [f"x[{i}]" for i in range(values.size)]
        return ", ".join(f"{n} = {v:.6g}" for n, v in zip(names, values))

    def _check_singularity(self, t, x, rates):
        if not np.all(np.isfinite(rates)):
            raise EquationError(f"{self.what}: the rates are not finite at t = {t:.6g} ({self._states(x)}): "
                                "a singularity of the model")
        window = STALL_WINDOW * abs(self.span[1] - self.span[0])
        if self._anchor is None or abs(t - self._anchor) > window:
            self._anchor, self._stalled = t, 0
            return
        self._stalled += 1
        if self._stalled >= STALL_EVALUATIONS:
            raise EquationError(
                f"{self.what}: the integration stalls at t = {t:.6g} ({self._states(x)}; rates up to "
                f"{float(np.max(np.abs(rates))):.3g}): a singularity of the model, e.g. a state reaching a value "
                "a law divides by")


def substitute_parameters(exprs, values, bg, where):
    """``expr.xreplace(values)`` for each expression, refusing a division by a parameter's value.

    A parameter of value 0 in a law that divides by it (``R2 = 0`` in
    ``f = e/R2``) makes a result infinite; the error names the parameter and
    the elements whose laws use it, instead of an exception from deep inside
    sympy or the printer.

    Parameters
    ----------
    exprs : dict or list of sympy.Expr
    values : dict sympy.Symbol -> float
    bg : BondGraph
    where : str

    Examples
    --------
    >>> import sympy
    >>> from bondgraph import BondGraph
    >>> e, r = sympy.symbols("e r")
    >>> substitute_parameters([e / r], {r: 2.0}, BondGraph("m"), "test")
    [0.5*e]
    >>> substitute_parameters([e / r], {r: 0.0}, BondGraph("m"), "test")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: test: parameter 'r' = 0 makes a result infinite (a law divides by it)
    """
    import sympy

    from .intermediates import contains

    items = list(exprs.items()) if isinstance(exprs, dict) else list(enumerate(exprs))
    out = []
    bad_atoms = (sympy.zoo, sympy.nan, sympy.oo, -sympy.oo)
    for key, expr in items:
        value = expr.xreplace(values)
        # through named intermediates (``has`` stops at them): an infinite value or a parameter
        # inside a loop's or a chain's named value counts too
        if contains([value], *bad_atoms):
            zeros = sorted((p for p, v in values.items() if v == 0 and contains([expr], p)), key=str)
            if not zeros:
                raise ModelError(f"{where}: a result is infinite for these parameter values")
            p = zeros[0]
            users = [el.name for el in bg
                     if any(isinstance(x, sympy.Basic) and x.has(p) for x in el.expressions().values())]
            raise ModelError(f"{where}: parameter '{p}' = 0 makes a result infinite (a law divides by it)"
                             + (f": element(s) {', '.join(users)}" if users else ""))
        out.append((key, value))
    return dict(out) if isinstance(exprs, dict) else [v for _, v in out]


def missing_parameters_error(where, names, *, argument="parameters", alternative=None, error=ModelError):
    """The one error of every generator for parameters that have no value.

    A parameter declared without a default (``nan`` or no value in a model
    file, ``add_parameter("k")``) cannot be bound to a number: the message
    names the parameters and says how to give them.

    Parameters
    ----------
    where : str
        What is being generated, e.g. ``"to_control"``.
    names : iterable of str
        The parameters without a value.
    argument : str
        The keyword of the call that takes values (``parameters``,
        ``parameter_values``).
    alternative : str, optional
        Another way out the call offers (e.g. leaving them as arguments).
    error : type
        The exception type (one of :mod:`bondgraph.exceptions`).

    Returns
    -------
    Exception
        To be raised by the caller.

    Examples
    --------
    >>> print(missing_parameters_error("to_control", ["k"]))
    to_control: parameter k has no value: give it with parameters={'k': ...}, or a default in the model \
(add_parameter('k', VALUE), or a number under [parameters] in its file)
    """
    names = sorted({str(name) for name in names})
    several = len(names) > 1
    example = ", ".join(f"'{name}': ..." for name in names[:3]) + (", ..." if len(names) > 3 else "")
    text = (f"{where}: parameter{'s' if several else ''} {', '.join(names)} {'have' if several else 'has'} "
            f"no value: give {'them' if several else 'it'} with {argument}={{{example}}}, or a default in "
            f"the model (add_parameter('{names[0]}', VALUE), or a number under [parameters] in its file)")
    if alternative:
        text += f", or {alternative}"
    return error(text)


def check_parameters_bound(exprs, bg, where, *, allowed=(), **options):
    """Refuse *exprs* when they still hold a parameter of *bg* that has no value.

    Parameters
    ----------
    exprs : iterable of sympy.Expr
        Expressions after the parameter values were substituted.
    bg : BondGraph
    where : str
    allowed : iterable of sympy.Symbol
        Parameters left symbolic on purpose (e.g. those differentiated for).
    **options
        Passed to :func:`missing_parameters_error`.

    Raises
    ------
    ModelError (or ``options["error"]``)
        Naming every parameter left.

    Examples
    --------
    >>> import sympy
    >>> from bondgraph import BondGraph
    >>> bg = BondGraph("m", parameters={"k": None})
    >>> check_parameters_bound([sympy.Symbol("x") * 2], bg, "test")
    >>> check_parameters_bound([sympy.Symbol("k") * 2], bg, "test")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: test: parameter k has no value: give it with parameters={'k': ...}, ...
    """
    import sympy

    free = set()
    for expr in exprs:
        free |= getattr(expr, "free_symbols", set())
    missing = {s.name for s in free if isinstance(s, sympy.Symbol) and not isinstance(s, sympy.Dummy)}
    missing &= set(bg.parameters) - {str(s) for s in allowed}
    if missing:
        raise missing_parameters_error(where, missing, **options)
