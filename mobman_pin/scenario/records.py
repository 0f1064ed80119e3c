"""Scenario records: one experiment as frozen records, each validated once.

A :class:`Scenario` is composed of the package's own records, each of which
validates itself when it is built:

- :class:`Timing` (top-level keys ``duration``, ``dt_control``, ``dt_plant``,
  ``metrics_start``, ``record_every``), :class:`RobotSpec` (``[robot]``),
  :class:`InitialState` (``[initial]``), :class:`ObserverSettings`
  (``[observer]``) and :class:`Task` (``[task]``) are defined here;
- the reference (``[reference]``, :mod:`mobman_pin.control.references`), the PD gains
  (``[controller]``, :class:`~mobman_pin.control.controller.ControllerSettings`), the disturbance
  (``[disturbance]``, :mod:`mobman_pin.sim.disturbances`), the model
  uncertainty (``[uncertainty]``, :class:`~mobman_pin.model.uncertainty.ModelUncertainty`),
  the sensing (``[sensors]``, :class:`~mobman_pin.sim.sensing.Sensors`), the
  actuators (``[actuators]``, :class:`~mobman_pin.sim.actuation.Actuators`) and
  the joint friction (``[friction]``, :class:`~mobman_pin.sim.friction.Friction`)
  are the records the Python API uses; the last three are off by default;
- :class:`PlantSettings` (``[plant]``) chooses the plant the run steps: the
  package's rolling-constraint Pinocchio plant (the default) or MuJoCo's
  (:mod:`mobman_pin.mujoco.plant`).

The scenario itself checks only what spans two records (the number of arm
joints against the initial angles, the gains and the observer rates). Every
default is the paper's setting (:mod:`mobman_pin.model.paper`). The mapping from and
to TOML tables, the files and the shipped scenarios are
:mod:`mobman_pin.scenario.files`'s, which builds these records (this module does
not import it).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..common.locations import tiago_urdf
from ..common.validation import check_positive, choice, file_name, names, number, numbers, suggest, text
from ..control.controller import ControllerSettings, Redundancy
from ..control.laws.registry import LAW_KINDS
from ..control.mpc.settings import MPC_ALLOCATION
from ..control.observer import OBSERVER_FORMS, check_observer_gains, check_order, paper_observer_gains
from ..control.outputs import OUTPUT_KINDS, output_rows
from ..control.references import Circle, HoldArm
from ..control.torque_qp import check_weights
from ..exceptions import MobmanError, ParameterError
from ..model import paper
from ..model.contacts import GROUND_FRICTION
from ..model.robot import MobileManipulator
from ..model.uncertainty import ModelUncertainty
from ..mujoco.model import CONTACT_SOLREF, TIMESTEP, GroundPatch, check_ground_friction, check_timestep
from ..results.health import HealthLimits
from ..sim.actuation import Actuators
from ..sim.disturbances import DISTURBANCES, Combined, Impact, NoDisturbance
from ..sim.friction import Friction
from ..sim.sensing import Sensors
from ..sim.timing import check_record_every, control_substeps

OBSERVER_CHOICES = ("off", *OBSERVER_FORMS)

#: The plants a scenario can run on (``plant.kind``): the package's own
#: rolling-constraint model, or the robot in MuJoCo with wheel contacts.
PLANT_KINDS = ("pinocchio", "mujoco")

#: ``robot.urdf`` names that are not paths: "" the shipped robot, "tiago" TIAGo
#: from example-robot-data.
NAMED_URDFS = ("", "tiago")


@dataclass(frozen=True)
class Timing:
    """How long and how finely a scenario runs.

    Attributes:
        duration: Simulated time [s].
        dt_control: Control (and observer) period [s]; the torque is held over it.
        dt_plant: Integrator step [s]; dt_control must be a whole multiple of it.
        metrics_start: Start of the metrics window [s], or None for the
            default, min(10 s, duration / 2) (see :attr:`window_start`).
        record_every: Keep every Nth sample of the run (1: all); the
            metrics are computed over every sample all the same.
    """

    duration: float = paper.DURATION
    dt_control: float = paper.CONTROL_PERIOD
    dt_plant: float = paper.CONTROL_PERIOD
    metrics_start: float | None = None
    record_every: int = 1

    def __post_init__(self):
        for name in ("duration", "dt_control", "dt_plant"):
            object.__setattr__(self, name, number(name, getattr(self, name), positive=True))
        control_substeps(self.dt_control, self.dt_plant)
        check_record_every(self.record_every)
        periods = round(self.duration / self.dt_control)
        if periods < 1:
            raise ParameterError(
                "duration",
                self.duration,
                f"is under half a control period (dt_control = {self.dt_control:g} s): the run would be its "
                "first sample alone",
            )
        if self.record_every > periods:
            raise ParameterError(
                "record_every",
                self.record_every,
                f"keeps fewer than two samples of a run of {periods} control periods "
                f"(duration / dt_control); at most {periods}",
            )
        if self.metrics_start is not None:
            start = number("metrics_start", self.metrics_start)
            if not 0 <= start < self.duration:
                raise ParameterError(
                    "metrics_start", self.metrics_start, f"must be in [0, duration = {self.duration:g})"
                )
            object.__setattr__(self, "metrics_start", start)

    @property
    def window_start(self) -> float:
        """Start of the metrics window [s]: metrics_start, or by default the
        paper's 10 s after the transient, moved to duration / 2 for short runs."""
        if self.metrics_start is not None:
            return self.metrics_start
        return min(paper.METRICS_START, 0.5 * self.duration)

    @property
    def window_rule(self) -> str:
        """How :attr:`window_start` was chosen, for the result's JSON."""
        if self.metrics_start is not None:
            return "metrics_start as given"
        return f"default: min({paper.METRICS_START:g} s, duration / 2)"


@dataclass(frozen=True)
class RobotSpec:
    """Which robot a scenario drives.

    Attributes:
        urdf: URDF path; "" for the shipped paper robot, "tiago" for TIAGo
            from example-robot-data. A relative path in a file is relative
            to that file.
        wheels: Right and left wheel joint names.
        arm: Arm joint names, base outwards.
        end_effector: End-effector frame name.
        wheel_radius: Wheel radius [m], or None to read it from the URDF.
        locked: Positions [rad or m] of locked joints, as (name, value) pairs.
    """

    urdf: str = ""
    wheels: tuple[str, ...] = paper.WHEEL_JOINTS
    arm: tuple[str, ...] = paper.ARM_JOINTS
    end_effector: str = paper.END_EFFECTOR
    wheel_radius: float | None = None
    locked: tuple[tuple[str, float], ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "urdf", text("robot.urdf", self.urdf))
        object.__setattr__(self, "wheels", names("robot.wheels", self.wheels, 2))
        arm = names("robot.arm", self.arm)
        if len(set(arm) | set(self.wheels)) != len(arm) + 2:
            raise ParameterError("robot.arm", list(arm), "a joint is named twice in wheels + arm")
        object.__setattr__(self, "arm", arm)
        object.__setattr__(self, "end_effector", text("robot.end_effector", self.end_effector))
        if self.wheel_radius is not None:
            object.__setattr__(
                self,
                "wheel_radius",
                check_positive("robot.wheel_radius", self.wheel_radius, "must be > 0 [m] (omit it to read the URDF)"),
            )
        locked = tuple(self.locked.items()) if isinstance(self.locked, dict) else self.locked
        if not isinstance(locked, tuple) or not all(isinstance(p, tuple) and len(p) == 2 for p in locked):
            raise ParameterError("robot.locked", self.locked, "expected a table of joint = position")
        object.__setattr__(
            self,
            "locked",
            tuple((text("robot.locked", name), number(f"robot.locked.{name}", value)) for name, value in locked),
        )

    @property
    def urdf_path(self) -> Path | None:
        """The URDF file, or None for the shipped robot."""
        if self.urdf == NAMED_URDFS[1]:
            return tiago_urdf()
        return Path(self.urdf) if self.urdf else None

    def load(self) -> MobileManipulator:
        """Load the robot (URDF errors are the package's own)."""
        return MobileManipulator.from_urdf(
            self.urdf_path,
            wheels=self.wheels,
            arm=self.arm,
            end_effector=self.end_effector,
            wheel_radius=self.wheel_radius,
            locked_positions=dict(self.locked),
        )


@dataclass(frozen=True)
class InitialState:
    """The state a scenario starts from.

    Attributes:
        base: (x [m], y [m], phi [rad]) of the base frame in the world.
        wheels: Right and left wheel angles [rad].
        arm: Arm joint positions [rad], one per arm joint.
        eta: Initial reduced velocity (k,), or () for at rest.
        warm_start: t0 [s] >= 0: the run starts from the rolling plant's
            state at t0 of this scenario (run there first: the paper's
            transient from rest, which asks more traction than the wheels
            have, stays on the rolling plant), the references' phases,
            impacts and vibrations shifted to match, the duration shortened
            by t0 and the metrics window by t0 as well
            (:func:`mobman_pin.scenario.experiment.warm_start`); 0: from the
            state above.
    """

    base: tuple[float, float, float] = paper.INITIAL_BASE
    wheels: tuple[float, float] = paper.INITIAL_WHEELS
    arm: tuple[float, ...] = paper.INITIAL_ARM
    eta: tuple[float, ...] = ()
    warm_start: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "base", numbers("initial.base", self.base, 3))
        object.__setattr__(self, "wheels", numbers("initial.wheels", self.wheels, 2))
        object.__setattr__(self, "arm", numbers("initial.arm", self.arm))
        if isinstance(self.eta, (list, tuple)) and len(self.eta) == 0:
            object.__setattr__(self, "eta", ())
        else:
            object.__setattr__(self, "eta", numbers("initial.eta", self.eta))
        object.__setattr__(self, "warm_start", number("initial.warm_start", self.warm_start, nonnegative=True))


@dataclass(frozen=True)
class ObserverSettings:
    """Which disturbance observer runs, if any.

    Attributes:
        form: "off" (plain PD), "momentum" (default) or "literal" (eq. 20).
        gains: L in [1/s], one per joint; None for the paper's gains (20 1/s
            on the wheels, 100 1/s on the arm joints at 1 ms).
        order: 1 (the paper's first-order filter) or 2 (two cascaded stages).
    """

    form: str = "momentum"
    gains: tuple[float, ...] | None = None
    order: int = 1

    def __post_init__(self):
        choice("observer.form", self.form, OBSERVER_CHOICES)
        check_order(self.order)
        if self.gains is not None:
            object.__setattr__(self, "gains", numbers("observer.gains", self.gains))

    def rates(self, k: int, dt: float) -> np.ndarray:
        """L (k,) in [1/s] for k joints at control period dt [s]."""
        gains = paper_observer_gains(dt, k - 2) if self.gains is None else self.gains
        return check_observer_gains(gains, k, dt)


@dataclass(frozen=True)
class Task:
    """What the outputs are.

    Attributes:
        output: y2 as the end effector's "position" (x, y; or x, y, z for arms
            of three joints or more) or "pose" (position and orientation, 6
            rows, arms of six joints or more), relative to o* in B.
    """

    output: str = "position"

    def __post_init__(self):
        choice("task.output", self.output, OUTPUT_KINDS)


@dataclass(frozen=True)
class PlantSettings:
    """Which plant a scenario's run steps.

    Attributes:
        kind: "pinocchio" (the rolling-constraint plant, eq. 5, the default)
            or "mujoco" (the robot in MuJoCo on the ground: free base, wheel
            and caster contacts; ``pip install 'mobman_pin[mujoco]'``).
        ground_friction: Ground friction coefficient mu [-] at the wheels,
            from 0 to :data:`~mobman_pin.mujoco.model.MAX_GROUND_FRICTION`. On
            MuJoCo the contacts' friction; on the rolling plant (which cannot
            slip) the mu its wheels' traction is measured against (the run's
            health, :mod:`mobman_pin.results.health`). None:
            :data:`~mobman_pin.model.contacts.GROUND_FRICTION`.
        timestep: MuJoCo's time step [s], at least
            :data:`~mobman_pin.mujoco.model.MIN_TIMESTEP`; dt_plant must be a whole number of
            them. None: :data:`~mobman_pin.mujoco.model.TIMESTEP` (0.5 ms).
        patch: A rectangle of the ground with its own friction, MuJoCo
            only: ``{ friction = mu, x = [x0, x1], y = [y0, y1] }`` (world
            frame, m), kept as a :class:`~mobman_pin.mujoco.model.GroundPatch`.
            None: the ground is uniform.
    """

    kind: str = "pinocchio"
    ground_friction: float | None = None
    timestep: float | None = None
    patch: GroundPatch | None = None

    def __post_init__(self):
        choice("plant.kind", self.kind, PLANT_KINDS)
        if self.kind == "pinocchio":
            if self.ground_friction is not None:
                object.__setattr__(
                    self, "ground_friction", check_ground_friction(self.ground_friction, "plant.ground_friction")
                )
            for name in ("timestep", "patch"):
                if getattr(self, name) is not None:
                    raise ParameterError(
                        f"plant.{name}",
                        getattr(self, name),
                        "is a MuJoCo setting: the pinocchio plant rolls without slip on a rigid ground and is "
                        'integrated at dt_plant (set plant.kind = "mujoco", or drop the key)',
                    )
            return
        mu = GROUND_FRICTION if self.ground_friction is None else self.ground_friction
        object.__setattr__(self, "ground_friction", check_ground_friction(mu, "plant.ground_friction"))
        step = TIMESTEP if self.timestep is None else self.timestep
        object.__setattr__(self, "timestep", check_timestep(step, "plant.timestep"))
        if self.patch is not None and not isinstance(self.patch, GroundPatch):
            object.__setattr__(self, "patch", _patch(self.patch))
        if self.timestep > MAX_MUJOCO_TIMESTEP:
            raise ParameterError(
                "plant.timestep",
                self.timestep,
                f"must be at most {MAX_MUJOCO_TIMESTEP:g} s: MuJoCo's contacts need at least two steps per "
                "contact time constant (mujoco.model.CONTACT_SOLREF)",
            )

    @property
    def mujoco(self) -> bool:
        """Whether the run steps the MuJoCo plant."""
        return self.kind == "mujoco"


def _patch(table: object) -> GroundPatch:
    """A :class:`GroundPatch` from its scenario table ``{ friction, x, y }``."""
    allowed = ("friction", "x", "y")
    if not isinstance(table, dict):
        raise ParameterError("plant.patch", table, "expected a table { friction = mu, x = [x0, x1], y = [y0, y1] }")
    for key in table:
        if key not in allowed:
            raise ParameterError(
                f"plant.patch.{key}", table[key], f"unknown key{suggest(key, allowed)}; allowed: friction, x, y"
            )
    for key in allowed:
        if key not in table:
            raise ParameterError(
                "plant.patch", table, f"has no {key!r}: expected {{ friction = mu, x = [x0, x1], y = [y0, y1] }}"
            )
    return GroundPatch(friction=table["friction"], x=table["x"], y=table["y"])


#: Largest MuJoCo time step [s] a scenario may set: half the contact's time
#: constant (mujoco.model.CONTACT_SOLREF), as MuJoCo needs.
MAX_MUJOCO_TIMESTEP: float = 0.5 * CONTACT_SOLREF[0]


@dataclass(frozen=True)
class Scenario:
    """One experiment: robot, start, task, controller, observer, disturbance,
    uncertainty and timing. Build it directly from the records, or from a file
    or a TOML-shaped table with :mod:`mobman_pin.scenario.files`
    (:func:`~mobman_pin.scenario.files.load_scenario`,
    :func:`~mobman_pin.scenario.files.scenario_from_table`).

    Attributes:
        name: The experiment's name; it names its files (NAME.npz, NAME.csv).
        description: One line on what it shows (``mobman scenarios`` lists it).
    """

    name: str = "scenario"
    description: str = ""
    timing: Timing = field(default_factory=Timing)
    robot: RobotSpec = field(default_factory=RobotSpec)
    initial: InitialState = field(default_factory=InitialState)
    reference: Any = field(default_factory=Circle)
    task: Task = field(default_factory=Task)
    arm_reference: Any = field(default_factory=HoldArm)
    redundancy: Redundancy = field(default_factory=Redundancy)
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    observer: ObserverSettings = field(default_factory=ObserverSettings)
    disturbance: Any = field(default_factory=NoDisturbance)
    uncertainty: ModelUncertainty = field(default_factory=ModelUncertainty)
    sensors: Sensors = field(default_factory=Sensors)
    actuators: Actuators = field(default_factory=Actuators)
    friction: Friction = field(default_factory=Friction)
    plant: PlantSettings = field(default_factory=PlantSettings)
    health: HealthLimits = field(default_factory=HealthLimits)
    source: str = ""

    def __post_init__(self):
        file_name("name", text("name", self.name))
        text("description", self.description)
        n_arm = len(self.robot.arm)
        if len(self.initial.arm) != n_arm:
            raise ParameterError(
                "initial.arm",
                list(self.initial.arm),
                f"expected {n_arm} numbers, one per arm joint, got {len(self.initial.arm)}",
            )
        if self.initial.eta and len(self.initial.eta) != self.k:
            raise ParameterError("initial.eta", list(self.initial.eta), f"expected {self.k} numbers, or [] for rest")
        try:
            p = 2 + output_rows(n_arm, self.task.output)
        except MobmanError as exc:
            raise ParameterError("task.output", self.task.output, str(exc)) from None
        self.arm_reference(0.0, p - 2)
        self.redundancy.check_posture(n_arm)
        self.controller.control_law(p, self.timing.dt_control, self.k)
        self._check_law_alone()
        if self.controller.allocation == "qp":
            self.controller.bounds(self.k, np.full(self.k, np.inf))
            check_weights(self.controller.weights, p)
        if self.controller.allocation == MPC_ALLOCATION:
            self._check_mpc()
        if self.observer.form != "off" or self.observer.gains is not None:
            self.observer.rates(self.k, self.timing.dt_control)
        if self.initial.warm_start >= self.timing.duration:
            raise ParameterError(
                "initial.warm_start",
                self.initial.warm_start,
                f"must be below the duration ({self.timing.duration:g} s): the run is what follows it",
            )
        self._check_vibration_below_nyquist()
        self._check_impacts_act()
        self._check_sensing_fits_the_run()
        self._check_mujoco_steps()
        self.sensors.per_joint(self.k)
        self.friction.coefficients(self.k)
        if not isinstance(self.actuators.limits, str) and len(self.actuators.limits) != self.k:
            raise ParameterError(
                "actuators.limits", list(self.actuators.limits), f"expected {self.k} numbers, one per joint"
            )

    def _check_law_alone(self) -> None:
        """A law of LAW_KINDS runs without the disturbance observer: an
        [observer] other than the default one (which it leaves off) is refused."""
        law = self.controller.law
        if law in LAW_KINDS and self.observer != ObserverSettings() and self.observer.form != "off":
            raise ParameterError(
                "controller.law",
                law,
                "runs without the disturbance observer (each law alone), and this scenario has an [observer] "
                f"of its own (form {self.observer.form!r}): leave [observer] out or add --set observer.form=off",
            )

    def _check_mpc(self) -> None:
        """Allocation "mpc" tracks the position outputs, and its settings fit the control period."""
        if self.task.output != "position":
            raise ParameterError("task.output", self.task.output, "allocation 'mpc' tracks the position outputs only")
        settings = self.controller.mpc
        assert settings is not None  # filled by ControllerSettings
        settings.update_period(self.timing.dt_control)

    @property
    def observer_on(self) -> bool:
        """Whether the run has the disturbance observer: its form is not
        "off", the controller's law is not one of LAW_KINDS, and under
        allocation "mpc" its loop tracks the plan with the decoupling law
        (``mpc.between_updates = "decoupling"``; the plan's feedback gains
        have no observer)."""
        mpc = self.controller.mpc
        if mpc is not None and mpc.between_updates != "decoupling":
            return False
        return self.observer.form != "off" and self.controller.law not in LAW_KINDS

    def _check_vibration_below_nyquist(self) -> None:
        """A vibration's frequencies lie below half the plant's sampling rate
        (the integrator samples the disturbance at dt_plant: a faster one is
        aliased, or with 2 pi f t overflowing, not a number)."""
        nyquist = 0.5 / self.timing.dt_plant
        combined = isinstance(self.disturbance, Combined)
        for part in self.disturbance.parts if combined else (self.disturbance,):
            frequencies = getattr(part, "frequencies", ())
            if any(f >= nyquist for f in frequencies):
                key = (
                    f"disturbance.{kind_name(DISTURBANCES, part)}.frequencies"
                    if combined
                    else "disturbance.frequencies"
                )
                raise ParameterError(
                    key,
                    list(frequencies),
                    f"must be below {nyquist:g} Hz, half the plant's sampling rate "
                    f"(dt_plant = {self.timing.dt_plant:g} s): a faster vibration is aliased",
                )

    def _check_impacts_act(self) -> None:
        """Every impact pulse lasts long enough for the integrator, which
        samples the disturbance at its plant steps, to see it
        (``disturbance.duration`` against ``dt_plant``): a rectangle one step,
        a half-sine two (it is 0 where it starts, so a one-step half-sine
        that starts on a step is never seen). Pulses outside the run are allowed: shortening a scenario
        with ``--set duration`` leaves its later impacts out on purpose, and a
        warm start shifts the earlier ones before t = 0."""
        combined = isinstance(self.disturbance, Combined)
        for part in self.disturbance.parts if combined else (self.disturbance,):
            if not isinstance(part, Impact):
                continue
            prefix = "disturbance.impact." if combined else "disturbance."
            steps = 2 if part.shape == "half_sine" else 1  # a half-sine is 0 where it starts
            if part.duration < steps * self.timing.dt_plant:
                raise ParameterError(
                    prefix + "duration",
                    part.duration,
                    f"is shorter than {steps} plant step{'s' if steps > 1 else ''} (dt_plant = "
                    f"{self.timing.dt_plant:g} s) for a {part.shape} pulse: the integrator samples the disturbance "
                    "at its steps, and could miss the pulse",
                )

    def _check_sensing_fits_the_run(self) -> None:
        """The measurement delay is shorter than the run (``sensors.delay``
        against the run's control periods, duration / dt_control rounded as
        the run is: else the controller sees nothing but the initial
        measurement). A velocity cut-off above half the control rate
        is allowed: the filter is the first-order one sampled exactly
        (1 - exp(-2 pi f T)), which stays a filter, only a light one."""
        if not self.sensors.enabled:
            return
        timing = self.timing
        periods = round(timing.duration / timing.dt_control)  # the run's samples after the first
        if self.sensors.delay >= periods:
            raise ParameterError(
                "sensors.delay",
                self.sensors.delay,
                f"periods ({self.sensors.delay * timing.dt_control:g} s) are not fewer than the run's {periods} "
                f"control periods (duration = {timing.duration:g} s, dt_control = {timing.dt_control:g} s): the "
                "controller would see nothing but the initial measurement",
            )

    def _check_mujoco_steps(self) -> None:
        """On MuJoCo, the plant step dt_plant is a whole number of MuJoCo time steps."""
        if not self.plant.mujoco:
            return
        step = self.plant.timestep
        assert step is not None  # resolved for mujoco
        n = round(self.timing.dt_plant / step)
        if n < 1 or abs(n * step - self.timing.dt_plant) > 1e-9 * self.timing.dt_plant:
            raise ParameterError(
                "plant.timestep",
                step,
                f"must divide dt_plant = {self.timing.dt_plant:g} s into whole MuJoCo steps",
            )

    @property
    def k(self) -> int:
        """Number of actuated joints: two wheels and the arm."""
        return 2 + len(self.robot.arm)

    @property
    def p(self) -> int:
        """Number of outputs: 2 for y1 and y2's rows."""
        return 2 + output_rows(len(self.robot.arm), self.task.output)

    @property
    def eta0(self) -> np.ndarray:
        """Initial reduced velocity (k,) [rad/s]."""
        return np.array(self.initial.eta, dtype=float) if self.initial.eta else np.zeros(self.k)

    @property
    def observer_gains(self) -> np.ndarray:
        """The observer's L (k,) in [1/s] at this scenario's control period."""
        return self.observer.rates(self.k, self.timing.dt_control)

    def replace(self, **changes) -> "Scenario":
        """A copy with some records replaced (validated again)."""
        return dataclasses.replace(self, **changes)


def kind_name(kinds: dict, record) -> str:
    """The name under which ``kinds`` (``REFERENCES``, ``DISTURBANCES``, ...)
    holds the exact type of ``record``."""
    return next(name for name, cls in kinds.items() if type(record) is cls)
