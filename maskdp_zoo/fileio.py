"""Atomic file writes: write to a temporary file in the target folder, then rename it into place,
so a reader (or a crash) never sees half a file. `atomic_write` is the envs package's (which
imports nothing from maskdp_zoo), shared here. `sha256` names a file's exact bytes."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from maskdp_envs.npz import atomic_write

__all__ = ["atomic_write", "atomic_write_text", "sha256"]


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text))


def sha256(path: str | os.PathLike) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
