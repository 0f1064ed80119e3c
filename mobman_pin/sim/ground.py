"""The rolling plant's ground forces over a whole run: each support's normal
load, the friction each wheel needs and the centre of pressure's margin, as
series of the result (docs/design.md, sections 19 and 21).

:func:`ground_series` is :func:`mobman_pin.model.supports.support_forces`
over every sample of a result at once: at sample i the plant's acceleration
under the torque it applied there (the held tau_i, the disturbance d_i and
the joint friction at eta_i, as the loop records them), Pinocchio's RNEA for
the ground's wrench and the KKT multipliers of the rolling constraints, then
the supports' loads, the wheels' friction and the centre of pressure for all
samples in arrays. The same function serves both backends (the compiled
core records the same series), so the series agree wherever the runs do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..compiled import bridge
from ..model.robot import ROOT_JOINT, MobileManipulator
from ..model.supports import SupportLayout, convex_hull, sprung_loads_of, support_layout


@dataclass(frozen=True)
class GroundSeries:
    """The ground series of a run (:data:`~mobman_pin.results.result.GROUND_SERIES`).

    Attributes:
        names: The supports, as ``support_layout(robot).names``.
        normal: Normal load [N] (N, s) on each support.
        wheel_friction: Friction coefficient [-] (N, 2) each wheel needs; inf
            where its load is <= 0.
        zmp_margin: Centre of pressure's signed distance [m] (N,) to the
            support polygon's edge; -inf where the vertical force is <= 0.
    """

    names: tuple[str, ...]
    normal: np.ndarray
    wheel_friction: np.ndarray
    zmp_margin: np.ndarray


def _signed_distances(points: np.ndarray, hull: np.ndarray) -> np.ndarray:
    """Signed distance [m] of each point (N, 2) to the convex polygon's edge
    (counter-clockwise vertices): positive inside, negative outside."""
    starts, edges = hull, np.roll(hull, -1, axis=0) - hull
    lengths = np.linalg.norm(edges, axis=1)
    relative = points[:, None, :] - starts[None, :, :]
    inward = (edges[None, :, 0] * relative[:, :, 1] - edges[None, :, 1] * relative[:, :, 0]) / lengths
    inside = np.all(inward >= 0.0, axis=1)
    along = np.clip(np.einsum("nij,ij->ni", relative, edges) / lengths**2, 0.0, 1.0)
    nearest = starts[None] + along[:, :, None] * edges[None]
    outside = np.linalg.norm(nearest - points[:, None, :], axis=2).min(axis=1)
    return np.where(inside, inward.min(axis=1), -outside)


def _ground_wrenches(robot: MobileManipulator, q: np.ndarray, eta: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """Per sample (N, 9): the root joint's spatial force on the robot (linear [N], angular [N m], in B) and
    the base rows of the generalized force, at the rolling plant's acceleration under ``torque``: the
    Python twin of ``_core.Robot.ground_wrenches``."""
    model, data = robot.model, robot.create_data()
    root = model.getJointId(ROOT_JOINT)
    S, A, joints = robot.S, robot.A, robot.eta_velocity_indices
    drift = np.zeros(A.shape[0])  # -Adot v: A is constant in these coordinates
    generalized_torque = np.zeros(model.nv)
    velocity = eta @ S.T
    out = np.empty((len(q), 9))
    for i in range(len(q)):
        # etadot = M~^-1 (tau - S^T b) as the plant solves it (MobileManipulator.state_derivative)
        pin.crba(model, data, q[i])
        pin.nonLinearEffects(model, data, q[i], velocity[i])
        generalized_torque[joints] = torque[i]
        a = pin.forwardDynamics(model, data, generalized_torque, A, drift)
        generalized = pin.rnea(model, data, q[i], velocity[i], a)
        root_force = data.f[root]
        out[i, :3], out[i, 3:6], out[i, 6:9] = root_force.linear, root_force.angular, generalized[0:3]
    return out


def ground_series(
    robot: MobileManipulator,
    q: np.ndarray,
    eta: np.ndarray,
    torque: np.ndarray,
    layout: SupportLayout | None = None,
    compiled: bool = False,
) -> GroundSeries:
    """The ground series of the samples (q_i, eta_i) under ``torque`` (N, k)
    [N m] (what the plant applies there: motors, disturbances, friction).

    The normal loads follow :func:`~mobman_pin.model.supports.support_forces`'
    rule: statics for a tripod, the casters' springs for more supports; the
    lateral force is shared in proportion to the wheels' loads. ``compiled``
    takes the accelerations and wrenches from the compiled core's twin
    (``_core.Robot.ground_wrenches``, where it is built): a run of the
    compiled loop is measured by the compiled core, a Python run in Python.
    """
    layout = support_layout(robot) if layout is None else layout
    q, eta, torque = (np.ascontiguousarray(a, dtype=float) for a in (q, eta, torque))
    twin = bridge.robot(robot) if compiled and bridge.available() else None
    if twin is not None and not isinstance(twin, str):
        passed = twin.ground_wrenches(q, eta, torque, robot.S)
    else:
        passed = _ground_wrenches(robot, q, eta, torque)
    force, generalized = passed[:, :6], passed[:, 6:9]
    # the constraints' multipliers: the base rows of M a + C are A_B^T lambda (the base is not actuated)
    multipliers = np.linalg.solve(robot.A[:, 0:3].T, generalized.T).T
    # moved from B's origin to O, the ground point below it: n_O = n_B - (O - B) x f, O - B = (0, 0, h)
    h = layout.ground_height
    wrench = force.copy()
    wrench[:, 3] += h * force[:, 1]
    wrench[:, 4] -= h * force[:, 0]
    f_z, n_x, n_y = wrench[:, 2], wrench[:, 3], wrench[:, 4]
    points = layout.ground_points
    if layout.springs is not None:
        normal = sprung_loads_of(points, robot.wheels.axle_x, layout.springs, f_z, n_x, n_y)[0]
    else:
        equations = np.vstack([np.ones(len(points)), points[:, 1], -points[:, 0]])
        normal = np.linalg.solve(equations, np.column_stack([f_z, n_x, n_y]).T).T
    wheels = normal[:, :2]
    weights = np.maximum(wheels, 0.0)
    total = weights.sum(axis=1, keepdims=True)
    share = np.where(total > 0.0, weights / np.where(total > 0.0, total, 1.0), 0.5)
    tangential = np.hypot(multipliers[:, 1:3], multipliers[:, :1] * share)
    with np.errstate(divide="ignore", invalid="ignore"):
        need = np.where(wheels > 0.0, tangential / wheels, np.inf)
        zmp = np.column_stack([-n_y, n_x]) / f_z[:, None]
    margin = np.full(len(q), -np.inf)
    standing = f_z > 0.0
    if standing.any():
        margin[standing] = _signed_distances(zmp[standing], convex_hull(points))
    return GroundSeries(layout.names, normal, need, margin)
