"""Off a wall: the free distance of a courier whose footprint overlaps a wall
(`hdca_mj.agent.traffic`'s rule; the domain's `[traffic] escape_free`).

Not the paper's (its courier, alone, keeps off the walls: the heading dynamics turn it away
before its footprint reaches one). Among other couriers a repeller can push a courier's
footprint onto a wall; the world's free distances are then 0 both ways ("0 where it
touches already", `hdca_mj.suite.sensing`), so the speed law holds it there for good, and
turning in place swings its wheels into the wall (`hdca stress --couriers 2 --seed 1`, a
courier leaving the mail room beside one coming in). Here the direction (ahead or behind)
that moves the footprint off every wall point it overlaps gets the free distance the
observation's other obstacle points and couriers leave it, at most `escape_free`. Plain
arithmetic on the observation's arrays (MuJoCo-free).
"""
from __future__ import annotations

import math


def _ray_free(points, radius: float, sign: float, skip) -> float:
    """How far a circle at the origin moving along `sign` x (courier frame) goes before it
    touches a circle of `radius` about one of `points` (inf: never); `skip(i)`: ignored."""
    free = math.inf
    for i, (x, y) in enumerate(points):
        x = sign * x
        if skip(i) or x <= 0.0 or abs(y) >= radius:
            continue
        free = min(free, x - math.sqrt(radius * radius - y * y))
    return free


def escape_free(free, static_points, courier_offsets, seen, footprint: float, cap: float
                ) -> tuple[float, float]:
    """(ahead, behind) free distances (m): `free` itself unless the footprint (radius
    `footprint`) overlaps a static obstacle point (`static_points`, courier frame); then each
    direction along which every overlapped point lies behind gets what the other static
    points (a footprint's reach) and the other couriers in range (two footprints') leave,
    at most `cap`; a direction into an overlapped point keeps 0. `cap <= 0`: off."""
    if cap <= 0.0:
        return free
    points = [(float(x), float(y)) for x, y in static_points]
    overlapped = [i for i, (x, y) in enumerate(points) if math.hypot(x, y) < footprint]
    if not overlapped:
        return free
    others = [(float(x), float(y)) for (x, y), s in zip(courier_offsets, seen) if s]
    out = []
    for sign, given in ((1.0, free[0]), (-1.0, free[1])):
        if any(sign * points[i][0] > 0.0 for i in overlapped):
            out.append(float(given))              # into the wall it touches: no way
            continue
        way = min(cap, _ray_free(points, footprint, sign, lambda i: i in overlapped),
                  _ray_free(others, 2.0 * footprint, sign, lambda i: False))
        out.append(max(float(given), max(0.0, way)))
    return out[0], out[1]
