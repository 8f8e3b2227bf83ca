"""Couriers at rest among moving ones: passing one on its wider side, closing the narrow gap
beside one, and where a finished courier parks (`hdca_mj.agent.traffic`'s rules; the
domain's `[traffic]` section: `rest_pass_offset`, `rest_pass_distance`, `close_rest_gap`,
`park_clearance`).

Not the paper's (its courier is alone). A courier at rest (one that has finished and parked,
or waits at a busy target) is steered around as a static obstacle is; but the heading
dynamics, pulled by a target beyond it, may take the side between it and a wall, too narrow
to pass, and wedge there (`hdca stress --couriers 3`: a courier parked 0.4 m off a target's
approach line held two others for the rest of the case). These rules make the wide side the
one taken. Plain arithmetic on the observation's arrays (MuJoCo-free).
"""
from __future__ import annotations

import math

import numpy as np


def _at_rest_ahead(observation, k: int, pose, at_rest_speed: float):
    """(distance, world x, world y, offset x, offset y, observation row) of each other
    courier courier k sees at rest."""
    x, y, yaw = (float(v) for v in pose)
    c, s = math.cos(yaw), math.sin(yaw)
    out = []
    for row, ((ox, oy), (vx, vy), sj) in enumerate(zip(
            observation["courier_offset"][k].tolist(),
            observation["courier_velocity"][k].tolist(),
            observation["courier_seen"][k].tolist())):
        if sj and vx * vx + vy * vy < at_rest_speed ** 2:
            out.append((math.hypot(ox, oy), x + c * ox - s * oy, y + s * ox + c * oy, ox, oy,
                        row))
    return out


def rest_pass(navigator, observation, k: int, pose, footprint: float, offset: float,
              distance: float, lookahead: float, at_rest_speed: float, room=None,
              aside: float = 0.0):
    """(lane, row, shift) past the nearest courier at rest in courier k's way, or None.

    `row` is that courier's observation row, `shift` (courier k's frame, m) where it is
    perceived from where it stands: `aside` m across the line this courier follows, away
    from the lane (as an oncoming courier is perceived `passing_offset` to the left), so
    that its repeller turns this courier toward the lane and not into the gap on its other
    side, while it is on the lane's side of this courier's heading; (0, 0) otherwise, or
    when `aside` is 0.

    The lane (`navigation.Navigator.wheels`' `lane`) past the nearest courier at rest in
    courier k's way: `offset` m off the line it follows, on the side away from the one at
    rest (the wider side), while that courier is ahead within `distance` m, within a
    footprint pair and `offset` of this courier's heading line, and nearer than the route's
    next waypoint (beyond it, the line is another); None when there is none.

    With `room` = (hallway width, clearance) (`[traffic] rest_pass_side = 1`) the side is
    the one with room, by the walls: the side of its hallway block's centre line
    (`graph.locate`) as seen from the one at rest (the line this courier follows may run
    beside a wall, from where its route was planned: the side away from the one at rest is
    then the wall's), and the lane is `offset` m off the line and at least `offset` m
    beside the one at rest, not nearer the walls than a footprint and `clearance`; on the
    centre line, the side away from the line as without `room`."""
    if not navigator.route:
        return None
    x, y = float(pose[0]), float(pose[1])
    wx, wy = navigator.route[0]
    to_waypoint = math.hypot(wx - x, wy - y)
    reach = 2.0 * footprint + offset
    best = None
    for d, px, py, ox, oy, row in _at_rest_ahead(observation, k, pose, at_rest_speed):
        if ox <= 0.0 or d > distance or abs(oy) > reach or d >= to_waypoint:
            continue
        if best is None or d < best[0]:
            best = (d, px, py, row)
    if best is None:
        return None
    lateral = _lateral(navigator, best, footprint, offset, room, x, y)
    lane = (lateral, lookahead)
    return lane, best[3], _shift(navigator, pose, aside, lane, best, reach)


def _shift(navigator, pose, aside: float, lane, best, near: float) -> tuple[float, float]:
    """Courier k's frame shift (m) of the one at rest at `best` (distance, world x, y):
    `aside` m across the line courier k follows, away from the lane, while the one at rest
    is on the lane's side of courier k's heading (between its heading and the lane, its
    repeller turns it away from the lane) and not nearer than `near` (two footprints and
    the lane's offset: nearer, the two are about to pass, and where it stands its repeller
    keeps them apart); (0, 0) otherwise (on the heading's other side its repeller already
    turns courier k toward the lane)."""
    x, y, yaw = (float(v) for v in pose)
    across = lane[0] - navigator.lane_offset(best[1], best[2])   # > 0: lane right of it
    if aside <= 0.0 or abs(across) < 1e-6:
        return 0.0, 0.0
    (ax, ay), (wx, wy) = navigator.segment(x, y)
    length = math.hypot(wx - ax, wy - ay)
    if length < 1e-6:
        return 0.0, 0.0
    c, s = math.cos(yaw), math.sin(yaw)
    lx, ly = navigator.lane_point(x, y, *lane)
    lane_side = -s * (lx - x) + c * (ly - y)              # > 0: the lane is to the left
    rest_side = -s * (best[1] - x) + c * (best[2] - y)
    if lane_side * rest_side <= 0.0 or best[0] < near:
        return 0.0, 0.0
    ux, uy = (wx - ax) / length, (wy - ay) / length
    sign = -math.copysign(aside, across)     # right of the line is (uy, -ux)
    dx, dy = sign * uy, -sign * ux
    return c * dx + s * dy, -s * dx + c * dy


def _lateral(navigator, best, footprint: float, offset: float, room, x: float, y: float
             ) -> float:
    """The lane's offset (m, right of the line followed) past the one at rest at `best`."""
    side = navigator.lane_offset(best[1], best[2])     # > 0: it is right of the line
    if room is not None:
        width, clearance = room
        _, proj = navigator.graph.locate(np.array([best[1], best[2]]))
        centre = navigator.lane_offset(float(proj[0]), float(proj[1]))
        if abs(centre - side) > 1e-3:                   # off its centre line: pass there
            bound = max(0.0, 0.5 * width - footprint - clearance)
            # at least `offset` off the line and `offset` beside the one at rest: a lane
            # just clear of it keeps the attractor at its bearing, and its repeller wins
            if centre > side:
                lateral = max(offset, side + offset)
            else:
                lateral = min(-offset, side - offset)
            return min(centre + bound, max(centre - bound, lateral))
    if side == 0.0:
        side = -navigator.lane_offset(x, y)            # on the line: pass on this one's side
    return -math.copysign(offset, side)


def gap_points(graph, observation, k: int, pose, footprint: float, hallway_width: float,
               clearance: float, at_rest_speed: float) -> list[tuple[float, float]]:
    """Obstacle points (courier k's frame, m) closing the gap between each courier at rest
    in a hallway block (not within half a hallway width of an intersection's centre) and
    the wall on its side, where that gap is narrower than a footprint with `clearance` on
    either side: the middle of the gap. The walls are `hallway_width` / 2 either side of
    the block's centre line (`graph.locate`)."""
    half = 0.5 * hallway_width
    x, y, yaw = (float(v) for v in pose)
    c, s = math.cos(yaw), math.sin(yaw)
    need = 2.0 * (footprint + clearance)
    nodes = np.asarray(graph.nodes, dtype=float)
    points = []
    for _, px, py, _, _, _ in _at_rest_ahead(observation, k, pose, at_rest_speed):
        if float(np.min(np.hypot(nodes[:, 0] - px, nodes[:, 1] - py))) < half:
            continue                      # in an intersection: no wall beside it
        _, proj = graph.locate(np.array([px, py]))
        lx, ly = px - float(proj[0]), py - float(proj[1])
        r = math.hypot(lx, ly)
        gap = half - r - footprint
        if r < 1e-6 or gap >= need:
            continue
        m = footprint + 0.5 * max(0.0, gap)
        dx, dy = px + lx / r * m - x, py + ly / r * m - y
        points.append((c * dx + s * dy, -s * dx + c * dy))
    return points


def pass_covered_waypoint(navigator, observation, k: int, pose, footprint: float,
                          clearance: float, at_rest_speed: float) -> bool:
    """Passes (in place) the route's next waypoint, when it is not the last, while a
    courier at rest stands within two footprints of it and courier k is within two
    footprints, `clearance` and the waypoint radius of it: courier k cannot come within
    the waypoint radius without touching the one at rest, and circled it (`[traffic]
    pass_covered_waypoint`). Whether it did."""
    route = navigator.route
    if len(route) < 2:
        return False
    x, y = float(pose[0]), float(pose[1])
    wx, wy = route[0]
    if math.hypot(wx - x, wy - y) >= 2.0 * footprint + clearance + navigator.waypoint_radius:
        return False
    for _, px, py, _, _, _ in _at_rest_ahead(observation, k, pose, at_rest_speed):
        if math.hypot(px - wx, py - wy) < 2.0 * footprint:
            navigator.pass_waypoint()
            return True
    return False


def parking_point(graph, start, hallway_width: float, footprint: float, clearance: float
                  ) -> tuple[float, float]:
    """`start` moved toward the centre line of its hallway block (its projection,
    `graph.locate`) until a footprint of radius `footprint` there keeps `clearance` m from
    walls `hallway_width` / 2 from that line; `start` itself when it already does or when
    `clearance` <= 0."""
    x, y = float(start[0]), float(start[1])
    if clearance <= 0.0:
        return x, y
    _, proj = graph.locate(np.array([x, y]))
    px, py = float(proj[0]), float(proj[1])
    r = math.hypot(x - px, y - py)
    room = max(0.0, 0.5 * hallway_width - footprint - clearance)
    if r <= room:
        return x, y
    return px + (x - px) * room / r, py + (y - py) * room / r
