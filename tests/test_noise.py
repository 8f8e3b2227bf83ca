"""Noise and realizations (hdca_mj.noise, hdca_mj.harness.robust): off by default and then
bit for bit the deterministic run; seeded, so the same command gives the same robust.json,
serial or in parallel; the robust summary's intervals."""
import json

import numpy as np
import pytest

from hdca_mj import cli, noise, rollout
from hdca_mj.agent.domain import load_domain
from hdca_mj.harness import robust, testing
from hdca_mj.harness.spec import load_experiment

# One start, one training run, two agents: three runs per realization.
TINY = """
[experiment]
section = "5.2"
method = "bi"
description = "one start, one training run: for realization tests"
learner = "ABI"
agents = ["ABI", "ANBI"]

[training]
start = [0.0, 4.0]
max_runs = 1

[testing]
starts = ["I12"]
seeds = [1]
time_limit = 150.0

[[claims]]
id = "done"
claim = "every run completes"
agent = "*"
predicate = "completed"
min = 1.0

[[claims]]
id = "ratio"
claim = "ABI/ANBI mean completion (reported)"
agent = "ABI"
predicate = "mean_ratio"
other = "ANBI"
"""


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    return path


def test_the_noise_file_documents_every_parameter_and_is_off_by_default():
    rows = noise.documented_parameters()
    assert {r.name.split(".")[0] for r in rows} == set(noise.SECTIONS)
    assert all(r.unit and r.why for r in rows)
    assert noise.levels("noise") == dict.fromkeys(noise.PARAMETERS, 0.0)
    numerical = noise.levels("numerical")
    assert numerical["start_xy_sd"] == pytest.approx(0.001)
    assert all(v == 0 for k, v in numerical.items() if k != "start_xy_sd")
    assert all(v > 0 for v in noise.levels("default").values())
    with pytest.raises(noise.NoiseError, match="valid choices are numerical, default"):
        noise.Noise("loud", 1)
    with pytest.raises(noise.NoiseError, match="realization"):
        noise.Noise("default", 0)


def test_zero_noise_through_the_noise_path_is_the_deterministic_run_bit_for_bit():
    # The [noise] section (all 0) still draws, jitters the start by 0 and wraps the agent:
    # the record and the trace are those of the run without noise.
    domain = load_domain()
    plain, _ = rollout.run_errands(domain, "AR", "I12", start_yaw=0.4)
    zero, _ = rollout.run_errands(domain, "AR", "I12", start_yaw=0.4,
                                  noise=noise.Noise("noise", 1), seed=3)
    assert json.dumps(plain.record) == json.dumps(zero.record)
    for key in plain.trace:
        assert np.array_equal(plain.trace[key], zero.trace[key])


def test_noise_off_leaves_jobs_and_hashes_as_they_were(tiny):
    exp = load_experiment(tiny)
    learned = {"learning": [], "sigma": [], "belief": [], "belief_bar": [],
               "training": {}}
    jobs = testing.run_jobs(exp, learned)
    assert all(j.noise is None for j in jobs)
    on = testing.run_jobs(exp, learned, noise.Noise("numerical", 2).to_dict())
    assert [j.config_hash for j in jobs] != [j.config_hash for j in on]
    assert jobs[0].config_hash == testing.run_hash(exp, "ABI", "I12", 1, learned)


def test_generators_depend_on_realization_start_and_heading_only():
    a = noise.Noise("default", 1)
    draw = lambda n, start, seed, run=None: n.generators(start, seed, run)[0].random()
    assert draw(a, "I12", 1) == draw(noise.Noise("default", 1), "I12", 1)
    assert draw(a, "I12", 1) == draw(noise.Noise("numerical", 1), "I12", 1)
    assert len({draw(a, "I12", 1), draw(noise.Noise("default", 2), "I12", 1),
                draw(a, "I13", 1), draw(a, "I12", 2), draw(a, (1.0, 2.0), 1),
                draw(a, "I12", 1, run=1)}) == 6


def test_a_realization_is_the_same_run_again_and_differs_from_another():
    domain = load_domain()
    runs = [rollout.run_errands(domain, "ANR", "I21", noise=noise.Noise("default", k),
                                start_yaw=1.0, seed=1)[0] for k in (1, 1, 2)]
    assert runs[0].record == runs[1].record
    assert not np.array_equal(runs[0].trace["position"], runs[2].trace["position"])


def _together(**kwargs):
    return rollout.run_together(load_domain(), ["AR", "ANR"], "I12", time_limit=4.0,
                                start_yaw=0.5, **kwargs)


def test_run_together_takes_a_realization_each_courier_its_own_draws():
    # Two couriers for 4 s: the same realization twice is the same scene; zero noise through
    # the noise path is the deterministic scene; each courier's jitter is its own.
    plain = _together()
    zero = _together(noise=noise.Noise("noise", 1), seed=3)
    for a, b in zip(plain, zero):
        assert json.dumps(a.record) == json.dumps(b.record)
        assert np.array_equal(a.trace["values"], b.trace["values"])
    runs = [_together(noise=noise.Noise("default", r), seed=1) for r in (1, 1, 2)]
    for a, b in zip(runs[0], runs[1]):
        assert json.dumps(a.record) == json.dumps(b.record)
        assert np.array_equal(a.trace["position"], b.trace["position"])
    assert [r.record["start"] for r in runs[0]] == ["I12", "I12"]     # as named
    jitter = [np.subtract(n.record["placed_at"], p.record["placed_at"])
              for n, p in zip(runs[0], plain)]
    assert 0 < np.abs(jitter).max() < 0.3 and not np.allclose(jitter[0], jitter[1])
    assert runs[0][0].record["placed_at"] != runs[2][0].record["placed_at"]
    for n, p in zip(runs[0], plain):   # the perceived poses (the trace) are not the same
        assert not np.array_equal(n.trace["position"], p.trace["position"])
    # One courier's draws do not depend on the other couriers of the scene.
    a = noise.Noise("default", 1)
    assert (a.generators("I12", 1, courier=0)[1].random()
            != a.generators("I12", 1, courier=1)[1].random()
            != a.generators("I12", 1)[1].random())


def test_share_interval_is_wilsons_and_the_rule_needs_four_realizations():
    assert robust.share_interval(3, 3)[0] < 0.5
    assert robust.share_interval(4, 4)[0] == pytest.approx(0.5101, abs=1e-4)
    assert robust.share_interval(5, 5) == pytest.approx([0.5655, 1.0], abs=1e-4)
    assert robust.share_interval(4, 5)[0] < 0.5
    fig = robust.mean_interval([1.0, 2.0, None])
    assert fig["mean"] == 1.5 and fig["missing"] == 1 and fig["ci95"][0] < 1.0


def test_realizations_are_deterministic_serial_and_parallel(tiny, tmp_path):
    outs = [tmp_path / name for name in ("a", "b", "c")]
    for out, workers in zip(outs, (1, 1, 2)):
        robust.run_realizations([tiny], out, 2, "default", workers=workers)
    texts = [(out / "robust.json").read_text() for out in outs]
    assert texts[0] == texts[1] == texts[2]
    summary = json.loads(texts[0])
    assert summary["realizations"] == 2 and summary["noise"]["level"] == "default"
    claim = summary["experiments"][0]["claims"][0]
    assert claim["id"] == "done" and claim["of"] == 2 and claim["robust"] is False
    runs = json.loads((outs[0] / "realizations" / "r2" / "tiny.json").read_text())["runs"]
    assert {r["noise"]["realization"] for r in runs} == {2}
    # The deterministic outputs (OUT/tiny.*) are not made by realizations.
    assert not (outs[0] / "tiny.json").exists()
    assert (outs[0] / "robust.md").read_text().startswith("# Robust results: 2 realizations")


def test_cli_noise_needs_realizations(tiny, tmp_path, capsys):
    code = cli.main(["experiment", str(tiny), "--out", str(tmp_path / "o"),
                     "--noise", "default"])
    err = capsys.readouterr().err
    assert code == 2 and "--noise: only with --realizations N" in err
    assert len(err.strip().splitlines()) == 1


def test_cli_realizations_write_the_robust_summary(tiny, tmp_path, capsys):
    out = tmp_path / "o"
    code = cli.main(["experiment", str(tiny), "--out", str(out), "--realizations", "1",
                     "--noise", "numerical", "--workers", "1"])
    captured = capsys.readouterr()
    # One realization: no lower bound reaches 0.5, so the thresholded claim is not robust.
    assert code == 1 and "do not hold robustly (tiny:done)" in captured.err
    assert "[NOT ROBUST] tiny done: holds in 1/1" in captured.out
    summary = json.loads((out / "robust.json").read_text())
    assert summary["noise"]["level"] == "numerical" and summary["folders"] == ["realizations/r1"]
    assert (out / "realizations" / "r1" / "tiny.json").is_file()


def test_cli_reproduce_noise_needs_realizations(tmp_path, capsys):
    code = cli.main(["reproduce", "--out", str(tmp_path / "o"), "--noise", "numerical"])
    err = capsys.readouterr().err
    assert code == 2 and "--noise: only with --realizations N" in err
    assert not (tmp_path / "o").exists()


def test_noise_hashes_cover_the_noise_code(tiny, monkeypatch):
    exp = load_experiment(tiny)
    learned = {"learning": [], "sigma": [], "belief": [], "belief_bar": [], "training": {}}
    n = noise.Noise("default", 1)
    before = testing.run_hash(exp, "ABI", "I12", 1, learned, n.to_dict())
    monkeypatch.setattr(noise.Noise, "fingerprint", lambda self: "other code")
    assert testing.run_hash(exp, "ABI", "I12", 1, learned, n.to_dict()) != before
    assert testing.run_hash(exp, "ABI", "I12", 1, learned) == \
        testing.run_hash(exp, "ABI", "I12", 1, learned, None)
