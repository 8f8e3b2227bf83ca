"""The run record's requests (issue 26): the task's arrival and service times joined with the
agents' transitions, which give each request's start.

Per request, in arrival order:

  target      the target it arrived at
  arrival_s   when it arrived (s)
  start_s     when the courier that served it began it: its last transition into the
              target's task at or before the service (the tick its intention for the task
              won), or the arrival if that courier was already on that task then; for a
              request not served, the first such transition of any courier after the
              arrival (None: no courier began it)
  service_s   when it was served (s; None: not served)
  served_by   the index of the courier that served it (None)
  wait_s      service_s - arrival_s, the requester's wait (None: not served)
  also_began  the other couriers that were on the target's task between the arrival and
              the service (or the end of the run): a request two couriers went for

`summary` gives a run's served count and mean and worst wait.
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence


def _intervals(agent: Any, target: str, end: float) -> list[tuple[float, float]]:
    """The times [t0, t1) the agent was on a task of `target` (its transitions)."""
    domain = agent.domain
    mine = {t for t, g in zip(domain.tasks, domain.targets) if g == target}
    out, since = [], None
    for tr in agent.transitions:
        if since is not None and tr.target not in mine:
            out.append((since, tr.time))
            since = None
        elif since is None and tr.target in mine:
            since = tr.time
    if since is not None:
        out.append((since, end))
    return out


def table(book, agents: Sequence[Any], end: float) -> list[dict]:
    """Every request of the `book` (`hdca_mj.suite.requests.Book`) with its start, wait and
    the couriers that began it (`agents`: the HDCA agents in courier order; `end`: the
    run's last time, s)."""
    out = []
    cache: dict = {}

    def on(k: int, target: str):
        key = (k, target)
        if key not in cache:
            cache[key] = _intervals(agents[k], target, end)
        return cache[key]

    for r in book.records():
        arrival, service, k = r["arrival_s"], r["service_s"], r["served_by"]
        until = service if service is not None else end
        start = None
        if k is not None:
            began = [t0 for t0, _ in on(k, r["target"]) if t0 <= service + 1e-9]
            start = max(arrival, began[-1]) if began else arrival
        else:
            began = [max(t0, arrival) for j in range(len(agents))
                     for t0, t1 in on(j, r["target"]) if t1 > arrival and t0 <= until]
            start = min(began) if began else None
        also = [j for j in range(len(agents)) if j != k and any(
            t1 > arrival and t0 < until for t0, t1 in on(j, r["target"]))]
        out.append({**r, "start_s": None if start is None else round(start, 6),
                    "wait_s": None if service is None else round(service - arrival, 6),
                    "also_began": also})
    return out


def summary(requests: Sequence[Mapping]) -> dict:
    """A run's requests: how many, how many served, the mean and worst wait of the served
    (s; None when none was served), and how many two or more couriers went for."""
    waits = [r["wait_s"] for r in requests if r["wait_s"] is not None]
    return {"requests": len(requests), "served": len(waits),
            "mean_wait_s": round(sum(waits) / len(waits), 6) if waits else None,
            "worst_wait_s": round(max(waits), 6) if waits else None,
            "contested": sum(bool(r["also_began"]) for r in requests)}


def status(record: dict, requests: Sequence[Mapping]) -> None:
    """A run with requests completes only when every request was served: one left is a
    timeout (in place; a failed run stays failed)."""
    left = sum(r["service_s"] is None for r in requests)
    if left and record["status"] in ("completed", "timeout"):
        record["status"] = "timeout"
        record["reason"] = (f"not done at the time limit ({len(requests) - left} of "
                            f"{len(requests)} requests served)")
