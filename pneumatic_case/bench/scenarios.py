"""Desired trajectories of the case study (the paper's figures 7 and 8).

Both scenarios share the position: hold ``y = -0.15 m`` for 0.5 s, move to
``+0.15 m`` in 1 s along the degree-7 rest-to-rest polynomial (zero
velocity, acceleration and jerk at both ends, C^3), hold 1 s, move back in
1 s, hold 1.5 s: 5 s in all. They differ by the stiffness:

* ``fig7``: constant, ``K_d = 2500 N/m`` (C^inf);
* ``fig8``: ``K_d = 2000 N/m`` at rest and ``2000 + 1000 * 4 s (1 - s)``
  during each move, ``s`` the normalised time of the move. The value is
  continuous but ``dK_d/dt`` jumps by +-4000 N/m/s where the moves start and
  end, so the profile is C^0 -- "once differentiable" in the paper's
  piecewise sense.

Examples
--------
>>> from pneumatic_case.bench.scenarios import figure7, figure8
>>> fig7, fig8 = figure7(), figure8()
>>> fig7.duration, float(fig7.y(1.0)), float(fig8.K(1.0))
(5.0, 0.0, 3000.0)
"""

from dataclasses import dataclass

import numpy as np

from bondgraph.exceptions import TrajectoryError
from inversion.trajectories import Trajectory, constant, piecewise, polynomial_segment, rest_to_rest

__all__ = [
    "Scenario",
    "position_profile",
    "figure7",
    "figure8",
    "scenarios",
    "MOVES",
]

#: The two moves of the position profile: (start, end) times (s).
MOVES = ((0.5, 1.5), (2.5, 3.5))


@dataclass(frozen=True)
class Scenario:
    """A desired position and stiffness over a finite horizon.

    Attributes
    ----------
    name : str
        Short identifier (``'fig7'``, ``'fig8'``).
    duration : float
        Horizon (s), starting at ``t = 0``.
    y : Trajectory
        Desired position (m).
    K : Trajectory
        Desired stiffness (N/m).
    description : str
        One line for reports.

    Examples
    --------
    >>> from inversion.trajectories import constant
    >>> from pneumatic_case.bench.scenarios import Scenario
    >>> Scenario('still', 1.0, constant(0.0), constant(2500.0), 'rest').differentiability()
    (inf, inf)
    """

    name: str
    duration: float
    y: Trajectory
    K: Trajectory
    description: str = ""

    def __post_init__(self):
        if not self.duration > 0:
            raise TrajectoryError(f"scenario {self.name!r} duration must be > 0 (got {self.duration!r})")
        for label in ("y", "K"):
            value = getattr(self, label)
            if not isinstance(value, Trajectory):
                raise TrajectoryError(
                    f"scenario {self.name!r}: {label} must be a Trajectory (got {type(value).__name__})"
                )

    def differentiability(self):
        """``(y.smoothness, K.smoothness)``: how many continuous derivatives each has.

        Examples
        --------
        >>> from pneumatic_case.bench.scenarios import figure8
        >>> figure8().differentiability()
        (3, 0)
        """
        return self.y.smoothness, self.K.smoothness

    def times(self, Ts):
        """Sampling instants ``0, Ts, ..., duration``.

        Examples
        --------
        >>> from pneumatic_case.bench.scenarios import figure7
        >>> len(figure7().times(1e-3))
        5001
        """
        if not Ts > 0:
            raise TrajectoryError(f"sampling period must be > 0 (got {Ts!r})")
        count = int(np.floor(self.duration / Ts + 1e-9))
        return Ts * np.arange(count + 1)

    def evaluate(self, t):
        """Desired signals at ``t``: ``y, v, a, j`` and ``K, dK``.

        Derivatives are right-sided at the junctions.

        Parameters
        ----------
        t : float or array_like
            Times (s).

        Returns
        -------
        dict of str to numpy.ndarray
            Keys ``'t', 'y', 'v', 'a', 'j', 'K', 'dK'``.

        Examples
        --------
        >>> from pneumatic_case.bench.scenarios import figure8
        >>> signals = figure8().evaluate([0.5, 1.0])
        >>> signals['dK'].tolist(), signals['v'].round(6).tolist()
        ([4000.0, 0.0], [0.0, 0.65625])
        """
        try:
            t = np.asarray(t, dtype=float)
        except (TypeError, ValueError):
            raise TrajectoryError(f"Scenario.evaluate: t must be a time or an array of times "
                                  f"(got {type(t).__name__})") from None
        if not np.all(np.isfinite(t)):
            raise TrajectoryError("Scenario.evaluate: every time must be finite")
        y = self.y.derivatives(t, 3)
        K = self.K.derivatives(t, 1)
        return {"t": t, "y": y[0], "v": y[1], "a": y[2], "j": y[3], "K": K[0], "dK": K[1]}


def position_profile(y_low=-0.15, y_high=0.15, *, moves=MOVES, duration=5.0, smoothness=3):
    """The stroke-and-back position: rest, move up, rest, move down, rest.

    Parameters
    ----------
    y_low, y_high : float, optional
        Rest positions (m).
    moves : ((float, float), (float, float)), optional
        Start and end times of the up and down moves (s).
    duration : float, optional
        End of the final hold (s).
    smoothness : int, optional
        Zero derivatives at the ends of each move (3: degree 7).

    Holds of zero length (a move starting at 0, back-to-back moves, a move
    ending at ``duration``) are left out.

    Returns
    -------
    PiecewiseTrajectory

    Examples
    --------
    >>> from pneumatic_case.bench.scenarios import position_profile
    >>> y = position_profile()
    >>> [float(y(t)) for t in (0.0, 2.0, 5.0)], y.smoothness
    ([-0.15, 0.15, -0.15], 3)
    """
    (up0, up1), (down0, down1) = moves
    pieces = [
        (0.0, up0, constant(y_low, name="hold low")),
        (up0, up1, rest_to_rest(up0, up1, y_low, y_high, smoothness=smoothness, name="move up")),
        (up1, down0, constant(y_high, name="hold high")),
        (down0, down1, rest_to_rest(down0, down1, y_high, y_low, smoothness=smoothness, name="move down")),
        (down1, duration, constant(y_low, name="final hold")),
    ]
    # Holds (pieces 0, 2, 4) of zero length are dropped; piecewise() checks the rest.
    pieces = [piece for index, piece in enumerate(pieces) if index % 2 or piece[0] != piece[1]]
    return piecewise(pieces, name="position")


def _parabolic_bump(t0, t1, base, rise):
    """``base + rise * 4 s (1 - s)`` on ``[t0, t1]``."""
    return polynomial_segment(t0, t1, [base, 4 * rise, -4 * rise], name="parabolic stiffness")


def figure7():
    """Scenario of figure 7: stroke and back at constant stiffness 2500 N/m.

    Returns
    -------
    Scenario

    Examples
    --------
    >>> from pneumatic_case.bench.scenarios import figure7
    >>> figure7().differentiability()
    (3, inf)
    """
    return Scenario(
        name="fig7",
        duration=5.0,
        y=position_profile(),
        K=constant(2500, name="stiffness"),
        description="stroke -0.15 -> +0.15 -> -0.15 m (degree-7 moves), constant K_d = 2500 N/m",
    )


def figure8():
    """Scenario of figure 8: stroke and back, stiffness 2000 N/m with parabolic bumps.

    Returns
    -------
    Scenario

    Examples
    --------
    >>> from pneumatic_case.bench.scenarios import figure8
    >>> K = figure8().K
    >>> [float(K(t)) for t in (0.0, 1.0, 2.0, 3.0, 4.5)]
    [2000.0, 3000.0, 2000.0, 3000.0, 2000.0]
    """
    (up0, up1), (down0, down1) = MOVES
    K = piecewise(
        [
            (0.0, up0, constant(2000, name="rest stiffness")),
            (up0, up1, _parabolic_bump(up0, up1, 2000, 1000)),
            (up1, down0, constant(2000, name="rest stiffness")),
            (down0, down1, _parabolic_bump(down0, down1, 2000, 1000)),
            (down1, 5.0, constant(2000, name="rest stiffness")),
        ],
        name="stiffness",
    )
    return Scenario(
        name="fig8",
        duration=5.0,
        y=position_profile(),
        K=K,
        description=(
            "stroke -0.15 -> +0.15 -> -0.15 m (degree-7 moves), K_d = 2000 N/m at rest and "
            "2000 + 1000 * 4 s (1 - s) during each move (C^0)"
        ),
    )


def scenarios():
    """Both scenarios by name.

    Returns
    -------
    dict of str to Scenario

    Examples
    --------
    >>> from pneumatic_case.bench.scenarios import scenarios
    >>> sorted(scenarios())
    ['fig7', 'fig8']
    """
    return {scenario.name: scenario for scenario in (figure7(), figure8())}
