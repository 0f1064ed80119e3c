"""Where PD-DOB's advantage comes from: model error, disturbance kind, observer form.

Runs PD and PD-DOB on variants of the paper's scenarios and prints one
markdown table (the sensitivity table of docs/guide/experiments.md comes from this script).

    python examples/sensitivity.py
"""

import time

import numpy as np

from mobman_pin.scenario.experiment import run
from mobman_pin.scenario.files import load_scenario, shipped_scenario
from mobman_pin.studies.reproduce_runs import controller_variants

EXACT = ["uncertainty.base_mass_scale=1.0", "uncertainty.arm_mass_scale=1.0", "uncertainty.payload=0.0"]
CASES = [
    ("exact model, no disturbance", "paper_vibratory", EXACT + ["disturbance.amplitudes=[0.0, 0.0]"]),
    ("model uncertainty only (default plant)", "paper_vibratory", ["disturbance.amplitudes=[0.0, 0.0]"]),
    ("exact model, vibratory default (0.5 @ 1 Hz + 0.25 @ 2.5 Hz)", "paper_vibratory", EXACT),
    (
        "exact model, vibratory 0.5 N m @ 5 Hz",
        "paper_vibratory",
        EXACT + ["disturbance.amplitudes=[0.5]", "disturbance.frequencies=[5.0]"],
    ),
    ("exact model, impact 5 N m x 0.1 s", "paper_impact", EXACT + ["disturbance.duration=0.1"]),
    ("exact model, impact default 5 N m x 0.3 s", "paper_impact", EXACT),
    ("default plant, impact 5 N m x 0.1 s", "paper_impact", ["disturbance.duration=0.1"]),
    ("paper_vibratory, literal observer (eq. 20)", "paper_vibratory", ["observer.form=literal"]),
    ("paper_impact, literal observer (eq. 20)", "paper_impact", ["observer.form=literal"]),
]


def worst(result, start):
    return float(np.abs(result.ee_error[result.window(start)]).max())


def main():
    robot = None
    started = time.perf_counter()
    print("| case | PD max abs e [mm] | PD-DOB max abs e [mm] | PD / PD-DOB |")
    print("|---|---|---|---|")
    for label, name, overrides in CASES:
        scenario = load_scenario(shipped_scenario(name), overrides)
        robot = robot or scenario.robot.load()
        start = scenario.timing.window_start
        errors = {k: worst(run(s, robot), start) for k, s in controller_variants(scenario).items()}
        print(
            f"| {label} | {1e3 * errors['PD']:.4f} | {1e3 * errors['PD-DOB']:.4f} | "
            f"{errors['PD'] / errors['PD-DOB']:.1f} |",
            flush=True,
        )
    print(f"\nmax abs e: largest |e_x| or |e_y| for t >= 10 s; wall time {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
