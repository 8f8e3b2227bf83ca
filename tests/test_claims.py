"""Claims as data (hdca_mj/harness/claims.py) on synthetic runs: each predicate, thresholds,
validation, and an experiment with other agents that declares no claims."""
import pytest

from hdca_mj.harness import claims
from hdca_mj.harness.claims import ClaimSpec

ML, RC, SC, AO, GC = "MailLetter", "RetrieveCheck", "GetPensFromSC", "GetPensFromAO", "GetChild"


def run(agent, start, seq, t, seed=0, status="completed"):
    return {"agent": agent, "start": start, "seed": seed, "sequence": list(seq),
            "status": status, "completion_time_s": t,
            "pen_tasks": sum(x in (SC, AO) for x in seq),
            "tasks": [{"name": x, "time": 10.0 * (i + 1)} for i, x in enumerate(seq)]}


def result(runs, **extra):
    return {"section": "5.3", "runs": runs, "training": {"n_runs": 5, "stopped": "criterion met"},
            **extra}


def check(spec, res, tol=0.1):
    return claims.evaluate(ClaimSpec(**spec), res, tol)


def test_counts_thresholds_and_seed_zero_figure():
    runs = [run("AR", s, [ML, RC, AO, GC], 60.0, seed) for s in ("I00", "I01") for seed in (0, 1)]
    runs[3]["sequence"] = [ML, RC, SC, GC]
    c = check({"id": "x", "claim": "", "agent": "AR", "predicate": "does", "tasks": [AO],
               "without": [SC], "min": 1.0}, result(runs))
    assert (c["count"], c["of"], c["holds"]) == (3, 4, False)
    assert c["ours"] == "3/4 (seed 0: 2/2)"
    c = check({"id": "x", "claim": "", "agent": "AR", "predicate": "does", "tasks": [AO],
               "min": 0.7}, result(runs))
    assert c["holds"] is True


def test_behind_counts_only_runs_where_the_agent_is_behind():
    runs = [run("AR", "I00", [ML], 60.0), run("AL", "I00", [ML], 60.5),
            run("AR", "I01", [ML], 60.0), run("AL", "I01", [ML], 59.0),   # ahead: not counted
            run("AR", "I02", [ML], 60.0), run("AL", "I02", [ML], 61.0),
            run("AR", "I03", [ML], 60.0), run("AL", "I03", [RC], 60.1)]   # other sequence
    c = check({"id": "x", "claim": "", "agent": "AL", "predicate": "behind_by_less_than",
               "other": "AR", "seconds": 0.71}, result(runs))
    assert (c["count"], c["of"], c["holds"]) == (1, 2, None)


def test_pairwise_ratio_and_training_bands():
    runs = [run("AR", "I00", [ML], 60.0), run("AL", "I00", [ML], 61.0), run("ANR", "I00", [ML], 61.0)]
    res = result(runs)
    assert check({"id": "a", "claim": "", "agent": "AL", "predicate": "faster_than",
                  "other": "ANR", "min": 1.0}, res)["holds"] is False        # a tie is not faster
    assert check({"id": "a", "claim": "", "agent": "AL", "predicate": "slower_than",
                  "other": "AR", "min": 1.0}, res)["holds"] is True
    r = check({"id": "a", "claim": "", "agent": "AL", "predicate": "mean_ratio", "other": "AR",
               "min": 1.0, "max": 1.03}, res)
    assert r["holds"] is True and r["value"] == pytest.approx(61 / 60, abs=1e-6)
    spec = {"id": "t", "claim": "", "agent": "AL", "predicate": "training_runs", "min": 6,
            "max": 54}
    assert check(spec, res)["holds"] is False                                # 5 runs
    res["training"]["n_runs"] = 18
    assert check(spec, res)["holds"] is True
    res["training"]["stopped"] = "max_runs (40) reached"
    assert check(spec, res)["holds"] is False


def test_same_start_within_one_control_step():
    a, b = run("AH", "x", [ML, RC, GC], 60.0), run("ANH", "x", [ML, RC, AO], 60.0)
    spec = {"id": "s", "claim": "", "agent": "AH", "predicate": "same_start_as", "other": "ANH",
            "tasks": [ML, RC], "min": 1.0}
    assert check(spec, result([a, b]))["holds"] is True
    b["tasks"][1]["time"] += 0.2                                             # two steps late
    assert check(spec, result([a, b]))["holds"] is False


@pytest.mark.parametrize("spec, field", [
    ({"agent": "AX", "predicate": "redundant_count", "value": 1}, "claims[0].agent"),
    ({"agent": "AL", "predicate": "faster_than"}, "claims[0].other"),
    ({"agent": "AL", "predicate": "does", "tasks": ["Coffee"]}, "claims[0].tasks"),
    ({"agent": "AL", "predicate": "redundant_count"}, "claims[0].value"),
    ({"agent": "AR", "predicate": "training_runs"}, "claims[0].agent"),
    ({"agent": "AL", "predicate": "redundant_count", "value": 1, "min": 16}, "claims[0].min"),
])
def test_bad_claims_fail_naming_the_field(tmp_path, spec, field):
    from hdca_mj.agent.domain import DomainError
    from hdca_mj.harness.experiments import load_experiment
    lines = [f'{k} = {v!r}'.replace("'", '"').replace("True", "true") for k, v in spec.items()]
    p = tmp_path / "x.toml"
    p.write_text('base = "hbi"\n[[claims]]\nid = "c"\nclaim = "c"\n' + "\n".join(lines) + "\n")
    with pytest.raises(DomainError) as e:
        load_experiment(p)
    assert field in str(e.value) and "\n" not in str(e.value)


def test_unknown_predicate_names_the_valid_ones(tmp_path):
    from hdca_mj.agent.domain import DomainError
    from hdca_mj.harness.experiments import load_experiment
    p = tmp_path / "x.toml"
    p.write_text('base = "hbi"\n[[claims]]\nid = "c"\nclaim = "c"\nagent = "AL"\n'
                 'predicate = "fastest"\n')
    with pytest.raises(DomainError, match="claims.0.predicate|claims\\[0\\].predicate"):
        load_experiment(p)


def test_an_experiment_with_other_agents_and_no_claims_gets_the_safety_claim(tmp_path):
    """A custom experiment (agents other than the paper's trio) is reported, no KeyError."""
    from hdca_mj.harness import experiments
    p = tmp_path / "custom.toml"
    p.write_text('[experiment]\nmethod = "bi"\nlearner = "ABI"\nagents = ["ANR", "ABI"]\n'
                 '[training]\nstart = "I00"\n[testing]\nstarts = ["I00"]\n')
    exp = experiments.load_experiment(p)
    assert [c.id for c in exp.claims] == ["safe"]
    res = result([run("ANR", "I00", [ML], 60.0), run("ABI", "I00", [ML], 61.0)])
    out = claims.check(res, list(exp.claims), experiments.claim_tolerance(exp))
    assert out[0]["holds"] is True and out[0]["ours"] == "2/2"


def test_section_label_names_paper_sections_and_our_own():
    from hdca_mj.outputs.report import section_label
    assert section_label("5.3") == "paper section 5.3"
    assert section_label("geo") == "not in the paper: geo"
    assert section_label("") == "not in the paper"


def test_summary_headings_name_the_domains_first_redundancy_set():
    from hdca_mj.outputs.report import _set_headings
    from hdca_mj.agent.domain import load_domain
    clinic = load_domain("tasks/clinic_rounds.toml")
    one, every, preferred, count = _set_headings([["GetSuppliesFromWest", "GetSuppliesFromEast"],
                                                  ["GetCoffeeFromKitchen", "GetCoffeeFromCafe"]],
                                                 clinic.abbreviations,
                                                 list(clinic.redundancy_set_names))
    assert one == "exactly one of SW/SE"
    assert preferred == "SW and not SE"
    assert count == "redundant tasks (every set)"
    office = load_domain()
    assert _set_headings([["GetPensFromAO", "GetPensFromSC"]], office.abbreviations,
                         list(office.redundancy_set_names))[2:] == ("AO and not SC",
                                                                    "pens tasks")
    assert _set_headings([["GetPensFromAO", "GetPensFromSC"]], {})[2:] == (
        "GetPensFromAO and not GetPensFromSC", "GetPensFromAO/GetPensFromSC tasks")


def test_summary_counts_the_first_redundancy_set_of_each_run():
    from hdca_mj.harness.experiments import summarise
    from hdca_mj.agent.domain import load_domain
    runs = [{"agent": "AR", "status": "completed", "completion_time_s": 60.0 + i,
             "sequence": [], "pen_tasks": sum(c), "redundant_tasks": c, "transitions": [],
             "min_clearance_m": 0.2} for i, c in enumerate([[1, 1], [2, 0], [1, 0]])]
    s = summarise(runs, ("AR",), load_domain())["AR"]
    assert (s["exactly_one_pen"], s["both_pens"], s["one_of_each_set"]) == (2, 1, 1)
    assert s["redundancy"]["pens"] == {"exactly_one": 2, "all": 1, "preferred_only": 0}


def test_the_old_predicate_name_loads_with_one_line_of_warning(tmp_path):
    from hdca_mj.harness.experiments import load_experiment
    from hdca_mj.util.deprecation import FileDeprecationWarning
    p = tmp_path / "x.toml"
    p.write_text('base = "hbi"\n[[claims]]\nid = "c"\nclaim = "c"\nagent = "AL"\n'
                 'predicate = "pen_tasks"\nvalue = 1\n')
    with pytest.warns(FileDeprecationWarning, match=r"claims\[\d+\].predicate: 'pen_tasks' is "
                      r"deprecated, use 'redundant_count'") as caught:
        exp = load_experiment(p)
    assert all("\n" not in str(w.message) for w in caught)
    assert [c.predicate for c in exp.claims if c.id == "c"] == ["redundant_count"]
    runs = [run("AL", "I00", [ML, RC, AO, GC], 60.0), run("AL", "I01", [ML, SC, AO, GC], 60.0)]
    for r in runs:
        r["redundant_count"] = r.pop("pen_tasks")
    c = check({"id": "x", "claim": "", "agent": "AL", "predicate": "redundant_count",
               "value": 1, "min": 0.5}, result(runs))
    assert (c["count"], c["of"], c["holds"]) == (1, 2, True)


def test_a_mean_ratio_over_a_run_that_did_not_complete_is_none_and_fails():
    runs = [run("AL", "I00", [ML, RC, AO, GC], 60.0), run("AL", "I01", [ML], None, status="timeout"),
            run("AR", "I00", [ML, RC, AO, GC], 55.0), run("AR", "I01", [ML, RC, AO, GC], 56.0)]
    c = check({"id": "r", "claim": "", "agent": "AL", "predicate": "mean_ratio", "other": "AR",
               "min": 1.0, "max": 1.1}, result(runs))
    assert c["value"] is None and c["holds"] is False
    import json
    json.dumps(c, allow_nan=False)             # strict JSON, as every output is written
