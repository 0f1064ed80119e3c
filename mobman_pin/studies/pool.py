"""The runs of ``mobman reproduce`` on the machine's cores, and one progress
line over all of them.

Every study of ``reproduce`` first hands each of its runs to a pool
(:meth:`Pool.submit`: a module-level function, its arguments, the seconds it
simulates and its plant), then takes the results back in its own order
(:meth:`Future.result`) to write its rows and figures. A run is a pure
function of its arguments (the runs are deterministic), so the order the
runs are computed in changes no digit of a result.

:class:`Pool` (``workers = 1``) runs each task in this process when its
result is asked for: the serial reproduction, signals as in every command
(:mod:`~mobman_pin.common.interrupts`). :class:`ProcessPool` starts worker
processes (``spawn``: a fresh interpreter each, no thread or library state
forked) joined to this one by a pipe each, on this machine only; a thread
of this process hands each idle worker the next task, in the order
submitted, and gathers its results and progress. A first SIGINT or SIGTERM
(here, or sent to the whole process group by a terminal) stops the runs
underway: each worker keeps what its task keeps on a signal (a partial run
returned, and saved by this process, :meth:`Pool.submit`'s ``keep``), the
tasks not begun are dropped, every worker is joined (killed by its id if it has not
ended within :data:`JOIN_SECONDS`) and the interrupt goes on in this
process. :class:`Progress` is the line over every task: runs and simulated
seconds done of the total, the time so far and an estimate of the time left,
and the figures written so far.
"""

from __future__ import annotations

import functools
import multiprocessing
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any, Callable, TextIO

from ..common import interrupts

#: Seconds between two progress messages of a worker's run.
PROGRESS_EVERY: float = 0.25

#: Seconds a worker is given to end after its last task (or, after a
#: signal, to save its partial run) before it is killed by its id.
JOIN_SECONDS: float = 60.0

#: Wall seconds per simulated second a run is expected to cost before any
#: run of its plant has ended (then the runs that ended say it): the
#: compiled rolling plant, the Python loop on it, MuJoCo's.
PRIOR_COST: dict[str, float] = {"rolling": 0.03, "python": 0.5, "mujoco": 0.5}

#: Per-run callbacks of a study run alone: given a run's label and its
#: duration [s], a callback of the simulated time, or None.
RunProgress = Callable[[str, float], Callable[[float], None] | None]


@dataclass
class _Task:
    fn: Callable
    args: tuple
    label: str
    seconds: float
    kind: str
    outcome: str = "waiting"  # waiting, running, done, error, interrupted, skipped
    value: Any = None
    reached: float = 0.0  # simulated seconds reported so far
    wall: float = 0.0
    keep: Callable | None = None  # what saves its value: when taken, or when a signal stops the pool first
    taken: bool = False


class Future:
    """A submitted task's result, computed (or waited for) when asked."""

    def __init__(self, pool: Pool, index: int):
        self._pool, self._index = pool, index

    def result(self) -> Any:
        """The task's value.

        Raises:
            KeyboardInterrupt: A signal stopped the task (its partial result
                is kept as the task keeps it); whatever the task raised.
        """
        return self._pool._result(self._index)


class Pool:
    """The serial pool: each task runs in this process when its result is asked for.

    Args:
        progress: The line over every task (None: none).
        per_run: Per-run callbacks (a study run alone, ``python -m``).
    """

    workers = 1

    #: The labels of the runs a stop found underway without a value to keep (:meth:`stop`).
    lost: list[str]

    def __init__(self, progress: Progress | None = None, per_run: RunProgress | None = None):
        self.progress, self.per_run = progress, per_run
        self.lost = []
        self._tasks: list[_Task] = []
        self._lock = threading.Lock()

    def submit(
        self, fn: Callable, *args, label: str, seconds: float, kind: str = "rolling", keep: Callable | None = None
    ) -> Future:
        """Hand over ``fn(*args, progress=callback)``: a module-level function
        that simulates ``seconds`` [s] (what ``callback`` is called with, up
        to it) on ``kind`` ("rolling" or "mujoco", for the time-left
        estimate). ``keep``, if given, is called with the task's value once
        it is computed: when it is taken (before the caller gets it, with
        signals deferred), or when a signal stops the pool before it is taken."""
        if kind == "rolling" and not _compiled():
            kind = "python"
        with self._lock:
            self._tasks.append(_Task(fn, args, label, float(seconds), kind, keep=keep))
            index = len(self._tasks) - 1
        if self.progress is not None:
            self.progress.add(self._tasks[index])
        return Future(self, index)

    def _result(self, index: int) -> Any:
        task = self._tasks[index]
        if task.outcome == "waiting":
            self._run_here(task)
        return self._take(task)

    def _run_here(self, task: _Task) -> None:
        own = self.per_run(task.label, task.seconds) if self.per_run else None

        def report(t: float) -> None:
            task.reached = t
            if own is not None:
                own(t)
            if self.progress is not None:
                self.progress.show()

        task.outcome = "running"
        started = time.perf_counter()
        try:
            task.value = task.fn(*task.args, progress=report)
        except KeyboardInterrupt:
            task.outcome = "interrupted"  # a signal before the task had anything to return
            raise
        except BaseException:
            task.outcome = "error"
            raise
        task.outcome, task.wall = "done", time.perf_counter() - started
        if self.progress is not None:
            self.progress.ended(task)

    def _take(self, task: _Task) -> Any:
        if task.outcome == "done":
            # taken and kept at once: a signal that lands now waits until the value is kept
            # (raised between the two, it would have lost a value taken but not kept)
            with interrupts.deferred():
                value, task.value, task.taken = task.value, None, True  # the pool keeps no result once taken
                if task.keep is not None:
                    task.keep(value)
            return value
        value, task.value, task.taken = task.value, None, True
        if task.outcome == "error":
            raise value
        raise interrupts.interrupt_of(interrupts.stopping_signal() or signal.SIGINT)

    def figures(self, paths) -> None:
        """Say the figures written so far (on the progress line)."""
        if self.progress is not None:
            self.progress.figures(paths)

    def close(self) -> None:
        """End the pool (nothing to end in this process)."""
        if self.progress is not None:
            self.progress.finish()

    def __enter__(self) -> Pool:
        return self

    def __exit__(self, kind, exc, tb) -> None:
        if exc is None:
            self.close()
        else:
            self.stop()

    def stop(self) -> None:
        """End the pool after an error or a signal: keep the values computed
        but not taken, and say which runs underway ended without a value to
        keep (stopped before they had a result, or killed: :attr:`lost`)."""
        for task in self._tasks:
            if task.outcome == "done" and not task.taken and task.keep is not None:
                task.taken = True
                task.keep(task.value)
        why = {
            "interrupted": "stopped before it had a result",
            "running": f"killed, not ending within {JOIN_SECONDS:g} s",
        }
        lost = [(task.label, why[task.outcome]) for task in self._tasks if task.outcome in why]
        self.lost = [label for label, _ in lost]
        if lost:
            print(
                f"mobman: {len(lost)} run{'s' if len(lost) > 1 else ''} underway ended with nothing to keep: "
                + ", ".join(f"{label} ({reason})" for label, reason in lost),
                file=sys.stderr,
                flush=True,
            )
        if self.progress is not None:
            self.progress.finish(stopped=True)


@functools.lru_cache(maxsize=1)
def _compiled() -> bool:
    from ..compiled.bridge import available

    return available()


class ProcessPool(Pool):
    """``workers`` worker processes on this machine (see the module's docstring)."""

    def __init__(self, workers: int, progress: Progress | None = None):
        super().__init__(progress)
        self.workers = workers
        context = multiprocessing.get_context("spawn")
        self._conns: list[Connection] = []
        self._procs: list = []
        for _ in range(workers):
            here, there = context.Pipe()
            proc = context.Process(target=_worker, args=(there,), daemon=True, name="mobman-reproduce-worker")
            proc.start()
            there.close()
            self._conns.append(here)
            self._procs.append(proc)
        self._busy: dict[int, int | None] = {i: None for i in range(workers)}  # worker -> task
        self._next = 0  # the next task to hand over
        self._stopping = False
        self._changed = threading.Condition(self._lock)
        self._thread = threading.Thread(target=self._serve, name="mobman-reproduce-pool", daemon=True)
        self._thread.start()

    @property
    def pids(self) -> list[int]:
        """The workers' process ids."""
        return [p.pid for p in self._procs]

    def submit(
        self, fn: Callable, *args, label: str, seconds: float, kind: str = "rolling", keep: Callable | None = None
    ) -> Future:
        future = super().submit(fn, *args, label=label, seconds=seconds, kind=kind, keep=keep)
        with self._changed:
            self._changed.notify_all()
        return future

    # ---------------------------------------------------------- the thread
    def _hand_over(self) -> None:
        """Give each idle worker still alive the next waiting task (the lock held)."""
        for worker, task in self._busy.items():
            if task is not None or self._conns[worker].closed or self._next >= len(self._tasks) or self._stopping:
                continue
            index = self._next
            self._next += 1
            t = self._tasks[index]
            t.outcome = "running"
            self._busy[worker] = index
            self._conns[worker].send((index, t.fn, t.args))

    def _serve(self) -> None:
        while True:
            with self._changed:
                self._hand_over()
                if self._stopping and all(task is None for task in self._busy.values()):
                    self._changed.notify_all()
                    return
                live = [c for w, c in enumerate(self._conns) if not c.closed]
            ready = wait(live, timeout=0.2)
            for conn in ready:
                worker = self._conns.index(conn)  # type: ignore[arg-type]
                try:
                    message = conn.recv()  # type: ignore[union-attr, call-arg]
                except (EOFError, OSError):
                    self._lost(worker)
                    continue
                self._received(worker, message)  # type: ignore[arg-type]
            if self.progress is not None:
                self.progress.show()

    def _received(self, worker: int, message: tuple) -> None:
        kind, index = message[0], message[1]
        task = self._tasks[index]
        if kind == "progress":
            task.reached = message[2]
            return
        with self._changed:
            task.outcome, task.value, task.wall = kind, message[2], message[3]
            self._busy[worker] = None
            self._changed.notify_all()
        if kind == "done" and self.progress is not None:
            self.progress.ended(task)

    def _lost(self, worker: int) -> None:
        """A worker ended without being told (killed, out of memory): its task fails."""
        with self._changed:
            self._conns[worker].close()
            index = self._busy[worker]
            if index is not None:
                code = self._procs[worker].exitcode
                self._tasks[index].outcome = "error"
                self._tasks[index].value = RuntimeError(
                    f"the worker process {self._procs[worker].pid} running {self._tasks[index].label!r} ended "
                    f"(exit status {code})"
                )
            self._busy[worker] = None
            if all(c.closed for c in self._conns):  # nobody left to run the rest
                for t in self._tasks[self._next :]:
                    t.outcome, t.value = "error", RuntimeError("every worker process of the pool has ended")
                self._next = len(self._tasks)
            self._changed.notify_all()

    # ---------------------------------------------------------- the caller
    def _result(self, index: int) -> Any:
        task = self._tasks[index]
        with self._changed:
            while task.outcome in ("waiting", "running"):
                self._changed.wait(0.2)  # a signal's interrupt is raised here, the lock given back
        return self._take(task)

    def close(self) -> None:
        self._end(signum=None)
        super().close()

    def stop(self) -> None:
        self._end(signum=interrupts.stopping_signal() or signal.SIGTERM)
        super().stop()

    def _end(self, signum: int | None) -> None:
        """Stop handing over tasks; with ``signum``, send it to every worker
        (each stops its run as its task does on a signal); wait for the runs
        underway, then end and join every worker."""
        with self._changed:
            self._stopping = True
            for t in self._tasks[self._next :]:
                t.outcome = "skipped"
            self._next = len(self._tasks)
            self._changed.notify_all()
        if signum is not None:
            for proc in self._procs:
                if proc.is_alive():
                    os.kill(proc.pid, signum)
        deadline = time.monotonic() + JOIN_SECONDS
        self._thread.join(max(0.0, deadline - time.monotonic()))
        for conn in self._conns:
            if not conn.closed:
                try:
                    conn.send(None)
                except OSError:  # the worker has ended
                    pass
        for proc in self._procs:
            proc.join(max(0.0, deadline - time.monotonic()))
            if proc.is_alive():
                os.kill(proc.pid, signal.SIGKILL)
                proc.join()
        for conn in self._conns:
            conn.close()


def _worker(conn: Connection) -> None:
    """A worker process: run each task it is handed until told to end (None)."""
    with interrupts.worker_signals():
        while True:
            try:
                message = conn.recv()
            except (EOFError, OSError):
                return
            if message is None:
                return
            index, fn, args = message
            if interrupts.stopping_signal() is not None:
                conn.send(("skipped", index, None, 0.0))
                continue
            last = [0.0]

            def report(t: float, index=index, last=last) -> None:
                now = time.perf_counter()
                if now - last[0] >= PROGRESS_EVERY:
                    last[0] = now
                    with interrupts.deferred():  # no signal inside a message
                        conn.send(("progress", index, t))

            started = time.perf_counter()
            try:
                with interrupts.task():
                    value = fn(*args, progress=report)
                reply: tuple = ("done", index, value)
            except KeyboardInterrupt:
                reply = ("interrupted", index, None)
            except BaseException as exc:  # the caller raises it, as if the task ran there
                reply = ("error", index, _sendable(exc))
            try:
                conn.send((*reply, time.perf_counter() - started))
            except Exception as exc:  # a value that does not pickle
                conn.send(("error", index, RuntimeError(f"{fn.__name__}: its result cannot be sent: {exc}"), 0.0))


def _sendable(exc: BaseException) -> BaseException:
    """``exc``, or if it does not pickle (an error whose constructor takes
    other arguments than its message, as MemoryBudgetError's) its nearest
    class that does, with its message: a user's error stays a user's error
    (the command's one line, exit 2) on the caller's side."""
    import pickle

    for kind in type(exc).__mro__:
        if not (isinstance(kind, type) and issubclass(kind, BaseException)):
            continue
        try:
            candidate = exc if kind is type(exc) else kind(str(exc))
            pickle.loads(pickle.dumps(candidate))
        except Exception:
            continue
        return candidate
    return RuntimeError(f"{type(exc).__name__}: {exc}")


def make_pool(workers: int, progress: Progress | None = None) -> Pool:
    """:class:`ProcessPool` of ``workers`` processes, or with one :class:`Pool` (this process)."""
    return ProcessPool(workers, progress) if workers > 1 else Pool(progress)


# ----------------------------------------------------------------- progress
def clock(seconds: float) -> str:
    """Seconds as m:ss (h:mm:ss from an hour)."""
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


@dataclass
class Progress:
    """One line over every task of a reproduction: runs and simulated
    seconds done of the total, the time so far, the time left (each plant's
    cost per simulated second from its runs that ended, :data:`PRIOR_COST`
    before) and the figures written so far. On a terminal the line is
    redrawn in place (at most every ``every`` s); elsewhere (a log) it is
    printed every ``log_every`` s and whenever figures are written.

    Attributes:
        out: The reproduction's folder (where the figures are).
        workers: Runs computed at a time.
        stream: Where the line goes (stderr).
        tty: Redraw in place (None: whether ``stream`` is a terminal).
    """

    out: Path
    workers: int = 1
    stream: TextIO = field(default_factory=lambda: sys.stderr)
    tty: bool | None = None
    every: float = 0.5
    log_every: float = 30.0
    tasks: list = field(default_factory=list)
    started: float = field(default_factory=time.perf_counter)
    shown: float = 0.0
    drawn: int = 0
    written: list = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def __post_init__(self):
        if self.tty is None:
            self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.shown = self.started

    def add(self, task: _Task) -> None:
        self.tasks.append(task)

    def ended(self, task: _Task) -> None:
        self.show()

    def figures(self, paths) -> None:
        """Figures written (paths, None skipped): said at once."""
        new = [Path(p) for p in paths if p is not None and Path(p) not in self.written]
        if not new:
            return
        self.written += new
        self.show(force=True, note=not self.tty)

    def counts(self) -> str:
        """Runs and simulated seconds done of the total."""
        done = [t for t in self.tasks if t.outcome == "done"]
        simulated = sum(t.seconds if t.outcome == "done" else min(t.reached, t.seconds) for t in self.tasks)
        total = sum(t.seconds for t in self.tasks)
        return f"{len(done)}/{len(self.tasks)} runs, {simulated:,.0f}/{total:,.0f} s simulated"

    def line(self) -> str:
        """The line as it stands now."""
        text = f"mobman: reproduce: {self.counts()}, {clock(time.perf_counter() - self.started)} so far"
        left = self.left()
        if left is not None:
            text += f", about {clock(left)} left"
        if self.written:
            text += f"; {len(self.written)} figures in {self.out.resolve()} (latest {self.written[-1].name})"
        return text

    def left(self) -> float | None:
        """Estimated wall seconds left: the work not done at each plant's
        cost per simulated second, over the workers (None when done)."""
        cost: dict[str, float] = {}
        seconds: dict[str, float] = {}
        for t in self.tasks:
            if t.outcome == "done" and t.seconds > 0:
                cost[t.kind] = cost.get(t.kind, 0.0) + t.wall
                seconds[t.kind] = seconds.get(t.kind, 0.0) + t.seconds
        rate = {kind: cost[kind] / seconds[kind] for kind in cost}
        todo = [t for t in self.tasks if t.outcome in ("waiting", "running")]
        if not todo:
            return None
        work = sum(max(t.seconds - t.reached, 0.0) * rate.get(t.kind, PRIOR_COST[t.kind]) for t in todo)
        return work / min(self.workers, len(todo))

    def show(self, force: bool = False, note: bool = False) -> None:
        """Draw the line if it is due (``force``: now; ``note``: as a line of its own)."""
        with self.lock:
            now = time.perf_counter()
            due = self.every if self.tty else self.log_every
            if not (force or note or now - self.shown >= due):
                return
            self.shown = now
            self._write(self.line(), keep=note or not self.tty)

    def _write(self, text: str, keep: bool) -> None:
        if self.tty:
            pad = max(0, self.drawn - len(text))
            self.stream.write("\r" + text + " " * pad + ("\n" if keep else ""))
            self.drawn = 0 if keep else len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def finish(self, stopped: bool = False) -> None:
        """The last line: what was done, in how long."""
        with self.lock:
            workers = f"{self.workers} worker process{'es' if self.workers > 1 else ''}"
            if self.workers == 1:
                workers = "this process"
            self._write(
                f"mobman: reproduce{' stopped' if stopped else ''}: {self.counts()} in "
                f"{clock(time.perf_counter() - self.started)} on {workers}",
                keep=True,
            )
