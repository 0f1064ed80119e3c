"""The nonlinear disturbance observer (eqs. 19-24), sampled at the control period.

The observer estimates the lumped disturbance d of eq. 4: external torques and
everything the controller's nominal model gets wrong. Its continuous form is

    d_hat' = L (d - d_hat),   so   eps' = -L eps   (eq. 23),

with L = diag(l_i) in [1/s] (eq. 24). Two realisations of "d" are offered,
both sampled every control period T with the exact discretisation of that
first-order filter (pole exp(-l_i T), gain gamma_i = 1 - exp(-l_i T)):

- ``"literal"``: eq. 20 as printed, d = M~ etadot + C~ - tau, with etadot
  measured as the backward difference of the measured eta over one period;
- ``"momentum"`` (default): the generalized-momentum observer. With
  p = M~ eta and the Lagrangian identity Mdot~ eta - C~ = S^T (C^T v - g),
  p' = tau + d + S^T (C^T v - g), so the disturbance over a period is
  d = (p_k - p_{k-1}) / T - tau_{k-1} - beta_avg: no acceleration is ever
  formed, and the estimation error still obeys eps' = -L eps.

Both can run as the paper's first-order filter (``order=1``), whose estimate
follows the true disturbance as L / (s + L), or as two identical cascaded
stages (``order=2``), a critically damped second-order Q-filter
L^2 / (s + L)^2: no overshoot, a step reached to 1 - (1 + l t) e^{-l t}, and a
high-frequency roll-off of 1/s more, which is what measurement noise needs
(docs/design.md, section 10, gives both transfer functions from the
disturbance and from velocity noise). Sampled, each stage is exact for a
step: with a = exp(-l T) the estimate is D_hat(z) / D(z) = [(1 - a) z / (z - a)]^order.

The paper's L = diag(0.02, 0.02, 0.1, 0.1) are gains per sample of a 1 kHz
observer; :func:`paper_observer_gains` reads them as 20, 20, 100, 100 1/s.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..common.validation import check_positive, choice, numbers
from ..exceptions import ParameterError
from ..model import paper
from ..model.robot import MobileManipulator

OBSERVER_FORMS = ("momentum", "literal")
OBSERVER_ORDERS = (1, 2)


def paper_observer_gains(dt: float = paper.CONTROL_PERIOD, n_arm: int = len(paper.ARM_JOINTS)) -> np.ndarray:
    """The paper's L read as rates in [1/s] at control period dt [s]: its
    per-sample gain for the wheels on both wheels, its arm gain on every one
    of the ``n_arm`` arm joints."""
    per_sample = [paper.OBSERVER_GAIN_PER_SAMPLE_WHEELS] * 2 + [paper.OBSERVER_GAIN_PER_SAMPLE_ARM] * n_arm
    return np.array(per_sample) / dt


def check_order(order) -> int:
    """The observer's order, 1 or 2, or ParameterError ``observer.order``."""
    if isinstance(order, bool) or order not in OBSERVER_ORDERS:
        raise ParameterError("observer.order", order, "expected 1 (first order) or 2 (two cascaded stages)")
    return int(order)


def check_observer_gains(gains, k: int, dt: float) -> np.ndarray:
    """L as a (k,) array in [1/s], or ParameterError ``observer.gains``.

    Every l_i must be > 0 and l_i dt <= 1: an observer faster than one sample
    would act on data it cannot have yet.
    """
    dt = check_positive("dt_control", dt, "must be a positive number of seconds")
    if isinstance(gains, np.ndarray):
        gains = gains.reshape(-1).tolist()
    values = numbers("observer.gains", gains)
    if len(values) != k:
        raise ParameterError("observer.gains", list(values), f"expected {k} numbers, one per joint")
    if not all(g > 0 for g in values):
        raise ParameterError("observer.gains", list(values), "every l_i must be > 0 [1/s]")
    if any(g * dt > 1.0 for g in values):
        raise ParameterError(
            "observer.gains",
            list(values),
            f"every l_i * dt_control must be <= 1 (l_i <= {1.0 / dt:g} 1/s at dt_control = {dt} s)",
        )
    return np.array(values)


class DisturbanceObserver:
    """Sampled nonlinear disturbance observer on the controller's nominal model.

    Args:
        robot: The nominal model the controller uses.
        gains: L = (l_1, ..., l_k) in [1/s], each > 0 and l_i dt <= 1 (an
            observer faster than one sample would act on data it cannot
            have yet).
        dt: Control period in [s].
        form: "momentum" (acceleration-free, default) or "literal" (eq. 20).
        order: 1 (the paper's first-order filter) or 2 (two cascaded stages).
    """

    def __init__(self, robot: MobileManipulator, gains, dt: float, form: str = "momentum", order: int = 1):
        choice("observer.form", form, OBSERVER_FORMS)
        check_order(order)
        gains = check_observer_gains(gains, robot.k, dt)
        self.order = order
        self.robot = robot
        self.gains = gains
        self.dt = float(dt)
        self.form = form
        self.blend = 1.0 - np.exp(-gains * dt)  # exact discretisation of eq. 23
        self._data = robot.model.createData()
        self._St = np.ascontiguousarray(robot.S.T)
        self._inv_dt = 1.0 / self.dt
        self.reset()

    def reset(self) -> None:
        """Forget the past: the next update only initialises."""
        self.estimate = np.zeros(self.robot.k)
        self._first_stage = np.zeros(self.robot.k)  # order 2: the first stage's output
        self._previous_momentum_term: np.ndarray | None = None  # p_{k-1} / T + beta_{k-1} / 2 ("momentum")
        self._previous_eta: np.ndarray | None = None  # eta_{k-1} ("literal")

    def _beta(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """S^T (C(q, v)^T v - g(q)) = Mdot~ eta - C~ [N m], with C(q, v) the
        Coriolis matrix of the full model."""
        model, data = self.robot.model, self._data
        coriolis_matrix = pin.computeCoriolisMatrix(model, data, q, v)
        g = pin.computeGeneralizedGravity(model, data, q)
        return self._St @ (v @ coriolis_matrix - g)

    def update(self, q, eta, M, C, tau_previous) -> np.ndarray:
        """New estimate d_hat (k,) [N m] from the state now and the torque
        held over the last period.

        Args:
            q, eta: The measured state at this sample.
            M, C: The nominal M~ and C~ at this state.
            tau_previous: The torque applied over the last period [N m].
        """
        if self.form == "momentum":
            # lumped d over the period = (p_k - p_k-1)/T - tau - (beta_k + beta_k-1)/2
            half_beta = 0.5 * self._beta(q, self.robot.S @ eta)
            scaled_p = (M @ eta) * self._inv_dt
            if self._previous_momentum_term is not None:
                self._filter(scaled_p - half_beta - self._previous_momentum_term - tau_previous)
            self._previous_momentum_term = scaled_p + half_beta
        else:
            if self._previous_eta is not None:
                etadot = (eta - self._previous_eta) * self._inv_dt
                self._filter(M @ etadot + C - tau_previous)  # eq. 19 with measured etadot
            self._previous_eta = eta.copy()
        return self.estimate

    def set_state(self, estimate: np.ndarray, first_stage: np.ndarray, previous: np.ndarray | None) -> None:
        """Take the state a run of the compiled core ended in: the estimate
        and first stage [N m] and the last sample's term (p / T + beta / 2
        [N m] of the momentum form, eta [rad/s] of the literal one; None
        before the first update)."""
        self.estimate, self._first_stage = np.array(estimate, dtype=float), np.array(first_stage, dtype=float)
        previous = None if previous is None else np.array(previous, dtype=float)
        if self.form == "momentum":
            self._previous_momentum_term = previous
        else:
            self._previous_eta = previous

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(estimate, first stage, the last sample's term or None): what
        :meth:`set_state` takes, copied."""
        previous = self._previous_momentum_term if self.form == "momentum" else self._previous_eta
        return self.estimate.copy(), self._first_stage.copy(), None if previous is None else previous.copy()

    def core_settings(self) -> dict:
        """This observer for the compiled core (:mod:`mobman_pin.compiled.bridge`), from a reset."""
        return {"momentum": self.form == "momentum", "order": self.order, "blend": self.blend, "inv_dt": self._inv_dt}

    def _filter(self, lumped: np.ndarray) -> None:
        """One sample of the Q-filter (eq. 23 discretised) on the lumped disturbance."""
        if self.order == 2:
            self._first_stage = self._first_stage + self.blend * (lumped - self._first_stage)
            lumped = self._first_stage
        self.estimate = self.estimate + self.blend * (lumped - self.estimate)
