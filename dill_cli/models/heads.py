"""Policy-side heads (paper Appendix A.5): AttentiveLatentHead and the MLP-ResNet action head.

AttentiveLatentHead = learned queries + a two-layer attentive pooler + a linear to D_z,
built from the project's one attention pooler (``AttentionPooling``, Appendix A.4):

    layer 1:  R queries pool the N backbone tokens -> R tokens of ``width`` channels
              (AttentionPooling with out_dim = R * width, reshaped), + residual MLP;
    layer 2:  AttentionPooling over those R tokens, whose own W_o vec(U) + b_o is the
              final linear to D_z.

With ``num_layers = 1`` it is exactly the encoder's pooling head. The policy uses two of
them with separate parameters: the Lookahead Predictor (-> z_look) and the Current
Representation Head (-> z_curr).

The action head follows the MLP-ResNet of OpenVLA-OFT's L1-regression head (LayerNorm,
Linear to hidden, residual blocks x + act(Linear(LN(x))), LayerNorm, Linear to the chunk),
predicting the whole K_a x 7 chunk at once from the concatenated policy latents.

With ``bins > 0`` the same trunk ends in a categorical over ``bins`` values of every action
dimension of every step (normalised action values in ``[-value_range, value_range]``),
trained with cross-entropy and decoded by its mode: a multimodal head. Regression averages
between two demonstrated modes (go left, go right) and can land between them, in no
demonstration; the mode commits to one, as the discrete-token, diffusion and flow heads of
Xing et al.'s substituting policies do.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from dill_cli.interface import ACTION_DIM
from dill_cli.models.pooling import AttentionPooling

__all__ = ["AttentiveLatentHead", "ActionHead"]


class _PoolingLayer(nn.Module):
    """One intermediate pooler layer: N tokens -> R tokens (B, R, width)."""

    def __init__(self, in_dim: int, width: int, num_queries: int, num_heads: int, mlp_ratio: float) -> None:
        super().__init__()
        self.num_queries, self.width = num_queries, width
        self.norm = nn.LayerNorm(in_dim)
        self.pool = AttentionPooling(
            in_dim, num_queries, num_queries * width, num_heads=num_heads, attn_dim=width, value_dim=width
        )
        hidden = max(1, int(round(mlp_ratio * width)))
        self.mlp = nn.Sequential(nn.LayerNorm(width), nn.Linear(width, hidden), nn.GELU(), nn.Linear(hidden, width))

    def forward(self, h: Tensor, mask: Tensor | None) -> Tensor:
        q = self.pool(self.norm(h), key_padding_mask=mask).view(h.shape[0], self.num_queries, self.width)
        return q + self.mlp(q)


class AttentiveLatentHead(nn.Module):
    """Tokens (B, N, in_dim) -> latent (B, d_z) through ``num_layers`` attentive poolers.

    Args:
        in_dim: token dimension of the backbone.
        d_z: output latent dimension (must equal the frozen encoder's D_z where the latent
            is aligned to an encoder target by InfoNCE).
        num_queries: R, learned queries of every layer (paper: 8).
        num_heads: attention heads of every layer (paper: 16); divides ``width``.
        num_layers: attentive pooler layers (paper: 2), >= 1.
        width: channels of the intermediate pooled tokens (default ``in_dim``).
        mlp_ratio: hidden size of the intermediate residual MLP, in units of ``width``.
    """

    def __init__(
        self,
        in_dim: int,
        d_z: int,
        num_queries: int = 8,
        num_heads: int = 4,
        num_layers: int = 2,
        width: int | None = None,
        mlp_ratio: float = 2.0,
    ) -> None:
        super().__init__()
        if num_layers < 1:
            raise ValueError(f"AttentiveLatentHead needs num_layers >= 1, got {num_layers}")
        width = width or in_dim
        self.d_z = d_z
        dims = [in_dim] + [width] * (num_layers - 1)
        self.layers = nn.ModuleList(
            _PoolingLayer(dims[i], width, num_queries, num_heads, mlp_ratio) for i in range(num_layers - 1)
        )
        # The last layer's pooler projects vec(U) straight to D_z: the "linear to D_z".
        self.final_norm = nn.LayerNorm(dims[-1])
        self.final = AttentionPooling(dims[-1], num_queries, d_z, num_heads=num_heads)

    def forward(self, tokens: Tensor, mask: Tensor | None = None) -> Tensor:
        """tokens (B, N, in_dim), optional bool mask (B, N) True at valid tokens -> (B, d_z)."""
        h = tokens
        for i, layer in enumerate(self.layers):
            h = layer(h, mask if i == 0 else None)  # only the backbone tokens carry padding
        return self.final(self.final_norm(h), key_padding_mask=mask if not self.layers else None)


class _ResidualBlock(nn.Module):
    def __init__(self, dim: int) -> None:
        super().__init__()
        self.ffn = nn.Sequential(nn.LayerNorm(dim), nn.Linear(dim, dim), nn.GELU())

    def forward(self, x: Tensor) -> Tensor:
        return x + self.ffn(x)


class ActionHead(nn.Module):
    """MLP-ResNet: cond (B, in_dim) -> action chunk (B, chunk, action_dim).

    Args:
        in_dim: dimension of the conditioning vector ([z_look; z_curr] -> 2 D_z).
        chunk: K_a, actions per chunk (paper 50; CPU default 8).
        hidden: hidden width (paper 2048; CPU default 256).
        num_blocks: residual MLP blocks (paper 2).
        action_dim: per-step action dimension (the common 7-D action).
        bins: 0 regresses the chunk (the paper's L1 head); B > 0 predicts a categorical over
            B evenly spaced values of each normalised action dimension (``logits``).
        value_range: the categorical's values span ``[-value_range, value_range]``.
    """

    def __init__(self, in_dim: int, chunk: int, hidden: int = 256, num_blocks: int = 2, action_dim: int = ACTION_DIM,
                 bins: int = 0, value_range: float = 3.0) -> None:
        super().__init__()
        if min(in_dim, chunk, hidden, action_dim) < 1 or num_blocks < 0:
            raise ValueError("ActionHead needs positive in_dim, chunk, hidden, action_dim and num_blocks >= 0")
        if bins < 0 or bins == 1 or value_range <= 0:
            raise ValueError(f"ActionHead needs bins = 0 or >= 2 and value_range > 0, got {bins}, {value_range}")
        self.chunk, self.action_dim, self.bins = chunk, action_dim, bins
        self.inp = nn.Sequential(nn.LayerNorm(in_dim), nn.Linear(in_dim, hidden), nn.GELU())
        self.blocks = nn.Sequential(*[_ResidualBlock(hidden) for _ in range(num_blocks)])
        self.out = nn.Sequential(nn.LayerNorm(hidden), nn.Linear(hidden, chunk * action_dim * max(1, bins)))
        # The categorical's values: a buffer, so that it moves with the module and is saved with
        # it; a regression head has none (its checkpoints keep their keys).
        self.bin_values: Tensor | None
        if bins:
            self.register_buffer("bin_values", torch.linspace(-value_range, value_range, bins))
        else:
            self.bin_values = None

    def logits(self, cond: Tensor) -> Tensor:
        """cond (B, in_dim) -> logits (B, chunk, action_dim, bins) of the categorical head."""
        if not self.bins:
            raise ValueError("ActionHead.logits needs a categorical head (bins > 0)")
        return self.out(self.blocks(self.inp(cond))).view(cond.shape[0], self.chunk, self.action_dim, self.bins)

    def decode(self, logits: Tensor) -> Tensor:
        """logits (..., bins) -> the mode's value (...)."""
        if self.bin_values is None:
            raise ValueError("ActionHead.decode needs a categorical head (bins > 0)")
        return self.bin_values[logits.argmax(-1)]

    def forward(self, cond: Tensor) -> Tensor:
        """cond (B, in_dim) -> actions (B, chunk, action_dim) (a categorical head's modes)."""
        if self.bins:
            return self.decode(self.logits(cond))
        return self.out(self.blocks(self.inp(cond))).view(cond.shape[0], self.chunk, self.action_dim)
