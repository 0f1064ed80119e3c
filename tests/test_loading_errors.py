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
    # a URDF's shape sizes are checked where the file is read, for every path that reads them
    with pytest.raises(
        mp.URDFError, match=r"link 'right_wheel' \(collision 0\) has <cylinder radius='0.0'>: sizes must"
    ):
        mp.MobileManipulator.from_urdf(write(tmp_path, text))
    with pytest.raises(mp.WheelGeometryError, match="radius must be positive"):  # a radius given, as given
        mp.MobileManipulator.from_urdf(write(tmp_path, PAPER), wheel_radius=0.0)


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


# ---------------------------------------------------- numbers urdfdom drops
ARM_1_INERTIA = '<inertia ixx="2.6e-4" ixy="0" ixz="0" iyy="2.6e-4" iyz="0" izz="2.6e-4"/>'


def mutated(tmp_path, old, new, count=1):
    """The shipped URDF with ``old`` replaced by ``new`` (``count`` times), written to a file."""
    assert old in PAPER
    return write(tmp_path, PAPER.replace(old, new, count))


@pytest.mark.parametrize(
    "old, new, message",
    [
        (
            '<mass value="1.07"/>',
            '<mass value="inf"/>',
            r"link 'arm_link_1' has <mass value='inf'>: numbers must be finite",
        ),
        ('<mass value="1.07"/>', '<mass value="nan"/>', r"link 'arm_link_1' has <mass value='nan'>"),
        ('ixx="2.6e-4"', 'ixx="nan"', r"link 'arm_link_1' has <inertia ixx='nan'>: numbers must be finite"),
        ('ixy="0" ixz="0" iyy="2.6e-4"', 'ixz="0" iyy="2.6e-4"', r"link 'arm_link_1' has a <inertia> without ixy"),
        (
            ARM_1_INERTIA,
            '<inertia ixx="2.6e-4" ixy="3e-4" ixz="0" iyy="2.6e-4" iyz="0" izz="2.6e-4"/>',
            r"link 'arm_link_1' has an inertia that is not positive definite \(ixx=0.00026, .*ixy=0.0003.*principal",
        ),
        (
            ARM_1_INERTIA,
            '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="2.6e-4"/>',
            r"link 'arm_link_1' .*triangle inequality",
        ),
        (
            '<origin xyz="0.254 0 0" rpy="0 0 0"/>\n      <mass',
            '<origin xyz="0.254 zero 0" rpy="0 0 0"/>\n      <mass',
            r"link 'arm_link_1' has <origin xyz='0.254 zero 0'>: not a number",
        ),
        (
            '<origin xyz="0.508 0 0.04" rpy="0 0 0"/>',
            '<origin xyz="0.508 0 0.04" rpy="0 inf 0"/>',
            r"joint 'arm_joint_2' has <origin rpy='0 inf 0'>: numbers must be finite",
        ),
        (
            '<axis xyz="0 0 1"/>',
            '<axis xyz="0 0 0"/>',
            r"joint 'arm_joint_1' has <axis xyz='0 0 0'>: an axis must not be zero",
        ),
        ('<axis xyz="0 0 1"/>', '<axis xyz="0 nan 1"/>', r"joint 'arm_joint_1' has <axis xyz='0 nan 1'>"),
        ('<axis xyz="0 0 1"/>', '<axis xyz="0 1"/>', r"joint 'arm_joint_1' has <axis xyz='0 1'>: expected 3 numbers"),
        (
            'lower="-3.14159" upper="3.14159" effort="20"',
            'lower="3.14159" upper="-3.14159" effort="20"',
            r"joint 'arm_joint_1' has <limit lower='3.14159' upper='-3.14159'>: lower must not exceed upper",
        ),
        ('effort="20"', 'effort="inf"', r"joint 'arm_joint_1' has <limit effort='inf'>"),
        ('effort="20"', 'effort="strong"', r"joint 'arm_joint_1' has <limit effort='strong'>: not a number"),
    ],
)
def test_numbers_urdfdom_would_drop_are_refused_by_name(tmp_path, old, new, message):
    with pytest.raises(mp.URDFError, match=message):
        mp.MobileManipulator.from_urdf(mutated(tmp_path, old, new))


@pytest.mark.parametrize(
    "old, new, message",
    [
        (
            '<parent link="arm_link_1"/>',
            '<parent link="arm_link_9"/>',
            r"joint 'arm_joint_2' has parent link 'arm_link_9', which is not a link of the robot",
        ),
        (
            '<child link="arm_link_2"/>',
            '<child link="arm_link_1"/>',
            r"link 'arm_link_1' has two parents: 'base_link' and "
            r"'arm_link_1' \(joint 'arm_joint_2'\)",
        ),
        ('<link name="end_effector">', '<link name="arm_link_2">', r"link 'arm_link_2' is defined 2 times"),
        (
            '  <joint name="end_effector_joint"',
            '  <link name="floating_box"/>\n  <joint name="end_effector_joint"',
            r"2 root links \('base_link', 'floating_box'\)",
        ),
    ],
)
def test_joints_that_make_no_tree_are_named(tmp_path, old, new, message):
    with pytest.raises(mp.URDFError, match=message):
        mp.MobileManipulator.from_urdf(mutated(tmp_path, old, new))


def test_a_loop_names_its_links(tmp_path):
    path = mutated(
        tmp_path,
        '<parent link="base_link"/>\n    <child link="arm_link_1"/>',
        '<parent link="end_effector"/>\n    <child link="arm_link_1"/>',
    )
    with pytest.raises(mp.URDFError) as info:
        mp.MobileManipulator.from_urdf(path)
    assert "loop" in info.value.reason
    for link in ("arm_link_1", "arm_link_2", "end_effector"):
        assert link in info.value.reason


def test_the_shipped_robots_pass_the_checks(robot, tiago):
    """TIAGo holds massless frames, point masses and 1 mg links with rounded
    tensors: all load, and keep their masses."""
    assert robot.model.inertias[robot.model.getJointId("arm_joint_1")].mass == pytest.approx(1.07)
    assert sum(i.mass for i in tiago.model.inertias) > 20.0


def test_a_point_mass_and_a_disc_are_bodies(tmp_path):
    point = mutated(tmp_path, ARM_1_INERTIA, '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>')
    assert mp.MobileManipulator.from_urdf(point).k == 4
    disc = mutated(tmp_path, ARM_1_INERTIA, '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="2.0001e-4"/>')
    assert mp.MobileManipulator.from_urdf(disc).k == 4  # the axial moment of a disc, printed rounded


def test_a_urdf_too_large_to_be_meant_is_refused_before_reading(tmp_path, monkeypatch):
    from mobman_pin.model import urdf_io

    path = write(tmp_path, PAPER)
    monkeypatch.setattr(urdf_io, "MAX_URDF_BYTES", len(PAPER.encode()) - 1)
    monkeypatch.setattr(type(path), "read_text", lambda *a, **k: pytest.fail("read before the size check"))
    with pytest.raises(mp.URDFError, match=r"is 0\.0 MB; a robot description is at most"):
        mp.MobileManipulator.from_urdf(path)


def test_urdfdom_reason_is_the_error_and_its_lines_are_not_shown(tmp_path, capfd):
    """An unknown joint type passes the text check; urdfdom's printed reason
    becomes the error's and nothing reaches file descriptor 2."""
    path = mutated(tmp_path, 'type="revolute"', 'type="spinning"')
    with pytest.raises(mp.URDFError, match=r"Joint \[arm_joint_1\] has no known type \[spinning\]"):
        mp.MobileManipulator.from_urdf(path)
    assert capfd.readouterr().err == ""


def test_a_signal_that_the_urdf_parser_swallows_is_not_lost(monkeypatch):
    """yourdfpy's parsing (and the imports it triggers) catch the interrupt
    a SIGTERM raises inside them; the loader raises it once parsing returns."""
    import os
    import signal

    import yourdfpy

    from mobman_pin.common.interrupts import Terminated, handle_signals

    real_load = yourdfpy.URDF.load

    def swallowing_load(*args, **kwargs):
        try:
            os.kill(os.getpid(), signal.SIGTERM)  # delivered here, raised in this frame
            for _ in range(1000):
                pass
        except KeyboardInterrupt:
            pass  # as the third-party code does
        return real_load(*args, **kwargs)

    monkeypatch.setattr(yourdfpy.URDF, "load", swallowing_load)
    with handle_signals():
        with pytest.raises(Terminated):
            mp.MobileManipulator.from_urdf()


def _chain_urdf(n: int) -> str:
    parts = ['<robot name="chain"><link name="l0"/>']
    for i in range(1, n + 1):
        parts.append(
            f'<joint name="j{i}" type="fixed"><parent link="l{i - 1}"/><child link="l{i}"/></joint><link name="l{i}"/>'
        )
    return "".join(parts) + "</robot>"


def test_a_tree_too_deep_for_pinocchios_parser_is_refused_before_it_runs():
    """Pinocchio's parser recurses down the tree: a chain of 8,000 links
    overflows its stack (the process dies by SIGSEGV)."""
    from mobman_pin.model.urdf_io import MAX_TREE_DEPTH, check_urdf_text

    check_urdf_text(_chain_urdf(MAX_TREE_DEPTH))
    with pytest.raises(mp.URDFError, match=rf"link 'l{MAX_TREE_DEPTH + 1}' hangs {MAX_TREE_DEPTH + 1} joints below"):
        check_urdf_text(_chain_urdf(MAX_TREE_DEPTH + 1))


@pytest.mark.parametrize(
    "value, accepted",
    [
        ("1.07", True),
        ("1.07 ", False),
        (" 1.07", False),
        ("1_07", False),
        ("+1.07e0", True),
        (".5", True),
        ("0x1p0", False),
    ],
)
def test_a_mass_is_read_as_urdfdom_reads_it(value, accepted):
    """urdfdom refuses "1.07 " or "1_07" (which float() takes) and then drops
    the whole inertial silently: the check must refuse what urdfdom would."""
    from mobman_pin.model.urdf_io import check_urdf_text

    text = mp.paper_robot_urdf().read_text().replace('<mass value="1.07"/>', f'<mass value="{value}"/>', 1)
    assert f'<mass value="{value}"/>' in text
    if accepted:
        check_urdf_text(text)
    else:
        with pytest.raises(mp.URDFError, match="not a number as urdfdom reads one"):
            check_urdf_text(text)


def test_vectors_are_split_on_spaces_as_urdfdom_splits_them():
    from mobman_pin.model.urdf_io import check_urdf_text

    text = mp.paper_robot_urdf().read_text()
    joint_origin = '<origin xyz="0.508 0 0.04" rpy="0 0 0"/>'  # arm_joint_2's
    assert joint_origin in text
    check_urdf_text(text.replace(joint_origin, '<origin xyz=" 0.508  0 0.04 " rpy="0 0 0"/>'))
    with pytest.raises(mp.URDFError, match="arm_joint_2' has <origin xyz=.*not a number as urdfdom reads one"):
        check_urdf_text(text.replace(joint_origin, '<origin xyz="0.508,0,0.04" rpy="0 0 0"/>'))


def test_a_wheel_that_slides_is_refused_by_name(tmp_path):
    """A prismatic wheel joint gave numpy warnings and 'Phi_v is singular ...
    condition number nan' instead of naming the joint."""
    import re

    text = re.sub(
        r'(<joint name="right_wheel_joint" type=")\w+(")', r"\1prismatic\2", mp.paper_robot_urdf().read_text()
    )
    path = tmp_path / "slide.urdf"
    path.write_text(text)
    with pytest.raises(mp.WheelGeometryError, match="wheel joint 'right_wheel_joint' is a JointModelPY; a wheel turns"):
        mp.MobileManipulator.from_urdf(path)


def test_names_are_suggested_by_their_words_and_long_lists_are_cut(tiago):
    from mobman_pin.exceptions import UnknownNameError

    error = UnknownNameError(
        "joint", "right_wheel_joint", ["wheel_left_joint", "wheel_right_joint", *[f"j{i}" for i in range(40)]]
    )
    assert "Did you mean 'wheel_right_joint'?" in str(error) and str(error).endswith("and 30 more")


def test_locking_an_arm_joint_says_what_can_be_locked():
    with pytest.raises(mp.ConfigurationError, match=r"locked joint 'arm_joint_1' is an arm joint: .*has none"):
        mp.MobileManipulator.from_urdf(locked_positions={"arm_joint_1": 0.3})


def test_info_on_tiago_takes_its_joints_from_its_scenario(capsys):
    from mobman_pin.cli import main

    assert main(["info", "--urdf", "tiago"]) == 0
    assert "eta order: wheel_right_joint, wheel_left_joint, arm_1_joint" in capsys.readouterr().out
