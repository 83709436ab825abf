"""Export of a flat inverse model as a python-control flat system.

A flat inverse (no zero dynamics) fixes every forward state and input by
the outputs and their derivatives: that is the *reverse* map of
``control.flatsys.FlatSystem`` (flat flag to state and input), read off the
inverse model.  The *forward* map (state and input to flat flag) is built
independently, by Lie derivatives of each output along the forward state
equations: ``z^(k) = L_f^k h`` up to the order the inverse needs.  With
both, ``control.flatsys.point_to_point`` plans trajectories on the model.

python-control is an optional dependency (``pip install
"bondgraph-inversion[control]"``).

Examples
--------
>>> import numpy as np
>>> from bondgraph import BondGraph, Se, I, R, OneJunction, Dq
>>> import inversion
>>> bg = BondGraph("cart", parameters={"m": 2.0, "b": 0.5})
>>> bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), R("damper", parameter="b"), Dq("x"))
>>> for a, b in [("F", "J"), ("J", "mass"), ("J", "damper"), ("J", "x")]: _ = bg.connect(a, b)
>>> fs = to_flatsys(inversion.invert(bg, inputs=["F"], outputs=["x"]))
>>> fs.state_labels, fs.input_labels
(['p_mass', 'x'], ['F'])
>>> [z.tolist() for z in fs.forward([4.0, 1.0], [1.0])]   # x, v = p/m, dv/dt = (F - b v)/m
[[1.0, 2.0, 0.0]]
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
import sympy

from bondgraph.control_export import (
    bound_parameters,
    explicit_equations,
    import_control,
    selected_outputs,
    to_control,
    vector_function,
)
from bondgraph.arguments import name_mapping
from bondgraph.elements import t
from bondgraph.exceptions import InversionError

from bondgraph.intermediates import atoms_within, contains, partial_derivative, xreplace_all

from .flatness import is_identically_zero, lie_derivative
from .inverse import InverseModel, derivative_order

if TYPE_CHECKING:
    import control.flatsys  # optional: imported at run time only when called

__all__ = ["to_flatsys"]


def _flag_symbols(inverse, exprs):
    """Symbols for each output's flat flag, long enough for *exprs*.

    Returns ``{output: [z_0, z_1, ...]}`` and the substitution taking
    ``y(t)`` and its derivatives to them.  Fresh ``Dummy`` symbols: nothing
    is keyed on a name.
    """
    flags, substitution = {}, {}
    for name in inverse.outputs:
        func = inverse.output_functions[name]
        order = max([derivative_order(e, func) for e in exprs] + [0])
        flags[name] = [sympy.Dummy(f"{name}_{k}") for k in range(order + 1)]
        for k in range(1, order + 1):
            substitution[func.diff(t, k)] = flags[name][k]
    return flags, substitution


def _in_flag(exprs, inverse, flags, substitution):
    """*exprs* with the outputs and their derivatives replaced by flag symbols, in one pass (the
    results share the named intermediates they share, each substituted once).  One rule: xreplace
    matches from the top, so ``y'(t)`` is replaced before the ``y(t)`` inside it."""
    rule = {**substitution, **{inverse.output_functions[n]: flags[n][0] for n in inverse.outputs}}
    return xreplace_all(list(exprs), rule)


def _state_values(inverse, eqs):
    """Each forward state as an expression of the outputs (a flat inverse fixes them all)."""
    values, missing = [], []
    for state in eqs.states:
        if state.name in inverse.states:
            values.append(inverse.states[state.name])
        elif state in inverse.variables:  # an integrated detector's own state
            values.append(inverse.variables[state])
        else:
            missing.append(state.name)
    if missing:
        raise InversionError(
            f"to_flatsys: the inverse of {inverse.graph.name!r} does not fix the forward state(s) "
            f"{', '.join(missing)}"
        )
    return values


def _forward_flag(eqs, inverse, outputs, lengths, where, inputs):
    """``[h, L_f h, ..., L_f^r h]`` per output; only the last may depend on the *inputs*."""
    flag = {}
    for name in inverse.outputs:
        current = outputs[name]
        seq = [current]
        for _ in range(1, lengths[name]):
            for u in inputs:
                # through named intermediates, never written flat (sympy's has stops at them)
                if contains([current], u) and not is_identically_zero(partial_derivative(current, u)):
                    raise InversionError(
                        f"{where}: derivative {len(seq) - 1} of output '{name}' already depends on "
                        f"input '{u}' but the inverse needs {lengths[name] - 1} derivatives: the flat "
                        "flag would need input derivatives"
                    )
            current = lie_derivative(current, eqs.states, eqs.rhs)
            seq.append(current)
        flag[name] = seq
    return flag


def _split_known_inputs(inverse, eqs, parameters, where):
    """The constant values of the known inputs in *parameters*, and the model's own parameters.

    Returns ``(values, model_parameters)``: ``values`` maps each known-input
    symbol the forward model takes to its constant; an error names a known
    input without a value.
    """
    given = dict(parameters or {})
    known = [u for u in eqs.inputs if u.name not in inverse.inputs]
    values, missing = {}, []
    for u in known:
        if u.name not in given:
            missing.append(u.name)
            continue
        value = given.pop(u.name)
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise InversionError(f"{where}: known input '{u.name}' must be given a constant number "
                                 f"(got {str(value)[:80]!r})") from None
        if not np.isfinite(number):
            raise InversionError(f"{where}: known input '{u.name}' must be finite (got {value!r})")
        values[u] = number
    if missing:
        raise InversionError(
            f"{where}: the model {inverse.graph.name!r} takes the known input(s) "
            f"{', '.join(missing)}, not inverted: give each a constant value in parameters "
            f"(e.g. parameters={{{missing[0]!r}: 0.0}}); a flat system of python-control cannot take "
            "a time-varying known input")
    return values, given


def _held_constant(expr, inverse, values):
    """*expr* with each known input ``d(t)`` the symbol ``d`` and its derivatives 0."""
    functions = {inverse.known_inputs[u.name]: u for u in values if u.name in inverse.known_inputs}
    derivs = {d: sympy.S.Zero for d in atoms_within([expr], sympy.Derivative) if d.expr in functions}
    return expr.xreplace({**derivs, **functions})  # one rule: a derivative is matched before its function


def to_flatsys(inverse: InverseModel, *, parameters: Mapping[str, float] | None = None,
               output_expressions: Mapping[str, str | sympy.Expr] | None = None,
               ) -> control.flatsys.FlatSystem:
    """A flat inverse model as a ``control.flatsys.FlatSystem``.

    Parameters
    ----------
    inverse : InverseModel
        A flat inverse (``inverse.is_flat``) that determines every input
        signal of the forward model.
    parameters : mapping name -> number, optional
        Overrides of the model's parameter values, and the constant value
        of every known input (:attr:`InverseModel.known_inputs`: a source
        or signal of the model that is not inverted, such as a load or a
        supply pressure).  A known input is held at its value: the flat
        system's inputs are the inverted ones only, its derivatives are 0
        in the flat maps, and its value is one of the system's ``params``
        (python-control may override them per call, known inputs
        included).
    output_expressions : mapping output name -> expression, optional
        The forward-model expression (text or sympy, of the states, inputs,
        parameters and detector signals) of each inverse output that is not
        a detector, such as one set by :meth:`InverseModel.with_output`.

    Returns
    -------
    control.flatsys.FlatSystem
        Its flat outputs are the inverse's outputs, in order; the flag of
        output ``y`` is ``[y, y', ..., y^(r)]`` with ``r`` the highest
        derivative the inverse needs; the update and output functions are
        those of :func:`bondgraph.to_control` (the forward model).

    Raises
    ------
    InversionError
        The inverse has zero dynamics (the states are named), leaves a
        forward state undetermined, a known input has no constant value
        in *parameters* (a time-varying known input would make the flat
        system time-varying, which ``control.flatsys`` does not represent),
        or its flag would need input derivatives.
    EquationError, ModelError
        As :func:`bondgraph.to_control`.

    Examples
    --------
    >>> from bondgraph import BondGraph, Sf, C, R, ZeroJunction, De
    >>> import inversion
    >>> bg = BondGraph("tank", parameters={"A": 2.0, "a": 0.5})
    >>> bg.add(Sf("Q"), ZeroJunction("J"), C("tank", parameter="A"),
    ...        R("out", law="f = a*sqrt(e)"), De("h"))
    >>> for x, y in [("Q", "J"), ("J", "tank"), ("J", "out"), ("J", "h")]: _ = bg.connect(x, y)
    >>> fs = to_flatsys(inversion.invert(bg, inputs=["Q"], outputs=["h"]))
    >>> x, u = fs.reverse([[4.0, 0.0]])           # at rest at h = 4: Q = a sqrt(h)
    >>> x.tolist(), u.tolist()
    ([8.0], [1.0])
    """
    import_control()  # a clear error when python-control is missing
    import control.flatsys

    where = "to_flatsys"
    if not isinstance(inverse, InverseModel):
        raise InversionError(f"{where}: expected an InverseModel (got {type(inverse).__name__})")
    inverse.check_fresh()  # a model changed since would give the old system
    parameters = name_mapping(parameters, "parameters", where)
    output_expressions = name_mapping(output_expressions, "output_expressions", where)
    name = inverse.graph.name
    if not inverse.is_flat:
        zd = ", ".join(map(str, inverse.zero_dynamics))
        raise InversionError(
            f"{where}: the inverse of {name!r} for outputs {', '.join(inverse.outputs)} is not flat: "
            f"it has zero dynamics in {zd} (the outputs do not fix these states)"
        )
    eqs = explicit_equations(inverse.graph, where)
    undetermined = [u.name for u in eqs.inputs if u.name not in inverse.inputs and u.name not in inverse.known_inputs]
    if undetermined:
        raise InversionError(
            f"{where}: the inverse of {name!r} does not determine the input(s) {', '.join(undetermined)}"
        )
    held, parameters = _split_known_inputs(inverse, eqs, parameters, where)
    inverted = [u for u in eqs.inputs if u not in held]
    given = dict(output_expressions or {})
    unknown = sorted(set(given) - set(inverse.outputs))
    if unknown:
        raise InversionError(f"{where}: output_expressions names {', '.join(unknown)}, not outputs of "
                             f"the inverse ({', '.join(inverse.outputs)})")
    missing = [o for o in inverse.outputs if o not in eqs.outputs and o not in given]
    if missing:
        raise InversionError(
            f"{where}: output(s) {', '.join(missing)} are not detectors of {name!r}: give their "
            "expressions of the forward states in output_expressions"
        )
    outputs = selected_outputs(eqs, {o: given.get(o, sympy.Symbol(o)) for o in inverse.outputs}, where)
    base = to_control(eqs, parameters=parameters, outputs=outputs)

    state_exprs = [_held_constant(e, inverse, held) for e in _state_values(inverse, eqs)]
    input_exprs = [_held_constant(inverse.inputs[u.name], inverse, held) for u in inverted]
    flags, substitution = _flag_symbols(inverse, state_exprs + input_exprs)
    reverse_exprs = _in_flag(state_exprs + input_exprs, inverse, flags, substitution)
    lengths = {n: len(z) for n, z in flags.items()}
    forward_seq = _forward_flag(eqs, inverse, outputs, lengths, where, inverted)
    forward_exprs = [e for n in inverse.outputs for e in forward_seq[n]]

    flag_symbols = [z for n in inverse.outputs for z in flags[n]]
    known = set(flag_symbols) | set(eqs.states) | set(inverted)
    used = set()
    for e in reverse_exprs + forward_exprs:
        used |= e.free_symbols
    pvalues = bound_parameters(inverse.graph, used, parameters, where)
    pvalues.update({u.name: v for u, v in held.items()})
    psyms = [sympy.Symbol(p) for p in pvalues]
    leftover = sorted(map(str, used - known - set(psyms)))
    if leftover:
        raise InversionError(f"{where}: the flat maps of {name!r} still depend on {', '.join(leftover)}")

    reverse_f = vector_function(reverse_exprs, flag_symbols + psyms,
                                f"the reverse flat map of {name!r}")
    forward_f = vector_function(forward_exprs, list(eqs.states) + list(inverted) + psyms,
                                f"the forward flat map of {name!r}")
    n_states = len(eqs.states)
    pitems = list(pvalues.items())
    splits = np.cumsum([lengths[n] for n in inverse.outputs])[:-1]

    def parameter_list(params):
        return [params.get(k, v) for k, v in pitems] if params else [v for _, v in pitems]

    def forward(x, u, params=None):
        values = forward_f(*np.asarray(x, dtype=float).ravel().tolist(),
                           *np.asarray(u, dtype=float).ravel().tolist(), *parameter_list(params))
        return np.split(values, splits)

    def reverse(zflag, params=None):
        if len(zflag) != len(inverse.outputs):
            raise InversionError(f"{where}: expected a flag for each of {len(inverse.outputs)} output(s) "
                                 f"({', '.join(inverse.outputs)}), got {len(zflag)}")
        entries = []
        for n, z in zip(inverse.outputs, zflag):
            z = np.asarray(z, dtype=float).ravel().tolist()
            if len(z) < lengths[n]:
                raise InversionError(f"{where}: the flag of '{n}' needs {lengths[n]} entries (got {len(z)})")
            entries.extend(z[:lengths[n]])
        values = reverse_f(*entries, *parameter_list(params))
        return values[:n_states], values[n_states:]

    updfcn, outfcn = base.updfcn, base.outfcn
    if held:
        # the forward model takes the known inputs as inputs: held at their values (from params)
        slots = [(u in held, u.name, held.get(u)) for u in eqs.inputs]

        def full_inputs(u, params):
            given = iter(np.asarray(u, dtype=float).ravel().tolist() if u is not None else [0.0] * len(inverted))
            params = params or {}
            return [params.get(label, value) if is_held else next(given) for is_held, label, value in slots]

        def updfcn(time, x, u, params=None):
            return base.updfcn(time, x, full_inputs(u, params), params)

        def outfcn(time, x, u, params=None):
            return base.outfcn(time, x, full_inputs(u, params), params)

    return control.flatsys.FlatSystem(
        forward, reverse, updfcn, outfcn,
        states=base.state_labels, inputs=[u.name for u in inverted], outputs=base.output_labels,
        params={**base.params, **pvalues}, name=f"{name}_flat",
    )
