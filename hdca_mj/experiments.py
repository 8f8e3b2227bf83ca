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
import time
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from hdca_mj import rollout
from hdca_mj.agent.domain import Domain, DomainError, load_domain, read_toml
from hdca_mj.agent.learning import (HebbianRouteTrainer, bi_criterion_met, bi_update,
                                    hbi_criterion_met, learned_dict, load_learned)
from hdca_mj.atomic import write_json_atomic, write_text_atomic
from hdca_mj.resources import data_dir

METHODS = ("hebbian", "bi", "hbi")
INTERSECTIONS = tuple(f"I{r}{c}" for r in range(4) for c in range(4))


@dataclasses.dataclass
class Experiment:
    name: str
    path: Path
    section: str
    description: str
    method: str
    learner: str
    agents: tuple[str, ...]
    train_start: Any
    route: list | None
    max_training_runs: int
    test_starts: tuple
    extra_starts: tuple           # reported without a threshold (e.g. hallway midpoints)
    seeds: tuple[int, ...]
    time_limit: float
    domain_overrides: dict
    domain: Domain


def experiment_path(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return p
    return data_dir("experiments") / f"{name_or_path}.toml"


def available_experiments() -> list[str]:
    return sorted(p.stem for p in data_dir("experiments").glob("*.toml"))


def _starts(value: Any, field: str, path: Path) -> tuple:
    if value == "intersections":
        return INTERSECTIONS
    if value == "midpoints":
        return hallway_midpoints()
    if not isinstance(value, list):
        raise DomainError(f"{path}: {field}: a list of starts, 'intersections' or 'midpoints'")
    out = []
    for s in value:
        if isinstance(s, str) and s in INTERSECTIONS:
            out.append(s)
        elif isinstance(s, list) and len(s) == 2:
            out.append((float(s[0]), float(s[1])))
        else:
            raise DomainError(f"{path}: {field}: {s!r}: valid choices are I00..I33 or [x, y]")
    return tuple(out)


def hallway_midpoints() -> tuple:
    """The midpoint of every hallway block between two neighbouring intersections."""
    from hdca_mj.suite.office import INTERSECTIONS as XY, PITCH
    pts = []
    names = list(XY)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            (xa, ya), (xb, yb) = XY[a], XY[b]
            if np.isclose(abs(xa - xb) + abs(ya - yb), PITCH):
                pts.append(((xa + xb) / 2, (ya + yb) / 2))
    return tuple(pts)


def load_experiment(name_or_path: str | Path) -> Experiment:
    """Loads and validates an experiment file; errors name the field."""
    path = experiment_path(name_or_path)
    if not path.exists():
        raise DomainError(f"experiment {str(name_or_path)!r}: valid choices are "
                          f"{', '.join(available_experiments())} or a path to a .toml file")
    raw = read_toml(path, "experiment file")
    for key in raw:
        if key not in ("experiment", "training", "testing", "domain"):
            raise DomainError(f"{path}: {key}: unknown table; valid choices are experiment, "
                              "training, testing, domain")
    exp = raw.get("experiment", {})
    train = raw.get("training", {})
    test = raw.get("testing", {})
    method = exp.get("method")
    if method not in METHODS:
        raise DomainError(f"{path}: experiment.method: {method!r}: valid choices are "
                          f"{', '.join(METHODS)}")
    overrides = raw.get("domain", {})
    domain = load_domain(overrides=overrides, overrides_source=f"{path} [domain]")
    agents = tuple(exp.get("agents", ()))
    for a in agents + (exp.get("learner"),):
        domain.agent(a)  # raises with the valid choices
    learner = domain.agent(exp["learner"])
    needs = {"hebbian": ("hebbian",), "bi": ("bi",), "hbi": ("hebbian", "bi")}[method]
    if tuple(sorted(learner.learning)) != tuple(sorted(needs)):
        raise DomainError(f"{path}: experiment.learner: {learner.name} learns "
                          f"{list(learner.learning)}, method {method} trains {list(needs)}")
    route = train.get("route")
    if method == "hebbian":
        if not isinstance(route, list) or not route:
            raise DomainError(f"{path}: training.route: the Hebbian route is a list of "
                              "intersection names or [x, y] points")
        route = list(_starts(route, "training.route", path))
    max_runs = train.get("max_runs", 40)
    if not isinstance(max_runs, int) or isinstance(max_runs, bool) or max_runs < 1:
        raise DomainError(f"{path}: training.max_runs: {max_runs!r}: a whole number >= 1")
    seeds = test.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds or not all(
            isinstance(x, int) and not isinstance(x, bool) for x in seeds):
        raise DomainError(f"{path}: testing.seeds: {seeds!r}: a list of whole numbers")
    seeds = tuple(seeds)
    time_limit = test.get("time_limit", rollout.DEFAULT_TIME_LIMIT)
    if isinstance(time_limit, bool) or not isinstance(time_limit, (int, float)) or \
            not time_limit > 0:
        raise DomainError(f"{path}: testing.time_limit: {time_limit!r}: a number of seconds > 0")
    time_limit = float(time_limit)
    train_start = train.get("start")
    if isinstance(train_start, list):
        train_start = tuple(float(v) for v in train_start)
    elif train_start not in INTERSECTIONS:
        raise DomainError(f"{path}: training.start: {train_start!r}: I00..I33 or [x, y]")
    return Experiment(
        name=path.stem, path=path, section=str(exp.get("section", "")),
        description=str(exp.get("description", "")), method=method, learner=learner.name,
        agents=agents, train_start=train_start, route=route, max_training_runs=max_runs,
        test_starts=_starts(test.get("starts", "intersections"), "testing.starts", path),
        extra_starts=_starts(test.get("extra_starts", []), "testing.extra_starts", path),
        seeds=seeds, time_limit=time_limit, domain_overrides=overrides, domain=domain)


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
                               control_timestep=domain.param("cognition", "dt"))
        trainer = HebbianRouteTrainer(domain, env.physics.office_map(), _route_points(exp, env),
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
        return learned_dict(domain, coefficients, ["hebbian"], log)

    hebbian = exp.method == "hbi"
    previous_time = None
    for i in range(exp.max_training_runs):
        result, agent = rollout.run_errands(
            domain, exp.learner, exp.train_start, time_limit=exp.time_limit,
            hebbian_c1=c1 if hebbian else None, coefficients=coefficients.copy())
        rec = result.record
        t = rec["completion_time_s"]
        if hebbian:
            coefficients.sigma = agent.coefficients.sigma.copy()
        met = (hbi_criterion_met(rec["pen_tasks"], t, previous_time) if hebbian
               else bi_criterion_met(rec["pen_tasks"]))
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
        bi_update(coefficients, gamma)
        previous_time = t
    else:
        log["stopped"] = f"max_runs ({exp.max_training_runs}) reached"
    log["n_runs"] = len(log["runs"])
    learning = ["hebbian", "bi"] if hebbian else ["bi"]
    return learned_dict(domain, coefficients, learning, log)


def _route_points(exp: Experiment, env) -> list:
    xy = env.physics.office_map()["intersections"]
    return [xy[p] if isinstance(p, str) else p for p in exp.route]


def _jsonable(start):
    return list(start) if isinstance(start, tuple) else start


# ------------------------------------------------------------------------------ testing
def _run_key(agent: str, start: Any, seed: int) -> str:
    s = start if isinstance(start, str) else f"{start[0]:g}_{start[1]:g}"
    return f"{agent}__{s}__seed{seed}"


def _test_job(args) -> tuple[str, dict]:
    """One test run (in a worker process or inline): (key, run record)."""
    domain_overrides, agent, start, seed, learned, time_limit, key = args
    domain = load_domain(overrides=domain_overrides)
    env = rollout.make_env(start, 1, time_limit, start_yaw(seed),
                           domain.param("cognition", "dt"))
    result, _ = rollout.run_errands(domain, agent, start, learned=learned,
                                    time_limit=time_limit, env=env)
    result.record["seed"] = seed
    return key, result.record


def _train_job(path: str) -> dict:
    return train(load_experiment(path))


def _test_jobs(exp: Experiment, learned: Mapping, starts: tuple) -> list[tuple]:
    return [(exp.domain_overrides, agent, start, seed, learned, exp.time_limit,
             _run_key(agent, start, seed))
            for agent in exp.agents for start in starts for seed in exp.seeds]


class _Runner:
    """Runs jobs inline (workers = 1) or on one shared pool of spawned worker processes,
    so that several experiments' training and test runs overlap. Results do not depend on
    the schedule: every run is independent and deterministic."""

    def __init__(self, workers: int):
        self.workers = workers
        self.pool = (multiprocessing.get_context("spawn").Pool(workers) if workers > 1
                     else None)

    def submit(self, fn, args, on_done: Callable[[Any], None] | None = None):
        if self.pool is None:
            value = fn(args)
            if on_done:
                on_done(value)
            return _Done(value)
        return self.pool.apply_async(fn, (args,), callback=on_done)

    def close(self) -> None:
        if self.pool is not None:
            self.pool.close()
            self.pool.join()

    def terminate(self) -> None:
        if self.pool is not None:
            self.pool.terminate()
            self.pool.join()


class _Done:
    def __init__(self, value):
        self.value = value

    def ready(self) -> bool:
        return True

    def get(self):
        return self.value


def run_experiments(names: list[str | Path], out_dir: str | Path, workers: int = 1,
                    resume: bool = False, progress: Callable[[str], None] = lambda s: None,
                    learned_paths: Mapping[str, str | Path] | None = None) -> list[dict]:
    """Trains and tests every named experiment, sharing one pool of `workers` processes.

    Writes, per experiment NAME: OUT/NAME.coefficients.json (the learned coefficients and
    training log), OUT/NAME.runs/*.json (each test run, as it finishes), OUT/NAME.json and
    OUT/NAME.md. With `resume`, coefficients and runs already written are reused. Every file
    is written atomically, so an interrupted experiment leaves no half-written file.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    exps = [load_experiment(n) for n in names]
    learned_paths = dict(learned_paths or {})
    runner = _Runner(workers)
    try:
        trainings = {}
        for exp in exps:
            coeff_path = out_dir / f"{exp.name}.coefficients.json"
            if exp.name in learned_paths:
                trainings[exp.name] = _Done(load_learned(learned_paths[exp.name], exp.domain))
            elif resume and coeff_path.exists():
                progress(f"{exp.name}: training resumed from {coeff_path}")
                trainings[exp.name] = _Done(load_learned(coeff_path, exp.domain))
            else:
                progress(f"{exp.name}: training ({exp.method}, learner {exp.learner})")
                trainings[exp.name] = runner.submit(
                    _train_job, str(exp.path),
                    lambda learned, p=coeff_path: write_json_atomic(p, learned))
        records: dict[str, dict[str, dict]] = {e.name: {} for e in exps}
        tests: list = []
        waiting = list(exps)
        while waiting:
            for exp in list(waiting):
                if not trainings[exp.name].ready():
                    continue
                waiting.remove(exp)
                learned = trainings[exp.name].get()
                _report_training(exp, learned, progress)
                runs_dir = out_dir / f"{exp.name}.runs"
                runs_dir.mkdir(parents=True, exist_ok=True)
                jobs = []
                for job in _test_jobs(exp, learned, exp.test_starts + exp.extra_starts):
                    path = runs_dir / f"{job[-1]}.json"
                    if resume and path.exists():
                        records[exp.name][job[-1]] = json.loads(path.read_text())
                    else:
                        jobs.append(job)
                progress(f"{exp.name}: {len(jobs)} test runs"
                         f" ({len(records[exp.name])} resumed)")

                def done(item, name=exp.name, runs_dir=runs_dir):
                    key, rec = item
                    write_json_atomic(runs_dir / f"{key}.json", rec)
                    records[name][key] = rec

                tests += [runner.submit(_test_job, job, done) for job in jobs]
            if waiting:
                time.sleep(0.02)
        for t in tests:
            t.get()  # re-raises a worker's exception
        runner.close()
    except BaseException:
        runner.terminate()
        raise
    results = []
    for exp in exps:
        learned = trainings[exp.name].get()
        results.append(_result(exp, learned, records[exp.name], out_dir))
    return results


def _report_training(exp: Experiment, learned: Mapping, progress) -> None:
    log = learned["training"]
    for r in log.get("runs", []):
        progress(f"{exp.name} training run {r['run']}: {r['status']}, {r['completion_time_s']}"
                 f" s, {r['pen_tasks']} pen tasks{' (criterion met)' if r['criterion_met'] else ''}")
    if exp.method == "hebbian":
        progress(f"{exp.name}: route {log.get('route_time_s')} s, "
                 f"{log.get('coactive_steps')} co-active steps")


# ---------------------------------------------------------------------------- summaries
def summarise(records: list[dict], agents: tuple[str, ...]) -> dict:
    """Per agent: runs, mean completion time, pen-task counts, AO-not-SC, statuses."""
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
            "exactly_one_pen": sum(r["pen_tasks"] == 1 for r in rs),
            "both_pens": sum(r["pen_tasks"] == 2 for r in rs),
            "ao_not_sc": sum(("GetPensFromAO" in s and "GetPensFromSC" not in s) for s in seqs),
            "min_clearance_m": min((r["min_clearance_m"] for r in rs), default=None),
        }
    return out


def run_experiment(name_or_path: str | Path, out_dir: str | Path, workers: int = 1,
                   resume: bool = False, progress: Callable[[str], None] = lambda s: None,
                   learned_path: str | Path | None = None) -> dict:
    """One experiment (see `run_experiments`); `learned_path` skips training."""
    exp = load_experiment(name_or_path)
    paths = {exp.name: learned_path} if learned_path is not None else None
    return run_experiments([name_or_path], out_dir, workers, resume, progress, paths)[0]


def _result(exp: Experiment, learned: Mapping, by_key: Mapping[str, dict],
            out_dir: Path) -> dict:
    from hdca_mj import report
    result = experiment_result(exp, learned, by_key)
    write_json_atomic(out_dir / f"{exp.name}.json", result)
    write_text_atomic(out_dir / f"{exp.name}.md", report.experiment_markdown(result))
    return result


def experiment_result(exp: Experiment, learned: Mapping, by_key: Mapping[str, dict]) -> dict:
    """An experiment's result (training log, runs, summaries, claims) from its learned
    coefficients and its test-run records by run key; writes nothing."""
    from hdca_mj import claims
    order = lambda starts: [by_key[_run_key(a, s, seed)] for a in exp.agents
                            for s in starts for seed in exp.seeds]
    records, extra = order(exp.test_starts), order(exp.extra_starts)
    result = {
        "experiment": exp.name, "section": exp.section, "description": exp.description,
        "method": exp.method, "learner": exp.learner, "agents": list(exp.agents),
        "train_start": _jsonable(exp.train_start),
        "test_starts": [_jsonable(s) for s in exp.test_starts],
        "seeds": list(exp.seeds),
        "training": learned["training"],
        "summary": summarise(records, exp.agents),
        "runs": records,
    }
    if extra:
        result["extra_starts"] = [_jsonable(s) for s in exp.extra_starts]
        result["extra_summary"] = summarise(extra, exp.agents)
        result["extra_runs"] = extra
    result["claims"] = claims.check(result)
    return result
