"""The generalization table: per claim, the share of scenarios in which it holds, and the
conditions under which it fails, computed from the scenarios' records alone.

A scenario's record (`scenario_record`) has its world, profile and realization, the profile's
features (inputs: the world, the least gap between the tasks of a redundancy set, the
spread of the profile, the gap between its two highest intentions, whether its highest task
is in a redundancy set) and outcomes (the mean completion ratios of the agents, the training
runs), and whether each claim holds (every part of it holds).

Shares: k of n scenarios with the 95% Wilson score interval
(`scipy.stats.binomtest(k, n).proportion_ci(method="wilson")`), over all scenarios and per
world. A claim GENERALIZES (over a set of scenarios) when the interval's lower bound is at
least GENERALIZE_LOWER_BOUND: it holds in at least 90% of such scenarios at 95% confidence.

Conditions of failure, for a claim that holds in some scenarios and fails in others: every
input feature and every outcome not made of the claim's own figures is tested for a
difference between the scenarios where it holds and those where it fails (a number:
Mann-Whitney U, two-sided, with the threshold that best splits failures from holds,
by the Gini impurity; a
yes/no or a world: Fisher's exact test of the 2 x 2 table), the p-values adjusted over the
claim's tests (Benjamini-Hochberg, `scipy.stats.false_discovery_control`); a condition is
named when its adjusted p is below CONDITION_ALPHA. The other claims' verdicts are reported
beside it (which claims fail together).
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from hdca_mj.harness.robust import share_interval
from hdca_mj.studies.scenarios.spec import ScenarioSpec, WorldPlan, part_id, scenario_name

GENERALIZE_LOWER_BOUND = 0.9
GENERALIZE_RULE = ("a claim generalizes over a set of scenarios when the lower bound of the "
                   "95% Wilson score interval of the share in which it holds is at least "
                   f"{GENERALIZE_LOWER_BOUND}")
CONDITION_ALPHA = 0.05
INPUTS = {  # feature -> (kind, what it is)
    "world": ("category", "the world"),
    "set_gap": ("number", "least gap between the initial intentions of the tasks of a "
                          "redundancy set (activation)"),
    "spread": ("number", "highest minus lowest initial intention of the profile (activation)"),
    "top_gap": ("number", "gap between the two highest initial intentions (activation)"),
    "redundant_top": ("bool", "the profile's highest task is in a redundancy set"),
}


def profile_features(values: Mapping[str, float], sets: Sequence) -> dict:
    """The input features of a profile ({task: initial intention}; `sets`: ((name, tasks),
    ...) of its domain)."""
    v = sorted(values.values(), reverse=True)
    gaps = [max(values[t] for t in ts) - min(values[t] for t in ts) for _, ts in sets]
    top = max(values, key=lambda t: (values[t], t))
    return {"set_gap": round(min(gaps), 6) if gaps else None,
            "spread": round(v[0] - v[-1], 6),
            "top_gap": round(v[0] - v[1], 6) if len(v) > 1 else None,
            "redundant_top": any(top in ts for _, ts in sets)}


def ratio_name(a: str, b: str) -> str:
    return f"{a}/{b}"


def scenario_record(spec: ScenarioSpec, plan: WorldPlan, p: int, k: int,
                    result: Mapping) -> dict:
    """One scenario's record from its experiment result (realization k, profile p)."""
    agents = list(result["agents"])
    values = spec.profile(plan, p)
    by_id = {c["id"]: c for c in result["claims"]}
    claims, parts = {}, {}
    for c in spec.claims:
        held = [by_id[part_id(c.id, j)]["holds"] for j in range(len(c.all))]
        for j, h in enumerate(held):
            parts[part_id(c.id, j)] = h
        claims[c.id] = all(h is True for h in held)
    # A mean over completed runs only would flatter an agent that timed out: None then.
    means = {a: (result["summary"][a]["mean_completion_s"]
                 if result["summary"][a]["completed"] == result["summary"][a]["runs"] else None)
             for a in agents}
    outcomes: dict[str, Any] = {}
    for i, a in enumerate(agents):
        for b in agents[i + 1:]:       # later agent over earlier: ANR/AR, AL/AR, AL/ANR
            ok = means[a] is not None and means[b] is not None and means[a] > 0
            outcomes[ratio_name(b, a)] = round(means[b] / means[a], 6) if ok else None
    training = result["training"]
    outcomes["training_runs"] = training.get("n_runs", len(training.get("runs", [])))
    return {"scenario": f"{scenario_name(plan.key, p)}.r{k}", "world": plan.key,
            "profile": p, "realization": k, "intentions": values,
            "features": {"world": plan.key, **profile_features(values, plan.sets)},
            "outcomes": outcomes, "training_stopped": training.get("stopped"),
            "mean_completion_s": means, "claims": claims, "parts": parts}


def share(records: Sequence[Mapping], claim: str) -> dict:
    k, n = sum(bool(r["claims"][claim]) for r in records), len(records)
    if not n:
        return {"holds_in": 0, "of": 0, "share": None, "ci95": None, "generalizes": None}
    ci = share_interval(k, n)
    return {"holds_in": k, "of": n, "share": round(k / n, 4), "ci95": ci,
            "generalizes": ci[0] >= GENERALIZE_LOWER_BOUND}


def own_figures(claim) -> set[str]:
    """The outcomes a claim is made of (left out of its conditions)."""
    out = set()
    for part in claim.all:
        if part.predicate == "mean_ratio":
            out.add(ratio_name(part.agent, part.other))
            out.add(ratio_name(part.other, part.agent))
        if part.predicate == "training_runs":
            out.add("training_runs")
    return out


def _split(xs: np.ndarray, fails: np.ndarray) -> dict | None:
    """The threshold t of `xs` whose sides (x <= t, x > t) best separate failures from
    holds: the largest decrease of the Gini impurity (a decision stump), so that a side of
    one or two scenarios does not win by its extreme share alone."""
    def gini(f):
        q = f.mean()
        return 2 * q * (1 - q)
    best = None
    levels = np.unique(xs)
    for lo, hi in zip(levels[:-1], levels[1:]):
        t = float((lo + hi) / 2)
        left = xs <= t
        a, b = fails[left], fails[~left]
        rest = (len(a) * gini(a) + len(b) * gini(b)) / len(xs)
        if best is None or rest < best[0] - 1e-12:
            best = (rest, t, int(a.sum()), int(left.sum()), int(b.sum()), int((~left).sum()))
    if best is None:
        return None
    _, t, fa, na, fb, nb = best
    return {"threshold": round(t, 6), "fails_at_or_below": [fa, na], "fails_above": [fb, nb]}


def _tests(records: Sequence[Mapping], claim, other_claims: Sequence[str]) -> list[dict]:
    from scipy import stats
    fails = np.array([not r["claims"][claim.id] for r in records])
    out = []

    def fisher(name, kind, mask, label):
        a, b = int((fails & mask).sum()), int(mask.sum())
        c, d = int((fails & ~mask).sum()), int((~mask).sum())
        if b == 0 or d == 0:
            return
        p = stats.fisher_exact([[a, b - a], [c, d - c]]).pvalue
        out.append({"feature": name, "kind": kind, "when": label, "fails_when": [a, b],
                    "fails_otherwise": [c, d], "p": float(p)})

    def number(name, kind, values):
        ok = np.array([v is not None for v in values])
        xs = np.array([float(v) for v in values if v is not None])
        f = fails[ok]
        if f.all() or not f.any() or len(np.unique(xs)) < 2:
            return
        p = stats.mannwhitneyu(xs[f], xs[~f], alternative="two-sided").pvalue
        entry = {"feature": name, "kind": kind, "p": float(p),
                 "median_when_fails": round(float(np.median(xs[f])), 6),
                 "median_when_holds": round(float(np.median(xs[~f])), 6)}
        entry.update(_split(xs, f) or {})
        out.append(entry)

    worlds = sorted({r["world"] for r in records})
    if len(worlds) > 1:
        for w in worlds:
            fisher("world", "input", np.array([r["world"] == w for r in records]),
                   f"world {w}")
    for name, (kind, _) in INPUTS.items():
        if name == "world":
            continue
        values = [r["features"][name] for r in records]
        if kind == "bool":
            fisher(name, "input", np.array([bool(v) for v in values]), name)
        else:
            number(name, "input", values)
    skip = own_figures(claim)
    for name in records[0]["outcomes"]:
        if name not in skip:
            number(name, "outcome", [r["outcomes"][name] for r in records])
    for other in other_claims:
        if other != claim.id:
            fisher(f"claim {other}", "claim", np.array([not r["claims"][other]
                                                        for r in records]),
                   f"{other} fails")
    if out:
        adjusted = stats.false_discovery_control([t["p"] for t in out], method="bh")
        for t, q in zip(out, adjusted):
            t["p"] = round(float(t["p"]), 6)
            t["p_adjusted"] = round(float(q), 6)
            t["named"] = bool(q < CONDITION_ALPHA)
    return sorted(out, key=lambda t: (t["p_adjusted"], t["feature"], t.get("when", "")))


def condition_text(t: Mapping) -> str:
    """A condition of failure in words, from its test."""
    q = f"adjusted p = {t['p_adjusted']:.2g}"
    if "fails_when" in t:
        (a, b), (c, d) = t["fails_when"], t["fails_otherwise"]
        return (f"{t['when']}: fails in {a}/{b} ({a / b:.0%}), otherwise {c}/{d} "
                f"({c / d:.0%}); Fisher {q}")
    s = (f"{t['feature']}: median {t['median_when_fails']:.3g} where it fails, "
         f"{t['median_when_holds']:.3g} where it holds")
    if "threshold" in t:
        (fa, na), (fb, nb) = t["fails_at_or_below"], t["fails_above"]
        s += (f"; at or below {t['threshold']:.3g} it fails in {fa}/{na} ({fa / na:.0%}), "
              f"above in {fb}/{nb} ({fb / nb:.0%})")
    return s + f"; Mann-Whitney {q}"


def scenarios_document(spec: ScenarioSpec, plans: Sequence[WorldPlan],
                       per_realization: Sequence[Sequence[Mapping]]) -> dict:
    """scenarios.json from the results (`per_realization[k - 1]`: realization k's
    experiment results, in world then profile order)."""
    records = []
    for k, results in enumerate(per_realization, start=1):
        i = 0
        for plan in plans:
            for p in range(spec.profiles):
                records.append(scenario_record(spec, plan, p, k, results[i]))
                i += 1
    records.sort(key=lambda r: ([pl.key for pl in plans].index(r["world"]), r["profile"],
                                r["realization"]))
    return summarise(spec, plans, records)


def summarise(spec: ScenarioSpec, plans: Sequence[WorldPlan], records: list[dict]) -> dict:
    """The document from scenario records (the shares and conditions are theirs alone)."""
    worlds = [p.key for p in plans]
    ids = [c.id for c in spec.claims]
    claims = []
    for c in spec.claims:
        per_world = {w: share([r for r in records if r["world"] == w], c.id) for w in worlds}
        every = {}
        for w in worlds:
            profiles = sorted({r["profile"] for r in records if r["world"] == w})
            k = sum(all(r["claims"][c.id] for r in records
                        if r["world"] == w and r["profile"] == p) for p in profiles)
            every[w] = [k, len(profiles)]
        overall = share(records, c.id)
        tests = (_tests(records, c, ids) if 0 < overall["holds_in"] < overall["of"] else [])
        claims.append({"id": c.id, "claim": c.claim, "paper": c.paper,
                       "parts": [part.model_dump(exclude_defaults=True) for part in c.all],
                       "all": overall, "per_world": per_world,
                       "profiles_holding_in_every_realization": every,
                       "conditions": [condition_text(t) for t in tests if t["named"]],
                       "tests": tests})
    figures = {}
    for w in worlds + ["all"]:
        rs = [r for r in records if w == "all" or r["world"] == w]
        figures[w] = {}
        for name in records[0]["outcomes"] if records else []:
            xs = [r["outcomes"][name] for r in rs if r["outcomes"][name] is not None]
            figures[w][name] = ({"mean": round(float(np.mean(xs)), 4),
                                 "min": round(float(np.min(xs)), 4),
                                 "max": round(float(np.max(xs)), 4),
                                 "below_1": sum(x < 1 for x in xs), "of": len(xs)}
                                if xs else None)
    return {
        "format": "hdca-scenarios/1", "spec": str(spec.path), "description": spec.description,
        "base_experiment": str(spec.base), "agents": list(spec.agents),
        "size": {"worlds": len(worlds), "profiles": spec.profiles,
                 "realizations": spec.realizations, "starts": spec.n_starts,
                 "seeds": list(spec.seeds), "scenarios": len(records)},
        "profile": {"half_width": spec.half_width, "resolution": spec.resolution,
                    "seed": spec.seed,
                    "rule": "each initial intention uniform in [mean - half_width, mean + "
                            "half_width] (the mean of the domain file's initial intentions), "
                            "from numpy.random.default_rng([seed, profile])"},
        "noise": spec.noise,
        "worlds": [{"key": p.key, "manifest": p.manifest, "domain": p.domain_path,
                    "generate": p.generate, "train_start": (list(p.train_start) if isinstance(
                        p.train_start, tuple) else p.train_start),
                    "test_starts": list(p.test_starts), "time_limit_s": p.time_limit,
                    "time_limit": p.time_limit_text, "intention_mean": p.mean,
                    "redundancy_sets": [[n, list(ts)] for n, ts in p.sets]} for p in plans],
        "share_interval": "Wilson score, 95% (scipy.stats.binomtest(k, n)"
                          ".proportion_ci(method='wilson'))",
        "generalize_rule": GENERALIZE_RULE,
        "condition_rule": (f"named when the Benjamini-Hochberg adjusted p of its test is below "
                           f"{CONDITION_ALPHA} (numbers: Mann-Whitney U; yes/no and worlds: "
                           "Fisher's exact test)"),
        "features": {k: v[1] for k, v in INPUTS.items()},
        "claims": claims, "figures": figures, "scenarios": records,
    }


def _cell(s: Mapping) -> str:
    if not s["of"]:
        return "-"
    return (f"{s['holds_in']}/{s['of']} {s['share']:.2f} [{s['ci95'][0]:.2f}, "
            f"{s['ci95'][1]:.2f}]" + (" **yes**" if s["generalizes"] else ""))


def scenarios_markdown(doc: Mapping) -> str:
    """scenarios.md: the table, the figures, the conditions of failure, every scenario."""
    worlds = [w["key"] for w in doc["worlds"]]
    size = doc["size"]
    lines = [f"# Where the claims generalize: {size['scenarios']} scenarios", "",
             f"{size['worlds']} worlds x {size['profiles']} near-equal priority profiles x "
             f"{size['realizations']} realizations (noise `{doc['noise']}`), each the base "
             f"experiment `{doc['base_experiment']}` ({', '.join(doc['agents'])}; training "
             f"repeated per realization) from {size['starts']} test starts x headings "
             f"{size['seeds']}.", "",
             f"Profiles: {doc['profile']['rule']}, half width {doc['profile']['half_width']:g}, "
             f"resolution {doc['profile']['resolution']:g}, seed {doc['profile']['seed']}.", "",
             "| world | manifest | training start | test starts | time limit |",
             "|---|---|---|---|---|"]
    for w in doc["worlds"]:
        lines.append(f"| {w['key']} | `{w['manifest'].rsplit('/', 1)[-1]}` | "
                     f"{w['train_start']} | {', '.join(w['test_starts'])} | "
                     f"{w['time_limit_s']:g} s ({w['time_limit']}) |")
    lines += ["", "## Share of scenarios in which each claim holds", "",
              f"k/n, share [95% CI] ({doc['share_interval']}); **yes**: it generalizes "
              f"({doc['generalize_rule']}).", "",
              "| claim | all | " + " | ".join(worlds) + " |",
              "|---|---|" + "---|" * len(worlds)]
    for c in doc["claims"]:
        lines.append(f"| {c['id']}: {c['claim']} | {_cell(c['all'])} | "
                     + " | ".join(_cell(c["per_world"][w]) for w in worlds) + " |")
    lines += ["", "Profiles in which the claim holds in every realization:", "",
              "| claim | " + " | ".join(worlds) + " |", "|---|" + "---|" * len(worlds)]
    for c in doc["claims"]:
        ev = c["profiles_holding_in_every_realization"]
        lines.append(f"| {c['id']} | " + " | ".join(f"{ev[w][0]}/{ev[w][1]}" for w in worlds)
                     + " |")
    names = list(next(iter(doc["figures"].values())) or {}) if doc["figures"] else []
    lines += ["", "## Figures: mean [min, max] over scenarios, and scenarios below 1", "",
              "| world | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for w, figs in doc["figures"].items():
        cells = []
        for n in names:
            f = figs.get(n)
            cells.append("-" if f is None else
                         f"{f['mean']:.3f} [{f['min']:.3f}, {f['max']:.3f}]"
                         + (f", {f['below_1']}/{f['of']} below 1" if "/" in n else ""))
        lines.append(f"| {w} | " + " | ".join(cells) + " |")
    lines += ["", "## Conditions of failure", "", f"Rule: {doc['condition_rule']}; features: "
              + "; ".join(f"`{k}` {v}" for k, v in doc["features"].items())
              + "; outcomes: the agents' mean completion ratios and the training runs (a "
              "claim's own figures left out).", ""]
    for c in doc["claims"]:
        a = c["all"]
        if a["holds_in"] == a["of"]:
            lines.append(f"- **{c['id']}** holds in every scenario.")
        elif a["holds_in"] == 0:
            lines.append(f"- **{c['id']}** fails in every scenario.")
        elif not c["conditions"]:
            lines.append(f"- **{c['id']}** fails in {a['of'] - a['holds_in']}/{a['of']}; no "
                         "feature separates its failures from its holds at the rule's level.")
        else:
            lines.append(f"- **{c['id']}** fails in {a['of'] - a['holds_in']}/{a['of']}:")
            lines += [f"    - {t}" for t in c["conditions"]]
    ids = [c["id"] for c in doc["claims"]]
    outs = names
    lines += ["", "## Every scenario", "",
              "| scenario | set gap | spread | top gap | " + " | ".join(outs) + " | "
              + " | ".join(ids) + " |", "|---|---|---|---|" + "---|" * (len(outs) + len(ids))]
    for r in doc["scenarios"]:
        f = r["features"]
        fmt = lambda v: "-" if v is None else f"{v:.3g}"   # noqa: E731
        lines.append(f"| {r['scenario']} | {fmt(f['set_gap'])} | {fmt(f['spread'])} | "
                     f"{fmt(f['top_gap'])} | "
                     + " | ".join(fmt(r["outcomes"][n]) for n in outs) + " | "
                     + " | ".join("yes" if r["claims"][i] else "**no**" for i in ids) + " |")
    return "\n".join(lines) + "\n"
