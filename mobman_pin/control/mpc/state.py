"""The optimal-control state x = (q, eta) of the reduced nonholonomic model, as crocoddyl's state.

x = (q (nq,), eta (k,)) lives on Pinocchio's configuration manifold of the
planar-root model times R^k; its tangent is dx = (dq (nv,), deta (k,)), with
q (+) dq = ``pin.integrate(model, q, dq)`` (dq[0:3] the root's body-frame
displacement (dx, dy [m], dphi [rad]) in B, then one tangent per joint in
Pinocchio's joint order) and eta (+) deta = eta + deta [rad/s]: the tangent
coordinates of :mod:`mobman_pin.model.derivatives` (docs/design.md, section
20). The Jacobians are Pinocchio's Lie-group Jacobians
(``dIntegrate``, ``dDifference``) on q and the identity on eta.
"""

from __future__ import annotations

import crocoddyl
import numpy as np
import pinocchio as pin

from ...model.robot import MobileManipulator


class ReducedState(crocoddyl.StateAbstract):
    """crocoddyl's state for x = (q, eta): nx = nq + k, ndx = nv + k.

    Args:
        robot: The controller's model (its planar-root Pinocchio model and k).
    """

    def __init__(self, robot: MobileManipulator):
        model = robot.model
        crocoddyl.StateAbstract.__init__(self, model.nq + robot.k, model.nv + robot.k)
        self.robot = robot
        self.model = model
        self.nq_, self.nv_, self.k = model.nq, model.nv, robot.k
        self._eye_k = np.eye(robot.k)

    def zero(self) -> np.ndarray:
        """The neutral configuration at rest."""
        return np.concatenate([pin.neutral(self.model), np.zeros(self.k)])

    def rand(self) -> np.ndarray:
        """A random configuration (within the joints' limits where they are
        finite) and eta ~ U(-1, 1) [rad/s]."""
        lower = np.where(np.isfinite(self.model.lowerPositionLimit), self.model.lowerPositionLimit, -np.pi)
        upper = np.where(np.isfinite(self.model.upperPositionLimit), self.model.upperPositionLimit, np.pi)
        q = pin.randomConfiguration(self.model, np.maximum(lower, -10.0), np.minimum(upper, 10.0))
        return np.concatenate([q, np.random.uniform(-1.0, 1.0, self.k)])

    def diff(self, x0: np.ndarray, x1: np.ndarray) -> np.ndarray:
        """x1 (-) x0: (difference(q0, q1), eta1 - eta0), the tangent at x0."""
        nq = self.nq_
        return np.concatenate([pin.difference(self.model, x0[:nq], x1[:nq]), x1[nq:] - x0[nq:]])

    def integrate(self, x: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """x (+) dx: (integrate(q, dq), eta + deta)."""
        nq, nv = self.nq_, self.nv_
        return np.concatenate([pin.integrate(self.model, x[:nq], dx[:nv]), x[nq:] + dx[nv:]])

    def Jdiff(self, x0, x1, firstsecond=crocoddyl.Jcomponent.both):
        """d (x1 (-) x0) / d x0 and / d x1 (``dDifference`` ARG0, ARG1 on q)."""
        nq, nv = self.nq_, self.nv_
        if firstsecond == crocoddyl.Jcomponent.both:
            return [self.Jdiff(x0, x1, crocoddyl.Jcomponent.first), self.Jdiff(x0, x1, crocoddyl.Jcomponent.second)]
        J = np.zeros((self.ndx, self.ndx))
        if firstsecond == crocoddyl.Jcomponent.first:
            J[:nv, :nv] = pin.dDifference(self.model, x0[:nq], x1[:nq], pin.ARG0)
            J[nv:, nv:] = -self._eye_k
        else:
            J[:nv, :nv] = pin.dDifference(self.model, x0[:nq], x1[:nq], pin.ARG1)
            J[nv:, nv:] = self._eye_k
        return J

    def Jintegrate(self, x, dx, firstsecond=crocoddyl.Jcomponent.both):
        """d (x (+) dx) / d x and / d dx (``dIntegrate`` ARG0, ARG1 on q)."""
        nq, nv = self.nq_, self.nv_
        if firstsecond == crocoddyl.Jcomponent.both:
            return [
                self.Jintegrate(x, dx, crocoddyl.Jcomponent.first),
                self.Jintegrate(x, dx, crocoddyl.Jcomponent.second),
            ]
        J = np.zeros((self.ndx, self.ndx))
        arg = pin.ARG0 if firstsecond == crocoddyl.Jcomponent.first else pin.ARG1
        J[:nv, :nv] = pin.dIntegrate(self.model, x[:nq], dx[:nv], arg)
        J[nv:, nv:] = self._eye_k
        return J

    def JintegrateTransport(self, x, dx, Jin, firstsecond):
        """Jin transported from the tangent at x (+) dx to the tangent at x
        (``dIntegrateTransport`` on q's rows)."""
        nq, nv = self.nq_, self.nv_
        arg = pin.ARG0 if firstsecond == crocoddyl.Jcomponent.first else pin.ARG1
        out = np.array(Jin, dtype=float, copy=True)
        out[:nv] = pin.dIntegrateTransport(self.model, x[:nq], dx[:nv], np.ascontiguousarray(Jin[:nv]), arg)
        return out
