"""The MuJoCo model of a mobile manipulator, built with ``mujoco.MjSpec``.

:func:`build_spec` turns a :class:`~mobman_pin.model.robot.MobileManipulator`
(its Pinocchio model and its checked URDF) into an ``MjSpec``, element by
element; no MJCF is written or read. docs/design.md, "The MuJoCo plant",
gives the reasons for every choice below.

- **Bodies.** One MuJoCo body per Pinocchio joint, in Pinocchio's order: the
  root body B (the URDF's root link, with everything rigidly attached to it,
  locked joints included) hangs from a free joint; every other body sits at
  Pinocchio's joint placement and carries Pinocchio's inertia (mass, centre
  of mass, full tensor about it), so masses and inertias are Pinocchio's by
  construction. Hinge or slide axes are read from each joint's motion
  subspace; arm limits are the URDF's (Pinocchio's position limits).
- **Contact geometry.** Only the ground, the wheels and the casters collide.
  Each wheel's URDF collision cylinder becomes the ellipsoid inscribed in
  it (one contact point on the wheel's mid-plane, as the rolling-constraint
  model's wheel has), or MuJoCo's cylinder itself, which touches a plane at
  both rims (:data:`WHEEL_SHAPES`). Casters are the collision spheres fixed
  to B whose lowest point is on the ground (within :data:`CASTER_TOLERANCE`)
  when the wheels touch it; they are frictionless (condim 1). A robot with
  more than one caster on the ground (TIAGo's four) would share its weight
  by the contacts' compliance; its casters ride on preloaded springs instead
  (:func:`sprung`, :data:`CASTER_SUSPENSION`), slides that only MuJoCo's
  model has.
- **Actuators.** A direct torque motor (gear 1) on each wheel and arm joint,
  in eta order, its ``ctrlrange`` the URDF effort limit (MuJoCo clamps the
  command there) unless ``effort_limits=False``.
- **Ground.** An infinite plane of friction mu, or, with a
  :class:`GroundPatch`, five boxes whose top faces are the plane z = 0: the
  patch (a rectangle of its own friction) and four around it of friction
  mu, each outranking the wheels (:data:`GROUND_PRIORITY`), so the friction
  a wheel's contact gets is the tile's under it.
- **Joint friction.** The package's :class:`~mobman_pin.sim.friction.Friction`
  maps onto MuJoCo's joint ``damping`` (viscous b_i [N m s/rad]) and
  ``frictionloss`` (Coulomb F_i [N m]).

``mujoco`` is imported by the caller (:mod:`mobman_pin.mujoco.plant`) and
passed in, so that importing this module does not need it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..common.validation import choice, number, numbers
from ..exceptions import ConfigurationError, ParameterError, URDFError
from ..model.contacts import (
    CASTER_CONTACT,
    CASTER_TOLERANCE,
    CasterSprings,
    caster_spheres,
    link_placement,
    shape_origin,
    sprung,
)
from ..model.robot import ROOT_JOINT, MobileManipulator
from ..sim.friction import Friction

#: MuJoCo time step [s]: four steps per contact time constant, two per
#: millisecond control period.
#: How to install MuJoCo for the package: the extra every message names.
MUJOCO_INSTALL: str = "pip install 'mobman_pin[mujoco]'"

TIMESTEP: float = 5e-4

#: Smallest MuJoCo time step [s] a plant takes: 200 steps per contact time
#: constant (CONTACT_SOLREF), 1/50 of TIMESTEP. The reset's settle is then
#: 30 000 MuJoCo steps (some 0.3 s of CPU) and a 1 ms control sample 100 of
#: them, 50 times the default's cost; a finer step buys no accuracy the
#: contact model has and makes a run's cost unbounded (1e-8 s: 3e7 steps to
#: settle; 1e-12 s: more steps than MuJoCo counts).
MIN_TIMESTEP: float = 1e-5

#: Largest ground friction coefficient mu [-] a plant takes. Measured
#: coefficients of dry surfaces (rubber on concrete, clean metals) are below
#: 2; at 10 every wheel of the package's robots rolls without sliding under
#: any torque its motors have. Beyond some 1e100 MuJoCo's friction
#: constraints overflow (the settle's accelerations become inf and MuJoCo
#: resets the state, the contact forces NaN).
MAX_GROUND_FRICTION: float = 10.0


#: MuJoCo integrator: implicit in the velocity-dependent forces (joint
#: damping, the friction record's viscous part) without their Coriolis
#: derivatives, MuJoCo's recommended default.
INTEGRATOR: str = "implicitfast"

#: Contact softness (solref): time constant [s] and damping ratio of the
#: contact's mass-spring-damper, 2 ms (four TIMESTEPs; MuJoCo needs at least
#: two) and critically damped: a stiff, non-bouncing contact, whose static
#: penetration under the robot's weight is some 10 um.
CONTACT_SOLREF: tuple[float, float] = (0.002, 1.0)

#: Contact impedance (solimp): d0, dwidth [-], width [m], midpoint, power;
#: the impedance rises from 0.95 to 0.99 over 1 mm of penetration.
CONTACT_SOLIMP: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)

#: Friction cone: elliptic (isotropic in the ground plane, |f_t| <= mu f_n
#: exactly), and the ratio of frictional to normal constraint impedance.
CONE: str = "elliptic"
IMPRATIO: float = 10.0

#: Iterations of MuJoCo's no-slip pass: it removes the creep that soft
#: friction constraints allow inside the cone (the cone itself stays, so
#: wheels beyond mu f_n still slide).
NOSLIP_ITERATIONS: int = 20


#: Suffix of a sprung caster's body and slide joint names.
SPRING_SUFFIX: str = "_spring"

#: Joint limits and effort limits beyond this magnitude mean "none" (URDF
#: readers store a missing limit as the largest double).
UNLIMITED: float = 1e10

#: How a wheel's collision cylinder touches the ground: "ellipsoid" (the
#: default) replaces it by the ellipsoid inscribed in it, semi-axes r, r and
#: half its width, a rounded tyre touching the ground at one point on the
#: wheel's mid-plane, as the rolling-constraint model's wheel does;
#: "cylinder" keeps MuJoCo's cylinder, which a flat ground touches along a
#: line and MuJoCo's plane-cylinder collider at the line's two ends (the
#: rims), so a turning wheel scrubs (docs/design.md, "The MuJoCo plant").
WHEEL_SHAPES: tuple[str, ...] = ("ellipsoid", "cylinder")
WHEEL_SHAPE: str = "ellipsoid"

#: Name of the free joint of the base in the MuJoCo model.
FREE_JOINT: str = "base_free_joint"

#: Name of the ground plane geom (with a patch: the tile west of it).
GROUND: str = "ground"

#: Name of the low-friction patch's geom.
PATCH: str = "ground_patch"

#: Contact priorities. MuJoCo takes condim, friction, solref and solimp of
#: the geom of higher priority (the maximum of the two frictions only at
#: equal priority): on the plane (priority 0) the wheel's own parameters
#: win, its friction the ground's mu; the tiles of a patched ground outrank
#: the wheels, so a wheel's contact has the friction of the tile it is on;
#: the casters outrank everything and stay frictionless.
WHEEL_PRIORITY: int = 1
GROUND_PRIORITY: int = 2
CASTER_PRIORITY: int = 3

#: Half-width [m] of a patched ground (its tiles span +-GROUND_EXTENT in x
#: and y; a 30 s run at the paper's 2 m/s covers 60 m) and the tiles'
#: thickness [m] below z = 0.
GROUND_EXTENT: float = 200.0
GROUND_THICKNESS: float = 1.0

#: MuJoCo's convex-collision tolerance [m] on a patched ground. A wheel's
#: ellipsoid meets a box through MuJoCo's general convex collider (GJK and
#: EPA), not the analytic plane collider; at MuJoCo's default 1e-6 m (a
#: tenth of the 16 um static penetration) a 1 s run on tiles of the plane's
#: friction ends 0.2 mm and 0.3 mrad from the plane's, at 1e-14 m within
#: 1e-12 m and 1e-12 rad of it (tests/test_slip.py), at the same cost.
CCD_TOLERANCE: float = 1e-14

#: Suffix of the joint equality that holds each joint at its reset position
#: while the contacts settle (inactive otherwise).
HOLD_SUFFIX: str = "_hold"


@dataclass(frozen=True)
class ContactGeom:
    """A geom that touches the ground.

    Attributes:
        name: The MuJoCo geom's name.
        link: The URDF link it comes from.
        kind: "wheel" or "caster".
        radius: Cylinder or sphere radius [m].
    """

    name: str
    link: str
    kind: str
    radius: float


@dataclass(frozen=True)
class Layout:
    """What :func:`build_spec` put where, for the plant to read back.

    Attributes:
        joints: MuJoCo joint names of the Pinocchio joints after the root, in
            Pinocchio's order (they are Pinocchio's names).
        actuated: Names of the actuated joints, eta order.
        wheels: The two wheels' contact geoms (right, left).
        casters: The casters' contact geoms.
        ground_height: z of the ground in the base frame B when the wheels
            touch it and B is level [m] (0 when B is on the ground).
        effort_limits: The ctrlrange half-widths [N m] in eta order (inf
            where a joint has none or the limits are off).
    """

    joints: tuple[str, ...]
    actuated: tuple[str, ...]
    wheels: tuple[ContactGeom, ContactGeom]
    casters: tuple[ContactGeom, ...]
    ground_height: float
    effort_limits: np.ndarray


@dataclass(frozen=True)
class GroundPatch:
    """A rectangle of the ground with its own friction (scenario key
    ``plant.patch = { friction = ..., x = [x0, x1], y = [y0, y1] }``).

    Attributes:
        friction: Its Coulomb coefficient mu [-], >= 0.
        x, y: Its extent in the world frame [m], x0 < x1 and y0 < y1, inside
            +-:data:`GROUND_EXTENT`.

    Raises:
        ParameterError: A negative or non-finite friction; an extent that is
            not two finite numbers, empty, inverted or beyond the ground.
    """

    friction: float
    x: tuple[float, float]
    y: tuple[float, float]

    def __post_init__(self):
        object.__setattr__(self, "friction", check_ground_friction(self.friction, "plant.patch.friction"))
        for axis in ("x", "y"):
            name = f"plant.patch.{axis}"
            low, high = numbers(name, getattr(self, axis), 2)
            if not low < high:
                raise ParameterError(
                    name, [low, high], "must be [low, high] with low < high (an empty or inverted rectangle)"
                )
            if max(abs(low), abs(high)) >= GROUND_EXTENT:
                raise ParameterError(
                    name, [low, high], f"must lie inside +-{GROUND_EXTENT:g} m, the patched ground's extent"
                )
            object.__setattr__(self, axis, (low, high))

    def contains(self, x: float, y: float) -> bool:
        """Whether the ground point (x, y) [m] is on the patch (edges included)."""
        return self.x[0] <= x <= self.x[1] and self.y[0] <= y <= self.y[1]


def check_ground_friction(friction: object, name: str = "friction") -> float:
    """The ground's Coulomb coefficient mu [-] as a float: finite, >= 0 and
    at most :data:`MAX_GROUND_FRICTION`; ``name`` is the setting's in the error.

    Raises:
        ParameterError: Not a number, not finite, negative or too large.
    """
    mu = number(name, friction, nonnegative=True)
    if mu > MAX_GROUND_FRICTION:
        raise ParameterError(
            name, mu, f"must be at most {MAX_GROUND_FRICTION:g} (no dry ground grips harder than some 2)"
        )
    return mu


def check_timestep(timestep: object, name: str = "timestep") -> float:
    """MuJoCo's time step [s] as a float: finite and at least
    :data:`MIN_TIMESTEP`; ``name`` is the setting's in the error.

    Raises:
        ParameterError: Not a number, not finite, or below MIN_TIMESTEP.
    """
    step = number(name, timestep, positive=True, unit=" s")
    if step < MIN_TIMESTEP:
        raise ParameterError(
            name,
            step,
            f"must be at least {MIN_TIMESTEP:g} s (200 MuJoCo steps per contact time constant; a finer step "
            "only multiplies the run's cost)",
        )
    return step


def build_spec(
    mujoco: Any,
    robot: MobileManipulator,
    *,
    friction: float,
    joint_friction: Friction | None = None,
    timestep: float = TIMESTEP,
    effort_limits: bool = True,
    wheel_shape: str = WHEEL_SHAPE,
    patch: GroundPatch | None = None,
) -> tuple[Any, Layout]:
    """The robot on a ground plane, as an ``mujoco.MjSpec`` (not compiled).

    Args:
        mujoco: The imported ``mujoco`` module.
        robot: The robot; its Pinocchio model gives the bodies, its URDF the
            wheel and caster collision geometry.
        friction: Ground friction coefficient mu [-] of the wheels' contacts.
        joint_friction: Viscous and Coulomb friction of the actuated joints,
            or None for none.
        timestep: MuJoCo time step [s].
        effort_limits: Clamp each motor's command at the URDF effort limit.
        wheel_shape: One of :data:`WHEEL_SHAPES`.
        patch: A rectangle of the ground with its own friction, or None
            for a uniform ground (the plane).

    Returns:
        (the spec, its :class:`Layout`).

    Raises:
        ParameterError: A negative or non-finite friction or time step, or a
            friction record whose per-joint lists do not fit the robot.
        URDFError: A wheel link without a collision cylinder (or with one
            whose radius is not the robot's), or no caster.
    """
    mu = check_ground_friction(friction)
    wheel_shape = choice("wheel_shape", wheel_shape, WHEEL_SHAPES)
    timestep = check_timestep(timestep)
    model = robot.model
    spec = mujoco.MjSpec()
    spec.modelname = f"{model.name}_on_ground"
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = True
    spec.compiler.degree = False  # joint ranges in radians, as in the URDF
    option = spec.option
    option.timestep = timestep
    option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    option.impratio = IMPRATIO
    option.noslip_iterations = NOSLIP_ITERATIONS
    option.gravity = np.asarray(model.gravity.linear, dtype=float)

    if patch is None:
        ground = spec.worldbody.add_geom()
        ground.name = GROUND
        ground.type = mujoco.mjtGeom.mjGEOM_PLANE
        ground.size = [0.0, 0.0, 1.0]  # infinite plane
        ground.contype, ground.conaffinity = 0, 1
        ground.friction = [mu, 0.0, 0.0]
        ground.condim = 3
    else:
        option.ccd_tolerance = CCD_TOLERANCE
        _add_tiles(mujoco, spec, mu, patch)

    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    bodies: dict[int, Any] = {}
    root_id = model.getJointId(ROOT_JOINT)
    base = spec.worldbody.add_body()
    base.name = model.names[root_id]
    joint = base.add_freejoint()
    joint.name = FREE_JOINT
    _check_moving_body(robot, model.names[root_id], model.inertias[root_id], mujoco.mjMINVAL)
    _set_inertial(base, model.inertias[root_id])
    bodies[root_id] = base
    names = []
    for joint_id in range(root_id + 1, model.njoints):
        parent = bodies[model.parents[joint_id]]
        body = parent.add_body()
        body.name = model.names[joint_id]
        placement = model.jointPlacements[joint_id]
        body.pos = placement.translation
        body.quat = _quaternion(placement.rotation)
        _check_moving_body(robot, model.names[joint_id], model.inertias[joint_id], mujoco.mjMINVAL)
        _set_inertial(body, model.inertias[joint_id])
        _add_joint(mujoco, body, model, data, joint_id)
        hold = spec.add_equality()  # holds the joint while the contacts settle (reset)
        hold.name = f"{model.names[joint_id]}{HOLD_SUFFIX}"
        hold.type = mujoco.mjtEq.mjEQ_JOINT
        hold.objtype = mujoco.mjtObj.mjOBJ_JOINT
        hold.name1 = model.names[joint_id]
        hold.active = False
        bodies[joint_id] = body
        names.append(model.names[joint_id])

    b, F = (joint_friction or Friction()).coefficients(robot.k)
    limits = np.full(robot.k, np.inf)
    for i, name in enumerate(robot.joint_names):
        joint = spec.joint(name)
        joint.damping = [float(b[i]), 0.0, 0.0]  # linear term only (MuJoCo 4 takes a polynomial)
        joint.frictionloss = float(F[i])
        motor = spec.add_actuator()
        motor.name = f"{name}_motor"
        motor.trntype = mujoco.mjtTrn.mjTRN_JOINT
        motor.target = name
        motor.gear = [1.0, 0, 0, 0, 0, 0]
        effort = float(model.effortLimit[robot.eta_velocity_indices[i]])
        if effort_limits and 0.0 < effort < UNLIMITED:
            motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            motor.ctrlrange = [-effort, effort]
            limits[i] = effort
        else:
            motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE

    urdf = robot.source.yourdfpy()
    wheels, ground_height = _add_wheels(mujoco, robot, urdf, data, bodies, mu, wheel_shape)
    casters = _add_casters(mujoco, robot, urdf, bodies, ground_height)
    layout = Layout(
        joints=tuple(names),
        actuated=robot.joint_names,
        wheels=wheels,
        casters=casters,
        ground_height=ground_height,
        effort_limits=limits,
    )
    return spec, layout


def ground_tiles(patch: GroundPatch) -> list[tuple[str, tuple[float, float], tuple[float, float], bool]]:
    """The patched ground's tiles: (name, x extent, y extent [m], whether
    it is the patch), the patch and four tiles around it covering
    +-:data:`GROUND_EXTENT` without overlap (the west one named
    :data:`GROUND`)."""
    (x0, x1), (y0, y1), e = patch.x, patch.y, GROUND_EXTENT
    return [
        (PATCH, (x0, x1), (y0, y1), True),
        (GROUND, (-e, x0), (-e, e), False),
        (f"{GROUND}_east", (x1, e), (-e, e), False),
        (f"{GROUND}_south", (x0, x1), (-e, y0), False),
        (f"{GROUND}_north", (x0, x1), (y1, e), False),
    ]


def _add_tiles(mujoco: Any, spec: Any, mu: float, patch: GroundPatch) -> None:
    """The ground as boxes whose top faces are z = 0: the patch of its own
    friction and the tiles around it of friction mu, each outranking the
    wheels (:data:`GROUND_PRIORITY`) with the package's contact softness."""
    for name, (xa, xb), (ya, yb), is_patch in ground_tiles(patch):
        tile = spec.worldbody.add_geom()
        tile.name = name
        tile.type = mujoco.mjtGeom.mjGEOM_BOX
        tile.size = [0.5 * (xb - xa), 0.5 * (yb - ya), 0.5 * GROUND_THICKNESS]
        tile.pos = [0.5 * (xa + xb), 0.5 * (ya + yb), -0.5 * GROUND_THICKNESS]
        tile.contype, tile.conaffinity = 0, 1
        tile.priority = GROUND_PRIORITY
        tile.friction = [patch.friction if is_patch else mu, 0.0, 0.0]
        tile.condim = 3
        tile.solref = list(CONTACT_SOLREF)
        tile.solimp = list(CONTACT_SOLIMP)


def _quaternion(rotation: np.ndarray) -> list[float]:
    """MuJoCo's (w, x, y, z) of a rotation matrix."""
    x, y, z, w = pin.Quaternion(np.asarray(rotation)).coeffs()
    return [float(w), float(x), float(y), float(z)]


def _check_moving_body(robot: MobileManipulator, joint: str, inertia: pin.Inertia, minval: float) -> None:
    """The body a joint moves (its link and the links fixed to it) has the
    mass and principal moments MuJoCo requires of a moving body (each above
    ``minval``, MuJoCo's mjMINVAL). A point mass (a link with a mass and an
    all-zero tensor) is a body for Pinocchio, and the rolling plant takes
    it; MuJoCo refuses it when it compiles, in words that name its own
    element, so it is refused here naming the URDF and the joint.

    Raises:
        URDFError: A moving body MuJoCo cannot take.
    """
    mass = float(inertia.mass)
    principal = np.linalg.eigvalsh(np.asarray(inertia.inertia, dtype=float))
    if mass > minval and bool(np.all(principal > minval)):
        return
    what = "the base" if joint == ROOT_JOINT else f"the body joint {joint!r} moves"
    raise URDFError(
        robot.source.path,
        f"{what} (its link and those fixed to it) has mass {mass:g} kg and principal moments "
        f"({', '.join(f'{v:.3g}' for v in principal)}) kg m^2 about its centre of mass: a point mass, which "
        "the rolling plant takes but the MuJoCo plant cannot (MuJoCo needs a moving body's mass and moments "
        f"above {minval:g}): give its link an <inertia> with positive moments",
    )


def _set_inertial(body: Any, inertia: pin.Inertia) -> None:
    """Pinocchio's inertia on a MuJoCo body: mass [kg], centre of mass in the
    body frame [m], full tensor about it [kg m^2] (MuJoCo's order xx, yy, zz,
    xy, xz, yz)."""
    tensor = np.asarray(inertia.inertia)
    body.explicitinertial = True
    body.mass = float(inertia.mass)
    body.ipos = np.asarray(inertia.lever, dtype=float)
    body.fullinertia = [tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2], tensor[1, 2]]


def _add_joint(mujoco: Any, body: Any, model: pin.Model, data: pin.Data, joint_id: int) -> None:
    """The MuJoCo joint of a one-DOF Pinocchio joint at the body's origin:
    hinge or slide, its axis from the motion subspace, its URDF limits."""
    joint_model = model.joints[joint_id]
    motion = np.asarray(data.joints[joint_id].S).reshape(6, -1)
    if motion.shape[1] != 1:
        raise ConfigurationError(
            f"joint {model.names[joint_id]!r} has {motion.shape[1]} degrees of freedom; the MuJoCo plant "
            "builds one-DOF joints only"
        )
    linear, angular = motion[:3, 0], motion[3:, 0]
    joint = body.add_joint()
    joint.name = model.names[joint_id]
    revolute = bool(np.any(angular))
    joint.type = mujoco.mjtJoint.mjJNT_HINGE if revolute else mujoco.mjtJoint.mjJNT_SLIDE
    joint.axis = angular if revolute else linear
    joint.armature = float(model.armature[joint_model.idx_v])
    if joint_model.nq == 1:  # a continuous joint (cos, sin) has no limits
        lower = float(model.lowerPositionLimit[joint_model.idx_q])
        upper = float(model.upperPositionLimit[joint_model.idx_q])
        if lower < upper and max(abs(lower), abs(upper)) < UNLIMITED:
            joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            joint.range = [lower, upper]
            return
    joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE


def _contact_geom(mujoco: Any, body: Any, name: str, pose: pin.SE3) -> Any:
    """A geom of the robot that collides with the ground only, with the
    package's contact softness and its own parameters (priority 1)."""
    geom = body.add_geom()
    geom.name = name
    geom.pos = pose.translation
    geom.quat = _quaternion(pose.rotation)
    geom.contype, geom.conaffinity = 1, 0  # robot-ground only: no self-collision
    geom.priority = WHEEL_PRIORITY  # this geom's condim, friction, solref and solimp win on the plane
    geom.solref = list(CONTACT_SOLREF)
    geom.solimp = list(CONTACT_SOLIMP)
    return geom


def _add_wheels(
    mujoco: Any, robot: MobileManipulator, urdf: Any, data: pin.Data, bodies: dict, mu: float, wheel_shape: str
) -> tuple[tuple[ContactGeom, ContactGeom], float]:
    """Each wheel's URDF collision cylinders (``urdf`` as yourdfpy parsed
    it) as MuJoCo contact geoms of ``wheel_shape``; returns the wheels'
    geoms and the ground's height in B [m]."""
    model = robot.model
    wheels = []
    heights = []
    for joint_name in robot.wheel_joints:
        link = urdf.joint_map[joint_name].child
        found = link_placement(model, link)
        cylinders = [c for c in urdf.link_map[link].collisions if c.geometry is not None and c.geometry.cylinder]
        if found is None or not cylinders:
            raise URDFError(
                robot.source.path,
                f"wheel link {link!r} has no collision cylinder: the MuJoCo plant needs one to roll it on the ground",
            )
        parent, placement = found
        for i, shape in enumerate(cylinders):
            radius, length = float(shape.geometry.cylinder.radius), float(shape.geometry.cylinder.length)
            if not abs(radius - robot.wheels.radius) <= 1e-9:  # NaN-safe
                raise URDFError(
                    robot.source.path,
                    f"wheel link {link!r} has a collision cylinder of radius {radius} m but the robot's wheel "
                    f"radius is {robot.wheels.radius} m: the MuJoCo plant rolls the cylinder",
                )
            name = f"{link}_collision_{i}"
            geom = _contact_geom(mujoco, bodies[parent], name, placement * shape_origin(shape))
            if wheel_shape == "cylinder":
                geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
                geom.size = [radius, 0.5 * length, 0.0]
            else:  # the cylinder's rounded tyre: one contact point, on the wheel's mid-plane
                geom.type = mujoco.mjtGeom.mjGEOM_ELLIPSOID
                geom.size = [radius, radius, 0.5 * length]
            geom.condim = 3
            geom.friction = [mu, 0.0, 0.0]
        wheels.append(ContactGeom(name=f"{link}_collision_0", link=link, kind="wheel", radius=robot.wheels.radius))
        centre = data.oMi[model.getJointId(joint_name)].translation
        heights.append(float(centre[2]) - robot.wheels.radius)
    return (wheels[0], wheels[1]), float(np.mean(heights))


def _add_casters(
    mujoco: Any, robot: MobileManipulator, urdf: Any, bodies: dict, ground_height: float
) -> tuple[ContactGeom, ...]:
    """The collision spheres fixed to B that reach the ground, as
    frictionless MuJoCo spheres: fixed to B, or, when more than one of them
    rests on the ground, those that do each on a sprung slide
    (:func:`sprung`) carrying its own links (B's inertia less theirs)."""
    model = robot.model
    root_id = model.getJointId(ROOT_JOINT)
    found_casters = caster_spheres(model, urdf, ground_height)
    if not found_casters:
        raise URDFError(
            robot.source.path,
            "no caster: no collision sphere fixed to the base reaches the ground (within "
            f"{CASTER_TOLERANCE * 1e3:g} mm) when the wheels touch it; the MuJoCo plant needs casters "
            "to keep the platform level",
        )
    springs = sprung(robot, [gap for *_, gap in found_casters])
    base = bodies[root_id]
    remaining = model.inertias[root_id]
    casters = []
    for link_name, i, pose, radius, gap in found_casters:
        name = f"{link_name}_collision_{i}"
        if springs is None or not abs(gap) <= CASTER_CONTACT:
            geom = _contact_geom(mujoco, base, name, pose)
        else:
            carried = _caster_inertia(model, urdf, link_name)  # the caster's links, in B
            remaining = remaining - carried
            geom = _contact_geom(
                mujoco, _sprung_body(mujoco, base, name, pose, carried, springs), name, pin.SE3.Identity()
            )
            geom.quat = _quaternion(pose.rotation)
        geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
        geom.size = [radius, 0.0, 0.0]
        geom.priority = CASTER_PRIORITY  # outranks a patched ground's tiles too
        geom.condim = 1  # frictionless: normal force only
        geom.friction = [0.0, 0.0, 0.0]
        casters.append(ContactGeom(name=name, link=link_name, kind="caster", radius=radius))
    if springs is not None:
        _set_inertial(base, remaining)  # B less the casters that now ride on their springs
    return tuple(casters)


def _caster_inertia(model: pin.Model, urdf: Any, link: str) -> pin.Inertia:
    """The inertia, in B, of a caster's link and of its ancestors up to the
    first that carries something else (a caster's swivel): what moves
    with the caster on its spring."""
    parents = {joint.child: joint.parent for joint in urdf.robot.joints}
    children: dict[str, int] = {}
    for joint in urdf.robot.joints:
        children[joint.parent] = children.get(joint.parent, 0) + 1
    total = pin.Inertia.Zero()
    name: str | None = link
    while name is not None:
        found = link_placement(model, name)
        inertial = urdf.link_map[name].inertial
        if found is not None and inertial is not None and inertial.mass:
            origin = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin, dtype=float)
            tensor = origin[:3, :3] @ np.asarray(inertial.inertia, dtype=float) @ origin[:3, :3].T
            total += found[1].act(pin.Inertia(float(inertial.mass), origin[:3, 3], tensor))
        name = parents.get(name)
        if name is None or name == urdf.base_link or children.get(name, 0) > 1:
            break
    return total


def _sprung_body(mujoco: Any, base: Any, name: str, pose: pin.SE3, carried: pin.Inertia, springs: CasterSprings) -> Any:
    """A body at a caster's sphere centre, axes B's, on a slide along B's z
    (up: the spring compressed) with the preloaded spring, carrying the
    caster's inertia (``carried``, in B)."""
    body = base.add_body()
    body.name = f"{name}{SPRING_SUFFIX}"
    body.pos = pose.translation
    _set_inertial(body, pin.SE3(np.eye(3), -pose.translation).act(carried))
    slide = body.add_joint()
    slide.name = f"{name}{SPRING_SUFFIX}"
    slide.type = mujoco.mjtJoint.mjJNT_SLIDE
    slide.axis = [0.0, 0.0, 1.0]
    slide.stiffness = [springs.stiffness, 0.0, 0.0]
    slide.springref = -springs.preload / springs.stiffness  # force k (s - springref) = preload at s = 0
    slide.damping = [springs.damping, 0.0, 0.0]
    slide.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    slide.range = [-springs.travel, springs.travel]
    return body


def rest_height(layout: Layout) -> float:
    """z [m] of B's origin above the ground when the wheels just touch it
    and B is level (before the contacts' static penetration)."""
    return -layout.ground_height


def heading(rotation: np.ndarray) -> float:
    """Yaw [rad] of a body: the angle of its x axis projected on the ground."""
    return math.atan2(float(rotation[1, 0]), float(rotation[0, 0]))
