"""Study: random junction structures where the toolkit refuses although the answer exists.

Two generators of random linear bond graphs (0/1 junctions joined at random,
with extra edges that close cycles and parallel pairs):

singular
    ``tests.inversion.test_singular_loops.random_graph`` (one source ``u``,
    one detector ``y``), the generator whose seeds the issue-15 notes quote.
wide
    The same idea with TF and GY on one junction edge in five, up to two
    sources and two detectors, every square choice of inputs and outputs.

For every seed the acausal oracle (``tests/oracle.py``) decides: when the
model has a unique response the forward state equations must be explicit
and give the oracle's G(s); when det G(s) != 0 the inverse must exist and
give G(s)^-1; when det G(s) = 0 the inverse must be refused as not
invertible.  Each case is bounded by ``--timeout`` seconds.  A summary and
every case that disagrees are printed.

Usage::

    PYTHONPATH=. python benchmarks/refusal_search.py [--generator singular|wide] [--start 0] [--count 1500]

Measured (seeds 0-1499, shared 2-core machine): ``singular`` 490 s, 674 forward and
606 inverses agreeing with the oracle, 68 verdicts "not invertible" where det G = 0,
no disagreement (before: seeds 68, 195, 237, 455, 587, 1265 refused); ``wide`` 447 s,
740 forward, 940 inverses, 306 verdicts, one disagreement: seed 742 (Sf12 -> Df13,
det G = 0.068), a singular loop J0-Z1-J2 on the only causal path, whose storage
strokes the path fixes, still refused as a limitation.
"""

import argparse
import collections
import itertools
import random
import signal
import sys
import time

import numpy as np

import inversion
from bondgraph import BondGraph, make_element, state_equations
from bondgraph.exceptions import BondGraphError, CausalConflict, NotInvertibleError, ValidationError
from tests.inversion.test_singular_loops import random_graph
from tests.oracle import OracleError, linear_formulation
from tests.test_inverse_oracle import assert_forward_agrees, assert_inverse_agrees


class _Timeout(Exception):
    pass


def _alarm(*_):
    raise _Timeout()


def wide_graph(rng):
    """Junction structure with TF/GY edges, up to two sources and two detectors; (graph, sources, detectors)."""
    nj = rng.randint(3, 6)
    junctions = [f"{'Z' if rng.random() < 0.5 else 'J'}{i}" for i in range(nj)]
    elements = [("0" if j[0] == "Z" else "1", j) for j in junctions]
    params, bonds, counter = {}, [], itertools.count(1)

    def add(kind):
        name = f"{kind}{next(counter)}"
        elements.append((kind, name))
        if kind not in ("Se", "Sf", "De", "Df"):
            params[name] = round(rng.uniform(0.5, 2.0), 3)
        return name

    edges = [(rng.randrange(i), i) for i in range(1, nj)]
    edges += [tuple(rng.sample(range(nj), 2)) for _ in range(rng.randint(0, 2))]
    for a, b in edges:
        if rng.random() < 0.2:
            two_port = add(rng.choice(["TF", "GY"]))
            bonds += [(junctions[a], two_port), (two_port, junctions[b])]
        else:
            bonds.append((junctions[a], junctions[b]) if rng.random() < 0.5 else (junctions[b], junctions[a]))
    for j in junctions:
        for _ in range(rng.choice([0, 1, 1, 1, 2, 2, 3])):
            bonds.append((j, add(rng.choice("CCIIR"))))
    sources = [add(rng.choice(["Se", "Sf"])) for _ in range(rng.choice([1, 1, 2]))]
    bonds += [(s, rng.choice(junctions)) for s in sources]
    detectors = [add(rng.choice(["De", "Df"])) for _ in range(rng.choice([1, 1, 2]))]
    bonds += [(rng.choice(junctions), d) for d in detectors]
    bg = BondGraph("wide", parameters=params)
    for kind, name in elements:
        bg.add(make_element(kind, name))
    for tail, head in bonds:
        bg.connect(tail, head)
    return bg, sources, detectors


def cases(generator, seed):
    if generator == "singular":
        return random_graph(random.Random(seed)), [(["u"], ["y"])]
    bg, sources, detectors = wide_graph(random.Random(seed))
    square = [(list(us), list(ys)) for m in (1, 2) for us in itertools.combinations(sources, m)
              for ys in itertools.combinations(detectors, m)]
    return bg, square


def check(bg, problems, outcome, timeout):
    """Forward, then each inversion problem: the outcomes counted, the disagreements returned."""
    found = []
    try:
        bg.validate()
    except ValidationError:
        outcome["not a bond graph"] += 1
        return found
    oracle = linear_formulation(bg)
    try:
        oracle.response(0.7 + 0.4j)
    except OracleError:
        outcome["ill-posed (oracle)"] += 1
        signal.alarm(timeout)
        try:
            if state_equations(bg).explicit:
                found.append(("explicit equations of an ill-posed model", ""))
        except (BondGraphError, _Timeout):
            pass
        finally:
            signal.alarm(0)
        return found
    signal.alarm(timeout)
    try:
        eqs = state_equations(bg)
        if not eqs.explicit:
            found.append(("forward implicit", "; ".join(eqs.notes)[:160]))
        else:
            sources = [e.name for e in bg if e.kind in ("Se", "Sf")]
            detectors = [e.name for e in bg if e.kind in ("De", "Df")]
            assert_forward_agrees(bg, sources, detectors)
            outcome["forward agrees"] += 1
    except _Timeout:
        found.append(("forward timeout", ""))
    except (BondGraphError, AssertionError) as exc:
        found.append(("forward " + type(exc).__name__, str(exc)[:160]))
    finally:
        signal.alarm(0)
    for inputs, outputs in problems:
        det = abs(np.linalg.det(oracle.transfer(0.7 + 0.4j, inputs, outputs)))
        signal.alarm(timeout)
        try:
            inv = inversion.invert(bg, inputs, outputs)
            if det <= 1e-9:
                found.append((f"inverse where det G = {det:.2g}", f"{inputs} -> {outputs}"))
            else:
                assert_inverse_agrees(inv, inputs, [e.name for e in bg if e.kind in ("Se", "Sf") and e.name not in inputs])
                outcome["inverse agrees"] += 1
        except NotInvertibleError as exc:
            if det > 1e-9:
                found.append((f"not invertible, det G = {det:.2g}", f"{inputs} -> {outputs}: {str(exc)[:140]}"))
            else:
                outcome["not invertible (oracle agrees)"] += 1
        except _Timeout:
            found.append(("inverse timeout", f"{inputs} -> {outputs}"))
        except (BondGraphError, AssertionError) as exc:
            found.append((f"inverse {type(exc).__name__}, det G = {det:.2g}", f"{inputs} -> {outputs}: {str(exc)[:140]}"))
        finally:
            signal.alarm(0)
    return found


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--generator", choices=("singular", "wide"), default="singular")
    parser.add_argument("--start", type=int, default=0)
    parser.add_argument("--count", type=int, default=1500)
    parser.add_argument("--timeout", type=int, default=30)
    args = parser.parse_args(argv)
    signal.signal(signal.SIGALRM, _alarm)
    outcome = collections.Counter()
    disagreements = []
    began = time.perf_counter()
    for seed in range(args.start, args.start + args.count):
        try:
            bg, problems = cases(args.generator, seed)
        except BondGraphError:
            outcome["not drawn"] += 1
            continue
        try:
            found = check(bg, problems, outcome, args.timeout)
        except CausalConflict as exc:  # from the oracle's own checks
            found = [("conflict", str(exc)[:160])]
        disagreements.extend((seed,) + f for f in found)
    elapsed = time.perf_counter() - began
    print(f"{args.generator} seeds {args.start}-{args.start + args.count - 1}: {elapsed:.0f} s")
    for key, n in sorted(outcome.items()):
        print(f"  {key}: {n}")
    print(f"  disagreements: {len(disagreements)}")
    for item in disagreements:
        print("   ", *item)
    return 0


if __name__ == "__main__":
    sys.exit(main())
