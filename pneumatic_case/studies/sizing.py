"""Sizing by inversion: which cylinder and valve can make a move, without simulating.

The paper's main argument is that the inverse model alone tells the designer
what the components must deliver.  Here the inverse of the control model
(:func:`pneumatic_case.cylinder.inversion_study.inverse_model`), compiled to vectorised
numpy by the toolkit (``InverseModel.to_numpy``), is evaluated on whole grids
of moves at once, and a design point (cylinder bore, valve capacity
``q_max``, move duration ``T``) is **feasible** when, at every sample of the
move (rest positions included):

* both chamber pressures (7) stay within ``[P_E, P_S]`` (1 and 7 bar);
* both mass flows (14)-(15) stay within the valve's capacity at that
  pressure (the static characteristic's net flows at ``u = +-u_max``,
  :func:`pneumatic_case.bench.servovalve.static_flows`, gas at ``T_S``);
* both voltages of the controller's valve model (16), unsaturated, stay
  within ``+-u_max``.

The move is the case study's: the stroke ``-0.15 -> +0.15 m`` and back along
the degree-7 rest-to-rest polynomial, each way in ``T`` seconds, at a
constant desired stiffness (2500 N/m, figure 7's).  For one polynomial the
derivatives of a move of duration ``T`` are those of the normalised move
divided by ``T**k``, so a whole grid of durations is one array evaluation.

The valve enters only through its sonic conductance, proportional to
``q_max``; the capacities and the fitted model (16) are then proportional to
``q_max`` too, and the smallest valve that can make a move is the largest
ratio of required to available flow (true characteristic and model (16))
times the reference ``q_max`` (:attr:`CylinderSizing.q_max_min`).  The grid
of valve sizes is still evaluated explicitly, with a model (16) fitted to
each valve (:attr:`CylinderSizing.feasible`); the tests check that both
routes agree.

Assumptions (those of the control model): no dry friction by default (it
shifts the required pressures by about ``F_f / S``, 0.2 bar at 15 N on a
32 mm bore; ``friction=True`` sizes with the control model's smooth
friction instead: with a 25 N / 40 N seal the fastest move of the
32 mm cylinder with a 12 g/s valve goes from 0.63 s to 0.82 s,
``benchmarks/friction_breakaway.py``),
gas at ``T_S``, dead volumes and load (17 kg, 70 N s/m) the same for every
bore, rod diameters of the ISO cylinder series.

What the closed loop says about the frontier (measured with ``python -m
pneumatic_case sizing``, improved law, plant with stick-slip friction):
15 % inside the inverse's frontier every bound of the paper is met, 20 %
outside the valves saturate for 0.4-0.6 s and the position error grows to
2-8 mm; but the loop touches +-10 V for a few tens of ms even inside, at
the breakaway from stiction at the start of a move, which the inverse (no
dry friction) does not see: the shortest move without any saturation is
0.75 s for 32 mm / 12 g/s (frontier 0.63 s), 1.74 s for 32 mm / 5 g/s
(0.93 s) and 1.48 s for 40 mm / 12 g/s (0.80 s).

Examples
--------
>>> row = size_cylinder(0.032, 0.012, (0.5, 1.0, 4.0), (6e-3, 12e-3))
>>> row.pressure_ok.tolist(), row.feasible.tolist()
([False, True, True], [[False, True, True], [False, True, True]])
>>> round(float(row.q_max_min[1]) * 1e3, 2)  # g/s for the 1 s move
4.71
"""

import dataclasses
import functools
import math

import numpy as np

from bondgraph.exceptions import ModelError
from bondgraph.resources import check_count, check_memory, check_real, check_workers
from inversion.trajectories import rest_to_rest_coefficients

from .feasibility import _numeric_parameters
from ..cylinder.inversion_study import inverse_model
from ..cylinder.models import FEEDFORWARD_SMOOTHING_RATIO, smooth_friction_parameters
from ..cylinder.parameters import CylinderParameters
from ..bench.servovalve import fit_polynomial_model, static_flows
from bondgraph.sweeps import run_sweep

__all__ = [
    "ISO_CYLINDERS",
    "DEFAULT_CAPACITIES",
    "DEFAULT_DURATIONS",
    "move_signals",
    "CylinderSizing",
    "size_cylinder",
    "SizingStudy",
    "sizing_study",
    "fastest_move",
    "check_scenario",
    "closed_loop_check",
    "saturation_free_move",
    "check_frontier",
]

#: (bore, rod diameter) of the ISO 6432 (16-25 mm) and ISO 15552 (32-63 mm) series (m).
ISO_CYLINDERS = ((0.016, 0.006), (0.020, 0.008), (0.025, 0.010), (0.032, 0.012), (0.040, 0.016),
                 (0.050, 0.020), (0.063, 0.020))

#: Valve capacities swept by default (kg/s): 2 to 40 g/s.
DEFAULT_CAPACITIES = tuple(float(q) for q in np.round(np.geomspace(2e-3, 40e-3, 25), 6))

#: Move durations swept by default (s): 0.1 to 4 s.
DEFAULT_DURATIONS = tuple(float(T) for T in np.round(np.geomspace(0.1, 4.0, 96), 5))

#: Samples per move (rest at both ends included).
SAMPLES_PER_MOVE = 401

_REFERENCE_CAPACITY = 12e-3


def _positive_sequence(name, values):
    try:
        array = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ModelError(f"{name} must be a sequence of positive numbers (got {values!r})") from None
    if array.size == 0 or not np.all(np.isfinite(array)) or np.any(array <= 0):
        raise ModelError(f"{name} must be a non-empty sequence of positive finite numbers (got {values!r})")
    return array


#: Arrays of one value per trajectory sample a sizing task holds at once (signals, inverse results,
#: pressures, flows, capacities and voltages of both chambers): the memory estimate made before allocating.
ARRAYS_PER_SAMPLE = 40


def _diameters(pair, what):
    """``(bore, rod)`` as two positive finite floats (m)."""
    try:
        bore, rod = pair
    except (TypeError, ValueError):
        raise ModelError(f"{what} must be a (bore, rod) pair of diameters in m (got {pair!r:.60})") from None
    return (check_real(bore, f"{what}: bore", positive=True), check_real(rod, f"{what}: rod", minimum=0.0))


def _check_base(base):
    if base is not None and not isinstance(base, CylinderParameters):
        raise ModelError(f"base must be a CylinderParameters (got {type(base).__name__})")
    return base


def _check_samples(samples, n_durations):
    """*samples* per move: an integer >= 2 whose arrays fit in memory (estimated before allocating)."""
    samples = check_count(samples, "samples", minimum=2)
    check_memory(n_durations * 2 * samples * 8 * ARRAYS_PER_SAMPLE,
                 f"samples = {samples} per move for {n_durations} move duration(s)")
    return samples


def move_signals(durations, *, y_low=-0.15, y_high=0.15, samples=SAMPLES_PER_MOVE, smoothness=3):
    """Position and derivatives along the move and back, for many durations at once.

    Parameters
    ----------
    durations : sequence of float
        Duration ``T`` of each move (s).
    y_low, y_high : float, optional
        Rest positions (m).
    samples : int, optional
        Samples per move; the up move then the down move, ends included.
    smoothness : int, optional
        Zero derivatives at the ends (3: the degree-7 polynomial).

    Returns
    -------
    dict of str to numpy.ndarray
        ``y, v, a, j`` of shape ``(len(durations), 2 * samples)`` and ``s``,
        the normalised time of each column (``0..1`` twice).

    Examples
    --------
    >>> d = move_signals([1.0, 2.0], samples=5)
    >>> d["y"].shape, float(d["y"][0, 2]), float(d["v"][0, 2] / d["v"][1, 2])
    ((2, 10), 0.0, 2.0)
    """
    T = _positive_sequence("durations", durations)[:, None]
    samples = _check_samples(samples, T.shape[0])
    s = np.linspace(0.0, 1.0, samples)
    poly = np.polynomial.Polynomial(rest_to_rest_coefficients(smoothness))
    shape = [poly(s)] + [poly.deriv(k)(s) for k in (1, 2, 3)]
    span = y_high - y_low
    up = [y_low + span * shape[0]] + [span * d for d in shape[1:]]
    down = [y_high - span * shape[0]] + [-span * d for d in shape[1:]]
    normalised = [np.concatenate([u, d]) for u, d in zip(up, down)]
    out = {"s": np.concatenate([s, s]), "y": np.broadcast_to(normalised[0], (T.shape[0], 2 * samples)).copy()}
    for k, name in ((1, "v"), (2, "a"), (3, "j")):
        out[name] = normalised[k][None, :] / T**k
    return out


@functools.lru_cache(maxsize=32)
def _compiled_inverse(numeric_items, friction=None):
    """The vectorised inverse with these parameters bound (cached per process)."""
    return inverse_model(friction=friction).to_numpy(parameters=dict(numeric_items))


@functools.lru_cache(maxsize=64)
def _valve_model(valve_params):
    return fit_polynomial_model(valve_params)


def _valve_parameters(params, q_max):
    """Only the fields the valve depends on matter: normalise the rest so the fit cache hits."""
    nominal = CylinderParameters()
    return nominal.replace(q_max=float(q_max), P_S=params.P_S, P_E=params.P_E, T_S=params.T_S,
                           b_cr=params.b_cr, valve_leak=params.valve_leak, u_max=params.u_max,
                           P_atm=params.P_atm)


def _utilisation(q, high, low):
    """Largest fraction of the capacity in use (inf where the needed direction has none)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        use = np.where(q > 0, q / np.where(high > 0, high, np.nan), np.where(q < 0, q / np.where(low < 0, low, np.nan), 0.0))
    use = np.where(np.isnan(use), np.inf, use)
    return use.max(axis=-1)


def _required(params, durations, stiffness, samples, y_low, y_high, friction=False, smoothing=None):
    d = move_signals(durations, y_low=y_low, y_high=y_high, samples=samples)
    values = _numeric_parameters(params)
    if friction:
        values |= smooth_friction_parameters(params, smoothing)
    f = _compiled_inverse(tuple(sorted(values.items())), "smooth" if friction else None)
    K = np.full_like(d["y"], float(stiffness))
    out = f(d["y"], d["v"], d["a"], d["j"], K, np.zeros_like(K))
    shape = d["y"].shape
    return {name: np.broadcast_to(np.asarray(out[name], dtype=float), shape) for name in ("P_P", "P_N", "q_P", "q_N")}


def _capacities(params, q_max, P):
    valve = _valve_parameters(params, q_max)
    q_in, q_out = static_flows(params.u_max, P, params.T_S, valve)
    high = np.asarray(q_in - q_out)
    q_in, q_out = static_flows(-params.u_max, P, params.T_S, valve)
    return high, np.asarray(q_in - q_out)


@dataclasses.dataclass(frozen=True)
class CylinderSizing:
    """What one cylinder requires over grids of move durations and valve sizes.

    Built by :func:`size_cylinder`.

    Attributes
    ----------
    bore, rod : float
        Diameters (m).
    durations : numpy.ndarray
        Move durations ``T`` (s).
    capacities : numpy.ndarray
        Valve sizes ``q_max`` (kg/s) of the explicit grid.
    pressure_range : numpy.ndarray
        Shape ``(len(durations), 2)``: lowest and highest required pressure
        over both chambers (Pa).
    pressure_ok : numpy.ndarray of bool
        The pressures stay within ``[P_E, P_S]`` (independent of the valve).
    q_max_min : numpy.ndarray
        Smallest valve (kg/s) for each duration; ``inf`` when no valve can
        (pressures out of range, or a flow needed where the valve has none).
    limited_by : tuple of str
        Per duration: ``'pressure'``, ``'valve capacity'`` (true
        characteristic) or ``'voltage'`` (model (16)).
    feasible : numpy.ndarray of bool
        Shape ``(len(capacities), len(durations))``, every bound checked with
        that valve's own characteristic and fitted model (16).
    samples : int
        Trajectory samples evaluated through the generated inverse.
    """

    bore: float
    rod: float
    durations: np.ndarray
    capacities: np.ndarray
    pressure_range: np.ndarray
    pressure_ok: np.ndarray
    q_max_min: np.ndarray
    limited_by: tuple
    feasible: np.ndarray
    samples: int

    def fastest_feasible(self, q_max):
        """Shortest grid duration from which every longer one is feasible with valve *q_max* (None if none).

        Examples
        --------
        >>> size_cylinder(0.032, 0.012, (0.5, 1.0, 4.0), (12e-3,)).fastest_feasible(12e-3)
        1.0
        """
        ok = self.pressure_ok & (self.q_max_min <= q_max)
        if not ok[-1]:
            return None
        bad = np.flatnonzero(~ok)
        start = 0 if bad.size == 0 else bad[-1] + 1
        return float(self.durations[start])

    def as_dict(self):
        """JSON-ready dictionary (SI units; ``None`` for an impossible valve)."""
        return {
            "bore_m": self.bore, "rod_m": self.rod,
            "durations_s": self.durations.tolist(), "capacities_kg_per_s": self.capacities.tolist(),
            "pressure_min_Pa": self.pressure_range[:, 0].tolist(), "pressure_max_Pa": self.pressure_range[:, 1].tolist(),
            "pressure_ok": self.pressure_ok.tolist(),
            "q_max_min_kg_per_s": [float(q) if np.isfinite(q) else None for q in self.q_max_min],
            "limited_by": list(self.limited_by),
            "feasible": self.feasible.astype(int).tolist(),
            "samples": self.samples,
        }


def size_cylinder(bore, rod, durations, capacities=DEFAULT_CAPACITIES, *, stiffness=2500.0, base=None,
                  samples=SAMPLES_PER_MOVE, y_low=-0.15, y_high=0.15, friction=False,
                  friction_smoothing=FEEDFORWARD_SMOOTHING_RATIO):
    """Requirements of one cylinder over grids of move durations and valve sizes (one sweep task).

    Parameters
    ----------
    bore, rod : float
        Bore and rod diameters (m).
    durations : sequence of float
        Move durations (s).
    capacities : sequence of float, optional
        Valve sizes ``q_max`` (kg/s) for the explicit grid.
    stiffness : float, optional
        Desired stiffness, constant (N/m).
    base : CylinderParameters, optional
        Every other parameter (default: the case study's).
    samples : int, optional
        Samples per move.
    y_low, y_high : float, optional
        Rest positions of the move (m).
    friction : bool, optional
        True sizes with the friction margin: the inverse of the control model
        with its smooth Coulomb/Stribeck friction (``inverse_model(friction=
        "smooth")``, levels ``F_coulomb``, ``F_static`` of *base*), so the
        pressures carry ``F_f(v)`` and the flows ``dF_f/dt``. Default False:
        no dry friction (today's sizing).
    friction_smoothing : float, optional
        Smoothing velocity of the friction law over ``v_stribeck``; default
        the controller's feedforward's (``models.FEEDFORWARD_SMOOTHING_RATIO``),
        since the flows ``dF_f/dt`` demands are those the controller commands.

    Returns
    -------
    CylinderSizing

    Raises
    ------
    ModelError
        On a bad grid; :class:`~bondgraph.exceptions.ValidationError` on bad
        diameters.

    Examples
    --------
    >>> row = size_cylinder(0.016, 0.006, (1.0,), (12e-3,))
    >>> bool(row.pressure_ok[0]), row.limited_by
    (False, ('pressure',))
    """
    bore, rod = _diameters((bore, rod), "size_cylinder: (bore, rod)")
    base = _check_base(base) if base is not None else CylinderParameters()
    stiffness = check_real(stiffness, "stiffness", positive=True)
    params = CylinderParameters.from_bore(float(bore), float(rod), **{
        k: v for k, v in base.as_dict().items() if k not in ("bore", "rod_diameter", "S_P", "S_N")})
    T = _positive_sequence("durations", durations)
    Q = _positive_sequence("capacities", capacities)
    req = _required(params, T, stiffness, samples, y_low, y_high, bool(friction), friction_smoothing)
    P_all = np.concatenate([req["P_P"], req["P_N"]], axis=1)
    pressure_range = np.stack([P_all.min(axis=1), P_all.max(axis=1)], axis=1)
    pressure_ok = (pressure_range[:, 0] >= params.P_E) & (pressure_range[:, 1] <= params.P_S)

    # Continuous route: one reference valve, everything proportional to q_max.
    model = _valve_model(_valve_parameters(params, _REFERENCE_CAPACITY))
    flow_use = np.zeros(T.size)
    volt_use = np.zeros(T.size)
    for side in ("P", "N"):
        P, q = req[f"P_{side}"], req[f"q_{side}"]
        high, low = _capacities(params, _REFERENCE_CAPACITY, P)
        flow_use = np.maximum(flow_use, _utilisation(q, high, low))
        psi_hi, psi_lo = model.psi(P, 1.0), model.psi(P, -1.0)
        phi = model.phi(P)
        flow_use_model = _utilisation(q, phi + psi_hi * params.u_max, phi - psi_lo * params.u_max)
        volt_use = np.maximum(volt_use, flow_use_model)
    q_max_min = _REFERENCE_CAPACITY * np.maximum(flow_use, volt_use)
    q_max_min = np.where(pressure_ok, q_max_min, np.inf)
    limited_by = tuple("pressure" if not ok else ("valve capacity" if f >= v else "voltage")
                       for ok, f, v in zip(pressure_ok, flow_use, volt_use))

    # Explicit grid: each valve with its own characteristic and fitted model (16).
    feasible = np.empty((Q.size, T.size), dtype=bool)
    for i, q_max in enumerate(Q):
        ok = pressure_ok.copy()
        valve = _valve_model(_valve_parameters(params, q_max))
        for side in ("P", "N"):
            P, q = req[f"P_{side}"], req[f"q_{side}"]
            high, low = _capacities(params, q_max, P)
            ok &= np.all((q <= high) & (q >= low), axis=1)
            u = valve.voltage(q, P, clip=False)
            ok &= np.all(np.abs(u) <= params.u_max, axis=1)
        feasible[i] = ok
    return CylinderSizing(bore=float(bore), rod=float(rod), durations=T, capacities=Q,
                          pressure_range=pressure_range, pressure_ok=pressure_ok, q_max_min=q_max_min,
                          limited_by=limited_by, feasible=feasible, samples=int(req["P_P"].size))


def fastest_move(bore, rod, q_max, *, stiffness=2500.0, base=None, low=0.05, high=10.0, tolerance=1e-3,
                 samples=SAMPLES_PER_MOVE, friction=False):
    """Shortest feasible move duration for one cylinder and valve, by bisection on ``T``.

    Parameters
    ----------
    bore, rod, q_max : float
        Cylinder diameters (m) and valve size (kg/s).
    stiffness, base, samples
        As for :func:`size_cylinder`.
    low, high : float, optional
        Bracket (s); *high* must be feasible.
    tolerance : float, optional
        Relative width of the final bracket.
    friction : bool, optional
        With the friction margin, as for :func:`size_cylinder`.

    Returns
    -------
    float or None
        The duration (s), feasible, within *tolerance* of the frontier;
        None when even *high* is not feasible.

    Examples
    --------
    >>> T = fastest_move(0.032, 0.012, 12e-3)
    >>> 0.5 < T < 1.0
    True
    """
    def ok(T):
        row = size_cylinder(bore, rod, (T,), (q_max,), stiffness=stiffness, base=base, samples=samples,
                            friction=friction)
        return bool(row.pressure_ok[0] and row.q_max_min[0] <= q_max)

    if not ok(high):
        return None
    if ok(low):
        return float(low)
    while high / low > 1.0 + tolerance:
        middle = math.sqrt(low * high)
        if ok(middle):
            high = middle
        else:
            low = middle
    return float(high)


class SizingStudy:
    """The sizing sweep: one :class:`CylinderSizing` per cylinder, and its summaries.

    Built by :func:`sizing_study`.

    Attributes
    ----------
    rows : list of CylinderSizing
    stiffness : float
    checks : list of dict
        Closed-loop checks of the frontier (filled by :func:`check_frontier`).
    """

    def __init__(self, rows, stiffness):
        self.rows = list(rows)
        self.stiffness = float(stiffness)
        self.checks = []

    @property
    def samples(self):
        """Trajectory samples evaluated through the generated inverse."""
        return sum(row.samples for row in self.rows)

    def fastest_moves(self):
        """For each valve size of the grid: the fastest feasible move, per cylinder and overall.

        Returns
        -------
        list of dict
            ``q_max``, ``per_bore`` (bore -> duration or None), ``best``
            (``{"bore", "duration"}`` or None).
        """
        table = []
        for i, q_max in enumerate(self.rows[0].capacities):
            per_bore = {row.bore: row.fastest_feasible(q_max) for row in self.rows}
            found = [(T, bore) for bore, T in per_bore.items() if T is not None]
            best = min(found) if found else None
            table.append({"q_max": float(q_max), "per_bore": per_bore,
                          "best": None if best is None else {"bore": best[1], "duration": best[0]}})
        return table

    def smallest_components(self):
        """For each move duration: the smallest valve (and its bore) and the smallest bore that can.

        Returns
        -------
        list of dict
            ``duration``; ``smallest_valve`` ``{"q_max", "bore"}`` and
            ``smallest_bore`` ``{"bore", "q_max"}``, each None when no grid
            cylinder can (the smallest bore is taken among valves up to the
            grid's largest).
        """
        q_top = float(self.rows[0].capacities.max())
        table = []
        for k, T in enumerate(self.rows[0].durations):
            options = [(float(row.q_max_min[k]), row.bore) for row in self.rows if np.isfinite(row.q_max_min[k])]
            valve = min(options) if options else None
            bores = [(row.bore, float(row.q_max_min[k])) for row in self.rows if row.q_max_min[k] <= q_top]
            bore = min(bores) if bores else None
            table.append({"duration": float(T),
                          "smallest_valve": None if valve is None else {"q_max": valve[0], "bore": valve[1]},
                          "smallest_bore": None if bore is None else {"bore": bore[0], "q_max": bore[1]}})
        return table

    def as_dict(self):
        """The whole table, JSON-ready."""
        def fastest(entry):
            return {"q_max_kg_per_s": entry["q_max"],
                    "per_bore_s": {f"{bore * 1e3:g} mm": T for bore, T in entry["per_bore"].items()},
                    "best": entry["best"]}

        return {"stiffness_N_per_m": self.stiffness, "samples": self.samples,
                "cylinders": [row.as_dict() for row in self.rows],
                "fastest_move_per_valve": [fastest(e) for e in self.fastest_moves()],
                "smallest_components_per_move": self.smallest_components(),
                "closed_loop_checks": list(self.checks)}

    def __str__(self):
        lines = [f"Sizing by inversion: {len(self.rows)} cylinders x {self.rows[0].capacities.size} valves x "
                 f"{self.rows[0].durations.size} move durations, K_d = {self.stiffness:g} N/m "
                 f"({self.samples} trajectory samples through the generated inverse)",
                 "  fastest feasible move (s) per valve size:",
                 "    q_max (g/s) " + "".join(f"{row.bore * 1e3:>8.0f}mm" for row in self.rows)]
        for entry in self.fastest_moves():
            cells = "".join(f"{T:>10.3f}" if T is not None else f"{'-':>10}" for T in entry["per_bore"].values())
            lines.append(f"    {entry['q_max'] * 1e3:>11.2f} {cells}")
        return "\n".join(lines)


def sizing_study(cylinders=ISO_CYLINDERS, durations=DEFAULT_DURATIONS, capacities=DEFAULT_CAPACITIES, *,
                 stiffness=2500.0, base=None, samples=SAMPLES_PER_MOVE, executor=None, workers=None):
    """Sweep cylinders x valves x move durations through any executor (one task per cylinder).

    Parameters
    ----------
    cylinders : sequence of (bore, rod), optional
        Diameters (m); default :data:`ISO_CYLINDERS`.
    durations, capacities : sequence of float, optional
        Move durations (s) and valve sizes (kg/s).
    stiffness, base, samples
        As for :func:`size_cylinder`.
    executor, workers
        As for :func:`bondgraph.sweeps.run_sweep`.

    Returns
    -------
    SizingStudy

    Examples
    --------
    >>> study = sizing_study([(0.025, 0.010), (0.032, 0.012)], (0.5, 1.0, 2.0), (6e-3, 12e-3), workers=1)
    >>> [entry["best"] for entry in study.fastest_moves()]
    [{'bore': 0.032, 'duration': 1.0}, {'bore': 0.032, 'duration': 1.0}]
    """
    # every argument checked here, before any task starts
    if isinstance(cylinders, str) or not hasattr(cylinders, "__iter__"):
        raise ModelError(f"cylinders must be a sequence of (bore, rod) pairs (got {type(cylinders).__name__})")
    pairs = [_diameters(pair, f"cylinders[{i}]") for i, pair in enumerate(cylinders)]
    if not pairs:
        raise ModelError("cylinders must list at least one (bore, rod) pair")
    T = tuple(float(v) for v in _positive_sequence("durations", durations))
    Q = tuple(float(v) for v in _positive_sequence("capacities", capacities))
    stiffness = check_real(stiffness, "stiffness", positive=True)
    _check_base(base)
    samples = _check_samples(samples, len(T))
    if executor is None and workers is not None:
        check_workers(workers)
    tasks = [(b, r, T, Q) for b, r in pairs]
    rows = run_sweep(_size_task, [task + (stiffness, base, samples) for task in tasks],
                     executor=executor, workers=workers)
    return SizingStudy(rows, stiffness)


def _size_task(bore, rod, durations, capacities, stiffness, base, samples):
    return size_cylinder(bore, rod, durations, capacities, stiffness=stiffness, base=base, samples=samples)


# -- closed-loop checks of the frontier ------------------------------------------------------

def check_scenario(duration, *, stiffness=2500.0, y_low=-0.15, y_high=0.15, hold=0.3, pause=0.5, final=0.6):
    """The sizing move as a closed-loop scenario: hold, move in *duration*, pause, move back, hold.

    Examples
    --------
    >>> sc = check_scenario(0.5)
    >>> round(sc.duration, 3), float(sc.y(0.3)), float(sc.y(0.8))
    (2.4, -0.15, 0.15)
    """
    from inversion.trajectories import constant

    from ..bench.scenarios import Scenario, position_profile

    up = (hold, hold + duration)
    down = (up[1] + pause, up[1] + pause + duration)
    total = down[1] + final
    y = position_profile(y_low, y_high, moves=(up, down), duration=total)
    return Scenario(name=f"move-{duration:.3f}s", duration=total, y=y, K=constant(float(stiffness), name="stiffness"),
                    description=f"stroke {y_low:g} -> {y_high:g} -> {y_low:g} m, {duration:.3f} s each way, "
                                f"K_d = {stiffness:g} N/m")


def closed_loop_check(bore, rod, q_max, duration, stiffness=2500.0, base=None, law="improved"):
    """Closed-loop run of one design point (controller and plant both sized so): bounds met or not.

    One sweep task.  The controller (*law*, ``"improved"`` or ``"paper"``)
    knows the design's own parameters (this checks the sizing, not the
    robustness); the plant is the thermal one with its stick-slip friction,
    the valves' true characteristic, dynamics and delay, and sensor noise
    (seed 0), started at rest on the desired state so that only the move is
    judged.

    Returns
    -------
    dict
        ``bore, q_max, duration``; ``pressure_range_bar``, ``input_range_V``,
        ``max_position_error_m``, ``max_stiffness_error_N_per_m``,
        ``saturated_s`` (time with an input at ``+-u_max``), ``saturated``,
        ``pressures_ok`` (within ``[P_E, P_S]``), ``tracking_ok`` (max
        position error < 2.5 mm and max stiffness error <= 45 N/m, the
        paper's bounds) and ``bounds_met`` (both).

    Examples
    --------
    >>> check = closed_loop_check(0.032, 0.012, 12e-3, 1.0)
    >>> check["bounds_met"], check["saturated"]
    (True, False)
    """
    from ..bench.plant import PlantParameters
    from ..bench.simulation import metrics, simulate

    base = base if base is not None else CylinderParameters()
    fields = {k: v for k, v in base.as_dict().items() if k not in ("bore", "rod_diameter", "S_P", "S_N", "q_max")}
    params = CylinderParameters.from_bore(float(bore), float(rod), q_max=float(q_max), **fields)
    run = simulate(check_scenario(duration, stiffness=stiffness), params=params,
                   plant_params=PlantParameters(cylinder=params), controller=law, start_on_desired=True, seed=0)
    m = metrics(run)
    at_limit = (np.abs(run["u_P"]) >= params.u_max * (1 - 1e-9)) | (np.abs(run["u_N"]) >= params.u_max * (1 - 1e-9))
    lo, hi = m["pressure_range_bar"]
    pressures_ok = bool(lo >= params.P_E / 1e5 and hi <= params.P_S / 1e5)
    tracking_ok = bool(m["max_position_error_m"] < 2.5e-3 and m["max_stiffness_error_N_per_m"] <= 45.0)
    return {"bore": float(bore), "q_max": float(q_max), "duration": float(duration), "law": law,
            "pressure_range_bar": m["pressure_range_bar"], "input_range_V": m["input_range_V"],
            "max_position_error_m": m["max_position_error_m"],
            "max_stiffness_error_N_per_m": m["max_stiffness_error_N_per_m"],
            "saturated_s": float(np.count_nonzero(at_limit) * params.Ts), "saturated": bool(at_limit.any()),
            "pressures_ok": pressures_ok, "tracking_ok": tracking_ok, "bounds_met": pressures_ok and tracking_ok}


def saturation_free_move(bore, rod, q_max, low, high, stiffness=2500.0, base=None, law="improved", tolerance=0.02):
    """Shortest move the closed loop makes without touching ``+-u_max``, by bisection on runs (a sweep task).

    Parameters
    ----------
    bore, rod, q_max : float
    low, high : float
        Bracket (s): usually the inverse's fastest move and a longer one.
    stiffness, base, law
        As for :func:`closed_loop_check`.
    tolerance : float, optional
        Relative width of the final bracket.

    Returns
    -------
    float or None
        None when *high* saturates too.

    Examples
    --------
    A move 5 % faster than the inverse's frontier saturates, so nothing in
    that bracket is free of saturation:

    >>> print(saturation_free_move(0.032, 0.012, 12e-3, 0.55, 0.6))
    None
    """
    def clean(T):
        return not closed_loop_check(bore, rod, q_max, T, stiffness, base, law)["saturated"]

    if not clean(high):
        return None
    while high / low > 1.0 + tolerance:
        middle = math.sqrt(low * high)
        if clean(middle):
            high = middle
        else:
            low = middle
    return float(high)


def check_frontier(points, *, inside=1.15, outside=0.8, stiffness=2500.0, base=None, law="improved",
                   closed_loop_frontier=False, executor=None, workers=None):
    """Check frontier points by closed-loop simulation: just inside meets the bounds, just outside saturates.

    Parameters
    ----------
    points : sequence of (bore, rod, q_max)
        Design points; for each the fastest feasible move ``T*`` is found by
        :func:`fastest_move`, then the closed loop is run at
        ``inside * T*`` and ``outside * T*``.
    inside, outside : float, optional
        Factors on ``T*`` (> 1 and < 1).
    stiffness, base
        As for :func:`size_cylinder`.
    law : {"improved", "paper"}, optional
        The control law of the closed-loop runs.
    closed_loop_frontier : bool, optional
        Also find, by bisection on closed-loop runs, the shortest move
        without any saturation (:func:`saturation_free_move`; some 8 runs a
        point).
    executor, workers
        As for :func:`bondgraph.sweeps.run_sweep`.

    Returns
    -------
    list of dict
        Per point: ``bore, rod, q_max, fastest_move_s`` and ``inside``,
        ``outside`` (the :func:`closed_loop_check` results), ``confirmed``
        (inside met the paper's pressure and tracking bounds, outside
        saturated or left ``[P_E, P_S]``) and, when asked,
        ``saturation_free_move_s``.

    Raises
    ------
    ModelError
        On bad factors, or a point with no feasible move.
    """
    if not inside > 1.0 or not 0.0 < outside < 1.0:
        raise ModelError(f"inside must be > 1 and outside in (0, 1) (got {inside!r}, {outside!r})")
    found = [(float(b), float(r), float(q), fastest_move(b, r, q, stiffness=stiffness, base=base))
             for b, r, q in points]
    tasks = []
    for b, r, q, T in found:
        if T is None:
            raise ModelError(f"no feasible move for bore {b * 1e3:g} mm with q_max {q * 1e3:g} g/s")
        tasks += [(b, r, q, inside * T, stiffness, base, law), (b, r, q, outside * T, stiffness, base, law)]
    runs = run_sweep(closed_loop_check, tasks, executor=executor, workers=workers)
    free = [None] * len(found)
    if closed_loop_frontier:
        free = run_sweep(saturation_free_move, [(b, r, q, T, 2.0 * T, stiffness, base, law) for b, r, q, T in found],
                         executor=executor, workers=workers)
    checks = []
    for index, (b, r, q, T) in enumerate(found):
        ins, out = runs[2 * index], runs[2 * index + 1]
        confirmed = ins["bounds_met"] and (out["saturated"] or not out["pressures_ok"])
        entry = {"bore": b, "rod": r, "q_max": q, "law": law, "fastest_move_s": T, "inside": ins, "outside": out,
                 "confirmed": bool(confirmed)}
        if closed_loop_frontier:
            entry["saturation_free_move_s"] = free[index]
        checks.append(entry)
    return checks
