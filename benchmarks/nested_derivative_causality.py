"""Benchmark: inverses with nested derivative causality in a loop, timed from the built graph.

A chain of N + 1 masses driven by a force at one end, the velocity of the
other end imposed (``inversion.invert``).  Every pair of neighbours is
joined by two springs side by side, and every spring node but the first
holds an inertia, so that the inversion leaves one spring of each pair in
integral causality (a derivative-causality loop per link) and every inertia
needs the second derivative of the loops before it (nested derivative
causality, one level deeper per link).  The size of each result (the
inputs and zero dynamics) is counted with shared subexpressions once.
sympy's cache is cleared before every run; sizes stop after one run longer
than the budget.

Usage::

    PYTHONPATH=. python benchmarks/nested_derivative_causality.py [--max-n 16] [--budget 60] [--json FILE]
"""

import argparse
import json
import sys
import time

from sympy.core.cache import clear_cache

import inversion
from bondgraph import C, BondGraph, Df, I, OneJunction, Se, ZeroJunction
from bondgraph.expression_walks import distinct_nodes


def looped_chain(n):
    """``F`` on mass n -- (spring pair, inertia on a node) -- ... -- mass 0 (velocity y)."""
    bg = BondGraph(f"looped_chain_{n}")
    bg.add(Se("F"), Df("y"))
    for k in range(n + 1):
        bg.add(OneJunction(f"J{k}"), I(f"m{k}"))
        bg.add_parameter(f"m{k}", 1.0 + (k % 3) / 7)
        bg.connect(f"J{k}", f"m{k}")
    bg.connect("J0", "y")
    bg.connect("F", f"J{n}")
    for k in range(n):
        for side in "ab":
            node, spring = f"Z{k}{side}", f"k{k}{side}"
            bg.add(ZeroJunction(node), C(spring))
            bg.add_parameter(spring, 0.5 + (k % 4) / 9 + (0.2 if side == "b" else 0.0))
            bg.connect(f"J{k + 1}", node)
            bg.connect(node, f"J{k}")
            bg.connect(node, spring)
        if k:
            bg.add(I(f"w{k}"))
            bg.add_parameter(f"w{k}", 1.3 + (k % 5) / 11)
            bg.connect(f"Z{k}a", f"w{k}")
    return bg


def shared_size(exprs):
    """Distinct subexpressions of *exprs* (each counted once however often it is shared)."""
    return sum(1 for _ in distinct_nodes(exprs))


def measure(max_n, budget, out=sys.stdout):
    rows = []
    for n in (1, 2, 3, 4, 6, 8, 12, 16, 24, 32):
        if n > max_n:
            break
        clear_cache()
        bg = looped_chain(n)
        start = time.perf_counter()
        inv = inversion.invert(bg, ["F"], ["y"])
        seconds = time.perf_counter() - start
        size = shared_size(list(inv.inputs.values()) + list(inv.zero_dynamics.values()))
        nested = any("nested derivative causality solved" in note for note in inv.causal_model.derivation.notes)
        rows.append({"links": n, "seconds": seconds, "result_size": size, "zero_dynamics": len(inv.zero_dynamics)})
        print(f"looped chain: {n} links: {seconds:.2f} s, {len(inv.zero_dynamics)} zero-dynamics states, "
              f"result size {size}, nested solved: {nested}", file=out, flush=True)
        if seconds > budget:
            break
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--max-n", type=int, default=16, help="most links (default 16)")
    parser.add_argument("--budget", type=float, default=60.0, help="stop after a run longer than this (s)")
    parser.add_argument("--json", metavar="FILE", help="write the figures as JSON to FILE")
    args = parser.parse_args(argv)
    if not 1 <= args.max_n <= 64:
        parser.error("--max-n must be between 1 and 64")
    if not 0 < args.budget <= 3600:
        parser.error("--budget must be in (0, 3600] seconds")
    from bondgraph.files import check_output_option, write_atomic

    check_output_option(parser, args.json)  # before the work (the project's output policy)
    rows = measure(args.max_n, args.budget)
    if args.json:
        write_atomic(args.json, json.dumps({"runs": rows}, indent=2) + "\n")
        print(f"results written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
