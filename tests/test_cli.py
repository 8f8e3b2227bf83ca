"""The `hdca` command line: outputs of `run`, `params` and `experiment`, and the project's
error standard: bad input is ONE line on stderr naming the field/option and the valid
choices, exit code 2, and nothing (no partial or temp file) left in the output folder."""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hdca_mj import cli
from hdca_mj.agent.domain import default_domain_path, load_domain

# The gamma line of the domain file, as it stands (tests replace it).
GAMMA_LINE = f"gamma = {{ value = {load_domain().param('learning', 'gamma'):g},"

ROOT = Path(__file__).resolve().parents[1]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
AGENTS = ("AR", "ANR", "AL", "AH", "ANH", "ABI", "ANBI")
RUN_KEYS = {"agent", "start", "status", "completion_time_s", "tasks", "redundant_count",
            "redundant_tasks", "redundant_by_set", "pen_tasks",
            "transitions", "min_clearance_m"}
TRACE_KEYS = {"time", "values", "names", "mode", "position"}


def hdca_script() -> str:
    """The installed console script (next to the interpreter running the tests)."""
    script = Path(sys.executable).with_name("hdca")
    return str(script) if script.exists() else shutil.which("hdca")


def run_cli(argv, capsys):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_usage_error(code, err, *words):
    """Exit code 2 and one non-traceback line on stderr containing every word."""
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert "error:" in lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])


def assert_nothing_written(path: Path):
    """The output (folder or file) does not exist, or is an empty folder."""
    if path.is_dir():
        assert sorted(p.name for p in path.rglob("*")) == []
    else:
        assert not path.exists()
    # no stray temp file beside it either
    assert sorted(p.name for p in path.parent.glob(f".{path.name}*")) == []


def bad_domain(tmp_path, old, new) -> Path:
    text = default_domain_path().read_text()
    assert text.count(old) == 1, old
    path = tmp_path / "bad_domain.toml"
    path.write_text(text.replace(old, new))
    return path


# ----------------------------------------------------------------------------- hdca run
@pytest.fixture(scope="module")
def ar_run(tmp_path_factory):
    """`hdca run --agent AR --start I12 --time-limit 8` (about 1 s)."""
    out = tmp_path_factory.mktemp("cli") / "run"
    code = cli.main(["run", "--agent", "AR", "--start", "I12", "--out", str(out),
                     "--time-limit", "8"])
    return code, out


def test_run_exit_code_and_files(ar_run):
    code, out = ar_run
    assert code == 1                       # a timeout (8 s for 60-80 s of errands): exit 1
    # exactly the three outputs, no temp files left behind
    assert sorted(p.name for p in out.iterdir()) == ["run.json", "trace.npz", "trace.png"]


def test_run_json(ar_run):
    _, out = ar_run
    rec = json.loads((out / "run.json").read_text())
    assert RUN_KEYS <= set(rec)
    assert rec["agent"] == "AR"
    assert rec["start"] == "I12"
    assert rec["status"] == "timeout"  # five errands take 60-80 s, not 8
    assert rec["completion_time_s"] is None
    assert isinstance(rec["tasks"], list) and isinstance(rec["transitions"], list)
    assert rec["transitions"] and rec["transitions"][0]["from"] == "start"
    assert rec["redundant_count"] in (0, 1, 2)
    assert rec["redundant_by_set"] == {"pens": rec["redundant_count"]}
    assert rec["pen_tasks"] == rec["redundant_count"]           # the deprecated alias
    assert 0 < rec["min_clearance_m"] < 5
    prov = rec["provenance"]
    assert prov["command"] and prov["version"]
    assert {"domain", "world"} <= set(prov["inputs"]) and prov["numpy"]


def test_run_trace_npz(ar_run):
    _, out = ar_run
    with np.load(out / "trace.npz") as f:
        trace = {k: f[k] for k in f.files}
    assert TRACE_KEYS <= set(trace)
    n = len(trace["time"])
    assert n > 10
    assert trace["values"].shape == (n, len(trace["names"]))
    assert trace["mode"].shape == (n,)
    assert trace["position"].shape == (n, 2)
    assert np.all(np.diff(trace["time"]) > 0)
    assert trace["time"][-1] <= 8.0 + 1e-6
    assert np.all(np.abs(trace["values"]) <= 10.0 + 1e-9)
    names = [str(s) for s in trace["names"]]
    for name in ("I.MailLetter", "I.GetChild", "D.getPens", "B.RetrieveCheck",
                 "Bbar.GetPensFromSC", "G.mail_room"):
        assert name in names


def test_run_trace_png(ar_run):
    _, out = ar_run
    data = (out / "trace.png").read_bytes()
    assert data[:8] == PNG_MAGIC
    assert data[12:16] == b"IHDR"
    assert len(data) > 1000


def test_run_start_as_xy(tmp_path, capsys):
    out = tmp_path / "xy"
    code, stdout, err = run_cli(["run", "--agent", "ANR", "--start", "0,4", "--out", out,
                                 "--time-limit", "3"], capsys)
    assert code == 1, err
    assert err.strip().splitlines()[-1].startswith("hdca run: failed: the run did not "
                                                   "complete (timeout")
    rec = json.loads((out / "run.json").read_text())
    assert rec["agent"] == "ANR"
    assert rec["start"] == "0,4" and rec["start_xy"] == [0.0, 4.0]   # one type: a string
    assert rec["status"] == "timeout"
    assert "ANR from" in stdout and "wrote" in stdout


# ---------------------------------------------------------------------------- error paths
def test_unknown_agent(tmp_path, capsys):
    out = tmp_path / "out"
    code, _, err = run_cli(["run", "--agent", "XX", "--start", "I12", "--out", out], capsys)
    assert_usage_error(code, err, "agent", "'XX'", *AGENTS)
    assert_nothing_written(out)


@pytest.mark.parametrize("start", ["I44", "100,100", "1,abc", "1,2,3", "nowhere"])
def test_bad_start(tmp_path, capsys, start):
    out = tmp_path / "out"
    code, _, err = run_cli(["run", "--agent", "AR", "--start", start, "--out", out,
                            "--time-limit", "8"], capsys)
    assert_usage_error(code, err, "start", "valid choices", "x")
    assert_nothing_written(out)


def test_bad_start_leaves_existing_folder_empty(tmp_path, capsys):
    out = tmp_path / "existing"
    out.mkdir()
    code, _, err = run_cli(["run", "--agent", "AR", "--start", "I44", "--out", out], capsys)
    assert_usage_error(code, err, "start")
    assert_nothing_written(out)


@pytest.mark.slow
def test_learned_agent_without_coefficients_is_trained_first(tmp_path, capsys):
    """`hdca video --agents AR,ANR,AL --start I12` as written: AL is trained by hbi first."""
    out = tmp_path / "errands.mp4"
    code, stdout, err = run_cli(["video", "--agents", "AR,ANR,AL", "--start", "I12",
                                 "--time-limit", "2", "--width", "160", "--height", "120",
                                 "--out", out], capsys)
    assert code == 1, err                  # 2 s: every courier's run times out
    assert "hdca video: failed: 3 courier run(s) did not complete" in err
    lines = [line for line in stdout.splitlines() if "learned coefficients" in line]
    assert len(lines) == 1 and "AL" in lines[0] and "hbi" in lines[0]
    assert out.is_file()
    # With a coefficients file nothing is trained.
    coef = tmp_path / "al.json"
    assert run_cli(["train", "hbi", "--out", coef], capsys)[0] == 0
    code, stdout, err = run_cli(["run", "--agent", "AL", "--start", "I12", "--time-limit", "2",
                                 "--coefficients", coef, "--out", tmp_path / "run"], capsys)
    assert code == 1, err                  # a timeout
    assert "learned coefficients" not in stdout


@pytest.mark.parametrize("content, words", [
    ("{not json", ("coef.json", "not valid JSON")),
    ('{"format": "something else"}', ("coef.json", "format", "hdca-learned-coefficients")),
    ("[1, 2, 3]", ("coef.json", "format")),
])
def test_bad_coefficients_file(tmp_path, capsys, content, words):
    coef = tmp_path / "coef.json"
    coef.write_text(content)
    out = tmp_path / "out"
    code, _, err = run_cli(["run", "--agent", "AL", "--start", "I12", "--out", out,
                            "--coefficients", coef], capsys)
    assert_usage_error(code, err, *words)
    assert_nothing_written(out)


def test_missing_coefficients_file(tmp_path, capsys):
    out = tmp_path / "out"
    code, _, err = run_cli(["run", "--agent", "AL", "--out", out,
                            "--coefficients", tmp_path / "none.json"], capsys)
    assert_usage_error(code, err, "none.json", "no such coefficients file")
    assert_nothing_written(out)


def test_domain_with_bad_field(tmp_path, capsys):
    path = bad_domain(tmp_path, GAMMA_LINE, "gamma = { value = 0.5,")
    out = tmp_path / "out"
    code, _, err = run_cli(["run", "--agent", "AR", "--start", "I12", "--out", out,
                            "--domain", path, "--time-limit", "8"], capsys)
    assert_usage_error(code, err, "bad_domain.toml", "learning.gamma", "0.5", "> 1")
    assert_nothing_written(out)


def test_domain_file_missing_or_not_toml(tmp_path, capsys):
    code, _, err = run_cli(["params", "--domain", tmp_path / "none.toml"], capsys)
    assert_usage_error(code, err, "none.toml", "no such domain file")
    path = tmp_path / "broken.toml"
    path.write_text("x = [\n")
    code, _, err = run_cli(["params", "--domain", path], capsys)
    assert_usage_error(code, err, "broken.toml", "not valid TOML")
    code, _, err = run_cli(["params", "--domain", tmp_path], capsys)  # a folder
    assert_usage_error(code, err, str(tmp_path))


def test_out_is_an_existing_file(tmp_path, capsys):
    out = tmp_path / "a_file"
    out.write_text("keep me")
    code, _, err = run_cli(["run", "--agent", "AR", "--start", "I12", "--out", out], capsys)
    assert_usage_error(code, err, "--out", "a_file", "folder")
    assert out.read_text() == "keep me"


def test_unknown_experiment(tmp_path, capsys):
    out = tmp_path / "out"
    code, _, err = run_cli(["experiment", "nope", "--out", out], capsys)
    assert_usage_error(code, err, "'nope'", "hebbian", "bi", "hbi", ".toml")
    assert_nothing_written(out)
    code, _, err = run_cli(["train", "nope", "--out", tmp_path / "c.json"], capsys)
    assert_usage_error(code, err, "'nope'", "hebbian", "bi", "hbi")
    assert_nothing_written(tmp_path / "c.json")


def test_workers_zero_is_an_argparse_error(tmp_path, capsys):
    out = tmp_path / "out"
    code, _, err = run_cli(["experiment", "bi", "--out", out, "--workers", "0"], capsys)
    assert_usage_error(code, err, "--workers", "'0'", ">= 1")
    assert_nothing_written(out)


def test_argparse_errors_are_one_line(tmp_path, capsys):
    code, _, err = run_cli([], capsys)
    assert_usage_error(code, err, "COMMAND")
    code, _, err = run_cli(["nope"], capsys)
    assert_usage_error(code, err, "'nope'", "run", "experiment", "params")
    code, _, err = run_cli(["run", "--agent", "AR"], capsys)
    assert_usage_error(code, err, "--out")
    code, _, err = run_cli(["run", "--agent", "AR", "--out", tmp_path / "o",
                            "--time-limit", "-1"], capsys)
    assert_usage_error(code, err, "--time-limit", "> 0")
    assert_nothing_written(tmp_path / "o")


def test_video_too_many_agents(tmp_path, capsys):
    out = tmp_path / "v.mp4"
    code, _, err = run_cli(["video", "--agents", "AR,ANR,AL,ANH", "--out", out], capsys)
    assert_usage_error(code, err, "--agents", "AR,ANR,AL,ANH", "one to three")
    assert_nothing_written(out)


def test_video_unknown_agent(tmp_path, capsys):
    out = tmp_path / "v.mp4"
    code, _, err = run_cli(["video", "--agents", "AR,XX", "--out", out], capsys)
    assert_usage_error(code, err, "'XX'", *AGENTS)
    assert_nothing_written(out)


@pytest.mark.parametrize("option, value", [("--width", "641"), ("--height", "8"),
                                           ("--fps", "0")])
def test_video_bad_size_or_fps(tmp_path, capsys, option, value):
    out = tmp_path / "v.mp4"
    code, _, err = run_cli(["video", option, value, "--out", out], capsys)
    assert_usage_error(code, err, option, repr(value))
    assert_nothing_written(out)


def test_video_width_below_height(tmp_path, capsys):
    out = tmp_path / "v.mp4"
    code, _, err = run_cli(["video", "--width", "320", "--height", "480", "--out", out],
                           capsys)
    assert_usage_error(code, err, "320x480", "width", "height")
    assert_nothing_written(out)


# ---------------------------------------------------------------------------- hdca params
def test_params_table(capsys):
    code, out, err = run_cli(["params"], capsys)
    assert code == 0, err
    lines = out.strip().splitlines()
    assert lines[0] == "| parameter | value | unit | why |"
    assert lines[1] == "|---|---|---|---|"
    rows = lines[2:]
    assert all(r.startswith("| `") and r.endswith(" |") and r.count(" | ") >= 3 for r in rows)
    names = [r.split("`")[1] for r in rows]
    expected = [p.name for p in load_domain().all_parameters()]
    assert len(expected) > 20
    assert names == expected
    assert "learning.gamma" in names and "cognition.dt" in names


def test_params_of_a_custom_domain(tmp_path, capsys):
    path = bad_domain(tmp_path, GAMMA_LINE, "gamma = { value = 1.5,")
    code, out, err = run_cli(["params", "--domain", path], capsys)
    assert code == 0, err
    row = next(r for r in out.splitlines() if r.startswith("| `learning.gamma` |"))
    assert row.startswith("| `learning.gamma` | 1.5 |")


# ------------------------------------------------------------------------ hdca experiment
@pytest.mark.slow
def test_experiment_with_a_tiny_file(tmp_path, capsys):
    """experiments/bi.toml on two starts with at most two training runs (about 5 s)."""
    text = (ROOT / "experiments" / "bi.toml").read_text()
    for old, new in [('starts = "intersections"', 'starts = ["I12", "I23"]'),
                     ("max_runs = 40", "max_runs = 2"),
                     ("time_limit = 150.0", "time_limit = 150.0")]:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = tmp_path / "tiny_bi.toml"
    path.write_text(text)
    out = tmp_path / "out"
    code, stdout, err = run_cli(["experiment", path, "--out", out, "--workers", "1"], capsys)
    result = json.loads((out / "tiny_bi.json").read_text())
    failed = ([r for r in result["runs"] if r["status"] != "completed"]
              or [c for c in result["claims"] if c["holds"] is False])
    assert code == (1 if failed else 0), err
    assert ("hdca experiment: failed:" in err) == bool(failed)
    for suffix in (".json", ".md", ".coefficients.json"):
        assert (out / f"tiny_bi{suffix}").is_file(), suffix
    result = json.loads((out / "tiny_bi.json").read_text())
    assert {"runs", "summary", "training", "claims"} <= set(result)
    assert len(result["runs"]) == 12  # ABI and ANBI on two starts, three headings
    assert {r["start"] for r in result["runs"]} == {"I12", "I23"}
    assert set(result["summary"]) == {"ABI", "ANBI"}
    assert 1 <= len(result["training"]["runs"]) <= 2
    coef = json.loads((out / "tiny_bi.coefficients.json").read_text())
    assert coef["format"] == "hdca-learned-coefficients/1"
    assert "wrote" in stdout
    # no temp files anywhere in the output folder
    assert [p.name for p in out.rglob(".*")] == []


def test_experiment_file_with_bad_field(tmp_path, capsys):
    text = (ROOT / "experiments" / "bi.toml").read_text()
    path = tmp_path / "bad_exp.toml"
    path.write_text(text.replace('method = "bi"', 'method = "nope"'))
    out = tmp_path / "out"
    code, _, err = run_cli(["experiment", path, "--out", out], capsys)
    assert_usage_error(code, err, "experiment.method", "'nope'", "hebbian", "bi", "hbi")
    assert_nothing_written(out)


# ------------------------------------------------------------------ the installed script
def test_script_help():
    proc = subprocess.run([hdca_script(), "--help"], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    for command in ("run", "train", "experiment", "reproduce", "video", "bench", "params"):
        assert command in proc.stdout


@pytest.mark.slow
def test_script_error(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([hdca_script(), "run", "--agent", "XX", "--out", str(out)],
                          capture_output=True, text=True, timeout=60)
    assert_usage_error(proc.returncode, proc.stderr, "agent", "'XX'", *AGENTS)
    assert proc.stdout == ""
    assert_nothing_written(out)


def test_a_random_start_is_drawn_from_the_seed_and_recorded_as_the_point(tmp_path, capsys):
    """`hdca run --start random --seed S` twice: the same point, recorded as "x,y" (not
    "random"; each coordinate exact) and as start_xy, so the run can be repeated from its
    record (`--start X,Y`)."""
    from hdca_mj import rollout
    starts = []
    for i in range(2):
        out = tmp_path / f"r{i}"
        code, stdout, _ = run_cli(["run", "--agent", "AR", "--start", "random", "--seed", "3",
                                   "--time-limit", "1", "--out", out], capsys)
        assert code == 1                                    # 1 s: a timeout
        rec = json.loads((out / "run.json").read_text())
        starts.append(rec["start"])
        assert rollout.start_value(rec["start"]) == tuple(rec["start_xy"])
        assert "random start from seed 3" in stdout
    assert starts[0] == starts[1] and isinstance(starts[0], str) and starts[0].count(",") == 1
    code, _, _ = run_cli(["run", "--agent", "AR", "--start", "random", "--seed", "4",
                          "--time-limit", "1", "--out", tmp_path / "r4"], capsys)
    assert json.loads((tmp_path / "r4" / "run.json").read_text())["start"] != starts[0]


def test_a_start_west_of_the_origin_needs_no_equals_sign(tmp_path, capsys):
    code, _, err = run_cli(["run", "--agent", "AR", "--start", "-0.5,10", "--time-limit", "1",
                            "--out", tmp_path / "w"], capsys)
    assert code == 1, err                                   # ran (a timeout), not refused
    assert json.loads((tmp_path / "w" / "run.json").read_text())["start"] == "-0.5,10"


def test_load_runs_gives_a_tidy_table_of_an_output_folder(tmp_path, capsys):
    import hdca_mj
    run_cli(["run", "--agent", "ANR", "--start", "I12", "--time-limit", "2",
             "--out", tmp_path / "a"], capsys)
    runs = tmp_path / "x.runs"
    runs.mkdir()
    rec = json.loads((tmp_path / "a" / "run.json").read_text())
    (runs / "AR__I00__seed0.json").write_text(json.dumps({**rec, "agent": "AR"}))
    (runs / "AR__I00__seed0.path.json").write_text("{}")
    (tmp_path / "x.json").write_text("{}")
    rows = hdca_mj.load_runs(tmp_path)
    assert [(r["experiment"], r["agent"], r["file"]) for r in rows] == [
        (None, "ANR", "a/run.json"), ("x", "AR", "x.runs/AR__I00__seed0.json")]
    assert rows[0]["schema"] == "hdca-run/2" and rows[0]["world"] == "office"
    assert rows[0]["domain"] == "office_errands" and rows[0]["start"] == "I12"
    assert rows[0]["status"] == "timeout" and rows[0]["redundant_count"] == 0


def test_a_run_record_has_its_config_hash(tmp_path, capsys):
    """`hdca run`'s record carries a config_hash, as an experiment's run records do: the same
    inputs give the same hash, another heading seed another."""
    hashes = []
    for i, seed in enumerate((0, 0, 1)):
        run_cli(["run", "--agent", "AR", "--start", "I12", "--seed", str(seed),
                 "--time-limit", "1", "--out", tmp_path / f"h{i}"], capsys)
        hashes.append(json.loads((tmp_path / f"h{i}" / "run.json").read_text())["config_hash"])
    assert hashes[0] == hashes[1] != hashes[2] and len(hashes[0]) == 16   # as run records
