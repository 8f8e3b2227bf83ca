"""The HDCA agent: observations in, wheel commands and service requests out.

Plain NumPy; it knows nothing of MuJoCo. Each control tick (`step`):

  1. perception: target proximity -> ground concepts; the world's service reports;
  2. guards of the hybrid automaton (completion resets, then mode selection, deliberating
     where the paper does);
  3. one step of the cognitive ODEs;
  4. guards again (a change of the highest intention, a dropped intention);
  5. navigation in the current mode: route to the task's target, heading dynamics, wheels;
     a service request when within the service request radius of the target.

The observation is the office suite's (see `hdca_mj.suite.office.Errands`); the agent reads
its courier's row of `pose`, `target_offset`, `obstacle_offset`, `serviced` and `time`.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from hdca_mj.agent import cognition, deliberation, learning, navigation
from hdca_mj.agent.automaton import (FINISHED, Transition, completion_reset, mode_name)
from hdca_mj.agent.domain import AgentKind, Coefficients, Domain


class HDCAAgent:
    """One hybrid dynamical cognitive agent driving one courier.

    Args:
      domain: the loaded domain file.
      kind: the agent kind (AR, ANR, AL, ...).
      office_map: the world's map (`Physics.office_map()`): intersections, targets with
        their approach points, pitch, robot geometry.
      coefficients: the cognitive coefficients to use (default: the domain's; learned ones
        come from `hdca_mj.agent.learning`).
      courier: which courier of the observation this agent drives.
      hebbian_c1: if given, Hebbian learning (eq. 4) runs at every tick with this c1,
        changing `self.coefficients.sigma` (HBI training runs).
    """

    def __init__(self, domain: Domain, kind: AgentKind, office_map: Mapping,
                 coefficients: Coefficients | None = None, courier: int = 0,
                 hebbian_c1: float | None = None):
        self.domain, self.kind, self.courier = domain, kind, courier
        self.hebbian_c1 = hebbian_c1
        self.coefficients = (coefficients if coefficients is not None
                             else domain.coefficients).copy()
        targets = list(office_map["targets"])
        missing = [t for t in domain.targets if t not in targets]
        if missing:
            raise ValueError(f"domain targets {missing} are not in the office map; valid "
                             f"choices are {', '.join(targets)}")
        # Row of each task's target in the observation's canonical target order (None: the
        # same order, no reindexing needed).
        rows = [targets.index(t) for t in domain.targets]
        self._target_rows = None if rows == list(range(len(targets))) else np.array(rows)
        self._approach = np.array([office_map["targets"][t]["approach"]
                                   for t in domain.targets], dtype=float)
        self.graph = navigation.HallwayGraph(office_map["intersections"], office_map["pitch"])
        nav = {k: domain.param("navigation", k) for k in (
            "speed", "heading_gain", "attractor_strength", "repeller_range", "repeller_window",
            "repeller_window_margin", "repeller_weight", "max_turn_rate")}
        self.heading = navigation.HeadingParams(
            **nav, robot_radius=office_map["robot_radius"],
            axle_track=office_map["axle_track"], wheel_radius=office_map["wheel_radius"],
            wheel_speed_limit=office_map["wheel_speed_limit"])
        self.deliberation = deliberation.DeliberationParams(
            **{k: domain.param("deliberation", k) for k in (
                "tie_margin", "top_level", "level_step", "precluded_level", "distance_weight")})
        self._dt = domain.param("cognition", "dt")
        self._eps = domain.param("cognition", "epsilon")
        self._ground = (domain.param("cognition", "radius_of_perception"),
                        domain.param("cognition", "ground_boost"),
                        domain.param("cognition", "ground_decay_time"))
        self._waypoint_radius = domain.param("navigation", "waypoint_radius")
        self._heading_substeps = int(domain.param("navigation", "heading_substeps"))
        self._hysteresis = domain.param("navigation", "replan_hysteresis")
        self._service_radius = domain.param("navigation", "service_request_radius")
        self._replan_every = max(1, int(round(domain.param("navigation", "replan_period")
                                              / self._dt)))
        self.reset()

    # ------------------------------------------------------------------ state and record
    def reset(self) -> None:
        self.state = cognition.CognitiveState.initial(self.domain)
        self._remaining = np.arange(len(self.domain.tasks))
        self.cognition = cognition.CognitiveSystem(self.coefficients, self._dt, self._eps)
        self.mode: int | None = None
        self.transitions: list[Transition] = []
        self.completed: list[tuple[str, float]] = []
        self.time = 0.0
        self.finish_time: float | None = None
        self._route: list[np.ndarray] = []
        self._goal: tuple[float, float] | None = None
        self._ticks = 0
        self._interrupted: str | None = None
        self._position = np.zeros(2)
        self._trace_t: list[float] = []
        self._trace_x: list[np.ndarray] = []
        self._trace_mode: list[int] = []
        self._trace_pos: list[np.ndarray] = []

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
        k = self.courier
        pose = observation["pose"][k]
        self.time = float(observation["time"][0])
        self._position = pose[:2]
        distances = self.perceive(observation)
        if self.hebbian_c1 is not None:
            learning.hebbian_update(self.coefficients.sigma, self.state.ground, self.hebbian_c1)

        serviced = observation["serviced"][k]
        if self._target_rows is not None:
            serviced = serviced[self._target_rows]
        newly = ()
        if int(np.count_nonzero(serviced > 0.5)) != len(self.completed):
            newly = np.flatnonzero((serviced > 0.5) & ~self.done)
            for task in newly:
                completion_reset(self.state, task)
                self.completed.append((self.domain.tasks[task], self.time))
            self._remaining = np.flatnonzero(~self.done)
        if self.mode is None:
            self._select("start")
        elif len(newly) or self._interrupted:
            cause = self._interrupted or "completed"
            self._interrupted = None
            self._select(cause, force_deliberation=cause != "completed")

        if not self.finished:
            self.cognition.step(self.state, self.mode)
            intentions = self.state.intentions
            current = intentions[self.mode]
            if current <= 0.0:
                self._select("dropped")
            elif intentions[self._remaining].max() > current:
                self._select("overtaken")

        self._record()
        if self.finished:
            return np.zeros(3)
        return self._drive(pose, observation["obstacle_offset"][k], distances[self.mode])

    def perceive(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """Target proximity sensors -> ground concepts (in place). Returns the distances
        (m) from the courier to each task's target, shape (T,)."""
        offsets = observation["target_offset"][self.courier]
        if self._target_rows is not None:
            offsets = offsets[self._target_rows]
        distances = np.sqrt(np.einsum("ij,ij->i", offsets, offsets))
        cognition.update_ground(self.state.ground, distances, self._dt, *self._ground)
        return distances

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
                distances = np.array([self.graph.route(self._position, a)[0]
                                      for a in self._approach])
            plan = deliberation.deliberate(
                state.intentions, remaining, self.done, self.coefficients.redundancy,
                distances, kind.distance_bias, kind.minimal_effort, self.deliberation,
                self.domain.initial_intentions)
            options = deliberation.candidates(state.intentions, remaining)
        new = int(options[np.argmax(state.intentions[options])]) if len(options) else FINISHED
        if new != self.mode or plan is not None:
            tasks = self.domain.tasks
            self.transitions.append(Transition(
                self.time, mode_name(tasks, self.mode), mode_name(tasks, new), cause,
                plan is not None,
                [tasks[a] for a in plan.sequence] if plan else None,
                [tasks[a] for a in plan.precluded] if plan else None))
        if new != self.mode:
            self.mode = new
            if new == FINISHED:
                self.finish_time = self.time
                self._route = []
            else:
                self._route = []  # planned on the next drive

    def _drive(self, pose: np.ndarray, obstacles: np.ndarray, target_distance: float
               ) -> np.ndarray:
        return self.drive_to(pose, obstacles, self._approach[self.mode],
                             service=target_distance < self._service_radius)

    def drive_to(self, pose: np.ndarray, obstacles: np.ndarray, goal: np.ndarray,
                 service: bool) -> np.ndarray:
        """Action (left, right, service) that drives along the planned route to `goal`."""
        position, yaw = pose[:2], float(pose[2])
        self._ticks += 1
        goal_key = (float(goal[0]), float(goal[1]))
        if not self._route or goal_key != self._goal:
            self._route = self.graph.route(position, goal)[1]
            self._goal = goal_key
        elif self._ticks % self._replan_every == 0:
            # Re-plan from where the courier is, but keep the route it follows unless the new
            # one is clearly shorter: two equal routes must not take turns at an intersection.
            length, route = self.graph.route(position, goal)
            if length < navigation.route_length(position, self._route) - self._hysteresis:
                self._route = route
        x, y = float(position[0]), float(position[1])
        while (len(self._route) > 1 and math.hypot(self._route[0][0] - x, self._route[0][1] - y)
               < self._waypoint_radius):
            self._route.pop(0)
        omega = navigation.heading_command(yaw, position, self._route[0], obstacles,
                                           self.heading, self._dt, self._heading_substeps)
        left, right = navigation.wheel_speeds(self.heading.speed, omega, self.heading)
        return np.array([left, right, 1.0 if service else 0.0])

    def _record(self) -> None:
        s = self.state
        self._trace_t.append(self.time)
        self._trace_x.append(s.vector())
        self._trace_mode.append(-2 if self.mode is None else self.mode)
        self._trace_pos.append(self._position.copy())
