"""The Meshcat scene of a robot and a run, as a list of Meshcat commands.

The robot is drawn from its URDF's visual geometry, one node per link; a run
adds the desired end-effector path, the actual trace (revealed as the run
goes), a marker that lights up while a disturbance acts, and an animation
clip with one transform track per moving link. The view follows the
platform: the world is shifted under a camera that looks at the robot, so the
robot fills the view whatever the size of its path. Two sinks take the
commands: :func:`mobman_pin.viewer.recording.save_html` (one offline HTML
file) and :class:`mobman_pin.viewer.live.LiveViewer` (a server on loopback).

Needs ``meshcat`` (``pip install 'mobman_pin[viz]'``).
"""

from __future__ import annotations

import io
import re
from pathlib import Path, PurePosixPath
from types import SimpleNamespace

import numpy as np
import pinocchio as pin

from ..common.budget import check_memory, format_bytes
from ..common.confinement import confine
from ..common.files import file_kind, read_regular
from ..common.locations import example_robot_data_dir
from ..common.validation import NAME_PATTERN
from ..exceptions import ConfigurationError, MobmanError, URDFError
from ..model.kinematics import end_effector_position
from ..model.robot import MobileManipulator
from ..results.result import SimulationResult

#: Trace segments revealed one after the other during playback.
TRACE_SEGMENTS: int = 120

#: Camera framing: the view spans twice the robot's reach plus this margin [m].
CAMERA_MARGIN: float = 0.3

#: Mesh formats Meshcat draws (file name suffixes).
MESH_FORMATS: tuple[str, ...] = (".stl", ".dae", ".obj")

#: The nodes that slide under the camera so that the view follows the platform.
WORLD_NODES: tuple[str, ...] = ("/meshcat",)

#: Playback speed factors a recording may have [-]: beyond them its frame
#: rate is infinite or the page is frozen.
SPEED_RANGE: tuple[float, float] = (0.01, 100.0)

#: The ground grid's spacing [m] and its margin around the run's path [m].
#: The scene draws its own (Meshcat's /Grid is hidden: in a browser without
#: a GPU it showed the lines of one direction only).
GRID_SPACING, GRID_MARGIN = 0.5, 2.0

#: Colours (0xRRGGBB) of the desired end-effector path, of the end
#: effector's own path and of the sphere shown while the disturbance is
#: above half its peak; the recording's legend names them.
DESIRED_COLOR, TRACE_COLOR, MARKER_COLOR = 0x222222, 0xD62728, 0xFFCC00

#: The largest recording a scene may hold (the HTML page, or what a browser
#: receives live) [bytes]: about 30 minutes of the paper robot at 30 fps, 4
#: of TIAGo. Browsers open larger pages slowly or not at all.
MAX_RECORDING_BYTES: int = 64 * 2**20

#: What one keyframe of one moving node costs [bytes]: in memory while the
#: scene is built and written (Meshcat's animation tracks and their msgpack,
#: base64 and page copies; the peak resident growth of long recordings of
#: the paper robot), and in the page.
KEYFRAME_MEMORY_BYTES: int = 2600
KEYFRAME_PAGE_BYTES: int = 130

#: What one sample of the run costs (its trace and desired path) [bytes], in
#: memory and in the page (measured as above).
SAMPLE_MEMORY_BYTES: int = 190
SAMPLE_PAGE_BYTES: int = 32

#: A mesh file's bytes in memory (file, geometry, msgpack, base64, page
#: copies) and in the page (base64), per byte of the file.
MESH_MEMORY_FACTOR: float = 6.0
MESH_PAGE_FACTOR: float = 4.0 / 3.0

#: Undrawn meshes a note names before it counts the rest.
NOTE_NAMES: int = 3


class MeshcatUnavailable(MobmanError):
    """Meshcat is not installed, or its server cannot be started."""


def meshcat_modules():
    """(meshcat, umsgpack), the modules a scene is written with, imported on first use.

    Raises:
        MeshcatUnavailable: meshcat or umsgpack is not installed.
    """
    try:
        import meshcat.animation
        import meshcat.commands
        import meshcat.geometry
        import umsgpack
    except ImportError as exc:
        raise MeshcatUnavailable(f"visualisation needs meshcat ({exc}): pip install 'mobman_pin[viz]'") from exc
    return meshcat, umsgpack


# --------------------------------------------------------------------- scene
def _color(material, default=(0.7, 0.7, 0.7, 1.0)) -> tuple[int, float]:
    rgba = default
    if material is not None and material.color is not None and material.color.rgba is not None:
        rgba = tuple(material.color.rgba)
    r, g, b = (int(round(255 * c)) for c in rgba[:3])
    return (r << 16) + (g << 8) + b, float(rgba[3])


# -------------------------------------------------------------------- meshes
def resolve_mesh(filename: str, urdf_path: Path) -> Path | None:
    """The file a URDF mesh name refers to, symlinks resolved, or None when
    there is none. The name is a ``package://`` URL, a ``file://`` URL or a
    path (relative to the URDF's folder). What is there may be other than a
    regular file (a FIFO, a folder): the scene does not draw it, and says
    what it is (:func:`_resolve_meshes`).

    Raises:
        URDFError: A ``package://`` name that climbs out of its package.
        ConfinementError: The name resolves outside the folders the URDF may
            name paths in (:func:`mobman_pin.common.confinement.confine`: its own
            folder, the package's data, example-robot-data, MOBMAN_PIN_ROOTS),
            whether a file is there or not, or cannot be resolved.
    """
    candidates = _mesh_candidates(filename, urdf_path)
    found = next((c for c in candidates if file_kind(c) is not None), None)  # a FIFO is found, to be named
    real = confine(found if found is not None else candidates[0], urdf_path, f"mesh {filename!r}")
    return real if found is not None else None


def _mesh_candidates(filename: str, urdf_path: Path) -> list[Path]:
    """Where a mesh name may be, in the order looked at."""
    if filename.startswith("package://"):
        # package://<package>/<rest>: one of example-robot-data's robots
        # (robots/<package>), example-robot-data itself (share/<package>), or
        # a package beside the URDF's folder
        package, _, rest = filename[len("package://") :].partition("/")
        if not NAME_PATTERN.fullmatch(package):
            raise URDFError(urdf_path, f"mesh {filename!r}: the package name {package!r} is not a plain name")
        if PurePosixPath(rest).is_absolute() or ".." in PurePosixPath(rest).parts:
            raise URDFError(
                urdf_path, f"mesh {filename!r}: its path {rest!r} climbs out of the package with '..' or is absolute"
            )
        robots = example_robot_data_dir()
        return [root / package / rest for root in (robots, robots.parent.parent, urdf_path.parent.parent)]
    path = Path(filename[len("file://") :] if filename.startswith("file://") else filename)
    return [path if path.is_absolute() else urdf_path.parent / path]


def undrawn_note(undrawn: list[tuple[str, str]]) -> str:
    """One line naming the meshes a scene could not draw (the first
    :data:`NOTE_NAMES`, with why) and counting the rest."""
    n = len(undrawn)
    named = ", ".join(f"{name!r} ({why})" for name, why in undrawn[:NOTE_NAMES])
    more = f" and {n - NOTE_NAMES} more" if n > NOTE_NAMES else ""
    return f"{n} mesh{'' if n == 1 else 'es'} not drawn: {named}{more}"


def _geometry(mc, visual, meshes: dict[str, Path | None]):
    """(meshcat geometry, scale (3,)) of one URDF visual, or None if it
    cannot be drawn (a mesh missing or of another format)."""
    g = visual.geometry
    if g.box is not None:
        return mc.geometry.Box(list(g.box.size)), np.ones(3)
    if g.cylinder is not None:
        # Meshcat cylinders run along y, URDF cylinders along z
        return mc.geometry.Cylinder(g.cylinder.length, g.cylinder.radius), np.ones(3)
    if g.sphere is not None:
        return mc.geometry.Sphere(g.sphere.radius), np.ones(3)
    if g.mesh is not None and meshes.get(g.mesh.filename) is not None:
        scale = np.ones(3) if g.mesh.scale is None else np.broadcast_to(np.asarray(g.mesh.scale, float), (3,))
        path, suffix = meshes[g.mesh.filename], _suffix(g.mesh.filename)
        assert path is not None  # checked above
        data = read_regular(path, f"mesh {g.mesh.filename!r}")  # never blocks: checked again as it opens
        if suffix == ".stl":
            return mc.geometry.StlMeshGeometry.from_stream(io.BytesIO(data)), scale
        with io.TextIOWrapper(io.BytesIO(data), encoding="utf-8", errors="replace") as handle:
            text = handle.read()  # as a text file reads: line ends made \n
        return mc.geometry.MeshGeometry(without_image_references(text) if suffix == ".dae" else text, suffix[1:]), scale
    return None


#: A COLLADA image reference: the address the viewer would fetch a texture from.
_DAE_IMAGE = re.compile(r"<init_from>[^<]*</init_from>")


def without_image_references(dae: str) -> str:
    """A COLLADA mesh with its image references emptied: a recording is one
    offline file, and a texture address a hostile mesh names (a web address,
    a local file) would make the page fetch it when opened."""
    return _DAE_IMAGE.sub("<init_from></init_from>", dae)


def _suffix(filename: str) -> str:
    return PurePosixPath(filename).suffix.lower()


def _resolve_meshes(links, urdf_path: Path) -> tuple[dict[str, Path | None], list[tuple[str, str]]]:
    """Every mesh file the links' visuals name, resolved and confined
    (:func:`resolve_mesh`; None: not drawn), and (name, why) of those not drawn."""
    meshes: dict[str, Path | None] = {}
    undrawn: list[tuple[str, str]] = []
    for name in dict.fromkeys(
        v.geometry.mesh.filename for link in links for v in link.visuals if v.geometry.mesh is not None
    ):
        meshes[name] = found = resolve_mesh(name, urdf_path)
        kind = None if found is None else file_kind(found)
        if found is None or kind is None:
            undrawn.append((name, "no such file"))
            meshes[name] = None
        elif kind != "a regular file":  # a FIFO would hang the read, a device or a folder is no mesh
            undrawn.append((name, f"is {kind}, not a regular file"))
            meshes[name] = None
        elif _suffix(name) not in MESH_FORMATS:
            undrawn.append((name, f"Meshcat draws {', '.join(MESH_FORMATS)} only"))
            meshes[name] = None
    return meshes, undrawn


def _mesh_bytes(links, meshes: dict[str, Path | None]) -> int:
    """The bytes of mesh files the links' visuals draw (a file drawn twice counts twice)."""
    paths = (meshes[v.geometry.mesh.filename] for link in links for v in link.visuals if v.geometry.mesh is not None)
    return sum(path.stat().st_size for path in paths if path is not None)


# ---------------------------------------------------------------------- runs
def check_result(robot: MobileManipulator, result: SimulationResult, source: str) -> None:
    """Refuse a result that is not a run of ``robot``: fewer than 2 samples
    (a loaded result's times are checked by ``SimulationResult.load``), a q of another width or one
    that :meth:`~mobman_pin.model.robot.MobileManipulator.check_configuration`
    refuses (not finite, a (cos, sin) pair not of unit norm), an end-effector
    path without x and y.

    Args:
        source: The result's name in messages (its file).

    Raises:
        ConfigurationError: Naming ``source``, the sample and the value.
    """
    t, q, n = result.t, result.q, len(result.t)
    if n < 2:
        raise ConfigurationError(f"{source}: {n} sample{'' if n == 1 else 's'}; a run to animate needs at least 2")
    if q.ndim != 2 or q.shape[1] != robot.model.nq:
        raise ConfigurationError(
            f"{source}: q has {q.shape[1] if q.ndim == 2 else 0} columns; the robot's configuration has "
            f"{robot.model.nq} ({robot.model.name})"
        )
    for name in ("ee", "ee_des"):
        series = getattr(result, name)
        width = series.shape[1] if series.ndim == 2 else 0
        if width not in (2, 3):
            raise ConfigurationError(f"{source}: {name} has {width} columns; expected x, y (and z)")
    for i, row in enumerate(q):
        try:
            robot.check_configuration(row)
        except ConfigurationError as exc:
            one_line = " ".join(str(exc).split())  # the vector is printed on several lines
            raise ConfigurationError(f"{source}: q at sample {i} (t = {t[i]:g} s): {one_line}") from None


def keyframe_count(duration: float, fps: float) -> int:
    """Keyframes of a recording of ``duration`` [s] at ``fps`` [1/s]: one
    every 1 / fps from 0 to the end, both included."""
    return int(np.ceil((duration + 1e-9) * fps))


def recording_size(duration: float, fps: float, nodes: int, samples: int, mesh_bytes: int) -> tuple[float, float]:
    """A recording's estimated (memory, page) size [bytes], Meshcat's script
    apart.

    Args:
        duration: The run's length [s].
        fps: Keyframes per second [1/s].
        nodes: Moving nodes (each with its tracks at every keyframe).
        samples: The run's samples (its trace).
        mesh_bytes: The size of the mesh files drawn [bytes].
    """
    keyframes = float(keyframe_count(duration, fps)) * nodes
    memory = keyframes * KEYFRAME_MEMORY_BYTES + samples * SAMPLE_MEMORY_BYTES + mesh_bytes * MESH_MEMORY_FACTOR
    page = keyframes * KEYFRAME_PAGE_BYTES + samples * SAMPLE_PAGE_BYTES + mesh_bytes * MESH_PAGE_FACTOR
    return memory, page


def check_recording_size(duration: float, fps: float, nodes: int, samples: int, mesh_bytes: int) -> None:
    """Refuse a recording that would not fit, before anything is built: in
    memory (:func:`mobman_pin.common.budget.check_memory`) or in
    :data:`MAX_RECORDING_BYTES`; the arguments are :func:`recording_size`'s.

    Raises:
        MemoryBudgetError: It would take more than the memory budget.
        MobmanError: It would be larger than :data:`MAX_RECORDING_BYTES`;
            the message names the highest fps that fits.
    """
    memory, page = recording_size(duration, fps, nodes, samples, mesh_bytes)
    what = (
        f"a recording of {duration:g} s at {fps:g} fps ({keyframe_count(duration, fps)} keyframes of {nodes} "
        "moving nodes)"
    )
    check_memory(what, memory, "lower --fps or animate a shorter run")
    if page > MAX_RECORDING_BYTES:
        fits = next(
            (
                f
                for f in range(int(fps), 0, -1)
                if recording_size(duration, f, nodes, samples, mesh_bytes)[1] <= MAX_RECORDING_BYTES
            ),
            0,
        )
        lower = f"lower --fps (at most {fits} fits) or animate a shorter run" if fits else "animate a shorter run"
        raise MobmanError(
            f"{what} would be about {format_bytes(page)}, more than the "
            f"{format_bytes(MAX_RECORDING_BYTES)} a recording may hold: {lower}"
        )


_CYLINDER_FIX = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)


class Scene:
    """The Meshcat commands that draw a robot and a run.

    Everything is checked before anything is built: the meshes are confined
    (:func:`resolve_mesh`), the run is checked against the robot
    (:func:`check_result`) and the recording's size estimated
    (:func:`check_recording_size`).

    Args:
        robot: The robot to draw (its URDF visuals are read with yourdfpy).
        result: A run to animate, or None for the robot alone.
        fps: Keyframes per second of the animation [1/s].
        speed: Playback speed factor (2.0 plays twice as fast).
        source: The run's name in messages (the file it was read from).

    Attributes:
        start_time: The run's first sample time [s] (the animation's time
            0), or None without a run.
        links: Frame id of every drawn link, by name.
        moving_nodes: Nodes with a transform at every keyframe: the links,
            the disturbance marker and the world.
        undrawn: (mesh name, why) of every mesh that is not drawn: no file
            there, or a format Meshcat does not read (the rest is drawn).
    """

    def __init__(
        self,
        robot: MobileManipulator,
        result: SimulationResult | None = None,
        fps: float = 30.0,
        speed: float = 1.0,
        source: str = "the run",
    ):
        if not (np.isfinite(fps) and 1.0 <= fps <= 240.0):
            raise MobmanError(f"fps = {fps}: must be between 1 and 240 keyframes per second")
        if not (np.isfinite(speed) and SPEED_RANGE[0] <= speed <= SPEED_RANGE[1]):
            raise MobmanError(
                f"speed = {speed}: must be a playback factor from {SPEED_RANGE[0]:g} to {SPEED_RANGE[1]:g}"
            )
        self.mc, self.msgpack = meshcat_modules()
        self.robot = robot
        self.data = robot.create_data()  # the viewer's own
        self.fps = float(fps)
        self.speed = float(speed)
        self.start_time = float(result.t[0]) if result is not None else None
        self.commands: list = []
        urdf = robot.source.yourdfpy()
        # a link's frame by type: a fixed joint may have a link's name (Pinocchio then has both)
        body = pin.FrameType.BODY
        drawn = [link for link in urdf.robot.links if link.visuals and robot.model.existFrame(link.name, body)]
        self.links = {link.name: robot.model.getFrameId(link.name, body) for link in drawn}
        self.moving_nodes = len(self.links) + 1 + len(WORLD_NODES)
        meshes, self.undrawn = _resolve_meshes(drawn, robot.source.path)
        if result is not None:
            check_result(robot, result, source)
            check_recording_size(
                float(result.t[-1] - result.t[0]),
                self.fps,
                self.moving_nodes,
                len(result.t),
                _mesh_bytes(drawn, meshes),
            )
        self._add_robot(urdf, drawn, meshes)
        if result is not None:
            self._add_run(result)

    # the robot, one node per link with visuals
    def _add_robot(self, urdf, links, meshes: dict[str, Path | None]) -> None:
        mc = self.mc
        named = {m.name: m for m in urdf.robot.materials if m.name}
        for link in links:
            for i, visual in enumerate(link.visuals):
                made = _geometry(mc, visual, meshes)
                if made is None:
                    continue
                geometry, scale = made
                material = visual.material
                if material is not None and material.color is None and material.name in named:
                    material = named[material.name]
                color, opacity = _color(material)
                material = mc.geometry.MeshLambertMaterial(color=color, opacity=opacity, transparent=opacity < 1.0)
                path = f"/meshcat/robot/{link.name}/v{i}"
                origin = np.eye(4) if visual.origin is None else np.asarray(visual.origin, float)
                if visual.geometry.cylinder is not None:
                    origin = origin @ _CYLINDER_FIX
                self._send(mc.commands.SetObject(geometry, material, _p(mc, path)))
                self._send(mc.commands.SetTransform(origin @ np.diag([*scale, 1.0]), _p(mc, path)))

    def link_transforms(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """World transform (4x4) of every drawn link at configuration q."""
        model, data = self.robot.model, self.data
        pin.framesForwardKinematics(model, data, q)
        return {name: data.oMf[fid].homogeneous for name, fid in self.links.items()}

    def show(self, q: np.ndarray) -> None:
        """Place the robot at q (static transforms)."""
        for name, matrix in self.link_transforms(q).items():
            self._send(self.mc.commands.SetTransform(matrix, _p(self.mc, f"/meshcat/robot/{name}")))

    # the run: paths, trace, disturbance marker, animation
    def _add_run(self, result: SimulationResult) -> None:
        mc = self.mc
        z = self._trace_height(result)
        self._frame_camera(result)
        self._ground_grid(result)
        if np.all(np.isfinite(result.ee_des[:, :2])):
            self._line("/meshcat/desired_path", result.ee_des, z, DESIRED_COLOR)
        self.show(result.q[0])
        # keyframe n shows the sample nearest to t = n / fps
        times = np.arange(keyframe_count(result.t[-1] - result.t[0], self.fps)) / self.fps
        frames = _nearest(result.t - result.t[0], times)
        animation = mc.animation.Animation(default_framerate=self.fps * self.speed)
        segments = np.array_split(np.arange(len(result.t)), TRACE_SEGMENTS)
        for j, idx in enumerate(segments):
            if len(idx) < 1:
                continue
            span = np.arange(idx[0], min(idx[-1] + 2, len(result.t)))
            path = f"/meshcat/trace/s{j:03d}"
            self._line(path, result.ee[span], z, TRACE_COLOR)
            self._property(path, "visible", False)
            frame_on = int(np.searchsorted(frames, idx[0]))
            with animation.at_frame(_viz(mc, path), 0) as f:
                f.set_property("visible", "boolean", False)
            with animation.at_frame(_viz(mc, path), max(frame_on, 1)) as f:
                f.set_property("visible", "boolean", True)
        marker = "/meshcat/disturbance_marker"
        self._send(
            mc.commands.SetObject(
                mc.geometry.Sphere(0.08),
                mc.geometry.MeshLambertMaterial(color=MARKER_COLOR, opacity=0.8, transparent=True),
                _p(mc, marker),
            )
        )
        magnitude = np.abs(result.d).max(axis=1)
        threshold = 0.5 * magnitude.max() if magnitude.max() > 0 else np.inf
        for n, i in enumerate(frames):
            transforms = self.link_transforms(result.q[i])
            if result.base_pose is not None:  # a MuJoCo run: the free base's height, roll and pitch too
                lift = free_base_correction(result.q[i], result.base_pose[i])
                transforms = {name: lift @ matrix for name, matrix in transforms.items()}
            for name, matrix in transforms.items():
                with animation.at_frame(_viz(mc, f"/meshcat/robot/{name}"), n) as f:
                    f.set_transform(matrix)
            base = transforms[next(iter(transforms))]
            active = bool(magnitude[i] >= threshold)
            with animation.at_frame(_viz(mc, marker), n) as f:
                f.set_transform(_translation(base[:3, 3] + np.array([0, 0, 0.5])))
                f.set_property("visible", "boolean", active)
            follow = _translation(np.array([-result.q[i, 0], -result.q[i, 1], 0.0]))
            for world in WORLD_NODES:  # the world slides under a camera on the robot
                with animation.at_frame(_viz(mc, world), n) as f:
                    f.set_transform(follow)
        self._send(mc.commands.SetAnimation(animation, play=True, repetitions=1))

    def _frame_camera(self, result: SimulationResult) -> None:
        """Put the robot's start at the origin and the camera at a distance
        that shows the robot at full reach and height (the animation keeps it
        there)."""
        start = result.q[0]
        base = np.array([start[0], start[1], 0.0])
        reach = max(np.linalg.norm(m[:3, 3] - base) for m in self.link_transforms(start).values())
        size = CAMERA_MARGIN + 2.0 * float(reach)
        for world in WORLD_NODES:
            self._send(self.mc.commands.SetTransform(_translation(-base), _p(self.mc, world)))
        # the camera lives in Meshcat's y-up "rotated" frame
        # from behind and to the side of the start, so that the ground grid's
        # lines of both directions are seen at an angle (head-on, one set
        # lies along the view and vanishes)
        self._property("/Cameras/default/rotated/<object>", "position", [0.35 * size, 0.55 * size, 0.7 * size])
        self._property("/Axes", "visible", False)
        self._property("/Background", "top_color", [1.0, 1.0, 1.0])
        self._property("/Background", "bottom_color", [0.85, 0.88, 0.92])

    def _ground_grid(self, result: SimulationResult) -> None:
        """Grid lines in x and y, every :data:`GRID_SPACING` over the run's
        base path plus :data:`GRID_MARGIN`, on the ground (z = 0)."""
        mc = self.mc
        self._property("/Grid", "visible", False)
        low = np.floor((result.q[:, :2].min(axis=0) - GRID_MARGIN) / GRID_SPACING) * GRID_SPACING
        high = np.ceil((result.q[:, :2].max(axis=0) + GRID_MARGIN) / GRID_SPACING) * GRID_SPACING
        segments = []
        for x in np.arange(low[0], high[0] + 1e-9, GRID_SPACING):
            segments += [(x, low[1], 0.0), (x, high[1], 0.0)]
        for y in np.arange(low[1], high[1] + 1e-9, GRID_SPACING):
            segments += [(low[0], y, 0.0), (high[0], y, 0.0)]
        points = np.array(segments, dtype=np.float32).T
        self._send(
            mc.commands.SetObject(
                mc.geometry.LineSegments(
                    mc.geometry.PointsGeometry(points), mc.geometry.LineBasicMaterial(color=0xB0B0B0)
                ),
                None,
                _p(mc, "/meshcat/ground_grid"),
            )
        )

    def _trace_height(self, result: SimulationResult) -> float:
        return float(end_effector_position(self.robot, result.q[0], self.data)[2])

    def _line(self, path: str, xyz: np.ndarray, z: float, color: int) -> None:
        """A polyline through the points (N, 2) at height z, or (N, 3) at their own
        heights where finite."""
        mc = self.mc
        heights = xyz[:, 2] if xyz.shape[1] > 2 and np.all(np.isfinite(xyz[:, 2])) else np.full(len(xyz), z)
        points = np.vstack([xyz[:, 0], xyz[:, 1], heights]).astype(np.float32)
        self._send(
            mc.commands.SetObject(
                mc.geometry.Line(
                    mc.geometry.PointsGeometry(points), mc.geometry.LineBasicMaterial(color=color, linewidth=2)
                ),
                None,
                _p(mc, path),
            )
        )

    def _property(self, path: str, key: str, value) -> None:
        self._send(self.mc.commands.SetProperty(key, value, _p(self.mc, path)))

    def _send(self, command) -> None:
        self.commands.append(command)

    def packed(self) -> list[bytes]:
        """Every command as the msgpack bytes Meshcat's viewer reads."""
        return [self.msgpack.packb(c.lower()) for c in self.commands]


def free_base_correction(q: np.ndarray, base_pose: np.ndarray) -> np.ndarray:
    """The world transform (4x4) that moves a link drawn at the planar
    configuration q (B on the ground at q's x, y and heading) to where a free
    base at ``base_pose`` (x, y, z [m], roll, pitch, yaw [rad]) carries it:
    T_free inv(T_planar), so the drawing shows the MuJoCo base's height,
    roll and pitch."""
    x, y, z, roll, pitch, yaw = (float(v) for v in base_pose)
    free = np.eye(4)
    free[:3, :3] = pin.rpy.rpyToMatrix(roll, pitch, yaw)
    free[:3, 3] = x, y, z
    planar = np.eye(4)
    c, s = float(q[2]), float(q[3])  # (cos, sin) of the heading
    planar[:2, :2] = [[c, -s], [s, c]]
    planar[:2, 3] = q[0], q[1]
    return free @ np.linalg.inv(planar)


def _p(mc, path: str):
    return mc.path.Path(tuple(part for part in path.split("/") if part))


def _viz(mc, path: str):
    """What Animation.at_frame needs: an object with a Meshcat ``.path``."""
    return SimpleNamespace(path=_p(mc, path))


def _translation(p: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = p
    return m


def _nearest(t: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Index of the sample of ``t`` (increasing, 2 samples or more) nearest to each of ``times``."""
    i = np.clip(np.searchsorted(t, times), 1, len(t) - 1)
    return np.where(times - t[i - 1] <= t[i] - times, i - 1, i)
