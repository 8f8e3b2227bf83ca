"""`hdca scenarios`: every scenario of a scenario file run on one job engine, and the table.

A scenario is (world, priority profile, realization). Each (world, profile) is an experiment
file written to OUT/experiments/WORLD.pNN.toml (`ScenarioSpec.experiment_text`); realization K
is the batch of all of them with `Noise(level, K)` into OUT/realizations/rK/ (every training
and test run a job of the one engine: inline, a process pool, or Ray; the same results on
each). Then OUT/scenarios.json and OUT/scenarios.md (`table.scenarios_document`): per claim
the share of scenarios in which it holds, and the conditions under which it fails.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Callable

from hdca_mj.harness import jobs, provenance
from hdca_mj.harness.run import Batch, run_batches
from hdca_mj.noise import Noise
from hdca_mj.studies.scenarios import table
from hdca_mj.studies.scenarios.spec import (ScenarioSpec, load_scenarios, plan_worlds,
                                            scenario_name)
from hdca_mj.util import limits
from hdca_mj.util.atomic import write_json_atomic, write_text_atomic

ENGINES = ("local", "ray")


def announce(spec: ScenarioSpec, max_runs: int | None) -> str:
    """The size line said before any work (and the run limit checked): from the sizes
    alone."""
    per_test = len(spec.agents) * spec.n_starts * len(spec.seeds)
    what = (f"scenarios: {len(spec.worlds)} worlds x {spec.profiles} profiles x "
            f"{spec.realizations} realizations = {spec.n_scenarios} scenarios, each HBI "
            f"training (at most {spec.max_training_runs} runs) and {per_test} test runs "
            f"({len(spec.agents)} agents x {spec.n_starts} starts x {len(spec.seeds)} "
            "headings); at most")
    runs = spec.runs_at_most()
    return limits.announce(what, runs, runs * limits.ERRAND_RUN_S, max_runs)


def make_engine(engine: str, workers: int, address: str | None, n_jobs: int):
    if engine not in ENGINES:
        raise ValueError(f"--engine {engine!r}: valid choices are {', '.join(ENGINES)}")
    if engine == "ray":
        return jobs.RayEngine(workers, address)
    return jobs.local_engine(jobs.worker_count(workers, n_jobs))


def write_experiments(spec: ScenarioSpec, plans, out_dir: Path) -> list[Path]:
    """Every (world, profile)'s experiment file, in world then profile order."""
    paths = []
    for plan in plans:
        for p in range(spec.profiles):
            path = out_dir / "experiments" / f"{scenario_name(plan.key, p)}.toml"
            write_text_atomic(path, spec.experiment_text(plan, p))
            paths.append(path)
    return paths


def run_scenarios(name_or_path: str | Path, out_dir: str | Path, workers: int = 2,
                  engine: str = "local", address: str | None = None, resume: bool = False,
                  max_runs: int | None = None, say: Callable[[str], None] = print,
                  job_engine=None) -> dict:
    """Runs every scenario of the file and writes OUT/scenarios.json and OUT/scenarios.md;
    returns the document. `job_engine` (if given) is used and left open."""
    spec = load_scenarios(name_or_path)
    say(announce(spec, max_runs))
    out_dir = Path(out_dir)
    # Every world checked before anything is written (generated worlds into a scratch
    # folder first): a bad world leaves no output folder half-made.
    with tempfile.TemporaryDirectory() as scratch:
        plan_worlds(spec, Path(scratch))
    plans = plan_worlds(spec, out_dir / "worlds")
    for plan in plans:
        say(f"world {plan.key}: {Path(plan.manifest).name}, training from "
            f"{plan.train_start}, test starts {', '.join(plan.test_starts)}, time limit "
            f"{plan.time_limit:g} s ({plan.time_limit_text})")
    paths = write_experiments(spec, plans, out_dir)
    batches = [Batch([str(p) for p in paths], out_dir / "realizations" / f"r{k}", {},
                     Noise(spec.noise, k), f"r{k}", pictures=False)
               for k in range(1, spec.realizations + 1)]
    own = job_engine is None
    n_jobs = spec.n_scenarios * len(spec.agents) * spec.n_starts * len(spec.seeds)
    eng = make_engine(engine, workers, address, n_jobs) if own else job_engine
    if eng.name == "ray":
        where = f"Ray cluster at {eng.address}" if eng.address else "local Ray instance"
        say(f"{where}: {eng.cpus} CPUs (in {eng.start_s:.1f} s)")
    t0 = time.perf_counter()
    with jobs.running(eng, own):
        per = run_batches(batches, workers, resume, say, engine=eng)
    wall = time.perf_counter() - t0
    doc = table.scenarios_document(spec, plans, per)
    doc["provenance"] = provenance.record({"scenario file": spec.path,
                                           "base experiment": spec.base,
                                           "worlds": [Path(p.manifest) for p in plans]})
    write_json_atomic(out_dir / "scenarios.json", doc)
    write_text_atomic(out_dir / "scenarios.md", table.scenarios_markdown(doc))
    say(f"wrote {out_dir / 'scenarios.json'}, {out_dir / 'scenarios.md'} "
        f"({spec.n_scenarios} scenarios in {wall:.0f} s)")
    return doc
