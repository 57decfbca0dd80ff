"""A small convolutional video backbone for the CPU default (trained from scratch).

Cost drives the design (docs/architecture.md, "Cost": a CNN that downsamples at once is ~5x cheaper per step
on two cores than one that keeps 32x32 maps): an encoder step sees 2 branches x B clips x T
frames, so each frame must cost little.

    clip (B, T, 3, H, W) -> normalise -> tubelets of ``tubelet`` frames stacked on channels
    -> patchify conv k4/s4 (H/4)  -> conv k3/s2 (H/8)  -> residual temporal conv (k3 over
    tubelets) -> tokens (B, T/tubelet * H/8 * W/8, C_out) + fixed space-time sin/cos code
    -> LayerNorm.

Tubelets (2 frames fused at the first layer, as V-JEPA 2's tubelet size 2) halve the per-
clip cost and give the first layer motion; the temporal conv then mixes tubelets.
GroupNorm, not BatchNorm, so that a clip's tokens never depend on the other clips of the
batch (in a contrastive batch BatchNorm leaks information between positives and negatives,
and differs between train and eval). The position code is fixed (no parameters), so any
T and H, W (multiples of 8) work; the attention pooling head is otherwise blind to where
and when a token is.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = ["ConvVideoBackbone", "normalize_clips", "IMAGENET_MEAN", "IMAGENET_STD"]

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def normalize_clips(clips: Tensor, mean: Tensor, std: Tensor) -> Tensor:
    """(B, T, 3, H, W) uint8 in [0, 255] or float in [0, 1] -> float, (x - mean) / std.

    ``mean`` and ``std`` have shape (3,) and are applied per channel.
    """
    if clips.ndim != 5 or clips.shape[2] != 3:
        raise ValueError(f"expected clips of shape (B, T, 3, H, W), got {tuple(clips.shape)}")
    # One fused multiply-add per element (x * scale + shift): at batch 128 x T=4 the
    # input is 6M values and a naive (x / 255 - mean) / std cost a quarter of the step.
    scale = 1.0 / std
    if clips.dtype == torch.uint8:
        scale = scale / 255.0
    shift = -mean / std
    x = clips.to(torch.float32) if clips.dtype != torch.float32 else clips
    return torch.addcmul(shift.view(1, 1, 3, 1, 1), x, scale.view(1, 1, 3, 1, 1))


def _sincos_1d(pos: Tensor, dim: int) -> Tensor:
    """Transformer sin/cos code of integer positions: (L,) -> (L, dim), dim even."""
    freqs = torch.exp(-math.log(100.0) * torch.arange(dim // 2, dtype=torch.float32) / max(dim // 2, 1))
    ang = pos.float()[:, None] * freqs[None, :]
    return torch.cat([ang.sin(), ang.cos()], dim=1)


def space_time_code(t: int, h: int, w: int, dim: int) -> Tensor:
    """Fixed (t*h*w, dim) position code: a third of the channels each for time, row and
    column (tokens ordered time-major, then row, then column); leftover channels are 0."""
    d = (dim // 3) // 2 * 2
    code = torch.zeros(t, h, w, dim)
    if d == 0:
        return code.view(t * h * w, dim)
    code[..., :d] = _sincos_1d(torch.arange(t), d)[:, None, None, :]
    code[..., d : 2 * d] = _sincos_1d(torch.arange(h), d)[None, :, None, :]
    code[..., 2 * d : 3 * d] = _sincos_1d(torch.arange(w), d)[None, None, :, :]
    return code.view(t * h * w, dim)


def _group_norm(channels: int) -> nn.GroupNorm:
    return nn.GroupNorm(min(8, channels), channels)


class ConvVideoBackbone(nn.Module):
    """Per-tubelet CNN with early downsampling + temporal mixing -> space-time tokens.

    Args:
        channels: C, width of the first stage; the tokens have ``2 C`` channels.
        tubelet: frames fused per tubelet at the first layer (T is padded to a multiple
            by repeating the last frame).
        down: stride of the second stage, so that a token covers ``4 down`` pixels a side
            (2: H/8 x W/8 tokens; 3: H/12 x W/12, a 96 px image in the 8 x 8 grid of a 64 px one).

    Attributes:
        out_dim: the token dimension (2 C).
    """

    def __init__(self, channels: int = 32, tubelet: int = 2, down: int = 2) -> None:
        super().__init__()
        if channels < 1 or tubelet < 1 or down < 2:
            raise ValueError(f"ConvVideoBackbone needs channels >= 1, tubelet >= 1 and down >= 2, got {channels}, "
                             f"{tubelet}, {down}")
        self.channels = channels
        self.tubelet = tubelet
        self.stride = 4 * down  # pixels per token
        self.out_dim = 2 * channels
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD), persistent=False)
        c, c2 = channels, 2 * channels
        self.stem = nn.Sequential(
            nn.Conv2d(3 * tubelet, c, kernel_size=4, stride=4), _group_norm(c), nn.GELU()
        )
        # down 2: the overlapping k3/s2; a coarser grid (down >= 3, for larger images at the same
        # token count) cuts non-overlapping down x down cells
        conv = (nn.Conv2d(c, c2, kernel_size=3, stride=2, padding=1) if down == 2
                else nn.Conv2d(c, c2, kernel_size=down, stride=down))
        self.down = nn.Sequential(conv, _group_norm(c2), nn.GELU())
        # Temporal mixing across tubelets at every location: a (3, 1) conv over
        # (time, space) is a k=3 1-D conv in time, on the fast Conv2d path.
        self.temporal = nn.Sequential(
            nn.Conv2d(c2, c2, kernel_size=(3, 1), padding=(1, 0)), _group_norm(c2), nn.GELU()
        )
        self.norm = nn.LayerNorm(c2)

    def forward(self, clips: Tensor) -> Tensor:
        """clips (B, T, 3, H, W), uint8 or float in [0, 1] -> tokens (B, N, out_dim)
        with N = ceil(T / tubelet) * (H / stride) * (W / stride) (``stride`` = 4 ``down``; H and W its multiples)."""
        x = normalize_clips(clips, self.mean, self.std)
        b, t = x.shape[:2]
        pad = (-t) % self.tubelet
        if pad:  # repeat the last frame, as V-JEPA 2 does for too-short clips
            x = torch.cat([x, x[:, -1:].expand(b, pad, *x.shape[2:])], dim=1)
        tt = x.shape[1] // self.tubelet
        x = x.reshape(b * tt, self.tubelet * 3, *x.shape[3:])
        x = self.down(self.stem(x))  # (B*tt, 2C, h, w)
        _, c2, h, w = x.shape
        x = x.view(b, tt, c2, h * w).transpose(1, 2)  # (B, 2C, tt, h*w)
        x = x + self.temporal(x)
        tokens = x.permute(0, 2, 3, 1).reshape(b, tt * h * w, c2)  # time-major, then row, col
        tokens = tokens + space_time_code(tt, h, w, c2).to(tokens)
        return self.norm(tokens)
