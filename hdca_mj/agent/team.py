"""Team beliefs: couriers that share one errand list (ours; the paper's courier is alone).

When the errands are the team's (the suite's `team_errands`: each errand is served once, by
whichever courier serves it), a courier's beliefs about its teammates keep it from doing a
task twice, the way BI learning teaches one courier that a redundant task is already
served. Two beliefs per task, both BDI elements of this agent:

  * C_a, "a teammate has committed to task a" (-10 not believed, +10 believed): set while a
    teammate says its current task is a, or a task of a's redundancy set (the same errand:
    eq. 5's r_ab = 1). While believed it adds `team.claimed_intention`
    * (C_a + 10) / 20 to dI_a/dt (a belief's term in eq. 1, gated as eq. 5's C_ab, as the
    world beliefs of `hdca_mj.agent.perception` are), and deliberation orders the claimed
    task after every other candidate (`deferred`). If a teammate claims this courier's
    current task first (earlier commitment; at the same tick, the nearer by route, then
    the lower courier index), this courier is interrupted and deliberates again; with
    nothing else left it stands where it is (idle) until the task is done or released.
  * B_a, "task a done": a teammate's report that it has done task a sets this courier's
    own done belief (the completion reset, without a completion of its own), and so does
    the suite's `team_served` (the courier asked at a target whose errand a teammate has
    served: it is told so at the desk); with `done_errand` (a team experiment's switch, off
    by default) the report covers every task of its redundancy set. A done belief of the
    current task, or of a task
    redundant with it, interrupts it (deliberation then decides, AR's minimal-effort rule
    precluding the redundant one; eq. 5's redundant links act on it too).

What a courier says (`message`) reaches its teammates through a `Channel` (the domain's
`[team]`: `communication` on or off, `communication_range` in m or "always"), once per
control tick, delivered before the next tick: its current task, when it committed to it,
its route length then, and the tasks it has done. Out of range a teammate's last word is
kept. With communication off the only team belief that arrives is the desk's.
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from hdca_mj.agent.automaton import FINISHED, completion_reset

BELIEVED, NOT_BELIEVED = 10.0, -10.0


class TeamBeliefs:
    """One courier's beliefs about its teammates."""

    def __init__(self, agent, done_errand: bool = False):
        self.agent = agent
        # True: a done report covers the task's errand (every task of its redundancy set)
        self.done_errand = bool(done_errand)
        domain = agent.domain
        n = len(domain.tasks)
        self.coefficient = float(domain.param("team", "claimed_intention"))     # 1/s
        self.claimed = np.full(n, NOT_BELIEVED)            # C_a
        # A claim is on the task's errand: the task and the tasks redundant with it (its
        # redundancy set, eq. 5's r_ab = 1), which serve the same errand.
        self.errand = [(a,) for a in range(n)]
        for members in domain.redundancy_sets:
            for a in members:
                self.errand[a] = tuple(members)
        self.heard: dict[int, dict] = {}                   # teammate -> its last message
        self.done_by: dict[int, int | str] = {}            # task -> teammate (or "desk")
        self.since: float | None = None                    # when the current task was taken
        self.distance = math.inf                           # its route length then, m
        self.standing_ticks = 0                            # ticks idle, yielding a task
        self.working_ticks = 0                             # ticks driving for a task
        self.log: list[dict] = []
        self._yielded_for: int | None = None     # the task this courier yields (once)
        self._told: dict[int, float] = {}         # task -> when the desk first said done
        self.yielded: list[list] = []             # [task, from s, to s]: standing, yielding

    # ---------------------------------------------------------------- communication
    def message(self) -> dict:
        """What this courier says this tick."""
        a = self.agent
        task = a.mode if a.mode is not None and a.mode >= 0 and not self.yields() else None
        done: dict[int, float] = {}          # task -> its latest completion (s)
        for t, when in a.completed:
            done[a.domain.tasks.index(t)] = when
        return {"courier": a.courier, "task": task, "since": self.since,
                "distance": self.distance, "done": sorted(done.items())}

    def hear(self, message: Mapping) -> None:
        """A teammate's message (`message`), delivered by the channel."""
        self.heard[int(message["courier"])] = dict(message)

    # ---------------------------------------------------------------------- per tick
    def update(self, observation: Mapping[str, np.ndarray], time: float) -> str | None:
        """This tick's team beliefs (before the automaton's guards); returns an
        interruption cause or None."""
        agent = self.agent
        state, tasks = agent.state, agent.domain.tasks
        newly: list[tuple[int, int | str, float]] = []
        for j, m in sorted(self.heard.items()):
            for t, when in m["done"]:
                newly.append((int(t), j, float(when)))
        if "team_served" in observation:
            row = observation["team_served"][agent.courier]
            if agent.target_rows is not None:
                row = row[agent.target_rows]
            for t in np.flatnonzero(row > 0.5).tolist():
                # the desk's word dates from the tick this courier was first told
                newly.append((int(t), "desk", self._told.setdefault(int(t), time)))
        cause = None
        if self.done_errand:
            newly = [(u, who, when) for t, who, when in newly for u in self.errand[t]]
        opened = agent.requests.opened_at if agent.requests is not None else None
        for t, who, when in newly:
            if state.beliefs[t] > 0:
                continue
            if opened is not None and when < opened[t] - 1e-9:
                continue      # a report older than the request that reopened the task
            completion_reset(state, t)
            self.done_by[t] = who
            self.log.append({"time": round(time, 6), "event": "done by teammate",
                             "task": tasks[t], "by": who})
            if agent.mode is not None and agent.mode in self.errand[t]:
                # the current task, or one of its errand (deliberation may preclude it)
                cause = f"done by teammate:{tasks[t]}"
        if newly:
            agent._remaining = np.flatnonzero(~agent.done)
        claimed = np.full(len(tasks), NOT_BELIEVED)
        for m in self.heard.values():
            if m["task"] is not None and not state.beliefs[m["task"]] > 0:
                claimed[list(self.errand[m["task"]])] = BELIEVED
        for t in np.flatnonzero((claimed > 0) & ~(self.claimed > 0)).tolist():
            self.log.append({"time": round(time, 6), "event": "claimed by teammate",
                             "task": tasks[t], "by": self.claimant(t)})
        self.claimed = claimed
        yielding = self.yields()
        if (cause is None and yielding and self._yielded_for != agent.mode
                and self._others_left()):
            cause = f"claimed by teammate:{tasks[agent.mode]}"
        # (once per task yielded: a re-selection that keeps it stands, not loops)
        self._yielded_for = agent.mode if yielding else None
        return cause

    def claimant(self, task: int) -> int | None:
        """The teammate whose claim on `task` comes first (None: no teammate claims it)."""
        best = None
        for j, m in sorted(self.heard.items()):
            if (m["task"] is not None and m["task"] in self.errand[task]) and (best is None or _rank(m) < _rank(self.heard[best])):
                best = j
        return best

    def yields(self) -> bool:
        """True while a teammate's claim on this courier's current task comes before its
        own (earlier commitment; then the shorter route; then the lower index)."""
        a = self.agent
        if a.mode is None or a.mode < 0 or not self.claimed[a.mode] > 0:
            return False
        j = self.claimant(a.mode)
        mine = {"since": self.since, "distance": self.distance, "courier": a.courier}
        return j is not None and _rank(self.heard[j]) < _rank(mine)

    def _others_left(self) -> bool:
        remaining = ~self.agent.done
        return bool(np.any(remaining & ~(self.claimed > 0)))

    def committed(self, task: int, time: float) -> None:
        """This courier has taken `task` (its intention won): it claims it from now."""
        a = self.agent
        self.since = round(time, 6)
        self.distance = (a.graph.route(a._position, a.approach_xy[task], waypoints=False)[0]
                         if task is not None and task >= 0 else math.inf)
        if task == FINISHED:
            self.since = None

    def unclaimed(self, options: np.ndarray) -> np.ndarray:
        """`options` without the tasks a teammate has claimed (all of them if none is
        left)."""
        keep = options[~(self.claimed[options] > 0)]
        return keep if len(keep) else options

    def deferred(self) -> list[int]:
        return np.flatnonzero(self.claimed > 0).tolist()

    # --------------------------------------------------------------------- cognition
    def feed(self, state) -> None:
        """Each believed claim's term of dI/dt (one Euler step, then the clip)."""
        if not (self.claimed > 0).any():
            return
        state.intentions += self.agent.dt * self.coefficient * (self.claimed + 10.0) / 20.0
        np.clip(state.intentions, -10.0, 10.0, out=state.intentions)

    def count(self, working: bool) -> None:
        a = self.agent
        if working:
            self.working_ticks += 1
        else:
            self.standing_ticks += 1
            if self.yielded and self.yielded[-1][0] == a.mode and (
                    abs(self.yielded[-1][2] - a.time) < 1.5 * a.dt):
                self.yielded[-1][2] = a.time + a.dt
            else:
                self.yielded.append([a.mode, a.time, a.time + a.dt])

    def record(self) -> dict:
        tasks = self.agent.domain.tasks
        return {"done_by_teammates": {tasks[t]: who for t, who in self.done_by.items()},
                "standing_s": round(self.standing_ticks * self.agent.dt, 6),
                "yielded": [[tasks[t], round(t0, 6), round(t1, 6)]
                            for t, t0, t1 in self.yielded],
                "log": list(self.log)}


def _rank(m: Mapping) -> tuple:
    since = m["since"] if m["since"] is not None else math.inf
    return (since, m["distance"], m["courier"])


class Channel:
    """The team's communication: after every control tick, each courier's message reaches
    every teammate within `range_m` (m, centre to centre; math.inf: always)."""

    def __init__(self, agents: Sequence, range_m: float = math.inf):
        self.agents = [a for a in agents if getattr(a, "team", None) is not None]
        self.range = float(range_m)

    def exchange(self, poses: Sequence[Sequence[float]]) -> None:
        messages = [(a.courier, a.team.message()) for a in self.agents]
        for a in self.agents:
            x, y = poses[a.courier][0], poses[a.courier][1]
            for k, m in messages:
                if k == a.courier:
                    continue
                if (self.range == math.inf
                        or math.hypot(poses[k][0] - x, poses[k][1] - y) <= self.range):
                    a.team.hear(m)

    def __call__(self, env, timestep, agents) -> None:
        """As a rollout's on_step: one exchange on this tick's poses."""
        self.exchange(timestep.observation["pose"].tolist())
