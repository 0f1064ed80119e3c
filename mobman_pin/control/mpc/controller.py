"""The receding-horizon loop: a policy that solves the horizon at the update rate and follows the plan in between.

The job: :class:`MPCController`, a policy of the package's loop
(``policy(t, q, eta) -> ControlStep``, ``reset()``, ``observe_applied``):

- every 1 / ``update_rate`` seconds (the first sample included) it solves
  the horizon (:class:`~mobman_pin.control.mpc.problem.HorizonProblem`) from
  the measured state, warm-started from its previous solution shifted to the
  new start, and records CSQP's KKT residual, the constraints' largest
  violation, the dynamics' gaps, the iterations and the wall time of that
  solution (:attr:`MPCController.log`);
- at every control sample between two solutions it applies, by
  ``between_updates``:

  - ``"feedback"``: the plan's torque at the current node plus the solver's
    feedback gains on the deviation from the plan, tau = u_i - K_i (x (-) x_plan(t)),
    x_plan(t) interpolated between the node's states (q by ``pin.interpolate``,
    eta linearly), clipped to the torque box;
  - ``"decoupling"``: the plan's outputs, y_plan(t), Phi eta_plan and
    Phi etadot_plan + Phidot eta_plan (etadot_plan the node's Euler
    acceleration), as the reference of the decoupling law (eqs. 16-18, the
    scenario's gains and observer);

  either torque then passes the guard (:class:`~mobman_pin.control.mpc.guard.TorqueGuard`,
  ``guard = true``): the nearest torque within the box, each wheel's
  traction cone and the tip margin at the measured state (clipped to the
  box without it).

The solution is taken as instantaneous: the simulated time does not wait
for the solver (its wall time is recorded beside).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ...model.robot import MobileManipulator
from ..controller import DecouplingController, PDGains, Redundancy
from ..observer import DisturbanceObserver
from ..outputs import DecouplingOutputs
from ..policy import ControlStep
from ..references import ArmReference, HoldArm
from .guard import TorqueGuard
from .problem import HorizonProblem, Solution
from .settings import MPCSettings


@dataclass
class SolveLog:
    """One row per solution of a run: its time [s], CSQP's KKT residual,
    the constraints' largest violation, the dynamics' largest gap, the SQP
    iterations, the wall time [s] and whether CSQP met its tolerance."""

    t: list[float] = field(default_factory=list)
    kkt: list[float] = field(default_factory=list)
    violation: list[float] = field(default_factory=list)
    gaps: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    wall: list[float] = field(default_factory=list)
    converged: list[bool] = field(default_factory=list)

    def add(self, s: Solution) -> None:
        """Append solution ``s``."""
        self.t.append(s.t)
        self.kkt.append(s.kkt)
        self.violation.append(s.violation)
        self.gaps.append(s.gaps)
        self.iterations.append(s.iterations)
        self.wall.append(s.wall)
        self.converged.append(s.converged)

    def summary(self, guard: "TorqueGuard | None" = None) -> dict:
        """Solutions, max and median KKT residual, max violation, max gap,
        mean iterations, median and max wall time [s], share converged; with
        the ``guard``, the samples it projected and those it could not make feasible."""
        extra = {} if guard is None else {"guard_projected": guard.projected, "guard_infeasible": guard.infeasible}
        if not self.t:
            return {"solutions": 0, **extra}
        return {
            **extra,
            "solutions": len(self.t),
            "max_kkt": float(np.max(self.kkt)),
            "median_kkt": float(np.median(self.kkt)),
            "max_violation": float(np.max(self.violation)),
            "max_gap": float(np.max(self.gaps)),
            "mean_iterations": float(np.mean(self.iterations)),
            "median_wall_s": float(np.median(self.wall)),
            "max_wall_s": float(np.max(self.wall)),
            "converged_share": float(np.mean(self.converged)),
        }


class _PlanReference:
    """The plan's outputs as the decoupling law's references: y1's (p, v, a)
    when called with t, y2's with (t, rows), both from one evaluation per t."""

    def __init__(self, controller: "MPCController"):
        self.controller = controller
        self._t = math.nan
        self._value: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def _at(self, t: float):
        if t != self._t or self._value is None:
            q, eta, etadot = self.controller.plan_state(t)
            out = self.controller.outputs.evaluate(q, eta, check=False)
            self._value = (out.y, out.ydot, out.Phi @ etadot + out.phidot_eta)
            self._t = t
        return self._value

    def __call__(self, t: float, rows: int | None = None):
        y, v, a = self._at(t)
        if rows is None:
            return y[:2], v[:2], a[:2]
        return y[2:], v[2:], a[2:]


class MPCController:
    """Model-predictive control on the reduced dynamics (module docstring).

    Args:
        robot: The controller's nominal model.
        reference: y1's reference, ``reference(t) -> (p, v, a)``.
        outputs: The decoupling outputs (position rows).
        settings: The :class:`~mobman_pin.control.mpc.settings.MPCSettings`.
        dt_control: The control period [s].
        tau_bounds: (lo, hi) (k,) [N m]: the torque box, finite.
        velocity_limits: v_max (k,) [rad/s], inf where a joint has none.
        friction: The ground's mu of the traction cones [-].
        arm_reference: y2's reference; default :class:`HoldArm`.
        redundancy: A redundant arm's posture (th* by default).
        gains: The decoupling law's gains (``between_updates = "decoupling"``).
        observer: Its disturbance observer (None: PD).

    Attributes:
        log: The :class:`SolveLog` of the run so far.
        plan: The last :class:`~mobman_pin.control.mpc.problem.Solution`.
    """

    def __init__(
        self,
        robot: MobileManipulator,
        reference,
        outputs: DecouplingOutputs,
        settings: MPCSettings,
        dt_control: float,
        tau_bounds: tuple[np.ndarray, np.ndarray],
        velocity_limits: np.ndarray,
        friction: float,
        arm_reference: ArmReference | None = None,
        redundancy: Redundancy = Redundancy(),
        gains: PDGains = PDGains(),
        observer: DisturbanceObserver | None = None,
    ):
        self.robot, self.outputs, self.settings = robot, outputs, settings
        self.reference = reference
        self.arm_reference = HoldArm() if arm_reference is None else arm_reference
        self.dt_control = float(dt_control)
        self.period = settings.update_period(dt_control)
        self.tau_lo, self.tau_hi = (np.asarray(b, dtype=float) for b in tau_bounds)
        # the task's desired outputs: the decoupling law's own (y1 from the reference, y2 from the arm reference)
        self.task = DecouplingController(
            robot, reference, outputs=outputs, arm_reference=self.arm_reference, redundancy=redundancy
        )
        posture = self.task.posture
        self.problem = HorizonProblem(
            robot,
            outputs,
            settings,
            lambda t: self.task.desired(t)[0],
            (self.tau_lo, self.tau_hi),
            np.asarray(velocity_limits, dtype=float),
            friction,
            posture,
        )
        self.state = self.problem.state
        guarded = settings.guard and settings.constraints
        self.guard = (
            TorqueGuard(
                robot,
                friction,
                (self.tau_lo, self.tau_hi),
                np.asarray(velocity_limits, dtype=float),
                dt_control,
                self.problem.ground.layout,
            )
            if guarded
            else None
        )
        self.tracker: DecouplingController | None = None
        if settings.between_updates == "decoupling":
            plan = _PlanReference(self)
            self.tracker = DecouplingController(
                robot,
                plan,
                outputs=outputs,
                gains=PDGains(kp=gains.kp, kd=gains.kd),
                observer=observer,
                arm_reference=plan,
                redundancy=redundancy,
                dt_control=dt_control,
            )
        self.reset()

    def reset(self) -> None:
        """Forget the plan, the log, the held torque and the tracker's state."""
        self.problem.reset()
        self.plan: Solution | None = None
        self.log = SolveLog()
        self._tau = np.zeros(self.robot.k)
        self._next_solve = 0
        self._sample = 0
        if self.tracker is not None:
            self.tracker.reset()
        if self.guard is not None:
            self.guard.reset()

    def observe_applied(self, tau_applied: np.ndarray) -> None:
        """The torque [N m] that reaches the plant over the coming period."""
        self._tau = np.array(tau_applied, dtype=float)
        if self.tracker is not None:
            self.tracker.observe_applied(tau_applied)

    def plan_state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The plan's (q, eta, etadot) at time t [s]: q and eta interpolated
        between the nodes around t, etadot the node's Euler acceleration;
        the last node's beyond the horizon."""
        plan = self.plan
        assert plan is not None
        nq, dt, N = self.robot.model.nq, self.problem.dt, self.problem.N
        s = max(0.0, (t - plan.t) / dt)
        i = min(int(math.floor(s)), N - 1)
        frac = min(s - i, 1.0)
        x0, x1 = plan.xs[i], plan.xs[i + 1]
        q = pin.interpolate(self.robot.model, x0[:nq], x1[:nq], frac)
        eta = (1.0 - frac) * x0[nq:] + frac * x1[nq:]
        return q, eta, (x1[nq:] - x0[nq:]) / dt

    def solve(self, t: float, q: np.ndarray, eta: np.ndarray) -> Solution:
        """Solve the horizon from (q, eta) at t [s] and keep the solution as the plan."""
        solution = self.problem.solve(t, np.concatenate([q, eta]), self._tau)
        self.plan = solution
        self.log.add(solution)
        return solution

    def feedback_torque(self, t: float, q: np.ndarray, eta: np.ndarray) -> np.ndarray:
        """u_i - K_i (x (-) x_plan(t)) [N m] at the node i holding t (unclipped)."""
        plan = self.plan
        assert plan is not None
        i = min(int(math.floor(max(0.0, (t - plan.t) / self.problem.dt))), self.problem.N - 1)
        q_plan, eta_plan, _ = self.plan_state(t)
        dx = self.state.diff(np.concatenate([q_plan, eta_plan]), np.concatenate([q, eta]))
        return plan.us[i] - plan.K[i] @ dx

    def __call__(self, t: float, q: np.ndarray, eta: np.ndarray) -> ControlStep:
        """The torque of this sample: a new solution every ``period`` samples, the plan followed in between."""
        if self._sample >= self._next_solve:
            self.solve(t, q, eta)
            self._next_solve = self._sample + self.period
        self._sample += 1
        if self.tracker is None:
            tau = self.feedback_torque(t, q, eta)
        else:
            tau = self.tracker.compute(t, q, eta).tau
        tau = np.clip(tau, self.tau_lo, self.tau_hi) if self.guard is None else self.guard(q, eta, tau)
        out = self.outputs.evaluate(q, eta, check=False)
        yd = self.task.desired(t)[0]
        self._tau = tau
        return ControlStep(tau=tau, y=out.y, y_des=yd, ee_des=out.end_effector(yd, self.outputs.o_star_z))
