"""Where the one-sample controllers fail, with model-predictive control beside them (issue 31, item 3).

Two comparisons, each a shortened run of a shipped scenario from its own
start (the full 30 s are out of reach of the Python MPC loop, which solves
at about 0.1-1 s of wall time per update; docs/design.md, section 22):

- TIAGo at its URDF limits from its shipped start (``tiago_circle``,
  ``actuators.limits = "urdf"``): the law's torque clipped by the actuators
  (PD-DOB), the torque-limited QP (PD-DOB-QP), and the MPC
  (``controller.allocation = "mpc"``);
- the paper robot on MuJoCo from the paper's start (``paper_impact``,
  ``plant.kind = "mujoco"``) at mu = 1 and mu = 0.5: PD-DOB and the MPC
  (whose traction cones take the plant's mu).

Each row: how the run ended, its status and the first reason, max |e_x|,
|e_y|, |e_z| over the run, the share of samples beyond a joint's velocity
limit, the ground's measures (the rolling plant's largest friction need and
smallest normal load, MuJoCo's fastest slip), and the MPC's median update
time and largest KKT residual::

    python -m mobman_pin.studies.reproduce_mpc [--set key=value ...]

It is not part of ``mobman reproduce``: its runs take tens of minutes on one core.
"""

from __future__ import annotations

import sys
from typing import Callable

import numpy as np

from ..exceptions import SimulationError
from ..results.metrics import tracking_metrics
from ..results.tables import markdown_table
from ..scenario.experiment import run
from ..scenario.files import load_scenario, shipped_scenario, with_overrides, with_values
from .reproduce_runs import print_table, table_parser

#: The experiments: (label, shipped scenario, values set on it, duration [s]).
EXPERIMENTS: tuple[tuple[str, str, dict, float], ...] = (
    ("tiago_circle, URDF limits", "tiago_circle", {"actuators.limits": "urdf"}, 3.0),
    ("paper_impact on MuJoCo, mu = 1", "paper_impact", {"plant.kind": "mujoco", "plant.ground_friction": 1.0}, 1.0),
    ("paper_impact on MuJoCo, mu = 0.5", "paper_impact", {"plant.kind": "mujoco", "plant.ground_friction": 0.5}, 1.0),
)

#: The controllers: (label, values, the experiments' scenarios they run on (None: every one)).
CONTROLLERS: tuple[tuple[str, dict, tuple[str, ...] | None], ...] = (
    ("PD-DOB, clipped", {"controller.allocation": "decoupling"}, None),
    ("PD-DOB-QP", {"controller.allocation": "qp"}, ("tiago_circle",)),
    ("MPC", {"controller.allocation": "mpc"}, None),
)


def mpc_comparison(
    overrides: list[str] | None = None,
    progress: Callable[[str, float], Callable[[float], None]] | None = None,
    experiments: tuple[tuple[str, str, dict, float], ...] = EXPERIMENTS,
) -> list[dict]:
    """Run each of ``experiments`` under each of :data:`CONTROLLERS` that applies to it.

    Returns:
        One row per run: ``ended`` ("completed" or where it failed), the
        status and its reason, max |e| per axis [m] (None when it failed),
        the velocity share, the ground's measures and the MPC's summary.
    """
    rows = []
    for label, name, values, duration in experiments:
        base = with_values(
            load_scenario(shipped_scenario(name)), {**values, "duration": duration, "metrics_start": 0.0}
        )
        base = with_overrides(base, overrides or [])
        robot = base.robot.load()
        for controller, settings, only in CONTROLLERS:
            if only is not None and name not in only:
                continue
            scenario = with_values(base, settings)
            bar = progress(f"mpc {label} {controller}", scenario.timing.duration) if progress else None
            row: dict = {"experiment": label, "controller": controller, "ended": "completed"}
            try:
                result = run(scenario, robot, bar)
            except SimulationError as exc:
                row.update(ended=f"diverged at t = {exc.time:.3f} s", max_abs_e_m=None)
                rows.append(row)
                continue
            m = tracking_metrics(result, 0.0)
            health = result.health
            row.update(
                status=result.status,
                reason=first_reason(result.status_reason or ""),
                max_abs_e_m=[m.max_abs_ex, m.max_abs_ey, m.max_abs_ez],
                velocity_share=None if health is None else health.velocity_share,
                peak_mu=None if health is None else health.peak_required_friction,
                min_normal=None if health is None else health.min_normal_load,
                max_slip=None if health is None else health.max_slip_speed,
                mpc=result.metadata.get("mpc"),
                wall_s=result.metadata.get("wall_time_s"),
            )
            rows.append(row)
    return rows


def first_reason(reason: str) -> str:
    """The first of a status reason's phrases (they are joined by "; ", a
    phrase's own parenthesis may hold one)."""
    depth, start = 0, 0
    for i, char in enumerate(reason):
        depth += {"(": 1, ")": -1}.get(char, 0)
        if char == ";" and depth == 0:
            return reason[start:i]
    return reason


def _number(value, digits: str = ".3g", scale: float = 1.0) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and np.isinf(value):
        return "inf"
    return f"{scale * value:{digits}}"


def mpc_table(rows: list[dict]) -> list[str]:
    """The comparison as markdown lines: errors in mm, shares in %."""
    cells = []
    for r in rows:
        if r["max_abs_e_m"] is None:
            cells.append([r["experiment"], r["controller"], r["ended"], "", "", "", "", "", "", ""])
            continue
        errors = ", ".join("-" if not np.isfinite(v) else f"{1e3 * v:.1f}" for v in r["max_abs_e_m"])
        mpc = r.get("mpc") or {}
        solver = f"{1e3 * mpc['median_wall_s']:.0f} ms, {mpc['max_kkt']:.2g}" if mpc.get("solutions") else "-"
        cells.append(
            [
                r["experiment"],
                r["controller"],
                f"{r['status']}: {r['reason']}" if r["reason"] else r["status"],
                errors,
                _number(r["velocity_share"], ".2f", 100.0),
                _number(r["peak_mu"], ".2g"),
                _number(r["min_normal"], ".1f"),
                _number(r["max_slip"], ".3f"),
                solver,
                _number(r["wall_s"], ".0f"),
            ]
        )
    return [
        "Model-predictive control beside the one-sample controllers, each run shortened (its duration in the "
        "study's EXPERIMENTS) from the scenario's own start; max abs e over the whole run.",
        "",
        *markdown_table(
            [
                "experiment",
                "controller",
                "status",
                "max abs e_x, e_y, e_z [mm]",
                "beyond a velocity limit [% of samples]",
                "mu needed (rolling plant)",
                "min normal load [N] (MuJoCo: wheel contact)",
                "fastest slip [m/s] (MuJoCo)",
                "MPC: median update, max KKT",
                "wall [s]",
            ],
            cells,
        ),
    ]


def main(argv: list[str] | None = None) -> int:
    """Print the table of :func:`mpc_comparison` (``--set key=value`` overrides every run)."""
    args = table_parser("reproduce_mpc", __doc__).parse_args(argv)
    return print_table(lambda: mpc_table(mpc_comparison(args.set)))


if __name__ == "__main__":
    sys.exit(main())
