"""The ground forces the rolling model needs: constraint forces, each support's normal load, traction and tip margins.

The rolling plant (:meth:`~mobman_pin.model.robot.MobileManipulator.state_derivative`)
integrates the reduced dynamics of eq. 4 on a planar root joint and never asks
whether the ground can hold the robot to its constraints (eqs. 2-3). This
module answers that at one sample (q, eta, etadot), with Pinocchio and numpy
only (docs/design.md, section 19, gives the derivation):

1. **The ground's wrench.** RNEA on the planar model at a = S etadot, gravity
   included, leaves in ``data.f[root]`` the spatial force the universe must
   transmit to the whole robot through the root joint: the sum over the bodies
   of I a + v x* I v - m g, i.e. the ground's total wrench on the robot (the
   motor torques are internal). Only its planar part (f_x, f_y, n_z) is the
   planar joint's generalized force; the other three (f_z, n_x, n_y) are what
   a level ground supplies to keep the base level, and hold the load transfer
   (tests/test_support_loads.py checks all six against a free-flyer model of
   the same URDF and against the centroidal momentum's rate).
2. **The rolling-constraint forces.** The planar part equals A_B^T lambda
   (A_B the base columns of A, eq. 2), so lambda = A_B^-T (f_x, f_y, n_z):
   lambda_0 is the lateral force [N] along B's y at the axle point
   (axle_x, 0), lambda_1 and lambda_2 the longitudinal forces [N] along B's x
   at the right and left wheel's contact point. They are the multipliers of
   the constrained dynamics (eq. 1, M vdot + C = E tau + A^T lambda), which
   ``pin.forwardDynamics`` stores in ``data.lambda_c`` with the same sign:
   forces on the robot.
3. **Normal loads** from (f_z, n_x, n_y) at the ground point O under B:
   sum N_k = f_z, sum y_k N_k = n_x, -sum x_k N_k = n_y. Two wheels and one
   caster are a tripod: three equations, three loads (``rule = "tripod"``).
   More casters on the ground (TIAGo's four) leave the loads to the
   suspension: with ``rule = "springs"`` (the default there) each caster
   rides on the preloaded spring the MuJoCo model gives it
   (:func:`mobman_pin.model.contacts.sprung`), the wheels are rigid and the
   rigid platform pitches about the wheels' contact line by the angle that
   balances the moments, a caster whose spring would pull lifting off
   (load 0). ``rule = "minimum_norm"`` takes the smallest loads (2-norm)
   that balance the wrench instead.
4. **Margins.** The centre of pressure (ZMP) of the normal loads and its
   signed distance to the support polygon's edge (positive inside); per
   wheel the friction coefficient the contact needs, |(F_long, F_lat)| / N,
   and its margin to the ground's mu.

Frames and units: B is the base frame (x forward, y left, z up, level in the
rolling model); O is the point of the ground right below B's origin
(``layout.ground_height`` below it when B is above the ground); forces in
[N], moments in [N m], lengths in [m]. The casters are frictionless (as in
the MuJoCo model), so the wheels take every tangential force.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..common.validation import check_finite_vector, choice, number
from ..exceptions import ConfigurationError
from .contacts import CASTER_CONTACT, CasterSprings, caster_spheres, sprung
from .contacts import GROUND_FRICTION as _MUJOCO_GROUND_FRICTION
from .robot import ROOT_JOINT, MobileManipulator

#: Ground friction coefficient mu [-] the margins are taken against when none
#: is given: rubber on a dry floor, the MuJoCo plant's default.
GROUND_FRICTION: float = _MUJOCO_GROUND_FRICTION

#: How the normal loads are shared: "tripod" (two wheels and one caster,
#: statically determinate), "springs" (more casters, each on its spring),
#: "minimum_norm" (more casters, the smallest loads that balance).
RULES: tuple[str, ...] = ("tripod", "springs", "minimum_norm")

#: Smallest area [m^2] of the support polygon; below, the supports are collinear.
_DEGENERATE: float = 1e-9


@dataclass(frozen=True)
class SupportLayout:
    """Where a robot touches the ground, read from its URDF as the MuJoCo
    model reads it (:func:`mobman_pin.model.contacts.build_spec`).

    Attributes:
        names: Each support's name, the MuJoCo contact geom's
            (``{link}_collision_{i}``): the right wheel, the left wheel, then
            the casters resting on the ground in the URDF's link order.
        kinds: "wheel" or "caster" for each support.
        points: Contact points (n, 3) in B [m]: a wheel's right below its
            centre on the rolling model's axle, (axle_x, y_i, z_i - r); a
            caster's the lowest point of its sphere.
        ground_height: z [m] of the ground in B with the wheels on it and B
            level (0 when B is on the ground, as on both shipped robots).
        stops: Names of the caster spheres within
            :data:`~mobman_pin.model.contacts.CASTER_TOLERANCE` of the ground
            but clear of it (more than
            :data:`~mobman_pin.model.contacts.CASTER_CONTACT`): they carry
            nothing while B is level (the paper robot's rear caster).
        springs: The resting casters' springs when more than one caster
            rests (the MuJoCo model's, :func:`~mobman_pin.model.contacts.sprung`),
            else None.
    """

    names: tuple[str, ...]
    kinds: tuple[str, ...]
    points: np.ndarray
    ground_height: float
    stops: tuple[str, ...]
    springs: CasterSprings | None

    @property
    def ground_points(self) -> np.ndarray:
        """The contact points' (x, y) [m] (n, 2) in B's axes from O, the
        ground point under B's origin."""
        return self.points[:, :2]


def support_layout(robot: MobileManipulator) -> SupportLayout:
    """The wheels' and resting casters' contact points of ``robot``.

    The ground's height is the wheel centres' mean height less the wheel
    radius at the neutral configuration; casters are the collision spheres
    fixed to B near the ground (:func:`mobman_pin.model.contacts.caster_spheres`),
    resting within :data:`~mobman_pin.model.contacts.CASTER_CONTACT`.

    Raises:
        ConfigurationError: No caster rests on the ground (two wheels alone
            do not stand), or the supports are collinear.
    """
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    urdf = robot.source.yourdfpy()
    geometry = robot.wheels
    centres_z = [float(data.oMi[model.getJointId(name)].translation[2]) for name in robot.wheel_joints]
    ground_height = float(np.mean(centres_z)) - geometry.radius
    names = [f"{urdf.joint_map[name].child}_collision_0" for name in robot.wheel_joints]
    kinds = ["wheel", "wheel"]
    points = [
        [geometry.axle_x, geometry.right_y, centres_z[0] - geometry.radius],
        [geometry.axle_x, geometry.left_y, centres_z[1] - geometry.radius],
    ]
    stops = []
    spheres = caster_spheres(model, urdf, ground_height)
    for link, i, pose, radius, gap in spheres:
        name = f"{link}_collision_{i}"
        if abs(gap) <= CASTER_CONTACT:
            names.append(name)
            kinds.append("caster")
            points.append(pose.translation - np.array([0.0, 0.0, radius]))
        else:
            stops.append(name)
    if len(names) < 3:
        raise ConfigurationError(
            f"no caster rests on the ground (within {CASTER_CONTACT * 1e3:g} mm) when the wheels touch it: "
            "two wheels alone do not stand, and their loads are not statics'"
        )
    layout = SupportLayout(
        names=tuple(names),
        kinds=tuple(kinds),
        points=np.array(points, dtype=float),
        ground_height=ground_height,
        stops=tuple(stops),
        springs=sprung(robot, [gap for *_, gap in spheres]),
    )
    if _polygon_area(layout.ground_points) < _DEGENERATE:
        raise ConfigurationError(f"the supports {layout.names} are collinear: the platform tips about their line")
    return layout


@dataclass(frozen=True)
class SupportForces:
    """The ground's forces on the robot at one sample of the rolling model.

    Frames: B the base frame (x forward, y left, z up, level); O the ground
    point right below B's origin; "at O in B's axes" is the frame G (origin
    O, B's axes), "world-aligned" the frame of origin O and the world's axes.
    Every force is the ground's on the robot.

    Attributes:
        layout: The supports (:class:`SupportLayout`); the arrays below of
            one entry per support follow ``layout.names``.
        wrench: The ground's total wrench on the robot at O, world-aligned:
            (f_x, f_y, f_z [N], n_x, n_y, n_z [N m]); f_z = m g at rest.
        wrench_base: The same wrench at O in B's axes (frame G) [N, N m].
        multipliers: The rolling constraints' multipliers lambda (3,) [N] in
            the rows of A (eq. 2): the lateral force along B's y at the axle
            point (axle_x, 0), the right wheel's and the left wheel's
            longitudinal force along B's x; positive along +y and +x (the
            sign of ``pin.forwardDynamics``' ``data.lambda_c``).
        longitudinal: Each wheel's longitudinal ground force (2,) [N], right
            then left, along B's x (positive pushes the robot forward):
            ``multipliers[1:]``.
        lateral: Each wheel's share of the lateral force (2,) [N] along B's
            y (positive to the left), the rule of this module: in proportion
            to the wheels' normal loads (negative loads counted as 0; equal
            halves when neither wheel is loaded). Only their sum
            ``multipliers[0]`` is the rolling model's.
        normal: Each support's normal load (n,) [N], positive pushing the
            robot up; a negative load is a support the ground would have to
            pull (it lifts off: the rolling model no longer holds).
        rule: How the normal loads were shared: one of :data:`RULES`.
        pitch: The platform's pitch [rad] about B's y (positive nose down)
            that the springs' rule found, 0 for the other rules.
        zmp: The centre of pressure of the normal loads (2,) [m], (x, y) in
            B's axes from O: (-n_y, n_x) / f_z; NaN when f_z <= 0.
        zmp_world: The same point's (x, y) in the world [m].
        zmp_margin: Signed distance [m] from the ZMP to the edge of the
            support polygon (the convex hull of ``layout`` ground points):
            positive inside, negative outside (the robot tips), -inf when
            f_z <= 0.
        min_normal: The smallest normal load [N].
        required_friction: Per wheel (2,) [-], |(longitudinal, lateral)| /
            normal: the friction coefficient the contact needs to roll
            without slipping; inf where the load is <= 0.
        friction: The ground's friction coefficient mu [-] of the margins.
        friction_margin: Per wheel (2,) [-], mu less the required friction:
            negative where the wheel slips; -inf where its load is <= 0.
        residual: max |S^T (M S etadot + C) - tau| [N m] over the joints,
            how far etadot is from the rolling plant's answer to the given
            torques (round-off when it is that answer); NaN when no torque
            was given.
    """

    layout: SupportLayout
    wrench: np.ndarray
    wrench_base: np.ndarray
    multipliers: np.ndarray
    longitudinal: np.ndarray
    lateral: np.ndarray
    normal: np.ndarray
    rule: str
    pitch: float
    zmp: np.ndarray
    zmp_world: np.ndarray
    zmp_margin: float
    min_normal: float
    required_friction: np.ndarray
    friction: float
    friction_margin: np.ndarray
    residual: float

    @property
    def wheel_normal(self) -> np.ndarray:
        """The two wheels' normal loads (2,) [N], right then left."""
        return self.normal[:2]

    @property
    def slips(self) -> bool:
        """Whether a wheel needs more friction than the ground's mu."""
        return bool(np.any(self.friction_margin < 0.0))

    @property
    def tips(self) -> bool:
        """Whether a support would have to pull (the ZMP outside, or on the
        edge of, the support polygon)."""
        return bool(self.min_normal < 0.0 or not self.zmp_margin > 0.0)


def support_forces(
    robot: MobileManipulator,
    q: np.ndarray,
    eta: np.ndarray,
    etadot: np.ndarray,
    tau: np.ndarray | None = None,
    data: pin.Data | None = None,
    *,
    friction: float = GROUND_FRICTION,
    rule: str | None = None,
    layout: SupportLayout | None = None,
) -> SupportForces:
    """The ground's forces on ``robot`` at the sample (q, eta, etadot).

    Args:
        robot: The robot (its planar Pinocchio model).
        q: Pinocchio configuration (nq,).
        eta: Reduced velocity (k,).
        etadot: Reduced acceleration (k,), e.g. the rolling plant's
            (:func:`rolling_support_forces` computes it).
        tau: The joint torques (k,) [N m] that produced etadot (motor
            torques plus disturbances and friction), to report the residual;
            None for none.
        data: A Pinocchio data of ``robot.model`` to work in; None makes one.
        friction: The ground's friction coefficient mu [-] of the margins.
        rule: How more than three supports share the normal load: one of
            :data:`RULES`; None takes "tripod" for three supports and
            "springs" for more.
        layout: The robot's :func:`support_layout`, to reuse one already read.

    Returns:
        The :class:`SupportForces`.

    Raises:
        ConfigurationError: A bad state or acceleration (wrong length, not
            finite, not normalized), a robot that does not stand
            (:func:`support_layout`), or a rule that does not fit the supports.
        ParameterError: A negative or non-finite friction, an unknown rule.
    """
    q, eta = robot.check_state(q, eta)
    etadot = check_finite_vector("etadot", etadot, robot.k)
    if tau is not None:
        tau = check_finite_vector("tau", tau, robot.k)
    mu = number("friction", friction, nonnegative=True)
    layout = support_layout(robot) if layout is None else layout
    n_casters = len(layout.names) - 2
    if rule is None:
        rule = "tripod" if n_casters == 1 else "springs"
    rule = choice("rule", rule, RULES)
    if (rule == "tripod") != (n_casters == 1):
        raise ConfigurationError(
            f"rule {rule!r} does not fit {len(layout.names)} supports: 'tripod' is two wheels and one caster, "
            "'springs' and 'minimum_norm' share the load of more"
        )
    if rule == "springs" and layout.springs is None:
        raise ConfigurationError("rule 'springs' needs sprung casters; this robot's layout has none")

    model = robot.model
    data = model.createData() if data is None else data
    root = model.getJointId(ROOT_JOINT)
    generalized = pin.rnea(model, data, q, robot.S @ eta, robot.S @ etadot)
    # the ground's wrench on the robot in B (the root joint's frame), moved to O
    at_ground = pin.SE3(np.eye(3), np.array([0.0, 0.0, layout.ground_height])).actInv(data.f[root])
    wrench_base = np.concatenate([at_ground.linear, at_ground.angular])
    c, s = float(q[2]), float(q[3])
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    wrench = np.concatenate([rotation @ at_ground.linear, rotation @ at_ground.angular])

    # constraint forces: the base rows of M a + C are A_B^T lambda (the base is not actuated)
    multipliers = np.linalg.solve(robot.A[:, 0:3].T, generalized[0:3])
    residual = np.nan
    if tau is not None:
        joint_forces = generalized - robot.A.T @ multipliers
        residual = float(np.max(np.abs(joint_forces[robot.eta_velocity_indices] - tau)))

    f_z, n_x, n_y = wrench_base[2], wrench_base[3], wrench_base[4]
    points = layout.ground_points
    pitch = 0.0
    if rule == "springs":
        normal, pitch = sprung_loads(points, robot.wheels.axle_x, layout.springs, f_z, n_x, n_y)
    else:
        equations = np.vstack([np.ones(len(points)), points[:, 1], -points[:, 0]])
        right_hand = np.array([f_z, n_x, n_y])
        if rule == "tripod":
            normal = np.linalg.solve(equations, right_hand)
        else:
            normal = np.linalg.pinv(equations) @ right_hand

    longitudinal = multipliers[1:3].copy()
    weights = np.maximum(normal[:2], 0.0)
    share = weights / weights.sum() if weights.sum() > 0.0 else np.array([0.5, 0.5])
    lateral = multipliers[0] * share
    tangential = np.hypot(longitudinal, lateral)
    loaded = normal[:2] > 0.0
    required = np.full(2, np.inf)
    required[loaded] = tangential[loaded] / normal[:2][loaded]
    margin = np.where(loaded, mu - required, -np.inf)

    if f_z > 0.0:
        zmp = np.array([-n_y, n_x]) / f_z
        zmp_margin = _signed_distance(zmp, convex_hull(points))
    else:
        zmp, zmp_margin = np.full(2, np.nan), -np.inf
    zmp_world = np.asarray(q[0:2], dtype=float) + rotation[:2, :2] @ zmp
    return SupportForces(
        layout=layout,
        wrench=wrench,
        wrench_base=wrench_base,
        multipliers=multipliers,
        longitudinal=longitudinal,
        lateral=lateral,
        normal=normal,
        rule=rule,
        pitch=float(pitch),
        zmp=zmp,
        zmp_world=zmp_world,
        zmp_margin=float(zmp_margin),
        min_normal=float(normal.min()),
        required_friction=required,
        friction=mu,
        friction_margin=margin,
        residual=residual,
    )


def rolling_support_forces(
    robot: MobileManipulator,
    q: np.ndarray,
    eta: np.ndarray,
    torque: np.ndarray,
    data: pin.Data | None = None,
    **options,
) -> SupportForces:
    """:func:`support_forces` at the rolling plant's own acceleration under
    ``torque`` (k,) [N m] (motor torques plus disturbances, as the plant
    applies them): etadot from
    :meth:`~mobman_pin.model.robot.MobileManipulator.state_derivative`.
    ``options`` are :func:`support_forces`' keywords."""
    q, eta = robot.check_state(q, eta)
    torque = check_finite_vector("torque", torque, robot.k)
    data = robot.create_data() if data is None else data
    etadot = robot.state_derivative(q, eta, torque, data)[robot.model.nv :]
    return support_forces(robot, q, eta, etadot, torque, data, **options)


def sprung_loads(
    points: np.ndarray, axle_x: float, springs: CasterSprings | None, f_z: float, n_x: float, n_y: float
) -> tuple[np.ndarray, float]:
    """Normal loads (n,) [N] and pitch [rad] of two rigid wheels (the first
    two points, on the line x = axle_x) and casters on preloaded springs:
    :func:`sprung_loads_of` at one sample."""
    loads, pitch = sprung_loads_of(points, axle_x, springs, np.array([f_z]), np.array([n_x]), np.array([n_y]))
    return loads[0], float(pitch[0])


def sprung_loads_of(
    points: np.ndarray,
    axle_x: float,
    springs: CasterSprings | None,
    f_z: np.ndarray,
    n_x: np.ndarray,
    n_y: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Normal loads (N, n) [N] and pitches (N,) [rad] of two rigid wheels
    (the first two points, on the line x = axle_x) and casters on preloaded
    springs, at N samples of the ground's (f_z, n_x, n_y).

    Pitching the rigid platform by theta about the wheels' contact line
    (positive nose down) compresses the spring of a caster at x_j by
    theta d_j, d_j = x_j - axle_x: its load is max(0, P + k theta d_j). The
    casters' moment about the wheel line, sum d_j N_j, must be
    T = -(n_y + axle_x f_z); it is piecewise linear and nondecreasing in
    theta, so theta is found exactly on the piece that crosses T (the pieces
    depend on the geometry alone). The wheels then take f_z and n_x less the
    casters' shares. When no theta gives T (every caster on one side of the
    axle and T of the other sign: the robot tips about the wheel line), the
    springs' linear law without lift-off is used, and some loads come out
    negative.
    """
    assert springs is not None
    preload, stiffness = springs.preload, springs.stiffness
    casters = points[2:]
    lever = casters[:, 0] - axle_x
    target = -(np.asarray(n_y, dtype=float) + axle_x * np.asarray(f_z, dtype=float))
    breaks = sorted({-preload / (stiffness * d) for d in lever if d != 0.0})
    edges = [-np.inf, *breaks, np.inf]
    theta = np.full(len(target), np.nan)
    for low, high in zip(edges[:-1], edges[1:]):
        if np.isinf(low) and np.isinf(high):
            probe = 0.0
        elif np.isinf(low):
            probe = high - 1.0
        elif np.isinf(high):
            probe = low + 1.0
        else:
            probe = 0.5 * (low + high)
        active = preload + stiffness * probe * lever > 0.0
        slope = stiffness * float(np.sum(lever[active] ** 2))
        if slope == 0.0:
            continue
        candidate = (target - preload * float(np.sum(lever[active]))) / slope
        fits = np.isnan(theta) & (low <= candidate) & (candidate <= high)
        theta[fits] = candidate[fits]
    tips = np.isnan(theta)  # the linear law, every caster kept
    theta[tips] = (target[tips] - preload * float(np.sum(lever))) / (stiffness * float(np.sum(lever**2)))
    caster_loads = preload + stiffness * theta[:, None] * lever[None, :]
    caster_loads = np.where(tips[:, None], caster_loads, np.maximum(caster_loads, 0.0))
    (y_right, y_left) = points[0, 1], points[1, 1]
    rest_z = np.asarray(f_z, dtype=float) - caster_loads.sum(axis=1)
    rest_x = np.asarray(n_x, dtype=float) - caster_loads @ casters[:, 1]
    left = (rest_x - y_right * rest_z) / (y_left - y_right)
    return np.column_stack([rest_z - left, left, caster_loads]), theta


def _polygon_area(points: np.ndarray) -> float:
    """Area [m^2] of the convex hull of the points (m, 2)."""
    hull = convex_hull(points)
    x, y = hull[:, 0], hull[:, 1]
    return 0.5 * abs(float(x @ np.roll(y, -1) - y @ np.roll(x, -1)))


def convex_hull(points: np.ndarray) -> np.ndarray:
    """The convex hull's vertices (h, 2), counter-clockwise (Andrew's
    monotone chain)."""
    ordered = sorted(map(tuple, np.asarray(points, dtype=float).tolist()))

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in ordered:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(ordered):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=float)


def _signed_distance(point: np.ndarray, hull: np.ndarray) -> float:
    """Distance [m] from ``point`` to the edge of the convex polygon
    ``hull`` (counter-clockwise vertices): positive inside, negative outside."""
    starts, ends = hull, np.roll(hull, -1, axis=0)
    edges = ends - starts
    lengths = np.linalg.norm(edges, axis=1)
    relative = point - starts
    # distance to each edge's line, positive on its inner (left) side
    inward = (edges[:, 0] * relative[:, 1] - edges[:, 1] * relative[:, 0]) / lengths
    if np.all(inward >= 0.0):
        return float(inward.min())
    along = np.clip(np.einsum("ij,ij->i", relative, edges) / lengths**2, 0.0, 1.0)
    nearest = starts + along[:, None] * edges
    return -float(np.linalg.norm(nearest - point, axis=1).min())
