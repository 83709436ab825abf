"""Numbers for the signals of time in an inverse model: outputs and known inputs.

An inverse model is written in functions of ``t``: each imposed output
``y(t)`` and, for a source that is not inverted (a *known input*, such as a
load or a supply), its signal ``d(t)``, both with their ``Derivative``\\ s.
The numeric uses of the inverse (operating points, stable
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

from bondgraph.exceptions import ModelError, TrajectoryError
from bondgraph.intermediates import contains, local_assignments, renamed_arguments, xreplace_all
from bondgraph.numeric_checks import substitute_parameters

__all__ = ["known_input_names", "signal_symbols", "plain", "plain_all", "bind_parameters", "compile_numeric", "signal_values", "constant_signal_values"]


def known_input_names(inverse):
    """The known inputs of the inverse (the sources' signals it does not determine).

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
    return list(inverse.known_inputs)


def signal_symbols(inverse):
    """A plain symbol for every signal of time and derivative the inverse uses.

    These are the inverse's own :meth:`~inversion.inverse.InverseModel.derivative_symbols`
    (outputs and known inputs), keyed ``(name, k)``.
    """
    return inverse.derivative_symbols()


def plain(inverse, expr, symbols):
    """*expr* with every signal of time replaced by its symbol (:meth:`InverseModel.to_plain`)."""
    return inverse.to_plain(expr, symbols)


def plain_all(inverse, exprs, symbols):
    """:func:`plain` of each of *exprs*, the intermediates they share replaced once (and still shared).

    Examples
    --------
    >>> from bondgraph import BondGraph, Se, I, R, OneJunction, Df
    >>> import inversion
    >>> bg = BondGraph("m"); bg.add(Se("F"), OneJunction("J"), I("m"), R("b"), Df("v"))
    >>> for a, b in [("F", "J"), ("J", "m"), ("J", "b"), ("J", "v")]: _ = bg.connect(a, b)
    >>> inv = inversion.invert(bg, ["F"], ["v"])
    >>> plain_all(inv, [inv.inputs["F"], inv.port_variables["F"]["flow"]], signal_symbols(inv))
    [_v*b + _v_d1*m, _v]
    """
    return inverse.to_plain_all(exprs, symbols)


#: What a division by a parameter of value 0 leaves in an expression.
_NOT_FINITE = (sympy.zoo, sympy.nan, sympy.oo, -sympy.oo)


def bind_parameters(inverse, exprs, values, where):
    """*exprs* with the numeric parameter *values* put in, in one pass (shared intermediates once).

    As :func:`bondgraph.numeric_checks.substitute_parameters` (which it
    calls to name the parameter at fault), but the expressions keep sharing
    their named intermediates, each substituted once, and an infinite result
    is seen inside their definitions too.

    Examples
    --------
    >>> from bondgraph import BondGraph
    >>> e, r = sympy.symbols("e r")
    >>> class Model: graph = BondGraph("m")
    >>> bind_parameters(Model(), [e / r, 2 * r], {r: 2.0}, "test")
    [0.5*e, 4.00000000000000]
    >>> bind_parameters(Model(), [e / r], {r: 0.0}, "test")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: test: parameter 'r' = 0 makes a result infinite (a law divides by it)
    """
    exprs = list(exprs)
    bound = xreplace_all(exprs, values)
    for before, after in zip(exprs, bound):
        if contains([after], *_NOT_FINITE):
            substitute_parameters([before], values, inverse.graph, where)  # names the parameter when it can
            raise ModelError(f"{where}: a result is infinite for these parameter values")
    return bound


def compile_numeric(args, exprs):
    """``sympy.lambdify(args, exprs, modules="numpy")``, computing named intermediates once each.

    The intermediates the expressions share become the generated function's
    local assignments (:func:`bondgraph.intermediates.local_assignments`),
    in causal order: never written flat.  sympy renames the arguments when
    any is a :class:`sympy.Dummy` (the inverse's signal symbols are), one
    expression at a time, which would give each expression its own copy of
    the intermediates, no longer the ones assigned; so the arguments are
    first renamed here, in one pass over all the expressions.

    Parameters
    ----------
    args : list of symbols or of lists of symbols
    exprs : list of sympy.Expr

    Examples
    --------
    >>> from bondgraph.intermediates import Intermediate
    >>> x, y = sympy.Dummy("x"), sympy.Symbol("y")
    >>> w = Intermediate(x**2 + y, "w")
    >>> compile_numeric([x, [y]], [w + 1, w * x])(2.0, [1.0])
    [6.0, 10.0]
    """
    # renamed always, to fixed names (:func:`bondgraph.intermediates.renamed_arguments`): the
    # rounding would otherwise depend on sympy's global dummy counter
    args, exprs = renamed_arguments(args, exprs)
    return sympy.lambdify(args, exprs, modules="numpy", cse=local_assignments(exprs))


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
