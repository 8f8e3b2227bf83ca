"""Sweeps: Ray results equal serial ones bit for bit, a killed worker's runs are retried,
resume skips finished points and reruns changed ones, bad sweep files fail in one line;
the sensitivity atlas's change rules."""
import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest

from hdca_mj import cli
from hdca_mj.harness import claims, experiments
from hdca_mj.studies import sensitivity
from hdca_mj.studies import sweep
from hdca_mj.agent.domain import load_domain

TINY_EXPERIMENT = """
[experiment]
section = "5.2"
method = "bi"
description = "a tiny BI experiment for sweep tests"
learner = "ABI"
agents = ["ABI", "ANBI"]

[training]
start = [0.0, 4.0]
max_runs = 2

[testing]
starts = ["I12", "I31"]
seeds = [0]
time_limit = 150.0

[domain.initial.intentions]
GetChild = 4.0

[[claims]]
id = "5.2-ABI"
claim = "ABI does exactly one pen task on every test start"
agent = "ABI"
predicate = "redundant_count"
value = 1
min = 1.0

[[claims]]
id = "5.2-ANBI"
claim = "ANBI does exactly one pen task on roughly half the starts (5 to 11 of 16)"
agent = "ANBI"
predicate = "redundant_count"
value = 1
min = 0.3125
max = 0.6875
"""

TINY_SWEEP = """
[sweep]
description = "two points of GetPensFromSC"
experiments = ["tiny.toml"]

[parameters]
"initial.intentions.GetPensFromSC" = { values = [4.5, 5.0] }
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweepfiles")
    (d / "tiny.toml").write_text(TINY_EXPERIMENT)
    (d / "tiny_sweep.toml").write_text(TINY_SWEEP)
    return d


@pytest.fixture(scope="module")
def serial(files, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    lines = []
    doc = sweep.run_sweep(files / "tiny_sweep.toml", out, serial=True, say=lines.append,
                          tty=False)
    return {"out": out, "doc": doc, "lines": lines}


@pytest.fixture(scope="module")
def ray_engine():
    engine = sweep.RayEngine(workers=2)
    yield engine
    engine.close()


def _point_files(out):
    return {p.name: p.read_bytes() for p in sorted((out / "points").glob("*.json"))}


@pytest.mark.slow
def test_serial_sweep_writes_points_summary_and_plot(serial):
    out, doc = serial["out"], serial["doc"]
    assert sorted(_point_files(out)) == ["0000.json", "0001.json"]
    assert [p["values"] for p in doc["points"]] == [
        {"initial.intentions.GetPensFromSC": 4.5}, {"initial.intentions.GetPensFromSC": 5.0}]
    point = json.loads((out / "points" / "0000.json").read_text())
    tiny = point["experiments"]["tiny"]
    assert len(tiny["runs"]) == 4 and tiny["training"]["n_runs"] == 2
    assert {c["id"] for c in tiny["claims"]} >= {"5.2-ABI", "5.2-ANBI"}
    assert json.loads((out / "sweep.json").read_text())["points"] == doc["points"]
    assert "GetPensFromSC=4.5" in (out / "sweep.md").read_text()
    # What made it: the command, the commit, the sweep file and the experiment's inputs.
    prov = json.loads((out / "sweep.json").read_text())["provenance"]
    assert {"sweep file", "experiment (tiny)", "domain (tiny)"} <= set(prov["inputs"])
    assert "**Provenance.**" in (out / "sweep.md").read_text()
    png = out / "initial.intentions.GetPensFromSC.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Plain progress lines (no terminal): runs done, rate, time left.
    progress = [s for s in serial["lines"] if s.startswith("point ")]
    assert len(progress) == 2 and all("runs/s" in s and "s left" in s for s in progress)
    assert "12/12 runs" in progress[-1]


@pytest.mark.slow
def test_the_point_values_reach_the_runs(serial):
    """The two points differ only in GetPensFromSC: their ANBI runs must see it."""
    docs = [json.loads((serial["out"] / "points" / f).read_text())
            for f in ("0000.json", "0001.json")]
    runs = [d["experiments"]["tiny"]["runs"] for d in docs]
    assert runs[0] != runs[1]


@pytest.mark.ray
def test_ray_equals_serial_bit_for_bit(files, serial, ray_engine, tmp_path):
    doc = sweep.run_sweep(files / "tiny_sweep.toml", tmp_path, engine=ray_engine,
                          say=lambda s: None, tty=False)
    assert _point_files(tmp_path) == _point_files(serial["out"])
    assert doc["points"] == serial["doc"]["points"]


def _kill_first(task_name: str, stop: threading.Event, killed: list) -> None:
    """SIGKILLs the first worker of this process's own Ray instance (its descendants) that
    runs the Ray task `task_name` (the worker's process title)."""
    import psutil
    me = psutil.Process()
    while not stop.is_set() and not killed:
        for proc in me.children(recursive=True):
            try:
                title = proc.cmdline()[:1]
            except psutil.Error:
                continue
            if title == ["ray::" + task_name]:
                proc.send_signal(signal.SIGKILL)
                killed.append(proc.pid)
                return
        time.sleep(0.005)


@pytest.mark.ray
def test_a_killed_worker_has_its_run_retried(files, serial, ray_engine, tmp_path):
    stop, killed = threading.Event(), []
    killer = threading.Thread(target=_kill_first, args=("sweep_test_run", stop, killed))
    killer.start()
    try:
        sweep.run_sweep(files / "tiny_sweep.toml", tmp_path, engine=ray_engine,
                        say=lambda s: None, tty=False)
    finally:
        stop.set()
        killer.join()
    assert killed, "no worker was running a test run to kill"
    with pytest.raises(ProcessLookupError):
        os.kill(killed[0], 0)
    assert _point_files(tmp_path) == _point_files(serial["out"])


@pytest.mark.slow
def test_resume_skips_finished_points_and_reruns_changed_ones(files, serial, tmp_path, capsys):
    import shutil
    out = tmp_path / "out"
    shutil.copytree(serial["out"], out)
    before = {p.name: p.stat().st_mtime_ns for p in (out / "points").glob("*.json")}
    lines = []
    sweep.run_sweep(files / "tiny_sweep.toml", out, serial=True, resume=True,
                    say=lines.append, tty=False)
    assert "2 of 2 points resumed, 0 to run" in lines
    assert {p.name: p.stat().st_mtime_ns for p in (out / "points").glob("*.json")} == before
    # A changed value: point 1's configuration changes, point 0's does not.
    changed = files / "tiny_sweep_changed.toml"
    changed.write_text(TINY_SWEEP.replace("[4.5, 5.0]", "[4.5, 4.8]"))
    capsys.readouterr()
    assert cli.main(["sweep", str(changed), "--out", str(out), "--serial", "--resume"]) == 0
    lines = capsys.readouterr().out.splitlines()
    doc = json.loads((out / "sweep.json").read_text())
    assert "1 of 2 points resumed, 1 to run" in lines
    assert any("point 1" in s and "configuration changed" in s for s in lines)
    after = {p.name: p.stat().st_mtime_ns for p in (out / "points").glob("*.json")}
    assert after["0000.json"] == before["0000.json"] and after["0001.json"] != before["0001.json"]
    assert doc["points"][1]["values"] == {"initial.intentions.GetPensFromSC": 4.8}
    assert json.loads((out / "points" / "0001.json").read_text())["values"] == \
        {"initial.intentions.GetPensFromSC": 4.8}


def test_the_hash_covers_the_experiment_file(files, tmp_path):
    exp = tmp_path / "tiny.toml"
    exp.write_text(TINY_EXPERIMENT)
    point = sweep.Point(0, "p", {}, [sweep.make_cell(str(exp), {"learning.gamma": 1.2})])
    h = sweep.point_hash(point)
    assert sweep.point_hash(point) == h
    exp.write_text(TINY_EXPERIMENT.replace("time_limit = 150.0", "time_limit = 140.0"))
    assert sweep.point_hash(point) != h
    other = sweep.Point(0, "p", {}, [sweep.make_cell(str(exp), {"learning.gamma": 1.3})])
    assert sweep.point_hash(other) != sweep.point_hash(point)


@pytest.mark.parametrize("text, words", [
    ("[sweep]\nexperiments = ['bi']\n[parameters]\n'learning.gamma' = { values = [1.2] }\n"
     "[extra]\n", ["extra: unknown field; valid choices are sweep, parameters"]),
    ("[sweep]\nexperiments = ['bi']\nname = 'x'\n[parameters]\n"
     "'learning.gamma' = { values = [1.2] }\n",
     ["sweep.name: unknown field; valid choices are description, experiments"]),
    ("[sweep]\nexperiments = ['bi']\n[parameters]\n'learning.gamma' = { valuse = [1.2] }\n",
     ['"learning.gamma".valuse: unknown field; valid choices are values, relative']),
    ("[sweep]\nexperiments = ['bi']\n[parameters]\n"
     "'learning.gamma' = { relative = { from = 0.9, to = 1.1, steps = 3, step = 1 } }\n",
     ['"learning.gamma".relative.step: unknown field; valid choices are from, to, steps']),
    ("[sweep]\nexperiments = ['bi']\n[parameters]\n'learning.gamm' = { values = [1.2] }\n",
     ['"learning.gamm"', "unknown parameter; valid choices are", "learning.gamma"]),
    ("[sweep]\nexperiments = ['nope']\n[parameters]\n'learning.gamma' = { values = [1.2] }\n",
     ["sweep.experiments[0]", "'nope'",
      "valid choices are " + ", ".join(experiments.available_experiments())]),
    ("[sweep]\nexperiments = ['bi']\n[parameters]\n'learning.gamma' = { values = [1.2, 0.9] }\n",
     ["learning.gamma", "0.9 must be > 1"]),
    ("[sweep]\nexperiments = ['bi']\n[parameters]\n"
     "'learning.gamma' = { values = [1.2], relative = { from = 1, to = 2, steps = 2 } }\n",
     ["exactly one of values, relative"]),
    ("[sweep]\nexperiments = ['bi']\n[parameters]\n'learning.gamma' = { values = ['a'] }\n",
     ['parameters."learning.gamma".values[0]']),
    ("[sweep]\nexperiments = ['bi']\n", ["parameters: missing"]),
    ("[sweep]\nexperiments = ['bi'\n", ["not valid TOML"]),
    ("[sweep]\nexperiments = ['bi']\n[parameters]\n"
     "'navigation.heading_substeps' = { values = [3.5] }\n",
     ["heading_substeps is a whole number"]),
])
def test_bad_sweep_file_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, text, words):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert cli.main(["sweep", str(path), "--out", str(out), "--serial"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(path) in err, err
    for w in words:
        assert w in err, err
    assert not out.exists()


def test_relative_range_and_experiment_field(tmp_path):
    path = tmp_path / "rel.toml"
    path.write_text("[sweep]\nexperiments = ['bi']\n[parameters]\n"
                    "'learning.gamma' = { relative = { from = 1.0, to = 1.2, steps = 3 } }\n"
                    "'training.max_runs' = { values = [5] }\n")
    spec = sweep.load_sweep(path)
    gamma = load_domain().param("learning", "gamma")
    assert spec.parameters["learning.gamma"] == pytest.approx([gamma, gamma * 1.1, gamma * 1.2])
    assert len(spec.points) == 3
    exp = sweep.build_experiment(spec.points[2].cells[0])
    assert exp.max_training_runs == 5
    assert exp.domain.param("learning", "gamma") == pytest.approx(gamma * 1.2)


def test_worked_sweeps_load():
    for name in ("anbi", "gamma"):
        spec = sweep.load_sweep(name)
        assert len(spec.points) == 8 and Path(spec.experiments[0]).stem == "bi"


@pytest.mark.slow
def test_figures_agree_with_the_claims(reproduction):
    """Every threshold band of `claims.figures` decides as the claim does."""
    for name in ("bi", "hbi"):
        result = reproduction[name]
        by_id = {c["id"]: c for c in result["claims"]}
        figs = claims.figures(result)
        assert figs[-1]["id"] == "claims_holding"
        for f in figs[:-1]:
            c = by_id[f["claim"]]
            if f["lo"] is None:
                assert c["holds"] is None
                continue
            assert (f["lo"] <= f["value"] <= f["hi"]) == c["holds"], f


def test_sensitivity_change_rules():
    assert sensitivity.changes("x", "0 or 1", 1) == [("flipped", 0)]
    assert sensitivity.changes("x", "1/s", 0.0) == [("-0.1", -0.1), ("+0.1", 0.1)]
    assert sensitivity.changes("x", "1", 4) == [("x0.8", 3), ("x1.25", 5)]
    assert sensitivity.changes("x", "1/s", -0.02) == [("x0.8", -0.016), ("x1.25", -0.025)]


@pytest.mark.slow
def test_sensitivity_plan_covers_every_parameter_and_says_what_it_skips():
    points, skipped = sensitivity.plan(["hbi"])
    names = {p.meta["parameter"] for p in points[1:]} | {s["parameter"] for s in skipped}
    assert names == {("coefficients." + p.name if "." not in p.name else p.name)
                     for p in load_domain().all_parameters()}
    assert points[0].label == "baseline" and not points[0].cells[0].extra_starts
    why = {(s["parameter"], s["change"]): s["reason"] for s in skipped}
    assert "outside the activation range" in why[("initial.intentions.MailLetter", "x1.25")]
    assert "must be > 1" in why[("learning.gamma", "x0.8")]
    # Not a number, or acting only with several couriers: skipped with the reason, not run.
    assert "several couriers" in why[("team.communication_range", "x0.8, x1.25")]
    assert "several couriers" in why[("traffic.passing_clearance", "x0.8, x1.25")]
    assert not any(p.meta["parameter"].split(".")[0] in ("team", "traffic") for p in points[1:])
    # The experiment's own value is the base: hbi's c1 is 1.5e6, not the domain's.
    c1 = [p for p in points if p.meta["parameter"] == "learning.c1"]
    assert [p.values["learning.c1"] for p in c1] == [1.2e6, 1.875e6]


@pytest.mark.slow
def test_sensitivity_seeds_replace_the_experiments_own():
    """--seeds 0: every cell tests on seed 0 only (a third of hbi's runs), and the point's
    hash differs from the same point on the file's seeds (a resume reruns it)."""
    default, _ = sensitivity.plan(["hbi"])
    one, _ = sensitivity.plan(["hbi"], seeds=(0,))
    assert len(one) == len(default)
    assert sweep.build_experiment(default[1].cells[0]).seeds == (0, 1, 2)
    assert all(sweep.build_experiment(c).seeds == (0,) for c in one[1].cells)
    assert sweep.point_hash(one[1]) != sweep.point_hash(default[1])
    with pytest.raises(SystemExit) as e:
        cli.parser().parse_args(["sensitivity", "--out", "x", "--seeds", "0,0"])
    assert e.value.code == 2


def test_progress_bar_on_a_terminal(capsys):
    bar = sweep.Progress(10, say=print, tty=True)
    bar.update(3)
    bar.add_total(2)
    bar.note("point 0 done")
    bar.close()
    captured = capsys.readouterr()
    assert "point 0 done" in captured.out and "3/12" in captured.err
    assert "run/s" in captured.err and "<" in captured.err  # rate, elapsed<left


@pytest.mark.slow
def test_a_small_atlas(files, serial, tmp_path, monkeypatch):
    """The atlas of two parameters on the tiny experiment: rows, verdicts, summary, picture."""
    monkeypatch.setattr(sweep, "domain_parameter_names", lambda raw=None: [
        "initial.intentions.GetPensFromSC", "coefficients.desire_trigger"])
    lines = []
    doc = sensitivity.run(tmp_path, serial=True, say=lines.append, tty=False,
                          experiment_names=[str(files / "tiny.toml")])
    assert [(r["parameter"], r["change"]) for r in doc["rows"]] == [
        (None, "baseline"), ("initial.intentions.GetPensFromSC", "x0.8"),
        ("initial.intentions.GetPensFromSC", "x1.25"), ("coefficients.desire_trigger", "flipped")]
    # The baseline is the domain's GetPensFromSC (4.5): the serial sweep's first point.
    base = json.loads((tmp_path / "points" / "0000.json").read_text())["experiments"]["tiny"]
    swept = json.loads((serial["out"] / "points" / "0000.json").read_text())["experiments"]["tiny"]
    assert base["runs"] == swept["runs"]
    held = {k for k, c in doc["rows"][0]["cells"].items() if c["holds"]}
    for row in doc["rows"][1:]:
        for key, cell in row["cells"].items():
            label = f"{row['parameter']} {row['change']}"
            assert (key in held and cell["holds"] is False) == (label in doc["broken"].get(key, []))
    assert doc["survive"] == [k for k in held if k not in doc["broken"]]
    md = (tmp_path / "atlas.md").read_text()
    assert doc["summary"].split(";")[0] in md and "`initial.intentions.GetPensFromSC` | x1.25 | 5.625" in md
    assert (tmp_path / "atlas.png").read_bytes()[:4] == b"\x89PNG"
    assert lines[-2] == doc["summary"]


@pytest.mark.slow
def test_the_sensitivity_command_on_a_small_subset(files, tmp_path, capsys):
    """`hdca sensitivity` end to end on the tiny experiment with a claim on extra starts
    (which the atlas leaves out with the extra starts: the KeyError 'extra_runs' of before)
    and one chosen parameter: exit 0, the atlas written."""
    from hdca_mj import cli
    text = TINY_EXPERIMENT.replace('seeds = [0]\n', 'seeds = [0]\nextra_starts = [[3.0, 0.0]]\n')
    text += ('\n[[claims]]\nid = "x-extra"\nclaim = "reported on the extra start"\n'
             'agent = "ABI"\npredicate = "completed"\nstarts = "extra"\nmin = 1.0\n')
    path = files / "tiny_extra.toml"
    path.write_text(text)
    out = tmp_path / "atlas"
    code = cli.main(["sensitivity", "--experiments", str(path), "--params",
                     "coefficients.desire_trigger", "--seeds", "0", "--serial",
                     "--out", str(out)])                 # a 0/1 switch: one change, flipped
    captured = capsys.readouterr()
    assert code == 0, captured.err
    doc = json.loads((out / "atlas.json").read_text())
    assert [(r["parameter"], r["change"]) for r in doc["rows"]] == [
        (None, "baseline"), ("coefficients.desire_trigger", "flipped")]
    assert all("x-extra" not in key for r in doc["rows"] for key in r["cells"])
    assert (out / "atlas.md").is_file() and (out / "atlas.png").is_file()
    assert doc["provenance"]["inputs"]["experiment (tiny_extra)"]["path"] == str(path)
    assert "**Provenance.**" in (out / "atlas.md").read_text()
    code = cli.main(["sensitivity", "--experiments", str(path), "--params", "nope",
                     "--serial", "--out", str(tmp_path / "bad")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "valid choices are" in err
    assert "navigation.speed" in err
