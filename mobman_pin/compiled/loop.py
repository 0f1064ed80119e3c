"""The compiled driver: a run of the simulator on the compiled core.

:func:`prepare` hands the core (:mod:`mobman_pin.compiled.bridge`) the settings of a
run whose every component has a C++ twin (:mod:`mobman_pin.sim.engine`
decides that); :func:`advance` runs it slice by slice of wall time into the
simulator's recorder, so Python keeps control of time (progress, Ctrl-C,
SIGTERM between slices), and fails with the Python loop's own words
(:mod:`mobman_pin.results.failures`).
"""

from __future__ import annotations

import numpy as np

from ..control.policy import ControlStep
from ..exceptions import ParameterError, SimulationError, SingularConfigurationError
from ..model.integrators import SERIES_SWITCH
from ..results.failures import BLOW_UP_SPEED, bad_torque, diverged, first_bad
from ..results.result import SimulationResult
from . import bridge as core


def refuse(why: str, requested: str = "compiled"):
    """Raise the ParameterError of a run the compiled core cannot run (``why``, one line)."""
    raise ParameterError("backend", requested, f"the compiled core cannot run this: {why}")


def prepare(plant, policy, disturbance, sensing, actuation, friction, backend: str, callback: bool = False):
    """A function (timing, recorder, q0, eta0) -> the core's simulation of a
    run whose components all have a twin (:mod:`mobman_pin.sim.engine`), or why
    the core cannot represent its robots (a string). ``timing`` holds
    dt_control and dt_plant [s], the plant steps per period and the samples.
    With ``callback``, the policy is a Python callable the core calls back
    once per control sample instead of its compiled controller."""
    controller = {} if callback else policy.core_settings()
    parts = [] if disturbance is None else disturbance.core_parts()
    plant_model = core.robot(plant)
    nominal_model = plant_model if callback else core.robot(policy.robot)
    for built in (plant_model, nominal_model):
        if isinstance(built, str):
            return built
    reduction = core.reduction(plant)
    sensors = None if sensing is None else sensing.core_settings()
    actuators = None if actuation is None else actuation.core_settings()
    friction_settings = None if friction is None or not friction.active else friction.core_settings(plant.k)

    def start(timing: dict, rec, q0: np.ndarray, eta0: np.ndarray):
        if not callback:
            rec.allocate_outputs(len(controller["kp"]))
        try:
            sim = core.simulation(
                plant_model,
                nominal_model,
                reduction,
                controller,
                parts,
                sensors,
                actuators,
                friction_settings,
                {**timing, "blow_up_speed": BLOW_UP_SPEED, "series_switch": SERIES_SWITCH},
                q0,
                eta0,
            )
        except ValueError as exc:  # settings the core does not take: a registered component without a C++ branch
            refuse(f"it refused the settings of {type(policy).__name__} and its components: {exc}", backend)
        if callback:
            sim.use_policy(
                policy, getattr(policy, "observe_applied", None), ControlStep, _torque(plant.k), _outputs(rec)
            )
        return sim

    return start


def _torque(k: int):
    """What the core calls with a policy's torques that are not a float
    array of k (``tau``, at t [s], whether they came in a ControlStep): them
    as such an array, converted as the Python loop converts them, or its error."""

    def torque(tau, t: float, is_step: bool) -> np.ndarray:
        commanded = tau if is_step else np.asarray(tau, dtype=float)
        if commanded.shape != (k,):
            raise bad_torque(commanded, t)
        return np.ascontiguousarray(commanded, dtype=float)

    return torque


def _outputs(rec):
    """What the core calls at a policy's first outputs y (p of them): the
    recorder's y and y_des series of the window, allocated for p."""

    def allocate(p: int) -> tuple[np.ndarray, np.ndarray]:
        rec.allocate_outputs(p)
        return rec.window["y"], rec.window["y_des"]

    return allocate


def advance(sim, policy, rec, sensing, dt_control: float, progress, callback: bool = False) -> SimulationResult:
    """Run a compiled simulation slice by slice and window by window into
    the simulator's recorder ``rec`` (Ctrl-C and SIGTERM are handled between
    slices, and inside a called-back policy), leave the controller in the
    state the run ended in (a called-back policy kept its own), and turn
    its end into the Python loop's result or error."""
    try:
        return _run(sim, policy, rec, sensing, dt_control, progress, callback)
    finally:
        if callback:  # a cycle through the core's references to Python would never be collected
            sim.release_policy()


def _run(sim, policy, rec, sensing, dt_control: float, progress, callback: bool) -> SimulationResult:
    """:func:`advance`, the run itself."""
    status = core.statuses()
    message, partial = "completed", False

    def give_window():  # the sensors' noise of its readings, drawn in the Python loop's order
        rows = rec.window_end - rec.first
        buffers = [np.zeros((rows, 0)) if b is None else b for b in rec.buffers()]  # y of a policy yet to give it
        noise = None if sensing is None else sensing.draw_noise(rows - (rec.first == 0))
        sim.set_window(buffers, rec.first, rows, noise)
        if not callback and getattr(policy, "qp", None) is not None:  # the torque QP's series
            if rec.window["qp_active"] is None:
                rec.allocate_qp(policy.robot.k)
            sim.set_qp_window(rec.window["qp_active"], rec.window["qp_deficit"])

    give_window()
    try:
        while True:
            state = sim.advance(core.SLICE_SECONDS)
            rec.n = sim.samples
            if state != status["RUNNING"]:
                break
            if rec.n == rec.window_end:
                rec.next_window()
                give_window()
            if progress is not None:
                progress(sim.samples * dt_control)
    except KeyboardInterrupt:
        rec.n = sim.samples
        message, partial = f"interrupted at t = {sim.samples * dt_control:.4f} s", True
        state = status["RUNNING"]
    except SimulationError as exc:  # raised by a called-back policy, or its torques' check
        rec.n = sim.samples
        exc.result = rec.result(partial=True, message=str(exc), backend="compiled")
        raise
    if not callback:
        core.write_back(sim, policy)
    if state == status["SINGULAR"]:
        theta = policy.robot.joint_positions(np.asarray(sim.failed_q))[2:]
        raise SingularConfigurationError("Phi_r", float(sim.condition), f"arm angles {np.round(theta, 6)}")
    if state in (status["DIVERGED"], status["BAD_TORQUE"]):
        t = sim.failed_at
        if state == status["DIVERGED"]:
            error = diverged(t, first_bad(np.asarray(sim.q), np.asarray(sim.eta)))
        else:
            error = bad_torque(np.asarray(sim.bad_tau), t)
        error.result = rec.result(partial=True, message=str(error), backend="compiled")
        raise error
    if progress is not None and not partial:
        progress((sim.samples - 1) * dt_control)
    return rec.result(partial=partial, message=message, backend="compiled")
