"""``mobman reproduce``: the paper's section 5 (:mod:`~mobman_pin.studies.reproduce_paper`),
the same impact experiment on a physical robot
(:mod:`~mobman_pin.studies.reproduce_physical`), TIAGo's redundant arm under the same
controller (:mod:`~mobman_pin.studies.reproduce_tiago`), the observer tuning
study behind the physical robot's tuning (:mod:`~mobman_pin.studies.observer_tuning`),
clipping against the torque-limited QP (:mod:`~mobman_pin.studies.reproduce_qp`),
every control law tuned to one noise budget (:mod:`~mobman_pin.studies.reproduce_laws`),
the MuJoCo section (the slip study, :mod:`~mobman_pin.studies.reproduce_slip`;
skipped with one printed line without ``mujoco``), into one folder, their
runs on the machine's cores (:mod:`~mobman_pin.studies.pool`); ``results.json``
and the results tables, each section written by its experiment with one table writer
(:func:`mobman_pin.results.tables.markdown_table`).
"""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path
from typing import Callable

from ..common.interrupts import deferred
from ..mujoco.model import MUJOCO_INSTALL
from ..results.result import atomic_write, write_json
from ..scenario.experiment import versions
from ..scenario.files import scenario_table
from .pool import Pool, Progress, RunProgress, make_pool
from .reproduce_paper import paper_table, plan_paper
from .reproduce_physical import physical_setup, physical_table, plan_physical
from .reproduce_runs import Runs
from .reproduce_tiago import plan_tiago, tiago_setup, tiago_table


def reproduce(
    out: str | Path,
    overrides: list[str] | None = None,
    progress: Progress | None = None,
    html: bool = True,
    tuning: bool = True,
    mujoco: bool = True,
    workers: int = 1,
) -> dict:
    """Run the paper's four simulations, the physical robot's three, TIAGo's
    two and the studies; write figures, tables and runs into ``out``.

    Every section first hands its runs to one pool (:mod:`~mobman_pin.studies.pool`),
    then collects them in turn and writes its figures: with ``workers`` > 1
    the runs are computed on that many worker processes while the figures of
    the sections already done are written; the results are those of the
    serial reproduction (``workers = 1``, every run in this process) to the digit.

    Args:
        out: Output folder (created).
        overrides: ``key=value`` scenario overrides applied to every experiment.
        progress: The line over every run (None: none).
        html: Also write Meshcat HTML recordings of the PD-DOB impact run and
            of TIAGo (skipped if meshcat is not installed).
        tuning: Also run the observer tuning study (15 runs) and the control
            laws' (:func:`~mobman_pin.studies.law_tuning.law_tuning`, one run per
            knob value), which says whether the shipped gains are its choice.
        mujoco: Also run the MuJoCo section (:func:`run_mujoco`, 36 runs of
            30 s on MuJoCo's plant, and TIAGo on both plants).
        workers: Runs computed at a time: 1 in this process, more on worker processes.

    Returns:
        The summary written to ``results.json``.

    Raises:
        KeyboardInterrupt: A signal stopped the reproduction (each run it
            stopped saved as ``runs/<tag>_partial``; no results.md).
    """
    out = Path(out)
    start = time.perf_counter()
    with make_pool(workers, progress) as pool:
        summary = _reproduce(pool, out, overrides, html, tuning, mujoco)
    summary["wall_time_s"] = time.perf_counter() - start
    summary["workers"] = workers
    summary["versions"] = versions()
    with deferred():
        write_json(out / "results.json", summary)
        atomic_write(out / "results.md", lambda h: h.write(results_table(summary) + "\n"), binary=False)
    return summary


def _reproduce(pool: Pool, out: Path, overrides: list[str] | None, html: bool, tuning: bool, mujoco: bool) -> dict:
    """:func:`reproduce`'s sections on ``pool``: every run handed over, then collected section by section."""
    from .reproduce_laws import plan_law_comparison
    from .reproduce_qp import plan_qp_comparison

    runs = Runs(out, pool)
    paper = plan_paper(runs, overrides, html)
    physical, physical_runs = plan_physical(runs, overrides)
    tiago, tiago_runs = plan_tiago(runs, overrides, html)
    study_runs = law_runs = None
    if tuning:
        from .law_tuning import plan_law_tuning, tuned_values
        from .observer_tuning import plan_observer_tuning, write_study

        study_runs = plan_observer_tuning(pool, physical)
        law_runs = plan_law_tuning(pool, physical)
    qp_runs = plan_qp_comparison(pool, overrides)
    laws_runs = plan_law_comparison(pool, overrides)
    mujoco_runs = plan_mujoco(pool, out, overrides) if mujoco else None

    window, robot, figures = paper()
    physical_window, shown = physical_runs()
    figures.update(shown)
    tiago_window, results, tiago_joints, shown = tiago_runs()
    figures.update(shown)
    study = law_study = section = None
    if study_runs is not None:
        study = study_runs()
        with deferred():
            figures.update({f"tuning_{k}": v for k, v in write_study(study, out).items()})
        pool.figures([figures["tuning_figure"]])
    if law_runs is not None:
        law_study = law_runs()
        shipped = tuned_values()
        law_study["matches_shipped"] = {
            kind: law["values"] == shipped.get(kind) for kind, law in law_study["laws"].items()
        }
    torque_limits = qp_runs()
    laws = laws_runs()
    if mujoco_runs is not None:
        section, shown = mujoco_runs()
        figures.update(shown)
    return {
        "window_start_s": window,
        "physical_window_start_s": physical_window,
        "physical_observer": scenario_table(physical)["observer"],
        "physical_setup": physical_setup(physical, robot),
        "tiago_setup": tiago_setup(tiago),
        "tiago_window_start_s": tiago_window,
        "tiago": {
            "theta_star": results["PD-DOB"].metadata["theta_star"],
            "o_star": results["PD-DOB"].metadata["o_star"],
            "closest_limit_rad": tiago_joints["closest"],
            "closest_joint": tiago_joints["closest_joint"],
            "redundancy": results["PD-DOB"].metadata["redundancy"],
        },
        "rows": runs.rows,
        "tuning": study,
        "torque_limits": torque_limits,
        "laws": laws,
        "law_tuning": law_study,
        "overrides": list(overrides or []),
        "mujoco": section,
        "figures": {k: str(v) for k, v in figures.items() if v is not None},
        "runs": runs.runs,
    }


#: The line ``reproduce`` prints (and results.md holds) when the MuJoCo
#: section is skipped for want of ``mujoco``.
MUJOCO_SKIPPED: str = f"MuJoCo section skipped: mujoco is not installed ({MUJOCO_INSTALL})"


def run_mujoco(
    out: Path,
    overrides: list[str] | None,
    progress: RunProgress | None,
    conditions: tuple | None = None,
    tiago: bool = True,
) -> tuple[dict, dict]:
    """The MuJoCo section of ``reproduce`` in this process (``progress``:
    per-run callbacks): :func:`plan_mujoco`'s, collected."""
    return plan_mujoco(Pool(per_run=progress), out, overrides, conditions, tiago)()


def plan_mujoco(
    pool: Pool,
    out: Path,
    overrides: list[str] | None,
    conditions: tuple | None = None,
    tiago: bool = True,
) -> Callable[[], tuple[dict, dict]]:
    """The MuJoCo section of ``reproduce``: the slip study
    (:func:`~mobman_pin.studies.reproduce_slip.slip_study`) and its figure, then
    TIAGo on both plants (:func:`~mobman_pin.studies.reproduce_mujoco.tiago_comparison`),
    their runs handed to ``pool``; or, without ``mujoco``, :data:`MUJOCO_SKIPPED`
    printed and recorded. ``conditions`` narrows the study (None: all of
    :data:`~mobman_pin.studies.reproduce_slip.CONDITIONS`); ``tiago=False`` leaves
    TIAGo out.

    Returns:
        What collects the runs and writes the figure, returning (the section
        for ``results.json``: ``{"slip": rows, "tiago": rows}`` or
        ``{"skipped": line}``, the figures written by name).
    """
    if importlib.util.find_spec("mujoco") is None:
        print(MUJOCO_SKIPPED)
        return lambda: ({"skipped": MUJOCO_SKIPPED}, {})
    from .reproduce_mujoco import plan_tiago_comparison
    from .reproduce_slip import plan_slip_study, plot_slip_study, summary_rows

    slip = plan_slip_study(pool, overrides, conditions)
    both = plan_tiago_comparison(pool, overrides) if tiago else None

    def finish() -> tuple[dict, dict]:
        rows = slip()
        section = {"slip": summary_rows(rows)}
        with deferred():
            figures = {"slip_study": plot_slip_study(rows, out / "slip_study.png")}
        pool.figures(figures.values())
        if both is not None:
            section["tiago"] = both()
        return section, figures

    return finish


def mujoco_table(summary: dict) -> list[str]:
    """The MuJoCo section's lines of results.md: the slip study's table, or the line saying it was skipped."""
    section = summary.get("mujoco")
    if not section:
        return []
    if "skipped" in section:
        return ["", section["skipped"]]
    from .reproduce_slip import slip_table

    lines = ["", *slip_table(section["slip"])]
    if section.get("tiago"):
        from .reproduce_mujoco import tiago_plant_table

        lines += ["", *tiago_plant_table(section["tiago"])]
    return lines


def results_table(summary: dict) -> str:
    """Every results table as markdown (errors in mm, torques in N m): the
    paper's setting, a physical robot's sensors and actuators, TIAGo, the
    tuning study, the MuJoCo section, and the wall time."""
    lines = []
    if summary.get("overrides"):  # the captions state the shipped reproduction's durations and windows
        lines += [
            f"**This reproduction ran with --set {', '.join(summary['overrides'])}.** The captions below state "
            "the full reproduction's durations and windows; the rows are these runs'.",
            "",
        ]
    lines += paper_table(summary) + physical_table(summary) + tiago_table(summary)
    if summary.get("tuning"):
        from .observer_tuning import tuning_table

        lines += ["", tuning_table(summary["tuning"])]
    if summary.get("torque_limits"):
        from .reproduce_qp import qp_table

        lines += ["", *qp_table(summary["torque_limits"])]
    if summary.get("law_tuning"):
        from .law_tuning import law_tuning_table

        study = summary["law_tuning"]
        differ = [kind for kind, same in study["matches_shipped"].items() if not same]
        lines += ["", *law_tuning_table(study), ""]
        lines.append(
            "The shipped gains (mobman_pin/tuned_laws.toml) are this study's choice."
            if not differ
            else f"This study chose otherwise than the shipped gains for {', '.join(differ)}"
            + (
                " because its runs were changed by --set (the shipped gains are the study of the shipped scenario)"
                if summary.get("overrides")
                else " (python -m mobman_pin.studies.law_tuning --write ships its choice)"
            )
            + "; the comparison below ran the shipped gains."
        )
    if summary.get("laws"):
        from .reproduce_laws import law_summary_table, law_table

        lines += ["", *law_summary_table(summary["laws"]), "", *law_table(summary["laws"])]
    lines += mujoco_table(summary)
    lines += ["", f"Wall time {summary['wall_time_s']:.1f} s."]
    return "\n".join(lines)
