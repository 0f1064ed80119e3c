"""Every control law side by side: the paper's PD and PD-DOB against the
field's alternatives (docs/design.md, section 18), each tuned by one rule
to one noise budget (:mod:`mobman_pin.studies.law_tuning`, the shipped
``tuned_laws.toml``), on the paper's two experiments, the physical robot and
TIAGo. ``reproduce`` writes the table::

    python -m mobman_pin.studies.reproduce_laws [--set key=value ...]
"""

from __future__ import annotations

import math
import sys
from typing import Callable

from ..exceptions import MobmanError, SimulationError, SingularConfigurationError
from ..results.tables import markdown_table
from ..scenario.experiment import run
from ..scenario.files import load_scenario, shipped_scenario, with_overrides, with_values
from ..scenario.records import Scenario
from .law_tuning import KINDS, TUNING_SCENARIO, law_values, tuned_values
from .pool import Pool, RunProgress
from .reproduce_runs import GROUND_HEADERS, ground_cells, ground_columns, print_table, table_parser, task_robot

#: The experiments: (label, shipped scenario).
EXPERIMENTS: tuple[tuple[str, str], ...] = (
    ("paper, vibratory", "paper_vibratory"),
    ("paper, impacts", "paper_impact"),
    ("physical robot, impacts", "physical_impact"),
    ("TIAGo", "tiago_circle"),
)

#: The paper's two controllers: PD (no observer) and PD-DOB (the scenario's observer).
PAPER_CONTROLLERS: tuple[tuple[str, dict], ...] = (("PD", {"observer.form": "off"}), ("PD-DOB", {}))


def tuned_observer(k: int) -> dict:
    """The values of the observer the tuning study chose (the order and the
    bandwidth of :data:`~mobman_pin.studies.law_tuning.TUNING_SCENARIO`'s own
    ``[observer]``), for k joints: "PD-DOB tuned"."""
    observer = load_scenario(shipped_scenario(TUNING_SCENARIO)).observer
    bandwidths = set(observer.gains or ())
    if len(bandwidths) != 1:
        raise MobmanError(f"{TUNING_SCENARIO}'s observer has not one bandwidth on every joint: {observer.gains}")
    return {"observer.order": observer.order, "observer.gains": [bandwidths.pop()] * k}


def controllers(tuned: dict[str, dict] | None = None, k: int | None = None) -> list[tuple[str, dict]]:
    """(label, scenario values) of every controller compared: PD, PD-DOB,
    with k (the robot's joints) PD-DOB tuned, then each law with its tuned
    gains (``tuned``: :func:`tuned_values`)."""
    tuned = tuned_values() if tuned is None else tuned
    observers = [*PAPER_CONTROLLERS, *([("PD-DOB tuned", tuned_observer(k))] if k is not None else [])]
    return [*observers, *((label, law_values(KINDS[label], keys)) for label, keys in tuned.items())]


def law_comparison(
    overrides: list[str] | None = None,
    progress: RunProgress | None = None,
    experiments: tuple[tuple[str, str], ...] = EXPERIMENTS,
    tuned: dict[str, dict] | None = None,
) -> list[dict]:
    """Run every controller of :func:`controllers` on every experiment, in
    this process (``progress``: per-run callbacks).

    Returns:
        One row per experiment and controller: "max_abs_e_m" (the largest
        of max |e_x|, |e_y| (and |e_z| on TIAGo) over the metrics window
        [m]), "rms_e_m", "torque_noise_Nm", "peak_tau_Nm" (the largest
        joint's), "ratio_to_pd" (max abs e over PD's on the same
        experiment), or "ended" saying how a run failed.
    """
    return plan_law_comparison(Pool(per_run=progress), overrides, experiments, tuned)()


def plan_law_comparison(
    pool: Pool,
    overrides: list[str] | None = None,
    experiments: tuple[tuple[str, str], ...] = EXPERIMENTS,
    tuned: dict[str, dict] | None = None,
) -> Callable[[], list[dict]]:
    """Hand :func:`law_comparison`'s runs to ``pool``; returns what collects its rows."""
    futures = []
    for label, name in experiments:
        base = with_overrides(load_scenario(shipped_scenario(name)), overrides or [])
        for controller, values in controllers(tuned, base.k):
            scenario = with_values(base, values)
            futures.append(
                pool.submit(
                    _law_row,
                    scenario,
                    label,
                    controller,
                    label=f"laws {label} {controller}",
                    seconds=scenario.timing.duration,
                )
            )

    def finish() -> list[dict]:
        rows = []
        pd_error: dict[str, float] = {}  # by experiment
        for future in futures:
            row = future.result()
            if row["max_abs_e_m"] is not None:
                if row["controller"] == "PD":
                    pd_error[row["experiment"]] = row["max_abs_e_m"]
                row["ratio_to_pd"] = row["max_abs_e_m"] / pd_error.get(row["experiment"], math.nan)
            rows.append(row)
        return rows

    return finish


def _law_row(scenario: Scenario, label: str, controller: str, progress=None) -> dict:
    """One controller's row on one experiment, without its ratio to PD's (a pool's task)."""
    row: dict = {"experiment": label, "controller": controller, "ended": "completed"}
    try:
        result = run(scenario, task_robot(scenario.robot), progress)
    except (SimulationError, SingularConfigurationError) as exc:
        row.update(ended=f"failed: {exc}", max_abs_e_m=None)
        return row
    if result.partial:  # a signal: stop the comparison
        raise KeyboardInterrupt
    m = result.metadata["metrics"]
    axes = [m["max_abs_ex"], m["max_abs_ey"]] + ([m["max_abs_ez"]] if math.isfinite(m["max_abs_ez"]) else [])
    row.update(
        max_abs_e_m=max(axes),
        rms_e_m=m["rms_norm"],
        torque_noise_Nm=m["torque_noise"],
        peak_tau_Nm=max(m["peak_tau"]),
        ratio_to_pd=math.nan,
        **ground_columns(result, scenario.timing.window_start),
    )
    return row


def law_table(rows: list[dict]) -> list[str]:
    """The comparison as markdown lines: errors in mm, torques in N m."""
    cells = []
    for r in rows:
        if r["max_abs_e_m"] is None:
            cells.append([r["experiment"], r["controller"], r["ended"], "", "", "", "", "-", "-", "diverged"])
            continue
        cells.append(
            [
                r["experiment"],
                r["controller"],
                f"{1e3 * r['max_abs_e_m']:.3g}",
                f"{1e3 * r['rms_e_m']:.3g}",
                f"{r['torque_noise_Nm']:.3f}",
                f"{r['peak_tau_Nm']:.3g}",
                f"{r['ratio_to_pd']:.3g}",
                *ground_cells(r),
            ]
        )
    return [
        "Control laws: the paper's PD and PD-DOB against the alternatives, each tuned to the same torque-noise "
        "budget on the physical robot (mobman_pin/tuned_laws.toml); over each scenario's metrics window. max abs e: "
        "the largest of max |e_x|, |e_y| (and |e_z| on TIAGo); peak abs tau: the largest joint's.",
        "",
        *markdown_table(
            [
                "experiment",
                "controller",
                "max abs e [mm]",
                "RMS abs e [mm]",
                "torque noise [N m]",
                "peak abs tau [N m]",
                "max abs e / PD's",
                *GROUND_HEADERS,
            ],
            cells,
        ),
    ]


def law_summary_table(rows: list[dict]) -> list[str]:
    """The comparison at a glance, as markdown lines: one row per
    controller, one column per experiment, each cell the max abs e [mm]
    and, in brackets, the torque noise [N m] (a failed run: "failed")."""
    experiments = list(dict.fromkeys(r["experiment"] for r in rows))
    by = {(r["experiment"], r["controller"]): r for r in rows}
    cells = []
    for controller in dict.fromkeys(r["controller"] for r in rows):
        row = [controller]
        for experiment in experiments:
            r = by.get((experiment, controller))
            if r is None or r["max_abs_e_m"] is None:
                row.append("failed" if r is not None else "")
            else:
                row.append(f"{1e3 * r['max_abs_e_m']:.3g} ({r['torque_noise_Nm']:.3f})")
        cells.append(row)
    return [
        "Control laws at a glance: max abs e [mm] (the largest of max |e_x|, |e_y|, and |e_z| on TIAGo) and, in "
        "brackets, the torque noise [N m] over each scenario's metrics window; every law tuned to the same noise "
        "budget (mobman_pin/tuned_laws.toml). PD-DOB is each scenario's own observer (the physical robot's is the "
        "tuned one), PD-DOB tuned the tuning study's (order 2, l = 200 1/s).",
        "",
        *markdown_table(["controller", *experiments], cells),
    ]


def main(argv: list[str] | None = None) -> int:
    """Print the table of :func:`law_comparison` (``--set key=value`` overrides every run)."""
    args = table_parser("reproduce_laws", __doc__).parse_args(argv)

    def lines() -> list[str]:
        rows = law_comparison(args.set)
        return [*law_summary_table(rows), "", *law_table(rows)]

    return print_table(lines)


if __name__ == "__main__":
    sys.exit(main())
