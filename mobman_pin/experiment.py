"""Running a scenario, and writing what a run produced.

:func:`build` turns a :class:`~mobman_pin.scenario.Scenario` into the objects of the Python API, :func:`run` simulates it, and
:func:`save_run` writes the result, a CSV and a JSON summary, atomically.
"""

from __future__ import annotations

import platform
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pinocchio as pin

from . import core
from .version import __version__
from .controller import DecouplingController
from .metrics import tracking_metrics
from .model import MobileManipulator
from .observer import DisturbanceObserver
from .outputs import DecouplingOutputs
from .results import SimulationResult, write_json
from .scenario import Scenario
from .simulator import simulate


@dataclass
class Setup:
    """Everything a scenario builds: ready to pass to :func:`simulate`."""

    nominal: MobileManipulator
    plant: MobileManipulator
    controller: DecouplingController
    disturbance: Callable
    q0: np.ndarray
    eta0: np.ndarray


def build(scenario: Scenario, robot: MobileManipulator | None = None) -> Setup:
    """Build the controller's model, the plant and the controller of a
    scenario. ``robot`` reuses an already loaded nominal model."""
    nominal = robot if robot is not None else scenario.robot.load()
    plant = scenario.uncertainty.apply(nominal)
    initial = scenario.initial
    q0 = plant.configuration(*initial.base, initial.wheels + initial.arm)
    eta0 = scenario.eta0
    dt = scenario.timing.dt_control
    form = scenario.observer.form
    observer = (None if form == "off"
                else DisturbanceObserver(nominal, scenario.observer_gains, dt, form, scenario.observer.order))
    outputs = DecouplingOutputs(nominal, np.array(initial.arm), kind=scenario.task.output)
    outputs.evaluate(q0, eta0)  # a singular start fails here, before any torque
    controller = DecouplingController(
        nominal, scenario.reference, outputs=outputs, gains=scenario.controller, observer=observer,
        arm_reference=scenario.arm_reference, redundancy=scenario.redundancy,
    )
    return Setup(nominal, plant, controller, scenario.disturbance, q0, eta0)


def run(scenario: Scenario, robot: MobileManipulator | None = None, progress=None,
        backend: str = "auto") -> SimulationResult:
    """Simulate a scenario; the result's metadata holds the resolved
    scenario, the metrics (over every sample, whatever its record_every
    keeps), the backend that ran, the versions and the wall time.
    ``backend`` is passed to :func:`simulate`."""
    setup = build(scenario, robot)
    timing = scenario.timing
    start = time.perf_counter()
    try:
        result = simulate(
            setup.plant,
            setup.q0,
            setup.eta0,
            timing.duration,
            setup.controller,
            disturbance=setup.disturbance,
            dt_control=timing.dt_control,
            dt_plant=timing.dt_plant,
            progress=progress,
            sensors=scenario.sensors,
            actuators=scenario.actuators,
            friction=scenario.friction,
            backend=backend,
            record_every=timing.record_every,
            metrics_start=timing.window_start,
        )
    except Exception as exc:
        partial = getattr(exc, "result", None)
        if partial is not None:
            partial.metadata = _metadata(scenario, partial, time.perf_counter() - start, setup)
        raise
    result.metadata = _metadata(scenario, result, time.perf_counter() - start, setup)
    return result


def _metadata(scenario: Scenario, result: SimulationResult, wall: float, setup: Setup) -> dict:
    metrics = tracking_metrics(result, scenario.timing.window_start).as_dict() if len(result) else {}
    if metrics:
        metrics["window_rule"] = scenario.timing.window_rule
    simulated = (result.samples - 1) * scenario.timing.dt_control if result.samples else 0.0
    return {
        "scenario": scenario.to_dict(),
        "scenario_file": scenario.source,
        "metrics": metrics,
        "backend": result.backend,
        "theta_star": setup.controller.outputs.theta_star.tolist(),
        "o_star": setup.controller.outputs.o_star.tolist(),
        "redundancy": None if setup.controller.outputs.square else {
            "damping": scenario.redundancy.damping,
            "singular_condition": scenario.redundancy.singular_condition,
            "damped_samples": int(setup.controller.damped_samples),
        },
        "samples_simulated": result.samples,
        "simulated_time_s": simulated,
        "wall_time_s": wall,
        "real_time_factor": simulated / wall if result.samples and wall > 0 else None,
        "versions": versions(),
    }


def versions() -> dict:
    """Versions of the package, Pinocchio, numpy and Python, and the machine."""
    return {
        "mobman_pin": __version__,
        "pinocchio": pin.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "core": core.status(),
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
    }


def save_run(result: SimulationResult, folder: str | Path, stem: str) -> dict[str, Path]:
    """Write ``stem.npz`` (the result), ``stem.csv`` and ``stem.json``
    (summary: metrics, resolved scenario, versions, wall time) into folder.

    Every file is written to a temporary name and renamed, so none is ever
    half-written.
    """
    folder = Path(folder)
    paths = {
        "npz": result.save(folder / f"{stem}.npz"),
        "csv": result.to_csv(folder / f"{stem}.csv"),
    }
    summary = {
        "name": stem,
        "partial": result.partial,
        "message": result.message,
        "samples": len(result),
        "simulated_time_s": float(result.t[-1]) if len(result) else 0.0,
        **result.metadata,
    }
    write_json(folder / f"{stem}.json", summary)
    paths["json"] = folder / f"{stem}.json"
    return paths
