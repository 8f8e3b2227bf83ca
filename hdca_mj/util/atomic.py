"""Atomic output: a file is either absent, the old one, or the whole new one.

Every file the project writes goes through `atomic_path` (or `atomic_paths` for a set of
files): the content is written to a temporary file in the same folder, which replaces the
target only once it is complete. A write that fails (full disk, a folder in the way, a value
JSON cannot hold) raises `OutputError`, whose one-line message names the real target, never
the temporary file. Only the main process writes: worker processes return results.
"""
from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator, Sequence


# The temporary files of the atomic writes under way -> the targets they become: a write
# into a temporary path that is itself atomic (a plot saved into the temporary file of a set
# of outputs) names the real target when it fails, never a temporary file.
_TARGETS: dict[str, Path] = {}


def _target(path: str | Path) -> str | Path:
    """`path`, or the real target a temporary path (of any depth) will become."""
    seen = 0
    while str(path) in _TARGETS and seen < 16:
        path, seen = _TARGETS[str(path)], seen + 1
    return path


class OutputError(OSError):
    """An output that could not be written; `str()` names the target path and the reason
    (the real target, where `path` is a temporary file of an atomic write under way)."""

    def __init__(self, path: str | Path, reason: str):
        path = _target(path)
        super().__init__(f"cannot write {path}: {reason}")
        self.path = Path(path)
        self.reason = reason

    def __str__(self) -> str:
        return self.args[0]


def check_writable(path: str | Path, folder: bool = False) -> None:
    """Before any work: can `path` (a file, or a folder with `folder`) be written? Its
    nearest existing ancestor must be a folder this process may write into. Creates nothing
    (a command that stops on bad input leaves no folder behind); OutputError otherwise."""
    path = Path(path)
    probe = path if folder else path.parent
    probe = probe if str(probe) else Path(".")
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise OutputError(path, f"{probe} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(path, f"permission denied (the folder {probe} is not writable)")


def _reason(e: BaseException) -> str:
    if isinstance(e, OSError):
        return e.strerror or str(e)
    return str(e)


@contextlib.contextmanager
def atomic_paths(paths: Sequence[str | Path], suffixes: Sequence[str] | None = None
                 ) -> Iterator[list[Path]]:
    """Yields one temporary path beside each of `paths`; once the block succeeds they all
    replace their targets (with the permissions of a newly created file); on any exception
    every temporary file is removed and no target is touched. An OSError (or a value that
    cannot be serialised) while writing becomes an `OutputError` naming the target."""
    paths = [Path(p) for p in paths]
    suffixes = list(suffixes) if suffixes is not None else [".tmp"] * len(paths)
    tmps: list[Path] = []
    current = paths[0] if paths else None
    try:
        try:
            for path, suffix in zip(paths, suffixes):
                current = path
                path.parent.mkdir(parents=True, exist_ok=True)
                fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.",
                                           suffix=suffix)
                os.close(fd)
                tmps.append(Path(tmp))
                _TARGETS[str(tmp)] = path
        except OSError as e:
            raise OutputError(current, _reason(e)) from None
        try:
            yield tmps
        except OSError as e:
            if isinstance(e, OutputError):
                raise
            # The failing file is the one the temporary path names, if it does.
            name = getattr(e, "filename", None)
            target = next((p for p, t in zip(paths, tmps) if name and str(t) == str(name)),
                          paths[0] if len(paths) == 1 else None)
            raise OutputError(target or ", ".join(map(str, paths)), _reason(e)) from None
        umask = os.umask(0)
        os.umask(umask)
        for path, tmp in zip(paths, tmps):
            current = path
            try:
                os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600
                os.replace(tmp, path)
            except OSError as e:
                raise OutputError(path, _reason(e)) from None
    finally:
        for tmp in tmps:
            _TARGETS.pop(str(tmp), None)
            if os.path.exists(tmp):
                os.unlink(tmp)


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str = ".tmp") -> Iterator[Path]:
    """Yields a temporary path beside `path`; on success it becomes `path`, on any
    exception it is removed (see `atomic_paths`)."""
    with atomic_paths([path], [suffix]) as (tmp,):
        yield tmp


def write_text_atomic(path: str | Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def json_text(data: Any, path: str | Path = "JSON output") -> str:
    """Strict JSON (no NaN or Infinity, which JSON does not have), indented."""
    try:
        return json.dumps(data, indent=1, allow_nan=False) + "\n"
    except (ValueError, TypeError) as e:
        raise OutputError(path, f"not JSON-serialisable ({e})") from None


def write_json_atomic(path: str | Path, data: Any) -> None:
    """Writes `data` as indented, strict JSON, atomically (serialisation errors leave no
    file and name `path`)."""
    write_text_atomic(path, json_text(data, path))
