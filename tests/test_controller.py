"""Outputs, decoupling, PD loop and disturbance observer, as closed-loop properties."""

import numpy as np
import pytest
from conftest import check_outputs_against_finite_differences

import mobman_pin as mp
from mobman_pin.control.controller import DecouplingController, PDGains
from mobman_pin.control.observer import DisturbanceObserver, paper_observer_gains
from mobman_pin.control.outputs import DecouplingOutputs, manipulability, optimal_arm_configuration
from mobman_pin.control.references import Circle
from mobman_pin.sim.disturbances import NoDisturbance
from mobman_pin.sim.plant import simulate

THETA0 = np.array([-np.pi / 4, np.pi / 4])


def paper_start(robot):
    return robot.configuration(6.0, 4.0, np.pi / 2, [0.0, 0.0, *THETA0])


@pytest.fixture(scope="module")
def outputs(robot):
    return DecouplingOutputs(robot, THETA0)


def test_optimal_configuration_is_found_numerically(robot, outputs):
    np.testing.assert_allclose(outputs.theta_star, [-np.pi / 4, np.pi / 2], atol=1e-6)
    np.testing.assert_allclose(outputs.o_star, [0.818420, 0.0], atol=1e-6)
    # w = l1 l2 |sin th2| (docs/design.md, section 4), and th* is its maximum
    assert manipulability(robot, outputs.theta_star) == pytest.approx(0.508**2, rel=1e-9)
    assert manipulability(robot, THETA0) == pytest.approx(0.508**2 * np.sin(np.pi / 4), rel=1e-9)
    # the elbow side of the start is kept
    theta_other = optimal_arm_configuration(robot, np.array([0.3, -0.5]))
    np.testing.assert_allclose(theta_other, [0.3, -np.pi / 2], atol=1e-6)


def test_phi_and_phidot_match_finite_differences(robot, outputs):
    """Along q(t) = q exp(t S eta + t^2/2 S etadot): ydot = Phi eta, yddot = Phi etadot + Phidot eta."""
    rng = np.random.default_rng(11)
    for _ in range(10):
        q = robot.configuration(*rng.uniform(-3, 3, 3), [0.0, 0.0, *rng.uniform(-2.5, 2.5, 2)])
        eta, etadot = rng.standard_normal(4), rng.standard_normal(4)
        check_outputs_against_finite_differences(robot, outputs, q, eta, etadot, 1e-7, 2e-6)


def closed_loop(robot, duration, dt=1e-3, observer=None, disturbance=None, plant=None, reference=None):
    controller = DecouplingController(robot, reference or Circle(), observer=observer, theta_start=THETA0)
    plant = plant or robot
    return simulate(
        plant,
        paper_start(plant),
        np.zeros(4),
        duration,
        controller,
        disturbance=disturbance or NoDisturbance(),
        dt_control=dt,
    )


def pd_error_solution(e0, de0, t, kp=100.0, kd=70.0):
    """Solution of e'' + kd e' + kp e = 0 (two real roots for the paper's gains)."""
    s1, s2 = np.roots([1.0, kd, kp])
    c2 = (de0 - s1 * e0) / (s2 - s1)
    c1 = e0 - c2
    return c1[None, :] * np.exp(s1 * t[:, None]) + c2[None, :] * np.exp(s2 * t[:, None])


@pytest.mark.parametrize("dt", [1e-3, 2.5e-4])
def test_exact_model_error_obeys_the_pd_ode(robot, dt):
    """With the exact model and no disturbance the decoupled error is linear.

    The controller holds u over each period, so the sampled loop deviates from
    the continuous ODE by O(dt) relative to the fast mode (68.5 1/s): at dt =
    1 ms the deviation stays below 1 % of the initial error, and it shrinks in
    proportion to dt.
    """
    result = closed_loop(robot, 3.0, dt=dt)
    e = result.y - result.y_des
    ydot0 = DecouplingOutputs(robot, THETA0).evaluate(result.q[0], result.eta[0]).ydot
    de0 = ydot0 - np.array([0.0, 2.0, 0.0, 0.0])  # circle velocity at t = 0
    analytic = pd_error_solution(e[0], de0, result.t)
    deviation = np.abs(e - analytic).max() / np.abs(e[0]).max()
    assert deviation < 1e-2 * (dt / 1e-3), deviation


def test_deviation_from_the_pd_ode_is_first_order_in_dt(robot):
    deviations = []
    for dt in (1e-3, 5e-4):
        result = closed_loop(robot, 1.0, dt=dt)
        e = result.y - result.y_des
        ydot0 = DecouplingOutputs(robot, THETA0).evaluate(result.q[0], result.eta[0]).ydot
        analytic = pd_error_solution(e[0], ydot0 - np.array([0.0, 2.0, 0.0, 0.0]), result.t)
        deviations.append(np.abs(e - analytic).max())
    assert 1.7 < deviations[0] / deviations[1] < 2.3, deviations


def test_arm_settles_into_theta_star_while_platform_tracks(robot):
    result = closed_loop(robot, 12.0)
    theta_end = robot.joint_positions(result.q[-1])[2:]
    np.testing.assert_allclose(theta_end, [-np.pi / 4, np.pi / 2], atol=1e-5)
    assert np.abs(result.y[-1, 2:]).max() < 1e-6  # y2 -> 0
    assert np.abs(result.ee_error[-1]).max() < 1e-5  # and the end effector is on the circle


@pytest.mark.parametrize("form", ["momentum", "literal"])
def test_observer_converges_at_the_rate_L_sets(robot, form):
    """A constant disturbance on every wheel and joint: eps(3/l_i) ~ e^-3 eps(0).

    The robot starts at rest on its target (arm at th*, reference a fixed
    point), so only the disturbance moves it.
    """
    from mobman_pin.control.references import StraightLine

    dt = 1e-3
    gains = np.array([20.0, 10.0, 50.0, 100.0])
    d = np.array([0.3, -0.2, 0.5, -0.4])
    q0 = robot.configuration(6.0, 4.0, np.pi / 2, [0.0, 0.0, -np.pi / 4, np.pi / 2])
    outputs = DecouplingOutputs(robot, THETA0)
    hold = StraightLine(start=tuple(outputs.evaluate(q0, np.zeros(4)).y[:2]), velocity=(0.0, 0.0))
    observer = DisturbanceObserver(robot, gains, dt, form)
    controller = DecouplingController(robot, hold, outputs=outputs, observer=observer)
    result = simulate(robot, q0, np.zeros(4), 0.4, controller, disturbance=lambda t: d, dt_control=dt)
    for i, rate in enumerate(gains):
        k = int(round(3.0 / rate / dt))
        ratio = (d[i] - result.d_hat[k, i]) / d[i]
        assert ratio == pytest.approx(np.exp(-3.0), rel=0.03), (form, i, ratio)


def test_pd_dob_beats_pd_by_five_under_the_default_disturbances(paper_runs):
    for label in ("vibratory", "impact"):
        pd, dob = paper_runs[label]["PD"], paper_runs[label]["PD-DOB"]
        start = 10.0
        worst_pd = np.abs(pd.ee_error[pd.window(start)]).max()
        worst_dob = np.abs(dob.ee_error[dob.window(start)]).max()
        assert worst_dob <= worst_pd / 5, (label, worst_pd, worst_dob)


@pytest.fixture(scope="module")
def paper_runs(robot):
    from mobman_pin.scenario.experiment import run
    from mobman_pin.scenario.files import load_scenario, shipped_scenario
    from mobman_pin.studies.reproduce_runs import controller_variants

    runs = {}
    for label in ("vibratory", "impact"):
        scenario = load_scenario(shipped_scenario(f"paper_{label}"))
        runs[label] = {name: run(s, robot) for name, s in controller_variants(scenario).items()}
    return runs


def test_singular_start_raises_before_any_torque(robot):
    for theta in ([0.3, 0.0], [0.3, np.pi]):
        with pytest.raises(mp.SingularConfigurationError, match="Phi_r") as info:
            DecouplingController(robot, Circle(), theta_start=theta)
        assert info.value.condition_number > 1e6
    outputs = DecouplingOutputs(robot, THETA0)
    folded = robot.configuration(0, 0, 0, [0, 0, 0.2, 1e-9])
    with pytest.raises(mp.SingularConfigurationError, match="condition number"):
        outputs.evaluate(folded, np.zeros(4))


def test_point_on_the_wheel_axle_is_singular(robot):
    """o*_x = 0 (the axle): Phi_v cannot steer y1 sideways (docs/design.md, section 4)."""
    theta_star = [np.pi / 2, np.arccos(-0.1 / 0.508) - np.pi / 2]
    with pytest.raises(mp.SingularConfigurationError, match="Phi_v"):
        DecouplingOutputs(robot, THETA0, theta_star=theta_star)


@pytest.mark.parametrize("gains", [[20, 20, 0, 100], [20, -1, 100, 100], [20, 20, 100], [2000, 20, 100, 100]])
def test_invalid_observer_gains(robot, gains):
    with pytest.raises(mp.ParameterError, match="observer.gains"):
        DisturbanceObserver(robot, gains, 1e-3)


@pytest.mark.parametrize("kp, kd", [(0.0, 70.0), (100.0, -1.0), ("x", 70.0)])
def test_invalid_pd_gains(kp, kd):
    with pytest.raises(mp.ParameterError, match="controller.k"):
        PDGains(kp=kp, kd=kd)


def test_paper_gains_reading():
    np.testing.assert_allclose(paper_observer_gains(1e-3), [20.0, 20.0, 100.0, 100.0])


def test_closed_form_2x2_solve_and_condition_number():
    """The hot path's Cramer solve and closed-form condition number equal
    numpy's, from well conditioned to nearly singular matrices."""
    from mobman_pin.control.controller import solve2
    from mobman_pin.control.outputs import condition_number

    rng = np.random.default_rng(5)
    for scale in (1.0, 1e-3, 1e-6):
        for _ in range(50):
            A = rng.standard_normal((2, 2))
            A[1] = A[0] * rng.uniform(0.5, 2) + scale * rng.standard_normal(2)  # rows nearly parallel
            b = rng.standard_normal(2)
            cond = np.linalg.cond(A)
            assert condition_number(A) == pytest.approx(cond, rel=1e-6 * max(1.0, cond * 1e-10))
            if cond < 1e8:
                np.testing.assert_allclose(solve2(A, b), np.linalg.solve(A, b), rtol=1e-12 * cond, atol=1e-12)
    assert condition_number(np.array([[1.0, 2.0], [2.0, 4.0]])) == np.inf
    assert condition_number(np.eye(2)) == pytest.approx(1.0)
    R = np.array([[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]])
    assert condition_number(R @ np.diag([3.0, 0.5])) == pytest.approx(6.0)


@pytest.fixture(scope="module")
def spatial_arm(tmp_path_factory):
    """The paper platform carrying a three-joint elbow arm (z, y, y axes):
    the outputs use x, y and z of the end effector (a square 3x3 Phi_r)."""
    from conftest import spatial_arm_urdf

    path = spatial_arm_urdf(tmp_path_factory.mktemp("arm"))
    return mp.MobileManipulator.from_urdf(path, arm=["arm_joint_1", "arm_joint_2", "arm_joint_3"])


def test_three_joint_arm_outputs_match_finite_differences(spatial_arm):
    robot = spatial_arm
    theta0 = np.array([0.2, -0.6, 1.2])
    outputs = DecouplingOutputs(robot, theta0)
    assert outputs.p == 5 and outputs.o_star.shape == (3,)
    rng = np.random.default_rng(12)
    for _ in range(10):
        q = robot.configuration(*rng.uniform(-3, 3, 3), [0.0, 0.0, *rng.uniform(-2.5, 2.5, 3)])
        eta, etadot = rng.standard_normal(5), rng.standard_normal(5)
        state = check_outputs_against_finite_differences(robot, outputs, q, eta, etadot, 1e-7, 3e-6)
        assert state.blocks[1].shape == (3, 3)


def test_three_joint_arm_tracks_the_circle(spatial_arm):
    """Exact model: the decoupled loop drives the end effector onto the
    desired path and the arm into th* (z included)."""
    robot = spatial_arm
    theta0 = np.array([0.2, -0.6, 1.2])
    controller = DecouplingController(robot, Circle(), theta_start=theta0)
    q0 = robot.configuration(6.0, 4.0, np.pi / 2, [0.0, 0.0, *theta0])
    result = simulate(robot, q0, np.zeros(5), 12.0, controller)
    late = result.window(10.0)  # the slow pole (1.46 1/s) has taken a 2 m error below 2 um
    assert np.abs(result.ee_error[late]).max() < 1e-5
    assert np.abs(result.y[late] - result.y_des[late]).max() < 1e-5
