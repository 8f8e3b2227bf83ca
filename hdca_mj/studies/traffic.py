"""Multi-courier stress: couriers that meet in the hallways (`hdca stress --couriers N`).

Every case puts N couriers (2 or 3) in the world with one errand each, driven by the domain's
navigation and its traffic rules (`hdca_mj.agent.traffic`; no cognition), and forces an
encounter. The families:

  head_on     two couriers at the two ends of a hallway block drive through it toward each
              other and on to the intersection beyond the other's end (a third, if any,
              follows the first one 1 m behind)
  swap        two couriers at the two ends of a block exchange places through it (a third
              crosses the block's far end)
  crossing    couriers at neighbours of an intersection drive across it to the opposite
              neighbour (perpendicular hallways: they cross in the intersection)
  following   couriers in a row 1 m apart along a hallway, all driving the same way to
              different intersections along it
  same_target every courier asks for service at the same target, from random free starts,
              then drives back to where it started (one at a time: `[service]` in
              assets/traffic.toml; a start near a wall moved off it, `[traffic]
              park_clearance`: the record's `returns_to`)
  random      random free starts (1.5 m apart) and headings, each to a random target
              (served there) and back

A case ends when every courier has done its errand (`arrived`), when two couriers touch or
a courier touches a wall (`contact`, counted separately: courier-courier and wall contact
ticks), when a courier is pinned, or at its time limit (`timeout`: a deadlock). Each courier's
time is compared with a lone courier's on the same errand from the same start and heading
(`slowdown`: the ratio). Every case follows from (seed, index) alone.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, Callable, Mapping

import numpy as np

from hdca_mj import rollout
from hdca_mj.agent import traffic as rules
from hdca_mj.agent.agent import make_navigator
from hdca_mj.agent.domain import Domain, load_domain

FAMILIES = ("head_on", "swap", "crossing", "following", "same_target", "random")
SLACK_S = 40.0          # s: a case's time limit is twice the longest lone route plus this
FOLLOW_GAP = 1.0        # m: couriers in a row start this far apart (centre to centre)


@dataclasses.dataclass(frozen=True)
class Case:
    index: int
    family: str
    starts: tuple            # N (x, y)
    yaws: tuple              # N rad
    goals: tuple             # N: a target name (served there, then back to the start) or (x, y)

    def to_dict(self) -> dict:
        return {"index": self.index, "family": self.family,
                "starts": [list(p) for p in self.starts], "yaws": list(self.yaws),
                "goals": [g if isinstance(g, str) else list(g) for g in self.goals]}


def _world(domain: Domain, world):
    env = rollout.make_env(None, 1, 10.0, control_timestep=domain.param("cognition", "dt"),
                           world=world)
    return env.physics


def _heading(a, b) -> float:
    return math.atan2(b[1] - a[1], b[0] - a[0])


def _free_point(rng, physics, placed, apart=1.5) -> tuple[float, float]:
    lo, hi = physics.world_map()["interior"]
    while True:
        p = rng.uniform(lo, hi, size=2)
        if (physics.clearance_at([p])[0] >= 0.1
                and all(math.dist(p, q) >= apart for q in placed)):
            return float(p[0]), float(p[1])


def make_cases(n_couriers: int, n_cases: int, seed: int, domain: Domain,
               world: Any = None) -> list[Case]:
    """`n_cases` cases of `n_couriers` couriers, the families in turn (`FAMILIES`), each
    family's encounters over the world's hallways and intersections in order, drawn from
    `seed` where a family needs a draw."""
    physics = _world(domain, world)
    m = physics.world_map()
    inter = {k: tuple(v) for k, v in m["intersections"].items()}
    segments = [tuple(s) for s in m["hallways"]]
    neighbours: dict[str, list[str]] = {k: [] for k in inter}
    for a, b in segments:
        neighbours[a].append(b)
        neighbours[b].append(a)
    targets = list(m["targets"])
    rng = np.random.default_rng(seed)

    def beyond(a, b):
        """The neighbour of b straight on from a (or b itself at a wall)."""
        d = np.subtract(inter[b], inter[a])
        for c in neighbours[b]:
            e = np.subtract(inter[c], inter[b])
            if c != a and abs(d[0] * e[1] - d[1] * e[0]) < 1e-9 and d @ e > 0:
                return c
        return b

    def along(a, b, t):
        return tuple(float(v) for v in np.add(inter[a], t * np.subtract(inter[b], inter[a])))

    def head_on(i):
        a, b = segments[i % len(segments)]
        starts = [inter[a], inter[b]]
        goals = [inter[beyond(a, b)], inter[beyond(b, a)]]
        yaws = [_heading(inter[a], inter[b]), _heading(inter[b], inter[a])]
        if n_couriers > 2:
            back = np.subtract(inter[a], inter[b])
            back = back / np.hypot(*back) * FOLLOW_GAP
            p = tuple(float(v) for v in np.add(inter[a], back))
            if physics.clearance_at([p])[0] < 0.05:
                p = along(a, b, FOLLOW_GAP / math.dist(inter[a], inter[b]))
                starts[0], p = p, starts[0]
            starts.append(p)
            path = ahead(a, b, 2)                   # the first goes on, the follower to b
            goals[0] = inter[path[-1]]
            goals.append(inter[path[0]] if len(path) > 1 else inter[a])
            yaws.append(yaws[0])
        return starts, yaws, goals

    def swap(i):
        a, b = segments[i % len(segments)]
        starts, goals = [inter[a], inter[b]], [inter[b], inter[a]]
        yaws = [_heading(inter[a], inter[b]), _heading(inter[b], inter[a])]
        if n_couriers > 2:
            others = [c for c in neighbours[b] if c != a]
            c = others[i % len(others)] if others else a
            far = [d for d in neighbours[b] if d not in (a, c)] or [c]
            starts.append(inter[c])
            goals.append(inter[far[0]])
            yaws.append(_heading(inter[c], inter[b]))
        return starts, yaws, goals

    def turn(c, a, b):       # the 2-D cross product of c->a and c->b (0: a straight line)
        (ax, ay), (bx, by) = np.subtract(inter[a], inter[c]), np.subtract(inter[b], inter[c])
        return ax * by - ay * bx

    crossings = [(c, a, b) for c in inter for a in neighbours[c] for b in neighbours[c]
                 if a < b and abs(turn(c, a, b)) > 1e-9]

    def crossing(i):
        c, a, b = crossings[i % len(crossings)]
        ends = [a, b] + [d for d in neighbours[c] if d not in (a, b)]
        ends = ends[:n_couriers]
        starts = [inter[e] for e in ends]
        # across to the opposite side; where there is none (a corner), to the other end
        names: list[str] = []
        for m, e in enumerate(ends):
            straight = beyond(e, c)
            if straight == c or straight in names:
                straight = next((g for g in ends[m + 1:] + ends[:m] if g not in names), c)
            names.append(straight)
        yaws = [_heading(inter[e], inter[c]) for e in ends]
        while len(starts) < n_couriers:   # a corner: the third follows the first, and goes on
            back = np.subtract(inter[ends[0]], inter[c])
            p = tuple(float(v) for v in np.add(inter[ends[0]], back / np.hypot(*back)
                                               * FOLLOW_GAP))
            starts.append(p if physics.clearance_at([p])[0] >= 0.05
                          else along(ends[0], c, 0.3))
            names.append(ahead(c, names[0], 2)[-1])
            yaws.append(yaws[0])
        return starts, yaws, [inter[g] for g in names]

    def ahead(a, b, count):
        """`count` intersections from b on, straight on where the hallway goes on, else
        turning to the first neighbour not yet passed."""
        path, prev, here = [b], a, b
        while len(path) < count:
            nxt = beyond(prev, here)
            if nxt == here or nxt in path or nxt == a:
                options = [c for c in neighbours[here] if c not in path and c != a]
                if not options:
                    break
                nxt = options[0]
            path.append(nxt)
            prev, here = here, nxt
        return path

    def following(i):
        a, b = segments[i % len(segments)]
        yaw = _heading(inter[a], inter[b])
        length = math.dist(inter[a], inter[b])
        starts = [along(a, b, (n_couriers - 1 - j) * FOLLOW_GAP / length)
                  for j in range(n_couriers)]
        path = ahead(a, b, n_couriers)
        path += [path[-1]] * (n_couriers - len(path))
        # the leader goes furthest: every courier to its own intersection along the way
        goals = [inter[path[n_couriers - 1 - j]] for j in range(n_couriers)]
        return starts, [yaw] * n_couriers, goals

    def same_target(i):
        placed: list = []
        for _ in range(n_couriers):
            placed.append(_free_point(rng, physics, placed))
        yaws = [float(rng.uniform(-math.pi, math.pi)) for _ in placed]
        return placed, yaws, [targets[i % len(targets)]] * n_couriers

    def random_case(i):
        placed: list = []
        for _ in range(n_couriers):
            placed.append(_free_point(rng, physics, placed))
        yaws = [float(rng.uniform(-math.pi, math.pi)) for _ in placed]
        goals = [targets[j] for j in rng.choice(len(targets), n_couriers)]
        return placed, yaws, goals

    builders = {"head_on": head_on, "swap": swap, "crossing": crossing,
                "following": following, "same_target": same_target, "random": random_case}
    counters = dict.fromkeys(FAMILIES, 0)
    cases = []
    for index in range(n_cases):
        family = FAMILIES[index % len(FAMILIES)]
        starts, yaws, goals = builders[family](counters[family])
        counters[family] += 1
        cases.append(Case(index, family, tuple(tuple(float(v) for v in p) for p in starts),
                          tuple(float(y) for y in yaws),
                          tuple(g if isinstance(g, str) else tuple(float(v) for v in g)
                                for g in goals)))
    return cases


class Errand:
    """One courier's errand of a case: to a point, or to a target (served there) and back
    to its start, under the traffic rules when other couriers share the world."""

    def __init__(self, domain: Domain, world_map: Mapping, k: int, start, goal):
        self.navigator = make_navigator(domain, world_map)
        self.k = k
        self.rules = rules.make(domain, k, float(world_map["footprint_radius"]),
                                self.navigator.heading.robot_radius,
                                float(world_map["hallway_width"]))
        self._radius = domain.param("navigation", "waypoint_radius")
        self._request = domain.param("navigation", "service_request_radius")
        # back to where it started, or, near a wall, where it parks (`[traffic]
        # park_clearance`: the start moved toward its hallway's centre line)
        self._start = np.array(self.rules.park_point(self.navigator.graph, start,
                                                     float(world_map["hallway_width"])))
        self.target = goal if isinstance(goal, str) else None
        if self.target is not None:
            spec = world_map["targets"][goal]
            self._row = list(world_map["targets"]).index(goal)
            self._site = np.array(spec["site"], dtype=float)
            self._goal = np.array(spec["approach"], dtype=float)
        else:
            self._row, self._goal = None, np.array(goal, dtype=float)
        self.served = False
        self.finished = False
        self.finish_time: float | None = None
        self.time = 0.0

    def step(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        k = self.k
        self.time = float(observation["time"][0])
        pose = observation["pose"][k]
        if self.finished:
            return np.zeros(3)
        if self.target is not None and not self.served and observation["serviced"][k][self._row]:
            self.served = True
            self.navigator.forget_route()
        goal = self._start if self.served else self._goal
        if math.dist(pose[:2].tolist(), goal.tolist()) < self._radius and (
                self.target is None or self.served):
            self.finished, self.finish_time = True, self.time
            return np.zeros(3)
        service = (self.target is not None and not self.served
                   and math.dist(pose[:2].tolist(), self._site.tolist()) < self._request)
        if "courier_seen" in observation:
            left, right = self.rules.drive(self.navigator, observation, goal, self.time,
                                           None if self.served else self._row)
        else:
            left, right = self.navigator.wheels(pose, observation["obstacle_offset"][k],
                                                observation["free_distance"][k], goal)
        return np.array([left, right, 1.0 if service else 0.0])


def _route_time(domain, world_map, case: Case, k: int) -> float:
    nav = make_navigator(domain, world_map)
    goal = case.goals[k]
    start = np.array(case.starts[k])
    if isinstance(goal, str):
        a = np.array(world_map["targets"][goal]["approach"])
        length = nav.graph.route(start, a)[0] + nav.graph.route(a, start)[0]
    else:
        length = nav.graph.route(start, np.array(goal))[0]
    return length / domain.param("navigation", "speed")


def _drive(domain: Domain, case: Case, couriers: list[int], world, time_limit: float):
    dt = domain.param("cognition", "dt")
    starts = [case.starts[k] for k in couriers]
    yaws = [case.yaws[k] for k in couriers]
    env = rollout.make_env(starts if len(starts) > 1 else starts[0], len(starts), time_limit,
                           start_yaw=yaws if len(yaws) > 1 else yaws[0],
                           control_timestep=dt, world=world)
    wm = env.physics.world_map()
    drivers = [Errand(domain, wm, j, case.starts[k], case.goals[k])
               for j, k in enumerate(couriers)]
    return rollout.rollout(env, drivers), drivers


def run_case(domain: Domain, case: Case, world: Any = None) -> dict:
    """One case's record: status, contacts (courier-courier and wall), the least gap between
    couriers, waits, yields, detours, and each courier's time against a lone courier's."""
    physics_map = _world(domain, world).world_map()
    n = len(case.starts)
    limit = 2.0 * max(_route_time(domain, physics_map, case, k) for k in range(n)) + SLACK_S
    outcome, drivers = _drive(domain, case, list(range(n)), world, limit)
    between = int(np.sum(outcome["courier_contacts"]))
    walls = int(np.sum(outcome["wall_contacts"]))
    pinned = bool(np.any(outcome["pinned"]))
    arrived = all(d.finished for d in drivers)
    status = ("contact" if between or walls else "pinned" if pinned
              else "arrived" if arrived else "timeout")
    alone = []
    for k in range(n):
        _, (lone,) = _drive(domain, case, [k], world, limit)
        alone.append(lone.finish_time)
    times = [d.finish_time for d in drivers]
    slowdown = [None if t is None or a is None or a <= 0 else round(t / a, 4)
                for t, a in zip(times, alone)]
    gap = float(np.min(outcome["min_courier_gap_m"]))
    return {"case": case.to_dict(), "status": status,
            "returns_to": [[round(float(v), 4) for v in d._start] for d in drivers
                           if d.target is not None],
            "courier_contact_steps": between, "wall_contact_steps": walls,
            "min_courier_gap_m": round(gap, 4),
            "min_clearance_m": round(float(np.min(outcome["min_clearance_m"])), 4),
            "times_s": times, "alone_s": alone, "slowdown": slowdown,
            "waited_s": [round(d.rules.waited_ticks * 0.1, 3) for d in drivers],
            "yielded_s": [round(d.rules.yield_ticks * 0.1, 3) for d in drivers],
            "detours": [d.rules.detours for d in drivers]}


@functools.lru_cache(maxsize=4)
def _domain(path: str | None) -> Domain:
    return load_domain(path)


def _case_job(args: tuple) -> dict:
    path, case, world = args
    return run_case(_domain(path), case, world)


def run_stress(cases: list[Case], domain_path: str | None = None, workers: int = 1,
               progress: Callable[[int, int], None] = lambda done, total: None,
               world: Any = None) -> list[dict]:
    """Runs every case (`hdca_mj.studies.stress.run_stress`'s pool); results in case
    order."""
    from hdca_mj.studies import stress
    return stress.run_stress(cases, domain_path, workers, progress, world, job=_case_job)


def summarise(results: list[dict]) -> dict:
    """Per family and over all: cases, statuses, contacts, timeouts, the least gap, waits and
    the slow-down against lone couriers (mean and worst)."""
    out: dict[str, Any] = {}
    for family in (*FAMILIES, "all"):
        rs = [r for r in results if family == "all" or r["case"]["family"] == family]
        if not rs:
            continue
        statuses: dict[str, int] = {}
        for r in rs:
            statuses[r["status"]] = statuses.get(r["status"], 0) + 1
        ratios = [s for r in rs for s in r["slowdown"] if s is not None]
        out[family] = {
            "cases": len(rs), "statuses": statuses,
            "cases_with_courier_contact": sum(1 for r in rs if r["courier_contact_steps"]),
            "cases_with_wall_contact": sum(1 for r in rs if r["wall_contact_steps"]),
            "pinned": statuses.get("pinned", 0), "timeouts": statuses.get("timeout", 0),
            "min_courier_gap_m": min(r["min_courier_gap_m"] for r in rs),
            "mean_slowdown": round(float(np.mean(ratios)), 4) if ratios else None,
            "worst_slowdown": round(float(np.max(ratios)), 4) if ratios else None,
            "cases_waiting": sum(1 for r in rs if any(r["waited_s"])),
            "cases_with_detour": sum(1 for r in rs if any(r["detours"]))}
    return out


def markdown(summary: Mapping, seed: int, n_couriers: int) -> str:
    lines = [f"# Multi-courier stress: {n_couriers} couriers (seed {seed})", "",
             "| family | cases | statuses | courier contact | wall contact | pinned | timeouts "
             "| least gap (m) | slow-down mean / worst | cases waiting | cases with detour |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for family, s in summary.items():
        statuses = ", ".join(f"{k} {v}" for k, v in sorted(s["statuses"].items()))
        slow = ("-" if s["mean_slowdown"] is None
                else f"{s['mean_slowdown']:.3f} / {s['worst_slowdown']:.3f}")
        lines.append(f"| {family} | {s['cases']} | {statuses} "
                     f"| {s['cases_with_courier_contact']} | {s['cases_with_wall_contact']} "
                     f"| {s['pinned']} | {s['timeouts']} | {s['min_courier_gap_m']:.3f} "
                     f"| {slow} | {s['cases_waiting']} | {s['cases_with_detour']} |")
    return "\n".join(lines) + "\n"
