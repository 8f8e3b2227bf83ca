"""A centralised baseline for team errands (outside BDI): greedy nearest-errand assignment.

A dispatcher that sees every courier assigns errands: whenever a courier is free (at the
start, or when its errand is served), it gets the nearest errand no courier has been given,
by the planner's route length from where it is to the errand's nearest target (an errand
with several targets, a redundancy set, is served at any one of them); free couriers are
served in courier order. A courier with nothing left to be given is finished (it parks as
HDCA couriers do). The couriers drive with the HDCA agent's navigator and traffic rules
(`DispatchedCourier` is an `HDCAAgent` whose task comes from the dispatcher, not from its
cognition), so the comparison is of the allocation only. This is the simplest of the
multi-robot task allocation literature's centralised schemes (a sequential single-item
auction with route length as the bid gives the same assignment at each moment a courier is
free).
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from hdca_mj.agent.agent import HDCAAgent
from hdca_mj.agent.automaton import FINISHED, Transition, mode_name
from hdca_mj.agent.domain import AgentKind, Domain

KIND = AgentKind("greedy", deliberation=False, distance_bias=False, minimal_effort=False,
                 learning=())


def errand_groups(domain: Domain) -> list[tuple[int, ...]]:
    """The domain's errands as groups of tasks: each redundancy set is one errand, every
    other task its own."""
    grouped = {a for s in domain.redundancy_sets for a in s}
    groups = [tuple(s) for s in domain.redundancy_sets]
    groups += [(a,) for a in range(len(domain.tasks)) if a not in grouped]
    return sorted(groups)


class Dispatcher:
    """Greedy nearest-errand assignment for `n` couriers of `domain`."""

    def __init__(self, domain: Domain):
        self.groups = errand_groups(domain)
        self.assigned: dict[int, int] = {}        # errand group -> courier
        self.log: list[dict] = []
        self.domain = domain

    def assign(self, courier: int, routes: np.ndarray, time: float) -> int:
        """The task for a free `courier` (routes: (T,) route length in m from it to each
        task's target): the nearest target of the nearest errand not yet given to anyone;
        FINISHED if none is left."""
        best, best_len = FINISHED, math.inf
        for g, tasks in enumerate(self.groups):
            if g in self.assigned:
                continue
            for a in tasks:
                if routes[a] < best_len - 1e-9:
                    best, best_len = a, float(routes[a])
        if best != FINISHED:
            g = next(i for i, ts in enumerate(self.groups) if best in ts)
            self.assigned[g] = courier
            self.log.append({"time": round(time, 6), "courier": courier,
                             "task": self.domain.tasks[best], "route_m": round(best_len, 3)})
        return best


class DispatchedCourier(HDCAAgent):
    """A courier driven by the HDCA navigator to the tasks a `Dispatcher` gives it."""

    def __init__(self, domain: Domain, world_map: Mapping, dispatcher: Dispatcher,
                 courier: int = 0):
        super().__init__(domain, KIND, world_map, courier=courier)
        self.dispatcher = dispatcher

    def step(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        k = self.courier
        self.time = float(observation["time"][0])
        self._position = observation["pose"][k][:2].tolist()
        distances = self.perceive(observation)
        served = observation["serviced"][k]
        told = observation.get("team_served")
        told = None if told is None else told[k]
        if self.target_rows is not None:
            served = served[self.target_rows]
            told = None if told is None else told[self.target_rows]
        if self.mode is not None and self.mode >= 0:
            if served[self.mode] > 0.5 or (told is not None and told[self.mode] > 0.5):
                if served[self.mode] > 0.5:
                    self.completed.append((self.domain.tasks[self.mode], self.time))
                    self.state.set_done(self.mode)
                self._choose("completed")
        if self.mode is None:
            self._choose("start")
        self._record()
        if self._home is None:
            self._home = tuple(self._position)
        if self.finished:
            if "courier_seen" in observation and self._traffic().p.park and math.dist(
                    self._position, self._home) > self._waypoint_radius:
                return self.drive_to(observation, np.array(self._home), service=False)
            return np.zeros(3)
        return self.drive_to(observation, self.approach_xy[self.mode],
                             service=distances[self.mode] < self._service_radius)

    def _choose(self, cause: str) -> None:
        routes = np.array([self.graph.route(self._position, a)[0] for a in self._approach])
        new = self.dispatcher.assign(self.courier, routes, self.time)
        tasks = self.domain.tasks
        self.transitions.append(Transition(self.time, mode_name(tasks, self.mode),
                                           mode_name(tasks, new), cause, False, None, None,
                                           None, None))
        self.mode = new
        if new == FINISHED:
            self.finish_time = self.time
        self.navigator.forget_route()
