"""Couriers that share the hallways: other couriers in the heading dynamics, a speed law
that yields, a way out of deadlocks, waiting at a busy target.

Not the paper's (its courier is alone): every rule and value here is ours, the domain's
`[traffic]` section, and none acts with one courier (the observation then has no other
couriers and the navigator runs exactly as before).

What a courier senses of the others is the world's (`hdca_mj.suite.traffic`: for each other
courier whether it is in range, its offset, relative heading and velocity in this courier's
frame; the free distances ahead and behind already count their footprints, so the speed law
brakes for a courier in the way as for a wall). On that:

* **Moving repellers.** Each courier in range that is not moving away (relative velocity
  away from this courier: following one is the speed law's) is one more obstacle of the
  heading dynamics (`navigation.turn_rate`, the same repeller R_i W_i D_i as a wall's
  nearest point), placed where it will be nearest to this courier within
  `anticipation_time` s at the present relative velocity (a courier coming head-on repels
  before it is near), and at the near rim
  of its footprint grown by this courier's wheels and `passing_clearance` (the heading
  dynamics know the courier as its chassis, radius `robot_radius`; the footprint holds its
  wheels too; the obstacle points of the static boxes are their nearest points). A courier
  at rest is where it stands (`anticipate_at_rest = 0`), as a static box's nearest point is:
  anticipating it at this courier's own velocity put its point at this courier's centre.
  One moving away is no repeller, unless it is beside or behind within `receding_reach`
  (a turn can bring the two together there; ahead, in the way, following is the speed
  law's). An anticipated point inside the rim is put at the centre, in the direction of
  the anticipated point (`overlap_bearing = 1`, measured worse and off: of where the other
  courier is now).
* **Passing side: keep right.** While a courier comes head-on (ahead, its heading within
  `oncoming_angle` of the opposite of this one's), this courier's attractor moves into the
  right lane: the point `lane_lookahead` m ahead along its hallway, `lane_offset` m right of
  the centre line (`navigation.Navigator.wheels`' `lane`); and the oncoming courier is
  perceived `passing_offset` m to this courier's left, so its repeller turns this courier
  right as well. The other, by the same rules, keeps to its right: they pass.
* **Braking for a courier that comes.** The free distance ahead is shortened, for a
  courier in this one's way that comes toward it, by how far it comes in
  `anticipation_time`: the speed law brakes for where it will be.
* **Yielding** (right of way to the lower courier index): a courier yields (its free
  distance ahead is taken as at most `yield_free`, so the speed law brakes to a stop as for a
  wall) while a courier of lower index that is not oncoming nor at rest is within
  `yield_distance` inside its forward cone of half-angle `yield_angle` and, at the present
  relative velocity, comes within half a footprint of touching in the next
  `anticipation_time` s.
* **One at a time through an intersection** (off with `intersection_radius = 0`, the
  shipped domains' value: measured worse, see the guide's page). A courier within
  `yield_distance` + `intersection_radius` of the waypoint its route enters next (an
  intersection, or its goal) waits (as when yielding) while a courier of lower index,
  moving and not the same way (headings more than `oncoming_angle` apart), is within
  `intersection_radius` of that point and nearer to it.
* **Passing a courier at rest** (`rest_pass_offset`, 0: off). A courier at rest ahead
  within `rest_pass_distance`, in this courier's way and nearer than its next waypoint, is
  passed in a lane `rest_pass_offset` m off the line this courier follows, on the side
  away from it; with `rest_pass_side = 1`, when it stands off its hallway block's centre
  line, on the centre line's side (the side with room: the line this courier follows may
  run beside a wall), `rest_pass_offset` m off the line and at least that beside it, not
  nearer a wall than a footprint and `passing_clearance`. While that courier lies on the
  lane's side of this one's heading, farther than two footprints and `rest_pass_offset`,
  it is perceived `rest_pass_aside` m across the line this courier follows, away from the
  lane (as an oncoming courier is perceived `passing_offset` to the left): its repeller
  turns this courier toward the lane, not into the gap on its other side.
* **A waypoint a courier at rest stands on** (`pass_covered_waypoint`,
  `at_rest.pass_covered_waypoint`): the route's next waypoint, not its last, is passed while
  a courier at rest stands within two footprints of it and this courier is within two
  footprints, `passing_clearance` and the waypoint radius of it (held off by the one at
  rest, it cannot come within the waypoint radius, and circled it).
* **Closing the gap beside a courier at rest** (`close_rest_gap`). The gap between a
  courier at rest in a hallway block and the wall on its side, when narrower than a
  footprint and `passing_clearance` on either side, gets an obstacle point in its middle:
  the heading dynamics steer to the open side, as at a wall (a target on the narrow side
  could otherwise pull a courier into the gap, to wedge there).
* **Off a wall** (`escape_free`, 0: off; `hdca_mj.agent.wall_escape`). A courier whose
  footprint overlaps a wall (the world's free distances are then 0 both ways) takes, in the
  direction that leaves every wall point it overlaps, the free distance the other obstacle
  points and couriers leave, at most `escape_free`: it creeps off instead of standing there
  turning in place.
* **Deadlock exit.** A courier that has got less than `deadlock_progress` m from where it
  was `deadlock_time` s ago (`deadlock_span = 1`: the farthest it got within the window;
  0: its net displacement, by which a courier that went out and back was stuck) with
  another courier within `deadlock_distance` is deadlocked (waiting at a busy target is
  not: the window starts anew); the one of higher index gives way (or, when the other is at
  rest, `AT_REST_SPEED`, whichever is stuck): it plans around the hallway block the other
  stands on (a cut block of the planner, as a blocked hallway is; every block into an
  intersection the other stands in, `blocked_by`) for `detour_time` s.
* **Parking.** A courier that has finished goes back to where it started
  (`park_when_finished`), so that it does not stand at its last target, in another's way;
  a start nearer a wall than `park_clearance` (footprint to wall) is moved toward its
  hallway's centre line for that (`at_rest.parking_point`: a courier cannot settle within the
  waypoint radius of a point at a wall, it circles it).
* **Waiting at a busy target.** A courier whose current target is held by another courier
  (`target_busy`) stops when it is within `wait_distance` of the target's approach point, and
  waits there until the target is free; the record says how long (`waited_s`).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Mapping

import numpy as np

from hdca_mj.agent import at_rest, wall_escape

# m/s: a courier slower than this is at rest (a deadlock with a courier at rest, one that has
# finished or waits, is left by whichever courier is stuck, whatever its index). A courier
# driving at the domain's 1 m/s and braking couriers move faster; one turning in place or
# pushed by a contact moves less.
AT_REST_SPEED = 0.02

PARAMS = ("anticipation_time", "passing_offset", "passing_clearance", "oncoming_angle",
          "lane_offset", "lane_lookahead", "yield_distance", "yield_angle", "yield_free",
          "deadlock_time", "deadlock_progress", "deadlock_distance", "detour_time",
          "wait_distance", "park_when_finished", "intersection_radius", "rest_pass_offset",
          "rest_pass_distance", "park_clearance", "deadlock_span", "close_rest_gap",
          "anticipate_at_rest", "rest_pass_side", "escape_free", "rest_pass_aside",
          "receding_reach", "overlap_bearing", "pass_covered_waypoint")


@dataclasses.dataclass(frozen=True)
class TrafficParams:
    anticipation_time: float   # s
    passing_offset: float      # m
    passing_clearance: float   # m
    oncoming_angle: float      # rad
    lane_offset: float         # m
    lane_lookahead: float      # m
    yield_distance: float      # m
    yield_angle: float         # rad
    yield_free: float          # m
    deadlock_time: float       # s
    deadlock_progress: float   # m
    deadlock_distance: float   # m
    detour_time: float         # s
    wait_distance: float       # m
    park_when_finished: float  # 1: a finished courier returns to its start; 0: it stops
    intersection_radius: float  # m
    rest_pass_offset: float    # m (0: off)
    rest_pass_distance: float  # m
    park_clearance: float      # m (0: off)
    deadlock_span: float       # 1: the farthest the courier got in the window; 0: net
    close_rest_gap: float      # 1: the narrow gap beside a courier at rest is closed; 0: not
    anticipate_at_rest: float  # 1: a courier at rest repels from where it will be nearest; 0:
    #                            from where it stands (a static obstacle's nearest point)
    rest_pass_side: float      # 1: pass one at rest on the side with room; 0: away from the line
    escape_free: float         # m: free distance off a wall the footprint overlaps (0: off)
    rest_pass_aside: float     # m: one at rest perceived this far away from the lane (0: off)
    receding_reach: float      # m: a courier moving away repels within this, beside (0: off)
    overlap_bearing: float     # 1: an anticipated point inside the rim repels from where the
    #                            other is; 0: from the point's own few centimetres of offset
    pass_covered_waypoint: float  # 1: a waypoint one at rest stands on is passed beside it

    @property
    def park(self) -> bool:
        return self.park_when_finished > 0.5


def others(k: int, n: int) -> list[int]:
    """The courier indices of courier k's observation rows of the others (in order)."""
    return [j for j in range(n) if j != k]


def repeller_points(offsets, velocities, headings, seen, footprint: float,
                    p: TrafficParams, robot_radius: float | None = None, at_rest=None,
                    shifts=None) -> list[tuple[float, float]]:
    """The obstacle points (courier frame, m) of the other couriers in range: each where it
    will be nearest within `anticipation_time` at the present relative velocity, moved to
    the near rim of its footprint (grown by this courier's wheels beyond the radius the
    heading dynamics know, `robot_radius`, and by `passing_clearance`), and `passing_offset`
    to the left when it comes head-on. With `anticipate_at_rest = 0` a courier at rest
    (`at_rest`) is where it stands, as a static obstacle's nearest point is: anticipated at
    this courier's own velocity, its point falls inside the rim once this courier is within
    a second of it, and is put at the centre, where the repeller has full weight and a
    direction given by a few centimetres of lateral offset (it turned couriers into the wall
    beside the one at rest). A courier moving away repels only beside or behind within
    `receding_reach`; one whose point falls inside the rim is at the centre, in the direction
    of where it is with `overlap_bearing = 1` (off: of the anticipated point). `shifts`: per courier, where it is perceived from
    where it is (this courier's frame, m; `rest_pass_aside`), None: where it is."""
    rim = footprint if robot_radius is None else (
        2.0 * footprint - robot_radius + p.passing_clearance)
    rest = at_rest if at_rest is not None else [False] * len(seen)
    moved = shifts if shifts is not None else [(0.0, 0.0)] * len(seen)
    points = []
    for (x, y), (vx, vy), h, s, r, (sx, sy) in zip(offsets, velocities, headings, seen, rest,
                                                   moved):
        if not s or (x * vx + y * vy > 0.0 and not _beside(x, y, footprint, p)):
            continue              # out of range, or moving away: following is the speed law's
        x, y = x + sx, y + sy
        # Relative velocity: the other's (given in this frame) minus this courier's own (it
        # is at rest in its own frame, so its own motion is the other's apparent motion: the
        # caller passes velocities relative to this courier).
        v2 = vx * vx + vy * vy
        t = 0.0 if v2 == 0.0 or (r and p.anticipate_at_rest < 0.5) else min(
            p.anticipation_time, max(0.0, -(x * vx + y * vy) / v2))
        px, py = x + t * vx, y + t * vy
        if x > 0.0 and abs(h) > math.pi - p.oncoming_angle:      # oncoming: keep right
            py += p.passing_offset
        d = math.hypot(px, py)
        if d > rim:
            px, py = px * (1.0 - rim / d), py * (1.0 - rim / d)
        elif p.overlap_bearing > 0.5 and math.hypot(x, y) > 1e-9:
            # overlapping: at the centre, in the direction of where the other is now (the
            # anticipated point's own offset is a few centimetres either way)
            e = 1e-3 * max(d, 1e-6) / math.hypot(x, y)
            px, py = x * e, y * e
        else:
            px, py = px * 1e-3, py * 1e-3                        # overlapping: at the centre
        points.append((px, py))
    return points


def _beside(x: float, y: float, footprint: float, p: TrafficParams) -> bool:
    """Whether a courier at (x, y) (this courier's frame, m) that moves away from this one
    still repels (`receding_reach`): within reach and not in the way ahead, where the speed
    law follows it (beside or behind, a turn can bring the two together)."""
    return (math.hypot(x, y) < p.receding_reach
            and not (x > 0.0 and abs(y) < 2.0 * footprint))


def oncoming(offsets, headings, seen, at_rest, p: TrafficParams) -> bool:
    """Whether a courier in range comes head-on: ahead, moving, its heading within
    `oncoming_angle` of the opposite of this one's (a courier at rest is steered around as a
    static obstacle is)."""
    return any(s and not rest and x > 0.0 and abs(h) > math.pi - p.oncoming_angle
               for (x, _), h, s, rest in zip(offsets, headings, seen, at_rest))


def closing_free(offsets, velocities, seen, footprint: float, p: TrafficParams) -> float:
    """The free distance ahead (m) left by the couriers in this courier's way that come
    toward it: each one's distance to touching, less how far it comes in
    `anticipation_time` (the speed law then brakes for where it will be, not where it is).
    `velocities`: the others' own, in this courier's frame. inf when none comes."""
    reach = 2.0 * footprint
    free = math.inf
    for (x, y), (vx, _), s in zip(offsets, velocities, seen):
        if not s or x <= 0.0 or abs(y) >= reach or vx >= 0.0:
            continue
        free = min(free, x - math.sqrt(reach * reach - y * y) + vx * p.anticipation_time)
    return max(0.0, free)


def must_yield(k: int, offsets, velocities, headings, seen, footprint: float,
               p: TrafficParams, at_rest=None) -> bool:
    """Whether courier k yields: a courier of lower index, not oncoming (oncoming couriers
    pass in their lanes), within `yield_distance` in its forward cone of half-angle
    `yield_angle`, whose nearest approach within `anticipation_time` (at the present
    relative velocity) brings the two footprints within half a footprint of touching."""
    rest = at_rest if at_rest is not None else [False] * len(seen)
    for j, (x, y), (vx, vy), h, s, r in zip(others(k, len(seen) + 1), offsets, velocities,
                                            headings, seen, rest):
        if not s or r or j > k or abs(h) > math.pi - p.oncoming_angle:
            continue              # (a courier at rest is steered around, not yielded to)
        d = math.hypot(x, y)
        if d > p.yield_distance or x <= 0.0 or abs(math.atan2(y, x)) > p.yield_angle:
            continue
        v2 = vx * vx + vy * vy
        t = 0.0 if v2 == 0.0 else min(p.anticipation_time, max(0.0, -(x * vx + y * vy) / v2))
        if math.hypot(x + t * vx, y + t * vy) < 2.5 * footprint:
            return True
    return False


class Traffic:
    """One courier's traffic rules over a run (the module docstring)."""

    def __init__(self, params: TrafficParams, courier: int, footprint: float, dt: float,
                 robot_radius: float | None = None, hallway_width: float | None = None):
        self.p, self.k, self.footprint, self.dt = params, courier, footprint, dt
        self.robot_radius = robot_radius     # the heading dynamics' own radius (m)
        self.hallway_width = hallway_width   # m (parking, closing gaps; None: neither)
        self.reset()

    def reset(self) -> None:
        self.waited_ticks = 0
        self.yield_ticks = 0
        self.detours = 0
        self._history: list[tuple[float, float]] = []
        self._detour_until: float | None = None
        self._graph_before = None          # the planner's graph before a detour

    def drive(self, navigator, observation: Mapping[str, np.ndarray], goal, time: float,
              target_row: int | None) -> tuple[float, float]:
        """(left, right) wheel speeds for this tick toward `goal` (m, world) under the
        traffic rules: `navigator.wheels` with the other couriers' repellers and the yield
        rule, (0, 0) while waiting at a busy target; a deadlock starts a detour (the
        navigator's graph with the other courier's block cut, `detour_time` s)."""
        k = self.k
        pose = observation["pose"][k]
        if self._graph_before is not None and time >= self._detour_until:
            navigator.graph, self._graph_before = self._graph_before, None
            navigator.forget_route()
        if self.p.pass_covered_waypoint > 0.5:
            at_rest.pass_covered_waypoint(navigator, observation, k, pose, self.footprint,
                                          self.p.passing_clearance, AT_REST_SPEED)
        passing = None
        if self.p.rest_pass_offset > 0.0:
            room = (None if self.p.rest_pass_side < 0.5 or self.hallway_width is None
                    else (self.hallway_width, self.p.passing_clearance))
            passing = at_rest.rest_pass(navigator, observation, self.k, pose, self.footprint,
                                        self.p.rest_pass_offset, self.p.rest_pass_distance,
                                        self.p.lane_lookahead, AT_REST_SPEED, room,
                                        self.p.rest_pass_aside)
        obstacles, free, hold, detour, lane = self.apply(
            observation, pose, observation["obstacle_offset"][k],
            observation["free_distance"][k], time, target_row, goal,
            None if passing is None else passing[1:])
        if self.p.escape_free > 0.0:
            free = np.array(wall_escape.escape_free(
                free, observation["obstacle_offset"][k], observation["courier_offset"][k],
                observation["courier_seen"][k].tolist(), self.footprint, self.p.escape_free))
        if self.p.close_rest_gap > 0.5 and self.hallway_width is not None:
            gaps = at_rest.gap_points(navigator.graph, observation, self.k, pose,
                                      self.footprint, self.hallway_width,
                                      self.p.passing_clearance, AT_REST_SPEED)
            if gaps:
                obstacles = np.concatenate([np.asarray(obstacles, dtype=float).reshape(-1, 2),
                                            np.array(gaps)])
        if lane is None and passing is not None:
            lane = passing[0]
        if navigator.route and self._intersection_taken(observation, pose,
                                                        navigator.route[0]):
            free = np.array([min(float(free[0]), self.p.yield_free), free[1]])
            self.yield_ticks += 1
        if detour is not None and self._graph_before is None:
            point, _ = detour
            graph = navigator.graph
            around = graph.without(blocked_by(graph, point, self.p.deadlock_distance))
            if np.isfinite(around.route(pose[:2].tolist(), goal)[0]):
                self._graph_before = graph
                navigator.graph = around
                navigator.forget_route()
        if self._graph_before is not None and free[0] < 2.0 * self.p.yield_free:
            # A detour from nose to nose: turn in place toward the new route first (at a
            # standstill the attractor has no weight, `navigation.target_weight`).
            turn = self._turn_toward(navigator, pose, goal)
            if turn is not None:
                return turn
        if hold:
            # Waiting: into the right lane at a crawl, then at rest there (out of the way of
            # a courier leaving the target).
            if navigator.route and navigator.lane_offset(*pose[:2].tolist()) < (
                    0.8 * self.p.lane_offset):
                crawl = np.array([min(float(free[0]), self.p.yield_free + 0.1 * 0.2),
                                  free[1]])
                return navigator.wheels(pose, obstacles, crawl, goal,
                                        (self.p.lane_offset, self.p.lane_lookahead))
            return 0.0, 0.0
        return navigator.wheels(pose, obstacles, free, goal, lane)

    def apply(self, observation: Mapping[str, np.ndarray], pose, obstacles, free,
              time: float, target_row: int | None, approach, aside=None) -> tuple:
        """(obstacles, free, hold, detour, lane): this tick's obstacle points (the static
        ones and the other couriers' repellers), free distances (ahead at most `yield_free`
        to yield), whether to stand still (waiting at a busy target), (a point where another
        courier stands that the route should avoid, until when) for a deadlock exit or
        None, and the lane (`navigation.Navigator.wheels`) while a courier comes head-on or
        None. `aside`: (row, shift) of a courier at rest being passed (`at_rest.rest_pass`),
        perceived `shift` from where it stands unless a courier comes head-on (its lane is
        then the one taken)."""
        k = self.k
        seen = observation["courier_seen"][k].tolist()
        offsets = observation["courier_offset"][k].tolist()
        # The others' velocities relative to this courier, in its frame: theirs minus its own
        # (its own: the forward speed along x, from its last command, is not observed; the
        # pose history gives it).
        own = self._own_velocity(pose)
        velocities = [(vx - own[0], vy - own[1])
                      for vx, vy in observation["courier_velocity"][k].tolist()]
        headings = observation["courier_heading"][k].tolist()
        at_rest = [vx * vx + vy * vy < AT_REST_SPEED ** 2
                   for vx, vy in observation["courier_velocity"][k].tolist()]
        head_on = oncoming(offsets, headings, seen, at_rest, self.p)
        shifts = None
        if aside is not None and not head_on:
            shifts = [(0.0, 0.0)] * len(seen)
            shifts[aside[0]] = aside[1]
        # (a courier at rest is no head-on courier: no passing offset for it)
        points = repeller_points(offsets, velocities,
                                 [0.0 if r else h for h, r in zip(headings, at_rest)], seen,
                                 self.footprint, self.p, self.robot_radius, at_rest, shifts)
        if points:
            obstacles = np.concatenate([np.asarray(obstacles, dtype=float).reshape(-1, 2),
                                        np.array(points)])
        hold = False
        free = np.asarray(free, dtype=float)
        ahead = closing_free(offsets, observation["courier_velocity"][k].tolist(), seen,
                             self.footprint, self.p)
        if ahead < free[0]:
            free = np.array([ahead, free[1]])
        if target_row is not None and observation["target_busy"][k][target_row] > 0.5:
            if math.hypot(approach[0] - pose[0], approach[1] - pose[1]) < self.p.wait_distance:
                hold = True
                self.waited_ticks += 1
        if not hold and must_yield(k, offsets, velocities, headings, seen, self.footprint,
                                   self.p, at_rest):
            free = np.array([min(float(free[0]), self.p.yield_free), free[1]])
            self.yield_ticks += 1
        lane = (self.p.lane_offset, self.p.lane_lookahead) if head_on else None
        if hold:
            self._history.clear()      # waiting at a busy target is no deadlock
        detour = self._deadlock(pose, offsets, seen, at_rest, time)
        return obstacles, free, hold, detour, lane

    def _intersection_taken(self, observation, pose, waypoint) -> bool:
        """Whether this courier, within `yield_distance` + `intersection_radius` of the
        waypoint its route enters next, must wait: a courier of lower index is within
        `intersection_radius` of it (in the intersection), nearer to it than this one and not
        at rest."""
        if self.p.intersection_radius <= 0.0:
            return False                                  # the rule is off
        x, y, yaw = (float(v) for v in pose)
        wx, wy = float(waypoint[0]), float(waypoint[1])
        d = math.hypot(wx - x, wy - y)
        if d > self.p.yield_distance + self.p.intersection_radius:
            return False
        k = self.k
        c, s = math.cos(yaw), math.sin(yaw)
        seen = observation["courier_seen"][k].tolist()
        for j, (ox, oy), (vx, vy), h, sj in zip(others(k, len(seen) + 1),
                                                observation["courier_offset"][k].tolist(),
                                                observation["courier_velocity"][k].tolist(),
                                                observation["courier_heading"][k].tolist(),
                                                seen):
            if (not sj or j > k or vx * vx + vy * vy < AT_REST_SPEED ** 2
                    or abs(h) < self.p.oncoming_angle):
                continue   # (at rest: steered around; the same way: the speed law follows)
            px, py = x + c * ox - s * oy, y + s * ox + c * oy
            dj = math.hypot(px - wx, py - wy)
            if dj < self.p.intersection_radius and dj < d:
                return True
        return False

    def park_point(self, graph, start, hallway_width: float) -> tuple[float, float]:
        """Where a finished courier parks (`park_when_finished`): its start, moved toward
        the centre line of its hallway (`graph.locate`) until its footprint keeps
        `park_clearance` m from the hallway's walls (a courier cannot settle within the
        waypoint radius of a point at a wall: it circles it); the start itself with
        `park_clearance = 0`."""
        return at_rest.parking_point(graph, start, hallway_width, self.footprint,
                                     self.p.park_clearance)

    def _turn_toward(self, navigator, pose, goal):
        """(left, right) turning in place toward the route's first waypoint while it is more
        than a right angle off the heading; None once it is not."""
        x, y, yaw = (float(v) for v in pose)
        _, route = navigator.graph.route((x, y), goal)
        wx, wy = route[0]
        error = math.remainder(math.atan2(wy - y, wx - x) - yaw, 2.0 * math.pi)
        if abs(error) <= 0.5 * math.pi:
            return None
        h = navigator.heading
        rate = math.copysign(0.5 * h.max_turn_rate, error)
        wheel = 0.5 * rate * h.axle_track / h.wheel_radius
        return -wheel, wheel

    def _own_velocity(self, pose) -> tuple[float, float]:
        """This courier's velocity in its own frame from its last two poses (m/s)."""
        x, y, yaw = float(pose[0]), float(pose[1]), float(pose[2])
        if not self._history:
            return 0.0, 0.0
        px, py = self._history[-1]
        vx, vy = (x - px) / self.dt, (y - py) / self.dt
        c, s = math.cos(yaw), math.sin(yaw)
        return c * vx + s * vy, -s * vx + c * vy

    def _deadlock(self, pose, offsets, seen, at_rest, time: float):
        x, y = float(pose[0]), float(pose[1])
        self._history.append((x, y))
        window = max(1, int(round(self.p.deadlock_time / self.dt)))
        if len(self._history) > window + 1:
            del self._history[0]
        if self._detour_until is not None and time < self._detour_until:
            return None
        self._detour_until = None
        if len(self._history) <= window:
            return None
        x0, y0 = self._history[0]
        if self.p.deadlock_span > 0.5:
            # the farthest it got from where it was: out and back is progress, not a deadlock
            moved = max(math.hypot(hx - x0, hy - y0) for hx, hy in self._history)
        else:
            moved = math.hypot(x - x0, y - y0)
        if moved >= self.p.deadlock_progress:
            return None
        c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
        n = len(seen) + 1
        for j, (ox, oy), sj, rest in zip(others(self.k, n), offsets, seen, at_rest):
            if sj and (j < self.k or rest) and math.hypot(ox, oy) < self.p.deadlock_distance:
                self._detour_until = time + self.p.detour_time
                self._history.clear()
                self.detours += 1
                return (x + c * ox - s * oy, y + s * ox + c * oy), self._detour_until
        return None


def blocked_by(graph, point, near: float) -> dict:
    """The planner's cut blocks (block index -> cut point) for a courier standing at
    `point`: its hallway block, and, when it stands within `near` of an intersection, every
    block into that intersection (cut half a metre in from it): a courier in an
    intersection closes it."""
    point = np.asarray(point, dtype=float)
    e, _ = graph.locate(point)
    cut = {int(e): tuple(point.tolist())}
    nodes = np.asarray(graph.nodes, dtype=float)
    d = np.hypot(*(nodes - point).T)
    i = int(np.argmin(d))
    if d[i] < near:
        for b, (u, v) in enumerate(np.asarray(graph.edges).tolist()):
            if i in (u, v):
                other = nodes[v if u == i else u]
                step = other - nodes[i]
                cut[b] = tuple((nodes[i] + 0.5 * step / np.hypot(*step)).tolist())
    return cut


def make(domain, courier: int, footprint: float, robot_radius: float | None = None,
         hallway_width: float | None = None) -> Traffic:
    """Courier `courier`'s traffic rules from the domain's `[traffic]` parameters (a one-line
    ValueError when the domain has none)."""
    if "traffic" not in domain.parameters:
        raise ValueError(f"domain {domain.name!r}: several couriers share the world, which "
                         f"needs the domain's [traffic] parameters ({', '.join(PARAMS)})")
    params = TrafficParams(**{n: domain.param("traffic", n) for n in PARAMS})
    return Traffic(params, courier, footprint, domain.param("cognition", "dt"), robot_radius,
                   hallway_width)
