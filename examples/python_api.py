"""Build a controller from the Python API, without the command line.

Loads the shipped robot, makes the plant heavier than the controller's model,
combines a vibration with a bump, tracks a figure eight with PD-DOB (the
acceleration-free observer) and prints the tracking error.

    python examples/python_api.py              # saves its runs in examples/output/ (git-ignored)
    python examples/python_api.py --out runs   # or into runs/
"""

import argparse
from pathlib import Path

import numpy as np

import mobman_pin as mp

DT = 1e-3  # control period [s]
parser = argparse.ArgumentParser(description="PD and PD-DOB on a figure eight, from the Python API")
parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "output", help="folder for the runs")
OUTPUT = parser.parse_args().out

nominal = mp.MobileManipulator.from_urdf()  # the controller's model
plant = mp.ModelUncertainty(base_mass_scale=1.3, payload=1.0).apply(nominal)  # the "real" robot

q0 = plant.configuration(3.0, 2.0, 0.0, [0.0, 0.0, -np.pi / 4, np.pi / 4])
disturbance = mp.Combined(
    (mp.Vibratory(amplitudes=(0.3,), frequencies=(1.5,)), mp.Impact(instants=(8.0,), amplitude=3.0, duration=0.2))
)

for name, observer in (("PD", None), ("PD-DOB", mp.DisturbanceObserver(nominal, mp.paper_observer_gains(DT), DT))):
    controller = mp.DecouplingController(
        nominal,
        mp.FigureEight(center=(3.0, 3.0), size=1.5, angular_rate=0.4),
        gains=mp.ControllerSettings(kp=100.0, kd=70.0),
        observer=observer,
        theta_start=[-np.pi / 4, np.pi / 4],
    )
    result = mp.simulate(plant, q0, np.zeros(plant.k), 16.0, controller, disturbance=disturbance, dt_control=DT)
    m = mp.tracking_metrics(result, window_start=6.0)
    print(
        f"{name:7s} max |e_x| = {1e3 * m.max_abs_ex:7.3f} mm, max |e_y| = {1e3 * m.max_abs_ey:7.3f} mm, "
        f"RMS |e| = {1e3 * m.rms_norm:6.3f} mm  (t >= 6 s)"
    )
    result.save(OUTPUT / f"figure_eight_{name.lower().replace('-', '_')}.npz")
