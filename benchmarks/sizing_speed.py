"""Speed of sizing by inversion: trajectory samples per second through the generated inverse.

Two figures:

* ``generated_code``: the vectorised numpy function the toolkit generates
  from the case study's inverse model (``InverseModel.to_numpy``, parameters
  bound), called on one array of moves (``--durations`` move durations x 802
  samples each, the up and down strokes) -- the pressures (7) and the flows
  (14)-(15) of every sample; median over ``--repeat`` calls;
* ``sweep``: the whole sizing sweep of :func:`pneumatic_case.studies.sizing.sizing_study`
  on the default grid (7 ISO cylinders x 25 valves x 96 durations: the
  inverse, the valve capacities and the model (16) voltages for every valve,
  the frontier), run in this process (``workers=1``), samples per second of
  wall time::

    PYTHONPATH=. python benchmarks/sizing_speed.py [--durations 1000] [--repeat 5] [--json FILE]

The issue asks for at least 1e6 samples per second through the generated code.
"""

import argparse
import json
import statistics
import sys
import time

__all__ = ["benchmark", "main"]


def benchmark(*, durations=1000, repeat=5):
    """Time the generated inverse on a grid of moves, and the whole sizing sweep.

    Parameters
    ----------
    durations : int, optional
        Move durations in the array given to the generated code.
    repeat : int, optional
        Calls timed (median reported).

    Returns
    -------
    dict
        ``generated_code``: ``samples``, ``seconds`` (median), ``samples_per_s``,
        ``runs_s``; ``sweep``: ``samples``, ``seconds``, ``samples_per_s``,
        ``design_points`` (cylinders x valves x durations),
        ``sample_valve_checks_per_s``.
    """
    import numpy as np

    from pneumatic_case.studies.feasibility import _numeric_parameters
    from pneumatic_case.cylinder.inversion_study import inverse_model
    from pneumatic_case.cylinder.parameters import CylinderParameters
    from pneumatic_case.studies.sizing import move_signals, sizing_study

    t0 = time.perf_counter()
    f = inverse_model().to_numpy(parameters=_numeric_parameters(CylinderParameters()))
    build_s = time.perf_counter() - t0
    d = move_signals(np.geomspace(0.1, 4.0, durations))
    K = np.full_like(d["y"], 2500.0)
    dK = np.zeros_like(K)
    args = (d["y"], d["v"], d["a"], d["j"], K, dK)
    f(*args)  # warm
    runs = []
    for _ in range(repeat):
        start = time.perf_counter()
        out = f(*args)
        runs.append(time.perf_counter() - start)
    if not all(np.all(np.isfinite(out[k])) for k in ("P_P", "P_N", "q_P", "q_N")):
        raise RuntimeError("the generated inverse returned non-finite values")
    samples = int(d["y"].size)
    seconds = statistics.median(runs)
    sizing_study(((0.032, 0.012),), (1.0,), (1e-2,), workers=1)  # warm the caches of this process
    start = time.perf_counter()
    study = sizing_study(workers=1)
    sweep_s = time.perf_counter() - start
    rows = study.rows
    return {"build_s": build_s,
            "generated_code": {"samples": samples, "seconds": seconds, "samples_per_s": samples / seconds,
                               "runs_s": runs},
            "sweep": {"samples": study.samples, "seconds": sweep_s, "samples_per_s": study.samples / sweep_s,
                      "design_points": len(rows) * rows[0].capacities.size * rows[0].durations.size,
                      "sample_valve_checks_per_s": study.samples * rows[0].capacities.size / sweep_s}}


def main(argv=None):
    """Run the benchmark and print the results; return the exit status."""
    parser = argparse.ArgumentParser(prog="sizing_speed", description=__doc__.split("\n\n")[0])
    parser.add_argument("--durations", type=int, default=1000, help="move durations in the array (default 1000)")
    parser.add_argument("--repeat", type=int, default=5, help="timed calls (median; default 5)")
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = parser.parse_args(argv)
    from bondgraph.files import check_output_option

    check_output_option(parser, args.json)  # before the work (the project's output policy)
    if args.durations < 1 or args.repeat < 1:
        parser.error("--durations and --repeat must be >= 1")
    r = benchmark(durations=args.durations, repeat=args.repeat)
    g, s = r["generated_code"], r["sweep"]
    print(f"generated inverse built in {r['build_s']:.3f} s")
    print(f"generated code: {g['samples']} trajectory samples in {g['seconds'] * 1e3:.1f} ms (median of "
          f"{len(g['runs_s'])}): {g['samples_per_s']:.3g} samples/s "
          f"({'meets' if g['samples_per_s'] >= 1e6 else 'BELOW'} the 1e6 samples/s target)")
    print(f"whole sizing sweep, one process: {s['samples']} samples ({s['design_points']} design points) in "
          f"{s['seconds']:.2f} s: {s['samples_per_s']:.3g} samples/s, each checked against every valve of the grid "
          f"({s['sample_valve_checks_per_s']:.3g} sample-valve checks/s)")
    if args.json:
        from bondgraph.files import write_atomic

        write_atomic(args.json, json.dumps(r, indent=2) + "\n")
        print(f"results written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
