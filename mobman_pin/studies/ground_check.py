"""The rolling model's ground forces checked against MuJoCo: normal loads, slip onset and lift-off.

The rolling plant predicts at every sample each support's normal load, the
friction coefficient each wheel needs and the centre of pressure's margin
(:mod:`mobman_pin.sim.ground`, docs/design.md section 19); MuJoCo's plant
(:mod:`mobman_pin.mujoco.plant`) measures its contacts' normal forces, its
wheels' slip and lost contact. :func:`ground_check` runs each of
:data:`CASES` on both plants, from the same state under the same policy and
the same disturbance, and compares:

- **Normal loads**: the rolling model's load on each support against
  MuJoCo's contact normal force on the same geom, sample by sample, while
  both plants still roll (up to the first predicted or measured slip or
  lift-off).
- **Slip onset**: the first sample at which a wheel's required friction
  exceeds the ground's mu (the rolling model), against the first at which a
  wheel's slip speed exceeds the slip study's
  :data:`~mobman_pin.studies.reproduce_slip.SLIP_SPEED` (MuJoCo); and, like
  for like, the first sample at which the required friction reaches
  :data:`CONE` times mu against the first at which a MuJoCo wheel contact's
  tangential force reaches :data:`CONE` times mu times its normal force.
- **Lift-off**: the first sample at which a support loaded at the start
  has a predicted load <= 0, against the first at which its MuJoCo contact
  force is 0.

The cases: the paper robot at rest; a push, the same torque ramped up on
both wheels as a disturbance (``qfrc_applied`` on MuJoCo's wheel hinges,
the rolling plant's joint torque; the arm held in both by one policy,
:func:`arm_hold`), slowly at three ground frictions, faster at one, and
faster still on a ground that grips until the front caster lifts; the
paper's 2 m/s circle from the rolling plant's state at 10 s (the slip
study's warm start) at two frictions, and the same circle sped up to 2.6
m/s; TIAGo at rest and under a slow push. The table is
in docs/guide/mujoco.md::

    python -m mobman_pin.studies.ground_check --out DIR

writes ``DIR/ground_check.md`` (the table) and ``DIR/ground_check.json``
(the rows); a SIGINT or SIGTERM writes the cases already done and exits
with 130 or 143. The whole study takes some 15 s of one core.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..common.interrupts import deferred, exit_status, handle_signals, signal_name
from ..common.validation import choice, number, numbers
from ..control.references import Circle
from ..exceptions import MobmanError, ParameterError, SimulationError
from ..model.kinematics import joint_positions
from ..model.robot import MobileManipulator
from ..model.supports import rolling_support_forces, support_layout
from ..mujoco.model import check_ground_friction
from ..mujoco.plant import MujocoPlant, import_mujoco
from ..results.result import SimulationResult, atomic_write, check_writable, write_json
from ..results.tables import markdown_table
from ..scenario.experiment import build
from ..scenario.files import load_scenario, shipped_scenario, with_values
from ..scenario.records import ObserverSettings, Scenario
from ..sim.disturbances import NoDisturbance
from ..sim.plant import simulate
from ..sim.rolling import RollingPlant
from .reproduce_mujoco import warm_start
from .reproduce_slip import SLIP_SPEED

#: The shipped scenario of the circle cases (its disturbance dropped, PD:
#: the observer off): the paper's circle of 2 m/s, its perturbed plant.
CIRCLE_SCENARIO: str = "paper_impact"

#: Time [s] of the rolling plant's run the circle cases start from (the slip
#: study's warm start: on the circle, past the paper's transient).
WARM_START: float = 10.0

#: Fraction of mu at which a wheel is "at the friction cone": the required
#: friction reaching CONE mu (the rolling model) against a MuJoCo wheel
#: contact's |tangential| / normal reaching CONE mu (MuJoCo's soft cone
#: approaches mu smoothly, so the crossing of mu itself is not sharp).
CONE: float = 0.99

#: The arm's hold in the push cases: natural frequency [rad/s] and damping
#: ratio of each joint's PD, scaled by the joint's own inertia (the reduced
#: mass matrix's diagonal) and with the arm's gravity compensated
#: (:func:`arm_hold`): the arm stays at its start against gravity and the
#: push's accelerations, in both plants alike.
ARM_HOLD: tuple[float, float] = (20.0, 1.0)

#: Time [s] after a circle case's start left out of the load comparison:
#: MuJoCo starts from the loads of its reset (the robot settled at rest,
#: :meth:`~mobman_pin.mujoco.plant.MujocoPlant.reset`) and needs some 5 ms
#: (2.5 contact time constants) to take the circle's load transfer.
CIRCLE_SETTLE: float = 0.02

#: TIAGo's push starts after this [s], left out of the load comparison: its
#: sprung platform is still settling from MuJoCo's reset (loads within 0.3 %
#: of their rest by 0.1 s).
TIAGO_SETTLE: float = 0.2

#: A load difference is taken relative to MuJoCo's load, or to this fraction
#: of the robot's weight where MuJoCo's load is smaller (a wheel about to lift).
LOAD_FLOOR: float = 0.05


#: The robots by a case's ``robot``: the shipped scenario whose robot, and
#: whose initial arm angles, a push case takes.
ROBOTS: dict[str, str] = {"paper": CIRCLE_SCENARIO, "tiago": "tiago_circle"}

#: A case's kinds: an open-loop push, or the controller on the paper's circle.
KINDS: tuple[str, ...] = ("push", "circle")


@dataclass(frozen=True)
class Case:
    """One comparison.

    Attributes:
        label: What the case is, in the table.
        kind: "push" (open loop: wheel torques ramped at ``push_rate``, the
            arm held by :func:`arm_hold`) or "circle" (the decoupling controller
            on the paper's circle from the warm start).
        friction: The ground's mu [-] (MuJoCo's, and the rolling model's margin).
        duration: Simulated time [s].
        push_rate: The push's ramp [N m/s] on each wheel (0: at rest).
        rates: The circle's angular rate [rad/s] at the start and at the
            ramp's end (the paper's 1 rad/s on its 2 m radius is 2 m/s).
        ramp: Time [s] the circle's rate takes from ``rates[0]`` to ``rates[1]``.
        robot: "paper" (the shipped robot) or "tiago" (a push only): one of
            :data:`ROBOTS`.
        settle: Time [s] from the start left out of the load comparison and
            before the push starts: MuJoCo's reset leaves a transient (the
            robot placed again at its start after the contacts settled;
            on a circle, the loads of rest to shift), the rolling plant none.

    Raises:
        ParameterError: An unknown kind or robot, a circle on TIAGo, a
            friction outside MuJoCo's range, a duration that is not
            positive, a negative rate, ramp or settling time.
    """

    label: str
    kind: str
    friction: float
    duration: float
    push_rate: float = 0.0
    rates: tuple[float, float] = (1.0, 1.0)
    ramp: float = 0.0
    robot: str = "paper"
    settle: float = 0.0

    def __post_init__(self):
        choice("case.kind", self.kind, KINDS)
        choice("case.robot", self.robot, tuple(ROBOTS))
        if self.kind == "circle" and self.robot != "paper":
            raise ParameterError("case.robot", self.robot, "must be 'paper' for a circle (the paper's circle)")
        check_ground_friction(self.friction, "case.friction")
        number("case.duration", self.duration, positive=True, unit=" s")
        for name in ("push_rate", "ramp", "settle"):
            number(f"case.{name}", getattr(self, name), nonnegative=True)
        numbers("case.rates", self.rates, 2, positive=True)


#: The study's cases.
CASES: tuple[Case, ...] = (
    Case("at rest", "push", 1.0, 0.5),
    Case("push, 1 N m/s on each wheel", "push", 1.0, 1.5, push_rate=1.0),
    Case("push, 1 N m/s on each wheel", "push", 0.5, 1.1, push_rate=1.0),
    Case("push, 1 N m/s on each wheel", "push", 0.3, 0.7, push_rate=1.0),
    Case("push, 5 N m/s on each wheel", "push", 0.5, 0.4, push_rate=5.0),
    Case("push, 5 N m/s on each wheel (the front caster lifts)", "push", 3.0, 1.2, push_rate=5.0),
    Case("2 m/s circle", "circle", 1.0, 0.1, settle=CIRCLE_SETTLE),
    Case("2 m/s circle", "circle", 3.0, 0.5, settle=CIRCLE_SETTLE),
    Case(
        "circle sped up from 2 m/s by 0.2 m/s^2",
        "circle",
        10.0,
        2.0,
        rates=(1.0, 1.3),
        ramp=3.0,
        settle=CIRCLE_SETTLE,
    ),
    Case("at rest", "push", 1.0, 0.5, robot="tiago", settle=TIAGO_SETTLE),
    Case("push, 1 N m/s on each wheel", "push", 1.0, 5.2, push_rate=1.0, robot="tiago", settle=TIAGO_SETTLE),
)

#: A short version of :data:`CASES` (the test's): rest, one slip onset, the
#: caster's lift-off, the 2 m/s circle on both grounds, shortened.
QUICK: tuple[Case, ...] = (
    Case("at rest", "push", 1.0, 0.1),
    Case("push, 1 N m/s on each wheel", "push", 0.3, 0.6, push_rate=1.0),
    Case("push, 5 N m/s on each wheel (the front caster lifts)", "push", 3.0, 1.1, push_rate=5.0),
    Case("2 m/s circle", "circle", 1.0, 0.05, settle=CIRCLE_SETTLE),
    Case("2 m/s circle", "circle", 3.0, 0.1, settle=CIRCLE_SETTLE),
)


@dataclass(frozen=True)
class SpedUpCircle:
    """The paper's circle whose angular rate grows linearly from ``rates[0]``
    to ``rates[1]`` over ``ramp`` seconds, then stays: angle(t) = phase +
    w0 t + alpha t^2 / 2 (alpha = (w1 - w0) / ramp) up to the ramp's end.
    A reference of :class:`~mobman_pin.control.references.Circle`'s form
    (centre + radius (cos, sin) of the angle) for the decoupling controller."""

    center: tuple[float, float]
    radius: float
    rates: tuple[float, float]
    ramp: float
    phase: float = 0.0

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w0, w1 = self.rates
        alpha = (w1 - w0) / self.ramp if self.ramp > 0.0 else 0.0
        if t < self.ramp:
            angle, w, w_dot = self.phase + w0 * t + 0.5 * alpha * t * t, w0 + alpha * t, alpha
        else:
            angle = self.phase + w0 * self.ramp + 0.5 * alpha * self.ramp**2 + w1 * (t - self.ramp)
            w, w_dot = w1, 0.0
        c, s, r = math.cos(angle), math.sin(angle), self.radius
        return (
            np.array([self.center[0] + r * c, self.center[1] + r * s]),
            np.array([-r * w * s, r * w * c]),
            np.array([-r * w_dot * s - r * w * w * c, r * w_dot * c - r * w * w * s]),
        )


class ConeReader:
    """Each wheel's |tangential| / normal force [-] of its MuJoCo ground
    contact (``mj_contactForce``, the largest over its contact points; 0
    without contact), read after every sample: the plant's state was just
    refreshed (:meth:`~mobman_pin.mujoco.plant.MujocoPlant.refresh`) when the
    loop calls its progress callback."""

    def __init__(self, plant: MujocoPlant):
        self.plant, self._mj = plant, import_mujoco()
        self.wheels = [plant.contact_geom_ids[w.name] for w in plant.layout.wheels]
        self.ratios: list[np.ndarray] = [np.zeros(2)]  # the first sample: the reset, at rest
        self._force = np.zeros(6)

    def __call__(self, t: float) -> None:
        m, d = self.plant.model, self.plant.data
        out = np.zeros(2)
        for i in range(d.ncon):
            contact = d.contact[i]
            for j, geom in enumerate(self.wheels):
                if geom in (contact.geom1, contact.geom2):
                    self._mj.mj_contactForce(m, d, i, self._force)
                    if self._force[0] > 0.0:
                        out[j] = max(out[j], math.hypot(self._force[1], self._force[2]) / self._force[0])
        self.ratios.append(out)


def _first(t: np.ndarray, mask: np.ndarray) -> float | None:
    """The first time [s] where ``mask`` holds, or None."""
    hits = np.flatnonzero(mask)
    return float(t[hits[0]]) if len(hits) else None


def _interrupted(result: SimulationResult) -> None:
    """Stop the study where a signal stopped a run (the loop returned it partial)."""
    if result.partial and result.message.startswith("interrupted"):
        raise KeyboardInterrupt


def _run(plant: Any, q0: np.ndarray, eta0: np.ndarray, duration: float, policy, **settings) -> SimulationResult:
    """One run on either plant; a MuJoCo run that diverged (a free wheel spun up) gives its partial result."""
    try:
        result = simulate(plant, q0, eta0, duration, policy, **settings)
    except SimulationError as exc:
        if exc.result is None:
            raise
        result = exc.result
    _interrupted(result)
    return result


def push_runs(
    robot: MobileManipulator, case: Case
) -> tuple[SimulationResult, SimulationResult, ConeReader, MobileManipulator]:
    """A push case on both plants: ``robot`` (the nominal model of
    ``case.robot``, no joint friction) at rest with its arm at its scenario's
    start (:data:`ROBOTS`), both wheels' torque ramped at ``case.push_rate``
    as a disturbance, the arm held by :func:`arm_hold`."""
    arm = np.array(load_scenario(shipped_scenario(ROBOTS[case.robot])).initial.arm)
    q0 = robot.configuration(0.0, 0.0, 0.0, np.r_[0.0, 0.0, arm])
    eta0 = np.zeros(robot.k)
    hold = arm_hold(robot, arm)
    rate, start = case.push_rate, case.settle

    def push(t: float) -> np.ndarray:
        ramp = rate * max(0.0, t - start)
        return np.r_[ramp, ramp, np.zeros(robot.k - 2)]

    rolling = _run(RollingPlant(robot, None, case.friction), q0, eta0, case.duration, hold, disturbance=push)
    plant = MujocoPlant(robot, friction=case.friction)
    cone = ConeReader(plant)
    measured = _run(plant, q0, eta0, case.duration, hold, disturbance=push, progress=cone)
    return rolling, measured, cone, robot


def arm_hold(robot: MobileManipulator, arm: np.ndarray) -> Callable[[float, np.ndarray, np.ndarray], np.ndarray]:
    """The push cases' policy: no wheel torque; on each arm joint j,
    m_j (w^2 (arm_j - theta_j) - 2 zeta w thetadot_j) + g_j(q), with (w,
    zeta) :data:`ARM_HOLD`, m_j the reduced mass matrix's diagonal S^T M S
    at the start and g(q) = S^T g_pin(q) the arm's gravity torques at q."""
    import pinocchio as pin

    model, data, S = robot.model, robot.model.createData(), robot.S
    q0 = robot.configuration(0.0, 0.0, 0.0, np.r_[0.0, 0.0, arm])
    inertia = np.diag(S.T @ pin.crba(model, data, q0) @ S)[2:].copy()
    w, zeta = ARM_HOLD
    stiffness, damping = inertia * w * w, inertia * 2.0 * zeta * w
    zeros = np.zeros(2)

    def hold(t: float, q: np.ndarray, eta: np.ndarray) -> np.ndarray:
        gravity = (S.T @ pin.computeGeneralizedGravity(model, data, q))[2:]
        return np.r_[zeros, stiffness * (arm - joint_positions(robot, q)[2:]) - damping * eta[2:] + gravity]

    return hold


def circle_runs(
    robot: MobileManipulator, case: Case, warm: tuple[Scenario, np.ndarray]
) -> tuple[SimulationResult, SimulationResult, ConeReader, MobileManipulator]:
    """A circle case on both plants from the warm start ``warm`` (the
    scenario and its theta*), the circle sped up when ``case.rates`` differ;
    the last of the four is the simulated (perturbed) robot."""
    scenario, theta_star = warm
    runs = {}
    cone = None
    for kind in ("pinocchio", "mujoco"):
        on = with_values(
            scenario, {"plant.kind": kind, "plant.ground_friction": case.friction, "duration": case.duration}
        )
        setup = build(on, robot, theta_star)
        reference = on.reference
        if case.rates[0] != case.rates[1]:
            assert isinstance(reference, Circle)  # the paper's circle
            setup.controller.reference = SpedUpCircle(
                reference.center, reference.radius, case.rates, case.ramp, reference.phase
            )
        plant = setup.mujoco or RollingPlant(setup.plant, on.friction, case.friction)
        simulated = setup.plant
        progress = None
        if setup.mujoco is not None:
            cone = progress = ConeReader(setup.mujoco)
        timing = on.timing
        runs[kind] = _run(
            plant,
            setup.q0,
            setup.eta0,
            timing.duration,
            setup.controller,
            disturbance=setup.disturbance,
            dt_control=timing.dt_control,
            dt_plant=timing.dt_plant,
            progress=progress,
            sensors=on.sensors,
            actuators=on.actuators,
        )
    assert cone is not None
    return runs["pinocchio"], runs["mujoco"], cone, simulated


def circle_start(robot: MobileManipulator, rate: float) -> tuple[Scenario, np.ndarray]:
    """The circle cases' warm start: :data:`CIRCLE_SCENARIO` with PD, no
    disturbance, the circle at ``rate`` [rad/s], from the rolling plant's
    state at :data:`WARM_START` (:func:`~mobman_pin.studies.reproduce_mujoco.warm_start`)."""
    shipped = load_scenario(shipped_scenario(CIRCLE_SCENARIO))
    scenario = shipped.replace(disturbance=NoDisturbance(), observer=ObserverSettings("off", shipped.observer.gains))
    scenario = with_values(scenario, {"reference.angular_rate": rate, "duration": WARM_START + 1.0})
    return warm_start(scenario, robot, WARM_START)


def equal_halves(robot: MobileManipulator, result: SimulationResult) -> np.ndarray:
    """Each wheel's required friction (N, 2) [-] at a rolling run's samples
    with the lateral constraint force shared in equal halves instead of in
    proportion to the wheels' loads (the rule of
    :mod:`~mobman_pin.model.supports`): |(F_long, lambda_0 / 2)| / N, inf
    where N <= 0. Both wheels act on the axle line, so the rolling model
    cannot tell the two splits apart; MuJoCo's solver takes one of its own."""
    layout = support_layout(robot)
    data = robot.create_data()
    torque = result.tau + result.d + result.friction
    out = np.empty((len(result.t), 2))
    for i in range(len(result.t)):
        forces = rolling_support_forces(robot, result.q[i], result.eta[i], torque[i], data, layout=layout)
        normal = forces.wheel_normal
        tangential = np.hypot(forces.longitudinal, 0.5 * forces.multipliers[0])
        out[i] = np.where(normal > 0.0, tangential / np.where(normal > 0.0, normal, 1.0), np.inf)
    return out


def _load_difference(
    predicted: np.ndarray, measured: np.ndarray, names: tuple[str, ...], t: np.ndarray, floor: float
) -> dict:
    """The largest relative difference of the loads (N, s) [N] over the
    samples and supports, relative to MuJoCo's load or ``floor`` [N] where
    that is smaller, with where and when it is and the loads there."""
    difference = np.abs(predicted - measured)
    relative = difference / np.maximum(np.abs(measured), floor)
    sample, support = np.unravel_index(int(np.argmax(relative)), relative.shape)
    return {
        "max_relative": float(relative.max()),
        "max_difference_N": float(difference.max()),
        "worst_support": names[int(support)],
        "worst_t_s": float(t[int(sample)]),
        "predicted_N": predicted[int(sample)].tolist(),
        "measured_N": measured[int(sample)].tolist(),
    }


def compare(
    case: Case,
    rolling: SimulationResult,
    measured: SimulationResult,
    cone: ConeReader,
    weight: float,
    halves: np.ndarray | None = None,
) -> dict:
    """One case's row: the predictions, the measurements and their
    agreement (times in s, loads in N); ``halves`` is :func:`equal_halves`
    of the rolling run (None: not computed).

    The loads are compared from ``case.settle`` on while both plants roll:
    up to the first slip onset or lift-off either plant shows
    (``loads``), and apart from the samples after a support that was off
    the ground at the start touched down in either plant (TIAGo's rear
    casters: ``loads_after_touch_down``). A lift-off (a lost contact) is a
    support loaded at the start whose load becomes <= 0 (0).
    """
    assert rolling.support_normal is not None and rolling.wheel_friction is not None
    assert measured.contact_force is not None and measured.wheel_slip is not None
    n = min(len(rolling.t), len(measured.t))
    t = rolling.t[:n]
    mu = case.friction
    need = rolling.wheel_friction[:n].max(axis=1)
    predicted_normal = rolling.support_normal[:n]
    columns = [measured.contact_names.index(name) for name in rolling.support_names]
    measured_normal = measured.contact_force[:n][:, columns]
    slip = np.linalg.norm(measured.wheel_slip[:n].reshape(-1, 2, 2), axis=2).max(axis=1)
    used = np.array(cone.ratios[:n])
    ratio = used.max(axis=1)
    settled = t >= case.settle - 1e-12
    kept = settled if settled.any() else np.ones(n, dtype=bool)  # a run that diverged while settling: all

    def lost(loads: np.ndarray) -> float | None:
        return _first(t, np.asarray((loads[:, loads[0] > 0.0] <= 0.0).any(axis=1)))

    def landed(loads: np.ndarray) -> float | None:
        return _first(t, np.asarray((loads[:, loads[0] <= 0.0] > 0.0).any(axis=1)))

    row: dict = {
        "case": case.label,
        "robot": case.robot,
        "kind": case.kind,
        "friction": mu,
        "duration_s": case.duration,
        "settle_s": case.settle,
        "samples": int(n),
        "mujoco_ended": measured.message,
        "supports": list(rolling.support_names),
        "predicted_slip_s": _first(t, need > mu),
        "measured_slip_s": _first(t, slip > SLIP_SPEED),
        "predicted_cone_s": _first(t, need >= CONE * mu),
        "measured_cone_s": _first(t, ratio >= CONE * mu),
        "predicted_cone_halves_s": None if halves is None else _first(t, halves[:n].max(axis=1) >= CONE * mu),
        "predicted_lift_off_s": lost(predicted_normal),
        "measured_lost_contact_s": lost(measured_normal),
        "predicted_touch_down_s": landed(predicted_normal),
        "measured_touch_down_s": landed(measured_normal),
        "predicted_max_friction": float(need.max()),
        "predicted_min_load_N": float(predicted_normal[kept][:, predicted_normal[0] > 0.0].min()),
        "measured_min_load_N": float(measured_normal[kept][:, measured_normal[0] > 0.0].min()),
    }
    events = [
        row[k]
        for k in ("predicted_slip_s", "measured_slip_s", "predicted_lift_off_s", "measured_lost_contact_s")
        if row[k] is not None
    ]
    end = min(events) if events else math.inf
    landings = [row[k] for k in ("predicted_touch_down_s", "measured_touch_down_s") if row[k] is not None]
    landing = min(landings) if landings else math.inf
    rolling_ = settled & (t < end - 1e-12)
    before = rolling_ & (t < landing - 1e-12)
    after = rolling_ & (t >= landing - 1e-12)
    row["load_window_s"] = [case.settle, None if math.isinf(min(end, landing)) else min(end, landing)]
    floor = LOAD_FLOOR * weight
    names = rolling.support_names
    row["loads"] = (
        _load_difference(predicted_normal[before], measured_normal[before], names, t[before], floor)
        if before.any()
        else None
    )
    row["loads_after_touch_down"] = (
        _load_difference(predicted_normal[after], measured_normal[after], names, t[after], floor)
        if after.any()
        else None
    )
    row["friction_used"] = (
        {
            "predicted": float(rolling.wheel_friction[:n][rolling_].max()),
            "equal_halves": None if halves is None else float(halves[:n][rolling_].max()),
            "measured": float(used[rolling_].max()),
        }
        if rolling_.any()
        else None
    )
    return row


def ground_check(
    cases: tuple[Case, ...] = CASES,
    done: Callable[[dict], None] | None = None,
    robot: MobileManipulator | None = None,
) -> list[dict]:
    """Run each case on both plants and compare (:func:`compare`).

    Args:
        cases: The cases (:data:`CASES`, or :data:`QUICK`).
        done: Called with each row as soon as it is computed (the command
            writes the table so far), or None.
        robot: The paper robot, already loaded, or None to load it (TIAGo is loaded when a case needs it).

    Returns:
        One row per case, in order.

    Raises:
        MobmanError: mujoco is not installed.
        KeyboardInterrupt: A signal stopped a run; the rows done so far went to ``done``.
    """
    import_mujoco()
    robots: dict[str, MobileManipulator] = {} if robot is None else {"paper": robot}
    starts: dict[float, tuple[Scenario, np.ndarray]] = {}
    rows = []
    for case in cases:
        began = time.perf_counter()
        if case.robot not in robots:
            robots[case.robot] = load_scenario(shipped_scenario(ROBOTS[case.robot])).robot.load()
        robot = robots[case.robot]
        weight = _weight(robot)
        if case.kind == "push":
            rolling, measured, cone, simulated = push_runs(robot, case)
        else:
            if case.rates[0] not in starts:
                starts[case.rates[0]] = circle_start(robot, case.rates[0])
            rolling, measured, cone, simulated = circle_runs(robot, case, starts[case.rates[0]])
        row = compare(case, rolling, measured, cone, weight, equal_halves(simulated, rolling))
        row["wall_s"] = time.perf_counter() - began
        rows.append(row)
        if done is not None:
            done(row)
    return rows


def _weight(robot: MobileManipulator) -> float:
    """The robot's weight [N] (its Pinocchio model's mass, the MuJoCo model's)."""
    import pinocchio as pin

    return float(pin.computeTotalMass(robot.model)) * float(np.linalg.norm(robot.model.gravity.linear))


def _time(value: float | None) -> str:
    return "none" if value is None else f"{value:.3f}"


def _lag(predicted: float | None, measured: float | None, dt: float = 1e-3) -> str:
    if predicted is None or measured is None:
        return ""
    return f" ({round((measured - predicted) / dt):+d})"


def _mu(value: float) -> str:
    """A friction coefficient's cell: 3 digits, "0" below 5e-4, "inf"."""
    return "inf" if math.isinf(value) else "0" if abs(value) < 5e-4 else f"{value:.3g}"


def _used(row: dict) -> str:
    used = row["friction_used"]
    if used is None:
        return ""
    halves = "" if used["equal_halves"] is None else f" ({_mu(used['equal_halves'])})"
    return f"{_mu(used['predicted'])}{halves} / {_mu(used['measured'])}"


def _loads(row: dict) -> str:
    """The loads' cell: the largest difference, and after a touch-down."""

    def one(loads: dict) -> str:
        support = loads["worst_support"].removesuffix("_collision_0")
        return (
            f"{100 * loads['max_relative']:.2f} % ({loads['max_difference_N']:.2f} N, {support}, "
            f"t = {loads['worst_t_s']:.3f} s)"
        )

    text = "no sample rolling on both" if row["loads"] is None else one(row["loads"])
    if row["loads_after_touch_down"] is not None:
        text += (
            f"; after a touch-down ({_time(row['predicted_touch_down_s'])} / {_time(row['measured_touch_down_s'])}"
            f" s): {one(row['loads_after_touch_down'])}"
        )
    return text


def ground_table(rows: list[dict]) -> list[str]:
    """The study as markdown lines: per case the normal loads' largest
    difference, the slip onsets, the friction cone's crossing and the lift-off, both plants."""
    cells = []
    for r in rows:
        cells.append(
            [
                r["robot"],
                r["case"],
                f"{r['friction']:g}",
                _loads(r),
                _mu(r["predicted_max_friction"]),
                _used(r),
                f"{r['predicted_min_load_N']:.1f} / {r['measured_min_load_N']:.1f}",
                f"{_time(r['predicted_slip_s'])} / {_time(r['measured_slip_s'])}"
                + _lag(r["predicted_slip_s"], r["measured_slip_s"]),
                f"{_time(r['predicted_cone_s'])} ({_time(r['predicted_cone_halves_s'])}) / "
                f"{_time(r['measured_cone_s'])}" + _lag(r["predicted_cone_s"], r["measured_cone_s"]),
                f"{_time(r['predicted_lift_off_s'])} / {_time(r['measured_lost_contact_s'])}"
                + _lag(r["predicted_lift_off_s"], r["measured_lost_contact_s"]),
            ]
        )
    return [
        "The rolling model's ground forces against MuJoCo's contacts (1 ms samples; rolling model / MuJoCo "
        "in each pair, the difference in samples in brackets). Loads: the largest difference over the supports "
        "and the samples where both plants roll (up to the first slip or lift-off either shows, from t = "
        f"{CIRCLE_SETTLE:g} s on a circle and {TIAGO_SETTLE:g} s on TIAGo), relative to MuJoCo's load or "
        f"{100 * LOAD_FLOOR:g} % of the weight where that is smaller; the samples after a support touches down "
        "apart. mu used: the largest |f_t| / f_n of a wheel over the same samples, the rolling model's lateral "
        "force shared by the wheels' loads (in equal halves) / MuJoCo's contact forces. Slip: the required mu "
        f"above the ground's / a wheel's slip speed above {1e3 * SLIP_SPEED:g} mm/s. Cone: the required mu "
        f"(in equal halves) / MuJoCo's contact |f_t| / f_n reaching {CONE:g} mu. Lift-off: a loaded support's "
        "predicted load <= 0 / its contact force 0.",
        "",
        *markdown_table(
            [
                "robot",
                "case",
                "mu",
                "normal loads: max difference",
                "max mu needed",
                "mu used while rolling: rolling (equal halves) / MuJoCo",
                "min load of a loaded support [N]",
                "slip onset [s]",
                "at the cone [s]: rolling (equal halves) / MuJoCo",
                "lift-off [s]",
            ],
            cells,
        ),
    ]


def write_outputs(out: Path, rows: list[dict], note: str | None = None) -> None:
    """``out/ground_check.md`` (the table, and ``note`` below it) and ``out/ground_check.json`` (the rows)."""
    lines = ground_table(rows) + ([] if note is None else ["", note])
    with deferred():
        write_json(out / "ground_check.json", {"rows": rows, "note": note})
        atomic_write(out / "ground_check.md", lambda h: h.write("\n".join(lines) + "\n"), binary=False)


def main(argv: list[str] | None = None) -> int:
    """Run the study into ``--out`` and print its table; ``--quick`` runs :data:`QUICK`."""
    parser = argparse.ArgumentParser(
        prog="python -m mobman_pin.studies.ground_check", description=(__doc__ or "").split("\n")[0]
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="folder for ground_check.md and .json")
    parser.add_argument("--quick", action="store_true", help="the short version (the test's cases)")
    args = parser.parse_args(argv)
    rows: list[dict] = []
    try:
        with handle_signals():
            out = check_writable(args.out)
            cases = QUICK if args.quick else CASES
            ground_check(cases, rows.append)
            write_outputs(out, rows)
    except KeyboardInterrupt as interrupt:
        name = signal_name(interrupt)
        if rows:
            write_outputs(Path(args.out), rows, f"Stopped by {name} after {len(rows)} of the cases.")
        print(f"ground check: stopped by {name}; {len(rows)} cases written to {args.out}", file=sys.stderr)
        return exit_status(interrupt)
    except MobmanError as exc:
        print(f"ground check: error: {exc}", file=sys.stderr)
        return 2
    print("\n".join(ground_table(rows)))
    print(f"\nwritten to {Path(args.out).resolve()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
