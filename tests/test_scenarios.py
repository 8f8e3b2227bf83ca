"""Scenarios (`hdca scenarios`, hdca_mj/studies/scenarios/): the profile draw, the scenario
file's checks, the table's shares and conditions from records, random targets of generated
worlds, and a tiny scenario run the same serial and on two workers."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hdca_mj.studies.scenarios import spec as scen_spec
from hdca_mj.studies.scenarios import table
from hdca_mj.studies.scenarios.spec import WorldPlan, load_scenarios

OFFICE_TASKS = ("MailLetter", "RetrieveCheck", "GetPensFromAO", "GetPensFromSC", "GetChild")
PENS = (("pens", ("GetPensFromAO", "GetPensFromSC")),)


def _plan(key="office", tasks=OFFICE_TASKS, mean=5.8, sets=PENS) -> WorldPlan:
    return WorldPlan(key=key, manifest=f"{key}.world.toml", domain_path="d.toml",
                     train_start="I00", test_starts=("I12",), time_limit=150.0,
                     time_limit_text="given", tasks=tasks, sets=sets, mean=mean)


def test_profiles_are_seeded_near_equal_and_shared_by_a_domain():
    spec = load_scenarios("generalize")
    assert spec.profiles >= 20 and len(spec.worlds) >= 3 and spec.realizations >= 2
    office, grid = _plan(), _plan("grid_s1")
    drawn = [spec.profile(office, p) for p in range(spec.profiles)]
    assert drawn == [spec.profile(office, p) for p in range(spec.profiles)]   # seeded
    assert drawn == [spec.profile(grid, p) for p in range(spec.profiles)]     # one domain
    assert len({tuple(d.values()) for d in drawn}) == spec.profiles           # all differ
    values = np.array([list(d.values()) for d in drawn])
    assert list(drawn[0]) == list(OFFICE_TASKS)
    assert np.all(np.abs(values - 5.8) <= spec.half_width + 1e-9)
    assert np.allclose(values * 100, np.round(values * 100))                 # 0.01 steps
    large = load_scenarios("generalize_large")           # the bigger run's file loads
    assert large.n_scenarios == 640 and large.profile(office, 3) == spec.profile(office, 3)
    # Another seed, other profiles.
    other = scen_spec.ScenarioSpec(**{**spec.__dict__, "seed": spec.seed + 1})
    assert other.profile(office, 0) != drawn[0]


def test_a_scenario_file_is_the_base_experiment_with_profile_world_and_starts(tmp_path):
    from hdca_mj.harness.spec import load_experiment
    spec = load_scenarios("generalize")
    plan = scen_spec.plan_worlds(
        scen_spec.ScenarioSpec(**{**spec.__dict__, "worlds": {"office": spec.worlds["office"]}}),
        tmp_path)[0]
    assert plan.train_start == (0.0, 4.0) and len(plan.test_starts) == spec.n_starts
    assert plan.mean == pytest.approx(5.8)
    path = tmp_path / "office.p03.toml"
    path.write_text(spec.experiment_text(plan, 3))
    exp = load_experiment(path)
    assert exp.method == "hbi" and exp.agents == ("AR", "ANR", "AL")
    assert exp.test_starts == plan.test_starts and exp.extra_starts == ()
    profile = spec.profile(plan, 3)
    assert [float(exp.domain.initial_intentions[i]) for i in range(5)] == list(profile.values())
    assert exp.domain.param("learning", "c1") == 1.5e6          # the base's override
    ids = [c.id for c in exp.claims]
    assert ids == [scen_spec.part_id(c.id, j) for c in spec.claims for j in range(len(c.all))]


def _records(gaps, fails_below, worlds=("office", "clinic")):
    """Synthetic records: claim A fails exactly where set_gap < fails_below; B always holds."""
    out = []
    for w in worlds:
        for p, g in enumerate(gaps):
            out.append({"scenario": f"{w}.p{p:02d}.r1", "world": w, "profile": p,
                        "realization": 1, "intentions": {},
                        "features": {"world": w, "set_gap": g, "spread": 1.0 + 0.01 * (7 * p % 20),
                                     "top_gap": 0.1, "redundant_top": p % 2 == 0},
                        "outcomes": {"ANR/AR": 1.05, "AL/AR": 1.0 + 0.001 * (11 * p % 20),
                                     "training_runs": 10},
                        "claims": {"A": g >= fails_below, "B": True}, "parts": {}})
    return out


def _synthetic_spec():
    spec = load_scenarios("generalize")
    claims = [scen_spec._Claim(id="A", claim="a", all=[{"agent": "AL", "predicate": "each_set",
                                                        "value": 1, "min": 1.0}]),
              scen_spec._Claim(id="B", claim="b", all=[{"agent": "ANR", "predicate":
                                                        "mean_ratio", "other": "AR",
                                                        "min": 1.0}])]
    return scen_spec.ScenarioSpec(**{**spec.__dict__, "claims": claims, "profiles": 20,
                                     "realizations": 1})


def test_the_table_is_computed_from_the_records():
    spec = _synthetic_spec()
    gaps = [0.05 * i for i in range(20)]              # 0.00 .. 0.95
    records = _records(gaps, fails_below=0.3)         # A fails on 6 of 20 per world
    doc = table.summarise(spec, [_plan(), _plan("clinic")], records)
    a, b = doc["claims"]
    assert (a["all"]["holds_in"], a["all"]["of"]) == (28, 40)
    assert a["per_world"]["office"]["holds_in"] == 14 and a["per_world"]["clinic"]["of"] == 20
    from scipy.stats import binomtest
    ci = binomtest(28, 40).proportion_ci(method="wilson")
    assert a["all"]["ci95"] == [round(ci.low, 4), round(ci.high, 4)]
    assert a["all"]["generalizes"] is False and b["all"]["generalizes"] is True
    assert b["all"]["ci95"][0] == round(binomtest(40, 40).proportion_ci(method="wilson").low, 4)
    assert a["profiles_holding_in_every_realization"]["office"] == [14, 20]
    # The condition is found from the data: set_gap, split between 0.25 and 0.3.
    named = [t for t in a["tests"] if t["named"]]
    assert [t["feature"] for t in named] == ["set_gap"]
    assert named[0]["threshold"] == pytest.approx(0.275)
    assert named[0]["fails_at_or_below"] == [12, 12] and named[0]["fails_above"] == [0, 28]
    assert "set_gap" in a["conditions"][0] and "12/12" in a["conditions"][0]
    # Features that do not separate (the world, an alternating yes/no) are not named.
    assert not any(t["named"] for t in a["tests"] if t["feature"] in ("world", "redundant_top"))
    # A claim's own figures are not among its conditions; B holds everywhere: no tests.
    assert b["tests"] == [] and b["conditions"] == []
    assert "ANR/AR" not in table.own_figures(spec.claims[0])
    assert table.own_figures(spec.claims[1]) == {"ANR/AR", "AR/ANR"}
    md = table.scenarios_markdown(doc)
    assert "28/40 0.70" in md and "**A** fails in 12/40" in md


def test_profile_features():
    f = table.profile_features({"MailLetter": 6.0, "RetrieveCheck": 5.0, "GetPensFromAO": 6.5,
                                "GetPensFromSC": 6.2, "GetChild": 5.5}, PENS)
    assert f == {"set_gap": pytest.approx(0.3), "spread": pytest.approx(1.5),
                 "top_gap": pytest.approx(0.3), "redundant_top": True}


def test_random_targets_are_seeded_on_distinct_segments(tmp_path):
    from hdca_mj.suite.generate import grid_world
    from hdca_mj.suite.world import load_world
    a = grid_world(4, 5, closed_fraction=0.2, seed=3, out_dir=tmp_path / "a", random_targets=True)
    b = grid_world(4, 5, closed_fraction=0.2, seed=3, out_dir=tmp_path / "b", random_targets=True)
    plain = grid_world(4, 5, closed_fraction=0.2, seed=3, out_dir=tmp_path / "c")
    assert a.name == "grid4x5_s3_rt.world.toml" and a.read_bytes() == b.read_bytes()
    wa, wp = load_world(a), load_world(plain)
    assert wa.approach != wp.approach
    assert set(wa.targets) == set(wp.targets)
    # Each target on its own open segment, clear of the intersections.
    segments = []
    points = list(wa.intersections.values())
    for x, y in wa.approach:
        on = [h for h in wa.hallways if _on_segment((x, y), points[h[0]], points[h[1]])]
        assert len(on) == 1
        segments.append(frozenset(on[0]))
        assert min(np.hypot(x - p[0], y - p[1]) for p in wa.intersections.values()) >= 1.79
    assert len(set(segments)) == 5
    other = load_world(grid_world(4, 5, closed_fraction=0.2, seed=4, out_dir=tmp_path / "d",
                                  random_targets=True))
    assert other.approach != wa.approach
    with pytest.raises(ValueError, match="random targets need at least 5"):
        grid_world(2, 2, out_dir=tmp_path / "e", random_targets=True)


def _on_segment(p, a, b) -> bool:
    (x, y), (xa, ya), (xb, yb) = p, a, b
    if ya == yb == y:
        return min(xa, xb) < x < max(xa, xb)
    return xa == xb == x and min(ya, yb) < y < max(ya, yb)


TINY = """
[scenarios]
experiment = "{base}"
profiles = 1
realizations = 1
noise = "numerical"
starts = 1
[profile]
half_width = {{ value = 1.0, unit = "activation", why = "t" }}
resolution = {{ value = 0.01, unit = "activation", why = "t" }}
[worlds.grid]
generate = {{ rows = 3, cols = 3, closed_fraction = 0.1, seed = 1, random_targets = true }}
time_limit = "auto"
[[claims]]
id = "AR-no-slower"
claim = "x"
all = [{{ agent = "ANR", predicate = "mean_ratio", other = "AR", min = 1.0 }}]
[[claims]]
id = "AL-one-each"
claim = "y"
all = [{{ agent = "AL", predicate = "each_set", value = 1, min = 1.0 }}]
"""
TINY_BASE = """
base = "hbi"
[training]
max_runs = 1
"""


def tiny_spec(tmp_path: Path) -> Path:
    (tmp_path / "base.toml").write_text(TINY_BASE)
    path = tmp_path / "tiny.toml"
    path.write_text(TINY.format(base=tmp_path / "base.toml"))
    return path


def _tiny_docs(tmp_path, runs) -> list[str]:
    """scenarios.json of the tiny file under each (name, workers, engine), without
    provenance and with the output folder's name replaced."""
    from hdca_mj.studies.scenarios import run_scenarios
    path = tiny_spec(tmp_path)
    docs = []
    for name, workers, engine in runs:
        doc = run_scenarios(path, tmp_path / name, workers=workers, engine=engine,
                            say=lambda s: None)
        saved = json.loads((tmp_path / name / "scenarios.json").read_text())
        assert saved["claims"] == doc["claims"]
        saved.pop("provenance")
        docs.append(json.dumps(saved, sort_keys=True).replace(str(tmp_path / name), "OUT"))
    return docs


@pytest.mark.slow
def test_a_tiny_scenario_run_is_the_same_serial_and_on_two_workers(tmp_path):
    docs = _tiny_docs(tmp_path, [("serial", 1, "local"), ("pool", 2, "local")])
    assert docs[0] == docs[1]
    doc = json.loads(docs[0])
    assert doc["size"]["scenarios"] == 1 and len(doc["scenarios"]) == 1
    r = doc["scenarios"][0]
    assert r["scenario"] == "grid.p00.r1" and set(r["claims"]) == {"AR-no-slower", "AL-one-each"}
    assert (tmp_path / "serial" / "realizations" / "r1" / "grid.p00.json").is_file()
    assert not list((tmp_path / "serial" / "realizations" / "r1").glob("*.png"))


@pytest.mark.ray
@pytest.mark.slow
def test_a_tiny_scenario_run_is_the_same_on_ray(tmp_path):
    pytest.importorskip("ray")
    docs = _tiny_docs(tmp_path, [("serial", 1, "local"), ("ray", 2, "ray")])
    assert docs[0] == docs[1]


@pytest.mark.ray
@pytest.mark.slow
def test_sigterm_on_ray_ends_with_143_and_nothing_half_written(tmp_path):
    """ray.init installs SIGTERM handlers of its own (a stack dump, sys.exit): the command's
    handler is put back after it, so SIGTERM during a Ray run still ends with one line, 143,
    and no scenarios.json."""
    pytest.importorskip("ray")
    import os
    import signal
    import subprocess
    import sys
    import time
    path = tiny_spec(tmp_path)
    path.write_text(path.read_text().replace("profiles = 1", "profiles = 4"))
    out = tmp_path / "out"
    log = tmp_path / "log"
    hdca = str(Path(sys.executable).with_name("hdca"))
    with log.open("w") as f:
        proc = subprocess.Popen([hdca, "scenarios", str(path), "--out", str(out),
                                 "--engine", "ray", "--workers", "2"],
                                stdout=f, stderr=subprocess.STDOUT,
                                env={**os.environ, "MUJOCO_GL": "egl"})
    deadline = time.monotonic() + 120
    while "training (hbi" not in log.read_text():      # Ray is up and jobs are running
        assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 143, log.read_text()
    text = log.read_text()
    assert text.rstrip().splitlines()[-1] == "hdca scenarios: terminated"
    assert "SIGTERM received" not in text and "Traceback" not in text
    assert not (out / "scenarios.json").exists()
