"""Serve any :class:`~dill_cli.interface.ChunkPolicy` over the openpi websocket protocol (``dill serve``).

One thread per connection, and one policy per connection (``make_policy()`` is called when a
client connects, so a stateful policy never mixes two clients' episodes); inference is
serialised by one lock (the policies share the machine's cores). The server first sends its
metadata, then answers each observation with ``{"actions": (K, 7) float32, "server_timing":
{"infer_ms": ...}}``. A message that does not decode, or that the policy cannot answer, gets a
one-line text reply (openpi's error convention) and the connection stays open; a client that
disconnects mid-request ends its own thread only. Nothing is ever unpickled: messages are
msgpack with numeric numpy arrays only. ``GET /healthz`` answers ``OK`` (openpi's health check).
"""

from __future__ import annotations

import http
import threading
import time
from typing import Any, Callable

import numpy as np

from dill_cli.errors import ConfigError, DillError
from dill_cli.interface import ACTION_DIM, ChunkPolicy, Frame, Observation
from dill_cli.remote import protocol as pr

LOOPBACK = ("127.0.0.1", "localhost", "::1")


def _resized(observation: Observation, size: int) -> Observation:
    """``observation`` with every frame resized to ``size`` x ``size`` (area interpolation)."""
    import cv2

    frames = {}
    for name, f in observation.frames.items():
        if f.rgb.shape[:2] != (size, size):
            rgb = cv2.resize(f.rgb, (size, size), interpolation=cv2.INTER_AREA)
            f = Frame(rgb=rgb, seg=np.zeros((size, size), np.uint8))
        frames[name] = f
    return Observation(frames=frames, proprio=observation.proprio)


class PolicyServer:
    """A websocket policy server on ``host:port`` (port 0: a free one, see :attr:`port`)."""

    def __init__(self, make_policy: Callable[[], ChunkPolicy], metadata: dict[str, Any], host: str = "127.0.0.1",
                 port: int = 8000, resolution: int | None = None, log: Callable[[str], None] | None = None):
        self.make_policy, self.host, self.resolution = make_policy, host, resolution
        self.metadata = {"dill_protocol": pr.PROTOCOL_VERSION, "action_dim": ACTION_DIM, **metadata}
        if resolution:
            self.metadata.setdefault("image_resolution", int(resolution))
        self.log = log or (lambda line: None)
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self.requests = 0
        self.errors = 0
        from websockets.sync.server import serve

        if not 0 <= int(port) <= 65535:
            raise ConfigError(f"--port {port}: must be in 0..65535")
        try:
            self._server = serve(self._handle, host, int(port), compression=None, max_size=pr.MAX_MESSAGE_BYTES,
                                 process_request=self._http)
        except OSError as e:
            raise DillError(f"cannot listen on {host}:{port}: {e.strerror or e}") from None
        self.port = int(self._server.socket.getsockname()[1])

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    # --- lifecycle ----------------------------------------------------------------------------------
    def serve_forever(self) -> None:
        self._server.serve_forever()

    def start(self) -> "PolicyServer":
        """Serve in a background thread (tests, benchmarks); :meth:`shutdown` stops it."""
        self._thread = threading.Thread(target=self._server.serve_forever, name="dill-serve", daemon=True)
        self._thread.start()
        return self

    def shutdown(self) -> None:
        self._server.shutdown()
        if self._thread is not None:
            self._thread.join(timeout=10)

    def __enter__(self) -> "PolicyServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.shutdown()

    # --- one connection -------------------------------------------------------------------------------
    def _http(self, connection, request):
        if request.path == "/healthz":
            return connection.respond(http.HTTPStatus.OK, "OK\n")
        return None

    def _handle(self, conn) -> None:
        from websockets.exceptions import ConnectionClosed

        peer = "%s:%s" % tuple(conn.remote_address[:2]) if conn.remote_address else "?"
        try:
            policy = self.make_policy()
        except Exception as e:  # a plug-in factory that fails: tell this client, keep serving others
            self.log(f"{peer}: cannot build the policy: {pr.one_line(e)}")
            conn.close(code=1011, reason="cannot build the policy"[:120])
            return
        self.log(f"{peer}: connected")
        try:
            conn.send(pr.packb(self.metadata))
            while True:
                message = conn.recv()
                reply = self._answer(policy, message, peer)
                conn.send(reply)
        except ConnectionClosed:
            pass  # the client left (possibly mid-request): nothing to answer
        finally:
            self.log(f"{peer}: disconnected")

    def _answer(self, policy: ChunkPolicy, message: Any, peer: str) -> bytes | str:
        self.requests += 1
        try:
            observation, instruction, reset = pr.decode_observation(pr.unpackb(message))
            if self.resolution:
                observation = _resized(observation, self.resolution)
            with self._lock:
                t0 = time.perf_counter()
                if reset:
                    policy.reset()
                chunk = policy.predict_chunk(observation, instruction)
                infer_ms = (time.perf_counter() - t0) * 1000.0
            chunk = pr.check_chunk(chunk, "the policy's chunk")
            return pr.packb({pr.ACTIONS_KEY: chunk, "server_timing": {"infer_ms": infer_ms}})
        except Exception as e:  # malformed request, or the policy failed on it: one line back, keep serving
            self.errors += 1
            line = f"error: {pr.one_line(e) if isinstance(e, DillError) else type(e).__name__ + ': ' + pr.one_line(e)}"
            self.log(f"{peer}: {line}")
            return line


# --- what `dill serve` serves ----------------------------------------------------------------------------

def checkpoint_server_parts(path: str, device: str = "cpu") -> tuple[Callable[[], ChunkPolicy], dict, int | None]:
    """(make_policy, metadata, resolution) of a ``dill`` checkpoint: the weights are read once and shared."""
    from pathlib import Path

    from dill_cli.errors import DataError

    if not Path(path).is_file():
        raise DataError(f"policy file not found: {path}")
    from dill_cli.inference import LoadedPolicy, read_policy

    model, tokenizer, stats, meta = read_policy(path)
    first = LoadedPolicy(model, tokenizer, stats, meta, device=device)
    horizon = int(getattr(first.model.cfg, "chunk", 0) or 0)

    def make_policy() -> ChunkPolicy:
        return LoadedPolicy(first.model, tokenizer, stats, meta, device=first.device)

    info = {"policy": {k: meta.get(k) for k in ("variant", "stage", "split") if meta.get(k) is not None},
            "replan_every": first.replan_every, "state_dim": int(first.model.cfg.proprio_dim or 0)}
    if horizon:
        info["action_horizon"] = horizon
    return make_policy, info, first.resolution or None


def plugin_server_parts(arg: str) -> tuple[Callable[[], ChunkPolicy], dict, int | None]:
    """(make_policy, metadata, resolution) of a ``py:MODULE:FACTORY`` plug-in (the factory runs per connection)."""
    from dill_cli.remote.plugin import build, load_factory, policy_settings

    factory = load_factory(arg)
    first = build(factory, arg)
    replan, resolution = policy_settings(first, arg)
    info: dict[str, Any] = {"policy": {"plugin": arg}}
    if replan:
        info["replan_every"] = replan
    used = [first]

    def make_policy() -> ChunkPolicy:
        return used.pop() if used else build(factory, arg)

    return make_policy, info, resolution


def run_serve(policy: str, host: str = "127.0.0.1", port: int = 8000, device: str = "cpu",
              log: Callable[[str], None] | None = None, on_ready: Callable[[PolicyServer], None] | None = None) -> None:
    """``dill serve``: serve a checkpoint or a ``py:`` plug-in until interrupted."""
    from dill_cli.remote.plugin import PREFIX

    if not 0 <= int(port) <= 65535:
        raise ConfigError(f"--port {port}: must be in 0..65535")
    if policy.startswith(PREFIX):
        make_policy, info, resolution = plugin_server_parts(policy)
    else:
        make_policy, info, resolution = checkpoint_server_parts(policy, device)
    server = PolicyServer(make_policy, info, host, port, resolution, log)
    if on_ready:
        on_ready(server)
    try:
        server.serve_forever()
    finally:
        server.shutdown()
