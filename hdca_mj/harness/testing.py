"""Test runs (paper, section 5): every agent of an experiment from every start and seed.

`run_jobs` lists an experiment's test runs as plain data (`RunJob`), `run_job` runs one
(in a worker process or inline) and gives its record and path; `run_hash` fingerprints what
determines a run's record. Also: a seed's start heading (`start_yaw`), the stored path of a
run (`path_summary`) and the start whose activation traces the report shows (`trace_start`).
"""
from __future__ import annotations

from typing import Any, Mapping, NamedTuple

import numpy as np

from hdca_mj import rollout
from hdca_mj.rollout import start_yaw  # noqa: F401  (a run's heading from its seed; public here)
from hdca_mj.agent.domain import load_domain
from hdca_mj.harness.fingerprint import code_version, digest, world_version
from hdca_mj.harness.spec import Experiment, jsonable, run_key
from hdca_mj.harness.training import learned_hash

STATUSES = ("completed", "timeout", "failed")


def run_hash(exp: Experiment, agent: str, start: Any, seed: int, learned: Mapping,
             noise: Mapping | None = None) -> str:
    """The hash of everything that determines one test run's record (`noise`: a
    realization's `Noise.to_dict()`; None, the deterministic run, hashes as before)."""
    uses = exp.domain.agent(agent).learning
    # World events: the declared ones and the world side's values (assets/events.toml).
    from hdca_mj.suite import events as world_events
    events = ([[e.to_dict() for e in exp.events], world_events.parameters()]
              if exp.events else [])
    from hdca_mj.suite import requests as world_requests
    if world_requests.requests_of(exp.events):     # requests: their values too
        events.append(world_requests.parameters())
    return digest("run", exp.domain.fingerprint, world_version(exp.world), code_version(), agent,
                  jsonable(start), seed, exp.time_limit, learned_hash(learned) if uses else None,
                  *events, *([dict(noise), _noise_fingerprint(noise)] if noise is not None
                             else []))


def _noise_fingerprint(noise: Mapping) -> str:
    from hdca_mj.noise import Noise
    return Noise.from_dict(noise).fingerprint()




class RunJob(NamedTuple):
    """One test run as plain data (what crosses to a worker process): `run_job`'s input."""

    domain_overrides: dict
    agent: str
    start: Any
    seed: int
    learned: Mapping
    time_limit: float
    events: list
    with_trace: bool         # the path holds the whole activation trace (the report's plots)
    key: str                 # `run_key`: the run's file name
    config_hash: str         # `run_hash`
    domain_path: str | None
    world: str | None
    noise: dict | None = None    # a realization's `Noise.to_dict()`; None: no noise


def run_job(job: RunJob) -> tuple[str, dict, dict]:
    """One test run (in a worker process or inline): (key, run record, path). Never writes.

    The path (for the trajectory maps, `path_summary`) holds the whole activation trace
    too when `with_trace`."""
    (domain_overrides, agent, start, seed, learned, time_limit, events, with_trace, key,
     config_hash, domain_path, world, noise) = job
    domain = load_domain(domain_path, overrides=domain_overrides)
    if noise is None:
        env = rollout.make_env(start, 1, time_limit, start_yaw(seed),
                               domain.param("cognition", "dt"), world=world, events=events)
        result, _ = rollout.run_errands(domain, agent, start, learned=learned,
                                        time_limit=time_limit, env=env)
    else:
        from hdca_mj.noise import Noise
        result, _ = rollout.run_errands(domain, agent, start, learned=learned,
                                        time_limit=time_limit, world=world, events=events,
                                        noise=Noise.from_dict(noise),
                                        start_yaw=start_yaw(seed), seed=seed)
        result.record["noise"] = {"level": noise["level"], "realization": noise["realization"]}
    result.record["seed"] = seed
    result.record["config_hash"] = config_hash
    from hdca_mj.outputs.schemas import check_record
    check_record(result.record, f"run record {key}")    # what is written is the schema's
    path = path_summary(result.record, result.trace)
    if with_trace:
        path["trace"] = {k: np.asarray(v).tolist() for k, v in result.trace.items()}
    return key, result.record, path


PATH_EVERY = 2   # control steps between the points of a stored path (0.2 s, 0.2 m at 1 m/s)


def path_summary(record: Mapping, trace: Mapping) -> dict:
    """Where a run went: its positions every PATH_EVERY control steps (and the last one),
    where it was serviced (task, x, y at each completion) and where it deliberated (x, y)."""
    t = np.asarray(trace["time"], dtype=float)
    xy = np.asarray(trace["position"], dtype=float).reshape(len(t), 2)

    def at(time):
        i = int(np.clip(np.searchsorted(t, time - 1e-9), 0, max(len(t) - 1, 0)))
        return [round(float(v), 3) for v in xy[i]] if len(t) else [None, None]

    keep = list(range(0, len(t), PATH_EVERY)) + ([len(t) - 1] if len(t) else [])
    return {"xy": np.round(xy[sorted(set(keep))], 3).tolist(),
            "served": [[task["name"], *at(task["time"])] for task in record["tasks"]],
            "deliberated": [at(tr["time"]) for tr in record["transitions"]
                            if tr.get("deliberated")]}


def trace_start(exp: Experiment):
    """The start whose activation traces the report shows: the world's showcase start (in
    the office the paper's section-1 example) where it is a test start, else the first."""
    from hdca_mj.suite.world import load_world
    showcase = load_world(exp.world).showcase_start
    return showcase if showcase in exp.test_starts else exp.test_starts[0]


def run_jobs(exp: Experiment, learned: Mapping, noise: Mapping | None = None) -> list[RunJob]:
    """The test runs of an experiment with its learned coefficients: every agent from every
    (start, seed) pair, the test starts first, then the extra starts (`noise`: one
    realization's `Noise.to_dict()`, None: none)."""
    first_seed = exp.seeds[0]
    pairs = ([(s, seed) for s in exp.test_starts for seed in exp.seeds]
             + [(s, seed) for s in exp.extra_starts for seed in exp.extra_seeds])
    events = [e.to_dict() for e in exp.events]
    return [RunJob(exp.domain_overrides, agent, start, seed, learned, exp.time_limit, events,
                   start == trace_start(exp) and seed == first_seed, run_key(agent, start, seed),
                   run_hash(exp, agent, start, seed, learned, noise), exp.domain_path,
                   exp.world, noise)
            for agent in exp.agents for start, seed in pairs]
