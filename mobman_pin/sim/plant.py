"""One plant protocol: :func:`simulate` runs a sampled policy against any
registered plant, with one signature and one set of loop settings.

A plant is an object with the robot it simulates (``robot``, a
:class:`~mobman_pin.model.robot.MobileManipulator`) and a ``kind`` (the
scenario's ``plant.kind``); its closed loop is a function registered for its
type with :func:`register_plant`:
``loop(plant, q0, eta0, duration, policy, settings) -> SimulationResult``.
Two ship:

- the rolling plant (:class:`~mobman_pin.sim.rolling.RollingPlant`, kind
  ``"pinocchio"``): the reduced dynamics of eq. 5 under the rolling
  constraints, on the compiled core or in Python (:mod:`mobman_pin.sim.engine`);
  a bare :class:`~mobman_pin.model.robot.MobileManipulator` given to
  :func:`simulate` is this plant, with the ``friction`` given;
- MuJoCo (:class:`~mobman_pin.mujoco.plant.MujocoPlant`, kind ``"mujoco"``):
  contacts and slip; its joint friction is its own, given when it is built.

Every loop checks its start with :class:`~mobman_pin.sim.rolling.RunStart`
and runs the same sample (:class:`~mobman_pin.sim.rolling.Loop`: sensing,
the policy, torque checks, actuators, the recorder, the failure rules), and
each calls the policy's ``reset()``, if it has one, before the first sample.
``backend`` means the same on both: ``"auto"`` runs everything that has a
compiled twin as that twin, ``"python"`` runs every component as given, and
``"compiled"`` refuses, naming the component, what has none.

Adding a plant: its class (with ``robot`` and ``kind``), its loop function,
one :func:`register_plant` call in its package's ``__init__`` (docs/guide/contributing.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ..control.policy import Policy
from ..exceptions import ParameterError, SimulationError
from ..model.robot import MobileManipulator
from ..results.health import Health, HealthLimits, assess
from ..results.result import SimulationResult
from .actuation import Actuators
from .disturbances import Disturbance
from .friction import Friction
from .ground import ground_series
from .rolling import RollingPlant, simulate_rolling
from .sensing import Sensors


@dataclass(frozen=True)
class LoopSettings:
    """What every plant's loop takes besides the plant, the start and the policy.

    Attributes:
        disturbance: Torques d(t) [N m] added on the actuated joints: a float
            (every joint), (k,), or a :mod:`~mobman_pin.sim.disturbances` record.
        dt_control: Control period [s] (zero-order hold).
        dt_plant: The plant's step [s] (the integrator's on the rolling
            plant, the disturbance's hold on MuJoCo); None: dt_control.
        progress: Called with the simulated time [s] after every sample.
        sensors: What the policy sees (None or disabled: the exact state).
        actuators: Lag and limits between policy and plant (None: none).
        backend: "auto", "python" or "compiled" (the module's docstring).
        record_every: Keep every Nth sample; the run uses every sample.
        metrics_start: Start [s] of the metrics window folded while the run goes.

    A run's health is assessed by :func:`simulate` after the loop returns,
    against its own limits: a loop does not see them.
    """

    disturbance: Disturbance | None = None
    dt_control: float = 1e-3
    dt_plant: float | None = None
    progress: Callable[[float], None] | None = None
    sensors: Sensors | None = None
    actuators: Actuators | None = None
    backend: str = "auto"
    record_every: int = 1
    metrics_start: float = 0.0


#: A plant's closed loop: (plant, q0, eta0, duration [s], policy, settings) -> result.
PlantLoop = Callable[[Any, np.ndarray, np.ndarray, float, Policy, LoopSettings], SimulationResult]

_LOOPS: dict[type, PlantLoop] = {}


def register_plant(plant_type: type, loop: PlantLoop) -> None:
    """Make :func:`simulate` run ``loop`` for plants of ``plant_type`` (and its subclasses)."""
    _LOOPS[plant_type] = loop


def plant_loop(plant: object) -> PlantLoop:
    """The loop registered for ``plant``'s type; ParameterError naming the type when there is none."""
    for plant_type, loop in _LOOPS.items():
        if isinstance(plant, plant_type):
            return loop
    known = ", ".join(sorted(t.__name__ for t in _LOOPS))
    raise ParameterError(
        "plant", type(plant).__name__, f"is no plant: a MobileManipulator, or a registered plant ({known})"
    )


def _rolling_loop(plant: RollingPlant, q0, eta0, duration: float, policy: Policy, settings: LoopSettings):
    try:
        result = simulate_rolling(plant.robot, q0, eta0, duration, policy, friction=plant.friction, **vars(settings))
    except SimulationError as exc:
        if exc.result is not None:
            attach_ground(exc.result, plant.robot)
        raise
    attach_ground(result, plant.robot)
    return result


def attach_ground(result: SimulationResult, robot: MobileManipulator) -> None:
    """Give a rolling plant's result its ground series (:mod:`mobman_pin.sim.ground`)
    at the samples it holds, where every state is finite; a result whose state is
    not (the last samples of a run that blew up) keeps none."""
    if not len(result) or not all(np.isfinite(a).all() for a in (result.q, result.eta, result.tau, result.d)):
        return
    torque = result.tau + result.d + result.friction
    series = ground_series(robot, result.q, result.eta, torque, compiled=result.backend == "compiled")
    if any(np.isnan(a).any() for a in (series.normal, series.wheel_friction, series.zmp_margin)):
        return
    result.support_names = series.names
    result.support_normal, result.wheel_friction, result.zmp_margin = (
        series.normal,
        series.wheel_friction,
        series.zmp_margin,
    )


register_plant(RollingPlant, _rolling_loop)


def simulate(
    plant: MobileManipulator | RollingPlant | Any,
    q0: np.ndarray,
    eta0: np.ndarray,
    duration: float,
    policy: Policy,
    *,
    disturbance: Disturbance | None = None,
    dt_control: float = 1e-3,
    dt_plant: float | None = None,
    progress: Callable[[float], None] | None = None,
    sensors: Sensors | None = None,
    actuators: Actuators | None = None,
    friction: Friction | None = None,
    backend: str = "auto",
    record_every: int = 1,
    metrics_start: float = 0.0,
    health: HealthLimits | None = None,
) -> SimulationResult:
    """Simulate a plant under a sampled policy: the package's one closed loop.

    Args:
        plant: A :class:`~mobman_pin.model.robot.MobileManipulator` (the
            rolling plant, its model may differ from the controller's), a
            :class:`~mobman_pin.sim.rolling.RollingPlant`, or any registered
            plant (a :class:`~mobman_pin.mujoco.plant.MujocoPlant`, reset to
            (q0, eta0) first).
        q0: Initial Pinocchio configuration (nq,).
        eta0: Initial reduced velocity (k,).
        duration: Simulated time in [s].
        policy: Called at every control sample as ``policy(t, q, eta)``;
            returns torques (k,) [N m] or a :class:`~mobman_pin.control.policy.ControlStep`.
        friction: Joint friction of a rolling plant given as a robot (None:
            none); a plant object carries its own, so giving both is an error.
        disturbance: See :class:`LoopSettings`, as for every setting below.
        dt_control: Control period [s].
        dt_plant: The plant's step [s] (None: dt_control).
        progress: Called with the simulated time [s] after every sample.
        sensors: What the policy sees (None: the exact state).
        actuators: Lag and limits between policy and plant (None: none).
        backend: "auto", "python" or "compiled".
        record_every: Keep every Nth sample.
        metrics_start: Start [s] of the metrics window folded during the run.
        health: The limits of a healthy run (None: the defaults).

    Returns:
        The result, sampled at record_every control periods; ``backend`` and
        ``backend_reason`` say what ran and why, ``health`` and ``status``
        whether it is physically meaningful (:mod:`mobman_pin.results.health`). A run interrupted with
        Ctrl-C returns what was computed so far with ``partial=True``.

    Raises:
        SimulationError: The state became non-finite or blew up, or the
            policy returned an unusable torque; the partial result is
            attached as ``error.result``.
        ParameterError: A bad setting, named with its value.
    """
    limits = HealthLimits() if health is None else health
    settings = LoopSettings(
        disturbance, dt_control, dt_plant, progress, sensors, actuators, backend, record_every, metrics_start
    )
    if isinstance(plant, MobileManipulator):
        plant = RollingPlant(plant, friction)
    elif friction is not None:
        raise ParameterError(
            "friction", friction, f"a {type(plant).__name__} carries its own joint friction: give it when it is built"
        )
    loop = plant_loop(plant)
    try:
        result = loop(plant, q0, eta0, duration, policy, settings)
    except SimulationError as exc:
        if exc.result is not None:
            exc.result.health = _health(exc.result, plant, policy, settings, limits)
        raise
    result.health = _health(result, plant, policy, settings, limits)
    return result


def _health(
    result: SimulationResult, plant: Any, policy: Policy, settings: LoopSettings, limits: HealthLimits
) -> Health:
    """The run's health against the settings' limits, from the plant and the policy it ran."""
    robot = plant.robot
    actuators = settings.actuators
    torque_limits = actuators.limit_vector(robot) if actuators is not None and actuators.limits != "none" else None
    velocity = np.asarray(robot.model.velocityLimit, dtype=float)[robot.eta_velocity_indices]
    velocity = np.where(np.isfinite(velocity) & (velocity > 0.0) & (velocity < 1e10), velocity, np.inf)
    unsolved = getattr(policy, "unsolved_samples", None) if getattr(policy, "qp", None) is not None else None
    return assess(
        result,
        torque_limits=torque_limits,
        velocity_limits=velocity,
        ground_friction=getattr(plant, "ground_friction", None) if result.support_normal is not None else None,
        unsolved_samples=unsolved,
        window_start=settings.metrics_start,
        limits=limits,
        plans=_plans(policy),
    )


def _plans(policy: Policy) -> dict | None:
    """The summary of a model-predictive policy's solutions (its solve log's,
    with its guard's counts), or None for a policy that does not plan."""
    for holder in (policy, getattr(policy, "controller", None)):
        log = getattr(holder, "log", None)
        if log is not None and hasattr(log, "summary"):
            return log.summary(getattr(holder, "guard", None))
    return None
