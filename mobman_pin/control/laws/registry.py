"""Which control law ``controller.law`` names, its ``[controller]`` keys and their checks.

The law "pd" (the paper's PD, eq. 18) is
:class:`~mobman_pin.control.laws.base.PDLaw`; each other law has a module of
its own (:mod:`mobman_pin.control.laws.pid`,
:mod:`mobman_pin.control.laws.sliding_mode`, :mod:`mobman_pin.control.laws.tde`,
:mod:`mobman_pin.control.laws.adrc`) that declares it in one
:class:`~mobman_pin.control.laws.base.LawEntry` (its keys with their defaults,
its Python law and that law's compiled twin, how it is built, its tuning
knobs), and :data:`ENTRIES` collects them: everything here, the engine's
twins and the tuning study read the entries. A key of another kind's is
refused by name, and so is a law kind combined with the disturbance
observer (docs/design.md, section 18: each law runs alone).
"""

from __future__ import annotations

import numpy as np

from ...exceptions import ParameterError
from ...model import paper
from . import adrc, pid, sliding_mode, tde
from .base import Knob, LawEntry, OuterLoop, PDLaw

#: Every law that replaces the paper's PD outer loop, by its ``controller.law``.
ENTRIES: dict[str, LawEntry] = {
    entry.kind: entry
    for entry in (pid.ENTRY, sliding_mode.SMC_ENTRY, sliding_mode.SUPER_TWISTING_ENTRY, tde.ENTRY, adrc.ENTRY)
}

#: The laws of ``controller.law`` that replace the paper's PD outer loop.
LAW_KINDS: tuple[str, ...] = tuple(ENTRIES)

#: Every value of ``controller.law``: the paper's PD first (the default).
LAWS = ("pd", *LAW_KINDS)

#: Each law kind's ``[controller]`` keys with their defaults (None: off).
KEYS: dict[str, dict] = {kind: dict(entry.keys) for kind, entry in ENTRIES.items()}

#: Every law key, in a stable order (ControllerSettings has one field for each).
LAW_KEYS: tuple[str, ...] = tuple(dict.fromkeys(key for keys in KEYS.values() for key in keys))

#: The kinds that do not read kp and kd (their gains are their own keys).
OWN_GAIN_KINDS: tuple[str, ...] = tuple(kind for kind, entry in ENTRIES.items() if not entry.reads_pd_gains)

#: Every law's tuning knobs, law by law (:mod:`mobman_pin.studies.law_tuning`).
KNOBS: tuple[Knob, ...] = tuple(knob for entry in ENTRIES.values() for knob in entry.knobs)


def given(gains) -> dict:
    """The law keys ``gains`` sets (not None)."""
    return {key: getattr(gains, key) for key in LAW_KEYS if getattr(gains, key) is not None}


def resolved(gains) -> dict:
    """The keys of the law ``gains.law`` names, as given or their defaults
    (a key whose default is None and that is not given is left out)."""
    keys = KEYS.get(gains.law, {})
    values = {key: given(gains).get(key, default) for key, default in keys.items()}
    return {key: value for key, value in values.items() if value is not None}


def check_keys(gains) -> None:
    """Each law key belongs to ``gains.law``, super-twisting's k1 and k2
    come as a pair, the kinds with gains of their own (sliding modes, ADRC) keep the
    paper's kp and kd (they do not read them), and every value is valid for some number of outputs.

    Raises:
        ParameterError: The first key that breaks a rule, with its value.
    """
    kind = gains.law
    for key, value in given(gains).items():
        if key not in KEYS.get(kind, {}):
            owners = " or ".join(repr(k) for k, keys in KEYS.items() if key in keys)
            raise ParameterError(f"controller.{key}", value, f"is a setting of law = {owners}, not of {kind!r}")
    if kind == "super_twisting" and (gains.k1 is None) != (gains.k2 is None):
        key, other = ("k2", "k1") if gains.k1 is None else ("k1", "k2")
        raise ParameterError(
            f"controller.{key}",
            getattr(gains, key),
            f"is given without controller.{other}: the super-twisting gains go as a pair "
            "(k1 = 1.5 sqrt(L), k2 = 1.1 L)",
        )
    if kind in OWN_GAIN_KINDS:
        for key, default in (("kp", paper.KP), ("kd", paper.KD)):
            if not np.all(np.asarray(getattr(gains, key), dtype=float) == default):  # one number or one per output
                raise ParameterError(
                    f"controller.{key}",
                    getattr(gains, key),
                    f"is not read by law = {kind!r}; its gains are {', '.join(KEYS[kind])}",
                )
    if kind in LAW_KINDS:
        lengths = [
            len(v) for key, v in resolved(gains).items() if key != "m_bar" and isinstance(v, (list, tuple, np.ndarray))
        ]
        p = max(lengths, default=1)
        k = max([len(v) for v in (gains.m_bar,) if isinstance(v, (list, tuple, np.ndarray))], default=p)
        build_law(gains, p, paper.CONTROL_PERIOD, np.full(p, paper.KP), np.full(p, paper.KD), k)


def build_law(gains, p: int, dt: float | None, kp: np.ndarray, kd: np.ndarray, k: int | None = None) -> OuterLoop:
    """The law ``gains.law`` names for p outputs and k joints at control
    period dt [s] (None: only the paper's PD, which has no memory), with the
    checked PD gains kp, kd (p,); k (eta's size) is needed by the laws in
    joint space ("tde", "adrc").

    Raises:
        ParameterError: A key's value does not fit (wrong sign, not finite,
            neither 1 nor p entries), or a law with memory without dt.
    """
    entry = ENTRIES.get(gains.law)
    if entry is None:
        return PDLaw(kp, kd)
    return entry.build(resolved(gains), p, dt, kp, kd, k)
