"""Speed of the closed-loop simulation of the case study.

Builds each plant once (timed and reported on its own), then runs each full
5 s closed-loop scenario (the paper's figures 7 and 8) several times and
reports the median real-time factor (simulated seconds per second of
computation; above 1 is faster than real time)::

    PYTHONPATH=. python benchmarks/closed_loop_speed.py [--repeat 3] [--json FILE]

Configurations: the fair plant (``PlantParameters()``: Karnopp stick-slip
friction, sensor noise, valve delay) with the improved and the paper's law,
and the first release's plant (tanh friction, no noise, no delay) with the
paper's law, to show what the fair plant costs.

The wall time of a run is the one :func:`pneumatic_case.bench.simulation.simulate`
measures around its sampling loop (controller, sensors and plant
integration); the controller's code generation at the start of each run is
timed separately as ``setup_s``.
"""

import argparse
import json
import statistics
import sys
import time

__all__ = ["benchmark", "main", "CONFIGURATIONS"]

#: (label, plant, controller law) of the timed configurations.
CONFIGURATIONS = (
    ("fair plant, improved law", "fair", "improved"),
    ("fair plant, paper's law", "fair", "paper"),
    ("first-release plant, paper's law", "first release", "paper"),
)


def benchmark(*, repeat=3, scenarios=("fig7", "fig8"), configurations=CONFIGURATIONS):
    """Time the closed-loop scenarios.

    Parameters
    ----------
    repeat : int, optional
        Runs per scenario; the median is reported.
    scenarios : sequence of str, optional
        Names among :func:`pneumatic_case.bench.scenarios.scenarios`.
    configurations : sequence of (str, str, str), optional
        ``(label, plant, law)`` with plant ``"fair"`` or ``"first release"``.

    Returns
    -------
    dict
        ``plant_build_s`` (fair plant), ``plant_build_s_by_plant``,
        ``scenarios`` (the first configuration's) and, under
        ``configurations``, per configuration label and scenario,
        ``real_time_factor`` (median), ``real_time_factors`` (all runs),
        ``loop_s`` (median wall time of the sampling loop), ``setup_s``
        (median time outside the loop) and ``simulated_s``.
    """
    from pneumatic_case.cli import first_release_plant
    from pneumatic_case.cylinder.parameters import CylinderParameters
    from pneumatic_case.bench.plant import Plant, PlantParameters
    from pneumatic_case.bench.scenarios import scenarios as all_scenarios
    from pneumatic_case.bench.simulation import simulate

    params = CylinderParameters()
    available = all_scenarios()
    plants, build = {}, {}
    for key, plant_params in (("fair", PlantParameters(cylinder=params)), ("first release", first_release_plant(params))):
        t0 = time.perf_counter()
        plants[key] = Plant(plant_params)
        build[key] = time.perf_counter() - t0
    result = {"plant_build_s": build["fair"], "plant_build_s_by_plant": build, "repeat": int(repeat),
              "configurations": {}}
    for label, plant_key, law in configurations:
        entry = result["configurations"][label] = {}
        for name in scenarios:
            scenario = available[name]
            factors, loops, setups = [], [], []
            for _ in range(repeat):
                start = time.perf_counter()
                run = simulate(scenario, params=params, plant=plants[plant_key], controller=law)
                total = time.perf_counter() - start
                factors.append(run.real_time_factor)
                loops.append(run.wall_time)
                setups.append(total - run.wall_time)
            entry[name] = {
                "real_time_factor": statistics.median(factors),
                "real_time_factors": factors,
                "loop_s": statistics.median(loops),
                "setup_s": statistics.median(setups),
                "simulated_s": float(run.t[-1] - run.t[0]),
            }
    # the first configuration also under the keys of the first release (benchmarks/run_all.py reads them)
    result["scenarios"] = result["configurations"][configurations[0][0]]
    return result


def _write_json_atomic(path, data):
    from bondgraph.files import write_atomic

    write_atomic(path, json.dumps(data, indent=2) + "\n")


def main(argv=None):
    """Run the benchmark and print the results; return the exit status."""
    parser = argparse.ArgumentParser(prog="closed_loop_speed", description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per scenario (median reported; default 3)")
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = parser.parse_args(argv)
    from bondgraph.files import check_output_option

    check_output_option(parser, args.json)  # before the work (the project's output policy)
    if args.repeat < 1:
        parser.error(f"--repeat must be >= 1 (got {args.repeat})")
    result = benchmark(repeat=args.repeat)
    for key, seconds in result["plant_build_s_by_plant"].items():
        print(f"{key} plant built in {seconds:.2f} s (once, not included below)")
    for label, entry in result["configurations"].items():
        for name, r in entry.items():
            runs = ", ".join(f"{f:.2f}" for f in r["real_time_factors"])
            print(f"{label}, {name}: {r['simulated_s']:.1f} s closed loop, loop {r['loop_s']:.2f} s + setup "
                  f"{r['setup_s']:.2f} s; real-time factor {r['real_time_factor']:.2f} "
                  f"(median of {result['repeat']}: {runs})")
    if args.json:
        _write_json_atomic(args.json, result)
        print(f"results written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
