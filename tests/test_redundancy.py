"""Redundant arms: outputs for any arm, the dynamically consistent inverse,
the posture in the null space, TIAGo under control."""

import numpy as np
import pytest
from conftest import check_outputs_against_finite_differences

import mobman_pin as mp
from mobman_pin.control.controller import DecouplingController, PDGains, Redundancy, dynamically_consistent_inverse
from mobman_pin.control.outputs import DecouplingOutputs, arm_limits, manipulability
from mobman_pin.control.references import ArmCircle, Circle
from mobman_pin.sim.plant import simulate

TIAGO_START = np.array([1.0, 0.0, -1.0, 1.5, 0.0, 0.5, 0.0])


@pytest.fixture(scope="module", params=["position", "pose"])
def tiago_outputs(request, tiago):
    return DecouplingOutputs(tiago, TIAGO_START, kind=request.param)


def tiago_state(robot, rng, spread=0.4):
    lower, upper = arm_limits(robot)
    theta = np.clip(TIAGO_START + spread * rng.standard_normal(7), lower + 0.05, upper - 0.05)
    q = robot.configuration(*rng.uniform([-3, -3, -np.pi], [3, 3, np.pi]), [*rng.uniform(-3, 3, 2), *theta])
    return q, 0.5 * rng.standard_normal(robot.k)


def test_th_star_lies_within_the_limits_and_raises_manipulability(tiago, tiago_outputs):
    lower, upper = arm_limits(tiago)
    th = tiago_outputs.theta_star
    assert np.all(th >= lower) and np.all(th <= upper)
    kind = tiago_outputs.kind
    assert manipulability(tiago, th, kind) > manipulability(tiago, TIAGO_START, kind)
    assert tiago_outputs.o_star[0] > 0.3  # ahead of the axle: Phi_v is regular
    assert tiago_outputs.p == 2 + {"position": 3, "pose": 6}[kind] and not tiago_outputs.square


def test_phi_and_phidot_match_finite_differences_for_pose_outputs(tiago, tiago_outputs):
    """Along q(t) = q exp(t S eta + t^2/2 S etadot): ydot = Phi eta and
    yddot = Phi etadot + Phidot eta, orientation rows included."""
    rng = np.random.default_rng(21)
    for _ in range(8):
        q, eta = tiago_state(tiago, rng)
        check_outputs_against_finite_differences(tiago, tiago_outputs, q, eta, rng.standard_normal(tiago.k), 2e-7, 5e-6)


def test_the_null_space_projector(tiago, tiago_outputs):
    rng = np.random.default_rng(22)
    for _ in range(10):
        q, eta = tiago_state(tiago, rng)
        Phi = tiago_outputs.evaluate(q, eta, check=False).Phi
        M = tiago.reduced_dynamics(q, eta).M
        Phi_sharp, N = dynamically_consistent_inverse(Phi, M)
        np.testing.assert_allclose(N @ Phi_sharp, 0.0, atol=1e-12)
        np.testing.assert_allclose(Phi @ N, 0.0, atol=1e-12)
        np.testing.assert_allclose(Phi @ Phi_sharp, np.eye(len(Phi)), atol=1e-12)
        # dynamically consistent: a null-space acceleration exerts no task force, N^T-weighted
        np.testing.assert_allclose(Phi_sharp.T @ M @ N, 0.0, atol=1e-10)


def _output_acceleration_error(robot, outputs, controller, q, eta, t=0.7):
    step = controller.compute(t, q, eta)
    etadot = robot.forward_dynamics(q, eta, step.tau)
    state = outputs.evaluate(q, eta, check=False)
    yd, yd_dot, yd_ddot = controller.desired(t)
    zeta = yd_ddot - controller.kd * (state.ydot - yd_dot) - controller.kp * (state.y - yd)
    return np.abs(state.Phi @ etadot + state.phidot_eta - zeta).max() / max(1.0, np.abs(zeta).max())


@pytest.mark.parametrize("posture_kp, posture_kd", [(0.0, 0.0), (25.0, 10.0), (400.0, 60.0)])
def test_commanded_torque_produces_zeta_for_any_posture_gain(tiago, tiago_outputs, posture_kp, posture_kd):
    """Exact model: forward dynamics of the commanded torque give exactly the
    output acceleration zeta, whatever the posture does (it acts in the null
    space), with position and with pose outputs."""
    rng = np.random.default_rng(23)
    redundancy = Redundancy(
        posture_kp=posture_kp, posture_kd=posture_kd, posture=tuple(rng.uniform(-0.5, 0.5, 7) + TIAGO_START)
    )
    controller = DecouplingController(
        tiago, Circle(), outputs=tiago_outputs, redundancy=redundancy, arm_reference=ArmCircle(radius=0.05)
    )
    checked = 0
    for _ in range(12):
        q, eta = tiago_state(tiago, rng)
        if mp.control.outputs.condition_number(tiago_outputs.evaluate(q, eta, check=False).blocks[1]) > 1e3:
            continue  # damped there, by design
        assert _output_acceleration_error(tiago, tiago_outputs, controller, q, eta) < 1e-9
        checked += 1
    assert checked >= 8 and controller.damped_samples == 0


def test_commanded_torque_produces_zeta_on_the_paper_robot(robot):
    outputs = DecouplingOutputs(robot, np.array([-np.pi / 4, np.pi / 4]))
    controller = DecouplingController(robot, Circle(), outputs=outputs)
    rng = np.random.default_rng(24)
    for _ in range(10):
        q = robot.configuration(*rng.uniform(-3, 3, 3), [*rng.uniform(-3, 3, 2), *rng.uniform(0.3, 2.8, 2)])
        assert _output_acceleration_error(robot, outputs, controller, q, rng.standard_normal(4)) < 1e-9


def pd_error_solution(e0, de0, t, kp=100.0, kd=70.0):
    s1, s2 = np.roots([1.0, kd, kp])
    c2 = (de0 - s1 * e0) / (s2 - s1)
    return (e0 - c2)[None, :] * np.exp(s1 * t[:, None]) + c2[None, :] * np.exp(s2 * t[:, None])


def test_tiago_task_error_obeys_the_pd_ode_up_to_the_hold(tiago):
    """Exact model, no disturbance: e = y - yd follows e'' + Kd e' + Kp e = 0;
    the deviation is the zero-order hold's, and halves with the period."""
    deviations = []
    for dt in (1e-3, 5e-4):
        controller = DecouplingController(
            tiago,
            Circle(center=(3.6, 3.6), radius=2.4, angular_rate=0.25),
            theta_start=TIAGO_START,
            arm_reference=ArmCircle(radius=0.05),
        )
        q0 = tiago.configuration(7.2, 4.8, np.pi / 2, [0.0, 0.0, *TIAGO_START])
        result = simulate(tiago, q0, np.zeros(tiago.k), 1.5, controller, dt_control=dt)
        e = result.y - result.y_des
        # the robot starts at rest, so e'(0) = Phi eta0 - yd'(0) = -yd'(0)
        reference = pd_error_solution(e[0], -controller.desired(0.0)[1], result.t)
        deviations.append(np.abs(e - reference).max() / np.abs(e[0]).max())
    assert deviations[0] < 0.02, deviations
    assert 1.6 < deviations[0] / deviations[1] < 2.4, deviations


@pytest.fixture(scope="module")
def tiago_runs():
    from mobman_pin.scenario.experiment import run
    from mobman_pin.scenario.files import load_scenario, shipped_scenario
    from mobman_pin.studies.reproduce_runs import controller_variants

    scenario = load_scenario(shipped_scenario("tiago_circle"))
    robot = scenario.robot.load()
    return robot, {name: run(s, robot) for name, s in controller_variants(scenario).items()}


def test_the_shipped_tiago_scenario_never_crosses_a_joint_limit(tiago_runs):
    robot, runs = tiago_runs
    lower, upper = arm_limits(robot)
    for name, result in runs.items():
        angles = np.array([robot.joint_positions(q)[2:] for q in result.q])
        assert np.all(angles > lower) and np.all(angles < upper), name
        assert not result.partial
    th_star = np.array(runs["PD-DOB"].metadata["theta_star"])
    assert np.all(th_star >= lower) and np.all(th_star <= upper)


def test_pd_dob_beats_pd_on_tiago(tiago_runs):
    _, runs = tiago_runs
    worst = {name: np.abs(r.ee_error[r.window(10.0)]).max() for name, r in runs.items()}
    assert worst["PD-DOB"] < worst["PD"] / 20, worst


def test_bad_redundant_inputs_are_clear(tiago, robot):
    with pytest.raises(mp.ConfigurationError, match="not downstream of the arm joint"):
        DecouplingOutputs(
            tiago.__class__.from_urdf(
                mp.tiago_urdf(),
                wheels=("wheel_right_joint", "wheel_left_joint"),
                arm=[f"arm_{i}_joint" for i in range(1, 8)],
                end_effector="head_2_link",
            ),
            TIAGO_START,
        )
    with pytest.raises(mp.ConfigurationError, match="pose output .* at least 6 joints"):
        DecouplingOutputs(robot, np.array([-np.pi / 4, np.pi / 4]), kind="pose")
    with pytest.raises(mp.ParameterError, match=r"redundancy.posture .*expected 7 numbers"):
        DecouplingController(tiago, Circle(), theta_start=TIAGO_START, redundancy=Redundancy(posture=(0.1, 0.2)))
    with pytest.raises(mp.ConfigurationError, match="leave the URDF's limits at arm_2_joint"):
        DecouplingOutputs(tiago, np.array([1.0, 2.0, -1.0, 1.5, 0.0, 0.5, 0.0]))
    with pytest.raises(mp.ParameterError, match="controller.kp"):
        DecouplingController(tiago, Circle(), theta_start=TIAGO_START, gains=PDGains(kp=(1.0,) * 9))


def test_scenario_errors_for_redundant_setups():
    from mobman_pin.exceptions import ScenarioError
    from mobman_pin.scenario.files import scenario_from_table

    with pytest.raises(ScenarioError, match="task.output = 'pose'.*at least 6 joints"):
        scenario_from_table({"task": {"output": "pose"}})
    with pytest.raises(ScenarioError, match="arm_reference.plane = 'yz'.*lacks"):
        scenario_from_table({"arm_reference": {"kind": "circle", "plane": "yz"}})
    with pytest.raises(ScenarioError, match="redundancy.posture .*expected 2 numbers"):
        scenario_from_table({"redundancy": {"posture": [0.1]}})


def test_the_fast_condition_check_agrees_with_the_svd():
    from mobman_pin.control.outputs import condition_number, exceeds_condition

    rng = np.random.default_rng(25)
    for rows, cols in ((3, 7), (6, 7), (2, 2), (3, 3)):
        for scale in (1.0, 1e-2, 1e-4):
            for _ in range(30):
                J = rng.standard_normal((rows, cols))
                J[-1] = J[0] + scale * rng.standard_normal(cols)  # nearly dependent rows
                for limit in (10.0, 1e3):
                    assert exceeds_condition(J, limit) == (condition_number(J) > limit)


def test_the_limit_push_is_zero_on_joints_without_limits(tiago, monkeypatch):
    """A continuous arm joint has no limits (-inf, inf): its margins stay
    infinite and its limit term zero, instead of inf - inf = NaN."""
    import mobman_pin.control.controller as controller_module

    lower, upper = arm_limits(tiago)
    lower[3], upper[3] = -np.inf, np.inf
    monkeypatch.setattr(controller_module, "arm_limits", lambda robot: (lower, upper))
    controller = DecouplingController(tiago, Circle(), theta_start=TIAGO_START)
    assert controller._limit_low[3] == -np.inf and controller._limit_high[3] == np.inf
    assert np.all(np.isfinite(np.delete(controller._limit_low, 3)))
    q = tiago.configuration(0.0, 0.0, 0.0, [0.0, 0.0, *TIAGO_START])
    u0 = controller.posture_acceleration(q, np.zeros(tiago.k))
    assert np.all(np.isfinite(u0))
