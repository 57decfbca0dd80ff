"""A :class:`~dill_cli.interface.ChunkPolicy` behind an openpi-protocol websocket server.

:class:`RemoteChunkPolicy` connects lazily (on the first request, or the first after a failure),
reads the server's metadata, then sends one observation per chunk and waits for its action
chunk. Every wait is bounded: ``connect_timeout`` for the TCP connection, the websocket
handshake and the metadata; ``response_timeout`` for each answer. Any failure (refused, timed
out, dropped, a text error, a response that is not a (K, 7) chunk of finite numbers) raises
:class:`RemoteError` with one line and drops the connection, so the next episode starts on a
fresh one. One connection per instance: each evaluation worker builds its own.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from dill_cli.errors import DillError
from dill_cli.interface import Observation
from dill_cli.remote import protocol as pr


class RemoteError(DillError):
    """A policy server that cannot be reached or whose answer does not fit (one line)."""


def check_url(url: str) -> str:
    """``url`` if it is ``ws://HOST:PORT[/PATH]`` or ``wss://...``; RemoteError otherwise."""
    from urllib.parse import urlsplit

    try:
        parts = urlsplit(url)
        port = parts.port
    except ValueError as e:
        raise RemoteError(f"bad policy server address {url!r}: {e}") from None
    if parts.scheme not in ("ws", "wss") or not parts.hostname or port is None:
        raise RemoteError(f"bad policy server address {url!r}: expected ws://HOST:PORT")
    return url


class RemoteChunkPolicy:
    """``reset()`` / ``predict_chunk(observation, instruction) -> (K, 7)`` over a websocket."""

    def __init__(self, url: str, connect_timeout: float = 10.0, response_timeout: float = 30.0,
                 primary_camera: str | None = None):
        self.url = check_url(url)
        self.connect_timeout, self.response_timeout = float(connect_timeout), float(response_timeout)
        self.primary_camera = primary_camera
        self.metadata: dict | None = None
        self._ws = None
        self._new_episode = True
        self.round_trip_seconds: list[float] = []  # of each successful request (latency measurements)

    # --- connection ---------------------------------------------------------------------------------------
    def connect(self) -> dict:
        """Open the connection (if not open) and return the server's metadata."""
        if self._ws is not None:
            return self.metadata
        from websockets.exceptions import InvalidHandshake, InvalidURI, WebSocketException
        from websockets.sync.client import connect

        try:
            ws = connect(self.url, open_timeout=self.connect_timeout, close_timeout=1.0,
                         max_size=pr.MAX_MESSAGE_BYTES, compression=None)
        except TimeoutError:
            raise RemoteError(f"{self.url}: no websocket handshake within {self.connect_timeout:g} s") from None
        except (InvalidURI, InvalidHandshake) as e:
            raise RemoteError(f"{self.url}: not an openpi-style websocket server ({pr.one_line(e)})") from None
        except (OSError, WebSocketException) as e:
            raise RemoteError(f"{self.url}: cannot connect ({pr.one_line(e) or type(e).__name__})") from None
        try:
            first = self._recv(ws, self.connect_timeout, "its metadata")
            meta = pr.check_metadata(first if isinstance(first, str) else pr.unpackb(first))
        except pr.ProtocolError as e:
            ws.close()
            raise RemoteError(f"{self.url}: {e}") from None
        except RemoteError:
            ws.close()
            raise
        self._ws, self.metadata = ws, meta
        return meta

    def _recv(self, ws, timeout: float, what: str) -> Any:
        from websockets.exceptions import ConnectionClosed

        try:
            return ws.recv(timeout=timeout)
        except TimeoutError:
            raise RemoteError(f"{self.url}: no {what} within {timeout:g} s") from None
        except ConnectionClosed as e:
            close = e.rcvd or e.sent  # the server's close frame, or ours (e.g. 1009: its message was too big)
            reason = f" (code {close.code}{': ' + close.reason if close.reason else ''})" if close else ""
            who = "the server" if e.rcvd or not e.sent else "this client"
            raise RemoteError(f"{self.url}: {who} closed the connection before receiving {what}{reason}") from None

    def close(self) -> None:
        """Close the connection (the next request opens a new one)."""
        ws, self._ws = self._ws, None
        if ws is not None:
            try:
                ws.close()
            except Exception:  # closing a broken connection: nothing left to do
                pass

    # --- ChunkPolicy -----------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Start a new episode: the next request carries ``dill/reset`` (to servers that read it)."""
        self._new_episode = True

    def predict_chunk(self, observation: Observation, instruction: str) -> np.ndarray:
        from websockets.exceptions import ConnectionClosed

        meta = self.connect()
        reset = self._new_episode if "dill_protocol" in meta else None
        try:
            data = pr.packb(pr.encode_observation(observation, instruction, reset, self.primary_camera))
        except (pr.ProtocolError, TypeError) as e:
            raise RemoteError(f"cannot encode the observation: {pr.one_line(e)}") from None
        t0 = time.perf_counter()
        try:
            try:
                self._ws.send(data)
            except ConnectionClosed:
                raise RemoteError(f"{self.url}: the server closed the connection") from None
            reply = self._recv(self._ws, self.response_timeout, "action chunk")
            try:
                chunk = pr.check_actions(reply if isinstance(reply, str) else pr.unpackb(reply))
            except pr.ProtocolError as e:
                raise RemoteError(f"{self.url}: {e}") from None
        except RemoteError:
            self.close()  # a late or partial answer must never be read as the next request's
            raise
        self.round_trip_seconds.append(time.perf_counter() - t0)
        self._new_episode = False
        return chunk


def probe_server(url: str, connect_timeout: float, wait: float = 0.0) -> dict:
    """The metadata of the server at ``url`` (connects once and closes). A refused connection is
    retried for ``wait`` seconds (a server still loading its checkpoint); RemoteError if none answers."""
    deadline = time.monotonic() + wait
    while True:
        policy = RemoteChunkPolicy(url, connect_timeout=connect_timeout)
        try:
            return policy.connect()
        except RemoteError as e:
            if "cannot connect" not in str(e) or time.monotonic() >= deadline:
                raise
        finally:
            policy.close()
        time.sleep(min(0.5, max(0.0, deadline - time.monotonic())))
