"""Experiments (paper, section 5): train a learner, test the agents, summarise, check claims.

An experiment file (experiments/NAME.toml; its format is documented in experiments/README.md)
names the learning method (hebbian, bi or hbi), the agents compared, the training start and
route, the test starts, seeds, and the domain overrides (initial activations, learning
constants) of that experiment. `run_experiment` trains, then runs every (agent, start, seed)
test, in worker processes if asked, writing each run as it finishes so that an interrupted
experiment resumes where it stopped; the results are identical serial or parallel.
"""
from __future__ import annotations

import dataclasses
import json
import multiprocessing
import multiprocessing.queues
import os
import signal
import time
from pathlib import Path
from typing import Annotated, Any, Callable, Literal, Mapping

import numpy as np
from pydantic import Field

from hdca_mj import rollout
from hdca_mj.harness import provenance
from hdca_mj.agent.domain import Domain, DomainError, load_domain, read_toml
from hdca_mj.agent.hebbian_route import HebbianRouteTrainer
from hdca_mj.agent.learning import (bi_criterion_met, bi_update, hbi_criterion_met,
                                    learned_dict, load_learned)
from hdca_mj.util.atomic import OutputError, write_json_atomic, write_text_atomic
from hdca_mj.harness.claims import ClaimSpec
from hdca_mj.outputs.report import section_label
from hdca_mj.harness.fingerprint import code_version, digest, world_version
from hdca_mj.util.resources import data_dir
from hdca_mj.util.schema import Strict, parse

METHODS = ("hebbian", "bi", "hbi")


@dataclasses.dataclass
class Experiment:
    name: str
    path: Path
    section: str
    description: str
    variant: str
    method: str
    learner: str
    agents: tuple[str, ...]
    train_start: Any
    route: list | None
    max_training_runs: int
    test_starts: tuple
    extra_starts: tuple           # reported without a threshold (e.g. hallway midpoints)
    seeds: tuple[int, ...]
    extra_seeds: tuple[int, ...]
    time_limit: float
    domain_overrides: dict
    domain: Domain
    claims: tuple = ()            # ClaimSpec, in file order (hdca_mj.harness.claims)
    sources: tuple = ()           # the experiment file, then its bases (provenance)
    events: tuple = ()            # world events of every test run (hdca_mj.suite.events)
    cases: tuple = ()             # (name, description, events): one experiment each
    case: str = ""                # the case this experiment is (`with_cases`)
    world: str | None = None      # the world's manifest (None: the paper's office)
    domain_path: str | None = None  # the domain file (None: tasks/office_errands.toml)


def experiment_path(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return p
    return data_dir("experiments") / f"{name_or_path}.toml"


def available_experiments() -> list[str]:
    return sorted(p.stem for p in data_dir("experiments").glob("*.toml"))


class _ExperimentTable(Strict):
    section: str = ""
    variant: str = ""       # a short label (ablations: what is switched off)
    method: Literal["hebbian", "bi", "hbi"]
    description: str = ""
    learner: str
    agents: list[str] = Field(min_length=1)
    # The world (a shipped world's name or a manifest / MJCF path relative to this file) and
    # the domain file (a name in tasks/ or a path relative to this file); default: the office.
    world: str | None = None
    domain: str | None = None


class _TrainingTable(Strict):
    start: Any
    route: Any = None
    max_runs: int = Field(40, ge=1)


class _TestingTable(Strict):
    starts: Any = "intersections"
    extra_starts: Any = Field(default_factory=list)
    seeds: list[Annotated[int, Field(ge=0)]] = Field(default_factory=lambda: [0], min_length=1)
    # The seeds of the extra starts (default: `seeds`).
    extra_seeds: list[Annotated[int, Field(ge=0)]] | None = Field(None, min_length=1)
    time_limit: float = Field(rollout.DEFAULT_TIME_LIMIT, gt=0, allow_inf_nan=False)


class _CaseTable(Strict):
    description: str = ""
    events: list[dict[str, Any]] = Field(min_length=1)


class _ExperimentFile(Strict):
    base: str | None = None   # resolved before parsing (`_with_base`)
    experiment: _ExperimentTable
    training: _TrainingTable
    testing: _TestingTable = Field(default_factory=_TestingTable)
    domain: dict[str, Any] = Field(default_factory=dict)
    claims: list[ClaimSpec] = Field(default_factory=list)
    # World events of the test runs (training runs have none), and named cases, each
    # adding its own events: an experiment with cases runs once per case.
    events: list[dict[str, Any]] = Field(default_factory=list)
    cases: dict[str, _CaseTable] = Field(default_factory=dict)


def _events(raw: list, field: str, path: Path, world=None) -> tuple:
    from hdca_mj.suite import courier
    try:
        return courier.parse_events(raw, field, world)
    except ValueError as e:
        raise DomainError(f"{path}: {e}") from None


def with_cases(exp: "Experiment") -> list["Experiment"]:
    """An experiment with cases as one experiment per case (named NAME.CASE, its events
    after the file's); an experiment without cases as itself."""
    if not exp.cases:
        return [exp]
    return [dataclasses.replace(
        exp, name=f"{exp.name}.{name}", case=name, cases=(), events=exp.events + events,
        description=f"{exp.description} Case {name}: {description}".strip())
        for name, description, events in exp.cases]


def _start(s: Any, field: str, path: Path, world) -> Any:
    """One start or route point: an intersection name or an [x, y] point in a hallway."""
    names = world.start_names()
    if isinstance(s, str) and s in world.intersections:
        return s
    if (isinstance(s, list) and len(s) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in s)):
        point = (float(s[0]), float(s[1]))
        try:
            rollout.check_start(point, world.manifest)
        except ValueError:
            raise DomainError(f"{path}: {field}: {s!r}: not in a hallway (inside a block, "
                              f"a wall or outside the {world.name}); valid choices are {names} "
                              "or an [x, y] point in a hallway") from None
        return point
    raise DomainError(f"{path}: {field}: {s!r}: valid choices are {names} or [x, y]")


def _starts(value: Any, field: str, path: Path, world, allow_empty: bool = False) -> tuple:
    if value == "intersections":
        return tuple(world.intersections)
    if value == "midpoints":
        return world.midpoints()
    if not isinstance(value, list):
        raise DomainError(f"{path}: {field}: a list of starts, 'intersections' or 'midpoints'")
    if not value and not allow_empty:
        raise DomainError(f"{path}: {field}: []: at least one start is needed "
                          f"({world.start_names()}, [x, y], 'intersections' or 'midpoints')")
    return tuple(_start(s, f"{field}[{i}]", path, world) for i, s in enumerate(value))


def hallway_midpoints(world: Any = None) -> tuple:
    """The midpoint of every hallway segment of `world` (default: the office)."""
    from hdca_mj.suite.world import load_world
    return load_world(world).midpoints()


def _relative(value: str | None, path: Path, kind: str) -> str | None:
    """A world or domain named in an experiment file: a path relative to the file if one
    is there, else as given (a shipped name or a path)."""
    if value is None:
        return None
    candidate = path.parent / value
    return str(candidate.resolve()) if candidate.is_file() else value


def domain_file(value: str | None) -> Path | None:
    """A domain given by name (a file tasks/NAME.toml) or path; None: the default."""
    if value is None:
        return None
    p = Path(value)
    if p.suffix == ".toml" or p.exists():
        return p                       # load_domain names a missing or bad file
    p = data_dir("tasks") / f"{value}.toml"
    if not p.is_file():
        names = sorted(q.stem for q in data_dir("tasks").glob("*.toml"))
        raise DomainError(f"domain {value!r}: valid choices are {', '.join(names)} or a path "
                          "to a .toml file")
    return p


def load_experiment(name_or_path: str | Path, world: str | None = None,
                    domain_path: str | None = None) -> Experiment:
    """Loads and validates an experiment file in full (every key, every start against the
    world, the domain with its overrides); errors name the file and the field. `world` and
    `domain_path` (the command line's --world, --domain) replace the file's own."""
    path = experiment_path(name_or_path)
    if not path.is_file():
        raise DomainError(f"experiment {str(name_or_path)!r}: valid choices are "
                          f"{', '.join(available_experiments())} or a path to a .toml file")
    sources: list[Path] = []
    raw = _with_base(read_toml(path, "experiment file"), path, sources=sources)
    spec = parse(_ExperimentFile, raw, str(path), DomainError)
    exp, train, test = spec.experiment, spec.training, spec.testing
    from hdca_mj.suite.world import WorldError, load_world
    world = world if world is not None else _relative(exp.world, path, "world")
    domain_path = (domain_path if domain_path is not None
                   else _relative(exp.domain, path, "domain"))
    try:
        world_spec = load_world(world)
    except WorldError as e:
        raise DomainError(f"{path}: experiment.world: {e}") from None
    world = str(world_spec.manifest)
    dpath = domain_file(domain_path)
    domain_path = None if dpath is None else str(dpath)
    overrides = raw.get("domain", {})
    domain = load_domain(dpath, overrides=overrides, overrides_source=f"{path} [domain]")
    try:
        rollout.check_domain_world(domain, world=world)
    except DomainError as e:
        raise DomainError(f"{path}: {e}") from None
    agents = tuple(exp.agents)
    for a in agents + (exp.learner,):
        try:
            domain.agent(a)
        except DomainError as e:
            raise DomainError(f"{path}: experiment: {e}") from None
    if len(set(agents)) != len(agents):
        raise DomainError(f"{path}: experiment.agents: {list(agents)}: each agent once")
    method = exp.method
    learner = domain.agent(exp.learner)
    needs = {"hebbian": ("hebbian",), "bi": ("bi",), "hbi": ("hebbian", "bi")}[method]
    # hbi trains the rules its learner has: both (the paper's AL), or one of them (an
    # ablation: HBI training runs and criterion with BI only or Hebbian only).
    fits = (set(learner.learning) <= set(needs) and learner.learning if method == "hbi"
            else tuple(sorted(learner.learning)) == tuple(sorted(needs)))
    if not fits:
        raise DomainError(f"{path}: experiment.learner: {learner.name} learns "
                          f"{list(learner.learning)}, method {method} trains {list(needs)}"
                          + (" (or one of them)" if method == "hbi" else ""))
    route = train.route
    if method == "hebbian":
        if not isinstance(route, list) or not route:
            raise DomainError(f"{path}: training.route: the Hebbian route is a list of "
                              "intersection names or [x, y] points")
        route = list(_starts(route, "training.route", path, world_spec))
    elif route is not None:
        raise DomainError(f"{path}: training.route: only the hebbian method drives a route")
    if isinstance(train.start, list):
        train_start = _start(train.start, "training.start", path, world_spec)
    elif train.start in world_spec.intersections:
        train_start = train.start
    else:
        raise DomainError(f"{path}: training.start: {train.start!r}: "
                          f"{world_spec.start_names()} or [x, y]")
    test_starts = _starts(test.starts, "testing.starts", path, world_spec)
    extra_starts = _starts(test.extra_starts, "testing.extra_starts", path, world_spec,
                           allow_empty=True)
    seen: dict[str, str] = {}
    for field, starts in (("testing.starts", test_starts),
                          ("testing.extra_starts", extra_starts)):
        for s in starts:
            key = _run_key("", s, 0)
            if key in seen:
                raise DomainError(f"{path}: {field}: {_jsonable(s)!r} appears twice (also "
                                  f"in {seen[key]}): each start once")
            seen[key] = field
    if len(set(test.seeds)) != len(test.seeds):
        raise DomainError(f"{path}: testing.seeds: {list(test.seeds)}: each seed once")
    extra_seeds = tuple(test.extra_seeds) if test.extra_seeds is not None else tuple(test.seeds)
    if len(set(extra_seeds)) != len(extra_seeds):
        raise DomainError(f"{path}: testing.extra_seeds: {list(extra_seeds)}: each seed once")
    from hdca_mj.harness import claims as claims_module
    try:
        claims_module.validate(spec.claims, tuple(exp.agents), learner.name, domain.tasks,
                               bool(extra_starts), str(path))
    except ValueError as e:
        raise DomainError(str(e)) from None
    events = _events(spec.events, "events", path, world)
    cases = tuple((name, case.description, _events(case.events, f"cases.{name}.events", path,
                                                   world))
                  for name, case in spec.cases.items())
    return Experiment(
        events=events, cases=cases,
        name=path.stem, path=path, section=exp.section, description=exp.description,
        variant=exp.variant,
        method=method, learner=learner.name, agents=agents, train_start=train_start,
        route=route, max_training_runs=train.max_runs, test_starts=test_starts,
        extra_starts=extra_starts, seeds=tuple(test.seeds), extra_seeds=extra_seeds,
        time_limit=float(test.time_limit),
        domain_overrides=overrides, domain=domain,
        claims=tuple(claims_module.with_default(spec.claims, bool(extra_starts))),
        sources=tuple(sources), world=world, domain_path=domain_path)


def _deep_merge(base: Mapping, over: Mapping) -> dict:
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(base.get(key), Mapping):
            out[key] = _deep_merge(base[key], value)
        else:
            out[key] = value
    return out


def _with_base(raw: dict, path: Path, depth: int = 0, sources: list | None = None) -> dict:
    """An experiment file with `base = "NAME"` (an experiment name, or a path relative to the
    file) is that experiment's file with this file's tables merged over it (tables key by
    key, everything else replaced); the result has no `base`."""
    if sources is not None:
        sources.append(path)
    if "base" not in raw:
        return raw
    base = raw["base"]
    if not isinstance(base, str):
        raise DomainError(f"{path}: base: {base!r}: an experiment name "
                          f"({', '.join(available_experiments())}) or a path to a .toml file")
    if depth > 8:
        raise DomainError(f"{path}: base: {base!r}: more than 8 levels of base (a cycle?)")
    candidate = path.parent / base
    base_path = candidate if candidate.suffix == ".toml" and candidate.is_file() else \
        experiment_path(base)
    if not base_path.is_file():
        raise DomainError(f"{path}: base: {base!r}: valid choices are "
                          f"{', '.join(available_experiments())} or a path to a .toml file")
    base_raw = _with_base(read_toml(base_path, "experiment file"), base_path, depth + 1,
                          sources)
    return _deep_merge(base_raw, {k: v for k, v in raw.items() if k != "base"})


def training_hash(exp: Experiment) -> str:
    """The hash of everything that determines an experiment's learned coefficients."""
    return digest("training", exp.domain.fingerprint, world_version(exp.world), code_version(),
                  exp.method, exp.learner, _jsonable(exp.train_start),
                  [_jsonable(p) for p in exp.route or []], exp.max_training_runs,
                  exp.time_limit)


def learned_hash(learned: Mapping) -> str:
    """The hash of the learned coefficients themselves (what a test run uses of them)."""
    return digest({k: learned[k] for k in ("learning", "sigma", "belief", "belief_bar")})


def run_hash(exp: Experiment, agent: str, start: Any, seed: int, learned: Mapping) -> str:
    """The hash of everything that determines one test run's record."""
    uses = exp.domain.agent(agent).learning
    # World events: the declared ones and the world side's values (assets/events.toml).
    from hdca_mj.suite import events as world_events
    events = ([[e.to_dict() for e in exp.events], world_events.parameters()]
              if exp.events else [])
    return digest("run", exp.domain.fingerprint, world_version(exp.world), code_version(), agent,
                  _jsonable(start), seed, exp.time_limit, learned_hash(learned) if uses else None,
                  *events)


# ----------------------------------------------------------------------------- training
def start_yaw(seed: int) -> float:
    """The starting heading of a seed: 0 for seed 0, else a heading drawn from the seed."""
    if seed == 0:
        return 0.0
    return float(np.random.default_rng(seed).uniform(-np.pi, np.pi))


def train(exp: Experiment, progress: Callable[[str], None] = lambda s: None) -> dict:
    """Runs the experiment's training; returns the learned-coefficients dict (with log)."""
    domain = exp.domain
    c1 = domain.param("learning", "c1")
    gamma = domain.param("learning", "gamma")
    coefficients = domain.coefficients.copy()
    log: dict[str, Any] = {"method": exp.method, "start": _jsonable(exp.train_start),
                           "runs": []}
    if exp.method == "hebbian":
        env = rollout.make_env(exp.train_start, 1, exp.time_limit,
                               control_timestep=domain.param("cognition", "dt"), world=exp.world)
        trainer = HebbianRouteTrainer(domain, env.physics.world_map(), _route_points(exp, env),
                                      c1)
        outcome = rollout.rollout(env, [trainer])
        if outcome["timeout"]:
            raise RuntimeError(f"{exp.name}: the Hebbian training route did not end within "
                               f"{exp.time_limit} s")
        coefficients.sigma = trainer.sigma
        log["route_time_s"] = round(trainer.time, 3)
        log["coactive_steps"] = trainer.coactive_steps
        log["stopped"] = "end of route"
        progress(f"hebbian route: {trainer.time:.1f} s, {trainer.coactive_steps} co-active steps")
        return learned_dict(domain, coefficients, ["hebbian"], log, training_hash(exp))

    hbi = exp.method == "hbi"
    rules = domain.agent(exp.learner).learning
    hebbian = hbi and "hebbian" in rules
    previous_time = None
    for i in range(exp.max_training_runs):
        result, agent = rollout.run_errands(
            domain, exp.learner, exp.train_start, time_limit=exp.time_limit,
            hebbian_c1=c1 if hebbian else None, coefficients=coefficients.copy(),
            world=exp.world)
        rec = result.record
        t = rec["completion_time_s"]
        if hebbian:
            coefficients.sigma = agent.coefficients.sigma.copy()
        counts = rec["redundant_tasks"]
        met = (hbi_criterion_met(counts, t, previous_time) if hbi
               else bi_criterion_met(counts))
        log["runs"].append({"run": i + 1, "status": rec["status"], "completion_time_s": t,
                            "pen_tasks": rec["pen_tasks"], "sequence": rec["sequence"],
                            "criterion_met": met})
        progress(f"{exp.method} training run {i + 1}: {rec['status']}, {t} s, "
                 f"{rec['pen_tasks']} pen tasks{' (criterion met)' if met else ''}")
        if rec["status"] == "timeout" or t is None:
            t = exp.time_limit
        if met:
            log["stopped"] = "criterion met"
            break
        if "bi" in rules:
            bi_update(coefficients, gamma)
        previous_time = t
    else:
        log["stopped"] = f"max_runs ({exp.max_training_runs}) reached"
    log["n_runs"] = len(log["runs"])
    learning = [r for r in ("hebbian", "bi") if r in rules]
    return learned_dict(domain, coefficients, learning, log, training_hash(exp))


def _route_points(exp: Experiment, env) -> list:
    xy = env.physics.world_map()["intersections"]
    return [xy[p] if isinstance(p, str) else p for p in exp.route]


def _jsonable(start):
    return list(start) if isinstance(start, tuple) else start


# ------------------------------------------------------------------------------ testing
STATUSES = ("completed", "timeout", "failed")


def _run_key(agent: str, start: Any, seed: int) -> str:
    s = start if isinstance(start, str) else f"{start[0]:g}_{start[1]:g}"
    return f"{agent}__{s}__seed{seed}"


def _test_job(args) -> tuple[str, dict, dict]:
    """One test run (in a worker process or inline): (key, run record, path). Never writes.

    The path (for the trajectory maps, `path_summary`) holds the whole activation trace
    too when `with_trace`."""
    (domain_overrides, agent, start, seed, learned, time_limit, events, with_trace, key,
     config_hash, domain_path, world) = args
    domain = load_domain(domain_path, overrides=domain_overrides)
    env = rollout.make_env(start, 1, time_limit, start_yaw(seed),
                           domain.param("cognition", "dt"), world=world, events=events)
    result, _ = rollout.run_errands(domain, agent, start, learned=learned,
                                    time_limit=time_limit, env=env)
    result.record["seed"] = seed
    result.record["config_hash"] = config_hash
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


def _train_job(args) -> dict:
    path, world, domain_path = args if isinstance(args, tuple) else (args, None, None)
    return train(load_experiment(path, world, domain_path))


def trace_start(exp: Experiment):
    """The start whose activation traces the report shows: the world's showcase start (in
    the office the paper's section-1 example) where it is a test start, else the first."""
    from hdca_mj.suite.world import load_world
    showcase = load_world(exp.world).showcase_start
    return showcase if showcase in exp.test_starts else exp.test_starts[0]


def _test_jobs(exp: Experiment, learned: Mapping) -> list[tuple]:
    first_seed = exp.seeds[0]
    pairs = ([(s, seed) for s in exp.test_starts for seed in exp.seeds]
             + [(s, seed) for s in exp.extra_starts for seed in exp.extra_seeds])
    events = [e.to_dict() for e in exp.events]
    return [(exp.domain_overrides, agent, start, seed, learned, exp.time_limit, events,
             start == trace_start(exp) and seed == first_seed, _run_key(agent, start, seed),
             run_hash(exp, agent, start, seed, learned), exp.domain_path, exp.world)
            for agent in exp.agents for start, seed in pairs]


# The pool's queue operations: a worker in one of them may hold the queue's lock.
_QUEUE_CODES = (multiprocessing.queues.SimpleQueue.get.__code__,
                multiprocessing.queues.SimpleQueue.put.__code__)


def _worker_exit(signum, frame):
    """SIGTERM in a worker. In a queue operation of the pool's worker loop (waiting for a
    task, or handing back a result) it raises SystemExit, whose unwinding releases the
    queue's lock the worker may hold: a worker gone with the lock held would leave the
    pool's terminate waiting for it forever. Anywhere else the worker holds no queue lock
    and exits at once: an exception raised inside a run could be swallowed where the run's
    code calls back from C (numba's compiled-code cache does, through ctypes), leaving the
    worker alive with SIGTERM ignored, and the pool's terminate waiting for it."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    while frame is not None:
        if frame.f_code in _QUEUE_CODES:
            raise SystemExit(128 + signum)
        frame = frame.f_back
    os._exit(128 + signum)


def _worker_init() -> None:
    """Workers leave interrupts to the main process: SIGINT (Ctrl-C reaches the whole
    process group) is ignored; SIGTERM (the pool's terminate, or a signal to the group)
    ends them quietly (`_worker_exit`). A worker killed outright while idle would leave the
    pool's task-queue lock held, and the pool's terminate would then wait for it forever."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_exit)


def worker_count(requested: int, n_jobs: int) -> int:
    """`requested` workers, capped at the number of jobs and of CPUs (at least 1)."""
    return max(1, min(requested, n_jobs, os.cpu_count() or 1))


class _Runner:
    """Runs jobs inline (workers = 1) or on one shared pool of spawned worker processes,
    so that several experiments' training and test runs overlap. Workers only compute and
    return; every file is written by the main process, from `poll`. Results do not depend
    on the schedule: every run is independent and deterministic."""

    def __init__(self, workers: int):
        self.workers = workers
        self.pool = None
        if workers > 1:
            # Started with SIGINT ignored, which a new interpreter keeps: a Ctrl-C while a
            # worker is still starting up (before `_worker_init`) leaves no traceback.
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
            try:
                self.pool = multiprocessing.get_context("spawn").Pool(workers, _worker_init)
            finally:
                signal.signal(signal.SIGINT, previous)
        self.pending: list[tuple[Any, Callable[[Any], None] | None]] = []

    def submit(self, fn, args, on_done: Callable[[Any], None] | None = None):
        """Starts fn(args); `on_done(value)` runs in the main process, in `poll`."""
        handle = (_Inline(fn, args) if self.pool is None
                  else self.pool.apply_async(fn, (args,)))
        self.pending.append((handle, on_done))
        return handle

    def poll(self) -> bool:
        """Hands every finished job's value to its `on_done` (re-raising a worker's
        exception); True if any job finished."""
        done = [item for item in self.pending if item[0].ready()]
        for item in done:
            self.pending.remove(item)
            handle, on_done = item
            value = handle.get()
            if on_done:
                on_done(value)
        return bool(done)

    def close(self) -> None:
        if self.pool is not None:
            self.pool.close()
            self.pool.join()

    def drain(self) -> None:
        """Polls until every submitted job (and any job an `on_done` submits) is done, then
        closes the pool; on any exception the workers are stopped first."""
        try:
            while self.pending:
                if not self.poll():
                    time.sleep(0.02)
            self.close()
        except BaseException:
            self.terminate()
            raise

    def terminate(self) -> None:
        if self.pool is not None:
            self.pool.terminate()
            self.pool.join()


class _Inline:
    """A job run in this process when its result is asked for (one at a time)."""

    def __init__(self, fn, args):
        self.fn, self.args = fn, args

    def ready(self) -> bool:
        return True

    def get(self):
        return self.fn(self.args)


def _read_json(path: Path) -> Any:
    """A saved JSON file, or None if it cannot be read or parsed (it is then rewritten)."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _reusable_run(path: Path, config_hash: str) -> dict | None:
    rec = _read_json(path)
    if (isinstance(rec, dict) and rec.get("config_hash") == config_hash
            and rec.get("status") in STATUSES):
        return rec
    return None


# Bytes a test run's record takes at least: in NAME.json (always rewritten) and in its own
# file under NAME.runs/ (unless reused). Measured: about 1.9 kB and 1.6 kB.
_RECORD_BYTES = 1800
_RUN_FILE_BYTES = 1500


def _check_space(out_dir: Path, n_jobs: int, resume: bool) -> None:
    """Fails before the first run if the output folder's file system cannot hold even the
    run records (a lower bound: a full disk met later still ends with one line)."""
    st = os.statvfs(out_dir)
    free = st.f_bavail * st.f_frsize
    need = n_jobs * (_RECORD_BYTES + (0 if resume else _RUN_FILE_BYTES))
    if free < need:
        raise OutputError(out_dir, f"not enough space: {n_jobs} runs need at least "
                          f"{need // 1024} KiB, {free // 1024} KiB free")


def run_experiments(names: list[str | Path], out_dir: str | Path, workers: int = 1,
                    resume: bool = False, progress: Callable[[str], None] = lambda s: None,
                    learned_paths: Mapping[str, str | Path] | None = None,
                    world: str | None = None, domain_path: str | None = None) -> list[dict]:
    """Trains and tests every named experiment, sharing one pool of up to `workers`
    processes (capped at the number of runs and of CPUs).

    Writes, per experiment NAME: OUT/NAME.coefficients.json (the learned coefficients and
    training log), OUT/NAME.runs/*.json (each test run, as it finishes), OUT/NAME.json and
    OUT/NAME.md. With `resume`, coefficients and runs already written are reused if their
    `config_hash` matches the current settings (see `hdca_mj.harness.fingerprint`); others are
    discarded and run again. Every experiment file (and every given coefficients file) is
    validated before the first run. Every file is written atomically by this process; a
    write that fails raises `OutputError` (naming the file) after stopping the workers.
    """
    out_dir = Path(out_dir)
    exps = [case for n in names for case in with_cases(load_experiment(n, world, domain_path))]
    learned_paths = dict(learned_paths or {})
    given = {e.name: load_learned(learned_paths[e.name], e.domain)
             for e in exps if e.name in learned_paths}
    n_jobs = sum(len(e.agents) * (len(e.seeds) * len(e.test_starts)
                                  + len(e.extra_seeds) * len(e.extra_starts))
                 for e in exps)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(out_dir, e.strerror or str(e)) from None
    _check_space(out_dir, n_jobs, resume)
    runner = _Runner(worker_count(workers, n_jobs))
    trainings: dict[str, Any] = {}
    records: dict[str, dict[str, dict]] = {e.name: {} for e in exps}
    paths: dict[str, dict[str, dict]] = {e.name: {} for e in exps}

    def trained(learned, exp, coeff_path):
        learned = {**learned, "provenance": provenance.record(provenance.experiment_inputs(exp))}
        write_json_atomic(coeff_path, learned)
        trainings[exp.name] = learned
        start_tests(exp, learned)

    def start_tests(exp, learned):
        _report_training(exp, learned, progress)
        runs_dir = out_dir / f"{exp.name}.runs"
        runs_dir.mkdir(parents=True, exist_ok=True)
        jobs, discarded = [], 0
        for job in _test_jobs(exp, learned):
            key, config_hash = job[8], job[9]
            path = runs_dir / f"{key}.json"
            rec = _reusable_run(path, config_hash) if resume and path.exists() else None
            if rec is not None:
                records[exp.name][key] = rec
                trail = runs_dir / f"{key}.path.json"
                saved = _read_json(trail) if trail.exists() else None
                if isinstance(saved, dict):
                    paths[exp.name][key] = saved
            else:
                discarded += resume and path.exists()
                jobs.append(job)
        progress(f"{exp.name}: {len(jobs)} test runs"
                 + (f" ({len(records[exp.name])} reused, {discarded} discarded: made with "
                    "other settings or unreadable)" if resume else ""))

        def done(item, name=exp.name, runs_dir=runs_dir):
            key, rec, trail = item
            write_json_atomic(runs_dir / f"{key}.path.json", trail)
            write_json_atomic(runs_dir / f"{key}.json", rec)
            records[name][key] = rec
            paths[name][key] = trail

        for job in jobs:
            runner.submit(_test_job, job, done)

    try:
        for exp in exps:
            coeff_path = out_dir / f"{exp.name}.coefficients.json"
            if exp.name in given:
                trainings[exp.name] = given[exp.name]
                start_tests(exp, given[exp.name])
                continue
            if resume and coeff_path.exists():
                saved = _read_json(coeff_path)
                if isinstance(saved, dict) and saved.get("config_hash") == training_hash(exp):
                    learned = load_learned(coeff_path, exp.domain)
                    progress(f"{exp.name}: training reused from {coeff_path}")
                    trainings[exp.name] = learned
                    start_tests(exp, learned)
                    continue
                progress(f"{exp.name}: training in {coeff_path} discarded (made with other "
                         "settings or unreadable)")
            progress(f"{exp.name}: training ({exp.method}, learner {exp.learner})")
            runner.submit(_train_job, (str(exp.path), world, domain_path),
                          lambda learned, exp=exp, p=coeff_path: trained(learned, exp, p))
        runner.drain()
    except BaseException:
        runner.terminate()
        raise
    return [_result(exp, trainings[exp.name], records[exp.name], out_dir, paths[exp.name])
            for exp in exps]


def _report_training(exp: Experiment, learned: Mapping, progress) -> None:
    log = learned["training"]
    for r in log.get("runs", []):
        progress(f"{exp.name} training run {r['run']}: {r['status']}, {r['completion_time_s']}"
                 f" s, {r['pen_tasks']} pen tasks{' (criterion met)' if r['criterion_met'] else ''}")
    if exp.method == "hebbian":
        progress(f"{exp.name}: route {log.get('route_time_s')} s, "
                 f"{log.get('coactive_steps')} co-active steps")


# ---------------------------------------------------------------------------- summaries
def mean_ci95(values: list[float]) -> list[float] | None:
    """The 95% confidence interval of the mean (Student's t, scipy.stats), rounded to ms;
    None for fewer than two values. Equal values give a zero-width interval."""
    if len(values) < 2:
        return None
    from scipy import stats
    x = np.asarray(values, dtype=float)
    sem = stats.sem(x)
    if sem == 0:
        return [round(float(x[0]), 3)] * 2
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=float(x.mean()), scale=sem)
    return [round(float(lo), 3), round(float(hi), 3)]


def redundant_sets(domain: Domain) -> list[list[str]]:
    """The domain's redundancy sets, each with its preferred task (highest initial
    intention) first (the office: [[GetPensFromAO, GetPensFromSC]])."""
    return [[domain.tasks[a] for a in sorted(members, key=lambda a: -domain.initial_intentions[a])]
            for members in domain.redundancy_sets]


def first_redundant_set(domain: Domain) -> list[str]:
    """The tasks the summary's redundant-task columns count: the first redundancy set."""
    sets = redundant_sets(domain)
    return sets[0] if sets else []


def _first_set_count(record: Mapping) -> int:
    """How many tasks of the first redundancy set a run did (records written before the
    per-set counts: the count over every set, the same with one set)."""
    per_set = record.get("redundant_tasks")
    return per_set[0] if per_set else record["pen_tasks"]


def summarise(records: list[dict], agents: tuple[str, ...], domain: Domain | None = None) -> dict:
    """Per agent: runs, mean completion time, redundant-task counts (the office: pen tasks),
    runs doing the first redundancy set's preferred task (highest initial intention; the
    office: AO and not SC) and not the others, runs doing one task of every set, statuses."""
    domain = domain or load_domain()
    ranked = first_redundant_set(domain)
    preferred, others = (ranked[0], ranked[1:]) if ranked else (None, [])
    out = {}
    for agent in agents:
        rs = [r for r in records if r["agent"] == agent]
        times = [r["completion_time_s"] for r in rs if r["status"] == "completed"]
        seqs = [r["sequence"] for r in rs]
        out[agent] = {
            "runs": len(rs),
            "completed": sum(r["status"] == "completed" for r in rs),
            "timeouts": sum(r["status"] == "timeout" for r in rs),
            "mean_completion_s": round(float(np.mean(times)), 3) if times else None,
            "mean_completion_ci95_s": mean_ci95(times),
            "sd_completion_s": round(float(np.std(times, ddof=1)), 3) if len(times) > 1 else None,
            "range_completion_s": [round(min(times), 3), round(max(times), 3)] if times else None,
            # Of the first redundancy set (the office: the pen tasks): exactly one, all.
            "exactly_one_pen": sum(_first_set_count(r) == 1 for r in rs),
            "both_pens": sum(_first_set_count(r) == len(ranked) for r in rs) if ranked else 0,
            "ao_not_sc": sum((preferred in s and not any(o in s for o in others))
                             for s in seqs) if preferred else 0,
            "one_of_each_set": sum(all(n == 1 for n in r.get("redundant_tasks", [r["pen_tasks"]]))
                                   for r in rs),
            "min_clearance_m": min((r["min_clearance_m"] for r in rs), default=None),
            # What decided: deliberated transitions, and those whose first task the
            # tie-break rule chose (its utility exactly equal to another candidate's).
            "deliberated_transitions": sum(t["deliberated"] for r in rs
                                           for t in r["transitions"]),
            "tie_break_decided": sum(bool(t.get("tie_break_decided")) for r in rs
                                     for t in r["transitions"]),
        }
        if any("perceived" in r for r in rs):          # a world with events
            out[agent].update(_interruption_summary(rs))
    return out


def _interruption_summary(rs: list[dict]) -> dict:
    """What world events did to an agent's runs: interruptions (all, and the runs with
    one), the deliberations that followed them, the events perceived by kind, and the task
    sequences with their counts (how the agent re-sequenced)."""
    interrupting = [t for r in rs for t in r["transitions"]
                    if t["cause"].startswith(("refused:", "blocked:"))]
    kinds: dict[str, int] = {}
    for r in rs:
        for e in r.get("perceived", []):
            what = e["event"] + (f" ({e['reason']})" if "reason" in e else "")
            kinds[what] = kinds.get(what, 0) + 1
    sequences: dict[str, int] = {}
    for r in rs:
        key = " > ".join(r["sequence"])
        sequences[key] = sequences.get(key, 0) + 1
    return {
        "interruptions": len(interrupting),
        "interrupted_runs": sum(any(t["cause"].startswith(("refused:", "blocked:"))
                                    for t in r["transitions"]) for r in rs),
        "interruptions_deliberated": sum(t["deliberated"] for t in interrupting),
        "perceived": dict(sorted(kinds.items())),
        "sequences": dict(sorted(sequences.items(), key=lambda kv: (-kv[1], kv[0]))),
    }


def run_experiment(name_or_path: str | Path, out_dir: str | Path, workers: int = 1,
                   resume: bool = False, progress: Callable[[str], None] = lambda s: None,
                   learned_path: str | Path | None = None, world: str | None = None,
                   domain_path: str | None = None) -> dict:
    """One experiment (see `run_experiments`); `learned_path` skips training."""
    exp = load_experiment(name_or_path, world, domain_path)
    paths = {exp.name: learned_path} if learned_path is not None else None
    return run_experiments([name_or_path], out_dir, workers, resume, progress, paths,
                           world, domain_path)[0]


def _pictures(exp: Experiment, result: dict, paths: Mapping[str, dict],
              out_dir: Path) -> dict:
    """The experiment's PNGs (trajectory map, learning curve, activation traces of one start);
    returns {caption: file name} for the reports."""
    from hdca_mj.outputs import plots
    pictures = {}
    runs = [(r["agent"], r, paths.get(_run_key(r["agent"], _start_key(r["start"]),
                                                r.get("seed", 0))))
            for r in result["runs"]]
    name = f"{exp.name}.map.png"
    plots.trajectory_map(runs, list(exp.agents), out_dir / name,
                         title=f"{exp.name} ({section_label(exp.section)}): every test run, "
                               "one panel per agent",
                         world_map=rollout.world_physics(exp.world).world_map(),
                         domain=exp.domain)
    pictures["trajectory map"] = name
    if exp.method != "hebbian":
        name = f"{exp.name}.training.png"
        plots.learning_curve(result["training"], out_dir / name)
        pictures["learning curve"] = name
    start = trace_start(exp)
    for agent in exp.agents:
        key = _run_key(agent, start, exp.seeds[0])
        path = paths.get(key)
        if path and "trace" in path:
            record = next(r for r in result["runs"] if _run_key(
                r["agent"], _start_key(r["start"]), r.get("seed", 0)) == key)
            name = f"{exp.name}.trace.{agent}.png"
            plots.activation_plot(path["trace"], exp.domain, record, out_dir / name)
            pictures[f"activations of {agent} from {_jsonable(start)}"] = name
    return pictures


def _start_key(start):
    return tuple(start) if isinstance(start, list) else start


def claim_tolerance(exp: Experiment) -> float:
    """'At the same time': within one control step (the domain's cognition.dt)."""
    return float(exp.domain.param("cognition", "dt")) * (1 + 1e-6)


def _result(exp: Experiment, learned: Mapping, by_key: Mapping[str, dict],
            out_dir: Path, paths: Mapping[str, dict] | None = None) -> dict:
    from hdca_mj.outputs import report
    result = experiment_result(exp, learned, by_key)
    result["provenance"] = provenance.record(provenance.experiment_inputs(exp))
    pictures = _pictures(exp, result, paths or {}, out_dir)
    write_json_atomic(out_dir / f"{exp.name}.json", result)
    result["pictures"] = pictures
    write_text_atomic(out_dir / f"{exp.name}.md", report.experiment_markdown(result))
    return result


def experiment_result(exp: Experiment, learned: Mapping, by_key: Mapping[str, dict]) -> dict:
    """An experiment's result (training log, runs, summaries, claims) from its learned
    coefficients and its test-run records by run key; writes nothing."""
    from hdca_mj.harness import claims
    order = lambda starts, seeds: [by_key[_run_key(a, s, seed)] for a in exp.agents
                                   for s in starts for seed in seeds]
    records = order(exp.test_starts, exp.seeds)
    extra = order(exp.extra_starts, exp.extra_seeds)
    result = {
        "experiment": exp.name, "section": exp.section, "description": exp.description,
        "variant": exp.variant,
        "method": exp.method, "learner": exp.learner, "agents": list(exp.agents),
        "train_start": _jsonable(exp.train_start),
        "test_starts": [_jsonable(s) for s in exp.test_starts],
        "seeds": list(exp.seeds),
        "training": learned["training"],
        **({"case": exp.case} if exp.case else {}),
        **({"events": [e.to_dict() for e in exp.events]} if exp.events else {}),
        "summary": summarise(records, exp.agents, exp.domain),
        "redundant_sets": redundant_sets(exp.domain),
        "runs": records,
    }
    if extra:
        result["extra_starts"] = [_jsonable(s) for s in exp.extra_starts]
        result["extra_seeds"] = list(exp.extra_seeds)
        result["extra_summary"] = summarise(extra, exp.agents, exp.domain)
        result["extra_runs"] = extra
    result["claims"] = claims.check(result, list(exp.claims), claim_tolerance(exp))
    return result


# ------------------------------------------------------------ learned agents on demand
def defining_experiment(kind: str, domain: Domain | None = None) -> Experiment:
    """The experiment whose learner is `kind` (AL: hbi, ABI: bi, AH: hebbian); experiments
    built on another (`base`, e.g. geography) never define a kind. With `domain`, the first
    such experiment on a domain of the same tasks (the clinic's ABI: clinic_bi)."""
    first = None
    for name in available_experiments():
        exp = load_experiment(name)
        if exp.learner == kind and len(exp.sources) == 1:
            if domain is None or tuple(exp.domain.tasks) == tuple(domain.tasks):
                return exp
            first = first or exp
    if first is not None:
        return first
    raise DomainError(f"agent {kind}: no experiment in {data_dir('experiments')} trains it; "
                      "pass a coefficients file")


def learned_per_agent(domain: Domain, kinds: list[str], learned: Mapping | None,
                      progress: Callable[[str], None] = print) -> list[Mapping | None]:
    """The learned coefficients each of `kinds` runs with (None for kinds that learn nothing).

    A kind that learns and is given no coefficients (`learned` None) is trained first by the
    experiment that defines it, with one line through `progress` saying so; every such kind
    is trained once.
    """
    trained: dict[str, Mapping] = {}
    out = []
    for kind in kinds:
        if not domain.agent(kind).learning:
            out.append(None)
        elif learned is not None:
            out.append(learned)
        else:
            if kind not in trained:
                exp = defining_experiment(kind, domain)
                if tuple(exp.domain.tasks) != tuple(domain.tasks):
                    raise DomainError(f"agent {kind}: experiment {exp.name} trains it on "
                                      "another domain, whose tasks differ; pass a "
                                      "coefficients file")
                progress(f"{kind} needs learned coefficients and none were given: training "
                         f"them first with experiment {exp.name} ({section_label(exp.section)}; "
                         "--coefficients FILE skips this)")
                trained[kind] = train(exp)
            out.append(trained[kind])
    return out
