"""The horizon: N running nodes and a terminal one, their references, and one constrained solution.

The job: build the shooting problem of docs/design.md, section 22 for one
robot (:class:`HorizonProblem`), set its references at each update (the
desired outputs at the nodes' times, the gravity torque of the measured
state, the previous solution's torques), warm-start it from the previous
solution shifted to the new start, solve it with mim-solvers' CSQP (SQP
with an ADMM QP that holds the inequalities), and report how well it solved:
the KKT residual CSQP measures (the inf-norm of the Lagrangian's gradient,
the dynamics' gaps and the constraints' violation) and the constraints'
largest violation over the nodes, recomputed here from the nodes' data.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable

import crocoddyl
import mim_solvers
import numpy as np

from ...model.robot import MobileManipulator
from ..outputs import DecouplingOutputs
from .action import ReducedActionModel
from .costs import CostWeights, NodeCosts
from .ground import GroundConstraints
from .settings import MPCSettings
from .state import ReducedState

#: CSQP's merit penalty on the dynamics' gaps and the constraints' violation (both mu_dynamic and mu_constraint).
MERIT_PENALTY: float = 100.0

#: CSQP's termination tolerance on its KKT residual (inf-norm, in the units of the Lagrangian's gradient).
TOLERANCE: float = 1e-4


@dataclass
class Solution:
    """One solution of the horizon.

    Attributes:
        t: Its start [s] (the measured state's time).
        xs: The planned states (N + 1, nx).
        us: The planned torques (N, k) [N m].
        K: The feedback gains (N, k, ndx): du = -K dx (crocoddyl's sign).
        kkt: CSQP's KKT residual (inf-norm) at the returned iterate.
        violation: The largest constraint violation over the nodes [in each row's unit].
        gaps: The dynamics' largest gap (inf-norm of the defects) [tangent units].
        iterations: SQP iterations taken.
        wall: Wall time of the solution [s].
        converged: Whether CSQP met its termination tolerance.
    """

    t: float
    xs: np.ndarray
    us: np.ndarray
    K: np.ndarray
    kkt: float
    violation: float
    gaps: float
    iterations: int
    wall: float
    converged: bool


class HorizonProblem:
    """The receding-horizon problem of one robot.

    Args:
        robot: The controller's model.
        outputs: Its decoupling outputs (position rows).
        settings: The MPC settings.
        desired: ``desired(t) -> y_d (p,)``, the outputs' reference at time t [s].
        tau_bounds: (lo, hi) (k,) [N m], finite.
        velocity_limits: v_max (k,) [rad/s] (inf: none); the plan allows ``settings.velocity_share`` of it.
        friction: The ground's mu [-]; the traction cones allow ``settings.friction_share`` of it.
        posture: The redundant arm's posture [rad] (n_arm,) (ignored when the arm is not redundant).
    """

    def __init__(
        self,
        robot: MobileManipulator,
        outputs: DecouplingOutputs,
        settings: MPCSettings,
        desired: Callable[[float], np.ndarray],
        tau_bounds: tuple[np.ndarray, np.ndarray],
        velocity_limits: np.ndarray,
        friction: float,
        posture: np.ndarray,
    ):
        self.robot, self.settings, self.desired = robot, settings, desired
        self.N, self.dt = settings.nodes, settings.node_dt
        self.state = ReducedState(robot)
        posture_weight = 0.0 if outputs.square else settings.posture
        self.costs = NodeCosts(robot, outputs, posture)
        self.ground = GroundConstraints(robot, settings.friction_share * friction, settings.tip_margin)
        running = CostWeights(
            settings.tracking, settings.velocity, posture_weight, settings.torque, settings.torque_difference, self.dt
        )
        terminal = CostWeights(settings.tracking_terminal, settings.velocity_terminal, posture_weight, 0.0, 0.0, 1.0)
        velocity_limits = settings.velocity_share * np.asarray(velocity_limits, dtype=float)
        common: dict[str, Any] = dict(
            tau_bounds=tau_bounds, velocity_limits=velocity_limits, constrained=settings.constraints
        )
        self.running = [
            ReducedActionModel(self.state, robot, self.costs, running, self.dt, ground=self.ground, **common)
            for _ in range(self.N)
        ]
        self.terminal = ReducedActionModel(
            self.state, robot, self.costs, terminal, self.dt, ground=None, terminal=True, **common
        )
        self.problem = crocoddyl.ShootingProblem(self.state.zero(), self.running, self.terminal)
        self.last: Solution | None = None
        self.reset()
        self.tau_bounds = tau_bounds
        self._data = robot.create_data()

    def reset(self) -> None:
        """A new solver (its multipliers, penalties and regularisation
        forgotten) and no previous solution: the next solve starts cold."""
        settings = self.settings
        self.solver = mim_solvers.SolverCSQP(self.problem)
        self.solver.max_qp_iters = settings.qp_iterations
        self.solver.with_callbacks = False
        self.solver.use_filter_line_search = False  # the merit function's line search: the filter's diverged here
        # the merit's penalties on the gaps and the (scaled) constraints: CSQP's 10 stops its line search early
        self.solver.mu_dynamic = self.solver.mu_constraint = MERIT_PENALTY
        self.solver.termination_tolerance = TOLERANCE
        self.last = None

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """tau_g (k,) [N m]: C~(q, 0), the torque that holds q at rest against gravity (eq. 4 at eta = 0)."""
        return self.robot.mass_and_bias(q, np.zeros(self.robot.k), self._data)[1]

    def set_references(self, t: float, x0: np.ndarray, tau_now: np.ndarray) -> None:
        """The nodes' references for a solution starting at t [s] from x0:
        y_d at t + i dt (node i, the terminal at t + N dt), tau_g at x0's q,
        tau_prev the previous solution's torque at node i's time (tau_now,
        the torque held now, where it has none)."""
        q0 = x0[: self.robot.model.nq]
        tau_g = self.gravity_torque(q0)
        previous = self._shifted_controls(t, tau_now)
        for i, model in enumerate(self.running):
            model.y_des = self.desired(t + i * self.dt)
            model.tau_g = tau_g
            model.tau_prev = tau_now if i == 0 else previous[i]
        self.terminal.y_des = self.desired(t + self.N * self.dt)
        self.terminal.tau_g = tau_g

    def _shifted_controls(self, t: float, tau_now: np.ndarray) -> np.ndarray:
        """The previous solution's torques at the new nodes' times (N, k),
        its last torque beyond its horizon; tau_now everywhere without one."""
        if self.last is None:
            return np.tile(tau_now, (self.N, 1))
        shift = (t - self.last.t) / self.dt
        index = np.clip(np.round(np.arange(self.N) + shift).astype(int), 0, self.N - 1)
        return self.last.us[index]

    def warm_start(self, t: float, x0: np.ndarray, tau_now: np.ndarray) -> tuple[list, list]:
        """(xs, us) to start CSQP from: the previous solution shifted to t
        (its nodes at the new times, the last node repeated beyond its
        horizon) with x0 first; without one, x0 held and the gravity torque."""
        if self.last is None:
            tau_g = self.gravity_torque(x0[: self.robot.model.nq])
            return [x0.copy() for _ in range(self.N + 1)], [tau_g.copy() for _ in range(self.N)]
        shift = (t - self.last.t) / self.dt
        index = np.clip(np.round(np.arange(self.N + 1) + shift).astype(int), 0, self.N)
        xs = [self.last.xs[i].copy() for i in index]
        xs[0] = x0.copy()
        us = list(self._shifted_controls(t, tau_now))
        return xs, us

    def solve(self, t: float, x0: np.ndarray, tau_now: np.ndarray, iterations: int | None = None) -> Solution:
        """Solve the horizon from x0 (q, eta) at time t [s], the torque tau_now [N m] held now."""
        x0 = np.asarray(x0, dtype=float)
        self.problem.x0 = x0
        self.set_references(t, x0, tau_now)
        xs, us = self.warm_start(t, x0, tau_now)
        start = time.perf_counter()
        if iterations is None:
            iterations = self.settings.iterations if self.last is not None else self.settings.start_iterations
        converged = self.solver.solve(xs, us, iterations, False)
        wall = time.perf_counter() - start
        solution = Solution(
            t=t,
            xs=np.array(self.solver.xs),
            us=np.array(self.solver.us),
            K=np.array(self.solver.K),
            kkt=float(self.solver.KKT),
            violation=self.violation(),
            gaps=float(max(np.abs(np.asarray(f)).max() for f in self.solver.fs)),
            iterations=int(self.solver.iter),
            wall=wall,
            converged=bool(converged),
        )
        self.last = solution
        return solution

    def violation(self) -> float:
        """The constraints' largest violation max(g_lb - g, g - g_ub, 0) over
        the nodes at the solver's iterate (computed afresh by each node's calc)."""
        worst = 0.0
        datas = list(self.problem.runningDatas) + [self.problem.terminalData]
        models = [*self.running, self.terminal]
        xs, us = self.solver.xs, self.solver.us
        for i, (model, data) in enumerate(zip(models, datas)):
            if not model.ng:
                continue
            if i < self.N:
                model.calc(data, xs[i], us[i])
            else:
                model.calc(data, xs[i])
            g = np.asarray(data.g)
            below, above = np.max(np.maximum(model.g_lb - g, 0.0)), np.max(np.maximum(g - model.g_ub, 0.0))
            worst = max(worst, float(below), float(above))
        return worst
