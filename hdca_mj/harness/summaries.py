"""Summaries: an experiment's result document from its test runs' records.

`experiment_result` gathers an experiment's training log, its runs in file order, the
per-agent summaries (`summarise`: completion times with their 95% interval, redundant-task
counts, what decided, what world events did) and the claims' verdicts (`claims.check`).
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from hdca_mj.agent.domain import Domain, load_domain
from hdca_mj.harness.spec import Experiment, jsonable, run_key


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
    return per_set[0] if per_set else record.get("redundant_count", record.get("pen_tasks"))


def _set_summary(rs: list[dict], seqs: list, ranked: list[str], i: int) -> dict:
    """Of redundancy set `i` (its tasks `ranked` by initial intention): runs doing exactly
    one of its tasks, all of them, and the preferred one (the highest initial intention)
    and no other."""
    count = [(r.get("redundant_tasks") or [r.get("redundant_count", r.get("pen_tasks"))])[i]
             for r in rs]
    preferred, others = ranked[0], ranked[1:]
    return {"exactly_one": sum(n == 1 for n in count),
            "all": sum(n == len(ranked) for n in count),
            "preferred_only": sum(preferred in s and not any(o in s for o in others)
                                  for s in seqs)}


def summarise(records: list[dict], agents: tuple[str, ...], domain: Domain | None = None) -> dict:
    """Per agent: runs, statuses, completion times; per redundancy set, by the domain's name
    for it (`redundancy`): runs doing exactly one of its tasks, all, and only the preferred
    one (highest initial intention); runs doing one task of every set."""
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
            "redundancy": {name: _set_summary(rs, seqs, ranked_set, i) for i, (name, ranked_set)
                           in enumerate(zip(domain.redundancy_set_names,
                                            redundant_sets(domain)))},
            "one_of_each_set": sum(all(n == 1 for n in r.get("redundant_tasks")
                                       or [r.get("redundant_count", r.get("pen_tasks"))])
                                   for r in rs),
            # Deprecated aliases (the first set's figures under the office's words), kept
            # for scripts that read them; CHANGELOG.md.
            "exactly_one_pen": sum(_first_set_count(r) == 1 for r in rs),
            "both_pens": sum(_first_set_count(r) == len(ranked) for r in rs) if ranked else 0,
            "ao_not_sc": sum((preferred in s and not any(o in s for o in others))
                             for s in seqs) if preferred else 0,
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
        if any("requests" in r for r in rs):           # requests over time
            from hdca_mj import request_records
            out[agent]["requests"] = request_records.summary(
                [q for r in rs for q in r.get("requests", [])])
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


def claim_tolerance(exp: Experiment) -> float:
    """'At the same time': within one control step (the domain's cognition.dt)."""
    return float(exp.domain.param("cognition", "dt")) * (1 + 1e-6)


def experiment_result(exp: Experiment, learned: Mapping, by_key: Mapping[str, dict]) -> dict:
    """An experiment's result (training log, runs, summaries, claims) from its learned
    coefficients and its test-run records by run key; writes nothing."""
    from hdca_mj.harness import claims
    order = lambda starts, seeds: [by_key[run_key(a, s, seed)] for a in exp.agents
                                   for s in starts for seed in seeds]
    records = order(exp.test_starts, exp.seeds)
    extra = order(exp.extra_starts, exp.extra_seeds)
    result = {
        "experiment": exp.name, "section": exp.section, "description": exp.description,
        "variant": exp.variant,
        "method": exp.method, "learner": exp.learner, "agents": list(exp.agents),
        "train_start": jsonable(exp.train_start),
        "test_starts": [jsonable(s) for s in exp.test_starts],
        "seeds": list(exp.seeds),
        "training": learned["training"],
        **({"case": exp.case} if exp.case else {}),
        **({"events": [e.to_dict() for e in exp.events]} if exp.events else {}),
        "summary": summarise(records, exp.agents, exp.domain),
        "redundant_sets": redundant_sets(exp.domain),
        "redundant_set_names": list(exp.domain.redundancy_set_names),
        "abbreviations": dict(exp.domain.abbreviations),
        "runs": records,
    }
    if extra:
        result["extra_starts"] = [jsonable(s) for s in exp.extra_starts]
        result["extra_seeds"] = list(exp.extra_seeds)
        result["extra_summary"] = summarise(extra, exp.agents, exp.domain)
        result["extra_runs"] = extra
    result["claims"] = claims.check(result, list(exp.claims), claim_tolerance(exp))
    return result
