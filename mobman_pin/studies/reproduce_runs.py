"""What every experiment of ``mobman reproduce`` shares: its controller
variants, running them into the output folder (each run saved, one results
row each), the Meshcat recording and the rows' look-ups."""

from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path
from typing import Callable

import numpy as np

from ..common.interrupts import deferred
from ..exceptions import MobmanError
from ..model import paper
from ..model.robot import MobileManipulator
from ..results.metrics import TrackingMetrics, tracking_metrics
from ..results.result import SimulationResult
from ..scenario.experiment import run, save_run
from ..scenario.records import ObserverSettings, RobotSpec, Scenario
from .pool import Future, Pool


def controller_variants(scenario: Scenario) -> dict[str, Scenario]:
    """PD (observer off) and PD-DOB (the scenario's observer) of one scenario."""
    pd = scenario.replace(observer=ObserverSettings("off", scenario.observer.gains))
    return {"PD": pd, "PD-DOB": scenario}


class Runs:
    """The runs of one ``reproduce`` into ``out``: each saved as
    ``out/runs/<label>_<controller>.npz``, with its row of metrics.

    Attributes:
        rows: One row per run (:func:`results_row`), in the order collected.
        runs: The saved runs' paths by tag.
    """

    def __init__(self, out: Path, pool: Pool | None = None):
        self.out, self.pool = Path(out), pool or Pool()
        self.rows: list[dict] = []
        self.runs: dict[str, str] = {}

    def submit(self, label: str, variants: dict[str, Scenario]) -> dict[str, tuple[str, Future]]:
        """Hand each variant's run (:func:`plain_run`) to the pool: (tag, future) by controller.
        Each run is saved (:meth:`keep`) as the pool hands it over, or when a
        signal stops the pool before it is collected."""
        submitted = {}
        for controller, variant in variants.items():
            tag = f"{label}_{slug(controller)}"
            future = self.pool.submit(
                plain_run,
                variant,
                label=tag,
                seconds=variant.timing.duration,
                keep=functools.partial(self.keep, tag),
            )
            submitted[controller] = (tag, future)
        return submitted

    def collect(
        self, label: str, submitted: dict[str, tuple[str, Future]], window: float
    ) -> dict[str, SimulationResult]:
        """The runs of :meth:`submit`, each saved, with its row (metrics from ``window`` [s] on).

        Raises:
            KeyboardInterrupt: A signal stopped a run (its partial run is saved first).
        """
        results = {}
        for controller, (tag, future) in submitted.items():
            results[controller] = future.result()  # saved by the pool as it is taken (self.keep)
            if results[controller].partial:  # a signal: keep what was computed, stop the whole job
                raise KeyboardInterrupt
            self.runs[tag] = str(self.out / "runs" / f"{tag}.npz")
            self.rows.append(
                results_row(label, controller, tracking_metrics(results[controller], window), results[controller])
            )
        return results

    def run_all(self, label: str, variants: dict[str, Scenario], window: float) -> dict[str, SimulationResult]:
        """:meth:`submit` then :meth:`collect`."""
        return self.collect(label, self.submit(label, variants), window)

    def keep(self, tag: str, result: SimulationResult) -> None:
        """Save a run as ``runs/<tag>`` (``<tag>_partial`` if a signal stopped it)."""
        with deferred():
            save_run(result, self.out / "runs", f"{tag}_partial" if result.partial else tag)


@functools.lru_cache(maxsize=4)
def task_robot(spec: RobotSpec) -> MobileManipulator:
    """The nominal robot of ``spec``, loaded once per process (a run never
    changes it: its plant is a perturbed copy)."""
    return spec.load()


def plain_run(scenario: Scenario, progress=None) -> SimulationResult:
    """``scenario``'s run on its nominal robot (:func:`task_robot`): a pool's
    task, partial if a signal stopped it."""
    return run(scenario, task_robot(scenario.robot), progress)


def slug(text: str) -> str:
    """A label as part of a file name: "PD-DOB paper" -> "pd_dob_paper"."""
    return text.lower().replace("-", "_").replace(" ", "_")


def recording(robot, result, path: Path) -> Path | None:
    """The Meshcat recording, or None (with the figures kept) without meshcat."""
    from ..viewer import MeshcatUnavailable, save_html

    try:
        return save_html(robot, result, path)
    except MeshcatUnavailable:
        return None


def results_row(label: str, controller: str, m: TrackingMetrics, result: SimulationResult) -> dict:
    """One run's row of results.json: errors [m], torques [N m], the paper's reported errors [m], wall time [s]."""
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
        **ground_columns(result, m.window_start),
    }


def ground_columns(result: SimulationResult, window: float) -> dict:
    """What a rolling-plant run asks of the ground (design section 21): the largest friction
    coefficient a wheel needs after the transient and over the whole run ("inf": a wheel the ground
    would have to pull), the smallest normal load of any support [N], the run's status and why."""
    status, reason = result.verdict()
    row: dict = {"status": status, "status_reason": reason}
    if result.wheel_friction is not None and result.support_normal is not None and len(result):
        kept = result.window(window)

        def peak(values: np.ndarray) -> float | str:
            top = float(np.max(values)) if len(values) else float("nan")
            return "inf" if np.isinf(top) else top

        row.update(
            mu_needed_after_transient=peak(result.wheel_friction[kept]),
            mu_needed_whole_run=peak(result.wheel_friction),
            min_normal_load_N=float(np.min(result.support_normal)),
        )
    return row


#: The ground columns' headers in every table of ``mobman reproduce`` (:func:`ground_cells`).
GROUND_HEADERS: list[str] = ["mu needed: after transient, whole run", "min normal load [N]", "status"]


def ground_cells(row: dict) -> list[str]:
    """A results row's :data:`GROUND_HEADERS` cells ("-" where the plant does not have them)."""

    def mu(value) -> str:
        return "inf" if value == "inf" else f"{value:.2g}"

    if "mu_needed_whole_run" not in row:
        return ["-", "-", row.get("status", "-")]
    return [
        f"{mu(row['mu_needed_after_transient'])}, {mu(row['mu_needed_whole_run'])}",
        f"{row['min_normal_load_N']:.1f}",
        row["status"],
    ]


def find_row(rows: list[dict], label: str, controller: str) -> dict:
    """The row of ``controller`` in experiment ``label``."""
    return next(r for r in rows if r["disturbance"] == label and r["controller"] == controller)


def worst_error(row: dict) -> float:
    """A row's larger max error of x and y [m]."""
    return max(row["max_abs_ex_m"], row["max_abs_ey_m"])


def table_parser(module: str, doc: str | None) -> argparse.ArgumentParser:
    """The parser of ``python -m mobman_pin.<module>``, a command that prints
    one experiment's table: described by its module's docstring's first
    line, with ``--set key=value`` (repeatable) for every run."""
    parser = argparse.ArgumentParser(prog=f"python -m mobman_pin.{module}", description=(doc or "").split("\n")[0])
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario key")
    return parser


def print_table(lines: Callable[[], list[str]]) -> int:
    """Print the lines ``lines()`` computes; a user mistake is one line on
    stderr and exit status 2."""
    try:
        print("\n".join(lines()))
    except MobmanError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0
