"""The package's exceptions: one root, one subclass per kind of mistake.

Every exception carries the offending data as attributes, and its message says
what was wrong and with which value, so that a user never has to read a
traceback from inside Pinocchio or numpy to find out.
"""

from __future__ import annotations

from difflib import get_close_matches
from typing import Iterable, Sequence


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

    def __init__(self, kind: str, name: str, available: Sequence[str]):
        self.kind = kind
        self.name = name
        self.available = list(available)
        close = get_close_matches(name, self.available, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        super().__init__(
            f"unknown {kind} {name!r}.{hint} The model has: {', '.join(self.available)}"
        )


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
        super().__init__(
            f"decoupling matrix {which} is singular{at}: condition number "
            f"{condition_number:.3g}"
        )


class ParameterError(MobmanError):
    """A parameter (gain, period, duration, disturbance, ...) out of range."""

    def __init__(self, name: str, value: object, allowed: str):
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"{name} = {value!r} is invalid: {allowed}")


class SimulationError(MobmanError):
    """A simulation diverged; the partial result is attached."""

    def __init__(self, message: str, time: float, quantity: str, result=None):
        self.time = time
        self.quantity = quantity
        self.result = result
        super().__init__(message)


class ScenarioError(MobmanError):
    """A scenario file or dictionary that does not validate."""


def check_positive(name: str, value: object, allowed: str = "must be a positive number") -> None:
    """Raise ParameterError(name, value, allowed) unless value is a finite number > 0."""
    import math

    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ParameterError(name, value, allowed)


def check_finite_vector(name: str, value: Iterable[float], size: int | None = None):
    """Return ``value`` as a float numpy vector, or raise ConfigurationError.

    Args:
        name: What the vector is, used in the message.
        value: Anything numpy turns into a 1-D array.
        size: The required length, or None for any.
    """
    import math

    import numpy as np

    if isinstance(value, np.ndarray) and value.dtype == np.float64 and value.ndim == 1:
        array = value
    else:
        try:
            array = np.asarray(value, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise ConfigurationError(f"{name} must be a vector of numbers, got {value!r}") from exc
    if size is not None and array.size != size:
        raise ConfigurationError(f"{name} must have {size} entries, got {array.size}: {array}")
    # one sum on the common path; the element-wise test only when it is not finite
    if not math.isfinite(float(array.sum())) and not np.all(np.isfinite(array)):
        raise ConfigurationError(f"{name} must be finite, got {array}")
    return array
