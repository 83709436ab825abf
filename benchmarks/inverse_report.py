"""Benchmark: the report of an inverse model whose values refer to named intermediates.

A chain of N transformers (``benchmarks/algebraic_loops.py::transformer_chain``)
keeps named intermediate values above ``bondgraph.derivation.CHAIN_FLAT_LIMIT``
(about 300 links).  For each N this times, from a cold sympy cache, what
``python -m inversion report`` and ``report --json`` do: ``inversion.analyze``,
then ``str`` of the report, then ``as_dict`` and ``json.dumps``; and says
whether the inverse was derived, its orders and how many "where" lines the
text has.

Usage::

    PYTHONPATH=. python benchmarks/inverse_report.py [--sizes 500,1000,2000,5000] [--json FILE]
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

from sympy.core.cache import clear_cache

import inversion

sys.path.insert(0, str(Path(__file__).resolve().parent))
from algebraic_loops import transformer_chain  # noqa: E402  (the one builder of the chain)


def measure(n):
    """Seconds of analyze, str and as_dict + json.dumps on a chain of *n* transformers, and what they gave."""
    bg = transformer_chain(n)
    clear_cache()
    start = time.perf_counter()
    report = inversion.analyze(bg, inputs=["u"], outputs=["v"])
    analyzed = time.perf_counter()
    text = str(report)
    printed = time.perf_counter()
    data = json.dumps(report.as_dict())
    dumped = time.perf_counter()
    lines = text.splitlines()
    where = lines.index("  where (in this order)") if "  where (in this order)" in lines else None
    where_lines = sum(1 for line in lines[where + 1:] if line.startswith("    _")) if where is not None else 0
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    return {"n": n, "analyze_s": analyzed - start, "str_s": printed - analyzed, "as_dict_s": dumped - printed,
            "inverse_derived": report.inverse is not None, "orders": report.orders,
            "lie_relative_degrees": report.lie.relative_degrees if report.lie is not None else None,
            "text_chars": len(text), "json_chars": len(data), "where_lines": where_lines, "load_average": load}


def build_parser():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default="500,1000,2000,5000", help="chain lengths, comma-separated")
    parser.add_argument("--json", metavar="FILE", help="write the figures as JSON to FILE")
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        sizes = [int(part) for part in args.sizes.split(",")]
    except ValueError:
        parser.error(f"--sizes must be comma-separated integers (got {args.sizes!r:.60})")
    if not sizes or any(not 1 <= n <= 20000 for n in sizes):
        parser.error("--sizes must each be between 1 and 20000")
    from bondgraph.files import check_output_option

    check_output_option(parser, args.json)  # before the work (the project's output policy)
    rows = []
    for n in sizes:
        row = measure(n)
        rows.append(row)
        load = row["load_average"]
        print(f"{n} transformers: analyze {row['analyze_s']:.2f} s, str {row['str_s']:.2f} s, "
              f"as_dict+json {row['as_dict_s']:.2f} s; inverse {'derived' if row['inverse_derived'] else 'not derived'}"
              f", orders {row['orders']}, Lie {row['lie_relative_degrees']}, {row['where_lines']} where lines, {row['text_chars']} chars"
              + (f" (load average {load:.1f})" if load is not None else ""), flush=True)
    if args.json:
        from bondgraph.files import write_atomic

        write_atomic(args.json, json.dumps(rows, indent=2) + "\n")
        print(f"results written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
