"""Qwen2.5-VL vision-language backbone (``transformers``) with LoRA (``peft``), paper scale.

The paper's policy backbone (Sec. 3.3, Appendix A.5): a Qwen2.5-VL whose language model is
adapted with LoRA; the policy heads read its last hidden states. Only the base model
(``Qwen2_5_VLModel``: vision tower + language model, no LM head) is kept.

The module does the processor's job itself so that it needs no processor download and
stays differentiable end to end on the given tensors:

* images (B, 3, H, W) are resized to ``image_size`` (a multiple of patch x merge), scaled
  to [0, 1], normalised with the CLIP mean/std Qwen2.5-VL was trained with, repeated
  ``temporal_patch_size`` times (a still image, as the processor does) and flattened into
  the vision tower's patch rows (the processor's exact patch order);
* the sequence is ``<|vision_start|> <|image_pad|> x n <|vision_end|>`` then the text ids
  (from the Qwen tokenizer at paper scale; tests build ids directly), with
  ``mm_token_type_ids`` so that the model computes its 3-D M-RoPE positions.

``transformers`` and ``peft`` are the optional ``paper`` extra; importing this module
works without them, building a backbone raises ``QwenVLUnavailableError`` with one line.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Sequence
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from dill_cli.errors import DillError
from dill_cli.models.paper_extra import import_paper_extra

__all__ = ["QwenVLUnavailableError", "QwenVLBackbone", "qwen_lora_target_regex", "CLIP_MEAN", "CLIP_STD"]

CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)


class QwenVLUnavailableError(DillError):
    """The Qwen2.5-VL backbone cannot be built: a missing extra or unloadable weights."""


def _import_extra() -> tuple[Any, Any]:
    return import_paper_extra("Qwen2_5_VLModel", "qwen2_5_vl", QwenVLUnavailableError)


def qwen_lora_target_regex(targets: Sequence[str]) -> str:
    """peft ``target_modules`` regex (full match) for the named Linear layers of the
    language model's decoder blocks (q/k/v/o_proj: attention; gate/up/down_proj: MLP).
    The vision tower is never adapted (it stays frozen, as in the paper's "VLM LoRA")."""
    if not targets:
        raise QwenVLUnavailableError("lora targets must name at least one layer (e.g. q_proj, v_proj)")
    names = "|".join(re.escape(t) for t in targets)
    return rf"(.*\.)?language_model\.layers\.\d+\.(self_attn|mlp)\.({names})"


class QwenVLBackbone(nn.Module):
    """A frozen Qwen2.5-VL with LoRA on its language model: (image, text ids) -> tokens.

    Args:
        model: hub id or local directory for ``Qwen2_5_VLModel.from_pretrained``; ignored
            when ``config`` is given.
        config: keyword arguments of ``Qwen2_5_VLConfig`` (with ``text_config`` and
            ``vision_config`` dicts) for a randomly initialised model (tests, smoke runs).
        image_size: square input size the images are resized to; a multiple of
            ``patch_size * spatial_merge_size``.
        lora_rank, lora_alpha, lora_dropout, lora_targets: LoRA hyper-parameters.
        local_files_only: never touch the network when loading weights.
        proprio_dim: P > 0 appends proprioception as one projected token after the VLM.
        dtype: parameter dtype of the VLM (e.g. torch.bfloat16 on GPUs); tokens are
            returned in float32 for the heads.
    """

    def __init__(
        self,
        model: str | None = None,
        config: dict[str, Any] | None = None,
        image_size: int = 224,
        lora_rank: int = 16,
        lora_alpha: float = 32.0,
        lora_dropout: float = 0.0,
        lora_targets: Sequence[str] = ("q_proj", "k_proj", "v_proj", "o_proj"),
        local_files_only: bool = False,
        proprio_dim: int = 0,
        dtype: torch.dtype | None = None,
    ) -> None:
        super().__init__()
        transformers, peft = _import_extra()
        if config is not None:
            vlm = transformers.Qwen2_5_VLModel(transformers.Qwen2_5_VLConfig(**config))
        elif model:
            try:
                vlm = transformers.Qwen2_5_VLModel.from_pretrained(model, local_files_only=local_files_only, dtype=dtype)
            except Exception as e:  # OSError offline, ValueError for a wrong checkpoint, ...
                first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
                raise QwenVLUnavailableError(f"cannot load Qwen2.5-VL weights from {model!r}: {first}") from None
        else:
            raise QwenVLUnavailableError("the qwen2_5_vl backbone needs a model path / hub id or a config")
        if dtype is not None:
            vlm = vlm.to(dtype)
        self.config = vlm.config
        vc = self.config.vision_config
        self.patch = int(vc.patch_size)
        self.merge = int(vc.spatial_merge_size)
        self.tps = int(vc.temporal_patch_size)
        if image_size % (self.patch * self.merge):
            raise QwenVLUnavailableError(
                f"qwen image_size={image_size} must be a multiple of patch x merge = {self.patch * self.merge}"
            )
        self.image_size = int(image_size)
        self.grid = image_size // self.patch  # patches per side before merging
        self.num_image_tokens = (self.grid // self.merge) ** 2
        lcfg = peft.LoraConfig(
            r=lora_rank, lora_alpha=lora_alpha, lora_dropout=lora_dropout,
            target_modules=qwen_lora_target_regex(lora_targets), bias="none",
        )
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", category=UserWarning, module="peft")
            self.vlm = peft.inject_adapter_in_model(lcfg, vlm)
        if not any("lora_" in n for n, _ in self.vlm.named_parameters()):
            raise QwenVLUnavailableError(f"no language-model layer matches the lora targets {tuple(lora_targets)}")
        for n, p in self.vlm.named_parameters():  # base frozen, only LoRA trains
            p.requires_grad_("lora_" in n)
        self.out_dim = int(self.config.text_config.hidden_size)
        self.proprio_dim = proprio_dim
        self.proprio = nn.Linear(proprio_dim, self.out_dim) if proprio_dim > 0 else None
        self.register_buffer("mean", torch.tensor(CLIP_MEAN), persistent=False)
        self.register_buffer("std", torch.tensor(CLIP_STD), persistent=False)

    def pixel_rows(self, images: Tensor) -> tuple[Tensor, Tensor]:
        """images (B, 3, H, W) -> (pixel_values (B * grid^2, 3 * tps * p * p), grid_thw (B, 3)),
        the rows in the Qwen2-VL image processor's order (merge windows contiguous)."""
        x = images.float() / 255.0 if images.dtype == torch.uint8 else images.float()
        if x.shape[-2:] != (self.image_size, self.image_size):
            x = F.interpolate(x, size=(self.image_size, self.image_size), mode="bicubic", align_corners=False)
            x = x.clamp(0.0, 1.0)
        x = (x - self.mean.view(1, 3, 1, 1)) / self.std.view(1, 3, 1, 1)
        b, c = x.shape[:2]
        g, m, p, t = self.grid, self.merge, self.patch, self.tps
        x = x[:, None].expand(b, t, c, self.image_size, self.image_size)  # a still image: repeat in time
        x = x.reshape(b, t, c, g // m, m, p, g // m, m, p)
        # -> (B, g/m, g/m, m, m, C, T, p, p): the processor's transpose(0, 3, 6, 4, 7, 2, 1, 5, 8) per image
        x = x.permute(0, 3, 6, 4, 7, 2, 1, 5, 8).reshape(b * g * g, c * t * p * p)
        grid_thw = torch.tensor([[1, g, g]], dtype=torch.long, device=x.device).expand(b, 3)
        return x.to(self.vlm.dtype), grid_thw

    def forward(self, images: Tensor, ids: Tensor, mask: Tensor, proprio: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """images (B, 3, H, W) uint8 or float in [0, 1], Qwen text ids/mask (B, L), proprio
        (B, P) -> tokens (B, n_img + 2 + L (+ 1), hidden) float32, valid (B, N) bool."""
        if images.ndim != 4 or images.shape[1] != 3:
            raise ValueError(f"QwenVLBackbone expects images (B, 3, H, W), got {tuple(images.shape)}")
        cfg = self.config
        b, dev = ids.shape[0], ids.device
        pixel_values, grid_thw = self.pixel_rows(images)
        n = self.num_image_tokens
        vis = torch.cat([
            torch.full((b, 1), cfg.vision_start_token_id, dtype=torch.long, device=dev),
            torch.full((b, n), cfg.image_token_id, dtype=torch.long, device=dev),
            torch.full((b, 1), cfg.vision_end_token_id, dtype=torch.long, device=dev),
        ], dim=1)
        input_ids = torch.cat([vis, ids], dim=1)
        valid = torch.cat([torch.ones(b, n + 2, dtype=torch.bool, device=dev), mask.bool()], dim=1)
        mm_types = torch.zeros_like(input_ids, dtype=torch.int)
        mm_types[:, 1 : n + 1] = 1  # image tokens get 3-D M-RoPE positions
        out = self.vlm(
            input_ids=input_ids, attention_mask=valid.long(), pixel_values=pixel_values,
            image_grid_thw=grid_thw, mm_token_type_ids=mm_types, use_cache=False,
        )
        tokens = out.last_hidden_state.float()
        if self.proprio is not None:
            if proprio is None or proprio.shape != (b, self.proprio_dim):
                got = None if proprio is None else tuple(proprio.shape)
                raise ValueError(f"QwenVLBackbone was built with proprio_dim={self.proprio_dim}, got proprio {got}")
            tokens = torch.cat([tokens, self.proprio(proprio.float())[:, None]], dim=1)
            valid = torch.cat([valid, torch.ones(b, 1, dtype=torch.bool, device=dev)], dim=1)
        return tokens, valid
