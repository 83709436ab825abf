"""Timing shared by the benchmark scripts: the median of repeated runs, wall clock and CPU.

The machine may be shared, so a script reports both: wall seconds include
waiting for the processor, CPU seconds do not.

    from timing import median_time      # the scripts run with benchmarks/ on sys.path
    wall, cpu, value = median_time(lambda: work(), repeat=3)
"""

import statistics
import time

__all__ = ["median_time"]


def median_time(func, repeat):
    """Call *func* *repeat* times; (median wall seconds, median CPU seconds, its last value)."""
    walls, cpus, value = [], [], None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        value = func()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus), value
