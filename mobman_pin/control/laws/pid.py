"""Computed torque with integral action: the PID outer loop (``controller.law = "pid"``).

On the nominal model (M~, C~, no observer) the decoupling controller makes
the outputs' acceleration equal the law's zeta; with e = y - yd (p,) [m],

    zeta = yd'' - Kd e' - Kp e - Ki I,     I(t) = integral of e from 0 to t   [m s]

(computed torque with an integral term: J. J. Craig, *Introduction to
Robotics: Mechanics and Control*, 3rd ed., Pearson 2005, section 10.6;
M. W. Spong, S. Hutchinson and M. Vidyasagar, *Robot Modeling and Control*,
Wiley 2006, section 8.3). On the exact model each output's error obeys

    e''' + Kd e'' + Kp e' + Ki e = 0,

stable for 0 <= Ki < Kp Kd (Routh), and a constant disturbance leaves no
steady error. Sampled at the control period T, I is the rectangle rule with
the present error: I_k = I_{k-1} + T e_k, optionally clamped to
|I_i| <= ``integral_limit`` (anti-windup: the integral stops growing while a
large error or a saturated actuator holds it).

The default Ki (:data:`KI`) is the largest that keeps every pole of the
paper's Kp = 100, Kd = 70 real: the slow pair of s^3 + Kd s^2 + Kp s + Ki
meets in a double pole at r = (-Kd + sqrt(Kd^2 - 3 Kp)) / 3 (-0.725 1/s),
Ki = -(r^3 + Kd r^2 + Kp r) (36.1 1/s^3); the fast pole stays at -68.5 1/s,
the paper's.
"""

from __future__ import annotations

import math

import numpy as np

from ...exceptions import ParameterError
from ...model import paper
from .base import Knob, LawEntry, OuterLoop, checked_state, control_period, law_gains

KIND = "pid"


def critical_ki(kp: float, kd: float) -> float:
    """The Ki [1/s^3] at which the slow poles of s^3 + kd s^2 + kp s + Ki
    meet on the real axis (the largest Ki with every pole real); needs
    kd^2 >= 3 kp."""
    r = (-kd + math.sqrt(kd * kd - 3.0 * kp)) / 3.0
    return -(r**3 + kd * r * r + kp * r)


#: The default integral gain [1/s^3]: :func:`critical_ki` of the paper's gains.
KI: float = critical_ki(paper.KP, paper.KD)

#: The ``[controller]`` keys of this law, with their defaults (None: no clamp).
KEYS: dict[str, float | None] = {"ki": KI, "integral_limit": None}


class PIDLaw(OuterLoop):
    """The PID outer loop. State: the integral I (p,) [m s].

    Args:
        kp, kd: Kp (p,) [1/s^2] and Kd (p,) [1/s], each > 0.
        ki: Ki [1/s^3], one for all outputs or one per output, each >= 0.
        integral_limit: The clamp on |I| [m s], one or one per output, each
            > 0; None: no clamp.
        dt: The control period T [s].

    Raises:
        ParameterError: A gain negative, not finite or of the wrong length
            (named ``controller.ki`` / ``controller.integral_limit``).
    """

    kind = KIND
    twin = "PIDLaw"

    def __init__(self, kp: np.ndarray, kd: np.ndarray, ki=KI, integral_limit=None, dt=paper.CONTROL_PERIOD):
        super().__init__(len(kp))
        self.kp, self.kd = np.asarray(kp, dtype=float), np.asarray(kd, dtype=float)
        self.ki = law_gains("controller.ki", ki, self.p, positive=False)
        unstable = np.flatnonzero(self.ki >= self.kp * self.kd)
        if unstable.size:  # Routh: the error of each output grows there
            i = int(unstable[0])
            raise ParameterError(
                "controller.ki",
                ki,
                f"must be below Kp Kd = {self.kp[i] * self.kd[i]:g} 1/s^3 (output {i}): above it the error "
                "of e''' + Kd e'' + Kp e' + Ki e = 0 grows (Routh)",
            )
        self.limit = (
            np.full(self.p, np.inf)
            if integral_limit is None
            else law_gains("controller.integral_limit", integral_limit, self.p, positive=True)
        )
        self.dt = control_period(dt)
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(self.p)

    def zeta(self, t, y, ydot, yd, yd_dot, yd_ddot, tau_previous) -> np.ndarray:
        e = y - yd
        self.integral = np.clip(self.integral + self.dt * e, -self.limit, self.limit)
        return yd_ddot - self.kd * (ydot - yd_dot) - self.kp * e - self.ki * self.integral

    def state(self) -> np.ndarray:
        return self.integral.copy()

    def set_state(self, state) -> None:
        self.integral = checked_state(self, state, self.p)

    def core_settings(self) -> tuple[str, dict]:
        return self.twin, {"kp": self.kp, "kd": self.kd, "ki": self.ki, "integral_limit": self.limit, "dt": self.dt}


#: ``controller.law = "pid"``; tuned by its integral gain.
ENTRY = LawEntry(
    KIND,
    KEYS,
    PIDLaw,
    lambda values, p, dt, kp, kd, k: PIDLaw(kp, kd, values["ki"], values.get("integral_limit"), dt),
    (Knob(KIND, KIND, "ki [1/s^3]", (10.0, 30.0, 100.0, 200.0, 300.0, 500.0, 700.0, 1000.0), lambda v: {"ki": v}),),
)
