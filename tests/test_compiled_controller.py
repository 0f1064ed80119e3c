"""The compiled decoupling controller as a policy of the Python loop
(mobman_pin/sim/compiled_policy.py): simulate(..., backend="python") with
``compiled_policy(controller)`` as the policy is the run with the
controller itself to 1e-10 on every series, feature by feature and on
drawn scenarios (tests/strategies.py), and leaves the controller in the
same state; the MuJoCo loop takes it unchanged, with the same run; a
controller without a twin gets none, with the reason.

MOBMAN_PIN_CONTROLLER_EXAMPLES sets the number of drawn scenarios (8); the
draws are derandomized.
"""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from strategies import HALF_SINE, TIAGO_NEAR_SINGULAR_ARM, scenario_of, scenarios
from twins import needs_mujoco, relative_differences, require_core

from mobman_pin.control.controller import DecouplingController
from mobman_pin.control.references import Circle
from mobman_pin.exceptions import ConfigurationError, MobmanError, SimulationError, SingularConfigurationError
from mobman_pin.scenario.experiment import build
from mobman_pin.scenario.files import load_scenario, shipped_scenario, with_values
from mobman_pin.sim.compiled_policy import CompiledController, compile_controller, compiled_policy
from mobman_pin.sim.plant import simulate

require_core()

TOLERANCE = 1e-10
EXAMPLES = int(os.environ.get("MOBMAN_PIN_CONTROLLER_EXAMPLES", "8"))


def controller_state(controller) -> list:
    """Everything a run leaves in a controller: held torque, damped count, the observer's state."""
    tau, damped = controller.state()
    state = [tau, damped]
    if controller.observer is not None:
        state += list(controller.observer.state())
    return state


def assert_same_state(python, compiled):
    assert len(python) == len(compiled)
    assert python[1] == compiled[1], "damped samples"
    for a, b in zip(python[:1] + python[2:], compiled[:1] + compiled[2:]):
        assert (a is None) == (b is None)
        if a is not None:
            assert np.max(np.abs(a - b)) <= TOLERANCE * max(1.0, float(np.max(np.abs(a))))


def run_loop(scenario, robot, compiled: bool, adjust=None):
    """(result or error, the controller's state afterwards) of the scenario
    in the Python loop, under the controller or its compiled twin."""
    setup = build(scenario, robot)
    if adjust is not None:
        adjust(setup.controller)
    policy = compiled_policy(setup.controller) if compiled else setup.controller
    assert policy is not None, compile_controller(setup.controller)[1]
    timing = scenario.timing
    try:
        outcome = simulate(
            setup.plant,
            setup.q0,
            setup.eta0,
            timing.duration,
            policy,
            disturbance=setup.disturbance,
            dt_control=timing.dt_control,
            dt_plant=timing.dt_plant,
            sensors=scenario.sensors,
            actuators=scenario.actuators,
            friction=scenario.friction,
            backend="python",
        )
    except MobmanError as exc:
        outcome = exc
    return outcome, controller_state(setup.controller)


def assert_parity(scenario, robots, adjust=None):
    """Both policies run the scenario the same way in the Python loop and
    leave the controller in the same state; returns the two results (None
    when both failed without one) and the state."""
    robot = robots[scenario.robot.urdf]
    (python, python_state), (compiled, compiled_state) = (
        run_loop(scenario, robot, compiled, adjust) for compiled in (False, True)
    )
    failed = [isinstance(o, Exception) for o in (python, compiled)]
    if any(failed):
        assert all(failed), f"only one failed: python {python!r}, compiled {compiled!r}"
        assert (type(python), str(python)) == (type(compiled), str(compiled))
        python, compiled = getattr(python, "result", None), getattr(compiled, "result", None)
        assert (python is None) == (compiled is None)
        if python is None:
            return None, None, python_state
    assert (python.backend, compiled.backend) == ("python", "python")
    assert (python.message, python.partial, len(python)) == (compiled.message, compiled.partial, len(compiled))
    worst = relative_differences(python, compiled)
    assert max(worst.values()) < TOLERANCE, {k: f"{v:.2e}" for k, v in worst.items()}
    assert_same_state(python_state, compiled_state)
    return python, compiled, python_state


NOISY = {
    "enabled": True,
    "counts": 0,
    "velocity_cutoff": 100.0,
    "delay": 1,
    "position_noise": 1e-4,
    "velocity_noise": 1e-3,
    "seed": 5,
}
FEATURES = {
    "PD": ("paper", {"observer.form": "off", **HALF_SINE}),
    "PD-DOB, momentum, order 1": ("paper", HALF_SINE),
    "PD-DOB, momentum, order 2": ("paper", {"observer.order": 2, **HALF_SINE}),
    "PD-DOB, literal, order 1": ("paper", {"observer.form": "literal", **HALF_SINE}),
    "PD-DOB, literal, order 2": ("paper", {"observer.form": "literal", "observer.order": 2, **HALF_SINE}),
    "planar arm, circle in xy": (
        "paper",
        {"arm_reference": {"kind": "circle", "radius": 0.05, "plane": "xy", "angular_rate": 2.0}},
    ),
    "figure eight": (
        "paper",
        {"reference": {"kind": "figure_eight", "center": [5.5, 3.5], "size": 1.5, "angular_rate": 0.5}},
    ),
    "line": ("paper", {"reference": {"kind": "line", "start": [5.5, 3.5], "velocity": [0.3, -0.2]}}),
    "square 3-joint arm": ("spatial", HALF_SINE),
    "square 3-joint arm, circle in xz": (
        "spatial",
        {"arm_reference": {"kind": "circle", "radius": 0.05, "plane": "xz", "angular_rate": 2.0}},
    ),
    "square 3-joint arm, circle in yz": (
        "spatial",
        {"arm_reference": {"kind": "circle", "radius": 0.05, "plane": "yz", "angular_rate": 2.0}},
    ),
    "TIAGo position, circle in xz": ("tiago", {"arm_reference": {"kind": "circle", "radius": 0.05, "plane": "xz"}}),
    "TIAGo pose, circle in yz": (
        "tiago",
        {"task.output": "pose", "arm_reference": {"kind": "circle", "radius": 0.05, "plane": "yz"}},
    ),
    "TIAGo, damping on at every sample, literal observer": (
        "tiago",
        {"redundancy.singular_condition": 1.5, "redundancy.damping": 0.1, "observer.form": "literal"},
    ),
    "noisy sensors, lag, limits, friction": (
        "paper",
        {
            "sensors": NOISY,
            "actuators": {"limits": [3.0, 3.0, 2.0, 2.0], "lag": 0.002},
            "friction": {"viscous": 0.05, "coulomb": 0.2},
            "observer.order": 2,
            **HALF_SINE,
        },
    ),
    "TIAGo with noisy sensors and an external pose": (
        "tiago",
        {"sensors": {**NOISY, "pose": "external", "pose_noise": [1e-3, 1e-3, 1e-3]}, "dt_plant": 0.0005},
    ),
}


@pytest.mark.parametrize("feature", list(FEATURES))
def test_each_feature_agrees(feature, robots, spatial_arm_file):
    kind, values = FEATURES[feature]
    python, _, _ = assert_parity(scenario_of(kind, spatial_arm_file, **values), robots)
    assert python is not None and python.message == "completed"


@pytest.mark.parametrize("torque", ["applied", "commanded"])
def test_the_observer_takes_the_applied_or_the_commanded_torque_alike(torque, robots, spatial_arm_file):
    """observe_applied both ways, under saturation, where the two differ."""
    scenario = scenario_of("paper", spatial_arm_file, **{"actuators": {"limits": [2.0, 2.0, 1.5, 1.5]}, **HALF_SINE})

    def adjust(controller):
        controller.observer_torque = torque

    python, _, _ = assert_parity(scenario, robots, adjust)
    saturated = np.abs(python.tau_commanded - python.tau).max()
    assert saturated > 0.1, saturated


def test_the_damped_inverse_switches_on_near_a_singularity_alike(robots, spatial_arm_file):
    scenario = scenario_of(
        "tiago", spatial_arm_file, **{"task.output": "pose", "initial.arm": list(TIAGO_NEAR_SINGULAR_ARM)}
    )
    python, _, state = assert_parity(scenario, robots)
    assert 0 < state[1] < len(python), state[1]


@settings(
    max_examples=EXAMPLES,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(data=st.data())
def test_drawn_scenarios_agree(data, robots, spatial_arm_file):
    scenario = data.draw(scenarios(str(spatial_arm_file), max_samples=150), label="scenario")
    assert_parity(scenario, robots)


# ------------------------------------------------------- the policy itself
@pytest.fixture
def paper_setup(robot, spatial_arm_file):
    return build(scenario_of("paper", spatial_arm_file, **HALF_SINE), robot)


def test_one_controller_run_twice_gives_the_same_run_either_way(paper_setup):
    setup = paper_setup
    policy = compiled_policy(setup.controller)
    runs = [
        simulate(setup.plant, setup.q0, setup.eta0, 0.1, p, disturbance=setup.disturbance, backend="python")
        for p in (policy, setup.controller, policy)
    ]
    assert np.array_equal(runs[0].tau, runs[2].tau)
    assert max(relative_differences(runs[0], runs[1]).values()) < TOLERANCE


def test_it_takes_over_the_controllers_state_and_hands_it_back(paper_setup):
    """Half of a sequence of samples with the Python controller, the rest
    with the compiled one built then: the torques and the state at the end
    are those of the Python controller throughout."""
    controller = paper_setup.controller
    robot = controller.robot
    rng = np.random.default_rng(3)
    states = [
        (i * 1e-3, robot.configuration(5.0 + 0.01 * i, 3.0, 0.1, [0.0, 0.0, -0.7 + 0.01 * i, 1.5]), rng.normal(size=4))
        for i in range(40)
    ]

    def drive(policy, samples, torques):
        for t, q, eta in samples:
            torques.append(policy(t, q, eta).tau)
            policy.observe_applied(0.5 * torques[-1])

    controller.reset()
    python: list = []
    drive(controller, states, python)
    expected = controller_state(controller)
    controller.reset()
    mixed: list = []
    drive(controller, states[:20], mixed)
    drive(compiled_policy(controller), states[20:], mixed)
    assert np.max(np.abs(np.array(python) - np.array(mixed))) < TOLERANCE * np.max(np.abs(python))
    assert_same_state(expected, controller_state(controller))


def test_each_step_holds_arrays_of_its_own(paper_setup):
    setup = paper_setup
    policy = compiled_policy(setup.controller)
    first = policy(0.0, setup.q0, setup.eta0)
    kept = first.tau.copy()
    second = policy(1e-3, setup.q0, setup.eta0)
    assert np.array_equal(first.tau, kept) and second.tau is not first.tau
    assert first.d_hat is not None and first.ee_des.shape == (3,)


def test_a_controller_without_a_twin_gets_none_with_the_reason(paper_setup):
    setup = paper_setup
    controller = setup.controller

    class Mine(DecouplingController):
        pass

    class MyCircle(Circle):
        pass

    sub = Mine(controller.robot, controller.reference, outputs=controller.outputs)
    assert compiled_policy(sub) is None
    assert "Mine has no twin" in compile_controller(sub)[1]
    own = DecouplingController(
        controller.robot, MyCircle(center=(5.0, 3.0), radius=1.0), outputs=controller.outputs, observer=None
    )
    policy, why = compile_controller(own)
    assert policy is None and why.startswith("the reference ") and "MyCircle" in why
    assert compile_controller(lambda t, q, eta: np.zeros(4))[1].startswith("the policy ")
    assert isinstance(compiled_policy(controller), CompiledController)


def test_a_wrong_state_is_one_clear_error(paper_setup):
    policy = compiled_policy(paper_setup.controller)
    with pytest.raises(ConfigurationError, match=r"got q of shape \(3,\)") as info:
        policy(0.0, np.zeros(3), paper_setup.eta0)
    assert "\n" not in str(info.value)
    with pytest.raises(ConfigurationError, match="applied torque"):
        policy.observe_applied(np.zeros(5))


@pytest.mark.parametrize("where", ["q", "eta"])
def test_a_non_finite_state_is_refused_and_nothing_is_written_back(paper_setup, where):
    """A NaN in q or eta: one SimulationError naming it, before the twin
    steps; the twin and the Python controller keep their state (the next
    sample is the one a run without the bad call gives)."""
    setup = paper_setup
    policy = compiled_policy(setup.controller)
    policy(0.0, setup.q0, setup.eta0)
    before = controller_state(setup.controller)
    q, eta = setup.q0.copy(), setup.eta0.copy()
    (q if where == "q" else eta)[2] = np.nan
    with pytest.raises(SimulationError, match=rf"non-finite {where} at t = 0.001 s") as info:
        policy(1e-3, q, eta)
    assert info.value.quantity == where and "\n" not in str(info.value)
    after = controller_state(setup.controller)
    assert_same_state(before, after)
    assert all(np.all(np.isfinite(a)) for a in after if a is not None and not isinstance(a, int))
    expected = compiled_policy(setup.controller)  # from the state the bad call must have left alone
    tau, fresh = policy(1e-3, setup.q0, setup.eta0).tau, expected(1e-3, setup.q0, setup.eta0).tau
    assert np.max(np.abs(tau - fresh)) <= TOLERANCE * np.max(np.abs(tau))


@pytest.mark.parametrize("kp", [5.0, np.array([1.0, 2.0, 3.0]), np.ones((4, 1)), np.array([1.0, np.inf, 1.0, 1.0])])
def test_gains_the_twin_cannot_take_are_named_with_their_value(paper_setup, kp):
    controller = paper_setup.controller
    controller.kp = kp
    policy, why = compile_controller(controller)
    assert policy is None and compiled_policy(controller) is None
    value = kp.tolist() if isinstance(kp, np.ndarray) else kp
    assert why == f"controller.kp = {value!r}: the compiled twin takes 4 finite gains, one per output"


def test_a_singular_square_arm_fails_as_in_python(paper_setup):
    """The planar arm stretched out (theta2 = 0): Phi_r is singular."""
    setup = paper_setup
    robot = setup.controller.robot
    q = robot.configuration(5.0, 3.0, 0.0, [0.0, 0.0, 0.3, 0.0])
    eta = np.zeros(robot.k)
    errors = []
    for policy in (setup.controller, compiled_policy(setup.controller)):
        with pytest.raises(SingularConfigurationError) as info:
            policy(0.0, q, eta)
        errors.append(str(info.value))
    prefix = "decoupling matrix Phi_r is singular at arm angles [0.3 0. ]"
    assert all(e.startswith(prefix) for e in errors), errors


def test_without_sync_the_state_is_written_back_on_demand(paper_setup):
    setup = paper_setup
    run = {"disturbance": setup.disturbance, "backend": "python"}
    synced = compiled_policy(setup.controller)
    simulate(setup.plant, setup.q0, setup.eta0, 0.1, synced, **run)
    expected = controller_state(setup.controller)
    policy = compiled_policy(setup.controller, sync=False)
    assert policy is not None and not policy.sync
    simulate(setup.plant, setup.q0, setup.eta0, 0.1, policy, **run)
    reset = controller_state(setup.controller)  # simulate's reset, nothing since
    assert reset[1] == 0 and not np.any(reset[0]) and reset[-1] is None
    policy.write_back()
    assert_same_state(expected, controller_state(setup.controller))


@needs_mujoco
def test_the_mujoco_loop_takes_it_unchanged(robot):
    """The MuJoCo loop with the compiled policy is its run with the Python
    controller, from a warm start on a slow circle (the paper's own start
    loses traction on MuJoCo, and its contacts then amplify rounding)."""
    from mobman_pin.mujoco.loop import simulate_mujoco
    from mobman_pin.mujoco.plant import MujocoPlant
    from mobman_pin.scenario.experiment import warm_start

    shipped = with_values(load_scenario(shipped_scenario("paper_impact")), {"reference.angular_rate": 0.25})
    scenario, theta_star = warm_start(shipped, robot, 10.0)
    setup = build(scenario, robot, theta_star)
    plant = MujocoPlant(setup.plant, friction=0.8)
    python = simulate_mujoco(
        plant, setup.q0, setup.eta0, 1.0, setup.controller, disturbance=setup.disturbance, backend="python"
    )
    after_python = controller_state(setup.controller)
    compiled = simulate_mujoco(
        plant,
        setup.q0,
        setup.eta0,
        1.0,
        compiled_policy(setup.controller),
        disturbance=setup.disturbance,
        backend="python",
    )
    assert python.message == compiled.message == "completed"
    worst = relative_differences(python, compiled)
    assert max(worst.values()) < TOLERANCE, {k: f"{v:.2e}" for k, v in worst.items()}
    # under auto the loop builds the twin unsynced: the controller gets its state when the run ends
    auto = simulate_mujoco(plant, setup.q0, setup.eta0, 1.0, setup.controller, disturbance=setup.disturbance)
    assert "compiled twin" in auto.backend_reason and np.array_equal(auto.tau, compiled.tau)
    assert_same_state(after_python, controller_state(setup.controller))
