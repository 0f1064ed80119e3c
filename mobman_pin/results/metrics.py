"""Tracking metrics of a run: what the paper's section 5 reports, and the
torque noise a controller injects."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..exceptions import ParameterError
from .result import SimulationResult

#: Frequency above which the commanded torque counts as noise [Hz]: above the
#: closed loop's bandwidth (68 1/s, 11 Hz) and the disturbances' content.
NOISE_CUTOFF: float = 50.0

#: Length [s] of the consecutive segments over which a run recorded with
#: record_every > 1 high-passes its commanded torque (:class:`RunningMetrics`).
NOISE_SEGMENT: float = 10.0


def _high_frequency_power(signal: np.ndarray, dt: float, cutoff: float = NOISE_CUTOFF) -> tuple[float, int]:
    """(sum over time of the squared norm of the part of ``signal`` above
    ``cutoff`` [Hz], number of samples); zero power below four samples."""
    x = np.asarray(signal, dtype=float)
    if len(x) < 4:
        return 0.0, len(x)
    spectrum = np.fft.rfft(x - x.mean(axis=0), axis=0)
    spectrum[np.fft.rfftfreq(len(x), dt) < cutoff] = 0.0
    high = np.fft.irfft(spectrum, len(x), axis=0)
    return float(np.sum(np.sum(high**2, axis=1))), len(x)


#: What the metrics say of a run whose policy returned torques only (no y,
#: y_des, ee_des): there is no tracking error to measure.
NO_OUTPUTS: str = "no outputs: the policy returned torques only"


def working_bytes(samples: int, k: int) -> int:
    """Bytes :class:`RunningMetrics` allocates at most to fold ``samples``
    samples of k joints at once: the error, its window and their squares
    (twelve floats a sample), the torques' windows, the spectrum and the
    high-passed signal (seven floats a sample and joint)."""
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
        note: :data:`NO_OUTPUTS` where the policy gave no outputs (the
            errors are then NaN: nothing was tracked), else "".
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
    note: str = ""

    @property
    def max_abs_e(self) -> float:
        """max |e| [m] over every axis the task has: x and y, and z where the
        desired end effector has a height (:attr:`max_abs_ez` is finite)."""
        axes = [self.max_abs_ex, self.max_abs_ey]
        if math.isfinite(self.max_abs_ez):
            axes.append(self.max_abs_ez)
        return max(axes)

    def as_dict(self) -> dict:
        """The fields as a dict (``note`` only where there is one)."""
        out = {**asdict(self), "max_abs_e": self.max_abs_e}
        if not out["note"]:
            del out["note"]
        return out

    @property
    def outputs(self) -> bool:
        """Whether the run had outputs to track (its errors are numbers)."""
        return self.note != NO_OUTPUTS

    def __str__(self) -> str:
        """One line: the errors [mm] (e_z where the run has a height), or
        :data:`NO_OUTPUTS`, then the torque noise and the window."""
        if not self.outputs:
            errors = self.note
        else:
            height = f", max |e_z| = {1e3 * self.max_abs_ez:.3f} mm" if math.isfinite(self.max_abs_ez) else ""
            errors = (
                f"max |e_x| = {1e3 * self.max_abs_ex:.3f} mm, max |e_y| = {1e3 * self.max_abs_ey:.3f} mm{height}, "
                f"RMS |(e_x, e_y)| = {1e3 * self.rms_norm:.3f} mm"
            )
        return f"{errors}, torque noise {self.torque_noise:.3f} N m (t >= {self.window_start:g} s)"


def tracking_metrics(result: SimulationResult, window_start: float) -> TrackingMetrics:
    """Metrics of ``result`` over its samples with t >= window_start [s]
    (the torque noise by one high-pass over the whole window).

    A run that kept only every Nth sample was measured over every sample
    while it ran (``result.metrics``): those are returned, for their window.

    Raises:
        ParameterError: Such a run, and another window.
    """
    measured = result.metrics
    if measured is not None:
        if abs(measured.window_start - window_start) > 1e-12:
            raise ParameterError(
                "window_start",
                window_start,
                f"this run kept every Nth sample and was measured over t >= "
                f"{measured.window_start:g} s only (simulate's metrics_start)",
            )
        return measured
    running = RunningMetrics(window_start, _period(result), segment=None)
    assert result.tau_commanded is not None  # SimulationResult.__post_init__ fills it
    running.fold(result.t, result.ee_error, result.tau, result.tau_commanded)
    return running.result()


class RunningMetrics:
    """:class:`TrackingMetrics` folded over a run's samples chunk by chunk,
    in time order, so a run need not keep its samples to be measured.

    Maxima, peaks and sums of squares are exact over every sample folded (a
    single fold gives :func:`tracking_metrics` to the bit). The torque noise
    high-passes the window's commanded torque in consecutive segments of
    ``segment`` samples (the last one shorter), or in one piece when
    ``segment`` is None (then the window is kept until :meth:`result`).
    Segmenting adds the leakage of each segment's ends: over 60 s, 10 s
    segments move the value by 1.4e-6 (relative) on paper_impact and 1e-4
    on physical_impact; tests/test_long_runs.py bounds both by 1e-3.
    """

    def __init__(self, window_start: float, dt: float, segment: int | None):
        """window_start [s]; dt: the sampling period [s]; segment: samples per high-pass."""
        self.window_start, self.dt, self.segment = float(window_start), float(dt), segment
        self._count = 0
        self._max = np.zeros(3)  # max |e_x|, |e_y|, |e_z| in the window
        self._squares = np.zeros(4)  # sums of e_x^2, e_y^2, |(e_x, e_y)|^2, e_z^2
        self._ez = True  # e_z exists and is finite in the window so far
        self._outputs = False  # an error in x or y was a number (the policy gave outputs)
        self._peak: np.ndarray | None = None
        self._peak_all: np.ndarray | None = None
        self._pending: list[np.ndarray] = []  # window torques not yet high-passed
        self._noise = [0.0, 0]  # high-passed power, samples
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = (
            None  # the last sample: the window when none is in it
        )

    def fold(self, t: np.ndarray, error: np.ndarray, tau: np.ndarray, tau_commanded: np.ndarray) -> None:
        """Add the next samples: times t (n,) [s], end-effector errors (n, 3)
        [m], applied and commanded torques (n, k) [N m]."""
        if not len(t):
            return
        peak_all = np.abs(tau).max(axis=0)
        self._peak_all = peak_all if self._peak_all is None else np.maximum(self._peak_all, peak_all)
        self._last = (error[-1:], tau[-1:], tau_commanded[-1:])
        mask = t >= self.window_start - 1e-12
        if mask.any():
            self._fold_window(error[mask], tau[mask], tau_commanded[mask])

    def _fold_window(self, e: np.ndarray, tau: np.ndarray, tau_commanded: np.ndarray) -> None:
        self._count += len(e)
        self._outputs = self._outputs or bool(np.isfinite(e[:, :2]).any())
        absolute = np.abs(e[:, :2]).max(axis=0)
        self._max[:2] = np.maximum(self._max[:2], absolute)
        self._squares[:3] += (np.sum(e[:, 0] ** 2), np.sum(e[:, 1] ** 2), np.sum(np.sum(e[:, :2] ** 2, axis=1)))
        self._ez = self._ez and e.shape[1] > 2 and bool(np.all(np.isfinite(e[:, 2])))
        if self._ez:
            self._max[2] = max(self._max[2], float(np.abs(e[:, 2]).max()))
            self._squares[3] += np.sum(e[:, 2] ** 2)
        peak = np.abs(tau).max(axis=0)
        self._peak = peak if self._peak is None else np.maximum(self._peak, peak)
        self._pending.append(tau_commanded)
        if self.segment is not None:
            self._high_pass(final=False)

    def _high_pass(self, final: bool) -> None:
        """High-pass the pending torques: whole segments, or all at the end."""
        pending = np.concatenate(self._pending) if len(self._pending) > 1 else self._pending[0]
        size = len(pending) if final or self.segment is None else self.segment
        start = 0
        while len(pending) - start >= size > 0:
            power, count = _high_frequency_power(pending[start : start + size], self.dt)
            self._noise[0] += power
            self._noise[1] += count
            start += size
        self._pending = [pending[start:]] if start < len(pending) else []

    def result(self) -> TrackingMetrics:
        """The metrics of every sample folded so far (at least one)."""
        if not self._count:  # a window after the last sample: the last sample
            assert self._last is not None, "RunningMetrics.result needs at least one sample folded"
            self._fold_window(*self._last)
        if self._pending:
            self._high_pass(final=True)
        n = self._count
        assert self._peak is not None and self._peak_all is not None  # a sample was folded in the window
        ex, ey, norm, ez = self._squares
        return TrackingMetrics(
            window_start=self.window_start,
            max_abs_ex=float(self._max[0]),
            max_abs_ey=float(self._max[1]),
            rms_ex=float(np.sqrt(ex / n)),
            rms_ey=float(np.sqrt(ey / n)),
            rms_norm=float(np.sqrt(norm / n)),
            peak_tau=tuple(float(v) for v in self._peak),
            peak_tau_all=tuple(float(v) for v in self._peak_all),
            torque_noise=math.sqrt(self._noise[0] / self._noise[1]) if self._noise[1] else 0.0,
            max_abs_ez=float(self._max[2]) if self._ez else float("nan"),
            rms_ez=float(np.sqrt(ez / n)) if self._ez else float("nan"),
            note="" if self._outputs else NO_OUTPUTS,
        )


def _period(result: SimulationResult) -> float:
    return float(result.t[1] - result.t[0]) if len(result.t) > 1 else 1.0
