"""Several couriers in one world: what they sense of each other, where they start, which
target serves whom.

With one courier nothing here runs (its observation and records are the paper's). With n > 1
couriers the task (`hdca_mj.suite.task.Errands`) adds to every courier's observation row what
it senses of the n - 1 others (in courier order, skipping itself):

  courier_seen      (n-1,)    1.0 where the other courier is within `sensing.courier_range`
  courier_offset    (n-1, 2)  the other's centre in this courier's frame (x fwd, y left), m
  courier_heading   (n-1,)    the other's heading minus this one's, wrapped to (-pi, pi], rad
  courier_velocity  (n-1, 2)  the other's planar velocity in this courier's frame, m/s
  target_busy       (T,)      1.0 where another courier holds the target (`[service]`)

(zeros for a courier out of range), and its `free_distance` counts the other couriers'
footprints as it counts static boxes: how far its footprint can drive straight ahead, and
back, before it touches another courier's footprint (every courier is a circle of the
footprint radius), clipped to the same range.

The values (assets/traffic.toml, each {value, unit, why}) are listed on the parameters page.
"""
from __future__ import annotations

import functools
import math
from typing import Callable, Sequence

from hdca_mj.util.documented import documented
from hdca_mj.util.resources import data_dir

# m/s: a courier slower than this is at rest (a courier at the domain's 1 m/s, or braking,
# moves faster; one turning in place or nudged by a contact moves less).
AT_REST_SPEED = 0.02


@functools.lru_cache(maxsize=1)
def _raw() -> dict:
    import tomllib
    return tomllib.loads((data_dir("assets") / "traffic.toml").read_text())


def parameter(section: str, name: str) -> float:
    """A value of assets/traffic.toml."""
    return float(_raw()[section][name]["value"])


def documented_parameters():
    """assets/traffic.toml's entries in file order, with unit and why."""
    return documented(_raw())


# ---------------------------------------------------------------------------- placement
def spread_starts(point: Sequence[float], n: int, clearance: Callable, spacing: float,
                  footprint: float) -> list[tuple[float, float]]:
    """n start points near `point`, `spacing` apart: the point itself, then points along the
    free direction (east, west, north, south, in that order) where every footprint fits
    (`clearance([[x, y]])` >= 0) and keeps `spacing` from those placed. ValueError when n do
    not fit within 3 spacings of the point."""
    x0, y0 = float(point[0]), float(point[1])
    placed = [(x0, y0)]
    steps = [(i * spacing * dx, i * spacing * dy) for i in (1, 2, 3)
             for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))]
    for dx, dy in steps:
        if len(placed) == n:
            break
        p = (x0 + dx, y0 + dy)
        if (clearance([p])[0] >= 0.0
                and all(math.dist(p, q) >= max(spacing, 2 * footprint) - 1e-9
                        for q in placed)):
            placed.append(p)
    if len(placed) < n:
        raise ValueError(f"start {list(point)!r}: {n} couriers do not fit apart near it "
                         f"({spacing:g} m between centres); valid: a start in a hallway, or "
                         "one start per courier")
    return placed


# ----------------------------------------------------------------------------- sensing
def wrap(angle: float) -> float:
    """`angle` wrapped to (-pi, pi]."""
    a = math.remainder(angle, 2.0 * math.pi)
    return math.pi if a == -math.pi else a


class Sensing:
    """What n couriers sense of each other (module docstring), for poses and velocities."""

    def __init__(self, n: int, footprint: float, sensing_range: float, free_range: float):
        self.n, self.footprint = n, footprint
        self.range, self.free_range = sensing_range, free_range

    def size(self) -> int:
        """Values per courier row: seen, offset, heading, velocity of each other courier."""
        return 6 * (self.n - 1)

    def sense(self, poses: list, velocities: list) -> tuple[list[list[float]], list]:
        """(rows, free): per courier its values [seen (n-1), offsets (n-1, 2) flat, headings
        (n-1), velocities (n-1, 2) flat], and its free distances (ahead, behind) to the
        other couriers' footprints (at most `free_range`)."""
        reach = 2.0 * self.footprint
        rows, free = [], []
        for k, (x, y, yaw) in enumerate(poses):
            c, s = math.cos(yaw), math.sin(yaw)
            seen, offsets, headings, speeds = [], [], [], []
            ahead = behind = self.free_range
            for j, (xj, yj, yawj) in enumerate(poses):
                if j == k:
                    continue
                dx, dy = xj - x, yj - y
                lx, ly = c * dx + s * dy, -s * dx + c * dy
                d2 = lx * lx + ly * ly
                if d2 < reach * reach:   # footprints overlap: no way toward the other
                    if lx > 0:
                        ahead = 0.0
                    else:
                        behind = 0.0
                elif abs(ly) < reach:
                    run = lx - math.copysign(math.sqrt(reach * reach - ly * ly), lx)
                    if lx > 0:
                        ahead = min(ahead, run)
                    else:
                        behind = min(behind, -run)
                if d2 <= self.range * self.range:
                    vx, vy = velocities[j]
                    seen.append(1.0)
                    offsets += (lx, ly)
                    headings.append(wrap(yawj - yaw))
                    speeds += (c * vx + s * vy, -s * vx + c * vy)
                else:
                    seen.append(0.0)
                    offsets += (0.0, 0.0)
                    headings.append(0.0)
                    speeds += (0.0, 0.0)
            rows.append(seen + offsets + headings + speeds)
            free.append((max(0.0, ahead), max(0.0, behind)))
        return rows, free


class Holders:
    """Which courier holds each target (`[service] one_at_a_time`): the first courier that
    asks for service within the service radius holds the target until its centre leaves the
    radius, or until it has stood at rest there for `[service] release_after_rest` s after
    being served (a courier parked at a target holds it no longer); meanwhile the others are
    refused there."""

    def __init__(self, n_targets: int, release_ticks: int = 0):
        self.holder = [-1] * n_targets
        self.release_ticks = release_ticks

    def reset(self) -> None:
        self.holder = [-1] * len(self.holder)

    def release(self, near: list[list[bool]], served=None, rest_ticks=None) -> None:
        """Frees every target whose holder is no longer near it (`near[k][i]`), or has been
        served there (`served[k][i]`) and at rest for `release_ticks` (`rest_ticks[k]`)."""
        for i, k in enumerate(self.holder):
            if k < 0:
                continue
            if not near[k][i] or (served is not None and served[k][i]
                                  and rest_ticks[k] >= self.release_ticks):
                self.holder[i] = -1

    def may_serve(self, k: int, i: int) -> bool:
        """Whether courier k may be served at target i now (and takes it if it is free)."""
        if self.holder[i] < 0:
            self.holder[i] = k
        return self.holder[i] == k

    def busy(self, n: int) -> list[list[float]]:
        """(n, T): 1.0 where another courier holds the target."""
        return [[1.0 if h >= 0 and h != k else 0.0 for h in self.holder] for k in range(n)]
