"""The loopback meshcat server: meshcat's bridge with its web listener on 127.0.0.1 only.

``python -m exo_ctrl.viz.server`` runs it (meshcat's own ``meshcat-server`` binds its
web server to every interface, which would publish the viewer on the network) and prints
``zmq_url=...`` and ``web_url=...`` lines as ``meshcat-server`` does;
:class:`LoopbackServer` starts that process and reads them, for
``exo_ctrl.viz.ArmViewer(serve=True)``.
"""

from __future__ import annotations

import atexit
import collections
import contextlib
import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from exo_ctrl.exceptions import ViewerError

_SERVER_START_TIMEOUT_S = 30.0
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




# --- the loopback server ------------------------------------------------------


class LoopbackServer:
    """A meshcat server subprocess that listens on 127.0.0.1 only (:func:`main`)."""

    def __init__(self, timeout_s: float = _SERVER_START_TIMEOUT_S) -> None:
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH")
                                    else "")
        self.process = subprocess.Popen(
            [sys.executable, "-u", "-m", "exo_ctrl.viz.server"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, start_new_session=True)
        lines: queue.Queue[str | None] = queue.Queue()
        self.stderr_tail: collections.deque[str] = collections.deque(maxlen=40)

        def pump(stream: Any, sink: Any) -> None:
            for raw in iter(stream.readline, b""):
                sink(raw.decode("utf-8", "replace").strip())
            sink(None)

        # Both pipes are drained for the server's lifetime so that it never blocks on them.
        threading.Thread(target=pump, args=(self.process.stdout, lines.put), daemon=True).start()
        threading.Thread(target=pump, args=(self.process.stderr, self.stderr_tail.append),
                         daemon=True).start()
        urls: dict[str, str] = {}
        deadline = time.monotonic() + timeout_s
        while len(urls) < 2:
            try:
                line = lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                break
            if line is None:
                break
            key, _, value = line.partition("=")
            if key in ("zmq_url", "web_url"):
                urls[key] = value
        if len(urls) < 2:
            self.close()
            err = " | ".join(x for x in self.stderr_tail if x)
            raise ViewerError(f"the meshcat server did not start within {timeout_s:g} s: "
                              f"{err[-2000:] or 'no output'}")
        self.zmq_url = urls["zmq_url"]
        self.web_url = urls["web_url"]
        atexit.register(self.close)

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()



#: The old private name.
_LoopbackServer = LoopbackServer


if __name__ == "__main__":
    sys.exit(main())
