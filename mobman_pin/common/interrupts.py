"""SIGINT and SIGTERM for the command line: stop once, keep what was computed.

:func:`handle_signals` (used by ``mobman``) makes SIGTERM behave like Ctrl-C:
the first SIGINT or SIGTERM raises an interrupt in the main thread
(:class:`Terminated` for SIGTERM, a subclass of KeyboardInterrupt, so every
path that keeps a partial result on Ctrl-C keeps it on SIGTERM too). While a
result is being written (:func:`deferred`), the signal waits until the file
is on disk. Any further signal is not raised: the process is already
stopping and saving, and says so. The exit status is 128 + the signal
number (130, 143).

A worker process of a pool (:mod:`mobman_pin.studies.pool`) holds
:func:`worker_signals` for its life: a signal between two tasks only marks
it stopping (:func:`stopping_signal`), one inside :func:`task` stops the
task as above, and the worker says nothing (the command's process does).
"""

from __future__ import annotations

import signal
import sys
import threading
from contextlib import contextmanager

HANDLED = (signal.SIGINT, signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """SIGTERM received (``timeout``, a batch scheduler, a container stop)."""


class _State:
    stopping: int | None = None  # the first signal received
    received: int = 0  # signals received so far (raise_if_stopping's clock)
    first_at: int = 0  # the clock's reading at the first signal, the only one the handler raises
    pending: int | None = None  # received while deferring, raised after
    deferring: int = 0
    handling: bool = False  # inside handle_signals
    quiet: bool = False  # a pool's worker: no line of its own
    idle: bool = False  # a pool's worker between tasks: a signal only marks it stopping


_state = _State()


def _interrupt(signum: int) -> KeyboardInterrupt:
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _handler(signum, frame):
    name = signal.Signals(signum).name
    _state.received += 1
    if _state.stopping is not None:
        if _state.quiet:
            return
        print(
            f"mobman: {name} received; already stopping, saving what was computed (SIGKILL abandons it)",
            file=sys.stderr,
            flush=True,
        )
        return
    _state.stopping, _state.first_at = signum, _state.received
    if _state.idle:
        return
    if _state.deferring:
        _state.pending = signum
        if _state.quiet:
            return
        print(
            f"mobman: {name} received while writing a result; stopping once it is on disk", file=sys.stderr, flush=True
        )
        return
    raise _interrupt(signum)


@contextmanager
def handle_signals():
    """Install the handlers for the duration of a command (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handler) for s in HANDLED}
    _state.stopping = _state.pending = None
    _state.first_at = 0
    _state.handling = True
    try:
        yield
    finally:
        _state.handling = False
        for s, handler in previous.items():
            signal.signal(s, handler)


@contextmanager
def worker_signals():
    """A pool worker's handlers, for its whole life (main thread only): a
    first signal between tasks marks it stopping, one inside :func:`task`
    is raised there (deferred likewise), none prints a line."""
    previous = {s: signal.signal(s, _handler) for s in HANDLED}
    _state.stopping = _state.pending = None
    _state.first_at = 0
    _state.handling = _state.quiet = _state.idle = True
    try:
        yield
    finally:
        _state.handling = _state.quiet = _state.idle = False
        for s, handler in previous.items():
            signal.signal(s, handler)


@contextmanager
def task():
    """A worker's task: the first signal inside it is raised (:func:`worker_signals`)."""
    _state.idle = False
    try:
        yield
    finally:
        _state.idle = True


def stopping_signal() -> int | None:
    """The first signal the handlers received (None: none yet)."""
    return _state.stopping


def interrupt_of(signum: int) -> KeyboardInterrupt:
    """The interrupt a signal raises: :class:`Terminated` for SIGTERM, KeyboardInterrupt otherwise."""
    return _interrupt(signum)


@contextmanager
def deferred():
    """A block that a signal does not cut short: it is raised after the block."""
    _state.deferring += 1
    try:
        yield
    finally:
        _state.deferring -= 1
    if _state.deferring == 0 and _state.pending is not None:
        signum, _state.pending = _state.pending, None
        raise _interrupt(signum)


def signals_received() -> int:
    """How many signals the handlers received so far: what
    :func:`raise_if_stopping` counts from."""
    return _state.received


def raise_if_stopping(since: int) -> None:
    """Raise the interrupt of the first signal, received after ``since``
    (:func:`signals_received` before the call that may swallow it) but
    swallowed by code outside the package (yourdfpy's XML parsing catches
    the KeyboardInterrupt a signal raises inside it); nothing while a block
    is :func:`deferred`, when the first signal came before (it stopped its
    own work: a partial run that is being saved reads its URDF again without
    being stopped twice, even when a further signal, which the handler never
    raises, lands during that read: a pool's stop sends its workers one),
    or once :func:`handle_signals` has returned (the signal stopped its
    command then)."""
    if (
        _state.handling
        and _state.first_at > since
        and _state.stopping is not None
        and not _state.deferring
        and _state.pending is None
    ):
        raise _interrupt(_state.stopping)


def _signal_of(interrupt: BaseException | None) -> int:
    if _state.stopping is not None:
        return _state.stopping
    return signal.SIGTERM if isinstance(interrupt, Terminated) else signal.SIGINT


def exit_status(interrupt: BaseException | None = None) -> int:
    """128 + the number of the signal that stopped the command (130 for
    Ctrl-C, 143 for SIGTERM); without a received signal, that of ``interrupt``."""
    return 128 + int(_signal_of(interrupt))


def signal_name(interrupt: BaseException | None = None) -> str:
    """ "SIGTERM" or "SIGINT": the signal that stopped the command."""
    return signal.Signals(_signal_of(interrupt)).name
