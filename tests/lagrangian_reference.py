"""A closed-form Lagrangian model of the paper robot, derived with sympy.

Written from Table 1 and the geometry of DESIGN.md sections 1-2 only: no
Pinocchio, no URDF. Generalized coordinates q = (x, y, phi, th_r, th_l, th_1,
th_2); the reduction qdot = S(q) eta with eta = (dth_r, dth_l, dth_1, dth_2)
gives M~ = S^T M S and C~ = S^T (c + M Sdot eta), eq. 4.
"""

from functools import lru_cache

import numpy as np
import sympy as sp

# Table 1, SI units (inertias read as kg m^2, DESIGN.md section 1)
B, D, R = 0.168, 0.100, 0.051
L1, L2 = 0.508, 0.508
MC, MW, M1, M2 = 17.25, 0.1, 1.07, 1.07
IC, I1, I2 = 3e-5, 2.6e-4, 2.6e-4
IW_AXLE, IW_DIAMETER = MW * R**2 / 2, MW * R**2 / 4


@lru_cache(maxsize=1)
def reduced_model():
    """Returns f(q7, eta) -> (M~ (4x4), C~ (4,)) as numpy functions."""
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
        MC * speed2(point(D, 0)) / 2 + IC * phid**2 / 2
        + MW * speed2(point(0, -B)) / 2 + MW * speed2(point(0, B)) / 2
        + IW_AXLE * (thrd**2 + thld**2) / 2 + IW_DIAMETER * 2 * phid**2 / 2
        + M1 * speed2(com1) / 2 + I1 * (phid + th1d) ** 2 / 2
        + M2 * speed2(com2) / 2 + I2 * (phid + th1d + th2d) ** 2 / 2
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
