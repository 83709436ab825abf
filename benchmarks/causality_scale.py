"""Benchmark: causality assignment (SCAP) alone on large bond graphs.

Two families of models are built in Python, each at about 1e3, 1e4 and 1e5
bonds:

ladder
    The RLC ladder of ``benchmarks/ladder.py``: ``Se u`` then cells
    ``1 (I, R) -> 0 (C)``, 5 bonds a cell.  Every storage element is
    integral, no free choice.
tree
    A random recursive tree of 0- and 1-junctions (each new junction hangs
    from a uniformly chosen earlier one, so the depth grows like log N;
    one tree edge in ten goes through a TF or a GY), one to three random
    leaves C, I or R on every junction and one effort source at the root.
    There is a single source, so no conflict; storage elements end in
    integral or derivative causality and R elements may be free choices.
    The seed is fixed (``--seed``).

For each model ``assign_causality(bg, validate=False)`` and
``assign_causality(bg)`` (validation first) are timed once (the median of
three runs below 5000 bonds) and reported with the number of bonds per
second.  The assignment finds algebraic loops only when its
``algebraic_loops`` property is first read (from the symbolic causal graph);
the time of that first read is a separate column, measured on models up to
``--loops-max`` bonds (default 1e4, 0 to skip).  Building the model is not
timed; sympy's cache is cleared and the garbage collected before every timed
call, so that no run profits from the expressions an earlier run built.

Usage::

    PYTHONPATH=. python benchmarks/causality_scale.py [--max-n 100000] [--loops-max 10000]
                                                      [--json FILE]

``--max-n`` is the largest model, in bonds (default 1e5).  A default run takes
about a minute, half of it spent building the two 1e5-bond models.
"""

import argparse
import gc
import json
import os
import platform
import random
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from ladder import ladder_python  # noqa: E402  (the sibling benchmark script)

from sympy.core.cache import clear_cache  # noqa: E402

from bondgraph import (  # noqa: E402
    C,
    GY,
    TF,
    BondGraph,
    I,
    OneJunction,
    R,
    Se,
    ZeroJunction,
    assign_causality,
)

TARGETS = (1_000, 10_000, 100_000)


def ladder_with_bonds(bonds):
    """The ladder whose bond count (5 N + 1) is nearest *bonds*."""
    return ladder_python(max(1, round((bonds - 1) / 5)))


def random_tree(bonds, *, seed=0):
    """A random junction tree with C, I, R leaves and one source, of about *bonds* bonds."""
    rng = random.Random(seed)
    bg = BondGraph(f"tree_{bonds}")
    leaf_types = (C, I, R)
    bg.add(Se("u"), ZeroJunction("J0"))
    bg.connect("u", "J0")
    junctions = ["J0"]
    count = 1
    n_leaf = 0

    def leaves(junction, k):
        nonlocal count, n_leaf
        for _ in range(k):
            n_leaf += 1
            cls = rng.choice(leaf_types)
            name = f"{cls.__name__}{n_leaf}"
            bg.add(cls(name))
            bg.connect(junction, name)
            count += 1

    leaves("J0", rng.randint(1, 3))
    j = 0
    while count < bonds:
        j += 1
        name = f"J{j}"
        bg.add((ZeroJunction if rng.random() < 0.5 else OneJunction)(name))
        parent = rng.choice(junctions)
        if rng.random() < 0.1:
            two_port = (TF if rng.random() < 0.5 else GY)(f"T{j}")
            bg.add(two_port)
            bg.connect(parent, two_port.name)
            bg.connect(two_port.name, name)
            count += 2
        else:
            bg.connect(parent, name)
            count += 1
        junctions.append(name)
        leaves(name, rng.randint(1, 3))
    return bg


def time_call(func, repeats):
    times = []
    for _ in range(repeats):
        clear_cache()  # sympy's cache would favour every run after the first
        gc.collect()
        t0 = time.perf_counter()
        result = func()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def benchmark(targets, *, seed=0, loops_max=10_000, out=sys.stdout):
    warm = ladder_with_bonds(20)
    assign_causality(warm)  # imports and caches, not timed
    header = (f"{'model':<7} {'bonds':>7} {'elements':>8} {'states':>7} {'reps':>4} "
              f"{'no validation s':>15} {'bonds/s':>9} {'validated s':>11} {'bonds/s':>9} "
              f"{'loops s':>8} {'loops':>5}")
    print(header, file=out)
    print("-" * len(header), file=out, flush=True)
    rows = []
    for target in targets:
        for family in ("ladder", "tree"):
            t0 = time.perf_counter()
            bg = ladder_with_bonds(target) if family == "ladder" else random_tree(target, seed=seed)
            build = time.perf_counter() - t0
            n_bonds = len(bg.bonds)
            repeats = 3 if n_bonds < 5000 else 1
            plain, ca = time_call(lambda: assign_causality(bg, validate=False), repeats)
            checked, _ = time_call(lambda: assign_causality(bg), repeats)
            loops_s = n_loops = None
            if target <= loops_max:
                fresh = assign_causality(bg, validate=False)
                loops_s, loops = time_call(lambda: fresh.algebraic_loops, 1)
                n_loops = len(loops)
            row = {
                "model": family, "target_bonds": target, "bonds": n_bonds, "elements": len(bg),
                "states": len(ca.states), "derivative": len(ca.derivative),
                "free_choices": len(ca.free_choices), "repeats": repeats, "build_s": build,
                "no_validation_s": plain, "no_validation_bonds_per_s": n_bonds / plain,
                "validated_s": checked, "validated_bonds_per_s": n_bonds / checked,
                "loops_s": loops_s, "algebraic_loops": n_loops,
            }
            loop_text = (f"{loops_s:>8.3f} {n_loops:>5}" if loops_s is not None
                         else f"{'-':>8} {'-':>5}")
            rows.append(row)
            print(f"{family:<7} {n_bonds:>7} {len(bg):>8} {len(ca.states):>7} {repeats:>4} "
                  f"{plain:>15.3f} {row['no_validation_bonds_per_s']:>9.0f} "
                  f"{checked:>11.3f} {row['validated_bonds_per_s']:>9.0f} {loop_text}",
                  file=out, flush=True)
    return {
        "benchmark": "causality_scale",
        "python": platform.python_version(),
        "machine": platform.machine(),
        "seed": seed,
        "rows": rows,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--max-n", type=int, default=100_000,
                        help="largest model, in bonds (default 100000)")
    parser.add_argument("--loops-max", type=int, default=10_000,
                        help="time the first read of algebraic_loops on models up to this many "
                        "bonds (default 10000; 0 to skip)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random trees")
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = parser.parse_args(argv)
    from bondgraph.files import check_output_option

    check_output_option(parser, args.json)  # before the work (the project's output policy)
    targets = [n for n in TARGETS if n <= args.max_n]
    if not targets or (args.max_n not in targets and args.max_n < TARGETS[-1]):
        targets.append(args.max_n)
    targets = sorted(set(targets))
    result = benchmark(targets, seed=args.seed, loops_max=args.loops_max)
    if args.json:
        from bondgraph.files import write_atomic

        write_atomic(args.json, json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
