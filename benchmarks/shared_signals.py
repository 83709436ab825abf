"""Inversion for a signal shared by several elements: what the whole-relation condition costs.

A ganged potentiometer: ``Se V -> [1 (MR r*u) -> 0 (C c_k)] x N -> De y``, every resistor
modulated by the one command ``u``.  The inverse is solved from the law of the resistor the
path leaves by; the others use the value found, which feeds back into the relation ``u`` is
solved from (through the rates of the capacitors before it), so its existence condition is
derived a second time with ``u`` kept unknown (:func:`inversion.bicausal.signal_slopes`).
Figures (median of ``--repeat`` runs, each in a cold sympy cache): the whole inversion, and the
share of it spent on the condition.

    PYTHONPATH=. python benchmarks/shared_signals.py [--sizes 2 4 8] [--repeat 3] [--json FILE]
"""

import argparse
import json
import statistics
import time

__all__ = ["ganged_ladder", "benchmark", "main"]


def ganged_ladder(n):
    """The ganged potentiometer of the module docstring with *n* cells."""
    from bondgraph import C, MR, BondGraph, De, OneJunction, Se, ZeroJunction

    bg = BondGraph(f"ganged_{n}", parameters={"r": 1.0, **{f"c{k}": 1.0 + 0.1 * k for k in range(1, n + 1)}})
    bg.add(Se("V", value="1", inputs=[]), De("y"))
    previous = "V"
    for k in range(1, n + 1):
        bg.add(OneJunction(f"J{k}"), MR(f"R{k}", parameter="r*u", inputs=["u"]), ZeroJunction(f"Z{k}"),
               C(f"C{k}", parameter=f"c{k}"))
        bg.connect(previous, f"J{k}")
        bg.connect(f"J{k}", f"R{k}")
        bg.connect(f"J{k}", f"Z{k}")
        bg.connect(f"Z{k}", f"C{k}")
        previous = f"Z{k}"
    bg.connect(previous, "y")
    return bg


def _once(n):
    from sympy.core.cache import clear_cache

    import inversion
    from bondgraph.causal_model import CausalModel
    from inversion.bicausal import bicausal_assignment, signal_slopes
    from inversion.paths import CausalGraph

    clear_cache()
    bg = ganged_ladder(n)
    start = time.perf_counter()
    inversion.invert(bg, ["u"], ["y"])
    total = time.perf_counter() - start
    clear_cache()
    cg = CausalGraph(bg)
    bi = bicausal_assignment(cg, cg.disjoint_paths(["u"], ["y"]))
    model = CausalModel(bi.causality)
    model.derivation  # noqa: B018 - built first: only the condition is timed below
    start = time.perf_counter()
    signal_slopes(bi, model)
    return total, time.perf_counter() - start


def benchmark(*, sizes=(2, 4, 8), repeat=3):
    """Inversion time and condition time for each ladder size; a dict of figures."""
    out = {}
    for n in sizes:
        runs = [_once(n) for _ in range(repeat)]
        out[n] = {"invert_s": statistics.median(r[0] for r in runs),
                  "condition_s": statistics.median(r[1] for r in runs)}
    return out


def main(argv=None):
    """Command line: print the figures (and write them as JSON)."""
    parser = argparse.ArgumentParser(prog="shared_signals", description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[2, 4, 8])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = parser.parse_args(argv)
    from bondgraph.files import check_output_option, write_atomic

    check_output_option(parser, args.json)  # before the work (the project's output policy)
    result = benchmark(sizes=args.sizes, repeat=args.repeat)
    for n, fig in result.items():
        print(f"ganged ladder, {n} cells: invert {fig['invert_s']:.3f} s, "
              f"of which the whole-relation condition {fig['condition_s']:.3f} s")
    if args.json:
        write_atomic(args.json, json.dumps({str(k): v for k, v in result.items()}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
