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
