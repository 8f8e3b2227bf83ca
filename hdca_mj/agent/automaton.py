"""The hybrid automaton (paper, section 2.3.1 and Figure 2).

One mode per task, plus `FINISHED`. In a task's mode the agent navigates to the task's target
while the cognitive ODEs evolve. Transitions are instantaneous; their guards are:

  completed    the world reports the task's errand done (arrival within the service radius
               and service); its reset: I_task = -10 and "task done" = +10 (Bbar = -10);
  overtaken    another remaining task's intention rises above the current one;
  dropped      the current intention is no longer positive;
  interrupted  something outside the agent stops the current task (`HDCAAgent.interrupt`).

After a guard fires the next mode is the remaining task with the highest positive intention
(deliberation may first rewrite intentions); with none, the agent is FINISHED.

The guards and the choice of the next mode are the functions below; `HDCAAgent.step` calls
them each tick (discrete guards before the cognitive step, continuous ones after it).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from hdca_mj.agent.cognition import CognitiveState

FINISHED = -1
MIN_ACTIVATION = -10.0


@dataclasses.dataclass
class Transition:
    """One mode transition: when, from which mode to which, why, and whether deliberated."""

    time: float
    source: str
    target: str
    cause: str
    deliberated: bool
    sequence: list[str] | None = None   # the deliberated task order, if any
    precluded: list[str] | None = None
    candidates: list[dict] | None = None  # deliberated: each candidate's utility and parts
    tie_break_decided: bool | None = None  # deliberated: the tie-break chose the first task

    def to_dict(self) -> dict:
        out = {"time": round(self.time, 6), "from": self.source, "to": self.target,
               "cause": self.cause, "deliberated": self.deliberated}
        if self.sequence is not None:
            out["sequence"] = self.sequence
            out["precluded"] = self.precluded
        elif self.precluded:     # the minimal-effort rule without deliberation (mechanisms)
            out["precluded"] = self.precluded
        if self.candidates is not None:
            out["candidates"] = self.candidates
            out["tie_break_decided"] = bool(self.tie_break_decided)
        return out


def completed_guard(serviced: np.ndarray, beliefs: np.ndarray, n_completed: int
                    ) -> np.ndarray:
    """The *completed* guard: the tasks the world reports serviced (serviced > 0.5) that
    the agent does not yet believe done (beliefs "task done" not positive). `n_completed`
    (tasks already reset) makes the usual case, nothing new, a single count."""
    if len(list(filter(_ABOVE_HALF, serviced.tolist()))) == n_completed:
        return NOTHING_NEW
    return np.flatnonzero((serviced > 0.5) & ~(beliefs > 0))


NOTHING_NEW = np.zeros(0, dtype=int)     # `completed_guard`'s answer when nothing is new
NOTHING_NEW.flags.writeable = False
_ABOVE_HALF = (0.5).__lt__      # v > 0.5 (False for NaN), as a C-level filter


def discrete_guard(mode: int | None, newly_completed: np.ndarray,
                   interrupted: str | None) -> str | None:
    """The cause of a transition before the cognitive step, or None: `start` (no mode
    yet), an interruption (its cause), or `completed`."""
    if mode is None:
        return "start"
    if interrupted:
        return interrupted
    if len(newly_completed):
        return "completed"
    return None


def continuous_guard(intentions: np.ndarray, mode: int, remaining: np.ndarray) -> str | None:
    """The cause of a transition after the cognitive step, or None: *dropped* (the current
    intention is no longer positive) or *overtaken* (a remaining task's intention rose
    above the current one). `remaining`: indices of the tasks not done."""
    values = intentions.tolist()
    current = values[mode]
    if current <= 0.0:
        return "dropped"
    above = False
    for a in remaining.tolist():
        v = values[a]
        if v != v:                      # NaN: no maximum (NumPy's), so none rose above
            return None
        above = above or v > current
    return "overtaken" if above else None


def next_mode(intentions: np.ndarray, options: np.ndarray) -> int:
    """The remaining task with the highest positive intention (`options`: the candidates,
    not done and positive), or FINISHED if there is none."""
    return int(options[np.argmax(intentions[options])]) if len(options) else FINISHED


def completion_reset(state: CognitiveState, task: int) -> None:
    """The reset of a completion transition: I_task to the minimum, "task done" to true."""
    state.intentions[task] = MIN_ACTIVATION
    state.set_done(task)


def mode_name(tasks: tuple[str, ...], mode: int | None) -> str:
    if mode is None:
        return "start"
    return "finished" if mode == FINISHED else tasks[mode]
