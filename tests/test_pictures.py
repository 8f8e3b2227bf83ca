"""The reports' pictures: per experiment a trajectory map, learning curve and activation traces,
shown inline in report.md; the paths behind the map say where each agent went."""
import json

import numpy as np
import pytest

from hdca_mj.harness import experiments
from hdca_mj.outputs import report
from hdca_mj.suite.world import load_world

pytestmark = pytest.mark.slow          # the paper's three experiments (the reproduction)

APPROACH_POINTS = dict(zip(load_world().targets, load_world().approach))

PNG = b"\x89PNG\r\n\x1a\n"


def test_every_experiment_has_its_pictures_and_the_reports_show_them(reproduction):
    out = reproduction["_out"]
    results = [reproduction[n] for n in ("hebbian", "bi", "hbi")]
    text = report.reproduce_markdown(results, {})
    for r in results:
        name = r["experiment"]
        expected = {f"{name}.map.png"} | {f"{name}.trace.{a}.png" for a in r["agents"]}
        if r["method"] != "hebbian":
            expected.add(f"{name}.training.png")
        assert set(r["pictures"].values()) == expected
        md = (out / f"{name}.md").read_text()
        for png in expected:
            assert (out / png).read_bytes()[:8] == PNG, png
            assert f"]({png})" in text and f"]({png})" in md, png


def _min_distance(path, point):
    xy = np.asarray(path["xy"])
    return float(np.min(np.hypot(*(xy - point).T)))


def test_paths_show_anr_detours_to_the_supply_cabinet_and_ar_does_not(reproduction):
    runs = reproduction["_out"] / "hbi.runs"
    sc = np.array(APPROACH_POINTS["supply_cabinet"])
    for start in load_world().intersections:
        ar = json.loads((runs / f"AR__{start}__seed0.path.json").read_text())
        anr = json.loads((runs / f"ANR__{start}__seed0.path.json").read_text())
        assert "GetPensFromSC" in [s[0] for s in anr["served"]]
        assert "GetPensFromSC" not in [s[0] for s in ar["served"]]
        assert _min_distance(anr, sc) < 0.5 < 1.5 < _min_distance(ar, sc), start
        # Every service point is at its target's approach point.
        for task, x, y in ar["served"] + anr["served"]:
            assert min(np.hypot(x - ax, y - ay) for ax, ay in APPROACH_POINTS.values()) < 1.2


def test_path_summary_keeps_the_ends_and_marks_deliberations():
    trace = {"time": np.arange(5) * 0.1, "position": np.c_[np.arange(5.0), np.zeros(5)]}
    record = {"tasks": [{"name": "MailLetter", "time": 0.3}],
              "transitions": [{"time": 0.1, "deliberated": True},
                              {"time": 0.3, "deliberated": False}]}
    p = experiments.path_summary(record, trace)
    assert p["xy"] == [[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]]
    assert p["served"] == [["MailLetter", 3.0, 0.0]]
    assert p["deliberated"] == [[1.0, 0.0]]


@pytest.mark.parametrize("bad", ["nope"])
def test_unknown_learner_kind_has_no_defining_experiment(bad):
    with pytest.raises(Exception, match="nope"):
        experiments.defining_experiment(bad)
