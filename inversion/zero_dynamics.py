"""The zero dynamics as numbers: rates, Jacobian, and the minimum-phase verdict.

The zero dynamics of an inverse model are an ODE ``dz/dt = f(z, w, p)``
driven by the signals ``w`` (the outputs, the known inputs and their
derivatives).  :class:`NumericZeroDynamics` compiles ``f`` and its Jacobian
``df/dz`` for given parameter values; :func:`phase_verdict` reads the
eigenvalues of the Jacobian at an operating point: minimum phase (every real
part negative), non-minimum phase (some positive: the states that carry those
modes are named by their participation factors), or marginal (zero real
parts: the pure integrators are named).  For a linear model the eigenvalues
are the transmission zeros of ``G(s)``.

Examples
--------
>>> import numpy as np
>>> v = phase_verdict(np.array([[2500.0]]), ["p_coil"], {"p_coil": "coil"})
>>> v.minimum_phase, v.describe()
(False, 'non-minimum phase: zero at +2.5e+03 1/s carried by the coil')
>>> phase_verdict(np.array([[0.0]]), ["q_k"], {"q_k": "k"}).describe()
'marginal: q_k (k) is an integrator of the zero dynamics'
"""

import numpy as np
import sympy

from bondgraph.elements import t
from bondgraph.exceptions import InversionError, ModelError
from bondgraph.numeric_checks import check_parameters_bound

from .signal_values import bind_parameters, compile_numeric, plain_all, signal_symbols

__all__ = ["NumericZeroDynamics", "SparseJacobian", "PhaseVerdict", "phase_verdict", "feedforward_verdict",
           "participation"]

#: Real parts within this fraction of the Jacobian's norm (at least 1) count as zero.
MARGINAL_TOLERANCE = 1e-9


class NumericZeroDynamics:
    """The zero-dynamics rates and their Jacobian, compiled for numeric parameter values.

    Parameters
    ----------
    inverse : InverseModel
    parameters : mapping, optional
        Parameter overrides (defaults from the model).

    Attributes
    ----------
    states : list of sympy.Symbol
        The zero-dynamics states, in the inverse's order.
    signals : dict (str, int) -> sympy.Dummy
        The signal symbols (see :mod:`inversion.signal_values`).
    rates : list of sympy.Expr
        The rates in the states and signal symbols, parameters replaced.
    jacobian : SparseJacobian
        ``df/dz``, its nonzero entries only.

    Examples
    --------
    >>> from bondgraph import BondGraph, Sf, C, R, ZeroJunction, OneJunction, De
    >>> import inversion
    >>> bg = BondGraph("tanks", parameters={"A1": 1.0, "A2": 0.5, "R12": 2.0, "R2": 1.0})
    >>> bg.add(Sf("Q"), ZeroJunction("J1"), C("tank1", parameter="A1"), OneJunction("pipe"),
    ...        R("R12", parameter="R12"), ZeroJunction("J2"), C("tank2", parameter="A2"),
    ...        R("outlet", parameter="R2"), De("h1"))
    >>> for a, b in [("Q", "J1"), ("J1", "tank1"), ("J1", "pipe"), ("pipe", "R12"), ("pipe", "J2"),
    ...              ("J2", "tank2"), ("J2", "outlet"), ("J1", "h1")]:
    ...     _ = bg.connect(a, b)
    >>> zd = NumericZeroDynamics(inversion.invert(bg, ["Q"], ["h1"]))
    >>> zd.jacobian_at([0.5], {("h1", 0): 1.0, ("h1", 1): 0.0})   # -1/(A2 R12) - 1/(A2 R2)
    array([[-3.]])
    """

    def __init__(self, inverse, parameters=None):
        self.inverse = inverse
        self.states = list(inverse.zero_dynamics)
        self.signals = signal_symbols(inverse)
        self.parameter_values = inverse.parameter_values(parameters)
        where = f"zero dynamics of the inverse of {inverse.graph.name!r}"
        exprs = plain_all(inverse, inverse.zero_dynamics.values(), self.signals)
        self.rates = bind_parameters(inverse, exprs, self.parameter_values, where)
        allowed = set(self.states) | set(self.signals.values()) | {t}
        check_parameters_bound(self.rates, inverse.graph, where)
        leftover = set().union(*(e.free_symbols for e in self.rates)) - allowed if self.rates else set()
        if leftover:
            raise ModelError(f"{where}: no numeric value for {', '.join(sorted(map(str, leftover)))} "
                             "(parameters without defaults?)")
        self._keys = list(self.signals)
        args = [t, self.states] + [self.signals[k] for k in self._keys]
        # named intermediates (a long chain) are the function's local assignments, never written flat
        self._rate = compile_numeric(args, self.rates)
        self.jacobian = SparseJacobian(self.rates, self.states, args)

    def names(self):
        """The zero-dynamics state names."""
        return [z.name for z in self.states]

    def _signal_args(self, signals):
        missing = [k for k in self._keys if k not in signals]
        if missing:
            listed = ", ".join(f"{n} (derivative {k})" for n, k in missing)
            raise InversionError(f"zero dynamics: no value for {listed}")
        return [signals[k] for k in self._keys]

    def rate_at(self, z, signals, time=0.0):
        """``dz/dt`` at the state *z* and the signal values ``(name, k) -> number or array``."""
        with np.errstate(all="ignore"):
            out = self._rate(time, list(z), *self._signal_args(signals))
        return [np.asarray(v, dtype=float) for v in out]

    def jacobian_at(self, z, signals, time=0.0):
        """``df/dz`` (an n x n float array) at one state and one set of signal values."""
        return self.jacobian(time, list(z), *self._signal_args(signals))[..., 0]

    def rates_along(self, time, z, signals):
        """Rates at many points: *z* of shape (n, m), signal arrays of shape (m,); returns (n, m)."""
        time = np.asarray(time, dtype=float)
        with np.errstate(all="ignore"):
            out = self._rate(time, list(z), *self._signal_args(signals))
        return np.array([np.broadcast_to(np.asarray(v, dtype=float), time.shape) for v in out]).reshape(
            len(self.states), time.size)

    def jacobian_along(self, time, z, signals):
        """``df/dz`` at many points: shape (n, n, m)."""
        time = np.asarray(time, dtype=float)
        return self.jacobian(time, list(z), *self._signal_args(signals), points=time.size)

    def owners(self):
        """State name -> the element that stores it."""
        return {s: e.name for e in self.inverse.graph for s in e.states}


class SparseJacobian:
    """The Jacobian of *exprs* in *variables*, differentiated and compiled only where it is not zero.

    Each expression is differentiated only in the variables it contains (a
    ladder's rates hold two or three states each), and the nonzero entries
    are compiled as one numpy function of *args*.  Calling it with the
    values of *args* (and ``points=m`` when they are arrays of ``m`` points)
    returns an array of shape ``(len(exprs), len(variables), m)``.

    Examples
    --------
    >>> x, y, a = sympy.symbols("x y a")
    >>> J = SparseJacobian([x * y, a * x], [x, y], [[x, y], a])
    >>> J.entries
    {(0, 0): y, (0, 1): x, (1, 0): a}
    >>> J([2.0, 3.0], 5.0)[..., 0].tolist()
    [[3.0, 2.0], [5.0, 0.0]]
    """

    def __init__(self, exprs, variables, args):
        self.shape = (len(exprs), len(variables))
        self.entries = {}
        for i, expr in enumerate(exprs):
            present = expr.free_symbols
            for j, v in enumerate(variables):
                if v in present:
                    d = sympy.diff(expr, v)
                    if d != 0:
                        self.entries[(i, j)] = d
        entries = list(self.entries.values())
        self._compiled = compile_numeric(args, entries)

    def __call__(self, *values, points=1):
        with np.errstate(all="ignore"):
            out = self._compiled(*values)
        arrays = [np.asarray(v, dtype=float) for v in out]
        size = int(points)
        result = np.zeros(self.shape + (size,))
        for (i, j), v in zip(self.entries, arrays):
            result[i, j, :] = np.broadcast_to(v.reshape(-1) if v.ndim else v, (size,))
        return result


def participation(matrix):
    """Participation factors ``|v_ki w_ik|`` of each state k in each mode i, columns summing to 1.

    Examples
    --------
    >>> participation(np.array([[1.0, 0.0], [0.0, -2.0]])).round(3).tolist()
    [[1.0, 0.0], [0.0, 1.0]]
    """
    eigenvalues, right = np.linalg.eig(matrix)
    try:
        left = np.linalg.inv(right)
        factors = np.abs(right * left.T)
    except np.linalg.LinAlgError:  # defective: the right eigenvectors alone
        factors = np.abs(right)
    sums = factors.sum(axis=0)
    sums[sums == 0] = 1.0
    return factors / sums


class PhaseVerdict:
    """Eigenvalues of the linearised zero dynamics and what they mean.

    Attributes
    ----------
    eigenvalues : numpy.ndarray of complex
    minimum_phase : bool or None
        True (every real part < 0), False (some > 0), None (marginal).
    unstable, marginal : list of (complex, list of str)
        Each mode with a positive (zero) real part and the states that carry
        it, most participating first.
    labels : dict str -> str
        State name -> its element, for messages.
    """

    def __init__(self, eigenvalues, minimum_phase, unstable, marginal, labels):
        self.eigenvalues = eigenvalues
        self.minimum_phase = minimum_phase
        self.unstable = unstable
        self.marginal = marginal
        self.labels = labels

    def eigenvalue_pairs(self):
        """``[[re, im], ...]`` (JSON-ready)."""
        return [[float(v.real), float(v.imag)] for v in self.eigenvalues]

    def _name(self, state, with_state):
        owner = self.labels.get(state)
        if owner is None:
            return state
        return f"{state} ({owner})" if with_state else f"the {owner}"

    def describe(self):
        """One line for people."""
        if self.eigenvalues.size == 0:
            return "flat: no zero dynamics"
        if self.minimum_phase:
            slowest = max(v.real for v in self.eigenvalues)
            return f"minimum phase: every zero in the left half-plane (slowest at {slowest:+.3g} 1/s)"
        if self.minimum_phase is False:
            parts = []
            for value, carriers in self.unstable:
                zero = f"{value.real:+.3g}" + (f"{value.imag:+.3g}j" if value.imag else "")
                parts.append(f"zero at {zero} 1/s carried by "
                             + " and ".join(self._name(c, False) for c in carriers))
            return "non-minimum phase: " + "; ".join(parts)
        carriers = []
        for _, states in self.marginal:
            carriers += [s for s in states if s not in carriers]
        names = " and ".join(self._name(c, True) for c in carriers)
        verb = "is an integrator" if len(carriers) == 1 else "are integrators"
        return f"marginal: {names} {verb} of the zero dynamics"


def phase_verdict(matrix, states, labels=None, *, share=0.3):
    """The minimum-phase verdict of the zero dynamics linearised to *matrix*.

    Parameters
    ----------
    matrix : array (n, n)
        ``df/dz`` at the operating point.
    states : list of str
        The zero-dynamics states, in the order of *matrix*.
    labels : dict str -> str, optional
        State -> element name, for messages.
    share : float
        A state carries a mode when its participation is at least this
        fraction of the largest one in that mode.

    Returns
    -------
    PhaseVerdict

    Examples
    --------
    >>> phase_verdict(np.array([[-1.0, 0.0], [0.0, -3.0]]), ["a", "b"]).minimum_phase
    True
    """
    matrix = np.asarray(matrix, dtype=float).reshape(len(states), len(states))
    if not np.all(np.isfinite(matrix)):
        raise InversionError("the linearised zero dynamics are not finite at this operating point")
    if not states:
        return PhaseVerdict(np.zeros(0, dtype=complex), True, [], [], dict(labels or {}))
    eigenvalues = np.linalg.eigvals(matrix).astype(complex)
    order = np.lexsort((eigenvalues.imag, -eigenvalues.real))
    factors = participation(matrix)
    raw = np.linalg.eigvals(matrix)
    tol = MARGINAL_TOLERANCE * max(1.0, float(np.linalg.norm(matrix)))
    unstable, marginal = [], []
    for i in range(len(raw)):
        column = factors[:, i]
        top = column.max()
        carriers = [states[k] for k in np.argsort(-column) if column[k] >= share * top]
        if raw[i].real > tol:
            unstable.append((complex(raw[i]), carriers))
        elif raw[i].real >= -tol:
            marginal.append((complex(raw[i]), carriers))
    unstable = _unique_modes(unstable)
    marginal = _unique_modes(marginal)
    verdict = False if unstable else (None if marginal else True)
    return PhaseVerdict(eigenvalues[order], verdict, unstable, marginal, dict(labels or {}))


def _unique_modes(modes):
    """One entry per complex-conjugate pair (the one with imag >= 0), largest real part first."""
    kept = [(v, c) for v, c in modes if v.imag >= 0]
    return sorted(kept, key=lambda m: -m[0].real)


def feedforward_verdict(flat, verdict):
    """What the inverse is good for, in one line for people.

    Parameters
    ----------
    flat : bool
    verdict : PhaseVerdict or None
        At the operating point (None: no operating point was asked for).

    Examples
    --------
    >>> feedforward_verdict(True, None)
    'usable as a feedforward: yes (flat)'
    >>> v = phase_verdict(np.array([[2500.0]]), ["p_coil"], {"p_coil": "coil"})
    >>> print(feedforward_verdict(False, v))  # doctest: +NORMALIZE_WHITESPACE
    usable as a feedforward: only as a stable non-causal inverse
    (non-minimum phase: zero at +2.5e+03 1/s carried by the coil)
    """
    if flat:
        return "usable as a feedforward: yes (flat)"
    if verdict is None:
        return ("usable as a feedforward: unknown (zero dynamics; give an operating point, "
                "--at, for the minimum-phase verdict)")
    if verdict.minimum_phase:
        return "usable as a feedforward: yes (minimum phase at the operating point)"
    if verdict.minimum_phase is False:
        return f"usable as a feedforward: only as a stable non-causal inverse ({verdict.describe()})"
    return f"usable as a feedforward: with care, {verdict.describe()}"
