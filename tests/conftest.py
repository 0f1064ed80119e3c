"""Shared fixtures: the paper robot and TIAGo, loaded once per session.

The tests import the package as ``python -m pytest`` finds it from the
repository root: the checkout, with the compiled core of its editable install
(``pip install -e '.[test]'``, docs/guide/contributing.md); without one, the
checkout runs on the Python loop and the core's tests skip (or fail, with
MOBMAN_PIN_REQUIRE_CORE=1).
"""

import numpy as np
import pytest

import mobman_pin as mp

TIAGO_ARM = tuple(f"arm_{i}_joint" for i in range(1, 8))
SPATIAL_ARM = ("arm_joint_1", "arm_joint_2", "arm_joint_3")


def pytest_collection_modifyitems(config, items):
    """The tests marked slow first, each group's together, the rest in their
    order: the workers of ``-n`` start on the long ones and end on short
    ones, not on a long tail (the same order in every worker, as xdist needs)."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture
def python_only(monkeypatch):
    """The compiled core counts as not built (as with MOBMAN_PIN_CORE=off)."""
    from mobman_pin.compiled import bridge as core

    monkeypatch.setattr(core, "_core", None)
    monkeypatch.setattr(core, "_why_not", "turned off by the test")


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


@pytest.fixture(scope="session")
def spatial_arm_file(tmp_path_factory):
    """The URDF of :func:`spatial_arm_urdf`, written once per session."""
    return spatial_arm_urdf(tmp_path_factory.mktemp("spatial_arm"))


@pytest.fixture(scope="session")
def spatial_robot(spatial_arm_file):
    """The square three-joint spatial arm on the paper platform, loaded once per session."""
    return mp.MobileManipulator.from_urdf(spatial_arm_file, arm=SPATIAL_ARM)


@pytest.fixture(scope="session")
def robots(robot, tiago, spatial_robot, spatial_arm_file):
    """The loaded nominal models by a scenario's robot.urdf ("" the shipped
    robot, "tiago", the square spatial arm's file)."""
    return {"": robot, "tiago": tiago, str(spatial_arm_file): spatial_robot}


def random_state(robot, rng, speed=1.0):
    """A random (q, eta) with joint angles in [-pi, pi] and rates of the given scale."""
    pose = rng.uniform([-5, -5, -np.pi], [5, 5, np.pi])
    joints = rng.uniform(-np.pi, np.pi, robot.k)
    q = robot.configuration(*pose, joints)
    eta = speed * rng.standard_normal(robot.k)
    return q, eta


def spatial_arm_urdf(folder):
    """The paper robot's platform carrying a three-joint elbow arm: a
    shoulder about z, then two joints about y (so its end effector moves in
    z as well); links of 0.4 m and 1 kg. Returns the path written."""
    text = mp.paper_robot_urdf().read_text()
    base = text[: text.index('  <joint name="arm_joint_1"')]
    parts = [base]
    specs = [
        ("base_link", "0.100 0 0.200", "0 0 1", 0.05),
        ("arm_link_1", "0 0 0.05", "0 1 0", 0.4),
        ("arm_link_2", "0.4 0 0", "0 1 0", 0.4),
    ]
    for i, (parent, origin, axis, length) in enumerate(specs, start=1):
        parts.append(f"""  <joint name="arm_joint_{i}" type="revolute">
    <parent link="{parent}"/>
    <child link="arm_link_{i}"/>
    <origin xyz="{origin}" rpy="0 0 0"/>
    <axis xyz="{axis}"/>
    <limit lower="-3.14159" upper="3.14159" effort="50" velocity="10"/>
  </joint>
  <link name="arm_link_{i}">
    <inertial>
      <origin xyz="{length / 2} 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1.4e-2" iyz="0" izz="1.4e-2"/>
    </inertial>
  </link>
""")
    parts.append("""  <joint name="end_effector_joint" type="fixed">
    <parent link="arm_link_3"/>
    <child link="end_effector"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
  </joint>
  <link name="end_effector"/>
</robot>
""")
    path = folder / "spatial_arm.urdf"
    path.write_text("".join(parts))
    return path


def check_outputs_against_finite_differences(robot, outputs, q, eta, etadot, atol_rate, atol_acceleration, h=1e-4):
    """Along q(t) = q exp(t S eta + t^2/2 S etadot): ydot = Phi eta and
    yddot = Phi etadot + Phidot eta (central differences of y), and the end
    effector in the world is y1 + R(phi) y2; returns the output state."""
    import pinocchio as pin

    def y_at(t):
        qt = pin.integrate(robot.model, q, robot.S @ (t * eta + 0.5 * t * t * etadot))
        return outputs.evaluate(qt, eta + t * etadot, check=False).y

    state = outputs.evaluate(q, eta, check=False)
    np.testing.assert_allclose(state.ydot, (y_at(h) - y_at(-h)) / (2 * h), atol=atol_rate)
    np.testing.assert_allclose(
        state.Phi @ etadot + state.phidot_eta, (y_at(h) - 2 * y_at(0) + y_at(-h)) / h**2, atol=atol_acceleration
    )
    np.testing.assert_allclose(state.end_effector(), robot.end_effector_position(q)[:2], atol=1e-12)
    return state
