"""A MuJoCo-free stand-in for the office suite: unicycle kinematics, the same observations.

It lets the agent be tested alone (the agent must not need MuJoCo). Its map is taken from the
real office (`world_map`), so both worlds share one geometry.
"""
from __future__ import annotations

import numpy as np

ERRAND_OF_TARGET = ("mail_letter", "retrieve_check", "get_pens", "get_pens", "get_child")
ERRANDS = ("mail_letter", "retrieve_check", "get_pens", "get_child")


class KinematicOffice:
    """Differential-drive couriers moving exactly as their wheels say; no contacts."""

    def __init__(self, world_map: dict, start_xy, n_robots: int = 1, start_yaw: float = 0.0,
                 control_timestep: float = 0.05, service_radius: float = 1.2):
        self.map = world_map
        self.dt = control_timestep
        self.service_radius = service_radius
        self.targets = np.array([t["site"] for t in world_map["targets"].values()])
        boxes = world_map["obstacles"]
        self.box_c = np.array([b["center"] for b in boxes], dtype=float)
        self.box_h = np.array([b["half_size"] for b in boxes], dtype=float)
        self.n = n_robots
        self.pose = np.tile([start_xy[0], start_xy[1], start_yaw], (n_robots, 1)).astype(float)
        self.serviced = np.zeros((n_robots, len(self.targets)))
        self.time = 0.0

    def nearest_points(self, xy: np.ndarray) -> np.ndarray:
        """Nearest point of every box to `xy`, (N, 2) world, sorted nearest first."""
        p = np.clip(xy, self.box_c - self.box_h, self.box_c + self.box_h)
        d = np.hypot(*(p - xy).T)
        return p[np.argsort(d)]

    def clearance(self, xy: np.ndarray) -> float:
        """Distance from the courier's footprint circle at `xy` to the nearest box."""
        p = np.clip(xy, self.box_c - self.box_h, self.box_c + self.box_h)
        return float(np.hypot(*(p - xy).T).min()) - self.map["footprint_radius"]

    def free_distance(self, xy: np.ndarray, yaw: float, limit: float = 1.0) -> list[float]:
        """[ahead, behind]: marched in 5 mm steps (the slow, obvious way)."""
        out = []
        for sign in (1.0, -1.0):
            u = sign * np.array([np.cos(yaw), np.sin(yaw)])
            s = 0.0
            while s < limit and self.clearance(xy + s * u) > 0.0:
                s += 0.005
            out.append(min(s, limit))
        return out

    def observation(self) -> dict:
        n = self.n
        to_local = []
        obstacles = []
        for k in range(n):
            x, y, yaw = self.pose[k]
            c, s = np.cos(yaw), np.sin(yaw)
            rot = np.array([[c, s], [-s, c]])
            to_local.append((self.targets - [x, y]) @ rot.T)
            obstacles.append((self.nearest_points(np.array([x, y]))[:6] - [x, y]) @ rot.T)
        free = [self.free_distance(self.pose[k, :2], self.pose[k, 2]) for k in range(n)]
        return {"pose": self.pose.copy(), "wheel_speed": np.zeros((n, 2)),
                "target_offset": np.array(to_local), "obstacle_offset": np.array(obstacles),
                "free_distance": np.array(free),
                "serviced": self.serviced.copy(), "time": np.array([self.time])}

    def step(self, action: np.ndarray) -> dict:
        r, b = self.map["wheel_radius"], self.map["axle_track"]
        action = np.asarray(action, dtype=float).reshape(self.n, 3)
        substeps = 10
        for k in range(self.n):
            left, right, service = action[k]
            v, w = r * (left + right) / 2, r * (right - left) / b
            for _ in range(substeps):
                self.pose[k, 2] += w * self.dt / substeps
                self.pose[k, 0] += v * np.cos(self.pose[k, 2]) * self.dt / substeps
                self.pose[k, 1] += v * np.sin(self.pose[k, 2]) * self.dt / substeps
            if service > 0.5:
                d = np.hypot(*(self.targets - self.pose[k, :2]).T)
                self.serviced[k, d <= self.service_radius] = 1.0
        self.time += self.dt
        return self.observation()
