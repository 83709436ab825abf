"""Desired trajectories for inverse models: piecewise polynomials in time.

An inverse model needs the desired outputs *and their derivatives* up to the
order of the input-output paths. This module builds such trajectories and
evaluates them analytically (polynomial derivatives are exact, never finite
differences). Every trajectory is defined on the whole real line:

* :func:`constant` -- a constant value, infinitely differentiable;
* :func:`polynomial_segment` -- a polynomial in the normalised time
  ``s = (t - t0) / (t1 - t0)`` on ``[t0, t1]``, held at its end values outside;
* :func:`rest_to_rest` -- the polynomial of degree ``2 n + 1`` joining two
  rest positions with ``n`` zero derivatives at both ends (C^n);
* :func:`piecewise` -- trajectories joined on consecutive time intervals.

Each trajectory knows its :attr:`Trajectory.smoothness`: how many times it is
continuously differentiable, found by comparing the one-sided derivatives at
its breakpoints. Derivatives beyond that order can still be evaluated (they are
one-sided at breakpoints, right-sided by default); :meth:`Trajectory.require`
raises :class:`~bondgraph.exceptions.TrajectoryError` when a use needs more.

Examples
--------
>>> from inversion.trajectories import rest_to_rest
>>> move = rest_to_rest(0.0, 1.0, -0.15, 0.15, smoothness=3)
>>> float(move(0.5)), float(move(1.0, derivative=1)), move.smoothness
(0.0, 0.0, 3)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction
from numbers import Integral, Real

import numpy as np
import sympy
from numpy.polynomial import polynomial as npoly

from bondgraph.exceptions import TrajectoryError

__all__ = [
    "Trajectory",
    "Constant",
    "PolynomialSegment",
    "RestToRest",
    "PiecewiseTrajectory",
    "constant",
    "polynomial_segment",
    "rest_to_rest",
    "piecewise",
    "rest_to_rest_coefficients",
    "DEFAULT_TOLERANCE",
]

#: Default relative tolerance of the junction continuity checks.
DEFAULT_TOLERANCE = 1e-8

#: Highest derivative order probed at breakpoints of non-polynomial pieces.
_MAX_PROBED_ORDER = 12


def _check_time(value, what):
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise TrajectoryError(f"{what} must be a real number (got {value!r})") from None
    if not math.isfinite(number):
        raise TrajectoryError(f"{what} must be finite (got {value!r})")
    return number


def _exact(value):
    """A sympy number for ``value``; floats become the rational they print as."""
    if isinstance(value, sympy.Basic):
        return value
    if isinstance(value, (Integral, Fraction)):
        return sympy.Rational(value)
    if isinstance(value, Real):
        number = float(value)
        if not math.isfinite(number):
            raise TrajectoryError(f"coefficient must be finite (got {value!r})")
        return sympy.Rational(repr(number))
    raise TrajectoryError(f"coefficient must be a real number (got {value!r})")


def _check_order(derivative):
    if isinstance(derivative, bool) or not isinstance(derivative, Integral) or derivative < 0:
        raise TrajectoryError(
            f"derivative order must be a non-negative integer (got {derivative!r})"
        )
    return int(derivative)


def _check_side(side):
    if side not in ("left", "right"):
        raise TrajectoryError(f"side must be 'left' or 'right' (got {side!r})")
    return side


class Trajectory:
    """Base class of trajectories: evaluation, derivatives and smoothness.

    Subclasses implement ``_evaluate(t, derivative, side)`` on a float array,
    ``breakpoints`` (times where the trajectory may be non-smooth), ``degree``
    (an upper bound of the polynomial degree of every piece, ``math.inf`` for
    non-polynomial pieces) and ``_sympy_on(t_symbol, start, end)``.

    Attributes
    ----------
    name : str
        A label used in messages.
    smoothness : int or float
        The largest ``k`` such that the trajectory is C^k: derivatives
        ``0..k`` are continuous at every breakpoint (within a relative
        tolerance). ``math.inf`` when every derivative is continuous, ``-1``
        when the value itself jumps.
    """

    name = "trajectory"
    _tolerance = DEFAULT_TOLERANCE

    # -- evaluation ---------------------------------------------------------
    def __call__(self, t: float | Sequence[float] | np.ndarray, derivative: int = 0, *,
                 side: str = "right") -> float | np.ndarray:
        """Evaluate the trajectory or one of its derivatives.

        Parameters
        ----------
        t : float or array_like
            Times (s).
        derivative : int, optional
            Derivative order, 0 for the value.
        side : {'right', 'left'}, optional
            Which one-sided value to return exactly at a breakpoint.

        Returns
        -------
        float or numpy.ndarray
            Same shape as ``t``.

        Examples
        --------
        >>> from inversion.trajectories import polynomial_segment
        >>> ramp = polynomial_segment(0.0, 2.0, [0.0, 1.0])
        >>> ramp([0.0, 1.0, 3.0]).tolist(), ramp(1.0, derivative=1)
        ([0.0, 0.5, 1.0], 0.5)
        """
        order = _check_order(derivative)
        _check_side(side)
        times = np.asarray(t, dtype=float)
        values = self._evaluate(np.atleast_1d(times), order, side)
        if times.ndim == 0:
            return float(values[0])
        return values.reshape(times.shape)

    def derivatives(self, t: float | Sequence[float] | np.ndarray, n: int) -> np.ndarray:
        """Values and derivatives ``0..n`` at the times ``t``.

        Parameters
        ----------
        t : float or array_like
            Times (s).
        n : int
            Highest derivative order.

        Returns
        -------
        numpy.ndarray
            Shape ``(n + 1,) + shape(t)``: row ``i`` holds the ``i``-th
            derivative.

        Examples
        --------
        >>> from inversion.trajectories import polynomial_segment
        >>> square = polynomial_segment(0.0, 1.0, [0.0, 0.0, 1.0])
        >>> square.derivatives([0.5], 3).ravel().tolist()
        [0.25, 1.0, 2.0, 0.0]
        """
        n = _check_order(n)
        return np.stack([self(t, order) for order in range(n + 1)])

    # -- smoothness ---------------------------------------------------------
    @property
    def smoothness(self) -> int | float:
        """Number of continuous derivatives (see class docstring)."""
        return self._smoothness_info()[0]

    @property
    def smoothness_limit(self) -> tuple[float, int] | None:
        """Where the smoothness is lost: ``(time, order)`` of the first jump, or None.

        Examples
        --------
        >>> from inversion.trajectories import rest_to_rest
        >>> rest_to_rest(0.0, 1.0, 0.0, 1.0, smoothness=1).smoothness_limit
        (0.0, 2)
        """
        return self._smoothness_info()[1]

    def _smoothness_info(self):
        cached = getattr(self, "_smoothness_cache", None)
        if cached is None:
            cached = self._compute_smoothness()
            self._smoothness_cache = cached
        return cached

    def _compute_smoothness(self):
        breaks = sorted(set(self.breakpoints))
        if not breaks:
            return math.inf, None
        max_order = self.degree if math.isfinite(self.degree) else _MAX_PROBED_ORDER
        max_order = int(max_order)
        best = math.inf
        limit = None
        for index, tb in enumerate(breaks):
            tb = float(tb)
            left_len = tb - breaks[index - 1] if index > 0 else math.inf
            right_len = breaks[index + 1] - tb if index + 1 < len(breaks) else math.inf
            duration = min(left_len, right_len)
            if not math.isfinite(duration):
                duration = 1.0
            amplitude = self._local_amplitude(tb, left_len, right_len)
            for order in range(max_order + 1):
                if order >= best:
                    break
                left = self(tb, order, side="left")
                right = self(tb, order, side="right")
                reference = max(abs(left), abs(right), amplitude / duration**order)
                if abs(left - right) > self._tolerance * reference:
                    best = order - 1
                    limit = (tb, order)
                    break
        return best, limit

    def _local_amplitude(self, tb, left_len, right_len):
        samples = [tb]
        for length, sign in ((left_len, -1.0), (right_len, 1.0)):
            if math.isfinite(length):
                samples.extend(tb + sign * length * np.linspace(0.0, 1.0, 9))
        values = np.abs(self(np.array(samples)))
        amplitude = float(values.max())
        return amplitude if amplitude > 0.0 else 1.0

    def require(self, order: int) -> Trajectory:
        """Check that the trajectory is at least C^``order``.

        Parameters
        ----------
        order : int
            Number of continuous derivatives needed (e.g. 3 for a position
            fed to a model whose path order is 3).

        Returns
        -------
        Trajectory
            ``self``, so calls can be chained.

        Raises
        ------
        TrajectoryError
            If the trajectory is only C^k with ``k < order``.

        Examples
        --------
        >>> from inversion.trajectories import rest_to_rest
        >>> rest_to_rest(0.0, 1.0, 0.0, 1.0, smoothness=3).require(3).smoothness
        3
        >>> rest_to_rest(0.0, 1.0, 0.0, 1.0, smoothness=1).require(3)
        Traceback (most recent call last):
        ...
        bondgraph.exceptions.TrajectoryError: trajectory 'rest_to_rest' is only C^1 (derivative 2 jumps at t=0); C^3 is required
        """
        order = _check_order(order)
        smooth = self.smoothness
        if smooth < order:
            where = ""
            if self.smoothness_limit is not None:
                time, jump = self.smoothness_limit
                where = f" (derivative {jump} jumps at t={time:g})"
            raise TrajectoryError(
                f"trajectory {self.name!r} is only C^{smooth}{where}; C^{order} is required"
            )
        return self

    # -- symbolic form ------------------------------------------------------
    def sympy_expression(self, t_symbol: sympy.Symbol) -> sympy.Expr:
        """The trajectory as an exact sympy expression of ``t_symbol``.

        Floats given as data become the rational numbers they print as
        (``-0.15`` gives ``-3/20``), so symbolic checks are exact.

        Parameters
        ----------
        t_symbol : sympy.Symbol
            The time symbol.

        Returns
        -------
        sympy.Expr
            A number, a polynomial or a ``sympy.Piecewise``.

        Examples
        --------
        >>> import sympy
        >>> from inversion.trajectories import polynomial_segment
        >>> t = sympy.Symbol('t')
        >>> polynomial_segment(0, 2, [0, 1]).sympy_expression(t)
        Piecewise((0, t < 0), (t/2, t < 2), (1, True))
        """
        return self._sympy_on(t_symbol, -math.inf, math.inf)

    # -- to be provided by subclasses ----------------------------------------
    @property
    def breakpoints(self) -> tuple[float, ...]:  # pragma: no cover - overridden
        """Times where the trajectory may be non-smooth."""
        return ()

    @property
    def degree(self) -> float:
        """The polynomial degree (``math.inf`` for a trajectory that is not a polynomial)."""
        return math.inf

    def _evaluate(self, t, derivative, side):  # pragma: no cover - overridden
        raise NotImplementedError

    def _sympy_on(self, t_symbol, start, end):  # pragma: no cover - overridden
        raise TrajectoryError(f"trajectory {self.name!r} has no sympy expression")


class Constant(Trajectory):
    """A constant trajectory (use :func:`constant`).

    Parameters
    ----------
    value : float
        The constant value.
    name : str, optional
        Label used in messages.
    """

    degree = 0

    def __init__(self, value: float, *, name: str = "constant") -> None:
        self.value = _check_time(value, "constant value")
        self._exact_value = _exact(value)
        self.name = name

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return ()

    def _evaluate(self, t, derivative, side):
        if derivative == 0:
            return np.full(t.shape, self.value)
        return np.zeros(t.shape)

    def _sympy_on(self, t_symbol, start, end):
        return self._exact_value

    def __repr__(self):
        return f"Constant({self.value!r})"


class PolynomialSegment(Trajectory):
    """A polynomial in normalised time on ``[t0, t1]``, held constant outside.

    On ``[t0, t1]`` the value is ``sum(c[i] * s**i)`` with
    ``s = (t - t0) / (t1 - t0)``; before ``t0`` it stays at ``c[0]`` and after
    ``t1`` at ``sum(c)``, with zero derivatives. Use
    :func:`polynomial_segment` or :func:`rest_to_rest` to build one.

    Parameters
    ----------
    t0, t1 : float
        Start and end times, ``t0 < t1``.
    coefficients : sequence of real
        Coefficients in ascending powers of ``s``; ints, floats, fractions or
        sympy numbers (kept exactly for :meth:`sympy_expression`).
    name : str, optional
        Label used in messages.
    """

    def __init__(self, t0: float, t1: float, coefficients: Sequence[float], *,
                 name: str = "polynomial_segment") -> None:
        self.t0 = _check_time(t0, "segment start t0")
        self.t1 = _check_time(t1, "segment end t1")
        if not self.t1 > self.t0:
            raise TrajectoryError(
                f"segment {name!r} must end after it starts (got t0={self.t0:g}, t1={self.t1:g})"
            )
        coefficients = list(coefficients)
        if not coefficients:
            raise TrajectoryError(f"segment {name!r} needs at least one coefficient")
        self._exact_t0 = _exact(t0)
        self._exact_t1 = _exact(t1)
        self._exact_coefficients = tuple(_exact(c) for c in coefficients)
        self.coefficients = np.array([float(c) for c in self._exact_coefficients])
        if not np.all(np.isfinite(self.coefficients)):
            raise TrajectoryError(f"segment {name!r} has non-finite coefficients")
        self.name = name
        self.duration = self.t1 - self.t0
        self.start_value = float(self._exact_coefficients[0])
        self.end_value = float(sum(self._exact_coefficients))

    @property
    def degree(self) -> int:
        return len(self.coefficients) - 1

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return (self.t0, self.t1)

    def _evaluate(self, t, derivative, side):
        out = np.empty(t.shape)
        if side == "right":
            before, after = t < self.t0, t >= self.t1
        else:
            before, after = t <= self.t0, t > self.t1
        inside = ~(before | after)
        held = 0.0
        if derivative == 0:
            out[before] = self.start_value
            out[after] = self.end_value
        else:
            out[before | after] = held
        if np.any(inside):
            s = (t[inside] - self.t0) / self.duration
            out[inside] = self._inside(s, derivative)
        return out

    def _inside(self, s, derivative):
        coefficients = npoly.polyder(self.coefficients, derivative) if derivative else self.coefficients
        return npoly.polyval(s, coefficients) / self.duration**derivative

    def _polynomial(self, t_symbol):
        s = (t_symbol - self._exact_t0) / (self._exact_t1 - self._exact_t0)
        return sympy.Add(*(c * s**i for i, c in enumerate(self._exact_coefficients)))

    def _sympy_on(self, t_symbol, start, end):
        polynomial = self._polynomial(t_symbol)
        if start >= self.t0 and end <= self.t1:
            return polynomial
        start_value = self._exact_coefficients[0]
        end_value = sum(self._exact_coefficients)
        return sympy.Piecewise(
            (start_value, t_symbol < self._exact_t0),
            (polynomial, t_symbol < self._exact_t1),
            (end_value, True),
        )

    def __repr__(self):
        return (
            f"PolynomialSegment(t0={self.t0!r}, t1={self.t1!r}, "
            f"coefficients={self.coefficients.tolist()!r}, name={self.name!r})"
        )


class RestToRest(PolynomialSegment):
    """A rest-to-rest polynomial move (use :func:`rest_to_rest`).

    Evaluated as ``x0 (1 - p(s)) + x1 p(s)`` with the integer-coefficient
    shape ``p`` of :func:`rest_to_rest_coefficients`, so the end values are
    reproduced exactly and the end derivatives ``1..smoothness`` are exactly
    zero in floating point.

    Parameters
    ----------
    t0, t1 : float
        Start and end of the move (s).
    x0, x1 : float
        Rest values before and after.
    smoothness : int
        Number of derivatives that vanish at both ends.
    name : str, optional
        Label used in messages.
    """

    def __init__(self, t0: float, t1: float, x0: float, x1: float, smoothness: int, *,
                 name: str = "rest_to_rest") -> None:
        shape = rest_to_rest_coefficients(smoothness)
        _check_time(x0, "start value x0")
        _check_time(x1, "end value x1")
        start, end = _exact(x0), _exact(x1)
        coefficients = [(end - start) * c for c in shape]
        coefficients[0] += start
        super().__init__(t0, t1, coefficients, name=name)
        self._shape = np.array(shape, dtype=float)
        self.x0 = float(start)
        self.x1 = float(end)
        self.start_value = self.x0
        self.end_value = self.x1
        self.rest_smoothness = int(smoothness)

    def _inside(self, s, derivative):
        if derivative == 0:
            p = npoly.polyval(s, self._shape)
            return self.x0 * (1.0 - p) + self.x1 * p
        shape = npoly.polyder(self._shape, derivative)
        return (self.x1 - self.x0) * npoly.polyval(s, shape) / self.duration**derivative

    def __repr__(self):
        return (
            f"RestToRest(t0={self.t0!r}, t1={self.t1!r}, x0={self.x0!r}, x1={self.x1!r}, "
            f"smoothness={self.rest_smoothness!r}, name={self.name!r})"
        )


class PiecewiseTrajectory(Trajectory):
    """Trajectories joined on consecutive time intervals (use :func:`piecewise`).

    Piece ``i`` is used on ``[start_i, end_i)``; the first piece also before
    its start and the last one also after its end (each with its own
    extension). Value jumps at the junctions are allowed; they make the
    smoothness ``-1``.

    Parameters
    ----------
    pieces : sequence of (float, float, Trajectory)
        ``(t_start, t_end, trajectory)``, contiguous and in time order.
    tolerance : float, optional
        Relative tolerance of the continuity checks at the junctions.
    name : str, optional
        Label used in messages.
    """

    def __init__(self, pieces: Sequence[tuple[float, float, Trajectory]], *,
                 tolerance: float = DEFAULT_TOLERANCE, name: str = "piecewise") -> None:
        self.name = name
        self._tolerance = float(tolerance)
        if not self._tolerance >= 0.0:
            raise TrajectoryError(f"tolerance must be >= 0 (got {tolerance!r})")
        checked: list[tuple[float, float, Trajectory]] = []
        for index, piece in enumerate(pieces):
            label = f"piece {index}"
            try:
                start, end, trajectory = piece
            except (TypeError, ValueError):
                raise TrajectoryError(
                    f"{label} of {name!r} must be (t_start, t_end, trajectory) (got {piece!r})"
                ) from None
            start = _check_time(start, f"{label} start")
            end = _check_time(end, f"{label} end")
            if not isinstance(trajectory, Trajectory):
                raise TrajectoryError(
                    f"{label} of {name!r} must hold a Trajectory (got {type(trajectory).__name__})"
                )
            if not end > start:
                raise TrajectoryError(
                    f"{label} ({trajectory.name!r}) of {name!r} must end after it starts "
                    f"(got [{start:g}, {end:g}])"
                )
            if checked:
                previous_end = checked[-1][1]
                slack = 1e-12 * max(1.0, abs(previous_end))
                if abs(start - previous_end) > slack:
                    kind = "gap" if start > previous_end else "overlap"
                    raise TrajectoryError(
                        f"{label} ({trajectory.name!r}) of {name!r} starts at t={start:g} but "
                        f"piece {index - 1} ends at t={previous_end:g} ({kind}); pieces must be "
                        "contiguous"
                    )
                start = previous_end
            checked.append((start, end, trajectory))
        if not checked:
            raise TrajectoryError(f"piecewise trajectory {name!r} needs at least one piece")
        self.pieces = tuple(checked)
        self.t_start = checked[0][0]
        self.t_end = checked[-1][1]
        self._junctions = np.array([piece[1] for piece in checked[:-1]])

    @property
    def degree(self) -> float:
        return max(piece[2].degree for piece in self.pieces)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        points = [float(tb) for tb in self._junctions]
        last = len(self.pieces) - 1
        for index, (start, end, trajectory) in enumerate(self.pieces):
            low = -math.inf if index == 0 else start
            high = math.inf if index == last else end
            points.extend(float(tb) for tb in trajectory.breakpoints if low < tb < high)
        return tuple(sorted(set(points)))

    def _evaluate(self, t, derivative, side):
        which = np.searchsorted(self._junctions, t, side="right" if side == "right" else "left")
        out = np.empty(t.shape)
        for index in np.unique(which):
            mask = which == index
            out[mask] = self.pieces[index][2]._evaluate(t[mask], derivative, side)
        return out

    def _sympy_on(self, t_symbol, start, end):
        branches = []
        last = len(self.pieces) - 1
        for index, (low, high, trajectory) in enumerate(self.pieces):
            low_used = max(start, -math.inf if index == 0 else low)
            high_used = min(end, math.inf if index == last else high)
            if low_used >= high_used:
                continue
            expression = trajectory._sympy_on(t_symbol, low_used, high_used)
            if index == last or high >= end:
                branches.append((expression, True))
                break
            branches.append((expression, t_symbol < _exact(high)))
        if len(branches) == 1:
            return branches[0][0]
        return sympy.Piecewise(*branches)

    def __repr__(self):
        inner = ", ".join(f"({a!r}, {b!r}, {tr!r})" for a, b, tr in self.pieces)
        return f"PiecewiseTrajectory([{inner}], name={self.name!r})"


def constant(value: float, *, name: str = "constant") -> Constant:
    """A constant trajectory.

    Parameters
    ----------
    value : float
        The value at every time.
    name : str, optional
        Label used in messages.

    Returns
    -------
    Constant
        Infinitely differentiable (``smoothness`` is ``math.inf``).

    Examples
    --------
    >>> from inversion.trajectories import constant
    >>> stiffness = constant(2500.0)
    >>> stiffness([0.0, 1.0]).tolist(), stiffness(3.0, derivative=1), stiffness.smoothness
    ([2500.0, 2500.0], 0.0, inf)
    """
    return Constant(value, name=name)


def polynomial_segment(t0: float, t1: float, coefficients: Sequence[float], *,
                       name: str = "polynomial_segment") -> PolynomialSegment:
    """A polynomial in normalised time on ``[t0, t1]``, held at its end values outside.

    Parameters
    ----------
    t0, t1 : float
        Start and end times (s), ``t0 < t1``.
    coefficients : sequence of real
        ``c[0], c[1], ...`` of ``sum(c[i] * s**i)``, ``s = (t - t0) / (t1 - t0)``.
    name : str, optional
        Label used in messages.

    Returns
    -------
    PolynomialSegment

    Raises
    ------
    TrajectoryError
        If ``t1 <= t0`` or a coefficient is not a finite real number.

    Examples
    --------
    The parabolic stiffness bump ``2000 + 1000 * 4 s (1 - s)`` of the case study:

    >>> from inversion.trajectories import polynomial_segment
    >>> bump = polynomial_segment(0.5, 1.5, [2000, 4000, -4000])
    >>> float(bump(1.0)), float(bump(0.5, derivative=1)), float(bump(1.5, derivative=1, side='left'))
    (3000.0, 4000.0, -4000.0)
    """
    return PolynomialSegment(t0, t1, coefficients, name=name)


def rest_to_rest_coefficients(smoothness: int) -> tuple[int, ...]:
    """Integer coefficients of the normalised rest-to-rest polynomial.

    The polynomial ``p(s)`` of degree ``2 n + 1`` with ``p(0) = 0``,
    ``p(1) = 1`` and derivatives ``1..n`` zero at ``s = 0`` and ``s = 1``:
    ``p(s) = s**(n+1) * sum_k binom(n+k, k) binom(2n+1, n-k) (-s)**k``.

    Parameters
    ----------
    smoothness : int
        ``n >= 0``.

    Returns
    -------
    tuple of int
        Coefficients in ascending powers of ``s``.

    Examples
    --------
    >>> from inversion.trajectories import rest_to_rest_coefficients
    >>> rest_to_rest_coefficients(3)
    (0, 0, 0, 0, 35, -84, 70, -20)
    """
    if isinstance(smoothness, bool) or not isinstance(smoothness, Integral) or smoothness < 0:
        raise TrajectoryError(f"smoothness must be a non-negative integer (got {smoothness!r})")
    n = int(smoothness)
    coefficients = [0] * (2 * n + 2)
    for k in range(n + 1):
        coefficients[n + 1 + k] = (-1) ** k * math.comb(n + k, k) * math.comb(2 * n + 1, n - k)
    return tuple(coefficients)


def rest_to_rest(t0: float, t1: float, x0: float, x1: float, *, smoothness: int,
                 name: str = "rest_to_rest") -> RestToRest:
    """Polynomial move between two rest values, C^``smoothness``.

    Goes from ``x0`` at ``t0`` to ``x1`` at ``t1`` along the polynomial of
    degree ``2 * smoothness + 1`` whose derivatives ``1..smoothness`` vanish at
    both ends; constant before ``t0`` and after ``t1``. With
    ``smoothness=3`` it is the degree-7 polynomial of the case study
    (zero velocity, acceleration and jerk at both ends).

    Parameters
    ----------
    t0, t1 : float
        Start and end of the move (s), ``t0 < t1``.
    x0, x1 : float
        Rest values before and after.
    smoothness : int
        Number of derivatives zero at both ends (keyword only).
    name : str, optional
        Label used in messages.

    Returns
    -------
    RestToRest
        A :class:`PolynomialSegment`; its :attr:`~Trajectory.smoothness` is ``smoothness`` (derivative
        ``smoothness + 1`` jumps at the ends), or ``math.inf`` if ``x0 == x1``.

    Raises
    ------
    TrajectoryError
        If ``t1 <= t0`` or ``smoothness`` is not a non-negative integer.

    Examples
    --------
    >>> from inversion.trajectories import rest_to_rest
    >>> move = rest_to_rest(0.5, 1.5, -0.15, 0.15, smoothness=3)
    >>> move.degree, move.smoothness
    (7, 3)
    >>> [float(move(1.5, derivative=d, side='left')) for d in range(4)]
    [0.15, 0.0, 0.0, 0.0]
    """
    return RestToRest(t0, t1, x0, x1, smoothness, name=name)


def piecewise(pieces: Sequence[tuple[float, float, Trajectory]], *,
              tolerance: float = DEFAULT_TOLERANCE, name: str = "piecewise") -> PiecewiseTrajectory:
    """Join trajectories on consecutive time intervals.

    Parameters
    ----------
    pieces : sequence of (float, float, Trajectory)
        ``(t_start, t_end, trajectory)`` in time order; each piece must start
        where the previous one ends (to within 1e-12 relative).
    tolerance : float, optional
        Relative tolerance used to decide whether a derivative is continuous
        at a junction: the jump is compared with the larger one-sided value
        and with ``A / T**order`` (``A`` the local amplitude, ``T`` the
        shorter adjacent interval).
    name : str, optional
        Label used in messages.

    Returns
    -------
    PiecewiseTrajectory
        Its :attr:`~Trajectory.smoothness` comes from the junctions and the
        pieces' own breakpoints.

    Raises
    ------
    TrajectoryError
        If there is no piece, a piece is malformed, empty, not a
        :class:`Trajectory`, or leaves a gap or an overlap (the message names
        the piece).

    Notes
    -----
    A parabolic stiffness bump joined to constants is continuous but its first
    derivative jumps at both junctions: it is C^0, although each piece is
    C^inf. Papers often call such a profile "once differentiable" in the
    piecewise sense (the derivative exists and is bounded except at isolated
    instants); this module reports the honest continuity class, C^0.

    Examples
    --------
    >>> from inversion.trajectories import constant, piecewise, polynomial_segment
    >>> K = piecewise([(0.0, 0.5, constant(2000.0)),
    ...                (0.5, 1.5, polynomial_segment(0.5, 1.5, [2000, 4000, -4000])),
    ...                (1.5, 2.0, constant(2000.0))])
    >>> K([0.25, 1.0, 1.75]).tolist(), K.smoothness, K.smoothness_limit
    ([2000.0, 3000.0, 2000.0], 0, (0.5, 1))
    """
    return PiecewiseTrajectory(pieces, tolerance=tolerance, name=name)
