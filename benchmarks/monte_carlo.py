"""Wall time of a Monte Carlo of closed-loop runs against perturbed plants.

Runs :func:`pneumatic_case.studies.robustness.monte_carlo` as ``python -m
pneumatic_case robustness`` does by default: ``--runs`` random plants (every
factor of :data:`pneumatic_case.studies.robustness.FACTOR_RANGES` drawn at once,
seeded) on the full 5 s figure 8 scenario, one closed-loop run per plant and
law (default 50 plants x both laws = 100 runs), on a process pool of
``--workers`` processes; the wall time includes the pool's start, the
imports and the code generation in each worker.  The issue asks for 100
closed-loop runs in under 2 minutes on 2 cores::

    PYTHONPATH=. python benchmarks/monte_carlo.py [--runs 50] [--laws paper,improved] [--workers 2] [--json FILE]
"""

import argparse
import json
import os
import resource
import sys
import time

__all__ = ["benchmark", "main"]


def benchmark(*, runs=50, laws=("paper", "improved"), workers=2, seed=0, calibrated=True):
    """Time the Monte Carlo.

    Returns
    -------
    dict
        ``closed_loop_runs``, ``plants``, ``laws``, ``workers``, ``wall_s``,
        ``runs_per_s``, ``load_average`` (1 min, before and after: other work
        on the machine slows the runs), ``cpu_s`` (user + system time of this
        process and its finished workers: the work itself, whatever the
        load), ``cpu_s_per_run``, ``all_bounds_met`` (fraction per law).
    """
    from pneumatic_case.studies.robustness import RobustnessStudy, _failures, monte_carlo

    def cpu():
        own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
        return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime

    load_before = os.getloadavg()[0]
    cpu_before = cpu()
    start = time.perf_counter()
    rows = monte_carlo(runs, laws=laws, seed=seed, workers=workers, calibrated=calibrated)
    wall = time.perf_counter() - start
    cpu_s = cpu() - cpu_before
    summary = RobustnessStudy([], rows, laws).monte_carlo_summary()
    return {"closed_loop_runs": len(rows), "plants": runs, "laws": list(laws), "workers": workers, "wall_s": wall,
            "runs_per_s": len(rows) / wall, "load_average": [load_before, os.getloadavg()[0]],
            "cpu_s": cpu_s, "cpu_s_per_run": cpu_s / len(rows),
            "all_bounds_met": {law: s["fraction_all_met"] for law, s in summary.items()},
            "calibrated": bool(calibrated), "summary": summary,
            "failures": [{"draw": r["draw"], "law": r["law"], "missed": _failures(r)} for r in rows if not r["all_met"]],
            "rows": rows}


def main(argv=None):
    """Run the benchmark and print the results; return the exit status."""
    parser = argparse.ArgumentParser(prog="monte_carlo", description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=50, help="random plants (default 50)")
    parser.add_argument("--laws", default="paper,improved", help="comma-separated laws (default: paper,improved)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    parser.add_argument("--uncalibrated", action="store_true",
                        help="the nominal model without the bench's calibration (default: calibrated)")
    args = parser.parse_args(argv)
    from bondgraph.files import check_output_option

    check_output_option(parser, args.json)  # before the work (the project's output policy)
    if args.runs < 1 or args.workers < 1:
        parser.error("--runs and --workers must be >= 1")
    laws = tuple(name.strip() for name in args.laws.split(",") if name.strip())
    r = benchmark(runs=args.runs, laws=laws, workers=args.workers, calibrated=not args.uncalibrated)
    verdict = "under" if r["wall_s"] < 120.0 else "OVER"
    print(f"{r['closed_loop_runs']} closed-loop runs (5 s of figure 8 each; {r['plants']} plants x laws "
          f"{', '.join(r['laws'])}) on {r['workers']} workers: {r['wall_s']:.1f} s wall, {verdict} the 2 min target "
          f"(load average {r['load_average'][0]:.1f} before, {r['load_average'][1]:.1f} after)")
    print(f"  CPU time {r['cpu_s']:.1f} s ({r['cpu_s_per_run']:.2f} s a run): {r['cpu_s'] / r['workers']:.1f} s of "
          f"wall time on {r['workers']} idle cores")
    for law, share in r["all_bounds_met"].items():
        print(f"  {law}: every bound met in {100 * share:.0f} % of the runs"
              + (" (calibrated)" if r["calibrated"] else " (uncalibrated)"))
    for failure in r["failures"]:
        print(f"    plant {failure['draw']} {failure['law']}: {'; '.join(failure['missed'])}")
    if args.json:
        from bondgraph.files import write_atomic

        write_atomic(args.json, json.dumps(r, indent=2, default=list) + "\n")
        print(f"results written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
