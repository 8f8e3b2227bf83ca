"""The published outputs' models (hdca_mj.outputs.schemas): every record kind the golden
cases make, and every file of an experiment with realizations, matches its model; `start` is
one type (a string) with `start_xy` its point; the JSON Schemas are emitted by `hdca schema`
and a file that does not match fails in one line (exit 2)."""
import json
import random
from pathlib import Path

import pytest

from hdca_mj import cli, rollout
from hdca_mj.harness.spec import run_key, start_key
from hdca_mj.outputs import schemas

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden" / "records"
DIGESTS = ("trace_sha256", "sigma_sha256")     # the golden set's own keys, not the record's


def _golden_records():
    for path in sorted(GOLDEN.glob("*.json")):
        for i, rec in enumerate(json.loads(path.read_text())):
            yield f"{path.name}[{i}]", {k: v for k, v in rec.items() if k not in DIGESTS}


def test_every_golden_record_matches_the_run_model():
    names = set()
    for source, rec in _golden_records():
        schemas.check_record(rec, source)
        names.add(source.split("[")[0])
    # The kinds covered: both worlds, world events (perceived), a point start, 3 couriers.
    assert {"AR_point.json", "AR_clinic_I02.json", "AR_hallway_blocked.json",
            "ANR_payroll_closed.json", "together_AR_ANR_ANBI.json"} <= names


def test_the_record_format_is_the_models():
    assert rollout.RECORD_SCHEMA == schemas.RUN_SCHEMA == "hdca-run/2"
    assert schemas.json_schema("run")["properties"]["schema"]["const"] == schemas.RUN_SCHEMA


def test_start_is_one_type_and_exact():
    assert schemas.start_label("I12") == "I12"
    assert schemas.start_label((13.7, 6.4)) == "13.7,6.4"
    assert schemas.start_label((0.0, 4.0)) == "0,4"
    assert schemas.start_label([-0.5, 10.0]) == "-0.5,10"
    assert schemas.start_label("0.0, 4") == "0,4"
    rng = random.Random(0)
    for _ in range(200):
        p = (rng.uniform(-50, 50), rng.uniform(-50, 50))
        label = schemas.start_label(p)
        assert start_key(label) == p                   # to the bit
        assert run_key("AR", start_key(label), 3) == run_key("AR", p, 3)
    assert start_key("I12") == "I12" and start_key([1.0, 2.0]) == (1.0, 2.0)
    for _, rec in _golden_records():
        assert isinstance(rec["start"], str) and len(rec["start_xy"]) == 2


def test_a_record_not_matching_fails_in_one_line_naming_field_and_choices():
    _, rec = next(_golden_records())
    with pytest.raises(schemas.SchemaError) as e:
        schemas.check_record({**rec, "start": [12.0, 12.0]}, "x.json")
    assert str(e.value).startswith("x.json: start: ") and "\n" not in str(e.value)
    with pytest.raises(schemas.SchemaError, match=r"x.json: colour: unknown field of a run "
                                                  r"record; valid choices are schema, world"):
        schemas.check_record({**rec, "colour": 1}, "x.json")
    with pytest.raises(schemas.SchemaError, match=r"status: 'done': valid choices are "
                                                  r"completed, timeout, failed"):
        schemas.check_record({**rec, "status": "done"}, "x.json")
    with pytest.raises(ValueError, match="valid choices are run, experiment, coefficients, "
                                         "robust"):
        schemas.json_schema("runs")


def test_hdca_schema_prints_writes_and_validates(tmp_path, capsys):
    assert cli.main(["schema"]) == 0
    listed = capsys.readouterr().out
    assert all(kind in listed for kind in schemas.MODELS)
    assert cli.main(["schema", "run"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == schemas.json_schema("run")
    assert printed["properties"]["start"]["type"] == "string"
    assert cli.main(["schema", "--out", str(tmp_path / "s")]) == 0
    capsys.readouterr()
    assert sorted(p.name for p in (tmp_path / "s").iterdir()) == sorted(
        f"{k}.schema.json" for k in schemas.MODELS)
    _, rec = next(_golden_records())
    good, bad = tmp_path / "good.json", tmp_path / "bad.json"
    good.write_text(json.dumps(rec))
    bad.write_text(json.dumps({**rec, "start_xy": [1.0]}))
    assert cli.main(["schema", "run", "--validate", str(good)]) == 0
    assert "a valid run output" in capsys.readouterr().out
    assert cli.main(["schema", "run", "--validate", str(good), str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"hdca schema: error: {bad}: start_xy: ")
    assert cli.main(["schema", "--validate", str(good)]) == 2
    assert "name the kind" in capsys.readouterr().err


def _kind(path: Path, folder: Path) -> str | None:
    name = path.name
    if name.endswith(".path.json"):
        return None
    if path.parent.name.endswith(".runs") or name == "run.json":
        return "run"
    if name.endswith(".coefficients.json"):
        return "coefficients"
    if name == "robust.json":
        return "robust"
    return "experiment"


@pytest.mark.slow
def test_every_output_of_an_experiment_and_its_realizations_matches_its_model(tmp_path):
    """A tiny BI experiment, deterministic and over 2 noisy realizations: every run record,
    coefficients file, experiment result and robust.json matches its model."""
    from test_noise import TINY
    from hdca_mj.harness import experiments, robust
    exp = tmp_path / "tiny.toml"
    exp.write_text(TINY)
    out = tmp_path / "out"
    experiments.run_experiment(exp, out)
    robust.run_realizations([exp], out, 2, "default")
    seen = {}
    for path in sorted(out.rglob("*.json")):
        kind = _kind(path, out)
        if kind:
            schemas.check(kind, json.loads(path.read_text()), str(path))
            seen[kind] = seen.get(kind, 0) + 1
    assert seen == {"run": 6, "coefficients": 3, "experiment": 3, "robust": 1}
    noisy = json.loads((out / "realizations" / "r1" / "tiny.json").read_text())
    assert noisy["runs"][0]["noise"] == {"level": "default", "realization": 1}


# The other training (a Hebbian route drive) and world events, in two cases.
HEBBIAN_EVENTS = """
[experiment]
section = "5.1"
method = "hebbian"
description = "AH and ANH from one start, in two cases of world events: for schema tests"
learner = "AH"
agents = ["AH", "ANH"]

[training]
start = [0.0, 4.0]
route = [[18.0, 3.0], [15.0, 18.0], [3.0, 12.0], [0.0, 10.0], [0.0, 8.0], [0.0, 4.0]]

[testing]
starts = ["I12"]
seeds = [0]
time_limit = 150.0

[cases.blocked]
description = "the hallway block I13-I23 is blocked for the first 40 s"
events = [{ type = "hallway_blocked", hallway = ["I13", "I23"], from = 0.0, until = 40.0 }]

[cases.closed]
description = "payroll is closed until 45 s"
events = [{ type = "target_closed", target = "payroll", until = 45.0 }]
"""


@pytest.mark.slow
def test_the_outputs_of_a_hebbian_experiment_with_world_events_match_their_models(tmp_path):
    from hdca_mj.harness import experiments
    exp = tmp_path / "hev.toml"
    exp.write_text(HEBBIAN_EVENTS)
    out = tmp_path / "out"
    results = experiments.run_experiments([exp], out)
    seen = {}
    for path in sorted(out.rglob("*.json")):
        kind = _kind(path, out)
        if kind:
            schemas.check(kind, json.loads(path.read_text()), str(path))
            seen[kind] = seen.get(kind, 0) + 1
    assert seen == {"run": 4, "coefficients": 2, "experiment": 2}
    assert {r["case"] for r in results} == {"blocked", "closed"}
    assert all("perceived" in r for res in results for r in res["runs"])
    assert results[0]["training"]["stopped"] == "end of route"
