"""Device selection for training and inference (a bottom module: imports nothing above ``errors``)."""

from __future__ import annotations

import torch

from dill_cli.errors import ConfigError

__all__ = ["DEVICES", "resolve_device"]

DEVICES = ("auto", "cpu", "cuda")


def resolve_device(name: str | torch.device = "auto", local_rank: int = 0) -> torch.device:
    """``auto`` -> ``cuda`` if available else ``cpu``; ``cuda`` -> this rank's GPU
    (``cuda:<LOCAL_RANK>``). ``cuda`` without a usable CUDA build or device is a one-line
    ConfigError, never a silent fall-back to the CPU."""
    if isinstance(name, torch.device):
        name = name.type if name.index is None else str(name)
    name = str(name).strip().lower()
    base = name.split(":")[0]
    if base not in DEVICES:
        raise ConfigError(f"unknown device '{name}' (known: {', '.join(DEVICES)})")
    if base == "auto":
        base = "cuda" if torch.cuda.is_available() else "cpu"
    if base == "cpu":
        return torch.device("cpu")
    if not torch.cuda.is_available():
        raise ConfigError(f"--device {name}: CUDA is not available here (torch {torch.__version__}, "
                          f"{'a CPU-only build' if torch.version.cuda is None else 'no visible GPU'}); "
                          "use --device cpu")
    index = int(name.split(":")[1]) if ":" in name else local_rank
    if index >= torch.cuda.device_count():
        raise ConfigError(f"--device {name}: cuda:{index} does not exist ({torch.cuda.device_count()} GPU(s) visible)")
    return torch.device("cuda", index)
