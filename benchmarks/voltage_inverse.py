"""The case study inverted to the valve voltages: derivation time and per-sample cost.

Three figures (median of ``--repeat`` runs, each derivation in a cold sympy cache):

* ``derive_voltages``: ``inversion.invert`` of the control model with the
  servovalves as MR (law (16)), inputs ``u_P``, ``u_N``, then the output
  change ``P_N -> K`` (the issue's bar: under 0.5 s);
* ``derive_flows``: the same for the mass flows ``q_P``, ``q_N`` (the two-step
  route's first step), for comparison;
* per-sample evaluation on a fig8 grid of ``--samples`` points: the one-step
  route (:func:`pneumatic_case.cylinder.voltage_inversion.one_step_voltages`) against
  the two-step route (generated flow inverse, then (16) solved for u).

    PYTHONPATH=. python benchmarks/voltage_inverse.py [--repeat 3] [--samples 100000] [--json FILE]
"""

import argparse
import json
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from timing import median_time  # noqa: E402

__all__ = ["benchmark", "main"]


def _derive(servo):
    from sympy.core.cache import clear_cache

    import inversion
    from pneumatic_case.cylinder.models import control_model, stiffness_expression

    clear_cache()
    bg = control_model(servo=servo)
    inputs = ["u_P", "u_N"] if servo == "valve" else ["q_P", "q_N"]
    start = time.perf_counter()
    inv = inversion.invert(bg, inputs, ["y", "pressure_N"]).with_output("pressure_N", stiffness_expression(), "K")
    return time.perf_counter() - start, inv


def benchmark(*, repeat=3, samples=100_000):
    """Measure both derivations and both evaluation routes; return a dict of figures."""
    from pneumatic_case.studies.feasibility import feasibility
    from pneumatic_case.cylinder.parameters import CylinderParameters
    from pneumatic_case.bench.scenarios import figure8
    from pneumatic_case.bench.servovalve import fit_polynomial_model
    from pneumatic_case.cylinder.voltage_inversion import one_step_voltages

    result = {}
    for servo, key in (("valve", "derive_voltages_s"), ("flow", "derive_flows_s")):
        result[key] = statistics.median(_derive(servo)[0] for _ in range(repeat))
    p = CylinderParameters()
    valve = fit_polynomial_model(p)
    scenario = figure8()
    step = scenario.duration / samples
    one_step_voltages(scenario, p, valve, step=step)  # warm: compile once
    feasibility(scenario, p, valve, step=step)
    one, _, (t, _) = median_time(lambda: one_step_voltages(scenario, p, valve, step=step), repeat)
    two, _, _ = median_time(lambda: feasibility(scenario, p, valve, step=step), repeat)
    n = t.size
    result.update({
        "samples": int(n),
        "one_step_us_per_sample": 1e6 * one / n,
        "two_step_us_per_sample": 1e6 * two / n,
    })
    return result


def main(argv=None):
    """Command line: print the figures (and write them as JSON)."""
    parser = argparse.ArgumentParser(prog="voltage_inverse", description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--samples", type=int, default=100_000)
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = parser.parse_args(argv)
    from bondgraph.files import check_output_option

    check_output_option(parser, args.json)  # before the work (the project's output policy)
    r = benchmark(repeat=args.repeat, samples=args.samples)
    print(f"derivation, inputs u_P, u_N (servovalves as MR): {r['derive_voltages_s']:.3f} s")
    print(f"derivation, inputs q_P, q_N (flow sources):       {r['derive_flows_s']:.3f} s")
    print(f"evaluation on {r['samples']} samples of fig8: one step {r['one_step_us_per_sample']:.3f} us/sample, "
          f"two steps {r['two_step_us_per_sample']:.3f} us/sample (the two-step figure includes the "
          "limit checks of the feasibility report)")
    if args.json:
        from bondgraph.files import write_atomic

        write_atomic(args.json, json.dumps(r, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
