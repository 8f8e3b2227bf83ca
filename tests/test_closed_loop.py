"""The whole system against the paper's claims (section 5) and the agent's acceptance
criteria: closed-loop MuJoCo runs of every agent, from every test start.

Each test reads the measured runs directly (sequences, counts, times); it does not trust the
report's verdicts. The thresholds are the experiment files' (`[[claims]]`).
"""
import numpy as np
import pytest

from hdca_mj.suite.world import load_world

pytestmark = pytest.mark.slow          # the paper's three experiments (about two minutes)

INTERSECTIONS = tuple(load_world().intersections)

PENS = ("GetPensFromSC", "GetPensFromAO")


def runs_of(result, agent, extra=False):
    return [r for r in result["extra_runs" if extra else "runs"] if r["agent"] == agent]


def by_start(runs):
    """Runs by (start, seed): every start is tested with three headings (seeds 0, 1, 2)."""
    return {(str(r["start"]), r.get("seed", 0)): r for r in runs}


PAIRS = [(s, seed) for s in INTERSECTIONS for seed in (0, 1, 2)]


# ------------------------------------------------------------------ the agent (issue 3)
def test_every_run_completes_without_touching_a_wall(reproduction):
    for name in ("hebbian", "bi", "hbi"):
        result = reproduction[name]
        for r in result["runs"] + result.get("extra_runs", []):
            assert r["status"] == "completed", (name, r["agent"], r["start"], r["status"])
            assert r["errands_done"] and r["wall_contact_steps"] == 0
            assert r["min_clearance_m"] > 0.05, (name, r["agent"], r["start"])


def test_ar_from_every_intersection_goes_to_ao_and_never_sc(reproduction):
    ar = by_start(runs_of(reproduction["hbi"], "AR"))
    assert sorted(ar) == sorted(PAIRS)
    for start, r in ar.items():
        assert "GetPensFromAO" in r["sequence"] and "GetPensFromSC" not in r["sequence"], start
        assert {"MailLetter", "RetrieveCheck", "GetChild"} <= set(r["sequence"])


def test_anr_goes_to_both_and_ar_finishes_sooner_from_every_intersection(reproduction):
    ar = by_start(runs_of(reproduction["hbi"], "AR"))
    anr = by_start(runs_of(reproduction["hbi"], "ANR"))
    for start in PAIRS:
        assert set(PENS) <= set(anr[start]["sequence"]), start
        assert ar[start]["completion_time_s"] < anr[start]["completion_time_s"], start


def test_ar_deliberates_and_applies_the_minimal_effort_rule(reproduction):
    """The rule acts in deliberation, after the first pen task (never before)."""
    for r in runs_of(reproduction["hbi"], "AR"):
        precluded = [t for t in r["transitions"] if t.get("precluded")]
        assert precluded, r["start"]
        first = precluded[0]
        ao_time = next(t["time"] for t in r["tasks"] if t["name"] == "GetPensFromAO")
        assert first["precluded"] == ["GetPensFromSC"] and first["time"] >= ao_time


# ------------------------------------------------------------- the paper's claims (issue 4)
def test_5_1_hebbian(reproduction):
    result = reproduction["hebbian"]
    ahs, anhs = by_start(runs_of(result, "AH")), by_start(runs_of(result, "ANH"))
    assert len(ahs) == len(anhs) == 3                            # three headings
    for key, ah in ahs.items():
        anh = anhs[key]
        assert ah["sequence"][:2] == anh["sequence"][:2] == ["MailLetter", "RetrieveCheck"]
        for a, b in zip(ah["tasks"][:2], anh["tasks"][:2]):
            assert a["time"] == pytest.approx(b["time"], abs=0.1001)   # one control step
        assert anh["sequence"][2] == "GetChild"
        assert sorted(ah["sequence"][2:4]) == sorted(PENS)


def test_5_2_bi(reproduction):
    result = reproduction["bi"]
    training = result["training"]
    assert training["stopped"] == "criterion met"
    assert 3 <= training["n_runs"] <= 30                      # paper: 7
    assert [r["redundant_count"] for r in training["runs"]][-1] == 1
    assert all(r["redundant_count"] == 2 for r in training["runs"][:-1])
    abi, anbi = runs_of(result, "ABI"), runs_of(result, "ANBI")
    assert len(abi) == len(anbi) == 48                         # 16 starts x 3 headings
    assert sum(r["redundant_count"] == 1 for r in abi) == 48         # paper: 16/16
    assert 15 <= sum(r["redundant_count"] == 1 for r in anbi) <= 33  # paper: 8/16
    seed0 = [r for r in anbi if r["seed"] == 0]
    assert 5 <= sum(r["redundant_count"] == 1 for r in seed0) <= 11  # the paper's 16 starts


def test_5_3_hbi(reproduction):
    result = reproduction["hbi"]
    ar, al, anr = (by_start(runs_of(result, a)) for a in ("AR", "AL", "ANR"))
    t = lambda r: r["completion_time_s"]
    assert all(set(PENS) & set(r["sequence"]) == {"GetPensFromAO"} for r in ar.values())
    assert all(r["redundant_count"] == 1 for r in al.values())
    assert all(r["redundant_count"] == 2 for r in anr.values())
    assert all(t(al[s]) < t(anr[s]) for s in PAIRS)
    assert all(t(al[s]) > t(ar[s]) for s in PAIRS)                # paper: 16/16
    mean = lambda d: np.mean([t(r) for r in d.values()])
    assert 1.00 <= mean(al) / mean(ar) <= 1.03                  # paper: 1.012
    assert 1.03 <= mean(anr) / mean(ar) <= 1.10                 # paper: 1.063
    assert sum(al[s]["sequence"] == ar[s]["sequence"] for s in PAIRS) >= 42  # 15/16
    training = result["training"]
    assert training["stopped"] == "criterion met"
    last, before = training["runs"][-1], training["runs"][-2]
    assert last["pen_tasks"] == 1 and last["completion_time_s"] >= before["completion_time_s"]


def test_5_3_is_also_reported_from_hallway_midpoints(reproduction):
    result = reproduction["hbi"]
    assert len(result["extra_starts"]) == 24
    for agent in ("AR", "AL", "ANR"):
        assert len(runs_of(result, agent, extra=True)) == 24
    midpoint = [c for c in result["claims"] if c["id"].startswith("5.3-mid-")]
    assert len(midpoint) == 7 and all(c["holds"] is None for c in midpoint)   # reported


def test_report_verdicts_agree_with_the_runs(reproduction):
    from hdca_mj.harness import claims
    from hdca_mj.harness import experiments
    for name in ("hebbian", "bi", "hbi"):
        result = reproduction[name]
        exp = experiments.load_experiment(name)
        assert claims.check(result, list(exp.claims),
                            experiments.claim_tolerance(exp)) == result["claims"]
        assert (reproduction["_out"] / f"{name}.md").exists()
        assert all(c["holds"] in (True, None) for c in result["claims"]), name


def test_anr_scored_as_al_fails_the_al_claims(reproduction):
    """Negative control: the claims must tell ANR from AL."""
    from hdca_mj.harness import claims
    from hdca_mj.harness import experiments
    result = dict(reproduction["hbi"])
    anr = [r for r in result["runs"] if r["agent"] == "ANR"]
    result["runs"] = ([r for r in result["runs"] if r["agent"] != "AL"]
                      + [dict(r, agent="AL") for r in anr])
    exp = experiments.load_experiment("hbi")
    verdict = {c["id"]: c["holds"] for c in claims.check(result, list(exp.claims),
                                                         experiments.claim_tolerance(exp))}
    for cid in ("5.3-AL", "5.3-AL-vs-ANR", "5.3-AL/AR", "5.3-same-sequence"):
        assert verdict[cid] is False, cid
    assert verdict["5.3-AR"] is True and verdict["5.3-ANR"] is True


def test_readme_results_table_is_a_fresh_runs(reproduction):
    """The measured results page's table (docs/measured/pages/results.md, the site's
    results/index.md) is the one `hdca reproduce` writes (results.md)."""
    from pathlib import Path
    from hdca_mj.outputs import report
    page = (Path(__file__).parents[1] / "docs" / "measured" / "pages" / "results.md").read_text()
    table = report.section_of(page, report.RESULTS)
    fresh = report.results_markdown([reproduction[n] for n in ("hebbian", "bi", "hbi")])
    assert table.strip() == fresh.strip()
