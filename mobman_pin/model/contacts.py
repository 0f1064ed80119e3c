"""Where the robot meets the ground: the casters a URDF puts on it, their
springs where more than one rests on it, and the ground's default friction.

Shared by the rolling model's support loads (:mod:`mobman_pin.model.supports`)
and the MuJoCo model (:mod:`mobman_pin.mujoco.model`), so that both read the
same supports from the URDF. Pure: Pinocchio and numpy, no MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from .robot import ROOT_JOINT, MobileManipulator

#: Ground friction coefficient mu [-] of a scenario on the MuJoCo plant that
#: names none (scenario key ``plant.ground_friction``): rubber on a dry floor.
GROUND_FRICTION: float = 1.0


#: Largest gap [m] between a collision sphere fixed to the base and the
#: ground (with the wheels on it) for the sphere to count as a caster (the
#: shipped robot's rear caster is a stop 2 mm clear of the ground).
CASTER_TOLERANCE: float = 5e-3


#: A caster whose lowest point is within this [m] of the ground (wheels on
#: it) rests on it; casters that only come near it are stops.
CASTER_CONTACT: float = 1e-4


#: Share [-] of the robot's weight that sprung casters carry together at
#: their URDF positions (their springs' preload): docs/design.md, "TIAGo on
#: MuJoCo".
CASTER_LOAD_SHARE: float = 0.2


#: Each sprung caster's spring rate [N/m], slide damping [N s/m] and travel
#: either side of its URDF position [m] (docs/design.md, "TIAGo on MuJoCo").
CASTER_SUSPENSION: dict[str, float] = {"stiffness": 1e5, "damping": 1e4, "travel": 0.01}


@dataclass(frozen=True)
class CasterSprings:
    """The springs of a robot's sprung casters (:func:`sprung`), one per caster.

    Attributes:
        preload: Force [N] each spring pushes its caster down with at the
            caster's URDF position (slide at 0); its free length ends
            preload / stiffness below it.
        stiffness: Spring rate k [N/m].
        damping: Viscous damping [N s/m] of the slide.
        travel: Slide range [m] either side of the URDF position.
    """

    preload: float
    stiffness: float
    damping: float
    travel: float


def link_placement(model: pin.Model, link: str) -> tuple[int, pin.SE3] | None:
    """(parent joint, placement in that joint's frame) of a URDF link's
    Pinocchio frame, or None if the reduced model has no such frame."""
    if not model.existFrame(link, pin.FrameType.BODY):
        return None
    frame = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
    return frame.parentJoint, frame.placement


def shape_origin(shape: Any) -> pin.SE3:
    """A yourdfpy collision's origin as an SE3 (identity when absent)."""
    if shape.origin is None:
        return pin.SE3.Identity()
    matrix = np.asarray(shape.origin, dtype=float)
    return pin.SE3(matrix[:3, :3], matrix[:3, 3])


def caster_spheres(model: pin.Model, urdf: Any, ground_height: float) -> list[tuple[str, int, pin.SE3, float, float]]:
    """The collision spheres fixed to B (``urdf`` as yourdfpy parsed it)
    whose lowest point is within :data:`CASTER_TOLERANCE` of the ground
    (``ground_height``, z of the ground in B [m], wheels on it): (link name,
    index among the link's collisions, the sphere centre's placement in B,
    radius [m], gap [m] of its lowest point above the ground), in the
    URDF's link order. Pure: no MuJoCo (:mod:`mobman_pin.model.supports`
    reads the supports with it)."""
    root_id = model.getJointId(ROOT_JOINT)
    out = []
    for link in urdf.robot.links:
        found = link_placement(model, link.name)
        if found is None or found[0] != root_id:
            continue
        for i, shape in enumerate(link.collisions):
            if shape.geometry is None or shape.geometry.sphere is None:
                continue
            pose = found[1] * shape_origin(shape)
            radius = float(shape.geometry.sphere.radius)
            gap = float(pose.translation[2]) - radius - ground_height
            if abs(gap) <= CASTER_TOLERANCE:
                out.append((link.name, i, pose, radius, gap))
    return out


def sprung(robot: MobileManipulator, gaps: list[float]) -> CasterSprings | None:
    """The caster springs of a robot whose casters' gaps [m] to the ground
    (lowest point less the ground's height, wheels on the ground) are
    ``gaps``, or None when at most one caster rests on the ground (within
    :data:`CASTER_CONTACT`): wheels and one caster are a tripod whose loads
    are statics', while two wheels on more casters share the weight by the
    contacts' compliance. The n resting casters' springs then carry
    :data:`CASTER_LOAD_SHARE` of the robot's weight m g between them at
    their URDF positions (preload m g share / n each), and each has the
    rate, damping and travel of :data:`CASTER_SUSPENSION`; casters clear of
    the ground (stops) stay fixed to B."""
    resting = [g for g in gaps if abs(g) <= CASTER_CONTACT]
    if len(resting) <= 1:
        return None
    model = robot.model
    weight = sum(float(inertia.mass) for inertia in model.inertias) * float(np.linalg.norm(model.gravity.linear))
    return CasterSprings(
        preload=CASTER_LOAD_SHARE * weight / len(resting),
        stiffness=CASTER_SUSPENSION["stiffness"],
        damping=CASTER_SUSPENSION["damping"],
        travel=CASTER_SUSPENSION["travel"],
    )
