"""Tokenizer and vocabulary with VLN-CE's rules and on-disk layout.

VLN-CE tokenizes with habitat's ``VocabDict`` rules, which :func:`tokenize` reproduces: lower-case;
"'s" split off; commas and question marks removed; split on runs of characters other than
letters, digits, "_" and "-" (so "u-turn" is one token); whitespace dropped. Other punctuation
stays as tokens: "Turn left." gives ``["turn", "left", "."]``. A vocabulary lists ``<pad>`` (0),
``<unk>`` (1), ``<s>``, ``</s>`` and then the training words in order of first occurrence, as
habitat's ``VocabFromText`` does; :meth:`Vocab.to_vlnce_dict` writes the ``instruction_vocab``
block of a VLN-CE episode file.

Example:
    >>> vocab = Vocab.build(["Turn left.", "Walk past the sofa."])
    >>> vocab.encode("Turn right.", max_len=5)
    [4, 1, 6, 0, 0]
    >>> vocab.decode([4, 1, 6, 0, 0])
    'turn <unk> .'
"""

from __future__ import annotations

import hashlib
import re
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

PAD_TOKEN, UNK_TOKEN, START_TOKEN, END_TOKEN = "<pad>", "<unk>", "<s>", "</s>"
PAD_INDEX, UNK_INDEX = 0, 1
SPECIAL_TOKENS = (PAD_TOKEN, UNK_TOKEN, START_TOKEN, END_TOKEN)

_SPLIT = re.compile(r"([^\w-]+)")
_KEEP = ("'s",)
_REMOVE = (",", "?")


def tokenize(text: str) -> list[str]:
    """Tokens of ``text`` by VLN-CE's rules (see the module docstring)."""
    s = text.lower()
    for k in _KEEP:
        s = s.replace(k, " " + k)
    for r in _REMOVE:
        s = s.replace(r, "")
    return [t.strip() for t in _SPLIT.split(s) if t.strip()]


@dataclass(frozen=True)
class Vocab:
    """Index -> word list; ``words[0]`` is ``<pad>`` and ``words[1]`` is ``<unk>``."""

    words: tuple[str, ...]

    def __post_init__(self) -> None:
        if len(self.words) < 2 or self.words[:2] != (PAD_TOKEN, UNK_TOKEN):
            raise ValueError(
                f"Vocab.words: must start with {PAD_TOKEN!r}, {UNK_TOKEN!r}; "
                f"got {list(self.words[:2])!r}"
            )
        if len(set(self.words)) != len(self.words):
            dup = [w for w, n in Counter(self.words).items() if n > 1]
            raise ValueError(f"Vocab.words: repeated words {dup[:5]!r}")

    @classmethod
    def build(cls, texts: Iterable[str], min_count: int = 1) -> Vocab:
        """Vocabulary of the words occurring at least ``min_count`` times in ``texts`` (training
        instructions only: held-out words must map to ``<unk>``)."""
        if not isinstance(min_count, int) or min_count < 1:
            raise ValueError(f"Vocab.build: min_count must be an int >= 1, got {min_count!r}")
        counts: Counter[str] = Counter()
        for text in texts:
            counts.update(tokenize(text))
        kept = [w for w, n in counts.items() if n >= min_count and w not in SPECIAL_TOKENS]
        return cls(SPECIAL_TOKENS + tuple(kept))

    @cached_property
    def digest(self) -> str:
        """First 16 hex digits of the SHA-256 of the words in index order: two vocabularies
        tokenise alike exactly when their digests agree."""
        return hashlib.sha256("\n".join(self.words).encode()).hexdigest()[:16]

    @cached_property
    def stoi(self) -> dict[str, int]:
        return {w: i for i, w in enumerate(self.words)}

    def __len__(self) -> int:
        return len(self.words)

    def encode(self, text: str, max_len: int | None = None) -> list[int]:
        """Token ids of ``text``, unknown words as ``UNK_INDEX``; with ``max_len``, truncated or
        padded with ``PAD_INDEX`` to exactly that length (VLN-CE pads to 200)."""
        ids = [self.stoi.get(t, UNK_INDEX) for t in tokenize(text)]
        if max_len is None:
            return ids
        if not isinstance(max_len, int) or max_len < 1:
            raise ValueError(f"Vocab.encode: max_len must be a positive int, got {max_len!r}")
        return ids[:max_len] + [PAD_INDEX] * max(0, max_len - len(ids))

    def translation(self, to: Vocab) -> tuple[int, ...]:
        """For every id of this vocabulary, ``to``'s id of the same word (``UNK_INDEX`` where
        ``to`` lacks it): ``ids`` tokenised here read in ``to`` as ``[table[i] for i in ids]``.

        >>> Vocab(("<pad>", "<unk>", "go", "left")).translation(Vocab(("<pad>", "<unk>", "left")))
        (0, 1, 1, 2)
        """
        return tuple(to.stoi.get(w, UNK_INDEX) for w in self.words)

    def decode(self, ids: Sequence[int]) -> str:
        """Space-joined tokens of ``ids``, padding left out."""
        bad = [i for i in ids if not 0 <= int(i) < len(self.words)]
        if bad:
            raise ValueError(f"Vocab.decode: ids {bad[:5]!r} outside 0..{len(self.words) - 1}")
        return " ".join(self.words[int(i)] for i in ids if int(i) != PAD_INDEX)

    def to_vlnce_dict(self) -> dict[str, Any]:
        """The ``instruction_vocab`` block of a VLN-CE episode file."""
        stoi = dict(self.stoi)
        return {
            "word_list": list(self.words),
            "word2idx_dict": stoi,
            "stoi": dict(stoi),
            "itos": list(self.words),
            "num_vocab": len(self.words),
            "UNK_INDEX": UNK_INDEX,
            "PAD_INDEX": PAD_INDEX,
        }

    @classmethod
    def from_vlnce_dict(cls, data: dict[str, Any], source: str = "<dict>") -> Vocab:
        """Read an ``instruction_vocab`` block; inconsistent blocks raise ``ValueError`` naming
        ``source`` and the key."""
        if not isinstance(data, dict) or "word_list" not in data:
            raise ValueError(f"{source}: instruction_vocab needs a 'word_list' list")
        words = data["word_list"]
        if not isinstance(words, list) or not all(isinstance(w, str) for w in words):
            raise ValueError(f"{source}: instruction_vocab.word_list must be a list of strings")
        for key in ("word2idx_dict", "stoi"):
            table = data.get(key)
            if table is not None and table != {w: i for i, w in enumerate(words)}:
                raise ValueError(f"{source}: instruction_vocab.{key} disagrees with word_list")
        for key, want in (("itos", words), ("num_vocab", len(words))):
            if key in data and data[key] != want:
                raise ValueError(f"{source}: instruction_vocab.{key} disagrees with word_list")
        for key, want in (("PAD_INDEX", PAD_INDEX), ("UNK_INDEX", UNK_INDEX)):
            if data.get(key, want) != want:
                raise ValueError(
                    f"{source}: instruction_vocab.{key} is {data[key]!r}, expected {want}"
                )
        try:
            return cls(tuple(words))
        except ValueError as e:
            raise ValueError(f"{source}: instruction_vocab: {e}") from None
