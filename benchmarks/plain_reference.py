"""The plain implementation the package is measured against.

The same algorithm as mobman_pin (RKMK4 plant, decoupling + PD + momentum
observer), written the straightforward way: Pinocchio calls glued with numpy,
``np.linalg.solve`` for every small system, S^T M S with fresh arrays, a
frame on the platform and every frame updated, ``np.cross``, ``np.linalg.cond``
and ``pin.dIntegrate`` with a dense solve for the Lie-group pull-back.
``benchmarks/run.py`` checks that it computes the same torques and states as
the package before timing both.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class PlainPlant:
    """Reduced forward dynamics and an RKMK4 step, the plain way."""

    def __init__(self, robot):
        self.model = robot.model
        self.data = robot.model.createData()
        self.S = robot.S

    def reduced(self, q, eta):
        M = pin.crba(self.model, self.data, q)
        C = pin.nonLinearEffects(self.model, self.data, q, self.S @ eta)
        return self.S.T @ M @ self.S, self.S.T @ C

    def forward_dynamics(self, q, eta, torque):
        M, C = self.reduced(q, eta)
        return np.linalg.solve(M, torque - C)

    def step(self, q, eta, torque, h):
        def f(q_, eta_):
            return self.S @ eta_, self.forward_dynamics(q_, eta_, torque)

        def pull_back(U, v):
            return np.linalg.solve(pin.dIntegrate(self.model, q, U, pin.ArgumentPosition.ARG1), v)

        v1, a1 = f(q, eta)
        k1 = v1
        v2, a2 = f(pin.integrate(self.model, q, 0.5 * h * k1), eta + 0.5 * h * a1)
        k2 = pull_back(0.5 * h * k1, v2)
        v3, a3 = f(pin.integrate(self.model, q, 0.5 * h * k2), eta + 0.5 * h * a2)
        k3 = pull_back(0.5 * h * k2, v3)
        v4, a4 = f(pin.integrate(self.model, q, h * k3), eta + h * a3)
        k4 = pull_back(h * k3, v4)
        q_next = pin.integrate(self.model, q, h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
        return q_next, eta + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)


class PlainController:
    """Decoupling + PD + momentum observer, the plain way."""

    def __init__(self, robot, reference, theta_star, o_star, gains, dt, kp=100.0, kd=70.0):
        self.model = pin.Model(robot.model)
        root = self.model.getJointId("root_joint")
        point = np.array([o_star[0], o_star[1], 0.0])
        self.point = self.model.addFrame(pin.Frame("y1_point", root, pin.SE3(np.eye(3), point), pin.FrameType.OP_FRAME))
        self.base = self.model.getFrameId("root_joint")
        self.ee = self.model.getFrameId(robot.end_effector)
        self.data = self.model.createData()
        self.S = robot.S
        self.arm = robot.eta_velocity_indices[2:]
        self.o_star = np.asarray(o_star)[:2]
        self.reference = reference
        self.kp, self.kd = kp, kd
        self.blend = 1.0 - np.exp(-np.asarray(gains) * dt)
        self.dt = dt
        self.k = robot.k
        self.reset()

    def reset(self):
        self.tau = np.zeros(self.k)
        self.estimate = np.zeros(self.k)
        self.previous = None

    def outputs(self, q, eta):
        m, d = self.model, self.data
        v = self.S @ eta
        pin.forwardKinematics(m, d, q, v, np.zeros(m.nv))
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        R3 = d.oMf[self.base].rotation
        y1 = d.oMf[self.point].translation[:2]
        Phi_v = (pin.getFrameJacobian(m, d, self.point, LWA)[:2] @ self.S)[:, :2]
        drift1 = pin.getFrameClassicalAcceleration(m, d, self.point, LWA).linear[:2]
        r = d.oMf[self.ee].translation - d.oMf[self.base].translation
        y2 = (R3.T @ r)[:2] - self.o_star
        Phi_r = (R3.T @ pin.getFrameJacobian(m, d, self.ee, LWA)[:3, self.arm])[:2]
        omega = pin.getFrameVelocity(m, d, self.base, LWA).angular
        r_dot = pin.getFrameVelocity(m, d, self.ee, LWA).linear - pin.getFrameVelocity(m, d, self.base, LWA).linear
        r_ddot = (
            pin.getFrameClassicalAcceleration(m, d, self.ee, LWA).linear
            - pin.getFrameClassicalAcceleration(m, d, self.base, LWA).linear
        )
        drift2 = (R3.T @ (r_ddot - 2 * np.cross(omega, r_dot) + np.cross(omega, np.cross(omega, r))))[:2]
        for block in (Phi_v, Phi_r):
            if np.linalg.cond(block) > 1e6:
                raise RuntimeError("singular")
        Phi = np.zeros((4, 4))
        Phi[:2, :2], Phi[2:, 2:] = Phi_v, Phi_r
        return np.concatenate([y1, y2]), Phi, np.concatenate([drift1, drift2])

    def compute(self, t, q, eta):
        y, Phi, drift = self.outputs(q, eta)
        p, pv, pa = self.reference(t)
        yd, ydd, yddd = (np.concatenate([x, np.zeros(2)]) for x in (p, pv, pa))
        zeta = yddd - self.kd * (Phi @ eta - ydd) - self.kp * (y - yd)
        u = np.linalg.solve(Phi, zeta - drift)
        m, d = self.model, self.data
        v = self.S @ eta
        M = self.S.T @ pin.crba(m, d, q) @ self.S
        C = self.S.T @ pin.nonLinearEffects(m, d, q, v)
        momentum = M @ eta
        beta = self.S.T @ (pin.computeCoriolisMatrix(m, d, q, v).T @ v - pin.computeGeneralizedGravity(m, d, q))
        if self.previous is not None:
            p_prev, beta_prev = self.previous
            lumped = (momentum - p_prev) / self.dt - self.tau - 0.5 * (beta + beta_prev)
            self.estimate = self.estimate + self.blend * (lumped - self.estimate)
        self.previous = (momentum, beta)
        self.tau = M @ u + C - self.estimate
        return self.tau
