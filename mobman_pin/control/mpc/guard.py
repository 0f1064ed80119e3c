"""The 1 kHz guard between two solutions: the torque projected onto the ground's limits at the measured state.

The job: the plan holds its constraints at its nodes only (every node_dt),
and only as well as its solver converged; between two nodes the state
moves, and the feedback gains add their own torque. At each control sample
:class:`TorqueGuard` returns the torque nearest the plan's (in the 2-norm)
that satisfies, at the measured state (q, eta) and the nominal model's
acceleration under it,

    lo <= tau <= hi,      g(q, eta, tau) >= 0

with g the ground rows of :class:`~mobman_pin.control.mpc.ground.GroundConstraints`
at the guard's own, thinner margins: each wheel's traction cone at
:data:`FRICTION_SHARE` of mu, each support's load above :data:`LOAD_MARGIN`
(the plan keeps the wider ones of its settings; the guard's are the
plant's limits less what one control period and the model's rounding move),
and each joint's velocity one control period T later within
:data:`VELOCITY_SHARE` of its limit, |eta + T M~^-1 (tau - C~)| <= v_max. At fixed (q, eta) the ground's wrench
is affine in tau,

    w(tau) = w(tau_0) + X T_a P S M~^-1 (tau - tau_0)

(T_a the free-flyer twin's inertia rows of the root, P S the reduced
velocity's embedding, X the move to O; ground.py's notation), so the loads
are affine in tau and only the cones' norm is not: g is linearised at the
plan's torque and the QP (proxsuite, dense, k variables) solved; a second
linearisation at its solution follows when the first leaves a row violated
by more than :data:`TOLERANCE`. When g(tau_0) >= 0 and tau_0 is in the box,
tau_0 is returned untouched (no QP).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...model.robot import MobileManipulator
from ...model.supports import SupportLayout
from .ground import GroundConstraints

#: The violation [N] of a ground row under which the projection is taken as done.
TOLERANCE: float = 1e-6

#: The share of the ground's mu the guard's traction cones allow [-].
FRICTION_SHARE: float = 0.95

#: The smallest normal load the guard allows a support [N].
LOAD_MARGIN: float = 1.0

#: proxsuite's absolute tolerance and its outer and inner iterations: an
#: infeasible projection (a state no torque brings within every row) stops
#: there instead of at proxsuite's 10,000 iterations.
QP_TOLERANCE: float = 1e-8
QP_ITERATIONS: int = 100

#: The share of each velocity limit the guard allows one period on [-].
VELOCITY_SHARE: float = 0.98


class TorqueGuard:
    """The projection of the module's docstring.

    Args:
        robot: The controller's nominal model.
        friction: The ground's mu [-].
        tau_bounds: (lo, hi) (k,) [N m].
        velocity_limits: v_max (k,) [rad/s], inf where a joint has none.
        dt: The control period T [s].
        layout: The robot's supports (None: read from it).

    Attributes:
        projected: Samples whose torque the guard changed.
        infeasible: Samples at which no torque met every row (the QP's
            answer, clipped to the box, was applied).
    """

    def __init__(
        self,
        robot: MobileManipulator,
        friction: float,
        tau_bounds: tuple[np.ndarray, np.ndarray],
        velocity_limits: np.ndarray,
        dt: float,
        layout: SupportLayout | None = None,
    ):
        import proxsuite

        self.robot = robot
        self.ground = GroundConstraints(robot, FRICTION_SHARE * friction, LOAD_MARGIN, layout)
        self.lo, self.hi = (np.asarray(b, dtype=float) for b in tau_bounds)
        self.limited = np.flatnonzero(np.isfinite(velocity_limits))
        self.v_max = VELOCITY_SHARE * np.asarray(velocity_limits, dtype=float)[self.limited]
        self.dt = float(dt)
        self._data = robot.create_data()
        self._proxsuite = proxsuite
        self.projected = 0
        self.infeasible = 0

    def reset(self) -> None:
        """Zero the counts."""
        self.projected = self.infeasible = 0

    def _rows(self, q, eta, tau, M_inv, C) -> np.ndarray:
        """g (the ground's rows, then v_max -+ the velocities one period on) at tau."""
        etadot = M_inv @ (tau - C)
        g, _ = self.ground.evaluate(self.ground.wrench(q, eta, etadot))
        v = (eta + self.dt * etadot)[self.limited]
        return np.concatenate([g, self.v_max - v, self.v_max + v])

    def _linearised(self, q, eta, tau, M_inv, C):
        """(g, dg/dtau) at tau (:meth:`_rows`)."""
        ground = self.ground
        etadot = M_inv @ (tau - C)
        w = ground.wrench(q, eta, etadot)
        g, G_w = ground.evaluate(w, jacobian=True)
        assert G_w is not None
        v = (eta + self.dt * etadot)[self.limited]
        dv = self.dt * M_inv[self.limited]
        twin, data = ground.twin, ground.twin_data
        M = pin.crba(twin, data, ground.lift(q))
        block = M[:6, :6]  # crba fills the upper triangle
        rows = np.hstack([np.triu(block) + np.triu(block, 1).T, M[:6, 6:]])
        dw_dtau = ground.X @ (rows @ ground.PS) @ M_inv
        return np.concatenate([g, self.v_max - v, self.v_max + v]), np.vstack([G_w @ dw_dtau, -dv, dv])

    def __call__(self, q: np.ndarray, eta: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """The guarded torque (k,) [N m] for the desired ``tau`` at (q, eta)."""
        tau = np.asarray(tau, dtype=float)
        M, C = self.robot.mass_and_bias(q, eta, self._data)
        M_inv = np.linalg.inv(M)
        g = self._rows(q, eta, tau, M_inv, C)
        inside = bool(np.all(tau >= self.lo) and np.all(tau <= self.hi))
        if inside and np.all(g >= 0.0):
            return tau
        self.projected += 1
        point = np.clip(tau, self.lo, self.hi)
        feasible = False
        for _ in range(3):
            g0, G = self._linearised(q, eta, point, M_inv, C)
            feasible = bool(np.all(g0 >= -TOLERANCE))
            if feasible:
                break
            point = np.clip(self._project(tau, point, g0, G), self.lo, self.hi)
        if not feasible:
            self.infeasible += 1
        return point

    def _project(self, target, point, g0, G) -> np.ndarray:
        """argmin ||tau - target||^2 s.t. g0 + G (tau - point) >= 0, lo <= tau <= hi."""
        k = len(target)
        dense = self._proxsuite.proxqp.dense
        C = np.vstack([G, np.eye(k)])
        lower = np.concatenate([G @ point - g0, self.lo])
        upper = np.concatenate([np.full(len(g0), 1e20), self.hi])
        qp = dense.QP(k, 0, len(C))
        qp.settings.eps_abs = QP_TOLERANCE
        qp.settings.max_iter = QP_ITERATIONS
        qp.settings.max_iter_in = QP_ITERATIONS
        qp.settings.verbose = False
        qp.init(np.eye(k), -target, None, None, C, lower, upper)
        qp.solve()
        x = np.asarray(qp.results.x, dtype=float)
        return x if np.all(np.isfinite(x)) else point
