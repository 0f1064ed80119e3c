"""The integrator and the simulation loop: conservation laws, constraints, order."""

import numpy as np
import pytest

from mobman_pin.exceptions import ParameterError
from mobman_pin.sim.plant import simulate
from mobman_pin.sim.verification import (
    contact_jacobians,
    convergence_orders,
    lateral_slip,
    power_balance,
    rolling_residual,
)

ETA0 = np.array([3.0, 1.0, 0.5, -1.0])


def free(t, q, eta):
    return np.zeros(len(eta))


def start(robot):
    return robot.configuration(6.0, 4.0, np.pi / 2, [0.0, 0.0, -np.pi / 4, np.pi / 4])


def test_free_motion_conserves_kinetic_energy(robot):
    """Rolling constraints do no work: T stays constant for 10 s of free motion."""
    result = simulate(robot, start(robot), ETA0, 10.0, free, dt_control=1e-3)
    energy = np.array([robot.kinetic_energy(q, e) for q, e in zip(result.q, result.eta)])
    drift = np.abs(energy - energy[0]).max() / energy[0]
    assert drift < 1e-10, drift  # measured 1.7e-12 at h = 1 ms


@pytest.mark.parametrize("name", ["robot", "tiago"])
def test_power_balance_with_torques(name, request):
    """d/dt (T + V) = eta^T tau: the work of the torques, integrated, matches."""
    mismatch, work = power_balance(request.getfixturevalue(name))
    assert work > 0.1 and mismatch < 1e-6 * max(1.0, work), (mismatch, work)


def test_wheel_contact_points_do_not_move(robot):
    """The contact points' velocity from Pinocchio's Jacobians of the full
    model, along a run: zero to rounding."""
    result = simulate(robot, start(robot), ETA0, 2.0, free)
    residual = rolling_residual(robot, result)
    assert residual.shape == (len(result), 2, 2) and np.abs(residual).max() < 1e-12, np.abs(residual).max()
    # the check sees a slip: the same Jacobians on a velocity off the null space
    v = robot.velocity(ETA0)
    v[1] += 0.01
    assert np.abs(contact_jacobians(robot, result.q[0])[0] @ v).max() > 1e-3


def test_no_lateral_slip_along_a_trajectory(robot):
    result = simulate(robot, start(robot), ETA0, 5.0, free)
    lateral, forward = lateral_slip(robot, result)
    # central differences are exact to O(h^2): 1e-6 m/s against speeds of 0.1 m/s
    assert lateral.max() < 1e-6, lateral.max()
    assert forward.max() > 0.05
    # and the pose really moved on the manifold: the heading changed
    assert abs(robot.base_pose(result.q[-1])[2] - np.pi / 2) > 0.1


def test_the_slip_measurement_sees_slip(robot):
    """The measurement can fail: a plant whose null space lets P0 move sideways
    at 1 cm/s per rad/s of wheel rate is caught."""
    slipping = robot.with_model(robot.model)
    slipping.S = slipping.S.copy()
    slipping.S[1, :2] = [0.01, 0.01]
    result = simulate(slipping, start(robot), ETA0, 1.0, free)
    lateral, _ = lateral_slip(robot, result)
    assert lateral.max() > 1e-2, lateral.max()


def test_integrator_is_fourth_order(robot):
    """Errors against a fine reference shrink as h^4 (RKMK4); measured 3.80, 3.90."""
    orders = convergence_orders(robot)
    assert np.all(np.abs(orders - 4.0) < 0.25), orders


def test_without_the_lie_group_correction_the_order_drops(robot, monkeypatch):
    """The SE(2) pull-back is what makes it fourth order."""
    import mobman_pin.model.integrators as integrators

    monkeypatch.setattr(integrators, "se2_pull_back", lambda step, v: v)
    orders = convergence_orders(robot)
    assert orders[-1] < 2.5, orders


def test_bad_periods_are_refused(robot):
    q0 = start(robot)
    with pytest.raises(ParameterError, match="multiple"):
        simulate(robot, q0, ETA0, 1.0, free, dt_control=1e-3, dt_plant=3e-4)
    with pytest.raises(ParameterError, match="positive"):
        simulate(robot, q0, ETA0, 1.0, free, dt_control=0.0)
    with pytest.raises(ParameterError, match="positive"):
        simulate(robot, q0, ETA0, 1.0, free, dt_control=-1e-3)
    with pytest.raises(ParameterError, match="duration"):
        simulate(robot, q0, ETA0, 0.0, free)


def test_result_saves_and_loads_back(robot, tmp_path):
    from mobman_pin.results.result import SimulationResult

    result = simulate(robot, start(robot), ETA0, 0.05, free)
    path = result.save(tmp_path / "run.npz")
    loaded = SimulationResult.load(path)
    for name in ("t", "q", "eta", "tau", "d", "d_hat", "ee"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(result, name))
    assert loaded.joint_names == robot.joint_names and not loaded.partial
    assert not list(tmp_path.glob("*.tmp"))
