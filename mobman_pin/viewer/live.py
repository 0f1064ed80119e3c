"""Live playback: a Meshcat server on loopback and a client with bounded waits.

The server is Meshcat's ZMQ-websocket bridge, run as a subprocess of this
package (``python -m mobman_pin.viewer._server``) with both of its
sockets bound to 127.0.0.1: the ZMQ socket the scene is sent over and the web
server the browser connects to. (Meshcat's bridge passes no address to its
web server, which then listens on every interface; :class:`_LoopbackBridge`
binds it.) The server exits when its parent does.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time

from .scene import MeshcatUnavailable, Scene, meshcat_modules

#: The only address the live viewer binds.
LOOPBACK: str = "127.0.0.1"

#: How often the server checks that its parent is alive [s].
PARENT_POLL: float = 0.5


class LiveViewer:
    """A Meshcat server on loopback and a client with bounded waits.

    Args:
        port: Web port; None takes the first free one from 7000.
        timeout: Seconds to wait for the server to start or to answer.
    """

    def __init__(self, port: int | None = None, timeout: float = 15.0):
        meshcat_modules()
        import zmq

        if port is not None and not _port_free(port):
            raise MeshcatUnavailable(f"port {port} is already in use; choose another with --port")
        self.timeout = timeout
        cmd = [sys.executable, "-m", "mobman_pin.viewer._server", "--serve", "--parent", str(os.getpid())]
        cmd += [] if port is None else ["--port", str(port)]
        self.process = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
        )
        self.zmq_url, self.web_url = self._read_urls()
        self.socket: zmq.Socket[bytes] | None = zmq.Context.instance().socket(zmq.REQ)
        self.socket.setsockopt(zmq.RCVTIMEO, int(timeout * 1000))
        self.socket.setsockopt(zmq.SNDTIMEO, int(timeout * 1000))
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.connect(self.zmq_url)

    def _read_urls(self) -> tuple[str, str]:
        import queue

        lines: queue.Queue = queue.Queue()

        def pump():
            for line in self.process.stdout:
                lines.put(line)
            lines.put(None)

        threading.Thread(target=pump, daemon=True).start()
        urls: dict[str, str] = {}
        deadline = time.monotonic() + self.timeout
        while len(urls) < 2:
            try:
                line = lines.get(timeout=max(deadline - time.monotonic(), 0.0))
            except queue.Empty:
                self.close()
                raise MeshcatUnavailable(f"the Meshcat server did not start within {self.timeout:g} s") from None
            if line is None:
                self.process.wait(5)
                assert self.process.stderr is not None  # opened with stderr=PIPE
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

        zmq_socket = self.socket
        assert zmq_socket is not None, "the viewer is closed"
        for command, blob in zip(scene.commands, scene.packed()):
            data = command.lower()
            try:
                zmq_socket.send_multipart([data["type"].encode(), data["path"].encode(), blob])
                zmq_socket.recv()
            except zmq.Again as exc:
                raise MeshcatUnavailable(f"the Meshcat server did not answer within {self.timeout:g} s") from exc

    def close(self) -> None:
        zmq_socket = getattr(self, "socket", None)  # None when __init__ failed before it
        if zmq_socket is not None:
            zmq_socket.close(0)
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
            s.bind((LOOPBACK, port))
        except OSError:
            return False
    return True
