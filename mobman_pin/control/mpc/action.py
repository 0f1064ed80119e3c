"""One node of the plan as a crocoddyl action model: the reduced dynamics' Euler step, its costs and constraints.

The job: ``calc`` and ``calcDiff`` of :class:`ReducedActionModel`, a
``crocoddyl.ActionModelAbstract`` on the state x = (q, eta)
(:class:`~mobman_pin.control.mpc.state.ReducedState`) with the control u =
tau [N m] (k,):

- dynamics: one symplectic Euler step of length dt of eq. 5,
  eta+ = eta + dt f(q, eta, tau), q+ = integrate(q, dt S eta+), and its
  ANALYTICAL Jacobians Fx, Fu (:func:`mobman_pin.model.derivatives.euler_step_derivatives`,
  docs/design.md, section 20);
- costs: :class:`~mobman_pin.control.mpc.costs.NodeCosts` (output tracking,
  velocity, posture, torque, torque difference), Gauss-Newton Hessians;
- inequality constraints g_lb <= g(x, u) <= g_ub, for mim-solvers' CSQP,
  in this order:

  1. the torque box lo <= tau <= hi (k rows; a running node's);
  2. the joint velocity limits -v_max <= eta_j <= v_max (the joints whose
     URDF limit is finite);
  3. the ground (:class:`~mobman_pin.control.mpc.ground.GroundConstraints`,
     a running node's): each wheel's traction cone at the ground's friction
     and each support's normal load above the tip margin, >= 0, at the
     node's own acceleration f(q, eta, tau).

  Each row is divided by its scale (``scale``: a torque's bound, a
  velocity's limit, the robot's weight m g [N] for the ground's rows), so
  that every row is of order one for CSQP's ADMM, whose penalty is one
  number for all rows; g_lb and g_ub are scaled alike.

A terminal node (``terminal=True``) has the terminal costs and the velocity
limits only. The model's per-node data (the desired outputs y_d, tau_g,
tau_prev) are attributes the receding-horizon loop sets before each solution.
"""

from __future__ import annotations

import crocoddyl
import numpy as np
import pinocchio as pin

from ...model.derivatives import euler_step_derivatives
from ...model.robot import MobileManipulator
from .costs import CostWeights, NodeCosts
from .ground import GroundConstraints
from .state import ReducedState


class ReducedActionModel(crocoddyl.ActionModelAbstract):
    """A node of the plan (module docstring).

    Args:
        state: The :class:`ReducedState` of ``robot``.
        robot: The controller's model.
        costs: The node's :class:`NodeCosts`.
        weights: Its :class:`CostWeights` (dt = the node's length for a running node, 1 for the terminal).
        dt: The Euler step [s] (a running node's length).
        tau_bounds: (lo, hi) [N m] (k,), finite; the torque box.
        velocity_limits: v_max (k,) [rad/s], inf where a joint has none.
        ground: The node's ground constraints, or None (no traction or tip rows).
        terminal: A terminal node: no dynamics, no torque, terminal costs.
        constrained: False leaves g empty (ng = 0): the same costs, no constraints.
    """

    def __init__(
        self,
        state: ReducedState,
        robot: MobileManipulator,
        costs: NodeCosts,
        weights: CostWeights,
        dt: float,
        tau_bounds: tuple[np.ndarray, np.ndarray],
        velocity_limits: np.ndarray,
        ground: GroundConstraints | None,
        terminal: bool = False,
        constrained: bool = True,
    ):
        k = robot.k
        self.limited = np.flatnonzero(np.isfinite(velocity_limits))
        self.n_tau = 0 if terminal else k
        self.n_vel = len(self.limited)
        self.ground = None if terminal else ground
        self.n_ground = 0 if self.ground is None else self.ground.n
        ng = (self.n_tau + self.n_vel + self.n_ground) if constrained else 0
        crocoddyl.ActionModelAbstract.__init__(self, state, k, 1, ng, 0, ng, 0)
        self.robot, self.costs, self.weights, self.dt = robot, costs, weights, float(dt)
        self.terminal, self.constrained = terminal, constrained
        self.nq, self.nv, self.k = robot.model.nq, robot.model.nv, k
        if ng:
            # each row scaled to order one for CSQP's ADMM (one penalty rho for every row): a torque by
            # its bound, a velocity by its limit, a ground row by the robot's weight m g
            weight = pin.computeTotalMass(robot.model) * float(np.linalg.norm(robot.model.gravity.linear))
            tau_scale = np.maximum(np.abs(tau_bounds[0]), np.abs(tau_bounds[1]))[: self.n_tau]
            self.scale = 1.0 / np.concatenate(
                [tau_scale, velocity_limits[self.limited], np.full(self.n_ground, weight)]
            )
            lower = np.concatenate(
                [tau_bounds[0][: self.n_tau], -velocity_limits[self.limited], np.zeros(self.n_ground)]
            )
            upper = np.concatenate(
                [tau_bounds[1][: self.n_tau], velocity_limits[self.limited], np.full(self.n_ground, np.inf)]
            )
            self.g_lb, self.g_ub = self.scale * lower, self.scale * upper
        self.y_des = np.zeros(costs.p)
        self.tau_g = np.zeros(k)
        self.tau_prev = np.zeros(k)
        self.pin_data = robot.create_data()

    def createData(self):
        """The node's data (crocoddyl's, with the model's own arrays)."""
        return crocoddyl.ActionDataAbstract(self)

    # ------------------------------------------------------------------ evaluation
    def _split(self, x):
        x = np.asarray(x, dtype=float)
        return x[: self.nq], x[self.nq :]

    def calc(self, data, x, u=None):
        """xnext, the cost and g at (x, u) (u None or the terminal node: no step, no torque)."""
        q, eta = self._split(x)
        if self.terminal or u is None:
            data.xnext[:] = x
            data.cost, _ = self.costs.evaluate(q, eta, None, self.y_des, self.tau_g, self.tau_prev, self.weights, False)
            if self.ng:
                data.g[:] = self._constraints(q, eta, None, None, False)[0]
            return
        u = np.asarray(u, dtype=float)
        step = self.robot.state_derivative(q, eta, u, self.pin_data)
        etadot = step[self.nv :]
        eta_next = eta + self.dt * etadot
        data.xnext[: self.nq] = pin.integrate(self.robot.model, q, self.dt * (self.robot.S @ eta_next))
        data.xnext[self.nq :] = eta_next
        data.cost, _ = self.costs.evaluate(q, eta, u, self.y_des, self.tau_g, self.tau_prev, self.weights, False)
        if self.ng:
            data.g[:] = self._constraints(q, eta, u, etadot, False)[0]

    def calcDiff(self, data, x, u=None):
        """Fx, Fu (analytical), the cost's gradient and Gauss-Newton Hessian, Gx, Gu at (x, u)."""
        q, eta = self._split(x)
        terminal = self.terminal or u is None
        tau = None if terminal else np.asarray(u, dtype=float)
        _, (Lx, Lu, Lxx, Luu, Lxu) = self.costs.evaluate(
            q, eta, tau, self.y_des, self.tau_g, self.tau_prev, self.weights, True
        )
        data.Lx[:] = Lx
        data.Lxx[:, :] = Lxx
        if terminal:
            if self.ng:
                _, Gx, _ = self._constraints(q, eta, None, None, True)
                data.Gx[:, :] = Gx
            return
        step = euler_step_derivatives(self.robot, q, eta, tau, self.dt, data=self.pin_data, check=False)
        data.Fx[:, :] = step.Fx
        data.Fu[:, :] = step.Fu
        data.Lu[:] = Lu
        data.Luu[:, :] = Luu
        data.Lxu[:, :] = Lxu
        if self.ng:
            _, Gx, Gu = self._constraints(q, eta, tau, step.dynamics, True)
            data.Gx[:, :] = Gx
            data.Gu[:, :] = Gu

    def _constraints(self, q, eta, tau, dynamics, jacobian: bool):
        """(g, Gx, Gu): the torque box, the velocity limits, the ground (module docstring).
        ``dynamics`` is etadot (k,) for the values, the :class:`ReducedDerivatives` for the Jacobians."""
        ndx, k, nv = self.state.ndx, self.k, self.nv
        g = np.empty(self.ng)
        Gx = np.zeros((self.ng if jacobian else 0, ndx))
        Gu = np.zeros((self.ng if jacobian else 0, k))
        row = 0
        if self.n_tau:
            g[:k] = tau
            if jacobian:
                Gu[:k] = np.eye(k)
            row = k
        if self.n_vel:
            g[row : row + self.n_vel] = eta[self.limited]
            if jacobian:
                Gx[np.arange(row, row + self.n_vel), nv + self.limited] = 1.0
            row += self.n_vel
        if self.n_ground:
            ground = self.ground
            assert ground is not None
            if not jacobian:
                w = ground.wrench(q, eta, dynamics)
                g[row:], _ = ground.evaluate(w)
            else:
                f = dynamics
                w, W_q, W_eta, W_a = ground.wrench_derivatives(q, eta, f.etadot)
                values, G_w = ground.evaluate(w, jacobian=True)
                g[row:] = values
                dw_dx = np.hstack([W_q + W_a @ f.detadot_dq, W_eta + W_a @ f.detadot_deta])
                Gx[row:] = G_w @ dw_dx
                Gu[row:] = G_w @ (W_a @ f.detadot_dtau)
        g *= self.scale
        if jacobian:
            Gx *= self.scale[:, None]
            Gu *= self.scale[:, None]
        return g, Gx, Gu
