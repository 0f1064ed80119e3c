"""What kind of file a path is, checked before the package reads or writes it.

A file from someone else may be anything a path can name: a FIFO (opening it
to read waits for a writer, forever, and a read waits for data), a device, a
socket, a folder. Every file the package reads (URDFs, meshes, scenario and
sweep files, result files, sweep folders' parts and descriptions) is opened
through :func:`open_regular`, which never blocks: the path is checked with
``os.stat`` first (a device is never opened), opened with ``O_NONBLOCK`` and
checked again on the open descriptor (a file swapped in between is caught).
Anything that is not a regular file is refused in one line that says what it
is: ``row part DIR/rows/part-0.parquet is a FIFO, not a regular file``.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path
from typing import BinaryIO

from ..exceptions import FileKindError

#: What a file of each type is called in messages (``stat.S_IFMT`` of its mode).
_KINDS = {
    stat.S_IFREG: "a regular file",
    stat.S_IFDIR: "a folder",
    stat.S_IFIFO: "a FIFO",
    stat.S_IFSOCK: "a socket",
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
    stat.S_IFLNK: "a symbolic link",
}

#: How a file is opened to read: never waiting (a FIFO), never becoming the
#: process's terminal (a tty), never inherited by a child process.
_READ_FLAGS = os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC


def kind_of(mode: int) -> str:
    """What a file of ``mode`` (``st_mode``) is: "a regular file", "a
    folder", "a FIFO", "a socket", "a character device", "a block device"."""
    return _KINDS.get(stat.S_IFMT(mode), "not a file of a known kind")


def file_kind(path: str | Path) -> str | None:
    """What ``path`` is (:func:`kind_of`), symlinks followed; None when
    nothing is there (a link to nothing included); "a symlink loop" for a
    link that never ends (ELOOP: something is there, that no reader can open)."""
    try:
        return kind_of(os.stat(path).st_mode)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "a symlink loop"
        raise


def regular_file(path: str | Path, what: str) -> Path:
    """``path``, if it is a regular file (symlinks followed).

    Args:
        path: The file.
        what: What it is, for the message ("URDF", "row part").

    Raises:
        FileKindError: Nothing is there, or something that is not a
            regular file (naming what it is).
    """
    kind = file_kind(path)
    if kind != _KINDS[stat.S_IFREG]:
        raise FileKindError(path, what, kind)
    return Path(path)


def folder(path: str | Path, what: str) -> Path:
    """``path``, if nothing is there yet or a folder is (symlinks followed).

    Raises:
        FileKindError: Something that is not a folder is there (a file, a
            FIFO, ...), naming what it is.
    """
    kind = file_kind(path)
    if kind is not None and kind != _KINDS[stat.S_IFDIR]:
        raise FileKindError(path, what, kind, "a folder")
    return Path(path)


def open_regular(path: str | Path, what: str) -> BinaryIO:
    """Open a regular file to read (binary), never waiting: checked with
    :func:`regular_file`, opened with ``O_NONBLOCK`` and checked again on
    the descriptor before anything is read.

    Raises:
        FileKindError: Not a regular file, or nothing there.
        OSError: It cannot be opened otherwise (permissions, ...): the
            callers' own messages name those.
    """
    regular_file(path, what)
    try:
        descriptor = os.open(path, _READ_FLAGS)
    except FileNotFoundError:
        raise FileKindError(path, what, None) from None
    try:
        kind = kind_of(os.fstat(descriptor).st_mode)
        if kind != _KINDS[stat.S_IFREG]:  # swapped in since the check above
            raise FileKindError(path, what, kind)
        os.set_blocking(descriptor, True)
        return os.fdopen(descriptor, "rb")
    except BaseException:
        os.close(descriptor)
        raise


def read_regular(path: str | Path, what: str, limit: int | None = None) -> bytes:
    """The bytes of a regular file (:func:`open_regular`); at most ``limit``
    of them when given.

    Raises:
        FileKindError: Not a regular file, or nothing there.
        OSError: It cannot be read otherwise.
    """
    with open_regular(path, what) as handle:
        return handle.read() if limit is None else handle.read(limit)


def check_target(path: str | Path, what: str) -> Path:
    """``path``, a file about to be written (replaced), if nothing is there
    or a regular file is: a FIFO, device, socket or folder in its place is
    someone's, and is neither written into nor replaced.

    Raises:
        FileKindError: Something else is there, naming what it is.
    """
    kind = file_kind(path)
    if kind is not None and kind != _KINDS[stat.S_IFREG]:
        raise FileKindError(path, what, kind)
    return Path(path)
