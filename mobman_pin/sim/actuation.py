"""Actuators between the controller and the plant: a lag, then saturation.

Every control period the commanded torque passes through an optional
first-order lag, sampled exactly at the control period (the torque reaching
the plant over period k is a_k = a_{k-1} + (1 - exp(-T / t_a)) (c_k - a_{k-1})),
then it is clipped to the joint's torque limit. The limits come from the
URDF's ``<limit effort>`` of each actuated joint (Pinocchio's
``model.effortLimit``) unless given. The torque that reaches the plant is what
the observer must use: it is reported back to the controller every period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..common.validation import number, numbers
from ..exceptions import ParameterError


@dataclass(frozen=True)
class Actuators:
    """Torque limits and lag of the actuated joints.

    Attributes:
        limits: "urdf" for the URDF's effort limits, "none" for unlimited, or
            one limit [N m] per actuated joint (eta order).
        lag: Time constant t_a [s] of the first-order lag, or 0 for none.
    """

    limits: str | tuple[float, ...] = "none"
    lag: float = 0.0

    def __post_init__(self):
        if isinstance(self.limits, str):
            if self.limits not in ("urdf", "none"):
                raise ParameterError("actuators.limits", self.limits, "expected 'urdf', 'none' or a list of N m")
        else:
            object.__setattr__(self, "limits", numbers("actuators.limits", self.limits, positive=True))
        object.__setattr__(self, "lag", number("actuators.lag", self.lag, nonnegative=True, unit=" s"))

    @property
    def active(self) -> bool:
        """False for unlimited torques without lag (commanded = applied)."""
        return self.limits != "none" or self.lag > 0.0

    def limit_vector(self, robot) -> np.ndarray:
        """Torque limits (k,) [N m] for a robot; inf where there is none.

        Raises:
            ParameterError: A list of limits whose length is not k.
        """
        if self.limits == "none":
            return np.full(robot.k, np.inf)
        if self.limits == "urdf":
            limits = np.array(robot.model.effortLimit, dtype=float)[robot.eta_velocity_indices]
            return np.where(np.isfinite(limits) & (limits > 0) & (limits < 1e300), limits, np.inf)
        if len(self.limits) != robot.k:
            raise ParameterError("actuators.limits", list(self.limits), f"expected {robot.k} numbers, one per joint")
        return np.array(self.limits)

    def model(self, robot, dt: float) -> "ActuatorModel":
        """The running actuator for a robot at control period dt [s]."""
        return ActuatorModel(self.limit_vector(robot), self.lag, dt)


class ActuatorModel:
    """The actuators' state over a run: the lagged torque."""

    def __init__(self, limits: np.ndarray, lag: float, dt: float):
        self.limits = limits
        self.blend = 1.0 if lag == 0.0 else 1.0 - math.exp(-dt / lag)
        self.lagged = np.zeros(len(limits))

    def apply(self, commanded: np.ndarray) -> np.ndarray:
        """The torque that reaches the plant over the coming period [N m]."""
        self.lagged = commanded if self.blend == 1.0 else self.lagged + self.blend * (commanded - self.lagged)
        return np.clip(self.lagged, -self.limits, self.limits)

    def core_settings(self) -> dict:
        """These actuators for the compiled core (:mod:`mobman_pin.compiled.bridge`), from rest."""
        return {"limits": self.limits, "blend": self.blend}
