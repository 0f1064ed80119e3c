"""Your own differential-drive manipulator under the decoupling controller.

A scenario names the robot (URDF, wheel joints, arm joints, end effector,
locked joints' positions) and the task; nothing else is needed. This script
does it for TIAGo from example-robot-data (`urdf="tiago"`); for your robot,
give the path of its URDF and its joint names.

    python examples/own_robot.py
"""

from mobman_pin.control.references import ArmCircle, Circle
from mobman_pin.scenario.experiment import run
from mobman_pin.scenario.files import InitialState, RobotSpec, Scenario, Task, Timing

scenario = Scenario(
    name="own_robot",
    timing=Timing(duration=10.0),
    robot=RobotSpec(
        urdf="tiago",  # or "path/to/your_robot.urdf"
        wheels=("wheel_right_joint", "wheel_left_joint"),
        arm=tuple(f"arm_{i}_joint" for i in range(1, 8)),
        end_effector="arm_tool_link",
        locked=(("torso_lift_joint", 0.15),),  # every other joint is locked at zero
    ),
    initial=InitialState(base=(0.0, 0.0, 0.0), arm=(1.0, 0.0, -1.0, 1.5, 0.0, 0.5, 0.0)),
    reference=Circle(center=(0.0, 1.5), radius=1.5, angular_rate=0.3, phase=-1.5708),
    task=Task(output="pose"),  # position and orientation of the end effector (7 joints: one spare)
    arm_reference=ArmCircle(radius=0.05, plane="yz"),
)
result = run(scenario)
m = result.metadata["metrics"]
print(
    f"th* = {[round(a, 3) for a in result.metadata['theta_star']]} rad, o* = "
    f"{[round(a, 3) for a in result.metadata['o_star']]} m"
)
print(
    f"t >= {m['window_start']:g} s: max |e| = {1e3 * m['max_abs_ex']:.2f}, {1e3 * m['max_abs_ey']:.2f}, "
    f"{1e3 * m['max_abs_ez']:.2f} mm (x, y, z); damped samples: {result.metadata['redundancy']['damped_samples']}"
)
