"""Stand-ins for downloaded model files, for measuring and testing the model plug-ins offline
(no weights exist on these machines, and none are downloaded)."""

from __future__ import annotations

import json
from pathlib import Path


def clip_tokenizer(folder: Path):
    """A CLIP BPE tokenizer over single letters, written to ``folder`` (``vocab.json``,
    ``merges.txt``) and loaded from there (SAM 3's text encoder reads CLIP tokens)."""
    from transformers import CLIPTokenizer

    vocab = {"<|startoftext|>": 0, "<|endoftext|>": 1}
    for letter in "abcdefghijklmnopqrstuvwxyz":
        vocab[letter] = len(vocab)
        vocab[letter + "</w>"] = len(vocab)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "vocab.json").write_text(json.dumps(vocab))
    (folder / "merges.txt").write_text("#version: 0.2\n")
    return CLIPTokenizer(vocab_file=str(folder / "vocab.json"), merges_file=str(folder / "merges.txt"))
