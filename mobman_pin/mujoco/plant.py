"""A plant nobody here wrote: the robot in MuJoCo, on the ground, with contacts.

:class:`MujocoPlant` compiles the model of :func:`mobman_pin.mujoco.model.build_spec`
once and steps it under the package's torques, reading back the package's
coordinates (docs/design.md, "The MuJoCo plant"):

- ``q()``: the Pinocchio configuration of the rolling-constraint model
  (x, y and heading of the base frame B from the free joint, projected on
  the ground; wheel and arm angles from their hinges).
- ``eta()``: the actuated joints' rates (wheels, arm), read from their
  hinges, as encoders would. A slipping base is not folded into eta: its
  own planar twist is :meth:`MujocoPlant.base_twist`, and the difference
  from the twist S eta implies is the slip.
- ``base_pose()``: (x, y, z [m], roll, pitch, yaw [rad]) of B.
- ``contact_forces()``: normal force [N] on each wheel and caster.
- ``wheel_slip()``: each wheel's slip velocity at its contact point [m/s],
  longitudinal (along B's heading) and lateral (along B's y).

``mujoco`` is imported when a plant is built, not with the package.

MuJoCo's warnings (a full contact buffer, a state it reset) are captured
while the plant calls MuJoCo instead of going to MUJOCO_LOG.TXT in the
working folder: :meth:`MujocoPlant.warnings` lists them. One plant is
stepped by one thread at a time: a call from another thread while a call
or a :meth:`MujocoPlant.session` is under way is refused
(:class:`~mobman_pin.exceptions.ConfigurationError`).

The readings are written for a per-sample cost of a few microseconds:
numpy views on MjData made once (its arrays never move), index arrays
computed when the plant is built, and MuJoCo's own counters read from a
view; every reading is computed with the same floating-point operations as
the direct formulas in each method's docstring.
"""

from __future__ import annotations

import importlib
import math
import threading
from contextlib import contextmanager
from typing import Any, Iterator

import numpy as np
import pinocchio as pin

from ..common.interrupts import raise_if_stopping, signals_received
from ..common.validation import check_finite_vector, number
from ..exceptions import ConfigurationError, MobmanError, ParameterError, SimulationError
from ..model import kinematics
from ..model.robot import MobileManipulator
from ..sim.friction import Friction
from .model import (
    FREE_JOINT,
    GROUND,
    HOLD_SUFFIX,
    MUJOCO_INSTALL,
    TIMESTEP,
    WHEEL_SHAPE,
    GroundPatch,
    build_spec,
    heading,
    rest_height,
)

#: Simulated time [s] the contacts settle in at :meth:`MujocoPlant.reset`:
#: 0.3 s is 150 contact time constants (mujoco.model.CONTACT_SOLREF).
SETTLE_TIME: float = 0.3

#: Relative slack on dt being a whole number of MuJoCo steps.
STEP_TOLERANCE: float = 1e-9

#: Most MuJoCo steps taken in one call into MuJoCo: a long settle or hold is
#: taken in chunks of this many, between which Python answers SIGINT (some
#: 10 ms of CPU at the default step).
STEP_CHUNK: int = 1000


def import_mujoco() -> Any:
    """The ``mujoco`` module, or one clear error naming the extra to install.

    Raises:
        MobmanError: mujoco is not installed (an ImportError).
        KeyboardInterrupt: A signal interrupted the import (an extension
            module's initialisation turns it into an ImportError: it is
            raised as the interrupt it was, not as a missing mujoco).
    """
    before = signals_received()
    try:
        return importlib.import_module("mujoco")
    except ImportError as exc:
        cause: BaseException | None = exc
        while cause is not None:
            if isinstance(cause, KeyboardInterrupt):
                raise cause from None
            cause = cause.__cause__ or cause.__context__
        raise_if_stopping(before)
        raise MobmanError(f"the MuJoCo plant needs mujoco ({exc}): {MUJOCO_INSTALL}") from None


class MujocoPlant:
    """The robot in MuJoCo: free-floating base, wheel and caster contacts.

    Args:
        robot: The robot (its Pinocchio model and URDF).
        friction: Ground friction coefficient mu [-] at the wheels (>= 0).
        joint_friction: Viscous and Coulomb friction on the actuated joints
            (MuJoCo joint damping and frictionloss), or None for none.
        timestep: MuJoCo time step [s].
        effort_limits: Clamp the motor torques at the URDF effort limits
            (MuJoCo's ctrlrange); False applies every torque as given.
        wheel_shape: How the wheels touch the ground,
            :data:`~mobman_pin.mujoco.model.WHEEL_SHAPES`: "ellipsoid"
            (one contact point, the default) or "cylinder" (MuJoCo's
            cylinder, two rim contacts).
        patch: A rectangle of the ground with its own friction
            (:class:`~mobman_pin.mujoco.model.GroundPatch`), or None.

    Raises:
        MobmanError: mujoco is not installed.
        ParameterError: A friction outside [0, MAX_GROUND_FRICTION], or a
            time step below MIN_TIMESTEP (:mod:`mobman_pin.mujoco.model`),
            or either not finite.
        URDFError: A wheel without a collision cylinder, or no caster.

    Attributes:
        robot: The robot the plant was built from.
        layout: What the model holds where (:class:`~mobman_pin.mujoco.model.Layout`).
        spec, model, data: MuJoCo's MjSpec, its compiled MjModel and the MjData stepped.
        timestep: MuJoCo's time step [s].
        qpos_indices, qvel_indices: Where the actuated joints are in MuJoCo's
            qpos and qvel, eta order.
        joint_qpos_indices, joint_qvel_indices: Where every joint after the
            free one is, in Pinocchio's joint order (``layout.joints``).
        actuator_ids: The motors, eta order.
        base_body: MuJoCo's body id of B.
        contact_geom_ids: Geom id of each wheel and caster contact geom, by name.
        ground_geom: Geom id of the ground plane.
    """

    #: The scenario's ``plant.kind`` of this plant.
    kind: str = "mujoco"

    def __init__(
        self,
        robot: MobileManipulator,
        *,
        friction: float,
        joint_friction: Friction | None = None,
        timestep: float = TIMESTEP,
        effort_limits: bool = True,
        wheel_shape: str = WHEEL_SHAPE,
        patch: GroundPatch | None = None,
    ):
        mujoco = import_mujoco()
        self._mj = mujoco
        self.robot = robot
        spec, self.layout = build_spec(
            mujoco,
            robot,
            friction=friction,
            joint_friction=joint_friction,
            timestep=timestep,
            effort_limits=effort_limits,
            wheel_shape=wheel_shape,
            patch=patch,
        )
        self.spec = spec
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.timestep = float(self.model.opt.timestep)
        m = self.model
        joint_id = {name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name) for name in self.layout.joints}
        free = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, FREE_JOINT)
        self._free_q = int(m.jnt_qposadr[free])
        self._free_v = int(m.jnt_dofadr[free])
        self.base_body = int(m.jnt_bodyid[free])
        actuated = [joint_id[name] for name in robot.joint_names]
        #: qpos and qvel addresses of the actuated joints, eta order.
        self.qpos_indices = np.array([m.jnt_qposadr[j] for j in actuated], dtype=int)
        self.qvel_indices = np.array([m.jnt_dofadr[j] for j in actuated], dtype=int)
        #: qpos and qvel addresses of every joint after the free one.
        self.joint_qpos_indices = np.array([m.jnt_qposadr[joint_id[n]] for n in self.layout.joints], dtype=int)
        self.joint_qvel_indices = np.array([m.jnt_dofadr[joint_id[n]] for n in self.layout.joints], dtype=int)
        self.actuator_ids = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{n}_motor") for n in robot.joint_names], dtype=int
        )
        contacts = (*self.layout.wheels, *self.layout.casters)
        self.contact_geom_ids = {c.name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, c.name) for c in contacts}
        self.ground_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, GROUND)
        self._wheel_bodies = [int(m.geom_bodyid[self.contact_geom_ids[w.name]]) for w in self.layout.wheels]
        self._wheel_axes = [np.asarray(m.jnt_axis[joint_id[name]], dtype=float).copy() for name in robot.wheel_joints]
        self._wheel_joint_pos = [
            np.asarray(m.jnt_pos[joint_id[name]], dtype=float).copy() for name in robot.wheel_joints
        ]
        self._holds = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"{n}{HOLD_SUFFIX}") for n in self.layout.joints],
            dtype=int,
        )
        self._neutral = pin.neutral(robot.model)  # q is written over this
        self._force = np.zeros(6)
        # Views on MjData made once (its arrays live as long as it does) and
        # the index arrays of the readings.
        d = self.data
        self._qpos, self._qvel, self._ctrl, self._qfrc_applied = d.qpos, d.qvel, d.ctrl, d.qfrc_applied
        self._base_xmat = d.xmat[self.base_body]  # (9,), row-major
        self._warning_counts = d.warning.number
        kinds = mujoco.mjtWarning
        self._diverging = (int(kinds.mjWARN_BADCTRL), int(kinds.mjWARN_BADQACC))
        self._single_q, self._continuous_q = robot.single_q_indices, robot.continuous_q_indices
        self._single_qpos = self.qpos_indices[robot.single_joints]
        self._continuous_qpos = self.qpos_indices[robot.continuous_joints]
        self._has_continuous = bool(len(robot.continuous_joints))
        self._frictionloss = bool(np.any(m.dof_frictionloss[self.qvel_indices] > 0))
        self._friction_row = int(mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)
        #: Column of each geom's normal force in contact_forces' order (-1: not a wheel or caster).
        self._contact_column = [-1] * m.ngeom
        for column, geom in enumerate(self.contact_geom_ids.values()):
            self._contact_column[geom] = column
        if m.opt.cone != mujoco.mjtCone.mjCONE_ELLIPTIC:  # contact_normals reads efc_force as this cone stores it
            raise ConfigurationError(f"the MuJoCo plant's contact readings need an elliptic cone, not {m.opt.cone}")
        # each wheel: (rotation (9,), origin, spatial velocity views; axle and joint position in its body; radius)
        self._wheels = [
            (d.xmat[body], d.xpos[body], d.cvel[body], tuple(axis.tolist()), tuple(at.tolist()), wheel.radius)
            for body, axis, at, wheel in zip(
                self._wheel_bodies, self._wheel_axes, self._wheel_joint_pos, self.layout.wheels
            )
        ]
        self._root_com = d.subtree_com[int(m.body_rootid[self.base_body])]  # where cvel is taken
        self._ctrl_slots = _slots(self.actuator_ids)
        self._qvel_slots = _slots(self.qvel_indices)
        self._dt, self._steps = math.nan, 0  # the last hold time and its MuJoCo steps
        self._lock = threading.RLock()  # one thread at a time (reentrant for a session's own calls)
        self._messages: list[str] = []
        self._capturing = 0
        self._owner: int | None = None  # the thread inside a session()

    # ------------------------------------------------------- threads, warnings
    @contextmanager
    def session(self) -> Iterator[None]:
        """Hold the plant for a block (a run): another thread's call in it is
        refused, and MuJoCo's warnings are captured (:meth:`warnings`) once
        for the block instead of at every call.

        Raises:
            ConfigurationError: Another thread is using the plant.
        """
        with self._claimed():
            self._owner = threading.get_ident()
            try:
                yield
            finally:
                self._owner = None

    @contextmanager
    def _claimed(self) -> Iterator[None]:
        """This thread's use of the plant and of MuJoCo, with MuJoCo's warnings captured."""
        if not self._lock.acquire(blocking=False):
            raise ConfigurationError(
                "the MuJoCo plant is in use by another thread: one MujocoPlant (one MjData) is stepped by "
                "one thread at a time; build a plant per thread"
            )
        mj = self._mj
        try:
            if self._capturing:
                self._capturing += 1
                previous = None
            else:
                previous = mj.get_mju_user_warning()
                mj.set_mju_user_warning(self._messages.append)
                self._capturing = 1
            try:
                yield
            finally:
                self._capturing -= 1
                if not self._capturing:
                    mj.set_mju_user_warning(previous)
        finally:
            self._lock.release()

    def warnings(self) -> list[str]:
        """MuJoCo's warnings since the last :meth:`reset`, one line each:
        how many times each kind was raised and MuJoCo's message of its
        first (captured here instead of MuJoCo's MUJOCO_LOG.TXT); empty
        when MuJoCo had nothing to say."""
        counts = self._warning_counts
        kinds = self._mj.mjtWarning
        out = []
        for kind in kinds.__members__.values():
            index = int(kind)
            if 0 <= index < len(counts) and counts[index]:
                out.append(f"{kind.name}: {int(counts[index])} times")
        return out + [f"MuJoCo: {message.strip()}" for message in dict.fromkeys(self._messages)]

    # ------------------------------------------------------------------ state
    def reset(self, q0: np.ndarray, eta0: np.ndarray) -> None:
        """Put the robot at (q0, eta0), its wheels and casters resting on the ground.

        B starts level at the height where the wheels just touch the ground
        (z = -ground height in B: the wheel centres' height minus the wheel
        radius); the contacts then settle for :data:`SETTLE_TIME` with every
        joint held at q0 by MuJoCo joint equalities (wheels braked, arm
        held against gravity) and the robot starting at rest, so the base sinks by the
        contacts' static penetration and takes the roll and pitch its load
        gives it. The base's x, y and heading and the joints are then set
        again to q0 and the velocities to eta0: B's twist is S eta0 (the
        base velocity of rolling without slip), the joint rates eta0.
        """
        robot = self.robot
        q0, eta0 = robot.check_state(q0, eta0)
        with self._claimed():
            self._reset(q0, eta0)

    def _reset(self, q0: np.ndarray, eta0: np.ndarray) -> None:
        robot = self.robot
        mj, m, d = self._mj, self.model, self.data
        x, y, phi = kinematics.base_pose(q0)
        joints = self.pinocchio_joint_positions(q0)
        mj.mj_resetData(m, d)
        self._messages.clear()
        f = self._free_q
        d.qpos[f : f + 3] = x, y, rest_height(self.layout)
        d.qpos[f + 3 : f + 7] = math.cos(phi / 2), 0.0, 0.0, math.sin(phi / 2)
        d.qpos[self.joint_qpos_indices] = joints
        m.eq_data[self._holds, 0] = joints  # joint = c0: each joint held at q0
        d.eq_active[self._holds] = 1
        self._advance(int(round(SETTLE_TIME / self.timestep)))
        if self._diverged():
            raise SimulationError(
                f"the MuJoCo plant diverged while its contacts settled at reset ({'; '.join(self.warnings())})",
                float(d.time),
                "mujoco state",
            )
        d.eq_active[self._holds] = 0
        settled = d.qpos[f : f + 7].copy()
        roll, pitch = _roll_pitch(settled[3:])
        d.qpos[f : f + 3] = x, y, settled[2]
        d.qpos[f + 3 : f + 7] = _quaternion_from_euler(roll, pitch, phi)
        d.qpos[self.joint_qpos_indices] = joints
        d.qvel[:] = 0.0
        twist = robot.S[0:3] @ eta0  # (v_x, v_y, omega) of B in its own frame
        c, s = math.cos(phi), math.sin(phi)
        v = self._free_v
        d.qvel[v : v + 3] = c * twist[0] - s * twist[1], s * twist[0] + c * twist[1], 0.0
        rotation = np.empty(9)
        mj.mju_quat2Mat(rotation, d.qpos[f + 3 : f + 7])
        d.qvel[v + 3 : v + 6] = rotation.reshape(3, 3).T @ np.array([0.0, 0.0, twist[2]])  # body-frame rate
        d.qvel[self.qvel_indices] = eta0
        d.time = 0.0
        d.ctrl[:] = 0.0
        d.qfrc_applied[:] = 0.0
        mj.mj_forward(m, d)

    def step(self, tau: np.ndarray, dt: float, disturbance: np.ndarray | None = None) -> None:
        """Apply torques for dt [s] (zero-order hold over dt / timestep MuJoCo steps).

        Args:
            tau: Motor torques (k,) [N m] on the actuated joints, eta order
                (clamped at the URDF effort limits when the plant has them).
            dt: Hold time [s], a whole number of MuJoCo steps.
            disturbance: External torques (k,) [N m] on the same joints,
                applied as generalized forces (qfrc_applied, never clamped),
                or None for none.

        Raises:
            ConfigurationError: tau or disturbance not k finite numbers.
            ParameterError: dt not a positive whole number of time steps.
            SimulationError: MuJoCo's state became non-finite.
        """
        k = self.robot.k
        if not _finite_vector(tau, k):
            tau = check_finite_vector("tau", tau, k)
        if disturbance is not None and not _finite_vector(disturbance, k):
            disturbance = check_finite_vector("disturbance", disturbance, k)
        if dt != self._dt:  # the loop holds one dt: checked once
            dt_ = number("dt", dt, positive=True, unit=" s")
            steps = int(round(dt_ / self.timestep))
            if steps < 1 or abs(steps * self.timestep - dt_) > STEP_TOLERANCE * dt_ + 1e-15:
                raise ParameterError("dt", dt, f"must be a whole number of MuJoCo time steps of {self.timestep:g} s")
            self._dt, self._steps = dt, steps
        if self._owner == threading.get_ident():  # inside this thread's session
            self._hold(tau, disturbance)
        else:
            with self._claimed():
                self._hold(tau, disturbance)

    def _hold(self, tau: np.ndarray, disturbance: np.ndarray | None) -> None:
        """:meth:`step` of checked arguments, the plant claimed."""
        self._ctrl[self._ctrl_slots] = tau
        applied = self._qfrc_applied
        applied[:] = 0.0
        if disturbance is not None:
            applied[self._qvel_slots] = disturbance
        before = self._diverged()
        self._advance(self._steps)
        # MuJoCo zeroes a huge command and resets a state whose accelerations blow up, and counts both
        qpos, qvel = self._qpos, self._qvel
        if (
            self._diverged() != before
            or not math.isfinite(sum(qpos.tolist()) + sum(qvel.tolist()))
            and not (np.all(np.isfinite(qpos)) and np.all(np.isfinite(qvel)))
        ):
            d = self.data
            raise SimulationError(
                f"the MuJoCo plant diverged at t = {d.time:.6g} s (a torque or an acceleration beyond "
                f"MuJoCo's {self._mj.mjMAXVAL:g}, or a non-finite state)",
                d.time,
                "mujoco state",
            )

    def _advance(self, steps: int) -> None:
        """``steps`` MuJoCo steps, in chunks of at most :data:`STEP_CHUNK`
        (exactly the same steps: MuJoCo's nstep repeats one step)."""
        mj, m, d = self._mj, self.model, self.data
        while steps > STEP_CHUNK:
            mj.mj_step(m, d, nstep=STEP_CHUNK)
            steps -= STEP_CHUNK
        mj.mj_step(m, d, nstep=steps)

    def _diverged(self) -> int:
        """MuJoCo's count of refused commands plus blown-up accelerations since the last reset."""
        counts, (bad_ctrl, bad_qacc) = self._warning_counts, self._diverging
        return int(counts[bad_ctrl] + counts[bad_qacc])

    def refresh(self) -> None:
        """Recompute what MuJoCo derives from the state (positions of the
        bodies, contacts and their forces, joint friction) at the current
        state: after :meth:`step` they are those of the state one MuJoCo
        step earlier, the last step's start. The state is unchanged and so
        is the next step (MuJoCo's warm start is set by the step alone)."""
        if self._owner == threading.get_ident():
            self._mj.mj_forward(self.model, self.data)
        else:
            with self._claimed():
                self._mj.mj_forward(self.model, self.data)

    # --------------------------------------------------------------- readings
    @property
    def time(self) -> float:
        """Simulated time since :meth:`reset` [s]."""
        return float(self.data.time)

    def q(self) -> np.ndarray:
        """The package's configuration (nq,): B's x, y and heading projected on
        the ground, the actuated joints' angles (locked joints are not in q).

        B's x axis on the ground is (xmat[0], xmat[3]) of its rotation, and
        the heading's (cos, sin) that axis normalised."""
        rotation, qpos, f = self._base_xmat, self._qpos, self._free_q
        cos_phi, sin_phi = float(rotation[0]), float(rotation[3])
        norm = math.hypot(cos_phi, sin_phi)
        q = self._neutral.copy()
        q[0:4] = qpos[f], qpos[f + 1], cos_phi / norm, sin_phi / norm
        q[self._single_q] = qpos[self._single_qpos]
        if self._has_continuous:
            continuous = qpos[self._continuous_qpos]
            q[self._continuous_q] = np.cos(continuous)
            q[self._continuous_q + 1] = np.sin(continuous)
        return q

    def eta(self) -> np.ndarray:
        """The actuated joints' rates (k,), eta order [rad/s]: the hinges' own."""
        return self._qvel[self.qvel_indices]  # a copy (indexed by an array)

    def base_pose(self) -> np.ndarray:
        """(x, y, z [m], roll, pitch, yaw [rad]) of B in the world (yaw-pitch-roll
        angles; yaw is :func:`~mobman_pin.mujoco.model.heading` of B's rotation)."""
        qpos, f, rotation = self._qpos, self._free_q, self._base_xmat
        roll, pitch = _roll_pitch(qpos[f + 3 : f + 7])
        yaw = math.atan2(float(rotation[3]), float(rotation[0]))
        return np.array([qpos[f], qpos[f + 1], qpos[f + 2], roll, pitch, yaw])

    def base_twist(self) -> np.ndarray:
        """(v_x, v_y [m/s], omega [rad/s]) of B's origin: its ground velocity
        along its heading and to its left, and its yaw rate (world z)."""
        rotation = self.data.xmat[self.base_body].reshape(3, 3)
        v = self._free_v
        linear = self.data.qvel[v : v + 3]
        omega = rotation @ self.data.qvel[v + 3 : v + 6]
        yaw = heading(rotation)
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([c * linear[0] + s * linear[1], -s * linear[0] + c * linear[1], omega[2]])

    def applied_torque(self) -> np.ndarray:
        """The motors' torques (k,) [N m] in the last step, after clamping."""
        return self.data.actuator_force[self.actuator_ids].copy()

    def joint_friction(self) -> np.ndarray:
        """The joint friction torques (k,) [N m] on the actuated joints, eta
        order: MuJoCo's joint damping (the viscous part) plus its frictionloss
        constraint forces (the Coulomb part), as last computed (:meth:`refresh`)."""
        d = self.data
        out = d.qfrc_damper[self.qvel_indices]  # a copy (indexed by an array)
        if self._frictionloss:  # else MuJoCo has no frictionloss rows
            rows = np.flatnonzero(d.efc_type[: d.nefc] == self._friction_row)
            if rows.size:
                forces = np.zeros(self.model.nv)
                np.add.at(forces, d.efc_id[rows], d.efc_force[rows])
                out += forces[self.qvel_indices]
        return out

    def contact_forces(self) -> dict[str, float]:
        """Normal force [N] from the ground on each wheel and caster geom, by
        geom name (:attr:`layout`), summed over its contact points."""
        return dict(zip(self.contact_geom_ids, self.contact_normals().tolist()))

    def contact_normals(self) -> np.ndarray:
        """:meth:`contact_forces` as an array, columns in ``contact_geom_ids``' order [N]:
        the normal component of each contact with the ground (``mj_contactForce``'s
        first, which under the model's elliptic cone is the contact's first
        constraint force, ``efc_force[efc_address]``, read here directly; 0
        for a contact MuJoCo left out of the constraints), summed per geom in
        MuJoCo's contact order."""
        d = self.data
        out = [0.0] * len(self.contact_geom_ids)
        ncon = d.ncon
        if ncon:
            contacts = d.contact
            ground, column = self.ground_geom, self._contact_column
            forces = d.efc_force.tolist()
            for (first, second), address in zip(contacts.geom[:ncon].tolist(), contacts.efc_address[:ncon].tolist()):
                c = column[second if first == ground else first]
                if c >= 0 and address >= 0:
                    out[c] += forces[address]
        return np.array(out)

    def wheel_slip(self) -> np.ndarray:
        """Slip velocities (2, 2) [m/s]: rows right, left wheel; columns
        longitudinal (along B's heading), lateral (along B's y, on the
        ground). The velocity of the wheel's material point at its lowest
        point p, zero for rolling without slip: v + w x (p - c) of the
        wheel body's spatial velocity (w, v) = MuJoCo's cvel, taken at the
        centre of mass c of the robot (the subtree of its root). p is the
        rim point below the wheel's centre on its mid-plane: the centre plus
        r times the downward vertical less its component along the axle,
        normalised."""
        rotation = self._base_xmat
        yaw = math.atan2(float(rotation[3]), float(rotation[0]))
        c, s = math.cos(yaw), math.sin(yaw)
        cx, cy, cz = self._root_com.tolist()
        out = np.empty((2, 2))
        for i, (xmat, xpos, cvel, (ax, ay, az), (jx, jy, jz), radius) in enumerate(self._wheels):
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = xmat.tolist()
            x, y, z = xpos.tolist()
            # the axle in the world, and the wheel's centre (the joint's position)
            axis_x, axis_y, axis_z = (
                r00 * ax + r01 * ay + r02 * az,
                r10 * ax + r11 * ay + r12 * az,
                r20 * ax + r21 * ay + r22 * az,
            )
            x, y, z = (
                x + r00 * jx + r01 * jy + r02 * jz,
                y + r10 * jx + r11 * jy + r12 * jz,
                z + r20 * jx + r21 * jy + r22 * jz,
            )
            # the downward vertical less its component along the axle: -e_z + axis_z axis
            down_x, down_y, down_z = axis_z * axis_x, axis_z * axis_y, axis_z * axis_z - 1.0
            scale = radius / math.sqrt(down_x * down_x + down_y * down_y + down_z * down_z)
            dx, dy, dz = x + scale * down_x - cx, y + scale * down_y - cy, z + scale * down_z - cz
            wx, wy, wz, vx, vy, vz = cvel.tolist()
            vx, vy = vx + wy * dz - wz * dy, vy + wz * dx - wx * dz
            out[i, 0], out[i, 1] = c * vx + s * vy, c * vy - s * vx
        return out

    def total_mass(self) -> float:
        """Total mass of the robot [kg] in the MuJoCo model."""
        return float(np.sum(self.model.body_mass))

    # -------------------------------------------------------------- internals
    def pinocchio_joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Positions of every joint after the root (Pinocchio's order) from q."""
        model = self.robot.model
        out = []
        for name in self.layout.joints:
            joint = model.joints[model.getJointId(name)]
            if joint.nq == 1:
                out.append(q[joint.idx_q])
            else:
                out.append(math.atan2(q[joint.idx_q + 1], q[joint.idx_q]))
        return np.array(out)


def _finite_vector(value: object, size: int) -> bool:
    """Whether ``value`` is a float64 vector of ``size`` finite entries, by one
    sum of Python floats (a numpy reduction costs several microseconds);
    False leaves the verdict to :func:`~mobman_pin.common.validation.check_finite_vector`
    (a vector of huge finite entries whose sum overflows is accepted there)."""
    return (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and value.shape == (size,)
        and math.isfinite(sum(value.tolist()))
    )


def _slots(indices: np.ndarray) -> slice | np.ndarray:
    """A slice for indices that are consecutive (a view instead of a gather), else the indices."""
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return indices


def _roll_pitch(quaternion: np.ndarray) -> tuple[float, float]:
    """Roll and pitch [rad] (yaw-pitch-roll angles) of a (w, x, y, z) quaternion."""
    w, x, y, z = quaternion.tolist()
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return roll, pitch


def _quaternion_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """(w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )
