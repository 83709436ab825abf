"""Export of a bond graph's state equations to python-control.

:func:`to_control` turns the forward model ``dx/dt = f(x, u)``,
``y = h(x, u)`` of :func:`bondgraph.state_equations` into a
``control.NonlinearIOSystem`` whose states, inputs and outputs carry the
model's names (``q_C1``, the input signals, the detectors);
:func:`linearize` gives its linearisation at an operating point as a
``control.StateSpace``, from symbolic jacobians.

python-control is an optional dependency (``pip install
"bondgraph-inversion[control]"``); it is imported only when these functions
are called.

Examples
--------
>>> from bondgraph import BondGraph, Se, R, C, OneJunction
>>> bg = BondGraph("rc", parameters={"R1": 2.0, "C1": 0.5})
>>> bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
>>> for a, b in [("u", "J"), ("J", "R1"), ("J", "C1")]: _ = bg.connect(a, b)
>>> sys = to_control(bg)
>>> sys.state_labels, sys.input_labels, sys.output_labels
(['q_C1'], ['u'], ['q_C1'])
>>> float(linearize(bg).A[0, 0])
-1.0
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
import sympy

from .elements import t, to_expression
from .equations import StateEquations, state_equations
from .exceptions import BondGraphError, EquationError, ModelError
from .expression_walks import fold_shared
from .graph import BondGraph
from .intermediates import Intermediate, atoms_within

if TYPE_CHECKING:
    import control  # optional: imported at run time only when called

__all__ = ["OptionalDependencyError", "AssumedOperatingPointWarning", "to_control", "linearize"]


class AssumedOperatingPointWarning(UserWarning):
    """:func:`linearize` was given a partial ``x0`` or ``u0`` mapping and took 0 for the names left out."""


class OptionalDependencyError(BondGraphError, ImportError):
    """An optional dependency (python-control) is not installed."""


def import_control():
    """The ``control`` module, or a clear error saying how to install it.

    Examples
    --------
    >>> import_control().__name__
    'control'
    """
    try:
        import control
    except ImportError:
        raise OptionalDependencyError(
            "python-control is not installed: pip install \"bondgraph-inversion[control]\" "
            "(or pip install control)"
        ) from None
    return control


def explicit_equations(model, where):
    """State equations of *model* that python-control can run, else a project error.

    *model* is a BondGraph or its StateEquations; the equations must be an
    explicit ODE (no implicit loop) without input derivatives.  *where*
    starts the error messages.

    Examples
    --------
    >>> from bondgraph import BondGraph, Se, C, ZeroJunction
    >>> bg = BondGraph("stiff"); bg.add(Se("u"), ZeroJunction("J"), C("C1"))
    >>> _ = bg.connect("u", "J"); _ = bg.connect("J", "C1")
    >>> explicit_equations(bg, "export").states   # C1 is in derivative causality: no state
    []
    """
    if isinstance(model, StateEquations):
        model.check_fresh()  # equations of a model changed since would give the old system
        eqs = model
    elif isinstance(model, BondGraph):
        eqs = state_equations(model)
    else:
        raise ModelError(f"{where}: expected a BondGraph or StateEquations (got {type(model).__name__})")
    name = eqs.graph.name
    if not eqs.explicit:
        raise EquationError(
            f"{where}: the state equations of {name!r} are implicit ("
            + "; ".join(f"0 = {eq.lhs - eq.rhs}" for eq in eqs.implicit)
            + "): python-control needs dx/dt = f(x, u)"
        )
    if eqs.input_derivatives:
        raise EquationError(
            f"{where}: the equations of {name!r} need input derivatives "
            f"({', '.join(map(str, eqs.input_derivatives))}): derivative causality driven by a "
            "source; python-control inputs cannot be differentiated"
        )
    return eqs


def bound_parameters(graph, used, parameters, where):
    """Numeric values of the parameters among *used* (symbols), defaults overridden.

    Returns a dict parameter name -> float, sorted by name; unknown,
    missing and non-numeric values are :class:`ModelError` naming them.

    Examples
    --------
    >>> bg = BondGraph("g", parameters={"m": 1.0, "b": 2.0, "unused": 3.0})
    >>> bound_parameters(bg, sympy.symbols("m b x"), {"b": 5}, "export")
    {'b': 5.0, 'm': 1.0}
    """
    given = dict(parameters or {})
    unknown = sorted(set(given) - set(graph.parameters))
    if unknown:
        raise ModelError(
            f"{where}: unknown parameter(s) {', '.join(unknown)} "
            f"(model {graph.name!r} has: {', '.join(sorted(graph.parameters)) or 'none'})"
        )
    names = sorted({s.name for s in used} & set(graph.parameters))
    values, missing = {}, []
    for name in names:
        value = given.get(name, graph.parameters.get(name))
        if value is None:
            missing.append(name)
            continue
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise ModelError(f"{where}: parameter '{name}' must be a number (got {value!r})") from None
        if not math.isfinite(number):
            raise ModelError(f"{where}: parameter '{name}' must be finite (got {value!r})")
        values[name] = number
    if missing:
        from .numeric_checks import missing_parameters_error

        raise missing_parameters_error(where, missing)
    return values


def selected_outputs(eqs, outputs, where):
    """Output labels and expressions: detectors, states, or expressions of them.

    *outputs* is None (every detector, else every state), a list of detector
    or state names, or a mapping label -> expression (text or sympy) of the
    states, inputs, parameters and detector signals (see :func:`to_control`).

    Examples
    --------
    >>> from bondgraph import BondGraph, Se, R, C, OneJunction, Df
    >>> bg = BondGraph("rc"); bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"), Df("i"))
    >>> for a, b in [("u", "J"), ("J", "R1"), ("J", "C1"), ("J", "i")]: _ = bg.connect(a, b)
    >>> selected_outputs(state_equations(bg), {"P": "u*i"}, "demo")
    {'P': u*(u - q_C1/C1)/R1}
    """
    if outputs is None:
        if eqs.outputs:
            return dict(eqs.outputs)
        return {s.name: s for s in eqs.states}
    states = {s.name: s for s in eqs.states}
    if isinstance(outputs, str):
        raise ModelError(f"{where}: outputs must be a list of names or a mapping (got the string {outputs!r})")
    if hasattr(outputs, "items"):
        detectors = {sympy.Symbol(k): v for k, v in eqs.outputs.items()}
        chosen = {}
        for label, expr in outputs.items():
            if not isinstance(label, str) or not label:
                raise ModelError(f"{where}: output labels must be non-empty strings (got {label!r})")
            text = f"{where}: output '{label}'"
            expr = eqs.graph.expression(expr, text) if isinstance(expr, str) else to_expression(expr, text)
            expr = expr.xreplace(detectors)
            known = set(eqs.states) | set(eqs.inputs) | {sympy.Symbol(p) for p in eqs.graph.parameters}
            unknown = sorted(map(str, expr.free_symbols - known - {t}))
            if unknown:
                raise ModelError(f"{text} uses unknown name(s) {', '.join(unknown)}")
            chosen[label] = expr
        return chosen
    chosen = {}
    for name in outputs:
        if name in chosen:
            raise ModelError(f"{where}: output '{name}' is asked for twice")
        if name in eqs.outputs:
            chosen[name] = eqs.outputs[name]
        elif name in states:
            chosen[name] = states[name]
        else:
            raise ModelError(
                f"{where}: '{name}' is neither a detector nor a state of {eqs.graph.name!r} "
                f"(detectors: {', '.join(eqs.outputs) or 'none'}; states: {', '.join(states) or 'none'})"
            )
    return chosen


def model_functions(exprs, functions, where):
    """The model functions *exprs* call, matched with the callables of *functions*.

    Returns a dict function class -> callable.  A call with no callable, a
    callable for no function of the model, something not callable, or a
    derivative of a model function (no callable computes it) is a
    :class:`ModelError` naming them, before any work.

    Examples
    --------
    >>> phi = sympy.Function("phi"); x = sympy.Symbol("x")
    >>> list(model_functions([phi(x) + 1], {"phi": abs}, "demo").values()) == [abs]
    True
    >>> model_functions([phi(x)], None, "demo")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: demo: the laws call the model function(s) phi: give each as a Python callable, functions={'phi': ...}
    """
    from sympy.core.function import AppliedUndef

    called = {}
    # through named intermediates: a model function inside a loop's or a chain's named value counts too
    found = atoms_within(exprs, sympy.Derivative, AppliedUndef)
    for derivative in sorted((d for d in found if isinstance(d, sympy.Derivative)), key=str):
        if atoms_within([derivative.expr], AppliedUndef):
            raise ModelError(f"{where}: the equations need the derivative {derivative} of a model function: "
                             "no callable computes it")
    for call in sorted((c for c in found if isinstance(c, AppliedUndef)), key=str):
        called[call.func.__name__] = call.func
    given = {} if functions is None else functions
    if not hasattr(given, "items"):
        raise ModelError(f"{where}: functions must be a mapping name -> callable (got {type(given).__name__})")
    missing = sorted(set(called) - set(given))
    if missing:
        raise ModelError(f"{where}: the laws call the model function(s) {', '.join(missing)}: give each as a "
                         f"Python callable, functions={{{missing[0]!r}: ...}}")
    unknown = sorted(map(str, set(given) - set(called)))
    if unknown:
        raise ModelError(f"{where}: functions names {', '.join(unknown)}, which the equations do not call "
                         f"(they call: {', '.join(sorted(called)) or 'none'})")
    for name, value in given.items():
        if not callable(value):
            raise ModelError(f"{where}: functions[{name!r}] must be callable (got {type(value).__name__})")
    return {called[name]: given[name] for name in called}


def vector_function(exprs, args, where, functions=None):
    """A fast scalar function of *args* returning a float array of *exprs*.

    Arguments are dummified, so no model name reaches the generated source;
    the model functions *exprs* call are the callables of *functions*
    (function class -> callable, see :func:`model_functions`), under
    private names.  Math errors (a square root of a negative number, a
    division by zero) become :class:`EquationError` naming *where*.

    Examples
    --------
    >>> x, y = sympy.symbols("x y")
    >>> vector_function([x + y, sympy.sqrt(x)], [x, y], "demo")(4.0, 1.0).tolist()
    [5.0, 2.0]
    """
    if not exprs:
        return lambda *a: np.zeros(0)
    exprs = list(exprs)
    namespace = {}
    if functions:
        private = {func: sympy.Function(f"_bg_function_{k}") for k, func in enumerate(functions)}
        namespace = {private[func].__name__: callable_ for func, callable_ in functions.items()}
        exprs = _calls_renamed(exprs, private)
    from .intermediates import has_intermediates, local_assignments, renamed_arguments

    dummify = True
    if has_intermediates(exprs):
        # named intermediates become the function's local assignments; the arguments are renamed
        # here, once for all the expressions (lambdify's own dummify would copy them per expression)
        (args, exprs), dummify = renamed_arguments(args, exprs), False
    func = sympy.lambdify(args, exprs, modules=[namespace, "math"], cse=local_assignments(exprs, default=True),
                          dummify=dummify)

    def evaluate(*values):
        try:
            return np.array(func(*values), dtype=float)
        except (ValueError, ZeroDivisionError, OverflowError, TypeError) as exc:
            raise EquationError(f"{where} cannot be evaluated: {exc}") from None

    return evaluate


def _prepared(model, outputs, parameters, where):
    """Explicit equations, the chosen outputs and the numeric parameters they use."""
    eqs = explicit_equations(model, where)
    chosen = selected_outputs(eqs, outputs, where)
    used = set()
    for expr in list(eqs.rhs) + list(chosen.values()):
        used |= expr.free_symbols
    return eqs, chosen, bound_parameters(eqs.graph, used, parameters, where)


def _calls_renamed(exprs: list[sympy.Expr], private: dict) -> list[sympy.Expr]:
    """*exprs* with each call ``f(...)`` of a function of *private* made a call of ``private[f]``.

    Through named intermediates (each rewritten once, in causal order, under
    its own name), each shared subexpression once: sympy's ``replace`` stops
    at an intermediate, so a model function inside a loop's named value
    would keep its model name in the generated function.
    """
    memo: dict[sympy.Basic, sympy.Basic] = {}

    def value(node, parts):
        if isinstance(node, Intermediate):
            (definition,) = parts
            return node if definition is node.definition else Intermediate(definition, node.name)
        if node.func in private:
            return private[node.func](*parts)
        if all(new is old for new, old in zip(parts, node.args)):
            return node
        return node.func(*parts)

    return [fold_shared(e, value, _through_definitions, memo) for e in exprs]


def _through_definitions(node):
    return (node.definition,) if isinstance(node, Intermediate) else node.args


def _model_calls(exprs):
    from sympy.core.function import AppliedUndef

    return sorted({call.func.__name__ for call in atoms_within(exprs, AppliedUndef)})


def to_control(model: BondGraph | StateEquations, *, parameters: Mapping[str, float] | None = None,
               outputs: Sequence[str] | Mapping[str, str | sympy.Expr] | None = None,
               functions: Mapping[str, Callable[..., float]] | None = None,
               ) -> control.NonlinearIOSystem:
    """The forward model as a ``control.NonlinearIOSystem`` with named signals.

    Parameters
    ----------
    model : BondGraph or StateEquations
    parameters : mapping name -> number, optional
        Overrides of the model's parameter values (defaults from
        ``bg.parameters``).  The values become the system's ``params``, so
        ``control.input_output_response(sys, ..., params={"b": 2.0})``
        overrides them again at simulation time.
    outputs : list of str or mapping label -> expression, optional
        Default: every detector signal (the states when the model has no
        detector).  A list picks detectors or states by name; a mapping gives
        new outputs as expressions (text or sympy) of the states, inputs,
        parameters and detector signals.
    functions : mapping name -> callable, optional
        The model's declared functions the laws call, as Python callables of
        floats (as for the code generators); every one called must be given.

    Returns
    -------
    control.NonlinearIOSystem
        Named after the model; states, inputs and outputs labelled with the
        state, input-signal and output names.

    Raises
    ------
    EquationError
        The equations are implicit, or need input derivatives.
    ModelError
        Unknown or missing parameters, unknown output names, a model
        function called without a callable.
    StaleResultError
        *model* is the equations of a model changed since.
    OptionalDependencyError
        python-control is not installed.

    Examples
    --------
    >>> import control, numpy as np
    >>> from bondgraph import BondGraph, Se, R, C, OneJunction
    >>> bg = BondGraph("rc", parameters={"R1": 1.0, "C1": 1.0})
    >>> bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
    >>> for a, b in [("u", "J"), ("J", "R1"), ("J", "C1")]: _ = bg.connect(a, b)
    >>> sys = to_control(bg, outputs={"V": "q_C1/C1"})
    >>> T = np.linspace(0.0, 5.0, 51)
    >>> res = control.input_output_response(sys, T, np.ones_like(T), [0.0])
    >>> round(float(res.outputs[-1]), 2)
    0.99
    """
    control = import_control()
    where = "to_control"
    eqs, chosen, defaults = _prepared(model, outputs, parameters, where)
    callables = model_functions(list(eqs.rhs) + list(chosen.values()), functions, where)
    psyms = [sympy.Symbol(n) for n in defaults]
    args = [t] + list(eqs.states) + list(eqs.inputs) + psyms
    name = eqs.graph.name
    rhs = vector_function(eqs.rhs, args, f"the state equations of {name!r}", callables)
    out = vector_function(list(chosen.values()), args, f"the outputs of {name!r}", callables)
    pitems = list(defaults.items())
    pdefaults = list(defaults.values())
    n_inputs, n_states = len(eqs.inputs), len(eqs.states)

    def arguments(time, x, u, params):
        # plain floats: math on numpy scalars is several times slower
        xs = np.asarray(x, dtype=float).ravel().tolist()
        us = [0.0] * n_inputs if u is None else np.asarray(u, dtype=float).ravel().tolist()
        if len(xs) != n_states or len(us) != n_inputs:
            raise ModelError(f"{name!r}: expected {n_states} state(s) and {n_inputs} input(s) "
                             f"(got {len(xs)} and {len(us)})")
        ps = [params.get(k, v) for k, v in pitems] if params else pdefaults
        return (time, *xs, *us, *ps)

    def updfcn(time, x, u, params=None):
        return rhs(*arguments(time, x, u, params))

    def outfcn(time, x, u, params=None):
        return out(*arguments(time, x, u, params))

    return control.nlsys(
        updfcn, outfcn,
        states=[s.name for s in eqs.states],
        inputs=[u.name for u in eqs.inputs],
        outputs=list(chosen),
        params=dict(defaults),
        name=name,
        dt=0,
    )


def _operating_point(symbols, values, what, where):
    """Numbers for *symbols* from a sequence or a mapping name -> value (missing: 0)."""
    names = [s.name for s in symbols]
    if values is None:
        return [0.0] * len(names)
    if hasattr(values, "items"):
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise ModelError(f"{where}: {what} names unknown signal(s) {', '.join(unknown)} "
                             f"(known: {', '.join(names) or 'none'})")
        left_out = [n for n in names if n not in values]
        if left_out:
            import warnings

            warnings.warn(f"{where}: {what} leaves out {', '.join(left_out)}: taken as 0 "
                          f"(give {what}={{{', '.join(f'{n!r}: ...' for n in left_out[:3])}}} to choose)",
                          AssumedOperatingPointWarning, stacklevel=3)
        raw = [values.get(n, 0.0) for n in names]
    else:
        raw = list(np.ravel(np.asarray(values, dtype=object)))
        if len(raw) != len(names):
            raise ModelError(f"{where}: {what} must have {len(names)} value(s) "
                             f"({', '.join(names) or 'none'}), got {len(raw)}")
    out = []
    for n, v in zip(names, raw):
        try:
            number = float(v)
        except (TypeError, ValueError):
            raise ModelError(f"{where}: {what} value of '{n}' must be a number (got {v!r})") from None
        if not math.isfinite(number):
            raise ModelError(f"{where}: {what} value of '{n}' must be finite (got {v!r})")
        out.append(number)
    return out


#: Functions with a kink (a point where they are not differentiable).
_NON_SMOOTH = (sympy.Abs, sympy.sign, sympy.Heaviside, sympy.floor, sympy.ceiling, sympy.Min, sympy.Max)


def _number(expr):
    """A float for a numeric sympy expression, or None."""
    try:
        value = complex(expr.evalf())
    except (TypeError, ValueError, ArithmeticError):
        return None
    return value.real if math.isfinite(value.real) and abs(value.imag) <= 1e-12 * (1 + abs(value.real)) else None


def _kink(expr, point):
    """The first non-smooth term of *expr* at its kink at *point* (``(term, why)``), or None.

    ``abs``, ``sign`` and ``Heaviside`` where their argument is 0, ``Min``
    and ``Max`` where two arguments are equal, ``floor`` and ``ceiling`` at
    an integer.
    """
    for term in sorted(atoms_within([expr], *_NON_SMOOTH), key=sympy.default_sort_key):
        values = [_number(a.xreplace(point)) for a in term.args[:1 if not isinstance(term, (sympy.Min, sympy.Max))
                                                                 else None]]
        if any(v is None for v in values):
            continue
        if isinstance(term, (sympy.Min, sympy.Max)):
            if len(set(values)) < len(values):
                return term, "two of its arguments are equal"
        elif isinstance(term, (sympy.floor, sympy.ceiling)):
            if values[0] == int(values[0]):
                return term, f"its argument is the integer {int(values[0])}"
        elif values[0] == 0:
            return term, "its argument is 0"
    return None


def _laws_using(graph, term):
    """The laws of *graph* that call the function of *term* (for the message)."""
    found = []
    for element in graph:
        for law in element.expressions().values():
            if isinstance(law, sympy.Basic) and law.atoms(type(term)):
                found.append(f"of '{element.name}': {law}")
    return found


def _derivative(expr, var):
    """``d expr / d var`` for real variables, non-smooth terms included (``d|u| = sign(u) du``)."""
    result = sympy.diff(expr, var)

    def rule(derivative):
        inner = derivative.expr
        if len(derivative.variables) != 1 or not isinstance(inner, (sympy.Abs, sympy.sign, sympy.Heaviside,
                                                                    sympy.floor, sympy.ceiling)):
            return derivative
        (arg,) = inner.args[:1]
        darg = _derivative(arg, var)
        if isinstance(inner, sympy.Abs):
            return sympy.sign(arg) * darg
        if isinstance(inner, sympy.sign):
            return 2 * sympy.DiracDelta(arg) * darg
        if isinstance(inner, sympy.Heaviside):
            return sympy.DiracDelta(arg) * darg
        return sympy.S.Zero  # floor, ceiling: flat between their jumps

    # the derivatives left unevaluated, inside named intermediates too (``replace`` stops at them)
    found = atoms_within([result], sympy.Derivative)
    return result.xreplace({d: rule(d) for d in found}) if found else result


def _side_values(expr, var, at, step):
    """*expr* evaluated at *step* left and right of *at* along *var* (None where not a number)."""
    x = float(at[var])
    return [_number(expr.xreplace({**at, var: sympy.Float(x + side * step)})) for side in (-1, 1)]


def _derivative_across_kink(expr, entry, var, at):
    """The derivative *entry* at a kink of *expr* if it exists there, else None.

    It exists when *expr* is continuous at the point and the derivatives
    just left and right of it (two step sizes) agree: ``e*abs(e)`` at 0,
    not ``abs(e)`` nor ``sign(e)*sqrt(abs(e))`` (whose slope grows without
    bound).
    """
    wide = 1e-6 * (1.0 + abs(float(at[var])))
    near = wide / 1000
    slopes = _side_values(entry, var, at, wide) + _side_values(entry, var, at, near)
    values = _side_values(expr, var, at, near)
    if None in slopes or None in values:
        return None
    scale = 1.0 + max(abs(v) for v in slopes)
    if max(slopes) - min(slopes) > 1e-3 * scale or abs(values[1] - values[0]) > 10 * near * scale:
        return None
    here = _number(entry.xreplace(at))
    close = here is not None and abs(here - slopes[2]) <= 1e-3 * scale and abs(here - slopes[3]) <= 1e-3 * scale
    return here if close else (slopes[2] + slopes[3]) / 2


def _numeric_jacobian(exprs, variables, point, rows, what, where, graph=None):
    """``d exprs_i / d variables_j`` at *point*, as floats (a project error if not finite).

    The variables are real (``d|x|/dx = sign(x)``).  Where a non-smooth
    term (``abs``, ``sign``, ``Min``...) is at its kink, the entry is the
    common value of the derivatives just left and right of the point if
    they agree and the expression is continuous there (``e*abs(e)`` at 0);
    otherwise there is no jacobian, and the error names the term, the laws
    that use it and the point.
    """
    real = {s: sympy.Dummy(s.name, real=True) for s in point}
    back = {v: k for k, v in real.items()}
    at = {real[s]: v for s, v in point.items()}
    shown = ", ".join(f"{s}={float(v):g}" for s, v in point.items() if s in set(variables) or s.name in rows)
    values = np.zeros((len(exprs), len(variables)))
    for i, expr in enumerate(exprs):
        expr = expr.xreplace(real)
        kink = _kink(expr, at)
        for j, var in enumerate(variables):
            rvar = real.get(var, var)
            try:
                entry = _derivative(expr, rvar)
            except (TypeError, ValueError) as exc:
                raise EquationError(f"{where}: d{rows[i]}/d{var} in {what} cannot be computed: {exc}") from None
            if kink is not None and rvar in at:
                number = _derivative_across_kink(expr, entry, rvar, at)
                if number is None:
                    term, why = kink
                    laws = _laws_using(graph, term) if graph is not None else []
                    source = f" (the law {'; '.join(laws[:3])})" if laws else ""
                    raise EquationError(
                        f"{where}: d{rows[i]}/d{var} in {what}: {term.xreplace(back)} is not differentiable "
                        f"at the operating point ({why}){source}; linearise at a point off the kink"
                        f"{' (the point: ' + shown + ')' if shown else ''}")
                values[i, j] = number
                continue
            number = _number(entry.xreplace(at))
            if number is None:
                raise EquationError(
                    f"{where}: d{rows[i]}/d{var} in {what} is not a finite real number at the "
                    f"operating point ({entry.xreplace(at).xreplace(back)})"
                )
            values[i, j] = number
    return values


def linearize(model: BondGraph | StateEquations,
              x0: Sequence[float] | Mapping[str, float] | None = None,
              u0: Sequence[float] | Mapping[str, float] | None = None, *,
              parameters: Mapping[str, float] | None = None,
              outputs: Sequence[str] | Mapping[str, str | sympy.Expr] | None = None,
              time: float = 0.0) -> control.StateSpace:
    """Linearisation of the forward model at an operating point, as ``control.ss``.

    ``A = df/dx``, ``B = df/du``, ``C = dh/dx``, ``D = dh/du``, the
    jacobians taken symbolically and evaluated at ``(x0, u0)``.  The point
    need not be an equilibrium (the jacobians are then those of the
    trajectory through it).

    Parameters
    ----------
    model : BondGraph or StateEquations
    x0, u0 : sequence or mapping name -> number, optional
        States and inputs at the operating point (default: all zero).  A
        mapping may leave names out: they are taken as zero, and an
        :class:`AssumedOperatingPointWarning` names them and says so.
    parameters, outputs
        As for :func:`to_control`.
    time : float
        The time, for models whose laws depend on ``t`` explicitly.

    Returns
    -------
    control.StateSpace
        Labelled like :func:`to_control`.

    Raises
    ------
    EquationError
        Implicit equations, input derivatives, a jacobian entry that is
        not finite at the point (named), or a point at the kink of a
        non-smooth law (``abs``, ``sign``, ``Min``...: the law and the
        point are named).
    ModelError
        The laws call a model function (no symbolic derivative).
    StaleResultError
        *model* is the equations of a model changed since.

    Examples
    --------
    >>> from bondgraph import BondGraph, Sf, C, R, ZeroJunction, De
    >>> bg = BondGraph("tank", parameters={"A": 2.0, "a": 0.5})
    >>> bg.add(Sf("Q"), ZeroJunction("J"), C("tank", parameter="A"),
    ...        R("out", law="f = a*sqrt(e)"), De("h"))
    >>> for x, y in [("Q", "J"), ("J", "tank"), ("J", "out"), ("J", "h")]: _ = bg.connect(x, y)
    >>> lin = linearize(bg, x0={"q_tank": 2.0}, u0={"Q": 0.5})
    >>> float(lin.A[0, 0]), float(lin.B[0, 0]), float(lin.C[0, 0])
    (-0.125, 1.0, 0.5)
    """
    control = import_control()
    where = "linearize"
    eqs, chosen, values = _prepared(model, outputs, parameters, where)
    calls = _model_calls(list(eqs.rhs) + list(chosen.values()))
    if calls:
        raise ModelError(f"{where}: the laws call the model function(s) {', '.join(calls)}, which have no "
                         "symbolic derivative: linearise a model whose laws are written out, or simulate "
                         "to_control(model, functions=...)")
    try:
        moment = float(time)
    except (TypeError, ValueError):
        raise ModelError(f"{where}: time must be a number (got {time!r})") from None
    point = {sympy.Symbol(k): sympy.Float(v) for k, v in values.items()}
    point.update(zip(eqs.states, map(sympy.Float, _operating_point(eqs.states, x0, "x0", where))))
    point.update(zip(eqs.inputs, map(sympy.Float, _operating_point(eqs.inputs, u0, "u0", where))))
    point[t] = sympy.Float(moment)
    snames = [s.name for s in eqs.states]
    onames = list(chosen)
    houts = list(chosen.values())
    A = _numeric_jacobian(eqs.rhs, eqs.states, point, snames, "A", where, eqs.graph)
    B = _numeric_jacobian(eqs.rhs, eqs.inputs, point, snames, "B", where, eqs.graph)
    C = _numeric_jacobian(houts, eqs.states, point, onames, "C", where, eqs.graph)
    D = _numeric_jacobian(houts, eqs.inputs, point, onames, "D", where, eqs.graph)
    return control.ss(A, B, C, D, states=snames, inputs=[u.name for u in eqs.inputs], outputs=onames,
                      name=f"{eqs.graph.name}_linearized", dt=0)
