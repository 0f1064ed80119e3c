"""Fixed-step integration of (q, eta) on Pinocchio's configuration manifold.

The configuration q lives on a Lie group (SE(2) for the planar root joint,
SO(2) for continuous joints), the reduced velocity eta in R^k. The scheme is
the classical fourth-order Runge-Kutta-Munthe-Kaas method (RKMK4): stages are
taken in the tangent space at q, q_i = integrate(q, U_i), and each stage
velocity is pulled back to that tangent space by the inverse of the right
Jacobian of ``pin.integrate`` (:func:`se2_pull_back`). Without that
correction a naive "RK4 in the tangent space" drops to second order on SE(2);
with it the method is fourth order on the group (``tests/test_simulator.py``
measures both orders, ``tests/test_integrators.py`` checks the pull-back).

The constraints hold by construction: the body velocity of q is S eta at
every stage, so A v = 0 exactly and the base never slips sideways.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import pinocchio as pin

#: f(t, q, eta) -> [body velocity v (nv,), etadot (k,)] stacked, (nv + k,).
Dynamics = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


#: |theta| [rad] of an SE(2) step below which the pull-back uses its series
#: (truncation below 1e-15); the compiled core takes it from here.
SERIES_SWITCH: float = 1e-3


def se2_pull_back(step: np.ndarray, v: np.ndarray) -> np.ndarray:
    """dU/dt such that integrate(q, U(t)) has body velocity v at U = step.

    Only the first three entries (the root's SE(2) tangent) are changed, so
    ``step`` and ``v`` may carry further entries (the stacked eta part).

    That is Jr(step)^-1 v, with Jr the right Jacobian of ``pin.integrate``
    (``pin.dIntegrate`` w.r.t. its second argument). The loader only keeps a
    planar root joint and one-DOF joints, whose groups (R, SO(2)) are abelian,
    so Jr is the identity but for the SE(2) block of the root, inverted here
    in closed form (Sola et al., "A micro Lie theory", SE(2) right Jacobian):

        Jr = [[A, c], [0, 1]],  A = [[sin t, 1 - cos t], [cos t - 1, sin t]] / t
        Jr^-1 = [[A^-1, -A^-1 c], [0, 1]],  A^-1 = [[h, -t/2], [t/2, h]],
        h = (t/2) cot(t/2).

    ``tests/test_integrators.py`` checks it against pin.dIntegrate and
    finite differences of pin.integrate.
    """
    r1, r2, t = step[:3].tolist()
    if abs(t) < SERIES_SWITCH:  # series, truncation below 1e-15
        t2 = t * t
        half_cot = 1.0 - t2 / 12.0 - t2 * t2 / 720.0
        c1 = r1 * (t / 6.0 - t * t2 / 120.0) - r2 * (0.5 - t2 / 24.0)
        c2 = r1 * (0.5 - t2 / 24.0) + r2 * (t / 6.0 - t * t2 / 120.0)
    else:
        sin_t, cos_t = math.sin(t), math.cos(t)
        half_cot = 0.5 * t * sin_t / (1.0 - cos_t)
        c1 = (r1 * (t - sin_t) - r2 * (1.0 - cos_t)) / (t * t)
        c2 = (r1 * (1.0 - cos_t) + r2 * (t - sin_t)) / (t * t)
    v1, v2, w = v[:3].tolist()
    b1, b2 = v1 - c1 * w, v2 - c2 * w
    out = v.copy()
    out[0] = half_cot * b1 - 0.5 * t * b2
    out[1] = 0.5 * t * b1 + half_cot * b2
    return out


def rkmk4_step(
    model: pin.Model, f: Dynamics, t: float, q: np.ndarray, eta: np.ndarray, h: float
) -> tuple[np.ndarray, np.ndarray]:
    """One RKMK4 step of length h [s]; returns (q, eta) at t + h.

    ``f(t, q, eta)`` returns the stacked derivative [v (nv,), etadot (k,)];
    the stage increments Z = [U, eta increment] are stacked the same way, so
    each stage is one vector operation.
    """
    nv, half = model.nv, 0.5 * h
    k1 = f(t, q, eta)  # the pull-back is the identity at U = 0
    z = half * k1
    k2 = se2_pull_back(z, f(t + half, pin.integrate(model, q, z[:nv]), eta + z[nv:]))
    z = half * k2
    k3 = se2_pull_back(z, f(t + half, pin.integrate(model, q, z[:nv]), eta + z[nv:]))
    z = h * k3
    k4 = se2_pull_back(z, f(t + h, pin.integrate(model, q, z[:nv]), eta + z[nv:]))
    z = (h / 6.0) * (k1 + k4 + 2.0 * (k2 + k3))
    return pin.integrate(model, q, z[:nv]), eta + z[nv:]
