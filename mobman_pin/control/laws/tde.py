"""Time-delay estimation / time-delay control (``controller.law = "tde"``).

The robot's joint-space dynamics, whatever the model gets wrong, are written
with a constant diagonal inertia M_bar (k, k) [kg m^2] of one's choosing:

    tau = M_bar etadot + H,     H = (M(q) - M_bar) etadot + C(q, eta) + d   [N m]

H lumps everything else and is estimated from one sample back, where the
applied torque and the acceleration are known (K. Youcef-Toumi and O. Ito,
"A time delay controller for systems with unknown dynamics", ASME J. Dyn.
Syst. Meas. Control 112(1), 1990; T. C. Hsia and L. S. Gao, "Robot manipulator
control using decentralized linear time-invariant time-delayed joint
controllers", IEEE ICRA 1990; a later form for manipulators: M. Jin, S. H. Kang,
P. H. Chang and J. Lee, "Robust control of robot manipulators using
inclusive and enhanced time delay control", IEEE/ASME Trans. Mechatronics
22(5), 2017):

    H_hat(k)  = tau_applied(k-1) - M_bar etadot_hat(k-1),
    etadot_hat(k-1) = (eta(k) - eta(k-1)) / T        (the backward difference)
    tau(k)    = M_bar u + H_hat(k),

with u from the decoupling controller's outputs (u = Phi^-1 (zeta - Phidot
eta), eqs. 16-17; the dynamically consistent inverse weighted with M_bar for
a redundant arm) and the paper's PD outer loop zeta = yd'' - Kd e' - Kp e
(eq. 18; kp, kd apply). On any plant, etadot = u - M_bar^-1 (H - H_hat):
the loop is the PD's up to the estimation error H(k) - H(k-1) = O(T) (the
delay). The closed loop is stable for small T when ||I - M^-1 M_bar|| < 1
(Youcef-Toumi and Ito's condition: M_bar at most twice M in the sense of
that norm; a smaller M_bar trades the delay's error for less noise, since the
difference etadot_hat carries the encoders' noise times M_bar / T).

M_bar: ``m_bar`` [kg m^2] (one for all joints or one per joint, each > 0),
or by default the rule

    M_bar = s mu D,   D = diag M~,   mu = lambda_min(D^-1/2 M~ D^-1/2),

M~ the nominal inertia at the first sample (the initial state) and s =
``m_bar_scale`` (:data:`M_BAR_SCALE`). M^-1 M_bar is similar to the
symmetric s mu D^1/2 M^-1 D^1/2, whose eigenvalues lie in (0, s]: the
spectral radius of I - M^-1 M_bar is below 1 exactly when s < 2 (M_bar <
2 M) at that state. The diagonal of M~ itself (s mu = 1) breaks the
condition on both shipped robots (M~ is far from diagonal: the wheels
couple through the base), and M changes along a run, so the scale keeps a
margin below 1; docs/design.md, section 18, has the spectral radii measured
on both robots, the sweep behind the default and what s = 1 gives.
At the first sample there is no previous eta: H_hat = C~ (the nominal bias), so the
first torque is the decoupling law's with M_bar in place of M~.

State: (started, eta(k-1) (k,), M_bar's diagonal (k,)): 1 + 2 k numbers.
"""

from __future__ import annotations

import numpy as np

from ...common.validation import check_positive
from ...exceptions import ParameterError
from ...model import paper
from .base import Knob, LawEntry, OuterLoop, checked_state, control_period, joints, law_gains

KIND = "tde"

#: The default scale s of the rule M_bar = s mu diag M~ at the initial state [-]
#: (a margin for M changing along the run; design section 18).
M_BAR_SCALE: float = 0.15

#: The rule's scale is below this [-]: the stated condition s < 2 (the
#: spectral radius of I - M^-1 M_bar below 1 at the initial state,
#: Youcef-Toumi and Ito's), checked as PID's ki is by Routh.
M_BAR_SCALE_LIMIT: float = 2.0

#: The ``[controller]`` keys of this law, with their defaults (None: the rule).
KEYS: dict[str, float | None] = {"m_bar": None, "m_bar_scale": M_BAR_SCALE}


def rule(M: np.ndarray, scale: float) -> np.ndarray:
    """M_bar's diagonal (k,) [kg m^2] by the rule: scale mu diag M, mu the
    smallest eigenvalue of D^-1/2 M D^-1/2 (D = diag M; M (k, k) symmetric
    positive definite)."""
    d = np.diag(M).copy()
    mu = float(np.linalg.eigvalsh(M / np.sqrt(np.outer(d, d)))[0])
    return (scale * mu) * d


class TimeDelayLaw(OuterLoop):
    """Time-delay control: the PD outer loop with the torque model (M_bar, H_hat).

    Args:
        kp, kd: Kp (p,) [1/s^2] and Kd (p,) [1/s], each > 0.
        k: The number of joints (eta's size).
        m_bar: M_bar's diagonal [kg m^2], one number or k, each > 0; None:
            the rule (``m_bar_scale`` mu diag M~ at the first sample).
        m_bar_scale: The rule's scale [-] (> 0 and below
            :data:`M_BAR_SCALE_LIMIT`).
        dt: The control period T [s].

    Raises:
        ParameterError: m_bar or m_bar_scale not > 0, not finite, m_bar
            of neither 1 nor k entries, or m_bar_scale not below
            :data:`M_BAR_SCALE_LIMIT` (the rule's own condition).
    """

    kind = KIND
    twin = "TimeDelayLaw"

    def __init__(
        self,
        kp: np.ndarray,
        kd: np.ndarray,
        k: int | None,
        m_bar=None,
        m_bar_scale=M_BAR_SCALE,
        dt=paper.CONTROL_PERIOD,
    ):
        super().__init__(len(kp))
        self.kp, self.kd = np.asarray(kp, dtype=float), np.asarray(kd, dtype=float)
        self.k = joints(k)
        if isinstance(m_bar, (list, tuple, np.ndarray)) and len(m_bar) not in (1, self.k):
            raise ParameterError("controller.m_bar", list(m_bar), f"expected one number or {self.k}, one per joint")
        self.given = None if m_bar is None else law_gains("controller.m_bar", m_bar, self.k)
        self.scale = check_positive("controller.m_bar_scale", m_bar_scale, "must be a number > 0")
        if not self.scale < M_BAR_SCALE_LIMIT:  # the rule's own condition, as Routh's is PID's ki
            raise ParameterError(
                "controller.m_bar_scale",
                m_bar_scale,
                f"must be below {M_BAR_SCALE_LIMIT:g}: the rule M_bar = s mu diag M~ keeps the spectral radius "
                "of I - M^-1 M_bar below 1 at the initial state only for s < 2 (above it the time-delay "
                "estimate's error grows from sample to sample)",
            )
        self.dt = control_period(dt)
        self.reset()

    def reset(self) -> None:
        self.started = False
        self.eta_previous = np.zeros(self.k)
        self.m_bar = np.zeros(self.k) if self.given is None else self.given.copy()

    def zeta(self, t, y, ydot, yd, yd_dot, yd_ddot, tau_previous) -> np.ndarray:
        return yd_ddot - self.kd * (ydot - yd_dot) - self.kp * (y - yd)  # eq. 18

    def inertia(self, M: np.ndarray) -> np.ndarray:
        """M_bar (k, k) [kg m^2] at a sample whose nominal inertia is M~ ``M``."""
        return np.diag(self.m_bar)

    def torque_model(self, M: np.ndarray, C: np.ndarray, eta: np.ndarray, tau_previous: np.ndarray):
        """(M_bar, H_hat): H_hat = tau(k-1) - M_bar (eta - eta(k-1)) / T, or C~ at the first sample."""
        if not self.started and self.given is None:
            self.m_bar = rule(M, self.scale)
        M_bar = self.inertia(M)
        if self.started:
            H_hat = tau_previous - M_bar @ ((eta - self.eta_previous) / self.dt)
        else:
            H_hat = np.array(C, dtype=float)
        self.started = True
        self.eta_previous = np.array(eta, dtype=float)
        return M_bar, H_hat

    def state(self) -> np.ndarray:
        return np.concatenate([[float(self.started)], self.eta_previous, self.m_bar])

    def set_state(self, state) -> None:
        array = checked_state(self, state, 1 + 2 * self.k)
        self.started = bool(array[0])
        self.eta_previous, self.m_bar = array[1 : 1 + self.k].copy(), array[1 + self.k :].copy()

    def core_settings(self) -> tuple[str, dict]:
        return self.twin, {
            "kp": self.kp,
            "kd": self.kd,
            "m_bar": np.zeros(0) if self.given is None else self.given,
            "m_bar_scale": self.scale,
            "dt": self.dt,
        }


#: ``controller.law = "tde"``; tuned by the inertia estimate's scale s.
ENTRY = LawEntry(
    KIND,
    KEYS,
    TimeDelayLaw,
    lambda values, p, dt, kp, kd, k: TimeDelayLaw(kp, kd, k, values.get("m_bar"), values["m_bar_scale"], dt),
    (
        Knob(
            KIND,
            KIND,
            "M_bar scale s (M_bar = s mu diag M~)",
            (0.05, 0.1, 0.15, 0.2, 0.3, 0.5, 0.7, 1.0, 1.5),
            lambda v: {"m_bar_scale": v},
        ),
    ),
)
