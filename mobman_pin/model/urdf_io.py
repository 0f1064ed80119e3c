"""Reading URDF files safely, and finding the robots that ship with the package.

The file is read once as text (up to :data:`MAX_URDF_BYTES`, its size taken
before reading) and checked before any parser sees it: a URDF that declares
a DTD or XML entities is refused (entity expansion is never performed,
whichever parser would read it next), malformed XML is reported with the
parser's line and column, every number urdfdom reads must be one (masses,
inertias, origins, axes, limits; finite), every inertial must be one a body
can have, every moving joint's axis non-zero, and the joints must make one
tree of the links. urdfdom drops what it cannot read and says so only on
stderr, so nothing is left to it: each refusal names the link or joint and
its numbers. Pinocchio (for the dynamics) and yourdfpy (for the geometry)
then parse the same checked text.
"""

from __future__ import annotations

import io
import math
import os
import re
import xml.etree.ElementTree as ElementTree
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..common.files import open_regular
from ..common.interrupts import raise_if_stopping, signals_received
from ..exceptions import FileKindError, URDFError

_DTD = re.compile(r"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)
_INERTIA_KEYS = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
_LIMIT_KEYS = ("lower", "upper", "effort", "velocity")
_JOINTS_WITHOUT_AXIS = ("fixed", "floating")

#: A number as urdfdom reads it (a C++ stream read to its end): Python's
#: float() also takes "1.07 ", "1_07" and "inf", which urdfdom refuses and
#: then drops the whole element silently (nan and inf are read, to be
#: refused as not finite).
_NUMBER = re.compile(r"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|(?i:nan|inf|infinity))")

#: Longest chain of links from the root, and most links: Pinocchio's parser
#: recurses down the tree (a chain of 8,000 links overflows its stack).
MAX_TREE_DEPTH: int = 1000
MAX_LINKS: int = 10_000

#: Largest URDF file read [bytes]; checked before reading it.
MAX_URDF_BYTES: int = 50 * 2**20

#: Relative slack of the inertia checks: URDF files print rounded numbers
#: (a uniform disc's axial moment is exactly the sum of the other two).
INERTIA_RTOL: float = 1e-3

#: Absolute slack of the inertia checks [kg m^2]: TIAGo's 1 mg antenna links
#: carry tensors about 4e-8 kg m^2 from any body's; below this no defect
#: reaches the dynamics of a robot of kilograms.
INERTIA_ATOL: float = 1e-7


@dataclass(frozen=True)
class URDFSource:
    """A checked URDF: where it came from and its text."""

    path: Path
    text: str
    root: ElementTree.Element

    def yourdfpy(self):
        """Parse the geometry with yourdfpy (no meshes loaded)."""
        import yourdfpy

        before = signals_received()
        try:
            parsed = yourdfpy.URDF.load(
                io.BytesIO(self.text.encode("utf-8")),
                build_scene_graph=False,
                build_collision_scene_graph=False,
                load_meshes=False,
                load_collision_meshes=False,
            )
        except Exception as exc:  # yourdfpy raises many kinds; all are the file's fault
            raise URDFError(self.path, f"yourdfpy cannot parse it: {exc}") from exc
        raise_if_stopping(before)  # its parser swallows the interrupt of a signal received meanwhile
        return parsed


def read_urdf(path: str | Path) -> URDFSource:
    """Read and check a URDF file.

    Args:
        path: The URDF file.

    Returns:
        The checked source.

    Raises:
        URDFError: Missing or unreadable file, one that is not a regular
            file (a FIFO, a device, a folder: "is a FIFO, not a regular
            file"), one larger than :data:`MAX_URDF_BYTES`, or text that
            fails :func:`check_urdf_text`.
    """
    path = Path(path)
    try:
        with open_regular(path, "URDF") as raw:  # a FIFO or a device never blocks the read
            size = os.fstat(raw.fileno()).st_size
            if size > MAX_URDF_BYTES:
                raise URDFError(
                    path,
                    f"is {size / 2**20:.1f} MB; a robot description is at most "
                    f"{MAX_URDF_BYTES / 2**20:.0f} MB (TIAGo's is 0.1 MB)",
                )
            with io.TextIOWrapper(raw, encoding="utf-8") as handle:  # newlines as read_text reads them
                text = handle.read()
    except FileKindError as exc:
        raise URDFError(path, "no such file" if exc.kind is None else exc.reason) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise URDFError(path, f"cannot be read as UTF-8 text: {exc}") from exc
    return check_urdf_text(text, path)


def check_urdf_text(text: str, path: str | Path = "<string>") -> URDFSource:
    """Check URDF text as :func:`read_urdf` does; ``path`` names it in errors.

    Raises:
        URDFError: A DTD or entity declaration, malformed XML, a root element
            that is not ``<robot>``, a link whose inertial is not physical
            (:func:`_check_inertial`), a joint whose numbers are not
            (:func:`_check_joint`), or joints that do not make a tree of the
            links (:func:`_check_tree`).
    """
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
    for link in root.findall("link"):
        _check_inertial(path, link)
    for joint in root.findall("joint"):
        _check_joint(path, joint)
    _check_tree(path, root)
    return URDFSource(path=path, text=text, root=root)


def _numbers(
    path: Path, owner: str, element: ElementTree.Element, attribute: str, count: int, default: str | None = None
) -> list[float]:
    """The ``count`` finite numbers of ``element``'s ``attribute`` (a
    space-separated list); ``default`` when the attribute is absent (None:
    it is required). ``owner`` names the element's link or joint in errors."""
    raw = element.get(attribute, default)
    where = f"{owner} has <{element.tag} {attribute}={raw!r:.80}>"
    if raw is None:
        raise URDFError(path, f"{owner} has a <{element.tag}> without {attribute}")
    pieces = [raw] if count == 1 else [piece for piece in raw.split(" ") if piece]
    if not all(_NUMBER.fullmatch(piece) for piece in pieces):
        raise URDFError(
            path,
            f"{where}: not a number as urdfdom reads one (digits, '.', an exponent; "
            "no spaces around a single number, no '_', no other separator than spaces)",
        )
    values = [float(piece) for piece in pieces]
    if len(values) != count:
        raise URDFError(path, f"{where}: expected {count} number{'s' if count > 1 else ''}")
    if not all(math.isfinite(v) for v in values):
        raise URDFError(path, f"{where}: numbers must be finite")
    return values


def _check_origin(path: Path, owner: str, parent: ElementTree.Element) -> None:
    """An ``<origin>`` (if any) holds three finite numbers in xyz and rpy."""
    origin = parent.find("origin")
    if origin is not None:
        for attribute in ("xyz", "rpy"):
            _numbers(path, owner, origin, attribute, 3, "0 0 0")


def _check_inertial(path: Path, link: ElementTree.Element) -> None:
    """A link's inertial must be one that Pinocchio receives whole and that a
    body can have: a <mass> and an <inertia> with all six moments, finite
    numbers everywhere, a positive mass, and a tensor whose principal
    moments are positive and satisfy the triangle inequality (each at most
    the sum of the other two), both to :func:`_inertia_tolerance`. An
    all-zero tensor is a point mass (TIAGo's wrist frames) and, with a mass
    of exactly zero, a massless frame (TIAGo's base_footprint), accepted as
    if no <inertial> were given. (urdfdom drops an inertial it cannot read
    and Pinocchio then loads the link without mass, so nothing here is left
    to it.)"""
    inertial = link.find("inertial")
    if inertial is None:
        return
    owner = f"link {link.get('name')!r}"
    _check_origin(path, owner, inertial)
    mass_element, inertia = inertial.find("mass"), inertial.find("inertia")
    if mass_element is None or inertia is None:
        raise URDFError(path, f"{owner} has an <inertial> without <{'mass' if mass_element is None else 'inertia'}>")
    (mass,) = _numbers(path, owner, mass_element, "value", 1)
    moments = {key: _numbers(path, owner, inertia, key, 1)[0] for key in _INERTIA_KEYS}
    if mass == 0.0 and not any(moments.values()):
        return
    if not mass > 0.0:
        raise URDFError(path, f"{owner} has mass {mass} kg; masses must be positive")
    if not any(moments.values()):
        return
    principal = np.linalg.eigvalsh(_inertia_matrix(moments))
    tolerance = _inertia_tolerance(principal)
    listed = ", ".join(f"{key}={value:g}" for key, value in moments.items())
    if principal[0] < -tolerance:
        raise URDFError(
            path,
            f"{owner} has an inertia that is not positive definite ({listed}; principal "
            f"moments {_format(principal)} kg m^2)",
        )
    if principal[2] > principal[0] + principal[1] + tolerance:
        raise URDFError(
            path,
            f"{owner} has an inertia no body can have ({listed}): its principal moments "
            f"{_format(principal)} kg m^2 break the triangle inequality (each must be at most "
            "the sum of the other two)",
        )


def _inertia_matrix(moments: dict[str, float]) -> np.ndarray:
    """The symmetric 3x3 tensor [kg m^2] from URDF's six moments."""
    m = moments
    return np.array([[m["ixx"], m["ixy"], m["ixz"]], [m["ixy"], m["iyy"], m["iyz"]], [m["ixz"], m["iyz"], m["izz"]]])


def _inertia_tolerance(principal: np.ndarray) -> float:
    """Slack of the inertia checks [kg m^2]: :data:`INERTIA_RTOL` of the
    principal moments' sum (printed numbers are rounded), at least
    :data:`INERTIA_ATOL`."""
    return max(INERTIA_RTOL * float(np.sum(np.abs(principal))), INERTIA_ATOL)


def _format(values) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in values) + ")"


def _check_joint(path: Path, joint: ElementTree.Element) -> None:
    """A joint's numbers: finite origin; a finite, non-zero axis on a joint
    that moves; a limit with finite numbers and lower <= upper."""
    owner = f"joint {joint.get('name')!r}"
    _check_origin(path, owner, joint)
    axis = joint.find("axis")
    if axis is not None and joint.get("type") not in _JOINTS_WITHOUT_AXIS:
        xyz = _numbers(path, owner, axis, "xyz", 3, "1 0 0")
        if not any(xyz):
            raise URDFError(path, f"{owner} has <axis xyz={axis.get('xyz')!r}>: an axis must not be zero")
    limit = joint.find("limit")
    if limit is not None:
        bounds = {key: _numbers(path, owner, limit, key, 1, "0")[0] for key in _LIMIT_KEYS}
        if bounds["lower"] > bounds["upper"]:
            raise URDFError(
                path,
                f"{owner} has <limit lower={limit.get('lower')!r} upper={limit.get('upper')!r}>: "
                "lower must not exceed upper",
            )


def _check_tree(path: Path, root: ElementTree.Element) -> None:
    """The joints make one tree of the links: every link named once, every
    parent and child a link, each link the child of at most one joint,
    exactly one link that is no joint's child (the root), and no loop."""
    links: list[str] = []
    for link in root.findall("link"):
        name = link.get("name")
        if not name:
            raise URDFError(path, "a <link> has no name")
        links.append(name)
    if len(links) > MAX_LINKS:
        raise URDFError(path, f"{len(links)} links: more than the {MAX_LINKS} a robot description may have")
    for name, count in Counter(links).items():
        if count > 1:
            raise URDFError(path, f"link {name!r} is defined {count} times")
    known = set(links)
    parent_of: dict[str, str] = {}
    for joint in root.findall("joint"):
        owner = f"joint {joint.get('name')!r}"
        ends = {}
        for end in ("parent", "child"):
            element = joint.find(end)
            link_name = None if element is None else element.get("link")
            if link_name is None:
                raise URDFError(path, f"{owner} has no <{end} link=...>")
            if link_name not in known:
                raise URDFError(path, f"{owner} has {end} link {link_name!r}, which is not a link of the robot")
            ends[end] = link_name
        child = ends["child"]
        if child in parent_of:
            raise URDFError(
                path,
                f"link {child!r} has two parents: {parent_of[child]!r} and {ends['parent']!r} "
                f"({owner}); each link hangs from at most one joint",
            )
        parent_of[child] = ends["parent"]
    roots = [name for name in links if name not in parent_of]
    reaches_root = set(roots)
    for name in parent_of:  # follow each link up; a loop never reaches a root
        chain: dict[str, None] = {}
        while name not in reaches_root:
            if name in chain:
                loop = [*list(chain)[list(chain).index(name) :], name]
                raise URDFError(path, f"the joints make a loop: {' -> '.join(loop)}; a URDF is a tree")
            chain[name] = None
            name = parent_of[name]
        reaches_root.update(chain)
    if len(roots) != 1:
        raise URDFError(
            path,
            f"the robot has {len(roots)} root links ({', '.join(map(repr, roots)) or 'none'}); "
            "exactly one link must be no joint's child",
        )
    depth = {roots[0]: 0}
    for name in parent_of:  # every link reaches the root (checked above)
        below: list[str] = []
        while name not in depth:
            below.append(name)
            name = parent_of[name]
        for level, link_name in enumerate(reversed(below), start=depth[name] + 1):
            depth[link_name] = level
    deepest = max(depth, key=lambda link_name: depth[link_name])
    if depth[deepest] > MAX_TREE_DEPTH:
        raise URDFError(
            path,
            f"link {deepest!r} hangs {depth[deepest]} joints below the root: more than the "
            f"{MAX_TREE_DEPTH} a robot description may have",
        )
