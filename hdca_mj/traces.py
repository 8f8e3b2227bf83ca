"""Activation traces on disk: every cognitive element over time, as NPZ."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np


def write_trace(path: str | Path, trace: dict) -> None:
    """Writes a trace (`time` (N,), `values` (N, E), `names` (E,), `mode` (N,),
    `position` (N, 2)) atomically as an uncompressed NPZ."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".npz")
    os.close(fd)
    try:
        np.savez(tmp, **trace)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def read_trace(path: str | Path) -> dict:
    with np.load(path) as f:
        return {k: f[k] for k in f.files}
