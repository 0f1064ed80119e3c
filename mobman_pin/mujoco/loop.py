"""The simulation loop on the MuJoCo plant: the same loop, another plant.

:func:`simulate_mujoco` runs the loop body of :mod:`mobman_pin.sim.rolling`
(:class:`~mobman_pin.sim.rolling.Loop`: the same sensing, policy, torque
checks, actuators, recorder and failure rules) against a
:class:`~mobman_pin.mujoco.plant.MujocoPlant` instead of the
rolling-constraint plant. Each control period the applied torque is held
(zero-order hold) over dt_control / dt_plant plant steps, each of which
MuJoCo integrates in dt_plant / timestep steps of its own, with the
disturbance torques d(t) evaluated at the start of each plant step and
applied as generalized forces on the actuated joints (``qfrc_applied``).
The joint friction is the plant's (MuJoCo joint damping and frictionloss,
set when it is built), recorded as MuJoCo computes it.

The policy sees MuJoCo's state through the package's coordinates
(:meth:`~mobman_pin.mujoco.plant.MujocoPlant.q`,
:meth:`~mobman_pin.mujoco.plant.MujocoPlant.eta`): with sensors, the
encoders read MuJoCo's joint angles, odometry integrates them (it drifts
when the wheels slip) and the external pose is MuJoCo's true base pose
plus its noise. The result also holds the plant's own series
(:data:`~mobman_pin.results.result.PLANT_SERIES`): the 6-DOF base, the contact
normal forces and the wheels' slip.

The compiled core steps only the rolling plant: a MuJoCo run always runs
here (:func:`mobman_pin.sim.engine.mujoco_reason`). Under ``backend="auto"`` a
decoupling controller whose every component has a C++ twin is called as its
compiled twin (:func:`mobman_pin.sim.compiled_policy.compile_controller`,
unsynced: its state is written back into the controller when the run ends,
however it ends); any
other policy, and every policy under ``backend="python"``, is called as
given. The result's ``backend_reason`` says which.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..control.policy import Policy
from ..exceptions import SimulationError
from ..results.result import BASE_POSE_COLUMNS, WHEEL_SLIP_COLUMNS, SimulationResult
from ..sim.actuation import Actuators
from ..sim.compiled_policy import CompiledController, compile_controller
from ..sim.disturbances import Disturbance
from ..sim.engine import mujoco_reason
from ..sim.rolling import Loop, Recorder, RunStart
from ..sim.sensing import Sensors
from .plant import MujocoPlant

#: What a MuJoCo run's backend_reason adds when its controller ran as its compiled twin.
COMPILED_TWIN: str = "the controller is its compiled twin"


def mujoco_loop(plant: MujocoPlant, q0: np.ndarray, eta0: np.ndarray, duration: float, policy: Policy, settings):
    """The MuJoCo plant's loop as :func:`mobman_pin.sim.plant.simulate` calls it."""
    return simulate_mujoco(plant, q0, eta0, duration, policy, **vars(settings))


def simulate_mujoco(
    plant: MujocoPlant,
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
    backend: str = "auto",
    record_every: int = 1,
    metrics_start: float = 0.0,
) -> SimulationResult:
    """Simulate the MuJoCo plant under a sampled policy.

    The arguments are :func:`mobman_pin.sim.plant.simulate`'s, but for the
    plant (its joint friction is its own, given when it was built) and:

    Args:
        plant: The robot in MuJoCo; it is reset to (q0, eta0) first
            (:meth:`~mobman_pin.mujoco.plant.MujocoPlant.reset`).
        dt_plant: The zero-order hold of the disturbance [s], a whole
            number of the plant's MuJoCo time steps (default dt_control).
        backend: "auto" (the policy's compiled twin where it has one) or
            "python" (the policy as given) run here; "compiled" is a
            ParameterError (the core has no MuJoCo plant).

    Returns:
        The result, with ``base_pose``, ``contact_force`` (columns
        ``contact_names``) and ``wheel_slip`` besides the usual series.

    Raises:
        SimulationError: MuJoCo's state became non-finite, the state blew
            up, or the policy returned an unusable torque; the partial
            result is attached as ``error.result``.
    """
    names = tuple(plant.contact_geom_ids)
    widths = {"base_pose": len(BASE_POSE_COLUMNS), "contact_force": len(names), "wheel_slip": len(WHEEL_SLIP_COLUMNS)}
    robot = plant.robot
    run = RunStart.checked(
        robot,
        q0,
        eta0,
        duration,
        backend,
        disturbance,
        dt_control,
        dt_plant,
        sensors,
        actuators,
        record_every,
        sum(widths.values()),
    )
    reason = mujoco_reason(backend)
    twin = None
    if backend == "auto" and not isinstance(policy, CompiledController):
        twin, why_not = compile_controller(policy, sync=False)  # the state is written back when the run ends
        if twin is not None:
            policy, reason = twin, f"{reason}; {COMPILED_TWIN}"
        else:
            reason = f"{reason}; the policy runs in Python: {why_not}"
    rec = Recorder(
        robot, run.n_samples, run.sensing is not None, record_every, run.metrics(metrics_start), reason, widths, names
    )
    substeps, dt_plant_, disturbance_torques = run.substeps, run.dt_plant, run.disturbance_torques
    with plant.session():
        plant.reset(run.q, run.eta)
        q, eta = plant.q(), plant.eta()
        reset = getattr(policy, "reset", None)
        if callable(reset):
            reset()

        def advance(t: float, applied: np.ndarray, q_: np.ndarray, eta_: np.ndarray):
            for j in range(substeps):
                plant.step(
                    applied, dt_plant_, None if disturbance_torques is None else disturbance_torques(t + j * dt_plant_)
                )
            plant.refresh()  # the readings at the new state
            return plant.q(), plant.eta()

        def friction_of(eta_: np.ndarray) -> np.ndarray:
            return plant.joint_friction()

        samples = 0  # readings() is called once per sample, in order

        def readings() -> dict[str, np.ndarray] | None:
            """The plant's series at a kept sample (None at one the record drops)."""
            nonlocal samples
            samples += 1
            if (samples - 1) % record_every:
                return None
            return {
                "base_pose": plant.base_pose(),
                "contact_force": plant.contact_normals(),
                "wheel_slip": plant.wheel_slip().ravel(),
            }

        loop = Loop(rec, policy, dt_control, run.sensing, run.actuation, disturbance_torques, progress)
        try:
            result = loop.run(q, eta, advance, friction_of, readings)
        except SimulationError as exc:
            if exc.result is not None:
                exc.result.metadata = {"mujoco_warnings": plant.warnings()}
            raise
        finally:
            if twin is not None:
                twin.write_back()
        result.metadata = {"mujoco_warnings": plant.warnings()}
        return result
