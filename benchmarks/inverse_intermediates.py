"""Inverting and evaluating inverses that keep named intermediates (issue 20).

Two families whose inverses are too large to write flat:

* a resistive ladder ending in a capacitor (``Se u -> ... -> 0 Pn (C Cend, De y)``): each cell's
  value uses the next one's twice, so the flat input doubles per cell (2.2e9 tree nodes at 20
  cells; the toolkit refused it before this change);
* a chain of transformers (``benchmarks/algebraic_loops.py::transformer_chain``), whose products
  of ratios the derivation names.

For each size: the time of ``invert``, the number of intermediates, the size written with them
(each definition once), and the time of ``evaluate`` along a smooth output on 200 samples, with
the worst relative error against the closed form or nodal analysis.  Not a test (no assertion
on time): run ``python benchmarks/inverse_intermediates.py [--quick]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import sympy

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import algebraic_loops  # noqa: E402  (the lead's builders)

import inversion  # noqa: E402
from bondgraph import C  # noqa: E402
from bondgraph.expression_walks import fold_shared  # noqa: E402
from bondgraph.intermediates import Intermediate  # noqa: E402


def series(k):
    return 0.2 + 0.01 * (k % 7)


def shunt(k):
    return 20.0 + 0.5 * (k % 5)


def ladder_with_capacitor(n, capacitance=0.8):
    bg = algebraic_loops.resistive_ladder(n, series=series, shunt=shunt)
    bg.add(C("Cend"))
    bg.add_parameter("Cend", capacitance)
    bg.connect(f"P{n}", "Cend")
    return bg


def ladder_input(n, y, dy, capacitance=0.8):
    """Kirchhoff's laws walked back from the capacitor to the source."""
    volts, current = y, capacitance * dy
    for k in range(n, 0, -1):
        current = current + volts / shunt(k)
        volts = volts + series(k) * current
    return volts


def smooth(t, derivative=0):
    t = np.asarray(t, dtype=float)
    value = 0.3 * 3.0 ** derivative * np.sin(3 * t + derivative * np.pi / 2)
    return value + (0.4 if derivative == 0 else 0.0)


def written_size(inverse):
    """Tree nodes of the results and of the intermediates' definitions, each definition once."""
    sizes: dict = {}
    exprs = list(inverse.expressions().values()) + [d for _, d in inverse.intermediates]
    return sum(fold_shared(e, lambda node, parts: 1 + sum(parts),
                           lambda node: () if isinstance(node, Intermediate) else node.args, sizes) for e in exprs)


def measure(label, bg, inputs, outputs, signal, reference):
    start = time.perf_counter()
    inverse = inversion.invert(bg, inputs, outputs)
    inverted = time.perf_counter() - start
    grid = np.linspace(0.0, 2.0, 200)
    start = time.perf_counter()
    values = inverse.evaluate({signal: smooth}, grid)[inputs[0]]
    evaluated = time.perf_counter() - start
    want = reference(grid)
    error = float(np.max(np.abs(values - want)) / np.max(np.abs(want)))
    print(f"{label:<28} invert {inverted:7.2f} s   evaluate {evaluated:6.2f} s   "
          f"intermediates {len(inverse.intermediates):5d}   written {written_size(inverse):8d} nodes   "
          f"error {error:.1e}", flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the smaller sizes only")
    args = parser.parse_args(argv)
    print(f"sympy {sympy.__version__}")
    for n in [20, 50] if args.quick else [20, 50, 100, 200]:
        measure(f"ladder + capacitor, {n} cells", ladder_with_capacitor(n), ["u"], ["y"], "y",
                lambda t, n=n: ladder_input(n, smooth(t), smooth(t, 1)))
    for n in [400] if args.quick else [1000, 5000]:
        ratios = np.array([1.0 + (k % 3) / 10 for k in range(1, n + 1)])
        product = float(np.exp(np.sum(np.log(ratios))))
        measure(f"transformer chain, {n}", algebraic_loops.transformer_chain(n), ["u"], ["v"], "v",
                lambda t, P=product: smooth(t, 1) / P + P * smooth(t))


if __name__ == "__main__":
    main()
