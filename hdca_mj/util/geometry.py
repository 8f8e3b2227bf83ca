"""Plane geometry shared by the agent and the suite, free of MuJoCo and of BDI.

The path planner's line of sight (`HallwayGraph.visible`) and a courier's view of a world
event's blocker (`suite.events`) are the same question: does a straight segment miss every
axis-aligned box?
"""
from __future__ import annotations

from typing import Iterable, Sequence


def segment_clear(ax: float, ay: float, bx: float, by: float,
                  boxes: Iterable[Sequence[float]]) -> bool:
    """Whether the segment from (ax, ay) to (bx, by) misses the interior of every box
    (lo x, lo y, hi x, hi y, ...; extra entries ignored), m: the slab test."""
    dx, dy = bx - ax, by - ay
    for box in boxes:
        lx, ly, hx, hy = box[:4]
        t0, t1 = 0.0, 1.0
        for p, d, lo, hi in ((ax, dx, lx, hx), (ay, dy, ly, hy)):
            if d == 0.0:
                if not lo < p < hi:
                    t0, t1 = 1.0, 0.0
                    break
                continue
            u, w = (lo - p) / d, (hi - p) / d
            if u > w:
                u, w = w, u
            t0, t1 = max(t0, u), min(t1, w)
            if t0 >= t1:
                break
        if t0 < t1:
            return False
    return True


# Per-cell tables built tile by tile (the suite's observation tables, the planner's hallway
# tables): a tile's candidates are found by a search radius grown until it holds every cell's
# answer, so that the cost grows with the floor, not with floor x boxes.
TILE = 12              # cells per side of a tile
RADIUS_GROWTH = 1.25   # the search radius's factor per step


def tiles(nx: int, ny: int, size: int = TILE):
    """(i0, i1, j0, j1) of the tiles of size x size cells covering nx x ny cells."""
    for i0 in range(0, nx, size):
        for j0 in range(0, ny, size):
            yield i0, min(i0 + size, nx), j0, min(j0 + size, ny)


def grown_search(gap, start: float, slack: float, enough: int, keep_all, keep_some):
    """The candidates of one tile: (indices, keep, radius). `gap` (M,) is each candidate's
    distance to the tile; from radius `start` (grown by RADIUS_GROWTH), those within radius
    + `slack` are tried with `keep_some(indices) -> (keep, reach)` once there are `enough`,
    and accepted when every cell's `reach` lies within the radius (no candidate farther out
    could change a cell's answer); when every candidate is within, `keep_all()` decides."""
    import numpy as np
    rho = start
    while True:
        sub = np.flatnonzero(gap <= rho + slack)
        if len(sub) == len(gap):
            return np.arange(len(gap)), keep_all(), rho
        if len(sub) >= enough:
            keep, reach = keep_some(sub)
            if reach.max() <= rho:
                return sub, keep, rho
        rho *= RADIUS_GROWTH
