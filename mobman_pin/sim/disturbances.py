"""Disturbance torques of section 5, applied on every wheel and joint.

A disturbance is called as ``disturbance(t)`` and returns torques in [N m]:
a float (the same on every actuated joint) or a (k,) vector. The simulator
turns it once into a function returning (k,) arrays (:func:`joint_torques`),
so past that point every disturbance is a (k,) array. The paper's figures
are lost, so amplitudes, frequencies and instants are parameters whose
defaults (:mod:`mobman_pin.model.paper`) are the package's documented choices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from ..common.validation import check_positive, choice, number, numbers
from ..exceptions import ParameterError
from ..model import paper


class Disturbance(Protocol):
    """Torques d(t) on the actuated joints: a float (every joint) or (k,) [N m]."""

    def __call__(self, t: float) -> float | np.ndarray: ...


def joint_torques(disturbance: Disturbance | None, k: int) -> Callable[[float], np.ndarray] | None:
    """``disturbance`` as a function of t returning (k,) arrays, or None for none.

    Raises:
        ParameterError: d(0) is neither a number nor k finite numbers.
    """
    if disturbance is None or isinstance(disturbance, NoDisturbance):
        return None
    sample = np.asarray(disturbance(0.0), dtype=float)
    if sample.shape not in ((), (k,)) or not np.all(np.isfinite(sample)):
        raise ParameterError("disturbance(0)", sample.tolist(), f"must be a finite number or {k} numbers [N m]")
    if sample.shape == (k,):
        return lambda t: np.asarray(disturbance(t), dtype=float)
    ones = np.ones(k)
    return lambda t: disturbance(t) * ones


@dataclass(frozen=True)
class NoDisturbance:
    """d(t) = 0."""

    def __call__(self, t: float) -> float:
        return 0.0

    def core_parts(self) -> list[dict]:
        """This disturbance for the compiled core (:mod:`mobman_pin.compiled.bridge`): no part."""
        return []


@dataclass(frozen=True)
class Vibratory:
    """Vibratory excitation: a sum of sinusoids sum_i a_i sin(2 pi f_i t + p_i).

    Attributes:
        amplitudes: a_i in [N m], the same on every wheel and joint.
        frequencies: f_i in [Hz].
        phases: p_i in [rad] (default zeros).
    """

    amplitudes: tuple[float, ...] = paper.VIBRATION_AMPLITUDES
    frequencies: tuple[float, ...] = paper.VIBRATION_FREQUENCIES
    phases: tuple[float, ...] | None = None

    def __post_init__(self):
        amplitudes = numbers("disturbance.amplitudes", self.amplitudes, allow_scalar=True)
        frequencies = numbers("disturbance.frequencies", self.frequencies, positive=True, allow_scalar=True)
        phases = (
            (0.0,) * len(amplitudes)
            if self.phases is None
            else numbers("disturbance.phases", self.phases, allow_scalar=True)
        )
        if not len(amplitudes) == len(frequencies) == len(phases):
            raise ParameterError(
                "disturbance.frequencies",
                frequencies,
                f"needs one frequency (and phase) per amplitude ({len(amplitudes)})",
            )
        object.__setattr__(self, "amplitudes", amplitudes)
        object.__setattr__(self, "frequencies", frequencies)
        object.__setattr__(self, "phases", phases)

    def __call__(self, t: float) -> float:
        assert self.phases is not None  # __post_init__ sets them
        return sum(
            a * math.sin(2.0 * math.pi * f * t + p) for a, f, p in zip(self.amplitudes, self.frequencies, self.phases)
        )

    def core_parts(self) -> list[dict]:
        """This disturbance for the compiled core (:mod:`mobman_pin.compiled.bridge`)."""
        assert self.phases is not None  # __post_init__ sets them
        return [
            {
                "kind": "sines",
                "amplitudes": list(self.amplitudes),
                "frequencies": list(self.frequencies),
                "phases": list(self.phases),
            }
        ]


@dataclass(frozen=True)
class Impact:
    """Impact forces: short pulses of torque, a collision or a bump.

    Each pulse is a half-sine of the given peak and duration (``shape =
    "half_sine"``) or a rectangle (``"rectangle"``), starting at each instant.

    Attributes:
        instants: Start of each pulse [s].
        amplitude: Peak torque [N m] on every wheel and joint.
        duration: Length of each pulse [s].
        shape: "half_sine" or "rectangle".
    """

    instants: tuple[float, ...] = paper.IMPACT_INSTANTS
    amplitude: float = paper.IMPACT_AMPLITUDE
    duration: float = paper.IMPACT_DURATION
    shape: str = paper.IMPACT_SHAPE

    def __post_init__(self):
        object.__setattr__(self, "instants", numbers("disturbance.instants", self.instants, allow_scalar=True))
        object.__setattr__(self, "amplitude", number("disturbance.amplitude", self.amplitude))
        object.__setattr__(
            self,
            "duration",
            check_positive("disturbance.duration", self.duration, "must be a positive number of seconds"),
        )
        choice("disturbance.shape", self.shape, IMPACT_SHAPES)

    def __call__(self, t: float) -> float:
        for start in self.instants:
            s = (t - start) / self.duration
            if 0.0 <= s < 1.0:
                return self.amplitude * (math.sin(math.pi * s) if self.shape == "half_sine" else 1.0)
        return 0.0

    def core_parts(self) -> list[dict]:
        """This disturbance for the compiled core (:mod:`mobman_pin.compiled.bridge`)."""
        return [
            {
                "kind": "pulses",
                "instants": list(self.instants),
                "amplitude": self.amplitude,
                "duration": self.duration,
                "half_sine": self.shape == "half_sine",
            }
        ]


IMPACT_SHAPES = ("half_sine", "rectangle")


@dataclass(frozen=True)
class Combined:
    """The sum of several disturbances (in a scenario file: ``kind =
    "combined"`` with one sub-table per part, named by its kind).

    Attributes:
        parts: The disturbances to add.
    """

    parts: tuple = ()

    def __post_init__(self):
        if not isinstance(self.parts, tuple) or not self.parts or not all(callable(p) for p in self.parts):
            raise ParameterError("disturbance.parts", self.parts, "expected one or more disturbances")

    def __call__(self, t: float):
        return sum(part(t) for part in self.parts)

    def core_parts(self) -> list[dict] | None:
        """The parts for the compiled core (:mod:`mobman_pin.compiled.bridge`), or None
        if one of them is not a kind the core implements."""
        parts: list[list[dict] | None] = [getattr(part, "core_parts", lambda: None)() for part in self.parts]
        return None if any(p is None for p in parts) else [d for p in parts if p is not None for d in p]


#: Disturbance kinds by the name a scenario file uses.
DISTURBANCES = {"none": NoDisturbance, "vibratory": Vibratory, "impact": Impact, "combined": Combined}
