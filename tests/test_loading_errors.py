"""Bad URDFs and bad names: each a clear exception of the package's own."""

import numpy as np
import pytest

import mobman_pin as mp

PAPER = mp.paper_robot_urdf().read_text()


def write(tmp_path, text, name="robot.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_missing_file(tmp_path):
    with pytest.raises(mp.URDFError, match="no such file") as info:
        mp.MobileManipulator.from_urdf(tmp_path / "nope.urdf")
    assert info.value.path == tmp_path / "nope.urdf"


def test_malformed_xml(tmp_path):
    path = write(tmp_path, PAPER.replace("</robot>", ""))
    with pytest.raises(mp.URDFError, match="malformed XML"):
        mp.MobileManipulator.from_urdf(path)


def test_not_a_robot(tmp_path):
    with pytest.raises(mp.URDFError, match="expected <robot>"):
        mp.MobileManipulator.from_urdf(write(tmp_path, "<sdf version='1.6'/>"))


def test_entity_declarations_are_refused_not_expanded(tmp_path):
    bomb = (
        '<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY a "aaaaaaaaaa">'
        '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">]>\n'
        + PAPER.split("?>", 1)[1].replace('name="mobile_manipulator"', 'name="&b;"')
    )
    with pytest.raises(mp.URDFError, match="entity expansion is refused"):
        mp.MobileManipulator.from_urdf(write(tmp_path, bomb))


def test_unknown_joint_lists_the_names(tmp_path):
    with pytest.raises(mp.UnknownNameError) as info:
        mp.MobileManipulator.from_urdf(arm=("arm_joint_1", "arm_joint_3"))
    message = str(info.value)
    assert "arm_joint_3" in message and "right_wheel_joint" in message and "arm_joint_2" in message
    assert info.value.available == ["arm_joint_1", "arm_joint_2", "left_wheel_joint", "right_wheel_joint"]


def test_unknown_end_effector_frame():
    with pytest.raises(mp.UnknownNameError, match="unknown frame 'gripper'"):
        mp.MobileManipulator.from_urdf(end_effector="gripper")


def test_wheels_not_on_one_axle(tmp_path):
    text = PAPER.replace('<origin xyz="0 0.168 0.051"', '<origin xyz="0.05 0.168 0.051"')
    with pytest.raises(mp.WheelGeometryError, match="not on one axle"):
        mp.MobileManipulator.from_urdf(write(tmp_path, text))


def test_wheel_axis_not_along_y(tmp_path):
    text = PAPER.replace(
        '<child link="left_wheel"/>\n    <origin xyz="0 0.168 0.051" rpy="0 0 0"/>\n    <axis xyz="0 1 0"/>',
        '<child link="left_wheel"/>\n    <origin xyz="0 0.168 0.051" rpy="0 0 0"/>\n    <axis xyz="1 0 0"/>',
    )
    assert text != PAPER
    with pytest.raises(mp.WheelGeometryError, match="axis"):
        mp.MobileManipulator.from_urdf(write(tmp_path, text))


def test_no_wheel_radius_to_read(tmp_path):
    text = PAPER.replace('<cylinder radius="0.051" length="0.03"/>', '<box size="0.1 0.03 0.1"/>')
    with pytest.raises(mp.WheelGeometryError, match="no wheel radius to read"):
        mp.MobileManipulator.from_urdf(write(tmp_path, text))
    # an explicit radius is the way out
    robot = mp.MobileManipulator.from_urdf(write(tmp_path, text), wheel_radius=0.05)
    assert robot.wheels.radius == 0.05


def test_zero_wheel_radius(tmp_path):
    text = PAPER.replace('<cylinder radius="0.051"', '<cylinder radius="0.0"')
    with pytest.raises(mp.WheelGeometryError, match="radius must be positive"):
        mp.MobileManipulator.from_urdf(write(tmp_path, text))


@pytest.mark.parametrize("mass", ["-1.07", "0.0", "heavy"])
def test_bad_masses(tmp_path, mass):
    text = PAPER.replace('<mass value="1.07"/>', f'<mass value="{mass}"/>', 1)
    with pytest.raises(mp.URDFError, match="arm_link_1"):
        mp.MobileManipulator.from_urdf(write(tmp_path, text))


def test_bad_state_vectors(robot):
    q = robot.configuration(0, 0, 0, np.zeros(4))
    with pytest.raises(mp.ConfigurationError, match="eta must have 4 entries"):
        robot.reduced_dynamics(q, np.zeros(3))
    with pytest.raises(mp.ConfigurationError, match="finite"):
        robot.forward_dynamics(q, np.zeros(4), [0, np.nan, 0, 0])
    with pytest.raises(mp.ConfigurationError, match="joint positions"):
        robot.configuration(0, 0, 0, [0, 0])
