"""Benchmark: from a model file to symbolic state equations, on RLC ladders.

The ladder of N cells is an effort source ``u`` followed by N cells, cell k
being a 1-junction ``S<k>`` carrying an inductance ``L<k>`` and a resistor
``R<k>``, then a 0-junction ``P<k>`` carrying a capacitor ``C<k>``::

    Se u -> 1 S1 (I L1, R R1) -> 0 P1 (C C1) -> 1 S2 (...) -> 0 P2 (...) -> ...

The last 0-junction also carries an effort detector ``De y`` (the output
voltage), so that the outputs are derived too.  The model has 2N states,
5N + 1 bonds and 5N + 2 elements.  It is written as a TOML model file in a
temporary directory and timed from the file to the state equations,
``state_equations(bondgraph.load(path))``: reading, validation, causality
(SCAP) and the symbolic derivation.  The table reports the median of a few
repeats for small N, the time per cell (flat when the cost grows linearly)
the local growth order ``d log t / d log N`` against the previous size
(1 for linear growth, 2 for quadratic) and the peak memory (tracemalloc) of
the largest run, measured in a separate run so that tracing does not
distort the times.  sympy's cache is cleared and the garbage collected before
every pass, so that no repeat profits from an earlier one.  A two-cell ladder is run once first, untimed, to load
modules and warm sympy's caches.

If :func:`bondgraph.load` is not available (``bondgraph.io`` missing), the
ladder is built in Python instead and a warning is printed.

Usage::

    PYTHONPATH=. python benchmarks/ladder.py [--max-n 1000] [--json FILE]
"""

import argparse
import gc
import json
import math
import os
import platform
import statistics
import sys
import tempfile
import time
import tracemalloc
import warnings

from sympy.core.cache import clear_cache

from bondgraph import C, De, I, BondGraph, OneJunction, R, Se, ZeroJunction, state_equations

SIZES = (4, 8, 16, 32, 64, 128, 256, 512, 1000)


def ladder_toml(n, *, name=None):
    """TOML model-file text of the ladder of *n* cells."""
    lines = [f'name = "{name or f"ladder_{n}"}"', ""]
    lines += ["[parameters]"]
    for k in range(1, n + 1):
        lines += [f"L{k} = 1e-3", f"R{k} = 0.5", f"C{k} = 1e-4"]
    lines.append("")

    def element(name, kind, parameter=None):
        lines.extend(["[[element]]", f'name = "{name}"', f'type = "{kind}"'])
        if parameter is not None:
            lines.append(f'parameter = "{parameter}"')
        lines.append("")

    def bond(tail, head):
        lines.extend(["[[bond]]", f'from = "{tail}"', f'to = "{head}"', ""])

    element("u", "Se")
    for k in range(1, n + 1):
        element(f"S{k}", "1")
        element(f"L{k}", "I", f"L{k}")
        element(f"R{k}", "R", f"R{k}")
        element(f"P{k}", "0")
        element(f"C{k}", "C", f"C{k}")
    element("y", "De")
    previous = "u"
    for k in range(1, n + 1):
        bond(previous, f"S{k}")
        bond(f"S{k}", f"L{k}")
        bond(f"S{k}", f"R{k}")
        bond(f"S{k}", f"P{k}")
        bond(f"P{k}", f"C{k}")
        previous = f"P{k}"
    bond(previous, "y")
    return "\n".join(lines)


def ladder_python(n):
    """The same ladder built with the Python API (fallback when there is no loader)."""
    values = {}
    for k in range(1, n + 1):
        values.update({f"L{k}": 1e-3, f"R{k}": 0.5, f"C{k}": 1e-4})
    bg = BondGraph(f"ladder_{n}", parameters=values)
    bg.add(Se("u"))
    previous = "u"
    for k in range(1, n + 1):
        bg.add(OneJunction(f"S{k}"), I(f"L{k}"), R(f"R{k}"), ZeroJunction(f"P{k}"), C(f"C{k}"))
        bg.connect(previous, f"S{k}")
        bg.connect(f"S{k}", f"L{k}")
        bg.connect(f"S{k}", f"R{k}")
        bg.connect(f"S{k}", f"P{k}")
        bg.connect(f"P{k}", f"C{k}")
        previous = f"P{k}"
    bg.add(De("y"))
    bg.connect(previous, "y")
    return bg


def _loader():
    """``bondgraph.load`` if the model-file reader exists, else None."""
    try:
        import bondgraph.io  # noqa: F401
    except ImportError:
        return None
    return bondgraph.load


def run_once(n, path, load):
    """Time one pass; return (seconds to read, seconds to equations, equations)."""
    clear_cache()  # sympy's cache would favour every repeat after the first
    gc.collect()
    t0 = time.perf_counter()
    bg = load(path) if load is not None else ladder_python(n)
    t1 = time.perf_counter()
    eqs = state_equations(bg)
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, eqs


def repeats_for(n):
    return 5 if n <= 32 else 3 if n <= 128 else 1


def peak_memory(n, path, load):
    """Peak traced memory (bytes) of one pass on the ladder of *n* cells."""
    tracemalloc.start()
    try:
        run_once(n, path, load)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def benchmark(sizes, *, memory=True, out=sys.stdout):
    load = _loader()
    if load is None:
        warnings.warn("bondgraph.load is not available (no bondgraph.io): building the ladders "
                      "in Python, the times exclude reading a file", stacklevel=2)
    rows = []
    with tempfile.TemporaryDirectory(prefix="bg-ladder-") as tmp:
        warm = os.path.join(tmp, "warm_up.toml")
        with open(warm, "w", encoding="utf-8") as fh:
            fh.write(ladder_toml(2))
        run_once(2, warm, load)  # imports and sympy caches, not timed
        header = (f"{'N':>5} {'bonds':>6} {'states':>6} {'reps':>4} {'read s':>8} "
                  f"{'equations s':>11} {'total s':>8} {'ms/cell':>8} {'order':>6}")
        print(header, file=out)
        print("-" * len(header), file=out, flush=True)
        path = None
        for n in sizes:
            path = os.path.join(tmp, f"ladder_{n}.toml")
            with open(path, "w", encoding="utf-8") as fh:
                fh.write(ladder_toml(n))
            times = [run_once(n, path, load) for _ in range(repeats_for(n))]
            read = statistics.median(r for r, _, _ in times)
            equations = statistics.median(e for _, e, _ in times)
            total = statistics.median(r + e for r, e, _ in times)
            eqs = times[-1][2]
            assert len(eqs.states) == 2 * n and not eqs.is_dae
            row = {
                "n": n, "bonds": 5 * n + 1, "states": len(eqs.states), "repeats": len(times),
                "read_s": read, "equations_s": equations, "total_s": total,
                "ms_per_cell": 1e3 * total / n,
            }
            # local growth order: d log(time) / d log(N) against the previous size
            row["order"] = (math.log(total / rows[-1]["total_s"]) / math.log(n / rows[-1]["n"])
                            if rows else None)
            rows.append(row)
            order = f"{row['order']:>6.2f}" if row["order"] is not None else f"{'':>6}"
            print(f"{n:>5} {row['bonds']:>6} {row['states']:>6} {row['repeats']:>4} {read:>8.3f} "
                  f"{equations:>11.3f} {total:>8.3f} {row['ms_per_cell']:>8.2f} {order}",
                  file=out, flush=True)
        peak = None
        if memory and sizes:
            peak = peak_memory(sizes[-1], path, load)
            print(f"peak memory (tracemalloc) of N = {sizes[-1]}: {peak / 2**20:.1f} MiB", file=out)
    big = [r for r in rows if r["n"] >= 32]
    if len(big) >= 2:
        fit = math.log(big[-1]["total_s"] / big[0]["total_s"]) / math.log(big[-1]["n"] / big[0]["n"])
        print(f"growth order from N={big[0]['n']} to N={big[-1]['n']}: {fit:.2f} "
              "(1 = linear, 2 = quadratic)", file=out)
    return {
        "benchmark": "ladder",
        "pipeline": "state_equations(bondgraph.load(path))" if load else "state_equations(ladder_python(n))",
        "python": platform.python_version(),
        "machine": platform.machine(),
        "rows": rows,
        "peak_memory_bytes": peak,
        "peak_memory_n": sizes[-1] if sizes else None,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--max-n", type=int, default=1000,
                        help="largest ladder, in cells (default 1000)")
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    parser.add_argument("--no-memory", action="store_true",
                        help="skip the tracemalloc run of the largest ladder")
    args = parser.parse_args(argv)
    from bondgraph.files import check_output_option

    check_output_option(parser, args.json)  # before the work (the project's output policy)
    sizes = [n for n in SIZES if n <= args.max_n]
    if args.max_n not in sizes and args.max_n > 0:
        sizes.append(args.max_n)
    result = benchmark(sizes, memory=not args.no_memory)
    if args.json:
        from bondgraph.files import write_atomic

        write_atomic(args.json, json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
