"""The pool of ``mobman reproduce`` (mobman_pin.studies.pool): results in the
order asked, a task's error raised where its result is asked for, a worker
that dies named, and every worker gone at the end."""

import os
import signal
import time

import pytest
from processes import alive

from mobman_pin.exceptions import MobmanError
from mobman_pin.studies.pool import Pool, ProcessPool, make_pool


def square(x, progress=None):
    progress(0.5)
    progress(1.0)
    return x * x, os.getpid()


def refuse(text, progress=None):
    raise MobmanError(f"refused: {text}")


def sleep_then(seconds, progress=None):
    time.sleep(seconds)
    return seconds


def test_a_pool_of_two_gives_the_serial_values_in_order():
    values = {}
    for workers in (1, 2):
        with make_pool(workers) as pool:
            assert isinstance(pool, ProcessPool) == (workers == 2)
            futures = [pool.submit(square, i, label=f"square {i}", seconds=1.0) for i in range(6)]
            results = [f.result() for f in reversed(futures)][::-1]
            pids = {pid for _, pid in results}
            workers_seen = pool.pids if workers > 1 else [os.getpid()]
        values[workers] = [v for v, _ in results]
        assert pids <= set(workers_seen)
        if workers > 1:
            assert os.getpid() not in pids and not any(alive(pid) for pid in workers_seen)
    assert values[1] == values[2] == [i * i for i in range(6)]


def test_a_tasks_error_is_raised_where_its_result_is_asked_for():
    with ProcessPool(2) as pool:
        good = pool.submit(square, 3, label="square", seconds=1.0)
        bad = pool.submit(refuse, "x = -1", label="refuse", seconds=1.0)
        with pytest.raises(MobmanError, match="refused: x = -1"):
            bad.result()
        assert good.result()[0] == 9
        pids = pool.pids
    assert not any(alive(pid) for pid in pids)
    with pytest.raises(MobmanError, match="refused: y"):
        Pool().submit(refuse, "y", label="refuse", seconds=1.0).result()


def test_a_worker_that_dies_is_named_and_the_others_go_on():
    with ProcessPool(2) as pool:
        slow = pool.submit(sleep_then, 60.0, label="slow", seconds=1.0)  # handed to the first worker
        assert pool.submit(sleep_then, 0.1, label="short", seconds=1.0).result() == 0.1  # the second is free
        first = pool.pids[0]
        os.kill(first, signal.SIGKILL)
        with pytest.raises(RuntimeError, match=rf"the worker process {first} running 'slow' ended"):
            slow.result()
        assert pool.submit(square, 4, label="after", seconds=1.0).result()[0] == 16  # on the other worker
        pids = pool.pids
    assert not any(alive(pid) for pid in pids)


def over_budget(progress=None):
    from mobman_pin.common.budget import MemoryBudgetError

    raise MemoryBudgetError("a run of 1e+09 s", 10**15, 10**10, "shorten it")


def test_a_workers_user_error_stays_a_user_error():
    """MemoryBudgetError does not pickle (its constructor takes four
    arguments): the caller gets a MobmanError with its message, so the
    command says one line and exits 2, not an internal error."""
    with ProcessPool(2) as pool:
        future = pool.submit(over_budget, label="budget", seconds=1.0)
        with pytest.raises(MobmanError, match=r"a run of 1e\+09 s would take about .* more than the memory budget"):
            future.result()


@pytest.mark.parametrize("workers", [1, 2])
def test_a_value_is_kept_as_it_is_taken_even_when_a_signal_lands_then(workers):
    """A signal that lands as a computed value is handed over (here: inside
    its keep) waits until the value is kept, then stops the caller: the
    value taken is never lost (a parallel reproduce stopped by Ctrl-C once
    lost the run it was collecting: taken, then interrupted before it was saved)."""
    from mobman_pin.common import interrupts

    kept = []

    def keep(value):
        os.kill(os.getpid(), signal.SIGINT)  # the signal lands while the value is being kept
        time.sleep(0.05)
        kept.append(value)

    with interrupts.handle_signals(), pytest.raises(KeyboardInterrupt):
        with make_pool(workers) as pool:
            future = pool.submit(square, 3, label="square 3", seconds=1.0, keep=keep)
            future.result()
    assert [v for v, _ in kept] == [9]


def interrupted_at_once(progress=None):
    raise KeyboardInterrupt  # as a signal before the task's first sample


def test_a_stop_names_the_runs_that_ended_with_nothing_to_keep(capsys):
    """A task a signal stopped before it had a value (a run's prologue) is
    named by the stop, not counted among the results kept."""
    with pytest.raises(KeyboardInterrupt):
        with make_pool(1) as pool:
            pool.submit(interrupted_at_once, label="vibratory_pd", seconds=1.0).result()
    assert pool.lost == ["vibratory_pd"]
    err = capsys.readouterr().err
    assert "mobman: 1 run underway ended with nothing to keep: vibratory_pd (stopped before it had a result)" in err
