"""The Qwen2.5-VL instruction tokenizer (``transformers.AutoTokenizer``) behind the small
word tokenizer's interface (:class:`~dill_cli.models.tokenizer.Tokenizer`).

``encode(texts) -> (ids, mask)``, right-padded, truncated to ``max_len`` tokens, as the
policy backbones expect; ``to_dict`` / ``from_dict`` for the policy checkpoint. The record
holds the model id or directory the tokenizer was loaded from (and a fingerprint of its
vocabulary), not the vocabulary itself: a Qwen vocabulary has ~150k entries and ships with
the weights anyway. Loading a record reloads the tokenizer from that id or path and refuses
one whose vocabulary differs from the one the policy was trained with.

``transformers`` is the optional ``paper`` extra; without it, or without the tokenizer
files (offline: ``local_files_only``), building one is a one-line
:class:`TokenizerUnavailableError`.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from typing import Any

import torch
from torch import Tensor

from dill_cli.errors import DataError, DillError
from dill_cli.models.tokenizer import Tokenizer

__all__ = ["HFTokenizer", "TokenizerUnavailableError", "tokenizer_from_dict"]

KIND = "hf"


class TokenizerUnavailableError(DillError):
    """The Hugging Face tokenizer cannot be loaded: a missing extra or missing files."""


def _first_line(e: Exception) -> str:
    text = str(e).strip()
    return text.splitlines()[0][:200] if text else type(e).__name__


class HFTokenizer:
    """A ``transformers`` tokenizer with the :class:`Tokenizer` interface.

    Args:
        tokenizer: a loaded ``PreTrainedTokenizerBase``.
        name_or_path: where it was loaded from (recorded in the checkpoint).
        max_len: instructions longer than this many tokens are truncated.
        local_files_only: reload without network access (recorded too).
    """

    def __init__(self, tokenizer: Any, name_or_path: str, max_len: int = 32, local_files_only: bool = True) -> None:
        if max_len < 1:
            raise ValueError(f"tokenizer max_len must be >= 1, got {max_len}")
        self.tok, self.name_or_path = tokenizer, str(name_or_path)
        self.max_len, self.local_files_only = int(max_len), bool(local_files_only)
        self.tok.padding_side = "right"  # text ids follow the image tokens: pad at the end
        pad = self.tok.pad_token_id
        if pad is None:
            pad = self.tok.eos_token_id if self.tok.eos_token_id is not None else 0
        self.pad_id = int(pad)

    @classmethod
    def load(cls, name_or_path: str, max_len: int = 32, local_files_only: bool = True) -> "HFTokenizer":
        """``AutoTokenizer.from_pretrained(name_or_path, local_files_only=...)``, with one
        line of error when it is not available."""
        try:
            import transformers
        except ImportError as e:
            raise TokenizerUnavailableError(f"the Qwen tokenizer needs the optional extra: pip install "
                                            f"'dill-cli[paper]' ({e})") from None
        try:
            tok = transformers.AutoTokenizer.from_pretrained(name_or_path, local_files_only=local_files_only)
        except Exception as e:  # noqa: BLE001 - OSError offline, ValueError for a wrong directory, ...
            where = " offline (local_files_only)" if local_files_only else ""
            raise TokenizerUnavailableError(f"cannot load the tokenizer of {name_or_path!r}{where}: "
                                            f"{_first_line(e)}") from None
        return cls(tok, name_or_path, max_len, local_files_only)

    # --- the Tokenizer interface ---------------------------------------------------------------
    @property
    def vocab_size(self) -> int:
        """Number of ids, added tokens included."""
        return len(self.tok)

    def extend(self, instructions: Iterable[str]) -> "HFTokenizer":
        """A sub-word vocabulary covers any instruction: the same tokenizer."""
        return self

    def encode(self, texts: list[str]) -> tuple[Tensor, Tensor]:
        """Encode a batch, right-padded to its longest instruction (at least one position).

        Returns:
            ids: LongTensor (B, L), ``pad_id`` after each instruction's end.
            mask: BoolTensor (B, L), True at real token positions.
        """
        if isinstance(texts, str):
            raise TypeError("HFTokenizer.encode expects a list of instructions, got a str")
        enc = self.tok(list(texts), padding="longest", truncation=True, max_length=self.max_len,
                       return_attention_mask=True)
        seqs, masks = enc["input_ids"], enc["attention_mask"]
        length = max([1, *map(len, seqs)])
        ids = torch.full((len(seqs), length), self.pad_id, dtype=torch.long)
        mask = torch.zeros((len(seqs), length), dtype=torch.bool)
        for i, (s, m) in enumerate(zip(seqs, masks)):
            ids[i, : len(s)] = torch.tensor(s, dtype=torch.long)
            mask[i, : len(m)] = torch.tensor(m, dtype=torch.bool)
        return ids, mask

    def decode(self, ids: Tensor) -> list[str]:
        return self.tok.batch_decode(ids.tolist(), skip_special_tokens=True)

    # --- checkpoint record -----------------------------------------------------------------------
    def fingerprint(self) -> str:
        """SHA-256 of the vocabulary (token -> id), added tokens included."""
        vocab = self.tok.get_vocab()
        return hashlib.sha256(json.dumps(sorted(vocab.items(), key=lambda kv: kv[1])).encode()).hexdigest()

    def to_dict(self) -> dict[str, Any]:
        return {"kind": KIND, "name_or_path": self.name_or_path, "max_len": self.max_len,
                "local_files_only": self.local_files_only, "vocab_size": self.vocab_size,
                "fingerprint": self.fingerprint()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "HFTokenizer":
        """Reload the tokenizer a record names; a different vocabulary there is a DataError."""
        try:
            if d.get("kind") != KIND:
                raise ValueError(f"kind {d.get('kind')!r}")
            name, max_len, offline = str(d["name_or_path"]), int(d["max_len"]), bool(d["local_files_only"])
        except (AttributeError, KeyError, TypeError, ValueError) as e:
            raise DataError(f"not a Hugging Face tokenizer record: {e}") from None
        tok = cls.load(name, max_len, offline)
        if d.get("fingerprint") and tok.fingerprint() != d["fingerprint"]:
            raise DataError(f"the tokenizer at {name!r} is not the one the policy was trained with "
                            f"(vocabulary of {tok.vocab_size} tokens, trained with {d.get('vocab_size')})")
        return tok

    def __eq__(self, other: object) -> bool:
        return isinstance(other, HFTokenizer) and self.to_dict() == other.to_dict()

    def __repr__(self) -> str:
        return f"HFTokenizer({self.name_or_path!r}, vocab_size={self.vocab_size}, max_len={self.max_len})"


def tokenizer_from_dict(d: dict[str, Any]) -> Tokenizer | HFTokenizer:
    """The tokenizer of a policy checkpoint's record: the word tokenizer or a Hugging Face one."""
    if isinstance(d, dict) and d.get("kind") == KIND:
        return HFTokenizer.from_dict(d)
    return Tokenizer.from_dict(d)
