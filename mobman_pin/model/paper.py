"""The paper's setting, in one place.

Every default of the package that comes from "Robust Decoupling Control for
Mobile Manipulators Based on Disturbance Observer" (section 5), or that the
package chose where the paper is silent, is defined here once and imported
wherever it is used: the scenario defaults, the component records' defaults,
the command line and the tests. The robot's physical numbers (Table 1) are
not here: the URDF ``urdf/mobile_manipulator.urdf`` is their only source.
"""

from __future__ import annotations

import math

# ------------------------------------------------------------------ the robot
#: Joint and frame names of the shipped robot (``urdf/mobile_manipulator.urdf``).
WHEEL_JOINTS: tuple[str, str] = ("right_wheel_joint", "left_wheel_joint")
ARM_JOINTS: tuple[str, ...] = ("arm_joint_1", "arm_joint_2")
END_EFFECTOR: str = "end_effector"

# -------------------------------------------------------- the task (section 5)
#: Initial base pose (x [m], y [m], phi [rad]) and arm angles [rad], at rest.
INITIAL_BASE: tuple[float, float, float] = (6.0, 4.0, math.pi / 2)
INITIAL_WHEELS: tuple[float, float] = (0.0, 0.0)
INITIAL_ARM: tuple[float, ...] = (-math.pi / 4, math.pi / 4)

#: The circle of eq. 25: (2 cos t + 3, 2 sin t + 3) [m].
CIRCLE_CENTER: tuple[float, float] = (3.0, 3.0)
CIRCLE_RADIUS: float = 2.0  # m
CIRCLE_RATE: float = 1.0  # rad/s

#: Simulated time [s].
DURATION: float = 30.0

#: Metrics window start [s]: after the initial transient (the slow pole of
#: s^2 + 70 s + 100 is at -1.46 1/s; a 2 m initial error is below 1 um by 10 s).
METRICS_START: float = 10.0

# ---------------------------------------------------- controller and observer
#: PD gains of eq. 18: Kp [1/s^2], Kd [1/s].
KP: float = 100.0
KD: float = 70.0

#: Control (and observer) period [s]: the 1 kHz at which the paper's L makes sense.
CONTROL_PERIOD: float = 1e-3

#: The paper's L = diag(0.02, 0.02, 0.1, 0.1), read as gains per control
#: sample: wheels, then arm joints. As rates: 20 and 100 1/s at 1 ms.
OBSERVER_GAIN_PER_SAMPLE_WHEELS: float = 0.02
OBSERVER_GAIN_PER_SAMPLE_ARM: float = 0.1

# ---------------------------------------- disturbances and uncertainty (ours)
# The paper's figures are lost and it gives no amplitudes, frequencies,
# instants or uncertainty sizes: these are the package's documented choices.
#: Vibratory excitation: 0.5 N m at 1 Hz plus 0.25 N m at 2.5 Hz on every joint.
VIBRATION_AMPLITUDES: tuple[float, ...] = (0.5, 0.25)  # N m
VIBRATION_FREQUENCIES: tuple[float, ...] = (1.0, 2.5)  # Hz
#: Impacts: 5 N m rectangles of 0.3 s at t = 12, 18, 24 s on every joint.
IMPACT_INSTANTS: tuple[float, ...] = (12.0, 18.0, 24.0)  # s
IMPACT_AMPLITUDE: float = 5.0  # N m
IMPACT_DURATION: float = 0.3  # s
IMPACT_SHAPE: str = "rectangle"
#: "Large modeling uncertainties": the plant's platform 20 % heavier, links
#: 30 % heavier, a 0.5 kg payload at the end effector.
BASE_MASS_SCALE: float = 1.2
ARM_MASS_SCALE: float = 1.3
PAYLOAD: float = 0.5  # kg

# ------------------------------------------------------- what the paper prints
#: Max |e_x|, max |e_y| [m] after the transient (section 5), by (disturbance, controller).
REPORTED_ERRORS: dict[tuple[str, str], tuple[float, float]] = {
    ("vibratory", "PD"): (1.21e-3, 1.21e-3),
    ("vibratory", "PD-DOB"): (1.34e-3, 1.34e-3),  # "less than 1.34 mm", as printed
    ("impact", "PD"): (5.62e-2, 11.16e-2),
    ("impact", "PD-DOB"): (3.12e-3, 6.23e-3),
}
