"""Reading URDF files safely, and finding the robots that ship with the package.

The file is read once as text and checked before any parser sees it: a URDF
that declares a DTD or XML entities is refused (entity expansion is never
performed, whichever parser would read it next), malformed XML is reported
with the parser's line and column, and every declared mass must be positive.
Pinocchio (for the dynamics) and yourdfpy (for the geometry) then parse the
same checked text.
"""

from __future__ import annotations

import importlib.metadata
import io
import re
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path

from .exceptions import URDFError


def paper_robot_urdf() -> Path:
    """Path of the paper's mobile manipulator, ``urdf/mobile_manipulator.urdf``.

    The top-level ``urdf/`` folder is installed as the data package
    ``mobman_pin.urdf`` (see pyproject.toml); in a source checkout it is found
    beside the package, so one file serves both.
    """
    here = Path(__file__).resolve().parent
    for candidate in (here / "urdf", here.parent / "urdf"):
        if (candidate / _PAPER_URDF_NAME).is_file():
            return candidate / _PAPER_URDF_NAME
    raise URDFError(here / "urdf" / _PAPER_URDF_NAME, "the shipped robot is missing: reinstall mobman_pin")


_PAPER_URDF_NAME = "mobile_manipulator.urdf"
_DTD = re.compile(r"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)


@dataclass(frozen=True)
class URDFSource:
    """A checked URDF: where it came from and its text."""

    path: Path
    text: str
    root: ElementTree.Element

    def yourdfpy(self):
        """Parse the geometry with yourdfpy (no meshes loaded)."""
        import yourdfpy

        try:
            return yourdfpy.URDF.load(
                io.BytesIO(self.text.encode("utf-8")),
                build_scene_graph=False,
                build_collision_scene_graph=False,
                load_meshes=False,
                load_collision_meshes=False,
            )
        except Exception as exc:  # yourdfpy raises many kinds; all are the file's fault
            raise URDFError(self.path, f"yourdfpy cannot parse it: {exc}") from exc


def read_urdf(path: str | Path) -> URDFSource:
    """Read and check a URDF file.

    Args:
        path: The URDF file.

    Returns:
        The checked source.

    Raises:
        URDFError: Missing or unreadable file, a DTD or entity declaration,
            malformed XML, a root element that is not ``<robot>``, or a link
            with a mass that is not a positive number.
    """
    path = Path(path)
    if not path.is_file():
        raise URDFError(path, "no such file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise URDFError(path, f"cannot be read as UTF-8 text: {exc}") from exc
    return check_urdf_text(text, path)


def check_urdf_text(text: str, path: str | Path = "<string>") -> URDFSource:
    """Check URDF text as :func:`read_urdf` does; ``path`` names it in errors."""
    path = Path(path)
    if _DTD.search(text):
        raise URDFError(
            path,
            "declares a DTD or XML entities (<!DOCTYPE or <!ENTITY); entity expansion "
            "is refused, remove the declaration",
        )
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as exc:
        raise URDFError(path, f"malformed XML: {exc}") from exc
    if root.tag != "robot":
        raise URDFError(path, f"root element is <{root.tag}>, expected <robot>")
    for link in root.iter("link"):
        _check_inertial(path, link)
    return URDFSource(path=path, text=text, root=root)


def _check_inertial(path: Path, link: ElementTree.Element) -> None:
    """A declared mass must be positive. A mass of exactly zero with an
    all-zero inertia tensor is a massless frame (TIAGo's base_footprint) and
    is accepted, as if no <inertial> were given."""
    mass = link.find("inertial/mass")
    if mass is None:
        return
    name = link.get("name")
    raw = mass.get("value")
    try:
        value = float(raw)
    except (TypeError, ValueError):
        raise URDFError(path, f"link {name!r} has a mass {raw!r} that is not a number") from None
    inertia = link.find("inertial/inertia")
    moments = []
    if inertia is not None:
        for key in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"):
            try:
                moments.append(float(inertia.get(key, "0")))
            except ValueError:
                raise URDFError(path, f"link {name!r} has {key}={inertia.get(key)!r}, not a number") from None
    massless_frame = value == 0.0 and not any(moments)
    if not (value > 0.0 or massless_frame):
        raise URDFError(path, f"link {name!r} has mass {value} kg; masses must be positive")
    if any(m < 0.0 for m in moments[:3]):
        raise URDFError(path, f"link {name!r} has a negative moment of inertia {moments[:3]} kg m^2")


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
        raise URDFError(
            "example-robot-data", "not installed: pip install example-robot-data"
        ) from exc
    return Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))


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
