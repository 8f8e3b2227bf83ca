"""Team runs: several couriers share one errand list (docs/guide/team.md).

`run_team` runs one scene of several couriers whose errands are the team's (the suite's
`team_errands`: each errand served once, by whichever courier serves it): HDCA couriers with
team beliefs (`hdca_mj.agent.team`), communicating or not, or the centralised greedy
baseline (`hdca_mj.agent.dispatch`). It returns the team's record (makespan, total distance,
tasks done twice, idle time per courier, who served each errand) and each courier's run
record. `random_starts` draws a team's distinct starts from a world's intersections and
hallway midpoints, seeded.
"""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from hdca_mj import rollout
from hdca_mj.agent import dispatch, team
from hdca_mj.agent.domain import Domain

GREEDY = dispatch.KIND.name          # the baseline's name among agent kinds


def start_points(world: Any = None) -> list[tuple[float, float]]:
    """Every intersection and every hallway midpoint of `world` (m), in a fixed order."""
    from hdca_mj.suite.world import load_world
    w = load_world(world)
    points = [tuple(map(float, xy)) for xy in w.intersections.values()]
    return points + [tuple(map(float, xy)) for xy in w.midpoints()]


def random_starts(n: int, seed: int, world: Any = None) -> list[str]:
    """n distinct starts ("x,y") drawn without replacement from `start_points(world)` by
    `seed` (a team of fewer couriers takes the first of the same draw)."""
    points = start_points(world)
    order = np.random.default_rng(seed).permutation(len(points))[:n]
    return [f"{points[i][0]:g},{points[i][1]:g}" for i in order.tolist()]


def run_team(domain: Domain, kind: str, starts: Sequence[Any], *, world: Any = None,
             communication: bool | None = None, time_limit: float = 600.0,
             start_yaw: Any = 0.0, coefficients=None, hebbian_c1: float | None = None,
             agents_out: list | None = None, done_errand: bool = False,
             events=None) -> tuple[dict, list[rollout.RunResult]]:
    """One team run: len(starts) couriers of `kind` (an agent kind of the domain, or
    "greedy": the centralised baseline) sharing the domain's errands in `world`.

    `communication`: the team beliefs' messages on or off (None: the domain's
    `team.communication`; the baseline has none). One courier runs alone (its record is
    the lone courier's). Returns (the team record, each courier's RunResult).

    `coefficients` (every HDCA courier's, copied; None: its kind's) and `hebbian_c1`
    (Hebbian learning at every tick, as in HBI training) are for team training;
    `agents_out`, a list, receives the agents (their learned coefficients).
    `done_errand`: a teammate's done report covers its task's errand (every task of the
    redundancy set; `hdca_mj.agent.team`). `events`: world events (`hdca_mj.suite.events`;
    requests over time among them: the team's, `request_summary`)."""
    n = len(starts)
    if communication is None:
        communication = bool(domain.param("team", "communication"))
    env = (rollout.make_env(starts[0], 1, time_limit, start_yaw=start_yaw,
                            domain=domain, world=world, events=events) if n == 1 else
           rollout.make_env(list(starts), n, time_limit, start_yaw=start_yaw, domain=domain,
                            world=world, team_errands=True, events=events))
    world_map = env.physics.world_map()
    if kind == GREEDY:
        dispatcher = dispatch.Dispatcher(domain)
        agents = [dispatch.DispatchedCourier(domain, world_map, dispatcher, courier=k)
                  for k in range(n)]
        on_step = None
    else:
        agents = [rollout.make_agent(domain, kind, world_map, courier=k,
                                     hebbian_c1=hebbian_c1,
                                     coefficients=(None if coefficients is None
                                                   else coefficients.copy()))
                  for k in range(n)]
        if n > 1:
            for a in agents:
                a.join_team(done_errand)
        on_step = (team.Channel(agents, domain.param("team", "communication_range"))
                   if n > 1 and communication else None)
    outcome = rollout.rollout(env, agents, on_step)
    if agents_out is not None:
        agents_out.extend(agents)
    results = []
    for k, a in enumerate(agents):
        record = rollout.run_record(a, starts[k], outcome, k)
        if n > 1:
            record["placed_at"] = [round(float(v), 6) for v in env.task.start_points[k]]
        if getattr(a, "team", None) is not None:
            record["team"] = a.team.record()
        results.append(rollout.RunResult(record, a.trace()))
    return team_record(domain, kind, starts, env, agents, results, communication), results


def _distance(trace: dict, until: float | None) -> float:
    """Path length (m) of a courier's trace up to `until` (s; None: the whole run)."""
    pos, t = trace["position"], trace["time"]
    if until is not None:
        pos = pos[t <= until + 1e-9]
    if len(pos) < 2:
        return 0.0
    return float(np.sum(np.hypot(*np.diff(pos, axis=0).T)))


def team_record(domain: Domain, kind: str, starts, env, agents, results, communication
                ) -> dict:
    """The team's figures of one run (see `run_team`)."""
    n = len(agents)
    task = env.task
    if n > 1:
        served, duplicates = list(task.served), list(task.duplicates)
    else:   # one courier: its own services (each task's first)
        served = [{"errand": None, "target": domain.targets[domain.tasks.index(t["name"])],
                   "courier": 0, "time": t["time"]} for t in results[0].record["tasks"]]
        duplicates = []
    layout = env.physics.world
    errand_of = dict(zip(layout.targets, (layout.errands[e] for e in layout.target_errand)))
    first: dict[str, dict] = {}
    for s in served:
        e = s["errand"] or errand_of[s["target"]]
        first.setdefault(e, {**s, "errand": e})
    all_served = len(first) == len(layout.errands)
    makespan = max(s["time"] for s in first.values()) if all_served else None
    statuses = [r.record["status"] for r in results]
    finish = [a.finish_time for a in agents]
    end = makespan
    distances = [_distance(r.trace, a.finish_time) for r, a in zip(results, agents)]
    idle = []
    for a, f in zip(agents, finish):
        standing = a.team.standing_ticks * a.dt if getattr(a, "team", None) else 0.0
        after = max(0.0, end - f) if (end is not None and f is not None) else 0.0
        idle.append(round(standing + after, 6))
    twice = sorted({d["errand"] for d in duplicates})
    return {
        "agent": kind, "couriers": n, "communication": bool(communication and n > 1
                                                             and kind != GREEDY),
        "starts": [rollout.start_label(rollout.start_value(s)) for s in starts],
        "status": ("completed" if all(s == "completed" for s in statuses) else "failed"
                   if "failed" in statuses else "timeout"),
        "statuses": statuses,
        "errands_served": len(first), "errands": len(layout.errands),
        "makespan_s": None if makespan is None else round(makespan, 6),
        "finished_s": (round(max(finish), 6) if all(f is not None for f in finish)
                       else None),
        "total_distance_m": round(sum(distances), 3),
        "distance_m": [round(d, 3) for d in distances],
        "tasks_done_twice": len(twice), "done_twice": twice,
        "duplicate_visits": duplicates,
        "redundant_count": sum(r.record["redundant_count"] for r in results),
        # A second task of one errand served by the courier that served the first (the
        # paper's redundant pen task; the suite serves a courier's own errand again).
        "served_twice_by_one": len(served) - len(first),
        "idle_s": idle,
        "served_by": {e: {"courier": s["courier"], "target": s["target"], "time": s["time"]}
                      for e, s in sorted(first.items())},
        "sequences": [r.record["sequence"] for r in results],
        "courier_contact_steps": sum(r.record.get("courier_contact_steps", 0)
                                     for r in results),
        **({} if "requests" not in results[0].record else
           request_summary(results[0].record["requests"], agents)),
    }


def _went_for(agent, target: str, t0: float, t1: float) -> float:
    """The time (s) `agent` was on a task of `target` in [t0, t1) and not standing while
    it yielded that task to a teammate's claim (`hdca_mj.agent.team`)."""
    from hdca_mj import request_records
    mine = {t for t, g in zip(agent.domain.tasks, agent.domain.targets) if g == target}
    on = request_records._intervals(agent, target, t1)
    stood = ([(a, b) for task, a, b in agent.team.yielded if agent.domain.tasks[task] in mine]
             if getattr(agent, "team", None) is not None else [])
    total = 0.0
    for a, b in on:
        a, b = max(a, t0), min(b, t1)
        if b <= a:
            continue
        total += (b - a) - sum(max(0.0, min(b, y) - max(a, x)) for x, y in stood)
    return max(0.0, total)


def request_summary(requests: Sequence[dict], agents) -> dict:
    """The team's requests of one run (`hdca_mj.request_records`): every request with
    `went_for` (the other couriers that were on its target's task between its arrival and
    its service, not standing while they yielded it: they drove for it, s each), and the
    run's count, served, mean and worst wait, and `contested` (requests another courier
    went for)."""
    from hdca_mj import request_records
    out = []
    for r in requests:
        end = r["service_s"] if r["service_s"] is not None else float(agents[0].time)
        went = {j: round(_went_for(agents[j], r["target"], r["arrival_s"], end), 6)
                for j in r["also_began"]}
        out.append({**r, "went_for": {str(j): s for j, s in went.items() if s > 0}})
    s = request_records.summary(requests)
    s["contested"] = sum(bool(r["went_for"]) for r in out)
    return {"requests": out, "request_summary": s}


def mean(values: Sequence[float | None]) -> float | None:
    """The mean of the values that are numbers (None if none is)."""
    xs = [float(v) for v in values if v is not None and math.isfinite(v)]
    return sum(xs) / len(xs) if xs else None
