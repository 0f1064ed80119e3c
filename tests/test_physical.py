"""The physical robot's loop: sensors, actuators, friction, the second-order
observer. Properties, not magic numbers."""

import hashlib
import math

import numpy as np
import pinocchio as pin
import pytest

from mobman_pin.control.controller import DecouplingController
from mobman_pin.control.observer import DisturbanceObserver
from mobman_pin.control.references import Circle
from mobman_pin.scenario.experiment import run
from mobman_pin.scenario.files import load_scenario, shipped_scenario
from mobman_pin.sim.actuation import Actuators
from mobman_pin.sim.friction import Friction
from mobman_pin.sim.plant import simulate
from mobman_pin.sim.sensing import Sensors

THETA0 = [-np.pi / 4, np.pi / 4]
EXACT = ["uncertainty.base_mass_scale=1.0", "uncertainty.arm_mass_scale=1.0", "uncertainty.payload=0.0"]

#: sha256 of q, eta, tau, d_hat over the first 2 s of the paper's runs, as the
#: package computed them before sensors, actuators and friction existed
#: (Pinocchio 4.1.0, numpy 2.4.6).
FINGERPRINTS = {
    ("paper_impact", "momentum"): "958dcf4dde63d71e9255fbb6a437fa04184570d9e2772f55bba17ebea26ec22b",
    ("paper_vibratory", "off"): "b13282b502ad11782d2b8733cea435b5cc76cccf48f1f6343b8096f9cd81768f",
}


def start(robot):
    return robot.configuration(6.0, 4.0, np.pi / 2, [0.0, 0.0, *THETA0])


@pytest.mark.parametrize("name, form", list(FINGERPRINTS))
def test_without_sensors_limits_or_friction_results_are_unchanged_to_the_bit(name, form):
    if (pin.__version__, np.__version__) != ("4.1.0", "2.4.6"):
        pytest.skip("the fingerprints were taken with Pinocchio 4.1.0 and numpy 2.4.6")
    scenario = load_scenario(shipped_scenario(name), ["duration=2.0", f"observer.form={form}"])
    assert not scenario.sensors.enabled and not scenario.actuators.active and not scenario.friction.active
    result = run(scenario, backend="python")  # the reference loop, bit for bit
    digest = hashlib.sha256()
    for key in ("q", "eta", "tau", "d_hat"):
        digest.update(np.ascontiguousarray(getattr(result, key)).tobytes())
    assert digest.hexdigest() == FINGERPRINTS[(name, form)]


def free_motion(robot, duration=2.0):
    eta0 = np.array([4.0, -3.0, 1.0, -1.0])
    return simulate(robot, start(robot), eta0, duration, lambda t, q, e: np.zeros(4))


def test_encoder_readings_are_multiples_of_the_step_and_rates_are_bounded(robot):
    truth = free_motion(robot)
    dt = truth.t[1] - truth.t[0]
    sensors = Sensors(enabled=True, counts=2**12)
    model = sensors.model(robot, truth.q[0], truth.eta[0], dt)
    step = 2 * np.pi / 2**12
    true_angles = [model._angles.copy()]
    for q, eta in zip(truth.q[1:], truth.eta[1:]):
        model.measure(q, eta)
        ratio = model.angles / step
        np.testing.assert_allclose(ratio, np.round(ratio), atol=1e-6)
        true_angles.append(model._angles.copy())
        difference = (true_angles[-1] - true_angles[-2]) / dt
        assert np.all(np.abs(model.rates - difference) <= step / dt + 1e-9)
    # the wheels turned through several revolutions and were counted through them
    assert np.abs(true_angles[-1][:2] - true_angles[0][:2]).max() > 2 * np.pi


def test_noise_statistics_and_seeds(robot):
    truth = free_motion(robot, 20.0)
    sigma = 1e-3
    errors = []
    model = Sensors(enabled=True, counts=0, position_noise=sigma, seed=7).model(robot, truth.q[0], truth.eta[0], 1e-3)
    for q, eta in zip(truth.q[1:], truth.eta[1:]):
        model.measure(q, eta)
        errors.append(model.angles - model._angles)
    errors = np.concatenate(errors)
    n = len(errors)
    assert abs(errors.mean()) < 5 * sigma / math.sqrt(n)
    assert abs(errors.std() - sigma) < 5 * sigma / math.sqrt(2 * n)

    def observed(seed):
        s = load_scenario(
            shipped_scenario("physical_impact"), ["duration=0.5", f"sensors.seed={seed}", "sensors.velocity_noise=0.01"]
        )
        return run(s)

    a, b, c = observed(3), observed(3), observed(4)
    assert np.array_equal(a.eta_measured, b.eta_measured) and np.array_equal(a.tau, b.tau)
    assert not np.array_equal(a.eta_measured, c.eta_measured)
    assert a.metadata["scenario"]["sensors"]["seed"] == 3


def test_a_delay_of_n_periods_shows_the_state_n_periods_old(robot):
    n = 3
    seen = []

    def policy(t, q, eta):
        seen.append((q.copy(), eta.copy()))
        return np.zeros(4)

    sensors = Sensors(enabled=True, counts=0, pose="external", delay=n)
    result = simulate(robot, start(robot), np.array([4.0, -3.0, 1.0, -1.0]), 0.5, policy, sensors=sensors)
    angles = np.array([robot.joint_positions(q) for q in result.q])
    for i in range(n + 1, len(seen)):
        q_seen, eta_seen = seen[i]
        np.testing.assert_allclose(robot.base_pose(q_seen), robot.base_pose(result.q[i - n]), atol=1e-12)
        np.testing.assert_allclose(robot.joint_positions(q_seen), angles[i - n], atol=1e-12)
        step = (angles[i - n] - angles[i - n - 1] + np.pi) % (2 * np.pi) - np.pi
        np.testing.assert_allclose(eta_seen, step / 1e-3, atol=1e-9)
    for i in range(n + 1):  # before the first delayed reading: the initial one
        np.testing.assert_allclose(robot.base_pose(seen[i][0]), robot.base_pose(result.q[0]), atol=1e-12)


def test_odometry_follows_the_true_pose(robot):
    """With fine encoders the wheel odometry stays within a millimetre of the
    true pose over 30 s of the paper's task (the plant does not slip)."""
    s = load_scenario(shipped_scenario("paper_impact"), EXACT + ["sensors.enabled=true", "duration=30"])
    result = run(s)
    measured = np.array([result.q_measured[i, :2] for i in range(len(result))])
    drift = np.abs(measured - result.q[:, :2]).max()
    assert drift < 1e-3, drift


def test_applied_torque_never_exceeds_its_limit_and_the_observer_stays_unbiased(robot):
    """Saturated transient, exact model, no disturbance: the observer fed with
    the applied torque estimates nothing; fed with the commanded one it sees
    the saturation as a large disturbance."""
    limits = (6.0, 6.0, 8.0, 5.0)
    estimates = {}
    for torque in ("applied", "commanded"):
        observer = DisturbanceObserver(robot, [20.0, 20.0, 100.0, 100.0], 1e-3)
        controller = DecouplingController(
            robot, Circle(), observer=observer, theta_start=THETA0, observer_torque=torque
        )
        result = simulate(robot, start(robot), np.zeros(4), 3.0, controller, actuators=Actuators(limits=limits))
        assert np.all(np.abs(result.tau) <= np.array(limits) + 1e-12)
        saturated = np.abs(result.tau_commanded) > np.array(limits)
        assert saturated.any(axis=1).mean() > 0.05  # the transient really saturates
        estimates[torque] = np.abs(result.d_hat).max()
    assert estimates["applied"] < 0.05, estimates
    assert estimates["commanded"] > 20 * estimates["applied"] and estimates["commanded"] > 1.0, estimates


def test_the_shipped_physical_scenario_stays_within_the_urdf_limits(robot):
    s = load_scenario(shipped_scenario("physical_impact"), ["duration=4"])
    result = run(s, robot)
    limits = np.array(robot.model.effortLimit)[robot.eta_velocity_indices]
    assert np.all(np.abs(result.tau) <= limits + 1e-12)
    assert np.array_equal(limits, [12.0, 12.0, 20.0, 10.0])


def test_actuator_lag_is_a_first_order_response(robot):
    lag = Actuators(lag=0.01).model(robot, 1e-3)
    out = [lag.apply(np.ones(4))[0] for _ in range(100)]
    t = 1e-3 * np.arange(1, 101)
    np.testing.assert_allclose(out, 1 - np.exp(-t / 0.01), atol=1e-12)


def test_friction_only_dissipates(robot):
    friction = Friction(viscous=(0.02, 0.02, 0.05, 0.05), coulomb=(0.2, 0.2, 0.3, 0.3))
    torque = friction.torque_function(4)
    rng = np.random.default_rng(3)
    for eta in rng.standard_normal((1000, 4)) * rng.choice([1e-4, 1e-2, 1.0, 10.0], (1000, 1)):
        assert eta @ torque(eta) <= 0.0
    result = simulate(
        robot, start(robot), np.array([4.0, -3.0, 1.0, -1.0]), 2.0, lambda t, q, e: np.zeros(4), friction=friction
    )
    power = np.einsum("ij,ij->i", result.friction, result.eta)
    assert np.all(power <= 0.0) and power.min() < -0.1
    # and the robot, left alone, slows down
    start_energy = robot.kinetic_energy(result.q[0], result.eta[0])
    assert robot.kinetic_energy(result.q[-1], result.eta[-1]) < 0.5 * start_energy


def test_friction_grows_pd_error_and_the_observer_removes_it():
    """Exact model, no disturbance: friction takes PD's error from the
    zero-order hold's 0.0007 mm to 12.8 mm; the observer takes it back to
    0.0008 mm (measured; the test asks for factors of 20)."""
    friction = ["friction.viscous=[0.02, 0.02, 0.05, 0.05]", "friction.coulomb=[0.2, 0.2, 0.3, 0.3]"]
    common = EXACT + ["duration=16", "metrics_start=10"]

    def worst(extra):
        m = run(
            load_scenario(shipped_scenario("paper_vibratory"), common + ["disturbance.amplitudes=[0.0, 0.0]"] + extra)
        ).metadata["metrics"]
        return max(m["max_abs_ex"], m["max_abs_ey"])

    pd_clean = worst(["observer.form=off"])
    pd_friction = worst(["observer.form=off"] + friction)
    dob_friction = worst(friction)
    assert pd_friction > 20 * pd_clean, (pd_clean, pd_friction)
    assert dob_friction < pd_friction / 20, (pd_friction, dob_friction)


@pytest.mark.parametrize("order", [1, 2])
def test_observer_step_response_matches_its_transfer_function(robot, order):
    """A constant 1 N m disturbance from t = 0 on the exact model: the
    estimate follows 1 - e^{-l t} (order 1) or 1 - (1 + l t) e^{-l t} (order 2)
    within 3 % of the step, reaches half of it within 3 % of the documented
    time and does not overshoot by more than 3 %."""
    rate = 20.0  # l [1/s]
    observer = DisturbanceObserver(robot, [rate] * 4, 1e-3, order=order)
    controller = DecouplingController(robot, Circle(), observer=observer, theta_start=THETA0)
    result = simulate(robot, start(robot), np.zeros(4), 1.0, controller, disturbance=lambda t: 1.0)
    t = result.t
    expected = 1 - np.exp(-rate * t) if order == 1 else 1 - (1 + rate * t) * np.exp(-rate * t)
    assert np.abs(result.d_hat - expected[:, None]).max() < 0.03
    half = {1: math.log(2) / rate, 2: 1.6783469900166608 / rate}[order]  # 1 - (1 + x) e^-x = 1/2 at x = 1.678...
    for j in range(4):
        crossing = t[np.argmax(result.d_hat[:, j] >= 0.5)]
        assert abs(crossing - half) < 0.03 * half + 1e-3, (j, crossing, half)
    assert result.d_hat.max() < 1.03
