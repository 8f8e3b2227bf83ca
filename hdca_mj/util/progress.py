"""Progress of long commands: a tqdm bar with rate and time left on a terminal, plain
timestamped lines (at every tenth of the work, and at the end) in a log.

One class for every long command (experiments, reproduce, ablate, stress, sweeps, the
atlas): `Progress(total, say, desc=..., unit=...)`, `update(n)`, `note(message)`,
`close()`. `say` prints a line (the command line's own printer); on a terminal (stderr a
tty) the bar is drawn on stderr and notes are written above it."""
from __future__ import annotations

import math
import sys
import time
from typing import Callable


class Progress:
    """Work done, per second, time left: a tqdm bar on a terminal, plain lines else."""

    def __init__(self, total: int, say: Callable[[str], None], tty: bool | None = None,
                 desc: str = "sweep", unit: str = "run", lines: bool = False):
        self.say = say
        self.total = total
        self.done = 0
        self.desc, self.unit = desc, unit
        self.t0 = time.perf_counter()
        self.last = 0.0
        self._lines = lines          # plain lines at every tenth (off: notes only)
        self._next_tenth = 1
        tty = sys.stderr.isatty() if tty is None else tty
        self.bar = None
        if tty:
            from tqdm import tqdm
            self.bar = tqdm(total=total, unit=unit, desc=desc, dynamic_ncols=True)

    def add_total(self, n: int) -> None:
        self.total += n
        if self.bar is not None:
            self.bar.total = self.total
            self.bar.refresh()

    def update(self, n: int = 1) -> None:
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
        elif self._lines and self.total:
            tenth = self.done * 10 // self.total
            if tenth >= self._next_tenth:
                self._next_tenth = tenth + 1
                self.say(f"[{time.strftime('%H:%M:%S')}] {self.desc}: {self.line()}")

    def line(self) -> str:
        dt = time.perf_counter() - self.t0
        rate = self.done / dt if dt > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        return (f"{self.done}/{self.total} {self.unit}s, {rate:.2f} {self.unit}s/s, "
                f"{'?' if math.isnan(left) else f'{left:.0f}'} s left")

    def note(self, msg: str) -> None:
        if self.bar is not None:
            self.bar.write(msg)
        else:
            self.say(f"{msg} [{self.line()}]")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
