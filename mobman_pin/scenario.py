"""Scenarios: one experiment as a frozen record, read from TOML, validated once.

A :class:`Scenario` is composed of the package's own records, each of which
validates itself when it is built:

- :class:`Timing` (top-level keys ``duration``, ``dt_control``, ``dt_plant``,
  ``metrics_start``, ``record_every``), :class:`RobotSpec` (``[robot]``),
  :class:`InitialState` (``[initial]``), :class:`ObserverSettings`
  (``[observer]``) are defined here;
- the reference (``[reference]``, :mod:`mobman_pin.references`), the PD gains
  (``[controller]``, :class:`~mobman_pin.controller.PDGains`), the disturbance
  (``[disturbance]``, :mod:`mobman_pin.disturbances`), the model
  uncertainty (``[uncertainty]``, :class:`~mobman_pin.uncertainty.ModelUncertainty`),
  the sensing (``[sensors]``, :class:`~mobman_pin.sensing.Sensors`), the
  actuators (``[actuators]``, :class:`~mobman_pin.actuation.Actuators`) and
  the joint friction (``[friction]``, :class:`~mobman_pin.friction.Friction`)
  are the records the Python API uses; the last three are off by default.

The scenario itself checks only what spans two records (the number of arm
joints against the initial angles, the gains and the observer rates). Every
default is the paper's setting (:mod:`mobman_pin.paper`), so a file says only
what it changes. :meth:`Scenario.from_dict` maps a TOML table onto the
records: an unknown key is refused with the nearest valid name, a wrong type
or range names the key, the value and what is allowed (as a
:class:`~mobman_pin.exceptions.ScenarioError`). Angles may be written as
numbers (rad) or strings such as ``"pi/2"`` or ``"-pi/4"``.
:meth:`Scenario.to_dict` gives the resolved table back; it loads again to an
equal scenario.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import sys
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from . import paper
from .actuation import Actuators
from .confinement import confine
from .controller import PDGains, Redundancy
from .disturbances import DISTURBANCES, Combined, NoDisturbance
from .exceptions import MobmanError, ParameterError, ScenarioError
from .friction import Friction
from .model import MobileManipulator
from .observer import OBSERVER_FORMS, check_observer_gains, check_order, paper_observer_gains
from .outputs import OUTPUT_KINDS, output_rows
from .references import ARM_REFERENCES, REFERENCES, Circle, HoldArm
from .sensing import Sensors
from .timing import check_record_every, control_substeps
from .uncertainty import ModelUncertainty
from .urdf_io import tiago_urdf
from .validation import check_positive, choice, file_name, names, number, numbers, suggest, text

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
OBSERVER_CHOICES = ("off", *OBSERVER_FORMS)

#: ``robot.urdf`` names that are not paths: "" the shipped robot, "tiago" TIAGo
#: from example-robot-data.
NAMED_URDFS = ("", "tiago")


# ------------------------------------------------------------------ records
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
        if self.record_every > max(periods, 1):
            raise ParameterError(
                "record_every",
                self.record_every,
                f"keeps fewer than two samples of a run of {periods} control periods "
                f"(duration / dt_control); at most {max(periods, 1)}",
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
        if self.urdf == "tiago":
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
    """

    base: tuple[float, float, float] = paper.INITIAL_BASE
    wheels: tuple[float, float] = paper.INITIAL_WHEELS
    arm: tuple[float, ...] = paper.INITIAL_ARM
    eta: tuple[float, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "base", numbers("initial.base", self.base, 3))
        object.__setattr__(self, "wheels", numbers("initial.wheels", self.wheels, 2))
        object.__setattr__(self, "arm", numbers("initial.arm", self.arm))
        if isinstance(self.eta, (list, tuple)) and len(self.eta) == 0:
            object.__setattr__(self, "eta", ())
        else:
            object.__setattr__(self, "eta", numbers("initial.eta", self.eta))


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
class Scenario:
    """One experiment: robot, start, task, controller, observer, disturbance,
    uncertainty and timing. Build it from a file with :func:`load_scenario`,
    from a table with :meth:`from_dict`, or directly from the records."""

    name: str = "scenario"
    description: str = ""
    timing: Timing = field(default_factory=Timing)
    robot: RobotSpec = field(default_factory=RobotSpec)
    initial: InitialState = field(default_factory=InitialState)
    reference: Any = field(default_factory=Circle)
    task: Task = field(default_factory=Task)
    arm_reference: Any = field(default_factory=HoldArm)
    redundancy: Redundancy = field(default_factory=Redundancy)
    controller: PDGains = field(default_factory=PDGains)
    observer: ObserverSettings = field(default_factory=ObserverSettings)
    disturbance: Any = field(default_factory=NoDisturbance)
    uncertainty: ModelUncertainty = field(default_factory=ModelUncertainty)
    sensors: Sensors = field(default_factory=Sensors)
    actuators: Actuators = field(default_factory=Actuators)
    friction: Friction = field(default_factory=Friction)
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
        self.controller.vectors(p)
        if self.observer.form != "off" or self.observer.gains is not None:
            self.observer.rates(self.k, self.timing.dt_control)
        self._check_vibration_below_nyquist()
        self.sensors.per_joint(self.k)
        self.friction.coefficients(self.k)
        if not isinstance(self.actuators.limits, str) and len(self.actuators.limits) != self.k:
            raise ParameterError(
                "actuators.limits", list(self.actuators.limits), f"expected {self.k} numbers, one per joint"
            )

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
                    f"disturbance.{_kind_name(DISTURBANCES, part)}.frequencies"
                    if combined
                    else "disturbance.frequencies"
                )
                raise ParameterError(
                    key,
                    list(frequencies),
                    f"must be below {nyquist:g} Hz, half the plant's sampling rate "
                    f"(dt_plant = {self.timing.dt_plant:g} s): a faster vibration is aliased",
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

    def with_overrides(self, overrides: list[str]) -> "Scenario":
        """A copy with ``key=value`` overrides applied (see :func:`apply_overrides`)."""
        raw = self.to_dict()
        apply_overrides(raw, overrides)
        return Scenario.from_dict(raw, self.source or "scenario", source=self.source)

    def with_values(self, values: dict) -> "Scenario":
        """A copy with dotted keys set to values, ``{"uncertainty.payload": 0.7}``."""
        raw = self.to_dict()
        for key, value in values.items():
            set_key(raw, key, value)
        return Scenario.from_dict(raw, self.source or "scenario", source=self.source)

    # ------------------------------------------------------- table mapping
    def to_dict(self) -> dict:
        """The resolved scenario as a TOML-shaped table of plain values."""
        t = self.timing
        out: dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "duration": t.duration,
            "dt_control": t.dt_control,
            "dt_plant": t.dt_plant,
        }
        if t.metrics_start is not None:
            out["metrics_start"] = t.metrics_start
        if t.record_every != 1:
            out["record_every"] = t.record_every
        robot: dict[str, object] = {
            "urdf": self.robot.urdf,
            "wheels": list(self.robot.wheels),
            "arm": list(self.robot.arm),
            "end_effector": self.robot.end_effector,
        }
        if self.robot.wheel_radius is not None:
            robot["wheel_radius"] = self.robot.wheel_radius
        if self.robot.locked:
            robot["locked"] = dict(self.robot.locked)
        out["robot"] = robot
        out["initial"] = {
            "base": list(self.initial.base),
            "wheels": list(self.initial.wheels),
            "arm": list(self.initial.arm),
            "eta": self.eta0.tolist(),
        }
        out["reference"] = {"kind": _kind_name(REFERENCES, self.reference), **_plain(_fields(self.reference))}
        out["task"] = _plain(_fields(self.task))
        out["arm_reference"] = {
            "kind": _kind_name(ARM_REFERENCES, self.arm_reference),
            **_plain(_fields(self.arm_reference)),
        }
        out["redundancy"] = _plain(_fields(self.redundancy))
        out["controller"] = _plain({"kp": self.controller.kp, "kd": self.controller.kd})
        out["observer"] = {
            "form": self.observer.form,
            "gains": self.observer.rates(self.k, t.dt_control).tolist(),
            "order": self.observer.order,
        }
        out["disturbance"] = {
            "kind": _kind_name(DISTURBANCES, self.disturbance),
            **_plain(_disturbance_fields(self.disturbance)),
        }
        out["uncertainty"] = _plain(_fields(self.uncertainty))
        for section in ("sensors", "actuators", "friction"):
            out[section] = _plain(_fields(getattr(self, section)))
        return out

    def digest(self) -> str:
        """A short hash of the resolved scenario (name and description excluded)."""
        table = {k: v for k, v in self.to_dict().items() if k not in ("name", "description")}
        return hashlib.sha256(json.dumps(table, sort_keys=True).encode()).hexdigest()[:16]

    @classmethod
    def from_dict(cls, raw: Any, where: str = "scenario", source: str = "") -> "Scenario":
        """Build and validate a scenario from a TOML-shaped table.

        Args:
            raw: The table (as ``tomllib`` reads it).
            where: Names the table in messages (the file's path).
            source: Recorded as :attr:`source`.

        Raises:
            ScenarioError: The first problem found, naming the key and the value.
        """
        try:
            return cls._from_dict(raw, where, source)
        except ParameterError as exc:
            raise ScenarioError(str(exc)) from None

    @classmethod
    def _from_dict(cls, raw: Any, where: str, source: str) -> "Scenario":
        if not isinstance(raw, dict):
            raise ScenarioError(f"{where}: a scenario is a table of keys, got {type(raw).__name__}")
        for key in raw:
            if key not in TOP_LEVEL_KEYS:
                raise ScenarioError(f"{where}: unknown key {key!r}{suggest(key, TOP_LEVEL_KEYS)}")
        timing = Timing(**{k: _tuples(raw[k]) for k in TIMING_KEYS if k in raw})
        records = {}
        for section, record in RECORDS.items():
            table = _table(section, raw.get(section, {}))
            allowed = [f.name for f in fields(record)]
            for key in table:
                if key not in allowed:
                    raise ScenarioError(
                        f"{section}.{key}: unknown key{suggest(key, allowed)}; allowed: {', '.join(allowed)}"
                    )
            records[section] = record(**{k: _tuples(v) for k, v in table.items()})
        return cls(
            name=raw.get("name", "scenario"),
            description=raw.get("description", ""),
            timing=timing,
            reference=_build_kind("reference", REFERENCES, _table("reference", raw.get("reference", {})), "circle"),
            arm_reference=_build_kind(
                "arm_reference", ARM_REFERENCES, _table("arm_reference", raw.get("arm_reference", {})), "hold"
            ),
            disturbance=_build_disturbance(_table("disturbance", raw.get("disturbance", {}))),
            source=source,
            **records,
        )


TIMING_KEYS = tuple(f.name for f in fields(Timing))
RECORDS = {
    "robot": RobotSpec,
    "initial": InitialState,
    "task": Task,
    "redundancy": Redundancy,
    "controller": PDGains,
    "observer": ObserverSettings,
    "uncertainty": ModelUncertainty,
    "sensors": Sensors,
    "actuators": Actuators,
    "friction": Friction,
}
TOP_LEVEL_KEYS = ("name", "description", *TIMING_KEYS, *RECORDS, "reference", "arm_reference", "disturbance")


def _table(section: str, value: Any) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(f"[{section}] must be a table, got {value!r}")
    return value


def _tuples(value: Any) -> Any:
    """TOML arrays as tuples (records are frozen); tables stay tables."""
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def _build_kind(section: str, kinds: dict, table: dict, default: str):
    """A reference or disturbance record from its ``{kind = ..., ...}`` table."""
    kind = table.get("kind", default)
    if not isinstance(kind, str) or kind not in kinds:
        raise ScenarioError(
            f"{section}.kind = {kind!r}: unknown kind{suggest(kind, kinds)}; allowed: {', '.join(kinds)}"
        )
    allowed = [f.name for f in fields(kinds[kind])]
    for key in table:
        if key != "kind" and key not in allowed:
            raise ScenarioError(
                f"{section}.{key}: unknown key for kind {kind!r}{suggest(key, allowed)}; "
                f"allowed: {', '.join(['kind', *allowed])}"
            )
    return kinds[kind](**{k: _tuples(v) for k, v in table.items() if k != "kind"})


def _build_disturbance(table: dict):
    """The disturbance record; ``kind = "combined"`` takes one sub-table per part."""
    if table.get("kind") != "combined":
        return _build_kind("disturbance", DISTURBANCES, table, "none")
    parts_allowed = [k for k in DISTURBANCES if k not in ("none", "combined")]
    parts = []
    for key, value in table.items():
        if key == "kind":
            continue
        if key not in parts_allowed:
            raise ScenarioError(
                f"disturbance.{key}: unknown part of a combined disturbance{suggest(key, parts_allowed)}; "
                f"allowed: {', '.join(parts_allowed)} (one sub-table each)"
            )
        try:
            parts.append(
                _build_kind(
                    f"disturbance.{key}", DISTURBANCES, {**_table(f"disturbance.{key}", value), "kind": key}, key
                )
            )
        except ParameterError as exc:  # the part's record names its fields disturbance.<field>
            raise ParameterError(
                exc.name.replace("disturbance.", f"disturbance.{key}.", 1), exc.value, exc.allowed
            ) from None
    return Combined(tuple(parts))


def _kind_name(kinds: dict, record) -> str:
    return next(name for name, cls in kinds.items() if type(record) is cls)


def _fields(record) -> dict:
    return {f.name: getattr(record, f.name) for f in fields(record) if getattr(record, f.name) is not None}


def _disturbance_fields(disturbance) -> dict:
    """A disturbance's fields; a combined one's parts as one sub-table each, named by kind."""
    if isinstance(disturbance, Combined):
        return {_kind_name(DISTURBANCES, part): _disturbance_fields(part) for part in disturbance.parts}
    return _fields(disturbance)


def _plain(value: Any) -> Any:
    """Tuples as lists, recursively, for TOML and JSON."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


# -------------------------------------------------------------- files, --set
def load_scenario(path: str | Path, overrides: list[str] | None = None) -> Scenario:
    """Read a TOML scenario file, apply ``key=value`` overrides, validate.

    A relative ``robot.urdf`` is taken relative to the scenario file.

    Args:
        path: The TOML file.
        overrides: Strings like ``"observer.form=literal"`` or
            ``"disturbance.amplitude=2.0"``; the value is read as TOML
            (a bare word is taken as a string).

    Raises:
        ScenarioError: Missing file, not TOML (or nested too deep to read),
            or a key that does not validate.
    """
    path = Path(path)
    raw = read_toml(path, "scenario file")
    robot = raw.get("robot")
    if isinstance(robot, dict) and isinstance(robot.get("urdf"), str):
        robot["urdf"] = confine_urdf(robot["urdf"], path)
    apply_overrides(raw, overrides or [])  # --set robot.urdf is the user's own: as given
    return Scenario.from_dict(raw, str(path), source=str(path))


def read_toml(path: str | Path, what: str) -> dict:
    """The table of a TOML file that may come from someone else.

    Args:
        path: The file.
        what: What it is, for messages ("scenario file", "sweep file").

    Raises:
        ScenarioError: Missing, not a file, unreadable, not UTF-8, not TOML,
            or nested deeper than the parser can follow.
    """
    path = Path(path)
    if not path.exists():
        raise ScenarioError(f"{what} {path} does not exist")
    if not path.is_file():
        raise ScenarioError(f"{what} {path} is not a file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path} is not a TOML file: {exc}") from None
    except OSError as exc:
        raise ScenarioError(f"{what} {path} cannot be read: {exc.strerror or exc}") from None
    try:
        return _parse_toml(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path} is not a TOML file: {exc}") from None
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


def _parse_toml(text: str) -> dict:
    """``tomllib.loads``, with nesting past the interpreter's recursion limit
    (a hostile ``[[[[...]]]]``) as a :class:`ScenarioError`.

    Raises:
        tomllib.TOMLDecodeError: Not TOML.
        ScenarioError: Nested too deep.
    """
    try:
        return tomllib.loads(text)
    except RecursionError:
        raise ScenarioError(
            "arrays or tables nested too deep for the TOML parser (a scenario or a sweep needs a few levels)"
        ) from None


def confine_urdf(urdf: str, named_in: str | Path) -> str:
    """A ``robot.urdf`` written inside the file ``named_in``: a path
    relative to that file and confined to its roots
    (:func:`mobman_pin.confinement.confine`); the named robots
    (:data:`NAMED_URDFS`) as they are.

    Raises:
        ConfinementError: The path resolves outside the file's roots.
    """
    return urdf if urdf in NAMED_URDFS else str(confine(urdf, named_in, f"the URDF {urdf!r}"))


def stored_scenario(table: Any, named_in: str | Path, urdf: str | None = None) -> Scenario:
    """The scenario stored inside a file (a result's metadata, a sweep
    folder's ``sweep.json``), whose ``robot.urdf`` is a path that file names:
    it is confined like one (:func:`mobman_pin.confinement.confine`), unless
    ``urdf``, the user's own (a command-line option), replaces it.

    Raises:
        ScenarioError: No scenario table.
        ConfinementError: The stored URDF lies outside the file's roots.
    """
    if not isinstance(table, dict):
        raise ScenarioError(f"{named_in} holds no scenario to rebuild the robot from")
    table = copy.deepcopy(table)
    robot = table.get("robot")
    if isinstance(robot, dict):
        if urdf is not None:
            robot["urdf"] = urdf
        elif isinstance(robot.get("urdf"), str):
            robot["urdf"] = confine_urdf(robot["urdf"], named_in)
    try:
        return Scenario.from_dict(table, f"the scenario stored in {named_in}")
    except (ScenarioError, ParameterError) as exc:
        raise ScenarioError(f"the scenario stored in {named_in}: {exc}") from None


def apply_overrides(raw: dict, overrides: list[str]) -> None:
    """Set dotted keys in ``raw`` from ``key=value`` strings (in place); the
    value is read as TOML (a bare word is taken as a string)."""
    for item in overrides:
        if "=" not in item:
            raise ScenarioError(f"--set {item!r}: expected key=value, e.g. observer.form=literal")
        key, value_text = (part.strip() for part in item.split("=", 1))
        try:
            set_key(raw, key, _override_value(value_text))
        except ScenarioError as exc:
            raise ScenarioError(f"--set {item!r:.80}: {exc}") from None


def _override_value(text: str) -> Any:
    """A ``--set`` value read as TOML; a bare word (not TOML) is a string.

    Raises:
        ScenarioError: Nested too deep for the parser.
    """
    try:
        return _parse_toml(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def set_key(raw: dict, key: str, value) -> None:
    """Set the dotted key (``disturbance.impact.amplitude``) in ``raw`` (in
    place), making the tables on the way.

    Raises:
        ScenarioError: An empty part in the key, or a part that is not a table.
    """
    parts = key.split(".")
    if not all(parts):
        raise ScenarioError(f"{key!r} is not a key (write section.key=value)")
    node = raw
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ScenarioError(f"{part!r} is not a table")
    node[parts[-1]] = value


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped in ``mobman_pin/scenarios``."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def shipped_scenario(name: str) -> Path:
    """Path of a shipped scenario by name, e.g. "paper_impact", "physical_combined" or "tiago_circle".

    Raises:
        ScenarioError: No shipped scenario has that name (the message lists them).
    """
    path = SCENARIO_DIR / f"{name}.toml"
    if not path.is_file():
        shipped = shipped_scenarios()
        raise ScenarioError(f"no shipped scenario {name!r}{suggest(name, shipped)}; shipped: {', '.join(shipped)}")
    return path


def paper_scenario(name: str) -> Path:
    """Deprecated alias of :func:`shipped_scenario` (the name of 0.2): it
    returns any shipped scenario, not only the paper's, and warns."""
    import warnings

    warnings.warn(
        "paper_scenario() is deprecated: use shipped_scenario(), which it calls", DeprecationWarning, stacklevel=2
    )
    return shipped_scenario(name)


def scenario_path(name_or_path: str) -> Path:
    """A scenario file given by path, or a shipped one given by name."""
    path = Path(name_or_path)
    return path if path.suffix == ".toml" or path.exists() else shipped_scenario(name_or_path)
