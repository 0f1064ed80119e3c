"""Tracking metrics of a run: what the paper's section 5 reports."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .results import SimulationResult


@dataclass(frozen=True)
class TrackingMetrics:
    """End-effector tracking error after the initial transient.

    Attributes:
        window_start: Metrics use the samples with t >= window_start [s].
        max_abs_ex, max_abs_ey: max |e_x|, max |e_y| in the window [m].
        rms_ex, rms_ey: RMS of e_x and e_y in the window [m].
        rms_norm: RMS of |e| in the window [m].
        peak_tau: max |tau_i| over the window, per joint [N m].
        peak_tau_all: max |tau_i| over the whole run, per joint [N m].
    """

    window_start: float
    max_abs_ex: float
    max_abs_ey: float
    rms_ex: float
    rms_ey: float
    rms_norm: float
    peak_tau: tuple[float, ...]
    peak_tau_all: tuple[float, ...]

    def as_dict(self) -> dict:
        return asdict(self)


def tracking_metrics(result: SimulationResult, window_start: float) -> TrackingMetrics:
    """Metrics of ``result`` over t >= window_start [s]."""
    mask = result.window(window_start)
    if not mask.any():
        mask = np.zeros(len(result.t), dtype=bool)
        mask[-1] = True
    e = result.ee_error[mask]
    return TrackingMetrics(
        window_start=float(window_start),
        max_abs_ex=float(np.abs(e[:, 0]).max()),
        max_abs_ey=float(np.abs(e[:, 1]).max()),
        rms_ex=float(np.sqrt(np.mean(e[:, 0] ** 2))),
        rms_ey=float(np.sqrt(np.mean(e[:, 1] ** 2))),
        rms_norm=float(np.sqrt(np.mean(np.sum(e**2, axis=1)))),
        peak_tau=tuple(float(v) for v in np.abs(result.tau[mask]).max(axis=0)),
        peak_tau_all=tuple(float(v) for v in np.abs(result.tau).max(axis=0)),
    )
