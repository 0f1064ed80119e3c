"""Independent references the package is checked against (tests and
``examples/verification.py``): nothing here is used by the package itself.

- :func:`lagrangian_reduced_model`: the paper robot's M~ and C~ derived with
  sympy from Table 1 (no Pinocchio, no URDF);
- :func:`kkt_forward_dynamics`: Pinocchio's constrained dynamics on the full
  model, with the rolling constraints written from scratch as zero velocity
  of each wheel's contact point (not the package's A);
- :func:`contact_jacobians`: those contact-point Jacobians;
- :func:`convergence_orders`: the plant integrator's measured order;
- :func:`lateral_slip`: sideways velocity of the axle measured from the
  recorded configurations alone.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pinocchio as pin

from ..model import paper
from ..model.kinematics import base_pose, configuration
from .plant import simulate

# Table 1 restated on purpose, in SI units (inertias read as kg m^2, see
# docs/design.md): the reference must not read the URDF it checks.
B, D, R = 0.168, 0.100, 0.051
L1, L2 = 0.508, 0.508
MC, MW, M1, M2 = 17.25, 0.1, 1.07, 1.07
IC, I1, I2 = 3e-5, 2.6e-4, 2.6e-4
IW_AXLE, IW_DIAMETER = MW * R**2 / 2, MW * R**2 / 4


@lru_cache(maxsize=1)
def lagrangian_reduced_model():
    """The paper robot's reduced model from a closed-form Lagrangian (sympy).

    Written from Table 1 and the frames of docs/design.md only: no Pinocchio,
    no URDF. Generalized coordinates q7 = (x, y, phi, th_r, th_l, th_1, th_2);
    the reduction qdot = S(q) eta with eta = (dth_r, dth_l, dth_1, dth_2)
    gives M~ = S^T M S and C~ = S^T (c + M Sdot eta), eq. 4.

    Returns:
        f(q7, eta) -> (M~ (4, 4), C~ (4,)) evaluated with numpy.

    Raises:
        ImportError: sympy is not installed (``pip install 'mobman_pin[test]'``).
    """
    import sympy as sp

    x, y, phi, thr, thl, th1, th2 = q = sp.symbols("x y phi th_r th_l th_1 th_2")
    qd = sp.symbols("xd yd phid thrd thld th1d th2d")
    xd, yd, phid, thrd, thld, th1d, th2d = qd
    c, s = sp.cos(phi), sp.sin(phi)

    def point(bx, by):  # a point fixed in B, in the world
        return sp.Matrix([x + c * bx - s * by, y + s * bx + c * by])

    def speed2(p):
        v = p.jacobian(q) * sp.Matrix(qd)
        return (v.T * v)[0]

    joint1 = point(D, 0)
    a1, a2 = phi + th1, phi + th1 + th2
    com1 = joint1 + L1 / 2 * sp.Matrix([sp.cos(a1), sp.sin(a1)])
    joint2 = joint1 + L1 * sp.Matrix([sp.cos(a1), sp.sin(a1)])
    com2 = joint2 + L2 / 2 * sp.Matrix([sp.cos(a2), sp.sin(a2)])

    T = (
        MC * speed2(point(D, 0)) / 2
        + IC * phid**2 / 2
        + MW * speed2(point(0, -B)) / 2
        + MW * speed2(point(0, B)) / 2
        + IW_AXLE * (thrd**2 + thld**2) / 2
        + IW_DIAMETER * 2 * phid**2 / 2
        + M1 * speed2(com1) / 2
        + I1 * (phid + th1d) ** 2 / 2
        + M2 * speed2(com2) / 2
        + I2 * (phid + th1d + th2d) ** 2 / 2
    )
    qdv = sp.Matrix(qd)
    M = sp.hessian(T, qd)
    # c = Mdot qdot - dT/dq (Euler-Lagrange without the acceleration term)
    Mdot_qd = (M * qdv).jacobian(q) * qdv
    c_vec = Mdot_qd - sp.Matrix([sp.diff(T, qi) for qi in q])

    eta = sp.symbols("e_r e_l e_1 e_2")
    S = sp.Matrix(
        [
            [R / 2 * c, R / 2 * c, 0, 0],
            [R / 2 * s, R / 2 * s, 0, 0],
            [R / (2 * B), -R / (2 * B), 0, 0],
            [1, 0, 0, 0],
            [0, 1, 0, 0],
            [0, 0, 1, 0],
            [0, 0, 0, 1],
        ]
    )
    etav = sp.Matrix(eta)
    qd_of_eta = dict(zip(qd, S * etav))
    Sdot = sp.Matrix(S.shape[0], S.shape[1], lambda i, j: sp.diff(S[i, j], phi) * qd_of_eta[phid])
    Mr = (S.T * M * S).subs(qd_of_eta)
    Cr = (S.T * (c_vec + M * Sdot * etav)).subs(qd_of_eta)
    f_M = sp.lambdify((q, eta), Mr, "numpy")
    f_C = sp.lambdify((q, eta), Cr, "numpy")
    return lambda q7, e: (np.array(f_M(q7, e), dtype=float), np.array(f_C(q7, e), dtype=float).ravel())


def contact_jacobians(robot, q):
    """Velocity Jacobians (2, nv) of the material points of each wheel at the
    ground contact, in the world x-y plane, from Pinocchio's frame Jacobians."""
    model, data = robot.model, robot.create_data()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    out = []
    for name in robot.wheel_joints:
        jid = model.getJointId(name)
        J = pin.getJointJacobian(model, data, jid, pin.LOCAL_WORLD_ALIGNED)
        p = np.array([0.0, 0.0, -robot.wheels.radius])  # centre to contact, world axes
        out.append((J[:3] - pin.skew(p) @ J[3:])[:2])
    return out


def kkt_forward_dynamics(robot, q, eta, tau, d):
    """Pinocchio's constrained forward dynamics on the full model.

    The constraints are written from scratch: each wheel's contact point has
    zero velocity along the heading, and the right one zero velocity across
    it (the left one's lateral row is the same constraint). The drift
    -Adot v comes from Pinocchio's Jacobian time variation.
    """
    model, data = robot.model, robot.create_data()
    v = robot.velocity(eta)
    pin.computeJointJacobiansTimeVariation(model, data, q, v)
    phi = base_pose(q)[2]
    heading = np.array([[np.cos(phi), np.sin(phi)], [-np.sin(phi), np.cos(phi)]])
    rows, drift = [], []
    p = pin.skew(np.array([0.0, 0.0, -robot.wheels.radius]))
    for name in robot.wheel_joints:
        jid = model.getJointId(name)
        J = pin.getJointJacobian(model, data, jid, pin.LOCAL_WORLD_ALIGNED)
        dJ = pin.getJointJacobianTimeVariation(model, data, jid, pin.LOCAL_WORLD_ALIGNED)
        rows.append(heading @ (J[:3] - p @ J[3:])[:2])
        drift.append(heading @ ((dJ[:3] - p @ dJ[3:])[:2] @ v))
    A = np.vstack([rows[0], rows[1][0]])
    gamma = -np.concatenate([drift[0], drift[1][:1]])
    tau_full = robot.S @ (tau + d)  # actuated joints only (S restricted to them is I)
    tau_full[:3] = 0.0
    a = pin.forwardDynamics(model, data, q, v, tau_full, A, gamma)
    return a, A


def convergence_orders(robot, backend: str = "python") -> np.ndarray:
    """Measured orders of the plant integrator on the paper robot in free,
    turning motion: errors at h = 5, 2.5, 1.25 ms against h = 0.078 ms, as
    log2 of successive error ratios (4 for a fourth-order method). The
    Python loop's integrator by default, the readable reference (its policy
    is a Python callable, which "auto" would call back from the compiled
    plant)."""
    q0 = configuration(robot, *paper.INITIAL_BASE, [*paper.INITIAL_WHEELS, *paper.INITIAL_ARM])
    eta0 = np.array([4.0, -3.0, 1.0, -1.0])  # turning, so SE(2) matters

    def free(t, q, eta):
        return np.zeros(len(eta))

    period = 0.04
    reference = simulate(robot, q0, eta0, 1.0, free, dt_control=period, dt_plant=period / 512, backend=backend)
    errors = []
    for divisions in (8, 16, 32):
        res = simulate(robot, q0, eta0, 1.0, free, dt_control=period, dt_plant=period / divisions, backend=backend)
        dq = pin.difference(robot.model, reference.q[-1], res.q[-1])
        errors.append(np.linalg.norm(np.concatenate([dq, res.eta[-1] - reference.eta[-1]])))
    return np.log2(np.array(errors[:-1]) / np.array(errors[1:]))


def lateral_slip(robot, result) -> tuple[np.ndarray, np.ndarray]:
    """Lateral velocity of the axle midpoint P0 [m/s] measured from the
    recorded configurations alone: central differences of P0's world
    position, projected on the heading's normal (not S eta, which has no
    slip by construction). Also returns the forward speeds, for scale."""
    w = robot.wheels
    pose = np.array([base_pose(q) for q in result.q])
    offset = np.array([w.axle_x, 0.5 * (w.right_y + w.left_y)])  # P0 in B
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    p0 = pose[:, :2] + np.column_stack([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1]])
    h = result.t[1] - result.t[0]
    velocity = (p0[2:] - p0[:-2]) / (2 * h)
    lateral = -velocity[:, 0] * s[1:-1] + velocity[:, 1] * c[1:-1]
    forward = velocity[:, 0] * c[1:-1] + velocity[:, 1] * s[1:-1]
    return np.abs(lateral), np.abs(forward)


def rolling_residual(robot, result) -> np.ndarray:
    """Velocity [m/s] of each wheel's material contact point, per recorded
    sample, from Pinocchio's joint Jacobians of the full model
    (:func:`contact_jacobians`) applied to v = S(q) eta: the rolling
    constraints' residual (zero to rounding for a model whose S spans their
    null space). Shape (samples, 2 wheels, 2 world axes)."""
    return np.array(
        [[J @ robot.velocity(eta) for J in contact_jacobians(robot, q)] for q, eta in zip(result.q, result.eta)]
    )


def power_balance(robot, duration: float = 2.0, dt: float = 1e-4, seed: int = 7) -> tuple[float, float]:
    """d/dt (T + V) = eta^T tau under sinusoidal torques from a random state:
    returns (max |(T + V)(t) - (T + V)(0) - W(t)|, max |W(t)|) [J], W the
    torques' work (each held over its period, so tau_k . mean(eta) dt)."""
    rng = np.random.default_rng(seed)
    q0 = configuration(robot, 0.0, 0.0, 0.3, rng.uniform(-1, 1, robot.k))
    eta0 = 0.5 * rng.standard_normal(robot.k)
    amplitude = rng.uniform(0.2, 1.0, robot.k)

    def torque(t, q, eta):
        return amplitude * np.sin(3.0 * t + np.arange(robot.k))

    result = simulate(robot, q0, eta0, duration, torque, dt_control=dt)
    energy = np.array([robot.kinetic_energy(q, e) + robot.potential_energy(q) for q, e in zip(result.q, result.eta)])
    power = np.einsum("ij,ij->i", result.tau[:-1], 0.5 * (result.eta[1:] + result.eta[:-1]))
    work = np.concatenate([[0.0], np.cumsum(power * dt)])
    return float(np.abs((energy - energy[0]) - work).max()), float(np.abs(work).max())
