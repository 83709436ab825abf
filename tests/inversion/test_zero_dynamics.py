"""The zero-dynamics eigenvalues of linear inverses are the transmission zeros of G(s).

Two independent routes on random linear bond graphs (:mod:`tests.oracle`,
which shares no code with the toolkit's causality, derivation or inversion):

* the invariant zeros, where the oracle's Rosenbrock system matrix (bond
  variables, states and inputs, the outputs set to zero) is singular;
* the oracle's transfer matrices: ``det G(s) prod(s - p) / prod(s - z)`` is
  the same number at every ``s`` (``p`` the oracle's natural frequencies,
  ``z`` the toolkit's eigenvalues), as the Rosenbrock identity
  ``det P(s) = det M(s) det G(s)`` says.
"""

import collections
import itertools

import numpy as np
from hypothesis import HealthCheck, assume, given, note, settings

import inversion
from bondgraph.exceptions import InversionError, NotInvertibleError
from inversion.zero_dynamics import NumericZeroDynamics, participation, phase_verdict

from ..oracle import OracleError, invariant_zeros, linear_formulation, linear_models


def toolkit_zeros(inv):
    zd = NumericZeroDynamics(inv)
    signals = {key: 0.0 for key in zd.signals}
    return np.linalg.eigvals(zd.jacobian_at(np.zeros(len(zd.states)), signals))


def assert_same_values(ours, theirs, where):
    assert len(ours) == len(theirs), f"{where}: {len(ours)} zero-dynamics eigenvalues, {len(theirs)} zeros"
    left = list(theirs)
    for value in ours:
        k = int(np.argmin([abs(value - w) for w in left]))
        assert abs(value - left[k]) <= 1e-6 * max(1.0, abs(value)), f"{where}: {value} not among {theirs}"
        left.pop(k)


def check_zeros(drawn, square, outcomes):
    bg = drawn.bg
    oracle = linear_formulation(bg)
    poles = oracle.natural_frequencies()
    rng = np.random.default_rng(len(bg.bonds))
    for us in itertools.combinations(drawn.sources, square):
        for ys in itertools.combinations(drawn.detectors, square):
            try:
                inv = inversion.invert(bg, list(us), list(ys))
            except (NotInvertibleError, InversionError):
                continue
            if inv.is_flat:
                outcomes["flat"] += 1
                continue
            where = f"{bg.name} {us} -> {ys}"
            ours = toolkit_zeros(inv)
            note(f"{where}: toolkit {ours}, oracle {invariant_zeros(oracle, us, ys)}")
            assert_same_values(ours, invariant_zeros(oracle, us, ys), where)
            ratios = []
            for _ in range(3):
                s = complex(*rng.uniform(-2.0, 2.0, 2)) + 0.3j
                try:
                    G = oracle.transfer(s, list(us), list(ys))
                except OracleError:
                    continue
                ratios.append(np.linalg.det(G) * np.prod(s - poles) / np.prod(s - ours))
            if len(ratios) >= 2:
                scale = max(abs(r) for r in ratios)
                assert scale > 0 and all(abs(r - ratios[0]) <= 1e-6 * scale for r in ratios), (where, ratios)
            outcomes["compared"] += 1
            outcomes["unstable zero"] += bool(np.any(ours.real > 1e-9))


def run_property(strategy, square, examples):
    outcomes = collections.Counter()

    @settings(max_examples=examples, deadline=None, suppress_health_check=list(HealthCheck))
    @given(drawn=strategy)
    def run(drawn):
        before = outcomes["compared"]
        check_zeros(drawn, square, outcomes)
        assume(outcomes["compared"] > before)

    run()
    return outcomes


def test_siso_zero_dynamics_eigenvalues_are_the_transmission_zeros():
    # up to 6 storage elements: zero dynamics of dimension up to 5, every code path of the
    # 8-element draws at a third of the derivation work (each example compares every pair)
    outcomes = run_property(linear_models(max_storage=6), 1, 10)
    assert outcomes["compared"] >= 10, outcomes


def test_mimo_zero_dynamics_eigenvalues_are_the_transmission_zeros():
    outcomes = run_property(linear_models(max_storage=7, n_sources=(2, 2), n_detectors=(2, 2)), 2, 8)
    assert outcomes["compared"] >= 5, outcomes


def test_participation_names_the_unstable_state():
    # z1 unstable and alone; z2, z3 a stable pair coupled to it
    A = np.array([[2.0, 0.0, 0.0], [1.0, -1.0, 3.0], [0.5, -3.0, -1.0]])
    factors = participation(A)
    assert np.allclose(factors.sum(axis=0), 1.0)
    verdict = phase_verdict(A, ["z1", "z2", "z3"], {"z1": "coil"})
    assert verdict.minimum_phase is False
    [(value, carriers)] = verdict.unstable
    assert value == 2.0 and carriers == ["z1"]
    assert verdict.describe() == "non-minimum phase: zero at +2 1/s carried by the coil"
    pair = phase_verdict(np.array([[0.0, 1.0], [-1.0, 0.0]]), ["x", "v"])
    assert pair.minimum_phase is None and len(pair.marginal) == 1
