"""Content hashes: a short SHA-256 of canonical JSON (what fingerprints, config hashes and
domain fingerprints are made of)."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any


def digest(*parts: Any) -> str:
    """A 16-hex-digit SHA-256 of `parts` as canonical JSON (tuples as lists)."""
    text = json.dumps(parts, sort_keys=True, separators=(",", ":"), default=_default)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _default(x: Any) -> Any:
    if hasattr(x, "tolist"):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"cannot fingerprint {type(x).__name__}")
