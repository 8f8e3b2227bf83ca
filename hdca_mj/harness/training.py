"""Training (paper, section 5): an experiment's learner learns its coefficients.

`train` runs the experiment's training (a Hebbian route drive, or BI / HBI training runs until
the criterion is met) and gives the learned-coefficients dict with its log;
`training_hash` and `learned_hash` fingerprint what determines the coefficients and the
coefficients themselves. `learned_per_agent` gives each agent kind its coefficients,
training a kind that needs them by the experiment that defines it (`defining_experiment`).
"""
from __future__ import annotations

from typing import Any, Callable, Mapping

from hdca_mj import rollout
from hdca_mj.agent.domain import Domain, DomainError
from hdca_mj.agent.hebbian_route import HebbianRouteTrainer
from hdca_mj.agent import stability
from hdca_mj.agent.learning import (bi_criterion_met, bi_update, content_hash, graded_links,
                                    hbi_criterion_met, learned_dict)
from hdca_mj.harness.fingerprint import code_version, digest, world_version
from hdca_mj.harness.spec import Experiment, available_experiments, jsonable, load_experiment
from hdca_mj.outputs.report import section_label
from hdca_mj.util.resources import data_dir


def training_hash(exp: Experiment, noise=None) -> str:
    """The hash of everything that determines an experiment's learned coefficients (`noise`:
    a realization's `hdca_mj.noise.Noise`; None, no noise, hashes as before)."""
    return digest("training", exp.domain.fingerprint, world_version(exp.world), code_version(),
                  exp.method, exp.learner, jsonable(exp.train_start),
                  [jsonable(p) for p in exp.route or []], exp.max_training_runs,
                  exp.time_limit,
                  *([exp.demonstrator, [jsonable(s) for s in exp.demonstration_starts]]
                    if exp.demonstrator else []),
                  *([noise.to_dict(), noise.fingerprint()] if noise is not None else []))


def learned_hash(learned: Mapping) -> str:
    """The hash of the learned coefficients themselves (what a test run uses of them; the
    file's `content_hash`, `learning.content_hash`)."""
    return content_hash(learned)


def train(exp: Experiment, progress: Callable[[str], None] = lambda s: None,
          noise=None) -> dict:
    """Runs the experiment's training; returns the learned-coefficients dict (with log).

    `noise` (`hdca_mj.noise.Noise`; None: none): one realization of the training, training
    run i (from 1) drawing its noise from (realization, heading seed 0, training start, i);
    the Hebbian route drive is run 1."""
    domain = exp.domain
    c1 = domain.param("learning", "c1")
    gamma = domain.param("learning", "gamma")
    coefficients = domain.coefficients.copy()
    log: dict[str, Any] = {"method": exp.method, "start": jsonable(exp.train_start),
                           "runs": []}
    graded = None
    if exp.demonstrator is not None:       # the graded_ground extension, learned first
        graded = demonstrate_graded(exp, progress, log)
        coefficients.graded = graded.copy()    # the learner's own runs use them
    if exp.method == "hebbian":
        dt = domain.param("cognition", "dt")
        if noise is None:
            env = rollout.make_env(exp.train_start, 1, exp.time_limit, control_timestep=dt,
                                   world=exp.world)
        else:
            env, sensors, wheels = rollout.noisy_env(exp.train_start, 0.0, noise, 0, 1,
                                                     exp.time_limit, dt, exp.world)
        trainer = HebbianRouteTrainer(domain, env.physics.world_map(), _route_points(exp, env),
                                      c1)
        if noise is None:
            outcome = rollout.rollout(env, [trainer])
        else:
            from hdca_mj import noise as noise_module
            outcome = rollout.rollout(env, [noise_module.wrap(trainer, noise, sensors, wheels)])
        if outcome["timeout"]:
            raise RuntimeError(f"{exp.name}: the Hebbian training route did not end within "
                               f"{exp.time_limit} s")
        coefficients.sigma = trainer.sigma
        log["route_time_s"] = round(trainer.time, 3)
        log["coactive_steps"] = trainer.coactive_steps
        log["stopped"] = "end of route"
        progress(f"hebbian route: {trainer.time:.1f} s, {trainer.coactive_steps} co-active steps")
        return learned_dict(domain, coefficients, ["hebbian"], log, training_hash(exp, noise),
                            graded)

    hbi = exp.method == "hbi"
    rules = domain.agent(exp.learner).learning
    hebbian = hbi and "hebbian" in rules
    previous_time = None
    for i in range(exp.max_training_runs):
        result, agent = rollout.run_errands(
            domain, exp.learner, exp.train_start, time_limit=exp.time_limit,
            hebbian_c1=c1 if hebbian else None, coefficients=coefficients.copy(),
            world=exp.world, **({} if noise is None else {"noise": noise, "run": i + 1}))
        rec = result.record
        t = rec["completion_time_s"]
        if hebbian:
            coefficients.sigma = agent.coefficients.sigma.copy()
        counts = rec["redundant_tasks"]
        met = (hbi_criterion_met(counts, t, previous_time) if hbi
               else bi_criterion_met(counts))
        log["runs"].append({"run": i + 1, "status": rec["status"], "completion_time_s": t,
                            "redundant_count": rec["redundant_count"],
                            "redundant_by_set": rec["redundant_by_set"],
                            "pen_tasks": rec["redundant_count"],   # deprecated alias
                            "sequence": rec["sequence"], "criterion_met": met})
        progress(f"{exp.method} training run {i + 1}: {rec['status']}, {t} s, "
                 f"{rollout.redundancy_text(rec)}{' (criterion met)' if met else ''}")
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
    return learned_dict(domain, coefficients, learning, log, training_hash(exp, noise), graded)


def demonstrate_graded(exp: Experiment, progress: Callable[[str], None] = lambda s: None,
                       log: dict | None = None):
    """The graded_ground extension's training: one run of the demonstrator from each
    demonstration start, its deliberations adding to the graded ground links
    (`learning.graded_update`), summed over the runs. Returns the links (T, T)."""
    import numpy as np
    n = len(exp.domain.tasks)
    products, post_sum, pre_sum, count = np.zeros((n, n)), np.zeros(n), np.zeros(n), 0
    runs = []
    for s in exp.demonstration_starts:
        result, agent = rollout.run_errands(exp.domain, exp.demonstrator, s,
                                            time_limit=exp.time_limit, world=exp.world,
                                            graded_learning=True)
        products += agent.graded_links
        post_sum += agent.graded_post_sum
        pre_sum += agent.graded_pre_sum
        count += agent.graded_count
        rec = result.record
        runs.append({"start": jsonable(s), "status": rec["status"],
                     "completion_time_s": rec["completion_time_s"],
                     "sequence": rec["sequence"]})
        progress(f"graded demonstration by {exp.demonstrator} from {jsonable(s)}: "
                 f"{rec['status']}, {' '.join(rec['sequence'])}")
    links = graded_links(products, post_sum, pre_sum, count,
                         exp.domain.param("graded_ground", "learning_scale"))
    coefficients = exp.domain.coefficients.copy()
    coefficients.graded = links
    problem = stability.check(coefficients, exp.domain.param("cognition", "dt"),
                              exp.domain.tasks, exp.domain.desires,
                              exp.domain.param("cognition", "ground_boost"))
    if problem:
        raise RuntimeError(f"{exp.name}: the learned graded ground links: {problem}")
    if log is not None:
        log["demonstrations"] = {"agent": exp.demonstrator, "runs": runs,
                                 "n_runs": len(runs), "choices": count}
    return links


def _route_points(exp: Experiment, env) -> list:
    xy = env.physics.world_map()["intersections"]
    return [xy[p] if isinstance(p, str) else p for p in exp.route]


def train_job(args) -> dict:
    """A training in a worker process or inline: (experiment file, world, domain path[,
    noise: a realization's `Noise.to_dict()`]) in, the learned-coefficients dict out."""
    args = args if isinstance(args, tuple) else (args, None, None)
    path, world, domain_path = args[:3]
    from hdca_mj.noise import Noise
    noise = Noise.from_dict(args[3]) if len(args) > 3 else None
    return train(load_experiment(path, world, domain_path), noise=noise)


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
                      progress: Callable[[str], None] = print,
                      experiment: str | None = None) -> list[Mapping | None]:
    """The learned coefficients each of `kinds` runs with (None for kinds that learn nothing).

    A kind that learns and is given no coefficients (`learned` None) is trained first by
    `experiment` (a name or file, whose learner must be that kind) or, without one, by the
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
                exp = (load_experiment(experiment) if experiment is not None
                       else defining_experiment(kind, domain))
                if exp.learner != kind:
                    raise DomainError(f"--train {experiment}: its learner is {exp.learner}, "
                                      f"not {kind}; valid choices are an experiment whose "
                                      f"learner is {kind}")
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
