"""Limits announced before work: how much a command is about to do, and a bound on it.

A command that runs many rollouts (`hdca sweep`, `hdca stress`) says, before any of them and
before building its list of work, how many runs it is about to start and about how much CPU
time they take; beyond `DEFAULT_MAX_RUNS` it refuses (one line, exit 2) unless `--max-runs N`
allows at least that many. The count is computed from the sizes alone (a grid's axes, a case
count), so that a refusal of 10^6 grid points or 10^9 cases is immediate.
"""
from __future__ import annotations

# Runs a command starts without being asked: about 11 CPU-hours of errand runs
# (ERRAND_RUN_S), an afternoon on a 2-core workstation and some 30 times the default stress
# test (500 + 2 x 50 runs) and 18 times a shipped sweep (anbi, gamma: 8 points of 136 runs). A larger request is
# more likely a typo (an extra 0, a range with too many steps) than a plan, and it could not
# be interrupted before the machine was busy for days; `--max-runs N` says it is meant.
DEFAULT_MAX_RUNS = 20_000

# CPU seconds of one run, for the estimate only (measured on the office, one core of a shared
# 2-core machine; the figures vary with the world, the time limit and the machine):
ERRAND_RUN_S = 2.0        # an errand run (a test or training run, a stress errand case)
NAVIGATION_CASE_S = 0.3   # a stress navigation case (one route, a goal switched mid-way)


class LimitError(ValueError):
    """A command over its run limit: one line naming the size, the limit and the flag."""


def duration(seconds: float) -> str:
    """A CPU time as a person reads it: 40 s, 12 min, 3.5 h, 9.1 days."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.0f} min"
    if seconds < 48 * 3600:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"


def announce(what: str, runs: int, cpu_s: float, max_runs: int | None) -> str:
    """The line a command prints before its work: `what` (e.g. "stress: 500 navigation cases
    and 100 errand cases"), the runs and the estimate. Raises LimitError if `runs` exceeds
    `max_runs` (None: DEFAULT_MAX_RUNS)."""
    limit = DEFAULT_MAX_RUNS if max_runs is None else max_runs
    size = f"{what}: {runs:,} runs, about {duration(cpu_s)} of CPU time"
    if runs > limit:
        over = (f"the limit of {limit:,} runs (the default)" if max_runs is None
                else f"--max-runs {limit}")
        raise LimitError(f"{size}, over {over}; valid choices are a smaller request, or "
                         f"--max-runs {runs} (or more) to run them")
    return size
