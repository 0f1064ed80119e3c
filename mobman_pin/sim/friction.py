"""Joint friction in the plant: viscous and Coulomb, unknown to the controller.

On every actuated joint (wheel axles and arm joints), at every integrator stage,

    tau_f = -(b_i eta_i + F_i tanh(eta_i / w_s))

with b_i the viscous coefficient [N m s/rad], F_i the Coulomb level [N m] and
a smooth sign tanh(eta / w_s) that reaches 0.76 F_i at w_s [rad/s] (a true
sign would make the dynamics discontinuous at rest and the fixed-step
integrator chatter). Its power eta . tau_f is never positive: friction only
dissipates. The controller's model has no friction, so for the observer it is
one more part of the lumped disturbance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..common.validation import number, numbers, per_joint


@dataclass(frozen=True)
class Friction:
    """Viscous and Coulomb friction per actuated joint (eta order).

    Attributes:
        viscous: b_i [N m s/rad], one number for all joints or one per joint.
        coulomb: F_i [N m], likewise.
        smoothing_speed: w_s [rad/s] of the smooth sign.
    """

    viscous: float | tuple[float, ...] = 0.0
    coulomb: float | tuple[float, ...] = 0.0
    smoothing_speed: float = 0.01

    def __post_init__(self):
        for name in ("viscous", "coulomb"):
            value = getattr(self, name)
            checked = (
                numbers(f"friction.{name}", value, nonnegative=True)
                if isinstance(value, (list, tuple))
                else number(f"friction.{name}", value, nonnegative=True)
            )
            object.__setattr__(self, name, checked)
        object.__setattr__(
            self,
            "smoothing_speed",
            number("friction.smoothing_speed", self.smoothing_speed, positive=True, unit=" rad/s"),
        )

    @property
    def active(self) -> bool:
        """False when every coefficient is zero (the plant is then frictionless)."""
        return bool(np.any(np.asarray(self.viscous)) or np.any(np.asarray(self.coulomb)))

    def coefficients(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(b (k,), F (k,)) for k joints.

        Raises:
            ParameterError: A per-joint list whose length is not k.
        """
        return per_joint("friction.viscous", self.viscous, k), per_joint("friction.coulomb", self.coulomb, k)

    def torque_function(self, k: int):
        """eta -> friction torque (k,) [N m] on the actuated joints."""
        b, F = self.coefficients(k)
        w = self.smoothing_speed
        return lambda eta: -(b * eta + F * np.tanh(eta / w))

    def core_settings(self, k: int) -> dict:
        """This friction for the compiled core (:mod:`mobman_pin.compiled.bridge`)."""
        b, F = self.coefficients(k)
        return {"viscous": b, "coulomb": F, "smoothing_speed": self.smoothing_speed}
