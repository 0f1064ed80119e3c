"""Active disturbance rejection: a linear extended state observer per output (``controller.law = "adrc"``).

Each output row i of the decoupled system is modelled as

    y'' = v + f          [m/s^2]

with v the output acceleration the applied torque gives on the nominal
model, v = Phi M~^-1 (tau_applied - C~) + Phidot eta (eq. 15 with eq. 4,
from the previous sample's Phi, M~, C~, Phidot eta through the ``record``
hook and the torque held since), and f the lumped disturbance (what the
nominal model gets wrong, the outside forces). The observer's state is
z = (y, y', f, f', ..., f^(m-1)) (n = m + 2 numbers per row): ``order``
m = 1 is the classic extended state observer (J. Han, "From PID to active
disturbance rejection control", IEEE Trans. Ind. Electron. 56(3), 2009;
Z. Gao, "Scaling and bandwidth-parameterization based controller tuning",
ACC 2003), m > 1 the generalised proportional-integral (GPI) observer, f a
polynomial of degree m - 1 in time (A. Morales, H. Sira-Ramirez and J. A.
Somolinos, "Robust control of underactuated wheeled mobile manipulators
using GPI disturbance observers", Multibody System Dynamics, 2013; H.
Sira-Ramirez et al., *Active Disturbance Rejection Control of Dynamic
Systems: A Flatness Based Approach*, Butterworth-Heinemann 2017): m = 2
follows a ramp of f with no lag.

**Discretisation** (R. Miklosovic, A. Radke and Z. Gao, "Discrete
implementation and generalization of the extended state observer", ACC
2006, the current estimator): the chain z' = A z + B v (A the shift, B on
y') is exact at the samples for v held over the period (the torque is),
Phi_d = e^(A T), Gamma = (T^2 / 2, T, 0, ...); per sample k

    z-(k)  = Phi_d z(k-1) + Gamma v(k-1)             (predict)
    z(k)   = z-(k) + L (y(k) - z-_1(k))              (correct with the measured y)

and L is placed so that Phi_d - Phi_d L e_1^T has every eigenvalue at
beta = exp(-omega_o T), the image of the continuous design's (s + omega_o)^n
(Gao's bandwidth parameterisation): the estimation error obeys
e(k+1) = (Phi_d - Phi_d L e_1^T) e(k) exactly when f follows the model, and
is stable at any T. The first sample initialises z = (y, Phi eta, 0, ...).

**Control** (Gao 2003): the observer's y and y' in a PD, its f subtracted,

    zeta = yd'' + 2 omega_c (yd' - z_2) + omega_c^2 (yd - z_1) - z_3,

so that with z = x the error obeys e'' + 2 omega_c e' + omega_c^2 e = 0.
Defaults (design section 18): omega_c = sqrt(Kp) / 2 = 5 rad/s
(:data:`OMEGA_C`): the paper's PD's natural frequency sqrt(Kp) = 10 rad/s
drives TIAGo's 1.9 m initial error at up to 0.37 omega_c e(0) = 7 m/s and
its run diverges; omega_o = 50 omega_c = 250 rad/s (:data:`OMEGA_O`,
omega_o T = 0.25): the estimate of f lags a ramp by 3 / omega_o = 12 ms, as
the paper's arm observer (1 / l = 10 ms), where the 3 to 5 omega_c of the
usual rule leave the paper robot's impacts 0.2 to 0.3 m of error.

State: (started, z (p, n) row by row, G = Phi M~^-1 (p, k) row by row,
g = Phidot eta - G C~ (p,)): v(k-1) = G tau_applied + g.
"""

from __future__ import annotations

import math

import numpy as np

from ...exceptions import ParameterError
from ...model import paper
from .base import Knob, LawEntry, OuterLoop, checked_state, control_period, joints, law_gains

KIND = "adrc"

#: omega_c [rad/s]: half the natural frequency sqrt(Kp) of the paper's PD (5).
OMEGA_C: float = 0.5 * math.sqrt(paper.KP)

#: omega_o [rad/s]: 50 omega_c (250).
OMEGA_O: float = 50.0 * OMEGA_C

#: The observer's default order (1: the classic ESO) and the largest allowed.
ORDER, MAX_ORDER = 1, 4

#: The ``[controller]`` keys of this law, with their defaults.
KEYS: dict[str, float | int] = {"omega_c": OMEGA_C, "omega_o": OMEGA_O, "order": ORDER}


def check_order(value) -> int:
    """``order`` as an int in 1..MAX_ORDER, or ParameterError ``controller.order``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or value != int(value):
        raise ParameterError("controller.order", value, f"expected an integer from 1 to {MAX_ORDER}")
    if not 1 <= int(value) <= MAX_ORDER:
        raise ParameterError("controller.order", value, f"expected an integer from 1 to {MAX_ORDER}")
    return int(value)


def chain(n: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi_d (n, n), Gamma (n,)): the integrator chain of n states over T
    = dt [s], v entering the second state, held over the period."""
    Phi = np.zeros((n, n))
    for i in range(n):
        for j in range(i, n):
            Phi[i, j] = dt ** (j - i) / math.factorial(j - i)
    Gamma = np.zeros(n)
    Gamma[0], Gamma[1] = 0.5 * dt * dt, dt
    return Phi, Gamma


def observer_gain(n: int, dt: float, omega_o: float) -> np.ndarray:
    """The current estimator's L (n,): every eigenvalue of Phi_d - Phi_d L e_1^T
    at exp(-omega_o dt) (Ackermann's formula on the dual system)."""
    Phi, _ = chain(n, dt)
    beta = math.exp(-omega_o * dt)
    H = np.eye(n)[0]
    observability = np.array([H @ np.linalg.matrix_power(Phi, i) for i in range(n)])
    # (z - beta)^n evaluated at Phi_d
    polynomial = np.linalg.matrix_power(Phi - beta * np.eye(n), n)
    predictor = polynomial @ np.linalg.solve(observability, np.eye(n)[:, -1])
    return np.linalg.solve(Phi, predictor)


class ADRCLaw(OuterLoop):
    """ADRC with the extended state (order 1) or GPI (order > 1) observer.

    Args:
        p: Number of outputs.
        k: Number of joints (eta's size).
        omega_c: The controller's bandwidth [rad/s], one or one per output, each > 0.
        omega_o: The observer's bandwidth [rad/s], each > 0.
        order: m, the observer's extended states (1 to :data:`MAX_ORDER`).
        dt: The control period T [s].

    Raises:
        ParameterError: A bandwidth not > 0, not finite or of the wrong
            length; an order that is not an integer in 1..4.
    """

    kind = KIND
    twin = "ADRCLaw"

    def __init__(self, p: int, k: int | None, omega_c=OMEGA_C, omega_o=OMEGA_O, order=ORDER, dt=paper.CONTROL_PERIOD):
        super().__init__(p)
        self.k = joints(k)
        self.omega_c = law_gains("controller.omega_c", omega_c, self.p)
        self.omega_o = law_gains("controller.omega_o", omega_o, self.p)
        self.order = check_order(order)
        self.dt = control_period(dt)
        self.n = self.order + 2
        self.Phi, self.Gamma = chain(self.n, self.dt)
        self.L = np.array([observer_gain(self.n, self.dt, w) for w in self.omega_o])  # (p, n)
        self.reset()

    def reset(self) -> None:
        self.started = False
        self.z = np.zeros((self.p, self.n))
        self.G = np.zeros((self.p, self.k))
        self.g = np.zeros(self.p)

    def acceleration(self, tau_previous: np.ndarray) -> np.ndarray:
        """v (p,) [m/s^2]: the output acceleration tau_previous (k,) [N m]
        gave on the nominal model at the last sample."""
        return self.G @ tau_previous + self.g

    def zeta(self, t, y, ydot, yd, yd_dot, yd_ddot, tau_previous) -> np.ndarray:
        if self.started:
            predicted = self.z @ self.Phi.T + np.outer(self.acceleration(tau_previous), self.Gamma)
            self.z = predicted + self.L * (y - predicted[:, 0])[:, None]
        else:
            self.z = np.zeros((self.p, self.n))
            self.z[:, 0], self.z[:, 1] = y, ydot
            self.started = True
        z1, z2, z3 = self.z[:, 0], self.z[:, 1], self.z[:, 2]
        w = self.omega_c
        return yd_ddot + 2.0 * w * (yd_dot - z2) + w * w * (yd - z1) - z3

    def record(self, outputs, M: np.ndarray, C: np.ndarray) -> None:
        """Keep G = Phi M~^-1 and g = Phidot eta - G C~ of this sample."""
        self.G = np.linalg.solve(M, outputs.Phi.T).T
        self.g = outputs.phidot_eta - self.G @ C

    def disturbance(self) -> np.ndarray:
        """The estimate of f (p,) [m/s^2] at the last sample."""
        return self.z[:, 2].copy()

    def state(self) -> np.ndarray:
        return np.concatenate([[float(self.started)], self.z.reshape(-1), self.G.reshape(-1), self.g])

    def set_state(self, state) -> None:
        p, n, k = self.p, self.n, self.k
        array = checked_state(self, state, 1 + p * n + p * k + p)
        self.started = bool(array[0])
        self.z = array[1 : 1 + p * n].reshape(p, n).copy()
        self.G = array[1 + p * n : 1 + p * n + p * k].reshape(p, k).copy()
        self.g = array[1 + p * n + p * k :].copy()

    def core_settings(self) -> tuple[str, dict]:
        return self.twin, {
            "omega_c": self.omega_c,
            "eso_transition": self.Phi,
            "eso_input": self.Gamma,
            "eso_gain": self.L,
            "dt": self.dt,
        }


#: The observer's bandwidths [rad/s] the tuning study tries.
OMEGA_O_GRID: tuple[float, ...] = (25.0, 50.0, 100.0, 150.0, 250.0, 400.0, 600.0, 1000.0)

#: ``controller.law = "adrc"``; tuned by the observer's bandwidth, with the
#: extended state observer and with the GPI observer of order 2 ("gpi").
ENTRY = LawEntry(
    KIND,
    KEYS,
    ADRCLaw,
    lambda values, p, dt, kp, kd, k: ADRCLaw(p, k, values["omega_c"], values["omega_o"], values["order"], dt),
    (
        Knob(KIND, KIND, "omega_o [rad/s] (omega_c = 5 rad/s)", OMEGA_O_GRID, lambda v: {"omega_o": v}),
        Knob(
            "gpi",
            KIND,
            "omega_o [rad/s] (order 2, omega_c = 5 rad/s)",
            OMEGA_O_GRID,
            lambda v: {"omega_o": v, "order": 2},
        ),
    ),
    reads_pd_gains=False,
)
