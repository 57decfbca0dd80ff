"""Real websocket servers that misbehave on purpose, for the remote-policy tests (loopback only)."""

from __future__ import annotations

import threading
import time

import numpy as np

from dill_cli.remote import protocol as pr


class _ThreadedServer:
    """A websocket server running in a thread (``self._server``, ``self._thread``), closed on exit."""

    def close(self) -> None:
        self._server.shutdown()
        self._thread.join(timeout=10)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class FaultyServer(_ThreadedServer):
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


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on (bound, then released)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class OpenpiStyleServer(_ThreadedServer):
    """openpi's ``WebsocketPolicyServer`` handler, transcribed: openpi's own msgpack_numpy packer,
    metadata first (``{}`` here, as many openpi servers send), then ``infer(obs)`` per message with
    ``server_timing`` added. ``infer`` is LIBERO-like and strict: it reads exactly the openpi LIBERO
    keys and fails on any other key (so a client that sends extras is caught)."""

    KEYS = {"observation/image", "observation/images/main", "observation/state", "prompt"}

    def __init__(self, horizon: int = 10):
        from openpi_client import msgpack_numpy
        from websockets.sync.server import serve

        self.horizon, self.calls, self.shapes = horizon, 0, set()
        self._packer = msgpack_numpy.Packer()
        self._unpackb = msgpack_numpy.unpackb
        self._server = serve(self._handler, "127.0.0.1", 0, compression=None, max_size=None)
        self.url = f"ws://127.0.0.1:{self._server.socket.getsockname()[1]}"
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)
        self._thread.start()

    def infer(self, obs: dict) -> dict:
        extra = set(obs) - self.KEYS
        if extra:
            raise KeyError(f"unexpected keys {sorted(extra)}")
        self.calls += 1
        self.shapes.add((obs["observation/image"].shape, obs["observation/state"].shape, type(obs["prompt"])))
        return {"actions": np.zeros((self.horizon, 7), np.float64)}

    def _handler(self, websocket) -> None:
        import traceback

        from websockets.exceptions import ConnectionClosed

        websocket.send(self._packer.pack({}))
        while True:
            try:
                obs = self._unpackb(websocket.recv())
                t0 = time.monotonic()
                action = self.infer(obs)
                action["server_timing"] = {"infer_ms": (time.monotonic() - t0) * 1000}
                websocket.send(self._packer.pack(action))
            except ConnectionClosed:
                break
            except Exception:
                websocket.send(traceback.format_exc())
                websocket.close(code=1011, reason="Internal server error. Traceback included in previous frame.")
                break

