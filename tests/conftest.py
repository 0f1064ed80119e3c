"""Shared fixtures: the paper robot and TIAGo, loaded once per session."""

import numpy as np
import pytest

import mobman_pin as mp

TIAGO_ARM = tuple(f"arm_{i}_joint" for i in range(1, 8))


@pytest.fixture(scope="session")
def robot():
    return mp.MobileManipulator.from_urdf()


@pytest.fixture(scope="session")
def tiago():
    return mp.MobileManipulator.from_urdf(
        mp.tiago_urdf(),
        wheels=("wheel_right_joint", "wheel_left_joint"),
        arm=TIAGO_ARM,
        end_effector="arm_tool_link",
    )


def random_state(robot, rng, speed=1.0):
    """A random (q, eta) with joint angles in [-pi, pi] and rates of the given scale."""
    pose = rng.uniform([-5, -5, -np.pi], [5, 5, np.pi])
    joints = rng.uniform(-np.pi, np.pi, robot.k)
    q = robot.configuration(*pose, joints)
    eta = speed * rng.standard_normal(robot.k)
    return q, eta
