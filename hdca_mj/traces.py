"""Activation traces on disk: every cognitive element over time, as NPZ."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from hdca_mj.util.atomic import atomic_path


def write_trace(path: str | Path, trace: dict) -> None:
    """Writes a trace (`time` (N,), `values` (N, E), `names` (E,), `mode` (N,),
    `position` (N, 2)) atomically as an uncompressed NPZ."""
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez(tmp, **trace)


def read_trace(path: str | Path) -> dict:
    with np.load(path) as f:
        return {k: f[k] for k in f.files}
