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
"""
from __future__ import annotations

import dataclasses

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

    def to_dict(self) -> dict:
        out = {"time": round(self.time, 6), "from": self.source, "to": self.target,
               "cause": self.cause, "deliberated": self.deliberated}
        if self.sequence is not None:
            out["sequence"] = self.sequence
            out["precluded"] = self.precluded
        return out


def completion_reset(state: CognitiveState, task: int) -> None:
    """The reset of a completion transition: I_task to the minimum, "task done" to true."""
    state.intentions[task] = MIN_ACTIVATION
    state.set_done(task)


def mode_name(tasks: tuple[str, ...], mode: int | None) -> str:
    if mode is None:
        return "start"
    return "finished" if mode == FINISHED else tasks[mode]
