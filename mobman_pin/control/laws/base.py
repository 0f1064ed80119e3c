"""The control law's hook in the decoupling controller, and the paper's PD law (eq. 18).

The decoupling controller (:mod:`mobman_pin.control.controller`) turns any desired
output acceleration zeta (p,) into torques on its nominal model:

    u   = Phi^-1 (zeta - Phidot eta)     (eqs. 16-17; Phi# and a posture when redundant)
    tau = M~ u + C~ - d_hat

A *control law* is the component that computes zeta, once per sample, from
the time t [s], the outputs y (p,) [m] and ydot = Phi eta [m/s], their
references yd, yd' and yd'' (p,) and the torque held over the last period
[N m] (the applied one when the simulator reports it). It is composed into
the controller (``DecouplingController(law=...)``), never subclassed from
it, and keeps its own state: :meth:`OuterLoop.reset`, :meth:`OuterLoop.state`
and :meth:`OuterLoop.set_state` (a flat float array, the form the compiled
core writes back, as the observer's). Two more hooks are there for laws that
change more than zeta (docs/design.md, section 18):

- :meth:`OuterLoop.torque_model` (M, bias) the torque is formed with,
  tau = M u + bias: (M~, C~) by default; time-delay estimation returns
  (M_bar, tau(k-1) - M_bar etadot(k-1));
- :meth:`OuterLoop.record` the sample's Phi, Phidot eta, M~ and C~ once the
  torque is known: an extended state observer forms from them, at the next
  sample, the output acceleration the applied torque gave on the nominal
  model, v = Phi M~^-1 (tau_applied - C~) + Phidot eta.

The paper's law is :class:`PDLaw`: zeta = yd'' - Kd (ydot - yd') - Kp (y - yd)
(eq. 18), which the compiled controller computes itself (``core_settings``
None). Each other law lives in a module of its own (:mod:`mobman_pin.control.laws.pid`,
:mod:`mobman_pin.control.laws.sliding_mode`, :mod:`mobman_pin.control.laws.tde`, :mod:`mobman_pin.control.laws.adrc`)
and :mod:`mobman_pin.control.laws.registry` builds the one
``controller.law`` names.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from ...common.validation import check_positive, number, numbers
from ...exceptions import ParameterError


@dataclass(frozen=True)
class Knob:
    """A law's tuning knob: the one setting the tuning study
    (:mod:`mobman_pin.studies.law_tuning`) sweeps at one noise budget.

    Attributes:
        label: The law's name in the study, the comparison and the sweep.
        kind: Its ``controller.law``.
        name: What the knob is, with its unit.
        grid: Its values, from the least to the most aggressive.
        keys: The ``controller.*`` values of one knob value.
    """

    label: str
    kind: str
    name: str
    grid: tuple[float, ...]
    keys: Callable[[float], dict]


@dataclass(frozen=True)
class LawEntry:
    """One value of ``controller.law``, declared by its own module and
    collected by :mod:`mobman_pin.control.laws.registry`.

    Attributes:
        kind: Its ``controller.law``.
        keys: Its ``[controller]`` keys with their defaults (None: off).
        law: The Python law's class (its compiled twin is the ``_core`` class
            named by ``law.twin``, cpp/laws.hpp).
        build: ``build(values, p, dt, kp, kd, k)``: the law for p outputs and
            k joints at control period dt [s], from ``values`` (each key as
            given or its default; one left out has no default) and the
            checked PD gains kp, kd (p,).
        knobs: Its tuning knobs (the study's rows).
        reads_pd_gains: Whether it reads kp and kd (otherwise they must
            stay the paper's, and its gains are its own keys).
    """

    kind: str
    keys: Mapping[str, object]
    law: type[OuterLoop]
    build: Callable[..., OuterLoop]
    knobs: tuple[Knob, ...]
    reads_pd_gains: bool = True


def control_period(dt) -> float:
    """The control period T [s] a law with memory integrates at, or
    ParameterError ``dt_control``."""
    if dt is None:
        raise ParameterError("dt_control", None, "a control law with memory needs the control period [s]")
    return check_positive("dt_control", dt, "must be a positive number of seconds")


def law_gains(name: str, value, p: int, positive: bool = True) -> np.ndarray:
    """A law's gain as a (p,) array from one number or a list of one per
    output, each finite and > 0 (``positive``) or >= 0, or ParameterError
    ``name`` (one line naming the value)."""
    if isinstance(value, (list, tuple, np.ndarray)):
        values = numbers(name, value, positive=positive, nonnegative=not positive)
        if len(values) not in (1, p):
            raise ParameterError(name, list(values), f"expected one number or {p}, one per output")
        return np.broadcast_to(np.array(values, dtype=float), (p,)).copy()
    return np.full(p, number(name, value, positive=positive, nonnegative=not positive))


def joints(k) -> int:
    """The number of joints k (eta's size) a law that works in joint space
    is built for, or ParameterError ``k``."""
    if k is None or isinstance(k, bool) or int(k) != k or k < 1:
        raise ParameterError("k", k, "a law in joint space needs the number of joints (eta's size)")
    return int(k)


def checked_state(law, state, size: int) -> np.ndarray:
    """A law's memory as a (size,) float array, or ParameterError."""
    array = np.array(state, dtype=float).reshape(-1)
    if array.size != size:
        raise ParameterError("law state", array.tolist(), f"the law {type(law).__name__} keeps {size} numbers")
    return array


class OuterLoop:
    """A control law: zeta (p,) [m/s^2] from the outputs' errors, with its state.

    A law of one's own subclasses this (or provides the same methods); the
    compiled core runs only the shipped laws, by exact type
    (:data:`mobman_pin.sim.engine.TWINS`), and a run with another law falls
    back to the Python loop and says why.

    Attributes:
        kind: The ``controller.law`` it stands for ("" for a law of one's own).
        twin: The name of its compiled twin's class in ``_core`` ("": none).
        p: Number of outputs.
    """

    kind = ""

    #: Its compiled twin's class in ``_core`` ("": none; the engine runs a
    #: law in C++ only by the exact type the registry names).
    twin = ""

    def __init__(self, p: int):
        self.p = int(p)

    def reset(self) -> None:
        """Forget the past (a stateless law has none)."""

    def zeta(self, t, y, ydot, yd, yd_dot, yd_ddot, tau_previous) -> np.ndarray:  # pragma: no cover - abstract
        """The desired output acceleration zeta (p,) [m/s^2] at time t [s].

        Args:
            y, ydot: The outputs (p,) [m] and Phi eta (p,) [m/s] at this sample.
            yd, yd_dot, yd_ddot: Their references (p,).
            tau_previous: The torque (k,) [N m] held over the last period.
        """
        raise NotImplementedError

    def torque_model(self, M: np.ndarray, C: np.ndarray, eta: np.ndarray, tau_previous: np.ndarray):
        """(M (k, k), bias (k,)) the torque is formed with, tau = M u + bias:
        the nominal (M~, C~) unless the law estimates its own."""
        return M, C

    def record(self, outputs, M: np.ndarray, C: np.ndarray) -> None:
        """The sample's :class:`~mobman_pin.control.outputs.OutputState` and its M~,
        C~, once the torque is formed (nothing to keep by default)."""

    def state(self) -> np.ndarray:
        """The law's memory as one flat float array (empty without memory)."""
        return np.zeros(0)

    def set_state(self, state) -> None:
        """Take the memory :meth:`state` returned (or the compiled core's)."""
        if np.size(state):
            raise ParameterError("law state", np.asarray(state).tolist(), f"the law {type(self).__name__} has none")

    def core_settings(self) -> tuple[str, dict] | None:
        """This law for the compiled core: the name of its twin, a class of
        ``_core`` (:attr:`twin`, cpp/laws.hpp), and every field of it; or
        None for the paper's PD, which the compiled controller computes itself."""
        raise NotImplementedError(f"the law {type(self).__name__} has no compiled twin")


class PDLaw(OuterLoop):
    """The paper's outer loop (eq. 18): zeta = yd'' - Kd (ydot - yd') - Kp (y - yd).

    Args:
        kp: Kp (p,) [1/s^2].
        kd: Kd (p,) [1/s].
    """

    kind = "decoupling"

    def __init__(self, kp: np.ndarray, kd: np.ndarray):
        super().__init__(len(kp))
        self.kp, self.kd = kp, kd

    def zeta(self, t, y, ydot, yd, yd_dot, yd_ddot, tau_previous) -> np.ndarray:
        return yd_ddot - self.kd * (ydot - yd_dot) - self.kp * (y - yd)  # eq. 18

    def core_settings(self) -> tuple[str, dict] | None:
        return None
