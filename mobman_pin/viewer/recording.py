"""A self-contained HTML recording of a run: Meshcat's viewer script and the
scene's commands in one file that plays offline with Meshcat's own animation
controls (play, pause, scrub), no server needed."""

from __future__ import annotations

import base64
import json
from pathlib import Path

from ..model import MobileManipulator
from ..results import SimulationResult, atomic_write
from .scene import Scene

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


