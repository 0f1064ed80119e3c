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

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin

from ..exceptions import MobmanError
from ..model import MobileManipulator
from ..results import SimulationResult
from ..urdf_io import example_robot_data_dir

#: Trace segments revealed one after the other during playback.
TRACE_SEGMENTS: int = 120

#: Camera framing: the view spans twice the robot's reach plus this margin [m].
CAMERA_MARGIN: float = 0.3


class MeshcatUnavailable(MobmanError):
    """Meshcat is not installed, or its server cannot be started."""


def _meshcat():
    try:
        import meshcat.animation
        import meshcat.commands
        import meshcat.geometry
        import umsgpack
    except ImportError as exc:
        raise MeshcatUnavailable(
            f"visualisation needs meshcat ({exc}): pip install 'mobman_pin[viz]'"
        ) from exc
    return meshcat, umsgpack


# --------------------------------------------------------------------- scene
def _color(material, default=(0.7, 0.7, 0.7, 1.0)) -> tuple[int, float]:
    rgba = default
    if material is not None and material.color is not None and material.color.rgba is not None:
        rgba = tuple(material.color.rgba)
    r, g, b = (int(round(255 * c)) for c in rgba[:3])
    return (r << 16) + (g << 8) + b, float(rgba[3])


def _resolve_mesh(filename: str, urdf_path: Path) -> Path:
    """The file a URDF mesh name refers to (package://, file:// or relative)."""
    if filename.startswith("package://"):
        # package://<package>/<rest>: the package is example-robot-data itself
        # (share/example-robot-data) or one of its robots (robots/<package>)
        package, _, rest = filename[len("package://"):].partition("/")
        robots = example_robot_data_dir()
        for root in (robots.parent.parent, robots, urdf_path.parent.parent):
            if (root / package / rest).is_file():
                return root / package / rest
        return robots / package / rest
    if filename.startswith("file://"):
        return Path(filename[len("file://"):])
    path = Path(filename)
    return path if path.is_absolute() else urdf_path.parent / path


def _geometry(mc, visual, urdf_path: Path):
    """(meshcat geometry, scale (3,)) of one URDF visual, or None if unsupported."""
    g = visual.geometry
    if g.box is not None:
        return mc.geometry.Box(list(g.box.size)), np.ones(3)
    if g.cylinder is not None:
        # Meshcat cylinders run along y, URDF cylinders along z
        return mc.geometry.Cylinder(g.cylinder.length, g.cylinder.radius), np.ones(3)
    if g.sphere is not None:
        return mc.geometry.Sphere(g.sphere.radius), np.ones(3)
    if g.mesh is not None:
        path = _resolve_mesh(g.mesh.filename, urdf_path)
        scale = np.ones(3) if g.mesh.scale is None else np.broadcast_to(np.asarray(g.mesh.scale, float), (3,))
        suffix = path.suffix.lower()
        loaders = {".stl": mc.geometry.StlMeshGeometry, ".dae": mc.geometry.DaeMeshGeometry,
                   ".obj": mc.geometry.ObjMeshGeometry}
        if suffix in loaders and path.is_file():
            return loaders[suffix].from_file(str(path)), scale
    return None


_CYLINDER_FIX = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)


class Scene:
    """The Meshcat commands that draw a robot and a run.

    Args:
        robot: The robot to draw (its URDF visuals are read with yourdfpy).
        result: A run to animate, or None for the robot alone.
        fps: Keyframes per second of the animation [1/s].
        speed: Playback speed factor (2.0 plays twice as fast).
    """

    def __init__(self, robot: MobileManipulator, result: SimulationResult | None = None,
                 fps: float = 30.0, speed: float = 1.0):
        if not (np.isfinite(fps) and 1.0 <= fps <= 240.0):
            raise MobmanError(f"fps = {fps}: must be between 1 and 240 keyframes per second")
        if not (np.isfinite(speed) and speed > 0):
            raise MobmanError(f"speed = {speed}: must be positive")
        self.mc, self.msgpack = _meshcat()
        self.robot = robot
        self.data = robot.create_data()  # the viewer's own
        self.fps = float(fps)
        self.speed = float(speed)
        self.commands: list = []
        self.links = self._add_robot()
        if result is not None:
            self._add_run(result)

    # the robot, one node per link with visuals
    def _add_robot(self) -> dict[str, int]:
        mc, robot = self.mc, self.robot
        urdf = robot.source.yourdfpy()
        named = {m.name: m for m in urdf.robot.materials if m.name}
        links = {}
        for link in urdf.robot.links:
            if not link.visuals or not robot.model.existFrame(link.name):
                continue
            for i, visual in enumerate(link.visuals):
                made = _geometry(mc, visual, robot.source.path)
                if made is None:
                    continue
                geometry, scale = made
                material = visual.material
                if material is not None and material.color is None and material.name in named:
                    material = named[material.name]
                color, opacity = _color(material)
                material = mc.geometry.MeshLambertMaterial(color=color, opacity=opacity,
                                                           transparent=opacity < 1.0)
                path = f"/meshcat/robot/{link.name}/v{i}"
                origin = np.eye(4) if visual.origin is None else np.asarray(visual.origin, float)
                if visual.geometry.cylinder is not None:
                    origin = origin @ _CYLINDER_FIX
                self._send(mc.commands.SetObject(geometry, material, _p(mc, path)))
                self._send(mc.commands.SetTransform(origin @ np.diag([*scale, 1.0]), _p(mc, path)))
            links[link.name] = robot.model.getFrameId(link.name)
        return links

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
        if np.all(np.isfinite(result.ee_des[:, :2])):
            self._line("/meshcat/desired_path", result.ee_des, z, 0x222222)
        self.show(result.q[0])
        # keyframe n shows the sample nearest to t = n / fps
        times = np.arange(0.0, result.t[-1] - result.t[0] + 1e-9, 1.0 / self.fps)
        frames = np.minimum(np.round(times / _period(result)).astype(int), len(result.t) - 1)
        animation = mc.animation.Animation(default_framerate=self.fps * self.speed)
        segments = np.array_split(np.arange(len(result.t)), TRACE_SEGMENTS)
        for j, idx in enumerate(segments):
            if len(idx) < 1:
                continue
            span = np.arange(idx[0], min(idx[-1] + 2, len(result.t)))
            path = f"/meshcat/trace/s{j:03d}"
            self._line(path, result.ee[span], z, 0xd62728)
            self._property(path, "visible", False)
            frame_on = int(np.searchsorted(frames, idx[0]))
            with animation.at_frame(_viz(mc, path), 0) as f:
                f.set_property("visible", "boolean", False)
            with animation.at_frame(_viz(mc, path), max(frame_on, 1)) as f:
                f.set_property("visible", "boolean", True)
        marker = "/meshcat/disturbance_marker"
        self._send(mc.commands.SetObject(mc.geometry.Sphere(0.08),
                                         mc.geometry.MeshLambertMaterial(color=0xffcc00, opacity=0.8, transparent=True),
                                         _p(mc, marker)))
        magnitude = np.abs(result.d).max(axis=1)
        threshold = 0.5 * magnitude.max() if magnitude.max() > 0 else np.inf
        for n, i in enumerate(frames):
            transforms = self.link_transforms(result.q[i])
            for name, matrix in transforms.items():
                with animation.at_frame(_viz(mc, f"/meshcat/robot/{name}"), n) as f:
                    f.set_transform(matrix)
            base = transforms[next(iter(transforms))]
            active = bool(magnitude[i] >= threshold)
            with animation.at_frame(_viz(mc, marker), n) as f:
                f.set_transform(_translation(base[:3, 3] + np.array([0, 0, 0.5])))
                f.set_property("visible", "boolean", active)
            follow = _translation(np.array([-result.q[i, 0], -result.q[i, 1], 0.0]))
            for world in ("/meshcat", "/Grid"):  # the world slides under a camera on the robot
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
        for world in ("/meshcat", "/Grid"):
            self._send(self.mc.commands.SetTransform(_translation(-base), _p(self.mc, world)))
        # the camera lives in Meshcat's y-up "rotated" frame
        self._property("/Cameras/default/rotated/<object>", "position", [0.0, 0.55 * size, 0.75 * size])
        self._property("/Axes", "visible", False)
        self._property("/Background", "top_color", [1.0, 1.0, 1.0])
        self._property("/Background", "bottom_color", [0.85, 0.88, 0.92])

    def _trace_height(self, result: SimulationResult) -> float:
        return float(self.robot.end_effector_position(result.q[0], self.data)[2])

    def _line(self, path: str, xyz: np.ndarray, z: float, color: int) -> None:
        """A polyline through the points (N, 2) at height z, or (N, 3) at their own
        heights where finite."""
        mc = self.mc
        heights = xyz[:, 2] if xyz.shape[1] > 2 and np.all(np.isfinite(xyz[:, 2])) else np.full(len(xyz), z)
        points = np.vstack([xyz[:, 0], xyz[:, 1], heights]).astype(np.float32)
        self._send(mc.commands.SetObject(
            mc.geometry.Line(mc.geometry.PointsGeometry(points), mc.geometry.LineBasicMaterial(color=color, linewidth=2)),
            None, _p(mc, path)))

    def _property(self, path: str, key: str, value) -> None:
        self._send(self.mc.commands.SetProperty(key, value, _p(self.mc, path)))

    def _send(self, command) -> None:
        self.commands.append(command)

    def packed(self) -> list[bytes]:
        """Every command as the msgpack bytes Meshcat's viewer reads."""
        return [self.msgpack.packb(c.lower()) for c in self.commands]


def _p(mc, path: str):
    return mc.path.Path(tuple(part for part in path.split("/") if part))


def _viz(mc, path: str):
    """What Animation.at_frame needs: an object with a Meshcat ``.path``."""
    return SimpleNamespace(path=_p(mc, path))


def _translation(p: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = p
    return m


def _period(result: SimulationResult) -> float:
    return float(result.t[1] - result.t[0]) if len(result.t) > 1 else 1.0


