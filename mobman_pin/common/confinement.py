"""Where a path named inside a file may point.

A scenario, sweep, URDF or result file may come from someone else. A path it
names (a scenario's ``robot.urdf``, a sweep's ``scenario``, a URDF's meshes,
the URDF of a result's stored scenario) is followed only when it resolves,
after every symlink, inside one of the *roots*:

- the folder of the file that names it, and below;
- the package's own data (``urdf/``, the shipped scenarios and sweeps) and
  example-robot-data's share folder;
- the folders listed in the environment variable :data:`ROOTS_ENV`
  (separated by ``os.pathsep``): how a user allows a robot folder of their
  own elsewhere.

Paths a user gives on the command line or in Python (``--urdf``,
``--set robot.urdf=...``, ``RobotSpec(urdf=...)``) are the user's own and are
not confined.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..exceptions import MobmanError
from .locations import SCENARIO_DIR, SWEEP_DIR, example_robot_data_share, paper_robot_urdf

#: Environment variable listing extra folders that files may name paths in.
ROOTS_ENV: str = "MOBMAN_PIN_ROOTS"


class ConfinementError(MobmanError):
    """A file names a path outside the folders it may name."""


def package_roots() -> list[Path]:
    """The package's own data folders and example-robot-data's share folder
    (where it is installed), resolved."""
    roots = [paper_robot_urdf().parent, SCENARIO_DIR, SWEEP_DIR]
    share = example_robot_data_share()
    if share is not None:
        roots.append(share)
    extra = [Path(p) for p in os.environ.get(ROOTS_ENV, "").split(os.pathsep) if p.strip()]
    return [p.resolve() for p in roots + extra]


def roots_for(named_in: str | Path) -> list[Path]:
    """The roots for paths named inside the file ``named_in``: its folder, then :func:`package_roots`."""
    return [Path(named_in).resolve().parent, *package_roots()]


def confine(path: str | Path, named_in: str | Path, what: str) -> Path:
    """``path`` resolved (symlinks followed), if it lies inside the roots of
    the file ``named_in``; relative paths are taken relative to that file.

    Args:
        path: The path as the file names it.
        named_in: The file that names it.
        what: What the path is and how the file writes it, for the message
            (``the URDF 'robot.urdf'``, ``mesh 'package://x/arm.stl'``).

    Raises:
        ConfinementError: It resolves outside every root, or cannot be
            resolved (a symlink loop); the message names the file, the path,
            where it resolves and the rule.
    """
    raw = Path(path)
    try:
        resolved = (raw if raw.is_absolute() else Path(named_in).resolve().parent / raw).resolve()
    except (OSError, RuntimeError) as exc:  # a symlink loop
        raise ConfinementError(f"{named_in}: {what} cannot be resolved: {exc}") from None
    roots = roots_for(named_in)
    if any(resolved == root or root in resolved.parents for root in roots):
        return resolved
    raise ConfinementError(
        f"{named_in}: {what} resolves to {resolved}, outside the folders a file may name paths in (its own "
        f"folder {roots[0]}, the package's data, example-robot-data and the folders in {ROOTS_ENV}; symlinks "
        f"followed): give the path on the command line or add its folder to {ROOTS_ENV}"
    )
