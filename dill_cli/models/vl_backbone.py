"""The CPU-default vision-language backbone M(o_t, l) -> tokens (paper Sec. 3.3).

    image (B, 3, H, W) -> ConvVideoBackbone with one-frame tubelets (k4/s4 then k3/s2:
    downsampled at once, the cost rule of docs/architecture.md) -> (H/8 * W/8) patch tokens -> Linear to d
    instruction ids (B, L) -> word embedding + learned position, or with a frozen sentence
        encoder (``text_encoder``): the ids' words -> one frozen sentence embedding -> Linear
    proprio (B, P), optional -> Linear to one token
    keypoints, optional: a stride-2 conv map of the image, FiLM-modulated by the mean word embedding,
        -> K maps -> SpatialSoftmax -> K expected (x, y) -> Linear to K tokens: where the
        instructed object is, finer than the 8x8 patch grid
    [patches; words; proprio; keypoints] + a learned type embedding each -> 2-layer pre-norm
    transformer encoder -> tokens (B, N, d) and their validity mask (B, N).

The image CNN is the encoders' ``ConvVideoBackbone`` seen on one-frame clips (its fixed
2-D sin/cos position code and GroupNorm come with it), trained from scratch here with its
own parameters: the policy never shares weights with the (frozen) Task-Domain Encoder.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from dill_cli.models.backbones import ConvVideoBackbone, normalize_clips
from dill_cli.models.pooling import SpatialSoftmax
from dill_cli.models.tokenizer import decode_ids

__all__ = ["SmallVLBackbone"]


class SmallVLBackbone(nn.Module):
    """Small CNN + token transformer over image patches, instruction words and proprio.

    Args:
        vocab_size: instruction vocabulary size (``Tokenizer.vocab_size``).
        d_model: token dimension of the transformer (``out_dim``).
        channels: CNN width C of the first stage (patch features have 2 C channels).
        num_layers, num_heads: transformer encoder depth and heads.
        ff_mult: transformer feed-forward width in units of ``d_model``.
        max_text_len: the most instruction positions (learned position table size).
        proprio_dim: P > 0 adds proprioception as one more token; 0 ignores it.
        dropout: transformer dropout (0 keeps training deterministic given the seed).
        keypoints: K > 0 adds K instruction-conditioned spatial-softmax keypoint tokens.
        text_encoder: "" learns word embeddings; otherwise ``policy.text_encoder``, a frozen
            sentence encoder whose embedding of the instruction is one text token.
        vocabulary: the word of each id (specials first), to turn ids back into the
            instruction for the frozen encoder (``Tokenizer.table``).
        image_stride: pixels per patch token a side (8: H/8 x W/8 tokens; 12 keeps a 96 px image
            at the token count of a 64 px one); images must be its multiples.
    """

    def __init__(
        self,
        vocab_size: int,
        d_model: int = 128,
        channels: int = 32,
        num_layers: int = 2,
        num_heads: int = 4,
        ff_mult: int = 2,
        max_text_len: int = 32,
        proprio_dim: int = 0,
        dropout: float = 0.0,
        keypoints: int = 0,
        text_encoder: str = "",
        vocabulary: list[str] | None = None,
        image_stride: int = 8,
    ) -> None:
        super().__init__()
        if vocab_size < 2:
            raise ValueError(f"SmallVLBackbone needs vocab_size >= 2 (pad + unk), got {vocab_size}")
        self.out_dim = d_model
        self.max_text_len = max_text_len
        self.proprio_dim = proprio_dim
        if image_stride < 8 or image_stride % 4:
            raise ValueError(f"SmallVLBackbone needs image_stride a multiple of 4 and >= 8, got {image_stride}")
        self.cnn = ConvVideoBackbone(channels=channels, tubelet=1, down=image_stride // 4)
        self.patch_proj = nn.Linear(self.cnn.out_dim, d_model)
        self.word = nn.Embedding(vocab_size, d_model, padding_idx=0)
        self.sentence = None
        if text_encoder:
            from dill_cli.models.sentence_encoder import FrozenSentenceEncoder

            if vocabulary is None or len(vocabulary) != vocab_size:
                raise ValueError("a frozen text encoder needs the tokenizer's vocabulary (one word per id)")
            self.vocabulary = list(vocabulary)
            self.sentence = FrozenSentenceEncoder(text_encoder)
            self.sentence_proj = nn.Linear(self.sentence.dim, d_model)
        self.text_pos = nn.Parameter(torch.zeros(max_text_len, d_model))
        self.proprio = nn.Linear(proprio_dim, d_model) if proprio_dim > 0 else None
        self.keypoints = keypoints
        if keypoints > 0:
            c = channels
            self.kp_film = nn.Linear(d_model, 2 * c)  # per-channel (scale, shift) from the instruction
            nn.init.zeros_(self.kp_film.weight)
            nn.init.zeros_(self.kp_film.bias)
            # Its own stride-2 stem: a 5 cm cube is ~5 px, a stride-4 cell too coarse to centre it.
            self.kp_stem = nn.Sequential(nn.Conv2d(3, c, 3, stride=2, padding=1), nn.GroupNorm(min(8, c), c), nn.GELU())
            self.kp_conv = nn.Sequential(nn.Conv2d(c, c, 3, padding=1), nn.GELU(), nn.Conv2d(c, keypoints, 1))
            self.kp_softmax = SpatialSoftmax()
            self.kp_proj = nn.Linear(2, d_model)
            self.kp_emb = nn.Parameter(torch.zeros(keypoints, d_model))
            nn.init.normal_(self.kp_emb, std=0.02)
        # Types: 0 image patch, 1 word, 2 proprio, 3 keypoint — which stream a token is from.
        self.type_emb = nn.Parameter(torch.zeros(4 if keypoints > 0 else 3, d_model))
        nn.init.normal_(self.text_pos, std=0.02)
        nn.init.normal_(self.type_emb, std=0.02)
        self._freeze_unused_text()
        layer = nn.TransformerEncoderLayer(
            d_model, num_heads, dim_feedforward=ff_mult * d_model, dropout=dropout,
            activation="gelu", batch_first=True, norm_first=True,
        )
        # enable_nested_tensor is a no-op (and warns) with norm_first layers.
        self.encoder = nn.TransformerEncoder(layer, num_layers, norm=nn.LayerNorm(d_model), enable_nested_tensor=False)

    def _freeze_unused_text(self) -> None:
        """With a frozen sentence encoder the learned word table and its positions are never read: kept (the
        state dict and the initial RNG draws stay those of before) but not trained, so that DDP does not wait
        for their gradients (it refuses parameters that get none)."""
        if self.sentence is not None:
            self.word.weight.requires_grad_(False)
            self.text_pos.requires_grad_(False)

    def resize_vocab(self, vocab_size: int, vocabulary: list[str] | None = None) -> None:
        """Grow the word table to ``vocab_size`` ids (after ``Tokenizer.extend``): existing rows
        are kept, new rows start like a fresh embedding (seeded by the caller's torch RNG).
        ``vocabulary`` (``Tokenizer.table``) is the frozen text encoder's new id -> word list."""
        if self.sentence is not None:
            if vocabulary is None or len(vocabulary) != vocab_size:
                raise ValueError("a frozen text encoder needs the grown vocabulary (one word per id)")
            self.vocabulary = list(vocabulary)
        old = self.word
        if vocab_size < old.num_embeddings:
            raise ValueError(f"cannot shrink the vocabulary from {old.num_embeddings} to {vocab_size}")
        if vocab_size == old.num_embeddings:
            return
        new = nn.Embedding(vocab_size, old.embedding_dim, padding_idx=0)
        with torch.no_grad():
            new.weight[: old.num_embeddings] = old.weight
        self.word = new
        self._freeze_unused_text()

    def forward(self, images: Tensor, ids: Tensor, mask: Tensor, proprio: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """images (B, 3, H, W) uint8 (or float in [0, 1]), ids/mask (B, L), proprio (B, P)
        -> tokens (B, N, d_model), valid (B, N) bool with N = (H/s) (W/s) + L (+ 1), s = image_stride."""
        if images.ndim != 4 or images.shape[1] != 3:
            raise ValueError(f"SmallVLBackbone expects images (B, 3, H, W), got {tuple(images.shape)}")
        if images.shape[2] % self.cnn.stride or images.shape[3] % self.cnn.stride:
            raise ValueError(f"SmallVLBackbone with image_stride {self.cnn.stride} needs images of a multiple of "
                             f"{self.cnn.stride} pixels, got {tuple(images.shape[2:])}")
        b, length = ids.shape
        if length > self.max_text_len:
            raise ValueError(f"instruction of {length} tokens exceeds max_text_len={self.max_text_len}")
        patches = self.patch_proj(self.cnn(images[:, None])) + self.type_emb[0]
        if self.sentence is None:
            embedded = self.word(ids)
            words = embedded + self.text_pos[:length] + self.type_emb[1]
        else:
            embedded = self.sentence_proj(self.sentence(decode_ids(self.vocabulary, ids)).to(patches))[:, None]
            words = embedded + self.type_emb[1]
            mask = torch.ones(b, 1, dtype=torch.bool, device=ids.device)
        parts, valid = [patches, words], [torch.ones(b, patches.shape[1], dtype=torch.bool, device=ids.device), mask.bool()]
        if self.proprio is not None:
            if proprio is None or proprio.shape != (b, self.proprio_dim):
                got = None if proprio is None else tuple(proprio.shape)
                raise ValueError(f"SmallVLBackbone was built with proprio_dim={self.proprio_dim}, got proprio {got}")
            parts.append((self.proprio(proprio.float()) + self.type_emb[2])[:, None])
            valid.append(torch.ones(b, 1, dtype=torch.bool, device=ids.device))
        if self.keypoints > 0:
            parts.append(self._keypoint_tokens(images, embedded, mask))
            valid.append(torch.ones(b, self.keypoints, dtype=torch.bool, device=ids.device))
        tokens, valid_mask = torch.cat(parts, dim=1), torch.cat(valid, dim=1)
        # torch's src_key_padding_mask is True at *padding*; ours is True at valid tokens.
        return self.encoder(tokens, src_key_padding_mask=~valid_mask), valid_mask

    def _keypoint_tokens(self, images: Tensor, words: Tensor, mask: Tensor) -> Tensor:
        """K tokens of the expected (x, y) of instruction-modulated stride-2 features."""
        m = mask.float()[..., None]
        text = (words * m).sum(1) / m.sum(1).clamp(min=1.0)  # (B, d): the instruction's bag of words
        scale, shift = self.kp_film(text).chunk(2, dim=-1)
        stem = self.kp_stem(normalize_clips(images[:, None], self.cnn.mean, self.cnn.std)[:, 0])
        h = stem * (1 + scale[..., None, None]) + shift[..., None, None]
        xy = self.kp_softmax(self.kp_conv(h))  # (B, K, 2)
        # Kept for the grounding loss (DillPolicy reads it after the call), so that the
        # backbone interface stays (tokens, valid) for every backbone.
        self.last_keypoints = xy
        return self.kp_proj(xy) + self.kp_emb + self.type_emb[3]
