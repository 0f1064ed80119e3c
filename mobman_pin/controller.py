"""The input-output decoupling controller with a PD outer loop (eqs. 16-18).

Per sample:

    zeta = yd'' - Kd (ydot - yd') - Kp (y - yd)          (eq. 18)
    u    = Phi^-1 (zeta - Phidot eta)                    (eqs. 16-17)
    tau  = E~^-1 (M~ u + C~ - F~ d_hat)                  (computed torque)

on the controller's own nominal model (E~ = F~ = I in eta coordinates). With
no observer (PD) d_hat = 0; with one (PD-DOB) d_hat comes from it, fed with
the torque that reached the plant over the last period: the simulator reports
it through :meth:`DecouplingController.observe_applied` (saturated and lagged
when actuators are modelled; the commanded torque otherwise).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import paper
from .exceptions import ParameterError
from .model import MobileManipulator
from .observer import DisturbanceObserver
from .outputs import DecouplingOutputs
from .policy import ControlStep
from .validation import choice, number, numbers


@dataclass(frozen=True)
class PDGains:
    """PD gains of eq. 18, one per output or one for all.

    Attributes:
        kp: Proportional gain(s) in [1/s^2]; the paper's 100.
        kd: Derivative gain(s) in [1/s]; the paper's 70.
    """

    kp: float | tuple[float, ...] = paper.KP
    kd: float | tuple[float, ...] = paper.KD

    def __post_init__(self):
        for name in ("kp", "kd"):
            value = getattr(self, name)
            key = f"controller.{name}"
            checked = (
                numbers(key, value, positive=True)
                if isinstance(value, (list, tuple, np.ndarray))
                else number(key, value, positive=True)
            )
            object.__setattr__(self, name, checked)

    def vectors(self, p: int) -> tuple[np.ndarray, np.ndarray]:
        """(Kp, Kd) as (p,) vectors.

        Raises:
            ParameterError: A gain with neither 1 nor p entries.
        """
        out = []
        for name in ("kp", "kd"):
            array = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            if array.size not in (1, p):
                raise ParameterError(f"controller.{name}", getattr(self, name), f"expected one number or {p}")
            out.append(np.broadcast_to(array, (p,)).copy())
        return out[0], out[1]


class DecouplingController:
    """PD (observer None) or PD-DOB decoupling controller.

    Args:
        robot: The controller's nominal model.
        reference: y1 reference, ``reference(t) -> (p, v, a)``; y2 is held at 0.
        outputs: The outputs y; built from ``theta_start`` if None.
        gains: PD gains.
        observer: A disturbance observer, or None for plain PD.
        theta_start: Initial arm angles, where th* is searched from.
        observer_torque: "applied" (default): the observer uses the torque
            that reached the plant; "commanded": the controller's own command
            (wrong under saturation; kept to show why).
    """

    def __init__(
        self,
        robot: MobileManipulator,
        reference,
        outputs: DecouplingOutputs | None = None,
        gains: PDGains = PDGains(),
        observer: DisturbanceObserver | None = None,
        theta_start=None,
        observer_torque: str = "applied",
    ):
        self.robot = robot
        self.reference = reference
        if outputs is None:
            if theta_start is None:
                raise ParameterError("theta_start", None, "is needed to find th* when outputs is None")
            outputs = DecouplingOutputs(robot, np.asarray(theta_start, dtype=float))
        self.outputs = outputs
        self.kp, self.kd = gains.vectors(outputs.p)
        self.observer = observer
        self.observer_torque = choice("observer_torque", observer_torque, ("applied", "commanded"))
        self._data = robot.create_data()  # the controller's own, for M~ and C~
        self._tau = np.zeros(robot.k)  # the torque over the last period, for the observer

    def reset(self) -> None:
        """Restart: forget the last torque and the observer's state."""
        self._tau = np.zeros(self.robot.k)
        if self.observer is not None:
            self.observer.reset()

    def desired(self, t: float):
        """(yd, yd', yd'') of all outputs at time t [s]; y2 is held at 0."""
        p, v, a = self.reference(t)
        yd, yd_dot, yd_ddot = np.zeros(self.outputs.p), np.zeros(self.outputs.p), np.zeros(self.outputs.p)
        yd[:2], yd_dot[:2], yd_ddot[:2] = p, v, a
        return yd, yd_dot, yd_ddot

    def compute(self, t: float, q: np.ndarray, eta: np.ndarray) -> ControlStep:
        """The torque to hold until the next sample, with the signals behind it."""
        out = self.outputs.evaluate(q, eta)
        yd, yd_dot, yd_ddot = self.desired(t)
        zeta = yd_ddot - self.kd * (out.ydot - yd_dot) - self.kp * (out.y - yd)  # eq. 18
        u = solve_block_diagonal(out.blocks, zeta - out.phidot_eta)  # eqs. 16-17
        M, C = self.robot.mass_and_bias(q, eta, self._data)
        tau = M @ u + C
        d_hat = None
        if self.observer is not None:
            d_hat = self.observer.update(q, eta, M, C, self._tau)
            tau -= d_hat
        self._tau = tau  # replaced by the applied torque when the simulator reports it
        return ControlStep(tau=tau, y=out.y, y_des=yd, ee_des=out.end_effector(yd), d_hat=d_hat)

    __call__ = compute

    def observe_applied(self, tau_applied: np.ndarray) -> None:
        """The torque [N m] that reaches the plant over the coming period."""
        if self.observer_torque == "applied":
            self._tau = tau_applied


def solve_block_diagonal(blocks: tuple, rhs: np.ndarray) -> np.ndarray:
    """Phi^-1 rhs for Phi = blockdiag(Phi_v (2x2), Phi_r), eq. 17."""
    Phi_v, Phi_r = blocks
    u = np.empty(len(rhs))
    u[:2] = solve2(Phi_v, rhs[:2])
    u[2:] = solve2(Phi_r, rhs[2:]) if Phi_r.shape == (2, 2) else np.linalg.solve(Phi_r, rhs[2:])
    return u


def solve2(A: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """A^-1 b for a 2x2 A (Cramer's rule; A is known to be well conditioned)."""
    (a11, a12), (a21, a22) = A.tolist()
    b1, b2 = b.tolist()
    det = a11 * a22 - a12 * a21
    return (a22 * b1 - a12 * b2) / det, (a11 * b2 - a21 * b1) / det
