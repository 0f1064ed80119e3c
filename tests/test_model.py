"""Loading, constraints and reduced dynamics against independent references."""

import numpy as np
import pytest
from conftest import random_state

import mobman_pin as mp
from mobman_pin.sim.verification import contact_jacobians, kkt_forward_dynamics


def test_paper_robot_numbers_come_from_the_urdf(robot):
    assert robot.wheels.radius == pytest.approx(0.051, abs=1e-12)
    assert robot.wheels.half_track == pytest.approx(0.168, abs=1e-12)
    assert robot.wheels.axle_x == pytest.approx(0.0, abs=1e-12)
    assert robot.joint_names == ("right_wheel_joint", "left_wheel_joint", "arm_joint_1", "arm_joint_2")
    assert robot.k == 4 and robot.model.nv == 7


def test_tiago_loads_with_locked_joints(tiago):
    assert tiago.k == 9 and tiago.model.nv == 12
    assert "head_1_joint" in tiago.locked_joints and "torso_lift_joint" in tiago.locked_joints
    assert tiago.wheels.radius == pytest.approx(0.0985)
    assert np.linalg.norm(tiago.model.gravity.linear) == pytest.approx(9.81)


@pytest.mark.parametrize("name", ["robot", "tiago"])
def test_constraints_annihilate_the_null_space(name, request):
    robot = request.getfixturevalue(name)
    assert np.abs(robot.A @ robot.S).max() < 1e-15
    assert np.linalg.matrix_rank(robot.S) == robot.k
    assert np.linalg.matrix_rank(robot.A) == 3


@pytest.mark.parametrize("name", ["robot", "tiago"])
def test_wheel_contact_points_do_not_slip(name, request):
    """Independent of A: Pinocchio's velocity of each wheel's contact point is zero."""
    robot = request.getfixturevalue(name)
    rng = np.random.default_rng(1)
    for _ in range(10):
        q, eta = random_state(robot, rng)
        v = robot.velocity(eta)
        for contact in contact_jacobians(robot, q):
            assert np.abs(contact @ v).max() < 1e-12


@pytest.mark.parametrize("name", ["robot", "tiago"])
def test_reduced_inertia_is_symmetric_positive_definite(name, request):
    robot = request.getfixturevalue(name)
    rng = np.random.default_rng(2)
    for _ in range(20):
        q, eta = random_state(robot, rng)
        rd = robot.reduced_dynamics(q, eta)
        np.testing.assert_allclose(rd.M, rd.M.T, atol=1e-15)
        assert np.linalg.eigvalsh(rd.M).min() > 0
        np.testing.assert_array_equal(rd.E, np.eye(robot.k))
        np.testing.assert_array_equal(rd.F, np.eye(robot.k))


def test_agrees_with_closed_form_lagrangian(robot):
    """M~ and C~ from Pinocchio equal a sympy Lagrangian derivation to 1e-9."""
    pytest.importorskip("sympy")
    from mobman_pin.sim.verification import lagrangian_reduced_model

    reference = lagrangian_reduced_model()
    rng = np.random.default_rng(3)
    worst_M = worst_C = 0.0
    for _ in range(50):
        q7 = np.concatenate([rng.uniform(-5, 5, 2), rng.uniform(-np.pi, np.pi, 5)])
        eta = 3.0 * rng.standard_normal(4)
        M_ref, C_ref = reference(q7, eta)
        rd = robot.reduced_dynamics(robot.configuration(*q7[:3], q7[3:]), eta)
        worst_M = max(worst_M, np.abs(rd.M - M_ref).max())
        worst_C = max(worst_C, np.abs(rd.C - C_ref).max())
    assert worst_M < 1e-9 and worst_C < 1e-9, (worst_M, worst_C)


@pytest.mark.parametrize("name", ["robot", "tiago"])
def test_forward_dynamics_matches_pinocchio_kkt(name, request):
    robot = request.getfixturevalue(name)
    rng = np.random.default_rng(4)
    worst = 0.0
    for _ in range(20):
        q, eta = random_state(robot, rng)
        tau, d = rng.standard_normal(robot.k), rng.standard_normal(robot.k)
        a_kkt, A = kkt_forward_dynamics(robot, q, eta, tau, d)
        etadot = robot.forward_dynamics(q, eta, tau, d)
        a_reduced = robot.S @ etadot
        scale = max(1.0, np.abs(a_kkt).max())
        worst = max(worst, np.abs(a_kkt - a_reduced).max() / scale)
    assert worst < 1e-9, worst


@pytest.mark.parametrize("name", ["robot", "tiago"])
def test_forward_dynamics_solves_the_projected_model(name, request):
    """The Pinocchio solve inside forward_dynamics equals solve(M~, tau + d - C~)."""
    robot = request.getfixturevalue(name)
    rng = np.random.default_rng(6)
    for _ in range(20):
        q, eta = random_state(robot, rng)
        tau, d = rng.standard_normal(robot.k), rng.standard_normal(robot.k)
        rd = robot.reduced_dynamics(q, eta)
        expected = np.linalg.solve(rd.M, rd.E @ tau + rd.F @ d - rd.C)
        np.testing.assert_allclose(robot.forward_dynamics(q, eta, tau, d), expected, rtol=1e-9, atol=1e-9)


def test_configuration_round_trip(robot, tiago):
    rng = np.random.default_rng(5)
    for r in (robot, tiago):
        pose = np.array([1.0, -2.0, 2.5])
        joints = rng.uniform(-3.0, 3.0, r.k)
        q = r.configuration(*pose, joints)
        np.testing.assert_allclose(r.base_pose(q), pose, atol=1e-14)
        np.testing.assert_allclose(r.joint_positions(q), joints, atol=1e-14)


def test_a_rotation_that_is_not_a_unit_pair_is_refused(robot):
    """(cos, sin) = (2, 0) would move the base twice as far: refused at every boundary."""
    from mobman_pin.sim.plant import simulate

    q = robot.configuration(1.0, 2.0, 0.0, [0.0, 0.0, 0.1, 0.2])
    q[2:4] = [2.0, 0.0]
    for call in (
        lambda: robot.check_state(q, np.zeros(4)),
        lambda: robot.end_effector_position(q),
        lambda: robot.reduced_dynamics(q, np.zeros(4)),
        lambda: simulate(robot, q, np.zeros(4), 0.1, lambda t, q_, e: np.zeros(4)),
    ):
        with pytest.raises(mp.ConfigurationError, match=r"root_joint \(cos, sin\) = \(2, 0\), norm 2"):
            call()
    q[2:4] = [np.cos(0.3), np.sin(0.3)]
    q[2] += 1e-9  # rounding in a user's own (cos, sin) is within the tolerance
    robot.check_state(q, np.zeros(4))


def test_a_continuous_wheel_that_is_not_a_unit_pair_is_refused(tiago):
    q = tiago.configuration(0.0, 0.0, 0.0, np.zeros(tiago.k))
    joint = tiago.model.joints[tiago.model.getJointId("wheel_right_joint")]
    q[joint.idx_q] = 3.0
    with pytest.raises(mp.ConfigurationError, match="wheel_right_joint"):
        tiago.check_state(q, np.zeros(tiago.k))


@pytest.mark.parametrize("name", ["robot", "tiago"])
def test_the_python_plants_kkt_solve_and_the_cores_cholesky_agree(name, request):
    """The one quantity the two loops compute by different algorithms in
    the plant (docs/design.md, section 15): etadot from Pinocchio's
    constrained (KKT) Cholesky in Python, from a Cholesky of M~ in the core.
    The difference is bounded here, at random states and torques: 1e-12
    relative (measured 1.1e-13 on the paper robot, 3.9e-14 on TIAGo)."""
    robot = request.getfixturevalue(name)
    rng = np.random.default_rng(3)
    for _ in range(50):
        q, eta = random_state(robot, rng, speed=3.0)
        tau = 10.0 * rng.standard_normal(robot.k)
        rd = robot.reduced_dynamics(q, eta)
        lower = np.linalg.cholesky(rd.M)
        cholesky = np.linalg.solve(lower.T, np.linalg.solve(lower, tau - rd.C))
        kkt = robot.forward_dynamics(q, eta, tau)
        assert np.max(np.abs(kkt - cholesky)) <= 1e-12 * np.max(np.abs(cholesky))
