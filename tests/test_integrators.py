"""The closed-form SE(2) pull-back against Pinocchio and finite differences."""

import numpy as np
import pinocchio as pin
import pytest

from mobman_pin.model.integrators import se2_pull_back


@pytest.mark.parametrize("yaw", [1.3, -0.4, 2e-4, -3e-6, 0.0, 3.0])
def test_pull_back_inverts_pin_dintegrate(robot, yaw):
    rng = np.random.default_rng(int(abs(yaw) * 1e6) % 1000)
    q = robot.configuration(*rng.uniform(-2, 2, 3), rng.uniform(-2, 2, robot.k))
    step = rng.standard_normal(robot.model.nv)
    step[2] = yaw
    v = rng.standard_normal(robot.model.nv)
    J = pin.dIntegrate(robot.model, q, step, pin.ArgumentPosition.ARG1)
    np.testing.assert_allclose(se2_pull_back(step, v), np.linalg.solve(J, v), rtol=1e-12, atol=1e-13)


def test_pull_back_gives_the_body_velocity_by_finite_differences(robot):
    """integrate(q, U + h x) moves with body velocity v when x = pull_back(U, v)."""
    rng = np.random.default_rng(3)
    q = robot.configuration(0.5, -1.0, 0.7, rng.uniform(-1, 1, robot.k))
    step, v = rng.standard_normal(robot.model.nv), rng.standard_normal(robot.model.nv)
    x = se2_pull_back(step, v)
    h = 1e-6
    ahead = pin.integrate(robot.model, q, step + h * x)
    behind = pin.integrate(robot.model, q, step - h * x)
    at = pin.integrate(robot.model, q, step)
    velocity = (pin.difference(robot.model, at, ahead) - pin.difference(robot.model, at, behind)) / (2 * h)
    np.testing.assert_allclose(velocity, v, atol=1e-8)
