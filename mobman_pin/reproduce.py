"""The paper's section 5, reproduced: PD against PD-DOB under vibratory and
impact disturbances with model uncertainty; figures 3-8 and the results table.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

from . import paper
from .experiment import run, save_run, versions
from .interrupts import deferred
from .metrics import TrackingMetrics, tracking_metrics
from .results import SimulationResult, atomic_write, write_json
from .scenario import ObserverSettings, Scenario, load_scenario, paper_scenario

EXPERIMENTS = (("vibratory", "paper_vibratory", (3, 4, 5)), ("impact", "paper_impact", (6, 7, 8)))


def controller_variants(scenario: Scenario) -> dict[str, Scenario]:
    """PD (observer off) and PD-DOB (the scenario's observer) of one scenario."""
    pd = scenario.replace(observer=ObserverSettings("off", scenario.observer.gains))
    return {"PD": pd, "PD-DOB": scenario}


def reproduce(
    out: str | Path,
    overrides: list[str] | None = None,
    progress: Callable[[str, float], Callable[[float], None]] | None = None,
    html: bool = True,
) -> dict:
    """Run the four simulations, write figures, table and runs into ``out``.

    Args:
        out: Output folder (created).
        overrides: ``key=value`` scenario overrides applied to both experiments.
        progress: Given a run label and its duration [s], returns a progress
            callback (called with the simulated time), or None for none.
        html: Also write a Meshcat HTML recording of the PD-DOB impact run
            (skipped with a note if meshcat is not installed).

    Returns:
        The summary written to ``results.json``.
    """
    from . import plots

    out = Path(out)
    start = time.perf_counter()
    robot = None
    rows, figures, runs = [], {}, {}
    for label, scenario_name, numbers in EXPERIMENTS:
        scenario = load_scenario(paper_scenario(scenario_name), overrides)
        robot = robot or scenario.robot.load()
        window = scenario.timing.window_start
        results: dict[str, SimulationResult] = {}
        for controller, variant in controller_variants(scenario).items():
            tag = f"{label}_{controller.lower().replace('-', '_')}"
            duration = variant.timing.duration
            results[controller] = run(variant, robot, progress(tag, duration) if progress else None)
            if results[controller].partial:  # a signal: keep what was computed, stop the whole job
                with deferred():
                    save_run(results[controller], out / "runs", f"{tag}_partial")
                raise KeyboardInterrupt
            with deferred():
                save_run(results[controller], out / "runs", tag)
            runs[tag] = str(out / "runs" / f"{tag}.npz")
            metrics = tracking_metrics(results[controller], window)
            rows.append(_row(label, controller, metrics, results[controller]))
        pd, dob = results["PD"], results["PD-DOB"]
        f_d, f_e, f_t = numbers
        figures[f"fig{f_d}"] = plots.plot_disturbances(
            dob, out / f"fig{f_d}_{label}_disturbances.png",
            f"Fig. {f_d}: {label} disturbances at the wheels and joints",
        )
        figures[f"fig{f_e}"] = plots.plot_tracking_errors(
            pd, dob, out / f"fig{f_e}_{label}_tracking_errors.png",
            f"Fig. {f_e}: end-effector tracking errors, {label} disturbances", window,
        )
        figures[f"fig{f_t}"] = plots.plot_torques(
            pd, dob, out / f"fig{f_t}_{label}_torques.png",
            f"Fig. {f_t}: input torques, {label} disturbances", window,
        )
        figures[f"path_{label}"] = plots.plot_paths(
            results, out / f"path_{label}.png", f"End-effector path, {label} disturbances"
        )
        if html and label == "impact":
            figures["html"] = _recording(robot, dob, out / "impact_pd_dob.html")
    summary = {
        "window_start_s": window,
        "rows": rows,
        "figures": {k: str(v) for k, v in figures.items() if v is not None},
        "runs": runs,
        "wall_time_s": time.perf_counter() - start,
        "versions": versions(),
    }
    with deferred():
        write_json(out / "results.json", summary)
        atomic_write(out / "results.md", lambda h: h.write(results_table(summary) + "\n"), binary=False)
    return summary


def _recording(robot, result, path: Path) -> Path | None:
    """The Meshcat recording, or None (with the figures kept) without meshcat."""
    from .viewer import MeshcatUnavailable, save_html

    try:
        return save_html(robot, result, path)
    except MeshcatUnavailable:
        return None


def _row(label: str, controller: str, m: TrackingMetrics, result: SimulationResult) -> dict:
    reported = paper.REPORTED_ERRORS[(label, controller)]
    return {
        "disturbance": label,
        "controller": controller,
        "max_abs_ex_m": m.max_abs_ex,
        "max_abs_ey_m": m.max_abs_ey,
        "rms_ex_m": m.rms_ex,
        "rms_ey_m": m.rms_ey,
        "peak_tau_after_transient_Nm": list(m.peak_tau),
        "peak_tau_whole_run_Nm": list(m.peak_tau_all),
        "paper_max_ex_m": reported[0],
        "paper_max_ey_m": reported[1],
        "wall_time_s": result.metadata.get("wall_time_s"),
    }


def results_table(summary: dict) -> str:
    """The results as a markdown table (errors in mm, torques in N m)."""
    window = summary["window_start_s"]
    lines = [
        f"End-effector tracking error after the initial transient (t >= {window:g} s); "
        "torque peaks per joint (right wheel, left wheel, joint 1, joint 2).",
        "",
        "| disturbance | controller | max abs e_x [mm] | max abs e_y [mm] | RMS e_x [mm] | RMS e_y [mm] "
        "| peak abs tau, t >= window [N m] | peak abs tau, whole run [N m] | paper: e_x, e_y [mm] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in summary["rows"]:
        torques = ", ".join(f"{v:.2f}" for v in r["peak_tau_after_transient_Nm"])
        torques_all = ", ".join(f"{v:.1f}" for v in r["peak_tau_whole_run_Nm"])
        lines.append(
            f"| {r['disturbance']} | {r['controller']} | {1e3 * r['max_abs_ex_m']:.3f} | "
            f"{1e3 * r['max_abs_ey_m']:.3f} | {1e3 * r['rms_ex_m']:.3f} | {1e3 * r['rms_ey_m']:.3f} | "
            f"{torques} | {torques_all} | {1e3 * r['paper_max_ex_m']:.2f}, {1e3 * r['paper_max_ey_m']:.2f} |"
        )
    ratios = []
    for label in ("vibratory", "impact"):
        pd = next(r for r in summary["rows"] if r["disturbance"] == label and r["controller"] == "PD")
        dob = next(r for r in summary["rows"] if r["disturbance"] == label and r["controller"] == "PD-DOB")
        worst_pd = max(pd["max_abs_ex_m"], pd["max_abs_ey_m"])
        worst_dob = max(dob["max_abs_ex_m"], dob["max_abs_ey_m"])
        ratios.append(f"{label}: PD / PD-DOB max error = {worst_pd / worst_dob:.1f}")
    lines += ["", "; ".join(ratios) + f". Wall time {summary['wall_time_s']:.1f} s."]
    return "\n".join(lines)
