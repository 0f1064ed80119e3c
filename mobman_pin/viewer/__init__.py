"""Meshcat in the browser: the scene of a run (:mod:`.scene`), a
self-contained HTML recording (:mod:`.recording`) and live playback from a
server on loopback (:mod:`.live`). Needs ``meshcat`` (``pip install
'mobman_pin[viz]'``); importing this package does not."""

from .live import LiveViewer
from .recording import html_page, save_html, save_scene
from .scene import MeshcatUnavailable, Scene

__all__ = ["LiveViewer", "MeshcatUnavailable", "Scene", "html_page", "save_html", "save_scene"]
