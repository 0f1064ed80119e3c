"""The paper's section 5, reproduced: PD against PD-DOB under vibratory and
impact disturbances with model uncertainty; figures 3-8 and the results table.
Then the same impact experiment on a physical robot (encoders, odometry,
delay, torque limits, lag, friction: ``physical_impact.toml``) with PD, the
paper's observer and the tuned second-order one; TIAGo's redundant arm under
the same controller (``tiago_circle.toml``); and the observer tuning study
behind the physical robot's tuning (:mod:`mobman_pin.tuning`).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import numpy as np

from . import paper
from .experiment import run, save_run, versions
from .interrupts import deferred
from .metrics import TrackingMetrics, tracking_metrics
from .results import SimulationResult, atomic_write, write_json
from .scenario import ObserverSettings, Scenario, load_scenario, shipped_scenario

EXPERIMENTS = (("vibratory", "paper_vibratory", (3, 4, 5)), ("impact", "paper_impact", (6, 7, 8)))
PHYSICAL = "physical_impact"
TIAGO = "tiago_circle"


def controller_variants(scenario: Scenario) -> dict[str, Scenario]:
    """PD (observer off) and PD-DOB (the scenario's observer) of one scenario."""
    pd = scenario.replace(observer=ObserverSettings("off", scenario.observer.gains))
    return {"PD": pd, "PD-DOB": scenario}


def physical_variants(scenario: Scenario) -> dict[str, Scenario]:
    """PD, PD-DOB with the paper's first-order observer and gains, and
    PD-DOB with the scenario's own (tuned) observer."""
    paper_dob = scenario.replace(observer=ObserverSettings(scenario.observer.form))
    return {"PD": controller_variants(scenario)["PD"], "PD-DOB paper": paper_dob, "PD-DOB tuned": scenario}


def _slug(text: str) -> str:
    return text.lower().replace("-", "_").replace(" ", "_")


def reproduce(
    out: str | Path,
    overrides: list[str] | None = None,
    progress: Callable[[str, float], Callable[[float], None]] | None = None,
    html: bool = True,
    tuning: bool = True,
) -> dict:
    """Run the paper's four simulations, the physical robot's three and the
    tuning study; write figures, tables and runs into ``out``.

    Args:
        out: Output folder (created).
        overrides: ``key=value`` scenario overrides applied to both experiments.
        progress: Given a run label and its duration [s], returns a progress
            callback (called with the simulated time), or None for none.
        html: Also write Meshcat HTML recordings of the PD-DOB impact run and
            of TIAGo (skipped if meshcat is not installed).
        tuning: Also run the observer tuning study (15 runs).

    Returns:
        The summary written to ``results.json``.
    """
    from . import plots

    out = Path(out)
    start = time.perf_counter()
    robot = None
    rows, figures, runs = [], {}, {}

    def run_all(label: str, variants: dict[str, Scenario], window: float, robot) -> dict[str, SimulationResult]:
        results = {}
        for controller, variant in variants.items():
            tag = f"{label}_{_slug(controller)}"
            results[controller] = run(variant, robot, progress(tag, variant.timing.duration) if progress else None)
            if results[controller].partial:  # a signal: keep what was computed, stop the whole job
                with deferred():
                    save_run(results[controller], out / "runs", f"{tag}_partial")
                raise KeyboardInterrupt
            with deferred():
                save_run(results[controller], out / "runs", tag)
            runs[tag] = str(out / "runs" / f"{tag}.npz")
            rows.append(_row(label, controller, tracking_metrics(results[controller], window), results[controller]))
        return results

    for label, scenario_name, numbers in EXPERIMENTS:
        scenario = load_scenario(shipped_scenario(scenario_name), overrides)
        robot = robot or scenario.robot.load()
        window = scenario.timing.window_start
        results = run_all(label, controller_variants(scenario), window, robot)
        dob = results["PD-DOB"]
        f_d, f_e, f_t = numbers
        figures[f"fig{f_d}"] = plots.plot_disturbances(
            dob, out / f"fig{f_d}_{label}_disturbances.png",
            f"Fig. {f_d}: {label} disturbances at the wheels and joints",
        )
        figures[f"fig{f_e}"] = plots.plot_tracking_errors(
            results, out / f"fig{f_e}_{label}_tracking_errors.png",
            f"Fig. {f_e}: end-effector tracking errors, {label} disturbances", window,
        )
        figures[f"fig{f_t}"] = plots.plot_torques(
            results, out / f"fig{f_t}_{label}_torques.png",
            f"Fig. {f_t}: input torques, {label} disturbances", window,
        )
        figures[f"path_{label}"] = plots.plot_paths(
            results, out / f"path_{label}.png", f"End-effector path, {label} disturbances"
        )
        if html and label == "impact":
            figures["html"] = _recording(robot, dob, out / "impact_pd_dob.html")

    physical = load_scenario(shipped_scenario(PHYSICAL), overrides)
    physical_window = physical.timing.window_start
    results = run_all("physical", physical_variants(physical), physical_window, robot)
    figures["physical_errors"] = plots.plot_tracking_errors(
        results, out / "physical_tracking_errors.png",
        "Physical robot (encoders, delay, torque limits, lag, friction): tracking errors, impacts", physical_window,
    )
    figures["physical_torques"] = plots.plot_torques(
        results, out / "physical_torques.png", "Physical robot: torques reaching the plant, impacts", physical_window,
    )
    figures["physical_disturbances"] = plots.plot_disturbances(
        results["PD-DOB tuned"], out / "physical_disturbances.png",
        "Physical robot: impacts and the tuned observer's estimate (impacts + friction + model error)",
    )
    tiago = load_scenario(shipped_scenario(TIAGO), overrides)
    tiago_robot = tiago.robot.load()
    tiago_window = tiago.timing.window_start
    results = run_all("tiago", controller_variants(tiago), tiago_window, tiago_robot)
    figures["tiago_errors"] = plots.plot_tracking_errors(
        results, out / "tiago_tracking_errors.png", "TIAGo: end-effector tracking errors (x, y, z), impacts",
        tiago_window, axes_shown="xyz",
    )
    figures["tiago_torques"] = plots.plot_torques(
        results, out / "tiago_torques.png", "TIAGo: torques at the wheels and the arm joints", tiago_window,
    )
    tiago_joints = _joint_report(tiago_robot, results["PD-DOB"])
    figures["tiago_joints"] = plots.plot_joint_positions(
        results["PD-DOB"], tiago_joints["angles"], tiago_joints["lower"], tiago_joints["upper"],
        list(tiago_robot.arm_joints), out / "tiago_joint_positions.png",
        "TIAGo, PD-DOB: arm joint positions against their URDF limits",
    )
    if html:
        figures["tiago_html"] = _recording(tiago_robot, results["PD-DOB"], out / "tiago_pd_dob.html")
    study = None
    if tuning:
        from .tuning import observer_tuning, write_study

        study = observer_tuning(physical, robot=robot, progress=progress)
        with deferred():
            figures.update({f"tuning_{k}": v for k, v in write_study(study, out).items()})
    summary = {
        "window_start_s": window,
        "physical_window_start_s": physical_window,
        "physical_observer": physical.to_dict()["observer"],
        "physical_setup": _physical_setup(physical, robot),
        "tiago_setup": _tiago_setup(tiago),
        "tiago_window_start_s": tiago_window,
        "tiago": {"theta_star": results["PD-DOB"].metadata["theta_star"],
                  "o_star": results["PD-DOB"].metadata["o_star"],
                  "closest_limit_rad": tiago_joints["closest"], "closest_joint": tiago_joints["closest_joint"],
                  "redundancy": results["PD-DOB"].metadata["redundancy"]},
        "rows": rows,
        "tuning": study,
        "figures": {k: str(v) for k, v in figures.items() if v is not None},
        "runs": runs,
        "wall_time_s": time.perf_counter() - start,
        "versions": versions(),
    }
    with deferred():
        write_json(out / "results.json", summary)
        atomic_write(out / "results.md", lambda h: h.write(results_table(summary) + "\n"), binary=False)
    return summary


def _physical_setup(scenario: Scenario, robot) -> str:
    """The physical robot's sensing and actuation in words, from its records."""
    sensors, actuators = scenario.sensors, scenario.actuators
    counts = sorted(set(np.atleast_1d(sensors.counts).tolist()))
    bits = ", ".join(f"2^{int(np.log2(c))}" if c and 2 ** int(np.log2(c)) == c else f"{c}" for c in counts)
    rates = (f"rates differenced and filtered at {sensors.velocity_cutoff:g} Hz" if sensors.velocity_cutoff
             else "rates differenced")
    delay = {0: "no delay", 1: "one period of delay"}.get(sensors.delay, f"{sensors.delay} periods of delay")
    limits = "/".join(f"{v:g}" for v in actuators.limit_vector(robot))
    friction = "friction" if scenario.friction.active else "no friction"
    return (f"`{scenario.name}`: {bits}-count encoders, {rates}, {sensors.pose}, {delay}, torque limits {limits} N m, "
            f"{1e3 * actuators.lag:g} ms lag, {friction}")


def _tiago_setup(scenario: Scenario) -> str:
    """TIAGo's task, disturbance and uncertainty in words, from its records."""
    arm, impact, u = scenario.arm_reference, scenario.disturbance, scenario.uncertainty
    plane = "-".join(getattr(arm, "plane", "xy"))
    return (f"TIAGo ({len(scenario.robot.arm)}-joint arm on a differential drive, `{scenario.name}`): y1 on a "
            f"{scenario.reference.radius:g} m circle, the end effector on a {1e2 * arm.radius:g} cm circle in the "
            f"base's {plane} plane, impacts of {impact.amplitude:g} N m, links "
            f"{100 * (u.arm_mass_scale - 1):.0f} % heavier and a {u.payload:g} kg payload")


def _joint_report(robot, result: SimulationResult) -> dict:
    """The arm's angles over a run and its closest approach to a URDF limit."""
    from .outputs import arm_limits

    lower, upper = arm_limits(robot)
    angles = np.array([robot.joint_positions(q)[2:] for q in result.q])
    margin = np.minimum(angles - lower, upper - angles).min(axis=0)
    worst = int(np.argmin(margin))
    return {"angles": angles, "lower": lower, "upper": upper, "closest": float(margin[worst]),
            "closest_joint": robot.arm_joints[worst]}


def _recording(robot, result, path: Path) -> Path | None:
    """The Meshcat recording, or None (with the figures kept) without meshcat."""
    from .viewer import MeshcatUnavailable, save_html

    try:
        return save_html(robot, result, path)
    except MeshcatUnavailable:
        return None


def _row(label: str, controller: str, m: TrackingMetrics, result: SimulationResult) -> dict:
    reported = paper.REPORTED_ERRORS.get((label, controller), (None, None))
    return {
        "disturbance": label,
        "controller": controller,
        "max_abs_ex_m": m.max_abs_ex,
        "max_abs_ey_m": m.max_abs_ey,
        "rms_ex_m": m.rms_ex,
        "rms_ey_m": m.rms_ey,
        "max_abs_ez_m": m.max_abs_ez,
        "rms_ez_m": m.rms_ez,
        "peak_tau_after_transient_Nm": list(m.peak_tau),
        "peak_tau_whole_run_Nm": list(m.peak_tau_all),
        "torque_noise_Nm": m.torque_noise,
        "paper_max_ex_m": reported[0],
        "paper_max_ey_m": reported[1],
        "wall_time_s": result.metadata.get("wall_time_s"),
    }


def results_table(summary: dict) -> str:
    """Both results tables as markdown (errors in mm, torques in N m): the
    paper's setting, then with a physical robot's sensors and actuators."""
    window = summary["window_start_s"]
    paper_rows = [r for r in summary["rows"] if r["disturbance"] in ("vibratory", "impact")]
    lines = [
        "The paper's setting. End-effector tracking error after the initial transient "
        f"(t >= {window:g} s); torque peaks per joint (right wheel, left wheel, joint 1, joint 2).",
        "",
        "| disturbance | controller | max abs e_x [mm] | max abs e_y [mm] | RMS e_x [mm] | RMS e_y [mm] "
        "| peak abs tau, t >= window [N m] | peak abs tau, whole run [N m] | paper: e_x, e_y [mm] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in paper_rows:
        torques = ", ".join(f"{v:.2f}" for v in r["peak_tau_after_transient_Nm"])
        torques_all = ", ".join(f"{v:.1f}" for v in r["peak_tau_whole_run_Nm"])
        lines.append(
            f"| {r['disturbance']} | {r['controller']} | {1e3 * r['max_abs_ex_m']:.3f} | "
            f"{1e3 * r['max_abs_ey_m']:.3f} | {1e3 * r['rms_ex_m']:.3f} | {1e3 * r['rms_ey_m']:.3f} | "
            f"{torques} | {torques_all} | {1e3 * r['paper_max_ex_m']:.2f}, {1e3 * r['paper_max_ey_m']:.2f} |"
        )
    ratios = []
    for label in ("vibratory", "impact"):
        pd = _find(paper_rows, label, "PD")
        ratios.append(f"{label}: PD / PD-DOB max error = {_worst(pd) / _worst(_find(paper_rows, label, 'PD-DOB')):.1f}")
    lines += ["", "; ".join(ratios) + "."]
    physical = [r for r in summary["rows"] if r["disturbance"] == "physical"]
    if physical:
        observer = summary["physical_observer"]
        gains = ", ".join(f"{g:g}" for g in sorted(set(observer["gains"])))
        lines += [
            "",
            f"With a physical robot's sensors and actuators ({summary['physical_setup']}); the tuned observer is "
            f"of order {observer['order']} with l = {gains} 1/s. t >= {summary['physical_window_start_s']:g} s.",
            "",
            "| controller | max abs e_x [mm] | max abs e_y [mm] | RMS e_x [mm] | RMS e_y [mm] "
            "| peak abs tau, t >= window [N m] | torque noise [N m] |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in physical:
            torques = ", ".join(f"{v:.2f}" for v in r["peak_tau_after_transient_Nm"])
            lines.append(
                f"| {r['controller']} | {1e3 * r['max_abs_ex_m']:.3f} | {1e3 * r['max_abs_ey_m']:.3f} | "
                f"{1e3 * r['rms_ex_m']:.3f} | {1e3 * r['rms_ey_m']:.3f} | {torques} | {r['torque_noise_Nm']:.3f} |"
            )
        pd = _worst(_find(physical, "physical", "PD"))
        lines += ["", f"PD / PD-DOB paper max error = {pd / _worst(_find(physical, 'physical', 'PD-DOB paper')):.1f}; "
                  f"PD / PD-DOB tuned = {pd / _worst(_find(physical, 'physical', 'PD-DOB tuned')):.1f}."]
    tiago = [r for r in summary["rows"] if r["disturbance"] == "tiago"]
    if tiago:
        info = summary["tiago"]
        lines += [
            "",
            f"{summary['tiago_setup']}; t >= {summary['tiago_window_start_s']:g} s. th* = {np.round(info['theta_star'], 3).tolist()} rad, "
            f"o* = {np.round(info['o_star'], 3).tolist()} m; closest approach to a joint limit "
            f"{info['closest_limit_rad']:.3f} rad ({info['closest_joint']}, PD-DOB).",
            "",
            "| controller | max abs e_x [mm] | max abs e_y [mm] | max abs e_z [mm] | RMS e_x [mm] | RMS e_y [mm] "
            "| RMS e_z [mm] | torque noise [N m] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in tiago:
            lines.append(
                f"| {r['controller']} | {1e3 * r['max_abs_ex_m']:.3f} | {1e3 * r['max_abs_ey_m']:.3f} | "
                f"{1e3 * r['max_abs_ez_m']:.3f} | {1e3 * r['rms_ex_m']:.3f} | {1e3 * r['rms_ey_m']:.3f} | "
                f"{1e3 * r['rms_ez_m']:.3f} | {r['torque_noise_Nm']:.3f} |"
            )
        worst = {r["controller"]: max(r["max_abs_ex_m"], r["max_abs_ey_m"], r["max_abs_ez_m"]) for r in tiago}
        lines += ["", f"PD / PD-DOB max error (x, y, z) = {worst['PD'] / worst['PD-DOB']:.1f}."]
    if summary.get("tuning"):
        from .tuning import tuning_table

        lines += ["", tuning_table(summary["tuning"])]
    lines += ["", f"Wall time {summary['wall_time_s']:.1f} s."]
    return "\n".join(lines)


def _find(rows: list[dict], label: str, controller: str) -> dict:
    return next(r for r in rows if r["disturbance"] == label and r["controller"] == controller)


def _worst(row: dict) -> float:
    return max(row["max_abs_ex_m"], row["max_abs_ey_m"])
