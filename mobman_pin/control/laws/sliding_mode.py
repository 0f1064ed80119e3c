"""Sliding-mode outer loops: a boundary layer (``controller.law = "smc"``) and super-twisting (``"super_twisting"``).

Both act on each output row of the decoupled system y'' = zeta + delta
(delta: what the nominal model gets wrong, in output space), with the error
e = y - yd (p,) [m] and the sliding variable

    s = e' + Lambda e          [m/s],   Lambda > 0 [1/s]

on which e' = -Lambda e: once s = 0 the error decays at the rate Lambda.

**Boundary layer** (J.-J. E. Slotine and W. Li, *Applied Nonlinear Control*,
Prentice Hall 1991, sections 7.1-7.2):

    zeta = yd'' - Lambda e' - K sat(s / phi),    sat(x) = max(-1, min(1, x)),

so s' = -K sat(s / phi) + delta. With |delta| <= D < K, outside the layer
|s| falls at K - D at least: it reaches |s| <= phi within
(|s0| - phi) / (K - D) <= |s0| / (K - D). Inside it, the law is linear,
s' = -(K / phi) s + delta: the error obeys
e'' + (Lambda + K / phi) e' + (K Lambda / phi) e = 0 without delta. The
defaults put those poles where the paper's PD has its own: Lambda and K / phi
are the roots 1.46 and 68.5 1/s of x^2 - Kd x + Kp (Kp = 100, Kd = 70), so
that inside the layer the law is the paper's PD; K = 50 m/s^2 sets how large
an |s| stays linear (phi = K / 68.5 = 0.73 m/s).

**Super-twisting** (A. Levant, "Sliding order and sliding accuracy in
sliding mode control", Int. J. Control 58(6), 1993; gains after
J. A. Moreno and M. Osorio, "Strict Lyapunov functions for the
super-twisting algorithm", IEEE Trans. Autom. Control 57(4), 2012):

    zeta = yd'' - Lambda e' - k1 |s|^(1/2) sign(s) + w,    w' = -k2 sign(s),

so s' = -k1 |s|^(1/2) sign(s) + w + delta: with |delta'| <= L the pair (s, s')
reaches 0 in finite time for k1 = 1.5 sqrt(L), k2 = 1.1 L (Levant's rule),
and the discontinuity acts on w', not on zeta: zeta stays continuous.
Sampled, w_{k+1} = w_k - k2 T sign(s_k) (the state, reset and written back
like the observer's). The defaults take L = 400 m/s^3 (k1 = 30, k2 = 440).
"""

from __future__ import annotations

import math

import numpy as np

from ...model import paper
from .base import Knob, LawEntry, OuterLoop, checked_state, control_period, law_gains

SMC, SUPER_TWISTING = "smc", "super_twisting"

#: Lambda [1/s]: the slow root of x^2 - Kd x + Kp for the paper's gains.
SURFACE_SLOPE: float = 0.5 * (paper.KD - math.sqrt(paper.KD**2 - 4.0 * paper.KP))

#: K [m/s^2] of the boundary-layer law.
SWITCHING_GAIN: float = 50.0

#: phi [m/s]: K over the fast root (Kd - Lambda), the paper's PD inside the layer.
BOUNDARY_LAYER: float = SWITCHING_GAIN / (paper.KD - SURFACE_SLOPE)

#: The bound L [m/s^3] on |delta'| the super-twisting gains are chosen for.
DERIVATIVE_BOUND: float = 400.0


def levant_gains(bound: float) -> dict:
    """Super-twisting's pair (k1, k2) from Levant's rule for the bound L [m/s^3] on |delta'|."""
    return {"k1": 1.5 * math.sqrt(bound), "k2": 1.1 * bound}


#: k1 [m^(1/2)/s^2] and k2 [m/s^3]: Levant's 1.5 sqrt(L) and 1.1 L.
K1: float = levant_gains(DERIVATIVE_BOUND)["k1"]
K2: float = levant_gains(DERIVATIVE_BOUND)["k2"]

#: The ``[controller]`` keys of each law, with their defaults.
SMC_KEYS: dict[str, float] = {
    "surface_slope": SURFACE_SLOPE,
    "switching_gain": SWITCHING_GAIN,
    "boundary_layer": BOUNDARY_LAYER,
}
SUPER_TWISTING_KEYS: dict[str, float] = {"surface_slope": SURFACE_SLOPE, "k1": K1, "k2": K2}


class SlidingModeLaw(OuterLoop):
    """The boundary-layer sliding-mode law (no state).

    Args:
        p: Number of outputs.
        surface_slope: Lambda [1/s], one or one per output, each > 0.
        switching_gain: K [m/s^2], each > 0.
        boundary_layer: phi [m/s], each > 0.

    Raises:
        ParameterError: A gain not > 0, not finite or of the wrong length.
    """

    kind = SMC
    twin = "SlidingModeLaw"

    def __init__(
        self, p: int, surface_slope=SURFACE_SLOPE, switching_gain=SWITCHING_GAIN, boundary_layer=BOUNDARY_LAYER
    ):
        super().__init__(p)
        self.slope = law_gains("controller.surface_slope", surface_slope, self.p)
        self.gain = law_gains("controller.switching_gain", switching_gain, self.p)
        self.layer = law_gains("controller.boundary_layer", boundary_layer, self.p)

    def sliding(self, y, ydot, yd, yd_dot) -> tuple[np.ndarray, np.ndarray]:
        """(s, e') (p,) [m/s]."""
        e_dot = ydot - yd_dot
        return e_dot + self.slope * (y - yd), e_dot

    def zeta(self, t, y, ydot, yd, yd_dot, yd_ddot, tau_previous) -> np.ndarray:
        s, e_dot = self.sliding(y, ydot, yd, yd_dot)
        return yd_ddot - self.slope * e_dot - self.gain * np.clip(s / self.layer, -1.0, 1.0)

    def core_settings(self) -> tuple[str, dict]:
        return self.twin, {"slope": self.slope, "gain": self.gain, "layer": self.layer}


class SuperTwistingLaw(OuterLoop):
    """The super-twisting sliding-mode law. State: w (p,) [m/s^2].

    Args:
        p: Number of outputs.
        surface_slope: Lambda [1/s], one or one per output, each > 0.
        k1: [m^(1/2)/s^2], each > 0.
        k2: [m/s^3], each > 0.
        dt: The control period T [s].

    Raises:
        ParameterError: A gain not > 0, not finite or of the wrong length.
    """

    kind = SUPER_TWISTING
    twin = "SuperTwistingLaw"

    def __init__(self, p: int, surface_slope=SURFACE_SLOPE, k1=K1, k2=K2, dt=paper.CONTROL_PERIOD):
        super().__init__(p)
        self.slope = law_gains("controller.surface_slope", surface_slope, self.p)
        self.k1 = law_gains("controller.k1", k1, self.p)
        self.k2 = law_gains("controller.k2", k2, self.p)
        self.dt = control_period(dt)
        self.reset()

    def reset(self) -> None:
        self.w = np.zeros(self.p)

    def zeta(self, t, y, ydot, yd, yd_dot, yd_ddot, tau_previous) -> np.ndarray:
        e_dot = ydot - yd_dot
        s = e_dot + self.slope * (y - yd)
        sign = np.sign(s)
        zeta = yd_ddot - self.slope * e_dot - self.k1 * np.sqrt(np.abs(s)) * sign + self.w
        self.w = self.w - (self.k2 * self.dt) * sign
        return zeta

    def state(self) -> np.ndarray:
        return self.w.copy()

    def set_state(self, state) -> None:
        self.w = checked_state(self, state, self.p)

    def core_settings(self) -> tuple[str, dict]:
        return self.twin, {"slope": self.slope, "k1": self.k1, "k2": self.k2, "dt": self.dt}


#: ``controller.law = "smc"``; tuned by its boundary layer, thinner and thinner.
SMC_ENTRY = LawEntry(
    SMC,
    SMC_KEYS,
    SlidingModeLaw,
    lambda values, p, dt, kp, kd, k: SlidingModeLaw(
        p, values["surface_slope"], values["switching_gain"], values["boundary_layer"]
    ),
    (
        Knob(
            SMC,
            SMC,
            "boundary layer phi [m/s] (K = 50 m/s^2)",
            (0.73, 0.5, 0.35, 0.25, 0.17, 0.12, 0.08, 0.05, 0.03),
            lambda v: {"boundary_layer": v},
        ),
    ),
    reads_pd_gains=False,
)

#: ``controller.law = "super_twisting"``; tuned by the bound L its gains are chosen for.
SUPER_TWISTING_ENTRY = LawEntry(
    SUPER_TWISTING,
    SUPER_TWISTING_KEYS,
    SuperTwistingLaw,
    lambda values, p, dt, kp, kd, k: SuperTwistingLaw(p, values["surface_slope"], values["k1"], values["k2"], dt),
    (
        Knob(
            SUPER_TWISTING,
            SUPER_TWISTING,
            "L [m/s^3] (k1 = 1.5 sqrt L, k2 = 1.1 L)",
            (25.0, 50.0, 100.0, 200.0, 300.0, 400.0, 600.0, 800.0, 1200.0),
            levant_gains,
        ),
    ),
    reads_pd_gains=False,
)
