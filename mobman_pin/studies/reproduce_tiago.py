"""TIAGo in ``mobman reproduce``: its redundant arm under the same
controller (``tiago_circle.toml``), PD against PD-DOB; its figures, its
closest approach to a joint limit and its results table."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from ..model.kinematics import joint_positions
from ..results.result import SimulationResult
from ..results.tables import markdown_table
from ..scenario.files import load_scenario, shipped_scenario
from ..scenario.records import Scenario
from .reproduce_runs import GROUND_HEADERS, Runs, controller_variants, ground_cells, recording, task_robot

TIAGO = "tiago_circle"


def plan_tiago(runs: Runs, overrides: list[str] | None, html: bool) -> tuple[Scenario, Callable[[], tuple]]:
    """Hand TIAGo's two runs to ``runs``' pool.

    Returns:
        (the scenario, what collects the runs and writes their figures in
        ``runs.out``, returning (its metrics window's start [s], the runs by
        controller, the PD-DOB run's joint report (:func:`joint_report`),
        the figures' paths by name))
    """
    tiago = load_scenario(shipped_scenario(TIAGO), overrides)
    window = tiago.timing.window_start
    submitted = runs.submit("tiago", controller_variants(tiago))

    def finish() -> tuple[float, dict, dict, dict]:
        from ..results import plots

        out = runs.out
        robot = task_robot(tiago.robot)
        results = runs.collect("tiago", submitted, window)
        figures: dict[str, Path | None] = {}
        figures["tiago_errors"] = plots.plot_tracking_errors(
            results,
            out / "tiago_tracking_errors.png",
            "TIAGo: end-effector tracking errors (x, y, z), impacts",
            window,
            axes_shown="xyz",
        )
        figures["tiago_torques"] = plots.plot_torques(
            results,
            out / "tiago_torques.png",
            "TIAGo: torques at the wheels and the arm joints",
            window,
        )
        joints = joint_report(robot, results["PD-DOB"])
        figures["tiago_joints"] = plots.plot_joint_positions(
            results["PD-DOB"],
            joints["angles"],
            joints["lower"],
            joints["upper"],
            list(robot.arm_joints),
            out / "tiago_joint_positions.png",
            "TIAGo, PD-DOB: arm joint positions against their URDF limits",
        )
        if html:
            figures["tiago_html"] = recording(robot, results["PD-DOB"], out / "tiago_pd_dob.html")
        runs.pool.figures(figures.values())
        return window, results, joints, figures

    return tiago, finish


def tiago_setup(scenario: Scenario) -> str:
    """TIAGo's task, disturbance and uncertainty in words, from its records."""
    arm, impact, u = scenario.arm_reference, scenario.disturbance, scenario.uncertainty
    plane = "-".join(getattr(arm, "plane", "xy"))
    return (
        f"TIAGo ({len(scenario.robot.arm)}-joint arm on a differential drive, `{scenario.name}`): y1 on a "
        f"{scenario.reference.radius:g} m circle, the end effector on a {1e2 * arm.radius:g} cm circle in the "
        f"base's {plane} plane, impacts of {impact.amplitude:g} N m, links "
        f"{100 * (u.arm_mass_scale - 1):.0f} % heavier and a {u.payload:g} kg payload"
    )


def joint_report(robot, result: SimulationResult) -> dict:
    """The arm's angles over a run [rad], its URDF limits [rad] and its closest approach to one."""
    from ..control.outputs import arm_limits

    lower, upper = arm_limits(robot)
    angles = np.array([joint_positions(robot, q)[2:] for q in result.q])
    margin = np.minimum(angles - lower, upper - angles).min(axis=0)
    worst = int(np.argmin(margin))
    return {
        "angles": angles,
        "lower": lower,
        "upper": upper,
        "closest": float(margin[worst]),
        "closest_joint": robot.arm_joints[worst],
    }


def tiago_table(summary: dict) -> list[str]:
    """TIAGo's results as markdown lines (none without its rows), with PD / PD-DOB."""
    tiago = [r for r in summary["rows"] if r["disturbance"] == "tiago"]
    if not tiago:
        return []
    info = summary["tiago"]
    cells = [
        [
            r["controller"],
            f"{1e3 * r['max_abs_ex_m']:.3f}",
            f"{1e3 * r['max_abs_ey_m']:.3f}",
            f"{1e3 * r['max_abs_ez_m']:.3f}",
            f"{1e3 * r['rms_ex_m']:.3f}",
            f"{1e3 * r['rms_ey_m']:.3f}",
            f"{1e3 * r['rms_ez_m']:.3f}",
            f"{r['torque_noise_Nm']:.3f}",
            *ground_cells(r),
        ]
        for r in tiago
    ]
    worst = {r["controller"]: max(r["max_abs_ex_m"], r["max_abs_ey_m"], r["max_abs_ez_m"]) for r in tiago}
    return [
        "",
        f"{summary['tiago_setup']}; t >= {summary['tiago_window_start_s']:g} s. th* = "
        f"{np.round(info['theta_star'], 3).tolist()} rad, o* = {np.round(info['o_star'], 3).tolist()} m; closest "
        f"approach to a joint limit {info['closest_limit_rad']:.3f} rad ({info['closest_joint']}, PD-DOB).",
        "",
        *markdown_table(
            [
                "controller",
                "max abs e_x [mm]",
                "max abs e_y [mm]",
                "max abs e_z [mm]",
                "RMS e_x [mm]",
                "RMS e_y [mm]",
                "RMS e_z [mm]",
                "torque noise [N m]",
                *GROUND_HEADERS,
            ],
            cells,
        ),
        "",
        f"PD / PD-DOB max error (x, y, z) = {worst['PD'] / worst['PD-DOB']:.1f}.",
    ]
