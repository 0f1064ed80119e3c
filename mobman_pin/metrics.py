"""Tracking metrics of a run: what the paper's section 5 reports, and the
torque noise a controller injects."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .results import SimulationResult

#: Frequency above which the commanded torque counts as noise [Hz]: above the
#: closed loop's bandwidth (68 1/s, 11 Hz) and the disturbances' content.
NOISE_CUTOFF: float = 50.0


def high_frequency_rms(signal: np.ndarray, dt: float, cutoff: float = NOISE_CUTOFF) -> float:
    """RMS over time of the norm across columns of the part of ``signal``
    (N, m) above ``cutoff`` [Hz], sampled every dt [s] (an ideal FFT high-pass)."""
    x = np.asarray(signal, dtype=float)
    if len(x) < 4:
        return 0.0
    spectrum = np.fft.rfft(x - x.mean(axis=0), axis=0)
    spectrum[np.fft.rfftfreq(len(x), dt) < cutoff] = 0.0
    high = np.fft.irfft(spectrum, len(x), axis=0)
    return float(np.sqrt(np.mean(np.sum(high**2, axis=1))))


def working_bytes(samples: int, k: int) -> int:
    """Bytes :func:`tracking_metrics` allocates at most for ``samples``
    samples of k joints: the error, its window and their squares (twelve
    floats a sample), the torques' windows, the spectrum and the high-passed
    signal (seven floats a sample and joint)."""
    return 8 * samples * (12 + 7 * k)


@dataclass(frozen=True)
class TrackingMetrics:
    """End-effector tracking error after the initial transient.

    Attributes:
        window_start: Metrics use the samples with t >= window_start [s].
        max_abs_ex, max_abs_ey: max |e_x|, max |e_y| in the window [m].
        rms_ex, rms_ey: RMS of e_x and e_y in the window [m].
        rms_norm: RMS of |(e_x, e_y)| in the window [m] (the paper's plane).
        max_abs_ez, rms_ez: the same for e_z [m]; NaN where the desired end
            effector has no height (a policy giving only x, y).
        peak_tau: max |tau_i| over the window, per joint [N m].
        peak_tau_all: max |tau_i| over the whole run, per joint [N m].
        torque_noise: RMS of the commanded torque's part above NOISE_CUTOFF
            in the window [N m] (norm over the joints).
    """

    window_start: float
    max_abs_ex: float
    max_abs_ey: float
    rms_ex: float
    rms_ey: float
    rms_norm: float
    peak_tau: tuple[float, ...]
    peak_tau_all: tuple[float, ...]
    torque_noise: float
    max_abs_ez: float = float("nan")
    rms_ez: float = float("nan")

    def as_dict(self) -> dict:
        return asdict(self)


def tracking_metrics(result: SimulationResult, window_start: float) -> TrackingMetrics:
    """Metrics of ``result`` over t >= window_start [s]."""
    mask = result.window(window_start)
    if not mask.any():
        mask = np.zeros(len(result.t), dtype=bool)
        mask[-1] = True
    e = result.ee_error[mask]
    ez = e[:, 2] if e.shape[1] > 2 and np.all(np.isfinite(e[:, 2])) else None
    return TrackingMetrics(
        window_start=float(window_start),
        max_abs_ex=float(np.abs(e[:, 0]).max()),
        max_abs_ey=float(np.abs(e[:, 1]).max()),
        rms_ex=float(np.sqrt(np.mean(e[:, 0] ** 2))),
        rms_ey=float(np.sqrt(np.mean(e[:, 1] ** 2))),
        rms_norm=float(np.sqrt(np.mean(np.sum(e[:, :2] ** 2, axis=1)))),
        peak_tau=tuple(float(v) for v in np.abs(result.tau[mask]).max(axis=0)),
        peak_tau_all=tuple(float(v) for v in np.abs(result.tau).max(axis=0)),
        torque_noise=high_frequency_rms(result.tau_commanded[mask], _period(result)),
        max_abs_ez=float(np.abs(ez).max()) if ez is not None else float("nan"),
        rms_ez=float(np.sqrt(np.mean(ez**2))) if ez is not None else float("nan"),
    )


def _period(result: SimulationResult) -> float:
    return float(result.t[1] - result.t[0]) if len(result.t) > 1 else 1.0
