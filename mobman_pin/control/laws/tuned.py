"""The control laws' tuned gains: ``mobman_pin/tuned_laws.toml``, read here.

The tuning study (:mod:`mobman_pin.studies.law_tuning`) writes one table of
``[controller]`` keys per law (docs/design.md, section 18): each law's knob at
the largest value whose torque noise on the physical robot stays within the
observer's budget. A scenario reaches them by name, ``controller.gains =
"tuned"`` (:class:`~mobman_pin.control.controller.ControllerSettings`): the keys of the
law's table fill those the scenario does not set (a key set explicitly wins).
This module sits below both the scenario records and the studies, which
read the file through it.

The tables are named by label (:data:`LABELS`): each law kind by its own
name, and ``gpi``, the GPI observer, which is kind "adrc" with ``order = 2``.
"""

from __future__ import annotations

import functools
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from ...common.locations import TUNED_LAWS_FILE
from ...exceptions import MobmanError, ScenarioError
from ...model import paper
from .registry import KEYS, KNOBS, LAW_KEYS, LAW_KINDS, check_keys

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

#: The values of ``controller.gains``: the laws' own defaults, or the tuned table.
GAINS_CHOICES: tuple[str, ...] = ("default", "tuned")

#: Each table's ``controller.law``, by its label in :data:`TUNED_LAWS_FILE`
#: (one per tuning knob of the registry's laws: each kind's own, and "gpi", ADRC of order 2).
LABELS: dict[str, str] = {knob.label: knob.kind for knob in KNOBS}

#: The ADRC observer order whose tuned table is ``[gpi]``'s, not ``[adrc]``'s.
GPI_ORDER: int = 2


def label(kind: str, order: int | None = None) -> str:
    """The table that holds the tuned gains of ``kind`` (with ADRC's
    observer ``order``): ``gpi`` for ADRC of order :data:`GPI_ORDER`, else the kind."""
    return "gpi" if kind == "adrc" and order == GPI_ORDER else kind


def tuned_values(path: Path = TUNED_LAWS_FILE) -> dict[str, dict]:
    """The tuned gains: {label: {key: value}} (:data:`LABELS` gives each
    label's ``controller.law``); arrays as tuples.

    Raises:
        ScenarioError: The file is missing, not TOML, empty, or a table is
            not a law's, a key not its kind's or a value not valid for it
            (each named with the file).
    """
    return {name: dict(keys) for name, keys in _tables(Path(path)).items()}


def _tables(path: Path) -> dict[str, dict]:
    """The file's tables, read and checked once per version of the file."""
    try:
        stat = path.stat()
    except OSError:
        return _read(path, None)  # says why
    return _read(path, (stat.st_mtime_ns, stat.st_size))


@functools.cache
def _read(path: Path, version: tuple[int, int] | None) -> dict[str, dict]:
    """The file's tables, checked as a law's keys are (``version`` keys the cache)."""
    try:
        table = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(f"tuned gains file {path} does not exist") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError) as exc:
        raise ScenarioError(f"tuned gains file {path} cannot be read as TOML: {exc}") from None
    if not table:
        raise ScenarioError(f"{path} holds no law's gains")
    out: dict[str, dict] = {}
    for name, keys in table.items():
        if name not in LABELS:
            raise ScenarioError(f"{path}: [{name}] is not a control law of the study ({', '.join(LABELS)})")
        if not isinstance(keys, dict):
            raise ScenarioError(f"{path}: {name!r} is not a table of controller keys")
        kind = LABELS[name]
        unknown = [key for key in keys if key not in KEYS[kind]]
        if unknown:
            raise ScenarioError(
                f"{path}: [{name}] {unknown[0]} is not a key of kind {kind!r} ({', '.join(KEYS[kind])})"
            )
        values: dict[str, Any] = {key: tuple(v) if isinstance(v, list) else v for key, v in keys.items()}
        gains = SimpleNamespace(law=kind, kp=paper.KP, kd=paper.KD, **{key: values.get(key) for key in LAW_KEYS})
        try:
            check_keys(gains)  # what ControllerSettings checks of a law's keys
        except (MobmanError, TypeError, ValueError) as exc:
            raise ScenarioError(f"{path}: [{name}] {exc}") from None
        out[name] = values
    return out


def tuned_keys(kind: str, order: int | None = None, path: Path = TUNED_LAWS_FILE) -> dict:
    """The tuned ``[controller]`` keys of ``kind`` (ADRC's ``order``
    chooses ``[gpi]``, :func:`label`).

    Raises:
        ScenarioError: The file cannot be read (:func:`tuned_values`).
        KeyError: The file has no table for it.
    """
    return dict(_tables(Path(path))[label(kind, order)])


def gains_note(kind: str, gains: str, given: dict, path: Path = TUNED_LAWS_FILE) -> str:
    """Which gains a law ran with, for a run's one-line summary: "tuned
    (tuned_laws.toml)" or "defaults", then the keys set otherwise
    ("omega_o = 300 as set"); "" for a kind that is not a law.

    Args:
        kind: ``controller.law``.
        gains: ``controller.gains``.
        given: The law keys the run had (the tuned ones included).
    """
    if kind not in LAW_KINDS:
        return ""
    table = tuned_keys(kind, given.get("order"), path) if gains == "tuned" else {}
    own = [
        f"{key} = {_value(value)} as set"
        for key, value in given.items()
        if key not in table or _listed(table[key]) != _listed(value)
    ]
    head = f"tuned ({Path(path).name})" if gains == "tuned" else "defaults"
    return ", ".join([head, *own])


def _listed(value: object) -> object:
    """A tuple as a list (a result's JSON holds lists)."""
    return list(value) if isinstance(value, tuple) else value


def _value(value: object) -> str:
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(f"{v:g}" for v in value) + "]"
    return f"{value:g}" if isinstance(value, (int, float)) else str(value)
