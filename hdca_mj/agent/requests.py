"""Requests over time: errands that arrive during the run (ours, issue 26; the paper's
errands are all known at the start, and its deliberation is invoked "if the current task is
unexpectedly interrupted", section 2.1).

What the agent perceives is the suite's (`hdca_mj.suite.requests`): per target, whether it
perceives the target's requests now (`request_seen`), how many are open there
(`request_open`), and how many it has served there (`requests_served`). It remembers the
last count it perceived at each target. Each tick, before the automaton's discrete guards:

  * completion: a task is completed when the world reports it newly serviced (`serviced`
    rising) or a request served at its target (`requests_served` rising), and no request
    is left open there: a target serves again, so completion is an edge, not a level; a
    courier with requests left at its target stays in the task's mode and asks again (one
    request per service, one service per control tick) until none is left;
  * a request perceived open at a task's target is a belief ("a request is open there"); if
    the task is believed done it is *reopened*: its done belief back to not done (B = -10,
    Bbar = +10), so eq. 5's belief terms and the desire's drive act on it again;
  * while believed, the belief feeds the task's intention, `[requests] intention` (1/s) of
    the domain file (`feed`, after the cognitive step);
  * the request interrupts the current task (a transition with cause `request:TARGET`, a
    forced deliberation) on the first tick its task is a candidate (not done, intention
    > 0): at once for a task not yet done, a few seconds later for a reopened one whose
    intention climbs from the bound; not when the task is the current one, nor at the start
    (the start's own selection sees it);
  * a task with a believed request is its own errand, redundant with no other: the
    minimal-effort rule (deliberation) does not preclude it because a task of its
    redundancy set is done (`redundancy`);
  * a request perceived served by another courier (the target's count back to 0 while the
    agent still believes the task reopened) makes the task done again (the completion reset,
    I = -10, B = +10), and interrupts it (cause `request_gone:TARGET`) if it is the current
    task.

A finished agent keeps its cognition running while the run has requests (it waits where it
is, or parks with several couriers), so that a reopened task's intention can climb and the
request's interruption bring it back. Every perception is in `log` with its time.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from hdca_mj.agent.automaton import completion_reset
from hdca_mj.agent.cognition import BELIEF_FALSE, BELIEF_TRUE


class RequestBeliefs:
    """One agent's beliefs about requests at its tasks' targets."""

    def __init__(self, agent):
        self.agent = agent
        domain = agent.domain
        if "requests" not in domain.parameters:
            raise ValueError(f"domain {domain.name!r}: the run has requests (world events of "
                             "type requests) but the domain file has no [requests] section "
                             "(intention = {value, unit = \"1/s\", why})")
        self.link = float(domain.param("requests", "intention"))
        n = len(domain.tasks)
        self.known = [0] * n                   # the last open count perceived per task
        self.open = [False] * n                # believed: a request is open at its target
        self.reopened = [False] * n            # its done belief reopened by a request
        self.pending: set[int] = set()         # believed requests that have not interrupted
        # when each task was last reopened by a request (s; -inf: never): a teammate's
        # done report older than that is of an earlier service (`hdca_mj.agent.team`)
        self.opened_at = [-np.inf] * n
        self._serviced = [False] * n
        self._served = [0.0] * n
        self.log: list[dict] = []

    def _row(self, observation, key) -> list[float]:
        values = observation[key][self.agent.courier]
        rows = self.agent.target_rows
        return (values[rows] if rows is not None else values).tolist()

    # ------------------------------------------------------------------ per tick
    def completed(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """The tasks completed this tick (the completed guard with requests): newly
        serviced, or a request newly served at their target; not believed done."""
        serviced = [v > 0.5 for v in self._row(observation, "serviced")]
        served = self._row(observation, "requests_served")
        left = self._row(observation, "request_open")
        done = self.agent.done.tolist()
        newly = [a for a in range(len(done)) if not done[a] and not left[a] > 0 and (
            (serviced[a] and not self._serviced[a]) or served[a] > self._served[a])]
        for a in range(len(done)):          # (an edge kept until its task completes)
            if a in newly or not (serviced[a] and not self._serviced[a]
                                  or served[a] > self._served[a]) or done[a]:
                self._serviced[a], self._served[a] = serviced[a], served[a]
        return np.array(newly, dtype=int)

    def redundancy(self, r: np.ndarray) -> np.ndarray:
        """The redundancy terms deliberation reads: a task with a believed request is
        redundant with no other (its row and column 0)."""
        on = [a for a, v in enumerate(self.open) if v]
        if not on or not r[on].any():
            return r
        r = r.copy()
        r[on, :] = 0.0
        r[:, on] = 0.0
        return r

    def update(self, observation: Mapping[str, np.ndarray], time: float) -> str | None:
        """Reads this tick's request observations; returns an interruption cause or None."""
        agent, state = self.agent, self.agent.state
        tasks, targets = agent.domain.tasks, agent.domain.targets
        seen = self._row(observation, "request_seen")
        counts = self._row(observation, "request_open")
        cause = None
        changed = False
        for a in range(len(tasks)):
            if not seen[a]:
                continue
            count, before = int(round(counts[a])), self.known[a]
            self.known[a] = count
            done = bool(state.beliefs[a] > 0)
            if count > 0 and (not self.open[a] or done):
                self.open[a] = True
                if done:                    # reopened: the task is not done any more
                    state.beliefs[a], state.beliefs_bar[a] = BELIEF_FALSE, BELIEF_TRUE
                    self.opened_at[a] = time
                    self.reopened[a] = changed = True
                if agent.mode != a:
                    self.pending.add(a)
            if count > before:
                self.log.append({"time": round(time, 6), "event": "request",
                                 "target": targets[a], "task": tasks[a], "open": count,
                                 "reopened": done})
            elif count == 0 and self.open[a]:
                self.open[a] = False
                self.pending.discard(a)
                if self.reopened[a] and not done:   # served by another courier
                    completion_reset(state, a)
                    changed = True
                    current = agent.mode == a
                    self.log.append({"time": round(time, 6), "event": "request gone",
                                     "target": targets[a], "task": tasks[a],
                                     "interrupted": current})
                    if current:
                        cause = f"request_gone:{targets[a]}"
                self.reopened[a] = False
        if changed:
            agent._remaining = np.flatnonzero(~agent.done)
        intentions = state.intentions.tolist()
        for a in sorted(self.pending):
            if state.beliefs[a] > 0 or agent.mode == a:
                self.pending.discard(a)
            elif intentions[a] > 0.0:          # a candidate now
                self.pending.discard(a)
                if agent.mode is not None and cause is None:
                    cause = f"request:{targets[a]}"
                    self.log.append({"time": round(time, 6), "event": "request interrupted",
                                     "target": targets[a], "task": tasks[a]})
        return cause

    # ------------------------------------------------------------------ cognition
    def feed(self, state) -> None:
        """Each believed request's term of dI/dt (one Euler step, then the clip)."""
        if not any(self.open):
            return
        step = self.agent.dt * self.link
        for a, on in enumerate(self.open):
            if on:
                state.intentions[a] = min(10.0, state.intentions[a] + step)

    def record(self) -> list[dict]:
        return list(self.log)
