"""The paper's section 5 in ``mobman reproduce``: PD against PD-DOB under
vibratory and impact disturbances with model uncertainty, figures 3-8, the
end-effector paths and the first results table."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Callable

from ..results.tables import markdown_table
from ..scenario.files import load_scenario, shipped_scenario
from .reproduce_runs import (
    GROUND_HEADERS,
    Runs,
    controller_variants,
    find_row,
    ground_cells,
    recording,
    task_robot,
    worst_error,
)

if TYPE_CHECKING:
    from ..model.robot import MobileManipulator

#: (label, shipped scenario, figure numbers of its disturbances, errors and torques).
EXPERIMENTS = (("vibratory", "paper_vibratory", (3, 4, 5)), ("impact", "paper_impact", (6, 7, 8)))


def plan_paper(
    runs: Runs, overrides: list[str] | None, html: bool
) -> Callable[[], tuple[float, MobileManipulator, dict[str, Path | None]]]:
    """Hand the paper's four runs to ``runs``' pool; returns what collects
    them and writes their figures in ``runs.out``, returning (the metrics
    window's start [s], the robot, the figures' paths by name)."""
    planned = []
    for label, scenario_name, numbers in EXPERIMENTS:
        scenario = load_scenario(shipped_scenario(scenario_name), overrides)
        planned.append((label, numbers, scenario, runs.submit(label, controller_variants(scenario))))

    def finish() -> tuple[float, MobileManipulator, dict[str, Path | None]]:
        from ..results import plots

        out = runs.out
        figures: dict[str, Path | None] = {}
        for label, numbers, scenario, submitted in planned:
            robot = task_robot(scenario.robot)
            window = scenario.timing.window_start
            results = runs.collect(label, submitted, window)
            dob = results["PD-DOB"]
            f_d, f_e, f_t = numbers
            figures[f"fig{f_d}"] = plots.plot_disturbances(
                dob,
                out / f"fig{f_d}_{label}_disturbances.png",
                f"Fig. {f_d}: {label} disturbances at the wheels and joints",
            )
            figures[f"fig{f_e}"] = plots.plot_tracking_errors(
                results,
                out / f"fig{f_e}_{label}_tracking_errors.png",
                f"Fig. {f_e}: end-effector tracking errors, {label} disturbances",
                window,
            )
            figures[f"fig{f_t}"] = plots.plot_torques(
                results,
                out / f"fig{f_t}_{label}_torques.png",
                f"Fig. {f_t}: input torques, {label} disturbances",
                window,
            )
            figures[f"path_{label}"] = plots.plot_paths(
                results, out / f"path_{label}.png", f"End-effector path, {label} disturbances"
            )
            if html and label == "impact":
                figures["html"] = recording(robot, dob, Path(out) / "impact_pd_dob.html")
            runs.pool.figures(figures.values())
        return window, robot, figures

    return finish


def paper_table(summary: dict) -> list[str]:
    """The paper's setting as markdown lines (errors in mm, torques in N m), with the PD / PD-DOB ratios."""
    window = summary["window_start_s"]
    paper_rows = [r for r in summary["rows"] if r["disturbance"] in ("vibratory", "impact")]
    cells = []
    for r in paper_rows:
        torques = ", ".join(f"{v:.2f}" for v in r["peak_tau_after_transient_Nm"])
        torques_all = ", ".join(f"{v:.1f}" for v in r["peak_tau_whole_run_Nm"])
        cells.append(
            [
                r["disturbance"],
                r["controller"],
                f"{1e3 * r['max_abs_ex_m']:.3f}",
                f"{1e3 * r['max_abs_ey_m']:.3f}",
                f"{1e3 * r['rms_ex_m']:.3f}",
                f"{1e3 * r['rms_ey_m']:.3f}",
                torques,
                torques_all,
                f"{1e3 * r['paper_max_ex_m']:.2f}, {1e3 * r['paper_max_ey_m']:.2f}",
                *ground_cells(r),
            ]
        )
    lines = [
        "The paper's setting. End-effector tracking error after the initial transient "
        f"(t >= {window:g} s); torque peaks per joint (right wheel, left wheel, joint 1, joint 2).",
        "",
        *markdown_table(
            [
                "disturbance",
                "controller",
                "max abs e_x [mm]",
                "max abs e_y [mm]",
                "RMS e_x [mm]",
                "RMS e_y [mm]",
                f"peak abs tau, t >= {window:g} s [N m]",
                "peak abs tau, whole run [N m]",
                "paper: e_x, e_y [mm]",
                *GROUND_HEADERS,
            ],
            cells,
        ),
    ]
    ratios = []
    for label in ("vibratory", "impact"):
        pd = find_row(paper_rows, label, "PD")
        ratios.append(
            f"{label}: PD / PD-DOB max error = "
            f"{worst_error(pd) / worst_error(find_row(paper_rows, label, 'PD-DOB')):.1f}"
        )
    return lines + ["", "; ".join(ratios) + "."]
