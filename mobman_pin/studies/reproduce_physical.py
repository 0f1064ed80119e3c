"""The physical robot in ``mobman reproduce``: the paper's impact experiment
with encoders, odometry, delay, torque limits, lag and friction
(``physical_impact.toml``), PD against the paper's observer and the tuned
second-order one; its figures and its results table."""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..results.tables import markdown_table
from ..scenario.files import load_scenario, shipped_scenario
from ..scenario.records import ObserverSettings, Scenario
from .reproduce_runs import GROUND_HEADERS, Runs, controller_variants, find_row, ground_cells, worst_error

PHYSICAL = "physical_impact"


def physical_variants(scenario: Scenario) -> dict[str, Scenario]:
    """PD, PD-DOB with the paper's first-order observer and gains, and
    PD-DOB with the scenario's own (tuned) observer."""
    paper_dob = scenario.replace(observer=ObserverSettings(scenario.observer.form))
    return {"PD": controller_variants(scenario)["PD"], "PD-DOB paper": paper_dob, "PD-DOB tuned": scenario}


def plan_physical(runs: Runs, overrides: list[str] | None) -> tuple[Scenario, Callable[[], tuple[float, dict]]]:
    """Hand the physical robot's three runs to ``runs``' pool.

    Returns:
        (the scenario, what collects the runs and writes their figures in
        ``runs.out``, returning (its metrics window's start [s], the figures' paths by name))
    """
    physical = load_scenario(shipped_scenario(PHYSICAL), overrides)
    window = physical.timing.window_start
    submitted = runs.submit("physical", physical_variants(physical))

    def finish() -> tuple[float, dict]:
        from ..results import plots

        out = runs.out
        results = runs.collect("physical", submitted, window)
        figures = {}
        figures["physical_errors"] = plots.plot_tracking_errors(
            results,
            out / "physical_tracking_errors.png",
            "Physical robot (encoders, delay, torque limits, lag, friction): tracking errors, impacts",
            window,
        )
        figures["physical_torques"] = plots.plot_torques(
            results,
            out / "physical_torques.png",
            "Physical robot: torques reaching the plant, impacts",
            window,
        )
        figures["physical_disturbances"] = plots.plot_disturbances(
            results["PD-DOB tuned"],
            out / "physical_disturbances.png",
            "Physical robot: impacts and the tuned observer's estimate (impacts + friction + model error)",
        )
        runs.pool.figures(figures.values())
        return window, figures

    return physical, finish


def physical_setup(scenario: Scenario, robot) -> str:
    """The physical robot's sensing and actuation in words, from its records."""
    sensors, actuators = scenario.sensors, scenario.actuators
    counts = sorted(set(np.atleast_1d(sensors.counts).tolist()))
    bits = ", ".join(f"2^{int(np.log2(c))}" if c and 2 ** int(np.log2(c)) == c else f"{c}" for c in counts)
    rates = (
        f"rates differenced and filtered at {sensors.velocity_cutoff:g} Hz"
        if sensors.velocity_cutoff
        else "rates differenced"
    )
    delay = {0: "no delay", 1: "one period of delay"}.get(sensors.delay, f"{sensors.delay} periods of delay")
    limits = "/".join(f"{v:g}" for v in actuators.limit_vector(robot))
    friction = "friction" if scenario.friction.active else "no friction"
    return (
        f"`{scenario.name}`: {bits}-count encoders, {rates}, {sensors.pose}, {delay}, torque limits {limits} N m, "
        f"{1e3 * actuators.lag:g} ms lag, {friction}"
    )


def physical_table(summary: dict) -> list[str]:
    """The physical robot's results as markdown lines (none without its rows), with the ratios to PD."""
    physical = [r for r in summary["rows"] if r["disturbance"] == "physical"]
    if not physical:
        return []
    observer = summary["physical_observer"]
    gains = ", ".join(f"{g:g}" for g in sorted(set(observer["gains"])))
    cells = [
        [
            r["controller"],
            f"{1e3 * r['max_abs_ex_m']:.3f}",
            f"{1e3 * r['max_abs_ey_m']:.3f}",
            f"{1e3 * r['rms_ex_m']:.3f}",
            f"{1e3 * r['rms_ey_m']:.3f}",
            ", ".join(f"{v:.2f}" for v in r["peak_tau_after_transient_Nm"]),
            f"{r['torque_noise_Nm']:.3f}",
            *ground_cells(r),
        ]
        for r in physical
    ]
    pd = worst_error(find_row(physical, "physical", "PD"))
    return [
        "",
        f"With a physical robot's sensors and actuators ({summary['physical_setup']}); the tuned observer is "
        f"of order {observer['order']} with l = {gains} 1/s. t >= {summary['physical_window_start_s']:g} s.",
        "",
        *markdown_table(
            [
                "controller",
                "max abs e_x [mm]",
                "max abs e_y [mm]",
                "RMS e_x [mm]",
                "RMS e_y [mm]",
                f"peak abs tau, t >= {summary['physical_window_start_s']:g} s [N m]",
                "torque noise [N m]",
                *GROUND_HEADERS,
            ],
            cells,
        ),
        "",
        f"PD / PD-DOB paper max error = {pd / worst_error(find_row(physical, 'physical', 'PD-DOB paper')):.1f}; "
        f"PD / PD-DOB tuned = {pd / worst_error(find_row(physical, 'physical', 'PD-DOB tuned')):.1f}.",
    ]
