"""Experiment runs: parallel equals serial, resume skips what is written, interruptions
leave nothing half-written, experiment files are validated."""
import contextlib
import json
import os

import pytest

from hdca_mj.harness import experiments
from hdca_mj.agent.domain import DomainError
from hdca_mj.util.atomic import OutputError, write_json_atomic

SMALL = """
[experiment]
section = "5.2"
method = "bi"
description = "a small BI experiment for tests"
learner = "ABI"
agents = ["ABI", "ANBI"]

[training]
start = [0.0, 4.0]
max_runs = 2

[testing]
starts = ["I12", "I31"]
seeds = [0, 3]
time_limit = 150.0

[domain.initial.intentions]
GetChild = 4.0
"""


@pytest.fixture
def small(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    return path


def _files(folder):
    return sorted(p.name for p in folder.rglob("*"))


@pytest.mark.slow
def test_parallel_results_equal_serial(small, tmp_path):
    serial = experiments.run_experiment(small, tmp_path / "serial", workers=1)
    parallel = experiments.run_experiment(small, tmp_path / "parallel", workers=2)
    assert serial == parallel
    assert len(serial["runs"]) == 2 * 2 * 2
    assert (tmp_path / "serial" / "small.json").read_text() == \
        (tmp_path / "parallel" / "small.json").read_text()


def _records(runs_dir):
    """The run records (each run also has its path, NAME.path.json, for the maps)."""
    return sorted(p for p in runs_dir.glob("*.json") if not p.name.endswith(".path.json"))


@pytest.mark.slow
def test_resume_skips_runs_already_written(small, tmp_path):
    out = tmp_path / "out"
    first = experiments.run_experiment(small, out, workers=1)
    runs = _records(out / "small.runs")
    kept, removed = runs[0], runs[1]
    removed.unlink()
    os.utime(kept, (1, 1))
    stamp = kept.stat().st_mtime
    again = experiments.run_experiment(small, out, workers=1, resume=True)
    assert again == first
    assert kept.stat().st_mtime == stamp          # reused, not rewritten
    assert removed.exists()                       # recomputed


@pytest.mark.slow
def test_interrupted_experiment_leaves_no_half_written_file(small, tmp_path, monkeypatch):
    out = tmp_path / "out"
    from hdca_mj.harness import testing
    real = testing.run_job
    calls = []

    def flaky(job):
        if len(calls) == 3:
            raise KeyboardInterrupt
        calls.append(job)
        return real(job)

    monkeypatch.setattr(testing, "run_job", flaky)
    with pytest.raises(KeyboardInterrupt):
        experiments.run_experiment(small, out, workers=1)
    assert not (out / "small.json").exists() and not (out / "small.md").exists()
    assert not [f for f in _files(out) if f.endswith(".tmp") or f.startswith(".")]
    assert len(_records(out / "small.runs")) == 3
    assert len(list((out / "small.runs").glob("*.path.json"))) == 3
    monkeypatch.setattr(testing, "run_job", real)
    resumed = experiments.run_experiment(small, out, workers=1, resume=True)
    assert resumed == experiments.run_experiment(small, tmp_path / "fresh", workers=1)


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path):
    path = tmp_path / "x.json"
    write_json_atomic(path, {"a": 1})
    with pytest.raises(OutputError, match="x.json"):
        write_json_atomic(path, {"a": object()})
    with pytest.raises(OutputError, match="x.json"):
        write_json_atomic(path, {"a": float("inf")})  # strict JSON: no Infinity
    assert json.loads(path.read_text()) == {"a": 1}
    assert _files(tmp_path) == ["x.json"]


@pytest.mark.parametrize("old,new,field", [
    ('method = "bi"', 'method = "magic"', "experiment.method"),
    ('learner = "ABI"', 'learner = "AR"', "experiment.learner"),
    ('starts = ["I12", "I31"]', 'starts = ["I12", "I99"]', "testing.starts"),
    ('GetChild = 4.0', 'GetChild = 40.0', "initial.intentions.GetChild"),
    ('agents = ["ABI", "ANBI"]', 'agents = ["ABI", "XYZ"]', "XYZ"),
    ("max_runs = 2", 'max_runs = "two"', "training.max_runs"),
    ("seeds = [0, 3]", 'seeds = ["a"]', "testing.seeds"),
    ("time_limit = 150.0", "time_limit = -1.0", "testing.time_limit"),
])
def test_bad_experiment_files_fail_naming_the_field(tmp_path, old, new, field):
    path = tmp_path / "bad.toml"
    path.write_text(SMALL.replace(old, new))
    with pytest.raises(DomainError) as e:
        experiments.load_experiment(path)
    assert field in str(e.value) and "\n" not in str(e.value)


def test_paper_experiment_files_load():
    for name in ("hebbian", "bi", "hbi"):
        exp = experiments.load_experiment(name)
        assert exp.section.startswith("5.")
    hbi = experiments.load_experiment("hbi")
    from hdca_mj.suite.world import load_world
    assert hbi.test_starts == tuple(load_world().intersections)
    assert hbi.train_start not in hbi.test_starts
    assert len(hbi.extra_starts) == 24


def test_mean_ci95_is_students_t_interval():
    # mean 68.7, sample sd sqrt(1.18), n = 4: half-width t(0.975, 3) = 3.1824 times sd / 2
    lo, hi = experiments.mean_ci95([68.2, 69.1, 67.5, 70.0])
    half = 3.182446 * 1.18 ** 0.5 / 2
    assert lo == pytest.approx(68.7 - half, abs=2e-3) and hi == pytest.approx(68.7 + half, abs=2e-3)
    assert experiments.mean_ci95([1.0]) is None
    assert experiments.mean_ci95([2.0, 2.0]) == [2.0, 2.0]


@pytest.mark.slow
def test_provenance_in_every_output_and_not_in_the_hashes(small, tmp_path, monkeypatch):
    from hdca_mj.harness import provenance
    out = tmp_path / "out"
    first = experiments.run_experiment(small, out, workers=1)
    for f in (out / "small.json", out / "small.coefficients.json"):
        prov = json.loads(f.read_text())["provenance"]
        assert {"command", "version", "git", "mujoco", "dm-control", "numpy", "platform",
                "inputs"} <= set(prov), f
        assert prov["mujoco"] and prov["dm-control"] and prov["numpy"]
        inputs = {k: v["path"] for k, v in prov["inputs"].items()}
        assert inputs["experiment"] == str(small)
        assert inputs["domain"].endswith("office_errands.toml")
        assert inputs["world"].endswith("office.world.toml")
        assert any(v.endswith("office.xml") for v in inputs.values())
        assert all(len(v["sha256"]) == 64 for v in prov["inputs"].values())
        if prov["git"] is not None:
            assert len(prov["git"]["commit"]) == 40 and isinstance(prov["git"]["dirty"], bool)
    # Another command line (other provenance) reuses everything on resume.
    runs = _records(out / "small.runs")
    for p in runs:
        os.utime(p, (1, 1))
    monkeypatch.setattr("sys.argv", ["hdca", "experiment", "other", "--resume"])
    messages = []
    again = experiments.run_experiment(small, out, workers=1, resume=True,
                                       progress=messages.append)
    assert all(p.stat().st_mtime == 1 for p in runs)
    assert any("training reused" in m for m in messages)
    assert again["runs"] == first["runs"] and again["provenance"]["command"].endswith("--resume")
    footer = provenance.markdown_footer(again["provenance"])
    assert "Provenance" in footer and "mujoco" in footer and "office.xml" in footer


def _sleep_in_c_callback(job: tuple[str, float]) -> str:
    """A pool task that sleeps inside a ctypes callback (libc's qsort calls it), as numba's
    compiled-code cache calls back into Python while a run loads its kernels. `job`: a
    marker file written once inside, and the seconds to sleep."""
    import ctypes
    import time
    from pathlib import Path
    marker, seconds = job

    def compare(a, b):
        Path(marker).write_text("in the callback")
        time.sleep(seconds)
        return 0

    callback = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)(compare)
    values = (ctypes.c_int * 2)(1, 2)
    ctypes.CDLL(None).qsort(values, 2, ctypes.sizeof(ctypes.c_int), callback)
    time.sleep(seconds)       # reached only if the worker outlived its SIGTERM
    return "done"


@pytest.mark.slow
def test_terminate_stops_a_worker_inside_a_c_callback(tmp_path):
    """Stopping the worker pool (a write error, Ctrl-C) while a worker is inside a callback
    from C: an exception raised there is swallowed, so the worker must exit at once instead,
    and the pool's terminate returns within seconds (it used to wait for the worker)."""
    import threading
    import time
    from hdca_mj.harness import jobs
    marker = tmp_path / "marker"
    runner = jobs.PoolEngine(2)
    try:
        runner.submit(_sleep_in_c_callback, (str(marker), 20.0))
        deadline = time.monotonic() + 60.0
        while not marker.exists():
            assert time.monotonic() < deadline, "the task never started"
            time.sleep(0.05)
        stopper = threading.Thread(target=runner.terminate, daemon=True)
        t0 = time.monotonic()
        stopper.start()
        stopper.join(15.0)
        assert not stopper.is_alive(), "terminate still waiting for the worker"
        assert time.monotonic() - t0 < 10.0
    finally:
        for process in getattr(runner.pool, "_pool", []):
            if process.is_alive():
                process.kill()


def test_graded_demonstrations_train_links_from_the_starts_given():
    """A tiny graded training: AR demonstrates from two hallway midpoints; the learned links
    are finite, not all zero, within the stability bound, and logged per run; a
    demonstration start that is a test start is refused."""
    import dataclasses
    import numpy as np
    from hdca_mj.agent import stability
    from hdca_mj.agent.domain import DomainError as _DomainError
    from hdca_mj.harness.spec import load_experiment as _load
    from hdca_mj.harness.training import demonstrate_graded
    exp = _load("geography_graded")
    assert exp.demonstrator == "AR" and len(exp.demonstration_starts) == 24
    assert not set(exp.demonstration_starts) & set(exp.test_starts)
    exp = dataclasses.replace(exp, demonstration_starts=exp.demonstration_starts[:2])
    log = {}
    links = demonstrate_graded(exp, log=log)
    assert links.shape == (5, 5) and np.all(np.isfinite(links)) and np.any(links)
    assert log["demonstrations"]["n_runs"] == 2 and log["demonstrations"]["choices"] >= 2
    k = exp.domain.coefficients.copy()
    k.graded = links
    assert stability.check(k, 0.1, exp.domain.tasks, exp.domain.desires, 5.0) is None


def test_graded_demonstration_from_a_test_start_is_refused(tmp_path):
    from hdca_mj.agent.domain import DomainError as _DomainError
    from hdca_mj.harness.spec import load_experiment as _load
    from hdca_mj.util.resources import data_dir
    f = tmp_path / "demo_on_test.toml"
    f.write_text(f'base = "{data_dir("experiments") / "geography_graded.toml"}"\n'
                 '[training]\ndemonstration_starts = ["I12"]\n')
    with pytest.raises(_DomainError, match="is a test start"):
        _load(f)


def _hand_back_then_wait(results, tasks, started):
    """A pool worker's two queue operations: hand back a result too large for the pipe's
    buffer (so the write blocks until it is read), then wait for the next task."""
    from hdca_mj.harness import jobs
    jobs.worker_init()
    started.set()
    results.put(b"x" * 20_000_000)
    tasks.get()



@contextlib.contextmanager
def _worker_writing_a_result():
    """(worker, its result queue) once `_hand_back_then_wait`'s worker has begun writing its
    result (the write blocks: nobody reads yet); the worker is killed on the way out."""
    import multiprocessing
    import time
    ctx = multiprocessing.get_context("spawn")
    results, tasks, started = ctx.SimpleQueue(), ctx.SimpleQueue(), ctx.Event()
    worker = ctx.Process(target=_hand_back_then_wait, args=(results, tasks, started))
    worker.start()
    try:
        assert started.wait(60.0), "the worker never started"
        deadline = time.monotonic() + 30.0
        while not results._reader.poll():
            assert time.monotonic() < deadline, "the worker never wrote"
            time.sleep(0.01)
        yield worker, results
    finally:
        if worker.is_alive():
            worker.kill()

@pytest.mark.slow
def test_sigterm_while_handing_back_a_result_finishes_the_message():
    """SIGTERM (the pool's terminate, or a signal to the process group) reaching a worker
    in the middle of writing a result into the result pipe: the worker finishes the write
    and only then exits. Cut off half-way, the message would leave the pool's result reader
    waiting forever for the rest (the main process holds the pipe's writing end too), and
    the pool's terminate with it."""
    import signal
    import threading
    import time
    with _worker_writing_a_result() as (worker, results):
        time.sleep(0.2)
        os.kill(worker.pid, signal.SIGTERM)
        got = []
        reader = threading.Thread(target=lambda: got.append(results.get()), daemon=True)
        reader.start()
        reader.join(20.0)
        assert not reader.is_alive(), "the result was cut off: the reader waits forever"
        assert got and len(got[0]) == 20_000_000
        worker.join(20.0)
        assert worker.exitcode == 128 + signal.SIGTERM, worker.exitcode


@pytest.mark.slow
def test_sigterm_while_handing_back_a_result_nobody_reads_still_ends_the_worker():
    """The same worker when nobody reads the result pipe any more (the pool's result reader
    has ended): its write would block forever, so after HAND_BACK_LIMIT_S it exits anyway
    (waiting for the write to finish kept it, and the pool's join, forever)."""
    import signal
    import time
    from hdca_mj.harness import jobs
    with _worker_writing_a_result() as (worker, _):
        os.kill(worker.pid, signal.SIGTERM)
        t0 = time.monotonic()
        worker.join(jobs.HAND_BACK_LIMIT_S + 20.0)
        assert worker.exitcode == 128 + signal.SIGTERM, worker.exitcode
        assert time.monotonic() - t0 >= jobs.HAND_BACK_LIMIT_S * 0.9   # it did wait for a reader
