"""The openpi websocket policy protocol as ``dill`` speaks it (protocol version 1).

Transport (openpi's ``WebsocketPolicyServer`` / ``WebsocketClientPolicy``): one websocket per
client; the server first sends its **metadata** (a msgpack-numpy map), then answers every binary
message holding an **observation** map with one binary message holding an **action** map. A
text message from the server is an error report (openpi's convention) and fails the request.

Serialisation is msgpack with openpi's numpy extension (``{b"__ndarray__": True, b"data": bytes,
b"dtype": str, b"shape": list}``; ``{b"__npgeneric__": ...}`` for numpy scalars). Decoding accepts
numeric and boolean dtypes only, checks that the buffer fits the shape and never unpickles.

Observation (client -> server), every key optional except ``prompt``:

=============================  ===================  ==========================================
key                            value                meaning
=============================  ===================  ==========================================
``observation/image``          uint8 (H, W, 3)      the primary camera (``main`` in the suite)
``observation/images/<cam>``   uint8 (H, W, 3)      every camera by name (``main`` in the suite)
``observation/state``          float32 (P,)         proprioception (the suite: P = 15)
``prompt``                     str                  the language instruction
``dill/reset``                 bool                 True on an episode's first request; sent only
                                                    to servers whose metadata has ``dill_protocol``
=============================  ===================  ==========================================

Action (server -> client): ``{"actions": float (K, 7)}``, K >= 1 steps of the common action
``[dx, dy, dz, rx, ry, rz, gripper]`` (metres and axis-angle radians, world frame, per control
step (10 Hz in the suite); gripper -1 open .. 1 closed). Extra keys (``server_timing``, ...) are ignored.

Metadata (server -> client, first message): any map. Keys that ``dill`` reads when present:
``dill_protocol`` (int, the version), ``action_dim`` (must be 7), ``action_horizon`` (K),
``replan_every`` (actions executed per chunk), ``image_resolution`` (the square image size the
policy wants), ``state_dim``.
"""

from __future__ import annotations

import math
from typing import Any

import msgpack
import numpy as np

from dill_cli.errors import DillError
from dill_cli.interface import ACTION_DIM, Frame, Observation

#: version of the observation/action/metadata conventions above (``dill_protocol`` in metadata)
PROTOCOL_VERSION = 1
IMAGE_KEY = "observation/image"
IMAGES_PREFIX = "observation/images/"
WRIST_IMAGE_KEY = "observation/wrist_image"
STATE_KEY = "observation/state"
PROMPT_KEY = "prompt"
RESET_KEY = "dill/reset"
ACTIONS_KEY = "actions"
ACTION_NAMES = ("dx", "dy", "dz", "rx", "ry", "rz", "gripper")
#: the largest message either side accepts (a 512x512 RGB image is 0.8 MB)
MAX_MESSAGE_BYTES = 32 * 2**20
_ALLOWED_KINDS = "biuf"  # bool, int, uint, float: never object, void (structured) or strings


class ProtocolError(DillError):
    """A message that does not fit the protocol (one line, says what was expected)."""


# --- msgpack-numpy (openpi's wire format) -------------------------------------------------------------

def _pack_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind not in _ALLOWED_KINDS:
            raise TypeError(f"cannot send an array of dtype {obj.dtype}")
        obj = np.ascontiguousarray(obj)
        return {b"__ndarray__": True, b"data": obj.tobytes(), b"dtype": obj.dtype.str, b"shape": list(obj.shape)}
    if isinstance(obj, np.generic):
        if obj.dtype.kind not in _ALLOWED_KINDS:
            raise TypeError(f"cannot send a scalar of dtype {obj.dtype}")
        return {b"__npgeneric__": True, b"data": obj.item(), b"dtype": obj.dtype.str}
    if isinstance(obj, tuple):
        return list(obj)
    raise TypeError(f"cannot send a {type(obj).__name__}")


def _field(obj: dict, name: str) -> Any:
    return obj[name.encode()] if name.encode() in obj else obj.get(name)


def _unpack_hook(obj: dict) -> Any:
    if _field(obj, "__ndarray__") is True:
        data, dtype, shape = _field(obj, "data"), _dtype(_field(obj, "dtype")), _field(obj, "shape")
        if not isinstance(data, bytes) or not isinstance(shape, (list, tuple)) or \
                not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape):
            raise ValueError("malformed array")
        if math.prod(shape) * dtype.itemsize != len(data):
            raise ValueError(f"array data of {len(data)} bytes does not fit shape {list(shape)} of {dtype}")
        return np.frombuffer(data, dtype=dtype).reshape(shape)
    if _field(obj, "__npgeneric__") is True:
        value = _field(obj, "data")
        if isinstance(value, (bytes, str, list, dict)) or value is None:
            raise ValueError("malformed numpy scalar")
        return _dtype(_field(obj, "dtype")).type(value)
    return obj


def _dtype(name: Any) -> np.dtype:
    if isinstance(name, bytes):
        name = name.decode("ascii", "replace")
    if not isinstance(name, str) or len(name) > 8:
        raise ValueError(f"bad dtype {name!r}")
    try:
        dtype = np.dtype(name)
    except TypeError:
        raise ValueError(f"bad dtype {name!r}") from None
    if dtype.kind not in _ALLOWED_KINDS:
        raise ValueError(f"dtype {name!r} not allowed (numbers and booleans only)")
    return dtype


def packb(obj: Any) -> bytes:
    """msgpack bytes of ``obj`` (maps, lists, str, numbers, numpy arrays and scalars)."""
    return msgpack.packb(obj, default=_pack_default, use_bin_type=True)


def unpackb(data: bytes) -> Any:
    """The value of msgpack-numpy ``data``; :class:`ProtocolError` for anything malformed."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ProtocolError(f"expected a binary msgpack message, got {type(data).__name__}")
    try:
        if len(data) > MAX_MESSAGE_BYTES:
            raise ValueError(f"{len(data)} bytes, more than {MAX_MESSAGE_BYTES}")
        return msgpack.unpackb(data, object_hook=_unpack_hook, raw=False, strict_map_key=False)
    except Exception as e:  # msgpack raises several types (ExtraData, FormatError, ValueError, ...)
        raise ProtocolError(f"undecodable message ({type(e).__name__}: {_first_line(e)})") from None


def _first_line(e: BaseException | str, limit: int = 200) -> str:
    text = str(e).strip().splitlines()
    return (text[0] if text else type(e).__name__ if isinstance(e, BaseException) else "")[:limit]


one_line = _first_line


# --- client side: observation out, metadata and actions in ---------------------------------------------

def encode_observation(observation: Observation, instruction: str, reset: bool | None = None,
                       primary: str | None = None) -> dict:
    """The observation map of one request (see the module docstring); no privileged state, no
    segmentation. ``primary`` names the camera sent as ``observation/image`` (default: the first)."""
    if not observation.frames:
        raise ProtocolError("the observation has no camera frame")
    names = list(observation.frames)
    first = primary if primary in observation.frames else names[0]
    msg: dict[str, Any] = {IMAGE_KEY: np.ascontiguousarray(observation.frames[first].rgb, dtype=np.uint8)}
    for name in names:
        msg[IMAGES_PREFIX + name] = np.ascontiguousarray(observation.frames[name].rgb, dtype=np.uint8)
    msg[STATE_KEY] = np.asarray(observation.proprio, dtype=np.float32).reshape(-1)
    msg[PROMPT_KEY] = str(instruction)
    if reset is not None:
        msg[RESET_KEY] = bool(reset)
    return msg


def _positive_int(meta: dict, key: str, low: int = 1) -> int | None:
    v = meta.get(key)
    if v is None:
        return None
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise ProtocolError(f"server metadata: {key}={v!r} is not an integer >= {low}")
    return int(v)


def check_metadata(meta: Any) -> dict:
    """The server's metadata map, checked where it says something ``dill`` relies on."""
    if isinstance(meta, str):
        raise ProtocolError(f"server sent an error instead of its metadata: {_first_line(meta)}")
    if not isinstance(meta, dict):
        raise ProtocolError(f"server metadata is a {type(meta).__name__}, expected a map")
    version = _positive_int(meta, "dill_protocol")
    if version is not None and version > PROTOCOL_VERSION:
        raise ProtocolError(f"server speaks dill protocol {version}; this client knows up to {PROTOCOL_VERSION}")
    dim = _positive_int(meta, "action_dim")
    if dim is not None and dim != ACTION_DIM:
        raise ProtocolError(f"server metadata: action_dim={dim}, expected {ACTION_DIM} "
                            f"[{', '.join(ACTION_NAMES)}]")
    for key in ("action_horizon", "replan_every", "state_dim"):
        _positive_int(meta, key, 0 if key == "state_dim" else 1)
    _positive_int(meta, "image_resolution", 16)
    return meta


def check_actions(response: Any, expected_horizon: int | None = None) -> np.ndarray:
    """The (K, 7) float32 chunk of a server response; :class:`ProtocolError` when it does not fit."""
    if isinstance(response, str):
        raise ProtocolError(f"server error: {_first_line(response)}")
    if not isinstance(response, dict):
        raise ProtocolError(f"response is a {type(response).__name__}, expected a map with '{ACTIONS_KEY}'")
    if ACTIONS_KEY not in response:
        raise ProtocolError(f"response has no '{ACTIONS_KEY}' (keys: {', '.join(sorted(map(str, response)))})")
    return check_chunk(response[ACTIONS_KEY], "response 'actions'")


def check_chunk(actions: Any, what: str = "chunk") -> np.ndarray:
    """``actions`` as a (K, 7) float32 array of finite numbers (a single (7,) action is a chunk of one)."""
    try:
        a = np.asarray(actions)
    except Exception:
        raise ProtocolError(f"{what} is not an array") from None
    if a.dtype.kind not in "iuf":
        raise ProtocolError(f"{what} has dtype {a.dtype}, expected float")
    if a.ndim == 1 and a.shape[0] == ACTION_DIM:
        a = a[None]
    if a.ndim != 2 or a.shape[1] != ACTION_DIM or a.shape[0] < 1:
        raise ProtocolError(f"{what} has shape {tuple(a.shape)}, expected (K, {ACTION_DIM}) "
                            f"[{', '.join(ACTION_NAMES)}] per step")
    a = a.astype(np.float32)
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        raise ProtocolError(f"{what} holds a non-finite value ({a[tuple(bad)]} at step {bad[0]}, "
                            f"{ACTION_NAMES[bad[1]]})")
    return a


# --- server side: observation in ------------------------------------------------------------------------

def _image(value: Any, key: str) -> np.ndarray:
    if not isinstance(value, np.ndarray) or value.ndim != 3 or value.shape[2] != 3 or value.dtype != np.uint8 \
            or min(value.shape[:2]) < 1:
        desc = f"{value.dtype} {tuple(value.shape)}" if isinstance(value, np.ndarray) else type(value).__name__
        raise ProtocolError(f"'{key}' must be a uint8 (H, W, 3) image, got {desc}")
    return value


def decode_observation(msg: Any) -> tuple[Observation, str, bool]:
    """(observation, instruction, reset) of a request map. Cameras: every ``observation/images/<cam>``;
    without them ``observation/image`` as camera ``main`` (and ``observation/wrist_image`` as ``wrist``).
    Segmentation is not part of the protocol: frames carry an all-zero ``seg``."""
    if not isinstance(msg, dict):
        raise ProtocolError(f"observation is a {type(msg).__name__}, expected a map")
    prompt = msg.get(PROMPT_KEY)
    if not isinstance(prompt, str):
        raise ProtocolError(f"observation needs '{PROMPT_KEY}' (the instruction, a string)")
    images = {k[len(IMAGES_PREFIX):]: _image(v, k) for k, v in msg.items()
              if isinstance(k, str) and k.startswith(IMAGES_PREFIX)}
    if not images:
        if IMAGE_KEY in msg:
            images["main"] = _image(msg[IMAGE_KEY], IMAGE_KEY)
        if WRIST_IMAGE_KEY in msg:
            images["wrist"] = _image(msg[WRIST_IMAGE_KEY], WRIST_IMAGE_KEY)
    if not images:
        raise ProtocolError(f"observation has no image ('{IMAGE_KEY}' or '{IMAGES_PREFIX}<camera>')")
    state = msg.get(STATE_KEY, np.zeros(0, np.float32))
    if not isinstance(state, np.ndarray) or state.dtype.kind not in "biuf":
        raise ProtocolError(f"'{STATE_KEY}' must be a numeric array")
    state = state.astype(np.float32).reshape(-1)
    if not np.isfinite(state).all():
        raise ProtocolError(f"'{STATE_KEY}' holds a non-finite value")
    frames = {name: Frame(rgb=np.array(rgb), seg=np.zeros(rgb.shape[:2], np.uint8)) for name, rgb in images.items()}
    return Observation(frames=frames, proprio=state), prompt, bool(msg.get(RESET_KEY, False))
