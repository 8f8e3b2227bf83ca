"""Navigation stress: random free starts, random headings, goals switched mid-route.

A navigation case puts one courier anywhere its footprint fits in the world (uniformly over
the free floor, so right against a wall as often as on a hallway's centre line), facing a
random heading, and drives it with the domain's navigation alone (path planner, heading
dynamics, speed bound; no cognition) toward one target; at a random time before it could
arrive the goal switches to another target, as an overtaken or interrupted mode switches a
real agent's goal. The case ends when the courier is within the service request radius of the
second target (`arrived`), when it is pinned (in contact for `rollout.PINNED_CONTACT_TICKS`
ticks in a row), or at its time limit (`timeout`).

Errand cases run whole agents (the domain's agent kinds that need no learned coefficients)
from random free starts and headings.

Every case follows from (seed, index) alone, so a stress run is the same serial or parallel.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, Callable, Mapping

import numpy as np

from hdca_mj import rollout
from hdca_mj.agent.agent import make_navigator
from hdca_mj.agent.domain import Domain, load_domain

SLACK_S = 30.0   # a navigation case's time limit: route length / speed, twice, plus this


@dataclasses.dataclass(frozen=True)
class Case:
    index: int
    start: tuple[float, float]
    yaw: float
    first: str                # target of the first goal
    second: str               # target after the switch
    switch_time: float        # s
    agent: str | None = None  # an errand case: the agent kind (no goals)

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(self).items()}


def free_point(rng: np.random.Generator, physics) -> tuple[float, float]:
    """A uniformly random point of the free floor where the courier's footprint fits."""
    lo, hi = physics.world_map()["interior"]
    while True:
        p = rng.uniform(lo, hi, size=2)
        if physics.clearance_at([p])[0] >= 0.0:
            return float(p[0]), float(p[1])


def make_cases(n_navigation: int, n_errands: int, seed: int, domain: Domain,
               agents: tuple[str, ...] = (), world: str | None = None) -> list[Case]:
    """The cases of a stress run in `world` (default: the office): `n_navigation`
    goal-switch cases, then `n_errands` errand cases for each agent kind in `agents`, all
    drawn from `seed`."""
    env = rollout.make_env(None, 1, 10.0, control_timestep=domain.param("cognition", "dt"),
                           world=world)
    physics = env.physics
    targets = list(physics.world_map()["targets"])
    speed = domain.param("navigation", "speed")
    rng = np.random.default_rng(seed)
    navigator = make_navigator(domain, physics.world_map())
    cases = []
    for i in range(n_navigation):
        start = free_point(rng, physics)
        yaw = float(rng.uniform(-math.pi, math.pi))
        first, second = (targets[j] for j in rng.choice(len(targets), 2, replace=False))
        approach = physics.world_map()["targets"][first]["approach"]
        eta = navigator.graph.route(np.array(start), np.array(approach))[0] / speed
        cases.append(Case(i, start, yaw, first, second, round(float(rng.uniform(0, eta)), 1)))
    for kind in agents:
        for _ in range(n_errands):
            start = free_point(rng, physics)
            yaw = float(rng.uniform(-math.pi, math.pi))
            cases.append(Case(len(cases), start, yaw, "", "", 0.0, kind))
    return cases


class GoalSwitcher:
    """Drives one courier to `first`'s approach point, from `switch_time` on to `second`'s;
    finished within the service request radius of `second`'s site."""

    def __init__(self, domain: Domain, world_map: Mapping, case: Case):
        self.navigator = make_navigator(domain, world_map)
        targets = world_map["targets"]
        self._goals = [np.array(targets[t]["approach"], dtype=float)
                       for t in (case.first, case.second)]
        self._site = np.array(targets[case.second]["site"], dtype=float)
        self._radius = domain.param("navigation", "service_request_radius")
        self._switch = case.switch_time
        self.finished = False
        self.time = 0.0
        self.path_length = 0.0
        self._last = None

    def step(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        pose = observation["pose"][0]
        self.time = float(observation["time"][0])
        if self._last is not None:
            self.path_length += float(np.hypot(*(pose[:2] - self._last)))
        self._last = pose[:2].copy()
        if self.time >= self._switch and np.hypot(*(pose[:2] - self._site)) < self._radius:
            self.finished = True
            return np.zeros(3)
        goal = self._goals[1] if self.time >= self._switch else self._goals[0]
        left, right = self.navigator.wheels(pose, observation["obstacle_offset"][0],
                                            observation["free_distance"][0], goal)
        return np.array([left, right, 0.0])


def run_case(domain: Domain, case: Case, world: str | None = None) -> dict:
    """One case's record: the case, its outcome, clearance and contacts."""
    dt = domain.param("cognition", "dt")
    if case.agent is not None:
        env = rollout.make_env(case.start, 1, rollout.DEFAULT_TIME_LIMIT, case.yaw, dt,
                               world=world)
        result, _ = rollout.run_errands(domain, case.agent, case.start, env=env)
        r = result.record
        return {"case": case.to_dict(), "status": r["status"], "reason": r["reason"],
                "time_s": r["completion_time_s"], "min_clearance_m": r["min_clearance_m"],
                "contact_steps": r["wall_contact_steps"], "braking_ticks": r["braking_ticks"],
                "contact_intervals_s": r["contact_intervals_s"]}
    world_map = rollout.make_env(None, 1, 10.0, 0.0, dt, world=world).physics.world_map()
    navigator = make_navigator(domain, world_map)
    targets = world_map["targets"]
    speed = domain.param("navigation", "speed")
    length = (navigator.graph.route(np.array(case.start),
                                    np.array(targets[case.first]["approach"]))[0]
              + navigator.graph.route(np.array(targets[case.first]["approach"]),
                                      np.array(targets[case.second]["approach"]))[0])
    time_limit = case.switch_time + 2.0 * length / speed + SLACK_S
    env = rollout.make_env(case.start, 1, time_limit, case.yaw, dt, world=world)
    driver = GoalSwitcher(domain, env.physics.world_map(), case)
    outcome = rollout.rollout(env, [driver])
    pinned = bool(outcome["pinned"][0])
    contacts = int(outcome["wall_contacts"][0])
    status = "pinned" if pinned else "arrived" if driver.finished else "timeout"
    return {"case": case.to_dict(), "status": status,
            "reason": None if status == "arrived" else status,
            "time_s": round(driver.time, 6),
            "path_m": round(driver.path_length, 4),
            "min_clearance_m": round(float(outcome["min_clearance_m"][0]), 4),
            "contact_steps": contacts, "braking_ticks": driver.navigator.braking_ticks,
            "contact_intervals_s": [[round(a, 6), round(b, 6)]
                                    for a, b in outcome["contact_intervals"][0]]}


@functools.lru_cache(maxsize=4)
def _domain(path: str | None) -> Domain:
    return load_domain(path)


def _case_job(args: tuple) -> dict:
    path, case, world = args if len(args) == 3 else (*args, None)
    return run_case(_domain(path), case, world)


def run_stress(cases: list, domain_path: str | None = None, workers: int = 1,
               progress: Callable[[int, int], None] = lambda done, total: None,
               world: str | None = None, job: Callable = None) -> list[dict]:
    """Runs every case (on the experiments' worker pool when `workers` > 1: workers only
    compute, interrupts are the main process's); results in case order. Writes nothing.
    `job`: the case runner, a module-level function of (domain path, case, world) (default
    this module's; the multi-courier stress passes its own)."""
    job = job or _case_job
    from hdca_mj.harness import jobs
    results: list[Any] = [None] * len(cases)
    engine = jobs.local_engine(workers)
    runner = jobs.Dispatcher(engine)
    done = 0

    def store(result, i):
        nonlocal done
        results[i] = result
        done += 1
        progress(done, len(cases))
    with jobs.running(engine):
        for i, case in enumerate(cases):
            runner.submit(job, (domain_path, case, world), lambda r, i=i: store(r, i))
        runner.drain()
    return results


def summarise(results: list[dict]) -> dict:
    """Counts per kind of case and status, the least clearance and the contact ticks."""
    out: dict[str, Any] = {}
    for kind in sorted({r["case"]["agent"] or "navigation" for r in results}):
        rs = [r for r in results if (r["case"]["agent"] or "navigation") == kind]
        statuses: dict[str, int] = {}
        for r in rs:
            statuses[r["status"]] = statuses.get(r["status"], 0) + 1
        worst = min(rs, key=lambda r: r["min_clearance_m"])
        out[kind] = {"cases": len(rs), "statuses": statuses,
                     "pinned": sum(1 for r in rs if (r["reason"] or "").startswith("pinned")),
                     "timeouts": statuses.get("timeout", 0),
                     "min_clearance_m": worst["min_clearance_m"],
                     "min_clearance_case": worst["case"]["index"],
                     "contact_steps": sum(r["contact_steps"] for r in rs),
                     "cases_with_contact": sum(1 for r in rs if r["contact_steps"]),
                     "cases_braking": sum(1 for r in rs if r["braking_ticks"])}
    return out


def markdown(summary: Mapping, seed: int) -> str:
    lines = [f"# Navigation stress (seed {seed})", "",
             "| cases | kind | statuses | pinned | timeouts | cases with contact | contact ticks "
             "| min clearance (m) | cases where the speed bound acted |",
             "|---|---|---|---|---|---|---|---|---|"]
    for kind, s in summary.items():
        statuses = ", ".join(f"{k} {v}" for k, v in sorted(s["statuses"].items()))
        lines.append(f"| {s['cases']} | {kind} | {statuses} | {s['pinned']} | {s['timeouts']} "
                     f"| {s['cases_with_contact']} | {s['contact_steps']} "
                     f"| {s['min_clearance_m']:.3f} (case {s['min_clearance_case']}) "
                     f"| {s['cases_braking']} |")
    return "\n".join(lines) + "\n"
