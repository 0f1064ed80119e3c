"""Clipping against the torque-limited QP (``controller.allocation = "qp"``,
:mod:`~mobman_pin.control.torque_qp`) on the shipped scenarios with torque limits:
the physical robot's two (the URDF's efforts, 12, 12, 20, 10 N m) and TIAGo
at its URDF limits. The paper's scenarios have no limits, so there the QP
never solves and its runs are the law's to the digit (tests/test_qp.py).
``reproduce`` writes the table; design section 17 says what it shows::

    python -m mobman_pin.studies.reproduce_qp [--set key=value ...]
"""

from __future__ import annotations

import sys
from typing import Callable

import numpy as np

from ..exceptions import SimulationError
from ..results.metrics import tracking_metrics
from ..results.tables import markdown_table
from ..scenario.experiment import run, warm_start
from ..scenario.files import load_scenario, shipped_scenario, with_overrides, with_values
from .reproduce_runs import GROUND_HEADERS, ground_cells, ground_columns, print_table, table_parser

#: The experiments: (label, shipped scenario, values set on it, the time
#: [s] of the clipped law's run whose state both controllers start from;
#: 0: the scenario's own start). TIAGo's start, 1.7 m behind a reference
#: moving at 0.6 m/s, asks some 200 m/s^2 of the platform, 35 times what
#: its 6 N m wheels give: there the QP's one-sample optimum throws the arm
#: and diverges (design section 17), so TIAGo runs from t = 10 s on.
EXPERIMENTS: tuple[tuple[str, str, dict, float], ...] = (
    ("physical_impact", "physical_impact", {}, 0.0),
    ("physical_combined", "physical_combined", {}, 0.0),
    ("tiago_circle, URDF limits", "tiago_circle", {"actuators.limits": "urdf"}, 10.0),
)

#: The controllers compared: the paper's law with the actuators clipping
#: its torque, and the QP with the same limits as its bounds.
LAWS: tuple[tuple[str, str], ...] = (("PD-DOB, clipped", "decoupling"), ("PD-DOB-QP", "qp"))


def qp_comparison(
    overrides: list[str] | None = None,
    progress: Callable[[str, float], Callable[[float], None]] | None = None,
    experiments: tuple[tuple[str, str, dict, float], ...] = EXPERIMENTS,
) -> list[dict]:
    """Run each of ``experiments`` (:data:`EXPERIMENTS`) under both
    :data:`LAWS` (the scenario's observer).

    Returns:
        One row per experiment and law: max |e_x|, |e_y|, |e_z| [m] over the
        metrics window (None when the run failed, with ``ended`` saying
        how), the share of samples whose commanded torque exceeded a limit
        (the law's clipping) or at which the QP held a bound, and the QP's
        mean task-acceleration deficits of y1 and y2 [m/s^2 or rad/s^2].
    """
    rows = []
    for label, name, values, start in experiments:
        # the experiment's values first, the user's overrides over them (duration=... shortens TIAGo's too);
        # a shorter duration takes the default window unless the user sets one (a file's metrics_start
        # is for the file's duration)
        keys = {item.partition("=")[0].strip() for item in overrides or []}
        if "duration" in keys and "metrics_start" not in keys:
            values = {**values, "metrics_start": None}
        base = with_overrides(with_values(load_scenario(shipped_scenario(name)), values), overrides or [])
        robot = base.robot.load()
        theta_star = None
        if start > 0.0:  # the metrics window is then the whole warm run (the original's t >= start)
            start = min(start, 0.5 * base.timing.duration)  # a shortened run (duration=...) starts halfway
            label = f"{label}, from t = {start:g} s"
            base, theta_star = warm_start(base, robot, start)
        limits = base.actuators.limit_vector(robot)
        for controller, kind in LAWS:
            scenario = with_values(base, {"controller.allocation": kind})
            bar = progress(f"qp {label} {controller}", scenario.timing.duration) if progress else None
            row: dict = {"experiment": label, "controller": controller, "ended": "completed"}
            try:
                result = run(scenario, robot, bar, theta_star=theta_star)
            except SimulationError as exc:
                row.update(ended=f"failed at t = {exc.time:.3f} s: {exc}", max_abs_e_m=None)
                rows.append(row)
                continue
            m = tracking_metrics(result, scenario.timing.window_start)
            assert result.tau_commanded is not None  # filled by SimulationResult
            row["max_abs_e_m"] = [m.max_abs_ex, m.max_abs_ey, m.max_abs_ez]
            row["clipped_share"] = float(np.mean(np.any(np.abs(result.tau_commanded) > limits + 1e-9, axis=1)))
            row["at_bound_share"] = result.saturated_share
            if result.qp_deficit is not None:
                row["max_deficit"] = np.abs(result.qp_deficit).max(axis=0).tolist()
            row.update(ground_columns(result, scenario.timing.window_start))
            rows.append(row)
    return rows


def qp_table(rows: list[dict]) -> list[str]:
    """The comparison as markdown lines: errors in mm, shares in %."""
    cells = []
    for r in rows:
        if r["max_abs_e_m"] is None:
            cells.append([r["experiment"], r["controller"], r["ended"], "", "", "", "-", "-", "diverged"])
            continue
        errors = ", ".join("-" if not np.isfinite(v) else f"{1e3 * v:.3f}" for v in r["max_abs_e_m"])
        bound = "" if r.get("at_bound_share") is None else f"{100 * r['at_bound_share']:.2f}"
        deficit = ", ".join(f"{v:.3g}" for v in r["max_deficit"]) if r.get("max_deficit") else ""
        cells.append(
            [
                r["experiment"],
                r["controller"],
                errors,
                f"{100 * r['clipped_share']:.2f}",
                bound,
                deficit,
                *ground_cells(r),
            ]
        )
    return [
        "Torque limits: the law's torque clipped by the actuators against the torque-limited QP (PD-DOB, the "
        "scenario's observer); max abs e over each run's metrics window (t >= 10 s of the shipped scenarios; "
        "TIAGo's run from its state at t = 10 s: all of it), the shares over the whole run.",
        "",
        *markdown_table(
            [
                "experiment",
                "controller",
                "max abs e_x, e_y, e_z [mm]",
                "commanded beyond a limit [% of samples]",
                "QP at a bound [% of samples]",
                "QP's largest deficit, y1, y2 [m/s^2; rad/s^2 in a pose]",
                *GROUND_HEADERS,
            ],
            cells,
        ),
    ]


def main(argv: list[str] | None = None) -> int:
    """Print the table of :func:`qp_comparison` (``--set key=value`` overrides every run)."""
    args = table_parser("reproduce_qp", __doc__).parse_args(argv)
    return print_table(lambda: qp_table(qp_comparison(args.set)))


if __name__ == "__main__":
    sys.exit(main())
