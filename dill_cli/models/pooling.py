"""Multi-query attention pooling head (paper Appendix A.4).

    A = softmax((Q W_q)(H W_k)^T / sqrt(d)),   U = A H W_v in R^{R x D_p},
    Head(H) = W_o vec(U) + b_o in R^{D_z}.

The same head (separate parameters) serves the task and domain encoders and, later, the
policy's Lookahead Predictor and Current Representation Head.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

__all__ = ["AttentionPooling", "SpatialSoftmax"]


class AttentionPooling(nn.Module):
    """R learned queries attend over N tokens; the R pooled tokens are flattened and
    projected linearly to ``out_dim`` (D_z).

    With ``num_heads = 1`` this is exactly Appendix A.4's formula. With more heads the
    d query/key channels and the D_p value channels are split evenly into heads, each head
    has its own softmax (scaled by sqrt(d / num_heads)) and the heads' values are
    concatenated back to D_p channels per query before the flatten.

    Args:
        in_dim: D_v, the token dimension of H.
        num_queries: R, the number of learned queries.
        out_dim: D_z, the output latent dimension.
        num_heads: attention heads (divides ``attn_dim`` and ``value_dim``).
        attn_dim: d, the query/key dimension (default ``in_dim``).
        value_dim: D_p, the value dimension per query (default ``in_dim``).
        query_dim: D_q, the dimension of the learned queries (default ``attn_dim``).
    """

    def __init__(
        self,
        in_dim: int,
        num_queries: int,
        out_dim: int,
        num_heads: int = 1,
        attn_dim: int | None = None,
        value_dim: int | None = None,
        query_dim: int | None = None,
    ) -> None:
        super().__init__()
        attn_dim = attn_dim or in_dim
        value_dim = value_dim or in_dim
        query_dim = query_dim or attn_dim
        if attn_dim % num_heads or value_dim % num_heads:
            raise ValueError(
                f"AttentionPooling: num_heads={num_heads} must divide attn_dim={attn_dim} and value_dim={value_dim}"
            )
        self.num_queries = num_queries
        self.num_heads = num_heads
        self.attn_dim = attn_dim
        self.value_dim = value_dim
        self.out_dim = out_dim
        # The paper's W_q, W_k, W_v are plain matrices (no biases); W_o has a bias b_o.
        self.queries = nn.Parameter(torch.empty(num_queries, query_dim))
        self.w_q = nn.Linear(query_dim, attn_dim, bias=False)
        self.w_k = nn.Linear(in_dim, attn_dim, bias=False)
        self.w_v = nn.Linear(in_dim, value_dim, bias=False)
        self.w_o = nn.Linear(num_queries * value_dim, out_dim)
        # Unit-variance queries so that Q W_q has the same scale as the projected tokens.
        nn.init.normal_(self.queries, std=1.0)

    def forward(
        self,
        h: Tensor,
        key_padding_mask: Tensor | None = None,
        return_attention: bool = False,
    ) -> Tensor | tuple[Tensor, Tensor]:
        """Pool tokens into one latent.

        Args:
            h: tokens H, shape (B, N, in_dim).
            key_padding_mask: optional bool (B, N), True where a token is valid; padded
                tokens get zero attention (every row needs at least one valid token).
            return_attention: also return A, shape (B, num_heads, R, N).

        Returns:
            z of shape (B, out_dim), or (z, A) when ``return_attention``.
        """
        if h.ndim != 3:
            raise ValueError(f"AttentionPooling expects tokens (B, N, C), got shape {tuple(h.shape)}")
        b, n, _ = h.shape
        nh, r = self.num_heads, self.num_queries
        dh, vh = self.attn_dim // nh, self.value_dim // nh
        q = self.w_q(self.queries).view(r, nh, dh).transpose(0, 1)  # (nh, R, dh)
        k = self.w_k(h).view(b, n, nh, dh).transpose(1, 2)  # (B, nh, N, dh)
        v = self.w_v(h).view(b, n, nh, vh).transpose(1, 2)  # (B, nh, N, vh)
        scores = torch.einsum("hrd,bhnd->bhrn", q, k) / math.sqrt(dh)
        if key_padding_mask is not None:
            scores = scores.masked_fill(~key_padding_mask[:, None, None, :].bool(), float("-inf"))
        attn = scores.softmax(dim=-1)  # over tokens
        u = attn @ v  # (B, nh, R, vh)
        u = u.transpose(1, 2).reshape(b, r * self.value_dim)  # vec(U): query-major, heads concatenated
        z = self.w_o(u)
        return (z, attn) if return_attention else z


class SpatialSoftmax(nn.Module):
    """Feature maps -> the expected image position of each channel (Levine et al. 2016).

    (B, K, H, W) -> softmax over the H*W positions of each channel, with a learned
    temperature -> (B, K, 2) expected (x, y) in [-1, 1]. Sub-cell precise, which the
    coarse 8x8 patch grid is not: a 5 cm cube must be located to ~2 cm to be grasped.
    """

    def __init__(self) -> None:
        super().__init__()
        self.log_temperature = nn.Parameter(torch.zeros(()))

    def forward(self, maps: Tensor) -> Tensor:
        b, k, h, w = maps.shape
        attn = torch.softmax(maps.reshape(b, k, h * w) / self.log_temperature.exp(), dim=-1)
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, h, device=maps.device, dtype=maps.dtype),
                                torch.linspace(-1, 1, w, device=maps.device, dtype=maps.dtype), indexing="ij")
        grid = torch.stack([xs.reshape(-1), ys.reshape(-1)], dim=-1)  # (H*W, 2)
        return attn @ grid
