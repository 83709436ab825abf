"""Sweeps as lists of independent tasks, run through any ``concurrent.futures.Executor``.

A sweep is a picklable top-level function and a list of argument tuples;
:func:`run_sweep` submits one task per tuple and returns the results **in
task order**, whatever order the workers finish in.  The executor is the
caller's choice:

* none given: a :class:`concurrent.futures.ProcessPoolExecutor` with
  ``workers`` processes (one per core by default), created and shut down
  by the call; ``workers=1`` runs the tasks in the calling process;
* a :class:`~concurrent.futures.ThreadPoolExecutor` (tests, or tasks that
  release the GIL);
* a cluster: a Dask distributed client's executor works unchanged, since it
  implements the same ``submit`` / ``Future.result`` interface::

      from dask.distributed import Client
      client = Client("scheduler-address:8786")
      rows = run_sweep(task, arguments, executor=client.get_executor())

  (the workers need this package installed); :func:`dask_executor` makes
  one, on a scheduler or on a local cluster (the optional extra
  ``[distributed]``; dask is imported only there).

Everything a task needs travels in its argument tuple (plain numbers,
strings, tuples), so the same tasks give the same results on any executor:
random draws are made by the caller, seeded, before the tasks are built.

Examples
--------
>>> from concurrent.futures import ThreadPoolExecutor
>>> with ThreadPoolExecutor(2) as pool:
...     run_sweep(divmod, [(7, 2), (9, 4), (1, 1)], executor=pool)
[(3, 1), (2, 1), (1, 0)]
>>> run_sweep(pow, [(2, 10), (3, 2)], workers=1)
[1024, 9]
"""

import contextlib
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed

from bondgraph.exceptions import BondGraphError
from bondgraph.resources import check_workers, cores

__all__ = ["SweepError", "run_sweep", "default_workers", "sweep_executor", "dask_executor", "EXECUTORS"]

#: Executor kinds of the command lines' ``--executor``.
EXECUTORS = ("process", "dask")


class SweepError(BondGraphError, ValueError):
    """A sweep that cannot be run: bad task function, arguments, executor or worker count."""


def default_workers():
    """The number of worker processes used when none is given: the usable cores.

    Examples
    --------
    >>> default_workers() >= 1
    True
    """
    return cores()


def _check_task_function(function):
    if not callable(function):
        raise SweepError(f"sweep task must be callable (got {type(function).__name__})")
    qualname = getattr(function, "__qualname__", "")
    if "<locals>" in qualname or "<lambda>" in qualname:
        raise SweepError(
            f"sweep task {qualname!r} must be a top-level function (local functions and lambdas "
            "cannot be sent to worker processes)"
        )


def run_sweep(function, arguments, *, executor=None, workers=None, progress=None):
    """Run ``function(*args)`` for every tuple of *arguments*; results in task order.

    Parameters
    ----------
    function : callable
        A top-level (picklable) function.
    arguments : iterable of tuple
        One argument tuple per task.
    executor : concurrent.futures.Executor, optional
        Where to run the tasks (kept open: the caller owns it).  Default: a
        process pool of *workers* processes made for this call.
    workers : int, optional
        Size of the default process pool (default :func:`default_workers`);
        1 runs the tasks one after the other in this process.  Ignored when
        *executor* is given.
    progress : callable(done, total), optional
        Called after each task finishes (in the calling process, in the
        order the tasks finish).

    Returns
    -------
    list
        ``[function(*args) for args in arguments]``, in that order.

    Raises
    ------
    SweepError
        If *function* is not a top-level callable, an argument is not a
        tuple, *executor* is not an Executor or *workers* is not a positive
        integer of at most :func:`bondgraph.resources.max_workers` (4 per core).  An exception raised by a task propagates unchanged.

    Examples
    --------
    >>> run_sweep(max, [(1, 5), (4, 2)], workers=1)
    [5, 4]
    >>> run_sweep(max, [5], workers=1)
    Traceback (most recent call last):
    ...
    bondgraph.sweeps.SweepError: sweep task 0: arguments must be a tuple (got int)
    """
    _check_task_function(function)
    if isinstance(arguments, (str, bytes)) or not hasattr(arguments, "__iter__"):
        raise SweepError(f"arguments must be an iterable of argument tuples (got {type(arguments).__name__})")
    if progress is not None and not callable(progress):
        raise SweepError(f"progress must be a callable f(done, total) (got {type(progress).__name__})")
    tasks = list(arguments)
    for index, args in enumerate(tasks):
        if not isinstance(args, tuple):
            raise SweepError(f"sweep task {index}: arguments must be a tuple (got {type(args).__name__})")
    if executor is not None:
        if not isinstance(executor, Executor) and not callable(getattr(executor, "submit", None)):
            raise SweepError(f"executor must be a concurrent.futures.Executor (got {type(executor).__name__})")
        return _collect([executor.submit(function, *args) for args in tasks], progress)
    if workers is None:
        workers = default_workers()
    workers = check_workers(workers, error=SweepError)  # at most 4 per core: never a fork bomb
    if workers == 1 or len(tasks) <= 1:
        results = []
        for args in tasks:
            results.append(function(*args))
            if progress is not None:
                progress(len(results), len(tasks))
        return results
    with ProcessPoolExecutor(max_workers=min(workers, len(tasks))) as pool:
        return _collect([pool.submit(function, *args) for args in tasks], progress)


def _collect(futures, progress):
    if progress is not None:
        for done, _ in enumerate(as_completed(futures), start=1):
            progress(done, len(futures))
    return [future.result() for future in futures]


@contextlib.contextmanager
def sweep_executor(executor=None, workers=None, *, kind="process", scheduler=None):
    """One executor for several sweeps: *executor* itself, or a process pool shared by them.

    Yields *executor* when given; with ``kind="dask"`` a Dask executor
    (:func:`dask_executor`, on *scheduler* or a local cluster of *workers*);
    otherwise a process pool of *workers* processes (default
    :func:`default_workers`), shut down on exit, or None (serial, in this
    process) for ``workers=1``.  Pass what it yields to
    :func:`run_sweep` as ``executor=`` (None falls back to serial with
    ``workers=1``).

    Examples
    --------
    >>> with sweep_executor(workers=1) as pool:
    ...     run_sweep(abs, [(-2,), (3,)], executor=pool, workers=1)
    [2, 3]
    """
    if executor is not None:
        yield executor
        return
    if kind not in EXECUTORS:
        raise SweepError(f"executor kind must be one of {', '.join(EXECUTORS)} (got {kind!r})")
    if kind == "dask":
        with dask_executor(scheduler, workers=workers) as pool:
            yield pool
        return
    if scheduler is not None:
        raise SweepError("a scheduler address needs the dask executor (--executor dask)")
    if workers is None:
        workers = default_workers()
    workers = check_workers(workers, error=SweepError)  # at most 4 per core: never a fork bomb
    if workers == 1:
        yield None
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        yield pool


@contextlib.contextmanager
def dask_executor(scheduler=None, *, workers=None, processes=True):
    """A Dask distributed executor: on the scheduler at *scheduler*, or on a new ``LocalCluster``.

    Needs the optional extra ``[distributed]`` (``dask[distributed]``).

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (``"tcp://host:8786"``); None starts a
        :class:`dask.distributed.LocalCluster`, closed on exit.
    workers : int, optional
        Workers of the local cluster (default :func:`default_workers`).
    processes : bool, optional
        Local workers as processes (default) or threads of this process.

    Yields
    ------
    concurrent.futures.Executor
        ``client.get_executor()``, to pass to :func:`run_sweep`.

    Raises
    ------
    SweepError
        When dask.distributed is not installed or the scheduler cannot be reached.

    Examples
    --------
    >>> with dask_executor(workers=1, processes=False) as pool:
    ...     run_sweep(abs, [(-2,), (3,)], executor=pool)
    [2, 3]
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise SweepError("--executor dask needs dask.distributed: pip install 'bondgraph-inversion[distributed]'") from None
    if workers is None:
        workers = default_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SweepError(f"workers must be a positive integer (got {workers!r})")
    with contextlib.ExitStack() as stack:
        if scheduler is None:
            cluster = stack.enter_context(LocalCluster(n_workers=workers, threads_per_worker=1, processes=processes,
                                                       dashboard_address=None))
            client = stack.enter_context(Client(cluster))
        else:
            try:
                client = stack.enter_context(Client(scheduler, timeout=10))
            except (OSError, TimeoutError, ValueError) as error:
                raise SweepError(f"cannot reach the Dask scheduler {scheduler!r}: {error}") from None
        yield client.get_executor()
