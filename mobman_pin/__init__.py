"""mobman_pin: model-based control of wheeled mobile manipulators on Pinocchio.

Implements "Robust Decoupling Control for Mobile Manipulators Based on
Disturbance Observer": the nonholonomic reduced dynamics of a differential
drive platform carrying an arm, an input-output decoupling controller with a
PD outer loop, and a nonlinear disturbance observer.
"""

from .constraints import WheelGeometry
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
from .model import MobileManipulator, ReducedDynamics
from .urdf_io import example_robot_data_dir, paper_robot_urdf, tiago_urdf
from .version import __version__

__all__ = [
    "ConfigurationError",
    "MobileManipulator",
    "MobmanError",
    "ParameterError",
    "ReducedDynamics",
    "ScenarioError",
    "SimulationError",
    "SingularConfigurationError",
    "URDFError",
    "UnknownNameError",
    "WheelGeometry",
    "WheelGeometryError",
    "__version__",
    "example_robot_data_dir",
    "paper_robot_urdf",
    "tiago_urdf",
]
