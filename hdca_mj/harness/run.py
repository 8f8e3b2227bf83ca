"""Running experiments (paper, section 5): train, test, summarise, write, resume.

`run_experiments` trains every named experiment and runs its test runs, in worker processes
if asked (`hdca_mj.harness.jobs`), writing each run as it finishes so that an interrupted
experiment resumes where it stopped; the results are identical serial or parallel. Each
experiment's result (`summaries.experiment_result`) is written as NAME.json and NAME.md with
its pictures (trajectory map, learning curve, activation traces). Every JSON file is checked
against its model (`hdca_mj.outputs.schemas`) before it is written.
"""
from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any, Callable, Mapping

from hdca_mj import rollout
from hdca_mj.agent.learning import content_problem, load_learned
from hdca_mj.harness import jobs, provenance, testing, training
from hdca_mj.harness.spec import (Experiment, jsonable, load_experiment, run_key, start_key,
                                  with_cases)
from hdca_mj.harness.summaries import experiment_result
from hdca_mj.harness.training import training_hash
from hdca_mj.outputs import schemas
from hdca_mj.outputs.report import section_label
from hdca_mj.util.progress import Progress
from hdca_mj.util.atomic import OutputError, write_json_atomic, write_text_atomic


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
    runs = [(r["agent"], r, paths.get(run_key(r["agent"], start_key(r["start"]),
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
    start = testing.trace_start(exp)
    for agent in exp.agents:
        key = run_key(agent, start, exp.seeds[0])
        path = paths.get(key)
        if path and "trace" in path:
            record = next(r for r in result["runs"] if run_key(
                r["agent"], start_key(r["start"]), r.get("seed", 0)) == key)
            name = f"{exp.name}.trace.{agent}.png"
            plots.activation_plot(path["trace"], exp.domain, record, out_dir / name)
            pictures[f"activations of {agent} from {jsonable(start)}"] = name
    return pictures


def _result(exp: Experiment, learned: Mapping, by_key: Mapping[str, dict],
            out_dir: Path, paths: Mapping[str, dict] | None = None,
            noise: Mapping | None = None, pictures: bool = True) -> dict:
    from hdca_mj.outputs import report
    result = experiment_result(exp, learned, by_key)
    if noise is not None:        # one realization (`Noise.to_dict()`)
        result["noise"] = dict(noise)
    result["provenance"] = provenance.record(provenance.experiment_inputs(exp))
    pictures = _pictures(exp, result, paths or {}, out_dir) if pictures else {}
    schemas.check("experiment", result, str(out_dir / f"{exp.name}.json"))
    write_json_atomic(out_dir / f"{exp.name}.json", result)
    result["pictures"] = pictures
    write_text_atomic(out_dir / f"{exp.name}.md", report.experiment_markdown(result))
    return result


def _read_json(path: Path) -> Any:
    """A saved JSON file, or None if it cannot be read or parsed (it is then rewritten)."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _reusable_run(path: Path, config_hash: str) -> dict | None:
    rec = _read_json(path)
    if (isinstance(rec, dict) and rec.get("config_hash") == config_hash
            and rec.get("status") in testing.STATUSES):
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
                    world: str | None = None, domain_path: str | None = None,
                    engine: jobs.Engine | None = None, noise=None) -> list[dict]:
    """Trains and tests every named experiment, sharing one pool of up to `workers`
    processes (capped at the number of runs and of CPUs), or the given `engine`
    (`hdca_mj.harness.jobs`; left open).

    Writes, per experiment NAME: OUT/NAME.coefficients.json (the learned coefficients and
    training log), OUT/NAME.runs/*.json (each test run, as it finishes), OUT/NAME.json and
    OUT/NAME.md. With `resume`, coefficients and runs already written are reused if their
    `config_hash` matches the current settings (see `hdca_mj.harness.fingerprint`); others are
    discarded and run again. Every experiment file (and every given coefficients file) is
    validated before the first run. Every file is written atomically by this process; a
    write that fails raises `OutputError` (naming the file) after stopping the workers.

    `noise` (`hdca_mj.noise.Noise`; None: none, the deterministic setting): one realization
    of every training and test run (`run_batches` runs several on one engine).
    """
    return run_batches([Batch(list(names), Path(out_dir), dict(learned_paths or {}), noise)],
                       workers, resume, progress, world, domain_path, engine)[0]


@dataclasses.dataclass
class Batch:
    """Experiments run together into one output folder, with one noise (or none)."""

    names: list
    out_dir: Path
    learned_paths: dict = dataclasses.field(default_factory=dict)
    noise: Any = None         # hdca_mj.noise.Noise, or None
    label: str = ""           # prefixed to its progress lines (e.g. "r2")
    pictures: bool = True     # the PNGs beside NAME.md (False: the JSON and Markdown only)


def run_batches(batches: list[Batch], workers: int = 1, resume: bool = False,
                progress: Callable[[str], None] = lambda s: None, world: str | None = None,
                domain_path: str | None = None,
                engine: jobs.Engine | None = None) -> list[list[dict]]:
    """`run_experiments` for several batches (e.g. the realizations of an experiment) on
    one engine: every training and test run of every batch is a job of it, so batches run
    in parallel; each batch's results (one list per batch) are what `run_experiments` would
    give for it alone."""
    plans = []
    for b in batches:
        exps = [case for n in b.names
                for case in with_cases(load_experiment(n, world, domain_path))]
        given = {e.name: load_learned(b.learned_paths[e.name], e.domain)
                 for e in exps if e.name in b.learned_paths}
        plans.append((b, exps, given))
    n_jobs = sum(len(e.agents) * (len(e.seeds) * len(e.test_starts)
                                  + len(e.extra_seeds) * len(e.extra_starts))
                 for _, exps, _ in plans for e in exps)
    for b, exps, _ in plans:
        try:
            b.out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise OutputError(b.out_dir, e.strerror or str(e)) from None
        _check_space(b.out_dir, sum(len(e.agents) * (len(e.seeds) * len(e.test_starts)
                                                     + len(e.extra_seeds)
                                                     * len(e.extra_starts)) for e in exps),
                     resume)
    own = engine is None
    if own:
        engine = jobs.local_engine(jobs.worker_count(workers, n_jobs))
    runner = jobs.Dispatcher(engine)
    bar = Progress(0, progress, desc="test runs", lines=True)
    finishers = []
    with jobs.running(engine, own):
        for b, exps, given in plans:
            say = progress if not b.label else (lambda s, p=b.label: progress(f"{p}: {s}"))
            finishers.append(_schedule(exps, given, b.out_dir, b.noise, runner, bar, resume,
                                       say, world, domain_path, b.pictures))
        try:
            runner.drain()
        finally:
            bar.close()
    return [finish() for finish in finishers]


def _schedule(exps: list[Experiment], given: Mapping[str, dict], out_dir: Path, noise,
              runner: jobs.Dispatcher, bar: Progress, resume: bool,
              progress: Callable[[str], None], world, domain_path,
              pictures: bool = True) -> Callable[[], list]:
    """Submits one batch's trainings (each then submits its test runs) to `runner`; returns
    the function that, once the runner is drained, writes and gives the batch's results."""
    noise_dict = None if noise is None else noise.to_dict()
    trainings: dict[str, Any] = {}
    records: dict[str, dict[str, dict]] = {e.name: {} for e in exps}
    paths: dict[str, dict[str, dict]] = {e.name: {} for e in exps}

    def trained(learned, exp, coeff_path):
        learned = {**learned, "provenance": provenance.record(provenance.experiment_inputs(exp))}
        schemas.check("coefficients", learned, str(coeff_path))
        write_json_atomic(coeff_path, learned)
        trainings[exp.name] = learned
        start_tests(exp, learned)

    def start_tests(exp, learned):
        _report_training(exp, learned, progress)
        runs_dir = out_dir / f"{exp.name}.runs"
        runs_dir.mkdir(parents=True, exist_ok=True)
        todo, discarded = [], 0
        planned = testing.run_jobs(exp, learned, noise_dict)
        for job in planned:
            key = job.key
            path = runs_dir / f"{key}.json"
            rec = _reusable_run(path, job.config_hash) if resume and path.exists() else None
            # A run is reused only with every file it owns: its record and its path.
            trail = runs_dir / f"{key}.path.json"
            saved = _read_json(trail) if rec is not None and trail.exists() else None
            if rec is not None and isinstance(saved, dict):
                records[exp.name][key] = rec
                paths[exp.name][key] = saved
            else:
                discarded += resume and path.exists()
                todo.append(job)
        progress(f"{exp.name}: {len(todo)} test runs"
                 + (f" ({len(records[exp.name])} reused, {discarded} discarded: made with "
                    "other settings or unreadable)" if resume else ""))
        keys = {job.key for job in planned}
        others = sorted(p.name for p in runs_dir.glob("*.json")
                        if p.name.removesuffix(".json").removesuffix(".path") not in keys)
        if others:
            progress(f"{exp.name}: {len(others)} file(s) in {runs_dir} belong to runs not in "
                     f"this configuration (e.g. {others[0]}); left as they are, "
                     f"{exp.name}.json lists this configuration's runs only")

        def done(item, name=exp.name, runs_dir=runs_dir):
            key, rec, trail = item
            write_json_atomic(runs_dir / f"{key}.path.json", trail)
            write_json_atomic(runs_dir / f"{key}.json", rec)
            records[name][key] = rec
            paths[name][key] = trail
            bar.update()

        bar.add_total(len(todo))
        for job in todo:
            runner.submit(testing.run_job, job, done)

    for exp in exps:
        coeff_path = out_dir / f"{exp.name}.coefficients.json"
        if not resume:
            _say_replaced(exp, out_dir, coeff_path, noise, progress)
        if exp.name in given:
            trainings[exp.name] = given[exp.name]
            start_tests(exp, given[exp.name])
            continue
        if resume and coeff_path.exists():
            saved = _read_json(coeff_path)
            matches = (isinstance(saved, dict)
                       and saved.get("config_hash") == training_hash(exp, noise))
            if matches and (saved.get("content_hash") is None or content_problem(saved)):
                # Changed after training (or without the hash that would show it): the
                # config hash alone does not vouch for these coefficients.
                progress(f"{exp.name}: training in {coeff_path} discarded (its coefficients "
                         "do not match their content_hash, or it has none: changed after "
                         "training); training again")
            elif matches:
                learned = load_learned(coeff_path, exp.domain)
                progress(f"{exp.name}: training reused from {coeff_path}")
                trainings[exp.name] = learned
                start_tests(exp, learned)
                continue
            else:
                progress(f"{exp.name}: training in {coeff_path} discarded (made with other "
                         "settings or unreadable)")
        progress(f"{exp.name}: training ({exp.method}, learner {exp.learner})")
        args = (str(exp.path), world, domain_path) + (() if noise is None else (noise_dict,))
        runner.submit(training.train_job, args,
                      lambda learned, exp=exp, p=coeff_path: trained(learned, exp, p))

    def finish() -> list[dict]:
        return [_result(exp, trainings[exp.name], records[exp.name], out_dir, paths[exp.name],
                        noise_dict, pictures) for exp in exps]
    return finish


def _say_replaced(exp: Experiment, out_dir: Path, coeff_path: Path, noise,
                  progress: Callable[[str], None]) -> None:
    """Without --resume, results of the experiment already in the folder are replaced: one
    line says so, and whether they were made with other settings (their training's
    config_hash), so that a second configuration into one folder is never silent."""
    earlier = [p.name for p in (out_dir / f"{exp.name}.json", coeff_path,
                                out_dir / f"{exp.name}.runs") if p.exists()]
    if not earlier:
        return
    saved = _read_json(coeff_path) if coeff_path.is_file() else None
    same = isinstance(saved, dict) and saved.get("config_hash") == training_hash(exp, noise)
    progress(f"{exp.name}: replacing the results already in {out_dir} ({', '.join(earlier)}"
             f"{'' if same else ', made with other settings'}); --resume would reuse those "
             "made with the same settings")


def _report_training(exp: Experiment, learned: Mapping, progress) -> None:
    log = learned["training"]
    for r in log.get("runs", []):
        progress(f"{exp.name} training run {r['run']}: {r['status']}, {r['completion_time_s']}"
                 f" s, {rollout.redundancy_text(r)}"
                 f"{' (criterion met)' if r['criterion_met'] else ''}")
    if exp.method == "hebbian":
        progress(f"{exp.name}: route {log.get('route_time_s')} s, "
                 f"{log.get('coactive_steps')} co-active steps")
