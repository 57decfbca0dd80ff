"""Lets torchvision 0.28's Python part import beside the CPU build of torch 2.13.0.

PyPI's torchvision wheels are built against the CUDA build of torch: their compiled ops
(``torchvision/_C.so``) link ``libtorch_cuda.so``, which the CPU build lacks, so they do not load.
torchvision itself tolerates that (its ops then raise when called), except that
``torchvision/_meta_registrations.py`` registers fake kernels for ``torchvision::nms`` and
``torchvision::qnms`` without checking, and the import fails with "operator torchvision::nms
does not exist". This module declares those two operators' schemas (as ``_C.so`` would) just
before torchvision is first imported. Nothing else changes: LeRobot's ACT and Diffusion Policy
use torchvision's ResNet, FrozenBatchNorm2d and transforms, which are pure Python; the
detection ops (nms, roi_align, deform_conv2d) stay unavailable and raise if called.

``scripts/setup_lerobot.sh`` copies this file into the LeRobot venv's site-packages with a
``.pth`` line that imports it at start-up; it imports nothing heavy until torchvision is imported.
"""

from __future__ import annotations

import importlib.abc
import sys

_LIB = None  # the torch.library.Library holding the schemas; kept alive for the process


def _declare_ops() -> None:
    """Define torchvision::nms and ::qnms (their schemas only) unless _C.so already has."""
    global _LIB
    import torch

    try:  # a torchvision whose _C.so loads defines them itself
        torch.ops.load_library(_extension_path())
        return
    except Exception:  # noqa: BLE001 - any failure to load means: declare the schemas
        pass
    _LIB = torch.library.Library("torchvision", "DEF")  # noqa: TOR901 - kept in a global on purpose
    _LIB.define("nms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
    _LIB.define("qnms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")


def _extension_path() -> str:
    import importlib.util
    import os

    spec = importlib.util.find_spec("torchvision")
    return os.path.join(os.path.dirname(spec.origin), "_C.so")


class _Hook(importlib.abc.MetaPathFinder):
    """Runs _declare_ops() once, at the first ``import torchvision``, then steps aside."""

    def find_spec(self, name, path=None, target=None):
        if name == "torchvision":
            sys.meta_path.remove(self)
            _declare_ops()
        return None  # the ordinary finders import the package


def install() -> None:
    """Put the hook in front of the import system (idempotent)."""
    if "torchvision" not in sys.modules and not any(isinstance(f, _Hook) for f in sys.meta_path):
        sys.meta_path.insert(0, _Hook())


install()
