"""Disturbance torques of section 5, applied on every wheel and joint.

A disturbance is called as ``disturbance(t)`` and returns torques in [N m]:
a scalar (the same on every actuated joint) or a (k,) vector. The paper's
figures are lost, so amplitudes, frequencies and instants are parameters
with the defaults documented here and in the README.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .exceptions import ParameterError, check_positive


def _tuple(name: str, values, positive: bool = False) -> tuple[float, ...]:
    if isinstance(values, (int, float)):
        values = (values,)
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ParameterError(name, values, "must be a number or a list of numbers") from None
    if not out or not all(math.isfinite(v) for v in out):
        raise ParameterError(name, values, "must be finite numbers")
    if positive and not all(v > 0 for v in out):
        raise ParameterError(name, values, "must be positive")
    return out


@dataclass(frozen=True)
class NoDisturbance:
    """d(t) = 0."""

    def __call__(self, t: float) -> float:
        return 0.0


@dataclass(frozen=True)
class Vibratory:
    """Vibratory excitation: a sum of sinusoids sum_i a_i sin(2 pi f_i t + p_i).

    Attributes:
        amplitudes: a_i in [N m], the same on every wheel and joint.
        frequencies: f_i in [Hz].
        phases: p_i in [rad] (default zeros).
    """

    amplitudes: tuple[float, ...] = (0.5, 0.25)
    frequencies: tuple[float, ...] = (1.0, 2.5)
    phases: tuple[float, ...] | None = None

    def __post_init__(self):
        amplitudes = _tuple("disturbance.amplitudes", self.amplitudes)
        frequencies = _tuple("disturbance.frequencies", self.frequencies, positive=True)
        phases = (0.0,) * len(amplitudes) if self.phases is None else _tuple("disturbance.phases", self.phases)
        if not len(amplitudes) == len(frequencies) == len(phases):
            raise ParameterError(
                "disturbance.frequencies", frequencies,
                f"needs one frequency (and phase) per amplitude ({len(amplitudes)})",
            )
        object.__setattr__(self, "amplitudes", amplitudes)
        object.__setattr__(self, "frequencies", frequencies)
        object.__setattr__(self, "phases", phases)

    def __call__(self, t: float) -> float:
        return sum(
            a * math.sin(2.0 * math.pi * f * t + p)
            for a, f, p in zip(self.amplitudes, self.frequencies, self.phases)
        )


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

    instants: tuple[float, ...] = (12.0, 18.0, 24.0)
    amplitude: float = 5.0
    duration: float = 0.3
    shape: str = "rectangle"

    def __post_init__(self):
        object.__setattr__(self, "instants", _tuple("disturbance.instants", self.instants))
        if not (math.isfinite(self.amplitude)):
            raise ParameterError("disturbance.amplitude", self.amplitude, "must be finite")
        check_positive("disturbance.duration", self.duration, "must be a positive number of seconds")
        if self.shape not in ("half_sine", "rectangle"):
            raise ParameterError("disturbance.shape", self.shape, "must be 'half_sine' or 'rectangle'")

    def __call__(self, t: float) -> float:
        for start in self.instants:
            s = (t - start) / self.duration
            if 0.0 <= s < 1.0:
                return self.amplitude * (math.sin(math.pi * s) if self.shape == "half_sine" else 1.0)
        return 0.0


@dataclass(frozen=True)
class Combined:
    """The sum of several disturbances."""

    parts: tuple

    def __call__(self, t: float):
        return sum(part(t) for part in self.parts)


#: Disturbance kinds by the name a scenario file uses.
DISTURBANCES = {"none": NoDisturbance, "vibratory": Vibratory, "impact": Impact}

