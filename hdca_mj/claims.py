"""The claims of the paper's section 5, checked against an experiment's measured runs.

Each check returns a dict: id, section, claim, paper (the paper's figure), ours (the measured
figure), holds (True/False, or None where the claim is reported without a threshold).
The thresholds are the project's acceptance targets (see README, "Claims").
"""
from __future__ import annotations

from typing import Any

import numpy as np

PENS = ("GetPensFromSC", "GetPensFromAO")
TIME_TOLERANCE_S = 0.051  # one control step: "at the same times"
# Thresholds (inclusive): counts as fractions of the test starts, ratios as they are.
BI_TRAINING_RUNS = (3, 30)
ANBI_ONE_PEN = (5 / 16, 11 / 16)
AL_OVER_AR = (1.0, 1.03)
ANR_OVER_AR = (1.03, 1.10)
SAME_SEQUENCE_MIN = 14 / 16


def _claim(cid, section, text, paper, ours, holds) -> dict:
    return {"id": cid, "section": section, "claim": text, "paper": paper, "ours": ours,
            "holds": None if holds is None else bool(holds)}


def _by_agent(runs: list[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for r in runs:
        out.setdefault(r["agent"], []).append(r)
    return out


def _key(r: dict) -> Any:
    return (str(r["start"]), r.get("seed", 0))


def check(result: dict) -> list[dict]:
    method = result["method"]
    claims = {"hebbian": _hebbian, "bi": _bi, "hbi": _hbi}[method](result)
    runs = result["runs"]
    bad = [r for r in runs if r["status"] != "completed"]
    claims.append(_claim(
        f"{result['section']}-safe", result["section"],
        "every test run completes its errands without touching a wall or timing out",
        "(implicit)", f"{len(runs) - len(bad)}/{len(runs)} completed; min clearance "
        f"{min(r['min_clearance_m'] for r in runs):.3f} m", not bad))
    return claims


def _hebbian(result: dict) -> list[dict]:
    agents = _by_agent(result["runs"])
    ah, anh = agents["AH"][0], agents["ANH"][0]
    first_same = (ah["sequence"][:2] == anh["sequence"][:2]
                  and all(abs(a["time"] - b["time"]) <= TIME_TOLERANCE_S
                          for a, b in zip(ah["tasks"][:2], anh["tasks"][:2])))
    fmt = lambda r: ", ".join(f"{t['name']} {t['time']:.2f}s" for t in r["tasks"])
    out = [_claim("5.1-first-two", "5.1",
                  "AH and ANH complete the same first two tasks at the same times",
                  "MailLetter, RetrieveCheck, simultaneously",
                  f"AH: {fmt(ah)}; ANH: {fmt(anh)}",
                  first_same and ah["sequence"][:2] == ["MailLetter", "RetrieveCheck"])]
    anh_next = anh["sequence"][2:3]
    ah_next = ah["sequence"][2:4]
    out.append(_claim("5.1-diverge", "5.1",
                      "then ANH goes to GetChild while AH goes to the AO and the SC",
                      "ANH: GetChild; AH: GetPensFromAO and GetPensFromSC",
                      f"ANH next: {anh_next}; AH next two: {ah_next}",
                      anh_next == ["GetChild"] and sorted(ah_next) == sorted(PENS)))
    return out


def _bi(result: dict) -> list[dict]:
    agents = _by_agent(result["runs"])
    n_train = result["training"]["n_runs"]
    stopped = result["training"].get("stopped")
    out = [_claim("5.2-training-runs", "5.2",
                  "BI training stops after a small number of runs (3 to 30)", "7 runs",
                  f"{n_train} runs ({stopped})",
                  BI_TRAINING_RUNS[0] <= n_train <= BI_TRAINING_RUNS[1]
                  and stopped == "criterion met")]
    abi = agents["ABI"]
    n = sum(r["pen_tasks"] == 1 for r in abi)
    out.append(_claim("5.2-ABI", "5.2", "ABI does exactly one pen task on every test start",
                      "16/16", f"{n}/{len(abi)}", n == len(abi)))
    anbi = agents["ANBI"]
    m = sum(r["pen_tasks"] == 1 for r in anbi)
    out.append(_claim("5.2-ANBI", "5.2",
                      "ANBI does exactly one pen task on roughly half the starts (5 to 11 of 16)",
                      "8/16", f"{m}/{len(anbi)}",
                      ANBI_ONE_PEN[0] <= m / len(anbi) <= ANBI_ONE_PEN[1]))
    return out


def hbi_figures(runs: list[dict]) -> dict:
    """The 5.3 figures over a set of runs of AR, AL and ANR."""
    agents = _by_agent(runs)
    ar = {_key(r): r for r in agents["AR"]}
    al = {_key(r): r for r in agents["AL"]}
    anr = {_key(r): r for r in agents["ANR"]}
    keys = [k for k in ar if k in al and k in anr]
    t = lambda r: r["completion_time_s"] if r["completion_time_s"] is not None else np.inf
    mean = lambda rs: float(np.mean([t(r) for r in rs]))
    same = [k for k in keys if al[k]["sequence"] == ar[k]["sequence"]]
    return {
        "n": len(keys),
        "ar_ao_not_sc": sum("GetPensFromAO" in ar[k]["sequence"]
                            and "GetPensFromSC" not in ar[k]["sequence"] for k in keys),
        "al_one_pen": sum(al[k]["pen_tasks"] == 1 for k in keys),
        "anr_both": sum(anr[k]["pen_tasks"] == 2 for k in keys),
        "al_faster_than_anr": sum(t(al[k]) < t(anr[k]) for k in keys),
        "al_slower_than_ar": sum(t(al[k]) > t(ar[k]) for k in keys),
        "mean_ar": mean(ar.values()), "mean_al": mean(al.values()), "mean_anr": mean(anr.values()),
        "al_over_ar": mean(al.values()) / mean(ar.values()),
        "anr_over_ar": mean(anr.values()) / mean(ar.values()),
        "same_sequence": len(same),
        "same_and_close": sum(t(al[k]) - t(ar[k]) < 0.71 for k in same),
    }


def _hbi(result: dict) -> list[dict]:
    f = hbi_figures(result["runs"])
    n = f["n"]
    out = [
        _claim("5.3-AR", "5.3", "AR gets pens from the AO and never the SC", "16/16",
               f"{f['ar_ao_not_sc']}/{n}", f["ar_ao_not_sc"] == n),
        _claim("5.3-AL", "5.3", "AL does exactly one pen task on every start", "16/16",
               f"{f['al_one_pen']}/{n}", f["al_one_pen"] == n),
        _claim("5.3-ANR", "5.3", "ANR does both pen tasks on every start", "16/16",
               f"{f['anr_both']}/{n}", f["anr_both"] == n),
        _claim("5.3-AL-vs-ANR", "5.3", "AL finishes before ANR on every start", "16/16",
               f"{f['al_faster_than_anr']}/{n}", f["al_faster_than_anr"] == n),
        _claim("5.3-AL/AR", "5.3", "mean completion AL/AR between 1.00 and 1.03",
               "69.6/68.8 = 1.012",
               f"{f['mean_al']:.2f}/{f['mean_ar']:.2f} = {f['al_over_ar']:.3f}",
               AL_OVER_AR[0] <= f["al_over_ar"] <= AL_OVER_AR[1]),
        _claim("5.3-ANR/AR", "5.3", "mean completion ANR/AR between 1.03 and 1.10",
               "73.1/68.8 = 1.063",
               f"{f['mean_anr']:.2f}/{f['mean_ar']:.2f} = {f['anr_over_ar']:.3f}",
               ANR_OVER_AR[0] <= f["anr_over_ar"] <= ANR_OVER_AR[1]),
        _claim("5.3-same-sequence", "5.3", "AL follows AR's task sequence on at least 14 of 16",
               "15/16", f"{f['same_sequence']}/{n}", f["same_sequence"] >= SAME_SEQUENCE_MIN * n),
        _claim("5.3-close", "5.3",
               "of those, AL finishes less than 0.71 s behind AR (reported, no threshold)",
               "12 of 15", f"{f['same_and_close']} of {f['same_sequence']}", None),
        _claim("5.3-AL-vs-AR", "5.3", "AL finishes later than AR (reported, no threshold)",
               "16/16", f"{f['al_slower_than_ar']}/{n}", None),
        _claim("5.3-training-runs", "5.3", "HBI training runs (reported: same order of "
               "magnitude as the paper's)", "18 runs",
               f"{result['training']['n_runs']} runs ({result['training'].get('stopped')})",
               None),
    ]
    if result.get("extra_runs"):
        g = hbi_figures(result["extra_runs"])
        m = g["n"]
        out.append(_claim(
            "5.3-midpoints", "5.3",
            "the 5.3 figures from hallway-block midpoints (reported, no threshold)",
            "(not in the paper)",
            f"AR AO-not-SC {g['ar_ao_not_sc']}/{m}; AL one pen {g['al_one_pen']}/{m}; ANR "
            f"both {g['anr_both']}/{m}; AL<ANR {g['al_faster_than_anr']}/{m}; AL/AR "
            f"{g['al_over_ar']:.3f}; ANR/AR {g['anr_over_ar']:.3f}; same sequence "
            f"{g['same_sequence']}/{m}", None))
    return out


def _figure(fid, claim, label, value, lo, hi, kind="count") -> dict:
    return {"id": fid, "claim": claim, "label": label, "value": value, "lo": lo, "hi": hi,
            "kind": kind}


def figures(result: dict) -> list[dict]:
    """The measured figure behind each numeric claim, with its threshold band [lo, hi]
    (None where the claim has no threshold): what a sweep plots against a parameter.

    The bands are the thresholds `check` applies; every experiment also gets the number
    of its claims that hold."""
    method = result["method"]
    out = []
    if method == "bi":
        agents = _by_agent(result["runs"])
        n = len(agents["ANBI"])
        out += [
            _figure("bi_training_runs", "5.2-training-runs", "BI training runs",
                    result["training"]["n_runs"], *BI_TRAINING_RUNS),
            _figure("abi_one_pen", "5.2-ABI", f"ABI exactly one pen (of {len(agents['ABI'])})",
                    sum(r["pen_tasks"] == 1 for r in agents["ABI"]), len(agents["ABI"]),
                    len(agents["ABI"])),
            _figure("anbi_one_pen", "5.2-ANBI", f"ANBI exactly one pen (of {n})",
                    sum(r["pen_tasks"] == 1 for r in agents["ANBI"]), ANBI_ONE_PEN[0] * n,
                    ANBI_ONE_PEN[1] * n),
        ]
    elif method == "hbi":
        f = hbi_figures(result["runs"])
        n = f["n"]
        out += [
            _figure("ar_ao_not_sc", "5.3-AR", f"AR AO, never SC (of {n})", f["ar_ao_not_sc"], n, n),
            _figure("al_one_pen", "5.3-AL", f"AL exactly one pen (of {n})", f["al_one_pen"], n, n),
            _figure("anr_both", "5.3-ANR", f"ANR both pens (of {n})", f["anr_both"], n, n),
            _figure("al_faster_than_anr", "5.3-AL-vs-ANR", f"AL before ANR (of {n})",
                    f["al_faster_than_anr"], n, n),
            _figure("al_over_ar", "5.3-AL/AR", "mean completion AL/AR",
                    round(f["al_over_ar"], 4), *AL_OVER_AR, kind="ratio"),
            _figure("anr_over_ar", "5.3-ANR/AR", "mean completion ANR/AR",
                    round(f["anr_over_ar"], 4), *ANR_OVER_AR, kind="ratio"),
            _figure("same_sequence", "5.3-same-sequence", f"AL = AR sequence (of {n})",
                    f["same_sequence"], SAME_SEQUENCE_MIN * n, n),
            _figure("hbi_training_runs", "5.3-training-runs", "HBI training runs",
                    result["training"]["n_runs"], None, None),
        ]
    checked = [c for c in result["claims"] if c["holds"] is not None] if "claims" in result \
        else [c for c in check(result) if c["holds"] is not None]
    out.append(_figure("claims_holding", "", f"claims holding (of {len(checked)})",
                       sum(c["holds"] for c in checked), len(checked), len(checked)))
    return out
