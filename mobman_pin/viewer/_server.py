"""The live viewer's server process: ``python -m mobman_pin.viewer._server``.

Meshcat's ZMQ-websocket bridge with both of its sockets on 127.0.0.1 (its
own web server would listen on every interface: :func:`_loopback_bridge_class`
binds it), stopped by SIGTERM, and ended when its parent process is gone.
Started and stopped by :class:`mobman_pin.viewer.live.LiveViewer`.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

from .live import LOOPBACK, PARENT_POLL


def _loopback_bridge_class():
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class _LoopbackBridge(ZMQWebSocketBridge):
        """Meshcat's bridge with its web server bound to loopback too."""

        def make_app(self):
            app = super().make_app()
            listen = app.listen
            app.listen = lambda port, **kwargs: listen(port, address=LOOPBACK, **kwargs)
            return app

    return _LoopbackBridge


def _exit_with_parent(parent: int) -> None:
    """End this process when its parent is gone (killed, not only stopped)."""

    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL)
        os._exit(0)

    threading.Thread(target=watch, daemon=True).start()


def _serve(port: int | None, parent: int) -> None:
    """Run Meshcat's ZMQ-websocket bridge on 127.0.0.1 (subprocess entry)."""
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    _exit_with_parent(parent)
    try:
        bridge = _loopback_bridge_class()(host=LOOPBACK, port=port)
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

    parser = argparse.ArgumentParser(description="Meshcat server on loopback (started by mobman_pin.viewer.live.LiveViewer)")
    parser.add_argument("--serve", action="store_true", required=True)
    parser.add_argument("--port", type=int, default=None)
    parser.add_argument("--parent", type=int, default=os.getppid())
    arguments = parser.parse_args()
    _serve(arguments.port, arguments.parent)
