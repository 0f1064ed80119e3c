"""Running a sweep: each run's row (:func:`run_one`), the lazy plan
(:func:`plan`), and :func:`run`, serially or on Dask.

:func:`run` executes the runs serially (``workers=0``), on a
``dask.distributed.LocalCluster`` it starts (one single-threaded worker
process per core, dashboard on loopback) or on any Dask scheduler
(``client``), a bounded window of runs at a time. A run that raises
(divergence, singularity) is a row with its status and message. Ctrl-C or
SIGTERM keeps every completed row.
"""

from __future__ import annotations

import functools
import math
import os
import time
from itertools import chain, islice
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from ..common.budget import format_bytes, memory_budget
from ..control.outputs import optimal_arm_configuration
from ..exceptions import MobmanError, SimulationError
from ..model.robot import MobileManipulator
from ..scenario.files import RobotSpec, Scenario, scenario_from_table, urdf_digest
from .spec import Sweep, row_value
from .store import METRICS, RowStore, claim, locked

#: Memory of one LocalCluster worker process [bytes] (measured: 220 MB peak
#: resident after runs of the shipped sweep, 15 s compiled; the rest is
#: room for longer runs' records).
WORKER_BYTES: int = 512 * 2**20

#: Tasks handed to Dask at a time, per worker thread: enough to keep each
#: busy while results come back, few enough that a huge sweep holds no more
#: than this many futures.
SUBMIT_PER_THREAD: int = 4

#: Runs per Dask task, at most: a task of several runs spreads the
#: scheduler's cost of a task (milliseconds, in the process that also plans
#: and stores) over runs of about 0.1 s each, and its rows still come back
#: within a second or so. Tasks shrink to one run as the sweep ends, so
#: that no worker is left with a long tail.
RUNS_PER_TASK: int = 8


# ------------------------------------------------------------------ one run
@functools.lru_cache(maxsize=4)
def cached_robot(spec: RobotSpec, digest: str) -> MobileManipulator:
    """The nominal robot of ``spec`` loaded once per process for each
    content of its URDF (``digest``, :func:`urdf_digest`): an edited file is
    loaded anew. Nothing a run does changes it: the plant is a perturbed
    copy (``ModelUncertainty.apply``) and every component that computes on
    the nominal model keeps its own Pinocchio data."""
    return spec.load()


@functools.lru_cache(maxsize=64)
def _optimal_arm(spec: RobotSpec, digest: str, theta_start: tuple[float, ...], kind: str) -> tuple[float, ...]:
    return tuple(optimal_arm_configuration(cached_robot(spec, digest), np.array(theta_start), kind=kind))


def known_theta_star(scenario: Scenario, digest: str) -> np.ndarray | None:
    """The manipulability-optimal arm angles th* [rad] of a scenario's nominal
    robot from its initial arm angles, for its output kind, searched once
    per process for each (robot, URDF content, start, kind): the search
    (``optimal_arm_configuration``, about 7 ms) depends on nothing a sweep
    varies. None where the search fails: the run's build then repeats it
    and fails at its own point, with its own message."""
    try:
        angles = _optimal_arm(scenario.robot, digest, tuple(scenario.initial.arm), scenario.task.output)
    except MobmanError:
        return None
    return np.array(angles)


def clear_caches() -> None:
    """Forget this process's robots and optimal arm angles (the next run loads and searches anew)."""
    cached_robot.cache_clear()
    _optimal_arm.cache_clear()


def run_one(table: dict, run: dict) -> dict:
    """Run one resolved scenario (as its table) and return its row. Runs on
    a worker; it never raises for a run that fails: the row says why, by the
    exception's type: a :class:`~mobman_pin.exceptions.SimulationError` is
    status "diverged" (with the metrics of its partial result, if any), any
    other :class:`~mobman_pin.exceptions.MobmanError` is "error".

    The nominal robot and its optimal arm angles come from this process's
    caches (:func:`cached_robot`, :func:`known_theta_star`): a worker loads
    a robot once, not once a run, and a run gives the row it gives alone."""
    from ..scenario.experiment import run as run_scenario

    started = time.perf_counter()
    row = {
        "run": run["run"],
        "sample": run["sample"],
        "variant": run["variant"],
        "digest": run["digest"],
        "backend": "",
        **{f"param.{k}": row_value(v) for k, v in run["parameters"].items()},
    }
    try:
        scenario = scenario_from_table(table)
        digest = urdf_digest(scenario.robot)
        recorded = run.get("urdf_sha256", digest)
        if digest != recorded:  # the file was edited while the sweep ran: its rows would mix two robots
            raise MobmanError(
                f"the URDF {scenario.robot.urdf or 'of the paper robot'} changed while the sweep ran "
                f"(SHA-256 {recorded[:12] or 'unreadable'} recorded, {digest[:12] or 'unreadable'} now): "
                "run the sweep again into a new folder"
            )
        robot = cached_robot(scenario.robot, digest)
        result = run_scenario(scenario, robot, theta_star=known_theta_star(scenario, digest))
        if result.partial:  # a signal stopped the simulation: stop the sweep, record no half run
            raise KeyboardInterrupt
        metrics = result.metadata["metrics"]
        status = "ok" if result.status == "completed" else result.status
        row.update(status=status, status_reason=result.status_reason, message=result.message, backend=result.backend)
        health = result.health
    except SimulationError as exc:  # the run diverged: its partial result says how far it came
        metrics = getattr(exc.result, "metadata", {}).get("metrics") or {}
        row.update(
            status="diverged", status_reason=str(exc), message=str(exc), backend=getattr(exc.result, "backend", "")
        )
        health = getattr(exc.result, "health", None)
    except MobmanError as exc:  # any other refusal (a singular arm, a bad value): an error, no result
        metrics, health = {}, None
        row.update(status="error", status_reason=str(exc), message=str(exc))
    row.update(_metric_columns(metrics))
    row.update(_health_columns(metrics, health))
    row["wall_time_s"] = time.perf_counter() - started
    return row


def run_batch(batch: list[tuple[dict, dict]]) -> list[dict]:
    """The rows of several runs, each by :func:`run_one` in turn: one Dask task."""
    return [run_one(table, run) for table, run in batch]


def _metric_columns(metrics: dict) -> dict:
    if not metrics:
        return {name: float("nan") for name in METRICS}
    # every axis the task has: x, y and z where the desired end effector has a height
    axes = [metrics["max_abs_ex"], metrics["max_abs_ey"], metrics.get("max_abs_ez", float("nan"))]
    worst = max(value for value in axes if math.isfinite(value)) if any(map(math.isfinite, axes[:2])) else math.nan
    return {
        "max_abs_e": worst,
        "max_abs_ex": metrics["max_abs_ex"],
        "max_abs_ey": metrics["max_abs_ey"],
        "rms_norm": metrics["rms_norm"],
        "torque_noise": metrics["torque_noise"],
        "peak_tau": max(metrics["peak_tau"]),
    }


def _health_columns(metrics: dict, health) -> dict:
    """A row's :data:`~mobman_pin.sweep.store.HEALTH_COLUMNS` (NaN where the run has none)."""

    def value(x) -> float:
        return float("nan") if x is None else float(x)

    return {
        "max_abs_ez": value(metrics.get("max_abs_ez")),
        "saturated_share": value(None if health is None else health.saturated_share),
        "peak_mu": value(None if health is None else health.peak_required_friction),
        "min_normal_load": value(None if health is None else health.min_normal_load),
        "max_slip_speed": value(None if health is None else health.max_slip_speed),
    }


# --------------------------------------------------------------------- runs
def plan(sweep: Sweep) -> Iterator[tuple[dict, dict]]:
    """(resolved scenario table, run description with its digest) of each
    run in turn, built from the run's index alone when it is asked for."""
    for index in range(sweep.n_runs):
        yield sweep.planned(index)


def run(
    sweep: Sweep,
    client=None,
    out: str | Path = "sweep",
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Run (or resume) a sweep into ``out``, holding its lock; returns a summary.

    Args:
        sweep: A validated sweep (:func:`load_sweep`).
        client: A ``dask.distributed.Client``; None starts a LocalCluster of
            ``workers`` processes (see :func:`worker_count`), or with
            ``workers=0`` runs serially in this process without Dask.
        out: The sweep's folder (rows, summary, report).
        progress: Called with (done, total) after each run.

    Returns:
        {"computed": runs computed now, "skipped": runs found done, "total": ...}

    Raises:
        MobmanError: ``out`` holds another sweep, or another process runs one in it.
    """
    out = Path(out)
    with locked(out):
        claim(out, sweep)
        store = RowStore(out, sweep)
        done = store.existing()
        todo: Iterator[tuple[dict, dict]] = (
            (table, r) for table, r in plan(sweep) if (r["run"], r["digest"]) not in done
        )
        total, started = sweep.n_runs, time.perf_counter()
        counter = _Counter(len(done), total, progress)
        first = next(todo, None)  # nothing left to run: no cluster to start
        todo = chain([first], todo) if first is not None else iter(())
        try:
            if first is None:
                pass
            elif client is None and workers == 0:
                for table, r in todo:
                    store.add(run_one(table, r))
                    counter.step()
            else:
                _run_dask(todo, total - len(done), client, workers, store, counter)
        finally:
            store.flush()
    return {
        "computed": counter.computed,
        "skipped": total - counter.computed,
        "total": total,
        "wall_time_s": time.perf_counter() - started,
    }


class _Counter:
    """Runs computed now, and the progress callback over all runs."""

    def __init__(self, found: int, total: int, progress: Callable[[int, int], None] | None):
        self.found, self.total, self.progress, self.computed = found, total, progress, 0
        if progress:
            progress(found, total)

    def step(self) -> None:
        self.computed += 1
        if self.progress:
            self.progress(self.found + self.computed, self.total)


def worker_count(requested: int | None = None) -> tuple[int, str]:
    """LocalCluster worker processes: ``requested`` (None: one per core), at
    most one per core and as many as the memory budget holds at
    :data:`WORKER_BYTES` each.

    Returns:
        (workers, why fewer than requested; "" when not capped)
    """
    cores = os.cpu_count() or 1
    budget = memory_budget()
    by_memory = max(1, budget // WORKER_BYTES)
    wanted = requested or cores
    workers = min(wanted, cores, by_memory)
    if workers == wanted:
        return workers, ""
    return workers, (
        f"{wanted} workers capped to {workers}: {cores} cores, and the memory budget of "
        f"{format_bytes(budget)} holds {by_memory} at about {format_bytes(WORKER_BYTES)} per worker"
    )


#: Dask settings of the LocalCluster :func:`local_cluster` starts (its
#: scheduler, nannies and workers read them when they start). Dask's
#: defaults poll for an interactive session: idle, a cluster of two workers
#: took 16.4 % of one core (the client's process, which holds the scheduler
#: and the nannies, and both workers; ``benchmarks/sweep.py --idle``), taken
#: from the runs on a machine with a core per worker; with these, 4.4 %.
#: One numeric-library thread per worker process: a worker is one run at a
#: time on one core (Dask's own default too, written here so that a user's
#: Dask configuration cannot undo it).
CLUSTER_CONFIG: dict[str, object] = {
    # the workers' statistical profiler samples the running task's stack every 10 ms
    "distributed.worker.profile.enabled": False,
    # every process checks every 20 ms that its event loop is not blocked
    "distributed.admin.tick.interval": "1s",
    # every process samples its CPU and memory every 0.5 s, for the dashboard's plots
    "distributed.admin.system-monitor.interval": "2s",
    # a nanny checks its worker's memory every 0.1 s (against the worker's memory limit)
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.nanny.pre-spawn-environ.OMP_NUM_THREADS": 1,
    "distributed.nanny.pre-spawn-environ.OPENBLAS_NUM_THREADS": 1,
    "distributed.nanny.pre-spawn-environ.MKL_NUM_THREADS": 1,
}


def local_cluster(workers: int | None = None):
    """A LocalCluster on loopback: single-threaded worker processes, as many
    as :func:`worker_count` allows, with :data:`CLUSTER_CONFIG`. Dask's own
    logs (a worker's heartbeat lost while the cluster closes, its
    connection chatter) stay out of the user's terminal: a run that fails is
    a row with its message, and a cluster that fails raises, in one line."""
    import logging

    import dask
    from dask.distributed import Client, LocalCluster

    with dask.config.set(CLUSTER_CONFIG):
        cluster = LocalCluster(
            n_workers=worker_count(workers)[0],
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
            scheduler_port=0,
            silence_logs=logging.CRITICAL,
        )
    return Client(cluster)


def task_size(left: int, window: int) -> int:
    """Runs in the next task: :data:`RUNS_PER_TASK`, fewer when fewer than
    ``window`` tasks of that size are left (``left`` runs not yet handed
    over), down to one: the last tasks are short."""
    return min(RUNS_PER_TASK, max(1, -(-left // window)))


def _run_dask(todo: Iterator, left: int, client, workers, store: RowStore, counter: _Counter) -> None:
    """Run ``todo`` (about ``left`` runs) on Dask in tasks of several runs
    (:func:`task_size`), :data:`SUBMIT_PER_THREAD` tasks per worker thread
    in flight at a time; each task's rows are stored as it completes."""
    from dask.distributed import as_completed

    own = client is None
    if own:
        client = local_cluster(workers)
    try:
        window = SUBMIT_PER_THREAD * max(1, sum(client.nthreads().values()))
        flying = set()

        def submit(tasks: int) -> list:
            nonlocal left
            futures = []
            for _ in range(tasks):
                batch = list(islice(todo, task_size(left, window)))
                if not batch:
                    break
                left -= len(batch)
                first = batch[0][1]
                futures.append(
                    client.submit(
                        run_batch, batch, pure=False, key=f"mobman-runs-{first['run']}-{len(batch)}-{first['digest']}"
                    )
                )
            flying.update(futures)
            return futures

        completed = as_completed(submit(window))
        try:
            for future in completed:
                flying.discard(future)
                for row in future.result():
                    store.add(row)
                    counter.step()
                for new in submit(1):
                    completed.add(new)
        except BaseException:
            client.cancel(list(flying))
            raise
    finally:
        if own:
            close_cluster(client)


def close_cluster(client) -> None:
    """Close a client and the LocalCluster it drives, without the workers'
    connection-closed chatter that the shutdown logs."""
    import logging

    cluster = client.cluster
    quiet = logging.getLogger("distributed")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)
    try:
        client.close()
        cluster.close()
    finally:
        quiet.setLevel(level)
