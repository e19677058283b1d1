"""Atomic file writes: write a temporary file in the target's folder, then os.replace it.

A reader (or a crashed run) sees either the previous complete file or the new complete
file, never a half-written one.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["atomic_write_text", "atomic_write_bytes", "atomic_export_layer", "atomic_save_npz"]


def _temporary(path: Path, suffix: str) -> Path:
    return path.with_name(f".{path.stem}.tmp-{os.getpid()}{suffix}")


def _replace(tmp: Path, path: Path) -> None:
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    path = Path(path)
    tmp = _temporary(path, path.suffix)
    tmp.write_text(text)
    _replace(tmp, path)


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (a PNG rendered into memory, say)."""
    path = Path(path)
    tmp = _temporary(path, path.suffix)
    tmp.write_bytes(data)
    _replace(tmp, path)


def atomic_export_layer(layer, path) -> None:
    """Export an Sdf layer to ``path`` atomically (the file format follows the path's suffix)."""
    path = Path(path)
    tmp = _temporary(path, path.suffix)
    if not layer.Export(str(tmp)):
        raise OSError(f"could not write the USD layer {tmp}")
    _replace(tmp, path)


def atomic_save_npz(path, arrays: dict) -> None:
    """Save numpy arrays to ``path`` (.npz, uncompressed) atomically."""
    path = Path(path)
    tmp = _temporary(path, ".npz")
    with open(tmp, "wb") as f:
        np.savez(f, **arrays)
    _replace(tmp, path)
