"""Timing shared by the benchmark scripts: the median of repeated runs, wall clock and CPU.

The machine may be shared, so a script reports both: wall seconds include
waiting for the processor, CPU seconds do not.

    from timing import median_time      # the scripts run with benchmarks/ on sys.path
    wall, cpu, value = median_time(lambda: work(), repeat=3)
    figures = sizes_within_budget("ladder", "cells", run, (10, 100), max_n=100, budget=60)
"""

import os
import statistics
import sys
import time

from sympy.core.cache import clear_cache

__all__ = ["median_time", "sizes_within_budget"]


def median_time(func, repeat):
    """Call *func* *repeat* times; (median wall seconds, median CPU seconds, its last value)."""
    walls, cpus, value = [], [], None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        value = func()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus), value


def sizes_within_budget(label, unit, run, sizes, *, max_n, budget, out=sys.stdout, figures_of=()):
    """``run(n)`` for each of *sizes* up to *max_n*, each from a cold sympy cache, until one run
    takes longer than *budget* seconds or fails (the sizes not reached are listed, not run).

    ``run(n)`` returns the size of its result.  A ``RecursionError``, and any exception of the
    types *figures_of* (a refusal), is recorded as that run's figure.  Each run is printed as
    ``label: n unit: seconds, result size`` with the load average; the return value is
    ``{"unit", "runs": [{"n", "seconds", "result_size", "error", "load_average"}], "not_run"}``.
    """
    rows, skipped = [], []
    over = False
    for n in sizes:
        if n > max_n:
            break
        if over:
            skipped.append(n)
            continue
        clear_cache()
        start = time.perf_counter()
        try:
            size, error = run(n), None
        except RecursionError:
            size, error = None, "RecursionError (the result nests deeper than Python's recursion limit)"
        except tuple(figures_of) as exc:
            size, error = None, f"{type(exc).__name__}: {str(exc)[:160]}"
        seconds = time.perf_counter() - start
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
        rows.append({"n": n, "seconds": seconds, "result_size": size, "error": error, "load_average": load})
        print(f"{label}: {n} {unit}: {seconds:.2f} s, result size {size}" + (f" ({error})" if error else "")
              + (f" (load average {load:.1f})" if load is not None else ""), file=out, flush=True)
        over = seconds > budget or error is not None
    return {"unit": unit, "runs": rows, "not_run": skipped}
