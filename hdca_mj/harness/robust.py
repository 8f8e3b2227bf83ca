"""Realizations: experiments repeated under seeded noise, and what holds across them.

`run_realizations` runs N realizations of experiments (`hdca_mj.noise.Noise(level, K)`, K = 1
.. N: training and test runs repeated in each) on one job engine, each a full experiment
result under OUT/realizations/rK/ (the deterministic outputs in OUT are left alone), and
writes the robust summary OUT/robust.json and OUT/robust.md (`robust_summary`):

  * every thresholded claim as the share of realizations in which it holds, with its 95%
    Wilson score interval (`scipy.stats.binomtest(k, n).proportion_ci(method="wilson")`);
    a claim HOLDS ROBUSTLY when that interval's lower bound is at least 0.5 (ROBUST_RULE):
    it holds in a majority of realizations at 95% confidence. With N realizations that needs
    N >= 4 (all holding; 4/4 gives 0.51); N = 5 also needs all five, N = 10 nine or more
    (8/10 gives 0.49).
  * every figure behind a claim (a mean ratio, the training runs, a count of runs), each
    agent's mean completion time and completed runs, and the training runs, as the mean over
    realizations with its 95% interval (Student's t).

Nothing in robust.json depends on the engine, the schedule or the time: the same command
gives the same file, serial or parallel.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from hdca_mj.harness import jobs
from hdca_mj.harness.run import Batch, run_batches
from hdca_mj.noise import Noise, levels
from hdca_mj.util.atomic import write_json_atomic, write_text_atomic

ROBUST_LOWER_BOUND = 0.5
ROBUST_RULE = ("a thresholded claim holds robustly when the lower bound of the 95% Wilson "
               "score interval of the share of realizations in which it holds is at least "
               f"{ROBUST_LOWER_BOUND}")
INTERVAL = "Wilson score, 95% (scipy.stats.binomtest(k, n).proportion_ci(method='wilson'))"
FIGURE_INTERVAL = "mean over realizations, 95% Student's t interval (scipy.stats.t)"


def realization_dir(out_dir: Path, k: int) -> Path:
    return Path(out_dir) / "realizations" / f"r{k}"


def share_interval(k: int, n: int) -> list[float]:
    """The 95% Wilson score interval of k successes in n."""
    from scipy.stats import binomtest
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return [round(float(ci.low), 4), round(float(ci.high), 4)]


def mean_interval(values: Sequence[float | None], digits: int = 4) -> dict:
    """Mean, 95% t interval, and the values (None values, e.g. no completed run, are left
    out of the mean and counted as `missing`)."""
    from scipy import stats
    xs = [float(v) for v in values if v is not None and np.isfinite(v)]
    out: dict[str, Any] = {"values": [None if v is None else round(float(v), digits)
                                      for v in values],
                           "mean": round(float(np.mean(xs)), digits) if xs else None,
                           "ci95": None}
    if len(xs) >= 2:
        x = np.asarray(xs)
        sem = float(stats.sem(x))
        if sem == 0:
            out["ci95"] = [round(float(x[0]), digits)] * 2
        else:
            lo, hi = stats.t.interval(0.95, len(x) - 1, loc=float(x.mean()), scale=sem)
            out["ci95"] = [round(float(lo), digits), round(float(hi), digits)]
    missing = sum(v is None or not np.isfinite(v) for v in values)
    if missing:
        out["missing"] = missing
    return out


def _claim_figure(c: Mapping) -> float | None:
    if "value" in c:
        return c["value"]
    if "count" in c:
        return c["count"]
    return None


def robust_experiment(results: list[dict]) -> dict:
    """One experiment over its realizations (`results`: its result in each, in order)."""
    n = len(results)
    first = results[0]
    claims = []
    for i, c0 in enumerate(first["claims"]):
        cs = [r["claims"][i] for r in results]
        assert all(c["id"] == c0["id"] for c in cs)
        thresholded = any(c["holds"] is not None for c in cs)
        entry: dict[str, Any] = {"id": c0["id"], "section": c0["section"],
                                 "claim": c0["claim"], "paper": c0["paper"],
                                 "min": c0["min"], "max": c0["max"],
                                 "thresholded": thresholded}
        if thresholded:
            k = sum(bool(c["holds"]) for c in cs)
            ci = share_interval(k, n)
            entry.update({"holds_in": k, "of": n, "share": round(k / n, 4), "ci95": ci,
                          "every": k == n, "robust": ci[0] >= ROBUST_LOWER_BOUND})
        entry["figure"] = mean_interval([_claim_figure(c) for c in cs], 6)
        if any("of" in c for c in cs):
            entry["figure"]["of"] = [c.get("of") for c in cs]
        entry["ours"] = [c["ours"] for c in cs]
        claims.append(entry)
    agents = {}
    for agent in first["agents"]:
        ss = [r["summary"][agent] for r in results]
        agents[agent] = {
            "runs": ss[0]["runs"],
            "completed": mean_interval([s["completed"] for s in ss], 3),
            "mean_completion_s": mean_interval([s["mean_completion_s"] for s in ss], 3)}
    training = mean_interval([r["training"].get("n_runs", len(r["training"].get("runs", [])))
                              for r in results], 3)
    training["stopped"] = [r["training"].get("stopped") for r in results]
    return {"experiment": first["experiment"], "section": first["section"],
            "claims": claims, "agents": agents, "training_runs": training}


def robust_summary(per_realization: list[list[dict]], level: str) -> dict:
    """The robust summary of N realizations (`per_realization[k]`: the results of
    realization k + 1, one per experiment, in the same order each time)."""
    n = len(per_realization)
    names = [r["experiment"] for r in per_realization[0]]
    return {
        "noise": {"level": level, "parameters": levels(level)},
        "realizations": n, "realization_seeds": list(range(1, n + 1)),
        "folders": [f"realizations/r{k}" for k in range(1, n + 1)],
        "share_interval": INTERVAL, "figure_interval": FIGURE_INTERVAL,
        "robust_rule": ROBUST_RULE,
        "experiments": [robust_experiment([rs[i] for rs in per_realization])
                        for i in range(len(names))],
    }


def _fmt(fig: Mapping, digits: int = 3) -> str:
    if fig["mean"] is None:
        return "-"
    s = f"{fig['mean']:.{digits}f}"
    if fig["ci95"] is not None:
        s += f" [{fig['ci95'][0]:.{digits}f}, {fig['ci95'][1]:.{digits}f}]"
    return s


def robust_markdown(robust: Mapping) -> str:
    """robust.md: the noise, the rule, and per experiment the claims and figures."""
    p = robust["noise"]["parameters"]
    lines = [f"# Robust results: {robust['realizations']} realizations, noise "
             f"`{robust['noise']['level']}`", "",
             "Noise (standard deviations, assets/noise.toml): "
             + ", ".join(f"{k} {v:g}" for k, v in p.items()) + ".", "",
             f"Realization seeds {robust['realization_seeds']}; each realization's full "
             "results are in realizations/rK/.", "",
             f"Share of realizations in which a claim holds: {robust['share_interval']}. "
             f"Figures: {robust['figure_interval']}.", "",
             f"**Rule:** {robust['robust_rule']}.", ""]
    if robust["realizations"] < 4:
        lines += [f"(With {robust['realizations']} realizations no share's lower bound "
                  "reaches 0.5: no claim can hold robustly; run 4 or more.)", ""]
    for e in robust["experiments"]:
        lines += [f"## {e['experiment']} (section {e['section']})", "",
                  "| claim | paper | holds in | share [95% CI] | robustly | figure: mean "
                  "[95% CI] |", "|---|---|---|---|---|---|"]
        for c in e["claims"]:
            if c["thresholded"]:
                held = f"{c['holds_in']}/{c['of']}"
                share = f"{c['share']:.2f} [{c['ci95'][0]:.2f}, {c['ci95'][1]:.2f}]"
                robust_word = "yes" if c["robust"] else "no"
            else:
                held, share, robust_word = "(reported)", "-", "-"
            of = c["figure"].get("of")
            unit = f" of {of[0]}" if of and len(set(of)) == 1 else ""
            lines.append(f"| {c['id']}: {c['claim']} | {c['paper']} | {held} | {share} | "
                         f"{robust_word} | {_fmt(c['figure'])}{unit} |")
        lines += ["", "| agent | runs | completed: mean [95% CI] | mean completion s: mean "
                  "[95% CI] |", "|---|---|---|---|"]
        for agent, a in e["agents"].items():
            lines.append(f"| {agent} | {a['runs']} | {_fmt(a['completed'], 2)} | "
                         f"{_fmt(a['mean_completion_s'], 2)} |")
        t = e["training_runs"]
        lines += ["", f"Training runs: {_fmt(t, 2)} (per realization {t['values']}; stopped: "
                  f"{', '.join(sorted(set(map(str, t['stopped']))))}).", ""]
    return "\n".join(lines)


def beside_markdown(deterministic: Sequence[Mapping], robust: Sequence[Mapping]) -> str:
    """The deterministic results table with the robust shares beside it: per thresholded
    claim of `deterministic` (the results of `hdca reproduce`, one per experiment), its
    verdict, then for each robust summary (`robust.json` of `hdca reproduce --realizations
    N`, one per noise level) the realizations in which it holds, the interval and whether it
    holds robustly (ROBUST_RULE). Claims are matched by experiment and id."""
    by_level = []
    for r in robust:
        claims = {(e["experiment"], c["id"]): c for e in r["experiments"] for c in e["claims"]}
        by_level.append((r["noise"]["level"], r["realizations"], claims))
    head = ["claim", "paper", "deterministic"] + [
        f"{level} noise, {n} realizations: holds in [95% CI], robustly"
        for level, n, _ in by_level]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for d in deterministic:
        for c in d["claims"]:
            if c["holds"] is None:
                continue
            row = [f"{c['section']} {c['claim']}", str(c["paper"]),
                   "holds" if c["holds"] else "**fails**"]
            for _, _, claims in by_level:
                rc = claims.get((d["experiment"], c["id"]))
                if rc is None or not rc["thresholded"]:
                    row.append("-")
                    continue
                lo, hi = rc["ci95"]
                row.append(f"{rc['holds_in']}/{rc['of']} [{lo:.2f}, {hi:.2f}], "
                           + ("yes" if rc["robust"] else "**no**"))
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def run_realizations(names: list[str | Path], out_dir: str | Path, n: int,
                     level: str = "numerical", workers: int = 1, resume: bool = False,
                     progress: Callable[[str], None] = lambda s: None,
                     world: str | None = None, domain_path: str | None = None,
                     engine: jobs.Engine | None = None) -> tuple[dict, list[list[dict]]]:
    """N realizations of the experiments `names` with noise `level` (all on one engine:
    realizations run in parallel), written under OUT/realizations/rK/, and the robust
    summary written to OUT/robust.json and OUT/robust.md. Returns (robust summary, the
    results of each realization)."""
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"realizations {n!r}: a whole number >= 1")
    out_dir = Path(out_dir)
    batches = [Batch(list(names), realization_dir(out_dir, k), {}, Noise(level, k), f"r{k}")
               for k in range(1, n + 1)]
    per = run_batches(batches, workers, resume, progress, world, domain_path, engine)
    robust = robust_summary(per, level)
    from hdca_mj.outputs import schemas
    schemas.check("robust", robust, str(out_dir / "robust.json"))
    write_json_atomic(out_dir / "robust.json", robust)
    write_text_atomic(out_dir / "robust.md", robust_markdown(robust))
    return robust, per
