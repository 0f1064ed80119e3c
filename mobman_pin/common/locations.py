"""Where the package's own files are: the shipped robot, scenarios, sweeps and
tuned gains, and example-robot-data's robots. One source for every such path.

The top-level ``urdf/`` folder is installed as the data package
``mobman_pin.urdf`` (pyproject.toml); in a source checkout it is found beside
the package, so one function serves both.
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

from ..exceptions import URDFError

#: The package's folder (``mobman_pin/``).
PACKAGE_DIR: Path = Path(__file__).resolve().parents[1]

#: The shipped scenarios (``mobman_pin/scenarios/*.toml``).
SCENARIO_DIR: Path = PACKAGE_DIR / "scenarios"

#: The shipped sweeps (``mobman_pin/sweeps/*.toml``).
SWEEP_DIR: Path = PACKAGE_DIR / "sweeps"

#: The control laws' gains chosen by the tuning rule (``python -m mobman_pin.studies.law_tuning --write``).
TUNED_LAWS_FILE: Path = PACKAGE_DIR / "tuned_laws.toml"

_PAPER_URDF_NAME = "mobile_manipulator.urdf"


def paper_robot_urdf() -> Path:
    """Path of the paper's mobile manipulator, ``urdf/mobile_manipulator.urdf``.

    The top-level ``urdf/`` folder is installed as the data package
    ``mobman_pin.urdf`` (see pyproject.toml); in a source checkout it is found
    beside the package, so one file serves both.
    """
    here = PACKAGE_DIR
    for candidate in (here / "urdf", here.parent / "urdf"):
        if (candidate / _PAPER_URDF_NAME).is_file():
            return candidate / _PAPER_URDF_NAME
    raise URDFError(here / "urdf" / _PAPER_URDF_NAME, "the shipped robot is missing: reinstall mobman_pin")


def example_robot_data_dir() -> Path:
    """The ``robots`` folder of the installed example-robot-data wheel.

    The 6.x wheel ships URDF files only, under
    ``cmeel.prefix/share/example-robot-data/robots``; this is also the root
    that ``package://`` mesh paths are relative to.

    Raises:
        URDFError: example-robot-data is not installed.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise URDFError("example-robot-data", "not installed: pip install example-robot-data") from exc
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


def tiago_urdf() -> Path:
    """Path of TIAGo's URDF in example-robot-data."""
    return example_robot_data_dir() / "tiago_description" / "robots" / "tiago.urdf"


def example_robot_data_share() -> Path | None:
    """example-robot-data's share folder (``share/example-robot-data`` of its wheel,
    holding ``robots/``), or None where it is not installed."""
    try:
        return example_robot_data_dir().parent
    except URDFError:
        return None
