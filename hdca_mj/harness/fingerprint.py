"""Fingerprints: a short hash of everything that determines a saved result.

A saved test run or learned-coefficients file carries `config_hash`, the hash of its inputs:
the resolved domain (file plus experiment overrides), the experiment settings that affect
it, the world (its manifest, MJCF and the courier template) and the code version (the package version and the source
of every module that a run executes). `--resume` reuses a saved result only when its hash
equals the one the current inputs give; anything else is discarded and run again.
"""
from __future__ import annotations

import functools
import hashlib
from pathlib import Path

import hdca_mj
from hdca_mj.util.hashing import digest  # noqa: F401  (the hashes are made of it)
from hdca_mj.util.resources import data_dir

_PACKAGE = Path(hdca_mj.__file__).resolve().parent
# The modules a training or test run executes (reports, plots, video and the CLI do not
# change a run's record).
_RUN_SOURCES = ("agent", "suite", "rollout.py", "harness/spec.py", "harness/training.py",
                "harness/testing.py", "util/atomic.py", "util/geometry.py", "util/pyfloat.py",
                "util/toml.py")


@functools.lru_cache(maxsize=None)
def code_version() -> str:
    """The package version and a hash of the source of the modules runs execute."""
    h = hashlib.sha256(hdca_mj.__version__.encode())
    for name in _RUN_SOURCES:
        p = _PACKAGE / name
        files = sorted(p.rglob("*.py")) if p.is_dir() else [p]
        for f in files:
            h.update(str(f.relative_to(_PACKAGE)).encode())
            h.update(f.read_bytes())
    return f"{hdca_mj.__version__}+{h.hexdigest()[:12]}"


def file_digest(path: str | Path, full: bool = False) -> str:
    """The SHA-256 of a file's bytes: 16 hex digits, or all 64 with `full`."""
    h = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    return h if full else h[:16]


@functools.lru_cache(maxsize=None)
def world_version(world: str | None = None) -> str:
    """A hash of the world's files (manifest, MJCF, courier template; default: the office):
    the one world hash of the package (run and training hashes, sweep points)."""
    from hdca_mj.suite.world import load_world
    return load_world(world).digest()
