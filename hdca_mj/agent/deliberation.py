"""Deliberative task sequencing (paper, section 2.1).

Deliberation runs only on mode transitions, and only when the current task was interrupted
or when the next task must be chosen among candidates whose intentions are essentially equal
(within the tie margin of the highest). It derives a utility for every candidate task from
its intention activation and, for AR, geography (the distance bias: path distance from where
the agent stands) and task knowledge (the minimal-effort rule: a task redundant with one
already done is precluded). It orders the whole remaining sequence by decreasing utility and
writes activations back: earlier tasks higher, precluded tasks highly negative.
"""
from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class DeliberationParams:
    tie_margin: float        # activation
    top_level: float         # activation written for the first task of the sequence
    level_step: float        # activation between consecutive tasks of the sequence
    precluded_level: float   # activation written for precluded tasks
    distance_weight: float   # activation per metre (distance bias)


def candidates(intentions: np.ndarray, remaining: np.ndarray) -> np.ndarray:
    """Indices of the tasks the agent may perform: not done and with positive intention."""
    return np.flatnonzero(remaining & (intentions > 0.0))


def essentially_equal(intentions: np.ndarray, options: np.ndarray, margin: float) -> bool:
    """True when at least two options lie within `margin` of the highest intention (closer
    than `margin`, or exactly equal: with margin 0 only exact ties)."""
    if len(options) < 2:
        return False
    values = np.sort(intentions[options])[::-1]
    gap = values[0] - values[1]
    return bool(gap < margin or gap == 0.0)


@dataclasses.dataclass
class Plan:
    sequence: list[int]      # task indices, first to last
    precluded: list[int]
    utilities: dict[int, float]
    intentions: dict[int, float] = dataclasses.field(default_factory=dict)   # before write-back
    distance_terms: dict[int, float] = dataclasses.field(default_factory=dict)  # subtracted
    distances: dict[int, float] = dataclasses.field(default_factory=dict)   # m (distance bias)
    tie_break_decided: bool = False   # the first task's utility equals another candidate's

    def candidates(self, tasks: tuple[str, ...]) -> list[dict]:
        """Every candidate in sequence order: task, intention, distance term, utility (and
        path distance where the distance bias read it); rounded to 1e-6."""
        out = []
        for a in self.sequence:
            c = {"task": tasks[a], "intention": round(self.intentions[a], 6),
                 "distance_term": round(self.distance_terms[a], 6),
                 "utility": round(self.utilities[a], 6)}
            if a in self.distances:
                c["distance_m"] = round(self.distances[a], 6)
            out.append(c)
        return out


def effort_precluded(remaining: np.ndarray, done: np.ndarray, redundancy: np.ndarray
                     ) -> list[int]:
    """The minimal-effort rule's precluded tasks: the remaining ones redundant with a done
    one (r_ab done_b nonzero for some b)."""
    return [int(a) for a in np.flatnonzero(remaining) if np.any(redundancy[a] * done)]


def deliberate(intentions: np.ndarray, remaining: np.ndarray, done: np.ndarray,
               redundancy: np.ndarray, distances: np.ndarray | None,
               distance_bias: bool, minimal_effort: bool,
               p: DeliberationParams, priorities: np.ndarray | None = None,
               deferred: list[int] | None = None, unavailable: list[int] | None = None
               ) -> Plan:
    """Orders the remaining tasks and writes activations back into `intentions` (in place).

    Args:
      intentions: (T,) intention activations; modified in place.
      remaining: (T,) bool, tasks not yet done.
      done: (T,) bool, tasks done.
      redundancy: (T, T) r_ab; a task redundant with a done one is precluded under the
        minimal-effort rule.
      distances: (T,) path distance (m) from the agent to each task's target (distance bias).
      priorities: (T,) the agent's standing task priorities (its initial intentions): they
        order tasks whose utilities are exactly equal (intentions clipped at the same bound).
      deferred: tasks the agent believes it cannot do now but later (its world beliefs,
        e.g. the target is closed): ordered after every other candidate, by utility, whatever
        their intention (they stay to be done).
      unavailable: tasks the agent believes it can never do (e.g. the target is empty):
        precluded.
    """
    precluded = effort_precluded(remaining, done, redundancy) if minimal_effort else []
    if unavailable:
        precluded += [int(a) for a in unavailable if remaining[a] and a not in precluded]
    later = [int(a) for a in deferred or () if remaining[a] and a not in precluded]
    options = [int(a) for a in candidates(intentions, remaining)
               if a not in precluded and a not in later]
    utilities, before, terms, metres = {}, {}, {}, {}
    for a in options + later:
        before[a] = u = float(intentions[a])
        terms[a] = 0.0
        if distance_bias:
            metres[a] = float(distances[a])
            terms[a] = p.distance_weight * metres[a]
            u -= terms[a]
        utilities[a] = u
    # Decreasing utility; exactly equal utilities by standing priority (None: none), then
    # file order; deferred tasks after every other candidate, in the same order.
    prio = priorities if priorities is not None else np.zeros(len(intentions))
    order = lambda a: (-utilities[a], -prio[a], a)
    sequence = sorted(options, key=order) + sorted(later, key=order)
    tie = len(sequence) > 1 and utilities[sequence[0]] == utilities[sequence[1]]
    for rank, a in enumerate(sequence):
        intentions[a] = max(p.top_level - rank * p.level_step, 0.5 * p.level_step)
    for a in precluded:
        intentions[a] = p.precluded_level
    return Plan(sequence, precluded, utilities, before, terms, metres, bool(tie))
