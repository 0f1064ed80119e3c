"""The paper's two experiments on both plants: validation (iii) of the MuJoCo plant.

:func:`plant_comparison` runs the shipped ``paper_vibratory`` and
``paper_impact`` scenarios (PD and PD-DOB) on the rolling-constraint plant
and on MuJoCo's, the same controller, observer, disturbance and model
uncertainty; :func:`plant_table` writes the max end-effector errors side by
side, with MuJoCo's base tilt, its wheels' largest slip and its contacts'
smallest normal force. docs/design.md ("The MuJoCo plant in the loop")
holds the table this command printed::

    python -m mobman_pin.studies.reproduce_mujoco [--set key=value ...]

:func:`tiago_comparison` and :func:`tiago_plant_table` do the same for
TIAGo's ``tiago_circle`` (docs/design.md, "TIAGo on MuJoCo")::

    python -m mobman_pin.studies.reproduce_mujoco --tiago [--set key=value ...]
"""

from __future__ import annotations

import sys
import time
from typing import Callable

import numpy as np

from ..exceptions import SimulationError
from ..model.robot import MobileManipulator
from ..results.metrics import tracking_metrics
from ..results.tables import markdown_table
from ..scenario.experiment import run, warm_start
from ..scenario.files import load_scenario, shipped_scenario, with_values
from ..scenario.records import Scenario
from ..viewer.scene import free_base_correction
from .reproduce_runs import controller_variants, print_table, table_parser, worst_error
from .reproduce_tiago import TIAGO

#: The plants compared, in the table's order.
PLANTS: tuple[str, ...] = ("pinocchio", "mujoco")


#: The experiments: (label, shipped scenario, values set on it). The
#: paper's impact pulses (5 N m) exceed the wheels' traction (mu N r: 1.4
#: and 3.0 N m at mu = 1); the third experiment's 1 N m pulses do not.
EXPERIMENTS: tuple[tuple[str, str, dict], ...] = (
    ("vibratory", "paper_vibratory", {}),
    ("impact", "paper_impact", {}),
    ("impact, 1 N m", "paper_impact", {"disturbance.amplitude": 1.0}),
)

#: The starts compared: (label, circle rate w [rad/s] or None for the
#: scenario's, warm start). The paper's start asks for traction no wheel
#: has; at the paper's 2 m/s the warm start's inner wheel needs mu = 2.3 and
#: slides, then loses contact (docs/design.md, section 19); at w = 0.25
#: rad/s (0.5 m/s) all three roll and stay on the ground.
STARTS: tuple[tuple[str, float | None, bool], ...] = (
    ("paper start", None, False),
    ("warm start", None, True),
    ("warm start, w = 0.25 rad/s", 0.25, True),
)


def plant_comparison(
    overrides: list[str] | None = None, progress: Callable[[str, float], Callable[[float], None]] | None = None
) -> list[dict]:
    """Run the paper's experiments (PD and PD-DOB) on both plants, from each of :data:`STARTS`.

    Args:
        overrides: ``key=value`` scenario overrides applied to every run.
        progress: As :func:`mobman_pin.studies.reproduce.reproduce`'s.

    Returns:
        One row per experiment, controller and start: on each plant the max
        |e_x|, |e_y| [m] over the metrics window (t >= 10 s of the paper's
        run; a warm start's whole run) and how the run ended; MuJoCo's
        largest base tilt [rad] and wheel slip speed [m/s], and each
        contact's smallest normal force [N] (0: it lifted off).
    """
    rows = []
    robot = None
    for label, name, values in EXPERIMENTS:
        shipped = with_values(load_scenario(shipped_scenario(name), overrides), values)
        robot = robot or shipped.robot.load()
        t0 = shipped.timing.window_start
        for start, rate, warm in STARTS:
            scenario = shipped if rate is None else with_values(shipped, {"reference.angular_rate": rate})
            for controller, variant in controller_variants(scenario).items():
                theta_star = None
                if warm:
                    variant, theta_star = warm_start(variant, robot, t0)
                window = 0.0 if warm else t0
                row: dict = {"disturbance": label, "controller": controller, "start": start, "window_start_s": window}
                for plant in PLANTS:
                    on = with_values(variant, {"plant.kind": plant})
                    tag = f"{label} {controller} {start} {plant}"
                    bar = progress(tag, on.timing.duration) if progress else None
                    row[plant] = _measured(on, robot, bar, theta_star, window)
                rows.append(row)
    return rows


def _measured(scenario: Scenario, robot: MobileManipulator, progress, theta_star, window: float) -> dict:
    """One run's errors [m] over the window and how it ended; a MuJoCo run's tilt, slip and contacts."""
    try:
        result = run(scenario, robot, progress, theta_star=theta_star)
        ended = "completed"
    except SimulationError as exc:
        if exc.result is None:
            raise
        result, ended = exc.result, f"diverged at t = {exc.time:.3f} s"
    out: dict = {"ended": ended, "max_abs_ex_m": None, "max_abs_ey_m": None}
    if ended == "completed":
        m = tracking_metrics(result, window)
        out.update(max_abs_ex_m=m.max_abs_ex, max_abs_ey_m=m.max_abs_ey)
    if result.base_pose is not None and result.wheel_slip is not None and result.contact_force is not None:
        slip = result.wheel_slip.reshape(-1, 2, 2)
        out["tilt_rad"] = float(np.abs(result.base_pose[:, 3:5]).max())
        out["slip_m_s"] = float(np.linalg.norm(slip, axis=2).max())
        out["min_contact_N"] = {
            name: float(result.contact_force[:, i].min()) for i, name in enumerate(result.contact_names)
        }
    return out


def _errors(run_: dict) -> str:
    if run_["max_abs_ex_m"] is None:
        return run_["ended"]
    return f"{1e3 * run_['max_abs_ex_m']:.3f}, {1e3 * run_['max_abs_ey_m']:.3f}"


def plant_table(rows: list[dict]) -> list[str]:
    """The comparison as markdown lines: max errors [mm] on each plant and their ratio."""
    cells = []
    for r in rows:
        pin_, mj = r["pinocchio"], r["mujoco"]
        both = pin_["max_abs_ex_m"] is not None and mj["max_abs_ex_m"] is not None
        ratio = f"{worst_error(mj) / worst_error(pin_):.3f}" if both else ""
        contacts = ", ".join(f"{v:.1f}" for v in mj["min_contact_N"].values())
        cells.append(
            [
                r["disturbance"],
                r["controller"],
                r["start"],
                _errors(pin_),
                _errors(mj),
                ratio,
                f"{1e3 * mj['tilt_rad']:.3f}",
                f"{mj['slip_m_s']:.3g}",
                contacts,
            ]
        )
    names = ", ".join(rows[0]["mujoco"]["min_contact_N"]) if rows else ""
    return [
        "The paper's experiments on both plants: max abs e_x, e_y over t >= 10 s of the paper's start, "
        "over the whole run of a warm start (from the rolling plant's state at 10 s).",
        "",
        *markdown_table(
            [
                "disturbance",
                "controller",
                "start",
                "pinocchio: e_x, e_y [mm]",
                "mujoco: e_x, e_y [mm]",
                "mujoco / pinocchio",
                "mujoco: max tilt [mrad]",
                "mujoco: max wheel slip [m/s]",
                f"mujoco: min normal force [N] ({names})",
            ],
            cells,
        ),
    ]


#: TIAGo's starts on both plants: (label, warm start). The scenario's own
#: start asks its wheels for hundreds of newton-metres; the warm start is the
#: rolling plant's state at the metrics window's start (10 s).
TIAGO_STARTS: tuple[tuple[str, bool], ...] = (("scenario start", False), ("warm start", True))


def tiago_comparison(
    overrides: list[str] | None = None, progress: Callable[[str, float], Callable[[float], None]] | None = None
) -> list[dict]:
    """Run ``tiago_circle`` (PD and PD-DOB) on both plants, from each of :data:`TIAGO_STARTS`.

    TIAGo on MuJoCo rests on its wheels and its four sprung casters
    (:data:`~mobman_pin.model.contacts.CASTER_SUSPENSION`); the rolling plant
    is the one of every other table. A MuJoCo run costs some 0.75 ms of CPU
    per 1 ms sample (the two 20 s warm starts some 30 s together, the
    scenario's starts diverge within 13 ms), the compiled rolling plant
    0.04 ms; with the warm starts' rolling runs to 10 s, the whole
    comparison takes one to two minutes of CPU.

    Args:
        overrides: ``key=value`` scenario overrides applied to every run.
        progress: As :func:`mobman_pin.studies.reproduce.reproduce`'s.

    Returns:
        One row per start and controller: the metrics window's start [s]
        and, on each plant, :func:`tiago_measured`'s dict.
    """
    shipped = load_scenario(shipped_scenario(TIAGO), overrides)
    robot = shipped.robot.load()
    t0 = shipped.timing.window_start
    rows = []
    for start, warm in TIAGO_STARTS:
        for controller, variant in controller_variants(shipped).items():
            theta_star = None
            if warm:
                variant, theta_star = warm_start(variant, robot, t0)
            window = 0.0 if warm else t0
            row: dict = {"controller": controller, "start": start, "window_start_s": window}
            for plant in PLANTS:
                on = with_values(variant, {"plant.kind": plant})
                bar = progress(f"tiago {controller} {start} {plant}", on.timing.duration) if progress else None
                row[plant] = tiago_measured(on, robot, bar, theta_star, window)
            rows.append(row)
    return rows


def tiago_measured(
    scenario: Scenario,
    robot: MobileManipulator,
    progress: Callable[[float], None] | None,
    theta_star: np.ndarray | None,
    window: float,
) -> dict:
    """One TIAGo run: how it ended, its wall time [s] and, over t >= window
    [s] of a completed run, the max |e| [m] of the platform point y1 (x, y)
    and of the end effector (x, y, z). A MuJoCo run adds the end effector's
    max |e| [m] where MuJoCo's tilted base carries it (the controller's e is
    computed on the planar q: it cannot see the tilt), the largest tilt
    [rad] and wheel slip [m/s], each contact's smallest normal force [N],
    and, at the first sample, the wheels' commanded torques [N m] and their
    traction mu N r [N m]."""
    started = time.perf_counter()
    try:
        result = run(scenario, robot, progress, theta_star=theta_star)
        ended = "completed"
    except SimulationError as exc:
        if exc.result is None:
            raise
        result, ended = exc.result, f"diverged at t = {exc.time:.3f} s"
    out: dict = {"ended": ended, "wall_s": time.perf_counter() - started, "platform_m": None, "ee_m": None}
    inside = result.window(window)
    if ended == "completed":
        out["platform_m"] = np.abs(result.y[inside, :2] - result.y_des[inside, :2]).max(axis=0).tolist()
        out["ee_m"] = np.abs(result.ee_error[inside]).max(axis=0).tolist()
    if result.base_pose is not None and result.wheel_slip is not None and result.contact_force is not None:
        if ended == "completed":
            carried = np.array(
                [
                    (free_base_correction(q, pose) @ np.r_[ee, 1.0])[:3]
                    for q, pose, ee in zip(result.q, result.base_pose, result.ee)
                ]
            )
            out["ee_tilted_m"] = np.abs(carried[inside] - result.ee_des[inside]).max(axis=0).tolist()
        out["tilt_rad"] = float(np.abs(result.base_pose[:, 3:5]).max())
        out["slip_m_s"] = float(np.linalg.norm(result.wheel_slip.reshape(-1, 2, 2), axis=2).max())
        out["min_contact_N"] = {
            name: float(result.contact_force[:, i].min()) for i, name in enumerate(result.contact_names)
        }
        mu = scenario.plant.ground_friction
        assert mu is not None and result.tau_commanded is not None  # resolved for mujoco; filled by the result
        out["first_wheel_torque_Nm"] = result.tau_commanded[0, :2].tolist()
        out["traction_Nm"] = [mu * float(result.contact_force[0, i]) * robot.wheels.radius for i in range(2)]
    return out


def _triple(values: list[float] | None, ended: str) -> str:
    return ended if values is None else ", ".join(f"{1e3 * v:.3f}" for v in values)


def tiago_plant_table(rows: list[dict]) -> list[str]:
    """TIAGo on both plants as markdown lines: max errors [mm] of the
    platform point and the end effector, MuJoCo's tilt, slip, smallest
    normal forces, wall times, and why a start beyond traction fails."""
    cells = []
    notes = []
    for r in rows:
        pin_, mj = r["pinocchio"], r["mujoco"]
        contacts = ", ".join(f"{v:.1f}" for v in mj["min_contact_N"].values())
        cells.append(
            [
                r["start"],
                r["controller"],
                _triple(pin_["platform_m"], pin_["ended"]),
                _triple(mj["platform_m"], mj["ended"]),
                _triple(pin_["ee_m"], pin_["ended"]),
                _triple(mj["ee_m"], mj["ended"]),
                _triple(mj.get("ee_tilted_m"), mj["ended"]),
                f"{1e3 * mj['tilt_rad']:.2f}",
                f"{mj['slip_m_s']:.3g}",
                contacts,
                f"{pin_['wall_s']:.1f} / {mj['wall_s']:.1f}",
            ]
        )
        if mj["ee_m"] is None:
            torque, traction = mj["first_wheel_torque_Nm"], mj["traction_Nm"]
            notes.append(
                f"{r['start']}, {r['controller']}: the first sample commands "
                f"{torque[0]:.1f} and {torque[1]:.1f} N m on the right and left wheels; their traction mu N r "
                f"is {traction[0]:.1f} and {traction[1]:.1f} N m."
            )
    names = ", ".join(rows[0]["mujoco"]["min_contact_N"]) if rows else ""
    return [
        "TIAGo (`tiago_circle`) on both plants: max abs error over t >= 10 s of the scenario's start, over "
        "the whole run of a warm start (from the rolling plant's state at 10 s).",
        "",
        *markdown_table(
            [
                "start",
                "controller",
                "pinocchio: y1 e_x, e_y [mm]",
                "mujoco: y1 e_x, e_y [mm]",
                "pinocchio: ee e_x, e_y, e_z [mm]",
                "mujoco: ee e_x, e_y, e_z [mm]",
                "mujoco: ee on the tilted base [mm]",
                "mujoco: max tilt [mrad]",
                "mujoco: max wheel slip [m/s]",
                f"mujoco: min normal force [N] ({names})",
                "wall time [s] (pinocchio / mujoco)",
            ],
            cells,
        ),
        *([""] + notes if notes else []),
    ]


def main(argv: list[str] | None = None) -> int:
    """Print the table of :func:`plant_comparison`, or with ``--tiago`` of
    :func:`tiago_comparison` (``--set key=value`` overrides every run)."""
    parser = table_parser("reproduce_mujoco", __doc__)
    parser.add_argument("--tiago", action="store_true", help="TIAGo's tiago_circle instead of the paper's experiments")
    args = parser.parse_args(argv)
    if args.tiago:
        return print_table(lambda: tiago_plant_table(tiago_comparison(args.set)))
    return print_table(lambda: plant_table(plant_comparison(args.set)))


if __name__ == "__main__":
    sys.exit(main())
