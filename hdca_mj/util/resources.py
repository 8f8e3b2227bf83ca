"""Where the data folders (assets, tasks, experiments) are, installed or not."""
from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parents[1]   # hdca_mj/


def data_dir(name: str) -> Path:
    """The folder `name` (one of assets, tasks, experiments).

    A wheel ships them as `hdca_mj/_data/NAME`; a source checkout (editable install, tests)
    keeps them at the top of the repository.
    """
    if name not in ("assets", "tasks", "experiments"):
        raise ValueError(f"data folder {name!r}: valid choices are assets, tasks, experiments")
    for candidate in (_PACKAGE / "_data" / name, _PACKAGE.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"data folder {name!r} not found beside the package ({_PACKAGE})")
