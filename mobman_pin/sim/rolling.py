"""The simulation loop: a sampled controller against the continuous plant.

The controller (any ``policy(t, q, eta)``) is called every control period and
its torque is held constant (zero-order hold) while the plant's reduced
dynamics (eq. 5) are integrated with RKMK4 at the plant step. Disturbances are
functions of time evaluated at every integrator stage. Optionally, a physical
robot's loop: the policy sees sensor readings instead of the state
(:mod:`mobman_pin.sim.sensing`), its torque passes through actuators
(:mod:`mobman_pin.sim.actuation`) and the plant has joint friction
(:mod:`mobman_pin.sim.friction`), evaluated at every stage. Nothing here prints,
plots or writes: the loop returns a :class:`SimulationResult`.

A run's memory is estimated before anything is allocated and refused beyond
the budget (:mod:`mobman_pin.common.budget`). Samples are written window by window;
a long run can keep only every ``record_every``-th sample, and each window
is then folded into the metrics (:class:`~mobman_pin.results.metrics.RunningMetrics`)
as it fills, so the run is still measured over every sample.

The same loop is compiled (:mod:`mobman_pin.compiled.bridge`): ``backend="auto"`` runs
it there when the core is built and every component of the run has a C++
twin (:mod:`mobman_pin.sim.engine`, by exact type), and here otherwise, with
the reason in the result's ``backend_reason``; a user-written policy (or a
subclass) whose other components all have twins runs on the compiled plant,
called back once per control sample (``backend_reason`` "compiled plant,
Python policy: ..."), and here with backend="python". Both backends reset the policy first (its ``reset()``), and the
compiled one writes the controller's and observer's state back at the end,
so a policy run twice gives the same run on either. :mod:`mobman_pin.compiled.loop`
drives a compiled run into this module's recorder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ..common.budget import check_memory
from ..common.validation import check_positive, choice
from ..compiled import loop as compiled
from ..control.policy import ControlStep, Policy
from ..exceptions import SimulationError
from ..model.contacts import GROUND_FRICTION
from ..model.integrators import rkmk4_step
from ..model.robot import MobileManipulator
from ..results.failures import bad_torque, diverged, first_bad
from ..results.metrics import NOISE_SEGMENT, RunningMetrics, working_bytes
from ..results.result import QP_SERIES, SERIES, SimulationResult
from .actuation import Actuators
from .disturbances import Disturbance, joint_torques
from .engine import BACKENDS, COVERED, callback_reason, python_reason
from .friction import Friction
from .sensing import Sensors
from .timing import check_record_every, control_substeps

#: Samples a run holds at full resolution at a time (a window): the compiled
#: core writes them, the metrics fold them, every record_every-th is kept.
WINDOW_SAMPLES: int = 2**14


@dataclass(frozen=True)
class RollingPlant:
    """The rolling plant: the robot's reduced dynamics (eq. 5) under its
    rolling constraints, with the plant's own joint friction.

    Attributes:
        robot: The simulated robot (its model may differ from the controller's).
        friction: Its joint friction (None or zero: none).
        ground_friction: The ground's mu [-] its wheels' traction is
            measured against (:mod:`mobman_pin.sim.ground`; the plant itself
            cannot slip).
        kind: The scenario's ``plant.kind``: "pinocchio".
    """

    robot: MobileManipulator
    friction: Friction | None = None
    ground_friction: float = GROUND_FRICTION
    kind: str = "pinocchio"


def simulate_rolling(
    plant: MobileManipulator,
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
) -> SimulationResult:
    """The rolling plant's closed loop (:func:`mobman_pin.sim.plant.simulate`'s,
    for a :class:`RollingPlant`).

    Args:
        plant: The simulated robot (its model may differ from the controller's).
        q0: Initial Pinocchio configuration (nq,).
        eta0: Initial reduced velocity (k,).
        duration: Simulated time in [s].
        policy: Called at every control sample as ``policy(t, q, eta)``;
            returns torques (k,) [N m] or a :class:`ControlStep`. Its
            ``reset()``, if it has one, is called before the first sample.
        disturbance: Torques d(t) [N m] added on the actuated joints: a
            float (every joint) or (k,); see :mod:`mobman_pin.sim.disturbances`.
        dt_control: Control period in [s] (zero-order hold).
        dt_plant: Integrator step in [s]; defaults to ``dt_control``.
        progress: Called with the simulated time after every sample.
        sensors: What the policy sees (None or disabled: the exact state).
        actuators: Lag and torque limits between policy and plant (None or
            inactive: the commanded torque reaches the plant).
        friction: Joint friction of the plant (None or zero: none).
        backend: "auto" (the compiled core when it is built and every
            component has a twin there, :mod:`mobman_pin.sim.engine`, else
            Python), "python", or "compiled" (ParameterError naming what it
            cannot run). The result's ``backend`` says which ran and its
            ``backend_reason`` why.
        record_every: Keep every Nth sample (t = 0, N dt_control, ...); the
            run itself uses every sample.
        metrics_start: Start [s] of the metrics window of a run with
            record_every > 1, whose metrics are computed over every sample
            while it runs (the result's ``metrics``).

    Returns:
        The result, sampled at record_every control periods. A run
        interrupted with Ctrl-C returns what was computed so far with
        ``partial=True``.

    Raises:
        SimulationError: The state became non-finite or blew up; the
            partial result is attached as ``error.result``.
    """
    run = RunStart.checked(
        plant, q0, eta0, duration, backend, disturbance, dt_control, dt_plant, sensors, actuators, record_every
    )
    q, eta, dt_plant, substeps, n_samples = run.q, run.eta, run.dt_plant, run.substeps, run.n_samples
    disturbance_torques, sensing, actuation = run.disturbance_torques, run.sensing, run.actuation
    k = plant.k
    friction_torque = friction.torque_function(k) if friction is not None and friction.active else None
    running = run.metrics(metrics_start)
    reason = python_reason(backend, policy, disturbance, sensors, actuators, friction, plant)
    callback = "" if reason else callback_reason(backend, policy, disturbance, sensors, actuators, friction, plant)
    start = (
        None
        if reason
        else compiled.prepare(plant, policy, disturbance, sensing, actuation, friction, backend, bool(callback))
    )
    if isinstance(start, str):
        if backend == "compiled":
            compiled.refuse(start)
        reason, start = f"python: {start}", None
    rec = Recorder(plant, n_samples, sensing is not None, record_every, running, reason or callback or COVERED)
    reset = getattr(policy, "reset", None)
    if callable(reset):
        reset()
    if start is not None:
        sim = start(
            {"dt_control": dt_control, "dt_plant": dt_plant, "substeps": substeps, "n_samples": n_samples}, rec, q, eta
        )
        return compiled.advance(sim, policy, rec, sensing, dt_control, progress, bool(callback))
    state_derivative = plant.state_derivative
    plant_data = plant.create_data()  # the plant's own
    held = np.zeros(k)  # the torque the integrator's stages see: the loop's last applied one

    def dynamics(t: float, q_: np.ndarray, eta_: np.ndarray):
        torque = held if disturbance_torques is None else held + disturbance_torques(t)
        if friction_torque is not None:
            torque = torque + friction_torque(eta_)
        return state_derivative(q_, eta_, torque, plant_data)

    def advance(t: float, applied: np.ndarray, q_: np.ndarray, eta_: np.ndarray):
        nonlocal held
        held = applied
        for j in range(substeps):
            q_, eta_ = rkmk4_step(plant.model, dynamics, t + j * dt_plant, q_, eta_, dt_plant)
        return q_, eta_

    loop = Loop(rec, policy, dt_control, sensing, actuation, disturbance_torques, progress)
    return loop.run(q, eta, advance, friction_torque)


@dataclass(frozen=True)
class RunStart:
    """What every Python loop checks and builds before its first sample,
    whatever its plant (:func:`simulate_rolling`,
    :func:`mobman_pin.mujoco.loop.simulate_mujoco`): built by :meth:`checked`.

    Attributes:
        q, eta: The checked initial state (nq,), (k,).
        dt_control, dt_plant: Control period and plant step [s].
        substeps: Plant steps per control period.
        n_samples: Control samples of the run, both ends included.
        disturbance_torques: t -> d(t) (k,) [N m], or None.
        sensing, actuation: The running sensors and actuators, or None.
    """

    q: np.ndarray
    eta: np.ndarray
    dt_control: float
    dt_plant: float
    substeps: int
    n_samples: int
    disturbance_torques: Callable[[float], np.ndarray] | None
    sensing: Any
    actuation: Any

    @classmethod
    def checked(
        cls,
        robot: MobileManipulator,
        q0: np.ndarray,
        eta0: np.ndarray,
        duration: float,
        backend: str,
        disturbance: Disturbance | None,
        dt_control: float,
        dt_plant: float | None,
        sensors: Sensors | None,
        actuators: Actuators | None,
        record_every: int,
        plant_columns: int = 0,
    ) -> RunStart:
        """Check a run's arguments (as :func:`~mobman_pin.sim.plant.simulate` takes them) and its
        memory (:func:`check_run_memory`, ``plant_columns`` floats more per
        sample for a plant's own series), and build its sensors, actuators
        and disturbance torques.

        Raises:
            ParameterError, ConfigurationError: An argument out of range.
            MemoryBudgetError: The run would not fit the memory budget.
        """
        choice("backend", backend, BACKENDS)
        q, eta = robot.check_state(q0, eta0)
        check_positive("duration", duration, "must be a positive number of seconds")
        check_record_every(record_every)
        dt_plant = dt_control if dt_plant is None else dt_plant
        substeps = control_substeps(dt_control, dt_plant)
        n_samples = int(round(duration / dt_control)) + 1
        disturbance_torques = joint_torques(disturbance, robot.k)  # (k,) arrays from here on
        sensing = sensors.model(robot, q, eta, dt_control) if sensors is not None and sensors.enabled else None
        actuation = actuators.model(robot, dt_control) if actuators is not None and actuators.active else None
        check_run_memory(robot, duration, dt_control, n_samples, record_every, sensing, plant_columns)
        return cls(q, eta, dt_control, dt_plant, substeps, n_samples, disturbance_torques, sensing, actuation)

    def metrics(self, metrics_start: float) -> RunningMetrics:
        """The running metrics of the run, from ``metrics_start`` [s]."""
        return RunningMetrics(metrics_start, self.dt_control, round(NOISE_SEGMENT / self.dt_control))


class Loop:
    """The body of the Python loop, whatever the plant: every control sample
    it senses, calls the policy, checks its torque (:mod:`mobman_pin.results.failures`),
    passes it through the actuators, stores the sample and hands the applied
    torque to the plant for one control period (zero-order hold), then checks
    the new state. :func:`simulate_rolling` runs it on the rolling-constraint plant,
    :func:`mobman_pin.mujoco.loop.simulate_mujoco` on MuJoCo's.

    Args:
        recorder: Where the samples go (a :class:`Recorder`).
        policy: ``policy(t, q, eta)`` -> torques (k,) or a ControlStep.
        dt_control: Control period [s].
        sensing: The running sensors, or None (the policy sees the state).
        actuation: The running actuators, or None.
        disturbance_torques: t -> d(t) (k,) [N m], or None; recorded at each sample.
        progress: Called with the simulated time after every sample, or None.
    """

    def __init__(self, recorder, policy: Policy, dt_control: float, sensing, actuation, disturbance_torques, progress):
        self.rec, self.policy, self.dt_control = recorder, policy, dt_control
        self.sensing, self.actuation, self.disturbance_torques = sensing, actuation, disturbance_torques
        self.progress = progress

    def run(
        self,
        q: np.ndarray,
        eta: np.ndarray,
        advance: Callable[[float, np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
        friction_of: Callable[[np.ndarray], np.ndarray] | None,
        readings: Callable[[], dict[str, np.ndarray] | None] | None = None,
    ) -> SimulationResult:
        """Run from (q, eta) to the end.

        Args:
            advance: (t, applied torque (k,), q, eta) -> the plant's (q, eta)
                one control period later.
            friction_of: eta -> the plant's joint friction torque (k,) [N m]
                to record at a sample, or None for none.
            readings: () -> the plant's own series at a sample (the MuJoCo
                plant's base pose, contact forces and slip), or None for
                none; called once per sample, in order, and may return None
                at a sample the record does not keep.

        Raises:
            SimulationError: A torque the controller cannot have, or a
                state that blew up; the partial result is attached.
        """
        rec, policy, sensing, actuation = self.rec, self.policy, self.sensing, self.actuation
        disturbance_torques, progress, dt_control = self.disturbance_torques, self.progress, self.dt_control
        k = len(eta)
        no_disturbance = np.zeros(k)
        report_applied = getattr(policy, "observe_applied", None)
        n_samples = rec.n_samples
        message, partial = "completed", False
        t = 0.0
        try:
            for i in range(n_samples):
                t = i * dt_control
                if sensing is None:
                    step = policy(t, q, eta)
                else:
                    seen = sensing.current() if i == 0 else sensing.measure(q, eta)
                    step = policy(t, *seen)
                if not isinstance(step, ControlStep):
                    step = ControlStep(tau=np.asarray(step, dtype=float))
                commanded = step.tau
                if commanded.shape != (k,) or not math.isfinite(float(commanded.sum())):
                    raise bad_torque(commanded, t)
                held = commanded if actuation is None else actuation.apply(commanded)
                if report_applied is not None:
                    report_applied(held)
                rec.store(
                    i,
                    t,
                    q,
                    eta,
                    step,
                    held,
                    no_disturbance if disturbance_torques is None else disturbance_torques(t),
                    None if friction_of is None else friction_of(eta),
                    None if sensing is None else seen,
                    None if readings is None else readings(),
                )
                if rec.n == rec.window_end:
                    rec.next_window()
                if i == n_samples - 1:
                    break
                q, eta = advance(t, held, q, eta)
                bad = first_bad(q, eta)
                if bad:
                    raise diverged(t + dt_control, bad)
                if progress is not None:
                    progress(t + dt_control)
        except KeyboardInterrupt:
            message, partial = f"interrupted at t = {t:.4f} s", True
        except SimulationError as exc:
            exc.result = rec.result(partial=True, message=str(exc))
            raise
        return rec.result(partial=partial, message=message)


def run_bytes(
    plant: MobileManipulator,
    n_samples: int,
    record_every: int,
    measured: bool,
    noise_width: int,
    dt_control: float,
    plant_columns: int = 0,
) -> int:
    """Estimated memory [bytes] a run of ``n_samples`` samples allocates: the
    kept samples of every series, the window the run is written into when
    it is not the record itself, the sensors' noise table of a window
    (``noise_width`` draws per reading) and the metrics' working arrays
    (over the whole window of an undecimated run, or a window and a noise
    segment of a decimated one); ``plant_columns`` floats more per sample
    for a plant's own series (the MuJoCo plant's)."""
    row = sum(Recorder.widths(plant, measured).values()) + plant_columns
    window = min(n_samples, WINDOW_SAMPLES)
    kept = -(-n_samples // record_every)
    if record_every == 1:
        folded = n_samples
    else:
        folded = min(n_samples, window + round(NOISE_SEGMENT / dt_control))
        kept += window
    return 8 * (kept * row + window * noise_width) + working_bytes(folded, plant.k)


def check_run_memory(
    plant, duration: float, dt_control: float, n_samples: int, record_every: int, sensing, plant_columns: int = 0
) -> None:
    """Refuse a run whose arrays would not fit the memory budget, before any is allocated
    (``plant_columns`` as :func:`run_bytes` takes them).

    Raises:
        MemoryBudgetError: The estimate of :func:`run_bytes` exceeds the budget.
    """
    needed = run_bytes(
        plant,
        n_samples,
        record_every,
        sensing is not None,
        0 if sensing is None else sensing.noise_width,
        dt_control,
        plant_columns,
    )
    check_memory(
        f"a run of {duration:g} s at dt_control = {dt_control:g} s ({n_samples} samples, "
        f"record_every = {record_every})",
        needed,
        "shorten the duration, or keep fewer samples with a larger record_every "
        "(scenario key record_every, --record-every N)",
    )


class Recorder:
    """The time series of a run: the kept samples (every record_every-th),
    written window by window (:data:`WINDOW_SAMPLES` samples at full
    resolution, folded into the running metrics); it owns the Pinocchio data
    it computes the end effector with.

    With record_every = 1 a window is a view of the record; otherwise it is
    scratch storage whose every record_every-th row is copied into the record.
    """

    def __init__(
        self,
        plant: MobileManipulator,
        n: int,
        measured: bool,
        record_every: int,
        metrics: RunningMetrics,
        backend_reason: str,
        plant_series: dict[str, int] | None = None,
        contact_names: tuple[str, ...] = (),
    ):
        self.plant, self.backend_reason = plant, backend_reason
        self.plant_series, self.contact_names = dict(plant_series or {}), tuple(contact_names)
        self.data = plant.create_data()
        self.every, self.metrics, self.n_samples = record_every, metrics, n
        self.n = 0  # samples stored
        self.record = self._series(-(-n // record_every), measured)
        self.scratch = None if record_every == 1 else self._series(min(n, WINDOW_SAMPLES), measured)
        self._set_window(0)

    def _series(self, rows: int, measured: bool) -> dict[str, Any]:
        """Zeroed series of ``rows`` samples (ee_des NaN; y and y_des wait for their width)."""
        # arrays, but y and y_des are None until a step gives their width: typed
        # Any, since every write below happens after that width is known
        series: dict[str, Any] = {
            name: np.zeros(rows) if name == "t" else np.zeros((rows, width))
            for name, width in {**self.widths(self.plant, measured), **self.plant_series}.items()
            if name not in ("y", "y_des")
        }
        series["ee_des"][:] = np.nan
        series["y"] = series["y_des"] = None
        for name in QP_SERIES:  # a torque QP's, allocated at its first step
            series[name] = None
        return series

    @staticmethod
    def widths(plant: MobileManipulator, measured: bool) -> dict[str, int]:
        """Floats per sample of each series (``t`` counts one). y and y_des
        are given k columns: a decoupling controller has at most k outputs."""
        nq, k = plant.model.nq, plant.k
        widths = dict.fromkeys(SERIES, k)
        widths.update(t=1, q=nq, ee=3, ee_des=3, q_measured=nq if measured else 0, eta_measured=k if measured else 0)
        return widths

    def _set_window(self, first: int) -> None:
        """Write samples [first, window_end) into views of the record or into the scratch."""
        self.first = first
        self.window_end = min(self.n_samples, first + WINDOW_SAMPLES)
        if self.scratch is not None:
            self.window = self.scratch
        else:
            self.window = {
                name: None if array is None else array[first : self.window_end] for name, array in self.record.items()
            }

    def next_window(self) -> None:
        """The window is full: fold it, keep its samples, start the next one."""
        self._flush()
        self._set_window(self.n)

    def _flush(self) -> None:
        """Fold the window's stored samples into the metrics and copy the kept
        ones into the record (with record_every = 1 they are the record, which
        :func:`~mobman_pin.results.metrics.tracking_metrics` measures whole)."""
        if self.scratch is None or self.n == self.first:
            return
        rows = self.n - self.first
        w: dict[str, Any] = {name: None if array is None else array[:rows] for name, array in self.scratch.items()}
        self.metrics.fold(w["t"], w["ee"] - w["ee_des"], w["tau"], w["tau_commanded"])
        offset = -self.first % self.every  # the window's first kept row
        start = (self.first + offset) // self.every
        for name, array in w.items():
            if array is not None:
                part = array[offset :: self.every]
                self.record[name][start : start + len(part)] = part
        self.first = self.n  # folded: a second flush adds nothing

    def store(
        self,
        i,
        t,
        q,
        eta,
        step: ControlStep,
        applied: np.ndarray,
        d: np.ndarray,
        friction: np.ndarray | None,
        seen: tuple | None,
        readings: dict[str, np.ndarray] | None = None,
    ):
        w, r = self.window, i - self.first
        w["t"][r] = t
        w["q"][r] = q
        w["eta"][r] = eta
        w["tau"][r] = applied
        w["tau_commanded"][r] = step.tau
        w["d"][r] = d
        if friction is not None:
            w["friction"][r] = friction
        if seen is not None:
            w["q_measured"][r], w["eta_measured"][r] = seen
        if readings is not None:
            for name, value in readings.items():
                w[name][r] = value
        w["ee"][r] = self.plant.end_effector_position(q, self.data)
        if step.d_hat is not None:
            w["d_hat"][r] = step.d_hat
        if step.ee_des is not None:
            w["ee_des"][r, : len(step.ee_des)] = step.ee_des
        if step.y is not None:
            if w["y"] is None:
                self.allocate_outputs(len(step.y))
                w = self.window
            w["y"][r] = step.y
            w["y_des"][r] = step.y_des
        qp_active, qp_deficit = getattr(step, "qp_active", None), getattr(step, "qp_deficit", None)
        if qp_active is not None and qp_deficit is not None:
            if w["qp_active"] is None:
                self.allocate_qp(len(qp_active))
                w = self.window
            w["qp_active"][r] = qp_active
            w["qp_deficit"][r] = qp_deficit
        self.n = i + 1

    def allocate_qp(self, k: int) -> None:
        """The torque QP's series (:data:`~mobman_pin.results.result.QP_SERIES`) for
        k joints, zero (no bound, no deficit) until stored."""
        for series in (self.record, self.scratch):
            if series is not None:
                rows = len(series["t"])
                series["qp_active"], series["qp_deficit"] = np.zeros((rows, k)), np.zeros((rows, 2))
        self._set_window(self.first)

    def allocate_outputs(self, p: int) -> None:
        """The y and y_des series for p outputs (NaN until stored)."""
        for series in (self.record, self.scratch):
            if series is not None:
                rows = len(series["t"])
                series["y"], series["y_des"] = np.full((rows, p), np.nan), np.full((rows, p), np.nan)
        self._set_window(self.first)

    def buffers(self) -> list[np.ndarray]:
        """The window's series in the order of SERIES, for the compiled core to write into."""
        return [self.window[name] for name in SERIES]

    def result(self, partial: bool, message: str, backend: str = "python") -> SimulationResult:
        """The kept samples so far; when they are not every sample, with the
        metrics of every sample stored."""
        self._flush()
        series = dict(self.record)
        if series["y"] is None:
            series["y"] = series["y_des"] = np.full((len(series["t"]), 0), np.nan)
        kept = -(-self.n // self.every)
        kept_series: dict[str, Any] = {name: None if a is None else a[:kept] for name, a in series.items()}
        return SimulationResult(
            **kept_series,
            joint_names=self.plant.joint_names,
            contact_names=self.contact_names,
            backend=backend,
            backend_reason=self.backend_reason,
            partial=partial,
            message=message,
            samples=self.n,
            metrics=self.metrics.result() if self.scratch is not None and self.n else None,
        )
