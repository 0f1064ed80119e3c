"""The slip study: the controller on MuJoCo where its rolling model fails.

On the package's own plant the wheels cannot slip; on MuJoCo's
(:mod:`mobman_pin.mujoco.plant`) they slide once a wheel needs more
traction than mu N r. :func:`slip_study` runs the shipped
``physical_impact`` setting (the paper's impacts on a robot with encoders,
delay, effort limits, lag and joint friction) on the slow circle (w = 0.25 rad/s, 0.5 m/s of the end effector)
for :data:`DURATION` s from a warm start (the rolling plant's state at
10 s, :func:`~mobman_pin.studies.reproduce_mujoco.warm_start`: on the circle, so no
transient asks for more traction than the wheels have) under each of
:data:`CONDITIONS` (ground friction from 1 to 0.05, a low-friction patch on
part of the circle, a payload, impacts), PD and PD-DOB, each with wheel
odometry and with an external pose. Per run it measures the odometry's
drift from MuJoCo's true base, the wheels' slip speed, the end effector's
tracking error from the true pose and the observer's wheel estimates while
the wheels slip and while they roll. docs/design.md, "The slip study",
holds the table this command printed::

    python -m mobman_pin.studies.reproduce_slip [--set key=value ...]
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Callable

import numpy as np

from ..exceptions import MobmanError, SimulationError
from ..model.robot import MobileManipulator
from ..results.result import SimulationResult
from ..results.tables import markdown_table
from ..scenario.experiment import run, warm_start
from ..scenario.files import load_scenario, shipped_scenario, with_values
from ..scenario.records import PlantSettings, Scenario
from ..sim.disturbances import NoDisturbance
from ..sim.sensing import Sensors
from .pool import Pool, RunProgress
from .reproduce_runs import controller_variants, print_table, table_parser, task_robot

#: The shipped scenario the study starts from: the paper's impact
#: experiment with a physical robot's sensors and actuators (encoders
#: differenced through a 100 Hz filter, one period of delay, the URDF's
#: effort limits, 2 ms of actuator lag, joint friction, the tuned
#: second-order observer): on MuJoCo the effort limits are its motors'
#: ``ctrlrange`` and the joint friction its damping and frictionloss.
BASE: str = "physical_impact"

#: Simulated time [s] of each run of the study, after the warm start.
DURATION: float = 30.0

#: Time [s] of the rolling plant's run the warm start takes its state from.
WARM_START: float = 10.0

#: The slow circle's rate [rad/s]: at the paper's 2 rad/s (2 m/s) the
#: inner wheel needs mu = 2.3 and slides at mu = 1 (the ground check,
#: :mod:`mobman_pin.studies.ground_check`; it slides before it could lift);
#: at 0.25 rad/s the wheels roll at mu = 1.
CIRCLE_RATE: float = 0.25

#: The low-friction patch [mu, x, y in m]: on the west arc of the base's
#: circle (centre near (3, 3), radius 1.8 m), crossed by both wheels from
#: about t = 3 s (where the wheels start to spin) of each run; the ground elsewhere has mu = 1.
PATCH: dict = {"friction": 0.05, "x": [0.5, 2.0], "y": [1.5, 3.5]}

#: The study's conditions: (label, values set on the MuJoCo scenario,
#: impact amplitude [N m] or None for no external disturbance). The
#: paper's payload is 0.5 kg (``uncertainty.payload``); its impacts 5 N m
#: for 0.3 s at t = 12, 18 and 24 s of its run (2, 8, 14 s here).
CONDITIONS: tuple[tuple[str, dict, float | None], ...] = (
    ("mu = 1.0", {"plant.ground_friction": 1.0}, None),
    ("mu = 0.5", {"plant.ground_friction": 0.5}, None),
    ("mu = 0.2", {"plant.ground_friction": 0.2}, None),
    ("mu = 0.1", {"plant.ground_friction": 0.1}, None),
    ("mu = 0.05", {"plant.ground_friction": 0.05}, None),
    ("patch mu = 0.05, mu = 1 elsewhere", {"plant.patch": PATCH}, None),
    ("payload 1 kg, mu = 1.0", {"uncertainty.payload": 1.0}, None),
    ("impacts 1 N m, mu = 1.0", {}, 1.0),
    ("impacts 5 N m (paper), mu = 1.0", {}, 5.0),
)

#: How the controller knows the base's pose: the package's sensing record
#: (:class:`~mobman_pin.sim.sensing.Sensors`: 17-bit encoders on every joint),
#: the pose from wheel odometry or from an external sensor (exact: noise 0).
SENSING: tuple[tuple[str, dict], ...] = (
    ("odometry", {"sensors.enabled": True, "sensors.pose": "odometry"}),
    ("external", {"sensors.enabled": True, "sensors.pose": "external"}),
)

#: A wheel slips when its contact point's speed exceeds this [m/s]: 20
#: times the 0.5 mm/s bound a rolling wheel stays under on MuJoCo
#: (docs/design.md, "The MuJoCo plant", validation ii).
SLIP_SPEED: float = 0.01

#: A run whose wheels slip in more than this share of its samples [-] is
#: chaotic: a spinning wheel on a compliant contact amplifies every rounding,
#: so its numbers differ from one MuJoCo build to the next (mu = 0.1, PD,
#: odometry: 25561.9 mm of error on one build, 7007.7 mm on another; where
#: the arm folds, the stopping time). Its row states what holds on any build
#: (:func:`chaotic_cells`); a run that rolls is deterministic to the digit.
CHAOTIC_SHARE: float = 0.01

#: Samples per point of the figure's series (10 ms at 1 kHz).
FIGURE_STRIDE: int = 10


def study_scenario(overrides: list[str] | None = None) -> tuple[Scenario, float]:
    """The study's base scenario on the rolling plant and its runs' length [s].

    :data:`BASE` on the slow circle, run long enough for a warm start at
    :data:`WARM_START` plus the runs' length, its impacts kept (each
    condition sets their amplitude or drops them). The length is
    :data:`DURATION`, or an override's shorter ``duration``
    (``mobman reproduce --set duration=12`` shortens every run). The study
    sets the plant of every run: an override's ``plant.*`` keys are dropped.
    """
    shipped = load_scenario(shipped_scenario(BASE), overrides).replace(plant=PlantSettings())
    length = min(DURATION, shipped.timing.duration)
    values = {"reference.angular_rate": CIRCLE_RATE, "duration": WARM_START + length}
    return with_values(shipped, values), length


def odometry_poses(result: SimulationResult, robot: MobileManipulator, scenario: Scenario) -> np.ndarray:
    """(n, 3) [m, m, rad]: the base pose wheel odometry gives from a run's
    joint angles (the scenario's encoders, delay and noise off), whatever
    pose the controller saw: an external-pose run's odometry too. Needs a
    run recorded at every sample (``record_every = 1``)."""
    sensors = Sensors(enabled=True, counts=scenario.sensors.counts, pose="odometry")
    model = sensors.model(robot, result.q[0], result.eta[0], scenario.timing.dt_control)
    poses = np.empty((len(result.t), 3))
    poses[0] = model.pose
    for i in range(1, len(result.t)):
        model.measure(result.q[i], result.eta[i])
        poses[i] = model.pose
    return poses


def slip_measures(result: SimulationResult, robot: MobileManipulator, scenario: Scenario, window: float) -> dict:
    """One MuJoCo run's measures (SI units).

    Returns:
        ``drift_max_m``, ``drift_final_m``: odometry's distance from
        MuJoCo's true base position, max and at the end;
        ``slip_max_m_s``, ``slip_rms_m_s``: the wheels' slip speed (both
        wheels, longitudinal and lateral), max and RMS;
        ``slipping``: the fraction of samples where a wheel slips
        (:data:`SLIP_SPEED`); ``max_error_m``: max |(e_x, e_y)| of the end
        effector from the true pose from ``window`` on (None for a run that
        did not complete); ``dhat_slip_N_m``, ``dhat_roll_N_m``: RMS of the
        observer's wheel estimates (right and left) over the samples where
        a wheel slips and where both roll (None: no such sample, or the
        observer is off); and the series for the figure.
    """
    if result.base_pose is None or result.wheel_slip is None:
        raise MobmanError("the slip measures need a MuJoCo run (its base pose and wheel slip)")
    true = result.base_pose[:, 0:2]
    drift = np.linalg.norm(odometry_poses(result, robot, scenario)[:, 0:2] - true, axis=1)
    speed = np.linalg.norm(result.wheel_slip.reshape(-1, 2, 2), axis=2)  # (n, wheel)
    slipping = speed.max(axis=1) > SLIP_SPEED
    wheels = result.d_hat[:, 0:2]
    observer = scenario.observer.form != "off"

    def rms(mask: np.ndarray) -> float | None:
        return float(np.sqrt(np.mean(wheels[mask] ** 2))) if observer and mask.any() else None

    out: dict = {
        "drift_max_m": float(drift.max()),
        "drift_final_m": float(drift[-1]),
        "slip_max_m_s": float(speed.max()),
        "slip_rms_m_s": float(np.sqrt(np.mean(speed**2))),
        "slipping": float(slipping.mean()),
        "max_error_m": None,
        "dhat_slip_N_m": rms(slipping),
        "dhat_roll_N_m": rms(~slipping),
    }
    if not result.partial and result.message == "completed":
        mask = result.window(window)
        out["max_error_m"] = float(np.linalg.norm(result.ee_error[mask, 0:2], axis=1).max())
    every = slice(None, None, FIGURE_STRIDE)
    out["series"] = {"t": result.t[every], "drift_m": drift[every], "slip_m_s": speed.max(axis=1)[every]}
    return out


def slip_study(
    overrides: list[str] | None = None,
    progress: RunProgress | None = None,
    conditions: tuple[tuple[str, dict, float | None], ...] | None = None,
) -> list[dict]:
    """Run every condition with PD and PD-DOB, each with odometry and an
    external pose, on MuJoCo from the warm start (:func:`study_scenario`),
    in this process.

    Args:
        overrides: ``key=value`` overrides of the base scenario (the rolling
            plant's: a MuJoCo key goes into ``conditions``).
        progress: Per-run callbacks, as :class:`~mobman_pin.studies.pool.Pool`'s.
        conditions: As :data:`CONDITIONS` (None: those).

    Returns:
        One row per run: its condition, controller, pose source, how it
        ended and :func:`slip_measures`.
    """
    return plan_slip_study(Pool(per_run=progress), overrides, conditions)()


def plan_slip_study(
    pool: Pool,
    overrides: list[str] | None = None,
    conditions: tuple[tuple[str, dict, float | None], ...] | None = None,
    only: Callable[[tuple[str, str, str]], bool] | None = None,
) -> Callable[[], list[dict]]:
    """Hand :func:`slip_study`'s runs to ``pool`` (of ``conditions``, None:
    :data:`CONDITIONS`; only the rows (condition, controller, pose) for
    which ``only`` is true, None: every row); returns what collects their rows."""
    base, duration = study_scenario(overrides)
    futures = []
    for label, values, impacts in CONDITIONS if conditions is None else conditions:
        condition = (
            base.replace(disturbance=NoDisturbance())
            if impacts is None
            else with_values(base, {"disturbance.amplitude": impacts})
        )
        plant_values = {k: v for k, v in values.items() if k.startswith("plant.")}
        condition = with_values(condition, {k: v for k, v in values.items() if k not in plant_values})
        for controller, variant in controller_variants(condition).items():
            for pose, sensing in SENSING:
                if only is not None and not only((label, controller, pose)):
                    continue
                futures.append(
                    pool.submit(
                        _slip_row,
                        with_values(variant, sensing),
                        duration,
                        plant_values,
                        (label, controller, pose),
                        label=f"slip {label} {controller} {pose}",
                        seconds=duration,
                        kind="mujoco",
                    )
                )
    return lambda: [f.result() for f in futures]


def _slip_row(variant: Scenario, duration: float, plant_values: dict, names: tuple, progress=None) -> dict:
    """One run of the study: ``variant``'s warm start, then ``duration`` [s]
    on MuJoCo with ``plant_values``; its row, named by (condition,
    controller, pose) (a pool's task)."""
    robot = task_robot(variant.robot)
    warm, theta_star = warm_start(variant, robot, WARM_START)
    on = with_values(warm, {"plant.kind": "mujoco", "duration": duration, **plant_values})
    result, ended = _run(on, robot, progress, theta_star)
    if result.partial and ended == "completed":  # a signal: stop the study
        raise KeyboardInterrupt
    label, controller, pose = names
    row: dict = {"condition": label, "controller": controller, "pose": pose, "ended": ended}
    row.update(slip_measures(result, robot, on, 0.0))
    if ended != "completed":
        row["max_error_m"] = None
    return row


def _run(scenario: Scenario, robot: MobileManipulator, bar, theta_star) -> tuple[SimulationResult, str]:
    """A run's result and how it ended: "completed"; "diverged at t = ..."
    with the partial result; or, when the controller refused to go on (a
    singular arm: no partial result comes with the error), "stopped at t =
    ...: <why>" with the run again up to its last completed sample."""
    reached = [0.0]

    def track(t: float) -> None:
        reached[0] = t
        if bar is not None:
            bar(t)

    try:
        return run(scenario, robot, track, theta_star=theta_star), "completed"
    except SimulationError as exc:
        if exc.result is None:
            raise
        return exc.result, f"diverged at t = {exc.time:.3f} s"
    except MobmanError as exc:
        dt = scenario.timing.dt_control
        stop = (math.floor(round(reached[0] / dt, 6)) - 1) * dt  # the last sample's time: progress is one dt on
        if stop < dt:
            raise
        again = run(with_values(scenario, {"duration": stop}), robot, theta_star=theta_star)
        return again, f"stopped at t = {stop + dt:.3f} s: {str(exc).split(':')[0]}"


def _mm(value: float | None, digits: int = 3) -> str:
    return "" if value is None else f"{1e3 * value:.{digits}f}"


def _g(value: float | None) -> str:
    return "" if value is None else f"{value:.3g}"


def is_chaotic(row: dict) -> bool:
    """Whether a row's wheels slipped in more than :data:`CHAOTIC_SHARE` of its samples."""
    return bool(row["slipping"] > CHAOTIC_SHARE)


#: The largest decade a chaotic row states [m]: beyond a metre two MuJoCo
#: builds put the same run in different decades (mu = 0.1, PD, odometry:
#: 25.6 m on one, 7.0 m on another), and whether the arm folds ("stopped")
#: changes too, so a lost run is "lost: >= 1 m or stopped".
LOST: float = 1.0


def _decade(value: float, unit: str, cap: float = math.inf) -> str:
    """'>= 10^k unit' for the decade ``value`` lies in, at most '>= cap unit'."""
    if not value > 0.0:
        return f"0 {unit}"
    return f">= {min(cap, 10.0 ** math.floor(math.log10(value))):g} {unit}"


def chaotic_cells(row: dict) -> list[str]:
    """A chaotic row's measures as what holds on any MuJoCo build: the
    error's decade below :data:`LOST`, "lost: >= 1 m or stopped" above it or
    where the arm folded; the drift's decade up to 1 m; the slip speed above
    :data:`SLIP_SPEED`; the share of slipping samples as a half; d_hat's
    decade while slipping."""
    error = row["max_error_m"]
    lost = error is None or error >= LOST
    share = "more than 50" if row["slipping"] > 0.5 else f"{100 * CHAOTIC_SHARE:g} to 50"
    dhat = "" if row["dhat_slip_N_m"] is None else f"{_decade(row['dhat_slip_N_m'], 'N m')} slipping"
    return [
        f"lost: >= {LOST:g} m or stopped" if lost else _decade(error, "m"),
        _decade(row["drift_max_m"], "m", cap=LOST),
        f"above {1e3 * SLIP_SPEED:g}",
        share,
        dhat,
    ]


def slip_table(rows: list[dict]) -> list[str]:
    """The study as markdown lines (lengths in mm, speeds in mm/s, torques in
    N m); a chaotic row (:func:`is_chaotic`) as :func:`chaotic_cells`."""
    import mujoco

    cells = [
        [r["condition"], r["controller"], r["pose"], *chaotic_cells(r)]
        if is_chaotic(r)
        else [
            r["condition"],
            r["controller"],
            r["pose"],
            _mm(r["max_error_m"]) if r["max_error_m"] is not None else r["ended"].split(":")[0],
            f"{_mm(r['drift_max_m'])}, {_mm(r['drift_final_m'])}",
            f"{_g(1e3 * r['slip_max_m_s'])}, {_g(1e3 * r['slip_rms_m_s'])}",
            f"{100 * r['slipping']:.1f}",
            ""
            if r["dhat_roll_N_m"] is None and r["dhat_slip_N_m"] is None
            else f"{_g(r['dhat_slip_N_m']) or '-'}, {_g(r['dhat_roll_N_m']) or '-'}",
        ]
        for r in rows
    ]
    return [
        f"The slip study on MuJoCo {mujoco.__version__}: {DURATION:g} s on the slow circle "
        f"(w = {CIRCLE_RATE:g} rad/s) from the warm start; max |e| from the true pose over the run; odometry's "
        f"drift from MuJoCo's base; a wheel slips above {1e3 * SLIP_SPEED:g} mm/s; d_hat: RMS of the observer's two "
        "wheel estimates; 'stopped': the controller's decoupling matrix became singular (the arm folded), measured "
        f"up to there. A row whose wheels slip in more than {100 * CHAOTIC_SHARE:g} % of its samples is chaotic "
        "(its digits change with the MuJoCo build): it states what holds on any build, the decade of its error "
        "below 1 m ('lost' above it or where the arm folded), of its drift up to 1 m, which half of its samples "
        "slip; the rows that roll are deterministic to the digit.",
        "",
        *markdown_table(
            [
                "condition",
                "controller",
                "pose",
                "max abs e [mm]",
                "odometry drift: max, final [mm]",
                "wheel slip: max, RMS [mm/s]",
                "slipping [% of samples]",
                "d_hat wheels: slipping, rolling [N m]",
            ],
            cells,
        ),
    ]


def plot_slip_study(rows: list[dict], path: Path) -> Path:
    """The study's figure: odometry drift and slip speed over time for
    PD-DOB with odometry under each condition (left), and each variant's
    max tracking error against ground friction (right)."""
    from ..results.plots import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(12, 7))
    shown = [r for r in rows if r["controller"] == "PD-DOB" and r["pose"] == "odometry"]
    colors = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, len(shown)))
    for r, color in zip(shown, colors):
        s = r["series"]
        axes[0, 0].plot(s["t"], 1e3 * s["drift_m"], color=color, lw=1.0, label=r["condition"])
        axes[1, 0].plot(s["t"], 1e3 * s["slip_m_s"], color=color, lw=0.8, label=r["condition"])
    axes[0, 0].set_yscale("log")
    axes[0, 0].set_ylabel("odometry drift [mm]")
    axes[0, 0].set_title("PD-DOB, odometry")
    axes[1, 0].set_yscale("log")
    axes[1, 0].set_ylabel("faster wheel's slip speed [mm/s]")
    axes[1, 0].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=7, loc="lower right", ncol=2)
    friction = [r for r in rows if r["condition"].startswith("mu = ")]
    for (controller, pose), marker in zip([(c, p) for c in ("PD", "PD-DOB") for p, _ in SENSING], ("o", "s", "^", "v")):
        own = [r for r in friction if r["controller"] == controller and r["pose"] == pose]
        mu = [float(r["condition"].split("=")[1]) for r in own]
        error = [np.nan if r["max_error_m"] is None else 1e3 * r["max_error_m"] for r in own]
        drift = [1e3 * r["drift_final_m"] for r in own]
        axes[0, 1].plot(mu, error, marker=marker, label=f"{controller}, {pose}")
        axes[1, 1].plot(mu, drift, marker=marker, label=f"{controller}, {pose}")
    values = sorted({float(r["condition"].split("=")[1]) for r in friction})
    for ax in axes[:, 1]:
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(values, [f"{v:g}" for v in values])
        ax.minorticks_off()
    axes[0, 1].set_ylabel("max |e| [mm] (missing: the run stopped)")
    axes[0, 1].set_title("uniform ground friction")
    axes[1, 1].set_ylabel("final odometry drift [mm]")
    axes[1, 1].set_xlabel("ground friction mu [-]")
    axes[0, 1].legend(fontsize=8, loc="upper right")
    for ax in axes.flat:
        ax.grid(alpha=0.3, which="both")
    fig.suptitle(f"The slip study on MuJoCo: {DURATION:g} s on the slow circle (w = {CIRCLE_RATE:g} rad/s)")
    fig.tight_layout()
    return save_figure(fig, path)


def summary_rows(rows: list[dict]) -> list[dict]:
    """The rows without their figure series, for ``results.json``."""
    return [{k: v for k, v in r.items() if k != "series"} for r in rows]


def main(argv: list[str] | None = None) -> int:
    """Print the table of :func:`slip_study` (``--set key=value`` overrides the base scenario)."""
    parser = table_parser("reproduce_slip", __doc__)
    parser.add_argument("--figure", metavar="PNG", help="also write the study's figure there")
    parser.add_argument("--json", metavar="FILE", help="also write the rows (without their series) there")
    args = parser.parse_args(argv)

    def say(label: str, duration: float) -> Callable[[float], None]:
        print(label, file=sys.stderr, flush=True)
        return lambda t: None

    def table() -> list[str]:
        rows = slip_study(args.set, say)
        if args.figure:
            plot_slip_study(rows, Path(args.figure))
        if args.json:
            Path(args.json).write_text(json.dumps(summary_rows(rows), indent=1))
        return slip_table(rows)

    return print_table(table)


if __name__ == "__main__":
    sys.exit(main())
