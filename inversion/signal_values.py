"""Numbers for the signals of time in an inverse model: outputs and known inputs.

An inverse model is written in functions of ``t``: each imposed output
``y(t)`` and, for a source that is not inverted (a *known input*, such as a
load or a supply), its signal ``d(t)``, both with their ``Derivative``\\ s.
(A known input may also still appear as the plain symbol ``d``; it is the
same signal.)  The numeric uses of the inverse (operating points, stable
inversion, sensitivities) replace each of them by a plain symbol and give it
a value from one mapping ``name -> number or trajectory``: a number is a
constant signal (zero derivatives), a trajectory is called
``traj(time, derivative=k)`` (see :mod:`inversion.trajectories`).

Examples
--------
>>> from bondgraph import BondGraph, Se, I, R, C, OneJunction, Df
>>> import inversion
>>> bg = BondGraph("msd", parameters={"m": 1.0, "b": 0.5, "k": 2.0})
>>> bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), R("damper", parameter="b"),
...        C("spring", parameter="k"), Df("v"))
>>> for a, b in [("F", "J"), ("J", "mass"), ("J", "damper"), ("J", "spring"), ("J", "v")]:
...     _ = bg.connect(a, b)
>>> inv = inversion.invert(bg, ["F"], ["v"])
>>> symbols = signal_symbols(inv)
>>> sorted(symbols)
[('v', 0), ('v', 1)]
>>> plain(inv, inv.inputs["F"], symbols)
_v*b + _v_d1*m + q_spring/k
"""

import numpy as np
import sympy
from sympy.core.function import AppliedUndef

from bondgraph.elements import t
from bondgraph.exceptions import TrajectoryError

__all__ = ["known_input_names", "all_expressions", "signal_symbols", "plain", "signal_values",
           "constant_signal_values"]


def known_input_names(inverse):
    """Signals of the model's sources that the inverse does not determine.

    Examples
    --------
    >>> from bondgraph import BondGraph, Sf, C, R, ZeroJunction, De
    >>> import inversion
    >>> bg = BondGraph("tank", parameters={"A": 1.0, "Ro": 2.0})
    >>> bg.add(Sf("Q"), Sf("Qd"), ZeroJunction("J"), C("tank", parameter="A"),
    ...        R("outlet", parameter="Ro"), De("h"))
    >>> for a, b in [("Q", "J"), ("Qd", "J"), ("J", "tank"), ("J", "outlet"), ("J", "h")]:
    ...     _ = bg.connect(a, b)
    >>> known_input_names(inversion.invert(bg, ["Q"], ["h"]))
    ['Qd']
    """
    declared = getattr(inverse, "known_inputs", None)
    if declared is not None:
        return list(declared)
    return [name for name in inverse.graph.input_names() if name not in inverse.inputs]


def all_expressions(inverse):
    """Every expression of the inverse: inputs, port variables, fixed states, zero dynamics."""
    exprs = list(inverse.expressions().values()) + list(inverse.zero_dynamics.values())
    return exprs + list(inverse.conditions.values())


def _order(derivative):
    return int(sum(c for v, c in derivative.variable_count if v == t))


def signal_symbols(inverse):
    """A plain symbol for every signal of time and derivative the inverse uses.

    The outputs' symbols are those of :meth:`InverseModel.derivative_symbols`
    (the same objects); a known input ``d`` gets ``(d, 0)`` always (its plain
    symbol stands for it) and ``(d, k)`` for each derivative used.

    Returns
    -------
    dict (str, int) -> sympy.Dummy
    """
    symbols = dict(inverse.derivative_symbols())
    known = set(known_input_names(inverse))
    found = {}
    for expr in all_expressions(inverse):
        for f in expr.atoms(AppliedUndef):
            if f.args == (t,):
                found.setdefault(type(f).__name__, 0)
        for d in expr.atoms(sympy.Derivative):
            if isinstance(d.expr, AppliedUndef) and d.expr.args == (t,):
                name = type(d.expr).__name__
                found[name] = max(found.get(name, 0), _order(d))
        for s in expr.free_symbols:
            if s.name in known:
                found.setdefault(s.name, 0)
    for name, top in found.items():
        for k in range(top + 1):
            if (name, k) not in symbols:
                symbols[(name, k)] = sympy.Dummy(name if k == 0 else f"{name}_d{k}")
    return symbols


def plain(inverse, expr, symbols):
    """*expr* with every signal of time (and known input's plain symbol) replaced by its symbol.

    Parameters
    ----------
    inverse : InverseModel
    expr : sympy.Expr
    symbols : dict
        From :func:`signal_symbols`.
    """
    rep = {}
    for (name, k), sym in symbols.items():
        f = sympy.Function(name)(t)
        rep[f.diff(t, k) if k else f] = sym
    derivatives = {d: rep[d] for d in expr.atoms(sympy.Derivative) if d in rep}
    out = expr.xreplace(derivatives)
    functions = {f: rep[f] for f in out.atoms(AppliedUndef) if f in rep}
    out = out.xreplace(functions)
    known = set(known_input_names(inverse))
    bare = {s: symbols[(s.name, 0)] for s in out.free_symbols
            if s.name in known and (s.name, 0) in symbols and not isinstance(s, sympy.Dummy)}
    return out.xreplace(bare)


def _check_names(inverse, values, symbols):
    names = {name for name, _ in symbols}
    missing = sorted(n for n in names if n not in values)
    if missing:
        outputs = [n for n in missing if n in inverse.outputs]
        kind = "output(s)" if len(outputs) == len(missing) else "signal(s)"
        raise TrajectoryError(f"inverse of {inverse.graph.name!r}: no value given for {kind} {', '.join(missing)}")


def signal_values(inverse, values, symbols, time):
    """The value of each signal symbol along *time*: ``symbol -> array``.

    Parameters
    ----------
    values : mapping name -> number or trajectory
    symbols : dict
        From :func:`signal_symbols`.
    time : numpy.ndarray
    """
    _check_names(inverse, values, symbols)
    time = np.asarray(time, dtype=float)
    out = {}
    for (name, k), sym in symbols.items():
        source = values[name]
        if callable(source):
            out[sym] = np.broadcast_to(np.asarray(source(time, derivative=k), dtype=float), time.shape)
        else:
            out[sym] = np.full(time.shape, float(source) if k == 0 else 0.0)
    return out


def constant_signal_values(inverse, values, symbols):
    """``symbol -> float`` for constant signals: each value, and 0 for every derivative."""
    _check_names(inverse, values, symbols)
    out = {}
    for (name, k), sym in symbols.items():
        out[sym] = float(values[name]) if k == 0 else 0.0
    return out
