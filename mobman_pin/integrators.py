"""Fixed-step integration of (q, eta) on Pinocchio's configuration manifold.

The configuration q lives on a Lie group (SE(2) for the planar root joint,
SO(2) for continuous joints), the reduced velocity eta in R^k. The scheme is
the classical fourth-order Runge-Kutta-Munthe-Kaas method (RKMK4): stages are
taken in the tangent space at q, q_i = integrate(q, U_i), and each stage
velocity is pulled back to that tangent space by the inverse of the right
Jacobian of ``pin.integrate`` (``pin.dIntegrate`` with respect to its second
argument). Without that correction a naive "RK4 in the tangent space" drops
to second order on SE(2); with it the method is fourth order on the group,
which ``tests/test_integrators.py`` measures.

The constraints hold by construction: the body velocity of q is S eta at
every stage, so A v = 0 exactly and the base never slips sideways.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import pinocchio as pin

#: f(t, q, eta) -> (body velocity v (nv,), etadot (k,)).
Dynamics = Callable[[float, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]

_ARG1 = pin.ArgumentPosition.ARG1


def _tangent_rate(model: pin.Model, q: np.ndarray, step: np.ndarray, v: np.ndarray) -> np.ndarray:
    """dU/dt such that integrate(q, U(t)) has body velocity v at U = step."""
    jacobian = pin.dIntegrate(model, q, step, _ARG1)
    return np.linalg.solve(jacobian, v)


def rkmk4_step(
    model: pin.Model, f: Dynamics, t: float, q: np.ndarray, eta: np.ndarray, h: float
) -> tuple[np.ndarray, np.ndarray]:
    """One RKMK4 step of length h [s]; returns (q, eta) at t + h."""
    v1, a1 = f(t, q, eta)
    k1 = v1  # the pull-back is the identity at U = 0

    u2 = 0.5 * h * k1
    q2 = pin.integrate(model, q, u2)
    v2, a2 = f(t + 0.5 * h, q2, eta + 0.5 * h * a1)
    k2 = _tangent_rate(model, q, u2, v2)

    u3 = 0.5 * h * k2
    q3 = pin.integrate(model, q, u3)
    v3, a3 = f(t + 0.5 * h, q3, eta + 0.5 * h * a2)
    k3 = _tangent_rate(model, q, u3, v3)

    u4 = h * k3
    q4 = pin.integrate(model, q, u4)
    v4, a4 = f(t + h, q4, eta + h * a3)
    k4 = _tangent_rate(model, q, u4, v4)

    q_next = pin.integrate(model, q, (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4))
    eta_next = eta + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return q_next, eta_next
