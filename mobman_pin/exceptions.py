"""The package's exceptions: one root, one subclass per kind of mistake.

Every exception carries the offending data as attributes, and its message says
what was wrong and with which value, so that a user never has to read a
traceback from inside Pinocchio or numpy to find out.
"""

from __future__ import annotations

from difflib import get_close_matches
from typing import Sequence


class MobmanError(Exception):
    """Root of every exception raised by mobman_pin for a user mistake or a
    physical impossibility (as opposed to a bug)."""


class URDFError(MobmanError):
    """A URDF file cannot be read: missing, malformed, unsafe or unphysical."""

    def __init__(self, path: object, reason: str):
        self.path = path
        self.reason = reason
        super().__init__(f"URDF {path}: {reason}")


class UnknownNameError(MobmanError):
    """A joint or frame name that the model does not have."""

    #: Most names a message lists (the rest are counted).
    LISTED = 12

    def __init__(self, kind: str, name: str, available: Sequence[str]):
        self.kind = kind
        self.name = name
        self.available = list(available)
        close = _nearest_name(name, self.available)
        hint = f" Did you mean {close!r}?" if close else ""
        listed = ", ".join(self.available[: self.LISTED])
        more = f" and {len(self.available) - self.LISTED} more" if len(self.available) > self.LISTED else ""
        super().__init__(f"unknown {kind} {name!r}.{hint} The model has: {listed or 'none'}{more}")


def _nearest_name(name: str, available: Sequence[str]) -> str | None:
    """The name most like ``name``: one made of the same words in another
    order first (``wheel_right_joint`` for ``right_wheel_joint``), else the
    closest spelling."""
    words = sorted(name.lower().replace("-", "_").split("_"))
    for candidate in available:
        if sorted(candidate.lower().replace("-", "_").split("_")) == words:
            return candidate
    close = get_close_matches(name, list(available), n=1)
    return close[0] if close else None


class WheelGeometryError(MobmanError):
    """The two wheel joints do not form a differential drive (not on one
    axle, not horizontal, no radius to read, ...)."""


class ConfigurationError(MobmanError):
    """A configuration, velocity or input vector that is malformed: wrong
    length, not finite, or physically meaningless."""


class SingularConfigurationError(MobmanError):
    """The decoupling matrix Phi is (numerically) singular at this state."""

    def __init__(self, which: str, condition_number: float, where: str = ""):
        self.which = which
        self.condition_number = condition_number
        at = f" at {where}" if where else ""
        super().__init__(f"decoupling matrix {which} is singular{at}: condition number {condition_number:.3g}")


class ParameterError(MobmanError):
    """A parameter (gain, period, duration, disturbance, ...) out of range."""

    def __init__(self, name: str, value: object, allowed: str):
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"{name} = {value!r}: {allowed}")


class SimulationError(MobmanError):
    """A simulation diverged; the partial result is attached."""

    def __init__(self, message: str, time: float, quantity: str, result=None):
        self.time = time
        self.quantity = quantity
        self.result = result
        super().__init__(message)


class ScenarioError(MobmanError):
    """A scenario file or dictionary that does not validate."""


class FileKindError(MobmanError):
    """A path the package reads or writes that is not the kind of file it
    must be: a FIFO, a socket, a device or a folder where a regular file
    belongs, something else where a folder belongs, or nothing at all.

    Attributes:
        path: The path, as given.
        what: What it should be, for the message ("URDF", "row part").
        kind: What it is ("a FIFO", "a folder", ...), or None when nothing is there.
        reason: The message's end: "is a FIFO, not a regular file", "does not exist".
    """

    def __init__(self, path: object, what: str, kind: str | None, expected: str = "a regular file"):
        self.path = path
        self.what = what
        self.kind = kind
        self.reason = "does not exist" if kind is None else f"is {kind}, not {expected}"
        super().__init__(f"{what} {path} {self.reason}")


class FolderInUseError(MobmanError):
    """An output folder another live process is writing into (it holds the
    folder's lock).

    Attributes:
        folder: The folder.
        lock: Its lock file.
        holder: What the lock file says of its holder ("pid 4242 (a sweep)"),
            or "another process" when it says nothing yet.
    """

    def __init__(self, folder: object, lock: object, holder: str):
        self.folder = folder
        self.lock = lock
        self.holder = holder
        super().__init__(
            f"{folder} is in use by another process: {holder} holds {lock}; wait for it to end or give another folder"
        )
