"""The HDCA agent: observations in, wheel commands and service requests out.

Plain NumPy; it knows nothing of MuJoCo. Each control tick (`step`):

  1. perception: target proximity -> ground concepts; the world's service reports;
  2. the hybrid automaton's discrete guards (`automaton.completed_guard`, its resets, then
     `automaton.discrete_guard`: start, interruption, completion), mode selection
     (`automaton.next_mode`), deliberating where the paper does;
  3. one step of the cognitive ODEs;
  4. the continuous guards (`automaton.continuous_guard`: dropped, overtaken);
  5. navigation in the current mode: route to the task's target, heading dynamics, wheels;
     a service request when within the service request radius of the target.

The observation is the office suite's (see `hdca_mj.suite.courier.Errands`); the agent reads
its courier's row of `pose`, `target_offset`, `obstacle_offset`, `serviced` and `time`.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Mapping

import numpy as np

from hdca_mj.agent import (automaton, cognition, deliberation, kernels, learning, mechanisms,
                           navigation, perception, requests, team, traffic)
from hdca_mj.agent.automaton import FINISHED, Transition, completion_reset, mode_name
from hdca_mj.agent.domain import AgentKind, Coefficients, Domain


def make_navigator(domain: Domain, world_map: Mapping) -> navigation.Navigator:
    """The path planner and heading and speed control of the domain's `[navigation]`, on the
    world's map (`Physics.world_map()`: intersections, hallway segments, courier
    geometry)."""
    def nav(name):
        return domain.param("navigation", name)
    heading = navigation.HeadingParams(
        **{k: nav(k) for k in ("speed", "heading_gain", "attractor_strength", "repeller_range",
                               "repeller_window", "repeller_window_margin", "repeller_weight",
                               "max_turn_rate")},
        robot_radius=world_map["robot_radius"], axle_track=world_map["axle_track"],
        wheel_radius=world_map["wheel_radius"],
        wheel_speed_limit=world_map["wheel_speed_limit"])
    speed = navigation.SpeedParams(
        **{k: nav(k) for k in ("speed", "stop_distance", "braking_time", "reverse_speed")})
    dt = domain.param("cognition", "dt")
    return navigation.Navigator(
        navigation.HallwayGraph(world_map["intersections"], world_map.get("pitch"),
                                world_map["obstacles"], world_map.get("hallways")), heading,
        speed, dt, int(nav("heading_substeps")), nav("waypoint_radius"),
        max(1, int(round(nav("replan_period") / dt))), nav("replan_hysteresis"))


class HDCAAgent:
    """One hybrid dynamical cognitive agent driving one courier.

    Args:
      domain: the loaded domain file.
      kind: the agent kind (AR, ANR, AL, ...).
      world_map: the world's map (`Physics.world_map()`): intersections, targets with
        their approach points, pitch, robot geometry.
      coefficients: the cognitive coefficients to use (default: the domain's; learned ones
        come from `hdca_mj.agent.learning`).
      courier: which courier of the observation this agent drives.
      hebbian_c1: if given, Hebbian learning (eq. 4) runs at every tick with this c1,
        changing `self.coefficients.sigma` (HBI training runs).
      graded_learning: if true, the agent is a demonstrator for the graded_ground
        extension: each of its deliberations adds to `self.graded_links` by
        `learning.graded_update` (its own cognition does not use them).
    """

    # `step` reads the observation it is given and keeps none of its arrays (what it keeps,
    # it copies): a rollout may have the task rewrite one observation's arrays each step.
    keeps_observation = False

    def __init__(self, domain: Domain, kind: AgentKind, world_map: Mapping,
                 coefficients: Coefficients | None = None, courier: int = 0,
                 hebbian_c1: float | None = None, graded_learning: bool = False):
        self.domain, self.kind, self.courier = domain, kind, courier
        self.hebbian_c1 = hebbian_c1
        # The graded_ground extension (mechanisms.py): on for this kind, or demonstrating.
        self._graded_on = kind.mechanisms.graded_ground
        self._graded_learning = graded_learning
        if (self._graded_on or graded_learning) and "graded_ground" not in domain.parameters:
            raise ValueError("the graded_ground extension needs the domain's [graded_ground] "
                             "parameters")
        self._graded_params = None
        if self._graded_on or graded_learning:
            self._graded_params = tuple(domain.param("graded_ground", n) for n in
                                        ("length_scale", "settle_time", "learning_scale"))
        n = len(domain.tasks)
        # A demonstrator's sums (`learning.graded_links` centres them over demonstrations).
        self.graded_links = np.zeros((n, n))
        self.graded_post_sum, self.graded_pre_sum = np.zeros(n), np.zeros(n)
        self.graded_count = 0
        self._gt = None
        self.coefficients = mechanisms.apply((coefficients if coefficients is not None
                                              else domain.coefficients).copy(),
                                             kind.mechanisms)
        targets = list(world_map["targets"])
        missing = [t for t in domain.targets if t not in targets]
        if missing:
            raise ValueError(f"domain targets {missing} are not in the office map; valid "
                             f"choices are {', '.join(targets)}")
        # Row of each task's target in the observation's canonical target order (None: the
        # same order, no reindexing needed).
        rows = [targets.index(t) for t in domain.targets]
        self.target_rows = None if rows == list(range(len(targets))) else np.array(rows)
        self._approach = np.array([world_map["targets"][t]["approach"]
                                   for t in domain.targets], dtype=float)
        self.approach_xy = [tuple(xy) for xy in self._approach.tolist()]
        self.navigator = make_navigator(domain, world_map)
        self.graph = self.navigator.graph
        self.deliberation = deliberation.DeliberationParams(
            **{k: domain.param("deliberation", k) for k in (
                "tie_margin", "top_level", "level_step", "precluded_level", "distance_weight")})
        if kind.mechanisms.tie_margin is not None:
            self.deliberation = dataclasses.replace(self.deliberation,
                                                    tie_margin=kind.mechanisms.tie_margin)
        # Exactly equal utilities: by the initial intentions, or (None) by task order.
        self._priorities = (domain.initial_intentions
                            if kind.mechanisms.tie_break == "initial_priorities" else None)
        self.dt = domain.param("cognition", "dt")
        self._eps = domain.param("cognition", "epsilon")
        self._ground = (domain.param("cognition", "radius_of_perception"),
                        domain.param("cognition", "ground_boost"),
                        domain.param("cognition", "ground_decay_time"))
        self._waypoint_radius = domain.param("navigation", "waypoint_radius")
        self._service_radius = domain.param("navigation", "service_request_radius")
        self._distances = np.zeros(len(domain.targets))     # `perceive`'s, every tick
        self._footprint = float(world_map["footprint_radius"])
        self._hallway_width = float(world_map["hallway_width"])    # (parking, couriers)
        self.reset()

    # ------------------------------------------------------------------ state and record
    def reset(self) -> None:
        if getattr(self, "perception", None) is not None:     # the map without cut blocks
            self.navigator.graph = self.graph = self.perception._base
        # World events' perception (`hdca_mj.agent.perception`): made on the first
        # observation that has them; None in a world without events.
        self.perception: perception.Perception | None = None
        # Requests over time (`hdca_mj.agent.requests`): made on the first observation that
        # has them; None in a run without requests.
        self.requests: requests.RequestBeliefs | None = None
        self.state = cognition.CognitiveState.initial(self.domain)
        self._remaining = np.arange(len(self.domain.tasks))
        self.cognition = cognition.CognitiveSystem(self.coefficients, self.dt, self._eps)
        self.mode: int | None = None
        self.transitions: list[Transition] = []
        self.completed: list[tuple[str, float]] = []
        self.time = 0.0
        self.finish_time: float | None = None
        self.navigator.reset()
        # Several couriers (`hdca_mj.agent.traffic`): made on the first observation with
        # other couriers; None alone.
        self.traffic: traffic.Traffic | None = None
        self._interrupted: str | None = None
        # Team errands (`hdca_mj.agent.team`): beliefs about teammates; None alone.
        self.team: team.TeamBeliefs | None = (
            team.TeamBeliefs(self, getattr(self, "_done_errand", False))
            if getattr(self, "in_team", False) else None)
        self._position = [0.0, 0.0]
        self._seen_rows = ((None,) * 5, None)          # `_rows`
        self._home: tuple[float, float] | None = None   # the first observed position
        self._trace_t: list[float] = []
        self._trace_x: list[float] = []          # every tick's state vector, one after another
        self._trace_mode: list[int] = []
        self._trace_pos: list[list[float]] = []

    def join_team(self, done_errand: bool = False) -> None:
        """The errands are the team's: this agent keeps beliefs about its teammates
        (`hdca_mj.agent.team`; the domain's `[team]`)."""
        if "team" not in self.domain.parameters:
            raise ValueError(f"team errands need the domain's [team] parameters "
                             f"({self.domain.path})")
        self.in_team, self._done_errand = True, bool(done_errand)
        self.team = team.TeamBeliefs(self, self._done_errand)

    @property
    def finished(self) -> bool:
        return self.mode == FINISHED

    @property
    def done(self) -> np.ndarray:
        return self.state.beliefs > 0

    def interrupt(self, cause: str = "interrupted") -> None:
        """Marks the current task interrupted: the next tick deliberates and re-selects."""
        self._interrupted = cause

    def trace(self) -> dict[str, np.ndarray]:
        """Every element over time: `time` (N,), `values` (N, E), `mode` (N,), `position`."""
        return {"time": np.array(self._trace_t),
                "values": np.array(self._trace_x).reshape(len(self._trace_t), -1),
                "mode": np.array(self._trace_mode, dtype=int),
                "position": np.array(self._trace_pos).reshape(len(self._trace_t), 2),
                "names": np.array(cognition.element_names(self.domain))}

    def tasks_record(self) -> list[dict]:
        return [{"name": n, "time": round(t, 6)} for n, t in self.completed]

    # ------------------------------------------------------------------------- control
    def step(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """One control tick. Returns this courier's action (left, right, service)."""
        pose, offsets, serviced, obstacles, free = self._rows(observation)
        self.time = float(observation["time"][0])
        x, y, yaw = pose.tolist()
        self._position = [x, y]
        if self.target_rows is not None:
            offsets, serviced = offsets[self.target_rows], serviced[self.target_rows]
        # (`perceive`: cognition.update_ground on the distances, compiled; and how many
        # targets report service, the completed guard's count)
        n_serviced = kernels.perceive_serviced(offsets, serviced, self.state.ground, self.dt,
                                               *self._ground, self._distances)
        distances = self._distances
        if self._graded_params is not None:
            self._gt = cognition.graded_ground(distances, self._ground[1],
                                               self._graded_params[0])
        if self.hebbian_c1 is not None:
            learning.hebbian_update(self.coefficients.sigma, self.state.ground, self.hebbian_c1)

        if "request_open" in observation:     # requests: a target serves again
            if self.requests is None:
                self.requests = requests.RequestBeliefs(self)
            newly = self.requests.completed(observation)
        elif n_serviced == len(self.completed):   # (the guard's own first test: nothing new)
            newly = automaton.NOTHING_NEW
        else:
            newly = automaton.completed_guard(serviced, self.state.beliefs,
                                              len(self.completed))
        if len(newly):
            for task in newly:
                completion_reset(self.state, task)
                self.completed.append((self.domain.tasks[task], self.time))
            self._remaining = np.flatnonzero(~self.done)
        if "refused" in observation:          # a world with events: perceive them
            if self.perception is None:
                self.perception = perception.Perception(self)
            event = self.perception.update(observation, self.time)
            if event is not None and self.mode is not None and self.mode != FINISHED:
                self.interrupt(event)
        if self.requests is not None:
            event = self.requests.update(observation, self.time)
            if event is not None and self.mode is not None:   # finished too: a new errand
                self.interrupt(event)
        if self.team is not None:             # team errands: what the teammates say
            event = self.team.update(observation, self.time)
            if event is not None and self.mode is not None and self.mode != FINISHED:
                self.interrupt(event)
        cause = automaton.discrete_guard(self.mode, newly, self._interrupted)
        if (cause == "start" and self._graded_on
                and self.time < self._graded_params[1] - 1e-9):
            cause = None          # graded_ground: cognition settles at the start first
        if cause is not None:
            if cause != "start":
                self._interrupted = None
            self._select(cause, force_deliberation=cause not in ("start", "completed"))

        # (`finished` read as `self.mode == FINISHED` in this method: the property is a call)
        if self.mode != FINISHED or self.requests is not None:   # requests: cognition goes on
            if self._graded_on and self.mode is None:   # graded input while settling
                self.cognition.step(self.state, self.mode, self._gt)
            else:
                self.cognition.step(self.state, self.mode)
            if self.perception is not None:
                self.perception.feed(self.state)
            if self.requests is not None:
                self.requests.feed(self.state)
            if self.team is not None:
                self.team.feed(self.state)
            if self.mode is not None and self.mode != FINISHED:   # (None: settling, graded)
                cause = automaton.continuous_guard(self.state.intentions, self.mode,
                                                   self._remaining)
                if cause is not None:
                    self._select(cause)

        self._record()
        if self._home is None:
            self._home = tuple(self._position)
        if self.mode == FINISHED and "courier_seen" in observation and self._traffic().p.park:
            # Several couriers: a finished one goes back to where it started, out of the
            # others' way (`[traffic] park_when_finished`); it stops there.
            home = self._traffic().park_point(self.graph, self._home,
                                              float(self._hallway_width))
            if math.dist(self._position, home) > self._waypoint_radius:
                return self.drive_to(observation, np.array(home), service=False)
            return np.zeros(3)
        if self.mode == FINISHED or self.mode is None:
            return np.zeros(3)
        if self.team is not None:       # a teammate's claim comes first: stand, idle
            standing = self.team.yields()
            self.team.count(not standing)
            if standing:
                return np.zeros(3)
        service = (distances[self.mode] < self._service_radius
                   and (self.perception is None or self.perception.may_ask(self.mode)))
        if "courier_seen" in observation:           # other couriers share the world
            return self.drive_to(observation, self.approach_xy[self.mode], service)
        # (`drive_to`, with the pose and rows read above)
        left, right = self.navigator.steer(x, y, yaw, obstacles, free,
                                           self.approach_xy[self.mode])
        return np.array([left, right, 1.0 if service else 0.0])

    def _rows(self, observation: Mapping[str, np.ndarray]) -> tuple[np.ndarray, ...]:
        """This courier's rows (views) of the observation's pose, target_offset, serviced,
        obstacle_offset and free_distance. They are made again only when one of those arrays
        is not the object it was on the last tick: a rollout that has the task write every
        observation into the same arrays (`Errands.reuse_observation`) gives the same
        objects, whose rows are then the same views."""
        pose, offsets = observation["pose"], observation["target_offset"]
        serviced = observation["serviced"]
        obstacles, free = observation["obstacle_offset"], observation["free_distance"]
        seen, rows = self._seen_rows
        if (pose is seen[0] and offsets is seen[1] and serviced is seen[2]
                and obstacles is seen[3] and free is seen[4]):
            return rows
        k = self.courier
        rows = (pose[k], offsets[k], serviced[k], obstacles[k], free[k])
        self._seen_rows = ((pose, offsets, serviced, obstacles, free), rows)
        return rows

    def perceive(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """Target proximity sensors -> ground concepts (in place). Returns the distances
        (m) from the courier to each task's target, a (T,) array (the agent's own, which the
        next tick overwrites)."""
        offsets = observation["target_offset"][self.courier]
        if self.target_rows is not None:
            offsets = offsets[self.target_rows]
        # cognition.update_ground on the distances, compiled.
        kernels.perceive_targets(offsets, self.state.ground, self.dt, *self._ground,
                                 self._distances)
        return self._distances

    # -------------------------------------------------------------------- internals
    def _select(self, cause: str, force_deliberation: bool = False) -> None:
        state, kind = self.state, self.kind
        remaining = ~self.done
        options = deliberation.candidates(state.intentions, remaining)
        plan = None
        if kind.deliberation and (force_deliberation or deliberation.essentially_equal(
                state.intentions, options, self.deliberation.tie_margin)):
            distances = None
            if kind.distance_bias:
                distances = np.array([self.graph.route(self._position, a, waypoints=False)[0]
                                      for a in self._approach])
            world = {}
            if self.perception is not None:
                world = {"deferred": self.perception.believed("defer"),
                         "unavailable": self.perception.believed("preclude")}
            if self.team is not None:          # tasks a teammate has taken: after the rest
                world["deferred"] = sorted(set(world.get("deferred", ()))
                                           | set(self.team.deferred()))
            plan = deliberation.deliberate(
                state.intentions, remaining, self.done, self._redundancy(),
                distances, kind.distance_bias, kind.minimal_effort, self.deliberation,
                self._priorities, **world)
            options = deliberation.candidates(state.intentions, remaining)
            if self._graded_learning:      # a demonstration for the graded ground links
                learning.graded_update(self.graded_links, self._gt, state.intentions,
                                       plan.sequence, self._graded_params[2])
                if len(plan.sequence) >= 2:
                    seq = np.array(plan.sequence)
                    self.graded_post_sum[seq] += (state.intentions[seq]
                                                  - state.intentions[seq].mean())
                    self.graded_pre_sum += self._gt
                    self.graded_count += 1
        effort = None
        if plan is None and kind.minimal_effort and kind.mechanisms.minimal_effort_always:
            # The minimal-effort rule without deliberation (mechanisms.py): preclude first.
            effort = deliberation.effort_precluded(remaining, self.done,
                                                   self._redundancy())
            for a in effort:
                state.intentions[a] = self.deliberation.precluded_level
            options = deliberation.candidates(state.intentions, remaining)
        if self.team is not None:
            options = self.team.unclaimed(options)
        new = automaton.next_mode(state.intentions, options)
        if new != self.mode or plan is not None or force_deliberation:
            tasks = self.domain.tasks
            self.transitions.append(Transition(
                self.time, mode_name(tasks, self.mode), mode_name(tasks, new), cause,
                plan is not None,
                [tasks[a] for a in plan.sequence] if plan else None,
                ([tasks[a] for a in plan.precluded] if plan
                 else [tasks[a] for a in effort] if effort else None),
                plan.candidates(tasks) if plan else None,
                plan.tie_break_decided if plan else None))
        if new != self.mode:
            if new == FINISHED:
                self.finish_time = self.time
            elif self.mode == FINISHED:       # a request brought a finished agent back
                self.finish_time = None
            self.mode = new
            if self.team is not None:
                self.team.committed(new, self.time)
            self.navigator.forget_route()  # planned on the next drive

    def _redundancy(self) -> np.ndarray:
        """The redundancy terms of deliberation's minimal-effort rule (requests: a requested
        task is redundant with none, `hdca_mj.agent.requests`)."""
        r = self.coefficients.redundancy
        return r if self.requests is None else self.requests.redundancy(r)

    def drive_to(self, observation: Mapping[str, np.ndarray], goal: np.ndarray,
                 service: bool) -> np.ndarray:
        """Action (left, right, service) that drives this courier along the planned route to
        `goal` (m, world)."""
        k = self.courier
        if "courier_seen" in observation:           # other couriers share the world
            left, right = self._traffic().drive(self.navigator, observation, goal, self.time,
                                                self._target_row())
        else:
            left, right = self.navigator.wheels(observation["pose"][k],
                                                observation["obstacle_offset"][k],
                                                observation["free_distance"][k], goal)
        return np.array([left, right, 1.0 if service else 0.0])

    def _traffic(self) -> traffic.Traffic:
        """This courier's traffic rules (made on the first tick with other couriers)."""
        if self.traffic is None:
            self.traffic = traffic.make(self.domain, self.courier, self._footprint,
                                        self.navigator.heading.robot_radius,
                                        self._hallway_width)
        return self.traffic

    def _target_row(self) -> int | None:
        """The observation row of the current task's target (None without a task)."""
        if self.mode is None or self.mode < 0:
            return None
        return int(self.target_rows[self.mode]) if self.target_rows is not None else self.mode

    def _record(self) -> None:
        self._trace_t.append(self.time)
        self._trace_x += self.state.values()
        self._trace_mode.append(-2 if self.mode is None else self.mode)
        self._trace_pos.append(self._position)
