"""One writer per output folder.

A command that writes into a folder (``mobman simulate --out DIR``,
``compare``, ``reproduce``, ``sweep``, ``sweep-report``, and
:func:`mobman_pin.scenario.experiment.save_run` in Python) holds the
folder's lock while it writes: ``fcntl.flock`` on :data:`LOCK_FILE` in it,
with the holder's pid and what it does written inside. A second process
that wants the folder is refused at once, naming the holder's pid; a lock
dies with its process (the kernel releases it), and the holder removes the
file when it is done.

Removing a lock file is safe against a process that opened it just before:
that process takes the lock on the removed file, sees that the path no
longer names the file it holds, and opens the new one.
"""

from __future__ import annotations

import errno
import fcntl
import os
import stat
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, TextIO

from ..exceptions import FileKindError, FolderInUseError, MobmanError
from .files import folder as check_folder
from .files import kind_of

#: The lock file of an output folder.
LOCK_FILE: str = "mobman.lock"

#: Longest holder text a refusal quotes from a lock file [characters].
_HOLDER_CHARS = 120

#: Folders this process holds, resolved: a lock is re-entrant in its process.
_HELD: set[Path] = set()


@contextmanager
def locked(folder: str | Path, activity: str) -> Iterator[None]:
    """Hold the lock of an output folder for the block; in one process the
    lock is re-entrant. The folder is made if needed; its lock file is
    removed when the block ends.

    Args:
        folder: The output folder.
        activity: What the holder does, written into the lock file and
            quoted to a process refused ("a sweep", "mobman simulate").

    Raises:
        FolderInUseError: Another process holds it (its pid named).
        FileKindError: The folder is not a folder, or its lock file is not a
            regular file (a FIFO, a folder, ...).
        MobmanError: The lock file is a symbolic link, or the folder cannot
            be made or its lock file opened.
    """
    folder = Path(folder)
    check_folder(folder, "output folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise MobmanError(f"cannot write to {folder}: {exc.strerror or exc}") from None
    key = folder.resolve()
    if key in _HELD:
        yield
        return
    path = folder / LOCK_FILE
    handle = _acquire(folder, path)
    try:
        handle.truncate(0)
        handle.write(f"pid {os.getpid()} ({activity})\n")
        handle.flush()
        _HELD.add(key)
        yield
    finally:
        _HELD.discard(key)
        try:
            if _names(path, handle):  # removed while held: no other process can hold this file
                os.unlink(path)
        except OSError:
            pass  # a lock file that stays behind is taken over by the next holder
        finally:
            handle.close()  # closing releases the lock


def _acquire(folder: Path, path: Path) -> TextIO:
    """The lock file, open and held (``LOCK_EX``), still named ``path``."""
    for _ in range(100):  # another holder may remove it between our open and our lock: open the new one
        handle = _open(path)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = " ".join(handle.read(4 * _HOLDER_CHARS).split())[:_HOLDER_CHARS] or "another process"
            handle.close()
            raise FolderInUseError(folder, path, holder) from None
        if _names(path, handle):
            return handle
        handle.close()
    raise MobmanError(f"cannot take the lock {path}: it is removed and made again faster than it can be held")


def _open(path: Path) -> TextIO:
    """Open (or create) the lock file, never through a link, never
    truncated before it is held, never anything but a regular file."""
    if path.is_symlink():
        raise MobmanError(
            f"{path} is a symbolic link (to {os.readlink(path)}): a folder's lock file must be its own, "
            "not a link elsewhere"
        )
    try:
        found = os.lstat(path)
    except FileNotFoundError:
        found = None
    if found is not None and not stat.S_ISREG(found.st_mode):  # a FIFO or a device is never opened
        raise FileKindError(path, "lock file", kind_of(found.st_mode))
    flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
    try:
        descriptor = os.open(path, flags, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise MobmanError(f"{path} is a symbolic link: a folder's lock file must be its own") from None
        raise MobmanError(f"cannot open the lock file {path}: {exc.strerror or exc}") from None
    mode = os.fstat(descriptor).st_mode
    if not stat.S_ISREG(mode):
        os.close(descriptor)
        raise FileKindError(path, "lock file", kind_of(mode))
    os.set_blocking(descriptor, True)
    return os.fdopen(descriptor, "r+", encoding="utf-8", errors="replace")


def _names(path: Path, handle: TextIO) -> bool:
    """Whether ``path`` still names the file ``handle`` has open."""
    try:
        now = os.stat(path, follow_symlinks=False)
    except FileNotFoundError:
        return False
    held = os.fstat(handle.fileno())
    return (now.st_ino, now.st_dev) == (held.st_ino, held.st_dev)
