"""The live viewer's server process: ``python -m mobman_pin.viewer._server``.

Meshcat's ZMQ-websocket bridge with both of its sockets on 127.0.0.1 (its
own web server would listen on every interface: :func:`_loopback_bridge_class`
binds it), stopped by SIGTERM, and ended when its parent process is gone.
Started and stopped by :class:`mobman_pin.viewer.live.LiveViewer`.

Its web server answers only requests addressed to it by a loopback name
(:func:`host_allowed`), the viewer's files and its websocket alike, and 403
to any other: a page whose site name was rebound to 127.0.0.1 (DNS
rebinding) sends its own name in Host and cannot read the scene.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import sys
import threading
import time

from .live import LOOPBACK, PARENT_POLL

#: The names a request may give the server by (its Host header, any case).
LOOPBACK_HOSTS: tuple[str, ...] = ("localhost", "127.0.0.1", "[::1]")

#: A Host header: a name (or a bracketed IPv6 address) and an optional port.
_HOST = re.compile(r"(?P<name>\[[0-9A-Fa-f:.]*\]|[^:\[\]]*)(?::(?P<port>[0-9]{1,5}))?")


def host_allowed(host: str, port: int) -> bool:
    """Whether a Host header names this server: one of
    :data:`LOOPBACK_HOSTS` and the server's own port (80 when none is given,
    as a browser does)."""
    match = _HOST.fullmatch(host)
    return match is not None and match["name"].lower() in LOOPBACK_HOSTS and int(match["port"] or 80) == port


def _loopback_bridge_class():
    from meshcat.servers.zmqserver import ZMQWebSocketBridge
    from tornado.routing import Matcher, Rule
    from tornado.web import HTTPError, RequestHandler

    class _Forbidden(RequestHandler):
        def prepare(self):
            raise HTTPError(403)

    class _ForeignHost(Matcher):
        """Matches every request not addressed to the bridge by a loopback name."""

        def __init__(self, bridge):
            self.bridge = bridge

        def match(self, request):
            return None if host_allowed(request.host, self.bridge.fileserver_port) else {}

    class _LoopbackBridge(ZMQWebSocketBridge):
        """Meshcat's bridge with its web server bound to loopback too, and
        refusing requests addressed to another host (403), before any route."""

        def make_app(self):
            app = super().make_app()
            listen = app.listen
            app.listen = lambda port, **kwargs: listen(port, address=LOOPBACK, **kwargs)
            router = app.default_router
            router.rules.insert(0, router.process_rule(Rule(_ForeignHost(self), _Forbidden)))
            return app

    return _LoopbackBridge


def _exit_with_parent(parent: int) -> None:
    """End this process when its parent is gone (killed, not only stopped)."""

    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL)
        os._exit(0)

    threading.Thread(target=watch, daemon=True).start()


def _free_port() -> int:
    """A port free on loopback now (the system's choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind((LOOPBACK, 0))
        return probe.getsockname()[1]


def _serve(port: int | None, parent: int) -> None:
    """Run Meshcat's ZMQ-websocket bridge on 127.0.0.1 (subprocess entry)."""
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    _exit_with_parent(parent)
    try:
        # the ZMQ socket on a port of its own: Meshcat's default search starts
        # at 6000 and would take a web --port of 6000 first
        bridge = _loopback_bridge_class()(zmq_url=f"tcp://{LOOPBACK}:{_free_port()}", host=LOOPBACK, port=port)
    except OSError as exc:
        print(f"cannot listen on {LOOPBACK}:{port}: {exc.strerror}", file=sys.stderr)
        sys.exit(2)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(
        description="Meshcat server on loopback (started by mobman_pin.viewer.live.LiveViewer)"
    )
    parser.add_argument("--serve", action="store_true", required=True)
    parser.add_argument("--port", type=int, default=None)
    parser.add_argument("--parent", type=int, default=os.getppid())
    arguments = parser.parse_args()
    _serve(arguments.port, arguments.parent)
