"""Command lines of the design studies: sizing by inversion and robustness.

::

    python -m pneumatic_case sizing --out DIR --json FILE [--workers N] [--quick] [--stiffness K]
    python -m pneumatic_case robustness --out DIR --json FILE [--workers N] [--quick] [--runs N] [--seed S]
    ... [--executor process|dask] [--scheduler ADDRESS]

``sizing`` sweeps the ISO cylinders, the valve capacity and the move
duration through the inverse model alone (:mod:`pneumatic_case.studies.sizing`),
checks points of the frontier by closed-loop simulation and writes
``sizing.png``.  ``robustness`` runs the one-at-a-time and Monte Carlo
studies (:mod:`pneumatic_case.studies.robustness`) and writes
``robustness_one_at_a_time.png`` and ``robustness_monte_carlo.png``.  The
tasks run on a process pool of ``--workers`` processes (default: one per
core); from Python, pass any ``concurrent.futures.Executor`` instead, a Dask
client's ``get_executor()`` included (:mod:`bondgraph.sweeps`).
``--quick`` runs a reduced study (for tests).  Results go to standard
output, progress to standard error.

Exit status: 0 on success, 2 on a usage error, an error of the toolkit or a
file that cannot be written (one line on standard error, ``error:``).

Examples
--------
>>> main(["sizing", "--help"])  # doctest: +ELLIPSIS
usage: python -m pneumatic_case sizing ...
0
"""

import json
import os
import sys
import time

from bondgraph.commands import CommandParser, run_command
from bondgraph.files import check_distinct_outputs, check_output_path, write_atomic
from bondgraph.resources import check_count, check_real, check_seed, check_workers

__all__ = ["COMMANDS", "COMMAND_HELP", "main", "build_parser"]

#: The sub-commands handled here and their one-line help (anything else goes to
#: :func:`pneumatic_case.cli.main`, whose ``--help`` lists them too).
COMMAND_HELP = {
    "sizing": "sizing by inversion: cylinders x valves x move durations",
    "robustness": "robustness: plant perturbed, controller calibrated on each plant (nominal model otherwise)",
}
COMMANDS = tuple(COMMAND_HELP)

#: Points of the frontier checked in closed loop: (bore, rod, q_max).
FRONTIER_POINTS = ((0.032, 0.012, 12e-3), (0.032, 0.012, 5e-3), (0.040, 0.016, 12e-3))


def _option_type(check, name):
    """An argparse type: ``check(text)``, its refusal passed on as the option's message."""
    import argparse

    def parse(text):
        try:
            return check(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parse.__name__ = name
    return parse


def _integer(text):
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"expected an integer (got {text!r})") from None


def _number(text):
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"expected a number (got {text!r})") from None


_count = _option_type(lambda text: check_count(_integer(text), "the value", minimum=0), "non-negative integer")
_workers = _option_type(lambda text: check_workers(_integer(text), "the number of workers"), "workers")
_seed = _option_type(lambda text: check_seed(_integer(text), "the seed"), "seed")
_positive_float = _option_type(lambda text: check_real(_number(text), "the value", positive=True), "positive number")


def build_parser():
    """The argument parser of both commands.

    Returns
    -------
    CommandParser
    """
    parser = CommandParser(prog="python -m pneumatic_case", description="Design studies of the case study.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=CommandParser)
    for name, help_text in COMMAND_HELP.items():
        p = sub.add_parser(name, help=help_text, description=help_text,
                           usage=f"python -m pneumatic_case {name} [options]")
        p.add_argument("--out", default="out", help="directory of the figures (default: out/)")
        p.add_argument("--json", default=None, help="write the results table to this file")
        p.add_argument("--workers", type=_workers, default=None,
                       help="worker processes (default: one per core; 1 runs in this process)")
        p.add_argument("--executor", choices=("process", "dask"), default="process",
                       help="process pool (default) or Dask distributed (a LocalCluster of --workers workers "
                            "unless --scheduler is given; needs the [distributed] extra)")
        p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="address of a running Dask scheduler (with --executor dask)")
        p.add_argument("--quick", action="store_true", help="a reduced study (tests)")
        if name == "sizing":
            p.add_argument("--stiffness", type=_positive_float, default=2500.0,
                           help="desired stiffness, constant (N/m, default 2500)")
        else:
            p.add_argument("--runs", type=_count, default=None,
                           help="Monte Carlo plants, each run with both laws (default 50: 100 closed-loop "
                                "runs; 5 with --quick; 0: the one-at-a-time study only)")
            p.add_argument("--seed", type=_seed, default=0,
                           help="seed of the Monte Carlo draws, 0 to 2**64 - 1 (default 0)")
            p.add_argument("--no-calibration", action="store_true",
                           help="the controller without the bench's calibration (nominal model, raw readings)")
    return parser


def _stage(err, text, start):
    print(f"[{time.perf_counter() - start:7.1f} s] {text}", file=err, flush=True)


#: The figures each command writes into ``--out``.
FIGURES = {"sizing": ("sizing.png",), "robustness": ("robustness_one_at_a_time.png", "robustness_monte_carlo.png")}


def _check_outputs(args):
    """Every output of the command, checked before any work (:mod:`bondgraph.files`' policy)."""
    names = FIGURES[args.command]
    check_output_path(args.out, directory=True, files=names, what="--out")
    outputs = [(f"figure {name}", os.path.join(args.out, name)) for name in names]
    if args.json is not None:
        check_output_path(args.json, what="--json")
        outputs.append(("--json", args.json))
    check_distinct_outputs(outputs)
    os.makedirs(args.out, exist_ok=True)


def _write_json(path, data):
    write_atomic(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


def _sizing(args, out, err):
    import numpy as np

    from .figures import save_figure
    from .studies.sizing import DEFAULT_CAPACITIES, DEFAULT_DURATIONS, ISO_CYLINDERS, check_frontier, sizing_study
    from .studies.study_figures import sizing_figure
    from bondgraph.sweeps import sweep_executor

    start = time.perf_counter()
    durations = DEFAULT_DURATIONS if not args.quick else tuple(np.round(np.geomspace(0.2, 4.0, 24), 4))
    capacities = DEFAULT_CAPACITIES if not args.quick else tuple(np.round(np.geomspace(2e-3, 40e-3, 8), 6))
    points = FRONTIER_POINTS if not args.quick else FRONTIER_POINTS[:1]
    os.makedirs(args.out, exist_ok=True)
    with sweep_executor(workers=args.workers, kind=args.executor, scheduler=args.scheduler) as pool:
        _stage(err, f"sizing sweep: {len(ISO_CYLINDERS)} cylinders x {len(capacities)} valves x "
                    f"{len(durations)} move durations (inverse model only)", start)
        t0 = time.perf_counter()
        study = sizing_study(ISO_CYLINDERS, durations, capacities, stiffness=args.stiffness, executor=pool,
                             workers=1)
        sweep_s = time.perf_counter() - t0
        _stage(err, f"closed-loop checks of {len(points)} frontier point(s)", start)
        study.checks = check_frontier(points, stiffness=args.stiffness, closed_loop_frontier=not args.quick,
                                      executor=pool, workers=1)
    print(study, file=out)
    print("  smallest components per move (a few durations of the grid; all in the JSON):", file=out)
    table = study.smallest_components()
    grid = np.array([entry["duration"] for entry in table])
    shown = sorted({int(np.argmin(np.abs(grid - T))) for T in (0.5, 0.75, 1.0, 1.5, 2.0, 3.0)})
    for index in shown:
        entry = table[index]
        valve, bore = entry["smallest_valve"], entry["smallest_bore"]
        text = (f"    T = {entry['duration']:.3f} s: "
                + (f"smallest valve {valve['q_max'] * 1e3:.2f} g/s (bore {valve['bore'] * 1e3:g} mm)"
                   if valve else "no cylinder of the series can")
                + (f"; smallest bore {bore['bore'] * 1e3:g} mm (valve {bore['q_max'] * 1e3:.2f} g/s)" if bore else ""))
        print(text, file=out)
    print("  closed-loop checks of the frontier:", file=out)
    for c in study.checks:
        ins, outside = c["inside"], c["outside"]
        line = (f"    {c['bore'] * 1e3:g} mm, {c['q_max'] * 1e3:g} g/s: inverse frontier T* = {c['fastest_move_s']:.3f} s; "
                f"at {ins['duration']:.3f} s {'bounds met' if ins['bounds_met'] else 'bounds NOT met'} "
                f"(max error {ins['max_position_error_m'] * 1e3:.2f} mm, pressures {ins['pressure_range_bar'][0]:.2f}-"
                f"{ins['pressure_range_bar'][1]:.2f} bar, {ins['saturated_s'] * 1e3:.0f} ms at +-10 V); "
                f"at {outside['duration']:.3f} s {'saturates' if outside['saturated'] else 'does not saturate'} "
                f"({outside['saturated_s'] * 1e3:.0f} ms at +-10 V, max error {outside['max_position_error_m'] * 1e3:.2f} mm)"
                f"; {'confirmed' if c['confirmed'] else 'NOT confirmed'}")
        if c.get("saturation_free_move_s"):
            line += f"; shortest move without saturation in closed loop {c['saturation_free_move_s']:.3f} s"
        print(line, file=out)
    path = save_figure(sizing_figure(study), os.path.join(args.out, FIGURES["sizing"][0]))
    print(f"  sweep: {study.samples} trajectory samples in {sweep_s:.2f} s; chart: {path}", file=out)
    if args.json:
        data = study.as_dict()
        data["figure"] = path
        _write_json(args.json, data)
    _stage(err, "done", start)
    return 0


def _robustness(args, out, err):
    from .figures import save_figure
    from .studies.robustness import FACTOR_RANGES, LAWS, check_study_arguments, robustness_study
    from .studies.study_figures import monte_carlo_figure, robustness_figure
    from bondgraph.sweeps import sweep_executor

    start = time.perf_counter()
    runs = args.runs if args.runs is not None else (5 if args.quick else 50)
    if args.quick:
        perturbations = {name: (spec[1][-1],) for name, spec in FACTOR_RANGES.items()}
        scenarios, duration = ("fig8",), 2.0
    else:
        perturbations, scenarios, duration = None, ("fig7", "fig8"), None
    laws = LAWS
    check_study_arguments(runs, args.seed, duration, laws)  # before the pool starts
    os.makedirs(args.out, exist_ok=True)
    with sweep_executor(workers=args.workers, kind=args.executor, scheduler=args.scheduler) as pool:
        _stage(err, f"robustness: laws {', '.join(laws)}; one at a time on {', '.join(scenarios)}, "
                    f"then {runs} random plants on fig8", start)
        shown = {}

        def progress(label, done, total):
            step = max(1, total // 10)
            if done == total or done // step > shown.get(label, 0):
                shown[label] = done // step
                _stage(err, f"{label}: {done}/{total} closed-loop runs", start)

        study = robustness_study(runs=runs, perturbations=perturbations, laws=laws, duration=duration,
                                 seed=args.seed, executor=pool, workers=1, one_at_a_time_scenarios=scenarios,
                                 progress=progress, calibrated=not args.no_calibration)
    print(study, file=out)
    paths = [save_figure(figure(study), os.path.join(args.out, name))
             for figure, name in zip((robustness_figure, monte_carlo_figure), FIGURES["robustness"])]
    print(f"  figures: {', '.join(paths)}", file=out)
    if args.json:
        data = study.as_dict()
        data["figures"] = paths
        data["quick"] = bool(args.quick)
        _write_json(args.json, data)
    _stage(err, "done", start)
    return 0


def main(argv=None, *, out=None, err=None):
    """Run ``sizing`` or ``robustness``; return the exit status.

    Parameters
    ----------
    argv : list of str, optional
        The command and its options (default ``sys.argv[1:]``).
    out, err : text streams, optional
        Results and progress (default standard output and error).

    Returns
    -------
    int
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    out = sys.stdout if out is None else out
    err = sys.stderr if err is None else err

    def run(args):
        _check_outputs(args)
        return _sizing(args, out, err) if args.command == "sizing" else _robustness(args, out, err)

    return run_command(build_parser(), argv, run)
