"""How a closed-loop run fails, in the same words on both backends: a state
that blew up, a controller's unusable torque."""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import SimulationError

#: Velocity bound beyond which a run is declared to have blown up [rad/s].
BLOW_UP_SPEED: float = 1e4


def first_bad(q: np.ndarray, eta: np.ndarray) -> str:
    """Why the state is unusable, or "" (one cheap test on the common path)."""
    speed2 = float(eta @ eta)
    if math.isfinite(speed2 + float(q.sum())) and speed2 <= BLOW_UP_SPEED**2:
        return ""
    if not np.all(np.isfinite(q)):
        return "q is not finite"
    if not np.all(np.isfinite(eta)):
        return "eta is not finite"
    return f"|eta| exceeds {BLOW_UP_SPEED:g} rad/s (|eta| = {math.sqrt(speed2):.3g}, the norm the test takes)"


def diverged(t: float, bad: str) -> SimulationError:
    """The error of a state found unusable (``bad``, from :func:`first_bad`) at t [s]."""
    return SimulationError(f"the simulation diverged at t = {t:.4f} s: {bad}", t, bad.split()[0].strip("|"))


def bad_torque(tau: np.ndarray, t: float) -> SimulationError:
    """The error of a controller that returned torques [N m] it cannot have at t [s]."""
    return SimulationError(f"the controller returned non-finite or misshaped torques {tau} at t = {t:.4f} s", t, "tau")
