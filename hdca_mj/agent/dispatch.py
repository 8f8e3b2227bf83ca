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

With requests over time (`hdca_mj.suite.requests`) a target's open requests are one more
thing to give (its task): a courier that becomes free is given the nearest errand or
target with open requests not given to anyone (nor the target of an errand a courier is
on: serving it serves a request there); a request that arrives while couriers stand
finished goes to the nearest of them by route (the nearest pair first, when several are
open). A request's courier serves every request open at its target (one per service, as
the HDCA courier does) and is free again when none is left open there.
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
        self.requests_given = [0] * len(domain.tasks)   # task -> couriers given it (0, 1)
        self.pending: dict[int, int] = {}                # finished courier -> its request
        self.couriers: list = []                         # the couriers it dispatches
        self.given_request = False               # the last `assign` gave a request

    def assign(self, courier: int, routes: np.ndarray, time: float,
               open_requests=None) -> int:
        """The task for a free `courier` (routes: (T,) route length in m from it to each
        task's target): the nearest target of the nearest errand not yet given to anyone,
        or of a target with open requests not yet given (`open_requests`: (T,) open counts,
        None without requests; `given_request` says which it was); FINISHED if none is
        left."""
        best, best_len, request = FINISHED, math.inf, False
        for g, tasks in enumerate(self.groups):
            if g in self.assigned:
                continue
            for a in tasks:
                if routes[a] < best_len - 1e-9:
                    best, best_len = a, float(routes[a])
        if open_requests is not None:
            for a in self._requests_to_give(open_requests):
                if routes[a] < best_len - 1e-9:
                    best, best_len, request = a, float(routes[a]), True
        if request:
            self.requests_given[best] += 1
            self.log.append({"time": round(time, 6), "courier": courier,
                             "task": self.domain.tasks[best], "route_m": round(best_len, 3),
                             "request": True})
            self.given_request = True
            return best
        if best != FINISHED:
            g = next(i for i, ts in enumerate(self.groups) if best in ts)
            self.assigned[g] = courier
            self.log.append({"time": round(time, 6), "courier": courier,
                             "task": self.domain.tasks[best], "route_m": round(best_len, 3)})
        self.given_request = False
        return best

    def give_requests(self, free: dict[int, np.ndarray], open_requests, time: float) -> None:
        """Open requests not yet given, to the finished couriers `free` (courier -> its
        routes, (T,) m): the nearest pair first, until none of either is left."""
        free = {k: r for k, r in free.items() if k not in self.pending}
        todo = self._requests_to_give(open_requests)
        while free and todo:
            k, a = min(((k, a) for k in sorted(free) for a in todo),
                       key=lambda p: (free[p[0]][p[1]], p[0], p[1]))
            self.pending[k] = a
            self.requests_given[a] = 1
            self.log.append({"time": round(time, 6), "courier": k,
                             "task": self.domain.tasks[a],
                             "route_m": round(float(free[k][a]), 3), "request": True})
            del free[k]
            todo.remove(a)

    def _requests_to_give(self, open_requests) -> list[int]:
        """Tasks whose targets have open requests that no courier is going to: none was
        given them, and no courier is on its errand there (serving it serves one of
        them)."""
        busy = {c.mode for c in self.couriers if c.mode is not None and c.mode >= 0}
        return [a for a, n in enumerate(open_requests)
                if n > 0 and not self.requests_given[a] and a not in busy]

    def release(self, task: int) -> None:
        """A request given at `task` is served (or gone)."""
        self.requests_given[task] = max(0, self.requests_given[task] - 1)


class DispatchedCourier(HDCAAgent):
    """A courier driven by the HDCA navigator to the tasks a `Dispatcher` gives it."""

    def __init__(self, domain: Domain, world_map: Mapping, dispatcher: Dispatcher,
                 courier: int = 0):
        super().__init__(domain, KIND, world_map, courier=courier)
        self.dispatcher = dispatcher
        dispatcher.couriers.append(self)
        self.on_request = False                  # the current task is a request's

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
        counts = None
        if "request_open" in observation:            # requests over time
            counts = observation["request_open"][k].tolist()
            if self.target_rows is not None:
                counts = [counts[i] for i in self.target_rows]
        if self.mode is not None and self.mode >= 0:
            if self.on_request:
                if counts[self.mode] < 0.5:          # none left open there
                    self.dispatcher.release(self.mode)
                    self.completed.append((self.domain.tasks[self.mode], self.time))
                    self._choose("completed", counts)
            elif served[self.mode] > 0.5 or (told is not None and told[self.mode] > 0.5):
                if served[self.mode] > 0.5:
                    self.completed.append((self.domain.tasks[self.mode], self.time))
                    self.state.set_done(self.mode)
                self._choose("completed", counts)
        if self.mode is None:
            self._choose("start", counts)
        elif self.finished and counts is not None:
            d = self.dispatcher
            if d._requests_to_give(counts):
                free = {a.courier: self._routes_from(observation["pose"][a.courier][:2])
                        for a in d.couriers if a.finished}
                d.give_requests(free, counts, self.time)
            if self.courier in d.pending:             # a request given to this courier
                self._take(d.pending.pop(self.courier), "request")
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

    def _routes_from(self, xy) -> np.ndarray:
        xy = [float(xy[0]), float(xy[1])]
        return np.array([self.graph.route(xy, a, waypoints=False)[0] for a in self._approach])

    def _choose(self, cause: str, open_requests=None) -> None:
        new = self.dispatcher.assign(self.courier, self._routes_from(self._position),
                                     self.time, open_requests)
        self._take(new, cause, self.dispatcher.given_request)

    def _take(self, new: int, cause: str, on_request: bool = True) -> None:
        self.on_request = on_request and new != FINISHED
        tasks = self.domain.tasks
        self.transitions.append(Transition(self.time, mode_name(tasks, self.mode),
                                           mode_name(tasks, new), cause, False, None, None,
                                           None, None))
        self.mode = new
        if new == FINISHED:
            self.finish_time = self.time
        self.navigator.forget_route()
