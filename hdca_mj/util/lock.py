"""One command per output: a lock file in the output folder (or beside the output file).

A command that writes an output folder holds `FOLDER/.hdca.lock` while it runs (an output
file, `hdca train --out c.json` or `hdca video --out v.mp4`: `.c.json.hdca.lock` beside it):
an exclusive `fcntl.flock` on it, with the holder's pid, command and start time written into
it. A second command on the same output is refused at once, in one line naming the output
and the holder. The kernel releases a flock when its process ends, however it ends, so a lock
left by a process killed outright (`kill -9`) is taken over by the next command, which says
so. The lock file is removed when the command ends; a folder the command created and left
empty (bad input) is removed too, so that a refused command leaves nothing behind.

The lock's file descriptor is not inherited by worker processes or subprocesses (Python's
descriptors are non-inheritable), so the lock ends with the main process.
"""
from __future__ import annotations

import contextlib
import fcntl
import os
import time
from pathlib import Path
from typing import Iterator

FOLDER_LOCK = ".hdca.lock"


class LockError(ValueError):
    """An output another command is writing: one line naming it and the holder."""


def lock_path(output: str | Path, folder: bool) -> Path:
    """The lock file of an output folder (inside it) or an output file (beside it)."""
    output = Path(output)
    return output / FOLDER_LOCK if folder else output.parent / f".{output.name}.hdca.lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _holder(text: str) -> tuple[int | None, str]:
    """(pid, description) of a lock file's text ("pid\\ncommand\\nstart time")."""
    lines = text.splitlines()
    try:
        pid = int(lines[0])
    except (IndexError, ValueError):
        return None, "another hdca command"
    what = " ".join(x for x in lines[1:2] if x) or "hdca"
    since = f", since {lines[2]}" if len(lines) > 2 and lines[2] else ""
    return pid, f"pid {pid}: {what}{since}"


def _make_folders(folder: Path) -> list[Path] | None:
    """Creates `folder` and its missing parents; the ones created (innermost first), or None
    if it cannot be made (a file in the way, no permission: the command's own check says
    so)."""
    missing = []
    p = folder
    while not p.exists():
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    if p.exists() and not p.is_dir():
        return None
    created = []
    for q in reversed(missing):
        try:
            q.mkdir()
        except FileExistsError:
            continue
        except OSError:
            return None
        created.append(q)
    return list(reversed(created))


@contextlib.contextmanager
def holding(output: str | Path, folder: bool, command: str,
            say=lambda s: None) -> Iterator[None]:
    """Holds the lock of `output` (a folder with `folder`, else a file) while the block runs;
    LockError if another command holds it. `say` gets the line about a stale lock taken
    over. An output that cannot be locked (its folder cannot be made) is left to the command
    to report."""
    output = Path(output)
    where = output if folder else output.parent
    if where.exists() and not where.is_dir():
        yield
        return
    created = _make_folders(where)
    if created is None:
        yield
        return
    path = lock_path(output, folder)
    fd = None
    try:
        fd = _acquire(path, output, command, say)
    except OSError:   # e.g. a read-only folder: the command's own check reports it
        fd = None
    try:
        yield
    finally:
        if fd is not None:
            with contextlib.suppress(OSError):
                os.unlink(path)      # first, while held: a waiter sees another inode
            os.close(fd)
        for q in created:            # innermost first: only the folders made here, if empty
            with contextlib.suppress(OSError):
                q.rmdir()


def _acquire(path: Path, output: Path, command: str, say) -> int:
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            text = os.read(fd, 4096).decode(errors="replace")
            os.close(fd)
            _, holder = _holder(text)
            raise LockError(f"{output}: in use by another hdca command ({holder}); valid "
                            f"choices are another output {'folder' if path.name == FOLDER_LOCK else 'file'}, "
                            "or waiting until that command ends") from None
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if not same:                 # removed by its holder in between: take the new one
            os.close(fd)
            continue
        left = os.read(fd, 4096).decode(errors="replace")
        if left.strip():
            pid, holder = _holder(left)
            state = ("no longer running" if pid is None or not _alive(pid)
                     else "no longer holding it")
            say(f"note: {output}: taking over the lock left by {holder} ({state})")
        os.lseek(fd, 0, os.SEEK_SET)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n{command}\n{time.strftime('%Y-%m-%d %H:%M:%S')}\n"
                 .encode())
        return fd
