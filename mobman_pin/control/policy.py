"""What a controller is to the simulator: a policy returning a ControlStep.

Kept apart from both so that controllers do not import the simulator and the
simulator does not import any controller.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass
class ControlStep:
    """What a controller returns for one sample.

    Attributes:
        tau: Torques (k,) to hold until the next sample, in [N m].
        y: Outputs (p,) at this sample, if the controller has outputs.
        y_des: Desired outputs (p,).
        ee_des: Desired end effector in the world, (x, y) or (x, y, z) in [m].
        d_hat: Disturbance estimate (k,) in [N m], if any.
        qp_active: A torque-limited QP's active bounds (k,): -1 lower,
            +1 upper, 0 free (:mod:`mobman_pin.control.torque_qp`), if any.
        qp_deficit: Its task-acceleration deficit of y1 and y2 (2,), if any.
    """

    tau: np.ndarray
    y: np.ndarray | None = None
    y_des: np.ndarray | None = None
    ee_des: np.ndarray | None = None
    d_hat: np.ndarray | None = None
    qp_active: np.ndarray | None = None
    qp_deficit: np.ndarray | None = None


class Policy(Protocol):
    """Anything called as ``policy(t, q, eta)`` at every control sample,
    returning torques (k,) in [N m] or a :class:`ControlStep`. (q, eta) is
    what the policy may know: the plant's state, or its measurement when
    sensors are modelled. A policy may also define ``observe_applied(tau)``:
    the simulator then reports the torque that reaches the plant over the
    coming period (after the actuators' lag and saturation), and ``reset()``:
    the simulator calls it before a run's first sample, so a policy run twice
    gives the same run twice."""

    def __call__(self, t: float, q: np.ndarray, eta: np.ndarray) -> ControlStep | np.ndarray: ...
