"""A day of requests for 1-3 couriers (issue 26): requests served, mean and worst wait.

Each case is one team of couriers of one agent kind sharing the office while the requests of
an experiment file's `[[events]]` arrive (default: experiments/requests.toml's day, 20
requests over 10 minutes at the five targets). Courier k of case i starts at the
experiment's test start (i + k) mod S, facing east; every courier perceives every request
(assets/requests.toml `[perception] range`). The couriers see and avoid each other
(`rollout.run_together`) but share no commitments: two may go for the same request
(`contested`: requests another courier was on the target's task for between the arrival and
the service), and the task serves each request once. A finished courier parks at its start
(the domain's `[traffic] park_when_finished`) until a request brings it back; a lone one
waits where it is.

    python -m hdca_mj.studies.requests --out DIR [--couriers 1 2 3] [--agents AR ANR]
        [--workers N]

writes DIR/requests_study.json (every case's records and summary) and
DIR/requests_study.md (one row per agent kind and courier count).
"""
from __future__ import annotations

import argparse
import concurrent.futures
import multiprocessing
import sys
from pathlib import Path
from typing import Any, Sequence

from hdca_mj import request_records, rollout
from hdca_mj.util.atomic import write_json_atomic, write_text_atomic


def cases(starts: Sequence[Any], kinds: Sequence[str], couriers: Sequence[int]) -> list[dict]:
    """Every (kind, couriers, case) to run: each case's per-courier starts."""
    out = []
    for kind in kinds:
        for n in couriers:
            for i in range(len(starts)):
                out.append({"agent": kind, "couriers": n,
                            "starts": [starts[(i + k) % len(starts)] for k in range(n)]})
    return out


def run_case(args) -> dict:
    """One team's day (picklable for a process pool): its records' request table, each
    courier's status, and the team's summary."""
    case, experiment = args
    from hdca_mj.harness.spec import load_experiment
    exp = load_experiment(experiment)
    events = [e.to_dict() for e in exp.events]
    n = case["couriers"]
    start = case["starts"][0] if n == 1 else [rollout.start_value(s) for s in case["starts"]]
    results = rollout.run_together(exp.domain, [case["agent"]] * n, start,
                                   time_limit=exp.time_limit, world=exp.world, events=events)
    records = [r.record for r in results]
    requests = records[0]["requests"]
    return {**case, "status": [r["status"] for r in records],
            "reasons": [r["reason"] for r in records],
            "courier_contact_steps": [r.get("courier_contact_steps", 0) for r in records],
            "served_by_courier": [sum(q["served_by"] == k for q in requests)
                                  for k in range(n)],
            "summary": request_records.summary(requests), "requests": requests}


def table(rows: Sequence[dict]) -> list[dict]:
    """Per (agent, couriers): cases, cases with every request served, requests, served,
    mean and worst wait (s) over all their served requests, contested requests, failed
    runs (a courier's run failed: a contact)."""
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["agent"], r["couriers"]), []).append(r)
    out = []
    for (agent, n), rs in groups.items():
        s = request_records.summary([q for r in rs for q in r["requests"]])
        out.append({"agent": agent, "couriers": n, "cases": len(rs),
                    "all_served": sum(r["summary"]["served"] == r["summary"]["requests"]
                                      for r in rs),
                    **s, "failed": sum("failed" in r["status"] for r in rs)})
    return out


def markdown(summary: Sequence[dict], command: str) -> str:
    lines = ["| agent | couriers | cases | all served | requests | served | mean wait (s) | "
             "worst wait (s) | contested | failed |", "|---|---|---|---|---|---|---|---|---|---|"]
    for s in summary:
        def f(v):
            return "-" if v is None else f"{v:.1f}"
        lines.append(f"| {s['agent']} | {s['couriers']} | {s['cases']} | {s['all_served']} | "
                     f"{s['requests']} | {s['served']} | {f(s['mean_wait_s'])} | "
                     f"{f(s['worst_wait_s'])} | {s['contested']} | {s['failed']} |")
    return "\n".join(lines) + f"\n\nMeasured by `{command}`.\n"


def study(experiment: str = "requests", kinds: Sequence[str] = ("AR", "ANR"),
          couriers: Sequence[int] = (1, 2, 3), workers: int = 1) -> tuple[list, list]:
    """Runs every case (serially, or on `workers` spawned processes: the same results, in
    case order). Returns (rows, summary table)."""
    from hdca_mj.harness.spec import load_experiment
    exp = load_experiment(experiment)
    if not any(e.to_dict().get("type") == "requests" for e in exp.events):
        raise ValueError(f"{experiment}: declares no requests ([[events]] of type requests)")
    todo = [(c, experiment) for c in cases(exp.test_starts, kinds, couriers)]
    if workers > 1:
        with concurrent.futures.ProcessPoolExecutor(
                workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            rows = list(pool.map(run_case, todo))
    else:
        rows = [run_case(t) for t in todo]
    return rows, table(rows)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m hdca_mj.studies.requests",
                                description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    p.add_argument("--experiment", default="requests")
    p.add_argument("--couriers", type=int, nargs="+", default=[1, 2, 3], choices=[1, 2, 3])
    p.add_argument("--agents", nargs="+", default=["AR", "ANR"])
    p.add_argument("--workers", type=int, default=1)
    a = p.parse_args(argv)
    try:
        rows, summary = study(a.experiment, a.agents, a.couriers, max(1, a.workers))
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    command = "python -m hdca_mj.studies.requests " + " ".join(argv or sys.argv[1:])
    write_json_atomic(out / "requests_study.json", {"command": command, "summary": summary,
                                                    "cases": rows})
    text = markdown(summary, command)
    write_text_atomic(out / "requests_study.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
