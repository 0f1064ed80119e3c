"""Model uncertainty: a simulated plant whose parameters differ from the
controller's model ("large modeling uncertainties", section 5).

The plant gets a modified copy of the Pinocchio model: the platform body
(everything rigidly carried by the root joint) and the arm links scaled in
mass and inertia, and a point payload at the end effector.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..common.validation import check_positive, number
from . import paper
from .robot import ROOT_JOINT, MobileManipulator


@dataclass(frozen=True)
class ModelUncertainty:
    """How the plant differs from the controller's nominal model.

    Attributes:
        base_mass_scale: Factor on the platform's mass and inertia [-].
        arm_mass_scale: Factor on each arm link's mass and inertia [-].
        payload: Point mass held at the end effector [kg].
    """

    base_mass_scale: float = paper.BASE_MASS_SCALE
    arm_mass_scale: float = paper.ARM_MASS_SCALE
    payload: float = paper.PAYLOAD

    def __post_init__(self):
        for name in ("base_mass_scale", "arm_mass_scale"):
            value = check_positive(f"uncertainty.{name}", getattr(self, name), "must be a positive factor")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "payload", number("uncertainty.payload", self.payload, nonnegative=True, unit=" kg"))

    def apply(self, robot: MobileManipulator) -> MobileManipulator:
        """The perturbed plant: a new robot with a modified model copy."""
        model = pin.Model(robot.model)
        base = model.getJointId(ROOT_JOINT)
        model.inertias[base] = _scaled(model.inertias[base], self.base_mass_scale)
        for name in robot.arm_joints:
            j = model.getJointId(name)
            model.inertias[j] = _scaled(model.inertias[j], self.arm_mass_scale)
        if self.payload > 0:
            frame = model.frames[robot.end_effector_id]
            point = pin.Inertia(self.payload, frame.placement.translation, np.zeros((3, 3)))
            model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + point
        return robot.with_model(model)


def _scaled(inertia: pin.Inertia, factor: float) -> pin.Inertia:
    return pin.Inertia(inertia.mass * factor, inertia.lever, inertia.inertia * factor)
