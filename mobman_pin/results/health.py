"""A run's health: whether what it simulated is physically meaningful.

A run can complete with small tracking errors and still mean nothing for a
real robot: its commanded torques beyond what the motors give, its joints
beyond their rated speeds, its wheels asking more friction than the ground
has, a wheel or caster that the rolling model holds down while the ground
would have to pull it, a wheel slipping on MuJoCo, or QP samples left
unsolved. :func:`assess` measures each of these over the result's samples
and compares it with :class:`HealthLimits` (documented defaults, set per
scenario in its ``[health]`` table); a run beyond any limit is
``"degraded"`` and says why in one line (docs/design.md, section 21).

Every measure is over the samples the result holds: every sample of a run
with ``record_every = 1`` (every shipped scenario), every Nth otherwise, as
:attr:`Health.samples` says.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..common.validation import number
from ..exceptions import ParameterError
from .result import SimulationResult


@dataclass(frozen=True)
class HealthLimits:
    """The limits of a healthy run (scenario table ``[health]``).

    Attributes:
        saturated_share: Largest share [-] of samples at which the
            controller may command a torque beyond the actuators' limits
            (clipped by them): 0.05.
        velocity_share: Largest share [-] of samples at which a joint may
            turn faster than its URDF velocity limit: 0.
        traction_share: Largest share [-] of samples at which a wheel of the
            rolling plant may need more friction than the ground's mu
            (``plant.ground_friction``): 0.
        lift_share: Largest share [-] of samples at which a support may
            lift: a normal load below 0 or the centre of pressure outside
            the support polygon on the rolling plant, a wheel without
            contact force on MuJoCo: 0.
        slip_speed: Fastest wheel slip [m/s] a MuJoCo run may have: 0.01.
        unsolved_share: Largest share [-] of the torque QP's samples it may
            leave unsolved, and of the MPC's plans short of convergence and
            samples its guard could not make feasible: 0.
    """

    saturated_share: float = 0.05
    velocity_share: float = 0.0
    traction_share: float = 0.0
    lift_share: float = 0.0
    slip_speed: float = 0.01
    unsolved_share: float = 0.0

    def __post_init__(self):
        for name in ("saturated_share", "velocity_share", "traction_share", "lift_share", "unsolved_share"):
            value = number(f"health.{name}", getattr(self, name), nonnegative=True)
            if value > 1.0:
                raise ParameterError(f"health.{name}", value, "is a share of samples: at most 1")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "slip_speed", number("health.slip_speed", self.slip_speed, nonnegative=True))


@dataclass(frozen=True)
class Health:
    """The health measures of one run and its verdict.

    Shares are of :attr:`samples`; a measure the run cannot have is None
    (no actuator limits, no QP, a plant without that series).

    Attributes:
        samples: Samples measured (the result's).
        saturated_share: Share [-] of samples with a commanded torque beyond
            the actuators' limits; None without limits.
        velocity_share: Share [-] of samples with a joint beyond its URDF
            velocity limit; None where no joint has one.
        peak_velocity_ratio: Largest |eta_i| / limit_i [-] over the run.
        peak_velocity_joint: The joint of that ratio.
        traction_share: Share [-] of samples at which a wheel needs more
            friction than the ground's (rolling plant).
        peak_required_friction: Largest friction coefficient [-] a wheel
            needs (inf: a wheel the ground would have to pull).
        first_traction: (time [s], wheel) of the first sample beyond the
            ground's friction, or None.
        lift_share: Share [-] of samples at which a support lifts.
        min_normal_load: Smallest normal load [N] of any support (rolling
            plant), or of a wheel (MuJoCo).
        first_lift: (time [s], support) of the first lift, or None.
        max_slip_speed: Fastest wheel slip [m/s] (MuJoCo).
        unsolved_share: Share [-] of the QP's samples left unsolved, or of
            the MPC's samples at which its guard found no torque within
            every limit.
        unconverged_share: Share [-] of the MPC's plans its solver ended
            short of convergence (its iteration budget spent).
        window_samples: Samples in the metrics window (0: no window metrics).
        reasons: Each limit the run is beyond, in one phrase each.
    """

    samples: int
    saturated_share: float | None = None
    velocity_share: float | None = None
    peak_velocity_ratio: float | None = None
    peak_velocity_joint: str | None = None
    traction_share: float | None = None
    peak_required_friction: float | None = None
    first_traction: tuple[float, str] | None = None
    lift_share: float | None = None
    min_normal_load: float | None = None
    first_lift: tuple[float, str] | None = None
    max_slip_speed: float | None = None
    unsolved_share: float | None = None
    unconverged_share: float | None = None
    window_samples: int = 0
    reasons: tuple[str, ...] = ()

    @property
    def healthy(self) -> bool:
        return not self.reasons

    def as_dict(self) -> dict:
        """JSON-ready: infinities as the string "inf", tuples as lists."""

        def plain(value):
            if isinstance(value, float) and math.isinf(value):
                return "inf" if value > 0 else "-inf"
            if isinstance(value, tuple):
                return [plain(v) for v in value]
            return value

        return {key: plain(value) for key, value in asdict(self).items()}


def _share(mask: Any) -> float:
    return float(np.mean(mask)) if len(mask) else 0.0


def _first(mask_rows: np.ndarray, t: np.ndarray, names: tuple[str, ...]) -> tuple[float, str] | None:
    """(time, name) of the first row with a True column, the first such column."""
    rows = np.flatnonzero(mask_rows.any(axis=1))
    if not len(rows):
        return None
    i = int(rows[0])
    return float(t[i]), names[int(np.flatnonzero(mask_rows[i])[0])]


def assess(
    result: SimulationResult,
    *,
    torque_limits: np.ndarray | None,
    velocity_limits: np.ndarray | None,
    ground_friction: float | None,
    unsolved_samples: int | None,
    window_start: float,
    limits: HealthLimits = HealthLimits(),
    plans: dict | None = None,
) -> Health:
    """The health of ``result`` against ``limits``.

    Args:
        result: The run (a partial one too).
        torque_limits: The actuators' limits (k,) [N m], inf where none;
            None for no actuator model.
        velocity_limits: Each joint's URDF velocity limit (k,) [rad/s or
            m/s], inf where none.
        ground_friction: The ground's mu [-] the rolling plant's traction is
            measured against (None: a plant that measures slip instead).
        unsolved_samples: The torque QP's unsolved samples (None: no QP).
        window_start: Start [s] of the metrics window.
        limits: The thresholds.
        plans: A model-predictive controller's summary of its solutions
            (``SolveLog.summary``: ``solutions``, ``converged_share``,
            ``median_kkt``, ``guard_infeasible``); None for another
            controller. Plans short of convergence and samples its guard
            could not make feasible count against ``limits.unsolved_share``.
    """
    t = result.t
    n = len(t)
    names = tuple(result.joint_names) or tuple(f"joint {i}" for i in range(result.tau.shape[1]))
    reasons: list[str] = []
    fields: dict = {"samples": n, "window_samples": int(np.count_nonzero(result.window(window_start)))}

    if torque_limits is not None and np.any(np.isfinite(torque_limits)) and n:
        beyond = np.abs(np.asarray(result.tau_commanded)) > torque_limits + 1e-9 * np.maximum(1.0, torque_limits)
        share = _share(beyond.any(axis=1))
        fields["saturated_share"] = share
        if share > limits.saturated_share:
            joint = names[int(np.argmax(beyond.sum(axis=0)))]
            reasons.append(
                f"torques commanded beyond the actuators' limits in {100 * share:.1f} % of samples "
                f"(most often {joint}; limit {100 * limits.saturated_share:g} %)"
            )

    if velocity_limits is not None and np.any(np.isfinite(velocity_limits)) and n:
        ratio = np.abs(result.eta) / velocity_limits
        beyond = ratio > 1.0
        share = _share(beyond.any(axis=1))
        worst = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        fields.update(
            velocity_share=share,
            peak_velocity_ratio=float(ratio[worst]),
            peak_velocity_joint=names[int(worst[1])],
        )
        if share > limits.velocity_share:
            joint = names[int(worst[1])]
            reasons.append(
                f"{joint} turns at {float(ratio[worst]):.3g}x its URDF velocity limit "
                f"({abs(float(result.eta[worst])):.3g} of {float(velocity_limits[worst[1]]):.3g}) at t = "
                f"{float(t[worst[0]]):.3f} s; joints beyond their limits in {100 * share:.1f} % of samples"
            )

    if result.wheel_friction is not None and ground_friction is not None and n:
        need = result.wheel_friction
        beyond = need > ground_friction
        share = _share(beyond.any(axis=1))
        first = _first(beyond, t, ("right wheel", "left wheel"))
        fields.update(traction_share=share, peak_required_friction=float(np.max(need)), first_traction=first)
        if share > limits.traction_share and first is not None:
            i = int(np.searchsorted(t, first[0]))
            wheel = 0 if first[1] == "right wheel" else 1
            at = need[i, wheel]
            asked = "a pull from the ground" if math.isinf(at) else f"mu >= {at:.3g}"
            reasons.append(
                f"the {first[1]} needs {asked} (ground mu = {ground_friction:g}) at t = {first[0]:.3f} s; "
                f"wheels beyond the ground's friction in {100 * share:.1f} % of samples"
            )

    if result.support_normal is not None and n:
        lifted = result.support_normal < 0.0
        tipping = np.asarray(result.zmp_margin) <= 0.0
        rows = lifted.any(axis=1) | tipping
        share = _share(rows)
        supports = ("the right wheel", "the left wheel", *(f"the caster {n}" for n in result.support_names[2:]))
        first = _first(np.column_stack([lifted, tipping]), t, (*supports, "the centre of pressure"))
        fields.update(lift_share=share, min_normal_load=float(np.min(result.support_normal)), first_lift=first)
        if share > limits.lift_share and first is not None:
            what = (
                "the centre of pressure leaves the support polygon"
                if first[1] == "the centre of pressure"
                else f"{first[1]} lifts off"
            )
            reasons.append(f"{what} at t = {first[0]:.3f} s; a support lifts in {100 * share:.1f} % of samples")
    elif result.contact_force is not None and n:
        wheels = result.contact_force[:, :2]
        lifted = wheels <= 0.0
        share = _share(lifted.any(axis=1))
        first = _first(lifted, t, ("the right wheel", "the left wheel"))
        fields.update(lift_share=share, min_normal_load=float(np.min(wheels)), first_lift=first)
        if share > limits.lift_share and first is not None:
            reasons.append(
                f"{first[1]} loses contact at t = {first[0]:.3f} s; a wheel is off the ground "
                f"in {100 * share:.1f} % of samples"
            )

    if result.wheel_slip is not None and n:
        slip = np.hypot(result.wheel_slip[:, 0::2], result.wheel_slip[:, 1::2])
        fields["max_slip_speed"] = float(np.max(slip))
        if fields["max_slip_speed"] > limits.slip_speed:
            first_row, wheel = (int(v) for v in np.unravel_index(int(np.argmax(slip > limits.slip_speed)), slip.shape))
            reasons.append(
                f"the {('right', 'left')[int(wheel)]} wheel slips at {100 * fields['max_slip_speed']:.3g} cm/s "
                f"(limit {100 * limits.slip_speed:g} cm/s), from t = {float(t[first_row]):.3f} s"
            )

    if unsolved_samples is not None and n:
        share = unsolved_samples / (result.samples or n)
        fields["unsolved_share"] = share
        if share > limits.unsolved_share:
            reasons.append(f"the torque QP left {unsolved_samples} of {result.samples or n} samples unsolved")

    if plans is not None and plans.get("solutions"):
        solutions = int(plans["solutions"])
        unconverged = int(round((1.0 - float(plans["converged_share"])) * solutions))
        fields["unconverged_share"] = unconverged / solutions
        if fields["unconverged_share"] > limits.unsolved_share:
            reasons.append(
                f"the MPC's solver ended {unconverged} of {solutions} plans short of convergence "
                f"(median KKT residual {float(plans['median_kkt']):.3g})"
            )
        infeasible = plans.get("guard_infeasible")
        if infeasible is not None and n:
            share = int(infeasible) / (result.samples or n)
            fields["unsolved_share"] = share
            if share > limits.unsolved_share:
                reasons.append(
                    f"the MPC's guard found no torque within every limit at {int(infeasible)} of "
                    f"{result.samples or n} samples"
                )

    return Health(**fields, reasons=tuple(reasons))
