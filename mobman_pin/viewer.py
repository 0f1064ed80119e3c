"""Meshcat in the browser: live playback and self-contained HTML recordings.

The scene is described once as a list of Meshcat commands (the robot drawn
from its URDF's visual geometry, one node per link; the desired end-effector
path; the actual trace, revealed as the run goes; a marker that lights up
while a disturbance acts), and an animation clip with one position and
quaternion track per moving link. Two sinks take those commands:

- :func:`save_html` packs them with Meshcat's viewer script into one HTML
  file that plays offline with Meshcat's own animation controls (play,
  pause, scrub), no server needed;
- :class:`LiveViewer` sends them to a Meshcat server on loopback, started by
  this module (``python -m mobman_pin.viewer --port P``), with bounded waits.

Needs ``meshcat`` (``pip install 'mobman_pin[viz]'``).
"""

from __future__ import annotations

import base64
import json
import socket
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin

from .exceptions import MobmanError
from .model import MobileManipulator
from .results import SimulationResult, atomic_write
from .urdf_io import example_robot_data_dir

#: Trace segments revealed one after the other during playback.
TRACE_SEGMENTS: int = 120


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
        model, data = self.robot.model, self.robot.data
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
        if np.all(np.isfinite(result.ee_des)):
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
        self._send(mc.commands.SetAnimation(animation, play=True, repetitions=1))

    def _frame_camera(self, result: SimulationResult) -> None:
        """Centre the scene on the run and back the camera off to see all of it."""
        xy = np.vstack([result.ee, result.q[:, :2]] + ([result.ee_des] if np.all(np.isfinite(result.ee_des)) else []))
        low, high = xy.min(axis=0), xy.max(axis=0)
        centre, size = 0.5 * (low + high), float(np.max(high - low)) + 1.0
        self._send(self.mc.commands.SetTransform(_translation(np.array([-centre[0], -centre[1], 0.0])),
                                                 _p(self.mc, "/meshcat")))
        # the camera lives in Meshcat's y-up "rotated" frame
        self._property("/Cameras/default/rotated/<object>", "position", [0.0, 0.55 * size, 0.75 * size])
        self._property("/Axes", "visible", False)
        self._property("/Background", "top_color", [1.0, 1.0, 1.0])
        self._property("/Background", "bottom_color", [0.85, 0.88, 0.92])

    def _trace_height(self, result: SimulationResult) -> float:
        q = result.q[0]
        pin.framesForwardKinematics(self.robot.model, self.robot.data, q)
        return float(self.robot.data.oMf[self.robot.end_effector_id].translation[2])

    def _line(self, path: str, xy: np.ndarray, z: float, color: int) -> None:
        mc = self.mc
        points = np.vstack([xy[:, 0], xy[:, 1], np.full(len(xy), z)]).astype(np.float32)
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


# ---------------------------------------------------------------- HTML file
def html_page(scene: Scene, title: str = "mobman_pin") -> str:
    """One self-contained HTML page: Meshcat's viewer script and the scene."""
    import meshcat

    script = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    js = script.read_text(encoding="utf-8")
    blobs = json.dumps([base64.b64encode(b).decode("ascii") for b in scene.packed()])
    return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>{js}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var commands = {blobs};
for (var i = 0; i < commands.length; i++) {{
  var raw = atob(commands[i]);
  var bytes = new Uint8Array(raw.length);
  for (var j = 0; j < raw.length; j++) bytes[j] = raw.charCodeAt(j);
  viewer.handle_command_bytearray(bytes);
}}
</script>
</body>
</html>
"""


def save_html(robot: MobileManipulator, result: SimulationResult, path: str | Path,
              fps: float = 30.0, speed: float = 1.0) -> Path:
    """Write a self-contained HTML recording of ``result`` (atomically).

    Returns:
        The path written.
    """
    scene = Scene(robot, result, fps=fps, speed=speed)
    page = html_page(scene, title=f"mobman_pin: {robot.model.name}")
    atomic_write(Path(path), lambda handle: handle.write(page), binary=False)
    return Path(path)


# ------------------------------------------------------------- live server
class LiveViewer:
    """A Meshcat server on loopback and a client with bounded waits.

    Args:
        port: Web port; None takes the first free one from 7000.
        timeout: Seconds to wait for the server to start or to answer.
    """

    def __init__(self, port: int | None = None, timeout: float = 15.0):
        _meshcat()
        import zmq

        if port is not None and not _port_free(port):
            raise MeshcatUnavailable(f"port {port} is already in use; choose another with --port")
        self.timeout = timeout
        cmd = [sys.executable, "-m", "mobman_pin.viewer", "--serve"] + ([] if port is None else ["--port", str(port)])
        self.process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                        start_new_session=True)
        self.zmq_url, self.web_url = self._read_urls()
        self.socket = zmq.Context.instance().socket(zmq.REQ)
        self.socket.setsockopt(zmq.RCVTIMEO, int(timeout * 1000))
        self.socket.setsockopt(zmq.SNDTIMEO, int(timeout * 1000))
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.connect(self.zmq_url)

    def _read_urls(self) -> tuple[str, str]:
        import queue
        import threading

        lines: queue.Queue = queue.Queue()

        def pump():
            for line in self.process.stdout:
                lines.put(line)
            lines.put(None)

        threading.Thread(target=pump, daemon=True).start()
        urls, deadline = {}, time.monotonic() + self.timeout
        while len(urls) < 2:
            try:
                line = lines.get(timeout=max(deadline - time.monotonic(), 0.0))
            except queue.Empty:
                self.close()
                raise MeshcatUnavailable(f"the Meshcat server did not start within {self.timeout:g} s") from None
            if line is None:
                self.process.wait(5)
                error = self.process.stderr.read().strip().splitlines()
                self.close()
                raise MeshcatUnavailable(f"the Meshcat server exited: {error[-1] if error else 'no message'}")
            key, _, value = line.strip().partition("=")
            if key in ("zmq_url", "web_url"):
                urls[key] = value
        return urls["zmq_url"], urls["web_url"]

    def send_scene(self, scene: Scene) -> None:
        """Send every command of the scene; raises if the server stops answering."""
        import zmq

        for command, blob in zip(scene.commands, scene.packed()):
            data = command.lower()
            try:
                self.socket.send_multipart([data["type"].encode(), data["path"].encode(), blob])
                self.socket.recv()
            except zmq.Again as exc:
                raise MeshcatUnavailable(f"the Meshcat server did not answer within {self.timeout:g} s") from exc

    def close(self) -> None:
        if getattr(self, "socket", None) is not None:
            self.socket.close(0)
            self.socket = None
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(5)
            except subprocess.TimeoutExpired:
                self.process.kill()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _port_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _serve(port: int | None) -> None:
    """Run Meshcat's ZMQ-websocket bridge on 127.0.0.1 (subprocess entry)."""
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    try:
        bridge = ZMQWebSocketBridge(host="127.0.0.1", port=port)
    except OSError as exc:
        print(f"cannot listen on 127.0.0.1:{port}: {exc.strerror}", file=sys.stderr)
        sys.exit(2)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


# ----------------------------------------------------------------- command
def animate_command(args) -> int:
    """``mobman animate``: simulate or load a run, then record or serve it."""
    from .experiment import load_robot, run
    from .scenario import load_scenario, paper_scenario

    if args.result:
        result = SimulationResult.load(args.result)
        scenario = result.metadata.get("scenario")
        if not scenario:
            raise MobmanError(f"{args.result} holds no scenario to rebuild the robot from")
    else:
        source = Path(args.scenario)
        path = source if source.suffix == ".toml" or source.exists() else paper_scenario(args.scenario)
        scenario = load_scenario(path, args.set)
        result = run(scenario)
    robot = load_robot(scenario["robot"])
    if args.html:
        out = save_html(robot, result, args.html, fps=args.fps, speed=args.speed)
        print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB, {len(result.t)} samples)")
        return 0
    scene = Scene(robot, result, fps=args.fps, speed=args.speed)
    with LiveViewer(args.port) as live:
        live.send_scene(scene)
        print(f"Meshcat: open {live.web_url} (serving on loopback; Ctrl-C to stop)", flush=True)
        if args.no_browser_wait:
            return 0
        try:
            while live.process.poll() is None:
                time.sleep(0.5)
        except KeyboardInterrupt:
            print("stopped")
    return 0


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="Meshcat server on loopback (used by mobman animate)")
    parser.add_argument("--serve", action="store_true", required=True)
    parser.add_argument("--port", type=int, default=None)
    _serve(parser.parse_args().port)
