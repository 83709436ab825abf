"""Speed of the generated inverse model of the case study.

The inverse model of the electropneumatic cylinder (inputs ``q_P``, ``q_N``
from the position ``y`` and the stiffness ``K``) is evaluated on a large
batch of trajectory samples by:

* ``generated``: :meth:`InverseModel.to_numpy`, the code of
  :mod:`inversion.codegen`, with everything it returns (inputs, port
  variables and states);
* ``generated, 4 outputs``: :func:`inversion.codegen.compile_function` on
  only ``q_P, q_N, P_P, P_N`` (the outputs the hand code computes), and the
  same with ``check_finite=False``;
* ``lambdify``: :func:`sympy.lambdify` of the unsimplified expressions of
  the same four outputs (parameters substituted, derivatives replaced by
  symbols), as sympy gives them (no common subexpressions), and with
  ``cse=True`` for reference;
* ``proposed``: as ``generated, 4 outputs`` but with the parameters bound
  without sympy's automatic distribution of numeric factors over sums
  (a diagnostic of where the generated code loses time, not library code),
  and the generated 4-output function called on blocks of 16384 samples
  (the hand code is timed that way too);
* ``hand numpy``: the closed forms (7), (14) and (15) of the reference note
  (with the erratum-corrected plus sign in (15)) written by hand in numpy,
  with the parameters of :class:`pneumatic_case.cylinder.parameters.CylinderParameters`.

Only the four outputs common to all are compared; the implementations
must agree to ``rtol = 1e-9`` (with ``atol = 1e-9 * max |value|`` for the
samples where a flow crosses zero).  Each timing is the median CPU time of
several runs on the whole batch (wall-clock medians are printed too), the
implementations taking turns in each round so that the drift of a shared
machine hits all alike.  Targets: the generated code at least 3x faster
than lambdify, and within 1.5x of the hand numpy.

Run::

    PYTHONPATH=. python benchmarks/codegen_speed.py [--samples N] [--runs R] [--json FILE]
"""

import argparse
import json
import os
import platform
import statistics
import sys
import time

import numpy as np
import sympy

COMMON = ("q_P", "q_N", "P_P", "P_N")
ARGUMENTS = ("y", "y_d1", "y_d2", "y_d3", "K", "K_d1")

#: Ranges of the random trajectory samples: position (m) within the stroke
#: (l/2 = 0.25 m), velocity (m/s), acceleration (m/s^2), jerk (m/s^3),
#: stiffness (N/m) and its rate (N/(m s)).
RANGES = {
    "y": (-0.2, 0.2),
    "y_d1": (-0.5, 0.5),
    "y_d2": (-5.0, 5.0),
    "y_d3": (-100.0, 100.0),
    "K": (1500.0, 5000.0),
    "K_d1": (-2.0e4, 2.0e4),
}


def case_study_inverse():
    """The inverse model of the brief: (y, pressure_N) imposed, then K for pressure_N."""
    import inversion
    from pneumatic_case.cylinder.models import control_model, stiffness_expression

    return inversion.invert(control_model(), ["q_P", "q_N"], ["y", "pressure_N"]).with_output(
        "pressure_N", stiffness_expression(), "K")


def plain_expressions(inv, names, *, distribute=True):
    """Expressions of *names* with parameters bound and y(t), y', ... as symbols.

    With ``distribute=False`` the parameters are bound without sympy's
    automatic distribution of numeric factors over sums (``2.0*(x + y)``
    stays a product): the structure of the formulas is kept.
    """
    from sympy.core.parameters import distribute as distributing

    symbols = inv.derivative_symbols()
    replace = {}
    for (output, order), symbol in symbols.items():
        f = inv.output_functions[output]
        replace[f.diff(sympy.Symbol("t"), order) if order else f] = symbol
    derivatives = {d: s for d, s in replace.items() if isinstance(d, sympy.Derivative)}
    functions = {f: s for f, s in replace.items() if not isinstance(f, sympy.Derivative)}
    values = inv.parameter_values()
    table = inv.expressions()
    out = {}
    for name in names:
        expr = table[name].xreplace(derivatives).xreplace(functions)
        with distributing(distribute):
            # the inverse's derivative symbols are Dummies: plain symbols of the same names here
            out[name] = expr.xreplace(values).xreplace({d: sympy.Symbol(d.name) for d in symbols.values()})
    args = [sympy.Symbol(a) for a in ARGUMENTS]
    assert sorted(s.name for s in symbols.values()) == sorted(ARGUMENTS)
    for name, expr in out.items():
        extra = expr.free_symbols - set(args)
        assert not extra, f"{name}: unbound symbols {extra}"
    return out, args


def hand_numpy(params=None):
    """q_P, q_N, P_P, P_N from (7), (14) and (15) (plus sign in (15)), in numpy."""
    from pneumatic_case.cylinder.parameters import CylinderParameters

    p = params if params is not None else CylinderParameters()
    S_P, S_N, k, M, b = p.S_P, p.S_N, p.k, p.M, p.b
    F_ext = p.F_ext
    V_P0 = p.V_Pd + S_P * p.l / 2  # V_P = V_P0 + S_P y
    V_N0 = p.V_Nd + S_N * p.l / 2  # V_N = V_N0 - S_N y
    D = S_N * p.V_Pd + S_P * p.V_Nd + S_P * S_N * p.l  # S_N V_P + S_P V_N, constant
    inv_k = 1.0 / k
    c_P = 1.0 / (S_P * D)
    c_N = 1.0 / (S_N * D)
    flow = 1.0 / (k * p.r * p.T_S * D)
    k1 = k + 1.0

    def evaluate(y, v, a, j, K, dK):
        V_P = V_P0 + S_P * y
        V_N = V_N0 - S_N * y
        F = M * a + b * v + F_ext
        ratio = K * inv_k
        P_P = V_P * c_P * (ratio * V_N + S_N * F)
        P_N = V_N * c_N * (ratio * V_P - S_P * F)
        common = V_P * V_N * dK * inv_k + k1 * S_N * S_P * v * F
        load = M * j + b * a
        q_N = V_N * (flow / S_N) * (ratio * v * (S_P * V_N - k1 * S_N * V_P) + common - S_P * V_N * load)
        q_P = V_P * (flow / S_P) * (-ratio * v * (S_N * V_P - k1 * S_P * V_N) + common + S_N * V_P * load)
        return {"q_P": q_P, "q_N": q_N, "P_P": P_P, "P_N": P_N}

    return evaluate


def in_blocks(func, block=16384):
    """Evaluate *func* on consecutive slices of the samples (temporaries stay in cache)."""

    def evaluate(*args):
        n = args[0].shape[0]
        out = {name: np.empty(n) for name in COMMON}
        for start in range(0, n, block):
            part = func(*[a[start:start + block] for a in args])
            for name in COMMON:
                out[name][start:start + block] = part[name]
        return out

    return evaluate


def samples(n, seed):
    rng = np.random.default_rng(seed)
    return [rng.uniform(*RANGES[a], n) for a in ARGUMENTS]


def interleaved_times(impls, args, runs):
    """Run every implementation once per round, *runs* rounds (drift hits all alike).

    Returns the CPU time (user + system, :func:`time.process_time`) and the
    wall-clock time of every run: on a loaded machine the CPU time is the
    steadier figure, as it leaves out the time the process waits for a core.
    """
    cpu = {label: [] for label in impls}
    wall = {label: [] for label in impls}
    for f in impls.values():  # warm-up: first-touch page faults, caches
        f(*args)
    for _ in range(runs):
        for label, f in impls.items():
            start_cpu, start_wall = time.process_time(), time.perf_counter()
            f(*args)
            cpu[label].append(time.process_time() - start_cpu)
            wall[label].append(time.perf_counter() - start_wall)
    return cpu, wall


def agreement(results, reference, names):
    """Largest error of each implementation, relative to max |reference| of each output."""
    worst = {}
    for label, values in results.items():
        errors = []
        for name in names:
            ref = np.asarray(reference[name])
            got = np.asarray(values[name])
            scale = float(np.max(np.abs(ref)))
            ok = np.allclose(got, ref, rtol=1e-9, atol=1e-9 * scale)
            errors.append((float(np.max(np.abs(got - ref)) / scale), ok))
        worst[label] = {"max_error": max(e for e, _ in errors), "ok": all(ok for _, ok in errors)}
    return worst


def main(argv=None):
    parser = argparse.ArgumentParser(description="Time the generated inverse of the case study.")
    parser.add_argument("--samples", type=int, default=1_000_000, help="trajectory samples (default 1e6)")
    parser.add_argument("--runs", type=int, default=5,
                        help="rounds (each implementation runs once per round); the median is kept")
    parser.add_argument("--seed", type=int, default=2003, help="seed of the random samples")
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON to FILE")
    args = parser.parse_args(argv)
    from bondgraph.files import check_output_option

    check_output_option(parser, args.json)  # before the work (the project's output policy)

    from inversion.codegen import compile_function

    t0 = time.perf_counter()
    inv = case_study_inverse()
    generated = inv.to_numpy()
    assert generated.arguments == list(ARGUMENTS), generated.arguments
    exprs, symbols = plain_expressions(inv, COMMON)
    restricted = compile_function(exprs, symbols, function_name="inverse_4")
    restricted_unchecked = compile_function(exprs, symbols, function_name="inverse_4", check_finite=False)
    kept, _ = plain_expressions(inv, COMMON, distribute=False)
    structured = compile_function(kept, symbols, function_name="inverse_4")
    lambdified = sympy.lambdify(symbols, [exprs[n] for n in COMMON], modules="numpy")
    lambdified_cse = sympy.lambdify(symbols, [exprs[n] for n in COMMON], modules="numpy", cse=True)
    hand = hand_numpy()
    build_time = time.perf_counter() - t0

    def as_dict(func):
        return lambda *a: dict(zip(COMMON, func(*a)))

    impls = {
        "generated (to_numpy, all outputs)": generated,
        "generated (compile_function, 4 outputs)": restricted,
        "generated (4 outputs, check_finite=False)": restricted_unchecked,
        "proposed: 4 outputs, parameters bound undistributed": structured,
        "proposed: 4 outputs, in blocks of 16384 samples": in_blocks(restricted),
        "sympy.lambdify (unsimplified)": as_dict(lambdified),
        "sympy.lambdify (cse=True)": as_dict(lambdified_cse),
        "hand numpy": hand,
        "hand numpy, in blocks of 16384 samples": in_blocks(hand),
    }
    data = samples(args.samples, args.seed)
    results = {label: f(*data) for label, f in impls.items()}
    check = agreement({k: v for k, v in results.items() if k != "hand numpy"}, results["hand numpy"], COMMON)
    cpu, wall = interleaved_times(impls, data, args.runs)
    timings = {label: {"median_s": statistics.median(cpu[label]), "min_s": min(cpu[label]),
                       "runs_s": cpu[label], "wall_median_s": statistics.median(wall[label]),
                       "wall_runs_s": wall[label]}
               for label in impls}

    hand_t = timings["hand numpy"]["median_s"]
    lamb_t = timings["sympy.lambdify (unsimplified)"]["median_s"]
    width = max(map(len, impls))
    print(f"inverse of the cylinder control model: {args.samples} samples, median of {args.runs} runs, "
          f"CPU time (build {build_time:.2f} s; load average {os.getloadavg()[0]:.1f} on "
          f"{os.cpu_count()} CPUs)")
    print(f"generated function returns {len(results['generated (to_numpy, all outputs)'])} outputs: "
          f"{', '.join(results['generated (to_numpy, all outputs)'])}")
    print(f"{'implementation':<{width}}  {'median':>10}  {'min':>10}  {'wall':>10}  {'vs lambdify':>11}  "
          f"{'vs hand':>8}  {'max rel. error':>14}")
    for label in impls:
        med = timings[label]["median_s"]
        err = check.get(label, {"max_error": 0.0, "ok": True})
        mark = "" if err["ok"] else "  DISAGREES"
        print(f"{label:<{width}}  {med * 1e3:8.1f} ms  {timings[label]['min_s'] * 1e3:7.1f} ms  "
              f"{timings[label]['wall_median_s'] * 1e3:7.1f} ms  "
              f"{lamb_t / med:10.2f}x  {med / hand_t:7.2f}x  {err['max_error']:14.2e}{mark}")
    targets = {}
    for label in ("generated (to_numpy, all outputs)", "generated (compile_function, 4 outputs)",
                  "proposed: 4 outputs, parameters bound undistributed",
                  "proposed: 4 outputs, in blocks of 16384 samples"):
        med = timings[label]["median_s"]
        targets[label] = {"speedup_vs_lambdify": lamb_t / med, "ratio_to_hand": med / hand_t,
                          "faster_3x_than_lambdify": lamb_t / med >= 3.0,
                          "within_1.5x_of_hand": med / hand_t <= 1.5}
    print("targets (>= 3x faster than lambdify, <= 1.5x the hand numpy):")
    for label, tg in targets.items():
        print(f"  {label}: {tg['speedup_vs_lambdify']:.2f}x faster than lambdify "
              f"({'met' if tg['faster_3x_than_lambdify'] else 'MISSED'}), "
              f"{tg['ratio_to_hand']:.2f}x the hand code ({'met' if tg['within_1.5x_of_hand'] else 'MISSED'})")
    agree = all(v["ok"] for v in check.values())
    print(f"agreement with the hand code to rtol 1e-9: {'yes' if agree else 'NO'}")

    if args.json:
        report = {
            "samples": args.samples, "runs": args.runs, "seed": args.seed, "ranges": RANGES,
            "common_outputs": list(COMMON), "generated_outputs": list(results["generated (to_numpy, all outputs)"]),
            "timings": timings, "agreement": check, "targets": targets, "build_s": build_time,
            "python": sys.version.split()[0], "numpy": np.__version__, "sympy": sympy.__version__,
            "machine": platform.machine(), "cpus": os.cpu_count(),
        }
        from bondgraph.files import write_atomic

        write_atomic(args.json, json.dumps(report, indent=2) + "\n")
    return 0 if agree else 1


if __name__ == "__main__":
    sys.exit(main())
