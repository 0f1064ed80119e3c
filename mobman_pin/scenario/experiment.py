"""Running a scenario, and writing what a run produced.

:func:`build` turns a :class:`~mobman_pin.scenario.records.Scenario` into the objects of the
Python API, :func:`run` simulates it with :func:`mobman_pin.sim.plant.simulate` on
the plant its ``[plant]`` names (the rolling plant or MuJoCo's), and
:func:`save_run` writes the result, a CSV and a JSON summary, as one unit.
"""

from __future__ import annotations

import functools
import os
import platform
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pinocchio as pin

from ..common.files import file_kind
from ..common.locks import locked
from ..compiled import bridge as core
from ..control.controller import DecouplingController
from ..control.mpc.settings import MPC_ALLOCATION, require_solvers
from ..control.observer import DisturbanceObserver
from ..control.outputs import DecouplingOutputs
from ..control.references import ArmCircle, Circle
from ..control.torque_qp import TorqueQP
from ..exceptions import MobmanError, ParameterError
from ..model.contacts import GROUND_FRICTION
from ..model.kinematics import base_pose, configuration, joint_positions
from ..model.robot import MobileManipulator
from ..mujoco.plant import MujocoPlant
from ..results.metrics import tracking_metrics
from ..results.result import SimulationResult, write_json
from ..sim.disturbances import DISTURBANCES, Combined, Impact, Vibratory
from ..sim.plant import simulate
from ..sim.rolling import RollingPlant
from ..version import __version__
from .files import scenario_table, with_values
from .records import PlantSettings, Scenario, kind_name


@dataclass
class Setup:
    """Everything a scenario builds: ready to pass to :func:`simulate`."""

    nominal: MobileManipulator
    plant: MobileManipulator
    controller: Any
    disturbance: Callable
    q0: np.ndarray
    eta0: np.ndarray
    mujoco: MujocoPlant | None = None


def mujoco_plant(scenario: Scenario, plant: MobileManipulator) -> MujocoPlant:
    """The MuJoCo plant of a scenario (``plant.kind = "mujoco"``): the
    perturbed robot ``plant`` on the ground of friction
    ``plant.ground_friction`` (with ``plant.patch``'s rectangle, if any), at MuJoCo's ``plant.timestep``, with the
    scenario's joint friction as MuJoCo joint damping and frictionloss, and
    the motors clamped at the URDF effort limits when ``actuators.limits =
    "urdf"`` (the rolling plant applies any torque the actuators pass).

    Raises:
        MobmanError: mujoco is not installed (the message names the extra).
    """
    settings = scenario.plant
    assert settings.ground_friction is not None and settings.timestep is not None  # resolved for mujoco
    return MujocoPlant(
        plant,
        friction=settings.ground_friction,
        joint_friction=scenario.friction if scenario.friction.active else None,
        timestep=settings.timestep,
        effort_limits=scenario.actuators.limits == "urdf",
        patch=settings.patch,
    )


def torque_qp(scenario: Scenario, nominal: MobileManipulator, outputs: DecouplingOutputs) -> TorqueQP | None:
    """The scenario's torque-limited QP (``controller.allocation = "qp"``), None
    for the decoupling law: bounds as given or from the actuators' limits.

    Raises:
        MobmanError: proxsuite is not installed (the message names the extra).
    """
    settings = scenario.controller
    if settings.allocation != "qp":
        return None
    tau_min, tau_max = settings.bounds(nominal.k, scenario.actuators.limit_vector(nominal))
    return TorqueQP(
        tau_min,
        tau_max,
        outputs.p,
        settings.weights,
        redundant=not outputs.square,
        rate=settings.rates(tau_min, tau_max, scenario.actuators.lag),
        dt=scenario.timing.dt_control,
    )


def mpc_limits(scenario: Scenario, nominal: MobileManipulator) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
    """The MPC's torque box (lo, hi) (k,) [N m] and velocity limits (k,)
    [rad/s]: the URDF's efforts and velocities (the robot's physical limits),
    the actuators' limits where they are tighter (``actuators.limits``); inf
    where the URDF gives no velocity limit.

    Raises:
        ParameterError: A joint without a finite effort limit (the box must be finite).
    """
    columns = nominal.eta_velocity_indices
    effort = np.asarray(nominal.model.effortLimit, dtype=float)[columns]
    effort = np.minimum(np.where(effort > 0.0, effort, np.inf), scenario.actuators.limit_vector(nominal))
    if not np.isfinite(effort).all():
        names = [name for name, e in zip(nominal.joint_names, effort) if not np.isfinite(e)]
        raise ParameterError(
            "controller.allocation", "mpc", f"needs a finite torque limit at every joint; none at {', '.join(names)}"
        )
    velocity = np.asarray(nominal.model.velocityLimit, dtype=float)[columns]
    velocity = np.where(np.isfinite(velocity) & (velocity > 0.0) & (velocity < 1e10), velocity, np.inf)
    return (-effort, effort), velocity


def mpc_controller(scenario: Scenario, nominal: MobileManipulator, outputs: DecouplingOutputs, observer):
    """The scenario's model-predictive controller (``controller.allocation = "mpc"``,
    :class:`~mobman_pin.control.mpc.controller.MPCController`): the ground's
    mu from ``controller.mpc.ground_friction``, else ``plant.ground_friction``,
    else :data:`~mobman_pin.model.contacts.GROUND_FRICTION`.

    Raises:
        MobmanError: crocoddyl or mim-solvers is not installed (the message names the extra).
    """
    require_solvers()
    from ..control.mpc.controller import MPCController

    settings = scenario.controller.mpc
    assert settings is not None  # filled by ControllerSettings
    mu = settings.ground_friction or scenario.plant.ground_friction or GROUND_FRICTION
    bounds, velocity = mpc_limits(scenario, nominal)
    return MPCController(
        nominal,
        scenario.reference,
        outputs,
        settings,
        scenario.timing.dt_control,
        bounds,
        velocity,
        mu,
        arm_reference=scenario.arm_reference,
        redundancy=scenario.redundancy,
        gains=scenario.controller,
        observer=observer,
    )


def build(scenario: Scenario, robot: MobileManipulator | None = None, theta_star: np.ndarray | None = None) -> Setup:
    """Build the controller's model, the plant and the controller of a
    scenario. ``robot`` reuses an already loaded nominal model, and
    ``theta_star`` the optimal arm angles [rad] already found for it from
    the scenario's initial arm angles (None: searched here)."""
    nominal = robot if robot is not None else scenario.robot.load()
    plant = scenario.uncertainty.apply(nominal)
    initial = scenario.initial
    q0 = configuration(plant, *initial.base, initial.wheels + initial.arm)
    eta0 = scenario.eta0
    dt = scenario.timing.dt_control
    observer = (
        DisturbanceObserver(nominal, scenario.observer_gains, dt, scenario.observer.form, scenario.observer.order)
        if scenario.observer_on
        else None
    )
    outputs = DecouplingOutputs(nominal, np.array(initial.arm), theta_star, kind=scenario.task.output)
    outputs.evaluate(q0, eta0)  # a singular start fails here, before any torque
    mujoco = mujoco_plant(scenario, plant) if scenario.plant.mujoco else None
    if scenario.controller.allocation == MPC_ALLOCATION:
        controller = mpc_controller(scenario, nominal, outputs, observer)
        return Setup(nominal, plant, controller, scenario.disturbance, q0, eta0, mujoco)
    controller = DecouplingController(
        nominal,
        scenario.reference,
        outputs=outputs,
        gains=scenario.controller,
        observer=observer,
        arm_reference=scenario.arm_reference,
        redundancy=scenario.redundancy,
        qp=torque_qp(scenario, nominal, outputs),
        dt_control=dt,
    )
    return Setup(nominal, plant, controller, scenario.disturbance, q0, eta0, mujoco)


def run(
    scenario: Scenario,
    robot: MobileManipulator | None = None,
    progress=None,
    backend: str = "auto",
    theta_star: np.ndarray | None = None,
) -> SimulationResult:
    """Simulate a scenario; the result's metadata holds the resolved
    scenario, the metrics (over every sample, whatever its record_every
    keeps), the backend that ran, the versions and the wall time.
    ``backend`` is passed to :func:`simulate`; ``robot`` and ``theta_star``
    to :func:`build`. A scenario with ``initial.warm_start = t0`` runs its
    first t0 s on the rolling plant and then the rest, from that state
    (:func:`warm_start`): the result's t = 0 is the original's t0, its
    metadata records the scenario as given (it loads again to this run)
    and ``warm_start`` (t0 and the state it started from)."""
    given, warm = scenario, None
    if scenario.initial.warm_start > 0.0:
        if theta_star is not None:
            raise MobmanError("run: a scenario with initial.warm_start chooses its own theta* (pass theta_star=None)")
        robot = scenario.robot.load() if robot is None else robot
        scenario, theta_star = warm_start(given, robot, given.initial.warm_start, window="shifted")
        warm = {"t0": given.initial.warm_start, "initial": scenario_table(scenario)["initial"]}
    setup = build(scenario, robot, theta_star)
    timing = scenario.timing
    mu = scenario.plant.ground_friction
    plant = setup.mujoco or RollingPlant(setup.plant, scenario.friction, GROUND_FRICTION if mu is None else mu)
    start = time.perf_counter()
    try:
        result = simulate(
            plant,
            setup.q0,
            setup.eta0,
            timing.duration,
            setup.controller,
            disturbance=setup.disturbance,
            dt_control=timing.dt_control,
            dt_plant=timing.dt_plant,
            progress=progress,
            sensors=scenario.sensors,
            actuators=scenario.actuators,
            backend=backend,
            record_every=timing.record_every,
            metrics_start=timing.window_start,
            health=scenario.health,
        )
    except Exception as exc:
        partial = getattr(exc, "result", None)
        if partial is not None:
            partial.metadata = {
                **partial.metadata,
                **_metadata(given, partial, time.perf_counter() - start, setup, warm),
            }
        raise
    result.metadata = {**result.metadata, **_metadata(given, result, time.perf_counter() - start, setup, warm)}
    return result


def mpc_summary(controller: Any) -> dict | None:
    """A model-predictive controller's solutions over the run (its
    :class:`~mobman_pin.control.mpc.controller.SolveLog`'s summary: KKT
    residuals, constraint violations, gaps, iterations, wall times, the
    guard's projections); None for another controller."""
    log = getattr(controller, "log", None)
    if log is None or not hasattr(log, "summary"):
        return None
    return log.summary(getattr(controller, "guard", None))


def warm_start(
    scenario: Scenario, robot: MobileManipulator, t0: float, window: str = "from_start"
) -> tuple[Scenario, np.ndarray]:
    """The scenario from the rolling plant's state at ``t0`` [s] on: its
    run's (q, eta) at t0 as the initial state, the circle's phase advanced
    by w t0 (and an arm circle's by its own rate), the impacts' instants and the vibration's phases shifted by
    -t0, the duration shortened by t0 and the metrics window from 0 (the
    original's t >= t0; ``window = "shifted"``: the original window shifted
    by t0, what ``initial.warm_start`` runs). The paper's transient (the end effector 2.4 m off
    the circle at rest, the reference moving at 2 m/s) asks a wheel that
    carries 25 N for 34 N m, beyond any traction (mu N r = 1.3 N m at mu =
    1): on MuJoCo it spins the wheels. Both plants run the warm start.

    Returns:
        (the scenario, the controller's optimal arm angles theta* [rad] of
        the original start, to pass to :func:`~mobman_pin.scenario.experiment.run`:
        theta* and o* are chosen from the initial arm angles).

    Raises:
        KeyboardInterrupt: A signal stopped the rolling plant's run before t0
            (the loop returned it partial: its last state is not the one at t0).
    """
    rolling = scenario.replace(plant=PlantSettings(ground_friction=scenario.plant.ground_friction))  # MuJoCo's keys off
    ahead = with_values(rolling, {"duration": t0, "metrics_start": 0.0, "record_every": 1, "initial.warm_start": 0.0})
    first = run(ahead, robot)
    if first.partial:  # a signal stopped the run: its last state is no warm start, and the caller stops too
        raise KeyboardInterrupt
    q, eta = first.q[-1], first.eta[-1]
    x, y, phi = base_pose(q)
    angles = joint_positions(robot, q)
    values: dict = {
        "duration": scenario.timing.duration - t0,
        "metrics_start": max(scenario.timing.window_start - t0, 0.0) if window == "shifted" else 0.0,
        "initial.warm_start": 0.0,
        "initial.base": [float(x), float(y), float(phi)],
        "initial.wheels": angles[:2].tolist(),
        "initial.arm": angles[2:].tolist(),
        "initial.eta": eta.tolist(),
    }
    reference = scenario.reference
    if isinstance(reference, Circle):
        values["reference.phase"] = reference.phase + reference.angular_rate * t0
    arm = scenario.arm_reference
    if isinstance(arm, ArmCircle):  # TIAGo's end effector on its own circle around o*
        values["arm_reference.phase"] = arm.phase + arm.angular_rate * t0
    for part in scenario.disturbance.parts if isinstance(scenario.disturbance, Combined) else (scenario.disturbance,):
        prefix = (
            f"disturbance.{kind_name(DISTURBANCES, part)}."
            if isinstance(scenario.disturbance, Combined)
            else "disturbance."
        )
        if isinstance(part, Impact):
            values[prefix + "instants"] = [t - t0 for t in part.instants]
        if isinstance(part, Vibratory):
            assert part.phases is not None  # set by the record
            values[prefix + "phases"] = [p + 2 * np.pi * f * t0 for p, f in zip(part.phases, part.frequencies)]
    theta_star = np.array(first.metadata["theta_star"])
    return with_values(scenario, values), theta_star


def _metadata(scenario: Scenario, result: SimulationResult, wall: float, setup: Setup, warm: dict | None) -> dict:
    window = scenario.timing.window_start - (warm["t0"] if warm else 0.0)
    metrics = tracking_metrics(result, max(window, 0.0)).as_dict() if len(result) else {}
    if metrics:
        metrics["window_rule"] = scenario.timing.window_rule
        if result.saturated_share is not None:  # over the kept samples
            metrics["qp_saturated_share"] = result.saturated_share
            # samples at which a stage kept the previous stage's torque (design section 17)
            metrics["qp_unsolved_samples"] = int(setup.controller.unsolved_samples)
    simulated = (result.samples - 1) * scenario.timing.dt_control if result.samples else 0.0
    status, reason = result.verdict()
    return {
        "status": status,
        "status_reason": reason,
        "health": None if result.health is None else result.health.as_dict(),
        "scenario": scenario_table(scenario),
        "scenario_file": scenario.source,
        "metrics": metrics,
        "backend": result.backend,
        "backend_reason": result.backend_reason,
        "plant": scenario.plant.kind,
        "warm_start": warm,
        "theta_star": setup.controller.outputs.theta_star.tolist(),
        "o_star": setup.controller.outputs.o_star.tolist(),
        "redundancy": None
        if setup.controller.outputs.square
        else {
            "damping": scenario.redundancy.damping,
            "singular_condition": scenario.redundancy.singular_condition,
            "damped_samples": int(getattr(setup.controller, "damped_samples", 0)),
        },
        "mpc": mpc_summary(setup.controller),
        "samples_simulated": result.samples,
        "simulated_time_s": simulated,
        "wall_time_s": wall,
        "real_time_factor": simulated / wall if result.samples and wall > 0 else None,
        "versions": versions(),
    }


#: Optional packages whose versions a result records when installed (the
#: MuJoCo plant's and the torque QP's numbers depend on them).
OPTIONAL_VERSIONS: tuple[str, ...] = ("mujoco", "proxsuite", "crocoddyl", "mim-solvers")


@functools.cache
def _optional_versions() -> tuple[tuple[str, str], ...]:
    """(name, version) of each installed :data:`OPTIONAL_VERSIONS`, read
    once from its metadata (every run's summary records them), without
    importing it."""
    from importlib import metadata

    found = []
    for name in OPTIONAL_VERSIONS:
        try:
            found.append((name, metadata.version(name)))
        except metadata.PackageNotFoundError:
            pass
    return tuple(found)


def versions() -> dict:
    """Versions of the package, Pinocchio, numpy, Python, the optional
    :data:`OPTIONAL_VERSIONS` that are installed, and the machine."""
    optional = dict(_optional_versions())
    return {
        "mobman_pin": __version__,
        "pinocchio": pin.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
        **optional,
        "core": core.status(),
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
    }


#: The files of a run, by suffix, in the order they are written.
RUN_FILES: tuple[str, ...] = ("npz", "csv", "json")


def save_run(result: SimulationResult, folder: str | Path, stem: str) -> dict[str, Path]:
    """Write ``stem.npz`` (the result), ``stem.csv`` and ``stem.json``
    (summary: metrics, resolved scenario, versions, wall time) into folder.

    The three files are one unit. Each is written in full under a temporary
    folder beside them; only then are they put in place, the previous set
    (if any) moved aside until the whole new set stands and put back if
    anything fails. The folder holds either the whole new set or what it
    held before. The folder's lock (:func:`mobman_pin.common.locks.locked`)
    is held meanwhile: another process writing into it is refused.

    Returns:
        The path of each file, by suffix (:data:`RUN_FILES`).

    Raises:
        FolderInUseError: Another process holds the folder (its pid named).
        MobmanError: A file cannot be written or put in place, or a
            folder, a FIFO or a device stands where one should go; the
            message names the file and the cause, and says that the previous
            files are unchanged or that nothing was written.
    """
    folder = Path(folder)
    targets = {kind: folder / f"{stem}.{kind}" for kind in RUN_FILES}
    with locked(folder, "saving a run"):  # re-entrant: a command holds its --out for the whole run
        previous = [kind for kind, target in targets.items() if os.path.lexists(target)]
        kept = f"the previous {stem}.{'/.'.join(previous)} are unchanged" if previous else "nothing was written"
        for target in targets.values():
            found = file_kind(target)
            if found is not None and found != "a regular file":  # a FIFO, a device, a folder: someone's
                raise MobmanError(
                    f"{target} is {found}, not a regular file; move it to save the run {stem!r} here ({kept})"
                )
        staging = _staging_folder(folder, stem)
        try:
            staged = _write_run_files(result, stem, targets, staging, kept)
            _put_in_place(staged, targets, staging / "previous", kept)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    return targets


def _staging_folder(folder: Path, stem: str) -> Path:
    """A new hidden folder in ``folder`` for the files being written."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        return Path(tempfile.mkdtemp(prefix=f".{stem}.", suffix=".tmp", dir=folder))
    except OSError as exc:
        raise MobmanError(f"cannot write to {folder}: {exc.strerror or exc}") from exc


def _write_run_files(
    result: SimulationResult, stem: str, targets: dict[str, Path], staging: Path, kept: str
) -> dict[str, Path]:
    """Write every file of the run into ``staging``; returns their paths by suffix."""
    summary = _summary(result, stem)
    writers = {"npz": result.save, "csv": result.to_csv, "json": lambda path: write_json(path, summary)}
    staged = {}
    for kind, write in writers.items():
        staged[kind] = staging / targets[kind].name
        try:
            write(staged[kind])
        except MobmanError as exc:
            cause = exc.__cause__
            reason = cause.strerror if isinstance(cause, OSError) and cause.strerror else exc
            raise MobmanError(f"cannot write {targets[kind]}: {reason}; {kept}") from exc
    return staged


def _put_in_place(staged: dict[str, Path], targets: dict[str, Path], aside: Path, kept: str) -> None:
    """Rename the staged files onto their targets, the previous ones moved
    to ``aside`` first; on any failure undo every rename."""
    aside.mkdir()
    moved, placed = [], []
    try:
        for kind, target in targets.items():
            if os.path.lexists(target):
                os.replace(target, aside / target.name)
                moved.append(kind)
            os.replace(staged[kind], target)
            placed.append(kind)
    except BaseException as exc:
        for kind in placed:
            if kind not in moved:
                os.unlink(targets[kind])
        for kind in moved:
            os.replace(aside / targets[kind].name, targets[kind])
        if isinstance(exc, OSError):
            raise MobmanError(f"cannot put {target} in place: {exc.strerror or exc}; {kept}") from exc
        raise


def _summary(result: SimulationResult, stem: str) -> dict:
    """What ``stem.json`` holds: the run's outcome and its metadata."""
    return {
        "name": stem,
        "partial": result.partial,
        "message": result.message,
        "samples": len(result),
        "simulated_time_s": float(result.t[-1]) if len(result) else 0.0,
        **result.metadata,
    }
