"""Benchmark: long chains downstream of derivative causality, timed from the built graph.

A chain of N transformers with a storage element at its far end that takes
derivative causality, so that every effort (or flow) back along the chain
carries the time derivative ``Dt`` of that element's state:

* ``inertia_chain(n)``: ``Se u -> 1 J0 (I m0) -> TF T1 -> 1 J1 -> ... -> TF Tn
  -> 1 Jn (I mn, R Rl, Df v)``.  Forward (``state_equations``), ``m0`` is
  integral and ``mn`` in derivative causality; inverted for ``v`` by ``u``
  (``inversion.invert``; ``inversion.analyze`` then ``str``), both inertias are.
* ``capacitor_chain(n)``: the dual, ``Sf u -> 0 J0 (C c0) -> TF ... -> 0 Jn
  (C cn, R Rl, De y)``; ``law`` gives ``cn`` a nonlinear law (the tests use a
  cubic ``q = kc e**3``, written ``e = (q/kc)**(1/3)``).

The size of each result is counted with shared subexpressions once (the
definitions of named intermediate values included).  sympy's cache is
cleared before every run; a family stops after one run longer than the
budget (the sizes not reached are listed).

Usage::

    PYTHONPATH=. python benchmarks/derivative_chains.py [--max-n 5000] [--budget 60] [--family NAME] [--json FILE]
"""

import argparse
import json
import os
import sys

import inversion
from bondgraph import C, TF, BondGraph, De, Df, I, OneJunction, R, Se, Sf, ZeroJunction, state_equations
from bondgraph.expression_walks import distinct_nodes
from bondgraph.intermediates import Intermediate

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from timing import sizes_within_budget  # noqa: E402


def ratio(k):
    """The modulus of transformer ``T<k>`` (also used by the tests' closed forms)."""
    return 1.0 + (k % 3) / 10


def inertia_chain(n):
    """``Se u -> 1 J0 (I m0) -> TF T1 -> 1 J1 -> ... -> TF Tn -> 1 Jn (I mn, R Rl, Df v)``."""
    bg = BondGraph(f"inertia_chain_{n}", parameters={"m0": 1.0, "mn": 2.0, "Rl": 1.0})
    bg.add(Se("u"), OneJunction("J0"), I("m0"))
    bg.connect("u", "J0")
    bg.connect("J0", "m0")
    _transformers(bg, n, OneJunction)
    bg.add(I("mn"), R("Rl"), Df("v"))
    for element in ("mn", "Rl", "v"):
        bg.connect(f"J{n}", element)
    return bg


def capacitor_chain(n, law=None):
    """``Sf u -> 0 J0 (C c0) -> TF T1 -> 0 J1 -> ... -> TF Tn -> 0 Jn (C cn, R Rl, De y)``.

    *law* (an energy-variable law ``"e = ..."`` of ``q`` and the parameter
    ``kc``) makes ``cn`` nonlinear; default the linear ``e = q/cn``.
    """
    bg = BondGraph(f"capacitor_chain_{n}", parameters={"c0": 1.0, "Rl": 1.0})
    bg.add(Sf("u"), ZeroJunction("J0"), C("c0"))
    bg.connect("u", "J0")
    bg.connect("J0", "c0")
    _transformers(bg, n, ZeroJunction)
    if law is None:
        bg.add_parameter("cn", 2.0)
        bg.add(C("cn"))
    else:
        bg.add_parameter("kc", 2.0)
        bg.add(C("cn", law=law))
    bg.add(R("Rl"), De("y"))
    for element in ("cn", "Rl", "y"):
        bg.connect(f"J{n}", element)
    return bg


def _transformers(bg, n, junction):
    for k in range(1, n + 1):
        bg.add(TF(f"T{k}"), junction(f"J{k}"))
        bg.add_parameter(f"T{k}", ratio(k))
        bg.connect(f"J{k - 1}", f"T{k}")
        bg.connect(f"T{k}", f"J{k}")


def shared_size(exprs):
    """Distinct subexpressions of *exprs*, through the definitions of named intermediates."""
    return sum(1 for _ in distinct_nodes(
        exprs, lambda node: (node.definition,) if isinstance(node, Intermediate) else node.args))


def run_inertia_forward(n):
    return shared_size(state_equations(inertia_chain(n)).rhs)


def run_inertia_inverse(n):
    return shared_size(inversion.invert(inertia_chain(n), inputs=["u"], outputs=["v"]).inputs.values())


def run_inertia_report(n):
    """``inversion.analyze`` then ``str`` (what ``python -m inversion report`` does)."""
    report = inversion.analyze(inertia_chain(n), inputs=["u"], outputs=["v"])
    if report.inverse is None:
        raise RuntimeError(f"no inverse in the report: {report.reason}")
    str(report)
    return shared_size(report.inverse.inputs.values())


def run_capacitor_forward(n):
    return shared_size(state_equations(capacitor_chain(n)).rhs)


def run_capacitor_inverse(n):
    return shared_size(inversion.invert(capacitor_chain(n), inputs=["u"], outputs=["y"]).inputs.values())


SIZES = (100, 500, 1000, 5000)
FAMILIES = {
    "inertia_chain_state_equations": run_inertia_forward,
    "inertia_chain_invert": run_inertia_inverse,
    "inertia_chain_report": run_inertia_report,
    "capacitor_chain_state_equations": run_capacitor_forward,
    "capacitor_chain_invert": run_capacitor_inverse,
}


def measure(family, max_n, budget, out=sys.stdout):
    # a refusal or a failure is a figure too
    return sizes_within_budget(family, "transformers", FAMILIES[family], SIZES, max_n=max_n, budget=budget,
                               out=out, figures_of=(Exception,))


def build_parser():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--max-n", type=int, default=5000, help="largest chain (default 5000)")
    parser.add_argument("--budget", type=float, default=60.0,
                        help="stop a family after a run longer than this many seconds (default 60)")
    parser.add_argument("--family", choices=sorted(FAMILIES), action="append",
                        help="run only this family (repeatable; default all)")
    parser.add_argument("--json", metavar="FILE", help="write the figures as JSON to FILE")
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    if not 1 <= args.max_n <= 100000:
        build_parser().error("--max-n must be between 1 and 100000")
    if not 0 < args.budget <= 3600:
        build_parser().error("--budget must be in (0, 3600] seconds")
    from bondgraph.files import check_output_option

    check_output_option(build_parser(), args.json)  # before the work (the project's output policy)
    results = {family: measure(family, args.max_n, args.budget) for family in (args.family or FAMILIES)}
    if args.json:
        from bondgraph.files import write_atomic

        write_atomic(args.json, json.dumps(results, indent=2) + "\n")
        print(f"results written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
