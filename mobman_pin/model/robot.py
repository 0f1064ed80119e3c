"""A wheeled mobile manipulator in Pinocchio: loading and reduced dynamics.

:class:`MobileManipulator` wraps one Pinocchio ``Model``/``Data`` pair with what
the nonholonomic reduction needs: the wheel geometry, the null-space matrix S
and the indices of the actuated joints. Pinocchio's objects stay Pinocchio's:
``robot.model`` and ``robot.data`` are the real thing.

Coordinates (docs/design.md, "Frames and coordinates"):

- Pinocchio configuration ``q``: the planar root joint (x, y, cos phi, sin phi)
  of the base frame B, then the joints in Pinocchio's order (continuous
  joints as cos/sin pairs). :meth:`MobileManipulator.configuration` builds it
  from the paper's numbers (x, y, phi, joint angles).
- Reduced velocity ``eta`` (k,): the actuated joint rates, right wheel, left
  wheel, then the arm joints in the order given, in [rad/s] (or [m/s] for a
  prismatic arm joint). Inputs ``tau`` and disturbances ``d`` are torques
  [N m] on the same joints, in the same order.
- Pinocchio velocity ``v = S eta`` (nv,): the body twist of B then the joint
  rates.

Pinocchio ``Data``: ``robot.data`` serves the convenience methods called
from user code. Every consumer in a loop (the plant, the controller's
outputs and dynamics, the observer, the recorder, the viewer) creates its own
with :meth:`MobileManipulator.create_data` and passes it, so no two of them
share scratch space.
"""

from __future__ import annotations

import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import pinocchio as pin

from ..common.locations import paper_robot_urdf
from ..common.validation import check_finite_vector
from ..exceptions import ConfigurationError, UnknownNameError, URDFError, WheelGeometryError
from . import kinematics, paper
from .constraints import WheelGeometry, wheel_geometry_from_axes
from .urdf_io import URDFSource, read_urdf

#: Name given to the planar joint added at the root of every robot.
ROOT_JOINT: str = "root_joint"

#: Largest |cos^2 + sin^2 - 1| accepted in a configuration's rotations.
NORMALIZATION_TOLERANCE: float = 1e-6


@dataclass(frozen=True)
class ReducedDynamics:
    """The reduced model of eq. 4, M~ etadot + C~ = E~ tau + F~ d.

    Attributes:
        M: Reduced inertia matrix S^T M S, (k, k), SI units of each joint.
        C: Reduced nonlinear terms, the vector S^T (C(q, v) v + g(q) + M Sdot
            eta), (k,): Coriolis, centrifugal and gravity torques [N m]. (The
            paper's C~ is this vector; nowhere in the package is C a matrix.)
        E: Input matrix S^T E, (k, k); the identity in eta coordinates.
        F: Disturbance matrix S^T F, (k, k); the identity for torque
            disturbances on the actuated joints.
    """

    M: np.ndarray
    C: np.ndarray
    E: np.ndarray
    F: np.ndarray


#: Most of urdfdom's printed output read back into an error [bytes].
_URDFDOM_OUTPUT_BYTES = 4096


def _build_model(source: URDFSource) -> pin.Model:
    """Pinocchio's model of a checked URDF, with a planar root joint.

    urdfdom, which Pinocchio parses with, prints its reasons from C++ to
    file descriptor 2; they are captured (not shown) and, when the parse
    fails, become the :class:`URDFError`'s reason.
    """
    with tempfile.TemporaryFile() as capture:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(capture.fileno(), 2)
        try:
            return pin.buildModelFromXML(source.text, pin.JointModelPlanar(), ROOT_JOINT)
        except Exception as exc:  # Pinocchio raises ValueError/RuntimeError
            failure = exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        capture.seek(0)
        printed = capture.read(_URDFDOM_OUTPUT_BYTES).decode("utf-8", errors="replace")
    reasons = [line.split(":", 1)[1].strip() for line in printed.splitlines() if line.startswith("Error:")]
    raise URDFError(source.path, f"Pinocchio cannot build a model: {'; '.join(reasons) or failure}") from failure


class MobileManipulator:
    """A differential-drive platform carrying an arm, in Pinocchio.

    Build it with :meth:`from_urdf`. Attributes a user may read:

    Attributes:
        model: The Pinocchio model (planar root joint, locked joints removed).
        data: A Pinocchio data for ``model``, used by the convenience methods
            below when no ``data`` is passed; loops create their own.
        wheels: The differential drive geometry read from the URDF.
        wheel_joints: Names of the right and left wheel joints.
        arm_joints: Names of the arm joints, in eta order.
        end_effector: Name of the end-effector frame.
        end_effector_id: Its Pinocchio frame index.
        locked_joints: Names of the joints locked at the reference configuration.
        source: The checked URDF the robot was loaded from.
        S: Null-space matrix (nv, k), constant in Pinocchio's velocity
            coordinates (eq. 3: v = S eta).
        A: Constraint matrix (3, nv), A S = 0 (eq. 2).
    """

    def __init__(
        self,
        model: pin.Model,
        wheels: WheelGeometry,
        wheel_joints: Sequence[str],
        arm_joints: Sequence[str],
        end_effector: str,
        source: URDFSource,
        locked_joints: Sequence[str] = (),
    ):
        self.model = model
        self.data = model.createData()
        self.wheels = wheels
        self.wheel_joints = tuple(wheel_joints)
        self.arm_joints = tuple(arm_joints)
        self.end_effector = end_effector
        self.end_effector_id = model.getFrameId(end_effector)
        self.source = source
        self.locked_joints = tuple(locked_joints)

        names = self.wheel_joints + self.arm_joints
        self.actuated_joint_ids = tuple(model.getJointId(n) for n in names)
        self.k = len(names)
        self.eta_velocity_indices = np.array([model.joints[j].idx_v for j in self.actuated_joint_ids], dtype=int)
        root = model.joints[model.getJointId(ROOT_JOINT)]
        if root.idx_v != 0 or model.nv != 3 + self.k:
            raise ConfigurationError(
                "every joint that is not a wheel or an arm joint must be locked; "
                f"model has nv = {model.nv}, expected 3 + {self.k}"
            )

        self.S = np.zeros((model.nv, self.k))
        self.S[0:3, 0:2] = wheels.base_twist_matrix()
        self.S[self.eta_velocity_indices, np.arange(self.k)] = 1.0
        self.A = np.zeros((3, model.nv))
        rows = wheels.constraint_rows()
        self.A[:, 0:3] = rows[:, 0:3]
        self.A[:, self.eta_velocity_indices[:2]] = rows[:, 3:5]
        self._identity = np.eye(self.k)
        self._identity.setflags(write=False)  # E~ = F~ = I, shared read-only
        self._constraint_drift = np.zeros(3)  # -Adot v: A is constant in these coordinates
        self._constraint_drift.setflags(write=False)
        self._St = np.ascontiguousarray(self.S.T)
        # where each actuated joint's position lives in q: one number, or (cos, sin)
        joints = [model.joints[j] for j in self.actuated_joint_ids]
        #: idx_q of each actuated joint, eta order; a continuous joint's cos is there, its sin next.
        self.joint_q_indices = np.array([j.idx_q for j in joints], dtype=int)
        #: Which actuated joints are continuous (stored as (cos, sin) in q), eta order.
        self.continuous_joints = np.array([j.nq != 1 for j in joints])
        #: Which actuated joints are not continuous (one number in q), and where.
        self.single_joints = ~self.continuous_joints
        self.single_q_indices = self.joint_q_indices[self.single_joints]
        #: Where each continuous joint's cos is in q (its sin next).
        self.continuous_q_indices = self.joint_q_indices[self.continuous_joints]

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_urdf(
        cls,
        path: str | Path | None = None,
        wheels: Sequence[str] = paper.WHEEL_JOINTS,
        arm: Sequence[str] = paper.ARM_JOINTS,
        end_effector: str = paper.END_EFFECTOR,
        *,
        wheel_radius: float | None = None,
        locked_positions: Mapping[str, float] | None = None,
    ) -> "MobileManipulator":
        """Load a differential-drive mobile manipulator from a fixed-base URDF.

        A planar root joint (``root_joint``) is added at the URDF's root link,
        which becomes the base frame B. Every joint that is neither one of the
        two wheels nor an arm joint is locked (Pinocchio's reduced model).

        Args:
            path: The URDF file; None for the shipped paper robot.
            wheels: Names of the right and left wheel joints, in that order.
            arm: Names of the arm joints, from the base outwards.
            end_effector: Name of the end-effector frame (a link or joint).
            wheel_radius: Wheel radius in [m]; None reads it from the wheel
                links' collision (or visual) cylinders.
            locked_positions: Positions [rad or m] of locked single-DOF joints;
                the others are locked at Pinocchio's neutral configuration.

        Raises:
            URDFError: The file is missing, malformed, unsafe or unphysical
                (:func:`~mobman_pin.model.urdf_io.check_urdf_text`), or Pinocchio
                cannot build a model from it (urdfdom's reason given).
            UnknownNameError: A joint or frame name the URDF does not have.
            WheelGeometryError: The wheels do not make a differential drive,
                or no wheel radius can be read.
        """
        source = read_urdf(paper_robot_urdf() if path is None else path)
        full = _build_model(source)

        wheels = tuple(wheels)
        arm = tuple(arm)
        if len(wheels) != 2:
            raise ConfigurationError(f"wheels must name two joints (right, left), got {wheels!r}")
        if len(arm) == 0:
            raise ConfigurationError("arm must name at least one joint")
        joint_names = [n for n in full.names[1:] if n != ROOT_JOINT]
        for name in wheels + arm:
            if name not in joint_names:
                raise UnknownNameError("joint", name, joint_names)
            if full.joints[full.getJointId(name)].nv != 1:
                raise ConfigurationError(f"joint {name!r} must have one degree of freedom")
        if len(set(wheels + arm)) != len(wheels + arm):
            raise ConfigurationError(f"a joint is named twice in wheels + arm: {wheels + arm}")
        frame_names = [f.name for f in full.frames]
        if end_effector not in frame_names:
            raise UnknownNameError("frame", end_effector, frame_names)

        keep = {ROOT_JOINT, *wheels, *arm}
        locked = [n for n in joint_names if n not in keep]
        q_ref = pin.neutral(full)
        for name, value in (locked_positions or {}).items():
            if name in keep:
                role = "a wheel" if name in wheels else "an arm joint"
                raise ConfigurationError(
                    f"locked joint {name!r} is {role}: only the joints that are neither wheels "
                    f"nor arm joints can be locked ({', '.join(locked) or 'this robot has none'})"
                )
            if name not in locked:
                raise UnknownNameError("locked joint", name, locked)
            joint = full.joints[full.getJointId(name)]
            if joint.nq != 1:
                raise ConfigurationError(f"locked joint {name!r} is not a single-DOF joint")
            q_ref[joint.idx_q] = float(value)
        model = pin.buildReducedModel(full, [full.getJointId(n) for n in locked], q_ref) if locked else full
        geometry = _read_wheel_geometry(model, source, wheels, wheel_radius)
        return cls(model, geometry, wheels, arm, end_effector, source, locked)

    def with_model(self, model: pin.Model) -> "MobileManipulator":
        """A robot identical to this one but for its Pinocchio model (same
        joints, e.g. other inertias); used to build a perturbed plant."""
        return MobileManipulator(
            model,
            self.wheels,
            self.wheel_joints,
            self.arm_joints,
            self.end_effector,
            self.source,
            self.locked_joints,
        )

    # -------------------------------------------------------------- coordinates
    @property
    def joint_names(self) -> tuple[str, ...]:
        """Actuated joint names in eta order: right wheel, left wheel, arm."""
        return self.wheel_joints + self.arm_joints

    def configuration(self, x: float, y: float, phi: float, joints: Sequence[float]) -> np.ndarray:
        """q from the paper's generalized coordinates: :func:`mobman_pin.model.kinematics.configuration`."""
        return kinematics.configuration(self, x, y, phi, joints)

    def base_pose(self, q: np.ndarray) -> np.ndarray:
        """(x [m], y [m], phi [rad]) of the base: :func:`mobman_pin.model.kinematics.base_pose`."""
        return kinematics.base_pose(q)

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Actuated joint positions (k,): :func:`mobman_pin.model.kinematics.joint_positions`."""
        return kinematics.joint_positions(self, q)

    def velocity(self, eta: np.ndarray) -> np.ndarray:
        """Pinocchio velocity v = S eta (eq. 3), (nv,)."""
        return self.S @ eta

    def create_data(self) -> pin.Data:
        """A fresh Pinocchio ``Data`` for this robot's model."""
        return self.model.createData()

    def check_configuration(self, q) -> np.ndarray:
        """Validate a configuration and return it as a float array.

        Raises:
            ConfigurationError: Wrong length, not finite, or a rotation stored
                as (cos, sin) that is not a unit pair to NORMALIZATION_TOLERANCE
                (the planar root's (q[2], q[3]), continuous joints).
        """
        q = check_finite_vector("q", q, self.model.nq)
        if not pin.isNormalized(self.model, q, NORMALIZATION_TOLERANCE):
            bad = []
            for name, joint in zip(self.model.names, self.model.joints):
                if joint.nq == joint.nv + 1:  # planar root, continuous joints: (..., cos, sin)
                    c, s = q[joint.idx_q + joint.nq - 2 : joint.idx_q + joint.nq]
                    if not abs(c * c + s * s - 1.0) <= NORMALIZATION_TOLERANCE:  # NaN-safe
                        bad.append(f"{name} (cos, sin) = ({c:.6g}, {s:.6g}), norm {np.hypot(c, s):.6g}")
            raise ConfigurationError(
                f"q is not a valid configuration: {'; '.join(bad) or 'not normalized'}; rotations are "
                f"stored as unit (cos, sin) pairs to {NORMALIZATION_TOLERANCE:g}: build q with "
                "robot.configuration(x, y, phi, joints) or pinocchio.normalize"
            )
        return q

    def check_state(self, q, eta) -> tuple[np.ndarray, np.ndarray]:
        """Validate a state (q, eta) and return it as float arrays (see
        :meth:`check_configuration`)."""
        return self.check_configuration(q), check_finite_vector("eta", eta, self.k)

    # ----------------------------------------------------------------- dynamics
    def reduced_dynamics(self, q: np.ndarray, eta: np.ndarray) -> ReducedDynamics:
        """M~, C~, E~, F~ of eq. 4 at the state (q, eta).

        M comes from CRBA and C (with gravity) from RNEA at zero acceleration
        (``nonLinearEffects``); S is constant here so Sdot = 0.
        """
        q, eta = self.check_state(q, eta)
        M, C = self.mass_and_bias(q, eta, self.data)
        return ReducedDynamics(M=M, C=C, E=self._identity, F=self._identity)

    def mass_and_bias(self, q: np.ndarray, eta: np.ndarray, data: pin.Data) -> tuple[np.ndarray, np.ndarray]:
        """(M~ (k, k), C~ (k,)) of eq. 4 computed in ``data``, without input
        checks: the controller's hot path."""
        S, St = self.S, self._St
        M = pin.crba(self.model, data, q)
        nle = pin.nonLinearEffects(self.model, data, q, S @ eta)
        return St @ M @ S, St @ nle

    def forward_dynamics(self, q, eta, tau, d=None) -> np.ndarray:
        """Reduced forward dynamics etadot = M~^-1 (E~ tau + F~ d - C~), eq. 5.

        Args:
            q: Pinocchio configuration (nq,).
            eta: Reduced velocity (k,).
            tau: Joint torques (k,) in [N m].
            d: Disturbance torques (k,) in [N m], or None for none.

        Returns:
            etadot (k,).
        """
        q, eta = self.check_state(q, eta)
        tau = check_finite_vector("tau", tau, self.k)
        rhs = tau if d is None else tau + check_finite_vector("d", d, self.k)
        return self.state_derivative(q, eta, rhs)[self.model.nv :]

    def state_derivative(
        self, q: np.ndarray, eta: np.ndarray, torque: np.ndarray, data: pin.Data | None = None
    ) -> np.ndarray:
        """[v = S eta (nv,), etadot (k,)] stacked, for the integrator; no input
        checks. ``data`` is the caller's own (the plant's); None uses robot.data.

        etadot = M~^-1 (torque - C~) is solved by Pinocchio: with A constant
        and S spanning its null space, S M~^-1 S^T is the velocity block of
        the inverse KKT matrix [[M, A^T], [A, 0]], and the drift -Adot v is
        zero in these coordinates. So Pinocchio's constrained Cholesky on the
        CRBA and RNEA results gives S etadot without forming M~ or calling a
        dense solver from Python (which costs more than the dynamics on a
        robot this small); tests/test_model.py checks that it equals
        solve(M~, torque - C~) from :meth:`reduced_dynamics`.
        """
        model = self.model
        data = self.data if data is None else data
        v = self.S @ eta
        pin.crba(model, data, q)
        pin.nonLinearEffects(model, data, q, v)
        generalized_torque = np.zeros(model.nv)  # the base rows stay 0: the base is not actuated
        generalized_torque[self.eta_velocity_indices] = torque
        a = pin.forwardDynamics(model, data, generalized_torque, self.A, self._constraint_drift)
        return np.concatenate((v, a[self.eta_velocity_indices]))

    def kinetic_energy(self, q: np.ndarray, eta: np.ndarray) -> float:
        """T = 1/2 eta^T M~ eta in [J]."""
        M = self._St @ pin.crba(self.model, self.data, q) @ self.S
        return 0.5 * float(eta @ M @ eta)

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy in [J] (constant on the paper robot)."""
        return float(pin.computePotentialEnergy(self.model, self.data, q))

    # --------------------------------------------------------------- kinematics
    def end_effector_position(self, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """End-effector position (3,) [m]: :func:`mobman_pin.model.kinematics.end_effector_position`."""
        return kinematics.end_effector_position(self, q, data)

    def __repr__(self) -> str:
        return (
            f"MobileManipulator({self.model.name!r}, wheels={self.wheel_joints}, "
            f"arm={self.arm_joints}, end_effector={self.end_effector!r}, "
            f"r={self.wheels.radius:.4g} m, b={self.wheels.half_track:.4g} m, "
            f"locked={len(self.locked_joints)} joints)"
        )


def _read_wheel_geometry(
    model: pin.Model, source: URDFSource, wheels: Sequence[str], wheel_radius: float | None
) -> WheelGeometry:
    """Wheel centres and axes from the model at q = neutral with B at the
    origin; the radius from the URDF's wheel cylinders unless given."""
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    urdf = source.yourdfpy()
    centres, axes, links = [], [], []
    for name in wheels:
        joint_id = model.getJointId(name)
        placement = data.oMi[joint_id]
        # the joint's motion subspace holds its axis in the joint frame
        motion = np.asarray(data.joints[joint_id].S).reshape(6, -1)
        if motion.shape[1] != 1 or not np.any(motion[3:, 0]):
            raise WheelGeometryError(
                f"wheel joint {name!r} is a {model.joints[joint_id].shortname()}; a wheel "
                "turns about one axis (a revolute or continuous joint)"
            )
        axis_local = motion[3:, 0]
        centres.append(placement.translation.copy())
        axes.append(placement.rotation @ axis_local)
        links.append(urdf.joint_map[name].child)
    if wheel_radius is None:
        radii = [_cylinder_radius(urdf, link) for link in links]
        if not abs(radii[0] - radii[1]) <= 1e-9:  # NaN-safe: a NaN radius is refused, not passed
            raise WheelGeometryError(
                f"the wheels have different radii {radii[0]} m and {radii[1]} m; pass wheel_radius to choose one"
            )
        wheel_radius = radii[0]
    return wheel_geometry_from_axes(wheel_radius, centres[0], axes[0], centres[1], axes[1])


def _cylinder_radius(urdf, link_name: str) -> float:
    """Radius [m] of the first cylinder in the link's collision, else visual,
    geometry, as yourdfpy parsed it."""
    link = urdf.link_map[link_name]
    for shapes in (link.collisions, link.visuals):
        for shape in shapes:
            if shape.geometry is not None and shape.geometry.cylinder is not None:
                return float(shape.geometry.cylinder.radius)
    raise WheelGeometryError(
        f"no wheel radius to read: link {link_name!r} has no collision or visual cylinder; pass wheel_radius=... in [m]"
    )
