"""Hebbian training along a pre-specified route (paper, section 4.1 and 5.1).

The trainer drives the agent's courier along the route, perceiving targets as ground
concepts, and applies eq. 4 (`hdca_mj.agent.learning.hebbian_update`) at every control step
until the route ends.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from hdca_mj.agent.agent import HDCAAgent
from hdca_mj.agent.domain import AgentKind, Domain
from hdca_mj.agent.learning import hebbian_update


class HebbianRouteTrainer:
    """Hebbian training (section 4.1): the agent drives a pre-specified route, perceiving
    targets as ground concepts, and applies eq. 4 at every control step until the route ends.

    Args:
      domain, world_map: as for `HDCAAgent`.
      route: (x, y) points in metres, visited in order (the planner joins them through the
        hallways).
      c1: eq. 4's scaling constant.
      sigma: the starting sigma (default: the domain's); the trainer changes its own copy.
    """

    keeps_observation = False      # (as HDCAAgent: `step` keeps none of its arrays)

    def __init__(self, domain: Domain, world_map: Mapping, route: list, c1: float,
                 sigma: np.ndarray | None = None, courier: int = 0):
        kind = AgentKind("training", False, False, False, ())
        self._agent = HDCAAgent(domain, kind, world_map, courier=courier)
        self.sigma = (domain.coefficients.sigma if sigma is None else sigma).copy()
        self.c1 = c1
        self.route = [np.asarray(p, dtype=float) for p in route]
        self._leg = 0
        self.finished = False
        self.time = 0.0
        self.coactive_steps = 0
        self.waypoint_radius = domain.param("navigation", "waypoint_radius")

    def step(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        a = self._agent
        k = a.courier
        pose = observation["pose"][k]
        self.time = float(observation["time"][0])
        a.perceive(observation)
        if np.count_nonzero(a.state.ground > 0) >= 2:
            self.coactive_steps += 1
        hebbian_update(self.sigma, a.state.ground, self.c1)
        position = pose[:2]
        if np.linalg.norm(self.route[self._leg] - position) < self.waypoint_radius:
            self._leg += 1
            if self._leg == len(self.route):
                self.finished = True
                return np.zeros(3)
        return a.drive_to(observation, self.route[self._leg], service=False)
