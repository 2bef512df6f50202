"""A meshcat server listening on 127.0.0.1 only: ``python -m exo_ctrl._meshcat_loopback``.

meshcat's own ``meshcat-server`` binds its ZMQ socket to 127.0.0.1 but its web
server (tornado's ``Application.listen(port)`` with no address) to every
interface, which would publish the viewer on the network. This entry point runs
the same bridge with the web listener pinned to the loopback address, and prints
``zmq_url=...`` and ``web_url=...`` lines as ``meshcat-server`` does, so that
:class:`exo_ctrl.viz.ArmViewer` can start it and connect to it.
"""

from __future__ import annotations

import contextlib
import sys
from typing import Any

LOOPBACK = "127.0.0.1"


def main(argv: list[str] | None = None) -> int:
    """Start the loopback-only bridge and serve until killed."""
    del argv
    from meshcat.servers import zmqserver

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        """meshcat's bridge with its web server bound to 127.0.0.1."""

        def make_app(self) -> Any:
            app = super().make_app()
            listen = app.listen

            def listen_loopback(port: int, address: str | None = None, **kwargs: Any) -> Any:
                del address
                return listen(port, address=LOOPBACK, **kwargs)

            app.listen = listen_loopback
            return app

    bridge = LoopbackBridge(host=LOOPBACK)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
