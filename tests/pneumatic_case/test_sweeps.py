"""Sweeps through executors: same tables whatever runs them, in task order, clear errors."""

from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import pytest

from bondgraph.exceptions import BondGraphError
from pneumatic_case.studies.sizing import sizing_study
from bondgraph.sweeps import SweepError, run_sweep, sweep_executor

CYLINDERS = ((0.032, 0.012), (0.040, 0.016))
DURATIONS = (0.4, 0.7, 1.0, 2.0)
CAPACITIES = (4e-3, 8e-3, 16e-3)


def _study(**executor):
    return sizing_study(CYLINDERS, DURATIONS, CAPACITIES, **executor).as_dict()


def test_thread_and_process_pools_give_identical_tables():
    with ThreadPoolExecutor(max_workers=2) as pool:
        threads = _study(executor=pool)
    with ProcessPoolExecutor(max_workers=2) as pool:
        processes = _study(executor=pool)
    assert threads == processes
    assert threads == _study(workers=1)
    # the table is not trivial: some points feasible, some not, on both cylinders
    for cylinder in threads["cylinders"]:
        flat = [cell for row in cylinder["feasible"] for cell in row]
        assert 0 < sum(flat) < len(flat)


def test_closed_loop_sweep_is_the_same_on_threads_and_processes():
    """Seeded noise and perturbed plants travel in the task arguments: no executor changes a run."""
    from pneumatic_case.studies.robustness import monte_carlo

    with ThreadPoolExecutor(max_workers=2) as pool:
        threads = monte_carlo(2, laws=("improved",), duration=0.6, seed=11, executor=pool)
    with ProcessPoolExecutor(max_workers=2) as pool:
        processes = monte_carlo(2, laws=("improved",), duration=0.6, seed=11, executor=pool)
    assert threads == processes
    assert threads[0]["metrics"] != threads[1]["metrics"]


def _countdown(n, tag):
    """Work proportional to n, so that tasks finish out of order on a pool."""
    total = 0
    for i in range(n):
        total += i % 7
    return tag, total


def test_results_come_back_in_task_order():
    tasks = [(200_000, "slow"), (10, "fast"), (50_000, "middle"), (1, "fastest")]
    with ThreadPoolExecutor(max_workers=4) as pool:
        rows = run_sweep(_countdown, tasks, executor=pool)
    assert [tag for tag, _ in rows] == ["slow", "fast", "middle", "fastest"]
    assert rows == [_countdown(*task) for task in tasks]


def test_default_process_pool_matches_serial():
    tasks = [(1000, "a"), (2000, "b"), (3000, "c")]
    assert run_sweep(_countdown, tasks, workers=2) == run_sweep(_countdown, tasks, workers=1)


def test_shared_executor_context():
    with sweep_executor(workers=1) as pool:
        assert pool is None
    with ThreadPoolExecutor(1) as mine:
        with sweep_executor(mine) as pool:
            assert pool is mine


def _fails(x):
    raise ValueError(f"bad point {x}")


@pytest.mark.parametrize("function, arguments, options, match", [
    (lambda x: x, [(1,)], {}, "top-level function"),
    (_countdown, [5], {}, "sweep task 0: arguments must be a tuple"),
    (_countdown, [(1, "a")], {"workers": 0}, "workers must be a positive integer"),
    (_countdown, [(1, "a")], {"workers": True}, "workers must be a positive integer"),
    (_countdown, [(1, "a")], {"executor": object()}, "executor must be a concurrent.futures.Executor"),
    (42, [(1,)], {}, "must be callable"),
])
def test_bad_sweeps_are_refused(function, arguments, options, match):
    with pytest.raises(SweepError, match=match) as info:
        run_sweep(function, arguments, **options)
    assert isinstance(info.value, (BondGraphError, ValueError))


def test_task_errors_propagate_unchanged():
    with ThreadPoolExecutor(2) as pool:
        with pytest.raises(ValueError, match="bad point 3"):
            run_sweep(_fails, [(3,)], executor=pool)


@pytest.mark.parametrize("options", [{"workers": 1}, {"workers": 2}])
def test_progress_counts_every_task(options):
    seen = []
    tasks = [(100, "a"), (200, "b"), (300, "c")]
    rows = run_sweep(_countdown, tasks, progress=lambda done, total: seen.append((done, total)), **options)
    assert rows == [_countdown(*task) for task in tasks]
    assert seen == [(1, 3), (2, 3), (3, 3)]


def test_a_dask_local_cluster_gives_the_process_pools_table():
    """The [distributed] extra: a small sweep on a LocalCluster (threads, one worker) = the process pool's."""
    pytest.importorskip("dask.distributed")
    from bondgraph.sweeps import dask_executor

    with dask_executor(workers=1, processes=False) as pool:
        on_dask = _study(executor=pool)
        assert run_sweep(divmod, [(7, 2), (9, 4)], executor=pool) == [(3, 1), (2, 1)]
    with ProcessPoolExecutor(max_workers=2) as pool:
        assert on_dask == _study(executor=pool)


def test_executor_kinds_are_checked():
    with pytest.raises(SweepError, match="executor kind"):
        with sweep_executor(kind="spark"):
            pass
    with pytest.raises(SweepError, match="needs the dask executor"):
        with sweep_executor(workers=1, scheduler="tcp://127.0.0.1:1"):
            pass
