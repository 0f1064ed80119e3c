"""Analytical derivatives of the reduced nonholonomic dynamics (eqs. 4-5).

The job: the Jacobians an optimal-control or estimation solver needs of the
reduced forward dynamics (eq. 5)

    etadot = f(q, eta, tau, d) = M~(q)^-1 (tau + d - C~(q, eta)),
    M~ = S^T M(q) S,   C~ = S^T nle(q, S eta),

and of one semi-implicit Euler step of it, from Pinocchio's RNEA derivatives
(docs/design.md, "Analytical derivatives of the reduced dynamics").

Derivation. Eq. 4 says that the RNEA torque of the motion (q, v, a) =
(q, S eta, S etadot), projected by S^T, is the applied torque:

    S^T rnea(q, S eta, S etadot) = tau + d.

S is constant in Pinocchio's velocity coordinates (the planar root's body
twist, then the joint rates), so Sdot = 0 and nothing else depends on eta or
q. Differentiating that identity at fixed (tau, d), with d rnea/d a = M(q):

    d etadot / d q   = -M~^-1 S^T  d rnea/d q (q, S eta, S etadot)        (k, nv)
    d etadot / d eta = -M~^-1 S^T  d rnea/d v (q, S eta, S etadot) S      (k, k)
    d etadot / d tau = d etadot / d d = M~^-1                              (k, k)

Units and frames: q enters through Pinocchio's tangent space at q, the
perturbation q (+) dq = ``pin.integrate(model, q, dq)`` with dq (nv,) = the
root's body-frame displacement (dx, dy [m], dphi [rad]) in B, then one
tangent per joint ([rad] or [m]), in Pinocchio's joint order (not eta order).
eta is in [rad/s] (or [m/s]), tau and d in [N m] (or [N]), etadot in
[rad/s^2]; every Jacobian carries the ratio of those units, column by
column. ``pin.computeRNEADerivatives`` differentiates with respect to exactly
that right perturbation of q (checked against finite differences by
tests/test_reduced_derivatives.py).

The discrete step is the one of crocoddyl's ``IntegratedActionModelEuler``
(symplectic Euler), on the state x = (q, eta) with tangent dx = (dq (nv,),
deta (k,)):

    eta+ = eta + dt f(q, eta, tau, d)
    q+   = integrate(q, dt S eta+)

and its Jacobians Fx = d x+ / d x ((nv + k) x (nv + k)) and Fu = d x+ / d tau
((nv + k) x k) map tangent perturbations at x to tangent perturbations at
x+ (x+ (+) Fx dx to first order), with the Lie-group Jacobians of
``pin.integrate`` (``pin.dIntegrate``, ARG0 for q, ARG1 for its increment).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..common.validation import check_finite_vector, check_positive
from .robot import MobileManipulator


@dataclass(frozen=True)
class ReducedDerivatives:
    """The reduced forward dynamics of eq. 5 and its Jacobians at one state.

    etadot = M~^-1 (tau + d - C~) (eq. 5) and its derivatives from
    differentiating eq. 4, S^T rnea(q, S eta, S etadot) = tau + d, with
    Sdot = 0. Rows are in eta order (right wheel, left wheel, arm joints);
    the columns of ``detadot_dq`` are Pinocchio's tangent space at q: the
    planar root's body-frame displacement (dx, dy, dphi) in B, then the joint
    tangents in Pinocchio's joint order (``model.joints[j].idx_v``), the
    perturbation being ``pin.integrate(model, q, dq)``.

    Attributes:
        etadot: Reduced acceleration (k,) [rad/s^2] (or [m/s^2]), eq. 5.
        detadot_dq: d etadot / d q = -M~^-1 S^T d rnea/d q (k, nv), in
            [rad/s^2 per m] on the root's dx, dy columns and [rad/s^2 per rad]
            on the others (dphi, joints).
        detadot_deta: d etadot / d eta = -M~^-1 S^T d rnea/d v S (k, k) [1/s].
        detadot_dtau: d etadot / d tau = M~^-1 (k, k) [rad/s^2 per N m]; also
            d etadot / d d (E~ = F~ = I in eta coordinates).
    """

    etadot: np.ndarray
    detadot_dq: np.ndarray
    detadot_deta: np.ndarray
    detadot_dtau: np.ndarray


@dataclass(frozen=True)
class EulerStepDerivatives:
    """One symplectic Euler step of the reduced dynamics and its Jacobians.

    The step (crocoddyl's ``IntegratedActionModelEuler``) from x = (q, eta):

        eta+ = eta + dt f(q, eta, tau, d),   q+ = integrate(q, dt S eta+).

    Tangent coordinates of a state are dx = (dq (nv,), deta (k,)), dq as in
    :class:`ReducedDerivatives`; ``Fx`` and ``Fu`` map a tangent perturbation
    at x (or of tau) to the tangent perturbation at x+:
    x+(x (+) dx, tau + du) = x+ (+) (Fx dx + Fu du) to first order, with
    q (+) dq = ``pin.integrate(model, q, dq)`` and eta (+) deta = eta + deta.

    Attributes:
        q: Next configuration q+ (nq,).
        eta: Next reduced velocity eta+ (k,) [rad/s] (or [m/s]).
        Fx: d x+ / d x, ((nv + k), (nv + k)), tangent coordinates at x+ by
            tangent coordinates at x (units of each row over each column).
        Fu: d x+ / d tau, ((nv + k), k), per [N m]; also d x+ / d d.
        dynamics: The derivatives of f at (q, eta, tau, d), the start of the step.
    """

    q: np.ndarray
    eta: np.ndarray
    Fx: np.ndarray
    Fu: np.ndarray
    dynamics: ReducedDerivatives


def forward_dynamics_derivatives(
    robot: MobileManipulator,
    q: np.ndarray,
    eta: np.ndarray,
    tau: np.ndarray,
    d: np.ndarray | None = None,
    data: pin.Data | None = None,
    *,
    check: bool = True,
) -> ReducedDerivatives:
    """etadot (eq. 5) and its Jacobians with respect to q, eta and tau.

    etadot comes from
    :meth:`~mobman_pin.model.MobileManipulator.state_derivative` (CRBA, RNEA
    at zero acceleration, Pinocchio's constrained Cholesky), M~^-1 S^T from
    the same factorisation: with A S = 0 and S spanning A's null space,
    the velocity block of the inverse KKT matrix [[M, A^T], [A, 0]] is
    S M~^-1 S^T, and S's rows at the eta joints are the identity, so those
    rows of the block are M~^-1 S^T and their eta columns M~^-1 (no dense
    inverse). Then ``computeRNEADerivatives`` at (q, S eta, S etadot) gives
    d rnea/d q and d rnea/d v, projected as in the module's docstring.

    Args:
        robot: The mobile manipulator.
        q: Pinocchio configuration (nq,).
        eta: Reduced velocity (k,) [rad/s].
        tau: Joint torques (k,) [N m].
        d: Disturbance torques (k,) [N m], or None for none.
        data: A Pinocchio ``Data`` of ``robot.model`` to compute in (the
            caller's own); None uses ``robot.data``.
        check: Validate q, eta, tau and d (False on a solver's hot path).

    Returns:
        The :class:`ReducedDerivatives` at (q, eta, tau, d).

    Raises:
        ConfigurationError: q, eta, tau or d of the wrong size or not finite,
            or q's rotations not unit (cos, sin) pairs (when ``check``).
    """
    if check:
        q, eta = robot.check_state(q, eta)
        tau = check_finite_vector("tau", tau, robot.k)
        if d is not None:
            d = check_finite_vector("d", d, robot.k)
    model = robot.model
    data = robot.data if data is None else data
    S = robot.S
    nv, eta_rows = model.nv, robot.eta_velocity_indices
    state = robot.state_derivative(q, eta, tau if d is None else tau + d, data)
    v, etadot = state[:nv], state[nv:]  # v = S eta
    # after forwardDynamics: rows eta_rows of the inverse KKT matrix's velocity block are M~^-1 S^T
    M_inv_St = pin.getKKTContactDynamicMatrixInverse(model, data, robot.A)[eta_rows, :nv]
    # the returned arrays are views of data.dtau_dq and data.dtau_dv: used at once
    dtau_dq, dtau_dv, _ = pin.computeRNEADerivatives(model, data, q, v, S @ etadot)
    minus_M_inv_St = -M_inv_St
    return ReducedDerivatives(
        etadot=etadot,
        detadot_dq=minus_M_inv_St @ dtau_dq,
        detadot_deta=(minus_M_inv_St @ dtau_dv) @ S,
        detadot_dtau=M_inv_St[:, eta_rows],
    )


def euler_step_derivatives(
    robot: MobileManipulator,
    q: np.ndarray,
    eta: np.ndarray,
    tau: np.ndarray,
    dt: float,
    d: np.ndarray | None = None,
    data: pin.Data | None = None,
    *,
    check: bool = True,
) -> EulerStepDerivatives:
    """One symplectic Euler step of length dt [s] and its Jacobians Fx, Fu.

    The step, exactly (crocoddyl's ``IntegratedActionModelEuler``):

        eta+ = eta + dt f(q, eta, tau, d)
        q+   = integrate(q, u),  u = dt S eta+

    With f_q, f_eta, f_tau from :func:`forward_dynamics_derivatives`, J0 =
    ``dIntegrate(q, u, ARG0)`` (d q+ / d q) and J1 = ``dIntegrate(q, u,
    ARG1)`` (d q+ / d u, the right Jacobian of SE(2) on the root):

        Fx = [[J0 + dt^2 J1 S f_q,   dt J1 S (I + dt f_eta)],
              [dt f_q,               I + dt f_eta          ]]
        Fu = [[dt^2 J1 S f_tau],
              [dt f_tau       ]]

    Args:
        robot: The mobile manipulator.
        q: Pinocchio configuration (nq,).
        eta: Reduced velocity (k,) [rad/s].
        tau: Joint torques (k,) [N m], held over the step.
        dt: Step length [s], > 0.
        d: Disturbance torques (k,) [N m], or None for none.
        data: A Pinocchio ``Data`` of ``robot.model`` (the caller's own); None
            uses ``robot.data``.
        check: Validate the inputs (False on a solver's hot path).

    Returns:
        The :class:`EulerStepDerivatives`: (q+, eta+), Fx, Fu and the
        dynamics' derivatives at the start of the step.

    Raises:
        ConfigurationError: A state, torque or disturbance that is not valid
            (when ``check``).
        ParameterError: dt not a positive number (when ``check``).
    """
    if check:
        dt = check_positive("dt", dt, "must be a positive number of seconds")
    f = forward_dynamics_derivatives(robot, q, eta, tau, d, data, check=check)
    model, nv, k = robot.model, robot.model.nv, robot.k
    eta_next = eta + dt * f.etadot
    u = dt * (robot.S @ eta_next)
    q_next = pin.integrate(model, q, u)
    J0, J1 = pin.dIntegrate(model, q, u)  # d q+ / d q (ARG0), d q+ / d u (ARG1)
    dq_deta_next = dt * (J1 @ robot.S)  # d q+ / d eta+

    Fx = np.empty((nv + k, nv + k))
    Fx[nv:, :nv] = dt * f.detadot_dq  # d eta+ / d x
    Fx[nv:, nv:] = dt * f.detadot_deta + np.eye(k)
    np.matmul(dq_deta_next, Fx[nv:], out=Fx[:nv])  # d q+ / d eta+ . d eta+ / d x
    Fx[:nv, :nv] += J0
    Fu = np.empty((nv + k, k))
    Fu[nv:] = dt * f.detadot_dtau
    np.matmul(dq_deta_next, Fu[nv:], out=Fu[:nv])
    return EulerStepDerivatives(q=q_next, eta=eta_next, Fx=Fx, Fu=Fu, dynamics=f)
