"""Where a mobile manipulator is: a Pinocchio configuration from the paper's
generalized coordinates and back (the base's pose, the actuated joints'
positions), and the end effector's position in the world.

Functions of a :class:`~mobman_pin.model.robot.MobileManipulator` (``robot``);
the model keeps methods of the same names that call these, for its callers.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np
import pinocchio as pin

from ..common.validation import check_finite_vector


def configuration(robot, x: float, y: float, phi: float, joints: Iterable[float]) -> np.ndarray:
    """Pinocchio configuration from the paper's generalized coordinates.

    Args:
        robot: A MobileManipulator.
        x, y: Position of the base frame origin in the world, in [m].
        phi: Heading of the base in [rad].
        joints: Actuated joint positions in eta order (wheels then arm),
            in [rad] (or [m] for prismatic joints).

    Returns:
        q, (nq,).

    Raises:
        ConfigurationError: A number that is not finite, or not k joint positions.
    """
    pose = check_finite_vector("base pose (x, y, phi)", [x, y, phi], 3)
    angles = check_finite_vector("joint positions", joints, robot.k)
    q = pin.neutral(robot.model)
    q[0:4] = pose[0], pose[1], np.cos(pose[2]), np.sin(pose[2])
    for joint_id, angle in zip(robot.actuated_joint_ids, angles):
        joint = robot.model.joints[joint_id]
        if joint.nq == 1:
            q[joint.idx_q] = angle
        else:  # continuous joint stored as (cos, sin)
            q[joint.idx_q : joint.idx_q + 2] = np.cos(angle), np.sin(angle)
    return q


def base_pose(q: np.ndarray) -> np.ndarray:
    """(x [m], y [m], phi [rad]) of the base frame in the world, from q."""
    return np.array([q[0], q[1], np.arctan2(q[3], q[2])])


def joint_positions(robot, q: np.ndarray) -> np.ndarray:
    """Actuated joint positions (k,) in eta order, [rad] (or [m]); continuous joints in (-pi, pi]."""
    out = np.empty(robot.k)
    out[robot.single_joints] = q[robot.single_q_indices]
    out[robot.continuous_joints] = np.arctan2(q[robot.continuous_q_indices + 1], q[robot.continuous_q_indices])
    return out


def end_effector_position(robot, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
    """End-effector position in the world (3,) in [m]; q is checked unless
    the caller passes its own ``data`` (a loop on trusted states)."""
    if data is None:
        q, data = robot.check_configuration(q), robot.data
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.end_effector_id].translation.copy()
