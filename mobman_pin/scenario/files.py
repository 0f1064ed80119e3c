"""Scenarios from and to TOML: tables, files, ``--set`` overrides, the shipped ones.

The records a scenario is made of are :mod:`mobman_pin.scenario.records`'s
(importable from here too, as the README shows); this module maps them from
and to TOML-shaped tables. :func:`scenario_from_table` maps a table onto the
records: an unknown key is refused with the nearest valid name, a wrong type
or range names the key, the value and what is allowed (as a
:class:`~mobman_pin.exceptions.ScenarioError`). Angles may be written as
numbers (rad) or strings such as ``"pi/2"`` or ``"-pi/4"``. Every default is
the paper's setting, so a file says only what it changes.
:func:`scenario_table` gives the resolved table back; it loads again to an
equal scenario. :func:`load_scenario` reads a file, :func:`stored_scenario`
a scenario stored inside another file, :func:`shipped_scenario` finds one of
the package's own (``mobman_pin/scenarios``).
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import io
import json
import sys
from dataclasses import fields
from pathlib import Path
from typing import Any

from ..common import locations
from ..common.confinement import confine
from ..common.docstrings import attribute_docs
from ..common.files import open_regular, read_regular
from ..common.validation import suggest
from ..control.controller import ControllerSettings, Redundancy
from ..control.laws.registry import LAW_KINDS
from ..control.references import ARM_REFERENCES, REFERENCES
from ..exceptions import FileKindError, MobmanError, ParameterError, ScenarioError
from ..model.uncertainty import ModelUncertainty
from ..results.health import HealthLimits
from ..sim.actuation import Actuators
from ..sim.disturbances import DISTURBANCES, Combined
from ..sim.friction import Friction
from ..sim.sensing import Sensors
from .records import (
    NAMED_URDFS,
    InitialState,
    ObserverSettings,
    PlantSettings,
    RobotSpec,
    Scenario,
    Task,
    Timing,
    kind_name,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = [
    "InitialState",
    "ObserverSettings",
    "PlantSettings",
    "RobotSpec",
    "Scenario",
    "Task",
    "Timing",
    "apply_overrides",
    "confine_urdf",
    "load_scenario",
    "paper_scenario",
    "parse_toml",
    "read_toml",
    "scenario_digest",
    "scenario_from_table",
    "scenario_path",
    "scenario_table",
    "set_key",
    "shipped_scenario",
    "shipped_scenarios",
    "stored_scenario",
    "with_overrides",
    "urdf_digest",
    "with_values",
]

SCENARIO_DIR = locations.SCENARIO_DIR


# ------------------------------------------------------------ table mapping
def scenario_table(scenario: Scenario) -> dict:
    """The resolved scenario as a TOML-shaped table of plain values; it
    loads again (:func:`scenario_from_table`) to an equal scenario."""
    t = scenario.timing
    out: dict[str, Any] = {
        "name": scenario.name,
        "description": scenario.description,
        "duration": t.duration,
        "dt_control": t.dt_control,
        "dt_plant": t.dt_plant,
    }
    if t.metrics_start is not None:
        out["metrics_start"] = t.metrics_start
    if t.record_every != 1:
        out["record_every"] = t.record_every
    robot: dict[str, object] = {
        "urdf": scenario.robot.urdf,
        "wheels": list(scenario.robot.wheels),
        "arm": list(scenario.robot.arm),
        "end_effector": scenario.robot.end_effector,
    }
    if scenario.robot.wheel_radius is not None:
        robot["wheel_radius"] = scenario.robot.wheel_radius
    if scenario.robot.locked:
        robot["locked"] = dict(scenario.robot.locked)
    out["robot"] = robot
    out["initial"] = {
        "base": list(scenario.initial.base),
        "wheels": list(scenario.initial.wheels),
        "arm": list(scenario.initial.arm),
        "eta": scenario.eta0.tolist(),
    }
    if scenario.initial.warm_start:  # left out at 0: a digest is what it was before the key
        out["initial"]["warm_start"] = scenario.initial.warm_start
    out["reference"] = {"kind": kind_name(REFERENCES, scenario.reference), **_plain(_fields(scenario.reference))}
    out["task"] = _plain(_fields(scenario.task))
    out["arm_reference"] = {
        "kind": kind_name(ARM_REFERENCES, scenario.arm_reference),
        **_plain(_fields(scenario.arm_reference)),
    }
    out["redundancy"] = _plain(_fields(scenario.redundancy))
    out["controller"] = _plain({"kp": scenario.controller.kp, "kd": scenario.controller.kd})
    if (scenario.controller.law, scenario.controller.allocation) != ("pd", "decoupling"):
        # left out for the paper's law: a digest is what it was before the QP
        out["controller"].update(_plain(_fields(scenario.controller)))
        if scenario.controller.mpc is not None:
            out["controller"]["mpc"] = _plain(scenario.controller.mpc.as_table())
        if out["controller"]["gains"] == "default":  # left out: a digest is what it was before controller.gains
            del out["controller"]["gains"]
    out["observer"] = {
        "form": scenario.observer.form,
        "gains": scenario.observer.rates(scenario.k, t.dt_control).tolist(),
        "order": scenario.observer.order,
    }
    if scenario.controller.law in LAW_KINDS and scenario.observer == ObserverSettings():
        del out["observer"]  # a law runs alone: the default observer is not run (Scenario.observer_on)
    out["disturbance"] = {
        "kind": kind_name(DISTURBANCES, scenario.disturbance),
        **_plain(_disturbance_fields(scenario.disturbance)),
    }
    out["uncertainty"] = _plain(_fields(scenario.uncertainty))
    for section in ("sensors", "actuators", "friction"):
        out[section] = _plain(_fields(getattr(scenario, section)))
    if scenario.plant.mujoco:  # the default plant is left out: a scenario's digest is what it was before [plant]
        plant = _fields(scenario.plant)
        if scenario.plant.patch is not None:  # its record as its table { friction, x, y }
            plant["patch"] = _fields(scenario.plant.patch)
        out["plant"] = _plain(plant)
    return out


def key_doc(scenario: Scenario, key: str) -> str | None:
    """What a dotted scenario key (``uncertainty.payload``,
    ``disturbance.impact.amplitude``, ``duration``) means in ``scenario``,
    unit included: the text its record's docstring gives it, or None."""
    parts = key.split(".")
    owner: Any = scenario
    if len(parts) == 1 and parts[0] in {f.name for f in fields(scenario.timing)}:
        owner = scenario.timing
    for part in parts[:-1]:
        if isinstance(owner, Combined):
            owner = next((p for p in owner.parts if kind_name(DISTURBANCES, p) == part), None)
        else:
            owner = getattr(owner, part, None)
    return None if owner is None else attribute_docs(type(owner)).get(parts[-1])


def urdf_digest(spec: RobotSpec) -> str:
    """SHA-256 of the content of the URDF file a robot is loaded from ("" when
    it cannot be read: loading it then fails with the package's own error).
    A scenario's digest and a sweep's identity include it: a file edited
    between two runs is another robot."""
    try:
        path = spec.urdf_path or locations.paper_robot_urdf()
        return hashlib.sha256(read_regular(path, "URDF")).hexdigest()  # a FIFO would block
    except (OSError, MobmanError):
        return ""


def scenario_digest(scenario: Scenario, urdf_sha256: str | None = None) -> str:
    """A short hash of the resolved scenario (name and description excluded)
    and of its URDF's content (:func:`urdf_digest`).

    Args:
        urdf_sha256: The URDF's digest as recorded (a sweep's, read back
            without reading the file again); None reads the file now.
    """
    table = {k: v for k, v in scenario_table(scenario).items() if k not in ("name", "description")}
    table["urdf_sha256"] = urdf_digest(scenario.robot) if urdf_sha256 is None else urdf_sha256
    return hashlib.sha256(json.dumps(table, sort_keys=True).encode()).hexdigest()[:16]


def what_runs(scenario: Scenario) -> str:
    """The digest of what a run of ``scenario`` computes (:func:`scenario_digest`
    without the URDF's content): an observer that does not run (beside a law
    that runs alone, or an MPC's plan) counts as off. Two scenarios with one
    digest give one run: a sweep's variants or compare's runs that would are
    refused."""
    if not scenario.observer_on:
        scenario = scenario.replace(observer=ObserverSettings(form="off"))
    # every plant setting, the rolling plant's too (its ground friction sets the health's traction
    # limit and the MPC's cone), which the scenario's table leaves out off MuJoCo
    plant = json.dumps(dataclasses.asdict(scenario.plant), sort_keys=True, default=str)
    return hashlib.sha256((scenario_digest(scenario, urdf_sha256="") + plant).encode()).hexdigest()[:16]


def first_same(scenarios: list[Scenario]) -> tuple[int, int] | None:
    """The first two indices (i < j) of ``scenarios`` whose runs compute the
    same (:func:`what_runs`), or None: what a sweep's variants and compare's
    runs refuse."""
    seen: dict[str, int] = {}
    for index, scenario in enumerate(scenarios):
        other = seen.setdefault(what_runs(scenario), index)
        if other != index:
            return other, index
    return None


def same_runs_tail(overrides: list[str] | None) -> str:
    """The end of the refusal of two runs that compute the same (:func:`first_same`)."""
    given = f" with --set {' '.join(overrides)}" if overrides else ""
    return f"{given}: their rows would be one controller under two names"


def scenario_from_table(raw: Any, where: str = "scenario", source: str = "") -> Scenario:
    """Build and validate a scenario from a TOML-shaped table.

    Args:
        raw: The table (as ``tomllib`` reads it).
        where: Names the table in messages (the file's path).
        source: Recorded as :attr:`source`.

    Raises:
        ScenarioError: The first problem found, naming the key and the value.
    """
    try:
        return _from_table(raw, where, source)
    except ParameterError as exc:
        raise ScenarioError(str(exc)) from None


def _from_table(raw: Any, where: str, source: str) -> Scenario:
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
    return Scenario(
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
    "controller": ControllerSettings,
    "observer": ObserverSettings,
    "uncertainty": ModelUncertainty,
    "sensors": Sensors,
    "actuators": Actuators,
    "friction": Friction,
    "plant": PlantSettings,
    "health": HealthLimits,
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


def _fields(record) -> dict:
    return {f.name: getattr(record, f.name) for f in fields(record) if getattr(record, f.name) is not None}


def _disturbance_fields(disturbance) -> dict:
    """A disturbance's fields; a combined one's parts as one sub-table each, named by kind."""
    if isinstance(disturbance, Combined):
        return {kind_name(DISTURBANCES, part): _disturbance_fields(part) for part in disturbance.parts}
    return _fields(disturbance)


def _plain(value: Any) -> Any:
    """Tuples as lists, recursively, for TOML and JSON."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def with_overrides(scenario: Scenario, overrides: list[str]) -> Scenario:
    """A copy of ``scenario`` with ``key=value`` overrides applied (see
    :func:`apply_overrides`), validated again."""
    raw = scenario_table(scenario)
    apply_overrides(raw, overrides)
    law_alone(raw, [override_key(item) for item in overrides])
    return scenario_from_table(raw, scenario.source or "scenario", source=scenario.source)


def with_values(scenario: Scenario, values: dict) -> Scenario:
    """A copy of ``scenario`` with dotted keys set to values,
    ``{"uncertainty.payload": 0.7}``, validated again."""
    raw = scenario_table(scenario)
    for key, value in values.items():
        set_key(raw, key, value)
    law_alone(raw, list(values))
    return scenario_from_table(raw, scenario.source or "scenario", source=scenario.source)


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
    law_alone(raw, [override_key(item) for item in overrides or []])
    return scenario_from_table(raw, str(path), source=str(path))


def read_toml(path: str | Path, what: str) -> dict:
    """The table of a TOML file that may come from someone else.

    Args:
        path: The file.
        what: What it is, for messages ("scenario file", "sweep file").

    Raises:
        ScenarioError: Missing, not a regular file ("is a FIFO, not a
            regular file"), unreadable, not UTF-8, not TOML, or nested
            deeper than the parser can follow.
    """
    path = Path(path)
    try:
        with open_regular(path, what) as raw, io.TextIOWrapper(raw, encoding="utf-8") as handle:
            text = handle.read()  # a FIFO or a device is refused before it is opened, never read
    except FileKindError as exc:
        raise ScenarioError(str(exc)) from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path} is not a TOML file: {exc}") from None
    except OSError as exc:
        raise ScenarioError(f"{what} {path} cannot be read: {exc.strerror or exc}") from None
    try:
        return parse_toml(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path} is not a TOML file: {exc}") from None
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


def parse_toml(text: str) -> dict:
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
    (:func:`mobman_pin.common.confinement.confine`); the named robots
    (:data:`NAMED_URDFS`) as they are.

    Raises:
        ConfinementError: The path resolves outside the file's roots.
    """
    return urdf if urdf in NAMED_URDFS else str(confine(urdf, named_in, f"the URDF {urdf!r}"))


def stored_scenario(table: Any, named_in: str | Path, urdf: str | None = None) -> Scenario:
    """The scenario stored inside a file (a result's metadata, a sweep
    folder's ``sweep.json``), whose ``robot.urdf`` is a path that file names:
    it is confined like one (:func:`mobman_pin.common.confinement.confine`), unless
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
        return scenario_from_table(table, f"the scenario stored in {named_in}")
    except (ScenarioError, ParameterError) as exc:
        raise ScenarioError(f"the scenario stored in {named_in}: {exc}") from None


def apply_overrides(raw: dict, overrides: list[str]) -> None:
    """Set dotted keys in ``raw`` from ``key=value`` strings (in place); the
    value is read as TOML (a bare word is taken as a string)."""
    for item in overrides:
        if "=" not in item:
            raise ScenarioError(f"--set {item!r}: expected key=value, e.g. observer.form=literal")
        key, value_text = (part.strip() for part in item.split("=", 1))
        first = key.split(".", 1)[0]
        if first and first not in TOP_LEVEL_KEYS:  # named as the --set it is, not as the scenario file's
            raise ScenarioError(
                f"--set {item!r:.80}: unknown key {first!r}{suggest(first, TOP_LEVEL_KEYS)}; "
                f"allowed: {', '.join(TOP_LEVEL_KEYS)}"
            )
        try:
            set_key(raw, key, override_value(value_text))
        except ScenarioError as exc:
            raise ScenarioError(f"--set {item!r:.80}: {exc}") from None


def law_alone(raw: dict, keys: list[str]) -> None:
    """Drop the resolved [observer] table of ``raw`` (in place) when the
    keys just set make ``controller.law`` one of LAW_KINDS (or the
    deprecated ``controller.kind`` one of them) and set no
    ``observer`` key: a law runs alone, so switching a PD-DOB scenario to
    one turns its observer off instead of refusing it. An ``observer`` key
    just set beside such a law (other than turning it off) would be
    ignored: refused.

    Raises:
        ScenarioError: An observer key set beside a law that runs alone.
    """
    controller = raw.get("controller", {})
    law = (controller.get("law") or controller.get("kind")) if isinstance(controller, dict) else None
    observer_keys = [key for key in keys if key.split(".", 1)[0] == "observer"]
    if law in LAW_KINDS and observer_keys:
        observer = raw.get("observer")
        form = observer.get("form", ObserverSettings.form) if isinstance(observer, dict) else ObserverSettings.form
        if form != "off":  # the observer just set would be ignored: a law runs alone
            raise ScenarioError(
                f"{observer_keys[0]}: controller.law = {law!r} runs without the disturbance observer, so the "
                "observer set here would be ignored; drop it, or set observer.form=off"
            )
    law_just_set = any(key in ("controller.law", "controller.kind") for key in keys)
    if law in LAW_KINDS and law_just_set and not observer_keys:
        observer = raw.get("observer")
        if isinstance(observer, dict) and observer.get("form") != "off":
            del raw["observer"]


def override_key(item: str) -> str:
    """The dotted key of a ``key=value`` override (``"observer.form"`` of ``"observer.form=off"``)."""
    return item.split("=", 1)[0].strip()


def override_value(text: str) -> Any:
    """A ``--set`` value read as TOML; a bare word (not TOML) is a string.

    Raises:
        ScenarioError: Nested too deep for the parser.
    """
    try:
        return parse_toml(f"v = {text}")["v"]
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
