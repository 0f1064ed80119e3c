"""A self-contained HTML recording of a run: Meshcat's viewer script and the
scene's commands in one file that plays offline with Meshcat's own animation
controls (play, pause, scrub), no server needed.

Every text put into the page is escaped (:func:`html.escape`) and every value
put into a script is JSON that cannot end the script element
(:func:`script_json`): a robot named ``</title><script>...`` shows as text."""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

from ..model.robot import MobileManipulator
from ..results.result import SimulationResult, atomic_write
from .scene import DESIRED_COLOR, MARKER_COLOR, TRACE_COLOR, Scene

#: Characters escaped in JSON put into a script: those that could end the
#: script element or open a comment in it (<, >, &); non-ASCII characters,
#: among them the line terminators U+2028 and U+2029, are escaped by
#: json.dumps itself (ensure_ascii).
_SCRIPT_ESCAPES = {"<": "\\u003c", ">": "\\u003e", "&": "\\u0026"}


def script_json(value) -> str:
    """``value`` as JSON that is safe inside a ``<script>`` element."""
    text = json.dumps(value, ensure_ascii=True)
    for character, escaped in _SCRIPT_ESCAPES.items():
        text = text.replace(character, escaped)
    return text


def html_page(scene: Scene, title: str = "mobman_pin") -> str:
    """One self-contained HTML page: Meshcat's viewer script and the scene."""
    import meshcat

    script = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    js = script.read_text(encoding="utf-8")
    blobs = script_json([base64.b64encode(b).decode("ascii") for b in scene.packed()])
    return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#overlay {{ position: absolute; left: 10px; bottom: 10px; padding: 6px 10px; font: 13px sans-serif;
  background: rgba(255, 255, 255, 0.85); border-radius: 4px; pointer-events: none; }}
#overlay .key {{ display: inline-block; width: 18px; height: 3px; vertical-align: middle; margin-right: 4px; }}
#overlay .key.dot {{ width: 10px; height: 10px; border-radius: 50%; margin: 0 8px 0 4px; }}</style>
</head>
<body>
<div id="meshcat-pane"></div>
{_overlay(scene)}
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
{_clock_script(scene)}
</script>
</body>
</html>
"""


#: The legend of a recorded run: (colour, what it marks).
LEGEND: tuple[tuple[int, str], ...] = (
    (DESIRED_COLOR, "desired end-effector path"),
    (TRACE_COLOR, "end effector's path"),
    (MARKER_COLOR, "disturbance above half its peak (sphere)"),
)


def _overlay(scene: Scene) -> str:
    """The time and the legend, over the view's lower left corner (a run only)."""
    if scene.start_time is None:
        return ""
    keys = "".join(
        f'<div><span class="key{" dot" if color == MARKER_COLOR else ""}" style="background: #{color:06x}"></span>'
        f"{html.escape(text)}</div>"
        for color, text in LEGEND
    )
    return f'<div id="overlay"><div id="clock">t = {scene.start_time:.2f} s</div>{keys}</div>'


def _clock_script(scene: Scene) -> str:
    """Script that shows the simulated time of the frame on screen: Meshcat's
    animation time [s of playback] times the playback speed, from the run's
    first sample."""
    if scene.start_time is None:
        return ""
    return (
        f"var start = {script_json(scene.start_time)}, speed = {script_json(scene.speed)};\n"
        "setInterval(function () {\n"
        "  var t = start + viewer.animator.time * speed;\n"
        '  document.getElementById("clock").textContent = "t = " + t.toFixed(2) + " s";\n'
        "}, 100);"
    )


def save_scene(scene: Scene, path: str | Path) -> Path:
    """Write a scene as a self-contained HTML recording (atomically), titled
    with the robot's name.

    Returns:
        The path written.
    """
    page = html_page(scene, title=f"mobman_pin: {scene.robot.model.name}")
    atomic_write(Path(path), lambda handle: handle.write(page), binary=False)
    return Path(path)


def save_html(
    robot: MobileManipulator, result: SimulationResult, path: str | Path, fps: float = 30.0, speed: float = 1.0
) -> Path:
    """Write a self-contained HTML recording of ``result`` (atomically).

    Returns:
        The path written.
    """
    return save_scene(Scene(robot, result, fps=fps, speed=speed), path)
