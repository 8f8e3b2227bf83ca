"""Claims as data: an experiment file's `[[claims]]`, checked against its measured runs.

Each claim names an agent of the experiment, a predicate from the small set below, and
optionally a threshold (`min`, `max`); without one it is reported, not checked. Checking
returns per claim: id, section, claim, paper (the paper's figure), ours (the measured figure),
holds (True / False, None where reported), and the numbers behind `ours` (`count`, `of`, or
`value`). Counts are over every (start, seed) pair of the experiment's test runs (`starts =
"extra"`: its extra starts, and such a claim is left out of an experiment without them); with more than one seed, `ours` also gives seed 0's count
(the paper's one heading per start).

Predicates counted over the agent's runs (threshold: the fraction of runs, in [0, 1]):
  completed            the run completed its errands without touching the office or timing
                       out (agent "*": every agent's runs)
  redundant_count      the run did exactly `value` tasks of the domain's redundancy sets,
                       over all sets (`pen_tasks`: its deprecated name)
  each_set             the run did exactly `value` tasks of each redundancy set of the
                       domain (`[redundancy] sets`)
  does                 the sequence contains every task of `tasks` and none of `without`
  next_tasks           the tasks at `position`.. of the sequence are `tasks` (in that order,
                       or in any order with `any_order = true`)
  interrupted          (worlds with events) of the runs that perceived an event stopping
                       their task (a refusal, a block on their route; others are not
                       counted), those where each such event is an interruption followed at
                       the same control tick by a deliberated transition with that cause
                       (agent "*": every agent's); with requests over time also each
                       request that interrupted (`request interrupted`), by a deliberated
                       transition with cause request:TARGET
  requests_served      (requests over time) the run served every request (agent "*": every
                       agent's)
Pairwise, against `other`'s run from the same start and seed (threshold: the fraction):
  faster_than          completes strictly earlier than `other`
  slower_than          completes strictly later than `other`
  same_sequence_as     does the same task sequence as `other`
  behind_by_less_than  of the runs with `other`'s sequence in which the agent finishes after
                       `other`, the fraction less than `seconds` behind (runs where it is not
                       behind are not counted)
  same_start_as        the first tasks are `tasks`, for both agents, completed at the same
                       times (within one control step, the domain's cognition.dt)
Values (threshold: the value itself):
  mean_ratio           mean completion time of the agent over that of `other`
  training_runs        the number of training runs (agent: the experiment's learner); a
                       threshold also needs training to have stopped on its criterion
  mean_wait            (requests over time) the mean wait (s, arrival to service) over every
                       served request of the agent's runs
  worst_wait           (requests over time) the longest wait (s) of a served request of the
                       agent's runs; a request not served fails a thresholded claim
"""
from __future__ import annotations

from typing import Any, Literal, Mapping

import numpy as np
from pydantic import Field

from hdca_mj.util.schema import Strict

RUN_PREDICATES = ("completed", "redundant_count", "each_set", "does", "next_tasks", "interrupted",
                  "requests_served")
PAIR_PREDICATES = ("faster_than", "slower_than", "same_sequence_as", "behind_by_less_than",
                   "same_start_as")
VALUE_PREDICATES = ("mean_ratio", "training_runs", "mean_wait", "worst_wait")
PREDICATES = RUN_PREDICATES + PAIR_PREDICATES + VALUE_PREDICATES
# Deprecated predicate names that still load (one line of warning): old name -> new name.
PREDICATE_ALIASES = {"pen_tasks": "redundant_count"}


class ClaimSpec(Strict):
    """One `[[claims]]` table of an experiment file."""

    id: str
    claim: str
    paper: str = "-"
    section: str | None = None      # default: the experiment's
    agent: str
    predicate: Literal[PREDICATES]  # type: ignore[valid-type]
    other: str | None = None
    tasks: list[str] = Field(default_factory=list)
    without: list[str] = Field(default_factory=list)
    value: int | None = None
    position: int = Field(0, ge=0)
    any_order: bool = False
    seconds: float | None = Field(None, gt=0, allow_inf_nan=False)
    starts: Literal["test", "extra"] = "test"
    min: float | None = Field(None, allow_inf_nan=False)
    max: float | None = Field(None, allow_inf_nan=False)


def validate(specs: list[ClaimSpec], agents: tuple[str, ...], learner: str,
             tasks: tuple[str, ...], has_extra: bool, source: str) -> None:
    """Checks what the schema cannot: agents, tasks and the parameters each predicate
    needs. Raises ValueError('SOURCE: claims[i].FIELD: problem')."""
    seen = set()
    for i, c in enumerate(specs):
        where = f"{source}: claims[{i}]"
        if c.id in seen:
            raise ValueError(f"{where}.id: {c.id!r} appears twice: each claim id once")
        seen.add(c.id)
        valid = agents + (("*",) if c.predicate in ("completed", "interrupted",
                                                    "requests_served") else ())
        if c.predicate == "training_runs":
            if c.agent != learner:
                raise ValueError(f"{where}.agent: {c.agent!r}: training_runs is the "
                                 f"learner's; valid choice is {learner}")
        elif c.agent not in valid:
            raise ValueError(f"{where}.agent: {c.agent!r}: valid choices are {', '.join(valid)}")
        needs_other = c.predicate in PAIR_PREDICATES or c.predicate == "mean_ratio"
        if needs_other and c.other not in agents:
            raise ValueError(f"{where}.other: {c.other!r}: {c.predicate} compares with another "
                             f"agent; valid choices are {', '.join(agents)}")
        if not needs_other and c.other is not None:
            raise ValueError(f"{where}.other: {c.predicate} compares with no other agent")
        for name in ("tasks", "without"):
            for t in getattr(c, name):
                if t not in tasks:
                    raise ValueError(f"{where}.{name}: {t!r}: valid choices are "
                                     f"{', '.join(tasks)}")
        if c.predicate in ("does", "next_tasks", "same_start_as") and not c.tasks:
            raise ValueError(f"{where}.tasks: {c.predicate} needs a list of tasks")
        if c.predicate in ("redundant_count", "each_set") and c.value is None:
            raise ValueError(f"{where}.value: {c.predicate} needs the count (a whole number)")
        if c.predicate == "behind_by_less_than" and c.seconds is None:
            raise ValueError(f"{where}.seconds: behind_by_less_than needs seconds > 0")
        if c.predicate not in VALUE_PREDICATES:
            for b in ("min", "max"):
                v = getattr(c, b)
                if v is not None and not 0 <= v <= 1:
                    raise ValueError(f"{where}.{b}: {v}: a fraction of runs, in [0, 1]")
        if c.min is not None and c.max is not None and c.min > c.max:
            raise ValueError(f"{where}: min {c.min} > max {c.max}")


def interruptions_deliberated(r: Mapping) -> bool | None:
    """Whether every interrupting event the run perceived (`perceived` entries with
    `interrupted`) is followed, at the same time, by a deliberated transition whose cause
    names it (refused:TARGET:REASON, blocked:HALLWAY); None if there was none."""
    events = [e for e in r.get("perceived", []) if e.get("interrupted")]
    asked = [e for e in r.get("request_perceptions", []) if e["event"] == "request interrupted"]
    if not events and not asked:
        return None
    for e in asked:
        if not any(t["time"] == e["time"] and t["deliberated"]
                   and t["cause"] == f"request:{e['target']}" for t in r["transitions"]):
            return False
    for e in events:
        cause = (f"refused:{e['target']}:{e['reason']}" if e["event"] == "refused"
                 else "blocked:")
        if not any(t["time"] == e["time"] and t["deliberated"] and t["cause"].startswith(cause)
                   and (e["event"] == "refused" or e["hallway"] in t["cause"])
                   for t in r["transitions"]):
            return False
    return True


def _key(r: Mapping) -> Any:
    return (str(r["start"]), r.get("seed", 0))


def _time(r: Mapping) -> float:
    t = r["completion_time_s"]
    return t if t is not None and r["status"] == "completed" else np.inf


def _in_order(seq: list[str], c: ClaimSpec) -> bool:
    part = seq[c.position:c.position + len(c.tasks)]
    return sorted(part) == sorted(c.tasks) if c.any_order else part == c.tasks


def _run_holds(c: ClaimSpec, r: Mapping, o: Mapping | None, tolerance: float) -> bool | None:
    """Whether one run (with `other`'s run `o`) satisfies the predicate; None: not counted."""
    seq = r["sequence"]
    p = c.predicate
    if p == "completed":
        return r["status"] == "completed"
    if p == "redundant_count":
        return r.get("redundant_count", r.get("pen_tasks")) == c.value
    if p == "each_set":
        return all(n == c.value for n in r["redundant_tasks"])
    if p == "interrupted":
        return interruptions_deliberated(r)
    if p == "requests_served":
        if "requests" not in r:
            return None
        return all(q["service_s"] is not None for q in r["requests"])
    if p == "does":
        return all(t in seq for t in c.tasks) and not any(t in seq for t in c.without)
    if p == "next_tasks":
        return _in_order(seq, c)
    if p == "faster_than":
        return _time(r) < _time(o)
    if p == "slower_than":
        return _time(r) > _time(o)
    if p == "same_sequence_as":
        return seq == o["sequence"]
    if p == "behind_by_less_than":
        if seq != o["sequence"] or not _time(r) > _time(o):
            return None
        return _time(r) - _time(o) < c.seconds
    if p == "same_start_as":
        n = len(c.tasks)
        return (seq[:n] == c.tasks and o["sequence"][:n] == c.tasks
                and len(r["tasks"]) >= n and len(o["tasks"]) >= n
                and all(abs(a["time"] - b["time"]) <= tolerance
                        for a, b in zip(r["tasks"][:n], o["tasks"][:n])))
    raise AssertionError(p)


def _count(c: ClaimSpec, runs: list[dict], tolerance: float) -> tuple[int, int]:
    mine = [r for r in runs if c.agent == "*" or r["agent"] == c.agent]
    others = {_key(r): r for r in runs if r["agent"] == c.other}
    k = n = 0
    for r in mine:
        o = others.get(_key(r)) if c.other else None
        if c.other and o is None:
            continue
        v = _run_holds(c, r, o, tolerance)
        if v is None:
            continue
        n += 1
        k += bool(v)
    return k, n


def _within(c: ClaimSpec, x: float) -> bool | None:
    if c.min is None and c.max is None:
        return None
    return (c.min is None or x >= c.min - 1e-12) and (c.max is None or x <= c.max + 1e-12)


def _times(runs: list[dict], agent: str) -> np.ndarray:
    return np.array([_time(r) for r in runs if r["agent"] == agent])


def evaluate(c: ClaimSpec, result: Mapping, tolerance: float) -> dict:
    """One claim against an experiment result (its runs, extra runs and training log)."""
    runs = result["extra_runs" if c.starts == "extra" else "runs"]
    out = {"id": c.id, "section": c.section or result["section"], "claim": c.claim,
           "paper": c.paper, "agent": c.agent, "predicate": c.predicate,
           "min": c.min, "max": c.max}
    if c.predicate == "training_runs":
        training = result["training"]
        n = training.get("n_runs", len(training.get("runs", [])))
        holds = _within(c, n)
        if holds is not None:
            holds = holds and training.get("stopped") == "criterion met"
        return out | {"ours": f"{n} runs ({training.get('stopped')})", "value": n,
                      "holds": holds}
    if c.predicate == "mean_ratio":
        ta, tb = _times(runs, c.agent), _times(runs, c.other)
        a, b = float(ta.mean()), float(tb.mean())
        ratio = a / b
        ours = f"{a:.2f}/{b:.2f} = {ratio:.3f}"
        if len(ta) > 1 and len(tb) > 1 and np.isfinite(a + b):   # the spread of the times
            ours += f" (sd {ta.std(ddof=1):.2f}/{tb.std(ddof=1):.2f} s)"
        if not np.isfinite(ratio):     # a run that did not complete counts as infinitely slow
            # JSON has no infinity: the value is None and the claim, if thresholded, fails.
            return out | {"ours": ours + " (a run did not complete)", "value": None,
                          "holds": None if _within(c, 1.0) is None else False}
        return out | {"ours": ours, "value": round(ratio, 6), "holds": _within(c, ratio)}
    if c.predicate in ("mean_wait", "worst_wait"):
        return out | _wait(c, runs)
    k, n = _count(c, runs, tolerance)
    ours = f"{k}/{n}"
    seeds = sorted({r.get("seed", 0) for r in runs})
    if len(seeds) > 1:
        k0, n0 = _count(c, [r for r in runs if r.get("seed", 0) == seeds[0]], tolerance)
        ours += f" (seed {seeds[0]}: {k0}/{n0})"
    if c.predicate == "same_start_as":   # the times themselves, of the first pair
        mine = [r for r in runs if r["agent"] == c.agent]
        if mine:
            ours += "; " + ", ".join(f"{t['name']} {t['time']:.1f} s"
                                     for t in mine[0]["tasks"][:len(c.tasks)])
    holds = _within(c, k / n) if n else (None if _within(c, 0) is None else False)
    return out | {"ours": ours, "count": k, "of": n, "holds": holds}


def _wait(c: ClaimSpec, runs: list[dict]) -> dict:
    """The mean or worst wait (s) over the served requests of the agent's runs."""
    mine = [q for r in runs if r["agent"] == c.agent for q in r.get("requests", [])]
    waits = [q["wait_s"] for q in mine if q["wait_s"] is not None]
    left = len(mine) - len(waits)
    if not waits:
        return {"ours": "no request served", "value": None,
                "holds": None if _within(c, 0.0) is None else False}
    v = float(np.mean(waits)) if c.predicate == "mean_wait" else float(max(waits))
    ours = f"{v:.1f} s over {len(waits)} served requests" + (f" ({left} not served)"
                                                              if left else "")
    holds = _within(c, v)
    if holds is not None and left and c.predicate == "worst_wait":
        holds = False            # a request never served waited longer than any bound
    return {"ours": ours, "value": round(v, 6), "holds": holds}


def check(result: Mapping, specs: list[ClaimSpec], tolerance: float) -> list[dict]:
    """Every claim of `specs` against `result`. `tolerance` (s): one control step."""
    return [evaluate(c, result, tolerance) for c in specs]


SAFE = {"id": "safe", "claim": "every test run completes its errands without touching a "
        "wall or timing out", "paper": "(implicit)", "agent": "*", "predicate": "completed",
        "min": 1.0}


def with_default(specs: list[ClaimSpec], has_extra: bool = True) -> list[ClaimSpec]:
    """An experiment's claims (those on extra starts only if it has extra starts, so that an
    experiment built on another may drop them); one that declares none gets the safety claim
    alone."""
    return [c for c in specs if has_extra or c.starts != "extra"] or [ClaimSpec(**SAFE)]


# ------------------------------------------------------------------ figures (for sweeps)
def _figure(fid, claim, label, value, lo, hi, kind="count") -> dict:
    return {"id": fid, "claim": claim, "label": label, "value": value, "lo": lo, "hi": hi,
            "kind": kind}


def figures(result: Mapping) -> list[dict]:
    """The measured figure behind each checked claim of `result["claims"]`, with its band
    [lo, hi] in the figure's own unit (counts: the claim's fractions times the runs; None
    where the claim has no threshold): what a sweep plots against a parameter. Last, the
    number of claims that hold."""
    out = []
    for c in result["claims"]:
        has_band = c.get("min") is not None or c.get("max") is not None
        if "value" in c:
            kind = "ratio" if c["predicate"] == "mean_ratio" else "count"
            out.append(_figure(c["id"], c["id"], c["claim"], c["value"],
                               c["min"] if has_band else None, c["max"] if has_band else None,
                               kind))
        elif c.get("of"):
            n = c["of"]
            lo = (0.0 if c["min"] is None else c["min"]) * n if has_band else None
            hi = (1.0 if c["max"] is None else c["max"]) * n if has_band else None
            out.append(_figure(c["id"], c["id"], f"{c['claim']} (of {n})", c["count"], lo, hi))
    checked = [c for c in result["claims"] if c["holds"] is not None]
    out.append(_figure("claims_holding", "", f"claims holding (of {len(checked)})",
                       sum(bool(c["holds"]) for c in checked), len(checked), len(checked)))
    return out
