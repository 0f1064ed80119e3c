"""What the controller sees: encoders, a velocity estimate, noise, delay, odometry.

With sensing on, the controller and the observer never see the plant's state.
Every control period:

1. each actuated joint's encoder reads its angle, quantized to
   2 pi / counts [rad] (a multi-turn absolute encoder: wheel angles are
   counted through full turns), plus white noise of ``position_noise`` [rad];
2. its rate is estimated as the backward difference of two readings over the
   period, optionally through a first-order low-pass filter of cut-off
   ``velocity_cutoff`` [Hz] (sampled exactly: v += (1 - exp(-2 pi f T)) (raw - v)),
   plus white noise of ``velocity_noise`` [rad/s];
3. the platform pose comes from wheel odometry: the measured wheel angle
   increments give the body displacement of the period through the rolling
   constraints (S), composed on SE(2) exactly as an arc (``pose = "odometry"``,
   starting from the true initial pose); or from an external pose sensor
   (motion capture, a localisation stack) with its own white noise
   ``pose_noise`` on (x [m], y [m], phi [rad]) (``pose = "external"``);
4. the controller receives the measurement taken ``delay`` periods earlier.

The random numbers come from ``numpy.random.default_rng(seed)``: the same
seed gives the same run bit for bit. The plant does not slip, so odometry
here errs only by the encoders' quantization and noise; with slip it would
drift, which the external option covers.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..common.validation import choice, number, numbers, per_joint
from ..exceptions import ParameterError
from ..model.kinematics import base_pose, configuration, joint_positions

POSE_SOURCES = ("odometry", "external")

#: A 17-bit absolute encoder [counts per revolution].
DEFAULT_COUNTS: int = 2**17


#: |dphi| [rad] of an odometry increment below which its arc is a series
#: (the compiled core takes it from here).
SMALL_ROTATION: float = 1e-9


@dataclass(frozen=True)
class Sensors:
    """The robot's sensing, off by default (then the controller sees the
    exact state and runs are identical to runs without this record).

    Attributes:
        enabled: Whether the controller sees measurements.
        counts: Encoder counts per revolution, one for all joints or one per
            joint (eta order); 0 for no quantization.
        velocity_cutoff: Cut-off [Hz] of the first-order filter on the
            differenced rates, or 0 for the raw backward difference.
        position_noise: White-noise standard deviation of each angle [rad].
        velocity_noise: White-noise standard deviation of each rate [rad/s].
        delay: Measurement delay in whole control periods.
        pose: "odometry" (from the wheel encoders) or "external".
        pose_noise: Standard deviations (x [m], y [m], phi [rad]) of the
            external pose measurement.
        seed: Seed of the noise generator.
    """

    enabled: bool = False
    counts: int | tuple[int, ...] = DEFAULT_COUNTS
    velocity_cutoff: float = 0.0
    position_noise: float | tuple[float, ...] = 0.0
    velocity_noise: float | tuple[float, ...] = 0.0
    delay: int = 0
    pose: str = "odometry"
    pose_noise: tuple[float, float, float] = (0.0, 0.0, 0.0)
    seed: int = 0

    def __post_init__(self):
        if not isinstance(self.enabled, bool):
            raise ParameterError("sensors.enabled", self.enabled, "expected true or false")
        counts = self.counts
        values = counts if isinstance(counts, (list, tuple)) else (counts,)
        if not values or not all(isinstance(c, int) and not isinstance(c, bool) and c >= 0 for c in values):
            raise ParameterError("sensors.counts", counts, "expected whole numbers >= 0 (0: no quantization)")
        if isinstance(counts, list):
            object.__setattr__(self, "counts", tuple(counts))
        object.__setattr__(
            self,
            "velocity_cutoff",
            number("sensors.velocity_cutoff", self.velocity_cutoff, nonnegative=True, unit=" Hz"),
        )
        for name in ("position_noise", "velocity_noise"):
            value = getattr(self, name)
            checked = (
                numbers(f"sensors.{name}", value, nonnegative=True)
                if isinstance(value, (list, tuple))
                else number(f"sensors.{name}", value, nonnegative=True)
            )
            object.__setattr__(self, name, checked)
        if not (isinstance(self.delay, int) and not isinstance(self.delay, bool) and 0 <= self.delay <= 1000):
            raise ParameterError("sensors.delay", self.delay, "expected a whole number of control periods, 0-1000")
        choice("sensors.pose", self.pose, POSE_SOURCES)
        object.__setattr__(self, "pose_noise", numbers("sensors.pose_noise", self.pose_noise, 3, nonnegative=True))
        if not (isinstance(self.seed, int) and not isinstance(self.seed, bool) and self.seed >= 0):
            raise ParameterError("sensors.seed", self.seed, "expected a whole number >= 0")

    def per_joint(self, k: int) -> dict[str, np.ndarray]:
        """counts, position_noise and velocity_noise as (k,) arrays.

        Raises:
            ParameterError: A per-joint list whose length is not k.
        """
        return {
            name: per_joint(f"sensors.{name}", getattr(self, name), k)
            for name in ("counts", "position_noise", "velocity_noise")
        }

    def model(self, robot, q0: np.ndarray, eta0: np.ndarray, dt: float) -> "SensorModel":
        """The running sensors of a robot from the state (q0, eta0), sampled every dt [s]."""
        return SensorModel(self, robot, q0, eta0, dt)


class SensorModel:
    """The sensors' state over a run: readings, filters, odometry, delay line."""

    def __init__(self, sensors: Sensors, robot, q0: np.ndarray, eta0: np.ndarray, dt: float):
        k = robot.k
        self.robot = robot
        self.dt = float(dt)
        self.rng = np.random.default_rng(sensors.seed)
        per_joint = sensors.per_joint(k)
        counts = per_joint["counts"]
        self._quantized = counts > 0
        self.step = np.where(self._quantized, 2.0 * math.pi / np.where(self._quantized, counts, 1), 0.0)
        self._divisor = np.where(self._quantized, self.step, 1.0)  # the step, 1 where nothing is quantized
        self.position_noise = per_joint["position_noise"]
        self.velocity_noise = per_joint["velocity_noise"]
        self.filter_blend = (
            1.0
            if sensors.velocity_cutoff == 0.0
            else 1.0 - math.exp(-2.0 * math.pi * sensors.velocity_cutoff * self.dt)
        )
        self.external = sensors.pose == "external"
        self.pose_noise = np.array(sensors.pose_noise)
        self.continuous = robot.continuous_joints
        self.twist = robot.S[0:3, 0:2]  # wheel increments -> body displacement of B
        # the truth side: joint angles counted through full turns
        self._wrapped = joint_positions(robot, q0)
        self._angles = self._wrapped.copy()
        self.angles = self._read()
        self.rates = np.array(eta0, dtype=float)
        self.pose = base_pose(q0)
        length = sensors.delay + 1
        self.line = deque([(self._configuration(self.pose, self.angles), self.rates.copy())], maxlen=length)
        while len(self.line) < length:
            self.line.append(self.line[0])

    def _read(self) -> np.ndarray:
        """Encoder readings [rad] of the current true angles."""
        angles = self._angles
        quantized = np.where(self._quantized, np.round(angles / self._divisor) * self.step, angles)
        if np.any(self.position_noise):
            quantized = quantized + self.position_noise * self.rng.standard_normal(len(angles))
        return quantized

    def current(self) -> tuple[np.ndarray, np.ndarray]:
        """What the controller sees before the first new reading: the
        initial measurement (or, with a delay, the oldest one in the line)."""
        return self.line[0]

    def _configuration(self, pose: np.ndarray, angles: np.ndarray) -> np.ndarray:
        return configuration(self.robot, pose[0], pose[1], pose[2], angles)

    def measure(self, q: np.ndarray, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Read the sensors at the plant's state (q, eta); returns what the
        controller sees now: (q_measured (nq,), eta_measured (k,)), ``delay``
        periods old."""
        wrapped = joint_positions(self.robot, q)
        step = wrapped - self._wrapped
        step = np.where(self.continuous, (step + math.pi) % (2.0 * math.pi) - math.pi, step)
        self._wrapped = wrapped
        self._angles = np.where(self.continuous, self._angles + step, wrapped)
        previous, self.angles = self.angles, self._read()
        raw = (self.angles - previous) / self.dt
        self.rates = raw if self.filter_blend == 1.0 else self.rates + self.filter_blend * (raw - self.rates)
        rates = self.rates
        if np.any(self.velocity_noise):
            rates = rates + self.velocity_noise * self.rng.standard_normal(len(rates))
        if self.external:
            self.pose = base_pose(q) + self.pose_noise * self.rng.standard_normal(3)
        else:
            self.pose = _compose(self.pose, self.twist @ (self.angles[:2] - previous[:2]))
        self.line.append((self._configuration(self.pose, self.angles), rates))
        return self.line[0]

    @property
    def noise_width(self) -> int:
        """Normal draws per reading: positions, rates and pose, where noisy."""
        k = self.robot.k
        return k * bool(np.any(self.position_noise)) + k * bool(np.any(self.velocity_noise)) + 3 * self.external

    def draw_noise(self, readings: int) -> np.ndarray | None:
        """The random numbers of the next ``readings`` measurements, drawn
        from this model's generator in the order :meth:`measure` draws them
        (positions, rates, pose): one row per reading, (readings,
        :attr:`noise_width`), or None when nothing is noisy. The compiled
        core takes them window by window."""
        width = self.noise_width
        return self.rng.standard_normal((readings, width)) if width and readings else None

    def core_settings(self) -> dict:
        """The sensors' settings and state for the compiled core
        (:mod:`mobman_pin.compiled.bridge`); their noise comes with each window
        (:meth:`draw_noise`)."""
        return {
            "quantized": self._quantized.astype(int),
            "continuous": self.continuous.astype(int),
            "step": self.step,
            "divisor": self._divisor,
            "position_noise": self.position_noise,
            "velocity_noise": self.velocity_noise,
            "external": self.external,
            "pose_noise": self.pose_noise,
            "filter_blend": self.filter_blend,
            "dt": self.dt,
            "small_rotation": SMALL_ROTATION,
            "twist": self.twist,
            "wrapped": self._wrapped,
            "angles_true": self._angles,
            "angles": self.angles,
            "rates": self.rates,
            "pose": self.pose,
            "line_q": [q for q, _ in self.line],
            "line_eta": [e for _, e in self.line],
        }


def _compose(pose: np.ndarray, increment: np.ndarray) -> np.ndarray:
    """pose (x, y, phi) composed with the SE(2) exponential of a body
    increment (dx, dy, dphi): the arc a constant twist over the period covers."""
    dx, dy, dphi = increment
    if abs(dphi) < SMALL_ROTATION:
        ax, ay = dx - 0.5 * dphi * dy, dy + 0.5 * dphi * dx
    else:
        s, c = math.sin(dphi), math.cos(dphi)
        ax, ay = (s * dx - (1.0 - c) * dy) / dphi, ((1.0 - c) * dx + s * dy) / dphi
    x, y, phi = pose
    cp, sp = math.cos(phi), math.sin(phi)
    return np.array([x + cp * ax - sp * ay, y + sp * ax + cp * ay, phi + dphi])
