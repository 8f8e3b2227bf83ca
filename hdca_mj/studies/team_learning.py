"""Multi-courier learning, measured: HBI training of AL in a team, and whether its
coefficients carry over (docs/guide/team.md; `python -m hdca_mj.studies.team_learning`).

Team HBI is section 5.3's HBI training with the team's demonstrations: every training run is
one team run of AL couriers sharing the office's errands (team beliefs, communication on),
each learning Hebbian links at every tick (eq. 4, experiments/hbi.toml's c1) from the same
coefficients; after the run the team's Hebbian increments are summed into the shared
coefficients, and, unless the HBI criterion holds for the team (exactly one task of each
redundancy set served by the team, and the makespan no shorter than the run before), BI
learning (eq. 6) strengthens the redundant links. Then the team-trained coefficients and
the lone-trained ones (`hdca train hbi`) are each tested: AL alone from the 16
intersections (section 5.3's test), and teams of two AL from seeded random start sets.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from hdca_mj import rollout, teams
from hdca_mj.agent.learning import bi_update, coefficients_for, hbi_criterion_met
from hdca_mj.harness import provenance, training
from hdca_mj.harness.spec import load_experiment
from hdca_mj.util.atomic import write_json_atomic, write_text_atomic

# The team's training starts: section 5.3's [0, 4] and the intersection farthest from it
# (the office's north-east corner, [18, 18]), so the two couriers' demonstrations differ.
TRAIN_STARTS = ("0,4", "18,18")


def _set_counts(record: dict, domain) -> list[int]:
    """Per redundancy set, the set's tasks the team served (every courier's sequence)."""
    done = [t for seq in record["sequences"] for t in seq]
    return [sum(domain.tasks[a] in done for a in members)
            for members in domain.redundancy_sets]


def train_team(max_runs: int = 40, starts=TRAIN_STARTS, time_limit: float = 150.0,
               progress=print):
    """Team HBI training; returns (coefficients, log)."""
    exp = load_experiment("hbi")
    domain = exp.domain
    c1, gamma = domain.param("learning", "c1"), domain.param("learning", "gamma")
    coefficients = domain.coefficients.copy()
    log, previous = [], None
    for i in range(max_runs):
        agents: list = []
        record, _ = teams.run_team(domain, "AL", list(starts), communication=True,
                                   time_limit=time_limit, coefficients=coefficients,
                                   hebbian_c1=c1, agents_out=agents)
        base = coefficients.sigma.copy()
        coefficients.sigma = base + sum(a.coefficients.sigma - base for a in agents)
        counts = _set_counts(record, domain)
        t = record["makespan_s"]
        met = hbi_criterion_met(counts, t, previous)
        log.append({"run": i + 1, "status": record["status"], "makespan_s": t,
                    "set_counts": counts, "sequences": record["sequences"],
                    "criterion_met": met})
        progress(f"team HBI run {i + 1}: {record['status']}, {t} s, sets {counts}"
                 f"{' (criterion met)' if met else ''}")
        if met:
            break
        bi_update(coefficients, gamma)
        previous = t if t is not None else time_limit
    return coefficients, log, domain


def _lone_tests(domain, coefficients) -> dict:
    runs = [rollout.run_errands(domain, "AL", s, coefficients=coefficients,
                                time_limit=150.0)[0].record
            for s in domain_intersections()]
    times = [r["completion_time_s"] for r in runs if r["completion_time_s"] is not None]
    return {"runs": len(runs), "completed": sum(r["status"] == "completed" for r in runs),
            "exactly_one_pen": sum(r["redundant_count"] == 1 for r in runs),
            "mean_completion_s": round(statistics.fmean(times), 3) if times else None}


def _team_tests(domain, coefficients, sets: int) -> dict:
    recs = [teams.run_team(domain, "AL", teams.random_starts(2, s), communication=True,
                           time_limit=150.0, coefficients=coefficients)[0]
            for s in range(sets)]
    spans = [r["makespan_s"] for r in recs if r["makespan_s"] is not None]
    return {"runs": len(recs), "completed": sum(r["status"] == "completed" for r in recs),
            "mean_makespan_s": round(statistics.fmean(spans), 3) if spans else None,
            "served_twice_by_one": sum(r["served_twice_by_one"] for r in recs),
            "tasks_done_twice": sum(r["tasks_done_twice"] for r in recs)}


def domain_intersections() -> list[str]:
    from hdca_mj.suite.world import load_world
    return list(load_world("office").intersections)


def run(out: Path, sets: int = 8, progress=print) -> dict:
    t0 = time.perf_counter()
    team_coefficients, log, domain = train_team(progress=progress)
    exp = load_experiment("hbi")
    learned = training.train(exp)
    lone = coefficients_for(domain, domain.agent("AL"), learned)
    result = {"training": {"starts": list(TRAIN_STARTS), "runs": log,
                           "lone_runs": learned["training"]["n_runs"],
                           "stopped": ("criterion met" if log and log[-1]["criterion_met"]
                                       else "max_runs")},
              "links": {"team": _links(team_coefficients, domain),
                        "lone": _links(lone, domain)}}
    for name, c in (("team", team_coefficients), ("lone", lone)):
        progress(f"testing the {name}-trained coefficients")
        result[f"{name}_trained"] = {"alone": _lone_tests(domain, c),
                                     "team_of_two": _team_tests(domain, c, sets)}
    result["wall_s"] = round(time.perf_counter() - t0, 1)
    result["provenance"] = provenance.record({"experiment hbi": exp.path,
                                              "domain": domain.path})
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "team_learning.json", result)
    write_text_atomic(out / "team_learning.md", markdown(result))
    return result


def _links(c, domain) -> dict:
    sc, ao = domain.tasks.index("GetPensFromSC"), domain.tasks.index("GetPensFromAO")
    return {"belief_SC_on_AO": round(float(c.belief[ao, sc]), 5),
            "belief_AO_on_SC": round(float(c.belief[sc, ao]), 5),
            "sigma_mean": round(float(c.sigma.mean()), 5)}


def markdown(r: dict) -> str:
    lines = ["| coefficients | training runs | alone: exactly one pen task | alone: mean "
             "completion (s) | two AL: mean makespan (s) | two AL: served twice by one | "
             "two AL: done twice |", "|---|---|---|---|---|---|---|"]
    for name in ("team", "lone"):
        a, t = r[f"{name}_trained"]["alone"], r[f"{name}_trained"]["team_of_two"]
        runs = (len(r["training"]["runs"]) if name == "team"
                else r["training"]["lone_runs"])
        lines.append(f"| {name}-trained | {runs} | {a['exactly_one_pen']}/{a['runs']} | "
                     f"{a['mean_completion_s']} | {t['mean_makespan_s']} | "
                     f"{t['served_twice_by_one']} | {t['tasks_done_twice']} |")
    lines += ["", f"Redundant links: {json.dumps(r['links'])}", "",
              f"Wall time {r['wall_s']} s.", "",
              provenance.markdown_footer(r["provenance"])]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--sets", type=int, default=8)
    args = ap.parse_args()
    run(Path(args.out), args.sets)
