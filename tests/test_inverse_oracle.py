"""The toolkit's forward and inverse models against an independent formulation.

Two routes that share no code with the toolkit's derivation:

* linear models: the acausal formulation of :mod:`tests.oracle` gives the
  transfer matrix ``G(s)``; the toolkit's state equations must give the same
  ``C (sI - A)^-1 B + D``, and its inverse models, turned into transfer
  functions through their zero dynamics, must give ``G(s)^-1``;
* nonlinear models: output derivatives computed here by Lie differentiation
  of the forward state equations are fed to the inverse model, which must
  give back the input.

Random models come from the strategies of :mod:`tests.oracle`, with bonds in
every direction (passive elements at a bond's tail, sources receiving
power), long paths, zero dynamics and derivative causality.
"""

import collections
import itertools
import pathlib

import numpy as np
import pytest
import sympy
from hypothesis import HealthCheck, Phase, assume, given, note, settings
from hypothesis import strategies as st

import inversion
from bondgraph import (
    C, GY, TF, BondGraph, De, Df, I, OneJunction, R, Se, Sf, ZeroJunction, state_equations,
)
from bondgraph.elements import t
from bondgraph.exceptions import InversionError, LawInversionError, NotInvertibleError
from bondgraph.io import load

from .oracle import (
    OracleError,
    linear_formulation,
    linear_models,
    linear_models_with_derivative_loops,
    nonlinear_models,
    two_port_ports_are_free,
)

EXAMPLES = sorted((pathlib.Path(__file__).resolve().parent.parent / "examples").glob("*.toml"))
#: Relative agreement asked of two routes to the same transfer matrix.
RTOL = 1e-8
#: Random frequencies per model: complex numbers in an annulus around the origin.
N_FREQUENCIES = 3


# ------------------------------------------------------------------ the toolkit as transfer matrices


def parameter_values(bg):
    return {sympy.Symbol(k): float(v) for k, v in bg.parameters.items() if v is not None}


_NUMPY_FUNCTIONS = {sympy.Abs: np.abs, sympy.sign: np.sign, sympy.exp: np.exp, sympy.log: np.log,
                    sympy.sin: np.sin, sympy.cos: np.cos, sympy.tanh: np.tanh}


def evaluate(expr, values):
    """Value of a sympy expression, with *values* (atoms -> numbers or arrays) put in.

    A plain walk over the expression tree with numpy arithmetic (shared
    subtrees computed once): far cheaper than substituting floats into a
    large expression or printing it for ``lambdify``.
    """
    memo = {}

    def walk(node):
        if node in values:
            return values[node]
        if node in memo:
            return memo[node]
        if node.is_Number or node is sympy.I:
            out = complex(node) if node is sympy.I or not node.is_real else float(node)
        elif node.is_Add:
            out = sum(walk(a) for a in node.args)
        elif node.is_Mul:
            out = 1.0
            for a in node.args:
                out = out * walk(a)
        elif node.is_Pow:
            base, exponent = walk(node.args[0]), walk(node.args[1])
            out = base ** exponent if not isinstance(exponent, float) or exponent != int(exponent) \
                else base ** int(exponent)
        elif node.func in _NUMPY_FUNCTIONS:
            out = _NUMPY_FUNCTIONS[node.func](walk(node.args[0]))
        elif node.is_Atom or isinstance(node, (sympy.Derivative, sympy.core.function.AppliedUndef)):
            raise AssertionError(f"no value for {node} (in {str(expr)[:200]})")
        else:  # anything else on scalars (DiracDelta, Piecewise, ...): let sympy evaluate it
            args = [a if not isinstance(a, sympy.Expr) or a.is_Integer else sympy.sympify(walk(a))
                    for a in node.args]
            out = complex(node.func(*args).evalf())
        memo[node] = out
        return out

    return walk(sympy.sympify(expr))


def linear_map(exprs, atoms, values, where, *, seed=0):
    """The matrix of *exprs* in *atoms*, asserting they are linear and homogeneous in them.

    Each expression (parameters at their *values*) is evaluated at zero, at
    each unit vector and at a random point, all at once: the first must
    vanish, the next give the columns, the last checks linearity.
    """
    n = len(atoms)
    point = np.random.default_rng(seed).uniform(-1.0, 1.0, n)
    probes = np.vstack([np.zeros(n), np.eye(n), point]).T if n else np.zeros((0, 1))
    known = dict(values)
    known.update({a: probes[i] for i, a in enumerate(atoms)})
    out = np.zeros((len(exprs), n), dtype=complex)
    for row, e in enumerate(exprs):
        v = np.broadcast_to(np.asarray(evaluate(e, known), dtype=complex), (n + 2,))
        at_zero, columns, at_point = v[0], v[1:n + 1] - v[0], v[-1]
        scale = max(np.abs(columns).max(initial=0.0), abs(at_point), 1.0)
        assert abs(at_zero) <= 1e-12 * scale, f"{where}: {e} is not homogeneous in {atoms}"
        assert abs(at_point - columns @ point) <= 1e-9 * scale, f"{where}: {e} is not linear in {atoms}"
        out[row] = columns
    return out


def time_derivative_order(derivative):
    return int(sum(count for variable, count in derivative.variable_count if variable == t))


class StateSpace:
    """``dx/dt = A x + sum_k B_k u^(k)``, ``y = C x + sum_k D_k u^(k)`` from the toolkit's equations.

    Input derivatives appear when derivative causality is driven by a
    source; sources not in *inputs* are held at zero.
    """

    def __init__(self, bg, inputs, outputs):
        eqs = state_equations(bg)
        assert eqs.explicit, f"state equations of {bg.name!r} are implicit"
        values = parameter_values(bg)
        self.states = list(eqs.states)
        signals = {u.name: u for u in eqs.inputs}
        rows = list(eqs.rhs) + [eqs.outputs[name] for name in outputs]
        columns = {(name, 0): signals[name] for name in inputs}
        for name, u in signals.items():
            if name not in inputs:
                values[u] = 0.0
        for row in rows:
            for d in row.atoms(sympy.Derivative):
                name = d.expr.func.__name__
                if name in inputs:
                    columns.setdefault((name, time_derivative_order(d)), d)
                else:
                    values[d] = 0.0
        keys = list(columns)
        matrix = linear_map(rows, self.states + [columns[k] for k in keys], values, f"model {bg.name!r}")
        n = len(self.states)
        self.A, self.C = matrix[:n, :n], matrix[n:, :n]
        self.B, self.D = {}, {}
        for j, (name, k) in enumerate(keys):
            for target, part in ((self.B, matrix[:n]), (self.D, matrix[n:])):
                target.setdefault(k, np.zeros((part.shape[0], len(inputs)), dtype=complex))
                target[k][:, inputs.index(name)] += part[:, n + j]

    def transfer(self, s):
        n = len(self.states)
        B = sum(s**k * Bk for k, Bk in self.B.items())
        D = sum(s**k * Dk for k, Dk in self.D.items())
        if n == 0:
            return D
        return self.C @ np.linalg.solve(s * np.eye(n) - self.A, B) + D


class InverseTransfer:
    """An inverse model as a transfer matrix ``U(s) = H(s) Y(s)`` (zero initial zero dynamics).

    ``u = Cz z + sum_k D_k y^(k)``, ``dz/dt = Az z + sum_k B_k y^(k)`` give
    ``H(s) = Cz (sI - Az)^-1 B(s) + D(s)``.  The zero-dynamics states are the
    keys of ``inv.zero_dynamics``, the output derivatives the ``Derivative``
    atoms of ``inv.output_functions`` (never found by name); sources in
    *others* are held at zero.
    """

    def __init__(self, inv, inputs, others=()):
        values = parameter_values(inv.graph)
        funcs = [inv.output_functions[o] for o in inv.outputs]
        zs = list(inv.zero_dynamics)
        exprs = [inv.inputs[u] for u in inputs] + [inv.zero_dynamics[z] for z in zs]
        for name in others:
            values[sympy.Symbol(name)] = 0.0
            values[sympy.Function(name)(t)] = 0.0
        atoms = {(j, 0): f for j, f in enumerate(funcs)}
        for e in exprs:
            for d in e.atoms(sympy.Derivative):
                if d.expr in funcs:
                    atoms[(funcs.index(d.expr), time_derivative_order(d))] = d
                elif d.expr.func.__name__ in others:
                    values[d] = 0.0
        keys = list(atoms)
        self.order = max(k for _, k in keys)
        matrix = linear_map(exprs, [atoms[k] for k in keys] + zs, values, f"inverse of {inv.graph.name!r}")
        n_u, n_y, n_z = len(inputs), len(funcs), len(zs)
        self.Cz, self.Az = matrix[:n_u, len(keys):], matrix[n_u:, len(keys):]
        self.D = collections.defaultdict(lambda: np.zeros((n_u, n_y), dtype=complex))
        self.B = collections.defaultdict(lambda: np.zeros((n_z, n_y), dtype=complex))
        for col, (j, k) in enumerate(keys):
            self.D[k][:, j] += matrix[:n_u, col]
            self.B[k][:, j] += matrix[n_u:, col]
        self.n_z = n_z

    def transfer(self, s):
        D = sum(s**k * Dk for k, Dk in self.D.items())
        if not self.n_z:
            return D
        B = sum(s**k * Bk for k, Bk in self.B.items())
        return self.Cz @ np.linalg.solve(s * np.eye(self.n_z) - self.Az, B) + D


def frequencies(seed, n=N_FREQUENCIES):
    """Random complex frequencies (deterministic in *seed*) in an annulus around the origin."""
    rng = np.random.default_rng(seed)
    return rng.uniform(0.3, 3.0, n) * np.exp(1j * rng.uniform(0.0, 2.0 * np.pi, n))


def assert_close(got, want, what, rtol=RTOL):
    """Entry-wise agreement relative to the largest entry of *want*."""
    got, want = np.atleast_2d(got), np.atleast_2d(want)
    scale = max(np.abs(want).max(), 1e-300)
    assert got.shape == want.shape and np.all(np.abs(got - want) <= rtol * scale), (
        f"{what}:\n toolkit {got}\n oracle  {want}"
    )


def assert_forward_agrees(bg, inputs, outputs, seed=0):
    """The toolkit's state equations and the oracle give the same G(s)."""
    oracle = linear_formulation(bg)
    model = StateSpace(bg, list(inputs), list(outputs))
    for s in frequencies(seed):
        assert_close(model.transfer(s), oracle.transfer(s, inputs, outputs),
                     f"G({s:.3g}) of {bg.name!r} from {inputs} to {outputs}")


def assert_inverse_agrees(inv, inputs, others=(), seed=0):
    """The inverse model's transfer matrix is the inverse of the oracle's G(s)."""
    oracle = linear_formulation(inv.graph)
    inverse = InverseTransfer(inv, list(inputs), others)
    for s in frequencies(seed):
        G = oracle.transfer(s, inputs, inv.outputs)
        assert_close(inverse.transfer(s), np.linalg.inv(G),
                     f"inverse of {inv.graph.name!r} ({inputs} from {inv.outputs}) at s = {s:.3g}")
    return inverse


def describe(bg):
    return "\n".join([str(bg)] + [f"  {b.name}: {b.tail}[{b.tail_port}] -> {b.head}[{b.head_port}]"
                                   for b in bg.bonds.values()])


# ------------------------------------------------------------------ the oracle itself


def rc(*, capacitor_bond="in", R1=2.0, C1=0.5):
    """``Se u -> 1 J (R1) -> 0 K (C1, De v)``; ``capacitor_bond="out"`` draws ``C1 -> K``."""
    bg = BondGraph("rc", parameters={"R1": R1, "C1": C1})
    bg.add(Se("u"), OneJunction("J"), R("R1"), ZeroJunction("K"), C("C1"), De("v"))
    bg.connect("u", "J")
    bg.connect("J", "R1")
    bg.connect("J", "K")
    if capacitor_bond == "in":
        bg.connect("K", "C1")
    else:
        bg.connect("C1", "K")
    bg.connect("K", "v")
    return bg


def msd(*, reverse=()):
    """``Se F -> 1 J (I m, C k, R b, Df v)``; bonds to the elements in *reverse* point to J."""
    bg = BondGraph("msd", parameters={"m": 1.5, "k": 0.8, "b": 0.3})
    bg.add(Se("F"), OneJunction("J"), I("m"), C("k"), R("b"), Df("v"))
    bg.connect("F", "J")
    for name in ("m", "k", "b", "v"):
        if name in reverse:
            bg.connect(name, "J")
        else:
            bg.connect("J", name)
    return bg


@pytest.mark.parametrize("capacitor_bond", ["in", "out"])
def test_oracle_rc_circuit_is_a_first_order_lag(capacitor_bond):
    oracle = linear_formulation(rc(capacitor_bond=capacitor_bond))
    for s in frequencies(1):
        assert oracle.transfer(s, ["u"], ["v"])[0, 0] == pytest.approx(1 / (1 + 2.0 * 0.5 * s), rel=1e-12)
    assert oracle.natural_frequencies() == pytest.approx([-1.0], rel=1e-12)


@pytest.mark.parametrize("reverse", [(), ("m",), ("k", "b"), ("m", "k", "b")])
def test_oracle_mass_spring_damper_is_a_second_order_admittance(reverse):
    m, k, b = 1.5, 0.8, 0.3   # C "k" is a compliance: e = q/k
    oracle = linear_formulation(msd(reverse=reverse))
    for s in frequencies(2):
        assert oracle.transfer(s, ["F"], ["v"])[0, 0] == pytest.approx(1 / (m * s + b + 1 / (k * s)), rel=1e-12)
    poles = np.sort_complex(oracle.natural_frequencies())
    assert poles == pytest.approx(np.sort_complex(np.roots([m, b, 1 / k])), rel=1e-12)


def test_oracle_flow_detector_measures_the_flow_into_it():
    G = linear_formulation(msd(reverse=("v",))).transfer(0.5 + 1j, ["F"], ["v"])
    assert G[0, 0] == pytest.approx(-1 / (1.5 * (0.5 + 1j) + 0.3 + 1 / (0.8 * (0.5 + 1j))), rel=1e-12)


@pytest.mark.parametrize("kind", ["TF", "GY"])
@pytest.mark.parametrize("source", ["Se", "Sf"])
def test_oracle_two_ports_in_closed_form(kind, source):
    """``u -> 1 J0 (R1) -> X -> 1 J1 (I1, Df v)``: the closed form of the two-port's law."""
    m, r, i = 2.0, 0.5, 4.0
    bg = BondGraph("two_port", parameters={"X": m, "R1": r, "I1": i})
    bg.add(Se("u") if source == "Se" else Sf("u"), OneJunction("J0"), R("R1"),
           TF("X") if kind == "TF" else GY("X"), OneJunction("J1"), I("I1"), Df("v"))
    for a, b in [("u", "J0"), ("J0", "R1"), ("J0", "X"), ("X", "J1"), ("J1", "I1"), ("J1", "v")]:
        bg.connect(a, b)
    s = 0.4 + 0.9j
    G = linear_formulation(bg).transfer(s, ["u"], ["v"])[0, 0]
    if source == "Sf":
        # the source's flow is f1; TF: v = m f1; GY: e2 = m f1 drives I1
        want = m if kind == "TF" else m / (i * s)
    elif kind == "TF":
        # e1 = u - r f1, f1 = v/m, e2 = e1/m = i s v
        want = 1 / (i * s * m + r / m)
    else:
        # e1 = m v, f1 = (u - m v)/r, e2 = m f1 = i s v
        want = m / (r * i * s + m**2)
    assert G == pytest.approx(want, rel=1e-12)


def test_oracle_rejects_nonlinear_elements_by_name():
    bg = rc()
    bg.replace("R1", R("R1", law="e = R1*f**3"))
    with pytest.raises(OracleError, match="R1"):
        linear_formulation(bg)


def test_oracle_sees_conflicting_sources():
    bg = BondGraph("conflict")
    bg.add(Se("u"), Se("w"), ZeroJunction("K"), C("C1"))
    bg.add_parameter("C1", 1.0)
    for a, b in [("u", "K"), ("w", "K"), ("K", "C1")]:
        bg.connect(a, b)
    with pytest.raises(OracleError, match="no unique solution"):
        linear_formulation(bg).transfer(1.0)


# ------------------------------------------------------------------ random linear models


def note_model(bg):
    """Print *bg* with the report of a failing example."""
    note(describe(bg))


def property_settings(n):
    """*n* examples, no deadline, no shrinking (a failure is reported as drawn, with its model).

    Shrinking a failure on these models re-derives inverses hundreds of
    times (minutes); the failing model is printed by :func:`note_model`.
    """
    return settings(max_examples=n, deadline=None, database=None, report_multiple_bugs=False,
                    phases=[Phase.explicit, Phase.reuse, Phase.generate],
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much])


def test_forward_equations_give_the_oracle_transfer_matrix_for_any_bond_directions():
    outcomes = collections.Counter()

    @property_settings(40)
    @given(drawn=linear_models())
    def run(drawn):
        bg = drawn.bg
        eqs = state_equations(bg)
        if not eqs.explicit:
            outcomes["implicit"] += 1
            assume(False)
        outcomes["compared"] += 1
        outcomes["derivative causality"] += bool(eqs.causality.derivative)
        note_model(bg)
        assert_forward_agrees(bg, drawn.sources, drawn.detectors, seed=len(bg.bonds))

    run()
    assert outcomes["compared"] >= 30, outcomes
    assert outcomes["derivative causality"] >= 3, outcomes


def inverse_cases(drawn, square):
    """Every choice of *square* sources and detectors of a drawn model, with its inverse.

    The inverse is None when the toolkit finds the choice not invertible, the
    :class:`InversionError` when it refuses to derive it.
    """
    for us in itertools.combinations(drawn.sources, square):
        for ys in itertools.combinations(drawn.detectors, square):
            try:
                inv = inversion.invert(drawn.bg, list(us), list(ys))
            except NotInvertibleError:
                yield list(us), list(ys), None
                continue
            except InversionError as error:
                # a limitation the toolkit states (e.g. a loop with dynamics beyond its states)
                yield list(us), list(ys), error
                continue
            yield list(us), list(ys), inv


def check_inverse_cases(drawn, square, outcomes):
    bg = drawn.bg
    note_model(bg)
    oracle = linear_formulation(bg)
    compared = False
    for us, ys, inv in inverse_cases(drawn, square):
        if inv is None:
            # not invertible: then det G(s) must vanish (parameters are random),
            # to rounding relative to the size of the model's whole response
            s = frequencies(7, 1)[0]
            G = oracle.transfer(s, us, ys)
            scale = np.prod(np.abs(oracle.response(s, us)).max(axis=0))
            assert abs(np.linalg.det(G)) <= 1e-9 * scale, (
                f"invert() says {us} -> {ys} is not invertible, yet det G(s) = {np.linalg.det(G)}"
            )
            outcomes["not invertible"] += 1
            continue
        if isinstance(inv, InversionError):
            outcomes["refused"] += 1
            continue
        others = [x for x in drawn.sources if x not in us]
        inverse = assert_inverse_agrees(inv, us, others, seed=len(bg.bonds))
        compared = True
        outcomes["compared"] += 1
        if inverse.n_z and max(inv.orders.values()) >= 2:
            outcomes["non-flat, order >= 2"] += 1
    outcomes["models"] += 1
    outcomes["models with an inverse"] += compared
    assume(compared)


def test_siso_inverses_are_the_inverse_of_the_oracle_transfer_function():
    outcomes = collections.Counter()

    @property_settings(40)
    @given(drawn=linear_models())
    def run(drawn):
        check_inverse_cases(drawn, 1, outcomes)

    run()
    assert outcomes["models with an inverse"] >= 0.8 * outcomes["models"], outcomes
    assert outcomes["non-flat, order >= 2"] >= 0.4 * outcomes["compared"], outcomes
    assert outcomes["refused"] <= 0.1 * outcomes["compared"], outcomes


def test_square_mimo_inverses_are_the_inverse_of_the_oracle_transfer_matrix():
    outcomes = collections.Counter()

    @property_settings(25)
    @given(drawn=linear_models(max_storage=8, n_sources=(2, 2), n_detectors=(2, 2)))
    def run(drawn):
        check_inverse_cases(drawn, 2, outcomes)

    run()
    assert outcomes["models with an inverse"] >= 0.8 * outcomes["models"], outcomes
    assert outcomes["refused"] <= 0.1 * outcomes["compared"], outcomes


def test_inverses_through_derivative_causality_loops_are_the_inverse_of_the_oracle():
    """Derivative-causality loops, mostly nested (issue 15): an inverse that matches G(s)^-1, never a refusal."""
    outcomes = collections.Counter()

    @property_settings(6)
    @given(drawn=linear_models_with_derivative_loops())
    def run(drawn):
        note_model(drawn.bg)
        inv = inversion.invert(drawn.bg, drawn.sources, drawn.detectors)
        notes = inv.causal_model.derivation.notes
        outcomes["nested"] += any("nested derivative causality solved" in n for n in notes)
        assert any("derivative causality" in n and "solved" in n for n in notes), notes
        assert_inverse_agrees(inv, drawn.sources, seed=len(drawn.bg.bonds))
        outcomes["compared"] += 1

    run()
    assert outcomes["compared"] == 6 and outcomes["nested"] >= 2, outcomes


# ------------------------------------------------------------------ reversing one bond


def reference_model(*, reverse=(), keep_ports=False, rewritten=None):
    """Every linear element type on one model; the bonds of *reverse* drawn the other way.

    ``Se u -> 1 J1 (I m1, R r1) -> TF T -> 0 Z1 (C c1, De pe, Sf w) -> GY G -> 0 Z2 (C c2)
    -> 1 J3 (R r2, I m3, Df v)``, every storage element integral.  *reverse*
    names the elements whose bonds are reversed (both bonds of a TF or GY);
    with *keep_ports* a reversed two-port bond keeps its port (port 1 still
    the power-in port).  *rewritten* overrides parameters (the modulus of a
    two-port whose ports were swapped).
    """
    params = {"m1": 1.3, "r1": 0.6, "T": 1.7, "c1": 0.9, "G": 0.8, "c2": 1.4, "r2": 0.5, "m3": 0.7}
    params.update(rewritten or {})
    bg = BondGraph("reference", parameters=params)
    bg.add(Se("u"), OneJunction("J1"), I("m1"), R("r1"), TF("T"), ZeroJunction("Z1"), C("c1"),
           De("pe"), Sf("w"), GY("G"), ZeroJunction("Z2"), C("c2"), OneJunction("J3"), R("r2"),
           I("m3"), Df("v"))
    bonds = [("u", "J1", "", ""), ("J1", "m1", "", ""), ("J1", "r1", "", ""), ("J1", "T", "", "1"),
             ("T", "Z1", "2", ""), ("Z1", "c1", "", ""), ("Z1", "pe", "", ""), ("w", "Z1", "", ""),
             ("Z1", "G", "", "1"), ("G", "Z2", "2", ""), ("Z2", "c2", "", ""), ("Z2", "J3", "", ""),
             ("J3", "r2", "", ""), ("J3", "m3", "", ""), ("J3", "v", "", "")]
    for tail, head, tail_port, head_port in bonds:
        if {tail, head} & set(reverse):
            tail, head, tail_port, head_port = head, tail, head_port, tail_port
        ports = {"tail_port": tail_port or None, "head_port": head_port or None} if keep_ports else {}
        bg.connect(tail, head, **ports)
    return bg


REFERENCE_IO = (["u", "w"], ["pe", "v"])

#: Element reversed -> (bonds reversed, parameters rewritten, sign of each input, of each output).
#:
#: Passive elements take the flow into them and their state absorbs the new
#: sign: nothing changes.  A 0-junction sums flows by bond direction, so a
#: source or detector there (Sf w, De pe) sees the same physics; a 1-junction
#: sums efforts by bond direction, so the Se u on J1 pushes the other way
#: (its law rewritten ``e = -u``) and the Df v on J3, reading the flow into
#: it, reads the opposite.  Reversing both bonds of a two-port swaps its
#: ports: TF ``m -> 1/m``, GY ``r -> -r``; the TF's port on the 1-junction J1
#: also flips its effort, hence ``-1/m``.
REVERSALS = {
    "C": (["c1"], {}, (1, 1), (1, 1)),
    "I": (["m1"], {}, (1, 1), (1, 1)),
    "R": (["r2"], {}, (1, 1), (1, 1)),
    "Se": (["u"], {}, (-1, 1), (1, 1)),
    "Sf": (["w"], {}, (1, 1), (1, 1)),
    "De": (["pe"], {}, (1, 1), (1, 1)),
    "Df": (["v"], {}, (1, 1), (1, -1)),
    "TF": (["T"], {"T": -1 / 1.7}, (1, 1), (1, 1)),
    "GY": (["G"], {"G": -0.8}, (1, 1), (1, 1)),
}


def reference_transfer(bg, s):
    return StateSpace(bg, *REFERENCE_IO).transfer(s)


def test_the_reference_model_is_an_ode_with_every_storage_element_integral():
    eqs = state_equations(reference_model())
    assert sorted(map(str, eqs.states)) == ["p_m1", "p_m3", "q_c1", "q_c2"]
    assert_forward_agrees(reference_model(), *REFERENCE_IO)


@pytest.mark.parametrize("kind", sorted(REVERSALS))
def test_reversing_a_bond_leaves_the_physics_unchanged(kind):
    reverse, rewritten, input_signs, output_signs = REVERSALS[kind]
    reversed_bg = reference_model(reverse=reverse, rewritten=rewritten)
    oracle = linear_formulation(reference_model())
    for s in frequencies(11):
        want = np.diag(output_signs) @ oracle.transfer(s, *REFERENCE_IO) @ np.diag(input_signs)
        assert_close(linear_formulation(reversed_bg).transfer(s, *REFERENCE_IO), want,
                     f"the oracle, {kind} reversed")
        assert_close(reference_transfer(reversed_bg, s), want,
                     f"state equations with the bond(s) of {reverse} reversed, s = {s:.3g}")


@pytest.mark.skipif(not two_port_ports_are_free(), reason="a two-port's bonds must be one in, one out")
@pytest.mark.parametrize("two_port, other, rewritten", [
    # on the 1-junction J1 the reversed bond flips the port's effort and flow: m -> -m
    ("T", "J1", {"T": -1.7}),
    # on a 0-junction the reversed bond's flow is still the port's flow: nothing to rewrite
    ("T", "Z1", {}),
    ("G", "Z1", {}),
    ("G", "Z2", {}),
])
def test_reversing_one_two_port_bond_with_its_port_kept(two_port, other, rewritten):
    bg = reference_model(keep_ports=True)
    reversed_bg = BondGraph("reference_reversed", parameters={**bg.parameters, **rewritten})
    reversed_bg.add(*[el.copy() for el in bg.elements.values()])
    for b in bg.bonds.values():
        if {b.tail, b.head} == {two_port, other}:
            reversed_bg.connect(b.head, b.tail, tail_port=b.head_port or None, head_port=b.tail_port or None)
        else:
            reversed_bg.connect(b.tail, b.head, tail_port=b.tail_port or None, head_port=b.head_port or None)
    original, flipped = (next(b for b in g.bonds.values() if {b.tail, b.head} == {two_port, other})
                         for g in (bg, reversed_bg))
    assert flipped.head == original.tail and flipped.port_at(two_port) == original.port_at(two_port)
    oracle = linear_formulation(bg)
    for s in frequencies(12):
        want = oracle.transfer(s, *REFERENCE_IO)
        assert_close(linear_formulation(reversed_bg).transfer(s, *REFERENCE_IO), want, "the oracle")
        assert_close(reference_transfer(reversed_bg, s), want, f"state equations, {two_port} -- {other} reversed")


# ------------------------------------------------------------------ regressions


def build(name, parameters, elements, bonds):
    bg = BondGraph(name, parameters=parameters)
    bg.add(*elements)
    for tail, head in bonds:
        bg.connect(tail, head)
    return bg


def two_bodies_through_spring_and_damper():
    """Defect 1: ``F`` on body m1 -- spring k || damper b -- spring k2 -- body m2 (output v2), k3 to ground.

    The inverse needs the second derivative of a zero-dynamics state (the
    deflection of k), once silently dropped.
    """
    return build(
        "two_bodies", {"m1": 1.0, "m2": 2.0, "k": 0.5, "b": 0.7, "k2": 0.3, "k3": 0.4},
        [Se("F"), OneJunction("J1"), I("m1"), ZeroJunction("Z"), OneJunction("Jc"), C("k"), R("b"),
         OneJunction("Jn"), ZeroJunction("Z2"), C("k2"), OneJunction("J2"), I("m2"), Df("v2"), C("k3")],
        [("F", "J1"), ("J1", "m1"), ("J1", "Z"), ("Z", "Jc"), ("Jc", "k"), ("Jc", "b"), ("Z", "Jn"),
         ("Jn", "Z2"), ("Z2", "k2"), ("Z2", "J2"), ("J2", "m2"), ("J2", "v2"), ("J2", "k3")],
    )


def three_bodies_with_spring_and_damper():
    """Defect 1: ``F`` on m1 -- spring k2 -- m3 -- spring k || damper b -- m2 (output v2)."""
    return build(
        "three_bodies", {"m1": 1.0, "m2": 2.0, "k": 0.5, "b": 0.7, "k2": 0.3, "m3": 1.5},
        [Se("F"), OneJunction("J1"), I("m1"), ZeroJunction("Zs"), C("k2"), OneJunction("J3"), I("m3"),
         ZeroJunction("Z"), OneJunction("Jc"), C("k"), R("b"), OneJunction("J2"), I("m2"), Df("v2")],
        [("F", "J1"), ("J1", "m1"), ("J1", "Zs"), ("Zs", "k2"), ("Zs", "J3"), ("J3", "m3"), ("J3", "Z"),
         ("Z", "Jc"), ("Jc", "k"), ("Jc", "b"), ("Z", "J2"), ("J2", "m2"), ("J2", "v2")],
    )


def hydraulic_line_with_compliant_load():
    """Defect 1: pump pressure P -- line (Rl, Il, Cl) -- (R2, I2, flow q measured) -- compliant load."""
    return build(
        "hydraulic_line", {"Rl": 0.4, "Il": 0.8, "Cl": 0.6, "R2": 0.9, "I2": 1.2, "Cload": 1.5},
        [Se("P"), OneJunction("J1"), R("Rl"), I("Il"), ZeroJunction("Z1"), C("Cl"), OneJunction("J2"),
         R("R2"), I("I2"), ZeroJunction("Z2"), C("Cload"), Df("q")],
        [("P", "J1"), ("J1", "Rl"), ("J1", "Il"), ("J1", "Z1"), ("Z1", "Cl"), ("Z1", "J2"), ("J2", "R2"),
         ("J2", "I2"), ("J2", "Z2"), ("Z2", "Cload"), ("J2", "q")],
    )


@pytest.mark.parametrize("model, u, y", [
    (two_bodies_through_spring_and_damper, "F", "v2"),
    (three_bodies_with_spring_and_damper, "F", "v2"),
    (hydraulic_line_with_compliant_load, "P", "q"),
])
def test_inverse_needing_second_derivatives_of_zero_dynamics_states(model, u, y):
    bg = model()
    inv = inversion.invert(bg, [u], [y])
    assert inv.zero_dynamics and max(inv.orders.values()) >= 2
    assert_forward_agrees(bg, [u], [y])
    assert_inverse_agrees(inv, [u], seed=3)


def test_capacitor_at_a_bond_tail_discharges():
    """Defect 2: ``Se u -> 1 J (R1)`` with ``C1 -> J``: dq/dt = -(u + q/C1)/R1, the charge decays."""
    bg = build("rc_loop", {"R1": 2.0, "C1": 0.5}, [Se("u"), OneJunction("J"), R("R1"), C("C1"), Df("i")],
               [("u", "J"), ("J", "R1"), ("C1", "J"), ("J", "i")])
    model = StateSpace(bg, ["u"], ["i"])
    assert model.A.real == pytest.approx(np.sort(linear_formulation(bg).natural_frequencies().real).reshape(1, 1))
    assert model.A[0, 0].real < 0
    assert_forward_agrees(bg, ["u"], ["i"])


@pytest.mark.parametrize("reverse", [("L",), ("Ccap",), ("L", "Ccap")])
def test_inductor_and_capacitor_through_a_transformer_oscillate(reverse):
    """Defect 2: ``1 J (I L) -> TF n -> 0 Z (C Ccap)``, storage bonds reversed: eigenvalues of A on the imaginary axis."""
    bonds = [("J", "L"), ("J", "n"), ("n", "Z"), ("Z", "Ccap"), ("u", "J"), ("Z", "v")]
    bonds = [(b, a) if {a, b} & set(reverse) else (a, b) for a, b in bonds]
    bg = build("lc", {"L": 0.8, "Ccap": 1.5, "n": 2.0},
               [Se("u"), OneJunction("J"), I("L"), TF("n"), ZeroJunction("Z"), C("Ccap"), De("v")], bonds)
    eigenvalues = np.linalg.eigvals(StateSpace(bg, ["u"], ["v"]).A)
    want = linear_formulation(bg).natural_frequencies()
    assert np.abs(want.real).max() < 1e-12
    assert np.abs(eigenvalues.real).max() < 1e-12, eigenvalues
    assert np.sort(eigenvalues.imag) == pytest.approx(np.sort(want.imag), rel=1e-10)
    assert_forward_agrees(bg, ["u"], ["v"])


# ------------------------------------------------------------------ nonlinear round trips


def output_derivatives(eqs, outputs, orders, states, inputs, values, expressions=None):
    """Values of each output and its time derivatives, by repeated Lie differentiation.

    ``d/dt g(x, u, u', ...) = dg/dx . f(x, u, ...) + sum_k dg/du^(k) u^(k+1)``
    with the forward ``f`` of ``eqs.rhs``; *states* and *inputs* give the
    values of the states and of each input's derivatives (``inputs[name][k]``).
    Parameters are put in first (*values*) so the expressions stay small.
    An output is a detector of the model or, if *expressions* names it, an
    expression of the states.

    Returns
    -------
    dict (output name, k) -> float
    """
    xs = list(eqs.states)
    real = {x: sympy.Dummy(x.name, real=True) for x in xs}
    highest = max(orders.values()) + 2
    u_sym = {(u.name, k): sympy.Dummy(f"{u.name}_{k}", real=True) for u in eqs.inputs for k in range(highest + 1)}

    def plain(expr):
        rep = {}
        for d in expr.atoms(sympy.Derivative):
            rep[d] = u_sym[(d.expr.func.__name__, time_derivative_order(d))]
        expr = expr.xreplace(rep).xreplace(values)
        return expr.xreplace(real).xreplace({u: u_sym[(u.name, 0)] for u in eqs.inputs})

    f = [plain(e) for e in eqs.rhs]
    numbers = {real[x]: states[x.name] for x in xs}
    numbers.update({sym: inputs[name][k] for (name, k), sym in u_sym.items()})
    out = {}
    for name in outputs:
        g = plain((expressions or {}).get(name, eqs.outputs.get(name)))
        for k in range(orders[name] + 1):
            out[(name, k)] = evaluate(g, numbers)
            if k == orders[name]:
                break
            g = sum(sympy.diff(g, real[x]) * fx for x, fx in zip(xs, f)) + sum(
                sympy.diff(g, sym) * u_sym[(n, j + 1)] for (n, j), sym in u_sym.items() if j < highest and g.has(sym))
    return out


def needed_orders(inv):
    """Highest derivative of each output in the inverse's inputs and zero dynamics."""
    orders = {}
    for name, func in inv.output_functions.items():
        orders[name] = 0
        for e in list(inv.inputs.values()) + list(inv.zero_dynamics.values()):
            for d in e.atoms(sympy.Derivative):
                if d.expr == func:
                    orders[name] = max(orders[name], time_derivative_order(d))
    return orders


def round_trip(bg, inputs, outputs, states, input_values, *, rtol=1e-9, what="round trip",
               inverse=None, expressions=None):
    """Feed the inverse of *bg* the output derivatives of the forward model; get the inputs back.

    Parameters
    ----------
    states : mapping state name -> float
        A point of the forward model's state space.
    input_values : mapping input name -> list of float
        Each input and its derivatives there.
    inverse : InverseModel, optional
        Default: ``inversion.invert(bg, inputs, outputs)``.
    expressions : mapping output name -> sympy.Expr, optional
        Outputs that are expressions of the states rather than detectors.
    """
    eqs = state_equations(bg)
    inv = inverse if inverse is not None else inversion.invert(bg, inputs, outputs)
    values = parameter_values(bg)
    orders = needed_orders(inv)
    y = output_derivatives(eqs, inv.outputs, orders, states, input_values, values, expressions)
    known = dict(values)
    for name, func in inv.output_functions.items():
        known[func] = y[(name, 0)]
        for k in range(1, orders[name] + 1):
            known[func.diff(t, k)] = y[(name, k)]
    forward_states = {x: states[x.name] for x in eqs.states}
    for z in inv.zero_dynamics:
        if z in forward_states:
            known[z] = forward_states[z]
        else:  # a state the forward model has in derivative causality
            dependent = {d: e for d, e in eqs.dependent.items() if d == z}
            assert dependent, f"zero-dynamics state {z} is not a state of the forward model"
            known[z] = evaluate(dependent[z].xreplace(values), {**{sympy.Symbol(k): v for k, v in states.items()},
                                                               **{sympy.Symbol(k): v[0] for k, v in input_values.items()}})
    for name, derivatives in input_values.items():
        if name not in inputs:  # a known input: the function d(t) in the inverse
            known[sympy.Symbol(name)] = known[sympy.Function(name)(t)] = derivatives[0]
            for k in range(1, len(derivatives)):
                known[sympy.Function(name)(t).diff(t, k)] = derivatives[k]
    for name in inputs:
        got = complex(evaluate(inv.inputs[name], known))
        want = input_values[name][0]
        assert abs(got.imag) <= rtol * abs(want) and abs(got.real - want) <= rtol * max(abs(want), 1e-300), (
            f"{what} of {bg.name!r}: {name} = {want}, the inverse gives {got} "
            f"(outputs {outputs}, derivatives {y})"
        )
    return inv


def random_point(bg, rng):
    eqs = state_equations(bg)
    states = {x.name: rng.uniform(-1.5, 1.5) for x in eqs.states}
    inputs = {u.name: list(rng.uniform(-1.0, 1.0, 10)) for u in eqs.inputs}
    return states, inputs


def test_nonlinear_round_trips_recover_the_input():
    outcomes = collections.Counter()

    @property_settings(30)
    @given(drawn=nonlinear_models(), seed=st.integers(0, 2**16))
    def run(drawn, seed):
        bg = drawn.bg
        note_model(bg)
        outcomes["models"] += 1
        try:
            inversion.invert(bg, drawn.sources, drawn.detectors)
        except (NotInvertibleError, LawInversionError) as error:
            outcomes[type(error).__name__] += 1
            assume(False)
        states, inputs = random_point(bg, np.random.default_rng(seed))
        inv = round_trip(bg, drawn.sources, drawn.detectors, states, inputs)
        outcomes["round trips"] += 1
        outcomes["order >= 2"] += int(max(inv.orders.values())) >= 2

    run()
    assert outcomes["round trips"] >= 0.6 * outcomes["models"], outcomes
    assert outcomes["order >= 2"] >= 0.3 * outcomes["round trips"], outcomes


def invertible_choices(bg):
    """Every invertible choice of one or two inputs and as many detectors of *bg*."""
    sources = bg.input_names()
    detectors = [n for n, el in bg.elements.items() if el.kind in ("De", "Df", "Dq", "Dp")]
    for k in (1, 2):
        for us in itertools.combinations(sources, k):
            for ys in itertools.combinations(detectors, k):
                try:
                    inversion.invert(bg, list(us), list(ys))
                except NotInvertibleError:
                    continue
                yield list(us), list(ys)


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_models_round_trip(path):
    """Every invertible choice of inputs and outputs of every example (other sources running)."""
    bg = load(path)
    rng = np.random.default_rng(5)
    try:
        linear_formulation(bg)
        linear = True
    except OracleError:
        linear = False
    for us, ys in invertible_choices(bg):
        states, inputs = random_point(bg, rng)
        round_trip(bg, us, ys, states, inputs)
        if linear:
            others = [x for x in bg.input_names() if x not in us]
            assert_forward_agrees(bg, us, ys)
            assert_inverse_agrees(inversion.invert(bg, us, ys), us, others)


def test_linear_siso_round_trips_with_the_other_source_running():
    """The source not inverted is a known signal: its derivatives count too.

    One round trip per model (the first invertible pair: the others go
    through the same code), with the other source changing; only when that
    fails is it repeated with the other source constant, to tell a wrong
    known-input term from a wrong inverse in the message.
    """
    outcomes = collections.Counter()

    @property_settings(12)
    @given(drawn=linear_models(max_storage=5, n_sources=(2, 2), n_detectors=(1, 2)), seed=st.integers(0, 2**16))
    def run(drawn, seed):
        bg = drawn.bg
        note_model(bg)
        done = False
        for us, ys, inv in inverse_cases(drawn, 1):
            if inv is None or isinstance(inv, InversionError):
                continue
            states, inputs = random_point(bg, np.random.default_rng(seed))
            try:
                round_trip(bg, us, ys, states, inputs, what="round trip, other source changing")
            except AssertionError:
                constant = {name: v if name in us else v[:1] + [0.0] * (len(v) - 1) for name, v in inputs.items()}
                round_trip(bg, us, ys, states, constant, what="round trip, other source constant")
                raise
            done = True
            outcomes["round trips"] += 1
            break
        outcomes["models"] += 1
        assume(done)

    run()
    assert outcomes["round trips"] >= outcomes["models"], outcomes


def quadratic_damper_chain():
    """``Se F -> 1 (I m1) -> 0 (C k) -> 1 (I m2, R e = r f|f|, Df v2)``: the inverse differentiates ``|v2|``."""
    bg = BondGraph("quadratic_damper", parameters={"m1": 1.2, "k": 0.7, "m2": 0.9, "r": 0.4})
    bg.add(Se("F"), OneJunction("J1"), I("m1"), ZeroJunction("Z"), C("k"), OneJunction("J2"), I("m2"),
           R("d", law="e = r*f*abs(f)"), Df("v2"))
    for a, b in [("F", "J1"), ("J1", "m1"), ("J1", "Z"), ("Z", "k"), ("Z", "J2"), ("J2", "m2"), ("J2", "d"),
                 ("J2", "v2")]:
        bg.connect(a, b)
    return bg


def test_quadratic_damper_round_trip():
    """Signals are real: the inverse must not carry ``re``/``im`` of the outputs."""
    bg = quadratic_damper_chain()
    rng = np.random.default_rng(4)
    for _ in range(3):
        states, inputs = random_point(bg, rng)
        inv = round_trip(bg, ["F"], ["v2"], states, inputs)
    assert inv.orders == {"v2": 3}


def test_case_study_control_model_round_trip():
    from pneumatic_case.cylinder.inversion_study import inverse_model
    from pneumatic_case.cylinder.models import control_model, stiffness_expression

    bg = control_model()
    eqs = state_equations(bg)
    rng = np.random.default_rng(9)
    for _ in range(3):
        states = {"P_P": rng.uniform(2e5, 6e5), "P_N": rng.uniform(2e5, 6e5), "y": rng.uniform(-0.02, 0.02),
                  "p_M": rng.uniform(-0.3, 0.3)}
        assert set(states) == {x.name for x in eqs.states}, eqs.states
        inputs = {u.name: list(rng.uniform(-1e-3, 1e-3, 8)) for u in eqs.inputs}
        inv = round_trip(bg, ["q_P", "q_N"], ["y", "pressure_N"], states, inputs)
        # the paper's outputs: position and stiffness K (5), through InverseModel.with_output
        round_trip(bg, ["q_P", "q_N"], ["y", "K"], states, inputs, inverse=inverse_model(),
                   expressions={"K": stiffness_expression()}, what="round trip for (y, K)")
    assert inv.orders == {"y": 3, "pressure_N": 1}
    assert inverse_model().orders == {"y": 3, "K": 1}


# ------------------------------------------------------------------ the checks can fail


def test_the_checks_see_a_wrong_model():
    """A forward or inverse model of a slightly different model fails every check above."""
    bg, other = msd(), msd()
    other.replace("b", R("b", parameter=1.001 * sympy.Symbol("b")))
    wrong = inversion.invert(other, ["F"], ["v"])
    with pytest.raises(AssertionError, match="round trip"):
        states, inputs = random_point(bg, np.random.default_rng(0))
        round_trip(bg, ["F"], ["v"], states, inputs, inverse=wrong)
    oracle = linear_formulation(bg)
    s = frequencies(0, 1)[0]
    with pytest.raises(AssertionError, match="inverse"):
        assert_close(InverseTransfer(wrong, ["F"]).transfer(s), 1 / oracle.transfer(s, ["F"], ["v"]), "inverse")
    with pytest.raises(AssertionError, match="G"):
        assert_close(StateSpace(other, ["F"], ["v"]).transfer(s), oracle.transfer(s, ["F"], ["v"]), "G")


# ------------------------------------------------------------------ R fields on the path (issue 15, section 3)


def check_field_cases(drawn, square, outcomes):
    """Every square choice of a model with an R field: an inverse matching G(s)^-1, or det G = 0; no refusal."""
    bg = drawn.bg
    note_model(bg)
    oracle = linear_formulation(bg)
    for us, ys, inv in inverse_cases(drawn, square):
        if isinstance(inv, InversionError):
            raise AssertionError(f"invert() refused {us} -> {ys}: {inv}")
        if inv is None:
            G = oracle.transfer(frequencies(7, 1)[0], us, ys)
            scale = np.prod(np.abs(oracle.response(frequencies(7, 1)[0], us)).max(axis=0))
            assert abs(np.linalg.det(G)) <= 1e-9 * scale, f"{us} -> {ys} said not invertible, det G = {np.linalg.det(G)}"
            outcomes["not invertible"] += 1
            continue
        others = [x for x in drawn.sources if x not in us]
        assert_inverse_agrees(inv, us, others, seed=len(bg.bonds))
        outcomes["compared"] += 1
        outcomes["through the field"] += bool(inv.bicausal.graph.element("pipe").bicausal_ports)
    outcomes["models"] += 1


def test_the_oracle_takes_a_linear_r_field():
    """``Se P -> pipe -> 0 (C A, R Rd, De p)``: p/P = g/(g + 1/Rd + A s), either bond direction."""
    bg = BondGraph("pipe", parameters={"g": 2.0, "A": 1.3, "Rd": 0.9})
    from bondgraph import RField

    bg.add(Se("P"), RField("pipe", ports=["a", "b"], laws={"f_a": "g*(e_a - e_b)", "f_b": "g*(e_b - e_a)"}),
           ZeroJunction("J"), C("A"), R("Rd"), De("p"))
    bg.connect("P", "pipe", head_port="a")
    bg.connect("pipe", "J", tail_port="b")
    for x in ("A", "Rd", "p"):
        bg.connect("J", x)
    for s in frequencies(13):
        assert linear_formulation(bg).transfer(s, ["P"], ["p"])[0, 0] == pytest.approx(
            2.0 / (2.0 + 1 / 0.9 + 1.3 * s), rel=1e-12)
    bg.replace("pipe", RField("pipe", ports=["a", "b"], laws={"f_a": "g*(e_a - e_b)**2", "f_b": "g*e_b"}))
    with pytest.raises(OracleError, match="pipe"):
        linear_formulation(bg)


def test_siso_inverses_through_an_r_field_on_the_path_match_the_oracle():
    from .oracle import linear_models_with_fields

    outcomes = collections.Counter()

    @property_settings(20)
    @given(drawn=linear_models_with_fields(max_storage=6))
    def run(drawn):
        check_field_cases(drawn, 1, outcomes)

    run()
    assert outcomes["compared"] >= 0.8 * outcomes["models"] and outcomes["models"] >= 10, outcomes
    assert outcomes["through the field"] >= 0.8 * outcomes["compared"], outcomes


def test_mimo_inverses_through_an_r_field_on_the_path_match_the_oracle():
    from .oracle import linear_models_with_fields

    outcomes = collections.Counter()

    @property_settings(10)
    @given(drawn=linear_models_with_fields(max_storage=6, n_sources=(2, 2), n_detectors=(2, 2)))
    def run(drawn):
        check_field_cases(drawn, 2, outcomes)

    run()
    assert outcomes["compared"] >= 0.5 * outcomes["models"], outcomes
    assert outcomes["through the field"] >= 0.5 * outcomes["compared"], outcomes


# ------------------------------------------------------------------ known inputs (sources not inverted)


class KnownInputTransfer:
    """An inverse with known inputs as two transfer blocks: ``U = H_y(s) Y + H_d(s) D``.

    The atoms are found through the inverse's own functions of ``t``
    (``inv.output_functions``, ``inv.known_inputs``) and their
    ``Derivative``s, never by name; the zero-dynamics states are the keys
    of ``inv.zero_dynamics``.  A plain symbol of a known input left in an
    expression is no atom: :func:`linear_map` then fails (not homogeneous).
    """

    def __init__(self, inv, inputs, known):
        values = parameter_values(inv.graph)
        signals = [inv.output_functions[o] for o in inv.outputs] + [inv.known_inputs[d] for d in known]
        zs = list(inv.zero_dynamics)
        exprs = [inv.inputs[u] for u in inputs] + [inv.zero_dynamics[z] for z in zs]
        atoms = {(j, 0): f for j, f in enumerate(signals)}
        for e in exprs:
            for d in e.atoms(sympy.Derivative):
                assert d.expr in signals, f"derivative of {d.expr}: not an output or a known input"
                atoms[(signals.index(d.expr), time_derivative_order(d))] = d
        keys = list(atoms)
        matrix = linear_map(exprs, [atoms[k] for k in keys] + zs, values, f"inverse of {inv.graph.name!r}")
        n_u, n_s, n_z = len(inputs), len(signals), len(zs)
        self.n_y, self.n_z = len(inv.outputs), n_z
        self.Cz, self.Az = matrix[:n_u, len(keys):], matrix[n_u:, len(keys):]
        self.D = collections.defaultdict(lambda: np.zeros((n_u, n_s), dtype=complex))
        self.B = collections.defaultdict(lambda: np.zeros((n_z, n_s), dtype=complex))
        for col, (j, k) in enumerate(keys):
            self.D[k][:, j] += matrix[:n_u, col]
            self.B[k][:, j] += matrix[n_u:, col]
        self.order = {j: max(k for jj, k in keys if jj == j) for j in range(n_s)}

    def transfer(self, s):
        """``[H_y(s) | H_d(s)]``: columns the outputs, then the known inputs."""
        D = sum(s**k * Dk for k, Dk in self.D.items())
        if not self.n_z:
            return D
        B = sum(s**k * Bk for k, Bk in self.B.items())
        return self.Cz @ np.linalg.solve(s * np.eye(self.n_z) - self.Az, B) + D


def assert_known_input_inverse_agrees(inv, inputs, known, seed=0):
    """``u = G_yu^-1 (y - G_yd d)``: both blocks of the inverse against the oracle."""
    oracle = linear_formulation(inv.graph)
    inverse = KnownInputTransfer(inv, list(inputs), list(known))
    for s in frequencies(seed):
        G_yu = oracle.transfer(s, inputs, inv.outputs)
        G_yd = oracle.transfer(s, known, inv.outputs)
        H = inverse.transfer(s)
        H_y, H_d = H[:, :inverse.n_y], H[:, inverse.n_y:]
        want_y = np.linalg.inv(G_yu)
        where = f"inverse of {inv.graph.name!r} ({inputs} from {inv.outputs}, known {known}) at s = {s:.3g}"
        assert_close(H_y, want_y, where + ": outputs block")
        # the known-input block, relative to the size of the outputs block (it may vanish)
        want_d = -want_y @ G_yd
        scale = max(np.abs(want_y).max(), np.abs(want_d).max())
        assert np.all(np.abs(H_d - want_d) <= RTOL * scale), f"{where}: known-input block\n {H_d}\n {want_d}"
    return inverse


def test_inverses_with_a_known_input_are_the_oracle_transfer_block():
    outcomes = collections.Counter()

    @property_settings(20)
    @given(drawn=linear_models(max_storage=8, n_sources=(2, 2), n_detectors=(1, 2)))
    def run(drawn):
        bg = drawn.bg
        note_model(bg)
        compared = False
        for u, y, inv in inverse_cases(drawn, 1):
            if inv is None or isinstance(inv, InversionError):
                continue
            known = [x for x in drawn.sources if x not in u]
            assert set(inv.known_inputs) == set(known), (inv.known_inputs, known)
            for expr in list(inv.expressions().values()) + list(inv.zero_dynamics.values()):
                assert not expr.free_symbols & {sympy.Symbol(d) for d in known}, expr
            inverse = assert_known_input_inverse_agrees(inv, u, known, seed=len(bg.bonds))
            compared = True
            outcomes["compared"] += 1
            order = inv.known_input_orders[known[0]]
            outcomes["known input used"] += order >= 0
            outcomes["known input derivatives needed"] += order >= 1
            outcomes["with zero dynamics"] += bool(inv.zero_dynamics)
            # the order reported is the highest derivative anything of the inverse contains
            func = inv.known_inputs[known[0]]
            everything = list(inv.expressions().values()) + list(inv.zero_dynamics.values())
            found = [time_derivative_order(d) for e in everything for d in e.atoms(sympy.Derivative)
                     if d.expr == func]
            assert order == max(found + [0 if any(e.has(func) for e in everything) else -1])
            assert inverse.order[1] <= max(order, 0)
        outcomes["models"] += 1
        outcomes["models with an inverse"] += compared
        assume(compared)

    run()
    assert outcomes["compared"] >= 20, outcomes
    assert outcomes["known input used"] >= 0.5 * outcomes["compared"], outcomes
    assert outcomes["known input derivatives needed"] >= 3, outcomes
    assert outcomes["with zero dynamics"] >= 3, outcomes
