"""An independent linear formulation of bond graphs, and random models to test the toolkit with.

Nothing here uses the toolkit's causality, equations or inversion: a linear
:class:`~bondgraph.BondGraph` is read element by element (its types, numeric
parameters, bonds, directions and ports) and written as one acausal linear
system in which every bond's effort and flow is an unknown.  Causality,
derivative causality and algebraic loops need no special care in it: the
system is solved as a whole.

Sign conventions (bonds point in the power direction, tail to head):

* a one-port's laws use its *power-in* variables: the effort of its bond and
  the flow into it, ``+f`` when the bond points into the element, ``-f``
  when it points away (C ``e = q/c``, ``dq/dt = f_in``; I ``f_in = p/i``,
  ``dp/dt = e``; R ``e = r f_in``);
* a source uses its *power-out* variables: an Sf delivers ``f_out = u``
  (``-f`` when its bond points into it); an Se imposes ``e = u``;
* a De measures the effort of its bond, a Df the flow into it;
* a TF or GY has a power-in port ``"1"`` and a power-out port ``"2"`` (the
  ports stored on the bonds): ``e1 = m e2``, ``f2_out = m f1_in`` (TF),
  ``e1 = r f2_out``, ``e2 = r f1_in`` (GY);
* a 0-junction has one effort and its inflows sum to zero, a 1-junction one
  flow and its power-in efforts sum to zero.

Besides the formulation, this module holds hypothesis strategies drawing
random linear and nonlinear bond graphs (see :func:`linear_models`,
:func:`nonlinear_models`, :func:`linear_models_with_fields` and
:func:`linear_models_with_derivative_loops`), aimed at what is hard for an
inversion: long paths, relative degree two or more, zero dynamics,
derivative causality (in loops, nested), fields on the path and bonds
pointing every way.
"""

import dataclasses
import warnings

import numpy as np
import scipy.linalg
import sympy
from hypothesis import strategies as st

from bondgraph import BondGraph, make_element
from bondgraph.exceptions import BondGraphError, ModelError

__all__ = [
    "OracleError",
    "LinearFormulation",
    "linear_formulation",
    "two_port_ports_are_free",
    "DrawnModel",
    "linear_models",
    "nonlinear_models",
    "linear_models_with_derivative_loops",
]

LINEAR_KINDS = ("Se", "Sf", "R", "C", "I", "TF", "GY", "0", "1", "De", "Df")


class OracleError(BondGraphError, ValueError):
    """The independent formulation cannot take this model (names the element at fault)."""


# ---------------------------------------------------------------- formulation


@dataclasses.dataclass(frozen=True)
class LinearFormulation:
    """The acausal linear system of a bond graph.

    With ``z`` every bond's effort and flow (``e_b`` at ``2k``, ``f_b`` at
    ``2k + 1`` for the k-th bond of :attr:`bonds`), ``x`` the energy
    variables of the C and I elements and ``u`` the source values::

        E z + F x + G u = 0        (junctions, element laws)
        dx/dt = R z                (rates of the storage elements)
        y = H z                    (detector signals)

    Attributes
    ----------
    bonds, states, inputs, outputs : tuple of str
        Names in the order of the columns and rows (states are ``q_<C>`` and
        ``p_<I>``, inputs and outputs are element names).
    E, F, G, R, H : numpy.ndarray
    """

    bonds: tuple
    states: tuple
    inputs: tuple
    outputs: tuple
    E: np.ndarray
    F: np.ndarray
    G: np.ndarray
    R: np.ndarray
    H: np.ndarray

    def _columns(self, names, known, what):
        if names is None:
            return list(range(len(known)))
        missing = [n for n in names if n not in known]
        if missing:
            raise OracleError(f"unknown {what}(s) {', '.join(missing)} (known: {', '.join(known)})")
        return [known.index(n) for n in names]

    def pencil(self, s):
        """The square matrix ``M(s)`` of the Laplace-domain system in ``(z, x)``."""
        n_z, n_x = self.E.shape[1], len(self.states)
        return np.block([
            [self.E.astype(complex), self.F.astype(complex)],
            [self.R.astype(complex), -s * np.eye(n_x)],
        ]) if n_x else self.E.astype(complex)

    def response(self, s, inputs=None):
        """Every unknown ``(z, x)`` per unit of each input at *s*: shape (n_z + n_x, len(inputs)).

        Raises
        ------
        OracleError
            The system has no unique solution at *s* (conflicting sources).
        """
        cols = self._columns(inputs, self.inputs, "input")
        n_z, n_x = self.E.shape[1], len(self.states)
        M = self.pencil(s)
        rhs = np.zeros((n_z + n_x, len(cols)), dtype=complex)
        rhs[: self.G.shape[0], :] = -self.G[:, cols]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
            lu, pivots = scipy.linalg.lu_factor(M, check_finite=False)
        diagonal = np.abs(np.diag(lu))
        if diagonal.min() <= 1e-12 * diagonal.max():
            raise OracleError(f"the linear system of {self.bonds} has no unique solution at s = {s}")
        return scipy.linalg.lu_solve((lu, pivots), rhs, check_finite=False)

    def transfer(self, s, inputs=None, outputs=None):
        """The transfer matrix ``G(s)`` from *inputs* to *outputs* (other sources at zero).

        Parameters
        ----------
        s : complex
        inputs, outputs : sequence of str, optional
            Source and detector names (default: all, in model order).

        Returns
        -------
        numpy.ndarray of complex, shape (len(outputs), len(inputs))

        Raises
        ------
        OracleError
            The system has no unique solution at *s* (conflicting sources).
        """
        rows = self._columns(outputs, self.outputs, "output")
        return self.H[rows, :] @ self.response(s, inputs)[: self.E.shape[1], :]

    def natural_frequencies(self):
        """Finite roots of ``det M(s) = 0``: the modes of the model, controllable or not."""
        n_z, n_x = self.E.shape[1], len(self.states)
        M0 = self.pencil(0.0)
        M1 = np.zeros_like(M0)
        M1[n_z:, n_z:] = -np.eye(n_x)
        roots = scipy.linalg.eigvals(M0, -M1)
        return roots[np.isfinite(roots)]

    def rates(self, states, inputs):
        """``dx/dt`` at the given states and source values, or None if ``z`` is not unique.

        Parameters
        ----------
        states, inputs : mapping name -> float

        Returns
        -------
        dict str -> float or None
            None when some storage element is not free to take any state
            (derivative causality) or the junction structure is singular.
        """
        x = np.array([states[n] for n in self.states], dtype=float)
        u = np.array([inputs[n] for n in self.inputs], dtype=float)
        if np.linalg.cond(self.E) > 1e10:
            return None
        z = np.linalg.solve(self.E, -(self.F @ x + self.G @ u))
        return dict(zip(self.states, self.R @ z))


def _value(expr, bg, where):
    """Numeric value of a parameter expression from the model's parameter defaults."""
    values = {sympy.Symbol(k): sympy.Float(v) for k, v in bg.parameters.items() if v is not None}
    number = sympy.sympify(expr).xreplace(values)
    if number.free_symbols:
        raise OracleError(f"{where}: no numeric value for {', '.join(sorted(map(str, number.free_symbols)))}")
    return float(number)


def _linear_parameter(element, bg):
    """The one numeric parameter of a linear R, C, I, TF or GY (else OracleError)."""
    attrs = element.attributes()
    if set(attrs) - {"parameter"} or getattr(element, "parameter", None) is None:
        raise OracleError(f"element '{element.name}' of type {element.kind} is not linear ({attrs})")
    return _value(element.parameter, bg, f"element '{element.name}' parameter")


def linear_formulation(bg):
    """Write a linear bond graph as the acausal linear system of :class:`LinearFormulation`.

    Parameters
    ----------
    bg : BondGraph
        Elements of the types Se, Sf (plain, one input each), R, C, I, TF, GY
        with one numeric parameter each, 0, 1, De and Df.

    Returns
    -------
    LinearFormulation

    Raises
    ------
    OracleError
        An element of another type or with a nonlinear law, or a parameter
        without a numeric value.

    Examples
    --------
    >>> from bondgraph import BondGraph, Se, R, C, OneJunction, ZeroJunction, De
    >>> bg = BondGraph("rc", parameters={"R1": 2.0, "C1": 0.5})
    >>> bg.add(Se("u"), OneJunction("J"), R("R1"), ZeroJunction("K"), C("C1"), De("v"))
    >>> for a, b in [("u", "J"), ("J", "R1"), ("J", "K"), ("C1", "K"), ("K", "v")]:
    ...     _ = bg.connect(a, b)
    >>> complex(linear_formulation(bg).transfer(1j)[0, 0])  # 1/(1 + R C s)
    (0.5-0.5j)
    """
    bonds = list(bg.bonds.values())
    column = {b.name: k for k, b in enumerate(bonds)}
    elements = list(bg.elements.values())
    states = [f"{'q' if el.kind == 'C' else 'p'}_{el.name}" for el in elements if el.kind in ("C", "I")]
    inputs = [el.name for el in elements if el.kind in ("Se", "Sf")]
    outputs = [el.name for el in elements if el.kind in ("De", "Df")]
    n_z = 2 * len(bonds)
    E_rows, F_rows, G_rows = [], [], []
    R = np.zeros((len(states), n_z))
    H = np.zeros((len(outputs), n_z))

    def e(bond):
        return 2 * column[bond.name]

    def f(bond):
        return 2 * column[bond.name] + 1

    def into(bond, name):
        """+1 when *bond* points into element *name*, -1 when it leaves it."""
        return 1.0 if bond.head == name else -1.0

    def equation(terms, state=None, source=None):
        row = np.zeros(n_z)
        for col, c in terms:
            row[col] += c
        F_row, G_row = np.zeros(len(states)), np.zeros(len(inputs))
        if state is not None:
            F_row[states.index(state[0])] = state[1]
        if source is not None:
            G_row[inputs.index(source[0])] = source[1]
        E_rows.append(row)
        F_rows.append(F_row)
        G_rows.append(G_row)

    for el in elements:
        name, kind = el.name, el.kind
        attached = bg.bonds_of(name)
        if kind == "RField":
            # one linear equation per law, in each port's power-in variables (e, +-f)
            for row in _field_law_rows(el, bg):
                equation([(e(b) if var == "e" else f(b), c * (1.0 if var == "e" else into(b, name)))
                          for (port, var), c in row.items() for b in attached if b.port_at(name) == port])
            continue
        if kind not in LINEAR_KINDS:
            raise OracleError(f"element '{name}': type {kind} is outside the linear formulation")
        if kind in ("0", "1"):
            common, summed = (e, f) if kind == "0" else (f, e)
            first = attached[0]
            for other in attached[1:]:
                equation([(common(other), 1.0), (common(first), -1.0)])
            equation([(summed(b), into(b, name)) for b in attached])
            continue
        if kind in ("TF", "GY"):
            m = _linear_parameter(el, bg)
            ports = {b.port_at(name): b for b in attached}
            if sorted(ports) != ["1", "2"]:
                raise OracleError(f"element '{name}': two-port bonds at ports {sorted(ports)}, not '1' and '2'")
            b1, b2 = ports["1"], ports["2"]
            s1, s2 = into(b1, name), -into(b2, name)  # f1 flows in, f2 flows out
            if kind == "TF":
                equation([(e(b1), 1.0), (e(b2), -m)])
                equation([(f(b2), s2), (f(b1), -m * s1)])
            else:
                equation([(e(b1), 1.0), (f(b2), -m * s2)])
                equation([(e(b2), 1.0), (f(b1), -m * s1)])
            continue
        if len(attached) != 1:
            raise OracleError(f"element '{name}' of type {kind} takes 1 bond (got {len(attached)})")
        (b,) = attached
        sign = into(b, name)
        if kind == "R":
            equation([(e(b), 1.0), (f(b), -_linear_parameter(el, bg) * sign)])
        elif kind == "C":
            # e = q/c and dq/dt = f_in
            equation([(e(b), 1.0)], state=(f"q_{name}", -1.0 / _linear_parameter(el, bg)))
            R[states.index(f"q_{name}"), f(b)] = sign
        elif kind == "I":
            # f_in = p/i and dp/dt = e
            equation([(f(b), sign)], state=(f"p_{name}", -1.0 / _linear_parameter(el, bg)))
            R[states.index(f"p_{name}"), e(b)] = 1.0
        elif kind in ("Se", "Sf"):
            if el.attributes():
                raise OracleError(f"element '{name}': only plain sources (value = the input {name}) are linear here")
            if kind == "Se":
                equation([(e(b), 1.0)], source=(name, -1.0))
            else:
                equation([(f(b), -sign)], source=(name, -1.0))  # f_out = -f_in = u
        elif kind == "De":
            equation([(f(b), 1.0)])
            H[outputs.index(name), e(b)] = 1.0
        else:  # Df
            equation([(e(b), 1.0)])
            H[outputs.index(name), f(b)] = sign
    E = np.array(E_rows).reshape(len(E_rows), n_z)
    if E.shape[0] != n_z:
        raise OracleError(f"model {bg.name!r}: {E.shape[0]} equations for {n_z} bond variables")
    return LinearFormulation(
        tuple(b.name for b in bonds), tuple(states), tuple(inputs), tuple(outputs), E,
        np.array(F_rows).reshape(n_z, len(states)), np.array(G_rows).reshape(n_z, len(inputs)), R, H,
    )


def _field_law_rows(field, bg):
    """The laws of a linear R field as coefficients: one dict ``(port, "e" or "f") -> number`` per law.

    Each law ``lhs = rhs`` is read as ``lhs - rhs = 0`` in the local
    variables ``e_<port>``, ``f_<port>`` (parameters at their values); it
    must be linear and homogeneous in them, else :class:`OracleError`.
    """
    values = {sympy.Symbol(k): sympy.Float(v) for k, v in bg.parameters.items() if v is not None}
    local = {sympy.Symbol(f"{var}_{port}"): (port, var) for port in field.ports for var in ("e", "f")}
    rows = []
    for lhs, rhs in field.laws.items():
        residual = (sympy.Symbol(lhs) - rhs).xreplace(values)
        row = {}
        for sym, key in local.items():
            c = sympy.diff(residual, sym)
            if c.free_symbols:
                raise OracleError(f"element '{field.name}': law for {lhs} is not linear with numeric coefficients")
            if c != 0:
                row[key] = float(c)
        if residual.xreplace({sym: 0 for sym in local}) != 0:
            raise OracleError(f"element '{field.name}': law for {lhs} is not homogeneous")
        rows.append(row)
    return rows


# ---------------------------------------------------------------- random models


def two_port_ports_are_free():
    """True when a TF may take both bonds pointing in (``head_port="2"`` accepted).

    Examples
    --------
    >>> isinstance(two_port_ports_are_free(), bool)
    True
    """
    bg = BondGraph("probe")
    bg.add(make_element("1", "A"), make_element("1", "B"), make_element("TF", "T"))
    try:
        bg.connect("A", "T")
        bond = bg.connect("B", "T", head_port="2")
    except ModelError:
        return False
    return bond.port_at("T") == "2"


@dataclasses.dataclass
class DrawnModel:
    """A random bond graph with the sources and detectors worth inverting.

    Attributes
    ----------
    bg : BondGraph
    sources, detectors : list of str
        Element names (a plain source's name is its input signal).
    distance : int
        Junctions on the main path from the first source to the first
        detector (each holds a storage element).
    """

    bg: BondGraph
    sources: list
    detectors: list
    distance: int = 0


class _Builder:
    """Collects elements and bonds while a strategy draws a model."""

    def __init__(self, draw, *, free_ports, random_directions=True):
        self.draw = draw
        self.free_ports = free_ports
        self.random_directions = random_directions
        self.elements = []          # (kind, name, attributes)
        self.bonds = []             # (tail, head, tail_port, head_port)
        self.parameters = {}
        self.count = {}
        self.storage = 0

    def fresh(self, kind):
        self.count[kind] = self.count.get(kind, 0) + 1
        prefix = {"0": "Z", "1": "J"}.get(kind, kind)
        return f"{prefix}{self.count[kind]}"

    def parameter(self, name, value):
        """Declare a parameter, nudged so that no two parameters of a model are equal.

        Hypothesis likes the ends of a range, and equal parameters make
        degenerate models (a cancelled pole, a zero denominator such as
        ``1 - I5/I3``) that prove nothing; each parameter is scaled by a
        distinct factor in [1, 1.1) (golden-ratio steps).
        """
        serial = len(self.parameters) + 1
        self.parameters[name] = round(value * (1.0 + 0.1 * ((serial * 0.6180339887) % 1.0)), 6)

    def add(self, kind, value=None, **attributes):
        name = self.fresh(kind)
        if value is not None:
            self.parameter(name, value)
        if kind in ("C", "I"):
            self.storage += 1
        self.elements.append((kind, name, attributes))
        return name

    def bond(self, a, b, *, tail_port=None, head_port=None):
        """A bond ``a -> b``, or ``b -> a`` if a random direction is drawn."""
        if not self.random_directions or self.draw(st.booleans()):
            self.bonds.append((a, b, tail_port, head_port))
        else:
            self.bonds.append((b, a, head_port, tail_port))

    def two_port(self, kind, a, b, value):
        """``a -- kind -- b``: ports 1 at a, 2 at b, bonds drawn in random directions if allowed."""
        name = self.add(kind, value)
        if self.free_ports:
            self.bond(a, name, head_port="1")
            self.bond(name, b, tail_port="2")
        elif not self.random_directions or self.draw(st.booleans()):
            self.bonds.append((a, name, None, None))
            self.bonds.append((name, b, None, None))
        else:
            self.bonds.append((b, name, None, None))
            self.bonds.append((name, a, None, None))
        return name

    def leaf(self, kind, junction, value=None, **attributes):
        """An element on *junction*; its bond points into it (out of it for a source) or randomly."""
        name = self.add(kind, value, **attributes)
        if kind in ("Se", "Sf"):
            self.bond(name, junction)
        else:
            self.bond(junction, name)
        return name

    def build(self, title):
        bg = BondGraph(title, parameters=self.parameters)
        for kind, name, attributes in self.elements:
            bg.add(make_element(kind, name, **attributes))
        for tail, head, tail_port, head_port in self.bonds:
            bg.connect(tail, head, tail_port=tail_port, head_port=head_port)
        return bg


_VALUE = st.floats(0.5, 2.0, allow_nan=False, allow_infinity=False).map(lambda v: round(v, 3))


def _storage_for(kind):
    """The storage element a junction leaves in integral causality on a path (I on 1, C on 0)."""
    return "I" if kind == "1" else "C"


@st.composite
def linear_models(draw, *, max_storage=12, n_sources=(1, 2), n_detectors=(1, 3), random_directions=True):
    """Random linear bond graphs built around a long path from a source to a detector.

    The main path is a chain of junctions alternating 1 and 0 (the kind
    kept across a GY), each with the storage element it leaves integral (a
    ladder of masses and springs, of inductors and capacitors); links are
    plain bonds, TF or GY, or a spring and a damper in parallel (a
    0-junction to a 1-junction holding a C and an R, or the dual).  Side
    branches add compliant and inertial elements off the path (zero
    dynamics), dampers are sprinkled on, and some draws add two inertias in
    series or put an effort source on a capacitor's 0-junction (derivative
    causality).  Every bond direction is drawn at random, unless
    *random_directions* is false: then bonds point along the path, into
    passive elements and out of sources.  TF and GY bonds take explicit
    ports (and random directions) when :func:`two_port_ports_are_free`.

    Parameters
    ----------
    max_storage : int
        At most this many C and I elements.
    n_sources, n_detectors : (int, int)
        Ranges of the numbers of sources and detectors.  With two sources,
        the path is split into two stretches, each from a source to a
        detector, so that two disjoint causal paths usually exist.
    random_directions : bool

    Returns
    -------
    DrawnModel
        The first source at the start of the path (mostly), the first
        detector two or more junctions along it.
    """
    b = _Builder(draw, free_ports=two_port_ports_are_free(), random_directions=random_directions)
    length = draw(st.integers(3 if n_sources[0] > 1 else 2, 6))
    first = draw(st.sampled_from(("1", "0")))
    path = []
    kind = first
    for k in range(length):
        link = draw(st.sampled_from(("bond", "bond", "bond", "TF", "GY", "parallel"))) if k else None
        if link in ("GY", "parallel"):
            # a gyrator swaps effort and flow, and the parallel coupling below
            # sits between junctions of one kind: the path keeps the kind
            kind = "0" if kind == "1" else "1"
        j = b.add(kind)
        path.append(j)
        if k:
            previous = path[k - 1]
            if link == "TF":
                b.two_port("TF", previous, j, draw(_VALUE))
            elif link == "GY":
                b.two_port("GY", previous, j, draw(_VALUE))
            elif link == "parallel" and b.storage + 2 <= max_storage:
                # spring || damper between two masses: 1 -> 0 (node) -> 1 (C, R) and node -> 1;
                # its dual (inertia || damper between two 0-junctions) when the path is at a 0
                node = b.add("0" if kind == "1" else "1")
                coupling = b.add(kind)
                b.leaf("C" if kind == "1" else "I", coupling, draw(_VALUE))
                b.leaf("R", coupling, draw(_VALUE))
                b.bond(previous, node)
                b.bond(node, coupling)
                b.bond(node, j)
            else:
                b.bond(previous, j)
        if b.storage < max_storage:
            b.leaf(_storage_for(kind), j, draw(_VALUE))
        else:  # no storage left: a damper keeps the junction connected
            b.leaf("R", j, draw(_VALUE))
        if draw(st.integers(0, 3)) == 0:
            b.leaf("R", j, draw(_VALUE))
        kind = "0" if kind == "1" else "1"
    # side branches off the path: compliant or inertial elements, zero dynamics
    for _ in range(draw(st.integers(0, 3))):
        if b.storage >= max_storage:
            break
        at = draw(st.sampled_from(path))
        at_kind = next(k for k, n, _ in b.elements if n == at)
        other = "0" if at_kind == "1" else "1"
        branch = b.add(other)
        b.bond(at, branch)
        b.leaf(_storage_for(other), branch, draw(_VALUE))
        if draw(st.booleans()):
            b.leaf("R", branch, draw(_VALUE))
        if draw(st.booleans()) and b.storage < max_storage:
            b.leaf(_storage_for(at_kind), branch, draw(_VALUE))
    # derivative causality in some draws
    if draw(st.integers(0, 3)) == 0 and b.storage < max_storage:
        at = draw(st.sampled_from(path))
        at_kind = next(k for k, n, _ in b.elements if n == at)
        b.leaf(_storage_for(at_kind), at, draw(_VALUE))
    # sources at the start, detectors along the path
    kind_of = {n: k for k, n, _ in b.elements}

    def source_at(j):
        friendly = "Se" if kind_of[j] == "1" else "Sf"
        if draw(st.integers(0, 5)) == 0:  # Se on a 0-junction with a C: derivative causality
            friendly = "Sf" if friendly == "Se" else "Se"
        return b.leaf(friendly, j)

    def detector_at(j):
        return b.leaf("Df" if kind_of[j] == "1" else "De", j)

    n_src = draw(st.integers(n_sources[0], n_sources[1]))
    n_det = draw(st.integers(n_detectors[0], n_detectors[1]))
    if n_src > 1 and len(path) >= 3:
        # two sources with their detectors on separate stretches of the path
        # (0 < k1 < j <= k2), so that two disjoint causal paths often exist
        k1 = draw(st.integers(1, len(path) - 2))
        j = draw(st.integers(k1 + 1, len(path) - 1))
        k2 = draw(st.integers(j, len(path) - 1))
        start, target = path[0], path[k1]
        sources = [source_at(start), source_at(path[j])]
        detectors = [detector_at(target)]
        if n_det > 1:
            detectors.append(detector_at(path[k2]))
    else:
        start = path[0] if draw(st.integers(0, 4)) else draw(st.sampled_from(path))
        sources = [source_at(start)]
        if n_src > 1:
            sources.append(source_at(draw(st.sampled_from([j for j in path if j != start]))))
        far = [j for j in path[2:] if j != start] or [j for j in path if j != start]
        target = draw(st.sampled_from(far))
        detectors = [detector_at(target)]
    while len(detectors) < n_det:
        detectors.append(detector_at(draw(st.sampled_from(path))))
    bg = b.build("random_linear")
    distance = abs(path.index(target) - path.index(start))
    return DrawnModel(bg, sources, detectors, distance=distance)


# nonlinear laws: keyword arguments of the element, with {a}, {b} its parameters, {x} its state
_NONLINEAR_LAWS = {
    "C": [{"law": "e = q/{a}"}, {"law": "e = q**3/{a} + q/{a}"},
          # rate form with the effort as state: a capacitance growing with the effort
          {"state": "{x}", "rate": "f/({a}*(1 + {x}**2))", "output": "{x}"}],
    "I": [{"law": "f = p/{a}"},
          {"state": "{x}", "rate": "e/({a}*(1 + {b}*{x}**2))", "output": "{x}"}],
    "R": [{"law": "e = {a}*f"}, {"law": "e = {a}*f + {b}*f**3"}, {"law": "f = e/{a} + {b}*e**3"}],
}


@st.composite
def nonlinear_models(draw, *, random_directions=True):
    """Small random nonlinear bond graphs: 2-4 storage elements on a chain, random directions.

    Laws are drawn from linear and cubic springs (``e = q**3/c + q/c``),
    capacitors and inertias in rate form with their output as state
    (``dx/dt = f/(c (1 + x**2))``: nothing to invert when the inverse puts
    them in derivative causality), linear inertias (``f = p/m``) and cubic
    dampers (``e = r*f + r3*f**3`` or ``f = e/r + g*e**3``, the form the
    junction's causality evaluates): smooth laws, so that every derivative
    an inverse needs exists.  One source at the start of the chain, one
    detector at its end or before.  *random_directions* as in
    :func:`linear_models`.

    Returns
    -------
    DrawnModel
    """
    b = _Builder(draw, free_ports=two_port_ports_are_free(), random_directions=random_directions)
    n_storage = draw(st.integers(2, 4))
    kind = draw(st.sampled_from(("1", "0")))
    path = []

    def law_leaf(element_kind, junction, forms=None):
        form = draw(st.sampled_from(forms or _NONLINEAR_LAWS[element_kind]))
        name = f"{element_kind}{b.count.get(element_kind, 0) + 1}"
        names = {"a": f"a_{name}", "b": f"b_{name}", "x": f"x_{name}"}
        text = "".join(form.values())
        for key in "ab":
            if "{" + key + "}" in text:
                b.parameter(names[key], draw(_VALUE))
        return b.leaf(element_kind, junction, **{k: v.format(**names) for k, v in form.items()})

    # on the path, storage elements end in derivative causality in the
    # inverse, where an energy-form cubic law would have to be solved for q:
    # mostly the rate forms there, the cubic springs on a side branch
    linear_c, cubic_c, rate_c = _NONLINEAR_LAWS["C"]
    linear_r, cubic_r, dual_cubic_r = _NONLINEAR_LAWS["R"]

    def cubic_r_for(junction):
        """The cubic law in the form the junction's causality evaluates (f given on a 1-junction)."""
        return cubic_r if next(k for k, n, _ in b.elements if n == junction) == "1" else dual_cubic_r
    on_path = {"C": [linear_c, rate_c, rate_c], "I": _NONLINEAR_LAWS["I"]}
    while b.storage < n_storage - 1 or not path:
        j = b.add(kind)
        if path:
            if draw(st.integers(0, 4)) == 0:
                b.two_port("TF", path[-1], j, draw(_VALUE))
            else:
                b.bond(path[-1], j)
        path.append(j)
        law_leaf(_storage_for(kind), j, on_path[_storage_for(kind)])
        if draw(st.booleans()):
            # a cubic damper on the path must often be solved for f: mostly linear there
            law_leaf("R", j, [linear_r, linear_r, cubic_r_for(j)])
        kind = "0" if kind == "1" else "1"
    if draw(st.booleans()):
        # a side branch: a cubic spring (or a nonlinear inertia) off the path, zero dynamics
        at = draw(st.sampled_from(path))
        other = "1" if next(k for k, n, _ in b.elements if n == at) == "0" else "0"
        branch = b.add(other)
        b.bond(at, branch)
        law_leaf(_storage_for(other), branch, [cubic_c] if other == "0" else None)
        law_leaf("R", branch, [cubic_r_for(branch)])
    else:
        j = b.add(kind)
        b.bond(path[-1], j)
        path.append(j)
        law_leaf(_storage_for(kind), j, on_path[_storage_for(kind)])
    kind_of = {n: k for k, n, _ in b.elements}
    source = b.leaf("Se" if kind_of[path[0]] == "1" else "Sf", path[0])
    # the detector anywhere after the source: inside the chain, the storage
    # beyond it is zero dynamics that the states before it depend on
    end = path[-2] if len(path) > 2 and draw(st.booleans()) else path[-1]
    detector = b.leaf("Df" if kind_of[end] == "1" else "De", end)
    return DrawnModel(b.build("random_nonlinear"), [source], [detector], distance=path.index(end))


# ---------------------------------------------------------------- invariant zeros


def invariant_zeros(formulation, inputs, outputs):
    """Finite zeros of the Rosenbrock system matrix of a square choice of inputs and outputs.

    The unknowns are the bond variables, the states and the chosen inputs;
    the equations are the formulation's with the chosen outputs set to zero
    (the other sources at zero).  The values of ``s`` at which that square
    pencil is singular are the invariant zeros: for an invertible choice,
    the eigenvalues of the zero dynamics.

    Parameters
    ----------
    formulation : LinearFormulation
    inputs, outputs : sequence of str
        As many sources as detectors.

    Returns
    -------
    numpy.ndarray of complex

    Examples
    --------
    >>> from bondgraph import BondGraph, Se, I, C, R, OneJunction, Df
    >>> bg = BondGraph("msd", parameters={"m": 1.0, "k": 0.5, "b": 2.0})
    >>> bg.add(Se("F"), OneJunction("J"), I("m"), C("k"), R("b"), Df("v"))
    >>> for a, b in [("F", "J"), ("J", "m"), ("J", "k"), ("J", "b"), ("J", "v")]: _ = bg.connect(a, b)
    >>> np.round(invariant_zeros(linear_formulation(bg), ["F"], ["v"]), 9).tolist()   # v/F = s/(m s^2 + b s + 1/k)
    [0j]
    """
    cols = formulation._columns(inputs, formulation.inputs, "input")
    rows = formulation._columns(outputs, formulation.outputs, "output")
    if len(cols) != len(rows):
        raise OracleError(f"{len(cols)} inputs for {len(rows)} outputs: the system matrix is not square")
    n_z, n_x, m = formulation.E.shape[1], len(formulation.states), len(cols)
    P0 = np.zeros((n_z + n_x + m, n_z + n_x + m))
    P0[:n_z, :n_z] = formulation.E
    P0[:n_z, n_z:n_z + n_x] = formulation.F
    P0[:n_z, n_z + n_x:] = formulation.G[:, cols]
    P0[n_z:n_z + n_x, :n_z] = formulation.R
    P0[n_z + n_x:, :n_z] = formulation.H[rows, :]
    B = np.zeros_like(P0)
    B[n_z:n_z + n_x, n_z:n_z + n_x] = np.eye(n_x)
    alpha, beta = scipy.linalg.eig(P0, B, right=False, homogeneous_eigvals=True)
    finite = np.abs(beta) > 1e-9 * np.abs(alpha)
    return alpha[finite] / beta[finite]


# ---------------------------------------------------------------- fields on the path


def _path_junction_bonds(bg, source, detector):
    """Bonds joining two junctions on a shortest element path from *source* to *detector*."""
    import networkx as nx

    junction = {n for n, el in bg.elements.items() if el.kind in ("0", "1")}
    try:
        nodes = nx.shortest_path(bg.graph.to_undirected(as_view=True), source, detector)
    except nx.NetworkXNoPath:
        return []
    pairs = {frozenset(p) for p in zip(nodes, nodes[1:]) if set(p) <= junction}
    return [b for b in bg.bonds.values() if frozenset((b.tail, b.head)) in pairs]


@st.composite
def linear_models_with_fields(draw, *, max_storage=8, n_sources=(1, 1), n_detectors=(1, 1)):
    """Random linear models with an R field (a pipe, a leaky line) on the path of the first source.

    A model of :func:`linear_models` has one bond between two junctions on
    the path from its first source to its first detector replaced by a
    linear R field: each port imposes what its junction leaves free (a flow
    on a 0-junction, an effort on a 1-junction) as a combination, with
    random coefficients, of what both ports receive (a hybrid conductance /
    impedance matrix, not symmetric); in some draws a third port leaks to a
    compliance off the path (zero dynamics).  Bond directions and which
    port meets which junction are random.  Draws whose forward causality
    conflicts are rejected.

    Returns
    -------
    DrawnModel
    """
    from hypothesis import assume

    from bondgraph import RField, assign_causality
    from bondgraph.exceptions import CausalityError

    drawn = draw(linear_models(max_storage=max_storage, n_sources=n_sources, n_detectors=n_detectors))
    bg = drawn.bg
    candidates = _path_junction_bonds(bg, drawn.sources[0], drawn.detectors[0])
    assume(candidates)
    bond = draw(st.sampled_from(candidates))
    bg.remove(bond.name)
    first, second = (bond.tail, bond.head) if draw(st.booleans()) else (bond.head, bond.tail)
    ends = [(first, "a"), (second, "b")]
    if draw(st.integers(0, 2)) == 0:
        bg.add(make_element("0", "Zleak"), make_element("C", "Cleak"))
        bg.add_parameter("Cleak", draw(_VALUE))
        bg.connect("Zleak", "Cleak")
        ends.append(("Zleak", "c"))
    kind = {n: el.kind for n, el in bg.elements.items()}
    imposed = {port: ("f" if kind[j] == "0" else "e") for j, port in ends}
    laws = {}
    for j, port in ends:
        out, terms = imposed[port], []
        for _, other in ends:
            received = "e" if imposed[other] == "f" else "f"
            name = f"g_{port}{other}"
            value = draw(_VALUE) * (1 if other == port or draw(st.booleans()) else -1)
            bg.add_parameter(name, value)
            terms.append(f"{name}*{received}_{other}")
        laws[f"{out}_{port}"] = " + ".join(terms)
    bg.add(RField("pipe", ports=[p for _, p in ends], laws=laws))
    for j, port in ends:
        if draw(st.booleans()):
            bg.connect(j, "pipe", head_port=port)
        else:
            bg.connect("pipe", j, tail_port=port)
    try:
        assign_causality(bg)
    except CausalityError:
        assume(False)
    return DrawnModel(bg, drawn.sources, drawn.detectors, distance=drawn.distance)


# ---------------------------------------------------------------- derivative-causality loops


@st.composite
def linear_models_with_derivative_loops(draw, *, random_directions=True):
    """Random linear chains whose inverse has derivative causality in a loop, often nested.

    A chain of junctions of one kind (1: masses, or 0: capacitor nodes),
    each with its storage element, joined by links of the other kind that
    hold a storage element each (springs, or inductors); the detector sits
    at the first node, the source at the last, so that the inversion puts
    the chain in derivative causality.  One link is doubled (two springs
    side by side, two inductors in parallel): the inversion takes one
    into derivative causality and leaves the other integral, whose rate
    then needs its own (a derivative-causality loop).  Links farther from
    the detector may hold a storage element of the node kind (an inertia on
    a spring's node, a capacitor in series with an inductor), whose rate
    needs the *second* derivative of the loop's state (nested derivative
    causality); some links end in a transformer, some nodes hold a damper.
    Bond directions are random unless *random_directions* is false.

    Returns
    -------
    DrawnModel
    """
    from hypothesis import assume

    from bondgraph import assign_causality
    from bondgraph.exceptions import CausalityError

    b = _Builder(draw, free_ports=two_port_ports_are_free(), random_directions=random_directions)
    kind = draw(st.sampled_from(("1", "0")))
    other = "0" if kind == "1" else "1"
    nodes = [b.add(kind) for _ in range(draw(st.integers(3, 4)))]
    for node in nodes:
        b.leaf(_storage_for(kind), node, draw(_VALUE))
        if draw(st.integers(0, 3)) == 0:
            b.leaf("R", node, draw(_VALUE))
    doubled = draw(st.integers(0, len(nodes) - 3))
    for k in range(len(nodes) - 1):
        for _ in range(2 if k == doubled else 1):
            link = b.add(other)
            b.bond(nodes[k], link)
            if draw(st.integers(0, 4)) == 0:
                b.two_port("TF", link, nodes[k + 1], draw(_VALUE))
            else:
                b.bond(link, nodes[k + 1])
            b.leaf(_storage_for(other), link, draw(_VALUE))
            if k > doubled and draw(st.integers(0, 2)):
                b.leaf(_storage_for(kind), link, draw(_VALUE))
    detector = b.leaf("Df" if kind == "1" else "De", nodes[0])
    source = b.leaf("Se" if kind == "1" else "Sf", nodes[-1])
    bg = b.build("random_derivative_loops")
    try:
        assign_causality(bg)
    except CausalityError:
        assume(False)
    return DrawnModel(bg, [source], [detector], distance=len(nodes) - 1)
