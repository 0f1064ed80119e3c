"""Outputs of the decoupling controller and their derivatives (eqs. 12-15, 17).

y = (y1, y2):

- y1 = P_B + R(phi) o*: the point o* fixed on the platform where the end
  effector would be if the arm stayed at its manipulability-optimal
  configuration th*, in the world plane [m] (2 rows);
- y2, the end effector relative to o* in the base frame B, of one of two kinds:
  ``"position"``: p_ee^B(th) - o* [m] (x, y for a two-joint arm, x, y, z for
  three joints or more); ``"pose"``: that position and the orientation error
  log3(R*^T R_ee^B) [rad] (6 rows, arms of six joints or more), R* the end
  effector's orientation in B at th*.

The end effector in the world is y1 + R(phi) y2 (position rows). ydot = Phi
eta (eq. 13-14) with Phi = blockdiag(Phi_v (2 x 2), Phi_r (p2 x n_arm)): the
base's planar rotation cancels out of y2's derivative, so Phi_r depends on the
arm joints only. yddot = Phi etadot + Phidot eta (eq. 15). Everything is
computed from one Pinocchio pass on the controller's model: frame
placements, frame Jacobians, and the classical accelerations at zero joint
acceleration, which give Phidot eta. Phi_r may have more columns than rows
(a redundant arm): :mod:`mobman_pin.control.controller` then adds a posture in its
null space.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigurationError, SingularConfigurationError
from ..model.kinematics import configuration, end_effector_position, joint_positions
from ..model.robot import MobileManipulator

#: Condition number above which Phi_v or Phi_r counts as singular.
MAX_CONDITION: float = 1e6

#: How far a start may lie beyond a URDF limit [rad or m]: URDFs round pi.
LIMIT_TOLERANCE: float = 1e-5

#: The kinds of arm output y2.
OUTPUT_KINDS = ("position", "pose")

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class OutputState:
    """Outputs at one state.

    Attributes:
        y: Outputs (p,) [m]: y1 (2,) in the world, then y2 in B.
        ydot: Phi eta (p,) [m/s].
        phidot_eta: Phidot eta (p,) [m/s^2], the output acceleration at etadot = 0.
        rotation: R(phi) (2, 2), to map y2 into the world.
        blocks: (Phi_v (2, 2), Phi_r), the diagonal blocks of Phi (eq. 13).
    """

    __slots__ = ("y", "ydot", "phidot_eta", "rotation", "blocks")

    def __init__(self, y, ydot, phidot_eta, rotation, blocks):
        self.y, self.ydot, self.phidot_eta = y, ydot, phidot_eta
        self.rotation, self.blocks = rotation, blocks

    @property
    def Phi(self) -> np.ndarray:
        """Decoupling matrix Phi = blockdiag(Phi_v, Phi_r), (p, k)."""
        Phi_v, Phi_r = self.blocks
        Phi = np.zeros((2 + Phi_r.shape[0], 2 + Phi_r.shape[1]))
        Phi[:2, :2] = Phi_v
        Phi[2:, 2:] = Phi_r
        return Phi

    def end_effector(self, y: np.ndarray | None = None, height: float | None = None) -> np.ndarray:
        """End effector (x, y) in the world, y1 + R(phi) y2, for the outputs
        ``y`` (default: the actual ones; pass the desired outputs for the
        desired end effector). With ``height``, o*'s height in B [m], it is
        (x, y, z), z = height plus y2's z row where y2 has one."""
        y = self.y if y is None else y
        xy = y[:2] + self.rotation @ y[2:4]
        if height is None:
            return xy
        z = height + (y[4] if self.blocks[1].shape[0] >= 3 else 0.0)
        return np.array([xy[0], xy[1], z])


def position_rows(n_arm: int) -> int:
    """How many end-effector position rows y2 uses: x, y for a two-joint arm,
    x, y, z for three joints or more."""
    if n_arm < 2:
        raise ConfigurationError(f"the decoupling outputs need at least 2 arm joints, got {n_arm}")
    return min(n_arm, 3)


def output_rows(n_arm: int, kind: str = "position") -> int:
    """Rows p2 of y2 for an arm of n_arm joints.

    Raises:
        ConfigurationError: An unknown kind, or a pose output on an arm of
            fewer than 6 joints (Phi_r could not have full row rank).
    """
    if kind not in OUTPUT_KINDS:
        raise ConfigurationError(f"output kind {kind!r} is not one of {', '.join(OUTPUT_KINDS)}")
    if kind == "pose":
        if n_arm < 6:
            raise ConfigurationError(
                f"a pose output (6 rows) needs an arm of at least 6 joints, this one has {n_arm}: "
                "Phi_r could not have full row rank; use the position output"
            )
        return 6
    return position_rows(n_arm)


def arm_jacobian_rows(n_arm: int) -> slice:
    """Rows of the end-effector position used by y2 (see :func:`position_rows`)."""
    return slice(0, position_rows(n_arm))


def manipulability(robot: MobileManipulator, theta: np.ndarray, kind: str = "position") -> float:
    """Yoshikawa's measure w = sqrt(det(J J^T)) of the arm at angles theta,
    with J the rows of the end effector's Jacobian in B used by y2 (position
    rows; for a pose output, also the angular velocity)."""
    J = _arm_jacobian(robot, theta, kind)
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


def arm_limits(robot: MobileManipulator) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper position limits of the arm joints from the URDF [rad
    or m]; -inf/inf where a joint has none (continuous joints)."""
    lower, upper = [], []
    for joint_id in robot.actuated_joint_ids[2:]:
        joint = robot.model.joints[joint_id]
        if joint.nq == 1:
            lo, hi = robot.model.lowerPositionLimit[joint.idx_q], robot.model.upperPositionLimit[joint.idx_q]
            lower.append(lo if lo > -1e300 else -np.inf)
            upper.append(hi if hi < 1e300 else np.inf)
        else:
            lower.append(-np.inf)
            upper.append(np.inf)
    return np.array(lower), np.array(upper)


def optimal_arm_configuration(
    robot: MobileManipulator,
    theta0: np.ndarray,
    tolerance: float = 1e-12,
    max_iterations: int = 500,
    kind: str = "position",
) -> np.ndarray:
    """Arm angles th* that maximize manipulability within the URDF's joint
    limits, by projected gradient ascent from theta0.

    Ascends log w with a central-difference gradient and Armijo backtracking;
    a step that would leave the limits is projected back onto them.
    Directions in which w is flat (th_1 for a planar arm) keep their initial
    value, which resolves the free direction by staying nearest the start.

    Raises:
        ConfigurationError: theta0 lies outside the joint limits.
        SingularConfigurationError: w = 0 at theta0 (no direction to ascend).
    """
    theta = np.asarray(theta0, dtype=float).copy()
    lower, upper = arm_limits(robot)
    outside = (theta < lower - LIMIT_TOLERANCE) | (theta > upper + LIMIT_TOLERANCE)
    if outside.any():
        names = [n for n, bad in zip(robot.arm_joints, outside) if bad]
        raise ConfigurationError(
            f"the initial arm angles {np.round(theta, 6).tolist()} leave the URDF's limits at {', '.join(names)} "
            f"(lower {np.round(lower, 6).tolist()}, upper {np.round(upper, 6).tolist()})"
        )

    def objective(angles):
        w = manipulability(robot, angles, kind)
        return np.log(w) if w > 0 else -np.inf

    value = objective(theta)
    if not np.isfinite(value):
        raise SingularConfigurationError("Phi_r", np.inf, f"the initial arm angles {theta}")
    h = 1e-6
    for _ in range(max_iterations):
        grad = np.array([(objective(theta + h * e) - objective(theta - h * e)) / (2 * h) for e in np.eye(len(theta))])
        if np.linalg.norm(grad) < tolerance:
            break
        step = 1.0
        while step > 1e-12:
            free = theta + step * grad
            candidate = np.clip(free, lower, upper)
            new_value = objective(candidate)
            ascent = step * grad @ grad if np.array_equal(candidate, free) else grad @ (candidate - theta)
            if new_value >= value + 1e-4 * ascent:
                break
            step *= 0.5
        else:
            break
        if np.linalg.norm(candidate - theta) < 1e-15:
            break
        theta, value = candidate, new_value
    return theta


def _arm_jacobian(robot: MobileManipulator, theta: np.ndarray, kind: str = "position") -> np.ndarray:
    """The end effector's Jacobian w.r.t. the arm in B (with B at the
    world's origin, LOCAL_WORLD_ALIGNED is B): the y2 position rows, and for
    a pose output the angular velocity rows."""
    rows = arm_jacobian_rows(len(robot.arm_joints))
    q = configuration(robot, 0.0, 0.0, 0.0, np.concatenate([np.zeros(2), theta]))
    data = robot.create_data()
    J = pin.computeFrameJacobian(robot.model, data, q, robot.end_effector_id, _LWA)
    columns = robot.eta_velocity_indices[2:]
    if kind == "pose":
        return np.vstack([J[:3, columns], J[3:, columns]])
    return J[rows, columns]


class DecouplingOutputs:
    """The outputs y of eq. 12 for one robot, with Phi and Phidot eta.

    Args:
        robot: The controller's (nominal) model.
        theta_start: Arm angles the optimal configuration is searched from
            (the initial arm configuration).
        theta_star: The optimal arm angles, if already known.
        kind: "position" or "pose" (see the module's docstring).

    Attributes:
        theta_star: Manipulability-optimal arm angles [rad].
        o_star: End effector in B at theta_star, the position rows (2,) or (3,) [m].
        o_star_z: Its height in B [m] (for the desired end effector in 3D).
        rotation_star: R*, the end effector's orientation in B at theta_star.
        p: Number of outputs, 2 + p2.
        square: True when Phi_r is square (no redundancy).

    Raises:
        ConfigurationError: A pose output on an arm of fewer than 6 joints,
            or an end effector the arm does not move.
        SingularConfigurationError: o* is (nearly) on the wheel axle, so Phi_v
            is singular, or the start is a singular arm configuration.
    """

    def __init__(
        self,
        robot: MobileManipulator,
        theta_start: np.ndarray,
        theta_star: np.ndarray | None = None,
        kind: str = "position",
    ):
        n_arm = len(robot.arm_joints)
        self.kind = kind
        self.p2 = output_rows(n_arm, kind)
        self.robot = robot
        self.rows = arm_jacobian_rows(n_arm)
        _check_downstream(robot)
        self.theta_star = (
            optimal_arm_configuration(robot, theta_start, kind=kind)
            if theta_star is None
            else np.asarray(theta_star, dtype=float)
        )
        q_star = configuration(robot, 0.0, 0.0, 0.0, np.concatenate([np.zeros(2), self.theta_star]))
        self.model = robot.model
        self.data = robot.create_data()  # private: the controller's own pass
        ee_star = end_effector_position(robot, q_star, self.data)
        self.o_star = ee_star[self.rows].copy()
        self.o_star_z = float(ee_star[2])
        self.rotation_star = self.data.oMf[robot.end_effector_id].rotation.copy()
        self._rotation_star_t = np.ascontiguousarray(self.rotation_star.T)
        self.ee_frame = robot.end_effector_id
        self.arm_columns = robot.eta_velocity_indices[2:]
        self.p = 2 + self.p2
        self.square = self.p2 == n_arm
        self._zero_acceleration = np.zeros(self.model.nv)
        # body-frame Jacobian of the point o* w.r.t. the wheel rates (constant):
        # velocity of o* in B = (v_x - omega o_y, v_y + omega o_x)
        B = robot.S[0:3, 0:2]
        self.point_jacobian_body = np.vstack([B[0] - self.o_star[1] * B[2], B[1] + self.o_star[0] * B[2]])
        # Phi_v = R(phi) J_o*: a rotation times a constant, so its condition
        # number is J_o*'s, checked once here rather than at every sample
        cond = condition_number(self.point_jacobian_body)
        if not cond < MAX_CONDITION:
            raise SingularConfigurationError("Phi_v", cond, f"o* = {self.o_star}")

    def core_settings(self) -> dict:
        """These outputs for the compiled core (:mod:`mobman_pin.compiled.bridge`)."""
        return {
            "pose": self.kind == "pose",
            "p2": self.p2,
            "position_rows": len(self.o_star),
            "o_star": self.o_star,
            "o_star_z": self.o_star_z,
            "rotation_star_t": self._rotation_star_t,
            "point_jacobian_body": self.point_jacobian_body,
            "max_condition": MAX_CONDITION,
            "arm_columns": np.asarray(self.arm_columns, dtype=np.int32),
        }

    def evaluate(self, q: np.ndarray, eta: np.ndarray, check: bool = True) -> OutputState:
        """y, Phi eta, Phi and Phidot eta at the state (q, eta).

        One Pinocchio pass (forward kinematics at zero acceleration, joint
        Jacobians) gives the end effector's placement, Jacobian, velocity and
        classical acceleration; the platform point o* moves with the planar
        root joint, whose pose (x, y, cos phi, sin phi) and body twist
        (v_x, v_y, omega) are q[:4] and v[:3]. The planar algebra is written
        out in scalars: on a 4-DOF robot numpy's per-call cost would exceed
        Pinocchio's.

        Raises:
            SingularConfigurationError: Phi_r has a condition number above
                MAX_CONDITION (checked unless check=False; Phi_v's is
                constant and checked when the outputs are built).
        """
        model, data = self.model, self.data
        v = self.robot.S @ eta
        pin.forwardKinematics(model, data, q, v, self._zero_acceleration)
        pin.computeJointJacobians(model, data)
        pin.updateFramePlacement(model, data, self.ee_frame)

        x0, y0, c, s = q[:4].tolist()
        vx, vy, w = v[:3].tolist()
        (j00, j01), (j10, j11) = self.point_jacobian_body.tolist()
        ox, oy = self.o_star[:2].tolist()
        e1, e2 = eta[:2].tolist()

        # y1 = P_B + R o* (eq. 12); Phi_v = R J_o* (eq. 13); at etadot = 0 the
        # body velocity of o* is constant, so y1'' = omega x y1' (in the plane)
        bx, by = j00 * e1 + j01 * e2, j10 * e1 + j11 * e2
        y1dx, y1dy = c * bx - s * by, s * bx + c * by
        Phi_v = np.array([[c * j00 - s * j10, c * j01 - s * j11], [s * j00 + c * j10, s * j01 + c * j11]])

        # y2 = R^T (p_ee - P_B) - o*; Phi_r = R^T J_ee (arm columns)
        rx, ry, rz = data.oMf[self.ee_frame].translation.tolist()
        rx, ry = rx - x0, ry - y0
        J = pin.getFrameJacobian(model, data, self.ee_frame, _LWA)[:3, self.arm_columns]
        Jb = (data.oMi[1].rotation.T @ J)[self.rows]
        # d2/dt2 [R^T r] at zero joint acceleration with omega = (0, 0, w):
        # R^T (r'' - 2 omega x r' + omega x (omega x r)), r'' = a_ee - omega x v_B
        vbx, vby = c * vx - s * vy, s * vx + c * vy
        vex, vey, _ = pin.getFrameVelocity(model, data, self.ee_frame, _LWA).linear.tolist()
        aex, aey, aez = pin.getFrameClassicalAcceleration(model, data, self.ee_frame, _LWA).linear.tolist()
        rdx, rdy = vex - vbx, vey - vby
        ax = aex + w * vby + 2.0 * w * rdy - w * w * rx
        ay = aey - w * vbx - 2.0 * w * rdx - w * w * ry
        n = Jb.shape[0]
        y2 = [c * rx + s * ry, c * ry - s * rx, rz][:n]
        phidot_eta2 = [c * ax + s * ay, c * ay - s * ax, aez][:n]
        o = self.o_star.tolist()

        y2 = [a - b for a, b in zip(y2, o)]
        if self.kind == "pose":
            Jb, y2, phidot_eta2 = self._add_orientation(Jb, y2, phidot_eta2, w)
        if check:
            cond = condition_number(Jb)
            if not cond < MAX_CONDITION:
                theta = joint_positions(self.robot, q)[2:]
                raise SingularConfigurationError("Phi_r", cond, f"arm angles {np.round(theta, 6)}")
        y2dot = (Jb @ eta[2:]).tolist()
        return OutputState(
            y=np.array([x0 + c * ox - s * oy, y0 + s * ox + c * oy] + y2),
            ydot=np.array([y1dx, y1dy] + y2dot),
            phidot_eta=np.array([-w * y1dy, w * y1dx] + phidot_eta2),
            rotation=np.array([[c, -s], [s, c]]),
            blocks=(Phi_v, Jb),
        )

    def _add_orientation(self, Jb: np.ndarray, y2: list, phidot_eta2: list, w: float):
        """The orientation rows of a pose output, from the same Pinocchio pass.

        e = log3(E), E = R*^T R_B^T R_ee. E's body angular velocity is
        w_rel = R_ee^T (omega_ee - omega_B), with omega_B = (0, 0, w) the
        base's, so e' = Jlog3(E) w_rel and the arm columns of that are Phi_r's
        rows (the base's rotation cancels). At zero joint acceleration the
        base's angular acceleration is zero (S is constant) and
        w_rel' = R_ee^T (alpha_ee - omega_ee x (omega_ee - omega_B)), so
        Phidot eta = Hlog3(E, w_rel) w_rel + Jlog3(E) w_rel'.
        """
        model, data, frame = self.model, self.data, self.ee_frame
        R_ee = data.oMf[frame].rotation
        E = self._rotation_star_t @ (data.oMi[1].rotation.T @ R_ee)
        J_angular = pin.getFrameJacobian(model, data, frame, _LWA)[3:, self.arm_columns]
        omega_ee = pin.getFrameVelocity(model, data, frame, _LWA).angular
        alpha_ee = pin.getFrameAcceleration(model, data, frame, _LWA).angular
        relative = omega_ee - np.array([0.0, 0.0, w])
        w_rel = R_ee.T @ relative
        w_rel_dot = R_ee.T @ (alpha_ee - np.cross(omega_ee, relative))
        Jlog = pin.Jlog3(E)
        rows = np.vstack([Jb, Jlog @ (R_ee.T @ J_angular)])
        phidot = list(phidot_eta2) + (pin.Hlog3(E, w_rel) @ w_rel + Jlog @ w_rel_dot).tolist()
        return rows, list(y2) + pin.log3(E).tolist(), phidot


def exceeds_condition(block: np.ndarray, limit: float) -> bool:
    """Whether cond(block) > limit, for a (p, n) block of full row rank p.

    With G = block block^T (p x p), lambda_min >= det G / trace(G)^(p - 1),
    so cond^2 <= trace(G)^p / det G: when that bound is below limit^2 no SVD
    is needed (the common case, well away from singularities).
    """
    gram = block @ block.T
    det = np.linalg.det(gram)
    if det > 0.0 and np.trace(gram) ** len(gram) < limit * limit * det:
        return False
    return condition_number(block) > limit


def condition_number(block: np.ndarray) -> float:
    """2-norm condition number; closed form for 2x2 (the hot path), SVD otherwise."""
    if block.shape == (2, 2):
        (a, b), (c, d) = block.tolist()
        det = abs(a * d - b * c)
        frobenius2 = a * a + b * b + c * c + d * d
        if det == 0.0:
            return math.inf
        # sigma1^2 + sigma2^2 = |A|_F^2 and sigma1 sigma2 = |det A|
        root = math.sqrt(max(frobenius2 * frobenius2 - 4.0 * det * det, 0.0))
        return (frobenius2 + root) / (2.0 * det)
    return float(np.linalg.cond(block))


def _check_downstream(robot: MobileManipulator) -> None:
    """The end effector must be moved by every arm joint (downstream of it)."""
    frame = robot.model.frames[robot.end_effector_id]
    chain = set()
    joint = frame.parentJoint
    while joint > 0:
        chain.add(joint)
        joint = robot.model.parents[joint]
    missing = [name for name, j in zip(robot.arm_joints, robot.actuated_joint_ids[2:]) if j not in chain]
    if missing:
        raise ConfigurationError(
            f"the end effector {robot.end_effector!r} is not downstream of the arm joint(s) "
            f"{', '.join(missing)}: they cannot move it"
        )
