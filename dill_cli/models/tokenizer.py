"""A tiny word-level instruction tokenizer for the CPU-default policy backbone.

Instructions in the suite are short templated English ("pick up the red cube"), so a
word vocabulary built from the training instructions is all the small backbone needs;
no sub-word model, no download. The vocabulary travels in the policy checkpoint
(``to_dict`` / ``from_dict``) so that inference encodes exactly as training did.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import Any

import torch
from torch import Tensor

from dill_cli.errors import DataError

__all__ = ["Tokenizer", "PAD_ID", "UNK_ID", "decode_ids"]

PAD_ID = 0
UNK_ID = 1
_SPECIALS = ("<pad>", "<unk>")
_WORD = re.compile(r"[a-z]+")


def _words(text: str) -> list[str]:
    """Lower-case, split on anything that is not a letter (digits and punctuation drop)."""
    return _WORD.findall(text.lower())


def decode_ids(table: list[str], ids: Tensor) -> list[str]:
    """ids (B, L) -> each row's words from ``table`` (id -> word) joined by spaces, padding dropped."""
    return [" ".join(table[i] for i in row.tolist() if i != PAD_ID) for row in ids]


class Tokenizer:
    """Word-level tokenizer: id 0 is padding, id 1 an unknown word, then the vocabulary.

    Args:
        words: the vocabulary, in id order (specials excluded); duplicates are an error.
        max_len: instructions longer than this many words are truncated.
    """

    def __init__(self, words: Iterable[str], max_len: int = 32) -> None:
        self.words = list(words)
        if max_len < 1:
            raise ValueError(f"tokenizer max_len must be >= 1, got {max_len}")
        if len(set(self.words)) != len(self.words) or any(w in _SPECIALS for w in self.words):
            raise ValueError("tokenizer vocabulary must be unique words without the special tokens")
        self.max_len = int(max_len)
        self._ids = {w: i + len(_SPECIALS) for i, w in enumerate(self.words)}

    @classmethod
    def build(cls, instructions: Iterable[str], max_len: int = 32) -> "Tokenizer":
        """A vocabulary of every word in ``instructions``, sorted (so the ids do not depend
        on the order the instructions were seen in)."""
        vocab = sorted({w for text in instructions for w in _words(text)})
        return cls(vocab, max_len=max_len)

    def extend(self, instructions: Iterable[str]) -> "Tokenizer":
        """A tokenizer with the new words of ``instructions`` appended (sorted) after the
        current vocabulary: every existing id keeps its meaning, so a pretrained policy can
        be tuned on instructions with words it never saw (grow its embedding table to
        ``vocab_size``)."""
        known = set(self.words)
        new = sorted({w for text in instructions for w in _words(text)} - known)
        return Tokenizer([*self.words, *new], max_len=self.max_len)

    @property
    def vocab_size(self) -> int:
        """Number of ids, specials included (the embedding table size)."""
        return len(self.words) + len(_SPECIALS)

    @property
    def table(self) -> list[str]:
        """The word of every id, specials first (``decode``'s lookup table)."""
        return [*_SPECIALS, *self.words]

    def encode(self, texts: list[str]) -> tuple[Tensor, Tensor]:
        """Encode a batch, right-padded to its longest instruction (at least one position).

        Returns:
            ids: LongTensor (B, L), ``PAD_ID`` after each instruction's end.
            mask: BoolTensor (B, L), True at real word positions.
        """
        if isinstance(texts, str):  # a bare string would silently become a batch of letters
            raise TypeError("Tokenizer.encode expects a list of instructions, got a str")
        seqs = [[self._ids.get(w, UNK_ID) for w in _words(t)][: self.max_len] for t in texts]
        length = max([1, *map(len, seqs)])
        ids = torch.full((len(seqs), length), PAD_ID, dtype=torch.long)
        for i, s in enumerate(seqs):
            ids[i, : len(s)] = torch.tensor(s, dtype=torch.long)
        return ids, ids != PAD_ID

    def decode(self, ids: Tensor) -> list[str]:
        """ids (B, L) -> the words joined by spaces (padding dropped, unknowns as <unk>)."""
        return decode_ids(self.table, ids)

    def to_dict(self) -> dict[str, Any]:
        """A JSON/torch.save-able record of the tokenizer."""
        return {"kind": "word", "words": list(self.words), "max_len": self.max_len}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Tokenizer":
        """Rebuild from ``to_dict``'s record; a foreign or damaged record is a DataError."""
        try:
            if d.get("kind") != "word":
                raise ValueError(f"kind {d.get('kind')!r}")
            return cls([str(w) for w in d["words"]], max_len=int(d["max_len"]))
        except (AttributeError, KeyError, TypeError, ValueError) as e:
            raise DataError(f"not a word tokenizer record: {e}") from None

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Tokenizer) and self.to_dict() == other.to_dict()

    def __repr__(self) -> str:
        return f"Tokenizer(vocab_size={self.vocab_size}, max_len={self.max_len})"
