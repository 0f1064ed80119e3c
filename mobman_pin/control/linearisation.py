"""The closed loop linearised: a controller on the reduced dynamics about a
(relative) equilibrium, the first user of the analytical derivatives
(docs/design.md, section 20; docs/guide/model.md, "The closed loop
linearised").

In the body-frame tangent coordinates dx = (dq, deta) of the configuration
manifold (Pinocchio's ``integrate``), about a state (q0, eta0) at which eta
is constant (the robot at rest, or tracking a circle without error):

    A = [[-ad(S eta0),            S                      ],
         [f_q + f_tau tau_q,      f_eta + f_tau tau_eta  ]]

with f = d etadot / d(q, eta, tau) analytical
(:func:`mobman_pin.model.derivatives.forward_dynamics_derivatives`), the
controller's torque tau(q, eta) differentiated by central differences, and
-ad(S eta0) the transport of the root's tangent along the motion (zero at
rest). Its eigenvalues are those of the variational equations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..model.derivatives import forward_dynamics_derivatives
from ..model.robot import MobileManipulator

#: Central-difference step on the manifold and on eta [rad, m, rad/s].
STEP: float = 1e-6


@dataclass(frozen=True)
class Linearisation:
    """The closed loop's Jacobian about one state.

    Attributes:
        A: (nv + k, nv + k) d(dx)/dt / d(dx), dx = (dq in the tangent space, deta).
        residual: max |etadot| at the state [rad/s^2]: 0 at a (relative)
            equilibrium, where A's eigenvalues mean what they say.
    """

    A: np.ndarray
    residual: float

    @property
    def eigenvalues(self) -> np.ndarray:
        """A's eigenvalues [1/s], sorted by real part, then imaginary part."""
        values = np.linalg.eigvals(self.A)
        return values[np.lexsort((values.imag, values.real))]


def central_jacobian(fun, n: int, step: float = STEP) -> np.ndarray:
    """d fun / d x at x = 0 (n,) by central differences of ``step``."""
    columns = []
    for i in range(n):
        e = np.zeros(n)
        e[i] = step
        columns.append((np.asarray(fun(e)) - np.asarray(fun(-e))) / (2.0 * step))
    return np.array(columns).T


def linearise(robot: MobileManipulator, controller, t0: float, q0: np.ndarray, eta0: np.ndarray) -> Linearisation:
    """The closed loop of ``controller`` (a policy ``compute(t, q, eta)``
    returning a step with ``tau``, no observer state) on ``robot`` about
    (q0, eta0) at time t0 [s].

    The controller is called at t0 for every perturbed state: a controller
    with memory (an observer, an integrator) is linearised at its present
    state, which it keeps only if its ``compute`` does not change it (the
    paper's PD-decoupling law does not).
    """
    model, nv, k = robot.model, robot.model.nv, robot.k

    def torque(dq, deta):
        return controller.compute(t0, pin.integrate(model, q0, dq), eta0 + deta).tau

    f = forward_dynamics_derivatives(robot, q0, eta0, torque(np.zeros(nv), np.zeros(k)))
    tau_q = central_jacobian(lambda dq: torque(dq, np.zeros(k)), nv)
    tau_eta = central_jacobian(lambda de: torque(np.zeros(nv), de), k)
    twist = robot.S @ eta0
    A = np.zeros((nv + k, nv + k))
    A[:nv, :nv] = (
        pin.dIntegrate(model, q0, STEP * twist, pin.ArgumentPosition.ARG0)
        - pin.dIntegrate(model, q0, -STEP * twist, pin.ArgumentPosition.ARG0)
    ) / (2.0 * STEP)
    A[:nv, nv:] = robot.S
    A[nv:, :nv] = f.detadot_dq + f.detadot_dtau @ tau_q
    A[nv:, nv:] = f.detadot_deta + f.detadot_dtau @ tau_eta
    return Linearisation(A=A, residual=float(np.abs(f.etadot).max()))
