"""The ground's limits on one node of the plan: traction cones and the tip margin, with their Jacobians.

The job: the inequality constraints g(x, u) >= 0 of the optimal-control
problem that keep the plan inside what the ground can give, from the same
model of the ground's forces the rolling plant is measured with
(:mod:`mobman_pin.model.supports`, docs/design.md, section 19):

    g_i     = mu N_i - sqrt(F_long,i^2 + F_lat,i^2 + eps^2)    i = right, left wheel   (traction cone)
    g_2+j   = N_j - N_min                                       j = the tipping supports (tip margin)

N_j [N] the supports' normal loads, F_long,i the wheels' longitudinal forces
(the rolling constraints' multipliers), F_lat,i their shares of the lateral
force (in proportion to the wheels' loads), mu the ground's friction, N_min
the tip margin [N] and eps = :data:`SMOOTHING` [N], which makes the cone
differentiable at zero force (and eps / N conservative in mu). The tipping
supports are every support of a tripod (two wheels and one caster, statics'
loads: a negative one is a support the ground would pull) and the two
wheels of a robot on sprung casters (TIAGo: a caster's spring load is never
below 0, it lifts at 0 by the rule's construction, and two of TIAGo's rest
unloaded; the platform tips when a wheel's load reaches 0).

Every one of them is a function of the ground's wrench w at O in B's axes
(f_x, f_y, f_z [N], n_x, n_y, n_z [N m], ``SupportForces.wrench_base``) alone,
and w is the root's spatial force of the robot's RNEA at (q, S eta, S etadot).
Its Jacobian comes from Pinocchio's RNEA derivatives on a free-flyer twin of
the controller's model (the same bodies and joints, the planar root replaced
by a free flyer), whose six root torques are w at B (checked against the
planar model by tests/test_support_loads.py): with P the embedding of the
planar tangent (dx, dy, dphi, joints) into the free flyer's (dx, dy, 0, 0, 0,
dphi, joints) and etadot = f(q, eta, tau) (eq. 5),

    dw/dx = X [T_q P,  T_v P S] + X T_a P S d etadot/dx,    dw/du = X T_a P S d etadot/dtau

(T_q, T_v, T_a the root rows of d rnea / d q, d v, d a; X the move from B to
O). dg/dw is written out (statics of a tripod, minimum norm) or, for sprung
casters, taken by central differences of the piecewise-linear load rule
(:func:`mobman_pin.model.supports.sprung_loads_of`) in its three inputs.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...exceptions import ConfigurationError
from ...model.robot import ROOT_JOINT, MobileManipulator
from ...model.supports import SupportLayout, sprung_loads_of, support_layout

#: Smoothing force eps [N] of the traction cone's norm (see the module's docstring).
SMOOTHING: float = 1e-2

#: Step [N, N m] of the central differences of the springs' load rule.
_SPRING_STEP: float = 1e-6


def free_flyer_twin(model: pin.Model) -> pin.Model:
    """The same bodies and joints as ``model`` on a free-flyer root instead
    of its planar one: joint 1 becomes a ``JointModelFreeFlyer`` at the same
    placement with the same body; every other joint, placement and inertia is
    copied. The root's six RNEA torques of this twin are the ground's wrench
    on the robot at B (in B's axes).

    Raises:
        ConfigurationError: ``model``'s first joint is not the planar root.
    """
    if model.names[1] != ROOT_JOINT or model.joints[1].shortname() != "JointModelPlanar":
        raise ConfigurationError(f"the model's first joint is not the planar root {ROOT_JOINT!r}")
    twin = pin.Model()
    twin.gravity = model.gravity
    for j in range(1, model.njoints):
        joint = pin.JointModelFreeFlyer() if j == 1 else model.joints[j]
        new = twin.addJoint(model.parents[j], joint, model.jointPlacements[j], model.names[j])
        twin.appendBodyToJoint(new, model.inertias[j], pin.SE3.Identity())
    return twin


class GroundConstraints:
    """g(x, u) >= 0 of one node: each wheel's traction cone and each support's margin.

    Args:
        robot: The controller's model.
        friction: The ground's friction coefficient mu [-].
        margin: The tip margin N_min [N].
        layout: The robot's supports (:func:`~mobman_pin.model.supports.support_layout`).

    Attributes:
        n: Rows of g: 2 (traction) + the tipping supports (tip).
        tipping: The supports (indices into ``layout.names``) of the tip rows.
        rule: "tripod" (three supports) or "springs" (sprung casters), as
            :func:`~mobman_pin.model.supports.support_forces` chooses.
    """

    def __init__(self, robot: MobileManipulator, friction: float, margin: float, layout: SupportLayout | None = None):
        self.robot = robot
        self.layout = support_layout(robot) if layout is None else layout
        self.friction, self.margin = float(friction), float(margin)
        self.rule = "tripod" if len(self.layout.names) == 3 else "springs"
        if self.rule == "springs" and self.layout.springs is None:
            raise ConfigurationError("more than one resting caster without springs: the loads are not determined")
        #: the supports of the tip rows (the module's docstring)
        self.tipping = np.arange(len(self.layout.names) if self.rule == "tripod" else 2)
        self.n = 2 + len(self.tipping)
        self.twin = free_flyer_twin(robot.model)
        self.twin_data = self.twin.createData()
        nv = robot.model.nv
        nv_ff = self.twin.nv
        P = np.zeros((nv_ff, nv))
        P[0, 0] = P[1, 1] = P[5, 2] = 1.0
        P[6:, 3:] = np.eye(nv - 3)
        self.P = P
        self.PS = P @ robot.S  # (nv_ff, k): a reduced velocity as the free flyer's
        # the force at B moved to O: n_O = n_B - (O - B) x f, O - B = (0, 0, h), h = the ground's height in B
        h = self.layout.ground_height
        X = np.eye(6)
        X[3, 1], X[4, 0] = h, -h
        self.X = X
        points = self.layout.ground_points
        self._statics = np.vstack([np.ones(len(points)), points[:, 1], -points[:, 0]])  # (3, n) N -> (f_z, n_x, n_y)
        self._statics_inverse = np.linalg.inv(self._statics) if self.rule == "tripod" else None
        self._AB_inv_T = np.linalg.inv(robot.A[:, 0:3].T)  # (f_x, f_y, n_z) -> lambda
        self.lower = np.zeros(self.n)
        self.upper = np.full(self.n, np.inf)

    def lift(self, q: np.ndarray) -> np.ndarray:
        """The free flyer's configuration of a planar q: B level on the
        ground, its yaw phi about z, the joints as they are."""
        c, s = float(q[2]), float(q[3])
        half = 0.5 * np.arctan2(s, c)
        return np.concatenate([[q[0], q[1], 0.0, 0.0, 0.0, np.sin(half), np.cos(half)], q[4:]])

    def wrench(self, q: np.ndarray, eta: np.ndarray, etadot: np.ndarray) -> np.ndarray:
        """The ground's wrench w (6,) on the robot at O in B's axes [N, N m]
        at the motion (q, S eta, S etadot)."""
        tau = pin.rnea(self.twin, self.twin_data, self.lift(q), self.PS @ eta, self.PS @ etadot)
        return self.X @ tau[:6]

    def wrench_derivatives(
        self, q: np.ndarray, eta: np.ndarray, etadot: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(w, dw/dq (6, nv), dw/deta (6, k), dw/detadot (6, k)) at fixed
        etadot; the caller chains etadot's own derivatives."""
        T_q, T_v, T_a = pin.computeRNEADerivatives(
            self.twin, self.twin_data, self.lift(q), self.PS @ eta, self.PS @ etadot
        )
        X = self.X
        w = X @ self.twin_data.tau[:6]
        return w, X @ (T_q[:6] @ self.P), X @ (T_v[:6] @ self.PS), X @ (T_a[:6] @ self.PS)

    def loads(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each support's normal load N (n,) [N] and dN/dw (n, 6) from the wrench w."""
        n = len(self.layout.names)
        J = np.zeros((n, 6))
        if self.rule == "tripod":
            assert self._statics_inverse is not None
            N = self._statics_inverse @ w[2:5]
            J[:, 2:5] = self._statics_inverse
            return N, J
        h = _SPRING_STEP
        probes = np.tile(w[2:5], (7, 1))
        for i in range(3):
            probes[1 + 2 * i, i] += h
            probes[2 + 2 * i, i] -= h
        N_all, _ = sprung_loads_of(
            self.layout.ground_points,
            self.robot.wheels.axle_x,
            self.layout.springs,
            probes[:, 0],
            probes[:, 1],
            probes[:, 2],
        )
        for i in range(3):
            J[:, 2 + i] = (N_all[1 + 2 * i] - N_all[2 + 2 * i]) / (2 * h)
        return N_all[0], J

    def evaluate(self, w: np.ndarray, jacobian: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        """g (n,) from the wrench w (module docstring), and dg/dw (n, 6) when ``jacobian``."""
        N, dN = self.loads(w)
        lam = self._AB_inv_T @ w[[0, 1, 5]]
        dlam = np.zeros((3, 6))
        dlam[:, [0, 1, 5]] = self._AB_inv_T
        s = N[0] + N[1]
        if abs(s) < 1e-9:
            s = 1e-9
        share = N[:2] / s
        longitudinal, lateral = lam[1:3], lam[0] * share
        norm = np.sqrt(longitudinal**2 + lateral**2 + SMOOTHING**2)
        g = np.empty(self.n)
        g[:2] = self.friction * N[:2] - norm
        g[2:] = N[self.tipping] - self.margin
        if not jacobian:
            return g, None
        d_share = np.vstack([N[1] * dN[0] - N[0] * dN[1], N[0] * dN[1] - N[1] * dN[0]]) / (s * s)
        d_lateral = share[:, None] * dlam[0][None, :] + lam[0] * d_share
        d_longitudinal = dlam[1:3]
        G = np.empty((self.n, 6))
        G[:2] = (
            self.friction * dN[:2]
            - (longitudinal[:, None] * d_longitudinal + lateral[:, None] * d_lateral) / (norm[:, None])
        )
        G[2:] = dN[self.tipping]
        return g, G

    def required_friction(self, w: np.ndarray) -> np.ndarray:
        """Each wheel's |(F_long, F_lat)| / N [-] at the wrench w (no smoothing): what the health check measures."""
        N, _ = self.loads(w)
        lam = self._AB_inv_T @ w[[0, 1, 5]]
        share = np.maximum(N[:2], 0.0) / max(np.maximum(N[:2], 0.0).sum(), 1e-300)
        return np.hypot(lam[1:3], lam[0] * share) / N[:2]
