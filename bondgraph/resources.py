"""Bounds on work: counts, seeds, worker processes and memory, checked before anything starts.

Every count a caller gives (worker processes, Monte Carlo runs, trajectory
samples, a simulated duration) is checked here before it is used, so that a
typing slip (``--workers 100000``, ``--runs 1000000000``, ``samples=10**9``,
``--duration 1e9``) is refused with a message that names the argument and
states the limit of this machine, instead of forking thousands of processes
or exhausting memory.

* :func:`check_count`: an integer (not a bool, not a float) in a range;
* :func:`check_seed`: a seed numpy accepts, ``0 <= seed < 2**64``;
* :func:`check_real`: a finite real number in a range;
* :func:`max_workers`: at most :data:`WORKERS_PER_CORE` processes per core;
* :func:`check_memory`: an allocation estimated before it is made must fit
  in :data:`MEMORY_FRACTION` of the memory available now.

Examples
--------
>>> check_count(3, "runs", minimum=1)
3
>>> check_count(2.5, "runs", minimum=1)
Traceback (most recent call last):
...
bondgraph.exceptions.ModelError: runs must be a positive integer (got 2.5)
>>> check_memory(10**18, "samples = 10**9", error=ValueError)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
ValueError: samples = 10**9 would need about 1e+06 TB of memory; at most ... are available to it on this machine
"""

import math
import numbers
import os

from .exceptions import ModelError

__all__ = ["WORKERS_PER_CORE", "MEMORY_FRACTION", "MAX_SEED", "cores", "max_workers", "available_memory",
           "check_count", "check_seed", "check_real", "check_workers", "check_memory"]

#: Worker processes allowed per usable core (a pool beyond this only adds memory and switching).
WORKERS_PER_CORE = 4

#: An allocation estimated in advance may use at most this share of the memory available when it starts.
MEMORY_FRACTION = 0.5

#: Seeds are non-negative integers below 2**64 (numpy's ``default_rng`` refuses negative ones).
MAX_SEED = 2**64 - 1


def cores():
    """Usable cores of this process (its CPU affinity where known).

    Examples
    --------
    >>> cores() >= 1
    True
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def max_workers():
    """The most worker processes a pool may have here: :data:`WORKERS_PER_CORE` per core.

    Examples
    --------
    >>> max_workers() == WORKERS_PER_CORE * cores()
    True
    """
    return WORKERS_PER_CORE * cores()


def available_memory():
    """Bytes of memory available to this process now, or None when it cannot be told.

    ``MemAvailable`` of ``/proc/meminfo`` (Linux), else the free physical
    pages, and never more than the address-space limit (``ulimit -v``).

    Examples
    --------
    >>> value = available_memory()
    >>> value is None or value > 0
    True
    """
    found = None
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    found = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        pass
    if found is None:
        try:
            found = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (AttributeError, OSError, ValueError):
            found = None
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft not in (resource.RLIM_INFINITY, -1) and soft > 0:
            found = soft if found is None else min(found, soft)
    except (ImportError, OSError, ValueError):
        pass
    return found


def _size_text(n_bytes):
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n_bytes >= size:
            return f"{n_bytes / size:.3g} {unit}"
    return f"{n_bytes:.0f} bytes"


def check_memory(n_bytes, what, *, error=ModelError):
    """Refuse an allocation of about *n_bytes* that would not fit in memory.

    Parameters
    ----------
    n_bytes : int or float
        The estimate, made before allocating anything.
    what : str
        The request, as the message names it (e.g. ``"runs = 10**9"``).
    error : type
        Exception raised.

    Raises
    ------
    error
        When *n_bytes* exceeds :data:`MEMORY_FRACTION` of
        :func:`available_memory` (nothing is refused when it is unknown).

    Examples
    --------
    >>> check_memory(1000, "a small table")
    """
    available = available_memory()
    if available is None:
        return
    budget = MEMORY_FRACTION * available
    if n_bytes > budget:
        raise error(f"{what} would need about {_size_text(n_bytes)} of memory; at most {_size_text(budget)} "
                    "are available to it on this machine")


def _got(value):
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def check_count(value, what, *, minimum=0, maximum=None, why=None, error=ModelError):
    """*value* as an int, checked to be an integer in ``[minimum, maximum]``.

    Parameters
    ----------
    value : int
        Python or numpy integer; a bool, a float (even ``1e9``) or a string
        is refused.
    what : str
        The argument, as the message names it.
    minimum, maximum : int, optional
    why : str, optional
        Where *maximum* comes from, added to the message (``"4 per core on
        this machine's 2 cores"``).
    error : type

    Examples
    --------
    >>> check_count(100000, "workers", minimum=1, maximum=8, why="4 per core")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: workers must be at most 8 (4 per core) (got 100000)
    """
    kind = {1: "a positive integer", 0: "a non-negative integer"}.get(minimum, f"an integer >= {minimum}")
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise error(f"{what} must be {kind} (got {_got(value)})")
    value = int(value)
    if value < minimum:
        raise error(f"{what} must be {kind} (got {value})")
    if maximum is not None and value > maximum:
        raise error(f"{what} must be at most {maximum}" + (f" ({why})" if why else "") + f" (got {value})")
    return value


def check_seed(value, what="seed", *, error=ModelError):
    """A seed numpy accepts: an integer with ``0 <= seed <= MAX_SEED``.

    Examples
    --------
    >>> check_seed(-1)
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: seed must be a non-negative integer (got -1)
    """
    return check_count(value, what, minimum=0, maximum=MAX_SEED, why="2**64 - 1", error=error)


def check_real(value, what, *, minimum=None, maximum=None, positive=False, error=ModelError):
    """*value* as a float: a finite real number (not a bool, not a string) in range.

    Examples
    --------
    >>> check_real(0.5, "duration", positive=True)
    0.5
    >>> check_real(float("nan"), "duration", positive=True)
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: duration must be a finite number (got nan)
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise error(f"{what} must be a number (got {_got(value)})")
    number = float(value)
    if not math.isfinite(number):
        raise error(f"{what} must be a finite number (got {_got(value)})")
    if positive and not number > 0:
        raise error(f"{what} must be > 0 (got {_got(value)})")
    if minimum is not None and number < minimum:
        raise error(f"{what} must be >= {minimum:g} (got {_got(value)})")
    if maximum is not None and number > maximum:
        raise error(f"{what} must be at most {maximum:g} (got {_got(value)})")
    return number


def check_workers(value, what="workers", *, error=ModelError):
    """A number of worker processes: ``1 <= workers <= max_workers()``.

    Examples
    --------
    >>> check_workers(1)
    1
    >>> check_workers(0)
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: workers must be a positive integer (got 0)
    """
    n = cores()
    return check_count(value, what, minimum=1, maximum=max_workers(),
                       why=f"{WORKERS_PER_CORE} per core, {n} core{'s' if n > 1 else ''} here", error=error)
