"""Scenarios: one experiment, as a TOML file or a dictionary, validated whole.

A scenario names the robot, the initial state, the reference, the controller
gains, the observer, the disturbance, the model uncertainty and the timing.
Every key has a default (the paper's setting), so a file only says what it
changes. Validation happens before anything runs: an unknown key is refused
with the nearest valid name, a wrong type or range names the key, the value
and what is allowed. Angles may be written as numbers (rad) or as strings
such as "pi/2" or "-pi/4".

The paper's two experiments ship as ``paper_vibratory.toml`` and
``paper_impact.toml`` (see :func:`paper_scenario`).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
from difflib import get_close_matches
from pathlib import Path
from typing import Any

from .disturbances import DISTURBANCES
from .exceptions import MobmanError, ScenarioError
from .references import REFERENCES

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
OBSERVER_CHOICES = ("off", "momentum", "literal")

# The defaults: the paper's setting (section 5, DESIGN.md sections 4-6).
DEFAULTS: dict[str, Any] = {
    "name": "scenario",
    "description": "",
    "duration": 30.0,
    "dt_control": 1e-3,
    "dt_plant": 1e-3,
    "metrics_start": 10.0,
    "robot": {
        "urdf": "",
        "wheels": ["right_wheel_joint", "left_wheel_joint"],
        "arm": ["arm_joint_1", "arm_joint_2"],
        "end_effector": "end_effector",
        "wheel_radius": 0.0,
    },
    "initial": {
        "base": [6.0, 4.0, "pi/2"],
        "wheels": [0.0, 0.0],
        "arm": ["-pi/4", "pi/4"],
        "eta": [],
    },
    "reference": {"kind": "circle"},
    "controller": {"kp": 100.0, "kd": 70.0},
    "observer": {"form": "momentum", "gains": [20.0, 20.0, 100.0, 100.0]},
    "disturbance": {"kind": "none"},
    "uncertainty": {"base_mass_scale": 1.2, "arm_mass_scale": 1.3, "payload": 0.5},
}

_ANGLE = re.compile(r"^\s*([+-]?)\s*(\d*\.?\d*)\s*\*?\s*pi\s*(?:/\s*(\d+\.?\d*))?\s*$")


def parse_number(key: str, value: Any) -> float:
    """A finite float from a number or an angle string like "-pi/4"."""
    if isinstance(value, bool):
        raise ScenarioError(f"{key} = {value!r}: expected a number")
    if isinstance(value, (int, float)):
        number = float(value)
    elif isinstance(value, str) and (match := _ANGLE.match(value)):
        sign, factor, divisor = match.groups()
        number = (-1 if sign == "-" else 1) * float(factor or 1) * math.pi / float(divisor or 1)
    else:
        raise ScenarioError(f"{key} = {value!r}: expected a number (angles may be written 'pi/2')")
    if not math.isfinite(number):
        raise ScenarioError(f"{key} = {value!r}: must be finite")
    return number


def _numbers(key: str, value: Any, length: int | None = None) -> list[float]:
    if not isinstance(value, list):
        raise ScenarioError(f"{key} = {value!r}: expected a list of numbers")
    if length is not None and len(value) != length:
        raise ScenarioError(f"{key} = {value!r}: expected {length} numbers, got {len(value)}")
    return [parse_number(f"{key}[{i}]", v) for i, v in enumerate(value)]


def _strings(key: str, value: Any) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ScenarioError(f"{key} = {value!r}: expected a list of names")
    return list(value)


def _kind_parameters(section: str, kinds: dict, raw: dict) -> dict:
    """Check a {kind = ..., params...} section against the kind's dataclass."""
    kind = raw.get("kind", DEFAULTS[section]["kind"])
    if kind not in kinds:
        raise ScenarioError(
            f"{section}.kind = {kind!r}: unknown kind{_suggest(kind, kinds)}; allowed: {', '.join(kinds)}"
        )
    names = [f.name for f in dataclasses.fields(kinds[kind])]
    out = {"kind": kind}
    for key, value in raw.items():
        if key == "kind":
            continue
        if key not in names:
            raise ScenarioError(
                f"{section}.{key}: unknown key for kind {kind!r}{_suggest(key, names)}; "
                f"allowed: {', '.join(['kind', *names]) }"
            )
        if isinstance(value, list):
            value = _numbers(f"{section}.{key}", value)
        elif not isinstance(value, str) or _ANGLE.match(value):
            value = parse_number(f"{section}.{key}", value)
        out[key] = value
    try:  # the dataclass checks ranges and says which key is wrong
        build_kind(kinds, out)
    except MobmanError as exc:
        raise ScenarioError(str(exc)) from None
    return out


def build_kind(kinds: dict, spec: dict):
    """Instantiate a reference or disturbance from its checked section."""
    params = {k: (tuple(v) if isinstance(v, list) else v) for k, v in spec.items() if k != "kind"}
    return kinds[spec["kind"]](**params)


def _suggest(word: str, choices) -> str:
    close = get_close_matches(str(word), list(choices), n=1, cutoff=0.5) if choices else []
    return f" (did you mean {close[0]!r}?)" if close else ""


def _positive(key: str, value: Any) -> float:
    number = parse_number(key, value)
    if number <= 0:
        raise ScenarioError(f"{key} = {value!r}: must be > 0")
    return number


def validate(raw: dict, source: str = "scenario") -> dict:
    """Merge ``raw`` over the defaults and check every key; returns the
    resolved scenario dictionary.

    Raises:
        ScenarioError: The first problem found, naming the key and the value.
    """
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: a scenario is a table of keys, got {type(raw).__name__}")
    for key in raw:
        if key not in DEFAULTS:
            raise ScenarioError(f"{source}: unknown key {key!r}{_suggest(key, DEFAULTS)}")
    out = copy.deepcopy(DEFAULTS)
    for key in ("name", "description"):
        if key in raw:
            if not isinstance(raw[key], str):
                raise ScenarioError(f"{key} = {raw[key]!r}: expected a string")
            out[key] = raw[key]
    for key in ("duration", "dt_control", "dt_plant"):
        out[key] = _positive(key, raw.get(key, out[key]))
    out["metrics_start"] = parse_number("metrics_start", raw.get("metrics_start", out["metrics_start"]))
    if not 0 <= out["metrics_start"] < out["duration"]:
        raise ScenarioError(
            f"metrics_start = {out['metrics_start']}: must be in [0, duration = {out['duration']})"
        )
    ratio = out["dt_control"] / out["dt_plant"]
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise ScenarioError(
            f"dt_control = {out['dt_control']}: must be a whole multiple of dt_plant = {out['dt_plant']}"
        )

    sections = {}
    for name in ("robot", "initial", "controller", "observer", "uncertainty", "reference", "disturbance"):
        value = raw.get(name, {})
        if not isinstance(value, dict):
            raise ScenarioError(f"[{name}] must be a table, got {value!r}")
        if name not in ("reference", "disturbance"):
            for key in value:
                if key not in DEFAULTS[name]:
                    allowed = ", ".join(DEFAULTS[name])
                    raise ScenarioError(f"{name}.{key}: unknown key{_suggest(key, DEFAULTS[name])}; allowed: {allowed}")
        sections[name] = value

    robot = {**out["robot"], **sections["robot"]}
    for key in ("urdf", "end_effector"):
        if not isinstance(robot[key], str):
            raise ScenarioError(f"robot.{key} = {robot[key]!r}: expected a string")
    robot["wheels"] = _strings("robot.wheels", robot["wheels"])
    if len(robot["wheels"]) != 2:
        raise ScenarioError(f"robot.wheels = {robot['wheels']!r}: expected two joint names (right, left)")
    robot["arm"] = _strings("robot.arm", robot["arm"])
    robot["wheel_radius"] = parse_number("robot.wheel_radius", robot["wheel_radius"])
    if robot["wheel_radius"] < 0:
        raise ScenarioError(f"robot.wheel_radius = {robot['wheel_radius']}: must be > 0 (0 reads it from the URDF)")
    out["robot"] = robot

    initial = {**out["initial"], **sections["initial"]}
    initial["base"] = _numbers("initial.base", initial["base"], 3)
    initial["wheels"] = _numbers("initial.wheels", initial["wheels"], 2)
    initial["arm"] = _numbers("initial.arm", initial["arm"], len(robot["arm"]))
    k = 2 + len(robot["arm"])
    initial["eta"] = _numbers("initial.eta", initial["eta"]) if initial["eta"] else [0.0] * k
    if len(initial["eta"]) != k:
        raise ScenarioError(f"initial.eta = {initial['eta']!r}: expected {k} numbers, or [] for rest")
    out["initial"] = initial

    controller = {**out["controller"], **sections["controller"]}
    for key in ("kp", "kd"):
        value = controller[key]
        values = _numbers(f"controller.{key}", value) if isinstance(value, list) else [parse_number(f"controller.{key}", value)]
        if any(v <= 0 for v in values):
            raise ScenarioError(f"controller.{key} = {value!r}: must be > 0")
        if len(values) not in (1, k):
            raise ScenarioError(f"controller.{key} = {value!r}: expected one number or {k}")
        controller[key] = values if isinstance(value, list) else values[0]
    out["controller"] = controller

    observer = {**out["observer"], **sections["observer"]}
    if observer["form"] not in OBSERVER_CHOICES:
        raise ScenarioError(
            f"observer.form = {observer['form']!r}: allowed: {', '.join(OBSERVER_CHOICES)}"
            f"{_suggest(observer['form'], OBSERVER_CHOICES)}"
        )
    gains = _numbers("observer.gains", observer["gains"])
    if len(gains) != k:
        raise ScenarioError(f"observer.gains = {gains!r}: expected {k} numbers, one per joint")
    if any(g <= 0 for g in gains):
        raise ScenarioError(f"observer.gains = {gains!r}: every l_i must be > 0 [1/s]")
    if any(g * out["dt_control"] > 1 for g in gains):
        raise ScenarioError(
            f"observer.gains = {gains!r}: every l_i * dt_control must be <= 1 "
            f"(l_i <= {1 / out['dt_control']:g} 1/s at dt_control = {out['dt_control']} s)"
        )
    observer["gains"] = gains
    out["observer"] = observer

    uncertainty = {**out["uncertainty"], **sections["uncertainty"]}
    for key in uncertainty:
        uncertainty[key] = parse_number(f"uncertainty.{key}", uncertainty[key])
        if uncertainty[key] < 0 or (key != "payload" and uncertainty[key] == 0):
            raise ScenarioError(f"uncertainty.{key} = {uncertainty[key]}: must be > 0" + (" kg" if key == "payload" else ""))
    out["uncertainty"] = uncertainty

    out["reference"] = _kind_parameters("reference", REFERENCES, sections["reference"])
    out["disturbance"] = _kind_parameters("disturbance", DISTURBANCES, sections["disturbance"])
    return out


def load_scenario(path: str | Path, overrides: list[str] | None = None) -> dict:
    """Read a TOML scenario file, apply ``key=value`` overrides, validate.

    A relative ``robot.urdf`` is taken relative to the scenario file.

    Args:
        path: The TOML file.
        overrides: Strings like ``"observer.form=literal"`` or
            ``"disturbance.amplitude=2.0"``; the value is read as TOML
            (a bare word is taken as a string).

    Raises:
        ScenarioError: Missing file, not TOML, or a key that does not validate.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"scenario file {path} does not exist")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path} is not a TOML file: {exc}") from None
    apply_overrides(raw, overrides or [])
    resolved = validate(raw, str(path))
    resolved["source"] = str(path)
    urdf = resolved["robot"]["urdf"]
    if urdf and not Path(urdf).is_absolute():  # relative to the scenario file, not the shell
        resolved["robot"]["urdf"] = str((path.parent / urdf).resolve())
    return resolved


def apply_overrides(raw: dict, overrides: list[str]) -> None:
    """Set dotted keys in ``raw`` from ``key=value`` strings (in place)."""
    for item in overrides:
        if "=" not in item:
            raise ScenarioError(f"--set {item!r}: expected key=value, e.g. observer.form=literal")
        key, text = (part.strip() for part in item.split("=", 1))
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        node = raw
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ScenarioError(f"--set {item!r}: {part!r} is not a table")
        node[parts[-1]] = value


def paper_scenario(name: str) -> Path:
    """Path of a shipped scenario: "paper_vibratory" or "paper_impact"."""
    path = SCENARIO_DIR / f"{name}.toml"
    if not path.is_file():
        shipped = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
        raise ScenarioError(f"no shipped scenario {name!r}{_suggest(name, shipped)}; shipped: {', '.join(shipped)}")
    return path
