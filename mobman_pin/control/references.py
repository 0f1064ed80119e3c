"""Desired trajectories for y1, the platform point, in the world plane.

A reference is called as ``reference(t)`` and returns the position, velocity
and acceleration (each (2,), [m], [m/s], [m/s^2]) with analytic derivatives.
The arm output y2 is asked to stay at zero, so that the arm settles into its
manipulability-optimal configuration while the platform carries it (section 5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..common.validation import check_positive, choice, number, numbers
from ..exceptions import ParameterError
from ..model import paper


class Reference(Protocol):
    """A desired trajectory of the platform point y1 in the world plane."""

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position [m], velocity [m/s], acceleration [m/s^2]), each (2,), at t [s]."""
        ...


def _point(name: str, value) -> tuple[float, float]:
    return numbers(name, value, 2)  # type: ignore[return-value]


@dataclass(frozen=True)
class Circle:
    """The paper's circle (eq. 25): centre + radius (cos(w t + phase), sin(w t + phase)).

    Attributes:
        center: Centre in the world [m]; the paper's (3, 3).
        radius: Radius [m]; the paper's 2.
        angular_rate: w in [rad/s]; the paper's 1.
        phase: Angle at t = 0 [rad].
    """

    center: tuple[float, float] = paper.CIRCLE_CENTER
    radius: float = paper.CIRCLE_RADIUS
    angular_rate: float = paper.CIRCLE_RATE
    phase: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "center", _point("reference.center", self.center))
        object.__setattr__(self, "radius", check_positive("reference.radius", self.radius))
        object.__setattr__(self, "angular_rate", check_positive("reference.angular_rate", self.angular_rate))
        object.__setattr__(self, "phase", number("reference.phase", self.phase))

    def __call__(self, t: float):
        w, a = self.angular_rate, self.angular_rate * t + self.phase
        c, s = math.cos(a), math.sin(a)
        r = self.radius
        return (
            np.array([self.center[0] + r * c, self.center[1] + r * s]),
            np.array([-r * w * s, r * w * c]),
            np.array([-r * w * w * c, -r * w * w * s]),
        )

    def core_settings(self) -> dict:
        """This reference for the compiled core (:mod:`mobman_pin.compiled.bridge`)."""
        return {
            "kind": "circle",
            "center": np.array(self.center),
            "radius": self.radius,
            "rate": self.angular_rate,
            "phase": self.phase,
        }


@dataclass(frozen=True)
class FigureEight:
    """A lemniscate of Gerono: centre + (a sin(w t), a sin(w t) cos(w t)).

    Attributes:
        center: Centre (and crossing point) in the world [m].
        size: Half-width a [m].
        angular_rate: w in [rad/s].
    """

    center: tuple[float, float] = paper.CIRCLE_CENTER
    size: float = 2.0
    angular_rate: float = 0.5

    def __post_init__(self):
        object.__setattr__(self, "center", _point("reference.center", self.center))
        object.__setattr__(self, "size", check_positive("reference.size", self.size))
        object.__setattr__(self, "angular_rate", check_positive("reference.angular_rate", self.angular_rate))

    def __call__(self, t: float):
        w, a = self.angular_rate, self.size
        s, c = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        return (
            np.array([self.center[0] + a * s, self.center[1] + 0.5 * a * s2]),
            np.array([a * w * c, a * w * c2]),
            np.array([-a * w * w * s, -2.0 * a * w * w * s2]),
        )

    def core_settings(self) -> dict:
        """This reference for the compiled core (:mod:`mobman_pin.compiled.bridge`)."""
        return {"kind": "figure_eight", "center": np.array(self.center), "size": self.size, "rate": self.angular_rate}


@dataclass(frozen=True)
class StraightLine:
    """start + velocity t.

    Attributes:
        start: Position at t = 0 in the world [m].
        velocity: Constant velocity in the world [m/s].
    """

    start: tuple[float, float] = (5.0, 3.0)
    velocity: tuple[float, float] = (0.0, 0.3)

    def __post_init__(self):
        object.__setattr__(self, "start", _point("reference.start", self.start))
        object.__setattr__(self, "velocity", _point("reference.velocity", self.velocity))

    def __call__(self, t: float):
        v = np.array(self.velocity)
        return np.array(self.start) + v * t, v, np.zeros(2)

    def core_settings(self) -> dict:
        """This reference for the compiled core (:mod:`mobman_pin.compiled.bridge`)."""
        return {"kind": "line", "start": np.array(self.start), "velocity": np.array(self.velocity)}


#: Reference kinds by the name a scenario file uses.
REFERENCES = {"circle": Circle, "figure_eight": FigureEight, "line": StraightLine}


# ------------------------------------------------- the arm output y2 (in B)
class ArmReference(Protocol):
    """A desired trajectory of the arm output y2 relative to o*, in B."""

    def __call__(self, t: float, rows: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(y2d, its velocity, its acceleration), each (rows,), at t [s]; the
        first rows are the position (2 or 3, [m]), any further ones the
        orientation error [rad], held at zero."""
        ...


@dataclass(frozen=True)
class HoldArm:
    """y2d = 0: the arm settles into th* while the platform carries it (section 5)."""

    def __call__(self, t: float, rows: int):
        zero = np.zeros(rows)
        return zero, zero, zero

    def core_settings(self) -> dict:
        """This arm reference for the compiled core (:mod:`mobman_pin.compiled.bridge`)."""
        return {"hold": True}


ARM_PLANES = {"yz": (1, 2), "xz": (0, 2), "xy": (0, 1)}


@dataclass(frozen=True)
class ArmCircle:
    """The end effector on a circle around o* in a plane of the base frame B.

    Attributes:
        radius: Circle radius [m].
        angular_rate: Angular rate [rad/s].
        plane: "yz", "xz" or "xy" (a two-joint planar arm can only use "xy").
        phase: Angle at t = 0 [rad].
    """

    radius: float = 0.05
    angular_rate: float = 1.0
    plane: str = "yz"
    phase: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "radius", check_positive("arm_reference.radius", self.radius))
        object.__setattr__(self, "angular_rate", number("arm_reference.angular_rate", self.angular_rate))
        object.__setattr__(self, "phase", number("arm_reference.phase", self.phase))
        choice("arm_reference.plane", self.plane, tuple(ARM_PLANES))

    def __call__(self, t: float, rows: int):
        first, second = ARM_PLANES[self.plane]
        if max(first, second) >= min(rows, 3):
            raise ParameterError(
                "arm_reference.plane", self.plane, f"needs the z row, which a {rows}-row arm output lacks; use 'xy'"
            )
        w, a, r = self.angular_rate, self.angular_rate * t + self.phase, self.radius
        c, s = math.cos(a), math.sin(a)
        p, v, acc = np.zeros(rows), np.zeros(rows), np.zeros(rows)
        p[first], p[second] = r * c, r * s
        v[first], v[second] = -r * w * s, r * w * c
        acc[first], acc[second] = -r * w * w * c, -r * w * w * s
        return p, v, acc

    def core_settings(self) -> dict:
        """This arm reference for the compiled core (:mod:`mobman_pin.compiled.bridge`)."""
        first, second = ARM_PLANES[self.plane]
        return {
            "hold": False,
            "radius": self.radius,
            "rate": self.angular_rate,
            "phase": self.phase,
            "first": first,
            "second": second,
        }


#: Arm reference kinds by the name a scenario file uses.
ARM_REFERENCES = {"hold": HoldArm, "circle": ArmCircle}
