"""Real websocket servers that misbehave on purpose, for the remote-policy tests (loopback only)."""

from __future__ import annotations

import threading
import time

import numpy as np

from dill_cli.remote import protocol as pr


class FaultyServer:
    """An openpi-protocol server on 127.0.0.1 (a free port) whose episodes follow a script.

    ``faults`` maps an episode index (counted from the ``dill/reset`` flags the client sends,
    0-based, across connections) to a fault: ``nan``, ``shape`` (a (4, 6) chunk), ``slow``
    (answers after ``delay`` s), ``drop`` (closes the connection at the episode's second
    request), ``text`` (an error string). Other episodes get zero chunks of ``horizon`` steps.
    """

    def __init__(self, faults: dict[int, str] | None = None, horizon: int = 4, delay: float = 2.0,
                 metadata: object = None):
        from websockets.sync.server import serve

        self.faults, self.horizon, self.delay = dict(faults or {}), horizon, delay
        self.metadata = {"dill_protocol": 1, "action_dim": 7, "replan_every": 2} if metadata is None else metadata
        self.episode, self.requests, self.prompts = -1, 0, []
        self._lock = threading.Lock()
        self._server = serve(self._handle, "127.0.0.1", 0, compression=None, max_size=pr.MAX_MESSAGE_BYTES)
        self.port = self._server.socket.getsockname()[1]
        self.url = f"ws://127.0.0.1:{self.port}"
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)
        self._thread.start()

    def _handle(self, conn) -> None:
        from websockets.exceptions import ConnectionClosed

        try:
            conn.send(self.metadata if isinstance(self.metadata, str) else pr.packb(self.metadata))
            step = 0
            while True:
                obs = pr.unpackb(conn.recv())
                with self._lock:
                    self.requests += 1
                    self.prompts.append(obs.get("prompt"))
                    if obs.get(pr.RESET_KEY):
                        self.episode += 1
                        step = 0
                    fault = self.faults.get(self.episode)
                step += 1
                chunk = np.zeros((self.horizon, 7), np.float32)
                if fault == "nan":
                    chunk[1, 3] = np.nan
                elif fault == "shape":
                    chunk = np.zeros((4, 6), np.float32)
                elif fault == "slow":
                    time.sleep(self.delay)
                elif fault == "drop" and step >= 2:
                    conn.close()
                    return
                elif fault == "text":
                    conn.send("Traceback (most recent call last):\n  boom")
                    continue
                conn.send(pr.packb({"actions": chunk}))
        except ConnectionClosed:
            pass

    def close(self) -> None:
        self._server.shutdown()
        self._thread.join(timeout=10)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on (bound, then released)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
