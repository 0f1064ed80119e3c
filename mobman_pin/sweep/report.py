"""The report of a sweep: per-variant statistics, distributions, the worst runs.

``mobman sweep-report DIR`` (also written at the end of ``mobman sweep``)
reads ``DIR/rows``, writes ``report.md`` and ``report.json`` (for each
variant and metric: median, 95th percentile, worst; the share of runs within
the tolerance; the runs that failed), ``cdf.png`` (the distribution of the
max tracking error per variant), ``parameters.png`` (the max error against
each swept parameter) and, for the worst run of each variant, the run
re-simulated and saved (``worst/VARIANT.npz``) and recorded as an HTML
animation (``worst/VARIANT.html``).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..common.docstrings import unit
from ..common.locks import locked
from ..exceptions import MobmanError
from ..results.result import atomic_write, write_json
from ..results.tables import markdown_table, markdown_text
from ..scenario.files import confine_urdf, key_doc, scenario_digest
from .spec import Sweep
from .store import COMPLETED, METRICS, own, read_rows, read_sweep

#: Metric labels in the report, with their unit scale (mm for errors).
LABELS = {
    "max_abs_e": ("max abs e (every axis) [mm]", 1e3),
    "rms_norm": ("RMS abs e [mm]", 1e3),
    "torque_noise": ("torque noise [N m]", 1.0),
    "peak_tau": ("peak abs tau [N m]", 1.0),
}


def statistics(rows: list[dict], tolerance: float) -> dict:
    """Per variant: run counts, failures, and median / p95 / worst of each metric."""
    out = {}
    for variant in dict.fromkeys(r["variant"] for r in rows):
        mine = [r for r in rows if r["variant"] == variant]
        ok = [r for r in mine if r["status"] in COMPLETED]
        degraded = [r for r in mine if r["status"] == "degraded"]
        stats = {
            "runs": len(mine),
            "ok": len(ok),
            "degraded": len(degraded),
            "failed": len(mine) - len(ok),
            "failures": [
                {"run": r["run"], "status": r["status"], "message": r["message"]}
                for r in mine
                if r["status"] not in COMPLETED
            ][:20],
            "degraded_reasons": _common_reasons(degraded),
        }
        for metric in METRICS:
            values = np.array([r[metric] for r in ok], dtype=float)
            values = values[np.isfinite(values)]
            stats[metric] = (
                {
                    "median": float(np.median(values)),
                    "p95": float(np.percentile(values, 95)),
                    "worst": float(values.max()),
                }
                if len(values)
                else None
            )
        errors = np.array([r["max_abs_e"] if r["status"] in COMPLETED else np.inf for r in mine], dtype=float)
        healthy = np.array([r["status"] in COMPLETED for r in mine], dtype=bool)
        within = errors <= tolerance
        stats["within_tolerance"] = float(np.mean(within & healthy)) if len(errors) else float("nan")
        stats["within_tolerance_any_health"] = float(np.mean(within)) if len(errors) else float("nan")
        worst = max(ok, key=lambda r: r["max_abs_e"]) if ok else None
        stats["worst_run"] = None if worst is None else worst["run"]
        out[variant] = stats
    return out


def _common_reasons(rows: list[dict], keep: int = 3) -> list[list]:
    """The most frequent limits the degraded runs are beyond, as [phrase, runs]: each reason's
    first words up to its numbers ("the right wheel needs mu >= ..."), counted once per run."""
    counts: dict[str, int] = {}
    for row in rows:
        for phrase in {_phrase(part) for part in str(row.get("status_reason", "")).split("; ") if part}:
            counts[phrase] = counts.get(phrase, 0) + 1
    return [[phrase, n] for phrase, n in sorted(counts.items(), key=lambda item: -item[1])[:keep]]


def _phrase(reason: str) -> str:
    """A health reason without its numbers: what kind of limit it is."""
    words = []
    for word in reason.split():
        if any(c.isdigit() for c in word):
            break
        words.append(word)
    return " ".join(words)


def report_table(stats: dict, tolerance: float, n_runs: int, name: str) -> str:
    """The statistics as markdown."""
    header = [
        "variant",
        "runs",
        "failed",
        "degraded",
        *(f"{LABELS[m][0]}: median, p95, worst" for m in LABELS),
        "within tolerance (any health)",
    ]
    rows = []
    for variant, s in stats.items():
        cells = []
        for metric, (_, scale) in LABELS.items():
            m = s[metric]
            cells.append(
                "-" if m is None else f"{scale * m['median']:.3g}, {scale * m['p95']:.3g}, {scale * m['worst']:.3g}"
            )
        rows.append(
            [
                variant,
                str(s["runs"]),
                str(s["failed"]),
                str(s["degraded"]),
                *cells,
                f"{100 * s['within_tolerance']:.1f} % ({100 * s['within_tolerance_any_health']:.1f} %)",
            ]
        )
    intro = (  # the package's text ("<=" meant); the name is a file name, checked where it is read
        f"Sweep `{name}`: {counted(n_runs, 'run')}. Median, 95th percentile and worst over the runs that completed; "
        "degraded: completed beyond a limit of the run's health (torque, joint speed, traction, lift-off, "
        f"slip, unsolved QP samples); within tolerance: share of all runs with max abs e <= {1e3 * tolerance:g} mm "
        "over every axis of the task, in health (and in any health)."
    )
    lines = [intro, "", *markdown_table(header, rows)]
    reasons = [
        f"{variant}: " + ", ".join(f"{phrase} ({n} runs)" for phrase, n in s["degraded_reasons"])
        for variant, s in stats.items()
        if s["degraded_reasons"]
    ]
    if reasons:
        lines += [
            "",
            markdown_text("Degraded runs, the most frequent limits they are beyond: " + "; ".join(reasons) + "."),
        ]
    return "\n".join(lines)


#: The fewest completed runs of a variant its sensitivity is computed from
#: (a correlation and three thirds need three points at least).
SENSITIVITY_RUNS: int = 3


def counted(n: int, noun: str) -> str:
    """``n`` and the noun, singular for one: "1 sample", "2 samples"."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _measured(rows: list[dict], variant: str) -> list[dict]:
    """A variant's completed runs with an error above zero (the sensitivity takes its log)."""
    return [r for r in rows if r["variant"] == variant and r["status"] in COMPLETED and r["max_abs_e"] > 0]


def sensitivity_runs(rows: list[dict]) -> int:
    """The most runs any variant's sensitivity could use (completed, error above zero)."""
    return max((len(_measured(rows, v)) for v in dict.fromkeys(r["variant"] for r in rows)), default=0)


def sensitivity(rows: list[dict], swept: list[str], tolerance: float) -> dict:
    """Per variant and numeric swept parameter: the correlation of log(max
    error) with the parameter, and the share within tolerance in the lower,
    middle and upper third of the parameter's sampled range (a variant with
    fewer than :data:`SENSITIVITY_RUNS` completed runs has none)."""
    out: dict[str, dict[str, dict[str, object]]] = {}
    for variant in dict.fromkeys(r["variant"] for r in rows):
        mine = _measured(rows, variant)
        errors = np.array([r["max_abs_e"] for r in mine])
        out[variant] = {}
        for key in swept:
            values = [r.get(f"param.{key}") for r in mine]
            if len(mine) < SENSITIVITY_RUNS or not all(isinstance(v, (int, float)) for v in values):
                continue
            x = np.array(values, dtype=float)
            edges = np.linspace(x.min(), x.max(), 4)
            thirds = [
                float(np.mean(errors[(x >= lo) & (x <= hi)] <= tolerance))
                if np.any((x >= lo) & (x <= hi))
                else float("nan")
                for lo, hi in zip(edges[:-1], edges[1:])
            ]
            correlation = float(np.corrcoef(x, np.log(errors))[0, 1]) if np.ptp(x) > 0 else float("nan")
            out[variant][key] = {
                "log_error_correlation": correlation,
                "within_tolerance_by_third": thirds,
                "thirds": edges.tolist(),
            }
    return out


def sensitivity_table(sens: dict, tolerance: float, runs: int | None = None) -> str:
    """The sensitivity as markdown; where it is empty, one line saying why:
    ``runs`` (:func:`sensitivity_runs`) below :data:`SENSITIVITY_RUNS`, or
    no numeric swept parameter."""
    if not any(sens.values()):
        if runs is not None and runs < SENSITIVITY_RUNS:
            return (
                f"Sensitivity: too few samples for a sensitivity table ({counted(runs, 'completed run')} of a "
                f"variant, fewer than {SENSITIVITY_RUNS})."
            )
        return "Sensitivity: no numeric swept parameter for a sensitivity table."
    rows = []
    for variant, by_key in sens.items():
        for key, v in by_key.items():
            thirds = ", ".join(
                f"{100 * t:.0f} %" if np.isfinite(t) else "no run" for t in v["within_tolerance_by_third"]
            )
            edges = v["thirds"]
            rows.append(
                [variant, f"{key} ({edges[0]:.3g} to {edges[-1]:.3g})", f"{v['log_error_correlation']:.2f}", thirds]
            )
    intro = (
        f"Sensitivity: correlation of log(max error) with each parameter, and the share of runs within "
        f"{1e3 * tolerance:g} mm in the lower, middle and upper third of its range."
    )
    header = ["variant", "parameter", "corr(log e)", "within tolerance by third"]
    return "\n".join([intro, "", *markdown_table(header, rows)])


def paired_ratios(rows: list[dict], first: str, second: str) -> dict | None:
    """For samples run with both variants: first's error / second's."""
    by: dict[object, dict[str, float]] = {}
    for r in rows:
        if r["status"] in COMPLETED:
            by.setdefault(r["sample"], {})[r["variant"]] = r["max_abs_e"]
    ratios = np.array([v[first] / v[second] for v in by.values() if first in v and second in v and v[second] > 0])
    if not len(ratios):
        return None
    return {
        "samples": int(len(ratios)),
        "median": float(np.median(ratios)),
        "min": float(ratios.min()),
        "p5": float(np.percentile(ratios, 5)),
        "share_second_better": float(np.mean(ratios > 1.0)),
    }


def check_rows(rows: list[dict], sweep: Sweep, folder: Path) -> None:
    """Rows that are this sweep's: each run one of its runs, with the
    sample and variant its index implies (run r is sample r // V of variant
    r % V), and a completed run's metrics finite and not negative (a
    folder may come from someone else; its numbers go into the report).

    Raises:
        MobmanError: The first row that is not, naming its run and column.
    """
    names = list(sweep.variants)
    for row in rows:
        run = row["run"]
        if not 0 <= run < sweep.n_runs:
            raise MobmanError(
                f"{folder}/rows holds run {run}, which sweep {sweep.name!r} does not have "
                f"(runs 0 to {sweep.n_runs - 1})"
            )
        sample, variant = divmod(run, len(names))
        if row["sample"] != sample or row["variant"] != names[variant]:
            raise MobmanError(
                f"{folder}/rows: run {run} is recorded as sample {row['sample']} of variant "
                f"{row['variant']!r}; in sweep {sweep.name!r} it is sample {sample} of {names[variant]!r}"
            )
        if row["status"] in COMPLETED:
            bad = next((m for m in METRICS if not (math.isfinite(row[m]) and row[m] >= 0)), None)
            if bad is not None:
                raise MobmanError(
                    f"{folder}/rows: run {run} completed with {bad} = {row[bad]!r}; a completed "
                    "run's metrics are finite and not negative"
                )


def report(folder: str | Path, tolerance: float | None = None, worst_runs: bool = True) -> dict:
    """Write the report of the sweep in ``folder``; returns its summary.

    The folder's lock (:func:`mobman_pin.common.locks.locked`) is held
    while its rows are read and the report written: a sweep still running
    in it, or another report, is refused.

    Raises:
        MobmanError: The folder holds no sweep (no rows or no sweep.json),
            or a file of it is not a regular file (a FIFO given as a part).
        FolderInUseError: Another process holds the folder (its pid named).
    """
    folder = Path(folder)
    sweep = read_sweep(folder)  # names that become paths are checked as they are read
    with locked(folder, "a sweep's report"):
        return _report(folder, sweep, tolerance, worst_runs)


def _report(folder: Path, sweep: Sweep, tolerance: float | None, worst_runs: bool) -> dict:
    """:func:`report`'s work, once the folder is held."""
    rows = read_rows(folder)
    if not rows:
        raise MobmanError(f"{folder}/rows holds no completed run yet")
    check_rows(rows, sweep, folder)
    by_run = {r["run"]: r for r in rows}
    tolerance = sweep.tolerance if tolerance is None else tolerance
    stats = statistics(rows, tolerance)
    variants = list(stats)
    swept = sweep.swept_keys
    summary: dict[str, Any] = {
        "name": sweep.name,
        "runs_planned": sweep.n_runs,
        "runs_done": len(rows),
        "tolerance_m": tolerance,
        "variants": stats,
        "swept": swept,
    }
    if len(variants) >= 2:  # every other variant against the second (the sweeps' reference: PD-DOB)
        reference = variants[1]
        summary["paired"] = {
            f"{v} / {reference}": paired_ratios(rows, v, reference) for v in variants if v != reference
        }
    worst = _worst_scenarios(stats, sweep, by_run, folder) if worst_runs else {}  # checked before writing
    figures = {
        "cdf": _plot_cdf(rows, variants, tolerance, folder / "cdf.png", sweep.name),
        "parameters": _plot_parameters(rows, variants, swept, sweep.base, folder / "parameters.png"),
        **_worst(worst, stats, own(folder / "worst", "worst-run folder")),
    }
    summary["figures"] = {k: str(v) for k, v in figures.items() if v is not None}
    text = report_table(stats, tolerance, len(rows), sweep.name)
    for label, p in summary.get("paired", {}).items():
        if p:
            text += (
                f"\n\nPaired by sample ({counted(p['samples'], 'sample')}): {label} max error, median "
                f"{p['median']:.3g}, 5th percentile {p['p5']:.3g}, smallest {p['min']:.3g}; "
                f"{variants[1]} better on {100 * p['share_second_better']:.1f} % of the samples."
            )
    for variant, st in stats.items():
        if st["worst_run"] is not None:
            worst = by_run[st["worst_run"]]
            params = ", ".join(  # a value read from the rows (a choice's text) is escaped: no HTML, no line break
                markdown_text(
                    f"{k} = {worst[f'param.{k}']:.3g}"
                    if isinstance(worst[f"param.{k}"], float)
                    else f"{k} = {worst[f'param.{k}']}"
                )
                for k in swept
            )
            text += f"\n\nWorst {variant} run: {st['worst_run']} ({1e3 * worst['max_abs_e']:.1f} mm): {params}."
            saturation = st.get("worst_run_saturation")
            if saturation and np.isfinite(saturation["limits_Nm"]).any():
                text += (
                    " Re-simulated, its commanded torque exceeds the limits ("
                    + ", ".join(f"{v:g}" for v in saturation["limits_Nm"])
                    + " N m) in "
                    + ", ".join(f"{100 * v:.1f} %" for v in saturation["share_of_samples_saturated"])
                    + " of the samples after the transient (peaks "
                    + ", ".join(f"{v:.1f}" for v in saturation["peak_commanded_Nm"])
                    + " N m)."
                )
            held = saturation.get("share_of_samples_at_a_qp_bound") if saturation else None
            if held is not None:
                bounds = ", ".join(f"{lo:g}..{hi:g}" for lo, hi in zip(*saturation["qp_bounds_Nm"]))
                text += (
                    f" Its QP (bounds {bounds} N m) holds one in "
                    + ", ".join(f"{100 * v:.1f} %" for v in held)
                    + " of the samples after the transient."
                )
    summary["sensitivity"] = sensitivity(rows, swept, tolerance)
    text += "\n\n" + sensitivity_table(summary["sensitivity"], tolerance, sensitivity_runs(rows))
    summary["table"] = text
    write_json(folder / "report.json", summary)
    atomic_write(folder / "report.md", lambda h: h.write(text + "\n"), binary=False)
    return summary


def _plot_cdf(rows, variants, tolerance, path: Path, name: str) -> Path:
    from ..results.plots import pyplot, save_figure, styles

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for variant, (color, dash) in zip(variants, styles(len(variants))):
        errors = np.sort([1e3 * r["max_abs_e"] for r in rows if r["variant"] == variant and r["status"] in COMPLETED])
        if len(errors):
            ax.step(
                errors,
                np.arange(1, len(errors) + 1) / len(errors),
                where="post",
                color=color,
                ls=dash,
                label=f"{variant} ({len(errors)} runs)",
            )
    ax.axvline(1e3 * tolerance, color="black", ls="--", lw=0.8, label=f"tolerance {1e3 * tolerance:g} mm")
    ax.set_xscale("log")
    ax.set_xlabel("max abs tracking error after the transient [mm]")
    ax.set_ylabel("share of runs")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(f"Sweep {name}: distribution of the max tracking error")
    fig.tight_layout()
    return save_figure(fig, path)


def _plot_parameters(rows, variants, swept: list[str], base, path: Path) -> Path | None:
    from ..results.plots import pyplot, save_figure, styles

    numeric = [k for k in swept if all(isinstance(r.get(f"param.{k}"), (int, float)) for r in rows)]
    if not numeric:
        return None
    plt = pyplot()
    columns = min(3, len(numeric))
    lines = math.ceil(len(numeric) / columns)
    fig, axes = plt.subplots(lines, columns, figsize=(4.2 * columns, 3.3 * lines), squeeze=False)
    for ax, key in zip(axes.flat, numeric):
        for variant, (color, _) in zip(variants, styles(len(variants))):
            mine = [r for r in rows if r["variant"] == variant and r["status"] in COMPLETED]
            ax.scatter(
                [r[f"param.{key}"] for r in mine],
                [1e3 * r["max_abs_e"] for r in mine],
                s=6,
                alpha=0.5,
                color=color,
                label=variant,
            )
        ax.set_yscale("log")
        ax.set_xlabel(axis_label(base, key), fontsize=8)
        ax.set_ylabel("max abs e [mm]", fontsize=8)
        ax.grid(alpha=0.3, which="both")
    for ax in list(axes.flat)[len(numeric) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=8)
    fig.suptitle("Max tracking error against each swept parameter")
    fig.tight_layout()
    return save_figure(fig, path)


def axis_label(base, key: str) -> str:
    """A swept key with its unit, from its record's docstring: ``uncertainty.payload [kg]``."""
    doc = key_doc(base, key)
    found = unit(doc) if doc else None
    return f"{key} [{found}]" if found else key


def _worst_scenarios(stats, sweep: Sweep, by_run: dict, folder: Path) -> dict:
    """The scenario of each variant's worst run, checked to be the one its
    row was computed from (the digest the row recorded)."""
    out = {}
    for variant, s in stats.items():
        if s["worst_run"] is None:
            continue
        scenario, _ = sweep.scenario(s["worst_run"])
        recorded = by_run[s["worst_run"]]["digest"]
        if scenario_digest(scenario) != recorded:
            raise MobmanError(
                f"run {s['worst_run']} of {folder}/rows was not computed from its sweep.json: "
                f"its scenario's digest is {recorded}, the sweep's {scenario_digest(scenario)}"
            )
        urdf = confine_urdf(scenario.robot.urdf, folder / "sweep.json")  # a path sweep.json names
        out[variant] = scenario.replace(robot=dataclasses.replace(scenario.robot, urdf=urdf))  # the one loaded
    return out


def _worst(scenarios: dict, stats, folder: Path) -> dict:
    """Re-simulate, save and record the worst run of each variant."""
    from ..scenario.experiment import run, save_run

    out: dict[str, Path | str] = {}
    for variant, scenario in scenarios.items():
        robot = scenario.robot.load()
        result = run(scenario, robot)
        limits = scenario.actuators.limit_vector(robot)
        late = result.window(scenario.timing.window_start)
        assert result.tau_commanded is not None  # SimulationResult.__post_init__ fills it
        stats[variant]["worst_run_saturation"] = {
            "limits_Nm": limits.tolist(),
            "share_of_samples_saturated": (np.abs(result.tau_commanded[late]) > limits).mean(axis=0).tolist(),
            "peak_commanded_Nm": np.abs(result.tau_commanded[late]).max(axis=0).tolist(),
        }
        if result.qp_active is not None:  # the QP's torque never exceeds a limit: say where it held one
            held = result.qp_active[late] != 0
            stats[variant]["worst_run_saturation"]["share_of_samples_at_a_qp_bound"] = held.mean(axis=0).tolist()
            lo, hi = scenario.controller.bounds(robot.k, limits)
            stats[variant]["worst_run_saturation"]["qp_bounds_Nm"] = [lo.tolist(), hi.tolist()]
        save_run(result, folder, variant)  # variant names are checked as file names when rows are read
        out[f"worst_{variant}"] = folder / f"{variant}.npz"
        try:
            from ..viewer import save_html

            out[f"worst_{variant}_html"] = save_html(robot, result, folder / f"{variant}.html")
        except MobmanError as exc:  # no Meshcat, a run too short or too long to record: the rest stands
            out[f"worst_{variant}_html_not_written"] = str(exc)
    return out
