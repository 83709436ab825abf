"""Operating points by inversion: the equilibrium that holds given outputs constant.

With every output held at a constant value (all its derivatives zero), every
known input constant, and the zero dynamics at rest (``f(z) = 0``), the
inverse model gives the whole equilibrium: the inputs, the states it fixes
and the zero-dynamics states.  ``f(z) = 0`` is solved symbolically when
sympy can (by linear algebra when the rates are affine in ``z`` with a
regular matrix, else by ``sympy.solve`` for at most three unknowns within
the size budget of :func:`bondgraph.expressions.check_expression_size`),
numerically otherwise
(``scipy.optimize.root`` from the user's start and a few others); every
distinct real equilibrium is reported.  A zero-dynamics state that the
equilibrium leaves free (a pure integrator) takes the value given for it
(default 0) and is listed in :attr:`OperatingPoint.free_states`.  Each point
carries the minimum-phase verdict of :mod:`inversion.zero_dynamics`.

Examples
--------
The boost converter (duty cycle d, output voltage v): the coil current is the
zero dynamics, unstable, ``+Rl Vs**2 / (L V**2)`` = +2500 1/s at 24 V.

>>> from bondgraph import BondGraph, Se, I, C, R, OneJunction, ZeroJunction, De, MTF
>>> import inversion
>>> bg = BondGraph("boost", parameters={"Vs": 12.0, "L": 1e-3, "Cap": 1e-4, "Rl": 10.0})
>>> bg.add(Se("source", value="Vs", inputs=[]), OneJunction("J1"), I("coil", parameter="L"),
...        MTF("switch", parameter="1 - d", inputs=["d"]), ZeroJunction("J2"),
...        C("capacitor", parameter="Cap"), R("load", parameter="Rl"), De("v"))
>>> for a, b in [("source", "J1"), ("J1", "coil"), ("J1", "switch"), ("switch", "J2"),
...              ("J2", "capacitor"), ("J2", "load"), ("J2", "v")]:
...     _ = bg.connect(a, b)
>>> point = operating_point(inversion.invert(bg, ["d"], ["v"]), {"v": 24.0})
>>> round(point.inputs["d"], 6), round(point.states["p_coil"] / 1e-3, 6)   # d = 1 - Vs/V, i = V**2/(Rl Vs)
(0.5, 4.8)
>>> point.verdict.describe()
'non-minimum phase: zero at +2.5e+03 1/s carried by the coil'
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy

from bondgraph.exceptions import BondGraphError, ExpressionError, InversionError, ModelError
from bondgraph.expressions import check_expression_size
from bondgraph.intermediates import has_intermediates

from .signal_values import bind_parameters, constant_signal_values, known_input_names, plain_all, signal_symbols
from .zero_dynamics import NumericZeroDynamics, phase_verdict

if TYPE_CHECKING:
    from .inverse import InverseModel
    from .zero_dynamics import PhaseVerdict

__all__ = ["OperatingPoint", "operating_points", "operating_point", "split_assignments"]

#: An equilibrium is accepted when every rate is below this, relative to the rates' scale.
RESIDUAL_TOLERANCE = 1e-8
#: Nonlinear rest-point systems in more unknowns than this go to the numeric route.
MAX_SYMBOLIC_STATES = 3
#: Starts tried by the numeric route besides the user's.
_EXTRA_STARTS = 8


class OperatingPoint:
    """One equilibrium of the model at constant outputs.

    Attributes
    ----------
    model : str
    outputs, known_inputs, parameters : dict str -> float
        What was held constant (parameters: the overrides only).
    inputs : dict str -> float
        The inputs the inverse gives.
    states : dict str -> float
        Every state of the forward model: those the outputs fix and the
        zero-dynamics states.
    free_states : list of str
        Zero-dynamics states the equilibrium leaves free (given or 0).
    verdict : PhaseVerdict
        Eigenvalues of the linearised zero dynamics and the minimum-phase verdict.
    method : str
        "symbolic", "numeric" or "none" (no zero dynamics).
    units : dict str -> str
        The units of the names above that have one (from the model).
    """

    def __init__(self, *, model: str, outputs: dict[str, float], known_inputs: dict[str, float],
                 parameters: dict[str, float], inputs: dict[str, float], states: dict[str, float],
                 free_states: list[str], verdict: PhaseVerdict, method: str,
                 units: Mapping[str, str] | None = None) -> None:
        self.model = model
        given = dict(units or {})
        listed = [*outputs, *known_inputs, *parameters, *inputs, *states]
        self.units = {name: given[name] for name in listed if given.get(name)}
        self.outputs = outputs
        self.known_inputs = known_inputs
        self.parameters = parameters
        self.inputs = inputs
        self.states = states
        self.free_states = free_states
        self.verdict = verdict
        self.method = method

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of the linearised zero dynamics (complex array)."""
        return self.verdict.eigenvalues

    @property
    def minimum_phase(self) -> bool | None:
        """True, False, or None (marginal); True when there are no zero dynamics."""
        return self.verdict.minimum_phase

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: ``outputs``, ``known_inputs``, ``inputs``, ``states``,
        ``zero_dynamics_eigenvalues`` ([[re, im], ...]), ``minimum_phase`` and
        ``units`` (name -> unit, for the names that have one)."""
        return {
            "outputs": dict(self.outputs),
            "known_inputs": dict(self.known_inputs),
            "inputs": dict(self.inputs),
            "states": dict(self.states),
            "zero_dynamics_eigenvalues": self.verdict.eigenvalue_pairs(),
            "minimum_phase": self.verdict.minimum_phase,
            "units": dict(self.units),
        }

    def __str__(self):
        def show(values):
            return ", ".join(f"{k} = {v:.6g}" + (f" {self.units[k]}" if k in self.units else "")
                             for k, v in values.items()) or "none"

        lines = [f"operating point of {self.model!r}: {show(self.outputs)}"]
        if self.known_inputs:
            lines.append(f"  known inputs: {show(self.known_inputs)}")
        if self.parameters:
            lines.append(f"  parameters: {show(self.parameters)}")
        lines.append(f"  inputs: {show(self.inputs)}")
        lines.append(f"  states: {show(self.states)}")
        if self.free_states:
            lines.append(f"  free at equilibrium (value given or 0): {', '.join(self.free_states)}")
        if self.verdict.eigenvalues.size:
            pairs = ", ".join(f"{v.real:.4g}{v.imag:+.4g}j" if v.imag else f"{v.real:.4g}"
                              for v in self.verdict.eigenvalues)
            lines.append(f"  zero-dynamics eigenvalues: {pairs}")
        lines.append(f"  {self.verdict.describe()}")
        return "\n".join(lines)

    def __repr__(self):
        return f"<OperatingPoint of {self.model!r}: inputs {self.inputs}>"


def split_assignments(inverse: InverseModel, values: Mapping[str, float],
                      ) -> tuple[dict[str, float], dict[str, float], dict[str, float], dict[str, float]]:
    """Sort ``name -> value`` into outputs, known inputs, zero-dynamics states and parameters.

    Raises
    ------
    InversionError
        A name that is none of these, or a value that is not a finite number.

    Examples
    --------
    >>> from bondgraph import BondGraph, Se, I, R, OneJunction, Df
    >>> import inversion
    >>> bg = BondGraph("m", parameters={"m": 1.0, "b": 0.5})
    >>> bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), R("damper", parameter="b"), Df("v"))
    >>> for a, b in [("F", "J"), ("J", "mass"), ("J", "damper"), ("J", "v")]: _ = bg.connect(a, b)
    >>> split_assignments(inversion.invert(bg, ["F"], ["v"]), {"v": 2, "b": 0.7})
    ({'v': 2.0}, {}, {}, {'b': 0.7})
    """
    outputs, known, states, parameters = {}, {}, {}, {}
    known_names = set(known_input_names(inverse))
    zero_names = set(inverse.zero_dynamics_labels)
    where = f"operating point of {inverse.graph.name!r}"
    for name, value in values.items():
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise InversionError(f"{where}: the value of '{name}' must be a number (got {value!r:.60})") from None
        if not np.isfinite(number) or isinstance(value, bool):
            raise InversionError(f"{where}: the value of '{name}' must be a finite number (got {value!r:.60})")
        if name in inverse.outputs:
            outputs[name] = number
        elif name in known_names:
            known[name] = number
        elif name in zero_names:
            states[name] = number
        elif name in inverse.graph.parameters:
            parameters[name] = number
        else:
            raise InversionError(
                f"{where}: '{name}' is not an output ({', '.join(inverse.outputs)}), a known input "
                f"({', '.join(sorted(known_names)) or 'none'}), a zero-dynamics state "
                f"({', '.join(sorted(zero_names)) or 'none'}) or a parameter of the model")
    return outputs, known, states, parameters


def _describe_request(outputs, known):
    return ", ".join(f"{k} = {v:g}" for k, v in {**outputs, **known}.items())


def _symbolic_solutions(rates, zsyms, where):
    """Real solutions of ``rates = 0`` by sympy, or None when sympy cannot (too large, unsolved).

    Each solution is a dict over the states it determines; a state absent
    from it is free (it enters no remaining equation, or the solution
    leaves it as a parameter).  Rates that refer to named intermediates
    (:mod:`bondgraph.intermediates`: too large to write flat) are left to the
    numeric route, which evaluates them through their definitions: sympy's
    solvers would take each intermediate for an independent symbol.
    """
    if has_intermediates(rates):
        return None
    try:
        for r in rates:
            check_expression_size(r, where)
    except ExpressionError:
        return None
    linear = _regular_linear_solution(rates, zsyms)
    if linear is not None:
        return [linear]
    exact = [sympy.nsimplify(r, rational=True) for r in rates]
    exact = [r for r in exact if r != 0]
    if not exact:
        return [{}]
    unknowns = [z for z in zsyms if any(r.has(z) for r in exact)]
    if not unknowns:
        return []  # a nonzero constant rate: no rest point
    if len(unknowns) > MAX_SYMBOLIC_STATES:
        return None  # a nonlinear system that large: sympy's elimination may not return
    try:
        solutions = sympy.solve(exact, unknowns, dict=True, check=False)  # checked numerically below
    except (NotImplementedError, ValueError, TypeError, ZeroDivisionError, sympy.PolynomialError):
        return None
    if not solutions and not all(sympy.sympify(r).is_polynomial(*unknowns) for r in exact):
        return None  # sympy's "no solution" is trusted for polynomial systems only
    out = []
    for sol in solutions:
        if any(not isinstance(v, sympy.Expr) for v in sol.values()):
            return None
        out.append(sol)
    return out


def _regular_linear_solution(rates, zsyms):
    """The one solution of rates affine in the states with a regular matrix (None otherwise).

    Linear algebra in floating point: the rates already hold the numeric
    parameter values, and a regular system has exactly one rest point.
    """
    try:
        A, b = sympy.linear_eq_to_matrix(rates, zsyms)
        A, b = np.array(A, dtype=float), np.array(b, dtype=float).reshape(-1)
    except (ValueError, TypeError, sympy.PolynomialError, NotImplementedError):
        return None
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))) or np.linalg.matrix_rank(A) < len(zsyms):
        return None
    return dict(zip(zsyms, (sympy.Float(v) for v in np.linalg.solve(A, b))))


def _numeric_solutions(zd, signals, starts):
    from scipy.optimize import root

    found = []
    n = len(zd.states)
    for start in starts:
        x0 = np.asarray(start, dtype=float)

        def fun(x):
            return np.array([float(v) for v in zd.rate_at(x, signals)])

        def jac(x):
            return zd.jacobian_at(x, signals)

        with np.errstate(all="ignore"):
            try:
                sol = root(fun, x0, jac=jac, method="hybr")
            except (ValueError, ArithmeticError, BondGraphError):
                continue
        if np.all(np.isfinite(sol.x)) and np.all(np.isfinite(sol.fun)):
            found.append(sol.x.reshape(n))
    return found


def _at_rest(zd, z, signals, scale):
    """Every zero-dynamics rate negligible at *z* (relative to the values involved)."""
    rate = np.array([float(v) for v in zd.rate_at(z, signals)])
    bound = RESIDUAL_TOLERANCE * max(scale, float(np.max(np.abs(z), initial=0.0)))
    return bool(np.all(np.isfinite(rate)) and np.max(np.abs(rate), initial=0.0) <= bound)


def _null_directions(matrix, names):
    """States along the null space of a singular Jacobian (empty when it is regular)."""
    if not np.all(np.isfinite(matrix)):
        return []
    _, sigma, vt = np.linalg.svd(matrix)
    tol = 1e-9 * max(1.0, float(sigma.max(initial=0.0)))
    null = vt[sigma <= tol]
    if not null.size:
        return []
    weight = np.abs(null).max(axis=0)
    return [n for n, w in zip(names, weight) if w >= 0.3 * weight.max()]


def _default_starts(n, user):
    starts = [user] if user is not None else []
    rng = np.random.default_rng(0)
    starts += [np.ones(n), -np.ones(n), 0.1 * np.ones(n), 10.0 * np.ones(n)]
    starts += [rng.normal(scale=10.0 ** rng.integers(-2, 3), size=n) for _ in range(_EXTRA_STARTS - 4)]
    return starts


def operating_points(inverse: InverseModel, at: Mapping[str, float], *,
                     parameters: Mapping[str, float] | None = None,
                     start: Mapping[str, float] | None = None,
                     compiled: NumericZeroDynamics | None = None) -> list[OperatingPoint]:
    """Every equilibrium of the model with the outputs held at *at*.

    Parameters
    ----------
    inverse : InverseModel
    at : mapping name -> number
        A value for every output and every known input; may also give
        parameter overrides and values for zero-dynamics states the
        equilibrium leaves free (see :func:`split_assignments`).
    parameters : mapping, optional
        Further parameter overrides.
    start : mapping state -> number, optional
        A start for the numeric route (zero-dynamics states).
    compiled : NumericZeroDynamics, optional
        The zero dynamics already compiled for these parameters (saves the work).

    Returns
    -------
    list of OperatingPoint
        At least one, sorted by the zero-dynamics states.

    Raises
    ------
    InversionError
        A value is missing or unknown, or the model has no equilibrium
        there (the message names the model and the values).

    Examples
    --------
    >>> from bondgraph import BondGraph, Se, I, R, C, OneJunction, Df
    >>> import inversion
    >>> bg = BondGraph("msd", parameters={"m": 1.0, "b": 0.5, "k": 2.0})
    >>> bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), R("damper", parameter="b"),
    ...        C("spring", parameter="k"), Df("v"))
    >>> for a, b in [("F", "J"), ("J", "mass"), ("J", "damper"), ("J", "spring"), ("J", "v")]:
    ...     _ = bg.connect(a, b)
    >>> [p] = operating_points(inversion.invert(bg, ["F"], ["v"]), {"v": 0.0, "q_spring": 0.2})
    >>> p.inputs, p.free_states, p.minimum_phase
    ({'F': 0.1}, ['q_spring'], None)
    """
    inverse.check_fresh()
    outputs, known, given_states, overrides = split_assignments(inverse, at)
    overrides.update(parameters or {})
    where = f"operating point of {inverse.graph.name!r} at {_describe_request(outputs, known) or 'rest'}"
    missing = [o for o in inverse.outputs if o not in outputs]
    if missing:
        raise InversionError(f"{where}: give a value for output(s) {', '.join(missing)}")
    zd = compiled if compiled is not None else NumericZeroDynamics(inverse, overrides)
    symbols = zd.signals
    known_needed = sorted({name for name, _ in symbols} - set(inverse.outputs) - set(known))
    if known_needed:
        raise InversionError(f"{where}: give a value for known input(s) {', '.join(known_needed)}")
    constants = constant_signal_values(inverse, {**outputs, **known}, symbols)
    signals = {key: constants[sym] for key, sym in symbols.items()}
    zsyms = zd.states
    rates = [sympy.sympify(sympy.sympify(r).xreplace(constants)) for r in zd.rates]
    scale = max([1.0] + [abs(float(v)) for v in {**outputs, **known}.values()])
    solutions, method = [], "none"
    if zsyms:
        symbolic = _symbolic_solutions(rates, zsyms, where)
        if symbolic is not None:
            method = "symbolic"
            for sol in symbolic:
                free = [z for z in zsyms if z not in sol]
                values = {z: given_states.get(z.name, 0.0) for z in free}
                try:
                    point = [complex(sympy.sympify(sol.get(z, z)).xreplace(values).evalf())
                             if z in sol else values[z] for z in zsyms]
                except (TypeError, ValueError):
                    continue
                if all(abs(complex(v).imag) <= 1e-9 * max(1.0, abs(complex(v))) for v in point):
                    solutions.append((np.array([complex(v).real for v in point]), [z.name for z in free]))
        else:
            method = "numeric"
            user = None
            if start:
                unknown = set(start) - {z.name for z in zsyms}
                if unknown:
                    raise InversionError(f"{where}: start names unknown zero-dynamics state(s) "
                                         f"{', '.join(sorted(unknown))}")
                user = [float(start.get(z.name, 0.0)) for z in zsyms]
            for x in _numeric_solutions(zd, signals, _default_starts(len(zsyms), user)):
                if not _at_rest(zd, x, signals, scale):
                    continue
                free = _null_directions(zd.jacobian_at(x, signals), zd.names())
                if free:  # not isolated: a continuum of equilibria, one point of it reported
                    solutions = [(x, free)]
                    break
                solutions.append((x, []))
    else:
        solutions = [(np.zeros(0), [])]
    points: list[tuple[np.ndarray, list[str], tuple[dict[str, float], dict[str, float]]]] = []
    for z, free in solutions:
        if zsyms and not _at_rest(zd, z, signals, scale):
            continue
        point = _complete(inverse, zd, z, constants, overrides, where)
        if point is None:
            continue
        if any(np.allclose(z, other[0], rtol=1e-7, atol=1e-10) for other in points):
            continue
        points.append((z, free, point))
    if not points:
        reason = ("the zero dynamics have no real rest point" if zsyms
                  else "the inverse is not finite there")
        raise InversionError(f"{where}: no equilibrium ({reason})")
    points.sort(key=lambda item: tuple(item[0]))
    labels = zd.owners()
    out: list[OperatingPoint] = []
    for z, free, (inputs, states) in points:
        states.update({s.name: float(v) for s, v in zip(zsyms, z)})
        matrix = zd.jacobian_at(z, signals) if zsyms else np.zeros((0, 0))
        verdict = phase_verdict(matrix, zd.names(), labels)
        out.append(OperatingPoint(model=inverse.graph.name, outputs=outputs, known_inputs=known,
                                  parameters=dict(overrides), inputs=inputs, states=states,
                                  free_states=free, verdict=verdict, method=method,
                                  units=inverse.graph.units))
    return out


def _complete(inverse, zd, z, constants, overrides, where):
    """Inputs and fixed states at the zero-dynamics state *z* (None where not finite)."""
    values = dict(constants)
    values.update({s: float(v) for s, v in zip(zd.states, z)})
    results = {}
    for group, exprs in (("inputs", inverse.inputs), ("states", inverse.states)):
        plain_exprs = plain_all(inverse, exprs.values(), zd.signals)
        numeric = bind_parameters(inverse, plain_exprs, zd.parameter_values, where)
        out = {}
        for name, expr in zip(exprs, numeric):
            value = sympy.sympify(sympy.sympify(expr).xreplace(values))
            if value.free_symbols:
                raise ModelError(f"{where}: '{name}' needs values for "
                                 f"{', '.join(sorted(map(str, value.free_symbols)))}")
            try:
                number = complex(value.evalf())
            except (TypeError, ValueError):
                return None
            if not np.isfinite(number) or abs(number.imag) > 1e-9 * max(1.0, abs(number)):
                return None
            out[name] = number.real
        results[group] = out
    return results["inputs"], results["states"]


def operating_point(inverse: InverseModel, at: Mapping[str, float], *,
                    parameters: Mapping[str, float] | None = None,
                    start: Mapping[str, float] | None = None) -> OperatingPoint:
    """The equilibrium at *at*: the one of :func:`operating_points` (the first when several).

    See :func:`operating_points` for the parameters.

    Examples
    --------
    >>> from bondgraph import BondGraph, Se, I, R, OneJunction, Df
    >>> import inversion
    >>> bg = BondGraph("m", parameters={"m": 1.0, "b": 0.5})
    >>> bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), R("damper", parameter="b"), Df("v"))
    >>> for a, b in [("F", "J"), ("J", "mass"), ("J", "damper"), ("J", "v")]: _ = bg.connect(a, b)
    >>> p = operating_point(inversion.invert(bg, ["F"], ["v"]), {"v": 2.0})
    >>> p.inputs, p.states, p.as_dict()["zero_dynamics_eigenvalues"], p.minimum_phase
    ({'F': 1.0}, {'p_mass': 2.0}, [], True)
    """
    return operating_points(inverse, at, parameters=parameters, start=start)[0]
