"""Benchmark: code generation and the Lie route on the inverse of a long chain of transformers.

The inverse of ``transformer_chain(n)`` (benchmarks/algebraic_loops.py) keeps
named intermediate values above a few hundred transformers.  Timed, from the
inverse model: the numpy function (``inverse_to_numpy``), the standalone
module (``inverse_to_source``), the C module (``inverse_to_c``) and its build
with the strict flags (``build_shared_library``), the relative degree by Lie
derivatives of the forward state equations (``lie_analysis``) and the
python-control flat system (``to_flatsys``).  Each result is checked against
the closed form of the chain (the products of the ratios), and the generated
sizes are reported (they grow linearly with n).

Usage::

    PYTHONPATH=. python benchmarks/chain_codegen.py [--n 5000] [--json FILE]
"""

import argparse
import json
import math
import os
import sys
import tempfile
import time

import sympy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import inversion  # noqa: E402
from algebraic_loops import transformer_chain  # noqa: E402
from bondgraph import state_equations  # noqa: E402
from inversion.ccodegen import CompiledModule, build_shared_library, inverse_to_c  # noqa: E402
from inversion.codegen import inverse_to_numpy, inverse_to_source  # noqa: E402
from inversion.flatness import lie_analysis  # noqa: E402


def closed_form(n, v, dv):
    """``u`` of the chain: ``Rl prod T v + m0 v' / prod T`` (``m0 = Rl = 1``), in log space for large n."""
    log_product = sum(math.log(1.0 + (k % 3) / 10) for k in range(1, n + 1))
    return math.exp(log_product) * v + dv * math.exp(-log_product)


def timed(label, results, func):
    """Wall and CPU seconds of *func* (on a loaded machine the CPU time says more)."""
    start, cpu = time.perf_counter(), time.process_time()
    value = func()
    results[label] = round(time.perf_counter() - start, 3)
    results[label + " (cpu)"] = round(time.process_time() - cpu, 3)
    print(f"{label:>28}: {results[label]:8.3f} s wall, {results[label + ' (cpu)']:8.3f} s cpu", flush=True)
    return value


def run(n):
    results = {"n": n}
    bg = transformer_chain(n)
    inverse = timed("invert", results, lambda: inversion.invert(bg, ["u"], ["v"]))
    results["intermediates"] = len(inverse.intermediates)
    v, dv = 0.5, 2.0
    expected = closed_form(n, v, dv)
    function = timed("inverse_to_numpy", results, lambda: inverse_to_numpy(inverse))
    got = float(function(v, dv)["u"])
    results["numpy relative error"] = abs(got - expected) / abs(expected)
    source = timed("inverse_to_source (symbolic)", results,
                   lambda: inverse_to_source(inverse, bind_parameters=False))
    results["python source lines"] = source.count("\n")
    module = timed("inverse_to_c", results, lambda: inverse_to_c(inverse))
    results["c source lines"] = module.source.count("\n")
    with tempfile.TemporaryDirectory() as folder:
        built = timed("C build (strict flags, -O2)", results, lambda: build_shared_library(module, folder))
        compiled = CompiledModule(module, built.path).function("inverse")
        got_c = compiled(v, dv)["u"]
    results["c relative error"] = abs(got_c - expected) / abs(expected)
    eqs = timed("state_equations", results, lambda: state_equations(bg))
    lie = timed("lie_analysis", results,
                lambda: lie_analysis(eqs.states, eqs.rhs, [sympy.Symbol("u")], [eqs.outputs["v"]]))
    results["relative degree"] = lie.relative_degrees[0]
    results["inverse order"] = inverse.orders["v"]
    try:
        from inversion.flatsys_export import to_flatsys

        system = timed("to_flatsys", results, lambda: to_flatsys(inverse))
        _, force = system.reverse([[v, dv]])
        results["flatsys relative error"] = abs(float(force[0]) - expected) / abs(expected)
    except ImportError:
        results["to_flatsys"] = "python-control not installed"
    for key in ("numpy relative error", "c relative error", "flatsys relative error", "relative degree",
                "inverse order", "intermediates", "python source lines", "c source lines"):
        if key in results:
            print(f"{key:>28}: {results[key]}")
    return results


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=5000)
    parser.add_argument("--json", help="write the figures to this file")
    args = parser.parse_args()
    from bondgraph.files import check_output_option, write_atomic

    check_output_option(parser, args.json)  # before the work (the project's output policy)
    if args.n < 1:
        parser.error(f"--n must be at least 1 (got {args.n})")
    results = run(args.n)
    if args.json:
        write_atomic(args.json, json.dumps(results, indent=2) + "\n")
        print(f"results written to {args.json}")


if __name__ == "__main__":
    main()
