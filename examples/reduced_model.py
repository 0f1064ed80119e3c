"""The reduced nonholonomic model of the shipped robot and of TIAGo.

python examples/reduced_model.py
"""

import numpy as np

import mobman_pin as mp

robot = mp.MobileManipulator.from_urdf()
q = robot.configuration(6.0, 4.0, np.pi / 2, [0.0, 0.0, -np.pi / 4, np.pi / 4])
eta = np.array([2.0, 1.0, 0.5, -0.5])  # wheel and arm rates [rad/s]
rd = robot.reduced_dynamics(q, eta)
np.set_printoptions(precision=5, suppress=True)
print(robot)
print("M~ =\n", rd.M)
print("C~ =", rd.C)
print("etadot under tau = 0:", robot.forward_dynamics(q, eta, np.zeros(4)))

tiago = mp.MobileManipulator.from_urdf(
    mp.tiago_urdf(),
    wheels=("wheel_right_joint", "wheel_left_joint"),
    arm=[f"arm_{i}_joint" for i in range(1, 8)],
    end_effector="arm_tool_link",
)
q = tiago.configuration(0.0, 0.0, 0.0, np.zeros(tiago.k))
print(tiago)
print("TIAGo gravity torques on the arm (eta = 0):", tiago.reduced_dynamics(q, np.zeros(tiago.k)).C[2:])
