"""URDFs of the paper's platform carrying planar arms of n links, for scaling.

Each link is the paper's (0.508 m, 1.07 kg, izz 2.6e-4 kg m^2) shortened to
keep the total reach at two links' length.
"""

from __future__ import annotations

import re
from pathlib import Path

import mobman_pin as mp


def planar_arm_urdf(n_links: int, folder: Path) -> Path:
    """Write the paper robot with an n-link planar arm; returns the path."""
    text = mp.paper_robot_urdf().read_text()
    base = text[: text.index('  <joint name="arm_joint_1"')]
    length = 2 * 0.508 / n_links
    parts = [base]
    parent, origin = "base_link", "0.100 0 0.200"
    for i in range(1, n_links + 1):
        parts.append(f"""  <joint name="arm_joint_{i}" type="revolute">
    <parent link="{parent}"/>
    <child link="arm_link_{i}"/>
    <origin xyz="{origin}" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="100" velocity="10"/>
  </joint>
  <link name="arm_link_{i}">
    <inertial>
      <origin xyz="{length / 2} 0 0" rpy="0 0 0"/>
      <mass value="1.07"/>
      <inertia ixx="2.6e-4" ixy="0" ixz="0" iyy="2.6e-4" iyz="0" izz="2.6e-4"/>
    </inertial>
    <visual><origin xyz="{length / 2} 0 0"/><geometry><box size="{length} 0.03 0.03"/></geometry></visual>
  </link>
""")
        parent, origin = f"arm_link_{i}", f"{length} 0 0"
    parts.append(f"""  <joint name="end_effector_joint" type="fixed">
    <parent link="{parent}"/>
    <child link="end_effector"/>
    <origin xyz="{length} 0 0" rpy="0 0 0"/>
  </joint>
  <link name="end_effector"/>
</robot>
""")
    path = Path(folder) / f"planar_arm_{n_links}.urdf"
    path.write_text(re.sub(r'name="mobile_manipulator"', f'name="planar_arm_{n_links}"', "".join(parts)))
    return path


def load_planar_arm(n_links: int, folder: Path):
    return mp.MobileManipulator.from_urdf(
        planar_arm_urdf(n_links, folder), arm=[f"arm_joint_{i}" for i in range(1, n_links + 1)]
    )
