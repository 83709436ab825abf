"""Benchmark: algebraic loops and coupled derivatives, solved as the sparse linear systems they are.

Three families of models, timed from the built graph to the result:

* a purely resistive ladder of N cells (``Se u -> 1 (R) -> 0 (R) -> ...``,
  ``De y`` at the end): SCAP leaves every resistor free, so the whole ladder
  is one algebraic loop of 8N - 2 variables; ``state_equations``;
* N capacitors on one 0-junction fed through a resistor: one capacitor
  integral, N - 1 in derivative causality, their derivatives coupled
  through the junction's rate; ``state_equations``;
* a chain of N transformers between an effort source with an inertia and a
  damper with a flow detector; ``inversion.analyze`` then ``str`` (what
  ``python -m inversion report`` does).

For each family the sizes double until one run exceeds the budget (the
time of the last run is reported, and the sizes not reached are listed).
The size of each result is counted with shared subexpressions once (the
number of distinct subexpressions, the definitions of named intermediate
values included): linear in N when the elimination keeps the result linear.  sympy's cache is cleared before every run.

Usage::

    PYTHONPATH=. python benchmarks/algebraic_loops.py [--max-n 500] [--budget 60] [--json FILE]
"""

import argparse
import json
import os
import sys

import inversion
from bondgraph import C, TF, BondGraph, De, Df, I, OneJunction, R, Se, ZeroJunction, state_equations

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from timing import sizes_within_budget  # noqa: E402


def resistive_ladder(n, series=lambda k: 1.0 + k % 3, shunt=lambda k: 2.0 + k % 5):
    """``Se u -> 1 S1 (R Rs1) -> 0 P1 (R Rp1) -> 1 S2 ... -> 0 Pn (De y)``: SCAP leaves every R free.

    *series* and *shunt* give the values of ``Rs<k>`` and ``Rp<k>`` (also used by
    tests/bondgraph/test_algebraic_loops.py, which checks the result against nodal analysis).
    """
    bg = BondGraph(f"resistive_ladder_{n}")
    bg.add(Se("u"))
    previous = "u"
    for k in range(1, n + 1):
        bg.add(OneJunction(f"S{k}"), R(f"Rs{k}"), ZeroJunction(f"P{k}"), R(f"Rp{k}"))
        bg.add_parameter(f"Rs{k}", series(k))
        bg.add_parameter(f"Rp{k}", shunt(k))
        for a, b in [(previous, f"S{k}"), (f"S{k}", f"Rs{k}"), (f"S{k}", f"P{k}"), (f"P{k}", f"Rp{k}")]:
            bg.connect(a, b)
        previous = f"P{k}"
    bg.add(De("y"))
    bg.connect(previous, "y")
    return bg


def capacitors(n, capacitance=lambda k: 1.0 + k % 7, resistance=1.0):
    """``Se u -> 1 J (R R0) -> 0 K (C1 ... Cn, De y)``: all but one capacitor in derivative causality."""
    bg = BondGraph(f"capacitors_{n}", parameters={"R0": resistance})
    bg.add(Se("u"), OneJunction("J"), R("R0"), ZeroJunction("K"), De("y"))
    for a, b in [("u", "J"), ("J", "R0"), ("J", "K"), ("K", "y")]:
        bg.connect(a, b)
    for k in range(1, n + 1):
        bg.add(C(f"C{k}"))
        bg.add_parameter(f"C{k}", capacitance(k))
        bg.connect("K", f"C{k}")
    return bg


def transformer_chain(n):
    """``Se u -> 1 J0 (I m0) -> TF T1 -> 1 J1 -> ... -> TF Tn -> 1 Jn (R Rl, Df v)``."""
    bg = BondGraph(f"transformers_{n}", parameters={"m0": 1.0, "Rl": 1.0})
    bg.add(Se("u"), OneJunction("J0"), I("m0"))
    bg.connect("u", "J0")
    bg.connect("J0", "m0")
    previous = "J0"
    for k in range(1, n + 1):
        bg.add(TF(f"T{k}"), OneJunction(f"J{k}"))
        bg.add_parameter(f"T{k}", 1.0 + (k % 3) / 10)
        bg.connect(previous, f"T{k}")
        bg.connect(f"T{k}", f"J{k}")
        previous = f"J{k}"
    bg.add(R("Rl"), Df("v"))
    bg.connect(previous, "Rl")
    bg.connect(previous, "v")
    return bg


def shared_size(exprs):
    """Distinct subexpressions of *exprs* (each counted once however often it is shared)."""
    seen, stack = set(), list(exprs)
    while stack:
        node = stack.pop()
        if node not in seen:
            seen.add(node)
            stack.extend(node.args)
    return len(seen)


def equations_size(eqs):
    """Distinct subexpressions of the rates, outputs and named intermediates of *eqs*."""
    return shared_size(list(eqs.rhs) + list(eqs.outputs.values()) + [e for _, e in eqs.intermediates])


def run_ladder(n):
    return equations_size(state_equations(resistive_ladder(n)))


def run_capacitors(n):
    return equations_size(state_equations(capacitors(n)))


def run_transformers(n):
    report = inversion.analyze(transformer_chain(n), inputs=["u"], outputs=["v"])
    return len(str(report))


FAMILIES = {
    "resistive_ladder": ("cells", run_ladder, (5, 10, 25, 50, 100, 200, 500)),
    "capacitors_on_one_junction": ("capacitors", run_capacitors, (10, 25, 50, 100, 200, 500, 1000)),
    "transformer_chain_report": ("transformers", run_transformers, (25, 50, 100, 200, 500, 1000, 5000)),
}


def measure(family, max_n, budget, out=sys.stdout):
    unit, run, sizes = FAMILIES[family]
    return sizes_within_budget(family, unit, run, sizes, max_n=max_n, budget=budget, out=out)


def build_parser():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--max-n", type=int, default=5000, help="largest size of any family (default 5000)")
    parser.add_argument("--budget", type=float, default=60.0,
                        help="stop a family after a run longer than this many seconds (default 60)")
    parser.add_argument("--json", metavar="FILE", help="write the figures as JSON to FILE")
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    if args.max_n < 1 or args.max_n > 100000:
        build_parser().error("--max-n must be between 1 and 100000")
    if not 0 < args.budget <= 3600:
        build_parser().error("--budget must be in (0, 3600] seconds")
    from bondgraph.files import check_output_option

    check_output_option(build_parser(), args.json)  # before the work (the project's output policy)
    results = {family: measure(family, args.max_n, args.budget) for family in FAMILIES}
    if args.json:
        from bondgraph.files import write_atomic

        write_atomic(args.json, json.dumps(results, indent=2) + "\n")
        print(f"results written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
