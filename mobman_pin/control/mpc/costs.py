"""The costs of one node of the plan: output tracking, velocity, torque, torque difference, posture.

The job: the value, gradient and Gauss-Newton Hessian of

    running:   l(x, u) = dt/2 (w_y |y(q) - y_d|^2 + w_v |eta|^2 + w_p |th - th_p|^2
                               + w_u |tau - tau_g|^2 + w_du |tau - tau_prev|^2)
    terminal:  l_T(x)  = 1/2 (w_yT |y(q) - y_d|^2 + w_vT |eta|^2 + w_p |th - th_p|^2)

at x = (q, eta), u = tau, in the tangent coordinates of
:mod:`mobman_pin.control.mpc.state`. y = (y1, y2) are the decoupling law's
outputs (:class:`~mobman_pin.control.outputs.DecouplingOutputs`, eq. 12,
position rows only): y1 = P_B + R(phi) o* [m] in the world, y2 = the end
effector relative to o* in B [m]. Their Jacobians in the tangent dq are exact:

    dy1/d(dx, dy, dphi) = R(phi) [[1, 0, -o*_y], [0, 1, o*_x]],   dy1/d joints = 0
    dy2/d th = Phi_r (the arm block of eq. 13),                   dy2/d root = dy2/d wheels = 0

since y2 lives in B and depends on the arm's angles th alone. th_p is a
redundant arm's posture (th* by default, w_p = 0 otherwise), tau_g [N m] the
torque that holds the measured state against gravity, tau_prev [N m] the
previous solution's torque at the node's time (the torque-difference
regularisation of docs/design.md, section 22); weights w are
:class:`~mobman_pin.control.mpc.settings.MPCSettings`'.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ...model.robot import MobileManipulator
from ..outputs import DecouplingOutputs


@dataclass
class CostWeights:
    """The weights of one node (module docstring); ``dt`` [s] multiplies a running node's, 1 for the terminal."""

    tracking: float
    velocity: float
    posture: float
    torque: float
    torque_difference: float
    dt: float


class NodeCosts:
    """Residuals and their Jacobians of the costs of one node.

    Args:
        robot: The controller's model.
        outputs: Its decoupling outputs (position kind).
        posture: The arm's posture th_p [rad] (n_arm,), for a redundant arm.
    """

    def __init__(self, robot: MobileManipulator, outputs: DecouplingOutputs, posture: np.ndarray):
        self.robot, self.outputs = robot, outputs
        self.p, self.k, self.nv = outputs.p, robot.k, robot.model.nv
        self.ndx = self.nv + self.k
        self.arm_columns = np.asarray(robot.eta_velocity_indices[2:])
        self.posture = np.asarray(posture, dtype=float)
        self._data = robot.create_data()
        ox, oy = outputs.o_star[:2]
        self._y1_body = np.array([[1.0, 0.0, -oy], [0.0, 1.0, ox]])

    def outputs_at(self, q: np.ndarray) -> np.ndarray:
        """y (p,) at q alone (eq. 12, position rows), from forward kinematics
        without velocities or Jacobians (a value-only node's cost):
        y1 = P_B + R o*, y2 = R^T (p_ee - P_B) - o*."""
        outputs = self.outputs
        pin.framesForwardKinematics(outputs.model, self._data, q)
        x0, y0, c, s = q[:4].tolist()
        ox, oy = outputs.o_star[:2].tolist()
        rx, ry, rz = self._data.oMf[outputs.ee_frame].translation.tolist()
        rx, ry = rx - x0, ry - y0
        y2 = [c * rx + s * ry, c * ry - s * rx, rz][: self.p - 2]
        return np.array([x0 + c * ox - s * oy, y0 + s * ox + c * oy] + [a - b for a, b in zip(y2, outputs.o_star)])

    def tracking(self, q: np.ndarray, eta: np.ndarray, y_des: np.ndarray, jacobian: bool):
        """(y - y_d (p,), d(y - y_d)/dx (p, ndx) or None)."""
        if not jacobian:
            return self.outputs_at(q) - y_des, None
        out = self.outputs.evaluate(q, eta, check=False)
        r = out.y - y_des
        if not jacobian:
            return r, None
        J = np.zeros((self.p, self.ndx))
        J[:2, :3] = out.rotation @ self._y1_body
        J[2:, self.arm_columns] = out.blocks[1]
        return r, J

    def arm_angles(self, q: np.ndarray) -> np.ndarray:
        """The arm's joint positions th [rad] (n_arm,)."""
        return self.robot.joint_positions(q)[2:]

    def evaluate(
        self,
        q: np.ndarray,
        eta: np.ndarray,
        tau: np.ndarray | None,
        y_des: np.ndarray,
        tau_g: np.ndarray,
        tau_prev: np.ndarray,
        w: CostWeights,
        derivatives: bool,
    ) -> tuple[float, tuple | None]:
        """The cost and, with ``derivatives``, (Lx, Lu, Lxx, Luu, Lxu) (Gauss-Newton Hessians)."""
        r_y, J_y = self.tracking(q, eta, y_des, derivatives)
        cost = w.tracking * (r_y @ r_y) + w.velocity * (eta @ eta)
        r_p = None
        if w.posture:
            r_p = self.arm_angles(q) - self.posture
            cost += w.posture * (r_p @ r_p)
        r_u = r_du = None
        if tau is not None:
            r_u, r_du = tau - tau_g, tau - tau_prev
            cost += w.torque * (r_u @ r_u) + w.torque_difference * (r_du @ r_du)
        cost *= 0.5 * w.dt
        if not derivatives:
            return float(cost), None
        assert J_y is not None
        nv, k, dt = self.nv, self.k, w.dt
        Lx = np.zeros(self.ndx)
        Lxx = np.zeros((self.ndx, self.ndx))
        Lx += dt * w.tracking * (J_y.T @ r_y)
        Lxx += dt * w.tracking * (J_y.T @ J_y)
        Lx[nv:] += dt * w.velocity * eta
        Lxx[nv:, nv:] += dt * w.velocity * np.eye(k)
        if r_p is not None:
            cols = self.arm_columns
            Lx[cols] += dt * w.posture * r_p
            Lxx[cols, cols] += dt * w.posture
        Lu = Luu = Lxu = None
        if tau is not None:
            assert r_u is not None and r_du is not None
            Lu = dt * (w.torque * r_u + w.torque_difference * r_du)
            Luu = dt * (w.torque + w.torque_difference) * np.eye(k)
            Lxu = np.zeros((self.ndx, k))
        return float(cost), (Lx, Lu, Lxx, Luu, Lxu)
