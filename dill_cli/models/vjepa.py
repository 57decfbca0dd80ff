"""V-JEPA 2 video backbone (``transformers``) with branch-specific LoRA (``peft``).

Paper Appendix A.4: each encoder branch is "a VJEPA2 video backbone, branch-specific LoRA
adapters, and an attention-pooling projection head". Here one frozen V-JEPA 2 encoder
carries two LoRA adapters (``task`` and ``domain``, by default); a ``VJEPA2Branch`` is the
backbone seen through one adapter. Only the encoder is kept (the JEPA predictor is not
needed to encode clips).

The adapter is switched (peft ``set_adapter``) before each branch's forward pass, so a
training step may run the task branch, then the domain branch, then one backward: autograd
has recorded which adapter each pass used. (Activation checkpointing would re-run a layer in
backward with the adapter active at that time, so it is refused.)

``transformers`` and ``peft`` are the optional ``paper`` extra; importing this module works
without them, building a backbone raises ``VJEPAUnavailableError`` with one line.
"""

from __future__ import annotations

import re
import warnings
from typing import Any, Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from dill_cli.errors import DillError
from dill_cli.models.paper_extra import import_paper_extra
from dill_cli.models.backbones import IMAGENET_MEAN, IMAGENET_STD, normalize_clips

__all__ = ["VJEPAUnavailableError", "VJEPA2LoRA", "VJEPA2Branch", "lora_target_regex"]


class VJEPAUnavailableError(DillError):
    """The V-JEPA 2 backbone cannot be built: a missing extra or unloadable weights."""


def _import_extra() -> tuple[Any, Any]:
    return import_paper_extra("VJEPA2Model", "vjepa2", VJEPAUnavailableError)


def lora_target_regex(targets: Sequence[str]) -> str:
    """A peft ``target_modules`` regex (full match) for the named Linear layers of the
    encoder's transformer blocks, e.g. ('query', 'key', 'value', 'proj') -> attention
    projections; 'fc1'/'fc2' reach the MLPs. The patch embedding is never adapted."""
    if not targets:
        raise VJEPAUnavailableError("lora targets must name at least one layer (e.g. query, value)")
    names = "|".join(re.escape(t) for t in targets)
    return rf"(.*\.)?layer\.\d+\.(attention|mlp)\.({names})"


class VJEPA2LoRA(nn.Module):
    """A frozen V-JEPA 2 encoder with one LoRA adapter per branch name.

    Args:
        model: a hub id or local directory for ``VJEPA2Model.from_pretrained``; ignored
            when ``config`` is given.
        config: keyword arguments of ``VJEPA2Config`` for a randomly initialised model
            (tests, smoke runs: no weights needed).
        adapters: the branch names, one adapter each.
        lora_rank, lora_alpha, lora_dropout: the LoRA hyper-parameters.
        lora_targets: Linear layer names in the encoder blocks to adapt.
        local_files_only: never touch the network (``from_pretrained(local_files_only=True)``).
    """

    def __init__(
        self,
        model: str | None = None,
        config: dict[str, Any] | None = None,
        adapters: Sequence[str] = ("task", "domain"),
        lora_rank: int = 16,
        lora_alpha: float = 32.0,
        lora_dropout: float = 0.0,
        lora_targets: Sequence[str] = ("query", "key", "value", "proj"),
        local_files_only: bool = False,
    ) -> None:
        super().__init__()
        transformers, peft = _import_extra()
        if config is not None:
            full = transformers.VJEPA2Model(transformers.VJEPA2Config(**config))
        elif model:
            try:
                full = transformers.VJEPA2Model.from_pretrained(model, local_files_only=local_files_only)
            except Exception as e:  # OSError offline, ValueError for a wrong checkpoint, ...
                first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
                raise VJEPAUnavailableError(f"cannot load V-JEPA 2 weights from {model!r}: {first}") from None
        else:
            raise VJEPAUnavailableError("the vjepa2 backbone needs a model path / hub id or a config")
        self.config = full.config
        encoder = full.encoder  # drop the predictor: only the encoder's tokens are used
        lcfg = peft.LoraConfig(
            r=lora_rank,
            lora_alpha=lora_alpha,
            lora_dropout=lora_dropout,
            target_modules=lora_target_regex(lora_targets),
            bias="none",
        )
        with warnings.catch_warnings():
            # peft warns that a second adapter joins the first: that is the design here.
            warnings.filterwarnings("ignore", message=".*multiple adapters.*")
            for name in adapters:
                encoder = peft.inject_adapter_in_model(lcfg, encoder, adapter_name=name)
        self.encoder = encoder
        self.adapters = tuple(adapters)
        self._lora_layers = [m for m in encoder.modules() if isinstance(m, peft.tuners.lora.LoraLayer)]
        if not self._lora_layers:
            raise VJEPAUnavailableError(f"no encoder layer matches the lora targets {tuple(lora_targets)}")
        self._active: str | None = None
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD), persistent=False)
        # Base weights frozen, every adapter's weights trainable, whichever is active.
        for n, p in self.encoder.named_parameters():
            p.requires_grad_("lora_" in n)

    @property
    def out_dim(self) -> int:
        """The token dimension (the encoder's hidden size)."""
        return int(self.config.hidden_size)

    def activate(self, adapter: str) -> None:
        """Route the forward pass through ``adapter``'s LoRA weights."""
        if adapter not in self.adapters:
            raise ValueError(f"unknown adapter {adapter!r}; have {self.adapters}")
        if adapter == self._active:
            return
        for layer in self._lora_layers:
            layer.set_adapter(adapter)
        # peft's set_adapter freezes the inactive adapters; both branches train in one step
        # (task forward, domain forward, one backward), so keep all of them trainable.
        for n, p in self.encoder.named_parameters():
            if "lora_" in n:
                p.requires_grad_(True)
        self._active = adapter

    def forward(self, clips: Tensor, adapter: str) -> Tensor:
        """clips (B, T, 3, H, W) uint8 or float in [0, 1] -> tokens (B, N, hidden_size).

        Frames are resized to the model's square ``crop_size`` (its RoPE grid is fixed);
        T must be a multiple of ``tubelet_size`` (or smaller than it).
        """
        if getattr(self.encoder, "gradient_checkpointing", False):
            # A checkpointed layer re-runs in backward with whichever adapter is active
            # then (the other branch's): silently wrong gradients, so refuse.
            raise RuntimeError("gradient checkpointing is incompatible with the shared two-adapter V-JEPA 2")
        self.activate(adapter)
        x = normalize_clips(clips, self.mean, self.std)
        b, t, c, h, w = x.shape
        size = int(self.config.crop_size)
        if (h, w) != (size, size):
            x = F.interpolate(x.reshape(b * t, c, h, w), size=(size, size), mode="bilinear", align_corners=False)
            x = x.reshape(b, t, c, size, size)
        return self.encoder(pixel_values_videos=x).last_hidden_state


class VJEPA2Branch(nn.Module):
    """One branch's backbone: the shared ``VJEPA2LoRA`` seen through one adapter.

    Both branches register the same shared module, so its (frozen) base parameters appear
    once in ``parameters()`` and share storage in a saved state dict.
    """

    def __init__(self, shared: VJEPA2LoRA, adapter: str) -> None:
        super().__init__()
        self.shared = shared
        self.adapter = adapter
        self.out_dim = shared.out_dim

    def forward(self, clips: Tensor) -> Tensor:
        """clips (B, T, 3, H, W) -> tokens (B, N, out_dim) through this branch's adapter."""
        return self.shared(clips, self.adapter)
