"""mobman_pin: model-based control of wheeled mobile manipulators on Pinocchio.

Implements "Robust Decoupling Control for Mobile Manipulators Based on
Disturbance Observer": the nonholonomic reduced dynamics of a differential
drive platform carrying an arm, an input-output decoupling controller with a
PD outer loop, and a nonlinear disturbance observer.

What a user writes with is here (``import mobman_pin as mp``)::

    robot = mp.MobileManipulator.from_urdf()
    controller = mp.DecouplingController(robot, mp.Circle(), observer=mp.DisturbanceObserver(robot))
    result = mp.simulate(robot, q0, eta0, 20.0, controller, disturbance=mp.Impact())

The subpackages hold the rest, one job each (docs/design.md, "The house").
The optional parts load on first use, so that ``import mobman_pin`` needs
none of their dependencies: ``mp.MujocoPlant`` (``[mujoco]``), ``mp.sweep``
(``[sweep]``) and ``mp.viewer`` (``[viz]``).
"""

from __future__ import annotations

import importlib
from typing import Any

from .common.locations import example_robot_data_dir, paper_robot_urdf, tiago_urdf
from .control.controller import ControllerSettings, DecouplingController, PDGains
from .control.observer import DisturbanceObserver, paper_observer_gains
from .control.outputs import DecouplingOutputs
from .control.policy import ControlStep, Policy
from .control.references import ArmCircle, Circle, FigureEight, HoldArm, StraightLine
from .exceptions import (
    ConfigurationError,
    MobmanError,
    ParameterError,
    ScenarioError,
    SimulationError,
    SingularConfigurationError,
    UnknownNameError,
    URDFError,
    WheelGeometryError,
)
from .model.constraints import WheelGeometry
from .model.robot import MobileManipulator, ReducedDynamics
from .model.uncertainty import ModelUncertainty
from .results.metrics import TrackingMetrics, tracking_metrics
from .results.result import SimulationResult
from .scenario.experiment import run as run_scenario
from .scenario.files import load_scenario, shipped_scenario, shipped_scenarios
from .scenario.records import Scenario
from .sim.actuation import Actuators
from .sim.disturbances import Combined, Impact, NoDisturbance, Vibratory
from .sim.friction import Friction
from .sim.plant import LoopSettings, register_plant, simulate
from .sim.rolling import RollingPlant
from .sim.sensing import Sensors
from .version import __version__

#: Optional parts, imported on first use: name -> (module, attribute or None for the module itself).
_LAZY: dict[str, tuple[str, str | None]] = {
    "MujocoPlant": ("mobman_pin.mujoco.plant", "MujocoPlant"),
    "sweep": ("mobman_pin.sweep", None),
    "viewer": ("mobman_pin.viewer", None),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module_name, attribute = _LAZY[name]
        module = importlib.import_module(module_name)
        return module if attribute is None else getattr(module, attribute)
    raise AttributeError(f"module 'mobman_pin' has no attribute {name!r}")


__all__ = [
    "Actuators",
    "ArmCircle",
    "Circle",
    "Combined",
    "ConfigurationError",
    "ControlStep",
    "ControllerSettings",
    "DecouplingController",
    "DecouplingOutputs",
    "DisturbanceObserver",
    "FigureEight",
    "Friction",
    "HoldArm",
    "Impact",
    "LoopSettings",
    "MobileManipulator",
    "MobmanError",
    "ModelUncertainty",
    "MujocoPlant",
    "NoDisturbance",
    "PDGains",
    "ParameterError",
    "Policy",
    "ReducedDynamics",
    "RollingPlant",
    "Scenario",
    "ScenarioError",
    "Sensors",
    "SimulationError",
    "SimulationResult",
    "SingularConfigurationError",
    "StraightLine",
    "TrackingMetrics",
    "URDFError",
    "UnknownNameError",
    "Vibratory",
    "WheelGeometry",
    "WheelGeometryError",
    "__version__",
    "example_robot_data_dir",
    "load_scenario",
    "paper_robot_urdf",
    "paper_observer_gains",
    "register_plant",
    "run_scenario",
    "shipped_scenario",
    "shipped_scenarios",
    "simulate",
    "sweep",
    "tiago_urdf",
    "tracking_metrics",
    "viewer",
]
