"""Per-call latency of the generated C: the case study's inverse model and its controller step.

Measured, per call (one sample):

* ``C, loop in C``: a small generated C driver, compiled into the same
  shared library as the generated module, calls the function ``N`` times
  over a table of random samples and times the loop with
  ``clock_gettime(CLOCK_MONOTONIC)``; Python calls the driver once per
  round, so the ctypes overhead is not counted;
* ``C through ctypes``: the same C function called from Python, raw (argument
  and result structs allocated once) and through the convenience wrappers
  (:meth:`inversion.ccodegen.CompiledModule.function`, which returns a dict,
  and :class:`pneumatic_case.control.c_controller.CompiledController`);
* ``numpy, scalar call``: :meth:`InverseModel.to_numpy` called on one sample
  (Python floats), and the Python controller step
  (:class:`pneumatic_case.control.controller.FlatnessController`);
* ``numpy, vectorised``: the same numpy function on a batch of samples,
  divided by the batch size.

Each figure is the median of several rounds (the implementations take turns
in each round).  The goal of issue 12: a controller step under 1 us (a
10 kHz loop with margin).  The module builds with ``-std=c99 -Wall -Wextra
-Werror -pedantic`` (and ``-O2``); with ``--cross CC`` (e.g.
``arm-linux-gnueabihf-gcc``) the two generated sources are also compiled
for that target (object files; nothing is run there).

Run::

    PYTHONPATH=. python benchmarks/c_latency.py [--calls N] [--rounds R] [--cross CC] [--json FILE]
"""

import argparse
import ctypes
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from inversion.ccodegen import STRICT_FLAGS, build_shared_library, find_compiler, inverse_to_c
from inversion.naming import C_RESERVED

#: Sample ranges of the inverse's arguments: y (m), v, a, j, K (N/m), dK.
RANGES = ((-0.1, 0.1), (-0.5, 0.5), (-5.0, 5.0), (-50.0, 50.0), (1500.0, 5000.0), (-500.0, 500.0))
#: Number of distinct samples the C loops cycle through.
TABLE = 1024

_INVERSE_DRIVER = """\
#define _POSIX_C_SOURCE 199309L
#include <time.h>
#include "{stem}.h"

/* ns per call of {function} over n calls cycling through the table of samples */
double bench_inverse(const double *samples, int table, long n, double *sink)
{{
    struct {results} out;
    struct timespec t0, t1;
    double acc = 0.0;
    long i;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (i = 0; i < n; ++i) {{
        const double *s = samples + {count} * (i % table);
        acc += {function}({args}, &out);
        acc += out.{first};
    }}
    clock_gettime(CLOCK_MONOTONIC, &t1);
    *sink = acc;
    return ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / (double)n;
}}
"""

_STEP_DRIVER = """\
#define _POSIX_C_SOURCE 199309L
#include <time.h>
#include "{stem}.h"

/* ns per controller step over n steps cycling through the table of references and readings */
double bench_step(const double *samples, int table, long n, double *sink)
{{
    struct {state} state;
    struct {reference} ref;
    struct {output} out;
    struct timespec t0, t1;
    double acc = 0.0;
    long i;
    {init}(&state, samples[6]);
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (i = 0; i < n; ++i) {{
        const double *s = samples + 9 * (i % table);
        ref.{y} = s[0]; ref.{v} = s[1]; ref.{a} = s[2]; ref.{j} = s[3]; ref.{K} = s[4]; ref.{dK} = s[5];
        acc += {step}(&state, &ref, s[6], s[7], s[8], &out);
        acc += out.{u_P};
    }}
    clock_gettime(CLOCK_MONOTONIC, &t1);
    *sink = acc;
    return ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / (double)n;
}}
"""


def _samples(rng, n):
    return np.column_stack([rng.uniform(lo, hi, n) for lo, hi in RANGES])


def _per_call(func, calls):
    start = time.perf_counter()
    for _ in range(calls):
        func()
    return (time.perf_counter() - start) / calls


def _driver_function(library, name):
    fn = getattr(library, name)
    fn.argtypes = [ctypes.POINTER(ctypes.c_double), ctypes.c_int, ctypes.c_long, ctypes.POINTER(ctypes.c_double)]
    fn.restype = ctypes.c_double
    return fn


def build_inverse(directory, inverse):
    """The case study's inverse with its timing driver; returns (compiled module, driver, spec)."""
    module = inverse_to_c(inverse)
    spec = module.functions["inverse"]
    count = len(spec.arguments)
    driver = _INVERSE_DRIVER.format(stem=module.stem, function=spec.name, results=spec.results.tag, count=count,
                                    args=", ".join(f"s[{i}]" for i in range(count)),
                                    first=spec.results.fields[0][1])
    compiled = build_shared_library(module, directory, extra_sources=[("bench_inverse.c", driver)])
    return compiled, _driver_function(compiled.library, "bench_inverse"), spec


def build_step(directory, controller):
    """The compiled controller's module with its timing driver; returns the driver."""
    exported = controller.exported
    names, fields = exported.names, exported.names["fields"]
    driver = _STEP_DRIVER.format(stem=exported.module.stem, state=names["state"], reference=names["reference"],
                                 output=names["output"], init=names["init"], step=names["step"],
                                 u_P=fields["output"]["u_P"], **fields["reference"])
    compiled = build_shared_library(exported.module, directory, extra_sources=[("bench_step.c", driver)])
    return _driver_function(compiled.library, "bench_step")


def _controller_samples(rng, n):
    """References and readings near the working point (as the closed loop sees them)."""
    from pneumatic_case.cylinder.inversion_study import inverse_model

    y = -0.05 + np.cumsum(rng.normal(0, 2e-5, n))
    K = rng.uniform(2000, 3000, n)
    zero = np.zeros(n)
    rest = inverse_model().to_numpy()(y, zero, zero, zero, K, zero)
    return np.column_stack([y + rng.normal(0, 1e-4, n), rng.uniform(-0.05, 0.05, n), rng.uniform(-1, 1, n),
                            rng.uniform(-20, 20, n), K, rng.uniform(-100, 100, n), y,
                            rest["P_P"] * (1 + rng.normal(0, 0.01, n)), rest["P_N"] * (1 + rng.normal(0, 0.01, n))])


def _library_calls(sources):
    """Standard-library names the generated sources call or use (math.h functions and macros)."""
    names = set()
    for source in sources:
        with open(source, encoding="utf-8") as handle:
            text = re.sub(r"/\*.*?\*/", "", handle.read(), flags=re.S)
        names |= set(re.findall(r"\b([A-Za-z_]\w*)\s*\(", text)) & C_RESERVED
    return sorted(names - {"if", "for", "while", "switch", "return", "sizeof"})


def cross_compile(compiler, sources, directory):
    """Compile each generated source for another target (object files); None when there is no compiler."""
    path = shutil.which(compiler)
    if path is None:
        return {"compiler": compiler, "available": False}
    version = subprocess.run([path, "--version"], capture_output=True, text=True, check=False).stdout.splitlines()
    rows = []
    for source in sources:
        obj = os.path.join(directory, os.path.basename(source) + ".o")
        done = subprocess.run([path, *STRICT_FLAGS, "-O2", "-c", source, "-o", obj], capture_output=True,
                              text=True, check=False)
        rows.append({"source": os.path.basename(source), "status": done.returncode,
                     "bytes": os.path.getsize(obj) if done.returncode == 0 else None,
                     "message": (done.stderr or "").strip()[:300]})
    return {"compiler": compiler, "available": True, "version": version[0] if version else "", "rows": rows}


def main(argv=None):
    parser = argparse.ArgumentParser(description="Latency of the generated C (inverse model, controller step).")
    parser.add_argument("--calls", type=int, default=200_000, help="C calls per round (default 200000)")
    parser.add_argument("--python-calls", type=int, default=2_000, help="Python calls per round (default 2000)")
    parser.add_argument("--batch", type=int, default=100_000, help="vectorised batch size (default 100000)")
    parser.add_argument("--rounds", type=int, default=5, help="rounds, median reported (default 5)")
    parser.add_argument("--cross", metavar="CC", default="arm-linux-gnueabihf-gcc",
                        help="cross compiler to try on the generated sources (default arm-linux-gnueabihf-gcc)")
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args(argv)
    from bondgraph.files import check_output_option

    check_output_option(parser, args.json)  # before the work (the project's output policy)
    for name in ("calls", "python_calls", "batch", "rounds"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1")

    from pneumatic_case.control.c_controller import CompiledController
    from pneumatic_case.control.controller import FlatnessController
    from pneumatic_case.cylinder.inversion_study import inverse_model
    from pneumatic_case.bench.scenarios import figure7

    cc = find_compiler()
    rng = np.random.default_rng(0)
    inverse = inverse_model()
    folder = tempfile.mkdtemp(prefix="c-latency-")
    t0 = time.perf_counter()
    compiled, bench_inverse, spec = build_inverse(folder, inverse)
    build_inverse_s = time.perf_counter() - t0
    numpy_inverse = inverse.to_numpy()
    table = _samples(rng, TABLE)
    flat = np.ascontiguousarray(table.ravel())
    batch = _samples(rng, args.batch).T.copy()
    sink = ctypes.c_double()
    wrapped = compiled.function("inverse")
    raw = getattr(ctypes.CDLL(compiled.path), spec.name)  # its own function object: argtypes of its own
    # a raw ctypes call: argument list and result struct prepared once
    result_struct = type("R", (ctypes.Structure,), {"_fields_": [(f, ctypes.c_double) for _, f in spec.results.fields]})
    raw.argtypes = [ctypes.c_double] * len(spec.arguments) + [ctypes.POINTER(result_struct)]
    raw.restype = ctypes.c_int
    out = result_struct()
    out_ref = ctypes.byref(out)
    sample = [float(v) for v in table[0]]

    laws = {}
    t0 = time.perf_counter()
    for law in ("paper", "improved"):
        compiled_ctrl = CompiledController(figure7(), law=law, directory=folder)
        laws[law] = {"compiled": compiled_ctrl, "driver": build_step(folder, compiled_ctrl),
                     "python": FlatnessController(figure7(), law=law)}
    build_controllers_s = time.perf_counter() - t0
    ctrl_table = _controller_samples(rng, TABLE)
    ctrl_flat = np.ascontiguousarray(ctrl_table.ravel())
    keys = ("y", "v", "a", "j", "K", "dK")
    first = ctrl_table[0]
    d0 = dict(zip(keys, map(float, first[:6])))
    reading = tuple(float(v) for v in first[6:])
    for entry in laws.values():
        entry["compiled"].reset(reading[0])
        entry["python"].reset(reading[0])

    timings = {}

    def record(label, seconds):
        timings.setdefault(label, []).append(seconds)

    ptr = flat.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    cptr = ctrl_flat.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    for _ in range(args.rounds):
        record("inverse: C, loop in C", bench_inverse(ptr, TABLE, args.calls, ctypes.byref(sink)) * 1e-9)
        record("inverse: C through ctypes (raw)", _per_call(lambda: raw(*sample, out_ref), args.python_calls * 10))
        record("inverse: C through ctypes (dict wrapper)", _per_call(lambda: wrapped(*sample), args.python_calls))
        record("inverse: numpy, scalar call", _per_call(lambda: numpy_inverse(*sample), args.python_calls // 4 or 1))
        start = time.perf_counter()
        numpy_inverse(*batch)
        record("inverse: numpy, vectorised (per sample)", (time.perf_counter() - start) / args.batch)
        for law, entry in laws.items():
            record(f"controller step ({law}): C, loop in C",
                   entry["driver"](cptr, TABLE, args.calls, ctypes.byref(sink)) * 1e-9)
            record(f"controller step ({law}): C through ctypes (CompiledController)",
                   _per_call(lambda: entry["compiled"](d0, *reading), args.python_calls))
            record(f"controller step ({law}): Python (FlatnessController)",
                   _per_call(lambda: entry["python"](d0, *reading), args.python_calls))

    rows = [{"what": label, "median_us": statistics.median(v) * 1e6, "min_us": min(v) * 1e6}
            for label, v in timings.items()]
    goal = {law: statistics.median(timings[f"controller step ({law}): C, loop in C"]) * 1e6 for law in laws}
    sources = [os.path.join(folder, f"{compiled.module.stem}.c"),
               os.path.join(folder, f"{laws['paper']['compiled'].exported.module.stem}.c")]
    cross = cross_compile(args.cross, sources, folder) if args.cross else None
    library_calls = _library_calls(sources)

    version = subprocess.run([cc, "--version"], capture_output=True, text=True, check=False).stdout.splitlines()
    print(f"C compiler: {cc} ({version[0] if version else 'unknown version'}),"
          f" flags {' '.join(STRICT_FLAGS)} -O2; build: inverse {build_inverse_s:.2f} s, "
          f"both controllers {build_controllers_s:.2f} s")
    print(f"{args.rounds} rounds; C loops of {args.calls} calls over {TABLE} samples\n")
    print("| what | median (us) | min (us) |")
    print("|---|---:|---:|")
    for r in rows:
        print(f"| {r['what']} | {r['median_us']:.3f} | {r['min_us']:.3f} |")
    for law, us in goal.items():
        print(f"\ngoal (controller step under 1 us), {law} law: {us:.3f} us, {'met' if us < 1.0 else 'missed'}")
    print(f"\nwhat a target needs: a C99 compiler, double-precision floating point, and from the C library "
          f"only {', '.join(library_calls)} (math.h); no allocation, no global state, no I/O")
    if cross is not None:
        if not cross["available"]:
            print(f"\ncross compiler {cross['compiler']}: not installed")
        else:
            for r in cross["rows"]:
                state = f"ok, {r['bytes']} bytes" if r["status"] == 0 else f"failed: {r['message']}"
                print(f"\ncross ({cross['version']}): {r['source']}: {state}")
    payload = {"benchmark": "c_latency", "machine": platform.machine(), "compiler": cc,
               "flags": list(STRICT_FLAGS) + ["-O2"], "calls": args.calls, "rounds": args.rounds,
               "batch": args.batch, "table": TABLE, "build_inverse_s": build_inverse_s,
               "build_controllers_s": build_controllers_s, "rows": rows,
               "goal_us": 1.0, "step_us": goal, "goal_met": all(us < 1.0 for us in goal.values()),
               "cross": cross, "library_calls": library_calls}
    if args.json:
        from bondgraph.files import write_atomic

        write_atomic(args.json, json.dumps(payload, indent=2) + "\n")
    shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
