"""Perception of a world that changes: blocked hallways and refused services (ours; the
paper's office never changes, but its deliberation is invoked "if the current task is
unexpectedly interrupted", section 2.1).

What the agent perceives is the suite's (`hdca_mj.suite.events`): blockers within sensing
range (`blocked_seen`, `blocked_offset`), and why a service it asked for was refused
(`refused`: closed or empty). Each tick, before the automaton's discrete guards:

  * a refusal sets the world belief of the refused task whose `refusal` is the reason
    (domain `[world_beliefs]`: +10, believed) and, if the agent did not believe it already,
    interrupts the current task; a belief with a `hold` goes back to -10 that long after
    (the re-try delay: the agent may then ask again);
  * a perceived blocker cuts its hallway block from the agent's route planner
    (`HallwayGraph.without`); if that lengthens the route of the current task, the task is
    interrupted. The cut lasts until the courier, within `perception.recheck_range` of the
    place in line of sight, perceives no blocker there.

After the cognitive step each believed world belief feeds its task's intention
(`feed`), and deliberation defers or precludes the tasks believed impossible for now
(`deferred`, `unavailable`). The agent asks for no service a world belief says is refused.
Every interruption is in the agent's transitions (its cause names the event); `log` keeps
every perception with its time.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from hdca_mj.agent.domain import REFUSAL_REASONS

BELIEVED, NOT_BELIEVED = 10.0, -10.0


class Perception:
    """One agent's perception of world events and its world beliefs."""

    def __init__(self, agent):
        self.agent = agent
        domain = agent.domain
        self.beliefs = list(domain.world_beliefs.values())
        self._by_reason = {b.refusal: i for i, b in enumerate(self.beliefs)}
        n = len(domain.tasks)
        self.values = np.full((len(self.beliefs), n), NOT_BELIEVED)   # W, per belief, task
        self._since = np.zeros((len(self.beliefs), n))
        self._base = agent.navigator.graph
        self.blocked: dict[int, tuple[float, float]] = {}            # block -> where seen
        self.recheck = domain.param("perception", "recheck_range")
        self.log: list[dict] = []

    # ------------------------------------------------------------------ per tick
    def update(self, observation: Mapping[str, np.ndarray], time: float) -> str | None:
        """Reads this tick's observation; returns an interruption cause or None."""
        agent, k = self.agent, self.agent.courier
        cause = None
        for b, belief in enumerate(self.beliefs):          # a held belief runs out
            if belief.hold is not None:
                for a in np.flatnonzero(self.values[b] > 0).tolist():
                    if time - self._since[b, a] >= belief.hold - 1e-9:
                        self.values[b, a] = NOT_BELIEVED
                        self.log.append({"time": round(time, 6), "event": "belief ended",
                                         "belief": belief.name,
                                         "task": agent.domain.tasks[a]})
        refused = observation["refused"][k]
        rows = agent.target_rows
        if rows is not None:
            refused = refused[rows]
        for a, code in enumerate(refused.tolist()):
            if not code:
                continue
            reason = REFUSAL_REASONS[int(code) - 1]
            b = self._by_reason.get(reason)
            if b is None or self.values[b, a] > 0:
                continue
            self.values[b, a] = BELIEVED
            self._since[b, a] = time
            target = agent.domain.targets[a]
            interrupts = agent.mode == a and not agent.finished
            self.log.append({"time": round(time, 6), "event": "refused", "target": target,
                             "reason": reason, "task": agent.domain.tasks[a],
                             "interrupted": interrupts})
            if interrupts:
                cause = f"refused:{target}:{reason}"
        blocked = self._see_blockers(observation, k)
        if blocked:
            if cause is None:
                cause = blocked
            else:        # one interruption this tick: the refusal's (the route is re-planned)
                for entry in self.log:
                    if entry["time"] == round(time, 6) and entry["event"] == "hallway blocked":
                        entry["interrupted"] = False
        return cause

    def _see_blockers(self, observation, k) -> str | None:
        agent = self.agent
        x, y, yaw = observation["pose"][k].tolist()
        c, s = math.cos(yaw), math.sin(yaw)
        seen = observation["blocked_seen"][k].tolist()
        offsets = observation["blocked_offset"][k].tolist()
        points = [(x + c * dx - s * dy, y + s * dx + c * dy)
                  for on, (dx, dy) in zip(seen, offsets) if on]
        cut = {}
        for px, py in points:
            e, _ = self._base.locate((px, py))
            cut[e] = (px, py)
        new = {e: p for e, p in cut.items() if e not in self.blocked}
        cleared = [e for e, (px, py) in self.blocked.items() if e not in cut
                   and math.hypot(px - x, py - y) <= self.recheck
                   and self._base.visible((x, y), (px, py))]
        if not new and not cleared:
            return None
        before = self._route_length(x, y)
        for e in cleared:
            del self.blocked[e]
            self.log.append({"time": round(agent.time, 6), "event": "hallway clear",
                             "hallway": self._base.block_name(e)})
        entries = []
        for e, p in new.items():
            self.blocked[e] = p
            entries.append({"time": round(agent.time, 6), "event": "hallway blocked",
                            "hallway": self._base.block_name(e),
                            "at": [round(p[0], 3), round(p[1], 3)]})
        graph = self._base.without(self.blocked) if self.blocked else self._base
        agent.navigator.graph = agent.graph = graph
        agent.navigator.forget_route()
        # The current task cannot go on as planned: its route is longer now (or gone).
        interrupts = bool(new and before is not None and not agent.finished
                          and self._route_length(x, y) > before + 1e-6)
        for entry in entries:
            entry["interrupted"] = interrupts
        self.log += entries
        if interrupts:
            return "blocked:" + ",".join(self._base.block_name(e) for e in sorted(new))
        return None

    def _route_length(self, x, y) -> float | None:
        """The route length (m) to the current task's target, or None (no task)."""
        agent = self.agent
        if agent.mode is None or agent.mode < 0:
            return None
        return agent.graph.route((x, y), agent.approach_xy[agent.mode],
                                 waypoints=False)[0]

    # ------------------------------------------------------------------ cognition
    def feed(self, state) -> None:
        """Each believed world belief's term of dI/dt (one Euler step, then the clip)."""
        if not (self.values > 0).any():
            return
        dt = self.agent.dt
        for b, belief in enumerate(self.beliefs):
            gate = (self.values[b] + 10.0) / 20.0
            state.intentions += dt * belief.intention * gate
        np.clip(state.intentions, -10.0, 10.0, out=state.intentions)

    def believed(self, how: str) -> list[int]:
        """Tasks with a believed world belief whose deliberation is `how`."""
        out = set()
        for b, belief in enumerate(self.beliefs):
            if belief.deliberation == how:
                out.update(np.flatnonzero(self.values[b] > 0).tolist())
        return sorted(out)

    def may_ask(self, task: int) -> bool:
        """No service request where a world belief says it is refused."""
        return not bool((self.values[:, task] > 0).any())

    def record(self) -> list[dict]:
        return list(self.log)
