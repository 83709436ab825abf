"""Benchmark: operating points and stable inverses, on the case study and on a 50-state model.

Three models:

* the case study's control model inverted for (y, K) (``pneumatic_case.cylinder.inversion_study.inverse_model``):
  flat, so its operating point is the inverse evaluated at rest and its stable
  inverse is the evaluation itself (no zero dynamics);
* a ladder of 25 RLC cells (50 states, ``benchmarks/ladder.py``) with the
  first capacitor's voltage imposed by the source: order 2, a 48-state linear
  zero dynamics (minimum phase);
* the boost converter of the docs figure (nonlinear, non-minimum phase).

Each is timed (median of ``--repeat`` runs, the model's inverse derived once
beforehand): ``operating_point`` (symbolic route, and the numeric route with
sympy's route switched off), and ``evaluate(..., zero_dynamics="stable")``
on ``--samples`` points of a rest-to-rest move.

Usage::

    PYTHONPATH=. python benchmarks/operating_points.py [--repeat 3] [--samples 2001] [--json FILE]
"""

import argparse
import json
import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import inversion  # noqa: E402
from bondgraph import De  # noqa: E402
from inversion.trajectories import constant, rest_to_rest  # noqa: E402
from timing import median_time  # noqa: E402


#: CPU seconds of each timed step (the machine is shared: wall times include waiting).
CPU = {}


def _median(func, repeat, key=None):
    wall, cpu, value = median_time(func, repeat)
    if key is not None:
        CPU[key] = cpu
    return wall, value


def ladder_inverse(cells=25):
    from ladder import ladder_python

    bg = ladder_python(cells)
    bg.add(De("v1"))
    bg.connect("P1", "v1")
    return inversion.invert(bg, ["u"], ["v1"])


def boost_inverse():
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples"))
    from stable_inversion import boost

    return inversion.invert(boost(), ["d"], ["v"])


def _numeric_route(func):
    import inversion.operating_point as op

    saved = op._symbolic_solutions
    op._symbolic_solutions = lambda *args: None
    try:
        return func()
    finally:
        op._symbolic_solutions = saved


def benchmark(repeat=3, samples=2001):
    from pneumatic_case.cylinder.inversion_study import inverse_model

    results = {}
    t0 = time.perf_counter()
    case = inverse_model()
    results["case_study_inverse_s"] = time.perf_counter() - t0
    at = {"y": 0.05, "K": 2500.0}
    results["case_study_operating_point_s"], point = _median(
        lambda: case.operating_point(at), repeat, "case_study_operating_point_s")
    results["case_study_operating_point_inputs"] = {k: float(v) for k, v in point.inputs.items()}
    tgrid = np.linspace(0.0, 2.0, samples)
    move = {"y": rest_to_rest(0.25, 1.25, -0.15, 0.15, smoothness=3), "K": constant(2500.0)}
    results["case_study_stable_inverse_s"], _ = _median(
        lambda: case.evaluate(move, tgrid, zero_dynamics="stable"), repeat, "case_study_stable_inverse_s")

    t0 = time.perf_counter()
    ladder = ladder_inverse()
    results["ladder_states"] = len(ladder.graph.state_names())
    results["ladder_zero_dynamics_states"] = len(ladder.zero_dynamics)
    results["ladder_inverse_s"] = time.perf_counter() - t0
    results["ladder_operating_point_symbolic_s"], point = _median(
        lambda: ladder.operating_point({"v1": 0.2}), repeat, "ladder_operating_point_symbolic_s")
    results["ladder_operating_point_method"] = point.method
    results["ladder_slowest_zero"] = float(max(point.eigenvalues.real))
    results["ladder_operating_point_numeric_s"], _ = _median(
        lambda: _numeric_route(lambda: ladder.operating_point({"v1": 0.2})), repeat,
        "ladder_operating_point_numeric_s")
    lgrid = np.linspace(0.0, 0.6, samples)
    lmove = {"v1": rest_to_rest(0.05, 0.15, 0.0, 0.2, smoothness=2)}
    results["ladder_stable_inverse_s"], _ = _median(
        lambda: ladder.evaluate(lmove, lgrid, zero_dynamics="stable"), repeat, "ladder_stable_inverse_s")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        results["ladder_causal_inverse_s"], _ = _median(
            lambda: ladder.evaluate(lmove, lgrid, z0={}), repeat, "ladder_causal_inverse_s")

    boost = boost_inverse()
    results["boost_operating_point_s"], _ = _median(
        lambda: boost.operating_point({"v": 24.0}), repeat, "boost_operating_point_s")
    bgrid = np.linspace(-2.5e-3, 3e-3, samples)
    bmove = {"v": rest_to_rest(0.0, 1e-3, 18.0, 24.0, smoothness=3)}
    results["boost_stable_inverse_s"], _ = _median(
        lambda: boost.evaluate(bmove, bgrid, zero_dynamics="stable"), repeat, "boost_stable_inverse_s")
    results["samples"] = samples
    results["cpu_s"] = dict(CPU)
    results["load_average"] = list(os.getloadavg())
    return results


def main(argv=None):
    """Command line: print the figures (and write them as JSON)."""
    parser = argparse.ArgumentParser(prog="operating_points", description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--samples", type=int, default=2001)
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = parser.parse_args(argv)
    from bondgraph.files import check_output_option

    check_output_option(parser, args.json)  # before the work (the project's output policy)
    r = benchmark(repeat=args.repeat, samples=args.samples)
    print(f"case study (flat, y and K): operating point {r['case_study_operating_point_s']:.3f} s, "
          f"stable inverse on {r['samples']} samples {r['case_study_stable_inverse_s']:.3f} s")
    print(f"ladder, {r['ladder_states']} states, {r['ladder_zero_dynamics_states']}-state zero dynamics: "
          f"inverse {r['ladder_inverse_s']:.2f} s, operating point {r['ladder_operating_point_symbolic_s']:.2f} s "
          f"({r['ladder_operating_point_method']}), numeric route {r['ladder_operating_point_numeric_s']:.2f} s, "
          f"stable inverse {r['ladder_stable_inverse_s']:.2f} s (causal {r['ladder_causal_inverse_s']:.2f} s)")
    print(f"boost converter: operating point {r['boost_operating_point_s']:.3f} s, stable inverse "
          f"{r['boost_stable_inverse_s']:.3f} s")
    if args.json:
        from bondgraph.files import write_atomic

        write_atomic(args.json, json.dumps(r, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
