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

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .exceptions import ConfigurationError, SingularConfigurationError
from .model import MobileManipulator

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
        blocks: (Phi_v, Phi_r), the diagonal blocks of Phi.
    """

    y: np.ndarray
    ydot: np.ndarray
    Phi: np.ndarray
    drift: np.ndarray
    rotation: np.ndarray
    blocks: tuple = ()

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

        self.model = robot.model
        self.data = robot.model.createData()  # private: the controller's own pass
        self.ee_frame = robot.end_effector_id
        self.arm_columns = robot.eta_velocity_indices[2:]
        self.p = 2 + len(robot.arm_joints)
        self._zero_acceleration = np.zeros(self.model.nv)
        # body-frame Jacobian of the point o* w.r.t. the wheel rates (constant):
        # velocity of o* in B = (v_x - omega o_y, v_y + omega o_x)
        B = robot.S[0:3, 0:2]
        ox, oy = float(self.o_star[0]), float(self.o_star[1])
        self._point_jacobian_body = np.vstack([B[0] - oy * B[2], B[1] + ox * B[2]])
        self._point = np.array([ox, oy])

    def evaluate(self, q: np.ndarray, eta: np.ndarray, check: bool = True) -> OutputState:
        """y, Phi eta, Phi and Phidot eta at the state (q, eta).

        One Pinocchio pass (forward kinematics at zero acceleration, joint
        Jacobians) gives the end effector's placement, Jacobian, velocity and
        classical acceleration; the platform point o* moves with the planar
        root joint, whose placement and twist are read from the same data.

        Raises:
            SingularConfigurationError: Phi_v or Phi_r has a condition number
                above MAX_CONDITION (checked unless check=False).
        """
        model, data, S = self.model, self.data, self.robot.S
        v = S @ eta
        pin.forwardKinematics(model, data, q, v, self._zero_acceleration)
        pin.computeJointJacobians(model, data)
        pin.updateFramePlacement(model, data, self.ee_frame)

        c, s = float(q[2]), float(q[3])
        R = np.array([[c, -s], [s, c]])
        w = float(v[2])  # yaw rate of the base [rad/s]

        # y1 = P_B + R o* (eq. 12); Phi_v = R J_o* (eq. 13); at etadot = 0 the
        # body velocity of o* is constant, so y1'' = omega x y1' (in the plane)
        point_velocity_body = self._point_jacobian_body @ eta[:2]
        y1 = q[:2] + R @ self._point
        y1_dot = R @ point_velocity_body
        drift1 = w * np.array([-y1_dot[1], y1_dot[0]])
        Phi_v = R @ self._point_jacobian_body

        # y2 = R^T (p_ee - P_B) - o*; Phi_r = R^T J_ee (arm columns)
        R3 = data.oMi[1].rotation
        r = data.oMf[self.ee_frame].translation - data.oMi[1].translation
        y2 = (R3.T @ r)[self.rows] - self.o_star
        J_ee = pin.getFrameJacobian(model, data, self.ee_frame, _LWA)
        Phi_r = (R3.T @ J_ee[:3, self.arm_columns])[self.rows]
        # d2/dt2 [R^T r] at zero joint acceleration, omega = (0, 0, w):
        # R^T (r'' - 2 omega x r' + omega x (omega x r)); the base's own
        # classical acceleration is omega x its velocity
        base_velocity = np.zeros(3)
        base_velocity[:2] = R @ v[:2]
        r_dot = pin.getFrameVelocity(model, data, self.ee_frame, _LWA).linear - base_velocity
        r_ddot = pin.getFrameClassicalAcceleration(model, data, self.ee_frame, _LWA).linear
        r_ddot[0] += w * base_velocity[1]
        r_ddot[1] -= w * base_velocity[0]
        r_ddot[0] += 2.0 * w * r_dot[1] - w * w * r[0]
        r_ddot[1] += -2.0 * w * r_dot[0] - w * w * r[1]
        drift2 = (R3.T @ r_ddot)[self.rows]

        if check:
            for name, block in (("Phi_v", Phi_v), ("Phi_r", Phi_r)):
                cond = condition_number(block)
                if not cond < MAX_CONDITION:
                    theta = self.robot.joint_positions(q)[2:]
                    raise SingularConfigurationError(name, cond, f"arm angles {np.round(theta, 6)}")
        Phi = np.zeros((self.p, self.robot.k))
        Phi[:2, :2] = Phi_v
        Phi[2:, 2:] = Phi_r
        return OutputState(
            y=np.concatenate([y1, y2]),
            ydot=np.concatenate([y1_dot, Phi_r @ eta[2:]]),
            Phi=Phi,
            drift=np.concatenate([drift1, drift2]),
            rotation=R,
            blocks=(Phi_v, Phi_r),
        )


def condition_number(block: np.ndarray) -> float:
    """2-norm condition number; closed form for 2x2 (the hot path), SVD otherwise."""
    if block.shape == (2, 2):
        a, b, c, d = block[0, 0], block[0, 1], block[1, 0], block[1, 1]
        det = abs(a * d - b * c)
        frobenius2 = a * a + b * b + c * c + d * d
        if det == 0.0:
            return math.inf
        # sigma1^2 + sigma2^2 = |A|_F^2 and sigma1 sigma2 = |det A|
        root = math.sqrt(max(frobenius2 * frobenius2 - 4.0 * det * det, 0.0))
        return (frobenius2 + root) / (2.0 * det)
    return float(np.linalg.cond(block))
