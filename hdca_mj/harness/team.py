"""Team experiments (`experiments/team_*.toml`, run by `hdca experiment`): several couriers
share one errand list (docs/guide/team.md).

An experiment file with a `[team]` table names the HDCA agent kinds, the team sizes, the
communication settings (on, off: the ablation), the baseline (`greedy`: the centralised
greedy nearest-errand assignment of `hdca_mj.agent.dispatch`), the number of seeded random
start sets and the time limit; its `[[claims]]` use the team predicates below. A job is one
team run (`hdca_mj.teams.run_team`: one scene, several couriers; deterministic, the same on
every engine). Start set s is `teams.random_starts(3, seed + s)`; a team of n couriers takes
its first n starts, so every size and every kind runs from the same places.

Claim predicates (of the runs of one agent, size and communication):
  makespan_ratio   mean makespan over the mean makespan of one courier of the same kind
  baseline_ratio   mean makespan over the baseline's mean makespan at the same size
  comm_off_ratio   mean makespan with communication off over with it on (same kind, size)
  no_task_twice    the share of runs in which no errand was gone for twice
  completed        the share of runs in which every courier completed
  done_twice_mean  the mean number of errands gone for twice
With requests over time (the file's `[[events]]` of type `requests`; the team's, served once
by whoever serves first), of the requests of those runs pooled:
  requests_served  the share of runs in which every request was served
  mean_wait        the mean wait (s, arrival to service) of the served requests
  worst_wait       the worst wait (s)
  wait_ratio       mean_wait over one courier's of the same kind
  baseline_wait_ratio  mean_wait over the baseline's at the same size
  contested_share  the share of requests another courier went for (`teams.request_summary`)
Each claim bounds its figure by `at_most` and/or `at_least`.
"""
from __future__ import annotations

import dataclasses
import math
import statistics
import time
import tomllib
from pathlib import Path
from typing import Any, Callable, Literal

from pydantic import Field

from hdca_mj.agent.domain import Domain, DomainError, load_domain
from hdca_mj.harness import jobs, provenance
from hdca_mj.harness.spec import domain_file, experiment_path
from hdca_mj.util.atomic import write_json_atomic, write_text_atomic
from hdca_mj.util.schema import FiniteFloat, Strict, parse

PREDICATES = ("makespan_ratio", "baseline_ratio", "comm_off_ratio", "no_task_twice",
              "completed", "done_twice_mean", "requests_served", "mean_wait",
              "worst_wait", "wait_ratio", "baseline_wait_ratio", "contested_share")
_WAITS = ("requests_served", "mean_wait", "worst_wait", "wait_ratio", "baseline_wait_ratio",
          "contested_share")


class _Meta(Strict):
    name: str | None = None
    description: str = ""


class _Team(Strict):
    agents: list[str] = Field(min_length=1)
    baseline: Literal["greedy"] | None = "greedy"
    sizes: list[Literal[1, 2, 3]] = Field(min_length=1)
    communication: list[bool] = Field([True, False], min_length=1)
    start_sets: int = Field(ge=1, le=100)
    seed: int = Field(0, ge=0)
    time_limit: FiniteFloat = Field(600.0, gt=0)
    world: str | None = None
    domain: str | None = None
    done_errand: bool = False


class _Claim(Strict):
    id: str
    claim: str
    predicate: Literal[PREDICATES]  # type: ignore[valid-type]
    agent: str
    size: Literal[1, 2, 3]
    communication: bool = True
    at_most: FiniteFloat | None = None
    at_least: FiniteFloat | None = None


class _TeamFile(Strict):
    experiment: _Meta = _Meta()
    team: _Team
    claims: list[_Claim] = []
    events: list[dict[str, Any]] = []      # world events: requests over time among them


@dataclasses.dataclass
class TeamExperiment:
    name: str
    path: Path
    description: str
    spec: _Team
    claims: list[_Claim]
    domain: Domain
    events: list[dict] = dataclasses.field(default_factory=list)   # their tables


def load(name_or_path: str | Path) -> TeamExperiment:
    """A team experiment file, validated (a DomainError, one line naming the field)."""
    path = experiment_path(name_or_path)
    try:
        with open(path, "rb") as f:
            raw = tomllib.load(f)
    except FileNotFoundError:
        raise DomainError(f"{path}: no such experiment file") from None
    except tomllib.TOMLDecodeError as e:
        raise DomainError(f"{path}: not valid TOML ({e})") from None
    m = parse(_TeamFile, raw, str(path), DomainError)
    t = m.team
    domain = load_domain(domain_file(t.domain))
    if "team" not in domain.parameters:
        raise DomainError(f"{path}: team.domain: {domain.path} has no [team] section "
                          "(team errands need its parameters)")
    kinds = list(domain.agents)
    for i, a in enumerate(t.agents):
        if a not in domain.agents:
            raise DomainError(f"{path}: team.agents[{i}]: {a!r}: valid choices are "
                              f"{', '.join(kinds)}")
    from hdca_mj.harness.spec import _events
    from hdca_mj.suite.requests import requests_of
    events = _events(m.events, "events", path, t.world)
    if requests_of(events) and "requests" not in domain.parameters:
        raise DomainError(f"{path}: events: requests (type requests) need the domain's "
                          f"[requests] section; {domain.path} has none")
    known = t.agents + ([t.baseline] if t.baseline else [])
    for i, c in enumerate(m.claims):
        if c.agent not in known:
            raise DomainError(f"{path}: claims[{i}].agent: {c.agent!r}: valid choices are "
                              f"{', '.join(known)}")
        if c.at_most is None and c.at_least is None:
            raise DomainError(f"{path}: claims[{i}]: needs at_most or at_least")
        if c.predicate in ("baseline_ratio", "baseline_wait_ratio") and not t.baseline:
            raise DomainError(f"{path}: claims[{i}].predicate: {c.predicate} needs "
                              "team.baseline")
        if c.predicate in _WAITS and not requests_of(events):
            raise DomainError(f"{path}: claims[{i}].predicate: {c.predicate} needs "
                              "requests (an [[events]] table of type requests)")
    return TeamExperiment(m.experiment.name or path.stem, path, m.experiment.description,
                          t, list(m.claims), domain, [e.to_dict() for e in events])


def plan(exp: TeamExperiment) -> list[dict]:
    """Every job of the experiment: one team run per (kind, size, communication, start
    set), in a fixed order (the baseline and teams of one have no communication)."""
    from hdca_mj import teams
    t = exp.spec
    out = []
    kinds = [(k, True) for k in t.agents] + ([(t.baseline, False)] if t.baseline else [])
    for s in range(t.start_sets):
        starts = teams.random_starts(max(t.sizes), t.seed + s, t.world)
        for kind, hdca in kinds:
            for n in t.sizes:
                comms = t.communication if (hdca and n > 1) else [True]
                for comm in comms:
                    out.append({"domain": str(exp.domain.path), "world": t.world,
                                "kind": kind, "starts": starts[:n],
                                "communication": bool(comm) if hdca and n > 1 else False,
                                "time_limit": float(t.time_limit), "start_set": s,
                                "done_errand": t.done_errand, "events": exp.events})
    return out


def run_job(job: dict) -> dict:
    """One team run (in a worker): its team record, with the job's start set."""
    from hdca_mj import teams
    domain = _domain(job["domain"])
    record, _ = teams.run_team(domain, job["kind"], job["starts"], world=job["world"],
                               communication=job["communication"],
                               time_limit=job["time_limit"],
                               done_errand=job.get("done_errand", False),
                               events=job.get("events") or None)
    record["start_set"] = job["start_set"]
    return record


_DOMAINS: dict[str, Domain] = {}


def _domain(path: str) -> Domain:
    if path not in _DOMAINS:
        _DOMAINS[path] = load_domain(path)
    return _DOMAINS[path]


# ----------------------------------------------------------------------------- figures
def _select(runs, agent, size, comm):
    return [r for r in runs if r["agent"] == agent and r["couriers"] == size
            and (r["communication"] == comm or size == 1 or r["communication"] is False
                 and agent == "greedy")]


def _mean(xs):
    xs = [x for x in xs if x is not None]
    return statistics.fmean(xs) if xs else None


def groups(runs: list[dict]) -> list[dict]:
    """One row per (agent, size, communication): the means over its runs."""
    keys = sorted({(r["agent"], r["couriers"], r["communication"]) for r in runs},
                  key=lambda k: (k[0] == "greedy", k[0], k[1], not k[2]))
    out = []
    for agent, n, comm in keys:
        rs = [r for r in runs if (r["agent"], r["couriers"], r["communication"])
              == (agent, n, comm)]
        spans = [r["makespan_s"] for r in rs]
        done = [s for s in spans if s is not None]
        out.append({
            "agent": agent, "couriers": n, "communication": comm, "runs": len(rs),
            "completed": sum(r["status"] == "completed" for r in rs),
            "makespan_mean_s": _round(_mean(spans)),
            "makespan_sd_s": _round(statistics.stdev(done) if len(done) > 1 else None),
            "total_distance_mean_m": _round(_mean([r["total_distance_m"] for r in rs])),
            "tasks_done_twice_mean": _round(_mean([r["tasks_done_twice"] for r in rs])),
            "runs_without_twice": sum(r["tasks_done_twice"] == 0 for r in rs),
            "idle_mean_s": _round(_mean([_mean(r["idle_s"]) for r in rs])),
            "served_twice_by_one_mean": _round(_mean([r["served_twice_by_one"]
                                                      for r in rs])),
            **({} if "request_summary" not in rs[0] else _request_figures(rs))})
    return out


def _request_figures(rs: list[dict]) -> dict:
    """The requests of runs `rs` pooled: runs with all served, count, served, mean and
    worst wait (s), contested count and share."""
    qs = [q for r in rs for q in r["requests"]]
    waits = [q["wait_s"] for q in qs if q["wait_s"] is not None]
    contested = sum(r["request_summary"]["contested"] for r in rs)
    return {"runs_all_served": sum(r["request_summary"]["served"]
                                   == r["request_summary"]["requests"] for r in rs),
            "requests": len(qs), "requests_served": len(waits),
            "mean_wait_s": _round(_mean(waits)),
            "worst_wait_s": _round(max(waits) if waits else None),
            "contested": contested,
            "contested_share": _round(contested / len(qs) if qs else None, 4)}


def _round(x, nd=3):
    return None if x is None else round(float(x), nd)


def evaluate(c: _Claim, runs: list[dict], baseline: str | None) -> dict:
    rs = _select(runs, c.agent, c.size, c.communication)

    def span(agent, size, comm=True):
        return _mean([r["makespan_s"] for r in _select(runs, agent, size, comm)])
    value = None
    if c.predicate == "makespan_ratio":
        a, b = span(c.agent, c.size, c.communication), span(c.agent, 1)
        value = None if a is None or not b else a / b
    elif c.predicate == "baseline_ratio":
        a, b = span(c.agent, c.size, c.communication), span(baseline, c.size)
        value = None if a is None or not b else a / b
    elif c.predicate == "comm_off_ratio":
        a, b = span(c.agent, c.size, False), span(c.agent, c.size, True)
        value = None if a is None or not b else a / b
    elif c.predicate == "no_task_twice" and rs:
        value = sum(r["tasks_done_twice"] == 0 for r in rs) / len(rs)
    elif c.predicate == "completed" and rs:
        value = sum(r["status"] == "completed" for r in rs) / len(rs)
    elif c.predicate == "done_twice_mean" and rs:
        value = statistics.fmean(r["tasks_done_twice"] for r in rs)
    elif c.predicate in _WAITS and rs:
        f = _request_figures(rs)
        if c.predicate == "requests_served":
            value = f["runs_all_served"] / len(rs)
        elif c.predicate in ("mean_wait", "worst_wait", "contested_share"):
            value = f[{"mean_wait": "mean_wait_s", "worst_wait": "worst_wait_s"}.get(
                c.predicate, c.predicate)]
        else:
            other = (_select(runs, c.agent, 1, True) if c.predicate == "wait_ratio"
                     else _select(runs, baseline, c.size, True))
            b = _request_figures(other)["mean_wait_s"] if other else None
            a = f["mean_wait_s"]
            value = None if a is None or not b else a / b
    holds = None if value is None else bool(
        (c.at_most is None or value <= c.at_most + 1e-12)
        and (c.at_least is None or value >= c.at_least - 1e-12))
    bound = " and ".join(s for s in (
        f">= {c.at_least:g}" if c.at_least is not None else "",
        f"<= {c.at_most:g}" if c.at_most is not None else "") if s)
    return {"id": c.id, "section": "team", "claim": c.claim, "predicate": c.predicate,
            "agent": c.agent, "couriers": c.size, "communication": c.communication,
            "ours": "-" if value is None else f"{value:.3f}", "value": _round(value, 4),
            "paper": f"expected {bound}", "bound": bound, "holds": holds}


# ------------------------------------------------------------------------------ running
def run(name_or_path: str | Path, out_dir: str | Path, workers: int = 1,
        progress: Callable[[str], None] = lambda s: None) -> dict:
    """Runs a team experiment; writes OUT/NAME.json (every team run, the groups' means,
    the claims) and OUT/NAME.md. Returns the result."""
    from hdca_mj.outputs import team_report
    exp = load(name_or_path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    todo = plan(exp)
    engine = jobs.local_engine(jobs.worker_count(workers, len(todo)))
    results: dict[int, dict] = {}
    t0 = time.perf_counter()
    runner = jobs.Dispatcher(engine)
    with jobs.running(engine, True):
        for i, job in enumerate(todo):
            def done(record, i=i):
                results[i] = record
                if len(results) % 10 == 0 or len(results) == len(todo):
                    progress(f"team runs: {len(results)}/{len(todo)}")
            runner.submit(run_job, job, done)
        runner.drain()
    wall = time.perf_counter() - t0
    runs = [results[i] for i in range(len(todo))]
    result = {
        "experiment": exp.name, "kind": "team", "description": exp.description,
        "domain": exp.domain.name, "world": exp.spec.world or "office",
        "settings": {"agents": exp.spec.agents, "baseline": exp.spec.baseline,
                     "sizes": exp.spec.sizes, "communication": exp.spec.communication,
                     "start_sets": exp.spec.start_sets, "seed": exp.spec.seed,
                     "time_limit_s": exp.spec.time_limit,
                     "done_errand": exp.spec.done_errand, "events": exp.events,
                     "communication_range_m": _range(exp.domain),
                     "claimed_intention_per_s": exp.domain.param("team",
                                                                 "claimed_intention")},
        "wall_s": round(wall, 1), "workers": jobs.worker_count(workers, len(todo)),
        "groups": groups(runs),
        "claims": [evaluate(c, runs, exp.spec.baseline) for c in exp.claims],
        "runs": runs,
        "provenance": provenance.record({"experiment": exp.path, "domain": exp.domain.path,
                                         "world": provenance.world_file(exp.spec.world)}),
    }
    from hdca_mj.outputs import schemas
    schemas.check("team", result, str(out / f"{exp.name}.json"))     # what is written
    write_json_atomic(out / f"{exp.name}.json", result)
    write_text_atomic(out / f"{exp.name}.md", team_report.markdown(result))
    return result


def _range(domain: Domain) -> Any:
    r = domain.param("team", "communication_range")
    return "always" if r == math.inf else r
