"""Outputs of the decoupling controller and their derivatives (eqs. 12-15, 17).

y = (y1, y2):

- y1 = P_B + R(phi) o*: the point o* fixed on the platform where the end
  effector would be if the arm stayed at its manipulability-optimal
  configuration th*, in the world plane [m];
- y2 = p_ee^B(th) - o*: the end effector relative to that point, in the base
  frame [m] (x, y for a two-joint arm; x, y, z for a three-joint arm).

The end effector in the world is y1 + R(phi) y2. ydot = Phi eta (eq. 13-14)
with Phi = blockdiag(Phi_v, Phi_r), and yddot = Phi etadot + Phidot eta
(eq. 15). Everything is computed from one Pinocchio pass on the controller's
model: frame placements, frame Jacobians projected through S, and the
classical accelerations at zero joint acceleration, which are Phidot eta.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .exceptions import ConfigurationError, SingularConfigurationError
from .model import ROOT_JOINT, MobileManipulator

#: Condition number above which Phi_v or Phi_r counts as singular.
MAX_CONDITION: float = 1e6

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class OutputState:
    """Outputs at one state.

    Attributes:
        y: Outputs (p,) [m]: y1 (2,) in the world, then y2 in B.
        ydot: Phi eta (p,) [m/s].
        Phi: Decoupling matrix (p, k), block diagonal (eq. 13).
        drift: Phidot eta (p,) [m/s^2], the output acceleration at etadot = 0.
        rotation: R(phi) (2, 2), to map y2 into the world.
    """

    y: np.ndarray
    ydot: np.ndarray
    Phi: np.ndarray
    drift: np.ndarray
    rotation: np.ndarray

    def end_effector(self, y: np.ndarray | None = None) -> np.ndarray:
        """End effector (x, y) in the world, y1 + R(phi) y2, for the outputs
        ``y`` (default: the actual ones; pass the desired outputs for the
        desired end effector)."""
        y = self.y if y is None else y
        return y[:2] + self.rotation @ y[2:4]


def arm_jacobian_rows(n_arm: int) -> slice:
    """Rows of the end-effector position used by y2: x, y for two arm joints,
    x, y, z for three; other arms do not give a square Phi_r."""
    if n_arm not in (2, 3):
        raise ConfigurationError(
            f"the decoupling outputs need 2 or 3 arm joints (a square Phi_r), got {n_arm}"
        )
    return slice(0, n_arm)


def manipulability(robot: MobileManipulator, theta: np.ndarray) -> float:
    """Yoshikawa's measure w = sqrt(det(J J^T)) of the arm at angles theta,
    with J the rows of the end-effector position Jacobian in B used by y2."""
    J = _arm_jacobian(robot, theta)
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


def optimal_arm_configuration(
    robot: MobileManipulator,
    theta0: np.ndarray,
    tolerance: float = 1e-12,
    max_iterations: int = 500,
) -> np.ndarray:
    """Arm angles th* that maximize manipulability, by gradient ascent from theta0.

    Ascends log w with a central-difference gradient and Armijo backtracking.
    Directions in which w is flat (th_1 for a planar arm) keep their initial
    value, which resolves the free direction by staying nearest the start.

    Raises:
        SingularConfigurationError: w = 0 at theta0 (no direction to ascend).
    """
    theta = np.asarray(theta0, dtype=float).copy()

    def objective(angles):
        w = manipulability(robot, angles)
        return np.log(w) if w > 0 else -np.inf

    value = objective(theta)
    if not np.isfinite(value):
        raise SingularConfigurationError("Phi_r", np.inf, f"the initial arm angles {theta}")
    h = 1e-6
    for _ in range(max_iterations):
        grad = np.array(
            [
                (objective(theta + h * e) - objective(theta - h * e)) / (2 * h)
                for e in np.eye(len(theta))
            ]
        )
        if np.linalg.norm(grad) < tolerance:
            break
        step = 1.0
        while step > 1e-12:
            candidate = theta + step * grad
            new_value = objective(candidate)
            if new_value >= value + 1e-4 * step * grad @ grad:
                break
            step *= 0.5
        else:
            break
        if np.linalg.norm(candidate - theta) < 1e-15:
            break
        theta, value = candidate, new_value
    return theta


def _arm_jacobian(robot: MobileManipulator, theta: np.ndarray) -> np.ndarray:
    """Position Jacobian rows (y2 rows) of the end effector w.r.t. the arm, in B."""
    rows = arm_jacobian_rows(len(robot.arm_joints))
    q = robot.configuration(0.0, 0.0, 0.0, np.concatenate([np.zeros(2), theta]))
    data = robot.model.createData()
    J = pin.computeFrameJacobian(robot.model, data, q, robot.end_effector_id, _LWA)
    return J[rows, robot.eta_velocity_indices[2:]]


class DecouplingOutputs:
    """The outputs y of eq. 12 for one robot, with Phi and Phidot eta.

    Args:
        robot: The controller's (nominal) model.
        theta_start: Arm angles the optimal configuration is searched from
            (the initial arm configuration).
        theta_star: The optimal arm angles, if already known.

    Attributes:
        theta_star: Manipulability-optimal arm angles [rad].
        o_star: End effector in B at theta_star, (2,) or (3,) [m].
    """

    def __init__(
        self,
        robot: MobileManipulator,
        theta_start: np.ndarray,
        theta_star: np.ndarray | None = None,
    ):
        self.robot = robot
        self.rows = arm_jacobian_rows(len(robot.arm_joints))
        self.theta_star = (
            optimal_arm_configuration(robot, theta_start)
            if theta_star is None
            else np.asarray(theta_star, dtype=float)
        )
        q_star = robot.configuration(0.0, 0.0, 0.0, np.concatenate([np.zeros(2), self.theta_star]))
        self.o_star = robot.end_effector_position(q_star)[self.rows].copy()
        if abs(self.o_star[0] - robot.wheels.axle_x) < 1e-9:
            raise SingularConfigurationError("Phi_v", np.inf, "o* on the wheel axle")

        # a private copy of the model with a frame at o* on the base
        self.model = pin.Model(robot.model)
        root = self.model.getJointId(ROOT_JOINT)
        point = np.zeros(3)
        point[self.rows] = self.o_star
        self.point_frame = self.model.addFrame(
            pin.Frame("y1_point", root, pin.SE3(np.eye(3), point), pin.FrameType.OP_FRAME)
        )
        self.base_frame = self.model.getFrameId(ROOT_JOINT)
        self.ee_frame = self.model.getFrameId(robot.end_effector)
        self.data = self.model.createData()
        self.arm_columns = robot.eta_velocity_indices[2:]
        self.p = 2 + len(robot.arm_joints)
        self._zero_acceleration = np.zeros(self.model.nv)

    def evaluate(self, q: np.ndarray, eta: np.ndarray, check: bool = True) -> OutputState:
        """y, Phi eta, Phi and Phidot eta at the state (q, eta).

        Raises:
            SingularConfigurationError: Phi_v or Phi_r has a condition number
                above MAX_CONDITION (checked unless check=False).
        """
        model, data, S = self.model, self.data, self.robot.S
        v = S @ eta
        pin.forwardKinematics(model, data, q, v, self._zero_acceleration)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)

        R3 = data.oMf[self.base_frame].rotation
        R = R3[:2, :2]
        p_base = data.oMf[self.base_frame].translation
        p_ee = data.oMf[self.ee_frame].translation

        # y1: a point fixed on the platform (eq. 12), Phi_v = dy1/dq S (eq. 13)
        y1 = data.oMf[self.point_frame].translation[:2]
        J_point = pin.getFrameJacobian(model, data, self.point_frame, _LWA)
        Phi_v = J_point[:2] @ S[:, :2]
        drift1 = pin.getFrameClassicalAcceleration(model, data, self.point_frame, _LWA).linear[:2]

        # y2: end effector relative to o*, in B; Phi_r = R^T J_ee (arm columns)
        rel = p_ee - p_base
        y2 = (R3.T @ rel)[self.rows] - self.o_star
        J_ee = pin.getFrameJacobian(model, data, self.ee_frame, _LWA)
        Phi_r = (R3.T @ J_ee[:3, self.arm_columns])[self.rows]
        # second derivative of R^T (p_ee - p_B) at zero joint acceleration:
        # R^T (r'' - 2 w x r' + w x (w x r)), the base angular acceleration being 0
        omega = pin.getFrameVelocity(model, data, self.base_frame, _LWA).angular
        rel_dot = (
            pin.getFrameVelocity(model, data, self.ee_frame, _LWA).linear
            - pin.getFrameVelocity(model, data, self.base_frame, _LWA).linear
        )
        rel_ddot = (
            pin.getFrameClassicalAcceleration(model, data, self.ee_frame, _LWA).linear
            - pin.getFrameClassicalAcceleration(model, data, self.base_frame, _LWA).linear
        )
        drift2 = (
            R3.T @ (rel_ddot - 2.0 * np.cross(omega, rel_dot) + np.cross(omega, np.cross(omega, rel)))
        )[self.rows]

        k = self.robot.k
        Phi = np.zeros((self.p, k))
        Phi[:2, :2] = Phi_v
        Phi[2:, 2:] = Phi_r
        if check:
            for name, block in (("Phi_v", Phi_v), ("Phi_r", Phi_r)):
                cond = np.linalg.cond(block)
                if not cond < MAX_CONDITION:
                    theta = self.robot.joint_positions(q)[2:]
                    raise SingularConfigurationError(name, cond, f"arm angles {np.round(theta, 6)}")
        y = np.concatenate([y1, y2])
        return OutputState(
            y=y, ydot=Phi @ eta, Phi=Phi, drift=np.concatenate([drift1, drift2]), rotation=R.copy()
        )
