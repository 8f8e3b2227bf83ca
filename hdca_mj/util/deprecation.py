"""Deprecated names that still work: one line of warning, and the replacement.

Names users' files and scripts already use (a claim predicate, a summary key, a suite
domain, a Python name) keep working for a while; each use warns once with the name to use
instead (CHANGELOG.md lists them). Python names warn with `DeprecationWarning` (shown by
pytest and in `__main__`); names in data files warn with `FileDeprecationWarning`, a
`FutureWarning`, which Python shows by default and the command line prints on one line."""
from __future__ import annotations

import warnings


class FileDeprecationWarning(FutureWarning):
    """A deprecated name in a user's file (experiment, domain, world)."""


def deprecated_in_file(message: str) -> None:
    """Warn (once per message) that a file uses a deprecated name."""
    warnings.warn(message, FileDeprecationWarning, stacklevel=3)


def deprecated_name(message: str, stacklevel: int = 3) -> None:
    """Warn that Python code uses a deprecated name."""
    warnings.warn(message, DeprecationWarning, stacklevel=stacklevel)
